"""The default pipeline and the accuracy study engine (small, fixed sets of windows)."""
import numpy as np
import pytest
from scipy import stats

from reentry_id_ros.experiment.accuracy_cases import METHODS, run_case
from reentry_id_ros.core.estimation.equation_error import equation_error
from reentry_id_ros.core.model.parameters import IDENTIFIABLE_NAMES, to_identifiable
from reentry_id_ros.core.estimation.a_priori import preset_model
from reentry_id_ros.core.estimation.sensor_knowledge import sensor_knowledge
from reentry_id_ros.core.windowing import sample_spacing
from reentry_id_ros.core.model.parameters import PARAMETER_NAMES
from reentry_id_ros.core.estimation.pipeline import identify_window_pipeline
from reentry_id_ros.core.simulation.flight import SimulationConfig, simulate_flight


#: Flights of the pipeline tests (6 s, 4 windows), seeds not used elsewhere; ``ideal``: calm air
#: and the paper's noise-free states, where output error agrees with equation error.
FLIGHTS = {wind: simulate_flight(SimulationConfig(wind=wind, duration=6.0, seed=12,
                                                  sensors='realistic'))
           for wind in ('none', 'normal', 'strong')}
FLIGHTS['ideal'] = simulate_flight(SimulationConfig(wind='none', duration=6.0, seed=12))


@pytest.fixture(scope='module')
def normal_flight():
    return FLIGHTS['normal']


def _window(flight, w):
    """Return (times, states, inputs, imu, sensors) of window ``w``: what a recording holds."""
    span = slice(50 * w, 50 * (w + 1))
    return (flight.time[span], flight.states[span], flight.inputs[span], flight.imu[span],
            sensor_knowledge(flight.imu_noise_std))


@pytest.mark.parametrize('wind, w', [('ideal', 1), ('none', 2), ('normal', 3), ('strong', 2)])
def test_pipeline_publishes_by_its_rule_with_the_covariance_of_what_it_publishes(wind, w):
    """The chi^2 rule, the combination and its covariance, recomputed by a second formulation.

    The combination of two estimates with covariances C_EE and C_OE is the generalised least
    squares solution of the stacked problem [I; I] q = [q_EE; q_OE]: solved here by lstsq on
    the whitened stack, not by the information sums the pipeline uses.
    """
    flight = FLIGHTS[wind]
    window = _window(flight, w)
    estimate = identify_window_pipeline(*window, seed=3)
    info = estimate.info
    ee = equation_error(window[1], window[2], window[3], sample_spacing(window[0]), window[4])
    np.testing.assert_array_equal(info['ee_identifiable'], ee.identifiable)
    c_ee, c_oe = info['ee_covariance'], info['oe_covariance']
    d = info['lm_identifiable'] - ee.identifiable
    chi2 = d @ np.linalg.lstsq(c_ee + c_oe, d, rcond=None)[0]
    np.testing.assert_allclose(info['consistency_chi2'], chi2, rtol=1e-6)
    limit = stats.chi2.ppf(0.99, 14)
    if chi2 <= limit:
        assert estimate.stage == 'combined'
        whitened = [np.linalg.cholesky(np.linalg.inv(c)).T for c in (c_ee, c_oe)]
        design = np.vstack(whitened)
        target = np.concatenate([whitened[0] @ ee.identifiable,
                                 whitened[1] @ info['lm_identifiable']])
        expected = np.linalg.lstsq(design, target, rcond=None)[0]
        r_inverse = np.linalg.inv(np.linalg.qr(design, mode='r'))
        expected_covariance = r_inverse @ r_inverse.T
    else:
        assert estimate.stage == 'ee'
        expected, expected_covariance = ee.identifiable, ee.covariance
    # compared in units of the published sigma: the covariances are conditioned ~1e11, and the
    # two formulations part at ~1e-4 sigma; a wrong combination is off by ~sigma
    sigma = np.sqrt(np.diag(expected_covariance))
    np.testing.assert_array_less(np.abs(estimate.identifiable - expected), 1e-3 * sigma)
    np.testing.assert_array_less(np.abs(estimate.covariance - expected_covariance),
                                 1e-3 * np.outer(sigma, sigma))
    # the 16 parameters carry the published q, inf for the split, the sums' own sigma
    np.testing.assert_allclose(to_identifiable(estimate.parameters), estimate.identifiable,
                               rtol=1e-12, atol=1e-15)
    for name in ('a12', 'a13', 'a21', 'a22'):
        assert np.isinf(estimate.standard_errors[PARAMETER_NAMES.index(name)])
    sums = [IDENTIFIABLE_NAMES.index('a12+a21'), IDENTIFIABLE_NAMES.index('a13+a22')]
    np.testing.assert_allclose(estimate.sum_standard_errors,
                               np.sqrt(np.diag(estimate.covariance))[sums])


def test_both_branches_of_the_publication_rule_are_taken():
    stages = {wind: identify_window_pipeline(*_window(FLIGHTS[wind], 1), seed=3).stage
              for wind in ('ideal', 'normal')}
    assert stages == {'ideal': 'combined', 'normal': 'ee'}


def test_an_output_error_covariance_not_positive_definite_is_not_combined(monkeypatch):
    # measured once in an uncontrolled strong-wind window: combined with an indefinite C_OE,
    # the published covariance had a negative variance
    from reentry_id_ros.core.estimation import pipeline
    window = _window(FLIGHTS['ideal'], 1)
    assert identify_window_pipeline(*window, seed=3).stage == 'combined'
    indefinite = np.diag(np.r_[-1e-6, np.full(13, 1e-6)])
    monkeypatch.setattr(pipeline, 'identifiable_covariance', lambda *args: indefinite)
    estimate = identify_window_pipeline(*window, seed=3)
    assert estimate.stage == 'ee' and estimate.info['consistency_chi2'] == np.inf
    assert np.all(np.diag(estimate.covariance) > 0)


def test_pipeline_ablation_and_input_checks(normal_flight):
    t, x, u, imu, sensors = _window(normal_flight, 2)
    only_ee = identify_window_pipeline(t, x, u, imu, sensors, stages=('ee',))
    ee = equation_error(x, u, imu, sample_spacing(t), sensors)
    np.testing.assert_array_equal(only_ee.identifiable, ee.identifiable)
    assert only_ee.stage == 'ee' and only_ee.evaluations == 1
    raw = identify_window_pipeline(t, x, u, imu, sensors, stages=('ee', 'lm'), combine=False,
                                   lm_iterations=3)
    assert raw.stage == 'oe'
    np.testing.assert_array_equal(raw.identifiable, raw.info['lm_identifiable'])
    with pytest.raises(ValueError, match='needs IMU samples'):
        identify_window_pipeline(t, x, u, None, sensors)
    with pytest.raises(ValueError, match='stages'):
        identify_window_pipeline(t, x, u, imu, sensors, stages=('lm',))


def test_study_engine_runs_small_and_its_summary_is_the_entries():
    truth, results, excluded = run_case(
        'normal', windows=2, seed=4, methods=('ee', 'pipeline', 'fused'),
        pipeline_options=dict(population=6, iterations=1, lm_iterations=3))
    assert set(results) == {'ee', 'pipeline', 'fused'} and excluded == []
    assert all(len(r) == 2 for r in results.values())
    # the fused entry after the first window is that window's pipeline estimate
    np.testing.assert_allclose(results['fused'][0].identifiable,
                               results['pipeline'][0].identifiable)
    assert np.all(results['fused'][1].standard_errors
                  <= results['pipeline'][1].standard_errors + 1e-15)
    with pytest.raises(ValueError, match='unknown methods'):
        run_case('none', windows=1, methods=('magic',))


def test_departed_flight_windows_are_excluded():
    from reentry_id_ros.experiment.accuracy_cases import controlled
    from reentry_id_ros.core.simulation.trim import trim
    states = np.tile(trim().state, (50, 1))
    assert controlled(states, trim().state[3])
    states[20, 3] += np.radians(11.0)
    assert not controlled(states, trim().state[3])
    states = np.tile(trim().state, (50, 1))
    states[7, 4] = np.radians(-10.5)
    assert not controlled(states, trim().state[3])


def test_study_covers_every_method_and_the_full_truth_model():
    truth, results, _ = run_case('none', truth_model='full', windows=1, population=6,
                                 iterations=1, lm_starts=1,
                                 pipeline_options=dict(population=6, iterations=1,
                                                       lm_iterations=2))
    assert set(results) == set(METHODS) and all(len(r) == 1 for r in results.values())
    np.testing.assert_allclose(truth, to_identifiable(preset_model()[0]))
