"""Node parameters: bad values are refused at start (one line, exit 2) and on set (a reason)."""
import math
import signal
from pathlib import Path

import numpy as np
import pytest
from rclpy.parameter import Parameter

from conftest import ROOT, spin_until
from reentry_id_ros.core.model.telemetry import Flight
from reentry_id_ros.io.bag import write_flight

pytestmark = pytest.mark.ros


def tiny_flight(path):
    n = 60
    write_flight(path, Flight(time=np.arange(n) * 0.03, states=np.ones((n, 10)),
                              inputs=np.zeros((n, 3)), truth_parameters=np.zeros(16)))
    return path


def startup_cases(work_dir):
    not_mcap = work_dir / 'not.mcap'
    not_mcap.write_text('these are not the bytes of an MCAP file\n')
    return [
        ('simulator', {'wind': 'gale'}, ['parameter wind', "'gale'", 'none, normal, strong']),
        ('simulator', {'rate': -1.0}, ['parameter rate', 'out of range']),
        ('simulator', {'rate': 5}, ['parameter rate', "expecting type 'DOUBLE'", '5.0']),
        ('simulator', {'excitation_amplitudes': [20.0, 1.0, 1.0]},
         ['parameter excitation_amplitudes', 'eq. (9)']),
        ('identifier', {'algorithm': 'gradient'}, ['parameter algorithm', 'lfpio, pio, de']),
        ('identifier', {'window_length': 1}, ['parameter window_length', 'out of range']),
        ('identifier', {'algorithm': 'scipy_de', 'population': 50, 'max_evaluations': 10},
         ['max_evaluations 10 is below the population 50']),
        ('recorder', {'output_dir': str(work_dir / 'missing')}, ['does not exist']),
        ('recorder', {'topics': ['/reentry/states', '/reentry/nope']},
         ['parameter topics', "unknown topic(s) ['/reentry/nope']"]),
        ('player', {'bag': str(work_dir / 'missing.mcap')}, ['missing.mcap: no such file']),
        ('player', {'bag': str(not_mcap)}, ['not.mcap: not an MCAP file']),
        ('estimate_listener', {'names': ['a12', 'a99']}, ["unknown name(s) ['a99']"]),
        ('estimate_listener', {'topic': '/reentry/states'},
         ['parameter topic', "'/reentry/states' is not one of"]),
    ]


def test_bad_values_stop_the_node_at_start_with_the_reason(launcher):
    cases = startup_cases(launcher.work_dir)
    processes = [(launcher.start(node, **params), node, expected)
                 for node, params, expected in cases]
    for process, node, expected in processes:
        status = process.wait(60)
        log = process.log()
        assert status == 2, log
        errors = [line for line in log.splitlines() if line.startswith(f'{node}: error: ')]
        assert len(errors) == 1, log
        for text in expected:
            assert text in errors[0], errors[0]


def set_parameter(client_node, target, name, value):
    """Set ``name`` on node ``target``; return the SetParametersResult."""
    from rclpy.parameter_client import AsyncParameterClient
    client = AsyncParameterClient(client_node, target)
    assert client.wait_for_services(timeout_sec=30.0), f'{target} has no parameter services'
    future = client.set_parameters([Parameter(name, value=value)])
    assert spin_until(client_node, future.done, 30.0)
    return future.result().results[0]


def get_parameter(client_node, target, name):
    from rclpy.parameter_client import AsyncParameterClient
    client = AsyncParameterClient(client_node, target)
    future = client.get_parameters([name])
    assert spin_until(client_node, future.done, 30.0)
    return future.result().values[0]


def test_bad_values_are_refused_on_set_with_the_reason(launcher, ros_context):
    import rclpy
    # The simulator waits for five subscribers for ever: it idles but answers requests.
    simulator = launcher.start('simulator', wait_for_subscribers=5, wait_timeout=0.0)
    identifier = launcher.start('identifier', warm_up=False)
    simulator.wait_for_log('waiting for subscribers')
    identifier.wait_for_log('identifying windows')
    node = rclpy.create_node('parameter_setter', context=ros_context)
    try:
        refused = [
            ('simulator', 'rate', -1.0, 'out of range'),
            ('simulator', 'rate', math.inf, 'out of range'),
            ('simulator', 'rate', 'fast', 'type'),
            ('simulator', 'wind', 'strong', 'read-only'),
            ('identifier', 'algorithm', 'gradient', "'gradient' is not one of lfpio"),
            ('identifier', 'population', 2, 'out of range'),
            ('identifier', 'window_length', 60, 'read-only'),
        ]
        for target, name, value, reason in refused:
            result = set_parameter(node, target, name, value)
            assert not result.successful, (target, name, value)
            assert reason in result.reason, (target, name, result.reason)
        assert set_parameter(node, 'simulator', 'rate', 5.0).successful
        assert get_parameter(node, 'simulator', 'rate').double_value == 5.0
        assert set_parameter(node, 'identifier', 'algorithm', 'scipy_de').successful
        result = set_parameter(node, 'identifier', 'max_evaluations', 10)
        assert not result.successful
        assert 'below the population 50' in result.reason
        assert set_parameter(node, 'identifier', 'max_evaluations', 500).successful
    finally:
        node.destroy_node()
    assert 'rate set to 5' in simulator.log() and 'rate set to -1' not in simulator.log()
    assert 'algorithm set to scipy_de' in identifier.log()
    assert 'max_evaluations set to 500' in identifier.log()
    assert 'max_evaluations set to 10 ' not in identifier.log()
    for process in (simulator, identifier):
        process.send(signal.SIGINT)
        assert process.wait(10) == 0, process.log()


def test_config_files_start_every_node(launcher):
    bag = tiny_flight(launcher.work_dir / 'tiny.mcap')
    expected = {'simulator': 'waiting for subscribers', 'recorder': 'recording ',
                'identifier': 'identifying windows', 'player': 'waiting for subscribers',
                'estimate_listener': 'listening on', 'controller': 'a-priori design'}
    processes = {}
    for node in expected:
        extra = ['--params-file', str(ROOT / 'config' / f'{node}.yaml')]
        if node == 'player':
            extra += ['-p', f'bag:={bag}']
        if node in ('simulator', 'player'):
            # The recorder and the identifier started here would be enough to begin with.
            extra += ['-p', 'wait_for_subscribers:=10']
        processes[node] = launcher.start(node, extra_args=extra)
    for node, process in processes.items():
        process.wait_for_log(expected[node], timeout=60)
    for node, process in processes.items():
        process.send(signal.SIGINT)
    for node, process in processes.items():
        assert process.wait(10) == 0, process.log()
    assert (launcher.work_dir / 'bags').is_dir()


@pytest.mark.parametrize('node', ['simulator', 'recorder', 'identifier', 'player',
                                  'estimate_listener', 'controller'])
def test_docs_and_config_files_list_every_parameter(node):
    import importlib
    import re
    import yaml
    module = importlib.import_module(f'reentry_id_ros.nodes.{node}')
    if hasattr(module, 'SPECS'):
        names = {spec.name for spec in module.SPECS}
    else:       # the listener example declares its parameters as rclpy's examples do
        source = Path(module.__file__).read_text()
        names = set(re.findall(r"declare_parameter\(\s*'(\w+)'", source))
        names |= set(re.findall(r"\('(\w+)', [\d.]+, '", source))    # a loop's (name, default)
        assert names
    docs = (ROOT / 'docs' / 'nodes.md').read_text()
    section = docs.split(f'\n## {node}\n', 1)[1].split('\n## ', 1)[0]
    missing = sorted(n for n in names if f'`{n}`' not in section)
    assert not missing, f'docs/nodes.md, section {node}, lacks {missing}'
    config = yaml.safe_load((ROOT / 'config' / f'{node}.yaml').read_text())
    given = set(config[node]['ros__parameters'])
    # use_sim_time is rclpy's own: true where ROS time follows /clock, false at its sources
    clock_source = node in ('simulator', 'player')
    assert config[node]['ros__parameters']['use_sim_time'] is not clock_source
    given.discard('use_sim_time')
    assert given <= names
    assert names - given <= {'bag'}, f'config/{node}.yaml lacks {sorted(names - given)}'
