"""The sample bags under bags/ (recorded by `reentry-id demo`) read back and replay exactly.

Each is a rosbag2 bag folder; rosbags decodes every message and its metadata.yaml counts them.
Replay equals the recorded estimates bit for bit on the numeric platform that recorded the bags
(:data:`numeric_platform.SAMPLE_BAGS`); on another, whose numpy and OpenBLAS kernels round
otherwise, within :data:`OTHER_PLATFORM_SIGMA` of each quantity's standard error (measured on an
AVX2 machine: up to 0.24 sigma per window, 0.39 sigma fused).
"""
import pathlib
import warnings

import numpy as np
import pytest

from reentry_id_ros.io import messages as m
from reentry_id_ros.core.estimation.identification import EstimateFusion, identify_flight
from reentry_id_ros.core.model.sensors import sensor_model
from reentry_id_ros.io.bag import read_flight, read_messages
from numeric_platform import numeric_platform, SAMPLE_BAGS
from reentry_id_ros.core.model.parameters import to_identifiable
from strict_reader import decode_bag, metadata_of

BAGS = pathlib.Path(__file__).resolve().parents[1] / 'bags'
#: Replay against the recording on another numeric platform: within this many standard errors.
OTHER_PLATFORM_SIGMA = 0.5


def assert_within_sigma(recorded, identifiable, covariance):
    """Assert the recorded a11..a62 are within OTHER_PLATFORM_SIGMA sigma of ``identifiable``."""
    sigma = np.sqrt(np.diag(covariance))
    assert np.all(np.abs(to_identifiable(recorded) - identifiable) <= OTHER_PLATFORM_SIGMA * sigma)


@pytest.mark.parametrize('wind', ['normal', 'strong'])
def test_sample_bag_holds_a_whole_flight_and_its_estimates(wind):
    path = BAGS / f'sample_{wind}'
    assert sorted(p.name for p in path.iterdir()) == ['metadata.yaml', f'sample_{wind}_0.mcap']
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        flight, report = read_flight(path, min_samples=50)
    assert not [w for w in caught if 'truncat' in str(w.message).lower()]
    assert flight.n_samples == 501 and not report.truncated
    assert report.undecodable == 0 and not report.rejected
    assert flight.truth_parameters is not None and flight.wind is not None
    assert flight.imu is not None and report.imu_missing == 0
    # what the identifier knows of the sensors: the IMU messages' covariances (realistic)
    np.testing.assert_allclose(flight.imu_noise_std, sensor_model('realistic').imu_noise_std)
    messages = list(read_messages(path))
    estimates = [msg for topic, _, _, msg in messages if topic == m.ESTIMATED_PARAMETERS_TOPIC]
    fused = [msg for topic, _, _, msg in messages if topic == m.FUSED_PARAMETERS_TOPIC]
    assert len(estimates) == len(fused) == 10
    strict = decode_bag(path)
    # The flight topics, plus 10 estimates, 10 fused estimates and 10 status messages.
    assert len(strict) == metadata_of(path)['message_count'] \
        == sum(report.message_counts.values()) + 30
    assert sum(1 for topic, _, _ in strict if topic == m.ESTIMATED_PARAMETERS_TOPIC) == 10
    assert sum(1 for topic, _, _ in strict if topic == m.IMU_TOPIC) == 501
    assert list(estimates[0].name) == list(fused[0].name) == list(m.ESTIMATE_NAMES)
    # The recorded online estimates equal offline identification of the same windows with the
    # demo's settings (the default pipeline, seed 1, the sensors known from the IMU messages'
    # covariances): replay == offline, on committed data; so does the fused estimate.
    offline = identify_flight(flight, algorithm='pipeline', seed=1)
    fusion = EstimateFusion()
    exact = numeric_platform() == SAMPLE_BAGS
    for w, (online, online_fused, estimate) in enumerate(zip(estimates, fused, offline)):
        params, fitness, _ = m.read_parameters(online)
        if exact:
            np.testing.assert_array_equal(params, estimate.parameters)
            assert fitness == estimate.fitness
            # standard errors go through LAPACK (may round differently in another process)
            np.testing.assert_allclose(m.read_sums(online)[1], estimate.sum_standard_errors,
                                       rtol=1e-6)
        else:
            assert_within_sigma(params, estimate.identifiable, estimate.identifiable_covariance)
        window = slice(50 * w, 50 * w + 50)
        expected = fusion.update(estimate, flight.time[window], flight.states[window],
                                 flight.inputs[window])
        fused_params = m.read_parameters(online_fused)[0]
        if exact:
            np.testing.assert_array_equal(fused_params, expected.parameters)
        else:
            assert_within_sigma(fused_params, expected.identifiable,
                                expected.identifiable_covariance)
    assert w == 9       # every window compared


def test_the_closed_loop_sample_bag_is_the_loop_in_one_process_and_replays_its_estimates():
    """bags/sample_closed_loop: `reentry-id demo --closed-loop`, the damaged elevon, 20 windows.

    Every sample answered by a command that the next sample applies (plus the excitation);
    the recorded estimates equal offline identification of the recorded flight; on the platform
    that recorded it, the whole loop (flight, estimates, gains) equals the loop in one process.
    """
    from reentry_id_ros.core.control.closed_loop import fly_closed_loop
    from reentry_id_ros.core.model.excitation import ExcitationSchedule
    from reentry_id_ros.core.simulation.flight import SimulationConfig, SURFACE_LIMIT
    from numeric_platform import SAMPLE_CLOSED_LOOP
    path = BAGS / 'sample_closed_loop'
    flight, report = read_flight(path, min_samples=50)
    assert flight.n_samples == 1001 and not report.truncated and not report.rejected
    strict = decode_bag(path)
    assert len(strict) == metadata_of(path)['message_count']
    messages = list(read_messages(path))
    commands = [msg for topic, _, _, msg in messages if topic == m.SURFACE_COMMANDS_TOPIC]
    gains = [msg for topic, _, _, msg in messages if topic == m.CONTROLLER_GAINS_TOPIC]
    estimates = [msg for topic, _, _, msg in messages if topic == m.ESTIMATED_PARAMETERS_TOPIC]
    assert len(commands) == 1001 and len(estimates) == 20 and len(gains) >= 1
    stamps = [m.stamp_to_time(c.header.stamp) for c in commands]
    np.testing.assert_array_equal(stamps, flight.time)
    answered = np.array([m.read_named_vector(c, ('elevator', 'aileron', 'rudder'))
                         for c in commands])
    excitation = ExcitationSchedule().deflections(flight.time[1:])
    np.testing.assert_allclose(flight.inputs[1:], np.clip(answered[:-1] + excitation,
                                                          -SURFACE_LIMIT, SURFACE_LIMIT),
                               rtol=0, atol=1e-12)
    offline = list(identify_flight(flight, algorithm='pipeline', seed=1))
    exact = numeric_platform() == SAMPLE_CLOSED_LOOP
    for online, estimate in zip(estimates, offline):
        params = m.read_parameters(online)[0]
        if exact:
            np.testing.assert_array_equal(params, estimate.parameters)
        else:
            assert_within_sigma(params, estimate.identifiable, estimate.identifiable_covariance)
    if not exact:
        pytest.skip(f'the loop in one process is compared bit for bit on {SAMPLE_CLOSED_LOOP} '
                    f'only (this machine: {numeric_platform()})')
    loop = fly_closed_loop(
        SimulationConfig(wind='normal', seed=1, duration=30.0, sensors='realistic',
                         vehicle=str(BAGS.parent / 'config' / 'vehicles' /
                                     'damaged_elevon.yaml')),
        'identified', imu_noise_std=flight.imu_noise_std,
        imu_received=lambda imu: m.read_imu(m.imu_msg(0.0, imu)))
    np.testing.assert_array_equal(loop.flight.states, flight.states)
    assert [round(t, 6) for t, _ in loop.gains] \
        == [round(m.stamp_to_time(g.header.stamp), 6) for g in gains]
    for (_, gain), msg in zip(loop.gains, gains):
        np.testing.assert_array_equal(gain.ravel(), msg.position)
