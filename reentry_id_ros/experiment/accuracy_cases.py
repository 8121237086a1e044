"""The cases of the accuracy study: every method on every controlled window of one flight.

A case is a wind level, a sensor level, an input design and a truth model; :func:`run_case`
simulates one seeded flight of ``windows`` identification windows (1.5 s each) and identifies
each window with every method, keeping each estimate of the 14 identifiable quantities with its
published standard errors and its wall time.  The figures (errors, coverage, fusion) are
computed once, by :mod:`~reentry_id_ros.experiment.accuracy_study`, which runs the cases on the
campaign engine and writes the report.

Methods (:data:`METHODS`):

* ``lfpio`` -- the paper's pipeline: LFPIO on the open-loop fitness (15), the paper's settings
  (:func:`~reentry_id_ros.core.estimation.identification.identify_window`), Cramer-Rao
  standard errors;
* ``ee`` -- equation error (:mod:`~reentry_id_ros.core.estimation.equation_error`);
* ``oe_lfpio`` -- LFPIO on the stabilised fitness (restart every ``segment`` samples), Table 2 box;
* ``oe_lm`` -- Levenberg-Marquardt on the stabilised fitness from random starts;
* ``pipeline`` -- the default pipeline (:mod:`~reentry_id_ros.core.estimation.pipeline`);
* ``fused`` -- the pipeline's window estimates fused across windows
  (:mod:`~reentry_id_ros.core.estimation.fusion`): the fused estimate after each window.

With ``truth_model='full'`` the actual system is the Keshmiri fit and the truth is its local
first-order expansion about the trim point (model-structure error).  Pure: no ROS, no plotting.
"""
import time
from dataclasses import dataclass, field

import numpy as np

from reentry_id_ros.core.estimation.equation_error import equation_error
from reentry_id_ros.core.model.excitation import excitation_schedule
from reentry_id_ros.core.estimation.fitness import WindowFitness
from reentry_id_ros.core.model.parameters import (LOWER_IDENTIFIABLE, N_IDENTIFIABLE,
                                                  to_identifiable, to_parameters,
                                                  UPPER_IDENTIFIABLE)
from reentry_id_ros.core.estimation.a_priori import preset_model
from reentry_id_ros.core.estimation.identification import EstimateFusion, identify_window
from reentry_id_ros.core.estimation.optimisers import minimise, output_error_lm
from reentry_id_ros.core.estimation.output_error import identifiable_covariance
from reentry_id_ros.core.estimation.filter_error import filter_error
from reentry_id_ros.core.estimation.pipeline import DEFAULT_SEGMENT, identify_window_pipeline
from reentry_id_ros.core.estimation.sensor_knowledge import sensor_knowledge
from reentry_id_ros.core.model.sensors import sensor_model
from reentry_id_ros.core.simulation.flight import SimulationConfig, simulate_flight
from reentry_id_ros.core.simulation.trim import trim
from reentry_id_ros.core.windowing import DEFAULT_WINDOW_LENGTH

METHODS = ('lfpio', 'ee', 'oe_lfpio', 'oe_lm', 'pipeline', 'fused', 'fem')
#: The methods the study runs unless asked (``fem``, filter error, on request: 0.8 s a window).
DEFAULT_METHODS = METHODS[:-1]
#: A window is studied only while the flight is controlled: alpha within this of trim and |beta|
#: below it, rad (10 deg).  In strong winds the stability augmentation can lose the vehicle
#: (alpha beyond 40 deg); those windows are counted, not used.
CONTROLLED_ANGLE = np.radians(10.0)


@dataclass
class MethodWindow:
    """One method's estimate of one window."""

    identifiable: np.ndarray   # (14,)
    standard_errors: np.ndarray  # (14,)
    wall_s: float
    info: dict = field(default_factory=dict)


def _window_seed(seed, index):
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1)[0])


def _standard_errors(covariance):
    diagonal = np.diag(np.asarray(covariance, dtype=float))
    return np.sqrt(np.where(np.isfinite(diagonal) & (diagonal >= 0), diagonal, np.inf))


def _failed(wall):
    return MethodWindow(np.full(N_IDENTIFIABLE, np.nan), np.full(N_IDENTIFIABLE, np.inf), wall,
                        {'failed': True})


def controlled(states, trim_alpha):
    """Tell whether the flight of a window is controlled: alpha, beta within the limit.

    Saturated surfaces do not exclude a window: the recorded inputs are the deflections applied.
    """
    return bool(np.all(np.abs(states[:, 3] - trim_alpha) <= CONTROLLED_ANGLE)
                and np.all(np.abs(states[:, 4]) <= CONTROLLED_ANGLE))


def _run_method(method, window, seed, options):
    """Identify one window ``(times, states, inputs, imu)`` with ``method``."""
    started = time.perf_counter()
    try:
        return _identify(method, window, seed, options)
    except ValueError:
        return _failed(time.perf_counter() - started)


def _identify(method, window, seed, options):
    times, states, inputs, imu = window
    split, fixed = preset_model()
    dt = float(times[1] - times[0])
    started = time.perf_counter()
    if method == 'lfpio':
        estimate = identify_window(times, states, inputs, algorithm='lfpio', seed=seed,
                                   uncertainty=False, population=options['population'],
                                   iterations=options['iterations'])
        q = to_identifiable(estimate.parameters)
        wall = time.perf_counter() - started
        covariance = identifiable_covariance(WindowFitness(states, inputs, dt, fixed), q, split)
        return MethodWindow(q, _standard_errors(covariance), wall)
    if method == 'ee':
        result = equation_error(states, inputs, imu, dt, options['sensors'])
        return MethodWindow(result.identifiable, result.standard_errors,
                            time.perf_counter() - started)
    if method == 'fem':     # a window whose filter diverges fails (FilterErrorFailed)
        result = filter_error(states, inputs, imu, dt, options['sensors'], seed=seed)
        return MethodWindow(result.identifiable, _standard_errors(result.covariance),
                            time.perf_counter() - started)
    stabilised = WindowFitness(states, inputs, dt, fixed, segment=options['segment'])
    if method == 'oe_lfpio':
        result = minimise('lfpio', lambda q: stabilised(to_parameters(q, split)),
                          LOWER_IDENTIFIABLE, UPPER_IDENTIFIABLE, seed=seed,
                          population=options['population'], iterations=options['iterations'])
    elif method == 'oe_lm':
        result = output_error_lm(lambda q: stabilised.residuals(to_parameters(q, split)),
                                 LOWER_IDENTIFIABLE, UPPER_IDENTIFIABLE, seed=seed,
                                 starts=options['lm_starts'])
    else:
        raise ValueError(f'unknown method {method!r}; choose from {list(METHODS)}')
    q = np.asarray(result.best_parameters, dtype=float)
    wall = time.perf_counter() - started
    return MethodWindow(q, _standard_errors(identifiable_covariance(stabilised, q, split)), wall)


def study_flight(wind='normal', sensors='realistic', excitation='3211', truth_model='reduced',
                 windows=20, seed=1):
    """Return the seeded flight of a study case: ``windows`` windows of 1.5 s (plus one sample)."""
    duration = windows * DEFAULT_WINDOW_LENGTH * 0.03
    config = SimulationConfig(wind=wind, seed=seed, duration=duration, truth_model=truth_model,
                              sensors=sensors, excitation=excitation_schedule(excitation))
    return simulate_flight(config)


def run_case(wind='normal', sensors='realistic', excitation='3211', truth_model='reduced',
             windows=20, seed=1, methods=METHODS, population=50, iterations=50,
             segment=DEFAULT_SEGMENT, lm_starts=5, pipeline_options=None):
    """Run every method on every window of one study case.

    Returns ``(truth q (14,), {method: [MethodWindow per used window]}, excluded window
    indices)``; for ``fused`` the entry after a window is the fused estimate after it.  Windows
    where the flight is not :func:`controlled` are excluded; a method that fails on a window
    (ValueError) gets NaN there (counted as wrong and not covered).
    """
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise ValueError(f'unknown methods {unknown}; choose from {list(METHODS)}')
    if windows < 1:
        raise ValueError(f'windows must be >= 1, not {windows}')
    flight = study_flight(wind, sensors, excitation, truth_model, windows, seed)
    truth = to_identifiable(flight.truth_parameters)
    # the identifier is told the sensors' spec, as with identify --sensor-spec
    level = sensor_model(sensors)
    knowledge = sensor_knowledge(level.imu_noise_std, level)
    options = dict(population=population, iterations=iterations, segment=segment,
                   lm_starts=lm_starts, sensors=knowledge)
    pipeline_options = dict(pipeline_options or {})
    trim_alpha = trim().state[3]
    results = {m: [] for m in methods}
    excluded = []
    fusion = EstimateFusion()
    need_pipeline = 'pipeline' in methods or 'fused' in methods
    for w in range(windows):
        span = slice(w * DEFAULT_WINDOW_LENGTH, (w + 1) * DEFAULT_WINDOW_LENGTH)
        window = (flight.time[span], flight.states[span], flight.inputs[span],
                  flight.imu[span])
        if not controlled(window[1], trim_alpha):
            excluded.append(w)
            continue
        window_seed = _window_seed(seed, w)
        for method in methods:
            if method not in ('pipeline', 'fused'):
                results[method].append(_run_method(method, window, window_seed, options))
        if need_pipeline:
            started = time.perf_counter()
            try:
                estimate = identify_window_pipeline(*window, knowledge, seed=window_seed,
                                                    index=w, **pipeline_options)
            except ValueError:
                failed = _failed(time.perf_counter() - started)
                for method in ('pipeline', 'fused'):
                    if method in methods:
                        results[method].append(failed)
                continue
            entry = MethodWindow(estimate.identifiable, _standard_errors(estimate.covariance),
                                 estimate.wall_s, {'stage': estimate.stage,
                                                   'info': estimate.info})
            if 'pipeline' in methods:
                results['pipeline'].append(entry)
            if 'fused' in methods:
                started = time.perf_counter()
                fused = fusion.fuse(estimate.identifiable, estimate.covariance,
                                    estimate.budget, estimate.info['centre'])
                results['fused'].append(MethodWindow(
                    fused.estimate, fused.standard_errors,
                    estimate.wall_s + time.perf_counter() - started))
    return truth, results, excluded
