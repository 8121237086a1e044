"""The identifier's default method (pipeline) over DDS: online == offline, fused, missing IMU."""
import pathlib

import numpy as np
import pytest

from conftest import spin_until, telemetry_source, WORK_DEADLINE_S
from reentry_id_ros.io import messages as m
from reentry_id_ros.core.estimation.identification import (EstimateFusion, identify_flight,
                                                           identify_window)
from reentry_id_ros.core.estimation.sensor_knowledge import FlightSensors, sensor_knowledge
from reentry_id_ros.core.simulation.flight import SimulationConfig, simulate_flight
from reentry_id_ros.core.windowing import window_seed
from reentry_id_ros.io.bag import BagReader, read_flight

pytestmark = pytest.mark.ros

SEED = 7
SAMPLE_BAG = pathlib.Path(__file__).resolve().parents[1] / 'bags' / 'sample_normal'


def publish_flight(publishers, flight, imu=True):
    for k in range(flight.n_samples):
        if imu:
            publishers[m.IMU_TOPIC].publish(m.imu_msg(flight.time[k], flight.imu[k]))
        publishers[m.STATES_TOPIC].publish(m.states_msg(flight.time[k], flight.states[k]))
        publishers[m.CONTROLS_TOPIC].publish(m.controls_msg(flight.time[k], flight.inputs[k]))


def test_pipeline_online_equals_offline_and_the_fused_estimate_is_published(
        launcher, ros_context):
    flight = simulate_flight(SimulationConfig(wind='normal', seed=SEED, duration=3.0,
                                              sensors='realistic'))
    identifier = launcher.start('identifier', seed=SEED, max_windows=2, warm_up=False)
    identifier.wait_for_log('identifying windows')
    fused = []
    with telemetry_source(ros_context, 'imu_source', fused=fused) as source:
        node, publishers, statuses, estimates = source
        publish_flight(publishers, flight)
        assert spin_until(node, lambda: len(estimates) == 2 and len(fused) == 2, 120), \
            identifier.log()
    assert identifier.wait(10) == 0
    # what the identifier knows: the covariances of the IMU messages (imu_msg without a noise
    # states none: unknown), the air data's lag from the windows so far
    known = FlightSensors(sensor_knowledge(m.read_imu_noise_std(
        m.imu_msg(flight.time[0], flight.imu[0]))))
    fusion = EstimateFusion()
    for w, (online, online_fused) in enumerate(zip(estimates, fused)):
        window = slice(50 * w, 50 * w + 50)
        # the IMU as the identifier received it (ft/s^2 -> m/s^2 -> ft/s^2)
        imu = np.array([m.read_imu(m.imu_msg(t, s))
                        for t, s in zip(flight.time[window], flight.imu[window])])
        offline = identify_window(flight.time[window], flight.states[window],
                                  flight.inputs[window], algorithm='pipeline', index=w,
                                  seed=window_seed(SEED, flight.time[50 * w]), imu=imu,
                                  sensors=known.for_window(flight.states[window],
                                                           flight.inputs[window], imu, 0.03))
        params, fitness, std = m.read_parameters(online)
        np.testing.assert_array_equal(params, offline.parameters)
        assert fitness == offline.fitness
        # standard errors go through LAPACK, which may round differently in another process
        np.testing.assert_allclose(m.read_sums(online)[1], offline.sum_standard_errors,
                                   rtol=1e-6)
        expected = fusion.update(offline, flight.time[window], flight.states[window],
                                 flight.inputs[window])
        params, fitness, std = m.read_parameters(online_fused)
        np.testing.assert_array_equal(params, expected.parameters)
        np.testing.assert_allclose(m.read_sums(online_fused)[1], expected.sum_standard_errors,
                                   rtol=1e-6)
        assert list(online_fused.name) == list(m.ESTIMATE_NAMES)
    assert m.status_fields(statuses[-1])['algorithm'] == 'pipeline'


def test_a_window_without_imu_is_a_counted_rejection_logged_once(launcher, ros_context):
    flight = simulate_flight(SimulationConfig(wind='none', seed=SEED, duration=3.0))
    identifier = launcher.start('identifier', seed=SEED, warm_up=False)
    identifier.wait_for_log('identifying windows')
    with telemetry_source(ros_context, 'bare_source') as source:
        node, publishers, statuses, estimates = source
        publish_flight(publishers, flight, imu=False)
        identifier.wait_for_log('window 1 ', timeout=60)
        spin_until(node, lambda: False, 2.5)   # window 1 waits IMU_WAIT_S, then is rejected
    identifier.stop()
    log = identifier.log()
    assert log.count('needs /reentry/imu') == 1, log
    assert '(missing_imu; further ones are counted, not logged)' in log
    assert "'missing_imu': 2" in log, log     # both windows, counted at shutdown
    assert not estimates and not statuses


def test_a_sample_bag_replayed_into_the_identifier_equals_offline(launcher):
    recorder = launcher.start('recorder', output_dir=str(launcher.work_dir), bag_name='replay',
                              topics=[m.ESTIMATED_PARAMETERS_TOPIC, m.FUSED_PARAMETERS_TOPIC])
    identifier = launcher.start('identifier', seed=1, max_windows=2, max_backlog=10,
                                wait_for_subscribers=1)
    player = launcher.start('player', bag=str(SAMPLE_BAG), rate=0.0, wait_for_subscribers=1,
                            wait_timeout=60.0)
    assert identifier.wait(WORK_DEADLINE_S) == 0, identifier.log()
    player.stop()
    assert recorder.stop() == 0, recorder.log()
    replayed = {}
    for topic, _, _, msg in BagReader(launcher.work_dir / 'replay'):
        replayed.setdefault(topic, []).append(m.read_parameters(msg))
    flight, _ = read_flight(SAMPLE_BAG)
    offline = identify_flight(flight, algorithm='pipeline', seed=1)
    assert len(replayed[m.ESTIMATED_PARAMETERS_TOPIC]) == 2
    for (params, fitness, _), estimate in zip(replayed[m.ESTIMATED_PARAMETERS_TOPIC], offline):
        np.testing.assert_array_equal(params, estimate.parameters)
        assert fitness == estimate.fitness


def test_the_fusion_starts_over_on_the_reset_service_and_the_status_says_what_was_assumed(
        launcher, ros_context):
    from std_srvs.srv import Trigger
    flight = simulate_flight(SimulationConfig(wind='normal', seed=SEED, duration=4.5,
                                              sensors='realistic'))
    identifier = launcher.start('identifier', seed=SEED, max_windows=3, warm_up=False,
                                sensor_spec='realistic')
    identifier.wait_for_log('identifying windows')
    fused = []
    with telemetry_source(ros_context, 'reset_source', fused=fused) as source:
        node, publishers, statuses, estimates = source
        client = node.create_client(Trigger, '/identifier/reset')
        assert client.wait_for_service(timeout_sec=30)
        for k in range(100):            # two windows
            publish_flight_sample(publishers, flight, k)
        assert spin_until(node, lambda: len(fused) == 2, 120), identifier.log()
        reply = client.call_async(Trigger.Request())
        assert spin_until(node, reply.done, 30) and reply.result().success
        for k in range(100, 150):
            publish_flight_sample(publishers, flight, k)
        # the three topics arrive in any order: wait for all three of the window
        assert spin_until(node, lambda: len(fused) == len(statuses) == len(estimates) == 3,
                          120), identifier.log()
    assert identifier.wait(10) == 0
    fields = m.status_fields(statuses[-1])
    assert fields['fusion_resets_service'] == '1' and fields['fused_windows'] == '1'
    # the fused estimate after the reset is that window's own
    np.testing.assert_array_equal(m.read_parameters(fused[-1])[0],
                                  m.read_parameters(estimates[-1])[0])
    assert fields['noise_source'].count(':') == 4 and float(fields['noise_angle_of_attack']) > 0
    assert float(fields['noise_altitude']) > 0
    assert 'air data from realistic' in fields['sensors']
    assert fields['adequate'] in ('True', 'False') and 'air_data_delay' in fields


def test_a_bad_sensor_spec_stops_the_identifier_at_start_with_one_line(launcher, tmp_path):
    spec = tmp_path / 'broken.yaml'
    spec.write_text('name: x\nair_data: {sideslip_angle: {bias: 9}}\nimu: {}\n')
    identifier = launcher.start('identifier', sensor_spec=str(spec), warm_up=False)
    assert identifier.wait(30) == 2
    assert 'broken.yaml' in identifier.log() and 'sideslip_angle' in identifier.log()


def publish_flight_sample(publishers, flight, k):
    publishers[m.IMU_TOPIC].publish(m.imu_msg(flight.time[k], flight.imu[k]))
    publishers[m.STATES_TOPIC].publish(m.states_msg(flight.time[k], flight.states[k]))
    publishers[m.CONTROLS_TOPIC].publish(m.controls_msg(flight.time[k], flight.inputs[k]))
