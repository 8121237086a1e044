"""Fusion of window estimates across windows: information-weighted update, random-walk model.

The parameters (the 14 identifiable quantities, :mod:`.identifiable`) are modelled as a random
walk from one window to the next, q_{w+1} = q_w + e_w with e_w ~ N(0, Q) (Q = diag of
``random_walk_std`` squared), and each window's estimate z_w as a measurement of q_w with its
published covariance R_w.  The fused estimate is then the Kalman filter of that model:

    predict  P^- = P + Q
    update   P = ((P^-)^-1 + R_w^-1)^-1,  q = P ((P^-)^-1 q^- + R_w^-1 z_w)

i.e. the information-weighted mean of the windows, with older windows discounted through Q
(computed in the equivalent Kalman-gain form K = P^- (P^- + R_w)^-1 with the Joseph update,
scaled to unit diagonal, so that covariances many decades apart lose no digits).
Chosen over recursive least squares with a forgetting factor because the windows already come
with covariances: the update weighs each window by its own information (a window the gusts spoil
counts little), and Q states in parameter units how fast the aerodynamics may drift (Mach falls
by about 0.01 per 1.5 s window), where a forgetting factor discounts every direction alike.
With Q = 0 the fused covariance after w windows of equal R is R / w (tested).
A window whose estimate or covariance is not finite, or not positive definite, is rejected and
counted (:attr:`FusedEstimate.rejected`); the fused state is left as it was.

**Errors common to the windows.**  Part of a window's covariance does not average out over
windows: the a-priori model's errors, a sensor bias (``common``, :mod:`.equation_error`), each
given as its 1-sigma move f_w,l of the window's estimate, C_w = sum_l f_w,l f_w,l^T; the same
label l is the same error delta_l in every window.  The filter weighs the windows by the rest,
R_w - C_w, and carries each common error through its own weights (the "consider" filter of
Schmidt; Jategaonkar, ch. 4): the fused estimate q = (I - K) q^- + K z_w moves by
s_l = (I - K) s_l^- + K f_w,l per unit delta_l, and the published covariance is
P + sum_l s_l s_l^T.  Fusing twenty windows that share a bias does not claim to know it twenty
times better; an error that moves each window's estimate differently (an a-priori entry whose
regressor changes from window to window) partly cancels, as it does in the fused estimate.

**Derivatives that move with the operating point.**  A window's local derivatives change with
its alpha, Mach and mean deflections (the aileron's roll power with the elevator's mean
deflection by more than ten of its window sigmas from one window to the next, measured).  The
prediction takes the a-priori model's change between the windows' operating points as a known
drift d_w, with 1-sigma ``drift_std`` (the model's variation uncertainty):
q^- = q + d_w, P^- = P + Q + diag(drift_std^2); the filter estimates the vehicle's offset from
the model's trend.

**A vehicle that changes.**  Each quantity's innovation (z_w - q^-)_i is tested against its
variance (P^- + R_w)_ii: any |z| above :data:`CHANGE_SIGMA` is a detected change (a damaged
surface, a new flight phase) -- a per-quantity test, since a change is usually in a few
quantities and the full chi^2 dilutes it: P is inflated by :data:`CHANGE_INFLATION` before the
update, so the fused estimate re-converges on the windows after the change, and the detection
is counted (:attr:`FusedEstimate.changes`).  :meth:`reset` forgets everything (a new flight, a
replay restarted, other settings).
"""
from dataclasses import dataclass

import numpy as np

#: Innovation (in sigmas) of any quantity that is taken for a change of the vehicle: with 14
#: quantities, 5 sigma is a false-alarm rate of 1e-5 per window for Gaussian errors.
CHANGE_SIGMA = 5.0
#: Factor on the fused covariance when a change is detected.
CHANGE_INFLATION = 1e4


def common_covariance(factors, size):
    """Return sum_l f_l f_l^T (size, size) of the common errors ``factors`` {label: (size,)}."""
    out = np.zeros((size, size))
    for f in factors.values():
        out += np.outer(f, f)
    return out


@dataclass
class FusedEstimate:
    """The fused estimate after a window."""

    estimate: np.ndarray     # (p,)
    covariance: np.ndarray   # (p, p)
    windows: int             # windows fused so far
    rejected: int            # windows rejected so far
    changes: int = 0         # changes of the vehicle detected so far
    innovation_chi2: float = None  # largest squared innovation z of the latest window

    @property
    def standard_errors(self):
        """Return the 1-sigma of the fused estimate (p,)."""
        return np.sqrt(np.diag(self.covariance))


def _scaled(matrix):
    """Return (matrix scaled to unit diagonal, the scale sqrt(diag))."""
    scale = np.sqrt(np.abs(np.diag(matrix)))
    scale[scale == 0] = 1.0
    return matrix / np.outer(scale, scale), scale


class WindowFusion:
    """Recursive information-weighted fusion of window estimates (random-walk parameters)."""

    def __init__(self, size, random_walk_std, prior=None, detect_changes=True):
        self.size = int(size)
        self.random_walk_std = np.broadcast_to(np.asarray(random_walk_std, dtype=float),
                                               (self.size,)).copy()
        if np.any(self.random_walk_std < 0) or not np.all(np.isfinite(self.random_walk_std)):
            raise ValueError('random_walk_std must be finite and >= 0')
        self.prior = prior
        self.detect_changes = bool(detect_changes)
        self.reset()
        self.rejected = 0
        self.changes = 0

    def reset(self):
        """Forget every window fused (the counts of rejections and changes stay)."""
        self.estimate = self.covariance = None
        self.common = {}        # label -> the fused estimate's move per unit common error
        self.shared = np.zeros((self.size, self.size))
        if self.prior is not None:
            self.estimate, self.covariance = (np.array(a, dtype=float) for a in self.prior)
        self.windows = 0
        self.innovation_chi2 = None

    def _state(self):
        covariance = None if self.covariance is None \
            else self.covariance + common_covariance(self.common, self.size) + self.shared
        return FusedEstimate(None if self.estimate is None else self.estimate.copy(),
                             covariance, self.windows, self.rejected, self.changes,
                             self.innovation_chi2)

    def update(self, estimate, covariance, common=None, drift=None, drift_std=None,
               shared=None):
        """Fuse one window's estimate (p,) with covariance (p, p); return the FusedEstimate.

        ``common`` {label: (p,)} or None: the errors shared with the other windows, each as its
        1-sigma move of ``estimate`` (part of ``covariance``); ``drift`` (p,) and ``drift_std``
        (p,): the expected change since the last window and its 1-sigma (None: none).
        """
        z = np.asarray(estimate, dtype=float)
        total = np.asarray(covariance, dtype=float)
        if z.shape != (self.size,) or total.shape != (self.size, self.size):
            raise ValueError(f'need an estimate ({self.size},) and a covariance '
                             f'({self.size}, {self.size}), got {z.shape} and {total.shape}')
        common = {label: np.asarray(f, dtype=float) for label, f in (common or {}).items()}
        if any(f.shape != (self.size,) for f in common.values()):
            raise ValueError(f'each common error must be a move ({self.size},)')
        total = 0.5 * (total + total.T)
        shared = np.zeros_like(total) if shared is None else np.asarray(shared, dtype=float)
        r = total - common_covariance(common, self.size) - shared
        try:
            if not (np.all(np.isfinite(z)) and np.all(np.isfinite(total))
                    and np.all(np.isfinite(r))):
                raise np.linalg.LinAlgError('not finite')
            np.linalg.cholesky(_scaled(total)[0])
            np.linalg.cholesky(_scaled(r)[0])
        except np.linalg.LinAlgError:
            self.rejected += 1
            return self._state()
        if self.estimate is None:
            self.estimate, self.covariance = z.copy(), r
            self.common = common
        else:
            walk = self.random_walk_std ** 2
            prior = self.estimate
            if drift is not None:
                prior = prior + np.asarray(drift, dtype=float)
                walk = walk + np.asarray(drift_std, dtype=float) ** 2
            predicted = self.covariance + np.diag(walk)
            innovation = z - prior
            z_scores = innovation / np.sqrt(np.diag(predicted) + np.diag(total))
            self.innovation_chi2 = float(np.max(np.abs(z_scores))) ** 2
            if self.detect_changes and self.innovation_chi2 > CHANGE_SIGMA ** 2:
                self.changes += 1
                predicted = predicted * CHANGE_INFLATION
            # Kalman form of the information update, solved in coordinates scaled to unit
            # diagonal: window covariances span many decades (1e-20 relative for noise-free
            # data), where inverting P and R separately loses every digit
            spread, scale = _scaled(predicted + r)
            gain = np.linalg.solve(spread, (predicted / scale[None, :]).T).T / scale[None, :]
            identity = np.eye(self.size)
            self.estimate = prior + gain @ innovation
            updated = ((identity - gain) @ predicted @ (identity - gain).T + gain @ r @ gain.T)
            self.covariance = 0.5 * (updated + updated.T)
            zero = np.zeros(self.size)
            self.common = {label: (identity - gain) @ self.common.get(label, zero)
                           + gain @ common.get(label, zero)
                           for label in self.common.keys() | common.keys()}
        self.shared = 0.5 * (shared + shared.T)
        self.windows += 1
        return self._state()
