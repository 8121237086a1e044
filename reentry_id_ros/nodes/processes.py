"""Node processes started by the demo, the load benchmark and the tests (no ROS import).

One node runs as ``python -m reentry_id_ros.nodes.<node> --ros-args ...`` in its own session
(a Ctrl-C in the terminal reaches only the supervisor, which stops each node with one SIGINT),
with its output in a log file.  On Linux a node also gets SIGTERM when its supervisor dies,
however it dies (a SIGKILL from a test's timeout included): no node outlives the demo.  SIGTERM
rather than SIGINT: the kernel may send the signal once per thread of the dying supervisor,
and a node's second SIGINT is a forced stop (nodes/common.py).

The caller passes the environment, which must carry the project's ROS settings
(:func:`ros_environment`: LOCALHOST discovery, its own domain).  The Fast DDS profile
environment every node applies at start (:func:`use_fastdds_profiles`) is here too.
"""
import ctypes
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import yaml


def ros_environment(domain_id, base=None, prefixes=()):
    """Return an environment for node processes: localhost-only DDS on ``domain_id``.

    Sets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, ROS_DOMAIN_ID, RMW_IMPLEMENTATION=
    rmw_fastrtps_cpp and AMENT_PREFIX_PATH = ``prefixes`` + this interpreter's prefix (the
    venv, which holds the message definitions), whatever ``base`` (default os.environ) says.
    """
    env = dict(os.environ if base is None else base)
    env.pop('ROS_LOCALHOST_ONLY', None)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(int(domain_id))
    env['RMW_IMPLEMENTATION'] = 'rmw_fastrtps_cpp'
    env['AMENT_PREFIX_PATH'] = os.pathsep.join([str(p) for p in prefixes] + [sys.prefix])
    env['PYTHONUNBUFFERED'] = '1'
    env.setdefault('OMP_WAIT_POLICY', 'PASSIVE')
    env['RCUTILS_COLORIZED_OUTPUT'] = '0'
    env.setdefault('RCUTILS_CONSOLE_OUTPUT_FORMAT', '[{severity}] [{name}]: {message}')
    return env


#: Fast DDS profile with a 20 ms writer heartbeat (see the file's comment).
FASTDDS_PROFILES = Path(__file__).parent / 'fastdds_profiles.xml'


def use_fastdds_profiles(environ=None):
    """Point Fast DDS at :data:`FASTDDS_PROFILES` unless a profiles file is already named.

    Reliable writers then get their acknowledgements within ~20 ms instead of at Fast DDS's
    default 3 s heartbeat, which is what makes ``wait_for_all_acked`` usable as flow control.
    Must run before ``rclpy.init`` (the profiles are read when the participant is created).
    """
    environ = os.environ if environ is None else environ
    if environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp') != 'rmw_fastrtps_cpp':
        return environ
    if not (environ.get('FASTRTPS_DEFAULT_PROFILES_FILE')
            or environ.get('FASTDDS_DEFAULT_PROFILES_FILE')) and FASTDDS_PROFILES.is_file():
        environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(FASTDDS_PROFILES)
    return environ


#: prctl option: the signal the calling process gets when its parent ends (linux/prctl.h).
_PR_SET_PDEATHSIG = 1


def _stop_with_parent(parent):
    """Return a ``preexec_fn``: SIGTERM to the child when ``parent`` ends (Linux; else None)."""
    if not sys.platform.startswith('linux'):
        return None

    def preexec():
        try:
            ctypes.CDLL(None).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
        except (OSError, AttributeError):
            return
        if os.getppid() != parent:       # the parent ended before the prctl
            os.kill(os.getpid(), signal.SIGTERM)
    return preexec


class NodeProcess:
    """A node process with its parameters (a dict or a YAML file) and its log in a file."""

    def __init__(self, node, params, env, work_dir, extra_args=(), params_file=None,
                 name=None):
        self.node = node
        self.name = name or node
        self.work_dir = Path(work_dir)
        stem = self.name if name else f'{node}_{time.monotonic_ns()}'
        self.command = [sys.executable, '-m', f'reentry_id_ros.nodes.{node}', '--ros-args']
        self.params_file = params_file
        if params:
            self.params_file = self.work_dir / f'{stem}.yaml'
            self.params_file.write_text(yaml.safe_dump({node: {'ros__parameters': params}}))
        if self.params_file is not None:
            self.command += ['--params-file', str(self.params_file)]
        self.command += list(extra_args)
        self.log_path = self.work_dir / f'{stem}.log'
        self._log = open(self.log_path, 'w')
        self._read_offset = 0
        self.started = time.monotonic()
        self.popen = subprocess.Popen(self.command, stdout=self._log, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL, env=env, cwd=self.work_dir,
                                      start_new_session=True,
                                      preexec_fn=_stop_with_parent(os.getpid()))

    def poll(self):
        """Return the exit status, or None while running."""
        return self.popen.poll()

    def log(self):
        """Return everything the process wrote so far."""
        return self.log_path.read_text()

    def new_lines(self):
        """Return the complete log lines written since the last call."""
        with open(self.log_path) as f:
            f.seek(self._read_offset)
            text = f.read()
        complete = text[:text.rfind('\n') + 1]
        self._read_offset += len(complete.encode())
        return complete.splitlines()

    def wait_for_log(self, pattern, timeout=30.0):
        """Wait until ``pattern`` (regex) appears in the log; return the match.

        AssertionError if the process exits or ``timeout`` s pass first.
        """
        deadline = time.monotonic() + timeout
        regex = re.compile(pattern)
        while True:
            match = regex.search(self.log())
            if match:
                return match
            if self.popen.poll() is not None:
                match = regex.search(self.log())
                if match:
                    return match
                raise AssertionError(f'{self.name} exited ({self.popen.returncode}) before '
                                     f'logging {pattern!r}:\n{self.log()}')
            if time.monotonic() > deadline:
                raise AssertionError(f'{self.name} did not log {pattern!r} within {timeout} s:'
                                     f'\n{self.log()}')
            time.sleep(0.05)

    def wait(self, timeout):
        """Wait for the exit; return the exit status (AssertionError on timeout)."""
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f'{self.name} still running after {timeout} s:\n'
                                 f'{self.log()}') from None

    def send(self, sig):
        """Send signal ``sig``."""
        self.popen.send_signal(sig)

    def stop(self, sig=signal.SIGINT, timeout=10.0):
        """Send ``sig``, then SIGKILL if it has not ended within ``timeout`` s; return status."""
        if self.popen.poll() is None:
            self.popen.send_signal(sig)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait()
        if not self._log.closed:
            self._log.close()
        return self.popen.returncode
