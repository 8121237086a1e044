"""CSV of per-window estimates written by ``reentry-id identify`` (one row per window).

Columns: the window, the run, a11..a62 and the identifiable sums a12+a21, a13+a22 (eq. (4)),
their standard errors ``std_<name>`` (inf for a parameter the window does not determine; the
sums' from the information matrix of the sum) and, where the truth is known,
``relerr_<name>`` = (estimate - truth) / |truth|, left empty for a quantity the window does not
determine (its standard error is inf: a12, a13, a21, a22, which only their sums determine; their
values are the a-priori split, not an estimate, so they have no relative error).

For the methods that use the IMU (equation_error, pipeline, fem), what the window's
identification assumed and found (:data:`ADEQUACY_COLUMNS`, empty for the other methods): the
air-data noise used per channel (``noise_<channel>``, in the channel's unit: ft/s, rad, ft;
empty for a channel the method does not model, fem's altitude) and where it came from
(``noise_source``: ``stated`` by the sensor spec, or ``data`` where the data show more or
nothing was stated), the air data's lag behind the IMU in samples, the largest residual
variance factor and the smallest whiteness p-value over the six equations, ``adequate`` and
the ``reason`` when not, and where the sensor knowledge came from (``sensors``).
"""
import csv

import numpy as np

from reentry_id_ros.core.model.parameters import (identifiable_sums, PARAMETER_NAMES,
                                                  SPLIT_PARAMETERS, SUM_NAMES)

#: Estimated quantities, one column each: the 16 parameters then the identifiable sums.
ESTIMATED_NAMES = PARAMETER_NAMES + SUM_NAMES
_SPLIT = np.array([n in SPLIT_PARAMETERS for n in ESTIMATED_NAMES])


#: Air-data channels whose noise the CSV reports.
NOISE_CHANNELS = ('airspeed', 'angle_of_attack', 'sideslip_angle', 'altitude')
#: What an identification from the IMU assumed and found (module docstring).
ADEQUACY_COLUMNS = ([f'noise_{c}' for c in NOISE_CHANNELS]
                    + ['noise_source', 'air_data_delay', 'variance_factor_max',
                       'whiteness_p_min', 'adequate', 'reason', 'sensors'])


def estimate_columns(with_truth):
    """Column names of the estimates CSV."""
    columns = ['window', 'window_start', 'window_end', 'algorithm', 'seed', 'fitness',
               'evaluations', 'iterations', 'wall_s']
    columns += list(ESTIMATED_NAMES)
    columns += [f'std_{n}' for n in ESTIMATED_NAMES]
    if with_truth:
        columns += [f'relerr_{n}' for n in ESTIMATED_NAMES]
    return columns + ADEQUACY_COLUMNS


def adequacy_values(info):
    """Return {column: text} of :data:`ADEQUACY_COLUMNS` from an estimate's ``info``."""
    if 'noise' not in info:
        return dict.fromkeys(ADEQUACY_COLUMNS, '')
    noise = info['noise']
    out = {f'noise_{c}': repr(float(noise[c][0])) if c in noise else ''
           for c in NOISE_CHANNELS}
    out['noise_source'] = ' '.join(f'{c}:{noise[c][1]}' for c in NOISE_CHANNELS if c in noise)
    out.update(air_data_delay=info.get('air_data_delay', ''),
               variance_factor_max=repr(float(np.max(info['variance_factor']))),
               whiteness_p_min=repr(float(np.min(info['whiteness_p']))),
               adequate=str(bool(info['adequate'])), reason=info['reason'],
               sensors=info.get('sensor_source', ''))
    return out


def estimated_values(estimate):
    """Return (values, standard errors or None) of :data:`ESTIMATED_NAMES` for an estimate."""
    values = np.concatenate([estimate.parameters, identifiable_sums(estimate.parameters)])
    if estimate.standard_errors is None:
        return values, None
    sum_std = estimate.sum_standard_errors
    if sum_std is None:
        sum_std = np.full(len(SUM_NAMES), np.nan)
    return values, np.concatenate([estimate.standard_errors, sum_std])


def undetermined(std):
    """Return the mask of :data:`ESTIMATED_NAMES` a window does not determine.

    Those whose standard error ``std`` is inf, and always the parts of the identifiable sums
    (:data:`SPLIT_PARAMETERS`: also when no standard errors were computed, ``std`` None).
    """
    if std is None:
        return _SPLIT.copy()
    return _SPLIT | np.isposinf(np.asarray(std, dtype=float))


def determined_relative_errors(estimate, truth):
    """Return (estimate - truth) / |truth| of :data:`ESTIMATED_NAMES`, NaN where undetermined."""
    values, std = estimated_values(estimate)
    truth = np.asarray(truth, dtype=float)
    errors = relative_error(values, np.concatenate([truth, identifiable_sums(truth)]))
    return np.where(undetermined(std), np.nan, errors)


def estimate_row(estimate, seed, truth=None):
    """One CSV row (dict) for the estimate of one window.

    ``estimate`` is a :class:`~reentry_id_ros.core.estimation.identification.WindowEstimate`.
    ``relerr_<name>`` is empty where the window does not determine the quantity
    (:func:`undetermined`).
    """
    row = {'window': estimate.index, 'window_start': f'{estimate.window_start:.6f}',
           'window_end': f'{estimate.window_end:.6f}', 'algorithm': estimate.algorithm,
           'seed': seed, 'fitness': repr(float(estimate.fitness)),
           'evaluations': estimate.evaluations, 'iterations': estimate.iterations,
           'wall_s': f'{estimate.wall_s:.4f}'}
    values, std = estimated_values(estimate)
    if truth is not None:
        errors = determined_relative_errors(estimate, truth)
    for k, name in enumerate(ESTIMATED_NAMES):
        row[name] = repr(float(values[k]))
        row[f'std_{name}'] = repr(float(std[k])) if std is not None else ''
        if truth is not None:
            row[f'relerr_{name}'] = '' if np.isnan(errors[k]) else repr(float(errors[k]))
    row.update(adequacy_values(estimate.info or {}))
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
