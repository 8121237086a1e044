"""The closed loop over DDS: simulator (control external), controller, recorder."""
import re
import signal
import time

import numpy as np
import pytest

from conftest import ROOT
from reentry_id_ros.core.control.closed_loop import fly_closed_loop
from reentry_id_ros.core.simulation.flight import SimulationConfig
from reentry_id_ros.io import messages as m
from reentry_id_ros.io.bag import read_flight

pytestmark = pytest.mark.ros

DAMAGED = str(ROOT / 'config' / 'vehicles' / 'damaged_elevon.yaml')
TOPICS = [m.STATES_TOPIC, m.CONTROLS_TOPIC, m.SURFACE_COMMANDS_TOPIC]


def fields_of(log, name):
    """Return the last value of ``name`` in the simulator's final status line."""
    return re.findall(rf"'{name}': '?([^,'}}]*)", log)


def test_the_closed_loop_over_dds_is_the_in_process_loop_bit_for_bit(launcher):
    recorder = launcher.start('recorder', output_dir=str(launcher.work_dir), bag_name='loop',
                              topics=TOPICS)
    controller = launcher.start('controller', adapt=False)
    simulator = launcher.start('simulator', wind='normal', seed=5, duration=4.0, rate=0.0,
                               control='external', wait_for_subscribers=1, publish_wind=False,
                               vehicle=DAMAGED)
    assert simulator.wait(120) == 0, simulator.log()
    assert recorder.stop() == 0, recorder.log()
    assert controller.stop() == 0, controller.log()
    flight, _ = read_flight(launcher.work_dir / 'loop')
    expected = fly_closed_loop(SimulationConfig(wind='normal', seed=5, duration=4.0,
                                                sensors='realistic',
                                                vehicle=DAMAGED),
                               'fixed')
    assert flight.n_samples == expected.flight.n_samples == 134
    np.testing.assert_array_equal(flight.states, expected.flight.states)
    np.testing.assert_array_equal(flight.inputs, expected.flight.inputs)
    assert 'surface commands late' not in simulator.log()


def test_bad_and_missing_commands_are_held_counted_and_the_augmentation_takes_over(
        launcher, ros_context):
    """A NaN and an out-of-range command are never applied; 5 samples unanswered: fallback."""
    import rclpy
    from sensor_msgs.msg import JointState
    from conftest import spin_until
    node = rclpy.create_node('fake_controller', context=ros_context)
    commands = node.create_publisher(JointState, m.SURFACE_COMMANDS_TOPIC,
                                     m.qos_profile(m.SURFACE_COMMANDS_TOPIC))
    answered = []

    def answer(msg):
        k = len(answered)
        answered.append(msg)
        t = m.stamp_to_time(msg.header.stamp)
        bad = {3: [float('nan'), 0.0, 0.0], 4: [50.0, 0.0, 0.0]}
        if k < 20:
            commands.publish(m.surface_commands_msg(t, bad.get(k, [-12.0, 0.0, 0.0])))
    node.create_subscription(JointState, m.STATES_TOPIC, answer, m.qos_profile(m.STATES_TOPIC))
    simulator = launcher.start('simulator', wind='none', duration=1.5, rate=0.0,
                               control='external', fallback_after=5, command_timeout=0.2,
                               publish_wind=False)
    try:
        assert spin_until(node, lambda: simulator.poll() is not None, 120), simulator.log()
    finally:
        node.destroy_node()
    log = simulator.log()
    assert simulator.poll() == 0, log
    # samples 0..19 answered, 3 and 4 badly (held); 20..24 unanswered: the fifth miss, at the
    # sample of t = 25 x 0.03 s, hands over to the augmentation
    assert 'the internal augmentation flies from t = 0.75 s on' in log
    assert 'commands_applied 18, commands_held 7' in log
    assert 'commands_rejected 2' in log and 'commands_rejected_non_finite 1' in log
    assert 'commands_rejected_out_of_range 1' in log


def test_a_simulator_on_external_control_without_a_controller_stops_with_the_reason(launcher):
    simulator = launcher.start('simulator', duration=1.0, rate=0.0, control='external',
                               wait_timeout=2.0)
    assert simulator.wait(60) == 1
    assert 'not enough subscribers after 2 s: /reentry/states has 0 of 1 (control external: ' \
        'the controller is one of them)' in simulator.log()


def test_the_controller_changes_its_gains_only_for_an_adequate_determined_estimate(
        launcher, ros_context):
    """Fused estimates and statuses fed to the node: flagged, undetermined, then a good one."""
    import rclpy
    from sensor_msgs.msg import JointState
    from conftest import spin_until
    from reentry_id_ros.core.estimation.a_priori import preset_model
    from reentry_id_ros.core.model.parameters import PARAMETER_NAMES
    from reentry_id_ros.core.simulation.trim import trim
    controller = launcher.start('controller')
    node = rclpy.create_node('feeder', context=ros_context)
    pubs = {topic: node.create_publisher(m.TOPIC_CLASSES[topic], topic, m.qos_profile(topic))
            for topic in (m.FUSED_PARAMETERS_TOPIC, m.STATUS_TOPIC)}
    states = node.create_publisher(JointState, m.STATES_TOPIC, m.qos_profile(m.STATES_TOPIC))
    controls = node.create_publisher(JointState, m.CONTROLS_TOPIC, m.qos_profile(m.CONTROLS_TOPIC))
    gains, commands = [], []
    node.create_subscription(JointState, m.CONTROLLER_GAINS_TOPIC, gains.append,
                             m.qos_profile(m.CONTROLLER_GAINS_TOPIC))
    node.create_subscription(JointState, m.SURFACE_COMMANDS_TOPIC, commands.append,
                             m.qos_profile(m.SURFACE_COMMANDS_TOPIC))
    try:
        assert spin_until(node, lambda: all(p.get_subscription_count() for p in pubs.values())
                          and states.get_subscription_count()
                          and controls.get_subscription_count() and gains, 30), controller.log()
        parameters = np.array(preset_model()[0])
        parameters[PARAMETER_NAMES.index('a52')] *= 0.5
        std = 0.05 * np.abs(parameters)
        undetermined = std.copy()
        undetermined[PARAMETER_NAMES.index('a42')] = np.inf
        sum_std = np.array([1e-4, 1e-3])
        windows = {49: (1.47, False, std), 99: (2.97, True, undetermined),
                   149: (4.47, True, std)}
        point = trim()
        for k in range(0, 201):     # in lockstep, as the simulator does
            controls.publish(m.controls_msg(k * 0.03, point.inputs))
            states.publish(m.states_msg(k * 0.03, point.state))
            assert spin_until(node, lambda: len(commands) == k + 1, 30), controller.log()
            if k in windows:        # its estimate, after the window's last sample
                end, adequate, errors = windows[k]
                pubs[m.FUSED_PARAMETERS_TOPIC].publish(m.parameters_msg(
                    end, parameters, fitness=1.0, std=errors, sum_std=sum_std))
                pubs[m.STATUS_TOPIC].publish(m.status_msg(
                    end, {'window_end': end, 'adequate': str(adequate)}))
                spin_until(node, lambda: False, 0.5)
        assert spin_until(node, lambda: len(gains) == 2, 30), controller.log()
    finally:
        node.destroy_node()
    log = controller.log()
    assert 'gains kept (estimate of the window ending at 1.470 s: window flagged inadequate)' \
        in log
    assert 'gains kept (estimate of the window ending at 2.970 s: not determined: a42)' in log
    assert 't = 5.970 s: gains changed (estimate of the window ending at 4.470 s)' in log
    assert m.stamp_to_time(gains[-1].header.stamp) == pytest.approx(5.97)


def test_a_controller_killed_mid_flight_hands_the_flight_to_the_augmentation(launcher):
    """SIGKILL to the controller: within fallback_after samples the simulator flies on its own."""
    controller = launcher.start('controller')
    simulator = launcher.start('simulator', wind='normal', duration=8.0, rate=1.0,
                               control='external', fallback_after=5, command_timeout=0.5,
                               publish_wind=False)
    simulator.wait_for_log('flying from', 60)
    controller.wait_for_log('a-priori design', 60)
    flying = time.monotonic()
    while time.monotonic() - flying < 2.0:      # 2 s of the loop at real time
        assert simulator.poll() is None, simulator.log()
        time.sleep(0.1)
    controller.send(signal.SIGKILL)
    assert simulator.wait(120) == 0, simulator.log()
    log = simulator.log()
    fallback = re.search(r'no good surface command for 5 samples: the internal augmentation '
                         r'flies from t = (\S+) s on', log)
    assert fallback, log
    assert 'commands_held 5' in log and 'commands_rejected 0' in log
    applied = int(re.search(r'commands_applied (\d+)', log).group(1))
    # every sample up to the kill answered, then exactly 5 held before the fallback
    assert applied + 5 == round(float(fallback.group(1)) / 0.03)


def test_a_controller_without_an_identifier_flies_its_a_priori_gains_and_says_so(launcher):
    controller = launcher.start('controller')
    simulator = launcher.start('simulator', wind='none', duration=2.0, rate=0.0,
                               control='external', publish_wind=False)
    assert simulator.wait(120) == 0, simulator.log()
    assert controller.stop() == 0
    assert 'no estimate came: flying the a-priori gains; 68 commands sent, 0 estimates ' \
        'received, 0 gain changes, 0 kept' in controller.log()
