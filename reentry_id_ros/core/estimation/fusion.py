"""Fusion of window estimates across windows: a Kalman filter with considered common errors.

The 14 identifiable quantities q (:mod:`~..model.parameters`) move from one window to the next
as the a-priori database's build-up terms do at the windows' operating points, each term scaled
by a trend factor b_k of the vehicle, plus a random walk: q_w = q_{w-1} + D_w^T b + e_w,
D_w (m, p) each term's change of q since the last window, e_w ~ N(0, Q) (Q = diag of
``random_walk_std`` squared).  The state is (q, b); b starts at 1 with 1-sigma ``trend_std``
and walks by :data:`TREND_WALK` per window.  Each window's estimate z_w is a measurement of q_w
whose covariance comes in the parts of its :class:`ErrorBudget`.  A vehicle whose terms are
each the database's times a factor (the usual update of a database from flight) moves exactly
so: the filter learns the factors (a vehicle that does not follow the database's trend at all,
the reduced model, drives them to 0), and the windows' estimates are never pulled toward a
trend the vehicle does not have.  Chosen over recursive least squares with a forgetting factor
because the windows already come with covariances: the update weighs each window by its own
information (a window the gusts spoil counts little), and Q and the trend factors state in
parameter units how the aerodynamics may move, where a forgetting factor discounts every
direction alike.  With Q = 0 and no trend the fused covariance after w windows of equal R is
R / w (tested).

**Errors common to the windows** (the Schmidt-Kalman, "consider", filter; Jategaonkar, ch. 4).
Each common error l (an a-priori entry of the database, a considered sensor bias) moves window
w's estimate by f_w,l per unit (1-sigma), the same error in every window; the fused state moves
by s_l per unit.  With H = [I 0], the innovation nu = z_w - H x^- has the covariance
S = H P^- H^T + R_w + sum_l (f_w,l - H s_l)(f_w,l - H s_l)^T (what prior and window share
cancels), the gain is K = (P^- H^T + sum_l s_l (H s_l - f_w,l)^T) S^-1, and

    x = x^- + K nu,  P = (I - K H) P^- (I - K H)^T + K R_w K^T,  s_l = (I - K H) s_l + K f_w,l

with R_w the window's own noise (this update, the Joseph form, is the covariance of the
estimate for any gain K); the published covariance is H P H^T + sum_l H s_l s_l^T H^T +
the latest window's structure widening (the coloured-residual bound repeats with the
excitation: it is not averaged).  Fusing twenty windows that share a bias does not claim to
know it twenty times better; an error that moves each window's estimate differently (an
a-priori entry whose regressor changes from window to window) partly cancels, as it does in
the fused estimate.

**The gain.**  K is the per-quantity gain: quantity i moves by Cov(its error, nu_i) / S_ii
times its own innovation nu_i, and the covariance is the update above for this K (the Joseph
form: exact for any gain).  The trend factors take the optimal rows C_b S^-1 (C_b their
errors' covariance with nu): their block of the updated covariance depends on their own rows
only, so these rows minimise it whatever the quantities' rows are, and it never grows.  With
each quantity's innovation weighed by its own S_ii instead, a term that moves all 14
quantities was corrected 14 times over by correlated innovations: with windows narrower than
the trend's moves the factors' variances grew 100x per window, and the damaged elevon's
C_l,delta_a, halved, was 1.2 sigma from a prediction that spread (docs/robustness.md).  The
optimal K = C S^-1 also moves each quantity by the other quantities' innovations, through the
windows' correlations; those are the least reliable part of a window's covariance (the
a-priori model's linearised moves, the reconstruction, the model-structure errors), and the
full gain leverages them: the lift's constant and Mach slope, correlated near -1 within a
window, moved the fused lift-curve slope by +637 and -638 of its sigma from two windows that
were both within 0.3 sigma of the truth, and left it 1.6 sigma off (calm air, `flight`
sensors, off-nominal vehicles).  Measured on five kinds of world, ten windows, the fused
estimate after the last (docs/robustness.md): 1-sigma / 2-sigma shares 0.62-0.76 / 0.87-0.97
with the full gain, 0.71-0.82 / 0.96-1.0 with this one, for 0-2 fewer quantities within 10 %.
Each fused quantity lies between its prediction and its window's value; with windows of equal
covariance it is the running mean, whose covariance is R / w, whatever their correlations
(tested).

**Innovations larger than allowed.**  Where a quantity's mean squared innovation z over the
windows fused (since the start or the last change) exceeds the 95 % point of its distribution
for calibrated windows, its fused 1-sigma is scaled by its root (:attr:`WindowFusion.
innovation_factor`), up to the latest window's own 1-sigma: windows that disagree more than
their covariances allow widen the fused interval, never narrow it, and fusing never leaves an
estimate less certain than the window it ends with.

**A vehicle that changes.**  Each quantity's innovation is tested against its variance S_ii:
any |z| above :data:`CHANGE_SIGMA` is a detected change (a damaged surface, a new flight phase)
-- a per-quantity test, since a change is usually in a few quantities and the full chi^2
dilutes it: the prior's part of the state (and its moves by the common errors) is inflated by
:data:`CHANGE_INFLATION` before the update, so the fused estimate re-converges on the windows
after the change, and the detection is counted (:attr:`FusedEstimate.changes`).  A window whose
estimate or covariance is not finite, or not positive definite, is rejected and counted
(:attr:`FusedEstimate.rejected`): the state is predicted to it and not updated.  :meth:`reset`
forgets everything (a new flight, a replay restarted, other settings).
"""
from dataclasses import dataclass

import numpy as np
from scipy import stats

from .uncertainty import positive_definite


#: Innovation (in sigmas) of any quantity that is taken for a change of the vehicle: with 14
#: quantities, 5 sigma is a false-alarm rate of 1e-5 per window for Gaussian errors.
CHANGE_SIGMA = 5.0
#: Factor on the fused covariance when a change is detected.
CHANGE_INFLATION = 1e4
#: Random-walk 1-sigma per window of each trend factor: the vehicle's deviation from a
#: database term is not one constant over the term's range of alpha and Mach (without it, the
#: learned factors claimed 2-5 % and sat 3-4 sigma from the truth, docs/robustness.md).
TREND_WALK = 0.1
#: Level of the test that the windows' innovations are larger than their covariances allow.
INNOVATION_LEVEL = 0.95


def common_covariance(factors, size):
    """Return sum_l f_l f_l^T (size, size) of the common errors ``factors`` {label: (size,)}."""
    out = np.zeros((size, size))
    for f in factors.values():
        out += np.outer(f, f)
    return out


@dataclass(frozen=True)
class ErrorBudget:
    """A window estimate's covariance in the parts the fusion treats apart (p quantities).

    ``own`` (p, p): the sensors' noise, independent from window to window (averages out);
    ``structure`` (p, p): the model-structure widening (the coloured-residual bound), which
    repeats with the excitation and is not averaged (the latest window's counts);
    ``common`` {label: (p,)}: errors the same in every window (an a-priori entry, a sensor
    bias), each its 1-sigma move of the estimate, carried through the filter's weights.
    """

    own: np.ndarray
    structure: np.ndarray
    common: dict

    @property
    def covariance(self):
        """Return own + structure + the common errors' outer products (p, p)."""
        return self.own + self.structure + common_covariance(self.common, len(self.own))

    def weighted(self, weight, other_weight=None, other_own=None):
        """Return the budget of a linear combination of this estimate and another.

        The combination is ``weight`` @ this estimate + ``other_weight`` @ an estimate whose
        whole covariance ``other_own`` is its own (None: no other).
        """
        own = weight @ self.own @ weight.T
        if other_weight is not None:
            own = own + other_weight @ other_own @ other_weight.T
        structure = weight @ self.structure @ weight.T
        return ErrorBudget(0.5 * (own + own.T), 0.5 * (structure + structure.T),
                           {label: weight @ f for label, f in self.common.items()})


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


class WindowFusion:
    """Recursive information-weighted fusion of window estimates (module docstring).

    The state is the quantities q (p,) and ``trends`` trend factors b (m,), each the scale of
    one term of the a-priori model's build-up on the vehicle, prior N(1, ``trend_std``^2).
    """

    def __init__(self, size, random_walk_std, prior=None, detect_changes=True, trends=0,
                 trend_std=1.0, trend_walk_std=TREND_WALK):
        self.size = int(size)
        self.random_walk_std = np.broadcast_to(np.asarray(random_walk_std, dtype=float),
                                               (self.size,)).copy()
        if np.any(self.random_walk_std < 0) or not np.all(np.isfinite(self.random_walk_std)):
            raise ValueError('random_walk_std must be finite and >= 0')
        for name, value in (('trend_std', trend_std), ('trend_walk_std', trend_walk_std)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f'{name} must be finite and >= 0')
        self.trend_std = float(trend_std)
        self.trend_walk_std = float(trend_walk_std)
        self.trends = int(trends)
        self.prior = prior
        self.detect_changes = bool(detect_changes)
        self.reset()
        self.rejected = 0
        self.changes = 0

    def reset(self):
        """Forget every window fused (the counts of rejections and changes stay)."""
        self.state = self.covariance = None
        self.common = {}        # label -> the fused state's move per unit common error (p + m,)
        self.structure = None   # the latest window's structure part
        if self.prior is not None:
            estimate, covariance = (np.array(a, dtype=float) for a in self.prior)
            self._start(estimate, covariance, {})
        self.windows = 0
        self.innovation_chi2 = None
        self._innovations = (0, np.zeros(self.size))   # windows, sum of squared z since
        self.window_variance = np.full(self.size, np.inf)   # the latest window's

    @property
    def estimate(self):
        """Return the fused quantities (p,), None before the first window."""
        return None if self.state is None else self.state[:self.size]

    def _start(self, estimate, own, common):
        p, m = self.size, self.trends
        self.state = np.concatenate([estimate, np.ones(m)])
        self.covariance = np.zeros((p + m, p + m))
        self.covariance[:p, :p] = own
        self.covariance[p:, p:] = np.eye(m) * self.trend_std ** 2
        self.common = {k: np.concatenate([f, np.zeros(m)]) for k, f in common.items()}
        self.structure = np.zeros((p, p))

    def _state(self):
        p = self.size
        covariance = None
        if self.covariance is not None:
            moves = np.array(list(self.common.values())).reshape(-1, p + self.trends)[:, :p]
            covariance = self.covariance[:p, :p] + moves.T @ moves + self.structure
            # widened where the windows disagree, up to the latest window's own variance: fusing
            # never leaves an estimate less certain than the window it ends with
            room = np.sqrt(np.maximum(self.window_variance / np.diag(covariance), 1.0))
            factor = np.minimum(self.innovation_factor, room)
            covariance = covariance * np.outer(factor, factor)
        return FusedEstimate(None if self.state is None else self.estimate.copy(),
                             covariance, self.windows, self.rejected, self.changes,
                             self.innovation_chi2)

    @property
    def innovation_factor(self):
        """Return the factor (p,) on each quantity's fused 1-sigma from the innovations.

        sqrt of the mean squared innovation z of the windows since the start (or the last
        change) where that mean exceeds the 95 % point of its distribution for calibrated
        windows (chi^2_n / n), else 1: the windows disagree more than their covariances
        allow, and the fused covariance says so (never narrower, as equation error's
        variance factor).
        """
        factor = np.ones(self.size)
        count, squares = self._innovations
        if count:
            mean = squares / count
            limit = stats.chi2.ppf(INNOVATION_LEVEL, count) / count
            factor[mean > limit] = np.sqrt(mean[mean > limit])
        return factor

    def _predict(self, drift):
        """Move the state to this window: q^- = q + drift^T b (module docstring)."""
        p = self.size
        transition = np.eye(p + self.trends)
        if drift is not None:
            transition[:p, p:] = np.asarray(drift, dtype=float).T
        self.state = transition @ self.state
        self.covariance = transition @ self.covariance @ transition.T
        self.covariance[:p, :p] += np.diag(self.random_walk_std ** 2)
        self.covariance[p:, p:] += np.eye(self.trends) * self.trend_walk_std ** 2
        self.common = {k: transition @ f for k, f in self.common.items()}

    def update(self, estimate, covariance, budget=None, drift=None):
        """Fuse one window's estimate (p,) with covariance (p, p); return the FusedEstimate.

        ``budget``: the :class:`ErrorBudget` of ``covariance`` (None: all of it the window's
        own); ``drift`` (m, p) or None: each trend term's change of q since the last window.
        A window rejected still moves the fused estimate by the prediction.
        """
        z = np.asarray(estimate, dtype=float)
        total = np.asarray(covariance, dtype=float)
        if z.shape != (self.size,) or total.shape != (self.size, self.size):
            raise ValueError(f'need an estimate ({self.size},) and a covariance '
                             f'({self.size}, {self.size}), got {z.shape} and {total.shape}')
        if budget is None:
            budget = ErrorBudget(total, np.zeros_like(total), {})
        common = {label: np.asarray(f, dtype=float) for label, f in budget.common.items()}
        if any(f.shape != (self.size,) for f in common.values()):
            raise ValueError(f'each common error must be a move ({self.size},)')
        r = 0.5 * (budget.own + budget.own.T)
        if not (np.all(np.isfinite(z)) and r.shape == total.shape
                and np.all(np.isfinite(budget.structure))
                and positive_definite(total) and positive_definite(r)):
            self.rejected += 1
            if self.state is not None:
                self._predict(drift)
            return self._state()
        if self.state is None:
            self._start(z, r, common)
        else:
            self._predict(drift)
            self._correct(z, r, common)
        self.structure = np.array(budget.structure, dtype=float)
        self.window_variance = np.diag(total).copy()
        self.windows += 1
        return self._state()

    def _correct(self, z, r, common):
        """Update with window ``z``, its own noise ``r`` and ``common`` (Schmidt-Kalman)."""
        p = self.size
        zero = np.zeros(p)
        labels = sorted(self.common.keys() | common.keys())
        size = p + self.trends
        before = np.array([self.common.get(k, np.zeros(size)) for k in labels]
                          ).reshape(-1, size)
        window = np.array([common.get(k, zero) for k in labels]).reshape(-1, p)
        innovation = z - self.state[:p]
        predicted = self.covariance
        # what the prior and the window share cancels in the innovation
        apart = window - before[:, :p]
        spread = predicted[:p, :p] + r + apart.T @ apart
        z_scores = innovation / np.sqrt(np.diag(spread))
        # against the spread the windows so far have shown (a change is what they have not)
        self.innovation_chi2 = float(np.max(np.abs(z_scores / self.innovation_factor))) ** 2
        if self.detect_changes and self.innovation_chi2 > CHANGE_SIGMA ** 2:
            self.changes += 1
            self._innovations = (0, np.zeros(p))
            predicted = predicted.copy()
            predicted[:p, :p] *= CHANGE_INFLATION
            before[:, :p] *= np.sqrt(CHANGE_INFLATION)
            apart = window - before[:, :p]
            spread = predicted[:p, :p] + r + apart.T @ apart
        else:
            count, squares = self._innovations
            self._innovations = (count + 1, squares + z_scores ** 2)
        # the per-quantity gain (module docstring, "The gain"): each quantity's own innovation
        # only, K[:, i] = Cov(state error, innovation i) / S_ii; the trend factors' rows are
        # the optimal C_b S^-1
        cross = predicted[:, :p] - before.T @ apart
        gain = np.zeros((size, p))
        gain[p:] = np.linalg.solve(spread, cross[p:].T).T
        gain[:p] = np.diag(np.diag(cross[:p]) / np.diag(spread))
        keep = np.eye(size)
        keep[:, :p] -= gain
        self.state = self.state + gain @ innovation
        updated = keep @ predicted @ keep.T + gain @ r @ gain.T
        self.covariance = 0.5 * (updated + updated.T)
        self.common = dict(zip(labels, before @ keep.T + window @ gain.T))
