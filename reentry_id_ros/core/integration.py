"""Fixed-step fourth-order Runge-Kutta integration of eqs. (1)/(8) and the batched kernel.

Inputs and wind are held constant over each step (zero-order hold of the 0.03 s samples).

* :func:`rk4_step` -- one step of either aerodynamic model (the simulator's "actual system").
* :func:`reference_window` -- plain, one-candidate-at-a-time Python RK4 loop over a window,
  kept to check the kernel.
* :func:`batch_simulate`, :func:`batch_fitness` -- the identifier's hot path: N parameter vectors
  over one window at once, compiled with numba, parallel over candidates (``prange``; the GIL is
  released so ROS callbacks keep running).

A candidate whose trajectory leaves the flight envelope (:func:`_diverged`) is frozen at its last
valid state for the rest of the window, so its fitness is large but finite.
"""
import math

import numpy as np
from numba import njit, prange

from .aerodynamics import coefficient_matrix, fill_coefficient_matrix, full_coefficients, \
    linear_coefficients, N_COEFFICIENTS, N_FEATURES
from .dynamics import aerodynamic_features, N_WIND_INPUTS, state_derivative
from .telemetry import N_STATES

MODEL_REDUCED = 0
MODEL_FULL = 1
MODELS = {'reduced': MODEL_REDUCED, 'full': MODEL_FULL}

# Every flag of fastmath except nnan/ninf, so non-finite checks keep working.
_FAST = {'nsz', 'arcp', 'contract', 'afn', 'reassoc'}
_NO_WIND = np.zeros(N_WIND_INPUTS)


@njit(cache=True)
def _derivative(model, matrix, x, u, wind, features, coefficients, out):
    aerodynamic_features(x, u, features)
    if model == MODEL_REDUCED:
        linear_coefficients(matrix, features, coefficients)
    else:
        full_coefficients(features, coefficients)
    state_derivative(x, coefficients, wind, out)


@njit(cache=True)
def _rk4(model, matrix, x, u, wind, dt, out, work, features, coefficients):
    k1, k2, k3, k4, y = work[0], work[1], work[2], work[3], work[4]
    _derivative(model, matrix, x, u, wind, features, coefficients, k1)
    for i in range(N_STATES):
        y[i] = x[i] + 0.5 * dt * k1[i]
    _derivative(model, matrix, y, u, wind, features, coefficients, k2)
    for i in range(N_STATES):
        y[i] = x[i] + 0.5 * dt * k2[i]
    _derivative(model, matrix, y, u, wind, features, coefficients, k3)
    for i in range(N_STATES):
        y[i] = x[i] + dt * k3[i]
    _derivative(model, matrix, y, u, wind, features, coefficients, k4)
    for i in range(N_STATES):
        out[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


_rk4_fast = njit(cache=True, fastmath=_FAST)(_rk4.py_func)


@njit(cache=True)
def _diverged(x):
    """True when x is non-finite or outside the envelope the aerodynamic fit covers."""
    for i in range(N_STATES):
        if not math.isfinite(x[i]):
            return True
    return x[0] < 1000.0 or abs(x[3]) > 0.7 or abs(x[4]) > 0.7 or abs(x[2]) > 1.2 \
        or abs(x[5]) > 3.0 or x[9] < 0.0


def rk4_step(model, matrix, x, u, wind, dt):
    """One RK4 step of length dt (s) of model 'reduced' (with K) or 'full'; returns x(t + dt)."""
    out = np.empty(N_STATES)
    _rk4(MODELS[model], np.asarray(matrix, dtype=float), np.asarray(x, dtype=float),
         np.asarray(u, dtype=float), np.asarray(wind, dtype=float), dt, out,
         np.empty((5, N_STATES)), np.empty(N_FEATURES), np.empty(N_COEFFICIENTS))
    return out


def reference_window(parameters, fixed_matrix, initial_state, inputs, dt):
    """Simulate the reduced model without wind over a window, one step at a time (reference).

    ``inputs`` (n, 3) deg, sample k held over [t_k, t_k+1); returns the (n, 10) trajectory whose
    row 0 is ``initial_state``.
    """
    matrix = coefficient_matrix(parameters, fixed_matrix)
    inputs = np.asarray(inputs, dtype=float)
    trajectory = np.empty((len(inputs), N_STATES))
    trajectory[0] = initial_state
    frozen = False
    for k in range(1, len(inputs)):
        if frozen:
            trajectory[k] = trajectory[k - 1]
            continue
        trajectory[k] = rk4_step('reduced', matrix, trajectory[k - 1], inputs[k - 1], _NO_WIND, dt)
        if _diverged(trajectory[k]):
            trajectory[k] = trajectory[k - 1]
            frozen = True
    return trajectory


@njit(cache=True, fastmath=_FAST)
def _simulate_candidate(parameters, fixed_matrix, initial_state, inputs, dt, trajectory,
                        matrix, work, features, coefficients, wind):
    fill_coefficient_matrix(parameters, fixed_matrix, matrix)
    trajectory[0, :] = initial_state
    frozen = False
    for k in range(1, inputs.shape[0]):
        if frozen:
            trajectory[k, :] = trajectory[k - 1, :]
            continue
        _rk4_fast(MODEL_REDUCED, matrix, trajectory[k - 1], inputs[k - 1], wind, dt,
                  trajectory[k], work, features, coefficients)
        if _diverged(trajectory[k]):
            trajectory[k, :] = trajectory[k - 1, :]
            frozen = True


@njit(cache=True, parallel=True, nogil=True, fastmath=_FAST)
def _batch_simulate(candidates, fixed_matrix, initial_state, inputs, dt, trajectories):
    for c in prange(candidates.shape[0]):
        _simulate_candidate(candidates[c], fixed_matrix, initial_state, inputs, dt,
                            trajectories[c], np.empty((N_COEFFICIENTS, N_FEATURES)),
                            np.empty((5, N_STATES)), np.empty(N_FEATURES),
                            np.empty(N_COEFFICIENTS), np.zeros(N_WIND_INPUTS))


@njit(cache=True, parallel=True, nogil=True, fastmath=_FAST)
def _batch_fitness(candidates, fixed_matrix, initial_state, inputs, measured, output_weights,
                   time_weights, dt, fitness):
    n = inputs.shape[0]
    for c in prange(candidates.shape[0]):
        trajectory = np.empty((n, N_STATES))
        _simulate_candidate(candidates[c], fixed_matrix, initial_state, inputs, dt, trajectory,
                            np.empty((N_COEFFICIENTS, N_FEATURES)), np.empty((5, N_STATES)),
                            np.empty(N_FEATURES), np.empty(N_COEFFICIENTS),
                            np.zeros(N_WIND_INPUTS))
        total = 0.0
        for k in range(n):
            for i in range(N_STATES):
                e = trajectory[k, i] - measured[k, i]
                total += output_weights[i] * time_weights[k] * e * e
        fitness[c] = total


def batch_simulate(candidates, fixed_matrix, initial_state, inputs, dt):
    """Trajectories (N, n, 10) of the reduced model for candidates (N, 16) over one window."""
    candidates = np.ascontiguousarray(np.atleast_2d(candidates), dtype=float)
    inputs = np.ascontiguousarray(inputs, dtype=float)
    out = np.empty((candidates.shape[0], inputs.shape[0], N_STATES))
    _batch_simulate(candidates, np.ascontiguousarray(fixed_matrix, dtype=float),
                    np.ascontiguousarray(initial_state, dtype=float), inputs, float(dt), out)
    return out


def batch_fitness(candidates, fixed_matrix, initial_state, inputs, measured, output_weights,
                  time_weights, dt):
    """Sum_k Sum_i w_i c_k (x_hat_ik - x_ik)^2 for candidates (N, 16): eq. (15) discretised.

    ``output_weights`` (10,) already include the normalising scales, ``time_weights`` (n,) are
    the quadrature weights of the integral (see :mod:`.fitness`).
    """
    candidates = np.ascontiguousarray(np.atleast_2d(candidates), dtype=float)
    out = np.empty(candidates.shape[0])
    _batch_fitness(candidates, np.ascontiguousarray(fixed_matrix, dtype=float),
                   np.ascontiguousarray(initial_state, dtype=float),
                   np.ascontiguousarray(inputs, dtype=float),
                   np.ascontiguousarray(measured, dtype=float),
                   np.ascontiguousarray(output_weights, dtype=float),
                   np.ascontiguousarray(time_weights, dtype=float), float(dt), out)
    return out
