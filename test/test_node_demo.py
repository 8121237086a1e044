"""``reentry-id demo`` end to end, shortened (two windows, a small optimiser), as README runs it.

The demo runs from a copy of the repository's tracked files (what a fresh clone holds) with the
default ``--output-dir``, on the caller's ROS_DOMAIN_ID (reserved for the test here).
"""
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT, ros_domain
from strict_reader import decode_bag, metadata_of

pytestmark = pytest.mark.ros
REENTRY_ID = Path(sys.executable).with_name('reentry-id')


def fresh_clone(target):
    """Copy the repository's tracked files into ``target``; return it."""
    files = subprocess.run(['git', 'ls-files', '-z'], cwd=ROOT, capture_output=True,
                           check=True).stdout.decode().split('\0')
    for name in filter(None, files):
        source = ROOT / name
        if source.is_file():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target / name)
    return target


def test_demo_runs_from_the_repository_root_with_default_arguments(tmp_path):
    clone = fresh_clone(tmp_path / 'clone')
    with ros_domain() as (domain, env):
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        result = subprocess.run(
            [str(REENTRY_ID), 'demo', '--windows', '2', '--population', '10', '--iterations',
             '5', '--rate', '20', '--wind', 'none', '--timeout', '400'],
            capture_output=True, text=True, timeout=460, cwd=clone, env=env)
    assert result.returncode == 0, result.stdout + result.stderr
    out = result.stdout
    head = out.splitlines()[:3]
    assert f'ROS_DOMAIN_ID {domain} (from ROS_DOMAIN_ID)' in head[0]
    assert head[1].startswith(f'attach: ROS_DOMAIN_ID={domain} '
                              'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ros2 topic echo '
                              '/reentry/estimated_parameters')
    # and the command that works on this install (no ros2 CLI): the venv's listener
    assert f'ROS_DOMAIN_ID={domain} ' in head[2] and 'estimate_listener --ros-args' in head[2]
    bags = [p for p in (clone / 'bags').glob('demo_*') if not p.name.endswith('_logs')]
    assert len(bags) == 1
    bag = bags[0]
    assert sorted(p.name for p in bag.iterdir()) == [f'{bag.name}_0.mcap', 'estimates.png',
                                                     'metadata.yaml']
    assert (bag / 'estimates.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert f'figure of every identifiable quantity over the windows: {bag}' in out
    assert 'fitness: for the default pipeline, the stabilised output-error fitness' in out
    assert f'estimates read back from {bag}' in out
    rows = re.findall(r'^\s+(\d+)\s+(\d+\.\d\d)\s+\S+\s+(\d+)', out, flags=re.MULTILINE)
    assert [(int(w), float(t)) for w, t, _ in rows] == [(0, 1.47), (1, 2.97)]
    assert 'bag holds every published sample: yes' in out
    assert 'everything shut down cleanly' in out
    logs = list((clone / 'bags').glob('demo_*_logs/*.log'))
    assert sorted(p.stem for p in logs) == ['identifier', 'recorder', 'simulator']
    strict = decode_bag(bag)
    assert len(strict) == metadata_of(bag)['message_count']
    assert sum(1 for topic, _, _ in strict if topic == '/reentry/estimated_parameters') == 2


def _children(pid):
    return [int(c) for c in Path(f'/proc/{pid}/task/{pid}/children').read_text().split()]


def _alive(pid):
    try:
        return Path(f'/proc/{pid}/stat').read_text().split()[2] != 'Z'
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='prctl(PR_SET_PDEATHSIG)')
def test_a_demo_killed_outright_leaves_no_node_running_and_its_bag_readable(tmp_path):
    # SIGKILL gives the demo no chance to stop its nodes: each node gets SIGTERM from the
    # kernel when its supervisor dies, and the recorder closes its bag as on Ctrl-C
    with ros_domain() as (domain, env):
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        demo = subprocess.Popen(
            [str(REENTRY_ID), 'demo', '--windows', '40', '--rate', '1', '--wind', 'none',
             '--algorithm', 'equation_error', '--output-dir', str(tmp_path), '--name', 'cut'],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        try:
            recorder_log = tmp_path / 'cut_logs' / 'recorder.log'
            identifier_log = tmp_path / 'cut_logs' / 'identifier.log'
            deadline = time.monotonic() + 240
            while not (identifier_log.is_file() and ']: window 0 ' in identifier_log.read_text()):
                assert demo.poll() is None and time.monotonic() < deadline
                time.sleep(0.2)
            nodes = _children(demo.pid)
            assert len(nodes) == 3
        finally:
            demo.send_signal(signal.SIGKILL)
            demo.wait(30)
        deadline = time.monotonic() + 60
        while any(_alive(pid) for pid in nodes) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not any(_alive(pid) for pid in nodes), recorder_log.read_text()
    assert re.search(r'recorded (\d+) of \1 received messages \(all written\)',
                     recorder_log.read_text()), recorder_log.read_text()
    strict = decode_bag(tmp_path / 'cut')
    assert len(strict) == metadata_of(tmp_path / 'cut')['message_count']
    assert sum(1 for topic, _, _ in strict if topic == '/reentry/states') >= 50


def test_demo_refuses_a_domain_id_that_is_not_one(tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID='nope')
    result = subprocess.run([str(REENTRY_ID), 'demo', '--output-dir', str(tmp_path / 'b')],
                            capture_output=True, text=True, timeout=60, env=env)
    assert result.returncode == 2
    assert "ROS_DOMAIN_ID='nope' is not a domain id" in result.stderr
    assert not list((tmp_path / 'b').iterdir())


@pytest.mark.parametrize('caller', [{'ROS_DOMAIN_ID': '42'}, {}], ids=['set', 'unset'])
def test_the_makefile_passes_the_callers_domain_through(caller):
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}
    env.update(caller, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET')
    show = 'show-env: ; @echo "domain=$$ROS_DOMAIN_ID range=$$ROS_AUTOMATIC_DISCOVERY_RANGE"'
    result = subprocess.run(['make', '-s', '-C', str(ROOT), '--eval', show, 'show-env'],
                            capture_output=True, text=True, timeout=60, env=env)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == f'domain={caller.get("ROS_DOMAIN_ID", "")} range=LOCALHOST'


def test_the_closed_loop_demo_flies_with_the_controller_and_draws_the_loop(tmp_path):
    with ros_domain() as (domain, env):
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        result = subprocess.run(
            [str(REENTRY_ID), 'demo', '--closed-loop', '--windows', '2', '--rate', '2',
             '--vehicle', str(ROOT / 'config' / 'vehicles' / 'damaged_elevon.yaml'),
             '--timeout', '300'],
            capture_output=True, text=True, timeout=360, cwd=tmp_path, env=env)
    assert result.returncode == 0, result.stdout + result.stderr
    out = result.stdout
    bag = next(p for p in (tmp_path / 'bags').glob('demo_*') if not p.name.endswith('_logs'))
    assert (bag / 'closed_loop.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert f'figure of the closed loop (alpha, bank, surfaces, gains): {bag}' in out
    assert 'closed loop: the controller changed its gains' in out
    # 101 samples: sample 0 flown by the augmentation, every other one by a command
    assert 'simulator, external control: commands_applied 100, commands_held 0' in out
    assert 'bag holds every published sample: yes' in out
    counts = metadata_of(bag)['topics_with_message_count']
    recorded = {c['topic_metadata']['name']: c['message_count'] for c in counts}
    assert recorded['/reentry/surface_commands'] == 101
    assert recorded['/reentry/controller/gains'] >= 1
