"""Filter error on one window: a Kalman filter in the loop, process noise among the unknowns.

The maximum-likelihood filter-error method of flight testing (Maine and Iliff, NASA RP-1168,
ch. 7; Jategaonkar, *Flight Vehicle System Identification*, 2nd ed., ch. 5, the FVSysID
``ml_fem``): where output error integrates the model open loop, so that turbulence and an
unstable short period carry its outputs away from the measured ones, filter error predicts
each sample from the previous ones through a steady-state Kalman filter, so the model is
corrected by the data at every step and the cost is the likelihood of the innovations.

**Model** (:func:`linearised_window`, an :class:`AffineModel`).  The reduced model (4) with the
identifier's a-priori fixed entries of K, eqs. (1)-(2), linearised about the window's mean
measured state and inputs: states z = (V_a, gamma, alpha, beta, mu, p, q, r) - their means (chi
and h do not act on the others within a window; h stays at its mean); inputs v = (delta_e,
delta_a, delta_r) - their means; outputs y = the eight states and the IMU's specific force
(f_x, f_y, f_z):

    z' = f0 + A z + B v + E w,   y = h0 + C z + D v + b + e.

The aerodynamics are linear in K and K is affine in the 14 identifiable quantities q, so every
matrix is exactly affine in q: M(q) = M_0 + sum_i q_i M_i, built once per window; a candidate's
system then costs a contraction, no model evaluation.  Discretised exactly with the inputs held
over a sample (``expm`` of the augmented matrix).  w: process noise, six white inputs
(:data:`PROCESS_NAMES`): the wind's acceleration, entering the air-relative states through
eq. (8)'s projection E (the model's own derivatives), and an angular acceleration on each rate
(what the moments miss), their 1-sigma levels unknowns; e: measurement noise, diagonal R; b: a
constant bias per output (:data:`BIASED_OUTPUTS`).

**Filter** (:mod:`~..numerics.kalman`): the predicted covariance P of the discrete algebraic
Riccati equation P = Phi P Phi^T + Q - Phi P C^T (C P C^T + R)^-1 C P Phi^T by the
structure-preserving doubling algorithm (Chu et al., SIAM J. Matrix Anal. Appl. 26, 2004),
checked against ``scipy.linalg.solve_discrete_are``; innovation covariance G = C P C^T + R,
gain K = P C^T G^-1.  The book's K C <= 1 constraint holds by construction: R is estimated
itself and kept positive, so G > C P C^T.

**Cost** (:class:`FilterErrorFitness`): the negative log-likelihood of the innovations,
J = 1/2 sum_k (nu_k^T G^-1 nu_k + ln det G), with the biases b concentrated out (the innovations
are affine in b for a given filter: generalised least squares in closed form), for given R.
R by the relaxation step of the book: after each minimisation, R = diag(mean nu nu^T - C P C^T),
kept above a floor, and kept only where it lowers J.  Evaluated for a whole population in one
batched call of the compiled kernel, no Python per candidate.

**Estimation** (:func:`filter_error`): LFPIO (eqs. (12)-(14)) searches q and the process noise
globally in a box, then Fisher scoring with Levenberg damping refines (derivatives by central
differences in one batched call, the damped steps in another), then R; repeated until R
settles.  Covariance: the inverse of the Fisher information sum_k S_k^T G^-1 S_k +
(n - 1)/2 tr(G^-1 G_i G^-1 G_j) (S_k = d nu_k / d theta of the profiled innovations, so the
biases' uncertainty is in it), never smaller, quantity by quantity, than the
coloured-residual bound of the whitened innovations
(:func:`~.adequacy.coloured_residual_covariance`).
"""
import time
from dataclasses import dataclass, field

import numpy as np

from ..model.aerodynamics import coefficient_matrix
from ..model.dynamics import N_WIND_INPUTS, state_derivative
from ..model.parameters import (IDENTIFIABLE_NAMES, LOWER_IDENTIFIABLE, N_IDENTIFIABLE,
                                to_identifiable, to_parameters, UPPER_IDENTIFIABLE)
from ..model.sensors import AIR_DATA_NOISE_STD, coefficients, IMU_NOISE_STD, imu_sample
from ..model.telemetry import N_INPUTS, N_STATES
from ..simulation.truth import operating_point
from ..simulation.trim import trim
from .a_priori import DEFAULT_APRIORI, preset_model
from .adequacy import (coloured_residual_covariance, INADEQUATE_FACTOR, whiteness,
                       WHITENESS_LEVEL)
from ..numerics.kalman import batch_filter_cost
from .optimisers import minimise

#: The model's states, as channels of the telemetry state vector: V_a, gamma, alpha, beta, mu,
#: p, q, r.
STATE_CHANNELS = (0, 2, 3, 4, 5, 6, 7, 8)
N_MODEL_STATES = len(STATE_CHANNELS)
#: The outputs: the eight states, then the IMU's specific force f_x, f_y, f_z (ft/s^2).
OUTPUT_NAMES = ('airspeed', 'flight_path_angle', 'angle_of_attack', 'sideslip_angle',
                'bank_angle', 'roll_rate', 'pitch_rate', 'yaw_rate',
                'specific_force_x', 'specific_force_y', 'specific_force_z')
N_OUTPUTS = len(OUTPUT_NAMES)
#: Outputs with a constant bias among the unknowns: the air data and the accelerometers (the
#: sensors flight tests find biased; docs/sensors.md).
BIASED_OUTPUTS = (0, 2, 3, 8, 9, 10)
#: Stated measurement noise of each output when nothing is told (the realistic sensors).
DEFAULT_NOISE_STD = np.concatenate([AIR_DATA_NOISE_STD[list(STATE_CHANNELS)], IMU_NOISE_STD[:3]])
#: The process-noise inputs: the wind's acceleration (north, east, down; ft/s^2), entering the
#: air-relative states as eq. (8) says (the turbulence), and an angular acceleration on each
#: rate (rad/s^2: what the model's moments miss).
PROCESS_NAMES = ('wind_rate_north', 'wind_rate_east', 'wind_rate_down',
                 'roll_acceleration', 'pitch_acceleration', 'yaw_acceleration')
#: Scale of each process-noise input's 1-sigma (its units x sqrt(s)): the search runs over
#: log10(sigma / scale) in :data:`PROCESS_BOX`.
PROCESS_SCALE = np.array([1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3])
PROCESS_BOX = (-4.0, 3.0)
#: Measurement noise is never estimated below this fraction of the stated level.
NOISE_FLOOR = 0.1
_STATE_STEP = np.array([0.1, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5])
_NO_WIND = np.zeros(N_WIND_INPUTS)


def _responses(state, inputs, matrix, wind=_NO_WIND):
    """Return (x' of the model states (8,), specific force (3,)) of the reduced model."""
    derivative = np.empty(N_STATES)
    state_derivative(state, coefficients('reduced', matrix, state, inputs), wind, derivative)
    return derivative[list(STATE_CHANNELS)], imu_sample('reduced', matrix, state, inputs)[:3]


def process_input(state, matrix):
    """Return E (8, 6): how each process-noise input (:data:`PROCESS_NAMES`) enters z'."""
    e = np.zeros((N_MODEL_STATES, len(PROCESS_NAMES)))
    still = np.zeros(N_INPUTS)
    calm = _responses(state, still, matrix)[0]
    for j in range(3):
        wind = _NO_WIND.copy()
        wind[j] = 1.0
        e[:, j] = _responses(state, still, matrix, wind)[0] - calm
    for j, channel in enumerate((5, 6, 7)):     # p, q, r of the model states
        e[channel, 3 + j] = 1.0
    return e


def _linear_system(state, inputs, matrix):
    """Return (f0 (8,), A (8, 8), B (8, 3), h0 (11,), C (11, 8), D (11, 3)) at (state, inputs).

    h0 is the specific force's part; the state outputs' are zero (the deviations' own means
    are subtracted from the data).
    """
    f0, force0 = _responses(state, inputs, matrix)
    a, c = np.zeros((N_MODEL_STATES, N_MODEL_STATES)), np.zeros((N_OUTPUTS, N_MODEL_STATES))
    c[:N_MODEL_STATES] = np.eye(N_MODEL_STATES)
    for j, channel in enumerate(STATE_CHANNELS):
        plus, minus = state.copy(), state.copy()
        plus[channel] += _STATE_STEP[j]
        minus[channel] -= _STATE_STEP[j]
        (fp, gp), (fm, gm) = _responses(plus, inputs, matrix), _responses(minus, inputs, matrix)
        a[:, j] = (fp - fm) / (2 * _STATE_STEP[j])
        c[N_MODEL_STATES:, j] = (gp - gm) / (2 * _STATE_STEP[j])
    b, d = np.zeros((N_MODEL_STATES, N_INPUTS)), np.zeros((N_OUTPUTS, N_INPUTS))
    for j in range(N_INPUTS):
        plus, minus = inputs.copy(), inputs.copy()
        plus[j] += 0.01
        minus[j] -= 0.01
        (fp, gp), (fm, gm) = _responses(state, plus, matrix), _responses(state, minus, matrix)
        b[:, j] = (fp - fm) / 0.02
        d[N_MODEL_STATES:, j] = (gp - gm) / 0.02
    h0 = np.concatenate([np.zeros(N_MODEL_STATES), force0])
    return f0, a, b, h0, c, d


@dataclass
class AffineModel:
    """A window's data and a linear model whose matrices are affine in the parameters.

    Each of ``f0`` (1+P, n), ``a`` (1+P, n, n), ``b`` (1+P, n, m), ``h0`` (1+P, p), ``c``
    (1+P, p, n), ``d`` (1+P, p, m) holds the part at zero parameters, then the part per unit
    of each parameter (module docstring, "Model"); ``outputs`` (samples, p) and ``inputs``
    (samples, m) are the data as deviations from the point the model is linearised about, the
    first n outputs the states; ``dt`` s.
    """

    f0: np.ndarray
    a: np.ndarray
    b: np.ndarray
    h0: np.ndarray
    c: np.ndarray
    d: np.ndarray
    outputs: np.ndarray
    inputs: np.ndarray
    dt: float
    process_input: np.ndarray = None    # E (n, r); None: one input per state (identity)

    def __post_init__(self):
        if self.process_input is None:
            self.process_input = np.eye(self.a.shape[1])
        for name in ('f0', 'a', 'b', 'h0', 'c', 'd', 'outputs', 'inputs', 'process_input'):
            setattr(self, name, np.ascontiguousarray(getattr(self, name), dtype=float))
        if len(self.outputs) < 3 or len(self.inputs) != len(self.outputs):
            raise ValueError('a window needs at least 3 samples of outputs and inputs')
        if not (np.all(np.isfinite(self.outputs)) and np.all(np.isfinite(self.inputs))):
            raise ValueError('window contains non-finite samples')

    @property
    def n_parameters(self):
        """Return the number of parameters the matrices are affine in."""
        return len(self.a) - 1

    @property
    def n_states(self):
        """Return the number of states of the model."""
        return self.a.shape[1]

    @property
    def n_process(self):
        """Return the number of process-noise inputs."""
        return self.process_input.shape[1]


def linearised_window(states, inputs, imu, dt, fixed_matrix, split):
    """Return the :class:`AffineModel` of a window of the reentry vehicle, affine in q.

    ``states`` (n, 10), ``inputs`` (n, 3) deg, ``imu`` (n, 6), ``dt`` s; ``fixed_matrix``
    (6, 10) the a-priori fixed part of K, ``split`` (16,) completes q to a11..a62.  The model is
    linearised about the window's mean state and inputs (module docstring, "Model").
    """
    states, inputs, imu = (np.asarray(a, dtype=float) for a in (states, inputs, imu))
    if states.ndim != 2 or states.shape[1] != N_STATES or len(states) < 3:
        raise ValueError(f'states must have shape (n >= 3, {N_STATES}), not {states.shape}')
    if inputs.shape != (len(states), N_INPUTS) or imu.ndim != 2 or len(imu) != len(states):
        raise ValueError('states, inputs and imu must have one row per sample')
    if not all(np.all(np.isfinite(a)) for a in (states, inputs, imu)):
        raise ValueError('window contains non-finite samples')
    state_mean, input_mean = states.mean(axis=0), inputs.mean(axis=0)
    measured = np.hstack([states[:, list(STATE_CHANNELS)], imu[:, :3]])
    output_mean = np.concatenate([state_mean[list(STATE_CHANNELS)], np.zeros(3)])
    basis = np.vstack([np.zeros(N_IDENTIFIABLE), np.eye(N_IDENTIFIABLE)])
    systems = [_linear_system(state_mean, input_mean,
                              coefficient_matrix(to_parameters(q, split), fixed_matrix))
               for q in basis]
    parts = [np.stack(arrays) for arrays in zip(*systems)]
    for part in parts:
        part[1:] -= part[0]
    reference = coefficient_matrix(to_parameters(np.zeros(N_IDENTIFIABLE), split), fixed_matrix)
    return AffineModel(*parts, measured - output_mean, inputs - input_mean, float(dt),
                       process_input(state_mean, reference))


@dataclass
class Innovations:
    """The filter's run of a batch of candidates (:meth:`FilterErrorFitness.innovations`)."""

    cost: np.ndarray             # (N,) the negative log-likelihood
    innovations: np.ndarray      # (N, n - 1, p), samples 1..n-1, biases removed
    covariance: np.ndarray       # (N, p, p) G = C P C^T + R
    predicted_output_covariance: np.ndarray  # (N, p, p) C P C^T
    biases: np.ndarray           # (N, p)


class FilterErrorFitness:
    """The filter-error cost of one :class:`AffineModel` for a batch of candidates.

    A candidate is (parameters (P,), log10 of each process-noise input's 1-sigma /
    ``process_scale``);
    ``noise_std`` (p,) the measurement noise R^1/2 (the relaxation updates it); ``biased`` the
    outputs whose bias is concentrated out.  Candidates (N, P + n) -> cost (N,); a candidate
    without a likelihood (singular or non-finite) costs inf.
    """

    deterministic = True

    def __init__(self, model, noise_std, process_scale, biased):
        self.model = model
        self.noise_std = np.ascontiguousarray(noise_std, dtype=float)
        self.process_scale = np.ascontiguousarray(process_scale, dtype=float)
        self.biased = np.ascontiguousarray(biased, dtype=np.int64)

    def __call__(self, candidates):
        """Return the cost (N,) of candidates (N, P + n)."""
        return self.innovations(candidates).cost

    def innovations(self, candidates):
        """Run the steady-state filter for every candidate; return :class:`Innovations`."""
        m = self.model
        theta = np.ascontiguousarray(np.atleast_2d(candidates), dtype=float)
        return Innovations(*batch_filter_cost(
            theta, m.n_parameters, m.f0, m.a, m.b, m.h0, m.c, m.d, m.outputs, m.inputs, m.dt,
            self.noise_std, m.process_input, self.process_scale, self.biased))


def stated_noise(sensors):
    """Return the stated measurement noise (11,) of the outputs; unstated channels default."""
    if sensors is None:
        return DEFAULT_NOISE_STD.copy()
    stated = np.concatenate([np.asarray(sensors.state_noise_std)[list(STATE_CHANNELS)],
                             np.asarray(sensors.imu_noise_std)[:3]])
    return np.where(stated > 0, stated, DEFAULT_NOISE_STD)


def _relaxed_noise(run, floor):
    """Return R^1/2 from the innovations: diag(mean nu nu^T - C P C^T), kept above ``floor``."""
    nu = run.innovations[0]
    moment = np.mean(nu ** 2, axis=0) - np.diag(run.predicted_output_covariance[0])
    return np.sqrt(np.maximum(moment, floor ** 2))


#: Levenberg damping factors tried side by side in each scoring iteration (one batch).
DAMPING = (1e-6, 1e-4, 1e-2, 1.0, 1e2)


@dataclass
class _Local:
    """The likelihood at theta and its derivatives (:func:`_local`)."""

    cost: float
    gradient: np.ndarray         # (d,) of the cost
    information: np.ndarray      # (d, d) Fisher information
    sensitivity: np.ndarray      # (d, n - 1, p) d nu / d theta
    run: Innovations             # the batch; row 0 is theta


def _local(fitness, theta, steps):
    """Return the cost, gradient and Fisher information at theta (one batch of 2d + 1).

    Central differences; information sum_k S_k^T G^-1 S_k + (n - 1)/2 tr(G^-1 G_i G^-1 G_j)
    (the innovations' and their covariance's parts, Maine and Iliff RP-1168 ch. 7).
    """
    d = len(theta)
    eye = np.diag(steps)
    run = fitness.innovations(np.vstack([theta[None, :], theta + eye, theta - eye]))
    cost = run.cost
    gradient = (cost[1:d + 1] - cost[d + 1:]) / (2 * steps)
    per_step = 0.5 / steps[:, None, None]
    sensitivity = (run.innovations[1:d + 1] - run.innovations[d + 1:]) * per_step
    try:
        if not (np.isfinite(cost[0]) and np.all(np.isfinite(run.covariance[0]))):
            raise np.linalg.LinAlgError('the filter diverged at theta')
        g_inv = np.linalg.inv(run.covariance[0])
    except np.linalg.LinAlgError:   # no derivatives here: the caller stops where it is
        nan = np.full(d, np.nan)
        return _Local(float('inf'), nan, np.full((d, d), np.nan), sensitivity, run)
    covariance_change = (run.covariance[1:d + 1] - run.covariance[d + 1:]) * per_step
    information = np.einsum('ikp,pq,jkq->ij', sensitivity, g_inv, sensitivity)
    weighted = g_inv[None] @ covariance_change
    information += 0.5 * run.innovations.shape[1] * np.einsum('ipq,jqp->ij', weighted, weighted)
    return _Local(float(cost[0]), gradient, information, sensitivity, run)


def _refine(fitness, theta, lower, upper, iterations, tolerance=1e-9):
    """Fisher scoring with Levenberg damping from theta, in the box; (theta, evaluations).

    Each iteration evaluates the derivatives in one batch and the steps of every damping
    factor of :data:`DAMPING` in another, and keeps the best step that lowers the cost.
    """
    steps = 1e-5 * (upper - lower)
    evaluations = 0
    for _ in range(iterations):
        here = _local(fitness, theta, steps)
        evaluations += 2 * len(theta) + 1
        if not (np.isfinite(here.cost) and np.all(np.isfinite(here.gradient))):
            break
        diagonal = np.maximum(np.diag(here.information), 1e-300)
        trials = np.array([np.clip(theta - np.linalg.solve(
            here.information + damping * np.diag(diagonal), here.gradient), lower, upper)
            for damping in DAMPING])
        costs = fitness(trials)
        evaluations += len(trials)
        best = int(np.argmin(costs))
        if not costs[best] < here.cost:
            break
        theta = trials[best]
        if here.cost - costs[best] <= tolerance * max(1.0, abs(here.cost)):
            break
    return theta, evaluations


def _first(run):
    """Return the :class:`Innovations` of a batch's first candidate alone."""
    return Innovations(*(array[:1] for array in (run.cost, run.innovations, run.covariance,
                                                 run.predicted_output_covariance, run.biases)))


def _covariance(fitness, theta, lower, upper):
    """Return (covariance, whiteness p per output, the filter's run) at theta.

    The covariance of theta is the inverse information, floored at the coloured-residual bound.
    """
    here = _local(fitness, theta, 1e-5 * (upper - lower))
    whitener = np.linalg.inv(np.linalg.cholesky(here.run.covariance[0]))
    white_nu = here.run.innovations[0] @ whitener.T                    # (n, p)
    white_s = np.einsum('ij,dkj->kid', whitener, here.sensitivity)    # (n, p, d)
    inverse = np.linalg.pinv(here.information, rcond=1e-12, hermitian=True)
    coloured = coloured_residual_covariance(
        inverse, [(white_s[:, i, :], white_nu[:, i]) for i in range(white_nu.shape[1])])
    scale = np.sqrt(np.maximum(1.0, np.diag(coloured) / np.maximum(np.diag(inverse), 1e-300)))
    p_values = np.array([whiteness(white_nu[:, i]).p_value for i in range(white_nu.shape[1])])
    return inverse * np.outer(scale, scale), p_values, _first(here.run)


@dataclass
class Estimate:
    """What :func:`estimate` finds: theta = (parameters, log10 process levels) and the rest."""

    theta: np.ndarray
    covariance: np.ndarray       # of theta
    noise_std: np.ndarray        # (p,) R^1/2, estimated
    run: Innovations             # the filter's run at theta
    whiteness_p: np.ndarray      # (p,)
    evaluations: int
    history: list


def estimate(model, noise_std, start, lower, upper, *, process_scale, biased,
             process_box=PROCESS_BOX, noise_floor=None, seed=1, population=10, iterations=4,
             refine_iterations=20, relaxations=3):
    """Filter error on an :class:`AffineModel` (module docstring, "Estimation").

    ``noise_std`` (p,) the first R^1/2 (``noise_floor`` (p,) the least it is relaxed to, None:
    :data:`NOISE_FLOOR` x ``noise_std``); ``start``, ``lower``, ``upper`` (P,) the first guess
    and the box of the parameters; the process levels start in the middle of their box.
    LFPIO (``population`` x ``iterations``, seeded; 0 iterations: none) searches on the first
    relaxation, Fisher scoring (:func:`_refine`) refines on every one.
    """
    noise = np.asarray(noise_std, dtype=float).copy()
    floor = NOISE_FLOOR * noise if noise_floor is None else np.asarray(noise_floor, dtype=float)
    n_process = model.n_process
    lower_t = np.concatenate([lower, np.full(n_process, process_box[0])])
    upper_t = np.concatenate([upper, np.full(n_process, process_box[1])])
    theta = np.concatenate([np.clip(start, lower, upper),
                            np.full(n_process, 0.5 * (process_box[0] + process_box[1]))])
    evaluations, history = 0, []
    for relaxation in range(relaxations):
        fitness = FilterErrorFitness(model, noise, process_scale, biased)
        if relaxation == 0 and iterations > 0:
            searched = minimise('lfpio', fitness, lower_t, upper_t, seed=seed,
                                population=population, iterations=iterations, initial=theta)
            evaluations += int(searched.evaluations)
            history.append(('lfpio', float(searched.best_fitness)))
            if searched.best_fitness < fitness(theta[None, :])[0]:
                theta = np.asarray(searched.best_parameters, dtype=float)
        theta, count = _refine(fitness, theta, lower_t, upper_t, refine_iterations)
        evaluations += count
        run = fitness.innovations(theta[None, :])
        history.append(('refined', float(run.cost[0])))
        updated = _relaxed_noise(run, floor)
        relaxed = FilterErrorFitness(model, updated, process_scale, biased)(theta[None, :])[0]
        evaluations += 1
        # the moment estimate of R is not the likelihood's own maximum (the gain depends on
        # R): it is kept only where it lowers the cost, so the relaxation never goes uphill
        if not relaxed < run.cost[0]:
            break
        settled = np.max(np.abs(updated / noise - 1.0)) < 0.05
        noise = updated
        if settled:
            break
    fitness = FilterErrorFitness(model, noise, process_scale, biased)
    covariance, p_values, run = _covariance(fitness, theta, lower_t, upper_t)
    return Estimate(theta, covariance, noise, run, p_values, evaluations, history)


class FilterErrorFailed(ValueError):
    """A window filter error cannot identify (the filter diverged); ``str`` is the reason."""


@dataclass
class FilterErrorResult:
    """The filter-error identification of one window of the reentry vehicle."""

    identifiable: np.ndarray     # (14,) q
    covariance: np.ndarray       # (14, 14)
    process_std: np.ndarray      # (6,) 1-sigma of each process-noise input (PROCESS_NAMES)
    noise_std: np.ndarray        # (11,) measurement noise per output, estimated
    biases: np.ndarray           # (11,) output biases (zero where not estimated)
    cost: float                  # negative log-likelihood at the estimate
    whiteness_p: np.ndarray      # (11,) Ljung-Box p-value of each output's innovations
    adequate: bool
    evaluations: int
    wall_s: float
    info: dict = field(default_factory=dict)


def filter_error(states, inputs, imu, dt, sensors=None, *, a_priori=DEFAULT_APRIORI,
                 start=None, lower=None, upper=None, **options):
    """Identify q of one window by filter error; returns a :class:`FilterErrorResult`.

    ``states`` (n, 10), ``inputs`` (n, 3) deg, ``imu`` (n, 6), ``dt`` s; ``sensors`` what the
    identifier is told of its sensors (:class:`~.sensor_knowledge.SensorKnowledge`: the start
    of R and its floor); ``a_priori`` the :class:`~.a_priori.AprioriModel`, expanded at the
    window's mean operating point for the fixed part of K; ``start`` (14,) the first guess of
    q (None: the a-priori model's); ``lower``, ``upper`` (14,) the box LFPIO searches (None:
    Table 2's); ``options`` to :func:`estimate` (seed, population, iterations, ...).
    """
    started = time.perf_counter()
    states, inputs = np.asarray(states, dtype=float), np.asarray(inputs, dtype=float)
    if not (np.all(np.isfinite(states)) and np.all(np.isfinite(inputs))
            and np.all(np.isfinite(imu))):
        raise ValueError('window contains non-finite samples')
    centre = operating_point(states, inputs)
    split, fixed = a_priori.expansion(centre)
    model = linearised_window(states, inputs, imu, dt, fixed, split)
    start = to_identifiable(split) if start is None else np.asarray(start, dtype=float)
    lower = LOWER_IDENTIFIABLE if lower is None else np.asarray(lower, dtype=float)
    upper = UPPER_IDENTIFIABLE if upper is None else np.asarray(upper, dtype=float)
    stated = stated_noise(sensors)
    try:
        found = estimate(model, stated, start, lower, upper, process_scale=PROCESS_SCALE,
                         biased=BIASED_OUTPUTS, **options)
    except np.linalg.LinAlgError as exc:    # no positive-definite innovation covariance
        raise FilterErrorFailed(f'the filter diverged at the estimate ({exc})') from None
    factor = found.noise_std / stated
    coloured = found.whiteness_p < WHITENESS_LEVEL
    poor = [OUTPUT_NAMES[i] for i in np.flatnonzero(coloured & (factor > INADEQUATE_FACTOR))]
    q = slice(0, N_IDENTIFIABLE)
    return FilterErrorResult(
        found.theta[q], found.covariance[q, q],
        PROCESS_SCALE * 10.0 ** found.theta[N_IDENTIFIABLE:], found.noise_std,
        found.run.biases[0], float(found.run.cost[0]), found.whiteness_p, not poor,
        found.evaluations, time.perf_counter() - started,
        {'names': IDENTIFIABLE_NAMES, 'history': found.history, 'start': start,
         'output_names': OUTPUT_NAMES, 'centre': centre, 'split': split, 'fixed': fixed,
         'variance_factor': factor,
         'reason': ('innovations larger than the sensors explain and coloured: '
                    + ', '.join(poor)) if poor else ''})


def warm_up_filter_error(length, dt):
    """Compile (or load from numba's cache) the filter's kernel on a steady window."""
    state = trim().state
    states = np.tile(state, (length, 1))
    inputs = np.zeros((length, N_INPUTS))
    imu = np.tile(imu_sample('reduced', preset_model()[1], state, inputs[0]), (length, 1))
    split, fixed = preset_model()
    model = linearised_window(states, inputs, imu, dt, fixed, split)
    theta = np.concatenate([to_identifiable(split), np.full(len(PROCESS_NAMES), PROCESS_BOX[0])])
    FilterErrorFitness(model, DEFAULT_NOISE_STD, PROCESS_SCALE, BIASED_OUTPUTS)(theta[None, :])
