"""Do the published covariances hold the truth as often as they claim?  Two-sided checks.

In a world the identifier was not built from: off-nominal vehicles (each aerodynamic component
of the Keshmiri fit x U(0.75, 1.25), a new vehicle per flight), realistic sensors whose air-data
noise the identifier is not told, normal winds; each window scored against its local truth
(the tangent of the actual aerodynamics at the window's mean operating point,
:func:`~reentry_id_ros.core.simulation.truth.local_truth`).  Seeded flights not used elsewhere.

For each published covariance C and the errors e = estimate - truth of the 14 identifiable
quantities over W windows (or flights), z = e / sqrt(diag C):

* the share of the 14 W values with |z| <= 1 must lie in :data:`ONE_SIGMA_BAND` and the share
  with |z| <= 2 at least :data:`TWO_SIGMA_BAND`'s lower end: for Gaussian errors those hold
  when the true error sigma is between 0.61 and 1.10 of the published one (around exact
  calibration, 68.3 % and 95.4 %, more room on the conservative side: the identifier considers
  sensor biases, a-priori model errors and the database's higher orders that a world may not
  have, or have smaller).  The conservative side is the 1-sigma share's to check: at an error
  ratio of 0.61, 0.1 % of the values lie beyond 2 sigma, 0.3 of the 336 fused ones, so a 2-sigma
  share of 1.0 is as likely at 0.65 as not (the fused check failed so, by one value, at 0.64);
* each quantity's own 2-sigma coverage at least the binomial 99.9 % lower band of
  :data:`QUANTITY_COVERAGE` (for W = 60: 37 of 60).

Measured here (2026-12-25): 1-sigma / 2-sigma shares 0.83 / 0.99 for equation error's windows,
0.79 / 0.98 for the pipeline's, 0.88 / 0.997 for the fused estimates of 24 flights after their
last window (errors' RMS z 0.72, 0.81, 0.65).  The band's conservative side was 0.87 (error
ratio 0.71; 0.995 for the 2-sigma share) until the database's higher orders became regressors
(`equation_error.py`): they took the drag's slopes from 77 % coverage in strong winds to 95 %
and made the estimates more accurate than their intervals, which carry the database's trends
at 100 % for vehicles that follow them within 25 % here (docs/robustness.md, "Higher
orders").  The same checks hold for the default pipeline's fused estimates with `flight`
sensors (flush-air-data class alpha and beta, 0.05 deg of noise and a 0.1 deg bias, neither
told), where the reconstruction of beta in the windows whose own data called for it had left
C_l,beta and C_l,delta_r fused 2-3 sigma off (docs/robustness.md, "The flight decides the
reconstruction").  ``test_the_checks_fail_*`` shows the checks' power where each estimate sits: the
same errors against a covariance that puts them at 1.41 x its sigma (overconfident) or at half
of it (too wide) fail.
"""
import numpy as np
import pytest
from scipy import stats

from reentry_id_ros.core.estimation.identification import EstimateFusion, identify_flight
from reentry_id_ros.experiment.robustness import trimmable_random_vehicle
from reentry_id_ros.core.simulation.flight import SimulationConfig, simulate_world
from reentry_id_ros.core.simulation.truth import local_truth

#: Two-sided level of the per-quantity band.
LEVEL = 0.999
#: Accepted shares of |z| <= 1 and |z| <= 2 over every (window, quantity).
ONE_SIGMA_BAND = (0.60, 0.90)
TWO_SIGMA_BAND = (0.93, 1.0)
#: Least 2-sigma coverage of any one quantity (the issue's floor), before sampling spread.
QUANTITY_COVERAGE = 0.80


def coverage_floor(samples, probability=QUANTITY_COVERAGE):
    """Return the least windows (of ``samples``) within 2 sigma at :data:`LEVEL`."""
    return stats.binom.ppf((1.0 - LEVEL) / 2.0, samples, probability)


def calibration(errors, covariances):
    """Return (share |z| <= 1, share |z| <= 2, windows within 2 sigma per quantity (14,))."""
    errors, covariances = np.asarray(errors), np.asarray(covariances)
    z = np.abs(errors) / np.sqrt(np.diagonal(covariances, axis1=1, axis2=2))
    return float(np.mean(z <= 1.0)), float(np.mean(z <= 2.0)), np.sum(z <= 2.0, axis=0)


def calibrated(errors, covariances):
    """Tell whether both shares are within their bands and every quantity above its floor."""
    one, two, within = calibration(errors, covariances)
    return (ONE_SIGMA_BAND[0] <= one <= ONE_SIGMA_BAND[1]
            and TWO_SIGMA_BAND[0] <= two <= TWO_SIGMA_BAND[1]
            and bool(np.all(within >= coverage_floor(len(errors)))))


def flights(count, windows, first_seed, sensors='realistic'):
    """Yield (seed, flight, simulator) of ``count`` off-nominal vehicles in normal winds."""
    for seed in range(first_seed, first_seed + count):
        config = SimulationConfig(wind='normal', seed=seed, sensors=sensors,
                                  vehicle=trimmable_random_vehicle(seed, 0.25),
                                  duration=windows * 1.5 + 0.03)
        flight, simulator = simulate_world(config)
        yield seed, flight, simulator


def _truth(flight, simulator, index):
    span = slice(50 * index, 50 * index + 50)
    return local_truth(simulator.vehicle, flight.time[span], flight.true_states[span],
                       flight.inputs[span])


def window_errors(algorithm, count=6, windows=10, first_seed=300):
    """Return the errors (W, 14), covariances (W, 14, 14) of every window of the flights."""
    errors, covariances = [], []
    for seed, flight, simulator in flights(count, windows, first_seed):
        for estimate in identify_flight(flight, algorithm=algorithm, seed=seed):
            errors.append(estimate.identifiable - _truth(flight, simulator, estimate.index))
            covariances.append(estimate.identifiable_covariance)
    return np.array(errors), np.array(covariances)


def fused_errors(count=24, windows=10, first_seed=400, algorithm='equation_error',
                 sensors='realistic'):
    """Return the errors and covariances of the fused estimate after each flight's last window."""
    errors, covariances = [], []
    for seed, flight, simulator in flights(count, windows, first_seed, sensors):
        fusion = EstimateFusion()
        for estimate in identify_flight(flight, algorithm=algorithm, seed=seed):
            span = slice(50 * estimate.index, 50 * estimate.index + 50)
            fused = fusion.update(estimate, flight.time[span], flight.states[span],
                                  flight.inputs[span])
        errors.append(fused.identifiable - _truth(flight, simulator, estimate.index))
        covariances.append(fused.identifiable_covariance)
    return np.array(errors), np.array(covariances)


@pytest.fixture(scope='module')
def equation_error_windows():
    return window_errors('equation_error')


@pytest.fixture(scope='module')
def pipeline_windows():
    return window_errors('pipeline', count=4, first_seed=350)


@pytest.fixture(scope='module')
def fused_flights():
    return fused_errors()


@pytest.fixture(scope='module')
def fused_flight_sensors():
    return fused_errors(count=8, first_seed=23100, algorithm='pipeline', sensors='flight')


def test_the_bands_hold_a_calibrated_sample_and_refuse_a_scaled_one():
    # closed forms: the floor is the binomial quantile, and a sample drawn from the published
    # covariance itself (and from one 15 % or 30 % narrower) passes; 1.2x wider or 2x narrower
    # fails
    assert coverage_floor(60) == stats.binom.ppf(0.0005, 60, 0.8) == 37
    rng = np.random.default_rng(0)
    covariance = np.diag(rng.uniform(0.1, 3.0, 14))
    samples = np.repeat(covariance[None], 200, axis=0)
    for scale, expected in ((1.0, True), (0.85, True), (0.7, True), (1.2, False),
                            (0.5, False)):
        errors = rng.multivariate_normal(np.zeros(14), scale ** 2 * covariance, size=200)
        assert calibrated(errors, samples) is expected, (scale, calibration(errors, samples))


def test_equation_error_covariance_is_calibrated(equation_error_windows):
    assert calibrated(*equation_error_windows), calibration(*equation_error_windows)


def test_published_pipeline_covariance_is_calibrated(pipeline_windows):
    assert calibrated(*pipeline_windows), calibration(*pipeline_windows)


def test_fused_covariance_is_calibrated(fused_flights):
    assert calibrated(*fused_flights), calibration(*fused_flights)


def test_fused_covariance_is_calibrated_with_flush_air_data_class_sensors(fused_flight_sensors):
    # measured (1-sigma / 2-sigma shares, RMS z): 0.71 / 0.89, 1.19 before the flight decided
    # the reconstruction (C_l,delta_r inside 2 sigma in 5 of 8 flights); 0.80 / 0.97, 0.82
    assert calibrated(*fused_flight_sensors), calibration(*fused_flight_sensors)


def rescaled(estimates, ratio):
    """Return the covariances scaled so that the errors' RMS z becomes ``ratio``."""
    errors, covariances = estimates
    z = errors / np.sqrt(np.diagonal(covariances, axis1=1, axis2=2))
    return covariances * float(np.mean(z ** 2)) / ratio ** 2


@pytest.mark.parametrize('ratio', [1.41, 0.5])
@pytest.mark.parametrize('published', ['equation_error_windows', 'pipeline_windows',
                                       'fused_flights', 'fused_flight_sensors'])
def test_the_checks_fail_when_the_errors_are_put_off_their_sigma(published, ratio, request):
    # relative to where each estimate sits (its errors' RMS z, 0.65-0.8 here): a covariance
    # that puts the same errors at 1.41 x its sigma (overconfident) or at half of it fails
    estimates = request.getfixturevalue(published)
    assert not calibrated(estimates[0], rescaled(estimates, ratio))
