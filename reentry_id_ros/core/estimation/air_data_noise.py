"""The air data's white noise as the residuals of a window bound it (equation error's "Noise").

A recording without an air-data spec leaves the noise of V_a, alpha and beta to the data.  The
equation-error fit bounds it from above, two ways: the high-frequency content of each channel
after its kinematic prediction (:func:`~.reconstruction.high_frequency_noise`, turbulence
counts), and the residuals' excess over what the IMU's noise explains (model error counts):
:func:`residual_noise`, with the fit's degrees of freedom taken out (:func:`kept_share`).
:func:`air_noise` combines them with what was stated.
"""
import numpy as np
from scipy.optimize import nnls

from .uncertainty import scaled_inverse

#: An equation bounds a channel's noise (:func:`residual_noise`) where the channel's predicted
#: part of its residual sum of squares is at least this share.
NOISE_BOUND_SHARE = 0.1


def kept_share(a_weighted, prior):
    """Return 1 - h_ii (m,): the share of each row's noise left in the residuals by the fit.

    h_ii the leverage of row i, the diagonal of A_w (A_w^T A_w + diag(prior))^-1 A_w^T, in
    [0, 1): the fit of p unknowns takes p rows' worth of the noise (the degrees of freedom of
    RSS / (n - p)).  Without the errors-in-variables correction, which can leave the
    information nearly singular (leverages above 1, overflowing predictions: measured).
    """
    information = a_weighted.T @ a_weighted + np.diag(prior)
    leverage = np.einsum('ij,ij->i', a_weighted @ scaled_inverse(information), a_weighted)
    return np.clip(1.0 - leverage, 0.0, 1.0)


def air_noise(stated, high_frequency, residual):
    """Return {air channel: (sigma used, the data's sigma, source)}.

    The data's sigma is the estimate the errors-in-variables correction uses; the sigma used
    for the covariance is the larger of it and the stated one.
    """
    share = 1.0
    alpha_data = min(high_frequency[3], residual.get(3, np.inf))
    if np.isfinite(alpha_data):
        # alpha's high frequencies are turbulence by this factor (all of it where the
        # equations leave none to alpha's noise)
        share = max(1.0, high_frequency[3] / alpha_data) if alpha_data > 0 else np.inf
    data = {3: alpha_data,
            4: min(high_frequency[4], max(residual.get(4, 0.0), high_frequency[4] / share)),
            0: high_frequency[0], 9: high_frequency[9]}
    out = {}
    for channel, value in data.items():
        value = float(value) if np.isfinite(value) else float(stated[channel])
        if value > stated[channel]:
            out[channel] = (value, value, 'data')
        else:
            out[channel] = (float(stated[channel]), value, 'stated')
    return out


def residual_noise(observed, predicted, sigma, rows):
    """Return {alpha, beta: sigma}: the most each channel's white noise can be, by the residuals.

    ``predicted`` {channel: (6,)}: each noise channel's part of the residual sums of squares
    per equation at its ``sigma`` (the fit's degrees of freedom taken out, :func:`kept_share`).
    Non-negative least squares over the equations for the two channels' variance scales, every
    other channel at its sigma; model error counts as noise here (an upper bound).  A white
    noise makes its part in every equation it enters, so no equation may hold less than that:
    each scale is held to the tightest equation's bound, over the equations where the channel's
    part is at least :data:`NOISE_BOUND_SHARE` and the sum of squares at least the parts of the
    channels other than alpha and beta (the IMU's, V_a's, the altitude's): that sum at the upper
    end of its sampling spread (two standard errors of a sum of ``rows`` squares) less those
    parts, over this channel's (the other angle's part may be nil: not taken off).  Measured:
    structure error in the drag equation made the least-squares alpha noise 10x the sensor's in
    strong winds with the full aerodynamics, while lift and pitch allowed 1.7x; the
    errors-in-variables correction at 10x made the lift-curve slope 7 % too steep.
    """
    keys = [(3, None), (4, None)]
    others = sum((v for k, v in predicted.items() if k not in keys), np.zeros(len(observed)))
    basis = np.array([predicted[k] for k in keys]).T
    if not np.all(np.isfinite(basis)) or not np.any(basis):
        return {}
    scales, _ = nnls(basis, np.maximum(observed - others, 0.0))
    upper = observed * (1.0 + 2.0 * np.sqrt(2.0 / np.maximum(rows, 1)))
    out = {}
    # an equation whose sum of squares is below what the other channels' noise alone makes
    # there does not hold its noise model: it bounds nothing
    holds = observed >= others
    for i, key in enumerate(keys):
        part = basis[:, i] * scales[i]
        enters = holds & (basis[:, i] > 0) & (part >= NOISE_BOUND_SHARE * observed)
        bounds = (upper - others)[enters] / basis[enters, i]
        scale = min(scales[i], float(np.min(bounds))) if bounds.size else scales[i]
        out[key[0]] = sigma[key] * np.sqrt(scale)
    return out
