"""The equations of equation error: every equation of one window, linear in the whole matrix K.

Each measured quantity of a window is written as a linear function of the 60 entries of the
coefficient matrix K of eq. (4) (6 coefficients x 10 features, :mod:`~..model.aerodynamics`):

* **Forces**, at every sample k: the accelerometer's body-axis specific force rotated to wind
  axes, (-D, Y, -L) = M C_wb^T f_b, gives the measured C_L = L / (q_bar S), C_D and C_Y; each
  is the row K[C] . f(x_k, u_k).
* **Moments**, on the half-step grid: the gyro difference (omega_{k+1} - omega_k) / dt is the
  mean angular acceleration over [t_k, t_k+1), over which the surfaces hold u_k.  Euler's
  equations with eq. (2)'s moments make it affine in the six coefficients,
  omega' = a0(x) + G(x) K f(x, u) (G from :func:`~..model.dynamics.state_derivative` itself, so
  the x_cg coupling of eq. (2) is the model's); the interval mean is the trapezoidal rule on its
  two end samples (the states' slopes jump at every sample with the turbulence and the
  augmentation's commands, so a rule reaching across samples is biased: docs/accuracy.md).

:func:`design` returns the measured vector z (m,), the matrix X (m, 60) with z = X vec(K) for
noise-free data of the reduced model, and the equation of each row (:data:`EQUATIONS`).  It is
compiled (one call per window and per perturbation of the noise propagation).
"""
import functools

import numpy as np

from ..model.aerodynamics import N_COEFFICIENTS, N_FEATURES
from ..model.dynamics import aerodynamic_features, state_derivative
from ..model.telemetry import N_IMU_CHANNELS, N_INPUTS, N_STATES
from ..model.vehicle import density, MASS, S_REF
from ..numerics.codegen import njit
from ..numerics.elementary import sin_cos

#: Equations of the regression, in the order of their rows.
EQUATIONS = ('lift', 'drag', 'side', 'roll', 'pitch', 'yaw')
LIFT, DRAG, SIDE, ROLL, PITCH, YAW = range(6)
#: Entries of vec(K): row r, column c is r * N_FEATURES + c.
N_ENTRIES = N_COEFFICIENTS * N_FEATURES
_FORCE_ROWS = (0, 1, 2)          # C_L, C_D, C_Y rows of K


def rows(n):
    """Return the number of rows of a window of ``n`` samples (3 n forces, 3 (n - 1) moments)."""
    return 3 * n + 3 * (n - 1)


def equation_of_rows(n):
    """Return the equation (index of :data:`EQUATIONS`) of every row of a window of n samples."""
    return np.concatenate([np.full(n, e) for e in (LIFT, DRAG, SIDE)]
                          + [np.full(n - 1, e) for e in (ROLL, PITCH, YAW)])


def sample_rows(n):
    """Return, per sample k, the rows its measurements enter (force rows; moment rows k-1, k)."""
    out = []
    base = 3 * n
    for k in range(n):
        here = [k, n + k, 2 * n + k]
        for axis in range(3):
            for j in (k - 1, k):
                if 0 <= j < n - 1:
                    here.append(base + axis * (n - 1) + j)
        out.append(np.array(here))
    return out


@functools.lru_cache(maxsize=8)
def row_samples(n):
    """Return (m, 2): each row's even and odd sample (-1: none) of a window of ``n`` samples."""
    out = np.full((len(equation_of_rows(n)), 2), -1, dtype=int)
    for k, rows in enumerate(sample_rows(n)):
        out[rows, k % 2] = k
    out.setflags(write=False)
    return out


@njit(cache=True)
def _rate_map(state, a0, g, scratch, unit, no_wind):
    """Angular acceleration omega' = a0 + G c for coefficients c (G (3, 6)), from eq. (1)-(2)."""
    for i in range(N_COEFFICIENTS):
        unit[i] = 0.0
    state_derivative(state, unit, no_wind, scratch)
    for a in range(3):
        a0[a] = scratch[6 + a]
    for i in range(N_COEFFICIENTS):
        unit[i] = 1.0
        state_derivative(state, unit, no_wind, scratch)
        unit[i] = 0.0
        for a in range(3):
            g[a, i] = scratch[6 + a] - a0[a]


@njit(cache=True)
def _term(f, centre, terms, t):
    """Value of the centred product term t: (f_i - c_i)(f_j - c_j)."""
    i, j = terms[t, 1], terms[t, 2]
    return (f[i] - centre[i]) * (f[j] - centre[j])


@njit(cache=True)
def _design(states, inputs, imu, dt, centre, terms, z, x):
    n = states.shape[0]
    n_terms = terms.shape[0]
    features = np.empty((n, N_FEATURES))
    for k in range(n):
        aerodynamic_features(states[k], inputs[k], features[k])
    for k in range(n):
        airspeed, alpha, beta, altitude = states[k, 0], states[k, 3], states[k, 4], states[k, 9]
        q_bar_s = 0.5 * density(altitude) * airspeed * airspeed * S_REF
        sa, ca = sin_cos(alpha)
        sb, cb = sin_cos(beta)
        fx, fy, fz = imu[k, 0], imu[k, 1], imu[k, 2]
        # wind-axis specific force C_wb f_b (C_wb = C_bw^T)
        wind_x = ca * cb * fx + sb * fy + sa * cb * fz
        wind_y = -ca * sb * fx + cb * fy - sa * sb * fz
        wind_z = -sa * fx + ca * fz
        measured = (-MASS * wind_z / q_bar_s, -MASS * wind_x / q_bar_s, MASS * wind_y / q_bar_s)
        for e in range(3):
            row = e * n + k
            z[row] = measured[e]
            for c in range(N_FEATURES):
                x[row, _FORCE_ROWS[e] * N_FEATURES + c] = features[k, c]
            for t in range(n_terms):
                if terms[t, 0] == _FORCE_ROWS[e]:
                    x[row, N_ENTRIES + t] = _term(features[k], centre, terms, t)
    a0 = np.empty((n, 3))
    g = np.empty((n, 3, N_COEFFICIENTS))
    scratch = np.empty(N_STATES)
    unit = np.zeros(N_COEFFICIENTS)
    no_wind = np.zeros(4)
    for k in range(n):
        _rate_map(states[k], a0[k], g[k], scratch, unit, no_wind)
    f = np.empty(N_FEATURES)
    base = 3 * n
    for k in range(n - 1):
        for axis in range(3):
            z[base + axis * (n - 1) + k] = (imu[k + 1, 3 + axis] - imu[k, 3 + axis]) / dt
        for j in range(k, k + 2):
            for c in range(N_FEATURES):
                f[c] = features[j, c]
            for c in range(3):
                f[3 + c] = inputs[k, c]
            for axis in range(3):
                row = base + axis * (n - 1) + k
                z[row] -= 0.5 * a0[j, axis]
                for r in range(N_COEFFICIENTS):
                    for c in range(N_FEATURES):
                        x[row, r * N_FEATURES + c] += 0.5 * g[j, axis, r] * f[c]
                for t in range(n_terms):
                    x[row, N_ENTRIES + t] += 0.5 * g[j, axis, terms[t, 0]] * _term(
                        f, centre, terms, t)


_NO_TERMS = np.zeros((0, 3), dtype=np.int64)


def checked_telemetry(states, inputs, imu):
    """Return ``states`` (n, 10), ``inputs`` (n, 3), ``imu`` (n, 6) as contiguous floats.

    ValueError, saying the shapes, when they are not that.
    """
    states = np.ascontiguousarray(states, dtype=float)
    inputs = np.ascontiguousarray(inputs, dtype=float)
    imu = np.ascontiguousarray(imu, dtype=float)
    n = len(states)
    if states.shape != (n, N_STATES) or inputs.shape != (n, N_INPUTS) \
            or imu.shape != (n, N_IMU_CHANNELS):
        raise ValueError(f'need states (n, {N_STATES}), inputs (n, {N_INPUTS}) and imu '
                         f'(n, {N_IMU_CHANNELS}); got {states.shape}, {inputs.shape}, '
                         f'{imu.shape}')
    return states, inputs, imu


def design(states, inputs, imu, dt, centre=None, terms=_NO_TERMS):
    """Return (z (m,), X (m, 60 + T)) of one window: the measured quantities and their design.

    ``states`` (n, 10), ``inputs`` (n, 3) deg, ``imu`` (n, 6) as
    :data:`~..model.sensors.IMU_NAMES`; rows as :func:`equation_of_rows`.  Columns: vec(K),
    then one per second-order term (``terms`` (T, 3): coefficient row, features i, j; the term
    (f_i - c_i)(f_j - c_j) about ``centre`` (10,)).
    """
    states, inputs, imu = checked_telemetry(states, inputs, imu)
    n = len(states)
    terms = np.ascontiguousarray(terms, dtype=np.int64).reshape(-1, 3)
    centre = np.zeros(N_FEATURES) if centre is None else np.ascontiguousarray(centre, float)
    z = np.empty(rows(n))
    x = np.zeros((rows(n), N_ENTRIES + len(terms)))
    _design(states, inputs, imu, float(dt), centre, terms, z, x)
    return z, x


def dynamic_pressure_area(states):
    """Return q_bar S (n,), lb, of the states (the vehicle's exponential atmosphere)."""
    states = np.asarray(states, dtype=float)
    return np.array([0.5 * density(h) * v * v * S_REF for v, h in zip(states[:, 0], states[:, 9])])


def row_noise(states, imu_noise_std, dt):
    """Return each row's noise (m,) from the IMU's white noise: the rows' natural weights.

    Force rows: sigma_a M / (q_bar S) of the accelerometer axis the coefficient mostly takes
    (z for lift, x for drag, y for side force); moment rows: sqrt(2) sigma_g / dt.
    """
    n = len(states)
    q_bar_s = dynamic_pressure_area(states)
    sigma = np.asarray(imu_noise_std, dtype=float)
    force = [MASS * sigma[axis] / q_bar_s for axis in (2, 0, 1)]
    moment = [np.full(n - 1, np.sqrt(2.0) * sigma[3 + axis] / dt) for axis in range(3)]
    return np.concatenate(force + moment)
