"""What the identifier knows of the vehicle before the flight: the a-priori aerodynamic model.

* :func:`preset_model` -- the preset model of the paper's Step 2: the structure of eq. (4) with
  the reference parameters a11..a62 and the fixed part of K from the first-order expansion of the
  Keshmiri fit at the trimmed reference condition
  (:func:`~reentry_id_ros.core.simulation.trim.reference_model`).  Every output-error fitness of
  the paper's pipeline simulates it, unchanged (the paper's numbers stay bit for bit).
* :class:`AprioriModel` -- what the default pipeline knows: an aerodynamic database (the
  Keshmiri fit shipped with the project, or the reduced model) expanded at each window's own
  operating point (its mean alpha, Mach and elevator), never at the actual vehicle's trim, with
  a relative 1-sigma uncertainty on every entry of K it does not estimate.  Equation error
  carries those entries as nuisance unknowns with that prior (:mod:`.equation_error`), so a
  database that is off by the size of a wind-tunnel-to-flight difference widens the intervals
  instead of biasing them.  No value of the actual vehicle reaches it.
"""
import functools
from dataclasses import dataclass

import numpy as np

from ..model.aerodynamics import (coefficient_matrix, F1, FA, FE, full_coefficients,
                                  identity_corrections, N_COEFFICIENTS, N_COMPONENTS,
                                  N_FEATURES, tangent_model)
from ..model.parameters import N_IDENTIFIABLE, to_identifiable
from ..simulation.trim import reference_model, trim

#: Relative 1-sigma of every entry of K the identifier does not estimate (damping, cross terms,
#: the Mach and elevator slopes of drag and pitching moment): the size of the differences
#: between pre-flight predictions and flight (docs/robustness.md, "A-priori model").
RELATIVE_UNCERTAINTY = 0.2
#: Relative 1-sigma of how the database's derivatives change away from the reference point: of
#: its second-order terms (:meth:`AprioriModel.curvature`) and of each first-order entry's
#: change from the trim tangent (:meth:`AprioriModel.prior_errors`).  A database's trends with
#: alpha, Mach and the surfaces are far less certain than its values at the point it was built
#: around (measured: a vehicle whose pitching moment's Mach slope stays at its trim value, the
#: reduced model, is 1-3x that change away from the database's at the window: docs/robustness.md).
VARIATION_UNCERTAINTY = 1.0
#: The databases an a-priori model can be: the Keshmiri fit, expanded at each window's operating
#: point, or the reduced model of the preset (its trim tangent everywhere).
DATABASES = ('keshmiri', 'reduced')


@functools.lru_cache(maxsize=1)
def preset_model():
    """Return the reference parameters (16,) and fixed part of K (6, 10) (cached, read-only)."""
    parameters, fixed = reference_model(trim())
    parameters.setflags(write=False)
    fixed.setflags(write=False)
    return parameters, fixed


@dataclass(frozen=True)
class AprioriModel:
    """An aerodynamic database and the relative uncertainty of the entries it fixes."""

    database: str = 'keshmiri'
    relative_uncertainty: float = RELATIVE_UNCERTAINTY
    variation_uncertainty: float = VARIATION_UNCERTAINTY

    def __post_init__(self):
        if self.database not in DATABASES:
            raise ValueError(f'a-priori database must be one of {DATABASES}, '
                             f'not {self.database!r}')
        for name in ('relative_uncertainty', 'variation_uncertainty'):
            value = getattr(self, name)
            if not 0.0 <= value < 10.0:
                raise ValueError(f'{name.replace("_", " ")} must be in [0, 10), not {value}')

    def expansion(self, centre):
        """Return (a11..a62 (16,), fixed part of K (6, 10)): the tangent at the operating point.

        ``centre`` (10,): the features of :data:`~..model.aerodynamics.FEATURE_NAMES` at the
        window's mean (the point the local truth expands about, docs/robustness.md).
        """
        if self.database == 'reduced':
            return preset_model()
        return tangent_model(np.asarray(centre, dtype=float))

    @property
    def build_up_terms(self):
        """Return how many build-up terms the database has (:meth:`build_up`)."""
        return 0 if self.database == 'reduced' else N_COMPONENTS

    def build_up(self, centre):
        """Return the identifiable quantities' parts from each build-up term (T, 14) at centre.

        Row k is what component k of the database (:data:`~..model.aerodynamics.COMPONENT_NAMES`,
        e.g. the C_m,alpha(alpha, Ma) term) contributes to q of :meth:`expansion`: the tangent
        is linear in each component's scale, so the rows sum to q.  A vehicle whose terms are
        each the database's times a factor (the usual update of a database from flight) has
        q = sum_k b_k row_k; the fusion learns the b_k from how q moves between windows
        (:mod:`.fusion`).  The reduced database has no terms: (0, 14).
        """
        if not self.build_up_terms:
            return np.zeros((0, N_IDENTIFIABLE))
        centre = np.asarray(centre, dtype=float)
        whole = to_identifiable(tangent_model(centre)[0])
        rows = np.empty((N_COMPONENTS, N_IDENTIFIABLE))
        for k in range(N_COMPONENTS):
            corrections = identity_corrections()
            corrections[k, 0] = 0.0
            rows[k] = whole - to_identifiable(tangent_model(centre, corrections)[0])
        return rows

    def prior_errors(self, fixed_entries, curvature):
        """Return (relative, variation): the signed 1-sigma parts of the prior of K and terms.

        ``fixed_entries`` (60,): vec(K) of :meth:`expansion` at the window; ``curvature`` (T,)
        the values of :meth:`curvature`.  Each (60 + T,): an entry v of K has the relative part
        k_rel v and the variation part k_var (v - v_ref) (v_ref its value in the trim tangent,
        the preset model); a second-order term has k_var v and no relative part.  Each part is
        one error of the vehicle against the model, the same in every window of a flight (a
        fraction of the value, a fraction of its change from trim): the fusion keeps them
        apart (:mod:`.fusion`).
        """
        values = np.asarray(fixed_entries, dtype=float)
        terms = np.asarray(curvature, dtype=float)
        reference = coefficient_matrix(*preset_model()).ravel()
        relative = np.concatenate([self.relative_uncertainty * values, np.zeros(len(terms))])
        variation = self.variation_uncertainty * np.concatenate([values - reference, terms])
        return relative, variation

    def curvature(self, centre):
        """Return (terms (T, 3) int, values (T,)): the database's second-order terms at centre.

        A term (row, i, j) is the coefficient of (f_i - c_i)(f_j - c_j) in C_row: d^2 C / d f_i
        d f_j, halved for i = j.  Alpha and the elevator with themselves and with every other
        feature but Mach (Mach barely moves in a window): the curvature a window whose alpha
        swings by degrees in winds sees, and the elevons' coupling (the aileron's roll power
        changes with the elevator's mean deflection).  The reduced database has none; terms the
        database has at exactly zero (the airframe's symmetry) are left out.
        """
        if self.database == 'reduced':
            return np.zeros((0, 3), dtype=np.int64), np.zeros(0)
        z0 = np.asarray(centre, dtype=float).copy()
        z0[F1] = 1.0
        pairs = ([(FA, FA), (FE, FE)] + [(FA, j) for j in range(FE, N_FEATURES)]
                 + [(FE, j) for j in range(FE + 1, N_FEATURES)])
        terms, values = [], []
        for i, j in pairs:
            second = _second_derivative(z0, i, j)
            if i == j:
                second = 0.5 * second
            for row in range(N_COEFFICIENTS):
                if second[row] != 0.0:
                    terms.append((row, i, j))
                    values.append(second[row])
        return np.array(terms, dtype=np.int64).reshape(-1, 3), np.array(values)

    def remainder(self, features, centre, matrix, terms, curvature):
        """Return what the database has beyond the window's model (n, 6), per sample.

        ``features`` (n, 10) of the window's samples; ``matrix`` (6, 10) the tangent K at
        ``centre`` (:meth:`expansion`), ``terms`` and ``curvature`` its second-order terms
        (:meth:`curvature`): the database's coefficients less K f and those terms, i.e. its
        third and higher orders (the Keshmiri fit's alpha^3 and alpha^4 of drag and pitching
        moment), which a window whose alpha swings by degrees sees as a slope the tangent does
        not have.  Zeros for the reduced database.
        """
        features = np.asarray(features, dtype=float)
        out = np.zeros((len(features), N_COEFFICIENTS))
        if self.database == 'reduced':
            return out
        centred = features - np.asarray(centre, dtype=float)
        for k, f in enumerate(features):
            full_coefficients(f, out[k])
        out -= features @ np.asarray(matrix, dtype=float).T
        for (row, i, j), value in zip(terms, curvature):
            out[:, row] -= value * centred[:, i] * centred[:, j]
        return out


#: The identifier's a-priori model unless told otherwise.
DEFAULT_APRIORI = AprioriModel()


#: Steps of the second derivatives (deg for alpha and the surfaces, rad for beta, the rates'
#: normalised units).
_STEPS = np.array([0.0, 0.05, 1e-3, 0.05, 0.05, 0.05, 1e-4, 1e-5, 1e-5, 1e-5])


def _coefficients(features):
    out = np.empty(N_COEFFICIENTS)
    full_coefficients(features, out)
    return out


def _second_derivative(z0, i, j):
    """d^2 C / d f_i d f_j (6,) of the Keshmiri fit at z0, by central differences."""
    hi, hj = _STEPS[i], _STEPS[j]
    if i == j:
        plus, minus = z0.copy(), z0.copy()
        plus[i] += hi
        minus[i] -= hi
        return (_coefficients(plus) - 2.0 * _coefficients(z0) + _coefficients(minus)) / hi ** 2
    corners = []
    for si, sj in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        z = z0.copy()
        z[i] += si * hi
        z[j] += sj * hj
        corners.append(_coefficients(z))
    return (corners[0] - corners[1] - corners[2] + corners[3]) / (4.0 * hi * hj)
