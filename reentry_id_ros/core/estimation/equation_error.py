"""Equation-error identification of one window from the IMU and the air data (regression).

Nothing is integrated, so the open-loop instability of the airframe and the gusts do not bias the
estimate (the measured air-relative alpha, beta, V_a carry the wind as extra excitation).  The
equations are those of :mod:`.regression`: every measured force and moment coefficient of the
window, linear in the 60 entries of K.  The unknowns:

* the 14 identifiable quantities of eq. (4) (:mod:`~..model.parameters`), no prior;
* **the entries of K the identifier does not estimate**, as nuisance unknowns with the a-priori
  model's values at the window's operating point as prior means and its relative uncertainty
  as prior sigma (:class:`~.a_priori.AprioriModel`; SIDPAC ``lesq`` with p0): entries the
  database has at exactly zero (the symmetric airframe's cross terms) stay zero;
* a constant per moment and side-force equation (C_Y, C_l, C_n at zero features), free: what
  stays of a constant offset does not leak into the derivatives;
* **the database's higher orders**: per coefficient, its part beyond the window's model (the
  tangent and the second-order terms about the window's mean, :meth:`~.a_priori.AprioriModel.
  remainder`) is a regressor whose scale is a nuisance unknown, prior 1 at the trends' 1-sigma
  (100 %): the Keshmiri fit's alpha^3 and alpha^4 read as slope in windows whose alpha swings
  by degrees (a32 and a42 0.7-0.9 sigma off on average in strong winds, a32 covered in 77 % of
  the windows: docs/robustness.md), and a vehicle without them pulls the scale to 0;
* **sensor biases** (:class:`SensorKnowledge`) are *considered*, not estimated (Jategaonkar, ch.
  4, "consider parameters"): a constant offset of alpha, beta or an accelerometer axis of its
  stated 1-sigma moves the estimate by d q; d q d q^T is added to the covariance.  Within a
  window such an offset is hardly separable from the constants (estimated, it pulled the
  lift-curve slope with it: docs/robustness.md), so it widens a11, a31, a41 as much as it can
  move them, instead of biasing them.

V_a, alpha and beta are the flight-path reconstruction of :mod:`.reconstruction` where the
kinematics explain them (consistent with the IMU; in calm air much less noisy than measured).
V_a's noise reaches the Mach regressor, which barely moves in a window: measured, untold
airspeed noise of 5 ft/s left every calm-air window's lift constant and Mach slope 1.7 sigma
off the same way and the fused ones 3-7 sigma (the capped correction removes only part of an
attenuation that large); reconstructed, 0.0 sigma, and within 1.6 sigma fused.  Rows are
weighted by the IMU's noise, then by each equation's own residual RMS (a second pass).

**Noise.**  The air data's noise is taken as the larger of what was stated and what the data
show: for alpha the smaller of two upper bounds, the high-frequency content of the channel after
its kinematic prediction (:func:`~.reconstruction.high_frequency_noise`: turbulence counts
too) and the excess of the lift, drag and pitch residuals over what the IMU explains, the fit's
degrees of freedom taken out (model error counts too; each equation bounds it, the tightest
decides: :mod:`.air_data_noise`); beta likewise, with the high-frequency bound divided by
alpha's turbulence share (the Dryden lateral and vertical intensities are equal above 2,000 ft,
MIL-F-8785C); V_a by its high-frequency bound (its noise is ft/s, turbulence's part in it is
not alpha's share: divided by it, V_a's noise was a third of the sensor's in normal winds); the
altitude by its own (inertial, smooth over 0.2 s: its high frequencies are noise; 50 ft of
untold altitude noise, through the density of q_bar, made the same 1.7 sigma as 5 ft/s of
airspeed noise until it was measured).
:attr:`EquationErrorResult.noise` says which.

**Errors in variables.**  The regressors' noise biases least squares toward zero; the corrected
normal equations (X^T X - E[dX^T dX]) q = X^T z - E[dX^T dz] remove that to first order (method
of moments; Fuller, *Measurement Error Models*, 1987), with E[.] from the noise used (the
reconstructed channels' error less its window mean, which the constants take).  The spread of
the correction over the noise level's own uncertainty (+/-20 %) is added to the covariance.

**Covariance.**  Cov = M^-1 (sum_i g_i g_i^T + P^-1) M^-1: g_i = A^T dv/d(noise i) sigma_i, the
first-order propagation of every sensor channel's white noise at every sample through the
weighted residuals (exact for the gyro difference's MA(1), the alpha noise shared by lift and
pitch, the smoother's colour), P the priors.  Residuals larger than the sensors explain scale
their equation's part up by the a-posteriori variance factor, never down; the result is never
smaller, quantity by quantity, than Morelli's coloured-residual bound
(:func:`~.adequacy.coloured_residual_covariance`), so model-structure error widens the
interval.  The marginal covariance of the 14 quantities is published, with its parts
(``budget``, :class:`~.fusion.ErrorBudget`): the sensors' noise (with the variance factor),
the coloured-residual widening on top of it, and the errors common to the windows of a flight
(each a-priori error of a nuisance entry, each considered bias, the noise level's and the
corrections' uncertainty), one labelled 1-sigma move of the estimate each, so that fusion
carries every one of them through its weights.
"""
import functools
import time
from dataclasses import dataclass, field

import numpy as np
from threadpoolctl import threadpool_limits

from ..model.dynamics import aerodynamic_features
from ..model.aerodynamics import (coefficient_matrix, CY, C_ROLL, CN, F1, N_FEATURES,
                                  PARAMETER_SLOTS)
from ..model.parameters import IDENTIFIABLE_COLUMNS, IDENTIFIABLE_NAMES, N_IDENTIFIABLE
from ..model.telemetry import N_IMU_CHANNELS, N_STATES
from .a_priori import DEFAULT_APRIORI
from .air_data_noise import air_noise, kept_share, residual_noise
from .adequacy import coloured_residual_covariance, INADEQUATE_FACTOR, whiteness, WHITENESS_LEVEL
from .fusion import ErrorBudget
from .reconstruction import (air_data_delay, aligned, delay_scores, high_frequency_noise,
                             imu_high_frequency_noise, plausible_delays, Reconstruction)
from .regression import (checked_telemetry, design, equation_of_rows, EQUATIONS, N_ENTRIES,
                         row_noise, row_samples, sample_rows)
from .uncertainty import capped_correction, scaled_inverse

_DEG = np.pi / 180.0
#: Slot of vec(K) of each identifiable quantity (a sum's slot holds the sum).
IDENTIFIABLE_ENTRIES = [PARAMETER_SLOTS[j][0] * N_FEATURES + PARAMETER_SLOTS[j][1]
                        for j in IDENTIFIABLE_COLUMNS]
#: The free constants of the side-force and moment equations.
CONSTANT_ENTRIES = [row * N_FEATURES + F1 for row in (CY, C_ROLL, CN)]
#: Air-data channels whose white noise reaches the equations, is measured from the data and
#: whose errors in variables are corrected: V_a, alpha, beta, h.
AIR_CHANNELS = (0, 3, 4, 9)
#: Relative 1-sigma of the noise level itself, over which the errors-in-variables correction is
#: spread into the covariance.
NOISE_LEVEL_UNCERTAINTY = 0.2
RMS_FLOOR = 1e-3
#: Smallest IMU noise measured from the data (a noise-free simulation's IMU): ft/s^2, rad/s.
IMU_NOISE_FLOOR = np.array([1e-5, 1e-5, 1e-5, 1e-7, 1e-7, 1e-7])
#: The errors-in-variables correction removes at most this share of the information in any
#: direction; beyond it the direction is reported as undetermined rather than corrected.
CORRECTION_CAP = 0.5
#: ... and the band added to the covariance reaches this far (nearly the whole information).
CORRECTION_BAND = 0.95


@dataclass
class EquationErrorResult:
    """Equation-error estimate of one window (identifiable quantities q, order of names)."""

    identifiable: np.ndarray          # (14,)
    covariance: np.ndarray            # (14, 14), published (module docstring)
    #: the part from the sensors' white noise (a sample's error is independent of the others')
    noise_covariance: np.ndarray
    #: ``covariance`` in the parts fusion treats apart (:class:`~.fusion.ErrorBudget`): the
    #: noise, the structure widening, and the errors common to a flight's windows (the
    #: a-priori model's, the biases', the noise level's), each labelled
    budget: ErrorBudget
    residual_rms: np.ndarray          # (6,) residual RMS per equation, in units of the IMU noise
    variance_factor: np.ndarray       # (6,) sqrt(observed / predicted residual sum of squares)
    whiteness_p: np.ndarray           # (6,) Ljung-Box p-value per equation
    noise: dict                       # channel name -> (sigma used, where it came from)
    adequate: bool                    # False: residuals larger than explained and coloured
    reason: str                       # why not adequate ('' if adequate)
    wall_s: float
    info: dict = field(default_factory=dict)

    @property
    def standard_errors(self):
        """Return the 1-sigma of q (14,)."""
        return np.sqrt(np.diag(self.covariance))


@functools.lru_cache(maxsize=8)
def _parity_rows(n):
    """Return {parity: (rows, order, cells, starts)} of a window of ``n`` samples.

    The rows the samples of that parity enter, in order; the order that groups them by (sample,
    equation) cell, keeping their order within a cell; the cells; where each starts.
    """
    rows_of_sample, eq = sample_rows(n), equation_of_rows(n)
    out = {}
    for parity in (0, 1):
        samples = range(parity, n, 2)
        rows = np.concatenate([rows_of_sample[k] for k in samples])
        slot = np.concatenate([np.full(len(rows_of_sample[k]), i)
                               for i, k in enumerate(samples)])
        cell = slot * len(EQUATIONS) + eq[rows]
        order = np.argsort(cell, kind='stable')
        cells, starts = np.unique(cell[order], return_index=True)
        out[parity] = (rows, order, cells, starts)
    return out


class _Window:
    """The data of one window and what every design of it shares (reconstruction, layout)."""

    def __init__(self, states, inputs, imu, dt, sensors, a_priori, noise_std):
        self.states, self.inputs, self.imu, self.dt = states, inputs, imu, float(dt)
        self.n = len(states)
        self.reconstruction = Reconstruction.of_window(states, imu, dt, noise_std)
        features = np.empty((self.n, N_FEATURES))
        for k in range(self.n):
            aerodynamic_features(states[k], inputs[k], features[k])
        #: the operating point the a-priori model is expanded about (the window's mean)
        self.centre = features.mean(axis=0)
        self.split, fixed = a_priori.expansion(self.centre)
        self.fixed_matrix = fixed
        self.terms, curvature = a_priori.curvature(self.centre)
        matrix = coefficient_matrix(self.split, fixed)
        self.eq = equation_of_rows(self.n)
        self.parity_rows = _parity_rows(self.n)
        self.remainder = self._remainder_columns(a_priori, features, matrix, curvature)
        scales = self.remainder.shape[1]
        self.k0 = np.concatenate([matrix.ravel(), curvature, np.ones(scales)])
        size = len(self.k0)
        relative, variation = a_priori.prior_errors(self.k0[:N_ENTRIES], curvature)
        relative = np.concatenate([relative, np.zeros(scales)])
        variation = np.concatenate([variation, np.full(scales, a_priori.variation_uncertainty)])
        sigma = np.hypot(relative, variation)
        nuisance = [s for s in range(size) if s not in IDENTIFIABLE_ENTRIES
                    and s not in CONSTANT_ENTRIES and sigma[s] > 0]
        self.unknown = IDENTIFIABLE_ENTRIES + nuisance + CONSTANT_ENTRIES
        self.fixed = [s for s in range(size) if s not in self.unknown]
        prior = np.zeros(len(self.unknown))
        for i, s in enumerate(self.unknown):
            if s in nuisance:
                prior[i] = 1.0 / sigma[s] ** 2
        self.biases = sensors.biases()
        self.prior = prior
        #: {label: (index in unknown, signed 1-sigma)}: each a-priori error of a nuisance entry
        self.prior_errors = {}
        for i, s in enumerate(self.unknown):
            if s in nuisance:
                for kind, part in (('relative', relative[s]), ('variation', variation[s])):
                    if part != 0.0:
                        self.prior_errors[f'a_priori_{kind}_{s}'] = (i, part)
        self.prior_mean = self.k0[self.unknown]

    def _remainder_columns(self, a_priori, features, matrix, curvature):
        """Return the a-priori model's higher orders as regressors (m, R), one per coefficient.

        :meth:`~.a_priori.AprioriModel.remainder` per sample, taken to the rows as the constant
        feature's column of each coefficient is (a force row its sample's, a moment row the
        mean of its two samples'); coefficient r's column holds its own part only, and a
        coefficient whose remainder is nil has none.  Each column's scale is a nuisance unknown
        with prior 1 and the database's trends' 1-sigma, as its second-order terms have.
        """
        per_sample = a_priori.remainder(features, self.centre, matrix, self.terms, curvature)
        _, x = design(self.states, self.inputs, self.imu, self.dt, self.centre, self.terms)
        samples = np.zeros((len(self.eq), self.n))
        for k, rows in enumerate(sample_rows(self.n)):
            samples[rows, k] = 1.0
        samples /= samples.sum(axis=1, keepdims=True)
        constants = x[:, [row * N_FEATURES + F1 for row in range(per_sample.shape[1])]]
        columns = constants * (samples @ per_sample)
        return columns[:, np.any(columns != 0.0, axis=0)]

    def design(self, states, imu, reconstructed=False):
        """Return (z, X) of ``states``, ``imu`` (reconstructed here unless ``reconstructed``)."""
        if not reconstructed:
            states = self.reconstruction.apply(states, imu, self.dt)
        z, x = design(states, self.inputs, imu, self.dt, self.centre, self.terms)
        return z, np.hstack([x, self.remainder])

    def residual(self, states, imu, theta):
        """Return z - X k of the window's data ``states``, ``imu`` at unknowns ``theta``."""
        z, x = self.design(states, imu)
        k = self.k0.copy()
        k[self.unknown] = theta[:len(self.unknown)]
        return z - x @ k

    def columns(self, states=None, imu=None):
        """Return (y (m,), A (m, p)) of the window's data (or ``states``, ``imu``).

        y: the measured quantities less the fixed entries' part; A: the unknowns' regressors.
        """
        states = self.states if states is None else states
        imu = self.imu if imu is None else imu
        z, x = self.design(states, imu)
        return z - x[:, self.fixed] @ self.k0[self.fixed], x[:, self.unknown]

    def perturbed(self, state_channel, imu_channel, parity, sigma):
        """Return (states, imu) with every other sample of one channel moved by ``sigma``."""
        states, imu = self.states.copy(), self.imu.copy()
        if state_channel is not None:
            states[parity::2, state_channel] += sigma
        if imu_channel is not None:
            imu[parity::2, imu_channel] += sigma
        return states, imu


def _noise_channels(window, sensors):
    """Return the noise channels (state channel, IMU channel): air data, and the IMU's six.

    When the states' p, q, r are the gyro's samples (:mod:`~..model.sensors`), they are one
    channel with the gyro's.
    """
    tied = bool(np.array_equal(window.states[:, 6:9], window.imu[:, 3:6]))
    channels = [(c, None) for c in AIR_CHANNELS]
    channels += [(6 + c - 3 if tied and c >= 3 else None, c) for c in range(N_IMU_CHANNELS)]
    return channels


#: Reference step of each noise channel's finite differences (its typical sigma); the residuals'
#: changes are linear at this size and are scaled to the sigma used.
_STATE_STEP = np.array([1.0, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 2e-4, 2e-4, 2e-4, 10.0])
_IMU_STEP = np.array([0.01, 0.01, 0.01, 2e-4, 2e-4, 2e-4])


def _step(key):
    state_channel, imu_channel = key
    return _IMU_STEP[imu_channel] if imu_channel is not None else _STATE_STEP[state_channel]


def _sensitivities(window, theta, weights):
    """Return {channel: (2, m)}: the weighted residuals' change per unit noise sigma.

    Row 0 for the even samples moved, row 1 for the odd ones (every row sees one moved sample
    per pass: a sample enters its force rows and the two half-step moment rows around it).
    """
    base = window.residual(window.states, window.imu, theta) * weights
    out = {}
    for key in window.channels:
        step = _step(key)
        changes = np.zeros((2, len(base)))
        for parity in (0, 1):
            states, imu = window.perturbed(*key, parity, step)
            changes[parity] = (window.residual(states, imu, theta) * weights - base) / step
        out[key] = changes
    return out


def _noise_theta(theta, prior_mean):
    """Return the unknowns the published noise is propagated at: each the larger of the two.

    A noisy regressor's error moves the estimate by the true derivative times the error; an
    estimate the noise has attenuated toward zero understates that, and with it its own
    sigma, so that fusing windows weighed the most attenuated the most (`flight` sensors in
    normal winds: C_l,beta 20-50 % low in a window, fused 2-3 sigma low).  The larger of the
    estimate and the a-priori value (which the noise does not attenuate) in magnitude.  The
    noise levels themselves are found at the estimate (``_equation_error``): the residual they
    explain is the estimate's.
    """
    keep = np.abs(theta) >= np.abs(prior_mean)
    return np.where(keep, theta, prior_mean)


def _gradients(window, changes, sigma, a_weighted, kept=None):
    """Return (g (N, 6, p), {channel: predicted residual sum of squares per equation (6,)}).

    g[i, e] = A_e^T dv_e/d(noise i) sigma_i for every noise source i (channel, sample).
    ``kept`` (m,): the share of each row's noise the fit leaves in its residual, 1 - h_ii
    (:func:`~.air_data_noise.kept_share`); None: all of it (the first-order propagation the
    variance factor compares with, which needs no degrees of freedom to stay finite).
    """
    gradients = []
    predicted = {}
    n_equations, p = len(EQUATIONS), a_weighted.shape[1]
    for key, change in changes.items():
        per_equation = np.zeros(n_equations)
        for parity in (0, 1):
            delta = sigma[key] * change[parity]
            # the samples of one parity enter disjoint rows: every sample's g in one pass,
            # each cell summed over its rows in the order a per-sample loop takes them
            rows, order, cells, starts = window.parity_rows[parity]
            g = np.zeros((len(range(parity, window.n, 2)) * n_equations, p))
            g[cells] = np.add.reduceat((a_weighted[rows] * delta[rows, None])[order], starts)
            gradients.append(g.reshape(-1, n_equations, p))
            share = 1.0 if kept is None else kept[rows]
            np.add.at(per_equation, window.eq[rows], delta[rows] ** 2 * share)
        predicted[key] = per_equation
    return np.concatenate(gradients), predicted


def _errors_in_variables(window, weights):
    """Return {air channel: (E[dA^T dA], E[dA^T dy]) per unit sigma^2} of the regressors' noise.

    Every other sample moved (both parities) gives each row's change per unit error of its
    even and its odd sample; the expectation weighs them by the errors' covariance: white for a
    measured channel, the smoother's (less its window mean, which the constants take) for a
    reconstructed one, whose neighbouring samples' errors are nearly the same (a moment row
    takes two samples: counted as independent, its correction was half what it needs).
    """
    unknown = window.unknown
    states = window.reconstruction.apply(window.states, window.imu, window.dt)
    z0, x0 = window.design(states, window.imu, reconstructed=True)
    samples = row_samples(window.n)
    out = {}
    for channel in AIR_CHANNELS:
        step = _STATE_STEP[channel]
        da, dy = [], []
        for parity in (0, 1):
            moved = states.copy()
            moved[parity::2, channel] += step
            z, x = window.design(moved, window.imu, reconstructed=True)
            da.append((x - x0)[:, unknown] * weights[:, None] / step)
            dy.append(((z - z0) - (x - x0)[:, window.fixed] @ window.k0[window.fixed])
                      * weights / step)
        covariance = window.reconstruction.error_covariance(channel, window.n)
        # (m, 2, 2): the covariance of each row's even and odd sample's errors (0: no sample)
        present = samples >= 0
        index = np.where(present, samples, 0)
        row_covariance = (covariance[index[:, :, None], index[:, None, :]]
                          * present[:, :, None] * present[:, None, :])
        xx = np.zeros((len(unknown), len(unknown)))
        xy = np.zeros(len(unknown))
        for i, j in ((0, 0), (0, 1), (1, 0), (1, 1)):
            c = row_covariance[:, i, j]
            if i != j and not np.any(c):    # a measured channel's samples are independent
                continue
            xx += (da[i] * c[:, None]).T @ da[j]
            xy += (da[i] * c[:, None]).T @ dy[j]
        out[channel] = (xx, xy)
    return out


def _solve(a, y, weights, prior, prior_mean, eiv, variances, known, cap=CORRECTION_CAP):
    """Weighted, prior-regularised, errors-in-variables-corrected normal equations.

    The correction removes at most ``cap`` of the information in any direction
    (:func:`~.uncertainty.capped_correction`).
    """
    aw = a * weights[:, None]
    information = aw.T @ aw + np.diag(prior)
    rhs = aw.T @ (y * weights) + prior * prior_mean
    if eiv:
        xx = sum((variances[c] * m for c, (m, _) in eiv.items()), np.zeros((known, known)))
        xy = sum((variances[c] * v for c, (_, v) in eiv.items()), np.zeros(known))
        information, rhs = capped_correction(information, rhs, xx, xy, cap)
    return np.linalg.solve(information, rhs), information


def _check(states, inputs, imu):
    states, inputs, imu = checked_telemetry(states, inputs, imu)
    n = len(states)
    if n < 8:
        raise ValueError(f'equation error needs at least 8 samples, not {n}')
    if not (np.all(np.isfinite(states)) and np.all(np.isfinite(inputs))
            and np.all(np.isfinite(imu))):
        raise ValueError('window contains non-finite samples')
    return states, inputs, imu


def equation_error(states, inputs, imu, dt, sensors, *, a_priori=DEFAULT_APRIORI):
    """Equation-error estimate of the 14 identifiable quantities of one window.

    ``states`` (n, 10), ``inputs`` (n, 3) deg, ``imu`` (n, 6); ``sensors`` a
    :class:`~.sensor_knowledge.SensorKnowledge`; ``a_priori`` the
    :class:`~.a_priori.AprioriModel`.  Returns an :class:`EquationErrorResult`.  ValueError for
    a window that does not determine the 14.  The linear algebra runs on one BLAS thread: its
    matrices (about 80 x 80) are far below the size where threads pay, and a second thread
    that waits for a busy core made ``eigh`` 100x slower (measured, docs/performance.md).
    """
    with threadpool_limits(limits=1, user_api='blas'):
        try:
            return _equation_error(states, inputs, imu, dt, sensors, a_priori)
        except np.linalg.LinAlgError as exc:    # e.g. a surface that never moves
            raise ValueError('equation error: the window does not determine the 14 '
                             f'quantities (singular normal equations: {exc})') from None


def _equation_error(states, inputs, imu, dt, sensors, a_priori):
    started = time.perf_counter()
    states, inputs, imu = _check(states, inputs, imu)
    delay, lags = sensors.air_data_delay, sensors.air_data_delays
    if delay is None:
        scores = delay_scores(states, inputs, imu)
        delay = air_data_delay(scores)
        lags = plausible_delays(scores, delay)
    measured = states, inputs, imu
    states, inputs, imu = aligned(states, inputs, imu, delay)
    high_frequency = np.nan_to_num(high_frequency_noise(states, imu, dt))
    stated = sensors.state_noise_std
    # an IMU channel whose noise is not stated (covariance 0: unknown) gets the data's
    imu_noise = np.where(sensors.imu_noise_std > 0, sensors.imu_noise_std,
                         np.maximum(imu_high_frequency_noise(imu), IMU_NOISE_FLOOR))
    # the noise that decides which channels are reconstructed: the data's best estimate
    estimate = np.where(stated > 0, np.minimum(stated, high_frequency), high_frequency)
    window = _Window(states, inputs, imu, dt, sensors, a_priori, np.zeros(N_STATES))
    window.delay, window.plausible_delays = delay, lags
    window.channels = _noise_channels(window, sensors)
    air = {c: (float(stated[c]), float(min(stated[c], high_frequency[c])), 'stated')
           if stated[c] > 0 else (float(high_frequency[c]),) * 2 + ('data',)
           for c in AIR_CHANNELS}

    def sigmas():
        out = {}
        for key in window.channels:
            state_channel, imu_channel = key
            if imu_channel is not None:
                out[key] = float(imu_noise[imu_channel])
            elif state_channel in air:
                out[key] = air[state_channel][0]
            else:
                out[key] = float(stated[state_channel])
        return out

    known = len(window.unknown)
    theta = window.k0[window.unknown].copy()
    weights = 1.0 / row_noise(states, imu_noise, dt)
    # 1. the noise, from the equations' residuals with the air data as measured (only then do
    #    its noise's effects show in them); 2. the reconstruction that noise calls for; 3. the
    #    estimate with it
    probe, rows, eiv = True, np.bincount(window.eq, minlength=len(EQUATIONS)), None
    for attempt in range(6):
        variances = {c: air[c][1] ** 2 for c in AIR_CHANNELS}
        if eiv is None:     # they change with the weights and the reconstruction only
            (y, a), eiv = window.columns(), _errors_in_variables(window, weights)
        theta, information = _solve(a, y, weights, window.prior, window.prior_mean, eiv,
                                    variances, known)
        residual = (y - a @ theta) * weights
        rms = np.array([np.sqrt(np.mean(residual[window.eq == e] ** 2))
                        for e in range(len(EQUATIONS))])
        if attempt == 0:
            # second pass: each equation weighed by its own residual RMS
            equation_weights = 1.0 / np.maximum(rms, RMS_FLOOR)
            weights, eiv = weights * equation_weights[window.eq], None
            continue
        if not probe:
            break
        changes = _sensitivities(window, theta, weights)
        aw = a * weights[:, None]
        _, predicted = _gradients(window, changes, sigmas(), aw, kept_share(aw, window.prior))
        observed = np.bincount(window.eq, residual ** 2, minlength=len(EQUATIONS))
        updated = air_noise(stated, high_frequency,
                            residual_noise(observed, predicted, sigmas(), rows))
        moved = max(abs(updated[c][i] / air[c][i] - 1.0) if air[c][i] > 0 else 1.0
                    for c in AIR_CHANNELS for i in (0, 1))
        air = updated
        if moved < 0.1 or attempt >= 4:
            estimate = estimate.copy()
            estimate[list(AIR_CHANNELS)] = [air[c][1] for c in AIR_CHANNELS]
            window.reconstruction = Reconstruction.of_window(
                states, imu, dt, estimate, inputs, sensors.explained_channels)
            probe, eiv = False, None    # one more solve, with the reconstruction decided
    imu_sources = {f'imu_{c}': (float(imu_noise[c]), 'data')
                   for c in range(N_IMU_CHANNELS) if not sensors.imu_noise_std[c] > 0}
    window.lag_effects = _lag_effects(measured, dt, sensors, a_priori, (delay, lags), theta,
                                      estimate, imu_noise, equation_weights, air)
    return _publish(window, theta, information, a, weights, residual, eiv, air, sigmas,
                    started, rms, imu_sources)


def _lag_effects(measured, dt, sensors, a_priori, lags, theta, estimate, imu_noise,
                 equation_weights, air):
    """Return {label: (p,)}: the estimate's moves to the other lags the data do not exclude.

    ``lags`` (the lag used, the plausible lags): each plausible lag's estimate less the used
    one's, over 1 / sqrt(their count) (the second moment about the estimate of a lag equally
    likely to be any of them).  Both come from one solve of the final stage (the noise levels,
    equation weights and linearisation of the estimate found) on the same samples, so the move
    is the lag's alone: the regressors' alignment and the reconstruction it decides.  A lag
    whose solve fails (singular, not finite) is left out: the window is still published.
    """
    delay, plausible = lags
    if len(plausible) < 2:
        return {}
    n = len(measured[0]) - max(plausible)
    variances = {c: air[c][1] ** 2 for c in AIR_CHANNELS}
    solved = {}
    for d in plausible:
        try:
            states, inputs, imu = (x[:n] for x in aligned(*measured, d))
            window = _Window(states, inputs, imu, dt, sensors, a_priori, np.zeros(N_STATES))
            window.reconstruction = Reconstruction.of_window(
                states, imu, dt, estimate, inputs, sensors.explained_channels)
            weights = equation_weights[window.eq] / row_noise(states, imu_noise, dt)
            y, a = window.columns()
            eiv = _errors_in_variables(window, weights)
            solved[d] = _solve(a, y, weights, window.prior, window.prior_mean, eiv, variances,
                               len(window.unknown))[0][:N_IDENTIFIABLE]
        except (np.linalg.LinAlgError, ValueError):
            continue    # a lag whose solve fails moves nothing (the window stays published)
    if delay not in solved:
        return {}
    scale = 1.0 / np.sqrt(len(plausible))
    return {f'air_data_lag_{d}': np.concatenate([(solved[d] - solved[delay]) * scale,
                                                 np.zeros(len(theta) - N_IDENTIFIABLE)])
            for d in solved if d != delay and np.all(np.isfinite(solved[d]))}


def _systematic_effects(window, theta, a, weights, eiv, air):
    """Return (effects {label: (p,)}, bias effects {name: (14,)}): systematic 1-sigma moves.

    The errors-in-variables correction over the noise level's own +/-20 %; the capped
    correction against the (nearly) full one; the moves to the air data's other plausible lags
    (:func:`_lag_effects`); each considered bias.
    """
    known = len(window.unknown)
    y, _ = window.columns()

    def solve(variances, columns=(y, a), corrections=eiv, cap=CORRECTION_CAP):
        return _solve(columns[1], columns[0], weights, window.prior, window.prior_mean,
                      corrections, variances, known, cap=cap)[0]

    spread = np.zeros(len(theta))
    for sign, level in ((1.0, 0), (-1.0, 1)):
        spread += sign * solve({c: (air[c][level] * (1.0 + sign * NOISE_LEVEL_UNCERTAINTY)) ** 2
                                for c in AIR_CHANNELS})
    variances = {c: air[c][1] ** 2 for c in AIR_CHANNELS}
    base = solve(variances)
    effects = {'noise_level': spread / 2.0,
               'correction_cap': solve(variances, cap=CORRECTION_BAND) - base}
    effects.update(window.lag_effects)
    bias_effects = {}
    for kind, channel, sd in window.biases:
        states, imu = window.states.copy(), window.imu.copy()
        (states if kind == 'state' else imu)[:, channel] += sd
        effect = solve(variances, columns=window.columns(states=states, imu=imu)) - base
        effects[f'bias_{kind}_{channel}'] = effect
        bias_effects[f'{kind}_{channel}'] = effect[:N_IDENTIFIABLE]
    return effects, bias_effects


def _publish(window, theta, information, a, weights, residual, eiv, air, sigmas, started, rms,
             imu_sources):
    """Covariance, adequacy and the result (module docstring, "Covariance")."""
    aw = a * weights[:, None]
    changes = _sensitivities(window, _noise_theta(theta, window.prior_mean), weights)
    gradients, predicted = _gradients(window, changes, sigmas(), aw)
    observed = np.array([np.sum(residual[window.eq == e] ** 2) for e in range(len(EQUATIONS))])
    expected = sum(predicted.values(), np.zeros(len(EQUATIONS)))
    factor = np.sqrt(np.maximum(1.0, observed / np.maximum(expected, 1e-300)))
    g = np.einsum('e,iep->ip', factor, gradients)
    inverse = scaled_inverse(information)
    noise = inverse @ g.T @ g @ inverse
    covariance = noise + inverse @ np.diag(window.prior) @ inverse
    coloured = coloured_residual_covariance(
        inverse, [(aw[window.eq == e], residual[window.eq == e])
                  for e in range(len(EQUATIONS))], np.diag(window.prior))
    scale = np.sqrt(np.maximum(1.0, np.diag(coloured) / np.diag(covariance)))
    covariance = covariance * np.outer(scale, scale)
    # the common errors one by one (the prior's part of the covariance is the sum of their
    # outer products: inverse diag(P) inverse, P_i sigma_i^2 = 1), so that fusing windows
    # weighs each by how it moves that window's estimate (module "Covariance")
    factors = {label: scale * inverse[:, i] * window.prior[i] * part
               for label, (i, part) in window.prior_errors.items()}
    effects, bias_effects = _systematic_effects(window, theta, a, weights, eiv, air)
    for label, effect in effects.items():
        covariance = covariance + np.outer(effect, effect)
        factors[label] = effect
    covariance = 0.5 * (covariance + covariance.T)
    if not (np.all(np.isfinite(covariance)) and np.all(np.isfinite(theta))):
        raise ValueError('equation error: the estimate or its covariance is not finite')
    q = slice(0, N_IDENTIFIABLE)
    budget = ErrorBudget(noise[q, q], (noise * (np.outer(scale, scale) - 1.0))[q, q],
                         {label: f[q] for label, f in factors.items()})
    tests = [whiteness(residual[window.eq == e], first_lag=1 if e < 3 else 2)
             for e in range(len(EQUATIONS))]
    p_values = np.array([t.p_value for t in tests])
    poor = [EQUATIONS[e] for e in range(len(EQUATIONS))
            if factor[e] > INADEQUATE_FACTOR and p_values[e] < WHITENESS_LEVEL]
    reason = ('residuals larger than the sensors explain and coloured: ' + ', '.join(poor)
              if poor else '')
    names = {0: 'airspeed', 3: 'angle_of_attack', 4: 'sideslip_angle', 9: 'altitude'}
    identifiable = theta[:N_IDENTIFIABLE]
    return EquationErrorResult(
        identifiable, covariance[q, q], noise[q, q], budget, rms, factor, p_values,
        {**{names[c]: (air[c][0], air[c][2]) for c in AIR_CHANNELS}, **imu_sources},
        not poor, reason,
        time.perf_counter() - started,
        {'names': IDENTIFIABLE_NAMES, 'split': window.split, 'centre': window.centre,
         'fixed': window.fixed_matrix,
         'bias_effects': bias_effects, 'air_data_delay': window.delay,
         'air_data_delays': window.plausible_delays,
         'reconstruction_ratios': window.reconstruction.ratios})
