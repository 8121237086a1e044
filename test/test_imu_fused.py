"""Issue 10 through the product: /reentry/imu, the IMU methods in `identify`, the fused estimate.

The IMU message is checked against an independent computation of eq. (2): the aerodynamic
force from the coefficient matrix of the truth model, rotated from wind to body axes with
scipy's rotations, over the mass; the gyro against the simulated body rates.
"""
import csv
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from reentry_id_ros.io import messages as m
from reentry_id_ros.core.model.aerodynamics import coefficient_matrix
from reentry_id_ros.core.model.dynamics import aerodynamic_features
from reentry_id_ros.core.model.sensors import IMU_NOISE_STD, sensor_model
from reentry_id_ros.core.simulation.flight import (FlightSimulator, SimulationConfig,
                                                   simulate_flight)
from reentry_id_ros.core.model.telemetry import Flight
from reentry_id_ros.core.model.vehicle import density, MASS, S_REF
from reentry_id_ros.io import bag
from reentry_id_ros.io.estimates import estimate_columns

FOOT = 0.3048


def reentry_id(*args):
    return subprocess.run([sys.executable, '-m', 'reentry_id_ros.commands.cli', *map(str, args)],
                          capture_output=True, text=True, timeout=600)


def reference_specific_force(matrix, state, inputs):
    """Specific force (3,) body FRD, ft/s^2, from eq. (2) and scipy rotations (independent)."""
    features = np.empty(matrix.shape[1])
    aerodynamic_features(np.asarray(state, dtype=float), np.asarray(inputs, dtype=float),
                         features)
    c_l, c_d, c_y = (matrix @ features)[:3]
    q_bar_s = 0.5 * density(state[9]) * state[0] ** 2 * S_REF
    force_wind = q_bar_s * np.array([-c_d, c_y, -c_l])
    alpha, beta = state[3], state[4]
    # body axes from wind axes: rotate by -beta about z, then by alpha about y (x_w -> x_b)
    body_from_wind = Rotation.from_euler('ZY', [-beta, alpha]).inv()
    return body_from_wind.apply(force_wind) / MASS


def test_imu_message_is_the_aerodynamic_force_over_mass_and_the_body_rates():
    sim = FlightSimulator(SimulationConfig(wind='normal', seed=4, duration=1.5,
                                           sensors='ideal'))
    matrix = coefficient_matrix(sim.truth_parameters, sim.fixed_matrix)
    for _ in range(sim.config.n_samples):
        true_state = sim.state.copy()
        t, x, u, _ = sim.step()
        msg = m.imu_msg(t, sim.last_imu, sim.sensors.imu_noise_std)
        acceleration = np.array([msg.linear_acceleration.x, msg.linear_acceleration.y,
                                 msg.linear_acceleration.z])
        np.testing.assert_allclose(acceleration / FOOT,
                                   reference_specific_force(matrix, true_state, u),
                                   rtol=1e-12, atol=1e-12)
        gyro = [msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z]
        np.testing.assert_array_equal(gyro, true_state[6:9])
        assert m.stamp_to_ns(msg.header.stamp) == m.time_to_ns(t)
    # ideal sensors: no noise, so all-zero covariances (the message's "unknown")
    assert not np.any(msg.linear_acceleration_covariance)
    assert msg.orientation_covariance[0] == -1.0


def test_imu_message_units_frame_and_covariances_of_the_realistic_sensors():
    sample = np.array([1.0, -2.0, -30.0, 0.01, -0.02, 0.03])
    msg = m.imu_msg(1.23, sample, sensor_model('realistic').imu_noise_std)
    assert m.TOPIC_TYPES[m.IMU_TOPIC] == 'sensor_msgs/msg/Imu'
    assert msg.header.frame_id == 'base_link_frd'
    assert msg.linear_acceleration.z == pytest.approx(-30.0 * 0.3048, rel=1e-15)
    np.testing.assert_allclose(np.reshape(msg.linear_acceleration_covariance, (3, 3)),
                               np.diag((IMU_NOISE_STD[:3] * FOOT) ** 2), rtol=1e-15)
    np.testing.assert_allclose(np.reshape(msg.angular_velocity_covariance, (3, 3)),
                               np.diag(IMU_NOISE_STD[3:] ** 2), rtol=1e-15)
    orientation = np.array(msg.orientation_covariance)
    assert orientation[0] == -1.0 and not np.any(orientation[1:])
    np.testing.assert_allclose(m.read_imu(msg), sample, rtol=1e-15)
    msg.angular_velocity.y = float('nan')
    with pytest.raises(m.MessageError, match='non_finite'):
        m.read_imu(msg)


def test_bags_carry_the_imu_and_bags_without_it_still_read(tmp_path):
    flight = simulate_flight(SimulationConfig(wind='normal', seed=2, duration=0.6,
                                              sensors='realistic'))
    bag.write_flight(tmp_path / 'with.mcap', flight)
    back, report = bag.read_flight(tmp_path / 'with.mcap')
    np.testing.assert_allclose(back.imu, flight.imu, rtol=1e-15, atol=0)
    assert report.imu_missing == 0 and back.metadata['sensors'] == 'realistic'
    bare = Flight(flight.time, flight.states, flight.inputs, metadata=flight.metadata)
    bag.write_flight(tmp_path / 'without.mcap', bare)
    back, _ = bag.read_flight(tmp_path / 'without.mcap')
    assert back.imu is None
    np.testing.assert_array_equal(back.states, flight.states)


@pytest.mark.parametrize('algorithm', ['pipeline', 'equation_error'])
def test_a_bag_without_imu_and_a_method_that_needs_it_is_a_one_line_error(
        tmp_path, algorithm):
    flight = simulate_flight(SimulationConfig(wind='none', seed=2, duration=1.6))
    bag.write_flight(tmp_path / 'bare.mcap', Flight(flight.time, flight.states, flight.inputs))
    result = reentry_id('identify', tmp_path / 'bare.mcap', '--algorithm', algorithm,
                        '--no-progress', '--out', tmp_path / 'e.csv')
    assert result.returncode == 2
    assert result.stderr.count('\n') == 1, result.stderr
    assert f'--algorithm {algorithm} needs /reentry/imu' in result.stderr


def test_identify_pipeline_writes_the_sums_and_the_fused_covariance_is_the_narrower(tmp_path):
    flight = tmp_path / 'flight.mcap'
    assert reentry_id('simulate', '--duration', '6', '--seed', '3', '--wind', 'normal',
                      '--out', flight).returncode == 0
    result = reentry_id('identify', flight, '--no-progress', '--out', tmp_path / 'e.csv',
                        '--fused-out', tmp_path / 'fused.csv')
    assert result.returncode == 0, result.stderr
    with open(tmp_path / 'e.csv') as f:
        estimates = list(csv.DictReader(f))
    with open(tmp_path / 'fused.csv') as f:
        reader = csv.DictReader(f)
        assert reader.fieldnames == estimate_columns(True)
        fused = list(reader)
    assert [r['algorithm'] for r in estimates] == ['pipeline'] * 4
    assert [r['algorithm'] for r in fused] == ['fused_pipeline'] * 4
    assert [int(r['evaluations']) for r in fused] == [1, 2, 3, 4]   # windows fused
    for name in ('a12+a21', 'a13+a22', 'a11', 'a52'):
        window_std = np.array([float(r[f'std_{name}']) for r in estimates])
        fused_std = np.array([float(r[f'std_{name}']) for r in fused])
        assert np.all(np.isfinite(fused_std))
        # information adds: never less certain than the window alone, and after four windows
        # more certain than the last one alone (the first, at trim, can be the narrowest: the
        # a-priori model is exact there to first order) -- except where the windows disagree
        # more than their covariances allow: this flight's lift-curve slopes do (innovation
        # factor 2.1), and the fused slope is widened up to the latest window's own sigma
        assert np.all(fused_std <= window_std * (1 + 1e-5)), name
        if name != 'a12+a21':
            assert fused_std[-1] < 0.95 * window_std[-1], name
    # the first fused estimate is the first window's: its covariance summed from its parts
    # (the combination's, through inverses of matrices whose entries span decades)
    assert float(fused[0]['std_a12+a21']) == pytest.approx(float(estimates[0]['std_a12+a21']),
                                                           rel=1e-5)
    # the same truth behind both files' relative errors; the split parts carry inf
    for est, row in zip(estimates, fused):
        truth = float(est['a12+a21']) / (1 + float(est['relerr_a12+a21']))
        assert float(row['relerr_a12+a21']) == pytest.approx(
            (float(row['a12+a21']) - truth) / abs(truth), rel=1e-9)
        assert row['std_a12'] == 'inf' and row['std_a21'] == 'inf'
