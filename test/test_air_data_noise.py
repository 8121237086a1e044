"""The air data's noise as the residuals bound it: the tightest equation, the fit's dof."""
import numpy as np
import pytest

from reentry_id_ros.core.estimation.air_data_noise import (kept_share, NOISE_BOUND_SHARE,
                                                           residual_noise)
from reentry_id_ros.core.estimation.identification import identify_flight
from reentry_id_ros.core.model.parameters import IDENTIFIABLE_NAMES
from reentry_id_ros.core.model.sensors import AIR_DATA_NOISE_STD, IMU_NOISE_STD, SensorModel
from reentry_id_ros.core.simulation.flight import SimulationConfig, simulate_world
from reentry_id_ros.core.simulation.truth import local_truth
from reentry_id_ros.experiment.robustness import nominal_vehicle, trimmable_random_vehicle

ALPHA, BETA = (3, None), (4, None)
ROWS = np.full(6, 50)


def parts(alpha, beta, imu):
    """Predicted sums of squares per equation (lift, drag, side, roll, pitch, yaw) at sigma 1."""
    return {ALPHA: np.array(alpha, float), BETA: np.array(beta, float),
            (None, 0): np.array(imu, float)}


def test_a_noise_consistent_with_every_equation_is_the_least_squares_one():
    predicted = parts([30, 10, 0, 0, 20, 0], [0, 0, 30, 10, 0, 10], [20] * 6)
    # the residuals are what noise at 2x alpha's and 1x beta's sigma makes, exactly
    observed = 4.0 * predicted[ALPHA] + predicted[BETA] + predicted[(None, 0)]
    noise = residual_noise(observed, predicted, {ALPHA: 1.0, BETA: 1.0, (None, 0): 1.0}, ROWS)
    assert noise[3] == pytest.approx(2.0)
    assert noise[4] == pytest.approx(1.0)


def test_structure_error_in_one_equation_is_bounded_by_the_tightest_other():
    predicted = parts([30, 10, 0, 0, 20, 0], [0, 0, 30, 10, 0, 10], [20] * 6)
    observed = predicted[ALPHA] + predicted[BETA] + predicted[(None, 0)]
    observed[1] += 2000.0           # the drag equation's model error, no noise's
    sigma = {ALPHA: 1.0, BETA: 1.0, (None, 0): 1.0}
    noise = residual_noise(observed, predicted, sigma, ROWS)
    # least squares alone puts alpha's noise where the drag residual wants it
    others = predicted[BETA] + predicted[(None, 0)]
    naive = np.sqrt(np.dot(predicted[ALPHA], observed - others) / np.dot(*[predicted[ALPHA]] * 2))
    assert naive > 3.0
    # lift and pitch hold it: at most their sums at two standard errors up, less the IMU's part
    upper = observed * (1.0 + 2.0 * np.sqrt(2.0 / 50)) - predicted[(None, 0)]
    bound = np.sqrt(min(upper[0] / 30.0, upper[4] / 20.0))
    assert noise[3] == pytest.approx(bound)
    assert 1.0 < noise[3] < 1.5
    assert noise[4] == pytest.approx(1.0, rel=0.05)


def test_an_equation_the_imu_alone_over_explains_bounds_nothing():
    predicted = parts([30, 0, 0, 0, 30, 0], [0, 0, 30, 0, 0, 0], [20] * 6)
    observed = predicted[ALPHA] + predicted[BETA] + predicted[(None, 0)]
    observed[4] = 10.0              # below the IMU's 20: its noise model does not hold there
    noise = residual_noise(observed, predicted, {ALPHA: 1.0, BETA: 1.0, (None, 0): 1.0}, ROWS)
    assert noise[3] > 0.5           # not driven to zero by the pitch equation
    # and a channel whose part is below the share in an equation is not bounded by it
    assert NOISE_BOUND_SHARE * observed[2] <= predicted[BETA][2]


def test_the_kept_share_is_one_less_the_leverage_and_sums_to_the_residual_dof():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(120, 7))
    kept = kept_share(a, np.zeros(7))
    hat = a @ np.linalg.solve(a.T @ a, a.T)
    np.testing.assert_allclose(kept, 1.0 - np.diag(hat), atol=1e-12)
    assert kept.sum() == pytest.approx(120 - 7)
    # a prior takes part of the fit: less of the noise is taken
    assert np.all(kept_share(a, np.full(7, 50.0)) > kept)


def test_strong_winds_with_the_full_aerodynamics_leave_the_lift_curve_slope_unbiased():
    # 10x the sensor's alpha noise from the least squares alone made the errors-in-variables
    # correction steepen the slope by 7 % (median of 40 windows, 2026-12-25)
    flight, simulator = simulate_world(SimulationConfig(
        wind='strong', seed=9611, duration=8 * 1.5 + 0.03, sensors='realistic',
        vehicle=nominal_vehicle('full')))
    q = IDENTIFIABLE_NAMES.index('a12+a21')
    errors, ratios = [], []
    for est in identify_flight(flight, algorithm='equation_error', seed=1):
        span = slice(50 * est.index, 50 * est.index + 50)
        truth = local_truth(simulator.vehicle, flight.time[span], flight.true_states[span],
                            flight.inputs[span])[q]
        errors.append(est.identifiable[q] / truth - 1.0)
        ratios.append(est.info['noise']['angle_of_attack'][0] / AIR_DATA_NOISE_STD[3])
    assert abs(np.median(errors)) < 0.03, errors
    assert np.median(ratios) < 4.0, ratios


def test_untold_airspeed_and_altitude_noise_is_measured_and_leaves_lift_unbiased():
    # 5 ft/s of airspeed and 50 ft of altitude noise, nothing stated: through Mach (which barely
    # moves in a window) and q_bar they left every calm-air window's lift constant and Mach
    # slope 1.7 sigma off the same way, each alone (2026-12-25), and the altitude's noise was
    # taken as 0 (no spec) or as stated, whatever the data showed
    noise = AIR_DATA_NOISE_STD.copy()
    noise[[0, 9]] *= 5.0
    flight, simulator = simulate_world(SimulationConfig(
        wind='none', seed=6601, duration=8 * 1.5 + 0.03,
        sensors=SensorModel('untold', noise, IMU_NOISE_STD),
        vehicle=trimmable_random_vehicle(6601, 0.15)))
    q = [IDENTIFIABLE_NAMES.index(n) for n in ('a11', 'a13+a22')]
    z, used = [], []
    for est in identify_flight(flight, algorithm='equation_error', seed=1):
        span = slice(50 * est.index, 50 * est.index + 50)
        truth = local_truth(simulator.vehicle, flight.time[span], flight.true_states[span],
                            flight.inputs[span])
        z.append((est.identifiable - truth)[q] / np.sqrt(np.diag(est.identifiable_covariance))[q])
        used.append([est.info['noise'][c] for c in ('airspeed', 'altitude')])
    assert np.all(np.abs(np.mean(z, axis=0)) < 0.6), np.mean(z, axis=0)
    assert all(source_v == source_h == 'data' for (_, source_v), (_, source_h) in used)
    # a 1.5 s window's estimate of the noise spreads by about 15 % (10th percentile 0.82)
    ratios = np.array([[v, h] for (v, _), (h, _) in used]) / noise[[0, 9]]
    assert np.all(np.median(ratios, axis=0) > 0.9) and np.all(ratios > 0.6), ratios


def test_the_databases_higher_orders_leave_the_drag_and_pitch_slopes_unbiased_in_strong_winds():
    # alpha^3 and alpha^4 of the Keshmiri drag and pitching moment read as slope in windows whose
    # alpha swings by degrees: a32 / a42 sat +0.7 / -0.7 sigma off on average (80 windows,
    # 2026-12-25), with 14 of 80 beyond 2 sigma; the remainder as a regressor takes them to 0
    q = [IDENTIFIABLE_NAMES.index(n) for n in ('a32', 'a42')]
    z = []
    for seed in (17000, 17001):
        flight, simulator = simulate_world(SimulationConfig(
            wind='strong', seed=seed, duration=10 * 1.5 + 0.03, sensors='realistic',
            vehicle=nominal_vehicle('full')))
        for est in identify_flight(flight, algorithm='equation_error', seed=1):
            span = slice(50 * est.index, 50 * est.index + 50)
            truth = local_truth(simulator.vehicle, flight.time[span], flight.true_states[span],
                                flight.inputs[span])
            z.append((est.identifiable - truth)[q]
                     / np.sqrt(np.diag(est.identifiable_covariance))[q])
    z = np.array(z)
    assert np.all(np.abs(z.mean(axis=0)) < 0.35) and np.mean(np.abs(z) > 2.0) < 0.1, z


def test_the_reconstructed_channels_error_expectation_is_the_monte_carlo_one():
    """E[dA^T dA] of a smoothed beta: its neighbouring samples' errors are nearly one error.

    Equation error's errors-in-variables correction against a Monte Carlo of the same window:
    white noise on the measured beta, through the smoother, less its window mean (which the
    constants take), into the design.  Counting a moment row's two samples as independent,
    the correction was about half the Monte Carlo's in the moment equations.
    """
    from reentry_id_ros.core.estimation import equation_error as ee
    from reentry_id_ros.core.estimation.reconstruction import Reconstruction
    from reentry_id_ros.core.estimation.sensor_knowledge import sensor_knowledge
    config = SimulationConfig(wind='none', seed=23300, sensors='flight',
                              vehicle=trimmable_random_vehicle(23300, 0.2), duration=1.53)
    flight = simulate_world(config)[0]
    states, inputs, imu = flight.states[:50], flight.inputs[:50], flight.imu[:50]
    window = ee._Window(states, inputs, imu, 0.03, sensor_knowledge(flight.imu_noise_std),
                        ee.DEFAULT_APRIORI, np.zeros(10))
    noise = np.full(10, 8.7e-4)
    window.reconstruction = Reconstruction.of_window(states, imu, 0.03, noise, inputs)
    assert 4 in window.reconstruction.ratios          # calm air: the kinematics explain beta
    weights = 1.0 / ee.row_noise(states, flight.imu_noise_std, 0.03)
    expected = ee._errors_in_variables(window, weights)[4][0]
    smoothed = window.reconstruction.apply(states, imu, 0.03)
    _, x0 = window.design(smoothed, imu, reconstructed=True)
    rng = np.random.default_rng(23300)
    draws, sample = 1500, np.zeros_like(expected)
    for _ in range(draws):
        noisy = states.copy()
        noisy[:, 4] += rng.normal(0.0, 1e-4, len(states))
        error = window.reconstruction.apply(noisy, imu, 0.03)[:, 4] - smoothed[:, 4]
        moved = smoothed.copy()
        moved[:, 4] += error - error.mean()
        _, x = window.design(moved, imu, reconstructed=True)
        da = (x - x0)[:, window.unknown] * weights[:, None] / 1e-4
        sample += da.T @ da / draws
    moments = [i for i in range(14) if np.abs(sample[i, i]) > 1e-9 * np.abs(sample).max()]
    ratio = np.diag(expected)[moments] / np.diag(sample)[moments]
    assert len(moments) >= 2 and np.all(np.abs(ratio - 1.0) < 0.15), ratio
