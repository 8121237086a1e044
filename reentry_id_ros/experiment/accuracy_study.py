"""``reentry-id bench --study accuracy``: issue 10's accuracy study on the engine of ``identify``.

One task per simulated flight (wind x sensors x excitation x truth model x seed): every method of
:data:`~reentry_id_ros.experiment.accuracy_cases.METHODS` identifies every controlled window of
that flight (:func:`~reentry_id_ros.experiment.accuracy_cases.run_case`).  Several flights (seeds)
per case, so the figures are not one flight's luck.  The tasks run on
:mod:`reentry_id_ros.campaign.engine` (in-process for one worker, a local Dask cluster above, an
existing one with ``--scheduler``); a task's numbers depend on the task alone (its seed travels
with it).

Per case and method, over the windows of all its flights: per identifiable quantity the median
|relative error|, the share within 10 %, the coverage of the published +/-2-sigma interval and the
median wall time per window.  ``fused``: the error of the fused estimate after ``fused_after``
windows of each flight, over the flights; its coverage over every fused estimate published (one
after each window).  Outputs (into
``out``): ``table.md``, ``table.csv``, ``results.json`` and the figures.
"""
import csv
import itertools
import json
import os
import time
from dataclasses import dataclass

import numpy as np

from reentry_id_ros.experiment.accuracy_cases import DEFAULT_METHODS, METHODS, run_case
from reentry_id_ros.core.model.excitation import EXCITATIONS
from reentry_id_ros.core.model.parameters import IDENTIFIABLE_NAMES, N_IDENTIFIABLE
from reentry_id_ros.core.model.wind import WIND_LEVELS
from reentry_id_ros.experiment.report import from_json_value, to_json_value

SENSOR_CHOICES = ('realistic', 'ideal')
TRUTH_MODELS = ('reduced', 'full')
#: Quantities of the estimate-against-window figure: the lift-curve slope, C_m,alpha, the
#: aileron roll power and the yaw damping-like term (one of each kind of accuracy).
FIGURE_QUANTITIES = ('a12+a21', 'a42', 'a52', 'a62')
#: Share of windows whose +/-2-sigma interval should hold the truth (issue 10's target).
COVERAGE_TARGET = (0.85, 0.99)


@dataclass
class StudySettings:
    """Everything that defines an accuracy study."""

    winds: tuple = tuple(WIND_LEVELS)
    sensors: tuple = ('realistic',)
    excitations: tuple = ('3211',)
    truth_models: tuple = ('reduced',)
    methods: tuple = DEFAULT_METHODS
    flights: int = 3                 # seeds per case: seed, seed + 1, ...
    windows: int = 20                # windows per flight
    seed: int = 1
    fused_after: int = 20            # the fused figure is the estimate after this many windows
    population: int = 50             # LFPIO of the paper's method and of oe_lfpio
    iterations: int = 50
    lm_starts: int = 5
    workers: int = 2
    scheduler: str = None

    def __post_init__(self):
        """Check the settings (ValueError with a one-line reason)."""
        for name, choices in (('winds', tuple(WIND_LEVELS)), ('sensors', SENSOR_CHOICES),
                              ('excitations', tuple(EXCITATIONS)),
                              ('truth_models', TRUTH_MODELS), ('methods', METHODS)):
            value = tuple(getattr(self, name))
            setattr(self, name, value)
            bad = sorted(set(value) - set(choices))
            if bad or not value:
                raise ValueError(f'{name}: {bad or "none"}; choose from {list(choices)}')
        for name in ('flights', 'windows', 'fused_after', 'population', 'iterations',
                     'lm_starts', 'workers'):
            if int(getattr(self, name)) < 1:
                raise ValueError(f'{name} must be >= 1, not {getattr(self, name)}')
        self.fused_after = min(int(self.fused_after), int(self.windows))

    def cases(self):
        """Return the study's cases, (wind, sensors, excitation, truth model) tuples in order."""
        return list(itertools.product(self.winds, self.sensors, self.excitations,
                                      self.truth_models))


def flight_tasks(settings):
    """Return one task (a dict) per flight of the study, in case-major order."""
    tasks = []
    for case in settings.cases():
        for f in range(settings.flights):
            tasks.append({'case': case, 'seed': settings.seed + f, 'windows': settings.windows,
                          'methods': settings.methods, 'population': settings.population,
                          'iterations': settings.iterations, 'lm_starts': settings.lm_starts})
    return tasks


def execute_flight(task):
    """Simulate one flight and identify its windows with every method; return plain arrays."""
    import warnings
    started = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        truth, results, excluded = run_case(
            *task['case'], windows=task['windows'], seed=task['seed'], methods=task['methods'],
            population=task['population'], iterations=task['iterations'],
            lm_starts=task['lm_starts'])
    out = {'case': list(task['case']), 'seed': task['seed'], 'truth': truth.tolist(),
           'excluded': list(excluded), 'methods': {}}
    for method, entries in results.items():
        out['methods'][method] = {
            'identifiable': [e.identifiable.tolist() for e in entries],
            'standard_errors': [e.standard_errors.tolist() for e in entries],
            'wall_s': [float(e.wall_s) for e in entries],
            'stage': [e.info.get('stage', '') for e in entries]}
    out['wall_s'] = time.perf_counter() - started
    return out


def run_accuracy_study(settings, progress=True):
    """Run every flight of the study on the engine; return the results dictionary."""
    from reentry_id_ros.experiment.running import run_study
    results = run_study('accuracy', settings, execute_flight, flight_tasks(settings),
                        lambda task: {'case': list(task['case']), 'seed': task['seed']},
                        progress)
    results['flights'].sort(key=lambda r: (settings.cases().index(tuple(r['case'])), r['seed']))
    return results


def _case_flights(results, case):
    return [f for f in results['flights'] if tuple(f['case']) == tuple(case)]


def _arrays(flight, method):
    entry = flight['methods'][method]
    q = np.array(entry['identifiable'], dtype=float).reshape(-1, N_IDENTIFIABLE)
    sigma = np.array(entry['standard_errors'], dtype=float).reshape(-1, N_IDENTIFIABLE)
    return q, sigma, np.array(entry['wall_s'], dtype=float)


def _figures(truth, q, sigma):
    error = np.abs(q / truth - 1.0)
    error[~np.isfinite(error)] = np.inf
    covered = np.abs(q - truth) <= 2.0 * sigma
    return error, covered


def summarise_case(results, case):
    """Return ``{method: row}`` of one case; a row holds per-quantity arrays and counts."""
    settings = results['settings']
    flights = _case_flights(results, case)
    rows = {}
    for method in settings['methods']:
        errors, covered, walls, sigmas, stages = [], [], [], [], []
        for flight in flights:
            truth = np.array(flight['truth'])
            q, sigma, wall = _arrays(flight, method)
            if len(q) == 0:
                continue
            # fused: the coverage of every published fused estimate (after each window), the
            # error of the one after ``fused_after`` windows
            c = _figures(truth, q, sigma)[1]
            if method == 'fused':
                keep = min(settings['fused_after'], len(q))
                q, sigma, wall = q[keep - 1:keep], sigma[keep - 1:keep], wall[:keep]
            e = _figures(truth, q, sigma)[0]
            sigmas.append(sigma / np.abs(truth))
            stages += [st for st in flight['methods'][method]['stage'] if st]
            errors.append(e)
            covered.append(c)
            walls.append(wall)
        if not errors:
            continue
        error = np.concatenate(errors)
        cover = np.concatenate(covered)
        rows[method] = {'median_relative_error': np.median(error, axis=0),
                        'within_10_percent': np.mean(error <= 0.1, axis=0),
                        'coverage_2_sigma': np.mean(cover, axis=0),
                        'median_relative_sigma': np.median(np.concatenate(sigmas), axis=0),
                        'stages': {st: stages.count(st) for st in sorted(set(stages))},
                        'samples': int(len(error)),
                        'wall_s_per_window': float(np.median(np.concatenate(walls)))}
    windows = sum(len(f['methods'][settings['methods'][0]]['wall_s']) for f in flights)
    excluded = sum(len(f['excluded']) for f in flights)
    return rows, {'flights': len(flights), 'windows': windows, 'excluded': excluded}


def fused_error_curves(results, case):
    """Return (windows,) x 14 median over the flights of the fused |relative error|."""
    curves = []
    for flight in _case_flights(results, case):
        if 'fused' not in flight['methods']:
            continue
        q, _, _ = _arrays(flight, 'fused')
        if len(q):
            curves.append(np.abs(q / np.array(flight['truth']) - 1.0))
    if not curves:
        return None
    length = min(len(c) for c in curves)
    return np.median(np.stack([c[:length] for c in curves]), axis=0)


def _percent(value):
    if not np.isfinite(value):
        return 'inf'
    return f'{100 * value:,.3g} %' if value < 10 else f'{100 * value:,.0f} %'


def _case_title(case):
    wind, sensors, excitation, truth = case
    return f'{wind} winds, {sensors} sensors, {excitation}, {truth} truth model'


def case_markdown(results, case):
    """Return the markdown of one case: error, within-10 %, coverage and wall time per method."""
    rows, counts = summarise_case(results, case)
    settings = results['settings']
    methods = list(rows)
    out = [f'### {_case_title(case)}', '',
           f'{counts["flights"]} flights (seeds {settings["seed"]}..'
           f'{settings["seed"] + settings["flights"] - 1}), {counts["windows"]} windows used, '
           f'{counts["excluded"]} excluded (flight not controlled). `fused` err: the fused '
           f'estimate after {settings["fused_after"]} windows, one per flight; `fused` cov: every '
           'fused estimate published (after each window).', '']
    if 'pipeline' in rows and rows['pipeline']['stages']:
        out += ['Pipeline published: ' + ', '.join(
            f'{st} {count}' for st, count in rows['pipeline']['stages'].items())
            + ' windows.', '']
    header = ('| quantity | ' + ' | '.join(f'{m} err' for m in methods) + ' | '
              + ' | '.join(f'{m} cov' for m in methods) + ' | ee 1 sigma |')
    out += [header, '| --- |' + ' ---: |' * (2 * len(methods) + 1)]
    for i, name in enumerate(IDENTIFIABLE_NAMES):
        cells = [_percent(rows[m]['median_relative_error'][i]) for m in methods]
        cells += [f'{100 * rows[m]["coverage_2_sigma"][i]:.0f} %' for m in methods]
        cells.append(_percent(rows['ee']['median_relative_sigma'][i]) if 'ee' in rows else '')
        out.append(f'| {name} | ' + ' | '.join(cells) + ' |')
    within = [str(int(np.sum(rows[m]['median_relative_error'] <= 0.1))) for m in methods]
    inside = [str(int(np.sum((rows[m]['coverage_2_sigma'] >= COVERAGE_TARGET[0])
                             & (rows[m]['coverage_2_sigma'] <= COVERAGE_TARGET[1]))))
              for m in methods]
    out.append('| **median within 10 % (of 14)** | ' + ' | '.join(within) + ' |'
               + ' |' * (len(methods) + 1))
    out.append('| **coverage in 85-99 % (of 14)** |' + ' |' * len(methods) + ' '
               + ' | '.join(inside) + ' | |')
    out.append('| wall s / window (median) | ' + ' | '.join(
        f'{rows[m]["wall_s_per_window"]:.3g}' for m in methods) + ' |'
        + ' |' * (len(methods) + 1))
    return '\n'.join(out)


def write_table_csv(path, results):
    """Write one row per case, method and quantity."""
    with open(path, 'w', newline='') as f:
        writer = csv.writer(f)
        writer.writerow(['wind', 'sensors', 'excitation', 'truth_model', 'method', 'quantity',
                         'median_relative_error', 'within_10_percent', 'coverage_2_sigma',
                         'samples', 'wall_s_per_window'])
        for case in [tuple(c) for c in _cases(results)]:
            rows, _ = summarise_case(results, case)
            for method, row in rows.items():
                for i, name in enumerate(IDENTIFIABLE_NAMES):
                    writer.writerow([*case, method, name,
                                     f'{row["median_relative_error"][i]:.6g}',
                                     f'{row["within_10_percent"][i]:.4g}',
                                     f'{row["coverage_2_sigma"][i]:.4g}', row['samples'],
                                     f'{row["wall_s_per_window"]:.4g}'])


def _cases(results):
    s = results['settings']
    return list(itertools.product(s['winds'], s['sensors'], s['excitations'],
                                  s['truth_models']))


def plot_estimates(results, case, path, method='pipeline'):
    """Estimates of :data:`FIGURE_QUANTITIES` against the window, 2-sigma bars, the truth."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    flights = [f for f in _case_flights(results, case) if method in f['methods']]
    if not flights:
        return False
    flight = flights[0]
    q, sigma, _ = _arrays(flight, method)
    truth = np.array(flight['truth'])
    fig, axes = plt.subplots(len(FIGURE_QUANTITIES), 1, figsize=(7, 8), sharex=True)
    windows = np.arange(1, len(q) + 1)
    for ax, name in zip(axes, FIGURE_QUANTITIES):
        i = IDENTIFIABLE_NAMES.index(name)
        bars = np.where(np.isfinite(sigma[:, i]), 2.0 * sigma[:, i], np.nan)
        ax.errorbar(windows, q[:, i], yerr=bars, fmt='o', ms=3, capsize=2,
                    label=f'{method} +/- 2 sigma')
        ax.axhline(truth[i], color='k', lw=1, label='truth')
        span = max(abs(truth[i]) * 0.5, 1e-12)
        ax.set_ylim(truth[i] - span, truth[i] + span)
        ax.set_ylabel(name)
    axes[0].legend(loc='upper right', fontsize=8)
    axes[0].set_title(f'{_case_title(case)}, seed {flight["seed"]}', fontsize=9)
    axes[-1].set_xlabel('window (1.5 s each)')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return True


def plot_fused(results, case, path):
    """Median over the flights of the fused |relative error| against the number of windows."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    curves = fused_error_curves(results, case)
    if curves is None:
        return False
    fig, ax = plt.subplots(figsize=(7, 4.5))
    windows = np.arange(1, len(curves) + 1)
    for i, name in enumerate(IDENTIFIABLE_NAMES):
        ax.semilogy(windows, np.maximum(100 * curves[:, i], 1e-6), lw=1.2, label=name,
                    ls='-' if i < 10 else '--')
    ax.axhline(10, color='k', lw=0.8, ls=':')
    ax.set_xlabel('windows fused')
    ax.set_ylabel('|relative error| % (median over flights)')
    ax.set_title(f'fused estimate, {_case_title(case)}', fontsize=9)
    ax.legend(ncol=4, fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return True


def _slug(case):
    return '_'.join(case)


def write_study_report(results, out):
    """Write table.md, table.csv, results.json and the figures into ``out``."""
    os.makedirs(out, exist_ok=True)
    s = results['settings']
    lines = ['# Accuracy study (issue 10)', '',
             f'Methods {", ".join(s["methods"])}; {s["flights"]} flights x {s["windows"]} windows '
             f'of 1.5 s per case; LFPIO N_p = {s["population"]}, N_cm = {s["iterations"]}; '
             f'LM {s["lm_starts"]} starts. err: median |relative error| over the windows of all '
             'flights; cov: share of windows whose +/-2-sigma interval holds the truth (target '
             '85-99 %); ee 1 sigma: median relative standard error of one window\'s equation '
             'error (what this telemetry gives per window, calibrated). Engine: '
             + results.get('engine', '?') + f'; {results["wall_s"]:.0f} s in all '
             'on a shared machine (wall times are upper bounds).', '']
    if results['errors']:
        lines += [f'Failed flights: {len(results["errors"])}: '
                  + '; '.join(f'{e["case"]} seed {e["seed"]}: {e["error"]}'
                              for e in results['errors']), '']
    figures = []
    for case in _cases(results):
        if not _case_flights(results, case):
            continue
        lines += [case_markdown(results, case), '']
        name = f'estimates_{_slug(case)}.png'
        method = 'pipeline' if 'pipeline' in s['methods'] else s['methods'][0]
        if plot_estimates(results, case, os.path.join(out, name), method):
            figures.append(name)
            lines += [f'![estimates, {_case_title(case)}]({name})', '']
        name = f'fused_{_slug(case)}.png'
        if plot_fused(results, case, os.path.join(out, name)):
            figures.append(name)
            lines += [f'![fused error, {_case_title(case)}]({name})', '']
    with open(os.path.join(out, 'table.md'), 'w') as f:
        f.write('\n'.join(lines))
    write_table_csv(os.path.join(out, 'table.csv'), results)
    with open(os.path.join(out, 'results.json'), 'w') as f:
        json.dump(to_json_value(results), f)
    return figures


def load_study_results(out):
    """Read ``out/results.json`` back (non-finite numbers restored)."""
    with open(os.path.join(out, 'results.json')) as f:
        return from_json_value(json.load(f))
