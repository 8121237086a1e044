"""``reentry-id bench`` arguments and command."""
import argparse
import os
import sys

from reentry_id_ros.experiment.accuracy_cases import DEFAULT_METHODS, METHODS
from reentry_id_ros.commands.arguments import add_swarm_arguments, positive_int
from reentry_id_ros.core.model.excitation import EXCITATIONS
from reentry_id_ros.experiment.accuracy_study import (load_study_results, run_accuracy_study,
                                                      SENSOR_CHOICES, StudySettings, TRUTH_MODELS,
                                                      write_study_report)
from reentry_id_ros.experiment.report import load_results, RESULTS_FILE, write_report
from reentry_id_ros.experiment.control_study import (ControlSettings,
                                                     load_results as load_control,
                                                     run_control_study, VEHICLES,
                                                     write_report as write_control)
from reentry_id_ros.experiment.robustness import (load_results as load_robustness,
                                                  METHODS as ROBUSTNESS_METHODS,
                                                  RobustnessSettings, run_robustness_study,
                                                  WORLDS, write_report as write_robustness)
from reentry_id_ros.experiment.running import run_bench
from reentry_id_ros.experiment.settings import (BENCH_ALGORITHMS, BENCH_WINDS, BenchSettings,
                                                BUDGET_MODES, WIND_CHOICES)


def _csv_choice(choices):
    def parse(text):
        items = tuple(t.strip() for t in text.split(',') if t.strip())
        bad = [t for t in items if t not in choices]
        if bad or not items:
            raise argparse.ArgumentTypeError(
                f'{text!r}: choose a comma-separated subset of {",".join(choices)}')
        return items
    return parse


def add_arguments(parser):
    """Add the ``bench`` options to its subparser."""
    parser.add_argument('--study', choices=('paper', 'accuracy', 'robustness', 'control'),
                        default='paper',
                        help="paper: the paper's comparison (Table 4, Figures 5-7); accuracy: "
                             "issue 10's accuracy study (docs/accuracy.md); robustness: the "
                             'default pipeline in worlds it was not built from '
                             '(docs/robustness.md); control: three controllers in the loop '
                             '(docs/control.md). Default paper')
    parser.add_argument('--runs', type=positive_int, default=50,
                        help='runs per wind level (paper: 50)')
    parser.add_argument('--algorithms', type=_csv_choice(BENCH_ALGORITHMS),
                        default=BENCH_ALGORITHMS,
                        help='comma-separated subset of ' + ','.join(BENCH_ALGORITHMS)
                             + ' (lfpio is always needed); default all')
    parser.add_argument('--winds', type=_csv_choice(WIND_CHOICES), default=None,
                        help='comma-separated subset of none,normal,strong; default '
                             'normal,strong (the paper\'s), all three for --study accuracy')
    parser.add_argument('--budget', choices=BUDGET_MODES, default='iterations',
                        help='iterations: every swarm method gets N_p and N_cm (the paper); '
                             'evaluations: PIO and DE get LFPIO\'s evaluation count; both: '
                             'PIO and DE in both ways. SciPy DE and LM always get LFPIO\'s '
                             'evaluations. Default iterations')
    parser.add_argument('--seed', type=int, default=1,
                        help='flight seed; run r optimises with a seed derived from it and r')
    add_swarm_arguments(parser)
    parser.add_argument('--truth-model', choices=('reduced', 'full'), default='reduced',
                        help='actual system: reduced (structure of the preset model) or full '
                             '(Keshmiri fit: model-structure error); default reduced')
    parser.add_argument('--windows', type=positive_int, default=None,
                        help='windows per flight; run r uses window r mod n (default: one '
                             'window per run)')
    parser.add_argument('--lm-starts', type=positive_int, default=None,
                        help='LM random starts (default: restart until the budget is spent)')
    parser.add_argument('--figure-run', type=int, default=0,
                        help='run whose estimates Figures 6-7 show (default 0)')
    study = parser.add_argument_group('--study accuracy')
    study.add_argument('--methods', type=_csv_choice(METHODS), default=DEFAULT_METHODS,
                       help='comma-separated subset of ' + ','.join(METHODS) + '; default all '
                            'but fem (filter error, docs/filter-error.md)')
    study.add_argument('--sensors', type=_csv_choice(SENSOR_CHOICES), default=('realistic',),
                       help='comma-separated subset of realistic,ideal; default realistic')
    study.add_argument('--excitations', type=_csv_choice(tuple(EXCITATIONS)),
                       default=('3211',), help='comma-separated subset of '
                       + ','.join(EXCITATIONS) + '; default 3211')
    study.add_argument('--truth-models', type=_csv_choice(TRUTH_MODELS), default=('reduced',),
                       help='comma-separated subset of reduced,full; default reduced')
    study.add_argument('--flights', type=positive_int, default=3,
                       help='flights (seeds --seed, --seed + 1, ...) per case; default 3')
    study.add_argument('--fused-after', type=positive_int, default=20,
                       help='windows fused before the fused figure is taken; default 20')
    robust = parser.add_argument_group('--study robustness')
    robust.add_argument('--worlds', type=_csv_choice(WORLDS), default=WORLDS,
                        help='comma-separated subset of ' + ','.join(WORLDS) + '; default all '
                             '(with --winds, --flights, default 3, and --windows, default 20)')
    robust.add_argument('--method', choices=ROBUSTNESS_METHODS, default='pipeline',
                        help='the method scored: pipeline (default), fem (filter error with '
                             'LFPIO) or equation_error')
    control = parser.add_argument_group('--study control')
    control.add_argument('--vehicles', type=_csv_choice(VEHICLES), default=VEHICLES,
                         help='comma-separated subset of ' + ','.join(VEHICLES) + '; default all '
                              '(with --winds, default normal,strong, and --flights, default 3; '
                              'docs/control.md)')
    parser.add_argument('--workers', type=positive_int, default=2,
                        help='worker processes of a local Dask cluster, each with one kernel '
                             'thread; 1 runs in-process with the kernel parallel over '
                             'candidates; default 2 (docs/campaigns.md)')
    parser.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                        help="run on this existing Dask cluster's workers instead")
    parser.add_argument('--out', default='results',
                        help='output directory (default results/)')
    parser.add_argument('--report-only', action='store_true',
                        help='do not run: regenerate tables and figures from OUT/results.json')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')


def settings_from_args(args):
    """Build :class:`BenchSettings` from parsed ``bench`` arguments."""
    return BenchSettings(runs=args.runs, algorithms=args.algorithms,
                         winds=args.winds or BENCH_WINDS,
                         seed=args.seed, budget=args.budget, population=args.population,
                         iterations=args.iterations, truth_model=args.truth_model,
                         windows=args.windows, lm_starts=args.lm_starts,
                         figure_run=args.figure_run, workers=args.workers,
                         scheduler=args.scheduler)


def study_settings_from_args(args):
    """Build :class:`StudySettings` from parsed ``bench --study accuracy`` arguments."""
    return StudySettings(winds=args.winds or tuple(WIND_CHOICES), sensors=args.sensors,
                         excitations=args.excitations, truth_models=args.truth_models,
                         methods=args.methods, flights=args.flights,
                         windows=args.windows or 20, seed=args.seed,
                         fused_after=args.fused_after, population=args.population,
                         iterations=args.iterations, lm_starts=args.lm_starts or 5,
                         workers=args.workers, scheduler=args.scheduler)


def _report_only(load, write, out):
    """``--report-only``: regenerate the report in ``out`` from its results.json."""
    try:
        results = load(out)
    except (OSError, ValueError, KeyError) as exc:
        print(f'reentry-id: error: cannot read {os.path.join(out, RESULTS_FILE)}: {exc}',
              file=sys.stderr)
        return 2
    write(results, out)
    return 0


def run_study(args):
    """``reentry-id bench --study accuracy``: run the study, write its report into ``args.out``."""
    if getattr(args, 'report_only', False):
        return _report_only(load_study_results, write_study_report, args.out)
    try:
        settings = study_settings_from_args(args)
        os.makedirs(args.out, exist_ok=True)
    except (ValueError, OSError) as exc:
        print(f'reentry-id: error: {exc}', file=sys.stderr)
        return 2
    results = run_accuracy_study(settings, progress=not getattr(args, 'no_progress', False))
    write_study_report(results, args.out)
    print(f'bench --study accuracy: {len(results["flights"])} flights '
          f'({len(results["errors"])} failed) in {results["wall_s"]:.0f} s -> '
          f'{os.path.join(args.out, "table.md")}', file=sys.stderr)
    return 130 if results['interrupted'] else (1 if results['errors'] else 0)


def _run_flight_study(args, name, make_settings, run_study_, write, load):
    """Run ``bench --study NAME``: settings, the study, its report into ``args.out``."""
    if getattr(args, 'report_only', False):
        return _report_only(load, write, args.out)
    try:
        settings = make_settings()
        os.makedirs(args.out, exist_ok=True)
    except (ValueError, OSError) as exc:
        print(f'reentry-id: error: {exc}', file=sys.stderr)
        return 2
    results = run_study_(settings, progress=not getattr(args, 'no_progress', False))
    print(write(results, args.out))
    print(f'bench --study {name}: {len(results["flights"])} flights '
          f'({len(results["errors"])} failed) in {results["wall_s"]:.0f} s -> '
          f'{os.path.join(args.out, "table.md")}', file=sys.stderr)
    return 1 if results['errors'] else 0


def run_robustness(args):
    """``reentry-id bench --study robustness``: run it, write its report into ``args.out``."""
    return _run_flight_study(
        args, 'robustness', lambda: RobustnessSettings(
            worlds=args.worlds, winds=args.winds or tuple(WIND_CHOICES), flights=args.flights,
            windows=args.windows or 20, seed=9000 if args.seed == 1 else args.seed,
            workers=args.workers, scheduler=args.scheduler, method=args.method),
        run_robustness_study, write_robustness, load_robustness)


def run_control(args):
    """``reentry-id bench --study control``: run it, write its report into ``args.out``."""
    return _run_flight_study(
        args, 'control', lambda: ControlSettings(
            vehicles=args.vehicles, winds=args.winds or ('normal', 'strong'),
            flights=args.flights, seed=9500 if args.seed == 1 else args.seed,
            workers=args.workers, scheduler=args.scheduler),
        run_control_study, write_control, load_control)


def run(args):
    """``reentry-id bench``: run, write the outputs into ``args.out``; return the exit code."""
    if getattr(args, 'study', 'paper') == 'control':
        return run_control(args)
    if getattr(args, 'study', 'paper') == 'accuracy':
        return run_study(args)
    if getattr(args, 'study', 'paper') == 'robustness':
        return run_robustness(args)
    if getattr(args, 'report_only', False):
        return _report_only(load_results, write_report, args.out)
    try:
        settings = settings_from_args(args)
    except ValueError as exc:
        print(f'reentry-id: error: {exc}', file=sys.stderr)
        return 2
    try:
        os.makedirs(args.out, exist_ok=True)
    except OSError as exc:
        print(f'reentry-id: error: cannot create {args.out}: {exc}', file=sys.stderr)
        return 2
    results = run_bench(settings, progress=not getattr(args, 'no_progress', False))
    write_report(results, args.out)
    print(f'bench: {results["completed_tasks"]} of {results["total_tasks"]} identifications '
          f'in {results["wall_s"]:.0f} s -> {os.path.join(args.out, "table.md")}',
          file=sys.stderr)
    return 130 if results['interrupted'] else 0
