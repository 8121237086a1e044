"""Fixtures for the node tests: real processes over DDS, localhost only, a fresh domain each.

Every node process gets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, RMW_IMPLEMENTATION=
rmw_fastrtps_cpp, AMENT_PREFIX_PATH = the venv, and a ROS_DOMAIN_ID reserved through
``domain_coordinator`` for the test (module) that uses it -- never the caller's shell settings.
"""
import contextlib
import os
import time
from pathlib import Path

import pytest

from reentry_id_ros.nodes.processes import NodeProcess

ROOT = Path(__file__).resolve().parents[1]
NODES = ('simulator', 'recorder', 'identifier', 'player', 'estimate_listener', 'controller')
#: Domains this suite takes (the demo and other runs take 1..100 by default).
DOMAIN_RANGE = (101, 200)
#: Deadline for a node to finish its work (a flight, a replay, its windows): a guard against a
#: hang, not a speed check; generous because the suite must pass with the cores busy.
WORK_DEADLINE_S = 300


def pytest_configure(config):
    for marker, text in (('linter', 'code style checks'), ('flake8', 'ament_flake8'),
                         ('pep257', 'ament_pep257'), ('ros', 'starts ROS 2 node processes'),
                         ('soak', 'starts and stops nodes many times on busy cores')):
        config.addinivalue_line('markers', f'{marker}: {text}')


class _DomainSelector:
    """Domain ids in DOMAIN_RANGE, starting at a place that differs between processes."""

    def __init__(self):
        low, high = DOMAIN_RANGE
        self._size = high - low + 1
        self._next = os.getpid() % self._size

    def __call__(self):
        value = DOMAIN_RANGE[0] + self._next % self._size
        self._next += 1
        return value


@contextlib.contextmanager
def ros_domain():
    """Reserve a ROS_DOMAIN_ID and yield (domain, environment for node processes)."""
    import domain_coordinator
    from reentry_id_ros.nodes.processes import ros_environment
    with domain_coordinator.domain_id(selector=_DomainSelector()) as domain:
        result = (domain, ros_environment(domain))
        # domain_coordinator retries its body on OSError; keep test errors out of it.
        try:
            yield result
        except OSError as exc:
            raise RuntimeError(f'OSError in a ROS test: {exc}') from exc


class Launcher:
    """Start node processes on one domain; stops whatever is left at teardown."""

    def __init__(self, domain, env, work_dir):
        self.domain = domain
        self.env = env
        self.work_dir = Path(work_dir)
        self.processes = []

    def start(self, node, extra_args=(), params_file=None, **params):
        """Start ``node`` with ``params`` (written to a parameter file) or ``params_file``."""
        process = NodeProcess(node, params, self.env, self.work_dir, extra_args,
                              params_file=params_file)
        self.processes.append(process)
        return process

    def stop_all(self):
        for process in self.processes:
            process.stop()


@pytest.fixture
def launcher(tmp_path):
    """Start nodes on a domain of this test's own."""
    with ros_domain() as (domain, env):
        launch = Launcher(domain, env, tmp_path)
        try:
            yield launch
        finally:
            launch.stop_all()


@pytest.fixture(scope='module')
def module_launcher(tmp_path_factory):
    """Start nodes on a domain of this module's own."""
    with ros_domain() as (domain, env):
        launch = Launcher(domain, env, tmp_path_factory.mktemp('nodes'))
        try:
            yield launch
        finally:
            launch.stop_all()


@pytest.fixture
def ros_context(launcher, monkeypatch):
    """Return an rclpy Context of this test process on the launcher's domain."""
    import rclpy
    from rclpy.context import Context
    for key in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'RMW_IMPLEMENTATION', 'AMENT_PREFIX_PATH'):
        monkeypatch.setenv(key, launcher.env[key])
    monkeypatch.delenv('ROS_LOCALHOST_ONLY', raising=False)
    monkeypatch.setenv('ROS_DOMAIN_ID', str(launcher.domain))
    context = Context()
    rclpy.init(context=context, domain_id=launcher.domain)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@contextlib.contextmanager
def telemetry_source(context, name='telemetry_source', fused=None):
    """Yield (node, publishers, statuses, estimates) of a test node feeding the identifier.

    ``publishers`` maps the states, controls and IMU topics to their publishers (contract QoS);
    the identifier's status and estimates are appended to the two lists while the node is
    spun, its fused estimates to ``fused`` (a list) if given.  Returns once the identifier
    has subscribed to the three topics; destroys the node.
    """
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from reentry_id_ros.io import messages as m
    node = rclpy.create_node(name, context=context)
    statuses, estimates = [], []
    try:
        publishers = {topic: node.create_publisher(m.TOPIC_CLASSES[topic], topic,
                                                   m.qos_profile(topic))
                      for topic in (m.STATES_TOPIC, m.CONTROLS_TOPIC, m.IMU_TOPIC)}
        if fused is not None:
            node.create_subscription(JointState, m.FUSED_PARAMETERS_TOPIC, fused.append,
                                     m.qos_profile(m.FUSED_PARAMETERS_TOPIC))
        node.create_subscription(DiagnosticArray, m.STATUS_TOPIC, statuses.append,
                                 m.qos_profile(m.STATUS_TOPIC))
        node.create_subscription(JointState, m.ESTIMATED_PARAMETERS_TOPIC, estimates.append,
                                 m.qos_profile(m.ESTIMATED_PARAMETERS_TOPIC))
        assert spin_until(node, lambda: all(p.get_subscription_count() for p in
                                            publishers.values()), 30)
        yield node, publishers, statuses, estimates
    finally:
        node.destroy_node()


def spin_until(node, condition, timeout):
    """Spin ``node`` until ``condition()`` is true; return whether it became true."""
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            if condition():
                return True
            executor.spin_once(timeout_sec=0.05)
        return condition()
    finally:
        executor.remove_node(node)
        executor.shutdown(timeout_sec=0.0)
