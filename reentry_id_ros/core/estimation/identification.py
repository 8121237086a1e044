"""Identification of one window and of a whole flight (the paper's Steps 1-6, Figure 3).

A flight is cut into windows of ``length`` samples (default 50 at 0.03 s, the paper's 1.5 s),
starting every ``hop`` samples (default 50: no overlap).  Each window is identified independently
with the selected method (:data:`ALGORITHMS`); the seed of a window is derived from the run's
seed and the window's start stamp (:func:`window_seed`), so identifying one window alone, in a
flight, online or on replay gives the same numbers.  :func:`identify_window` is the one way to
identify a window, for ``reentry-id identify``, the campaign, the identifier node and the bench:

* the optimisers (lfpio, pio, de, scipy_de) and output-error ``lm`` on the fitness (15), or on
  its stabilised form with ``segment`` samples per restart (:class:`~.fitness.WindowFitness`;
  ``segment`` None = one segment = the paper's fitness, bit for bit);
* ``equation_error`` (:mod:`.equation_error`), ``pipeline``
  (:func:`~.pipeline.identify_window_pipeline`: equation error, LFPIO and LM on the stabilised
  fitness) and ``fem`` (:mod:`.filter_error`: LFPIO and L-BFGS-B on the filter-error
  likelihood, from the a-priori model in the Table 2 box) need the IMU samples of the window
  (:data:`IMU_ALGORITHMS`).

Across windows, :class:`EstimateFusion` fuses the estimates (:mod:`.fusion`, random walk).
"""
import time
from dataclasses import dataclass, field

import numpy as np

from ..model.parameters import (LOWER_BOUNDS, N_IDENTIFIABLE, published_uncertainty,
                                to_identifiable, to_parameters, UPPER_BOUNDS)
from ..model.telemetry import N_IMU_CHANNELS, N_INPUTS
from ..simulation.trim import trim
from ..windowing import (contiguous_window_starts, DEFAULT_SAMPLE_PERIOD, DEFAULT_WINDOW_LENGTH,
                         sample_spacing, window_seed)
from .a_priori import DEFAULT_APRIORI, preset_model
from .equation_error import equation_error
from .filter_error import filter_error, FilterErrorFailed, warm_up_filter_error
from .fitness import WindowFitness
from .fusion import ErrorBudget, WindowFusion
from .optimisers import minimise, OPTIMISERS, output_error_lm
from .output_error import output_error_bounds
from .pipeline import adequacy_info, DEFAULT_SEGMENT, identify_window_pipeline
from .sensor_knowledge import FlightSensors, sensor_knowledge

#: Methods that need the window's IMU samples (/reentry/imu).
IMU_ALGORITHMS = ('equation_error', 'pipeline', 'fem')
#: Methods an identifier can run: the swarm/evolutionary methods, output-error LM, equation
#: error and the default pipeline.
ALGORITHMS = tuple(OPTIMISERS) + ('lm',) + IMU_ALGORITHMS
#: Default method of ``reentry-id identify`` and of the identifier node.
DEFAULT_ALGORITHM = 'pipeline'
#: Random-walk 1-sigma per window of each fused quantity, relative to |q| of the preset model
#: (:class:`EstimateFusion`; Mach falls by about 0.01 per 1.5 s window).
FUSION_RANDOM_WALK = 1e-3


@dataclass
class WindowEstimate:
    """The identification of one window."""

    index: int
    window_start: float
    window_end: float
    algorithm: str
    parameters: np.ndarray
    fitness: float
    evaluations: int
    iterations: int
    wall_s: float
    standard_errors: np.ndarray = None
    history_iteration: np.ndarray = None
    history_evaluations: np.ndarray = None
    info: dict = field(default_factory=dict)
    #: 1-sigma of the identifiable sums a12 + a21, a13 + a22 (:data:`~.parameters.SUM_NAMES`)
    #: from the information matrix of the sum, finite where their parts are inf.
    sum_standard_errors: np.ndarray = None
    #: The 14 identifiable quantities (:mod:`.identifiable`) and their covariance (14, 14),
    #: what :class:`EstimateFusion` fuses (None without uncertainty).
    identifiable_covariance: np.ndarray = None
    #: ``identifiable_covariance`` in the parts :class:`EstimateFusion` treats apart
    #: (:class:`~.fusion.ErrorBudget`; None: all of it the window's own).
    budget: ErrorBudget = None

    @property
    def identifiable(self):
        """Return q (14,) of the estimate."""
        return to_identifiable(self.parameters)


def identify_window(times, states, inputs, *, algorithm='lfpio', seed=1, index=0,
                    population=50, iterations=50, max_evaluations=None, initial=None,
                    callback=None, uncertainty=True, fixed_matrix=None, imu=None, segment=None,
                    sensors=None, a_priori=DEFAULT_APRIORI, **options):
    """Identify a11..a62 from one window of measured states (n, 10) and inputs (n, 3).

    ``seed`` is used as given (pass :func:`window_seed` for flights).  ``callback(iteration,
    best_fitness, evaluations)`` returning True stops the optimiser early (used on shutdown).
    ``segment``: samples per restart of the stabilised fitness (None: the paper's fitness (15)
    for the optimisers, :data:`~.pipeline.DEFAULT_SEGMENT` for ``pipeline``).  ``imu`` (n, 6):
    the window's IMU samples, needed by :data:`IMU_ALGORITHMS` (ValueError, one line, without),
    with ``sensors``, what the identifier is told of its sensors
    (:class:`~.sensor_knowledge.SensorKnowledge`, None: the IMU noise and the air data's from
    the data) and ``a_priori`` its :class:`~.a_priori.AprioriModel`; ``fixed_matrix`` for
    them overrides the a-priori model's fixed part of K in the output-error stages.
    ``population``, ``iterations``,
    ``max_evaluations``, ``initial`` and ``callback`` apply to the optimisers and ``lm``;
    ``pipeline`` runs its own stages' settings (:func:`~.pipeline.identify_window_pipeline`).
    """
    if algorithm not in ALGORITHMS:
        raise ValueError(f'unknown algorithm {algorithm!r}; choose from {list(ALGORITHMS)}')
    times = np.asarray(times, dtype=float)
    dt = sample_spacing(times)
    if algorithm in IMU_ALGORITHMS:
        sensors = sensor_knowledge() if sensors is None else sensors
        return _identify_with_imu(algorithm, times, states, inputs, imu, dt, fixed_matrix,
                                  seed=seed, index=index, segment=segment, sensors=sensors,
                                  a_priori=a_priori)
    fixed = preset_model()[1] if fixed_matrix is None else fixed_matrix
    window = WindowFitness(states, inputs, dt, fixed, segment=segment)
    started = time.perf_counter()
    if algorithm == 'lm':
        result = output_error_lm(window.residuals, LOWER_BOUNDS, UPPER_BOUNDS, seed=seed,
                                 max_evaluations=max_evaluations, initial=initial,
                                 callback=callback, **options)
    else:
        result = minimise(algorithm, window, LOWER_BOUNDS, UPPER_BOUNDS, seed=seed,
                          population=population, iterations=iterations,
                          max_evaluations=max_evaluations, initial=initial, callback=callback,
                          **options)
    wall = time.perf_counter() - started
    errors = sum_errors = q_covariance = None
    info = dict(result.info)
    if uncertainty:
        crb, q_covariance = output_error_bounds(window, result.best_parameters)
        errors, sum_errors = crb.standard_errors, crb.combination_errors
        info['condition_number'] = crb.condition_number
    return WindowEstimate(index, float(times[0]), float(times[-1]), algorithm,
                          np.asarray(result.best_parameters, dtype=float),
                          float(result.best_fitness), int(result.evaluations),
                          int(result.iterations), wall, errors, result.history_iteration,
                          result.history_evaluations, info, sum_errors, q_covariance)


def _identify_with_imu(algorithm, times, states, inputs, imu, dt, fixed, *, seed, index,
                       segment, sensors, a_priori):
    """Equation error or the default pipeline on one window, as a :class:`WindowEstimate`."""
    if imu is None:
        raise ValueError(f'{algorithm} needs IMU samples (/reentry/imu) and this telemetry has '
                         'none; use --algorithm lfpio, pio, de, scipy_de or lm')
    imu = np.asarray(imu, dtype=float)
    if imu.shape != (len(times), N_IMU_CHANNELS) or not np.all(np.isfinite(imu)):
        missing = int(np.count_nonzero(~np.all(np.isfinite(imu), axis=-1)))
        raise ValueError(f'{algorithm} needs an IMU sample at every stamp of the window: '
                         f'{missing} of {len(times)} missing')
    segment = DEFAULT_SEGMENT if segment is None and algorithm in ('pipeline', 'fem') else segment
    if algorithm == 'pipeline':
        result = identify_window_pipeline(times, states, inputs, imu, sensors, seed=seed,
                                          index=index, a_priori=a_priori, fixed_matrix=fixed,
                                          segment=segment)
        return WindowEstimate(index, result.window_start, result.window_end, algorithm,
                              result.parameters, result.fitness, result.evaluations, 0,
                              result.wall_s, result.standard_errors,
                              info={'stage': result.stage, **result.info},
                              sum_standard_errors=result.sum_standard_errors,
                              identifiable_covariance=result.covariance,
                              budget=result.budget)
    if algorithm == 'fem':
        try:
            return _identify_filter_error(times, states, inputs, imu, dt, fixed, seed=seed,
                                          index=index, segment=segment, sensors=sensors,
                                          a_priori=a_priori)
        except FilterErrorFailed as exc:    # the window is published from equation error
            estimate = _equation_error_window(algorithm, times, states, inputs, imu, dt,
                                              fixed, index=index, segment=segment,
                                              sensors=sensors, a_priori=a_priori)
            estimate.info['filter_error_failed'] = str(exc)
            estimate.info['reason'] = '; '.join(filter(None, [
                f'filter error failed: {exc}; equation error published',
                estimate.info.get('reason', '')]))
            return estimate
    return _equation_error_window(algorithm, times, states, inputs, imu, dt, fixed,
                                  index=index, segment=segment, sensors=sensors,
                                  a_priori=a_priori)


def _equation_error_window(algorithm, times, states, inputs, imu, dt, fixed, *, index, segment,
                           sensors, a_priori):
    """Equation error on one window (:func:`~.equation_error.equation_error`)."""
    started = time.perf_counter()
    ee = equation_error(states, inputs, imu, dt, sensors, a_priori=a_priori)
    parameters = to_parameters(ee.identifiable, ee.info['split'])
    errors, sum_errors = published_uncertainty(ee.covariance)
    fixed = ee.info['fixed'] if fixed is None else fixed
    fitness = float(WindowFitness(states, inputs, dt, fixed, segment=segment)(
        parameters[None, :])[0])
    return WindowEstimate(index, float(times[0]), float(times[-1]), algorithm, parameters,
                          fitness, 1, 0, time.perf_counter() - started, errors,
                          info={'stage': 'ee', **ee.info, **adequacy_info(ee, sensors)},
                          sum_standard_errors=sum_errors,
                          identifiable_covariance=ee.covariance,
                          budget=ee.budget)


def _identify_filter_error(times, states, inputs, imu, dt, fixed, *, seed, index, segment,
                           sensors, a_priori):
    """Filter error on one window (:func:`~.filter_error.filter_error`), a WindowEstimate."""
    result = filter_error(states, inputs, imu, dt, sensors, a_priori=a_priori, seed=seed)
    split = result.info['split']
    parameters = to_parameters(result.identifiable, split)
    errors, sum_errors = published_uncertainty(result.covariance)
    fixed = result.info['fixed'] if fixed is None else fixed
    fitness = float(WindowFitness(states, inputs, dt, fixed, segment=segment)(
        parameters[None, :])[0])
    channels = {'airspeed': 0, 'angle_of_attack': 2, 'sideslip_angle': 3}
    info = {**result.info, 'stage': 'fem', 'whiteness_p': result.whiteness_p,
            'adequate': result.adequate, 'sensor_source': sensors.source,
            'sensor_warnings': sensors.warnings, 'process_std': result.process_std,
            'noise_std': result.noise_std, 'biases': result.biases,
            'noise': {name: (float(result.noise_std[i]), 'estimated')
                      for name, i in channels.items()}}
    return WindowEstimate(index, float(times[0]), float(times[-1]), 'fem', parameters,
                          fitness, result.evaluations, 0, result.wall_s, errors, info=info,
                          sum_standard_errors=sum_errors,
                          identifiable_covariance=result.covariance)


def fusion_filter(random_walk=FUSION_RANDOM_WALK, a_priori=DEFAULT_APRIORI):
    """Return the :class:`~.fusion.WindowFusion` of the 14 identifiable quantities.

    Random-walk 1-sigma per window: ``random_walk`` x |q of the preset model| (the vehicle's
    a-priori aerodynamic data, known before the flight, never the truth); one trend factor per
    term of the a-priori database's build-up (:meth:`~.a_priori.AprioriModel.build_up`), prior
    1-sigma its ``variation_uncertainty``.
    """
    reference = to_identifiable(preset_model()[0])
    return WindowFusion(N_IDENTIFIABLE, random_walk * np.abs(reference),
                        trends=a_priori.build_up_terms,
                        trend_std=a_priori.variation_uncertainty)


class EstimateFusion:
    """The fused estimate of a flight's windows (:class:`~.fusion.WindowFusion`).

    The 14 identifiable quantities follow a random walk with 1-sigma
    :data:`FUSION_RANDOM_WALK` x |q of the preset model| per window, and move between windows
    as the a-priori database's build-up terms do at the windows' operating points, each term
    scaled by a trend factor the filter learns; each window's estimate and
    its covariance is one measurement.  :meth:`update` returns the fused estimate after that
    window as a :class:`WindowEstimate` (algorithm ``fused_<method>``; fitness: the fused
    parameters' fitness on that window, with the window's ``segment``; evaluations: the windows
    fused so far), or None while no window has been accepted.  A window without a finite,
    positive-definite covariance is rejected and counted (``rejected``); the changes of the
    vehicle the innovation test detects are counted (``changes``); :meth:`reset` starts over.
    """

    def __init__(self, random_walk=FUSION_RANDOM_WALK, a_priori=DEFAULT_APRIORI):
        self._fusion = fusion_filter(random_walk, a_priori)
        self.a_priori = a_priori
        self._terms = None

    @property
    def rejected(self):
        """Return the windows rejected so far."""
        return self._fusion.rejected

    @property
    def windows(self):
        """Return the windows fused so far."""
        return self._fusion.windows

    @property
    def changes(self):
        """Return the changes of the vehicle detected so far (:mod:`.fusion`)."""
        return self._fusion.changes

    def reset(self):
        """Forget the windows fused (a new flight, a replay restarted, other settings)."""
        self._fusion.reset()
        self._terms = None

    def fuse(self, identifiable, covariance, budget=None, centre=None):
        """Fuse a window's q (14,), its covariance and budget; return the :class:`FusedEstimate`.

        ``centre`` (10,): the window's mean features (equation error's expansion point, None:
        unknown); the change of the build-up terms from the last window's to this one's is
        the fusion's drift (:mod:`.fusion`).
        """
        terms = None if centre is None else self.a_priori.build_up(centre)
        drift = None if terms is None or self._terms is None else terms - self._terms
        fused = self._fusion.update(identifiable, covariance, budget, drift)
        if terms is not None:
            self._terms = terms
        return fused

    def update(self, estimate, times, states, inputs, segment=None, fixed_matrix=None):
        """Fuse ``estimate`` of the window (times, states, inputs); return the fused estimate.

        The a-priori build-up terms' change between this window's operating point and the
        last one's is the fusion's drift (:mod:`.fusion`), where the estimates say
        (``info['centre']``, equation error's expansion point).
        """
        started = time.perf_counter()
        if estimate.identifiable_covariance is None:
            self._fusion.rejected += 1
            fused = None
        else:
            fused = self.fuse(estimate.identifiable, estimate.identifiable_covariance,
                              estimate.budget, estimate.info.get('centre'))
        if fused is None or fused.estimate is None:
            return None
        # a21, a22 as the window's own estimate splits them (the a-priori model's convention)
        parameters = to_parameters(fused.estimate, estimate.parameters)
        errors, sum_errors = published_uncertainty(fused.covariance)
        if segment is None and estimate.algorithm == 'pipeline':
            segment = DEFAULT_SEGMENT
        fixed = preset_model()[1] if fixed_matrix is None else fixed_matrix
        window = WindowFitness(states, inputs, sample_spacing(times), fixed, segment=segment)
        fitness = float(window(parameters[None, :])[0])
        return WindowEstimate(estimate.index, estimate.window_start, estimate.window_end,
                              f'fused_{estimate.algorithm}', parameters, fitness,
                              fused.windows, 0, time.perf_counter() - started, errors,
                              info={'rejected': fused.rejected, 'changes': fused.changes,
                                    'innovation_chi2': fused.innovation_chi2},
                              sum_standard_errors=sum_errors,
                              identifiable_covariance=fused.covariance)


def warm_up(algorithm='lfpio', length=DEFAULT_WINDOW_LENGTH, sample_period=DEFAULT_SAMPLE_PERIOD,
            uncertainty=True, callback=None):
    """Compile (or load from numba's cache) the kernels ``algorithm`` runs; return the wall s.

    Identifies one window of ``length`` samples of trimmed level flight (no input) with a
    population of 4 for one iteration, and with ``uncertainty`` the Cramer-Rao bounds (which
    run the trajectory kernel), so no later window's wall time includes the compilation.
    Its numbers are thrown away; it draws from its own seed and changes no later result.
    The methods that need an IMU warm up LFPIO and the Cramer-Rao bounds on the stabilised
    fitness (their kernels; a steady flight does not determine equation error), ``fem`` the
    filter's kernel too.
    """
    started = time.perf_counter()
    n = int(length)
    segment = None
    if algorithm == 'fem':
        warm_up_filter_error(n, float(sample_period))
    if algorithm in IMU_ALGORITHMS:
        algorithm, segment, uncertainty = 'lfpio', DEFAULT_SEGMENT, True
    identify_window(np.arange(n) * float(sample_period), np.tile(trim().state, (n, 1)),
                    np.zeros((n, N_INPUTS)), algorithm=algorithm, seed=0, population=4,
                    iterations=1, max_evaluations=None, callback=callback,
                    uncertainty=uncertainty, segment=segment)
    return time.perf_counter() - started


def identify_flight(flight, *, algorithm='lfpio', seed=1, length=DEFAULT_WINDOW_LENGTH,
                    hop=DEFAULT_WINDOW_LENGTH, progress=None, sensor_spec=None,
                    on_failure=None, **options):
    """Identify every complete window of a :class:`~.telemetry.Flight`; yields WindowEstimates.

    Windows never span a gap in the samples (:func:`contiguous_window_starts`); each gets the
    seed :func:`window_seed` (seed, its start time) and the flight's IMU samples, if any, with
    what the identifier knows of the sensors: the flight's IMU covariances
    (``flight.imu_noise_std``) and ``sensor_spec`` (a :class:`~..model.sensors.SensorModel`
    or None; :func:`~.sensor_knowledge.sensor_knowledge`), unless ``sensors`` (a
    :class:`~.sensor_knowledge.SensorKnowledge`) is given, with the air data's lag as the
    windows so far show it (:class:`~.sensor_knowledge.FlightSensors`).  With ``on_failure``,
    a window that cannot be identified (ValueError: IMU samples missing, a window that does not
    determine the quantities) is reported as ``on_failure(index, start time, reason)`` and
    skipped, and the flight goes on; without it, the error is raised.
    """
    starts, _ = contiguous_window_starts(flight.time, length, hop)
    known = options.pop('sensors', None)
    known = FlightSensors(sensor_knowledge(flight.imu_noise_std, sensor_spec)
                          if known is None else known)
    for w, start in enumerate(starts):
        stop = start + length
        imu = None if flight.imu is None else flight.imu[start:stop]
        sensors = None
        if imu is not None and algorithm in IMU_ALGORITHMS:
            sensors = known.for_window(flight.states[start:stop], flight.inputs[start:stop],
                                       imu, sample_spacing(flight.time[start:stop]))
        try:
            estimate = identify_window(flight.time[start:stop], flight.states[start:stop],
                                       flight.inputs[start:stop], algorithm=algorithm,
                                       seed=window_seed(seed, flight.time[start]), index=w,
                                       imu=imu, sensors=sensors, **options)
        except ValueError as exc:
            if on_failure is None:
                raise
            on_failure(w, float(flight.time[start]), str(exc))
            continue
        if progress is not None:
            progress(estimate)
        yield estimate
