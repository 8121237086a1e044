"""Data compatibility of the air data with the IMU: noise levels and flight-path reconstruction.

The standard first step of flight-test identification (Jategaonkar, *Flight Vehicle System
Identification*, 2nd ed., ch. 10; Morelli and Klein, *Aircraft System Identification*, ch. 10):
the kinematic equations driven by the IMU predict how the air-relative V_a, alpha and beta
change, and the air data must agree with them.  With f_w = C_wb f_b the specific force in wind
axes (the accelerometer rotated by the measured alpha, beta) and the gyro's p, q, r,

    V_a'   = f_wx - g sin(gamma)
    alpha' = q - tan(beta) (p cos(alpha) + r sin(alpha)) - omega_y / cos(beta)
    beta'  = p sin(alpha) - r cos(alpha) + omega_z,

omega_y = (-f_wz - g cos(gamma) cos(mu)) / V_a, omega_z = (f_wy + g cos(gamma) sin(mu)) / V_a
(the wind-axis rows of :mod:`~..model.dynamics` without the wind's rate, which the IMU cannot
see).  What the kinematics do not explain is the wind's effect plus the air data's noise.

* :func:`high_frequency_noise`: the noise of each channel from what is left after the
  kinematic prediction and a local quadratic smoothing (SIDPAC ``smoo``'s purpose): an upper
  bound, since the turbulence's own high frequencies count too (equal to the noise in calm air,
  3x it for the realistic sensors in normal winds, ~30x in strong winds: docs/robustness.md);
  the altitude, inertial and smooth, by the smoothing alone (its high frequencies are noise).
* :class:`Reconstruction`: V_a, alpha and beta as the smoothed estimate of a local-level model,
  s_{k+1} = s_k + (kinematic change) + w_k, y_k = s_k + v_k, with Q / R by maximum likelihood
  (R concentrated out): in calm air the smoothed alpha carries the IMU's precision, in
  turbulence (Q large) it follows the measurements.  The smoother is linear in the data
  (:meth:`Reconstruction.apply`), so the noise propagation of equation error runs through it.
  A constant air-data bias is not observable from the kinematics within a window; equation
  error carries it as a nuisance term instead.
"""
from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_coeffs, savgol_filter

from ..model.vehicle import G0
from ..numerics.codegen import njit

#: Channels reconstructed (V_a, alpha, beta) and those whose noise is measured (and h).
RECONSTRUCTED = (0, 3, 4)
MEASURED = (0, 3, 4, 9)
#: Column of :func:`kinematic_rates` of each state channel.
RATE_COLUMN = {0: 0, 3: 1, 4: 2}
#: Ratios Q / R searched by maximum likelihood.
RATIOS = np.logspace(-6, 4, 41)
#: Local quadratic smoothing of :func:`high_frequency_noise` (7 samples, 0.21 s).
SMOOTHING_SAMPLES = 7
#: A channel is reconstructed when its noise variance is at least this share of its variance in
#: the window: where the noise matters to the regression.  Below it the measured channel is
#: used (the errors-in-variables correction is then small and reliable), because in turbulence
#: the local-level model, whose wind is a random walk, smooths away real air-relative motion
#: (measured: in strong winds, a52 and a53 biased 2-4 sigma by a smoothed beta).
RECONSTRUCTION_SHARE = 0.05
#: ... and when the kinematics explain the channel's motion over the flight: the median over
#: its windows so far of the most likely Q / R at most this (:func:`explained_channels`).  A
#: larger ratio means the wind moves the channel more than the noise does, where the local-level
#: model (a random-walk wind) distorts real motion: measured in strong winds, and with `flight`
#: sensors (0.05 deg) in normal winds, where a smoothed beta left the roll and yaw derivatives
#: 0.4-1.5 sigma high in every window of 7 of 8 flights (docs/robustness.md).  The flight's
#: windows decide, not the window alone: 50 samples' ratio fell to 0.01 or below in 11 % of
#: normal-wind windows with `flight` sensors, and those windows' C_l,beta came out 20-50 %
#: attenuated by the smoothing, the same sign every time, which fusion turned into 2-3 sigma.
RECONSTRUCTION_RATIO = 0.01


def window_ratios(states, imu, dt, channels=RECONSTRUCTED):
    """Return {channel: the most likely Q / R} of a window's (aligned) air data."""
    return {c: most_likely_ratio(states[:, c], kinematic_steps(states, imu, dt, c))
            for c in channels}


def explained_channels(ratios):
    """Return the channels whose median ratio over the windows ``ratios`` [{c: Q / R}] is small.

    The channels the kinematics explain over the flight: the wind there moves them less than
    their noise does (:data:`RECONSTRUCTION_RATIO`).  The median of the logarithms: the ratios
    spread over decades (1e-6 to 0.06 in calm air).
    """
    return tuple(c for c in ratios[0]
                 if np.median(np.log([r[c] for r in ratios])) <= np.log(RECONSTRUCTION_RATIO))


def kinematic_rates(states, imu):
    """Return (n, 3): dV_a/dt ft/s^2, dalpha/dt, dbeta/dt rad/s from the IMU and the attitude."""
    states = np.asarray(states, dtype=float)
    imu = np.asarray(imu, dtype=float)
    v, gamma, alpha, beta, mu = (states[:, i] for i in (0, 2, 3, 4, 5))
    p, q, r = imu[:, 3], imu[:, 4], imu[:, 5]
    sa, ca, sb, cb = np.sin(alpha), np.cos(alpha), np.sin(beta), np.cos(beta)
    fx, fy, fz = imu[:, 0], imu[:, 1], imu[:, 2]
    wind_x = ca * cb * fx + sb * fy + sa * cb * fz
    wind_y = -ca * sb * fx + cb * fy - sa * sb * fz
    wind_z = -sa * fx + ca * fz
    omega_y = (-wind_z - G0 * np.cos(gamma) * np.cos(mu)) / v
    omega_z = (wind_y + G0 * np.cos(gamma) * np.sin(mu)) / v
    return np.column_stack([wind_x - G0 * np.sin(gamma),
                            q - sb / cb * (p * ca + r * sa) - omega_y / cb,
                            p * sa - r * ca + omega_z])


def kinematic_steps(states, imu, dt, channel):
    """Return the kinematic change (n - 1,) of ``channel`` over each interval (trapezoid)."""
    rate = kinematic_rates(states, imu)[:, RATE_COLUMN[channel]]
    return 0.5 * float(dt) * (rate[:-1] + rate[1:])


def high_frequency_noise(states, imu, dt):
    """Return the air data's noise sigma (10,) where measured (:data:`MEASURED`), else NaN.

    The channel less its kinematic integral (none for the altitude), less a local quadratic over
    :data:`SMOOTHING_SAMPLES`; the residual's RMS over the white-noise gain of that smoother.
    """
    states = np.asarray(states, dtype=float)
    out = np.full(states.shape[1], np.nan)
    width = min(SMOOTHING_SAMPLES, len(states) - 2 + len(states) % 2)
    if width < 5:
        return out
    coefficients = savgol_coeffs(width, 2)
    gain = 1.0 - 2.0 * coefficients[width // 2] + np.sum(coefficients ** 2)
    half = width // 2
    for channel in MEASURED:
        d = states[:, channel].copy()
        if channel in RATE_COLUMN:      # the altitude, inertial, is smooth without kinematics
            d -= np.concatenate([[0.0], np.cumsum(kinematic_steps(states, imu, dt, channel))])
        residual = d - savgol_filter(d, width, 2, mode='interp')
        out[channel] = np.sqrt(np.mean(residual[half:-half] ** 2) / gain)
    return out


#: Air-data channels that share the air-data system's lag (V_a, alpha, beta, h).
AIR_DATA_CHANNELS = (0, 3, 4, 9)
#: Longest lag of the air data behind the IMU searched, samples.
MAX_AIR_DATA_DELAY = 4
#: A lag is taken only where it explains the forces better than none by this much: the mean
#: over windows of log(sum of squares at the lag / at none) (noise alone moves it by ~0.05).
DELAY_IMPROVEMENT = -0.1


def delay_scores(states, inputs, imu, max_delay=MAX_AIR_DATA_DELAY):
    """Return log(S(d) / S(0)) (max_delay + 1,) of one window, d = 0..max_delay samples.

    S(d): how well the air data at k + d explain the accelerometers' normal and lateral
    specific force at k -- the relative sums of squares of each axis's least-squares fit on
    (1, alpha, beta, the surfaces), added.  The forces respond to alpha and beta at once
    (quasi-steady aerodynamics), so a lag of the air data behind the IMU shows as a minimum at
    d > 0 (the time-skew step of data compatibility, Jategaonkar ch. 10).
    """
    states = np.asarray(states, dtype=float)
    m = len(states) - max_delay
    scores = np.zeros(max_delay + 1)
    for d in range(max_delay + 1):
        basis = np.column_stack([np.ones(m), states[d:d + m, 3], states[d:d + m, 4],
                                 np.asarray(inputs)[:m]])
        for axis in (2, 1):
            y = np.asarray(imu)[:m, axis]
            fit = basis @ np.linalg.lstsq(basis, y, rcond=None)[0]
            scores[d] += np.sum((y - fit) ** 2) / max(np.sum((y - y.mean()) ** 2), 1e-300)
    return np.log(np.maximum(scores, 1e-300) / max(scores[0], 1e-300))


def air_data_delay(mean_scores):
    """Return the lag (samples) that the mean of windows' :func:`delay_scores` shows, or 0.

    A lag is constant over a flight, so its scores are averaged over the flight's windows
    (one window alone is too noisy in moderate winds); 0 unless some lag improves the fit by
    :data:`DELAY_IMPROVEMENT`.
    """
    best = int(np.argmin(mean_scores))
    return best if mean_scores[best] < DELAY_IMPROVEMENT else 0


#: Spread of one window's :func:`delay_scores` from noise alone (the floor of the standard
#: error that decides which lags the data cannot tell apart).
DELAY_SCORE_NOISE = 0.05


def plausible_delays(scores, delay):
    """Return the lags (samples, ascending) the windows' ``scores`` (w, d) do not exclude.

    A lag is excluded where its mean score is worse than the best's by more than
    :data:`DELAY_IMPROVEMENT`'s size (the margin a lag needs to be taken) and two standard
    errors (the windows' spread of the difference, at least :data:`DELAY_SCORE_NOISE` per
    window); the span from the lowest lag not excluded to the highest, ``delay`` included.
    In calm air the forces' response to a smooth 3-2-1-1 tells a 2-sample lag of noisy
    (0.05 deg) angles from none poorly, and the estimate still depends on it
    (docs/robustness.md): equation error widens its covariance by the moves to these lags.
    """
    scores = np.atleast_2d(np.asarray(scores, dtype=float))
    n = len(scores)
    difference = scores - scores[:, [int(np.argmin(scores.mean(axis=0)))]]
    spread = difference.std(axis=0, ddof=1) if n > 1 else np.zeros(scores.shape[1])
    error = np.maximum(spread, DELAY_SCORE_NOISE) / np.sqrt(n)
    kept = difference.mean(axis=0) <= np.maximum(-DELAY_IMPROVEMENT, 2.0 * error)
    kept[int(delay)] = True
    lags = np.flatnonzero(kept)
    return tuple(range(int(lags.min()), int(lags.max()) + 1))


def aligned(states, inputs, imu, delay):
    """Return (states, inputs, imu) with the air data moved ``delay`` samples earlier.

    The last ``delay`` samples are dropped (their air data is not in the window).
    """
    if delay == 0:
        return states, inputs, imu
    n = len(states) - delay
    out = np.array(states[:n], dtype=float, copy=True)
    channels = list(AIR_DATA_CHANNELS)
    out[:, channels] = states[delay:, channels]
    return out, inputs[:n], imu[:n]


def imu_high_frequency_noise(imu):
    """Return the IMU's noise sigma (6,) from the data: each channel less a local quadratic.

    The same smoother as :func:`high_frequency_noise`; an upper bound (turbulence's
    accelerations count too), for an IMU whose messages state no covariance.
    """
    imu = np.asarray(imu, dtype=float)
    width = min(SMOOTHING_SAMPLES, len(imu) - 2 + len(imu) % 2)
    if width < 5:
        return np.full(imu.shape[1], np.nan)
    coefficients = savgol_coeffs(width, 2)
    gain = 1.0 - 2.0 * coefficients[width // 2] + np.sum(coefficients ** 2)
    half = width // 2
    residual = imu - savgol_filter(imu, width, 2, axis=0, mode='interp')
    return np.sqrt(np.mean(residual[half:-half] ** 2, axis=0) / gain)


@njit(cache=True)
def _log_likelihood(y, steps, ratio):
    """Concentrated log-likelihood of the local-level model (R = 1, Q = ratio)."""
    n = y.shape[0]
    s, p = y[0], 1.0
    total, log_f = 0.0, 0.0
    for k in range(1, n):
        predicted, p_predicted = s + steps[k - 1], p + ratio
        f = p_predicted + 1.0
        nu = y[k] - predicted
        total += nu * nu / f
        log_f += np.log(f)
        gain = p_predicted / f
        s, p = predicted + gain * nu, (1.0 - gain) * p_predicted
    m = n - 1
    return -0.5 * (log_f + m * np.log(total / m) + m)


def most_likely_ratio(y, steps):
    """Return Q / R of the local-level model of one channel by maximum likelihood (grid)."""
    y = np.ascontiguousarray(y, dtype=float)
    steps = np.ascontiguousarray(steps, dtype=float)
    likelihood = [_log_likelihood(y, steps, ratio) for ratio in RATIOS]
    return float(RATIOS[int(np.argmax(likelihood))])


def smoother_matrices(n, ratio):
    """Return (S_y (n, n), S_u (n, n - 1)): smoothed = S_y y + S_u steps (local level, RTS)."""
    p = np.empty(n)
    p_predicted = np.empty(n)
    gain = np.zeros(n)
    p[0] = 1.0
    for k in range(1, n):
        p_predicted[k] = p[k - 1] + ratio
        gain[k] = p_predicted[k] / (p_predicted[k] + 1.0)
        p[k] = (1.0 - gain[k]) * p_predicted[k]
    fy, fu = np.zeros((n, n)), np.zeros((n, n - 1))
    fy[0, 0] = 1.0
    for k in range(1, n):
        fy[k] = (1.0 - gain[k]) * fy[k - 1]
        fy[k, k] += gain[k]
        fu[k] = (1.0 - gain[k]) * fu[k - 1]
        fu[k, k - 1] += 1.0 - gain[k]
    sy, su = fy.copy(), fu.copy()
    for k in range(n - 2, -1, -1):
        c = p[k] / p_predicted[k + 1]
        sy[k] = fy[k] + c * (sy[k + 1] - fy[k])
        su[k] = fu[k] + c * (su[k + 1] - fu[k])
        su[k, k] -= c
    return sy, su


@dataclass
class Reconstruction:
    """The smoothed air-relative channels of one window (fixed Q / R: linear in the data)."""

    ratios: dict        # channel -> Q / R chosen
    matrices: dict      # channel -> (S_y, S_u)

    @classmethod
    def of_window(cls, states, imu, dt, noise_std, inputs=None, explained=None):
        """Choose the channels and their Q / R (maximum likelihood) on the window's data.

        ``noise_std`` (10,): the channels' noise; a channel whose noise variance is below
        :data:`RECONSTRUCTION_SHARE` of its variance in the window is left as measured.  With
        ``inputs`` (n, 3), the variance the surfaces do not explain (the augmentation moves the
        elevator with alpha: the regression separates what the surfaces do not).
        ``explained``: the channels the kinematics explain over the flight
        (:func:`explained_channels`); None: the window's own ratio decides.
        """
        n = len(states)
        ratios, matrices = {}, {}
        basis = np.ones((n, 1)) if inputs is None else np.column_stack([np.ones(n), inputs])
        for channel in RECONSTRUCTED:
            y = states[:, channel]
            partial = y - basis @ np.linalg.lstsq(basis, y, rcond=None)[0]
            if not noise_std[channel] ** 2 >= RECONSTRUCTION_SHARE * np.mean(partial ** 2):
                continue
            ratio = most_likely_ratio(states[:, channel],
                                      kinematic_steps(states, imu, dt, channel))
            if channel not in (explained_channels([{channel: ratio}]) if explained is None
                               else explained):
                continue
            ratios[channel] = ratio
            matrices[channel] = smoother_matrices(n, ratio)
        return cls(ratios, matrices)

    def apply(self, states, imu, dt):
        """Return the states with the reconstructed channels replaced by their smoothed values."""
        out = np.array(states, dtype=float, copy=True)
        for channel, (sy, su) in self.matrices.items():
            steps = kinematic_steps(states, imu, dt, channel)
            out[:, channel] = sy @ out[:, channel] + su @ steps
        return out

    def error_covariance(self, channel, n):
        """Return (n, n): the channel's error covariance per unit white noise.

        White (the identity) for a channel left as measured; for a reconstructed one the
        smoother's, S_y S_y^T less the window mean of the error, which the constant columns
        take (a smoothed error is mostly slow: its mean is most of it).
        """
        if channel not in self.matrices:
            return np.eye(n)
        sy = self.matrices[channel][0]
        centred = sy - sy.mean(axis=0, keepdims=True)
        return centred @ centred.T
