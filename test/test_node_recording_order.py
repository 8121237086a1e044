"""The README's order (recorder, identifier, simulator; config/*.yaml) records from t = 0.

The simulator starts once one node listens (``wait_for_subscribers: 1``); the recorder,
started first, must still have every sample from the first one, whatever the order in which
discovery completes on each side (docs/nodes.md, simulator, "Start").
"""
import pytest

from conftest import ROOT, ros_domain, WORK_DEADLINE_S
from reentry_id_ros.io import messages as m
from reentry_id_ros.io.bag import BagReader
from reentry_id_ros.nodes.processes import NodeProcess

pytestmark = pytest.mark.ros

RUNS = 5
DURATION = 3.0          # s of flight at the config's real time (rate 1.0)
SAMPLES = int(round(DURATION / 0.03)) + 1
TELEMETRY = (m.STATES_TOPIC, m.CONTROLS_TOPIC, m.WIND_TOPIC, m.IMU_TOPIC)


def start_in_readme_order(env, work_dir):
    """Start recorder, identifier and simulator with their config files; return the three."""
    config = ROOT / 'config'
    recorder = NodeProcess('recorder', None, env, work_dir,
                           params_file=config / 'recorder.yaml',
                           extra_args=['-p', 'output_dir:=.', '-p', 'bag_name:=flight'])
    recorder.wait_for_log('recording ', 60)
    identifier = NodeProcess('identifier', None, env, work_dir,
                             params_file=config / 'identifier.yaml',
                             extra_args=['-p', 'warm_up:=false'])
    identifier.wait_for_log('identifying windows', 120)
    simulator = NodeProcess('simulator', None, env, work_dir,
                            params_file=config / 'simulator.yaml',
                            extra_args=['-p', f'duration:={DURATION}'])
    return recorder, identifier, simulator


def test_the_readme_order_records_every_sample_from_the_first(tmp_path):
    runs = []
    try:
        for run in range(RUNS):             # in parallel, each on a domain of its own
            work = tmp_path / f'run{run}'
            work.mkdir()
            domain = ros_domain()
            _, env = domain.__enter__()
            runs.append((domain, work, start_in_readme_order(env, work)))
        for domain, work, (recorder, identifier, simulator) in runs:
            assert simulator.wait(WORK_DEADLINE_S) == 0, simulator.log()
            assert recorder.stop() == 0, recorder.log()
            identifier.stop()
    finally:
        for domain, _, processes in runs:
            for process in processes:
                process.stop()
            domain.__exit__(None, None, None)
    missing = {}
    for run, (_, work, _) in enumerate(runs):
        stamps = {topic: [] for topic in TELEMETRY}
        for topic, _, log_ns, _ in BagReader(work / 'flight', raw=True, topics=TELEMETRY):
            stamps[topic].append(log_ns)
        for topic in TELEMETRY:
            if sorted(stamps[topic]) != [k * 30_000_000 for k in range(SAMPLES)]:
                missing[(run, topic)] = f'{len(stamps[topic])} of {SAMPLES}, first at ' \
                    f'{min(stamps[topic], default=-1) / 1e9:g} s'
    assert not missing, missing
