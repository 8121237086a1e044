"""Identification tests: recovery on a noise-free window, Cramer-Rao, CLI identify."""
import csv
import subprocess
import sys

import numpy as np
import pytest

from reentry_id_ros.core.estimation.fitness import WindowFitness
from reentry_id_ros.core.estimation.a_priori import preset_model
from reentry_id_ros.core.estimation.identification import identify_window
from reentry_id_ros.core.estimation.output_error import output_error_bounds
from reentry_id_ros.core.estimation.optimisers import lfpio_evaluations
from reentry_id_ros.core.model.parameters import (LOWER_BOUNDS, PARAMETER_NAMES, SUM_NAMES,
                                                  UPPER_BOUNDS)
from reentry_id_ros.core.simulation.flight import (MEASUREMENT_NOISE_STD, SimulationConfig,
                                                   simulate_flight)

COLLINEAR = ('a12', 'a13', 'a21', 'a22')


@pytest.fixture(scope='module')
def clean_window():
    """Window 1 (1.5-3.0 s) of a noise-free, wind-free flight of the reduced truth model."""
    flight = simulate_flight(SimulationConfig(wind='none', duration=4.5, seed=1))
    window = slice(50, 100)
    return flight.time[window], flight.states[window], flight.inputs[window], \
        flight.truth_parameters


def _index(names):
    return [PARAMETER_NAMES.index(n) for n in names]


def test_truth_has_zero_fitness_and_the_fitness_sees_parameter_errors(clean_window):
    _, states, inputs, truth = clean_window
    window = WindowFitness(states, inputs, 0.03, preset_model()[1])
    perturbed = truth.copy()
    perturbed[PARAMETER_NAMES.index('a52')] *= 1.01
    fitness = window(np.vstack([truth, perturbed]))
    assert fitness[0] < 1e-20
    assert fitness[1] > 1e-6
    np.testing.assert_allclose(window.residuals(perturbed) @ window.residuals(perturbed),
                               fitness[1], rtol=1e-10)


def test_cramer_rao_finds_the_collinear_pairs_of_equation_4(clean_window):
    _, states, inputs, truth = clean_window
    window = WindowFitness(states, inputs, 0.03, preset_model()[1])
    bounds = output_error_bounds(window, truth, noise_std=MEASUREMENT_NOISE_STD)[0]
    assert bounds.rank == 14
    assert np.all(np.isinf(bounds.standard_errors[_index(COLLINEAR)]))
    determined = [n for n in PARAMETER_NAMES if n not in COLLINEAR]
    assert np.all(np.isfinite(bounds.standard_errors[_index(determined)]))
    # lateral-directional parameters are the best determined in a 1.5 s window
    relative = bounds.standard_errors / np.abs(truth)
    assert np.all(relative[_index(['a52', 'a53', 'a61'])] < 0.05)


def test_output_error_from_a_prior_recovers_every_identifiable_parameter(clean_window):
    times, states, inputs, truth = clean_window
    prior = truth * (1 + 0.2 * np.random.default_rng(5).standard_normal(truth.size))
    estimate = identify_window(times, states, inputs, algorithm='lm', seed=1, initial=prior,
                               starts=1)
    assert estimate.fitness < 1e-15
    determined = _index([n for n in PARAMETER_NAMES if n not in COLLINEAR])
    np.testing.assert_allclose(estimate.parameters[determined], truth[determined], rtol=1e-5)
    # only the sums of the collinear pairs are identifiable
    a = dict(zip(PARAMETER_NAMES, estimate.parameters))
    t = dict(zip(PARAMETER_NAMES, truth))
    assert a['a12'] + a['a21'] == pytest.approx(t['a12'] + t['a21'], rel=1e-5)
    assert a['a13'] + a['a22'] == pytest.approx(t['a13'] + t['a22'], rel=1e-4)


def test_lfpio_at_the_paper_settings_on_a_noise_free_window(clean_window):
    """LFPIO (Np = Ncm = 50) from a cold start: what it achieves, stated as measured.

    It cuts the fitness by more than four orders of magnitude and finds the best-determined
    parameter (a52, Cramer-Rao ~0.2 %) to 30 %, but it does not reach the near-zero fitness of
    the truth: see README, "What the measurements show".
    """
    times, states, inputs, truth = clean_window
    estimate = identify_window(times, states, inputs, algorithm='lfpio', seed=3,
                               uncertainty=False)
    assert estimate.evaluations == lfpio_evaluations(50, 50, 16) == 42550
    assert estimate.history_iteration[-1] < 1e-4 * estimate.history_iteration[0]
    assert estimate.fitness < 0.2
    assert np.all((estimate.parameters >= LOWER_BOUNDS) & (estimate.parameters <= UPPER_BOUNDS))
    k = PARAMETER_NAMES.index('a52')
    assert abs(estimate.parameters[k] - truth[k]) < 0.3 * abs(truth[k])


def test_identify_command_on_a_simulated_flight(tmp_path):
    flight = tmp_path / 'flight.mcap'
    out = tmp_path / 'estimates.csv'
    cli = [sys.executable, '-m', 'reentry_id_ros.commands.cli']
    done = subprocess.run(cli + ['simulate', '--wind', 'normal', '--duration', '4.6',
                                 '--seed', '2', '--out', str(flight)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    done = subprocess.run(cli + ['identify', str(flight), '--algorithm', 'de', '--iterations',
                                 '5', '--no-progress', '--out', str(out)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    with open(out, newline='') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3                       # 154 samples: three complete 50-sample windows
    estimated = PARAMETER_NAMES + SUM_NAMES
    determined = tuple(n for n in estimated if n not in COLLINEAR)
    for column in ('window_start', 'window_end', 'algorithm', 'fitness', 'evaluations',
                   'wall_s') + estimated + tuple(f'relerr_{n}' for n in determined):
        assert all(np.isfinite(float(r[column])) for r in rows if column != 'algorithm')
    # the parts of the identifiable sums are undetermined, the sums are not: an undetermined
    # value (the a-priori split) has no relative error, its column is empty
    for row in rows:
        assert [float(row[f'std_{n}']) for n in COLLINEAR] == [np.inf] * 4
        assert [row[f'relerr_{n}'] for n in COLLINEAR] == [''] * 4
        assert all(0 < float(row[f'std_{n}']) < np.inf for n in SUM_NAMES)
        slope = float(row['a12']) + float(row['a21'])
        assert float(row['a12+a21']) == slope
    assert [float(r['window_start']) for r in rows] == pytest.approx([0.0, 1.5, 3.0])
    assert 'median |relative error|' in done.stdout


@pytest.mark.parametrize('content', [b'', b'not an mcap file at all' * 10])
def test_identify_command_refuses_unusable_input_in_one_line(tmp_path, content):
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(content)
    done = subprocess.run([sys.executable, '-m', 'reentry_id_ros.commands.cli', 'identify',
                           str(bad), '--out', str(tmp_path / 'e.csv')],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert 'Traceback' not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_scaled_inverse_keeps_the_digits_of_small_entries():
    from reentry_id_ros.core.estimation.uncertainty import scaled_inverse
    # a well-conditioned correlation matrix seen in units 1e-6 .. 1e3 apart: the scaled
    # inverse is the exact inverse of the correlation, rescaled (closed form), to 1e-12
    rng = np.random.default_rng(3)
    a = rng.normal(size=(8, 8))
    correlation = a @ a.T + 8 * np.eye(8)
    d = np.sqrt(np.diag(correlation))
    correlation = correlation / np.outer(d, d)
    units = 10.0 ** np.linspace(-6, 3, 8)
    matrix = correlation * np.outer(units, units)
    expected = np.linalg.inv(correlation) / np.outer(units, units)
    inverse = scaled_inverse(matrix)
    np.testing.assert_allclose(inverse, expected, rtol=1e-12)
    assert np.array_equal(inverse, inverse.T)


def test_a_window_that_cannot_be_identified_is_told_and_skipped_and_the_flight_goes_on():
    from reentry_id_ros.core.estimation.equation_error import equation_error
    from reentry_id_ros.core.estimation.identification import identify_flight
    from reentry_id_ros.core.estimation.sensor_knowledge import sensor_knowledge
    from reentry_id_ros.core.simulation.flight import simulate_world
    flight = simulate_world(SimulationConfig(wind='none', seed=3, sensors='realistic',
                                             duration=4 * 1.5 + 0.03))[0]
    # an aileron that never moves: its derivative is not determined, a ValueError that says so
    # (it was numpy's LinAlgError, which stopped a whole flight of the robustness study)
    still = flight.inputs[:50].copy()
    still[:, 1] = 0.0
    with pytest.raises(ValueError, match='does not determine the 14'):
        equation_error(flight.states[:50], still, flight.imu[:50], 0.03,
                       sensor_knowledge(flight.imu_noise_std))
    flight.imu[60:70] = np.nan              # window 1 lost its IMU samples
    with pytest.raises(ValueError, match='IMU sample at every stamp'):
        list(identify_flight(flight, algorithm='equation_error'))
    failures = []
    estimates = list(identify_flight(flight, algorithm='equation_error',
                                     on_failure=lambda *f: failures.append(f)))
    assert [e.index for e in estimates] == [0, 2, 3]
    assert [(i, round(t, 2)) for i, t, _ in failures] == [(1, round(flight.time[50], 2))]
    assert '10 of 50 missing' in failures[0][2]
