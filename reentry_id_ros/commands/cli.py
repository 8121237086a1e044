"""The ``reentry-id`` command line: simulate, identify, recover, bench, demo.

``simulate``, ``identify`` and ``recover`` need no DDS: they write and read ROS 2 MCAP files and
bag folders directly, with the same topics and message types as the ROS nodes.  ``bench``
reproduces the paper's comparison (:mod:`reentry_id_ros.experiment`); ``demo`` runs the nodes as
separate processes over DDS (:mod:`reentry_id_ros.commands.demo`).  Errors in the user's input give
a one-line message and exit 2.
"""
import argparse
import contextlib
import importlib
import os
import sys
import time

import numpy as np

from reentry_id_ros.commands.arguments import (add_swarm_arguments, amplitude, positive_float,
                                               positive_int, remap_rule, window_length)
from reentry_id_ros.core.model.wind import WIND_LEVELS


def add_optimiser_arguments(parser):
    """Options shared by every command that runs an identification."""
    from reentry_id_ros.core.estimation.identification import ALGORITHMS, DEFAULT_ALGORITHM
    parser.add_argument('--algorithm', choices=ALGORITHMS, default=DEFAULT_ALGORITHM,
                        help='method: lfpio (the paper\'s LFPIO on the fitness (15)), pio, de '
                             '(rand/1/bin), scipy_de, lm (output-error Levenberg-Marquardt), '
                             'equation_error or pipeline (equation error, LFPIO and LM on the '
                             'stabilised fitness; these two need /reentry/imu); default '
                             f'{DEFAULT_ALGORITHM}')
    parser.add_argument('--segment', type=window_length, default=None,
                        help='stabilised output error: restart the model from the measured '
                             'state every SEGMENT samples (default: the window length, the '
                             'paper\'s fitness, for the optimisers; 10 for pipeline)')
    parser.add_argument('--seed', type=int, default=1,
                        help='base seed; window seeds derive from it and the window start')
    add_swarm_arguments(parser)
    parser.add_argument('--max-evaluations', type=positive_int, default=None,
                        help='fitness-evaluation budget per window (default: iterations only)')


def _simulate_parser(sub):
    p = sub.add_parser('simulate', help='simulate a flight and write it to a ROS 2 MCAP file',
                       description='Simulate the trimmed, stability-augmented Winged-Cone in '
                                   'winds with 3-2-1-1 inputs and write states, controls, wind, '
                                   'IMU and truth parameters to a ROS 2 MCAP file (no DDS).')
    p.add_argument('--wind', choices=tuple(WIND_LEVELS), default='normal',
                   help='wind level (paper: normal 150 m/s gust, 100 m/s shear, 20 dB; '
                        'strong 240 m/s, 160 m/s, 40 dB); default normal')
    p.add_argument('--duration', type=positive_float, default=30.0,
                   help='flight time, s (default 30): int(round(DURATION / dt)) + 1 samples at '
                        't = 0, dt, 2 dt, ..., the last at round(DURATION / dt) dt (2.0 s at '
                        '0.03 s: 67 steps, 68 samples, the last at 2.01 s)')
    p.add_argument('--seed', type=int, default=1, help='seed of every random draw')
    p.add_argument('--dt', type=positive_float, default=0.03,
                   help='RK4 step = sampling period, s (default 0.03)')
    p.add_argument('--truth-model', choices=('reduced', 'full'), default=None,
                   help='actual system: reduced (structure of the preset model) or full '
                        '(Keshmiri fifth-order fit, model-structure error); default reduced, '
                        'or the model of --vehicle')
    p.add_argument('--vehicle', default=None, metavar='FILE.yaml',
                   help='the actual vehicle: a vehicle file (config/vehicles/, '
                        'docs/vehicles.md): full or reduced aerodynamics, per-component '
                        'corrections and scheduled changes')
    p.add_argument('--amplitude', type=amplitude, nargs=3, metavar=('ELEV', 'AIL', 'RUD'),
                   default=None, help='3-2-1-1 amplitudes, deg (default 1 1 1)')
    p.add_argument('--pulse-width', type=positive_float, default=None,
                   help='3-2-1-1 unit pulse width T, s (default 0.15)')
    p.add_argument('--no-excitation', action='store_true', help='fly without 3-2-1-1 inputs')
    p.add_argument('--sensors', default='realistic', metavar='LEVEL_OR_FILE',
                   help='sensors of the states and of /reentry/imu: realistic (air data, '
                        'accelerometer and gyro noise, docs/sensors.md), ideal (the paper\'s '
                        'noise-free states), flight (flush-air-data class biases, lag and '
                        'IMU biases) or a sensor spec file (.yaml); default realistic')
    p.add_argument('--noise', action='store_true',
                   help='with --sensors ideal: add the air-data noise to the states only (legacy)')
    p.add_argument('--out', default='flight.mcap', help='output MCAP file (default flight.mcap)')
    return p


def _identify_parser(sub):
    p = sub.add_parser('identify', help='identify every window of recorded flights',
                       description='Cut recorded flights into windows, identify a11..a62 in '
                                   'each with the fitness (15) and write one CSV row per '
                                   'window.  One bag: --out FILE.csv.  A campaign of bags and '
                                   'folders: --out-dir DIR, one DIR/<bag name>.csv per bag and '
                                   'DIR/campaign.csv, the windows run on an engine '
                                   '(docs/campaigns.md); exit status 1 if a bag could not be '
                                   'read or lost windows.')
    p.add_argument('flights', nargs='+', metavar='BAG_OR_FOLDER',
                   help='ROS 2 MCAP file or rosbag2 folder (from reentry-id simulate or the '
                        'recorder); with --out-dir also folders searched for bags')
    add_optimiser_arguments(p)
    p.add_argument('--sensor-spec', default=None, metavar='LEVEL_OR_FILE',
                   help='what the identifier is told of the sensors beyond the IMU messages\' '
                        'covariances: a sensor spec file (.yaml, docs/sensors.md) or a level '
                        '(ideal, realistic, flight); default none: the air data\'s noise is '
                        'measured from the data (equation error and pipeline)')
    p.add_argument('--remap', action='append', type=remap_rule, default=[],
                   metavar='FROM:=TO',
                   help='read the recorded topic FROM as the topic TO of the contract '
                        '(docs/topics.md), as ros2 bag play --remap; repeatable')
    p.add_argument('--window-length', type=window_length, default=50,
                   help='samples per window (default 50 = 1.5 s at 0.03 s)')
    p.add_argument('--hop', type=positive_int, default=None,
                   help='samples between window starts (default: window length, no overlap)')
    p.add_argument('--max-windows', type=positive_int, default=None,
                   help='identify at most this many windows (per bag)')
    p.add_argument('--out', default=None, help='output CSV of one bag (default estimates.csv)')
    p.add_argument('--fused-out', default=None, metavar='FILE',
                   help='one bag: also write the fused estimate after each window (random-walk '
                        'information update, docs/nodes.md), the columns of --out')
    p.add_argument('--plot', default=None, metavar='FILE.png',
                   help='one bag: also draw each identifiable quantity over the windows (its '
                        '+/-2 sigma band, the fused estimate after each window, the truth where '
                        'the bag has it) into this PNG file')
    p.add_argument('--out-dir', default=None,
                   help='campaign: one CSV per bag plus campaign.csv in this folder; a rerun '
                        'skips the bags whose CSV exists with the same settings')
    p.add_argument('--engine', choices=('serial', 'dask'), default=None,
                   help='with --out-dir: where the windows run: dask (a local Dask cluster, '
                        'one worker process per core, one kernel thread each) or serial '
                        '(in-process); default: serial below 40 windows, dask from 40 on or '
                        'with --workers or --scheduler (what measured faster end to end, '
                        'docs/campaigns.md)')
    p.add_argument('--workers', type=positive_int, default=None,
                   help='worker processes of the local Dask cluster (default: one per core)')
    p.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                   help="join this Dask cluster's scheduler instead of starting one")
    p.add_argument('--dashboard', action='store_true',
                   help='serve the Dask dashboard (local cluster: http://127.0.0.1:8787)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    return p


def _recover_parser(sub):
    p = sub.add_parser('recover', help='rewrite a recording cut short into a complete bag',
                       description='Rewrite a recording that was not closed (killed recorder, '
                                   'full disk, truncated copy) into a complete, indexed bag in '
                                   'log-time order, keeping every complete message (like mcap '
                                   'recover / ros2 bag reindex).')
    p.add_argument('bag', help='the broken recording: an MCAP file or a bag folder')
    p.add_argument('--out', required=True,
                   help='output (must not exist): a file for a file, a bag folder for a folder')
    return p


def run_recover(args):
    """``reentry-id recover``."""
    from reentry_id_ros.io.bag import BagError
    from reentry_id_ros.io.recover import recover
    try:
        report = recover(args.bag, args.out)
    except BagError as exc:
        return _fail(exc)
    except OSError as exc:
        return _fail(f'cannot write {args.out}: {exc.strerror or exc}')
    for line in report.summary():
        print(line)
    return 0


def _delegated_parser(sub, name, module, help_text):
    p = sub.add_parser(name, help=help_text, description=help_text)
    try:
        importlib.import_module(module).add_arguments(p)
    except ImportError as exc:  # pragma: no cover - only when the module is missing
        p.set_defaults(_unavailable=str(exc))
    return p


def build_parser():
    """Build the argument parser of ``reentry-id``."""
    parser = argparse.ArgumentParser(
        prog='reentry-id',
        description='Identification of Winged-Cone aerodynamic parameters with LFPIO.')
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    _simulate_parser(sub)
    _identify_parser(sub)
    _recover_parser(sub)
    _delegated_parser(sub, 'bench', 'reentry_id_ros.commands.bench',
                      "reproduce the paper's comparison (Table 4, Figures 5-7), fairly")
    _delegated_parser(sub, 'demo', 'reentry_id_ros.commands.demo',
                      'simulator, recorder and identifier as ROS 2 processes, then a report')
    return parser


def run_simulate(args):
    """``reentry-id simulate``."""
    from reentry_id_ros.core.model.excitation import ExcitationSchedule
    from reentry_id_ros.core.simulation.flight import SimulationConfig, simulate_flight
    from reentry_id_ros.io.bag import write_flight
    excitation = {}
    if args.amplitude is not None:
        excitation['amplitudes'] = tuple(args.amplitude)
    if args.pulse_width is not None:
        excitation['pulse_width'] = args.pulse_width
    if args.no_excitation:
        excitation['enabled'] = False
    try:
        config = SimulationConfig(wind=args.wind, seed=args.seed, duration=args.duration,
                                  dt=args.dt, truth_model=args.truth_model,
                                  excitation=ExcitationSchedule(**excitation),
                                  measurement_noise=args.noise, sensors=args.sensors,
                                  vehicle=args.vehicle)
    except ValueError as exc:
        return _fail(exc)
    started = time.perf_counter()
    try:
        flight = simulate_flight(config)
    except RuntimeError as exc:   # a vehicle that does not trim
        return _fail(f'{args.vehicle}: {exc}')
    try:
        counts = write_flight(args.out, flight)
    except OSError as exc:
        return _fail(f'cannot write {args.out}: {exc.strerror or exc}')
    x = flight.states
    deg = np.degrees
    vehicle = '' if config.vehicle is None else f'vehicle {config.vehicle.name}, '
    print(f'simulated {flight.n_samples} samples (t = 0 .. {flight.time[-1]:.6g} s for '
          f'--duration {args.duration:g}, wind {args.wind}, {vehicle}truth model '
          f'{config.truth_model}, {config.sensors_name} sensors, seed {args.seed}) in '
          f'{time.perf_counter() - started:.2f} s -> {args.out}')
    print(f'  airspeed {x[0, 0]:.1f} -> {x[-1, 0]:.1f} ft/s, altitude {x[:, 9].min():.0f}..'
          f'{x[:, 9].max():.0f} ft, angle of attack {deg(x[:, 3]).min():.2f}..'
          f'{deg(x[:, 3]).max():.2f} deg, sideslip {deg(x[:, 4]).min():.2f}..'
          f'{deg(x[:, 4]).max():.2f} deg')
    print('  messages: ' + ', '.join(f'{t} {n}' for t, n in sorted(counts.items())))
    return 0


def run_identify(args):
    """``reentry-id identify``: one bag (``--out``) or a campaign (``--out-dir``)."""
    from reentry_id_ros.core.model.sensors import sensor_model
    try:
        args.sensor_model = None if args.sensor_spec is None else sensor_model(args.sensor_spec)
    except ValueError as exc:
        return _fail(f'--sensor-spec: {exc}')
    if args.out_dir is not None:
        return run_campaign(args)
    campaign_options = [o for o, v in (('--engine', args.engine), ('--workers', args.workers),
                                       ('--scheduler', args.scheduler),
                                       ('--dashboard', args.dashboard)) if v]
    if campaign_options:
        return _fail(f'{", ".join(campaign_options)}: only with --out-dir (a campaign)')
    if len(args.flights) != 1:
        return _fail(f'{len(args.flights)} bags given: several bags need --out-dir')
    args.flight = args.flights[0]
    args.out = args.out or 'estimates.csv'
    return _identify_one(args)


def run_campaign(args):
    """``reentry-id identify BAG_OR_FOLDER... --out-dir DIR``."""
    from reentry_id_ros.campaign.runner import (CAMPAIGN_CSV, Campaign, CampaignSettings,
                                                IDENTIFIED, RESUMED)
    from reentry_id_ros.campaign.engine import default_engine, open_engine
    from reentry_id_ros.campaign.runner import campaign_windows
    if args.out is not None or args.fused_out is not None or args.plot is not None:
        return _fail('--out, --fused-out and --plot are for one bag; a campaign writes into '
                     '--out-dir')
    settings = CampaignSettings(
        algorithm=args.algorithm, seed=args.seed, population=args.population,
        iterations=args.iterations, max_evaluations=args.max_evaluations,
        window_length=args.window_length, hop=args.hop or args.window_length,
        max_windows=args.max_windows, segment=args.segment, sensor_spec=args.sensor_spec,
        remap=tuple(args.remap))
    started = time.perf_counter()
    engine_name, reason = args.engine, None
    if engine_name is None:
        engine_name, reason = ('dask', None) if args.workers or args.scheduler \
            else default_engine(campaign_windows(args.flights, settings))
    try:
        engine = open_engine(engine_name, workers=args.workers, scheduler=args.scheduler,
                             dashboard=args.dashboard)
    except ValueError as exc:
        return _fail(exc)
    except OSError as exc:
        return _fail(f'cannot reach the Dask scheduler {args.scheduler}: {exc}')
    with engine:
        print(engine.describe() + (f' (default: {reason})' if reason else ''), file=sys.stderr)
        try:
            runs = Campaign(args.flights, args.out_dir, settings, engine,
                            progress=not args.no_progress).run()
        except (OSError, ValueError) as exc:
            return _fail(exc)
    done = [r for r in runs if r.status == IDENTIFIED]
    resumed = [r for r in runs if r.status == RESUMED]
    bad = [r for r in runs if r.status not in (IDENTIFIED, RESUMED)]
    windows = sum(r.windows for r in done)
    wall = time.perf_counter() - started
    print(f'{settings.algorithm}: {len(done)} bags identified ({windows} windows, '
          f'{windows / wall:.2f} windows/s), {len(resumed)} resumed, {len(bad)} unreadable or '
          f'incomplete, in {wall:.1f} s -> {os.path.join(args.out_dir, CAMPAIGN_CSV)}')
    return 1 if bad else 0


class _InputError(Exception):
    """A one-line reason why ``identify`` cannot go on (exit status 2)."""


def _identify_one(args):
    """Identify the windows of one bag into ``args.out`` (``reentry-id identify FILE``)."""
    try:
        _check_plot_path(args.plot)
        flight, starts, sensors = _read_one(args)
        n_windows = len(starts) if args.max_windows is None else \
            min(len(starts), args.max_windows)
        estimates, fused, fusion = _identify_windows(args, flight, starts, sensors, n_windows)
    except _InputError as exc:
        return _fail(exc)
    _print_identify_summary(args, estimates, flight.truth_parameters, fusion)
    if args.plot is not None:
        return _save_plot(args, estimates, fused, flight.truth_parameters)
    return 0


def _check_plot_path(path):
    """Refuse a ``--plot`` file that cannot be written, before any window is identified."""
    if path is None:
        return
    if not path.lower().endswith('.png'):
        raise _InputError(f'--plot {path}: the figure is a PNG file; give a name ending .png')
    folder = os.path.dirname(path) or '.'
    if not os.path.isdir(folder):
        raise _InputError(f'--plot {path}: no folder {folder}')
    if not os.access(folder, os.W_OK) or os.path.isdir(path):
        raise _InputError(f'--plot {path}: cannot write there')


def _read_one(args):
    """Return (flight, window starts, sensor knowledge) of ``args.flight``; _InputError if unfit.

    What the identifier knows of the sensors: the IMU messages' covariances and
    ``--sensor-spec`` (:func:`~reentry_id_ros.core.estimation.sensor_knowledge.sensor_knowledge`);
    a contradiction between them is a warning.
    """
    from reentry_id_ros.core.estimation.identification import IMU_ALGORITHMS
    from reentry_id_ros.core.estimation.sensor_knowledge import sensor_knowledge
    from reentry_id_ros.core.windowing import contiguous_window_starts
    from reentry_id_ros.io.bag import BagError, read_flight
    import warnings
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            flight, report = read_flight(args.flight, min_samples=args.window_length,
                                         remap=dict(args.remap))
    except BagError as exc:
        raise _InputError(exc) from None
    if report.truncated:
        print(f'warning: {args.flight} is truncated; reading stopped at '
              f't = {report.truncated_at} s ({report.truncation.reason}); identifying the '
              f'{report.samples} complete samples before the cut', file=sys.stderr)
    starts, gaps = contiguous_window_starts(flight.time, args.window_length,
                                            args.hop or args.window_length)
    if not starts:
        raise _InputError(f'{args.flight}: no complete window of {args.window_length} equally '
                          f'spaced samples ({report.samples} samples, {gaps} gaps)')
    if gaps:
        print(f'warning: {gaps} gap(s) in the samples; windows do not span gaps',
              file=sys.stderr)
    if args.algorithm in IMU_ALGORITHMS and flight.imu is None:
        raise _InputError(f'{args.flight}: --algorithm {args.algorithm} needs /reentry/imu and '
                          'the bag has none; use --algorithm lfpio, pio, de, scipy_de or lm')
    sensors = sensor_knowledge(flight.imu_noise_std, args.sensor_model, args.sensor_spec)
    for warning in sensors.warnings:
        print(f'warning: {args.flight}: {warning}', file=sys.stderr)
    return flight, starts, sensors


def _identify_windows(args, flight, starts, sensors, n_windows):
    """Identify, write the CSVs as the windows come; return (estimates, fused, fusion)."""
    from tqdm import tqdm
    from reentry_id_ros.core.estimation.identification import EstimateFusion, identify_flight
    from reentry_id_ros.io.estimates import EstimatesCsv, estimate_row
    truth = flight.truth_parameters
    options = dict(algorithm=args.algorithm, seed=args.seed, length=args.window_length,
                   hop=args.hop or args.window_length, population=args.population,
                   iterations=args.iterations, max_evaluations=args.max_evaluations,
                   segment=args.segment, sensors=sensors)
    bar = tqdm(total=n_windows, unit='window', disable=args.no_progress, file=sys.stderr)
    estimates, fused, failures = [], [], []
    # a window that cannot be identified is told and skipped; the recording goes on
    options['on_failure'] = lambda index, start, reason: failures.append(
        f'window {index} at {start:.2f} s not identified: {reason}')
    fusion = EstimateFusion() if args.fused_out is not None or args.plot is not None else None
    try:
        with contextlib.ExitStack() as files:
            csv_out = files.enter_context(EstimatesCsv(args.out, truth is not None))
            fused_out = None if args.fused_out is None else \
                files.enter_context(EstimatesCsv(args.fused_out, truth is not None))
            for estimate in identify_flight(flight, **options):
                if len(estimates) + len(failures) >= n_windows:
                    break
                estimates.append(estimate)
                csv_out.write(estimate_row(estimate, args.seed, truth))
                if fusion is not None:
                    window = slice(starts[estimate.index], starts[estimate.index]
                                   + args.window_length)
                    update = fusion.update(estimate, flight.time[window], flight.states[window],
                                           flight.inputs[window], segment=args.segment)
                    if update is not None:
                        fused.append(update)
                        if fused_out is not None:
                            fused_out.write(estimate_row(update, args.seed, truth))
                bar.set_postfix(fitness=f'{estimate.fitness:.3g}')
                bar.update()
    except OSError as exc:
        raise _InputError(f'cannot write {exc.filename or args.out}: {exc.strerror or exc}') \
            from None
    except ValueError as exc:
        raise _InputError(f'{args.flight}: {exc}') from None
    finally:
        bar.close()
    if failures and not estimates:
        raise _InputError(f'{args.flight}: no window identified; {failures[0]}')
    for failure in failures:
        print(failure, file=sys.stderr)
    return estimates, fused, fusion


def _print_identify_summary(args, estimates, truth, fusion):
    from reentry_id_ros.io.estimates import relative_error
    fitness = np.array([e.fitness for e in estimates])
    wall = np.array([e.wall_s for e in estimates])
    print(f'{args.algorithm}: {len(estimates)} windows of {args.window_length} samples from '
          f'{args.flight} -> {args.out}')
    print(f'  fitness median {np.median(fitness):.4g} (best {fitness.min():.4g}, worst '
          f'{fitness.max():.4g}); {estimates[0].evaluations} evaluations and '
          f'{np.median(wall):.2f} s per window (median)')
    if truth is not None:
        from reentry_id_ros.core.model.parameters import IDENTIFIABLE_NAMES, to_identifiable
        errors = np.array([relative_error(e.identifiable, to_identifiable(truth))
                           for e in estimates])
        median = np.median(np.abs(errors), axis=0)
        print('  median |relative error| per identifiable quantity: '
              + ', '.join(f'{n} {v:.2g}' for n, v in zip(IDENTIFIABLE_NAMES, median)))
    if args.fused_out is not None:
        print(f'  fused estimate after each window -> {args.fused_out} ({fusion.rejected} '
              'windows rejected by the fusion)')


def _save_plot(args, estimates, fused, truth):
    """Write the ``--plot`` figure; return the exit status."""
    from reentry_id_ros.core.model.parameters import to_identifiable
    from reentry_id_ros.experiment.estimate_figure import plot_estimates, track_from_estimates
    title = (f'{args.flight}: {args.algorithm}, {len(estimates)} windows of '
             f'{args.window_length} samples (seed {args.seed})')
    try:
        plot_estimates(args.plot, track_from_estimates(estimates), track_from_estimates(fused),
                       None if truth is None else to_identifiable(truth), title=title,
                       method=args.algorithm)
    except OSError as exc:
        return _fail(f'cannot write {args.plot}: {exc.strerror or exc}')
    print(f'  figure of the estimates over the windows -> {args.plot}')
    return 0


def _fail(message):
    print(f'reentry-id: error: {message}', file=sys.stderr)
    return 2


def main(argv=None):
    """Entry point of ``reentry-id``."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, '_unavailable', None):
        return _fail(f'{args.command} is not available: {args._unavailable}')
    try:
        if args.command == 'simulate':
            return run_simulate(args)
        if args.command == 'identify':
            return run_identify(args)
        if args.command == 'recover':
            return run_recover(args)
        module = {'bench': 'reentry_id_ros.commands.bench', 'demo': 'reentry_id_ros.commands.demo'}
        return importlib.import_module(module[args.command]).run(args)
    except KeyboardInterrupt:
        print('reentry-id: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
