"""Trim at the reference condition and the stability augmentation that keeps long flights bounded.

The reference condition (docs/vehicle-data.md): h = 110,000 ft, V_a = 15,060 ft/s, level flight
(gamma = 0), wings level, no sideslip, no rates.  Without thrust the vehicle decelerates
(V_a' = -D / M); trim zeroes gamma' and q'.  The Winged-Cone is unstable in pitch there, so the
simulated "actual system" flies with a discrete LQR state feedback designed on the numerically
linearised full model (:func:`design_stability_augmentation`).
"""
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

from ..model.aerodynamics import reference_linear_model
from .integration import rk4_step
from ..model.telemetry import N_INPUTS, N_STATES
from ..model.vehicle import speed_of_sound

REFERENCE_ALTITUDE = 110000.0   #: ft
REFERENCE_AIRSPEED = 15060.0    #: ft/s
_DEG = np.pi / 180.0
_NO_WIND = np.zeros(4)


@dataclass(frozen=True)
class TrimPoint:
    """Trimmed reference flight: state (10,), inputs (3,) deg, Mach number."""

    state: np.ndarray
    inputs: np.ndarray
    mach: float


def _derivative(model, matrix, x, u, dt=1e-6, corrections=None):
    # derivative by a tiny RK4 step keeps one code path for both models
    return (rk4_step(model, matrix, x, u, _NO_WIND, dt, corrections) - x) / dt


def trim(altitude=REFERENCE_ALTITUDE, airspeed=REFERENCE_AIRSPEED, corrections=None):
    """Solve gamma' = q' = 0 for (alpha, delta_e) of the full Keshmiri model in level flight.

    ``corrections`` (21, 2): the per-component corrections of an actual vehicle
    (:func:`~.aerodynamics.corrected_full_coefficients`); None for the database itself.
    RuntimeError when no trim is found.
    """
    dummy = np.zeros((6, 10))

    def residual(z):
        x = np.array([airspeed, 0, 0, z[0] * _DEG, 0, 0, 0, 0, 0, altitude])
        xdot = _derivative('full', dummy, x, np.array([z[1], 0.0, 0.0]),
                           corrections=corrections)
        return [xdot[2] * 1e3, xdot[7] * 1e3]

    solution = scipy.optimize.root(residual, [3.0, 0.0], method='hybr', options={'xtol': 1e-13})
    if not solution.success:
        raise RuntimeError(f'trim failed: {solution.message}')
    alpha, elevator = solution.x
    state = np.array([airspeed, 0, 0, alpha * _DEG, 0, 0, 0, 0, 0, altitude])
    return TrimPoint(state, np.array([elevator, 0.0, 0.0]), airspeed / speed_of_sound(altitude))


def reference_model(point=None, corrections=None):
    """Return the reference a11..a62 and fixed part of K, expanded about the trim point.

    ``corrections`` (21, 2) or None: of the vehicle expanded (the trim point is the caller's).
    """
    point = trim() if point is None else point
    return reference_linear_model(point.state[3] / _DEG, point.mach, point.inputs[0],
                                  corrections)


#: States fed back by the stability augmentation: gamma, alpha, beta, mu, p, q, r, h.
FEEDBACK_STATES = (2, 3, 4, 5, 6, 7, 8, 9)
# LQR weights: inverse squares of the acceptable excursions (rad, rad/s, ft) and deflection (deg)
_STATE_SCALE = np.array([0.5 * _DEG, 1.0 * _DEG, 0.5 * _DEG, 2.0 * _DEG, 2.0 * _DEG,
                         1.0 * _DEG, 2.0 * _DEG, 2000.0])
_INPUT_SCALE = np.array([2.0, 2.0, 2.0])


@dataclass(frozen=True)
class StabilityAugmentation:
    """Discrete state feedback u = u_trim - K (x_s - x_s,trim) on the feedback states."""

    gain: np.ndarray        # (3, 8), deg per state unit
    point: TrimPoint

    def command(self, state):
        """Return the total deflection (deg) before excitation for the current state."""
        error = state[list(FEEDBACK_STATES)] - self.point.state[list(FEEDBACK_STATES)]
        return self.point.inputs - self.gain @ error


def linearise(model, matrix, point, dt, corrections=None):
    """Discrete-time (Phi, Gamma) of one RK4 step about the trim point, by central differences."""
    x0, u0 = point.state, point.inputs
    scale_x = np.array([1.0, 1e-5, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1.0])
    phi = np.zeros((N_STATES, N_STATES))
    gamma = np.zeros((N_STATES, N_INPUTS))
    for j in range(N_STATES):
        dx = np.zeros(N_STATES)
        dx[j] = scale_x[j]
        phi[:, j] = (rk4_step(model, matrix, x0 + dx, u0, _NO_WIND, dt, corrections)
                     - rk4_step(model, matrix, x0 - dx, u0, _NO_WIND, dt, corrections)) \
            / (2 * scale_x[j])
    for j in range(N_INPUTS):
        du = np.zeros(N_INPUTS)
        du[j] = 1e-4
        gamma[:, j] = (rk4_step(model, matrix, x0, u0 + du, _NO_WIND, dt, corrections)
                       - rk4_step(model, matrix, x0, u0 - du, _NO_WIND, dt, corrections)) / 2e-4
    return phi, gamma


def discrete_lqr(a, b, q, r):
    """Return the discrete LQR gain K (u = -K x) of (A, B) with weights Q, R (the DARE's)."""
    p = scipy.linalg.solve_discrete_are(a, b, q, r)
    return np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)


def design_stability_augmentation(point=None, dt=0.03, corrections=None):
    """Discrete LQR on the feedback states of the full model linearised at the trim point.

    ``corrections`` (21, 2) or None: the vehicle the augmentation is designed on.
    """
    point = trim() if point is None else point
    phi, gamma = linearise('full', np.zeros((6, 10)), point, dt, corrections)
    idx = list(FEEDBACK_STATES)
    a = phi[np.ix_(idx, idx)]
    b = gamma[idx, :]
    gain = discrete_lqr(a, b, np.diag(1.0 / _STATE_SCALE ** 2),
                        np.diag(1.0 / _INPUT_SCALE ** 2))
    closed_loop = np.abs(np.linalg.eigvals(a - b @ gain))
    if closed_loop.max() >= 1.0:
        raise RuntimeError('stability augmentation design failed: closed loop unstable')
    return StabilityAugmentation(gain, point)
