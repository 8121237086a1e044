"""Soak: nodes started, working and stopped again and again on busy cores; every exit is clean.

27 node runs with two busy-loop processes on the machine's cores for the whole test: groups of
simulator, recorder and identifier on a domain each, four groups at a time. A group ends one of
three ways: the flight and the identification complete (the recorder then gets SIGINT), or
SIGINT, or SIGTERM reaches all three mid-flight, the identifier mid-optimisation. Every run must
exit with status 0 within its deadline: 2 s after a signal (docs/nodes.md), 10 s after a node's
work is done. Part of ``make test``; ``-m 'not soak'`` leaves it out.
"""
import contextlib
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from conftest import ros_domain
from reentry_id_ros.nodes.processes import NodeProcess

pytestmark = [pytest.mark.ros, pytest.mark.soak]

ENDINGS = ('complete', 'SIGINT', 'SIGTERM') * 3          # 9 groups x 3 nodes = 27 runs
AT_ONCE = 4
SIGNAL_DEADLINE_S = 2.0
DONE_DEADLINE_S = 10.0
#: What each node logs when its work is done (normal completion).
DONE_LINES = {'simulator': r'published \{', 'identifier': r'windows estimated, '}


@pytest.fixture(scope='module')
def busy_cores():
    """Two busy-loop processes (the machine has two cores) for the whole module."""
    loops = [subprocess.Popen([sys.executable, '-c', 'while True: pass'],
                              stdin=subprocess.DEVNULL) for _ in range(2)]
    try:
        yield
    finally:
        for loop in loops:
            loop.kill()
            loop.wait()


def start_group(env, work_dir, ending):
    """Start recorder, identifier and simulator; return them once the simulator flies."""
    recorder = NodeProcess('recorder', dict(output_dir=str(work_dir), bag_name='soak',
                                            flush_period=0.2), env, work_dir)
    complete = ending == 'complete'
    # Mid-optimisation for a signal: 10^6 iterations cannot end before it.
    identifier = NodeProcess('identifier', dict(
        algorithm='lfpio', population=10, iterations=3 if complete else 1_000_000,
        max_windows=2 if complete else 0, max_backlog=4), env, work_dir)
    recorder.wait_for_log('recording ', 120)
    identifier.wait_for_log(r'optimiser ready|warm-up failed', 180)
    simulator = NodeProcess('simulator', dict(
        wind='none', duration=3.0 if complete else 60.0, rate=0.0 if complete else 4.0,
        wait_for_subscribers=2, wait_for_wind_subscribers=1), env, work_dir)
    simulator.wait_for_log('flying from', 60)
    return {'simulator': simulator, 'recorder': recorder, 'identifier': identifier}


class Watch(threading.Thread):
    """Note when a node logs ``pattern`` (its work done) and when it exits (polled every 10 ms)."""

    def __init__(self, node, pattern):
        super().__init__(daemon=True)
        self.node, self.pattern = node, re.compile(pattern)
        self.line_at = self.exited_at = None
        self.start()

    def run(self):
        while self.node.popen.poll() is None:
            if self.line_at is None and self.pattern.search(self.node.log()):
                self.line_at = time.monotonic()
            time.sleep(0.01)
        self.exited_at = time.monotonic()
        if self.line_at is None and self.pattern.search(self.node.log()):
            self.line_at = self.exited_at


def exit_times(nodes, ending, watches):
    """Stop (or let finish) the nodes of a group; return {node: (status, s to exit)}."""
    result = {}
    if ending == 'complete':
        for name, watch in watches.items():
            watch.join(120)
            took = None if watch.line_at is None else watch.exited_at - watch.line_at
            result[name] = (nodes[name].popen.poll(), took)
        stopping = {'recorder': nodes['recorder']}
        sig = signal.SIGINT
    else:
        nodes['identifier'].wait_for_log(r'identifying window 0 ', 120)
        time.sleep(0.3)
        stopping, sig = nodes, getattr(signal, ending)
    sent = time.monotonic()
    for node in stopping.values():
        node.send(sig)
    for name, node in stopping.items():
        status = wait(node, SIGNAL_DEADLINE_S + 20)
        result[name] = (status, time.monotonic() - sent)
    return result


def wait(node, timeout):
    """Return the node's exit status (None if still running after ``timeout`` s)."""
    try:
        return node.popen.wait(timeout)
    except subprocess.TimeoutExpired:
        return None


def test_every_run_exits_cleanly_within_its_deadline(busy_cores, tmp_path):
    runs, failures = [], []
    for first in range(0, len(ENDINGS), AT_ONCE):
        with contextlib.ExitStack() as stack:
            groups = []
            for k, ending in enumerate(ENDINGS[first:first + AT_ONCE], start=first):
                _, env = stack.enter_context(ros_domain())
                work = tmp_path / f'group{k}'
                work.mkdir()
                nodes = start_group(env, work, ending)
                stack.callback(lambda nodes=nodes: [n.stop() for n in nodes.values()])
                watches = {name: Watch(nodes[name], DONE_LINES[name])
                           for name in DONE_LINES} if ending == 'complete' else {}
                groups.append((k, ending, nodes, watches))
            for k, ending, nodes, watches in groups:
                for name, (status, took) in exit_times(nodes, ending, watches).items():
                    deadline = DONE_DEADLINE_S if ending == 'complete' and name != 'recorder' \
                        else SIGNAL_DEADLINE_S
                    runs.append((ending, name, status, took))
                    log = nodes[name].log()
                    if status != 0 or took is None or took >= deadline or 'Traceback' in log:
                        failures.append(f'group {k} ({ending}) {name}: status {status} after '
                                        f'{took} s (deadline {deadline:g} s)\n' + log[-3000:])
    summary = {}
    for ending, name, _, took in runs:
        summary.setdefault((ending, name), []).append(took)
    print('\n'.join(f'{ending:>8} {name:>10}: exits after ' + ', '.join(
        '?' if t is None else f'{t:.2f}' for t in ts) + ' s'
        for (ending, name), ts in sorted(summary.items())))
    assert len(runs) == 3 * len(ENDINGS)        # every node of every group was watched
    assert not failures, '\n'.join(failures)
