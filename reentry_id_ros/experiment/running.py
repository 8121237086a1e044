"""Running the bench (one task per method and window) and the studies (one task per flight).

In-process or on a Dask cluster (:mod:`reentry_id_ros.campaign.engine`).
"""
import os
import platform
import sys
import time
import traceback
import warnings
from dataclasses import asdict

import numpy as np

from reentry_id_ros.core.estimation.identification import identify_window, warm_up
from reentry_id_ros.core.estimation.output_error import output_error_bounds
from reentry_id_ros.core.simulation.flight import MEASUREMENT_NOISE_STD
from reentry_id_ros.experiment.settings import (bench_flight, bench_methods, run_seed,
                                                window_fitness, window_of)


_compiled = []


def _warm_up_once():
    """Compile or load the numba kernels once per process, so no run's wall time includes it."""
    if not _compiled:
        warm_up()
        _compiled.append(True)


def execute_task(task):
    """Identify one window with one method; return a record (``ok`` False if it raised)."""
    method = task['method']
    record = {'wind': task['wind'], 'run': task['run'], 'method': method.label,
              'algorithm': method.algorithm, 'window': task['window'],
              'window_start': float(task['times'][0]), 'seed': task['seed'], 'ok': False,
              'error': None}
    try:
        _warm_up_once()
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            estimate = identify_window(task['times'], task['states'], task['inputs'],
                                       algorithm=method.algorithm, seed=task['seed'],
                                       index=task['window'], population=task['population'],
                                       iterations=method.iterations,
                                       max_evaluations=method.max_evaluations,
                                       uncertainty=False, **method.options)
        record.update(ok=True, fitness=float(estimate.fitness),
                      evaluations=int(estimate.evaluations),
                      iterations=int(estimate.iterations), wall_s=float(estimate.wall_s),
                      parameters=[float(v) for v in estimate.parameters],
                      history_iteration=np.asarray(estimate.history_iteration, dtype=float),
                      history_evaluations=np.asarray(estimate.history_evaluations,
                                                     dtype=float))
    except Exception as exc:  # noqa: BLE001 - a failed run must not stop the bench
        record['error'] = f'{type(exc).__name__}: {exc}'
        record['traceback'] = traceback.format_exc(limit=6)
    return record


def _failed(task, message):
    method = task['method']
    return {'wind': task['wind'], 'run': task['run'], 'method': method.label,
            'algorithm': method.algorithm, 'window': task['window'],
            'window_start': float(task['times'][0]), 'seed': task['seed'], 'ok': False,
            'error': message}


def run_tasks(tasks, workers, on_record, scheduler=None):
    """Run the tasks on an engine (:mod:`~reentry_id_ros.campaign.engine`); True if interrupted.

    ``workers`` 1 runs them in this process; more starts a local Dask cluster of that many
    worker processes (one kernel thread each); ``scheduler`` joins an existing Dask cluster
    instead. ``on_record(record)`` is called for every finished task, in completion order; a
    task the engine lost (a worker that kept dying) gives a failed record. Ctrl-C cancels the
    tasks not yet finished and keeps the records of those that were.
    """
    from reentry_id_ros.campaign.engine import map_tasks, study_engine

    def record(outcome):
        on_record(outcome.value if outcome.error is None
                  else _failed(tasks[outcome.index], outcome.error))

    with study_engine(workers, scheduler) as engine:
        return map_tasks(engine, execute_task, tasks, record)


def run_study(study, settings, function, tasks, failed=None, progress=True):
    """Run a study's flights (``function`` over ``tasks``) on its engine; return its results.

    The engine is the one of ``settings.workers`` and ``settings.scheduler``
    (:func:`~reentry_id_ros.campaign.engine.run_study_tasks`).  The results dictionary:
    ``study``, ``settings``, ``engine`` (where it ran), ``flights`` (what ``function`` returned,
    in completion order), ``errors`` (for each task that failed, ``failed(task)``, by default
    the task itself, with its ``error``), ``interrupted`` (Ctrl-C) and ``wall_s``.
    """
    from reentry_id_ros.campaign.engine import run_study_tasks
    started = time.perf_counter()
    flights, failures, interrupted, engine_line = run_study_tasks(
        function, tasks, settings.workers, settings.scheduler, f'{study} study', progress)
    errors = [{**(task if failed is None else failed(task)), 'error': error}
              for task, error in failures]
    return {'study': study, 'settings': asdict(settings), 'engine': engine_line,
            'flights': flights, 'errors': errors, 'interrupted': interrupted,
            'wall_s': time.perf_counter() - started}


def run_bench(settings, progress=True):
    """Run the whole bench and return the results dictionary (see :func:`save_results`)."""
    from tqdm import tqdm
    started = time.perf_counter()
    methods = bench_methods(settings)
    flights = {}
    windows = {}
    tasks = []
    for wind in settings.winds:
        flight, starts = bench_flight(settings, wind)
        flights[wind] = (flight, starts)
        windows[wind] = [{'window': w, 'start_index': int(s), 'start_time': float(flight.time[s])}
                         for w, s in enumerate(starts)]
    # Run-major order: an interrupted bench has complete runs of every method.
    for run in range(settings.runs):
        for wind in settings.winds:
            flight, starts = flights[wind]
            w = run % len(starts)
            times, states, inputs = window_of(flight, starts[w], settings.window_length)
            for method in methods:
                tasks.append({'wind': wind, 'run': run, 'window': w, 'seed': run_seed(
                    settings.seed, run), 'method': method, 'times': times, 'states': states,
                    'inputs': inputs, 'population': settings.population})
    records = []
    pending = {}
    for task in tasks:
        key = (task['wind'], task['run'])
        pending[key] = pending.get(key, 0) + 1
    bar = tqdm(total=len(pending), unit='run', disable=not progress, file=sys.stderr,
               desc='bench')

    def on_record(record):
        records.append(record)
        key = (record['wind'], record['run'])
        pending[key] -= 1
        if pending[key] == 0:
            bar.update()
        failures = sum(not r['ok'] for r in records)
        if failures:
            bar.set_postfix(failures=failures)

    try:
        interrupted = run_tasks(tasks, settings.workers, on_record, settings.scheduler)
    finally:
        bar.close()
    order = {m.label: k for k, m in enumerate(methods)}
    records.sort(key=lambda r: (r['wind'], r['run'], order[r['method']]))
    results = {
        'settings': asdict(settings),
        'methods': [asdict(m) for m in methods],
        'lfpio_budget': settings.lfpio_budget,
        'n_windows': settings.n_windows,
        'environment': _environment(),
        'windows': windows,
        'truth': {wind: [float(v) for v in flights[wind][0].truth_parameters]
                  for wind in settings.winds},
        'records': records,
        'interrupted': bool(interrupted),
        'completed_tasks': len(records),
        'total_tasks': len(tasks),
    }
    results.update(window_diagnostics(settings, flights, records))
    results['wall_s'] = time.perf_counter() - started
    return results


def _environment():
    import numba
    import scipy
    return {'python': platform.python_version(), 'numpy': np.__version__,
            'scipy': scipy.__version__, 'numba': numba.__version__,
            'cpu_count': os.cpu_count()}


def _standard_errors(window, parameters, noise_std=None):
    """Cramer-Rao standard errors (18,): a11..a62, then the identifiable sums a12+a21, a13+a22."""
    result = output_error_bounds(window, parameters, noise_std)[0]
    errors = np.concatenate([result.standard_errors, result.combination_errors])
    return [float(v) for v in errors]


def window_diagnostics(settings, flights, records):
    """Fitness at the true parameters, Cramer-Rao bounds and the windows of Figures 6-7."""
    fitness_at_truth = {}
    cramer = {}
    figure_windows = {}
    for wind, (flight, starts) in flights.items():
        truth = flight.truth_parameters
        truth_fitness, at_truth, at_truth_sensor, at_lm, errors = [], [], [], [], []
        for start in starts:
            times, states, inputs = window_of(flight, start, settings.window_length)
            window = window_fitness(states, inputs, settings.dt)
            truth_fitness.append(float(window(truth[None, :])[0]))
            try:
                at_truth.append(_standard_errors(window, truth))
                at_truth_sensor.append(_standard_errors(window, truth, MEASUREMENT_NOISE_STD))
            except Exception as exc:  # noqa: BLE001 - diagnostics must not stop the bench
                errors.append(f'truth, window at {times[0]:.2f} s: {type(exc).__name__}: {exc}')
        for record in records:
            if record['wind'] != wind or record['method'] != 'lm' or not record['ok']:
                continue
            times, states, inputs = window_of(flight, starts[record['window']],
                                              settings.window_length)
            try:
                at_lm.append(_standard_errors(window_fitness(states, inputs, settings.dt),
                                              np.asarray(record['parameters'])))
            except Exception as exc:  # noqa: BLE001
                errors.append(f'lm run {record["run"]}: {type(exc).__name__}: {exc}')
        fitness_at_truth[wind] = truth_fitness
        cramer[wind] = {'truth': at_truth,
                        'truth_sensor_noise': [v for v in at_truth_sensor if v is not None],
                        'lm': at_lm, 'errors': errors}
        run = settings.figure_run
        times, states, inputs = window_of(flight, starts[run % len(starts)],
                                          settings.window_length)
        figure_windows[wind] = {'run': run, 'window': run % len(starts),
                                'time': times.tolist(), 'states': states.tolist(),
                                'inputs': inputs.tolist()}
    return {'fitness_at_truth': fitness_at_truth, 'cramer_rao': cramer,
            'figure_windows': figure_windows}
