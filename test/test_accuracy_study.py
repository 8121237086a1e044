"""``bench --study accuracy`` end to end (tiny, serial) and equation error's calibration."""
import csv

import numpy as np

from reentry_id_ros.commands import cli
from test_calibration import calibrated, calibration, rescaled
from reentry_id_ros.experiment.accuracy_cases import controlled, METHODS
from reentry_id_ros.core.estimation.equation_error import equation_error
from reentry_id_ros.core.model.parameters import IDENTIFIABLE_NAMES, to_identifiable
from reentry_id_ros.core.estimation.a_priori import AprioriModel, DEFAULT_APRIORI
from reentry_id_ros.core.estimation.sensor_knowledge import SensorKnowledge, sensor_knowledge
from reentry_id_ros.core.model.sensors import sensor_model
from reentry_id_ros.core.simulation.flight import SimulationConfig, simulate_flight
from reentry_id_ros.core.simulation.trim import trim
from reentry_id_ros.experiment.accuracy_study import (load_study_results, StudySettings,
                                                      summarise_case)

#: An a-priori model that is the vehicle (the reduced model, every fixed entry exact): what is
#: left is the regression itself.
EXACT = AprioriModel('reduced', relative_uncertainty=0.0, variation_uncertainty=0.0)


def _windows(wind, sensors, seed, count, a_priori=DEFAULT_APRIORI):
    flight = simulate_flight(SimulationConfig(wind=wind, seed=seed, duration=count * 1.5,
                                              sensors=sensors))
    truth = to_identifiable(flight.truth_parameters)
    level = sensor_model(sensors)
    known = sensor_knowledge(level.imu_noise_std, level)
    out = []
    for w in range(count):
        span = slice(50 * w, 50 * (w + 1))
        if not controlled(flight.states[span], trim().state[3]):
            continue
        out.append(equation_error(flight.states[span], flight.inputs[span], flight.imu[span],
                                  0.03, known, a_priori=a_priori))
    return truth, out


def test_moment_equations_carry_no_quadrature_bias_in_strong_winds():
    """Ideal sensors, strong winds: the aileron roll power is exact to the O(dt^2) rule.

    The cubic rule across the samples' slope jumps left a52 0.68 % (3 sigma) off; the
    trapezoidal mean over each interval leaves about 0.01 %.
    """
    truth, windows = _windows('strong', 'ideal', 1, 4, a_priori=EXACT)
    i = IDENTIFIABLE_NAMES.index('a52')
    errors = [abs(r.identifiable[i] / truth[i] - 1.0) for r in windows]
    assert len(errors) == 4 and max(errors) < 1e-3, errors


def test_equation_error_is_calibrated_on_a_fixed_set_of_strong_wind_windows():
    """Realistic sensors, strong winds, 16 fixed windows: two-sided, as test_calibration."""
    truth, windows = _windows('strong', 'realistic', 1, 16)
    assert len(windows) == 16
    errors = np.array([r.identifiable - truth for r in windows])
    covariances = np.array([r.covariance for r in windows])
    assert calibrated(errors, covariances), calibration(errors, covariances)
    # the checks' power where the estimate sits (test_calibration)
    for ratio in (1.41, 0.5):
        assert not calibrated(errors, rescaled((errors, covariances), ratio)), ratio


def test_study_runs_end_to_end_serially_and_regenerates_its_report(tmp_path, capsys):
    out = tmp_path / 'study'
    code = cli.main(['bench', '--study', 'accuracy', '--winds', 'none', '--windows', '2',
                     '--flights', '2', '--methods', 'lfpio,ee,pipeline,fused',
                     '--population', '4', '--iterations', '2', '--workers', '1',
                     '--no-progress', '--out', str(out)])
    assert code == 0
    for name in ('table.md', 'table.csv', 'results.json',
                 'estimates_none_realistic_3211_reduced.png',
                 'fused_none_realistic_3211_reduced.png'):
        assert (out / name).stat().st_size > 0, name
    results = load_study_results(str(out))
    assert [f['seed'] for f in results['flights']] == [1, 2]
    assert results['engine'].startswith('serial')
    case = ('none', 'realistic', '3211', 'reduced')
    rows, counts = summarise_case(results, case)
    assert counts == {'flights': 2, 'windows': 4, 'excluded': 0}
    # the table's figures are the windows' own: recompute ee's from the stored estimates
    errors = np.concatenate([np.abs(np.array(f['methods']['ee']['identifiable'])
                                    / np.array(f['truth']) - 1.0) for f in results['flights']])
    np.testing.assert_allclose(rows['ee']['median_relative_error'], np.median(errors, axis=0))
    assert rows['fused']['samples'] == 2        # one fused estimate per flight
    # the fused coverage is that of every fused estimate published (after each window)
    covered = np.concatenate([
        np.abs(np.array(f['methods']['fused']['identifiable']) - np.array(f['truth']))
        <= 2.0 * np.array(f['methods']['fused']['standard_errors']) for f in results['flights']])
    assert len(covered) == 4
    np.testing.assert_allclose(rows['fused']['coverage_2_sigma'], np.mean(covered, axis=0))
    with open(out / 'table.csv') as f:
        table = list(csv.DictReader(f))
    assert len(table) == 4 * 14
    a52 = [r for r in table if r['method'] == 'ee' and r['quantity'] == 'a52'][0]
    assert float(a52['median_relative_error']) == float(
        f'{rows["ee"]["median_relative_error"][IDENTIFIABLE_NAMES.index("a52")]:.6g}')
    text = (out / 'table.md').read_text()
    assert '### none winds, realistic sensors, 3211, reduced truth model' in text
    (out / 'table.md').unlink()
    assert cli.main(['bench', '--study', 'accuracy', '--report-only', '--out', str(out)]) == 0
    assert (out / 'table.md').read_text() == text
    # the same seeds give the same numbers
    again = tmp_path / 'again'
    assert cli.main(['bench', '--study', 'accuracy', '--winds', 'none', '--windows', '2',
                     '--flights', '2', '--methods', 'ee', '--workers', '1', '--no-progress',
                     '--out', str(again)]) == 0
    repeated = load_study_results(str(again))
    np.testing.assert_array_equal(repeated['flights'][1]['methods']['ee']['identifiable'],
                                  results['flights'][1]['methods']['ee']['identifiable'])


def test_study_settings_reject_bad_choices():
    import pytest
    with pytest.raises(ValueError, match='methods'):
        StudySettings(methods=('magic',))
    with pytest.raises(ValueError, match='flights'):
        StudySettings(flights=0)
    assert StudySettings(windows=5, fused_after=20).fused_after == 5


def test_published_covariance_matches_the_spread_over_sensor_noise():
    """One true window, 60 draws of the realistic sensor noise: sd of q against its sigma.

    The sigma of the sensor-noise part of the covariance (told the noise, an exact a-priori
    model, no biases).

    The independent reader of the covariance is the Monte Carlo itself; with 60 draws the
    sample sd is within about +/-20 % of the true one (2 sigma), so [0.75, 1.3] fails a
    covariance that is off by the 1.4-1.6x the residual-based estimate was.  The published
    covariance adds the systematic parts on top (never less).
    """
    flight = simulate_flight(SimulationConfig(wind='normal', seed=1, duration=6.0,
                                              sensors='ideal'))
    levels = sensor_model('realistic')
    known = SensorKnowledge(levels.state_noise_std, levels.imu_noise_std, np.zeros(10),
                            np.zeros(6))
    span = slice(150, 200)
    rng = np.random.default_rng(5)
    estimates, sigmas = [], []
    for _ in range(60):
        measured = [levels.measure(rng, x.copy(), i.copy())
                    for x, i in zip(flight.states[span], flight.imu[span])]
        result = equation_error(np.array([m[0] for m in measured]), flight.inputs[span],
                                np.array([m[1] for m in measured]), 0.03, known,
                                a_priori=EXACT)
        estimates.append(result.identifiable)
        sigmas.append(np.sqrt(np.diag(result.noise_covariance)))
        assert np.all(result.standard_errors >= sigmas[-1] * (1 - 1e-9))
    ratio = np.std(estimates, axis=0) / np.mean(sigmas, axis=0)
    assert np.all((ratio > 0.75) & (ratio < 1.3)), dict(zip(IDENTIFIABLE_NAMES, ratio))


def test_filter_error_joins_the_accuracy_study_on_request(tmp_path):
    out = tmp_path / 'fem'
    assert cli.main(['bench', '--study', 'accuracy', '--winds', 'normal', '--windows', '2',
                     '--flights', '1', '--methods', 'ee,fem', '--workers', '1',
                     '--no-progress', '--out', str(out)]) == 0
    results = load_study_results(str(out))
    assert results['settings']['methods'] == ['ee', 'fem']
    fem = results['flights'][0]['methods']['fem']
    assert np.all(np.isfinite(fem['identifiable']))
    assert np.all(np.array(fem['standard_errors']) > 0)
    assert '| quantity | ee err | fem err | ee cov | fem cov |' in (out / 'table.md').read_text()
    assert StudySettings().methods == tuple(m for m in METHODS if m != 'fem')
