"""Classic differential evolution DE/rand/1/bin (Storn & Price 1997), the paper's DE baseline.

Per generation, for every member i: three distinct members r1, r2, r3 (all different from i)
give the mutant v = X_r1 + F (X_r2 - X_r3); binomial crossover takes v^j where rand_j < CR or
j = j_rand (so at least one coordinate comes from the mutant), X_i^j otherwise; the trial is
clipped into the box; one batched evaluation of the N trials; greedy selection keeps the trial
when fit(trial) <= fit(X_i) (ties go to the trial, as in Storn & Price).
"""
import numpy as np

from .base import (EvaluationCounter, ProgressLog, check_bounds, check_population,
                   clip_to_bounds, initial_population, iteration_limit, stop_message)

#: Differential weight F and crossover rate CR used unless given.
DE_MUTATION = 0.5
DE_CROSSOVER = 0.9


def distinct_donors(rng, population, count=3):
    """Return (population, count) indices; row i holds distinct members other than i."""
    keys = rng.random((population, population - 1))
    donors = np.argsort(keys, axis=1)[:, :count]
    # Indices 0..N-2 skip i: shift those >= i up by one.
    return donors + (donors >= np.arange(population)[:, None])


def differential_evolution(fitness, lower, upper, *, seed, population=50, iterations=50,
                           max_evaluations=None, initial=None, callback=None,
                           mutation=DE_MUTATION, crossover=DE_CROSSOVER):
    """Minimise a batched fitness with DE/rand/1/bin, F = ``mutation``, CR = ``crossover``.

    ``iterations`` is the number of generations (None: until ``max_evaluations``). Evaluations:
    N for the initial population plus N per generation. Needs a population of at least 4.
    """
    lower, upper = check_bounds(lower, upper)
    population = check_population(population, 4)
    n_gen = iteration_limit(iterations, max_evaluations)
    dims = lower.size
    rng = np.random.default_rng(seed)
    counter = EvaluationCounter(fitness, dims, max_evaluations)
    log = ProgressLog(counter, callback)

    members = initial_population(rng, lower, upper, population, initial)
    fit = counter(members)
    rows = np.arange(population)

    stop = log.record(0, np.min(fit))
    t = 0
    while True:
        message = stop_message(counter, t, n_gen, iterations is None, stop)
        if message is not None:
            break
        t += 1
        donors = distinct_donors(rng, population)
        mutant = members[donors[:, 0]] + mutation * (members[donors[:, 1]]
                                                     - members[donors[:, 2]])
        cross = rng.random((population, dims)) < crossover
        cross[rows, rng.integers(0, dims, size=population)] = True
        trial = clip_to_bounds(np.where(cross, mutant, members), lower, upper)
        trial_fit = counter(trial)
        accept = trial_fit <= fit
        members[accept] = trial[accept]
        fit[accept] = trial_fit[accept]
        stop = log.record(t, np.min(fit))

    best = int(np.argmin(fit))
    return log.result('de', members[best], fit[best], message,
                      info={'mutation': mutation, 'crossover': crossover})
