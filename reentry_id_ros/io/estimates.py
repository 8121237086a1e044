"""CSV of per-window estimates written by ``reentry-id identify`` (one row per window)."""
import csv

import numpy as np

from reentry_id_ros.core.parameters import PARAMETER_NAMES


def estimate_columns(with_truth):
    """Column names of the estimates CSV."""
    columns = ['window', 'window_start', 'window_end', 'algorithm', 'seed', 'fitness',
               'evaluations', 'iterations', 'wall_s']
    columns += list(PARAMETER_NAMES)
    columns += [f'std_{n}' for n in PARAMETER_NAMES]
    if with_truth:
        columns += [f'relerr_{n}' for n in PARAMETER_NAMES]
    return columns


def estimate_row(estimate, seed, truth=None):
    """One CSV row (dict) for a :class:`~reentry_id_ros.core.identification.WindowEstimate`."""
    row = {'window': estimate.index, 'window_start': f'{estimate.window_start:.6f}',
           'window_end': f'{estimate.window_end:.6f}', 'algorithm': estimate.algorithm,
           'seed': seed, 'fitness': repr(float(estimate.fitness)),
           'evaluations': estimate.evaluations, 'iterations': estimate.iterations,
           'wall_s': f'{estimate.wall_s:.4f}'}
    std = estimate.standard_errors
    for k, name in enumerate(PARAMETER_NAMES):
        row[name] = repr(float(estimate.parameters[k]))
        row[f'std_{name}'] = repr(float(std[k])) if std is not None else ''
        if truth is not None:
            row[f'relerr_{name}'] = repr(float(relative_error(estimate.parameters, truth)[k]))
    return row


def relative_error(estimate, truth):
    """(estimate - truth) / |truth| per parameter."""
    truth = np.asarray(truth, dtype=float)
    return (np.asarray(estimate, dtype=float) - truth) / np.abs(truth)


class EstimatesCsv:
    """Writes rows as they come, flushed after each, so an interrupted run keeps its rows."""

    def __init__(self, path, with_truth):
        self._file = open(path, 'w', newline='')
        self._writer = csv.DictWriter(self._file, fieldnames=estimate_columns(with_truth))
        self._writer.writeheader()
        self._file.flush()

    def write(self, row):
        """Append one row."""
        self._writer.writerow(row)
        self._file.flush()

    def close(self):
        """Close the file."""
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_estimates(path):
    """Rows of an estimates CSV as a list of dicts (values as strings)."""
    with open(path, newline='') as f:
        return list(csv.DictReader(f))
