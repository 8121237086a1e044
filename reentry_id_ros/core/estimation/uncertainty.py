"""Cramer-Rao bounds of an output-error estimate, and of the identifiable sums of eq. (4).

:func:`unit_diagonal`, :func:`positive_definite` and :func:`scaled_inverse` check, solve and
invert information and covariance matrices whose entries span many decades (the unknowns' units)
without losing digits.

The information matrix of output error with Gaussian white measurement noise is
M = J^T J / sigma^2, J the (noise-scaled) output sensitivities; the Cramer-Rao bound of the
parameters is M^-1 (Jategaonkar, *Flight Vehicle System Identification*, 2nd ed., sec. 4.x;
Klein & Morelli, *Aircraft System Identification*, ch. 6). In eq. (4) a12 and a21 multiply the
same regressor (alpha) and a13 and a22 the same one (Mach) in the same entry of K, so their
sensitivity columns are equal: only the sums a12 + a21 (the lift-curve slope) and a13 + a22 are
determined, their parts lie in the null space of J and get infinite standard errors.
"""
from dataclasses import dataclass, field

import numpy as np


def unit_diagonal(matrix):
    """Return (``matrix`` scaled to unit diagonal, the scale sqrt|diag|, 1 where it is 0)."""
    matrix = np.asarray(matrix, dtype=float)
    scale = np.sqrt(np.abs(np.diag(matrix)))
    scale[scale == 0] = 1.0
    return matrix / np.outer(scale, scale), scale


def positive_definite(matrix):
    """Tell whether the symmetric part of ``matrix`` is finite and positive definite.

    Checked by a Cholesky factorisation in coordinates scaled to unit diagonal
    (:func:`unit_diagonal`), which a covariance whose entries span decades passes.
    """
    matrix = np.asarray(matrix, dtype=float)
    if not np.all(np.isfinite(matrix)):
        return False
    try:
        np.linalg.cholesky(unit_diagonal(0.5 * (matrix + matrix.T))[0])
    except np.linalg.LinAlgError:
        return False
    return True


def scaled_inverse(matrix):
    """Return the inverse of a symmetric positive-definite ``matrix``, symmetric.

    Inverted in coordinates scaled to unit diagonal (:func:`unit_diagonal`): the quantities'
    scales span decades (a11 about 1e-2, a53 about 1e-5), where a plain inverse keeps only a
    few digits of the small entries and is not symmetric to them.
    """
    scaled, scale = unit_diagonal(matrix)
    inverse = np.linalg.inv(scaled) / np.outer(scale, scale)
    return 0.5 * (inverse + inverse.T)


@dataclass
class CramerRaoResult:
    """Cramer-Rao bounds of an output-error estimate.

    ``standard_errors`` (p,) is inf for parameters with a component in the numerical null space
    of J (not determined by the window); ``covariance`` and ``correlation`` (p, p) are NaN in
    their rows and columns. ``singular_values`` of J, descending; ``condition_number`` =
    s_max / s_min (inf when rank deficient); ``rank``; ``sigma2`` the residual variance.
    """

    standard_errors: np.ndarray
    covariance: np.ndarray
    correlation: np.ndarray
    singular_values: np.ndarray
    condition_number: float
    rank: int
    sigma2: float
    determined: np.ndarray
    combination_errors: np.ndarray = field(default_factory=lambda: np.zeros(0))


def cramer_rao(jacobian, residual, dof=None, rcond=None, null_tolerance=1e-8, sigma2=None,
               combinations=None):
    """Return Cramer-Rao standard errors sigma^2 (J^T J)^-1 via the SVD of J (m, p).

    sigma^2 = ||r||^2 / dof with dof = m - p by default (output error with unknown, equal noise
    variance after weighting). Singular values below ``rcond * s_max`` (default
    max(m, p) * machine epsilon) span the null space; a parameter whose unit vector has a
    null-space component above ``null_tolerance`` is undetermined: infinite standard error.
    ``sigma2`` given: a known residual variance (e.g. 1 for residuals already divided by the
    measurement-noise standard deviation) replaces the estimate from ``residual``.

    ``combinations`` (k, p): rows c of linear combinations c^T theta, such as the identifiable
    sums a12 + a21 and a13 + a22 of eq. (4) (:data:`~.parameters.SUM_COEFFICIENTS`), whose parts
    are undetermined. A combination is estimable when c has no component in the null space of
    J (relative size above ``null_tolerance``); its variance is then
    c^T sigma^2 (J^T J)^+ c, the pseudo-inverse taken on the kept singular values. This is the
    variance in the problem reparametrised by the combination: for a sum of two parameters with
    the same sensitivity column it equals the bound of the problem where one of the pair is
    fixed and the other carries the sum (test/test_uncertainty.py checks both).
    """
    jac = np.asarray(jacobian, dtype=float)
    r = np.asarray(residual, dtype=float).reshape(-1)
    m, p = jac.shape
    if dof is None:
        dof = m - p
    if dof <= 0:
        raise ValueError('need more residuals than parameters (dof > 0)')
    sigma2 = float(r @ r) / dof if sigma2 is None else float(sigma2)
    # only s and V are used: the thin SVD (U is m x p, not m x m; m is samples x outputs)
    _, s, vt = np.linalg.svd(jac, full_matrices=False)
    if rcond is None:
        rcond = max(m, p) * np.finfo(float).eps
    s_full = np.zeros(p)
    s_full[:s.size] = s
    keep = s_full > rcond * (s_full[0] if p else 0.0)
    rank = int(np.count_nonzero(keep))
    v = vt.T
    null_basis = v[:, ~keep]
    determined = np.linalg.norm(null_basis, axis=1) <= null_tolerance
    v_kept = v[:, keep]
    covariance = sigma2 * (v_kept / s_full[keep] ** 2) @ v_kept.T
    covariance[~determined, :] = np.nan
    covariance[:, ~determined] = np.nan
    variances = np.where(determined, np.diag(covariance), np.inf)
    standard_errors = np.sqrt(variances)
    with np.errstate(invalid='ignore', divide='ignore'):
        correlation = covariance / np.outer(standard_errors, standard_errors)
    correlation[~determined, :] = np.nan
    correlation[:, ~determined] = np.nan
    condition = float(s_full[0] / s_full[-1]) if rank == p and p else np.inf
    combination_errors = np.zeros(0)
    if combinations is not None:
        c = np.atleast_2d(np.asarray(combinations, dtype=float))
        if c.shape[1] != p:
            raise ValueError(f'combinations must have {p} columns, not {c.shape[1]}')
        scale = np.maximum(np.linalg.norm(c, axis=1), np.finfo(float).tiny)
        estimable = np.linalg.norm(c @ null_basis, axis=1) <= null_tolerance * scale
        projected = c @ v_kept / s_full[keep]
        combination_errors = np.where(
            estimable, np.sqrt(sigma2 * np.sum(projected ** 2, axis=1)), np.inf)
    return CramerRaoResult(standard_errors=standard_errors, covariance=covariance,
                           correlation=correlation, singular_values=s, condition_number=condition,
                           rank=rank, sigma2=sigma2, determined=determined,
                           combination_errors=combination_errors)


def capped_correction(information, rhs, correction, correction_rhs, cap):
    """Return (information - E_c, rhs - e_c): the correction limited to ``cap``.

    The correction is limited to ``cap`` of the information in every direction, the right-hand
    side's correction alike.

    In the basis where the information is the identity (M^-1/2 E M^-1/2 = U diag(l) U^T), each
    direction's correction is scaled by min(l, cap) / l; an over-stated noise or an alpha
    nearly proportional to the elevator (the augmentation) must not make the problem singular.
    """
    scale = np.sqrt(np.abs(np.diag(information)))
    scale[scale == 0] = 1.0
    m = information / np.outer(scale, scale)
    values, vectors = np.linalg.eigh(0.5 * (m + m.T))
    root = vectors * np.sqrt(np.maximum(values, 1e-300))
    inverse_root = vectors / np.sqrt(np.maximum(values, 1e-300))
    relative = inverse_root.T @ (correction / np.outer(scale, scale)) @ inverse_root
    lam, u = np.linalg.eigh(0.5 * (relative + relative.T))
    factor = np.where(lam > cap, cap / np.where(lam > 0, lam, 1.0), 1.0)
    shrink = (u * factor) @ u.T
    e = (root @ (u * (lam * factor)) @ u.T @ root.T) * np.outer(scale, scale)
    r = scale * (root @ shrink @ (inverse_root.T @ (correction_rhs / scale)))
    return information - e, rhs - r
