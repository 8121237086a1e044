"""Levy-flight pigeon-inspired optimisation (LFPIO), the paper's Steps 1-6 with eqs. (12)-(14).

One iteration t = 1..N_cm is

* Step 4, Levy-flight search operator (12) with elite selection (13): every pigeon proposes
  X_p = X_i + s * randn * (X_i - X_g) and keeps it only if fit(X_p) < fit(X_i) (one batched
  evaluation of N candidates);
* Step 5, revised landmark operator (14): Step = Logsig((N_cm * zeta - t) / k), then for each
  dimension j in turn every pigeon proposes X_i^j + Step * randn * (X_g^j - X_i^j) in that one
  coordinate, and keeps it only if it improves its own fitness (one batched evaluation of N
  candidates per dimension).

So a run costs N + N_cm * N * (1 + D_s) evaluations (:func:`lfpio_evaluations`), the
O(N_c N_p D_s L_f) of the paper's complexity analysis.
"""
import math

import numpy as np

from .base import (EvaluationCounter, ProgressLog, check_bounds, check_population,
                   clip_to_bounds, initial_population, iteration_limit, stop_message)

#: Exponent of the Levy distribution used by the paper (eq. (12)).
LEVY_ETA = 1.5
#: Logsig parameters of eq. (14) used by the paper (zeta, k).
LOGSIG_ZETA = 0.5
LOGSIG_K = 15.0


def mantegna_sigma(eta=LEVY_ETA):
    """Return sigma_lambda of Mantegna's algorithm, eq. (12) (sigma_theta = 1).

    sigma_lambda = (Gamma(1 + eta) sin(pi eta / 2)
                    / (Gamma((1 + eta) / 2) eta 2^((eta - 1) / 2)))^(1 / eta);
    about 0.6966 at eta = 1.5.
    """
    if not 0.0 < eta < 2.0:
        raise ValueError('eta must lie in (0, 2)')
    numerator = math.gamma(1.0 + eta) * math.sin(math.pi * eta / 2.0)
    denominator = math.gamma((1.0 + eta) / 2.0) * eta * 2.0 ** ((eta - 1.0) / 2.0)
    return (numerator / denominator) ** (1.0 / eta)


def levy_step(rng, size, eta=LEVY_ETA):
    """Draw Levy-flight step lengths s = lambda / |theta|^(1/eta), eq. (12).

    lambda ~ N(0, sigma_lambda^2) with sigma_lambda from :func:`mantegna_sigma`, theta ~ N(0, 1).
    The tail is P(|s| > x) ~ C x^(-eta). A theta of exactly zero (probability ~ 0) is replaced by
    the smallest positive double so the step stays finite.
    """
    lam = rng.normal(0.0, mantegna_sigma(eta), size=size)
    theta = np.abs(rng.standard_normal(size=size))
    theta = np.maximum(theta, np.finfo(float).tiny)
    return lam / theta ** (1.0 / eta)


def logsig(z):
    """Return the logistic sigmoid Logsig(z) = 1 / (1 + exp(-z))."""
    return 1.0 / (1.0 + np.exp(-np.asarray(z, dtype=float)))


def logsig_step(t, n_max, zeta=LOGSIG_ZETA, k=LOGSIG_K):
    """Return the landmark step of eq. (14), Step = Logsig((N_cm * zeta - t) / k).

    ``t`` is the iteration number and ``n_max`` the maximum iteration N_cm. With the paper's
    zeta = 0.5, k = 15, N_cm = 50 the step falls from 0.84 (t = 0) through 0.5 (t = 25) to
    0.16 (t = 50).
    """
    return float(logsig((n_max * zeta - t) / k))


def lfpio_evaluations(population, iterations, dimensions):
    """Return the evaluation count of a full LFPIO run: N + N_cm * N * (1 + D_s).

    42,550 at the paper's N = 50, N_cm = 50, D_s = 16.
    """
    return int(population) + int(iterations) * int(population) * (1 + int(dimensions))


def lfpio_iterations_for_budget(population, dimensions, max_evaluations):
    """Return N_cm for eq. (14) when only an evaluation budget is given.

    It is the number of (possibly incomplete) iterations the budget pays for,
    ceil((budget - N) / (N (1 + D_s))), at least 1.
    """
    per_iteration = int(population) * (1 + int(dimensions))
    left = int(max_evaluations) - int(population)
    return max(1, -(-left // per_iteration))


def lfpio(fitness, lower, upper, *, seed, population=50, iterations=50, max_evaluations=None,
          initial=None, callback=None, eta=LEVY_ETA, zeta=LOGSIG_ZETA, k=LOGSIG_K,
          best_update='dimension'):
    """Minimise a batched fitness with LFPIO (paper Steps 3-6, eqs. (12)-(14)).

    ``fitness`` maps candidates (N, D) to fitness (N,). ``iterations`` is N_cm, ``population``
    is N_p. ``best_update='dimension'`` refreshes X_g after every dimension of the landmark
    sweep (so later dimensions already move toward the improved best); ``'sweep'`` refreshes it
    once after the sweep. X_g is also refreshed after the Levy step. Random numbers s and randn
    of eq. (12) are drawn per pigeon and per dimension; randn of eq. (14) per pigeon for the
    current dimension. Returns an :class:`~.base.OptimisationResult`.
    """
    lower, upper = check_bounds(lower, upper)
    population = check_population(population, 1)
    if best_update not in ('dimension', 'sweep'):
        raise ValueError("best_update must be 'dimension' or 'sweep'")
    n_cm = iteration_limit(iterations, max_evaluations)
    dims = lower.size
    if n_cm is None:
        n_cm = lfpio_iterations_for_budget(population, dims, max_evaluations)
    rng = np.random.default_rng(seed)
    counter = EvaluationCounter(fitness, dims, max_evaluations)
    log = ProgressLog(counter, callback)

    # Step 3: random initial pigeons, their fitness and the global best X_g.
    positions = initial_population(rng, lower, upper, population, initial)
    fit = counter(positions)
    best = int(np.argmin(fit))
    best_x, best_f = positions[best].copy(), fit[best]

    def refresh_best():
        nonlocal best_x, best_f
        i = int(np.argmin(fit))
        if fit[i] < best_f:
            best_x, best_f = positions[i].copy(), fit[i]

    stop = log.record(0, best_f)
    t = 0
    while True:
        message = stop_message(counter, t, n_cm, iterations is None, stop)
        if message is not None:
            break
        t += 1
        # Step 4: Levy flight (12) and elite selection (13).
        s = levy_step(rng, positions.shape, eta)
        proposal = positions + s * rng.standard_normal(positions.shape) * (positions - best_x)
        proposal = clip_to_bounds(proposal, lower, upper)
        proposal_fit = counter(proposal)
        accept = proposal_fit < fit
        positions[accept] = proposal[accept]
        fit[accept] = proposal_fit[accept]
        refresh_best()
        # Step 5: revised landmark operator (14), one dimension at a time, greedy acceptance.
        step = logsig_step(t, n_cm, zeta, k)
        for j in range(dims):
            if counter.exhausted:
                break
            trial = positions.copy()
            moved = positions[:, j] + step * rng.standard_normal(population) * (
                best_x[j] - positions[:, j])
            trial[:, j] = np.clip(moved, lower[j], upper[j])
            trial_fit = counter(trial)
            accept = trial_fit < fit
            positions[accept, j] = trial[accept, j]
            fit[accept] = trial_fit[accept]
            if best_update == 'dimension':
                refresh_best()
        refresh_best()
        stop = log.record(t, best_f)

    return log.result('lfpio', best_x, best_f, message,
                      info={'n_cm': n_cm, 'final_step': logsig_step(t, n_cm, zeta, k)})
