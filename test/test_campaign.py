"""Campaigns (reentry-id identify BAG_OR_FOLDER... --out-dir DIR) on the serial and Dask engines.

The Dask tests run a 2-worker LocalCluster of processes bound to 127.0.0.1.  Numbers are compared
bit for bit (every column but wall_s, the identification's own wall time).
"""
import csv
import os
import signal
import sys
import time

import cloudpickle
import pytest

from reentry_id_ros.commands import cli
from reentry_id_ros.campaign.runner import (bag_names, Campaign, CampaignSettings, discover_bags,
                                            IDENTIFIED, RESUMED, UNREADABLE)
from reentry_id_ros.campaign.engine import DaskEngine, SerialEngine

pytestmark = pytest.mark.timeout(300)

#: A small budget: the equality tests need the same numbers, not good ones.
DE = CampaignSettings(algorithm='de', seed=3, population=10, iterations=5)
LFPIO = CampaignSettings(algorithm='lfpio', seed=4, population=10, iterations=4, max_windows=2)


def read_rows(path):
    with open(path, newline='') as f:
        return list(csv.DictReader(f))


def numbers(path):
    """Rows of an estimates CSV without the wall-time column."""
    return [{k: v for k, v in row.items() if k != 'wall_s'} for row in read_rows(path)]


def summary(out_dir):
    return {row['bag']: row for row in read_rows(out_dir / 'campaign.csv')}


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """Two good flights (4 and 3 windows), one in a subfolder, and a file that is not a bag."""
    root = tmp_path_factory.mktemp('bags')
    (root / 'sub').mkdir()
    for args in (['--duration', '6', '--seed', '1', '--out', str(root / 'alpha.mcap')],
                 ['--duration', '4.5', '--seed', '2', '--wind', 'strong',
                  '--out', str(root / 'sub' / 'bravo.mcap')]):
        assert cli.main(['simulate'] + args) == 0
    (root / 'junk.mcap').write_bytes(b'not a bag at all')
    return root


@pytest.fixture(scope='module')
def cluster():
    with DaskEngine(workers=2) as engine:
        yield engine


def run(inputs, out_dir, settings, engine, **kwargs):
    lines = []
    runs = Campaign(inputs, out_dir, settings, engine, log=lines.append, progress=False,
                    **kwargs).run()
    return {r.name: r for r in runs}, lines


@pytest.fixture(scope='module')
def serial_de(bags, tmp_path_factory):
    out = tmp_path_factory.mktemp('serial_de')
    runs, _ = run([bags / 'alpha.mcap', bags / 'sub'], out, DE, SerialEngine())
    return out


def test_the_cluster_has_two_local_workers_with_one_kernel_thread_each(cluster):
    import numba
    workers = cluster.client.nthreads()
    assert len(workers) == 2 and set(workers.values()) == {1}
    assert all(address.startswith('tcp://127.0.0.1:') for address in workers)
    assert set(cluster.client.run(numba.get_num_threads).values()) == {1}


def test_serial_campaign_writes_what_identify_out_writes(bags, serial_de, tmp_path):
    one = tmp_path / 'one.csv'
    assert cli.main(['identify', str(bags / 'alpha.mcap'), '--out', str(one), '--algorithm',
                     'de', '--seed', '3', '--population', '10', '--iterations', '5',
                     '--no-progress']) == 0
    assert numbers(serial_de / 'alpha.csv') == numbers(one)
    assert len(numbers(one)) == 4


def test_two_dask_workers_give_the_serial_numbers_bit_for_bit(bags, serial_de, cluster,
                                                              tmp_path):
    runs, _ = run([bags / 'alpha.mcap', bags / 'sub'], tmp_path, DE, cluster)
    assert {name: r.status for name, r in runs.items()} == {'alpha': IDENTIFIED,
                                                            'bravo': IDENTIFIED}
    for name, n in (('alpha', 4), ('bravo', 3)):
        assert len(numbers(tmp_path / f'{name}.csv')) == n
        assert numbers(tmp_path / f'{name}.csv') == numbers(serial_de / f'{name}.csv')
    rows = summary(tmp_path)
    assert rows['alpha']['windows'] == '4' and rows['alpha']['failures'] == '0'
    assert float(rows['bravo']['median_fitness']) > 0
    assert rows['bravo']['median_abs_relerr_a11'] != ''     # the bag carries the truth
    # a quantity no window determines (the a-priori split of a sum) has no relative error
    for name in ('a12', 'a13', 'a21', 'a22'):
        assert rows['bravo'][f'median_abs_relerr_{name}'] == '', name
    assert float(rows['bravo']['median_abs_relerr_a12+a21']) > 0


def test_lfpio_on_two_workers_equals_lfpio_in_process(bags, cluster, tmp_path):
    run([bags / 'alpha.mcap'], tmp_path / 'serial', LFPIO, SerialEngine())
    run([bags / 'alpha.mcap'], tmp_path / 'dask', LFPIO, cluster)
    serial = numbers(tmp_path / 'serial' / 'alpha.csv')
    assert len(serial) == 2 and serial[0]['algorithm'] == 'lfpio'
    assert numbers(tmp_path / 'dask' / 'alpha.csv') == serial


def test_scheduler_joins_an_existing_cluster_with_the_same_numbers(
        bags, serial_de, cluster, tmp_path, capsys):
    code = cli.main(['identify', str(bags / 'alpha.mcap'), '--out-dir', str(tmp_path),
                     '--scheduler', cluster.scheduler, '--algorithm', 'de', '--population',
                     '10', '--iterations', '5', '--seed', '3', '--no-progress'])
    assert code == 0
    assert f'the cluster at {cluster.scheduler}, 2 workers' in capsys.readouterr().err
    assert numbers(tmp_path / 'alpha.csv') == numbers(serial_de / 'alpha.csv')


def test_a_bad_bag_among_good_ones_is_reported_and_the_others_go_on(bags, cluster, tmp_path,
                                                                    capsys):
    out = tmp_path / 'out'
    code = cli.main(['identify', str(bags), str(tmp_path / 'missing.mcap'), '--out-dir',
                     str(out), '--engine', 'dask', '--workers', '1', '--algorithm', 'de',
                     '--population', '10', '--iterations', '5', '--seed', '3',
                     '--no-progress'])
    assert code == 1
    err = capsys.readouterr().err
    assert 'junk: cannot be read, skipped' in err and 'not an MCAP file' in err
    assert 'missing.mcap: no such file or folder' in err
    rows = summary(out)
    assert rows['junk']['status'] == UNREADABLE and 'not an MCAP file' in rows['junk']['error']
    assert rows['missing.mcap']['status'] == UNREADABLE
    assert rows['alpha']['status'] == rows['bravo']['status'] == IDENTIFIED
    assert sorted(p.name for p in out.glob('*.csv')) == ['alpha.csv', 'bravo.csv',
                                                         'campaign.csv']


def test_a_rerun_skips_the_bags_done_with_the_same_settings(bags, serial_de, tmp_path):
    inputs = [bags / 'alpha.mcap', bags / 'sub']
    run(inputs, tmp_path, DE, SerialEngine())
    before = {name: (tmp_path / f'{name}.csv').stat().st_mtime_ns for name in ('alpha', 'bravo')}
    runs, lines = run(inputs, tmp_path, DE, SerialEngine())
    assert {r.status for r in runs.values()} == {RESUMED}
    assert sum('skipped' in line and 'same settings' in line for line in lines) == 2
    assert before == {name: (tmp_path / f'{name}.csv').stat().st_mtime_ns
                      for name in ('alpha', 'bravo')}
    rows = summary(tmp_path)
    assert rows['alpha']['status'] == RESUMED and rows['alpha']['windows'] == '4'
    # other settings, or a CSV that is not the one written: identified again
    runs, _ = run(inputs, tmp_path, CampaignSettings(**{**DE.__dict__, 'seed': 5}),
                  SerialEngine())
    assert {r.status for r in runs.values()} == {IDENTIFIED}
    assert numbers(tmp_path / 'alpha.csv') != numbers(serial_de / 'alpha.csv')
    with open(tmp_path / 'bravo.csv', 'a') as f:
        f.write('\n')
    runs, _ = run(inputs, tmp_path, CampaignSettings(**{**DE.__dict__, 'seed': 5}),
                  SerialEngine())
    assert runs['alpha'].status == RESUMED and runs['bravo'].status == IDENTIFIED


def test_a_worker_killed_mid_campaign_loses_nothing_and_counts_nothing_twice(
        bags, serial_de, tmp_path):
    killed = {}

    with DaskEngine(workers=2) as engine:
        def kill_a_busy_worker(outcome):
            if killed:
                return
            processing = engine.client.processing()
            busy = [address for address, keys in processing.items() if keys]
            if not busy:
                return
            pids = engine.worker_pids()
            killed.update(address=busy[0], keys=set(processing[busy[0]]))
            os.kill(pids[busy[0]], signal.SIGKILL)

        runs, lines = run([bags / 'alpha.mcap', bags / 'sub'], tmp_path, DE, engine,
                          on_outcome=kill_a_busy_worker)
        deadline = time.monotonic() + 60
        while len(engine.client.nthreads()) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)     # the nanny restarts the killed worker
        assert killed['address'] not in engine.client.nthreads()
    assert killed['keys'], 'the killed worker had windows to run'
    assert {r.status for r in runs.values()} == {IDENTIFIED}
    for name in ('alpha', 'bravo'):
        rows = numbers(tmp_path / f'{name}.csv')
        assert [int(r['window']) for r in rows] == list(range(len(rows)))
        assert rows == numbers(serial_de / f'{name}.csv')
    assert sum(int(r['windows']) for r in summary(tmp_path).values()) == 7


# --- the engine alone: a task that kills its own worker the first time it runs ---------------

def kill_own_worker_once(task):
    """Kill this worker process the first time the task with ``task['die']`` runs."""
    marker, value = task
    if value == 'die' and not os.path.exists(marker):
        open(marker, 'w').close()
        os.kill(os.getpid(), signal.SIGKILL)
    return value


def test_a_task_whose_worker_dies_reruns_and_comes_back_once(tmp_path):
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    marker = str(tmp_path / 'died')
    tasks = [(marker, 'die' if k == 1 else k) for k in range(6)]
    try:
        with DaskEngine(workers=2) as engine:
            outcomes = list(engine.map(kill_own_worker_once, tasks))
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert os.path.exists(marker)
    assert sorted(o.index for o in outcomes) == list(range(6))
    assert all(o.error is None for o in outcomes)
    assert {o.index: o.value for o in outcomes} == {k: t[1] for k, t in enumerate(tasks)}


def test_a_task_that_raises_is_one_outcome_with_an_error_on_both_engines(cluster):
    for engine in (SerialEngine(), cluster):
        outcomes = sorted(engine.map(int, ['1', 'x', '3']), key=lambda o: o.index)
        assert [o.value for o in outcomes] == [1, None, 3]
        assert outcomes[1].error.startswith('ValueError: invalid literal')


# --- finding and naming bags ------------------------------------------------------------------

def test_folders_are_searched_and_a_rosbag2_folder_is_one_bag(tmp_path):
    rosbag = tmp_path / 'day1' / 'rosbag2_flight'
    rosbag.mkdir(parents=True)
    (rosbag / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n')
    (rosbag / 'rosbag2_flight_0.mcap').write_bytes(b'')
    (tmp_path / 'day1' / 'flight.mcap').write_bytes(b'')
    (tmp_path / 'day2').mkdir()
    (tmp_path / 'day2' / 'flight.mcap').write_bytes(b'')
    (tmp_path / 'day2' / 'notes.txt').write_text('not a bag')
    (tmp_path / 'empty').mkdir()
    bags, problems = discover_bags([tmp_path, tmp_path / 'day2' / 'flight.mcap',
                                    tmp_path / 'empty'])
    assert bags == [tmp_path / 'day1' / 'flight.mcap', rosbag, tmp_path / 'day2' / 'flight.mcap']
    assert [p for p, _ in problems] == [tmp_path / 'empty']
    names = bag_names(bags)
    assert [names[b] for b in bags] == ['day1-flight', 'rosbag2_flight', 'day2-flight']
    assert bag_names([tmp_path / 'campaign.mcap'])[tmp_path / 'campaign.mcap'] \
        == f'{tmp_path.name}-campaign'


def test_identify_without_out_dir_takes_one_bag_and_no_engine_options(bags, capsys):
    assert cli.main(['identify', str(bags / 'alpha.mcap'), str(bags / 'junk.mcap')]) == 2
    assert 'several bags need --out-dir' in capsys.readouterr().err
    assert cli.main(['identify', str(bags / 'alpha.mcap'), '--engine', 'dask']) == 2
    assert '--engine: only with --out-dir' in capsys.readouterr().err


def test_an_interrupted_campaign_keeps_the_complete_bags_and_a_rerun_finishes(
        bags, serial_de, tmp_path):
    inputs = [bags / 'alpha.mcap', bags / 'sub']
    seen = []

    def interrupt_in_the_second_bag(outcome):
        seen.append(outcome)
        if len(seen) == 6:      # alpha's 4 windows, then 2 of bravo's 3
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run(inputs, tmp_path, DE, SerialEngine(), on_outcome=interrupt_in_the_second_bag)
    assert sorted(p.name for p in tmp_path.glob('*.csv')) == ['alpha.csv', 'campaign.csv']
    assert list(summary(tmp_path)) == ['alpha']
    runs, _ = run(inputs, tmp_path, DE, SerialEngine())
    assert runs['alpha'].status == RESUMED and runs['bravo'].status == IDENTIFIED
    assert numbers(tmp_path / 'bravo.csv') == numbers(serial_de / 'bravo.csv')


def test_the_default_engine_follows_the_campaign_size(bags, tmp_path, capsys):
    from reentry_id_ros.campaign.engine import default_engine, LOCAL_CLUSTER_FROM_WINDOWS
    from reentry_id_ros.campaign.runner import campaign_windows
    from strict_reader import decode_bag
    # the windows counted from the summaries = the states rosbags decodes, cut into windows
    good = [bags / 'alpha.mcap', bags / 'sub' / 'bravo.mcap']
    states = [sum(1 for topic, _, _ in decode_bag(bag) if topic == '/reentry/states')
              for bag in good]
    assert campaign_windows(good, DE) == sum(n // 50 for n in states) == 7
    # a file that is not a bag has no summary: not counted, so the cluster
    assert campaign_windows([bags], DE) is None
    assert default_engine(LOCAL_CLUSTER_FROM_WINDOWS - 1)[0] == 'serial'
    assert default_engine(LOCAL_CLUSTER_FROM_WINDOWS)[0] == 'dask'
    assert default_engine(None)[0] == 'dask'
    code = cli.main(['identify', *map(str, good), '--out-dir', str(tmp_path), '--algorithm',
                     'de', '--population', '10', '--iterations', '5', '--seed', '3',
                     '--no-progress'])
    assert code == 0
    assert 'serial engine (in-process) (default: 7 windows, fewer than the 40' \
        in capsys.readouterr().err


def test_a_local_cluster_leaves_the_callers_environment_as_it_was(monkeypatch):
    """The nanny's one-thread environment reaches the workers, not the caller's later children."""
    monkeypatch.delenv('OPENBLAS_NUM_THREADS', raising=False)
    monkeypatch.setenv('OMP_NUM_THREADS', '3')
    with DaskEngine(workers=1) as engine:
        seen = [o.value for o in engine.map(
            lambda key: __import__('os').environ.get(key), ['OPENBLAS_NUM_THREADS'])]
        assert 'OPENBLAS_NUM_THREADS' not in os.environ
    assert seen == ['1']
    assert 'OPENBLAS_NUM_THREADS' not in os.environ and os.environ['OMP_NUM_THREADS'] == '3'
