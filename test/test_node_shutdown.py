"""SIGINT / SIGTERM stop every node within 2 s, mid-optimisation too; bags stay readable.

A recorder killed with SIGKILL leaves a folder without metadata.yaml whose file has no summary;
``reentry-id recover`` makes it a complete bag that a strict reader (rosbags) opens.
"""
import signal
import subprocess
import sys
import time

import pytest

from reentry_id_ros.io import messages as m
from reentry_id_ros.io.bag import BagReader, read_flight
from strict_reader import decode_bag, metadata_of

pytestmark = pytest.mark.ros

SHUTDOWN_LIMIT_S = 2.0


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_stops_every_node_within_2_s_mid_optimisation(launcher, sig):
    recorder = launcher.start('recorder', output_dir=str(launcher.work_dir), bag_name='run',
                              flush_period=0.2)
    # 10^6 iterations: the optimisation of the first window cannot end before the signal.
    # The warm-up compiles (or loads) the kernels before 'identifying window 0' is logged, so
    # the signal comes in the optimiser's iterations.
    identifier = launcher.start('identifier', algorithm='lfpio', population=10,
                                iterations=1_000_000, warm_up=True)
    simulator = launcher.start('simulator', wind='none', duration=60.0, rate=1.0,
                               wait_for_subscribers=2, wait_for_wind_subscribers=1)
    identifier.wait_for_log(r'identifying window 0 ', timeout=60)
    time.sleep(0.5)
    nodes = (simulator, recorder, identifier)
    sent = time.monotonic()
    for node in nodes:
        node.send(sig)
    for node in nodes:
        status = node.wait(SHUTDOWN_LIMIT_S + 3)
        took = time.monotonic() - sent
        assert status == 0, node.log()
        assert took < SHUTDOWN_LIMIT_S, f'{node.node} took {took:.2f} s to stop'
        print(f'{sig.name}: {node.node} stopped in {took:.2f} s')
    assert 'stopped at shutdown' in identifier.log()
    assert 'stopped at shutdown' in simulator.log()
    bag = launcher.work_dir / 'run'
    reader = BagReader(bag, raw=True)
    n = sum(1 for _ in reader)
    assert reader.complete and reader.truncation is None and n > 0
    assert metadata_of(bag)['message_count'] == n == len(decode_bag(bag))
    flight, report = read_flight(bag)
    assert not report.truncated
    # At least the first window (50 samples) was flown before the signal.
    assert flight.n_samples >= 50
    # every recorded state pairs with its controls, but the last: rclpy's signal handler shuts
    # the context down from its own thread, and can do so between the publishes of a sample
    # (seen once in ~10 runs: 68 states, 67 controls)
    assert reader.message_counts[m.STATES_TOPIC] - flight.n_samples in (0, 1)


def test_recorder_killed_leaves_a_bag_readable_to_its_last_flush(launcher):
    recorder = launcher.start('recorder', output_dir=str(launcher.work_dir), bag_name='killed',
                              flush_period=0.2)
    simulator = launcher.start('simulator', wind='none', duration=60.0, rate=4.0,
                               wait_for_subscribers=1, wait_for_wind_subscribers=1)
    simulator.wait_for_log(r'flying from', timeout=60)
    time.sleep(2.5)
    recorder.send(signal.SIGKILL)
    assert recorder.wait(5) == -signal.SIGKILL
    bag = launcher.work_dir / 'killed'
    assert sorted(p.name for p in bag.iterdir()) == ['killed_0.mcap']     # no metadata.yaml
    # partial_chunk: as recover reads it (a kill mid-write may leave a chunk cut short)
    reader = BagReader(bag, raw=True, partial_chunk=True)
    kept = [(topic, log_ns, bytes(data)) for topic, _, log_ns, data in reader]
    stamps = [log_ns for topic, log_ns, _ in kept if topic == m.STATES_TOPIC]
    assert not reader.complete and reader.truncation is not None
    # Flushed every 0.2 s while 4x real time: well over one window's samples, none missing.
    assert len(stamps) >= 50
    assert stamps == [k * 30_000_000 for k in range(len(stamps))]
    # recover: a complete folder with metadata.yaml, every message read before in log-time
    # order, for a strict reader.
    fixed = launcher.work_dir / 'fixed'
    result = subprocess.run([sys.executable, '-m', 'reentry_id_ros.commands.cli', 'recover',
                             str(bag), '--out', str(fixed)], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert f'kept {len(kept)} messages' in result.stdout
    assert 'killed_0.mcap at byte' in result.stdout
    strict = decode_bag(fixed)
    assert len(strict) == len(kept) and metadata_of(fixed)['message_count'] == len(kept)
    assert [t for _, t, _ in strict] == sorted(t for _, t, _ in kept)
    after = BagReader(fixed, raw=True)
    assert sorted((t, ns, bytes(d)) for t, _, ns, d in after) == sorted(kept)
    assert after.complete and after.truncation is None
    # The dead recorder stays matched until its lease expires; the simulator, waiting for its
    # acknowledgements, still stops within 2 s.
    sent = time.monotonic()
    simulator.send(signal.SIGINT)
    assert simulator.wait(SHUTDOWN_LIMIT_S + 5) == 0
    assert time.monotonic() - sent < SHUTDOWN_LIMIT_S


def test_a_teardown_that_hangs_in_native_code_is_ended_by_the_watchdog():
    # A node process arms faulthandler's watchdog in destroy_node: a native call that never
    # returns (holding the GIL, as rclpy's and the DDS's calls do) cannot keep the process.
    code = ('import ctypes\n'
            'from reentry_id_ros.nodes import common\n'
            'common.TEARDOWN_WATCHDOG_S = 0.5\n'
            'common._as_process.append(True)\n'
            'common.watch_teardown()\n'
            'ctypes.PyDLL(None).sleep(30)\n')
    started = time.monotonic()
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 1
    assert time.monotonic() - started < 20          # the watchdog, not the 30 s sleep
    assert 'Timeout' in done.stderr and 'line 6' in done.stderr
