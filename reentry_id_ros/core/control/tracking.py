"""Tracking control from a linear model: LQR with integral action, its checks, its gain updates.

The controller the identification serves (docs/control.md).  It keeps the structure of the
stability augmentation (:mod:`~..simulation.trim`: discrete LQR state feedback) on the
short-period and lateral states x_s = (alpha, beta, mu, p, q, r) (rad, rad/s) and adds the
integrals z of the angle-of-attack and bank-angle errors (rad s), so that it tracks an
angle-of-attack command (an offset from trim) and a bank-angle command:

    u_k = u_trim - G [x_s,k - x_ref,k ; z_k] (deg),
    z_{k+1} = z_k + dt (x_s,k - x_ref,k)[alpha, mu]

G is designed on a discrete model (Phi, Gamma) of one RK4 step
(:func:`~..simulation.trim.linearise`) of the a-priori model at trim (the fixed design), of the
reduced model of eq. (4) with the identified a11..a62 (identification in the loop), or of the
actual vehicle (the oracle).  A
design is used only when its closed loop on the model it was designed on passes
:func:`check_design`: stable, and still stable with every surface's loop gain scaled by each of
:data:`GAIN_MARGIN_FACTORS` (a gain margin of that size at every input at once).  Integration
stops while a surface is at its limit (conditional integration, no wind-up).
"""
from dataclasses import dataclass, field

import numpy as np

from ..estimation.a_priori import preset_model
from ..model.aerodynamics import coefficient_matrix, tangent_model
from ..model.parameters import IDENTIFIABLE_NAMES, PARAMETER_NAMES, to_identifiable
from ..simulation.flight import SURFACE_LIMIT
from ..simulation.trim import discrete_lqr, linearise

_DEG = np.pi / 180.0
#: States the controller feeds back: alpha, beta, mu, p, q, r (indices of the state vector).
TRACKED_STATES = (3, 4, 5, 6, 7, 8)
#: The tracked states among them (alpha, mu) whose errors are integrated.
INTEGRATED = (0, 2)
N_DESIGN = len(TRACKED_STATES) + len(INTEGRATED)
# LQR weights: inverse squares of the acceptable excursions of x_s (rad, rad/s), of the
# integrals (rad s) and of the deflections (deg); x_s's as the augmentation's
_STATE_SCALE = np.array([1.0 * _DEG, 0.5 * _DEG, 2.0 * _DEG, 2.0 * _DEG, 1.0 * _DEG,
                         2.0 * _DEG, 0.5 * _DEG, 2.0 * _DEG])
_INPUT_SCALE = np.array([2.0, 2.0, 2.0])
#: Loop-gain factors at which every surface's channel must still be stable (-6 dB, +3.5 dB).
GAIN_MARGIN_FACTORS = (0.5, 1.5)
#: Largest spectral radius a closed loop may have on its design model.
MAX_SPECTRAL_RADIUS = 0.9995
#: The identified quantities a design from an estimate needs determined: the lift-curve slope,
#: the pitching moment's alpha and elevator slopes, C_l,beta and the aileron's, C_n's rudder
#: slope and C_n,beta (the entries the short period and the lateral modes rest on).
NEEDED = ('a12+a21', 'a42', 'a43', 'a51', 'a52', 'a61', 'a62')
#: A needed quantity is determined when its 1-sigma is at most this fraction of its value.
MAX_RELATIVE_STD = 0.3


class DesignError(ValueError):
    """A design that cannot be used; ``str`` is the reason, one line."""


@dataclass(frozen=True)
class CommandSchedule:
    """Piecewise-constant commands: from ``times[i]`` s on, ``alpha[i]`` and ``bank[i]`` deg.

    ``alpha`` is an offset from trim, ``bank`` the bank angle; times count from the first
    sample.  Before the first time both commands are zero (trim, wings level).
    """

    times: tuple = (2.0, 6.0, 10.0, 14.0, 18.0, 22.0, 26.0)
    alpha: tuple = (1.0, 1.0, -1.0, -1.0, 1.0, 0.0, 0.0)
    bank: tuple = (0.0, 10.0, 10.0, -10.0, -10.0, 10.0, 0.0)

    def __post_init__(self):
        n = len(self.times)
        if len(self.alpha) != n or len(self.bank) != n:
            raise ValueError(f'the schedule needs as many alpha and bank values as times '
                             f'({n}), got {len(self.alpha)} and {len(self.bank)}')
        values = np.concatenate([self.times, self.alpha, self.bank]).astype(float)
        if not np.all(np.isfinite(values)):
            raise ValueError('the schedule has a non-finite value')
        if np.any(np.diff(self.times) <= 0):
            raise ValueError('the schedule times must increase')

    @classmethod
    def from_flat(cls, values):
        """Return the schedule of a flat list [t0, alpha0, bank0, t1, ...] (a node parameter)."""
        values = [float(v) for v in values]
        if len(values) % 3:
            raise ValueError(f'the schedule needs triples (time s, alpha offset deg, bank deg); '
                             f'{len(values)} values is not a multiple of 3')
        return cls(tuple(values[0::3]), tuple(values[1::3]), tuple(values[2::3]))

    def at(self, t):
        """Return (alpha offset, bank angle) commanded at t, deg."""
        i = int(np.searchsorted(self.times, t, side='right')) - 1
        return (0.0, 0.0) if i < 0 else (float(self.alpha[i]), float(self.bank[i]))


@dataclass(frozen=True)
class TrackingDesign:
    """A gain G (3, 8) (deg per rad, rad/s, rad s) and the radii of its checked closed loops."""

    gain: np.ndarray
    spectral_radius: float          # of the closed loop on the design model
    margin_radii: tuple             # at GAIN_MARGIN_FACTORS


def design_model(phi, gamma, dt):
    """Return (A, B) (8, 8), (8, 3) of x_s and the integrals from one step's (Phi, Gamma)."""
    idx = list(TRACKED_STATES)
    a = np.zeros((N_DESIGN, N_DESIGN))
    a[:6, :6] = phi[np.ix_(idx, idx)]
    for row, state in enumerate(INTEGRATED):
        a[6 + row, state] = dt
        a[6 + row, 6 + row] = 1.0
    b = np.zeros((N_DESIGN, 3))
    b[:6] = gamma[idx, :]
    return a, b


def check_design(gain, a, b):
    """Return (spectral radius, radii at the margin factors); DesignError when it fails."""
    radius = float(np.max(np.abs(np.linalg.eigvals(a - b @ gain))))
    margins = tuple(float(np.max(np.abs(np.linalg.eigvals(a - factor * b @ gain))))
                    for factor in GAIN_MARGIN_FACTORS)
    if not np.isfinite(radius) or radius >= MAX_SPECTRAL_RADIUS:
        raise DesignError(f'closed loop not stable enough on its model (spectral radius '
                          f'{radius:.5f} >= {MAX_SPECTRAL_RADIUS})')
    for factor, margin in zip(GAIN_MARGIN_FACTORS, margins):
        if not margin < 1.0:
            raise DesignError(f'closed loop unstable with the loop gain x {factor:g} '
                              f'(spectral radius {margin:.5f})')
    return radius, margins


def design_tracking(phi, gamma, dt):
    """Discrete LQR with integral action on one step's (Phi, Gamma); DesignError if it fails."""
    a, b = design_model(phi, gamma, dt)
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise DesignError('the model has a non-finite entry')
    try:
        gain = discrete_lqr(a, b, np.diag(1.0 / _STATE_SCALE ** 2),
                            np.diag(1.0 / _INPUT_SCALE ** 2))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f'no Riccati solution: {exc}') from None
    radius, margins = check_design(gain, a, b)
    return TrackingDesign(gain, radius, margins)


def vehicle_design(point, dt, corrections=None, model='full', matrix=None):
    """Design on a vehicle's model at ``point``: the a-priori model, or an actual vehicle's.

    The Keshmiri fit with ``corrections`` (None: the a-priori model itself), or an actual
    vehicle's ``model`` with its K ``matrix`` (the reduced model's) and corrections.
    """
    matrix = np.zeros((6, 10)) if matrix is None else matrix
    phi, gamma = linearise(model, matrix, point, dt, corrections)
    return design_tracking(phi, gamma, dt)


def undetermined(values, std, needed=NEEDED, max_relative=MAX_RELATIVE_STD):
    """Return the names among ``needed`` whose estimate is missing, non-finite or too uncertain."""
    out = []
    for name in needed:
        value, sigma = values.get(name, np.nan), std.get(name, np.nan)
        if not (np.isfinite(value) and np.isfinite(sigma) and sigma <= max_relative * abs(value)):
            out.append(name)
    return out


def at_design_point(values, centre):
    """Return ``values`` (by name) moved from the window's operating point to trim.

    An estimate is the tangent at the window's centre; the design is at trim.  What the data
    say about the vehicle is the estimate's difference from the a-priori model (the Keshmiri
    fit) at the same point; that difference, added to the a-priori model at trim, is the
    identified model there.  Without a centre (None) the values are taken as they are.
    """
    if centre is None:
        return dict(values)
    shift = to_identifiable(preset_model()[0]) - to_identifiable(tangent_model(centre)[0])
    out = dict(values)
    for name, delta in zip(IDENTIFIABLE_NAMES, shift):
        if name in out:
            out[name] = out[name] + float(delta)
    return out


def identified_model(values, std, fixed_matrix, point, dt, a_priori, centre=None):
    """Return one step's (Phi, Gamma) of the reduced model (eq. (4)) with an estimate's a11..a62.

    ``values`` and ``std`` by name (a11..a62 and the sums, as the estimate topics carry them),
    the tangent at the window's operating point ``centre`` (None: at trim), moved to trim by
    :func:`at_design_point`.  The needed quantities (:data:`NEEDED`) must be determined where
    they were estimated (DesignError otherwise); the other identifiable quantities that are
    not keep the a-priori values ``a_priori`` (16,), and so does the split of each sum.
    """
    missing = undetermined(values, std)
    if missing:
        raise DesignError(f'not determined: {", ".join(missing)}')
    at_trim = at_design_point(values, centre)
    parameters = np.array(a_priori, dtype=float)
    for name in IDENTIFIABLE_NAMES:
        if undetermined(values, std, (name,)):
            continue
        if '+' in name:     # a sum: its first part takes it
            first, second = name.split('+')
            parameters[PARAMETER_NAMES.index(first)] = (
                at_trim[name] - parameters[PARAMETER_NAMES.index(second)])
        else:
            parameters[PARAMETER_NAMES.index(name)] = at_trim[name]
    return linearise('reduced', coefficient_matrix(parameters, fixed_matrix), point, dt)


def limited_gain(current, designed, max_change, origin=None, max_deviation=np.inf):
    """Return the gain ``max_change`` (relative, Frobenius) of the way to ``designed``, at most.

    With ``origin`` (the a-priori design) the result is then projected onto the ball of
    relative radius ``max_deviation`` around it (bounded adaptation: however the estimates
    wander, the gains stay near a design known to fly).
    """
    step = np.linalg.norm(designed - current)
    allowed = max_change * np.linalg.norm(current)
    gain = designed if step <= allowed else current + (allowed / step) * (designed - current)
    if origin is not None:
        deviation = np.linalg.norm(gain - origin)
        radius = max_deviation * np.linalg.norm(origin)
        if deviation > radius:
            gain = origin + (radius / deviation) * (gain - origin)
    return gain


@dataclass
class GainChange:
    """A gain change (or a refused one): when, from which window, why."""

    time: float                 # sample time it took effect (or was refused), s
    window_end: float           # the estimate's window end, s (nan: not from an estimate)
    accepted: bool
    reason: str
    gain: np.ndarray = None


@dataclass
class TrackingController:
    """The tracking law and its gain updates, sample by sample (the controller node's core).

    :meth:`command` returns the deflections for a measured state; estimates offered with
    :meth:`offer` are considered at the first sample at least ``update_delay`` s after their
    window's end (so the same flight gives the same updates however late the estimates came
    within that delay), each at most ``max_change`` of the way from the current gain and never
    farther than ``max_deviation`` from the a-priori design (:func:`limited_gain`); the blended
    gain must pass :func:`check_design` on the identified
    model, otherwise the current gain stays.  ``changes`` keeps every decision.
    """

    design: TrackingDesign
    point: object                   # the TrimPoint the law is about
    dt: float
    schedule: CommandSchedule = field(default_factory=CommandSchedule)
    update_delay: float = 1.5       # s after the window's end
    max_change: float = 0.5
    max_deviation: float = 0.5
    fixed_matrix: np.ndarray = None     # a-priori fixed part of K (identified designs)
    a_priori: np.ndarray = None         # a-priori a11..a62
    start_time: float = 0.0

    def __post_init__(self):
        self.gain = np.array(self.design.gain, dtype=float)
        self.integral = np.zeros(len(INTEGRATED))
        self.changes = []
        self._pending = []          # (window_end, values, std, adequate, centre)
        self.last_time = None

    def reference(self, t):
        """Return x_ref of the tracked states at t (rad): trim plus the commanded alpha, bank."""
        alpha, bank = self.schedule.at(t - self.start_time)
        ref = self.point.state[list(TRACKED_STATES)].copy()
        ref[0] += alpha * _DEG
        ref[2] = bank * _DEG
        return ref

    def command(self, t, state):
        """Return the deflections (3,) deg for the measured state (10,) at t (no excitation)."""
        self._consider(t)
        error = np.asarray(state, dtype=float)[list(TRACKED_STATES)] - self.reference(t)
        u = self.point.inputs - self.gain @ np.concatenate([error, self.integral])
        clipped = np.clip(u, -SURFACE_LIMIT, SURFACE_LIMIT)
        if np.array_equal(clipped, u):
            self.integral += self.dt * error[list(INTEGRATED)]
        self.last_time = t
        return clipped

    def offer(self, window_end, values, std, adequate, centre=None):
        """Queue an estimate (by name) of the window ending at ``window_end``, s.

        ``centre`` (10,): the window's operating point
        (:func:`~..simulation.truth.operating_point`), where the estimate is the vehicle's
        tangent; None: the estimate is taken as it is at trim.
        """
        self._pending.append((float(window_end), dict(values), dict(std), bool(adequate),
                              None if centre is None else np.asarray(centre, dtype=float)))

    def _consider(self, t):
        due = [p for p in self._pending if p[0] + self.update_delay <= t + 1e-9]
        if not due:
            return
        self._pending = [p for p in self._pending if p not in due]
        window_end, values, std, adequate, centre = due[-1]    # the latest fused one says all
        if not adequate:
            self.changes.append(GainChange(t, window_end, False, 'window flagged inadequate'))
            return
        try:
            phi, gamma = identified_model(values, std, self.fixed_matrix, self.point, self.dt,
                                          self.a_priori, centre)
            gain = limited_gain(self.gain, design_tracking(phi, gamma, self.dt).gain,
                                self.max_change, self.design.gain, self.max_deviation)
            check_design(gain, *design_model(phi, gamma, self.dt))
        except DesignError as exc:
            self.changes.append(GainChange(t, window_end, False, str(exc)))
            return
        except Exception as exc:  # noqa: B902 - a bad estimate must never stop the controller
            self.changes.append(GainChange(
                t, window_end, False, f'design failed: {type(exc).__name__}: {exc}'))
            return
        self.gain = gain
        self.changes.append(GainChange(t, window_end, True, 'estimate accepted', gain.copy()))
