"""The default pipeline: equation error, checked by LFPIO and LM on the stabilised fitness.

Stages of :func:`identify_window_pipeline` (each can be switched off for the ablation):

1. ``ee`` -- equation error (:mod:`.equation_error`) from the IMU and the air data: estimate q_EE
   of the 14 identifiable quantities with its sensor-propagated covariance C_EE.
2. ``lfpio`` -- the paper's LFPIO (eqs. (12)-(14)) on the stabilised output-error fitness
   (:class:`~.fitness.WindowFitness` with ``segment`` samples per restart) inside the box
   q_EE +/- ``box_sigma`` sigma_EE (cut to Table 2), started from q_EE.
3. ``lm`` -- Levenberg-Marquardt on the same fitness from LFPIO's best, with its Cramer-Rao
   covariance C_OE (output sensitivities of the 14 quantities, noise from the residuals).
4. **Publication rule**: output error is biased where the gusts and the air-data noise move the
   outputs in ways the wind-free preset model explains by wrong parameters (measured:
   docs/accuracy.md).  The output-error estimate is therefore only used when it is consistent
   with equation error, chi^2 = d^T (C_EE + C_OE)^-1 d <= the 99 % quantile of chi^2(14),
   d = q_OE - q_EE; then the information-weighted combination is published, with its
   covariance.  Otherwise the equation-error estimate and its covariance are published.  The
   covariance published is always the one of the estimate published.

Without an IMU (``imu`` None) there is no equation error: the caller gets a ValueError saying so.
"""
import time
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from ..model.parameters import (IDENTIFIABLE_NAMES, LOWER_IDENTIFIABLE, N_IDENTIFIABLE,
                                published_uncertainty, SUM_NAMES, to_parameters,
                                UPPER_IDENTIFIABLE)
from ..windowing import sample_spacing
from .a_priori import DEFAULT_APRIORI
from .equation_error import equation_error
from .fitness import WindowFitness
from .fusion import ErrorBudget
from .optimisers import minimise, output_error_lm
from .output_error import identifiable_covariance
from .uncertainty import positive_definite, scaled_inverse

#: Stages of the default pipeline, in order.
STAGES = ('ee', 'lfpio', 'lm')
#: Samples per restart of the stabilised fitness (0.3 s at 0.03 s).
DEFAULT_SEGMENT = 10
#: Consistency level of the output-error estimate with equation error.
CONSISTENCY_PROBABILITY = 0.99
_SUMS = [IDENTIFIABLE_NAMES.index(n) for n in SUM_NAMES]


@dataclass
class PipelineEstimate:
    """The published identification of one window (same layout as the window estimates)."""

    index: int
    window_start: float
    window_end: float
    algorithm: str
    parameters: np.ndarray          # (16,), a21, a22 at the preset split (docs/model.md)
    standard_errors: np.ndarray     # (16,), inf for a12, a13, a21, a22
    sums: np.ndarray                # (2,) a12+a21, a13+a22
    sum_standard_errors: np.ndarray  # (2,)
    identifiable: np.ndarray        # (14,) the published q
    covariance: np.ndarray          # (14, 14) of the published q
    fitness: float                  # stabilised fitness of the published estimate
    evaluations: int                # fitness evaluations (LFPIO candidates + LM residual calls)
    wall_s: float
    stage: str                      # which estimate was published: 'ee', 'combined', 'oe'
    info: dict = field(default_factory=dict)
    #: ``covariance`` in the parts fusion treats apart (:class:`~.fusion.ErrorBudget`)
    budget: ErrorBudget = None


def identify_window_pipeline(times, states, inputs, imu, sensors, *, seed=1, index=0,
                             a_priori=DEFAULT_APRIORI, fixed_matrix=None, stages=STAGES,
                             segment=DEFAULT_SEGMENT, population=10, iterations=5,
                             box_sigma=3.0, lm_iterations=10, combine=True):
    """Identify one window with the default pipeline; returns an :class:`PipelineEstimate`.

    ``times`` (n,), ``states`` (n, 10), ``inputs`` (n, 3) deg, ``imu`` (n, 6); ``sensors`` a
    :class:`~.sensor_knowledge.SensorKnowledge`; ``a_priori`` the
    :class:`~.a_priori.AprioriModel` (equation error's nuisance priors, and the fixed part of K
    of the output-error stages: its expansion at the window's operating point, unless
    ``fixed_matrix`` is given); ``stages`` a subset of :data:`STAGES` starting with 'ee';
    ``combine`` False publishes the last output-error stage's estimate as it is (for the
    ablation; its covariance is then its Cramer-Rao bound).
    """
    if imu is None:
        raise ValueError('the default pipeline needs IMU samples (/reentry/imu): this '
                         'telemetry has none; use --algorithm lfpio or lm')
    stages = tuple(stages)
    if not stages or stages[0] != 'ee' or any(s not in STAGES for s in stages):
        raise ValueError(f'stages must start with ee and be a subset of {STAGES}, not {stages}')
    started = time.perf_counter()
    times = np.asarray(times, dtype=float)
    dt = sample_spacing(times)
    ee = equation_error(states, inputs, imu, dt, sensors, a_priori=a_priori)
    split = ee.info['split']
    fixed = ee.info['fixed'] if fixed_matrix is None else fixed_matrix
    info = {'ee_identifiable': ee.identifiable, 'ee_covariance': ee.covariance,
            'ee_wall_s': ee.wall_s, 'names': IDENTIFIABLE_NAMES, 'split': split,
            'centre': ee.info['centre'],
            'air_data_delay': ee.info['air_data_delay'],
            'air_data_delays': ee.info['air_data_delays'], **adequacy_info(ee, sensors)}
    window = WindowFitness(states, inputs, dt, fixed, segment=segment)
    q_oe, evaluations = _output_error_stages(window, ee, split, stages, info, seed=seed,
                                             population=population, iterations=iterations,
                                             box_sigma=box_sigma, lm_iterations=lm_iterations)
    published, covariance, budget, stage = _publication(window, ee, q_oe, split, combine,
                                                        info)
    parameters = to_parameters(published, split)
    standard_errors, sum_errors = published_uncertainty(np.nan_to_num(covariance, nan=np.inf))
    fitness = float(window(parameters[None, :])[0])
    evaluations += 1
    return PipelineEstimate(index, float(times[0]), float(times[-1]), 'pipeline', parameters,
                            standard_errors, published[_SUMS], sum_errors,
                            published, covariance, fitness, evaluations,
                            time.perf_counter() - started, stage, info, budget)


def adequacy_info(ee, sensors):
    """Return what the status and the CSV say of a window's sensors and model adequacy."""
    return {'noise': ee.noise, 'variance_factor': ee.variance_factor,
            'whiteness_p': ee.whiteness_p, 'adequate': ee.adequate, 'reason': ee.reason,
            'sensor_source': sensors.source, 'sensor_warnings': sensors.warnings}


def _output_error_stages(window, ee, split, stages, info, *, seed, population, iterations,
                         box_sigma, lm_iterations):
    """Run LFPIO and LM on the stabilised fitness; return (q_OE or None, evaluations)."""
    evaluations = 0
    q_oe = None
    if 'lfpio' in stages:
        sigma = ee.standard_errors
        lower = np.clip(ee.identifiable - box_sigma * sigma, LOWER_IDENTIFIABLE,
                        UPPER_IDENTIFIABLE)
        upper = np.clip(ee.identifiable + box_sigma * sigma, LOWER_IDENTIFIABLE,
                        UPPER_IDENTIFIABLE)
        lower, upper = np.minimum(lower, upper), np.maximum(lower, upper)
        stage_started = time.perf_counter()
        result = minimise('lfpio', lambda q: window(to_parameters(q, split)), lower, upper,
                          seed=seed, population=population, iterations=iterations,
                          initial=np.clip(ee.identifiable, lower, upper))
        q_oe = np.asarray(result.best_parameters, dtype=float)
        evaluations += int(result.evaluations)
        info.update(lfpio_identifiable=q_oe, lfpio_fitness=float(result.best_fitness),
                    lfpio_wall_s=time.perf_counter() - stage_started)
    if 'lm' in stages:
        start = ee.identifiable if q_oe is None else q_oe
        stage_started = time.perf_counter()
        result = output_error_lm(lambda q: window.residuals(to_parameters(q, split)),
                                 LOWER_IDENTIFIABLE, UPPER_IDENTIFIABLE, seed=seed, starts=1,
                                 initial=start, max_nfev_per_start=lm_iterations)
        q_oe = np.asarray(result.best_parameters, dtype=float)
        evaluations += int(result.evaluations)
        info.update(lm_identifiable=q_oe, lm_fitness=float(result.best_fitness),
                    lm_wall_s=time.perf_counter() - stage_started)
    return q_oe, evaluations


def _publication(window, ee, q_oe, split, combine, info):
    """Return (q, covariance, its :class:`~.fusion.ErrorBudget`, stage) ("Publication rule").

    Output error's Cramer-Rao covariance is all sensor noise, the window's own: the
    combination's budget is equation error's through the combination's weights, with output
    error's covariance through its own weights added to the noise.
    """
    published_ee = ee.identifiable, ee.covariance, ee.budget, 'ee'
    if q_oe is None:
        return published_ee
    c_oe = identifiable_covariance(window, q_oe, split)
    info['oe_covariance'] = c_oe
    difference = q_oe - ee.identifiable
    chi2 = np.inf    # an output-error covariance that is not positive definite: not used
    if positive_definite(c_oe):
        chi2 = float(difference @ np.linalg.solve(ee.covariance + c_oe, difference))
    limit = float(stats.chi2.ppf(CONSISTENCY_PROBABILITY, N_IDENTIFIABLE))
    info.update(consistency_chi2=chi2, consistency_limit=limit)
    if not combine:
        return q_oe, c_oe, ErrorBudget(c_oe, np.zeros_like(c_oe), {}), 'oe'
    if chi2 > limit:
        return published_ee
    i_ee, i_oe = scaled_inverse(ee.covariance), scaled_inverse(c_oe)
    covariance = scaled_inverse(i_ee + i_oe)
    budget = ee.budget.weighted(covariance @ i_ee, covariance @ i_oe, c_oe)
    return (covariance @ (i_ee @ ee.identifiable + i_oe @ q_oe), covariance, budget,
            'combined')
