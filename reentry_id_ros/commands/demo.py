"""``reentry-id demo``: simulator, recorder and identifier as ROS 2 processes, then a report.

Starts the recorder and the identifier, then the simulator (which waits for both), as three
OS processes with localhost-only discovery, on the caller's ROS_DOMAIN_ID if it is set (the ROS
convention), else on a free domain reserved with domain_coordinator; the first lines printed say
how to attach a controller or ``ros2 topic echo`` to it. The simulator flies
``--windows`` x 1.5 s in the chosen wind at ``--rate`` x real time; the identifier estimates
each 1.5 s window and exits after the last; the recorder is then stopped with SIGINT. The report
-- estimates against the truth per window -- is read back from the recorded bag folder
(``bags/demo_<time>/``, rosbag2 layout), which holds /reentry/estimated_parameters and the
status too. Each process's log and the parameter file they were started with are kept in
``bags/demo_<time>_logs/``. ``--output-dir`` is resolved against the caller's working directory
before any process starts (each node runs with its log folder as working directory).
"""
import argparse
import json
import os
import signal
import sys
import time
import warnings
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import yaml

from reentry_id_ros.commands.arguments import add_swarm_arguments, number, positive_int
from reentry_id_ros.core.estimation.identification import (ALGORITHMS, DEFAULT_ALGORITHM,
                                                           IMU_ALGORITHMS)
from reentry_id_ros.core.model.vehicle_spec import load_vehicle
from reentry_id_ros.core.model.wind import WIND_LEVELS
from reentry_id_ros.nodes.processes import NodeProcess, ros_environment

#: Parameters shown in the table: drag (a32), pitch (a42, a43), lateral-directional stability
#: (a51, a62), then the lift-curve slope a12 + a21 with its 1-sigma; see core/parameters.py.
KEY_PARAMETERS = ('a32', 'a42', 'a43', 'a51', 'a62')
#: A quantity is "within" when its |relative error| is at most this (issue targets: 10 %).
WITHIN = 0.10
WINDOW_S = 1.5
STOP_S = 5.0
#: The simulator's {topic: messages published}, written at the end (its counts_file).
COUNTS_FILE = 'simulator_counts.json'


def _rate(text):
    """Argparse type: a real-time factor in [0, 1000]."""
    value = number(text)
    if not 0.0 <= value <= 1000.0:
        raise argparse.ArgumentTypeError(f'{text!r} must lie in [0, 1000]')
    return value


def _bag_name(text):
    """Argparse type: a plain folder name for the recording."""
    if not text or '/' in text or text in ('.', '..') or text.startswith('-'):
        raise argparse.ArgumentTypeError(f'{text!r} is not a plain folder name')
    return text


def add_arguments(parser):
    """Add the demo's options to ``parser``."""
    parser.add_argument('--wind', choices=tuple(WIND_LEVELS), default='normal',
                        help='wind level (default normal)')
    parser.add_argument('--windows', type=positive_int, default=10,
                        help='identification windows of 1.5 s to fly (default 10 = 15 s)')
    parser.add_argument('--rate', type=_rate, default=None,
                        help='simulator real-time factor (default 10, with --closed-loop 1: the '
                             'identifier keeps up; 0 = as fast as the subscribers acknowledge)')
    parser.add_argument('--algorithm', choices=ALGORITHMS, default=DEFAULT_ALGORITHM,
                        help=f'method of the identifier (default {DEFAULT_ALGORITHM}; lfpio: '
                             'the paper\'s)')
    parser.add_argument('--sensors', choices=('realistic', 'ideal'), default='realistic',
                        help='sensor level of the simulator (default realistic; ideal: the '
                             'paper\'s noise-free states)')
    parser.add_argument('--seed', type=int, default=1,
                        help='seed of the flight (wind) and base seed of the identifier')
    add_swarm_arguments(parser)
    parser.add_argument('--output-dir', default='bags',
                        help='directory of the bag and the logs (default bags)')
    parser.add_argument('--name', type=_bag_name, default=None,
                        help='name of the bag folder (default demo_<UTC date-time>)')
    parser.add_argument('--closed-loop', action='store_true',
                        help='fly the vehicle with the controller node (identification in the '
                             'loop, docs/control.md) instead of the simulator\'s augmentation')
    parser.add_argument('--vehicle', default='',
                        help='vehicle file of the simulator (docs/vehicles.md; default: the '
                             'database vehicle)')
    parser.add_argument('--timeout', type=float, default=170.0,
                        help='give up after this many s (default 170)')


def node_parameters(args, bag_name, output_dir, counts_file):
    """Return the parameter file contents (node name -> ros__parameters) of the demo."""
    windows = args.windows
    params = {
        'simulator': {'ros__parameters': {
            'wind': args.wind, 'seed': args.seed, 'duration': windows * WINDOW_S,
            'sensors': args.sensors, 'rate': float(args.rate), 'wait_for_subscribers': 2,
            'wait_for_wind_subscribers': 1, 'wait_for_imu_subscribers': 2,
            'wait_timeout': 60.0, 'use_sim_time': False,
            'counts_file': str(counts_file), 'vehicle': args.vehicle,
            'control': 'external' if args.closed_loop else 'internal'}},
        'recorder': {'ros__parameters': {
            'output_dir': str(output_dir), 'bag_name': bag_name, 'use_sim_time': True}},
        'identifier': {'ros__parameters': {
            'algorithm': args.algorithm, 'seed': args.seed,
            'use_sim_time': True, 'population': args.population,
            'iterations': args.iterations, 'max_windows': windows,
            'max_backlog': windows, 'wait_for_subscribers': 1, 'wait_timeout': 60.0}},
    }
    if args.closed_loop:
        from reentry_id_ros.io import messages as m
        from reentry_id_ros.nodes.recorder import DEFAULT_TOPICS
        # the simulator and the recorder hear every command (the simulator waits for the
        # controller's states subscription, made once both are matched)
        params['controller'] = {'ros__parameters': {
            'use_sim_time': True, 'wait_for_subscribers': 2}}
        params['recorder']['ros__parameters']['topics'] = list(DEFAULT_TOPICS) + [
            m.SURFACE_COMMANDS_TOPIC, m.CONTROLLER_GAINS_TOPIC]
    return params


def run(args):
    """Run the demo; return the exit status (0: every window estimated and recorded)."""
    if args.rate is None:
        args.rate = 1.0 if args.closed_loop else 10.0
    if args.vehicle:        # the nodes run in the log folder: the file by its absolute path
        args.vehicle = str(Path(args.vehicle).resolve())
        try:
            load_vehicle(args.vehicle)
        except ValueError as exc:
            print(f'reentry-id demo: error: {exc}', file=sys.stderr)
            return 2
    import domain_coordinator
    output_dir = Path(args.output_dir).resolve()
    try:
        output_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f'reentry-id demo: error: cannot create {output_dir}: {exc.strerror or exc}',
              file=sys.stderr)
        return 2
    domain = os.environ.get('ROS_DOMAIN_ID', '').strip()
    if domain:
        try:
            domain = int(domain)
        except ValueError:
            domain = -1
        if not 0 <= domain <= 232:
            print(f'reentry-id demo: error: ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]!r} is '
                  'not a domain id in 0..232', file=sys.stderr)
            return 2
        return _run_in_domain(args, output_dir, domain, 'from ROS_DOMAIN_ID')
    # None set: reserve a ROS_DOMAIN_ID no other coordinated run uses (parallel demos, tests).
    with domain_coordinator.domain_id() as domain:
        return _run_in_domain(args, output_dir, domain, 'reserved, ROS_DOMAIN_ID was not set')


def attach_hint(domain):
    """Return the lines telling how to watch or drive the demo's topics from another shell.

    ``ros2 topic echo`` for a full ROS 2 install; on this kind of install (PyPI wheels, no
    ``ros2`` CLI) the venv's ``estimate_listener`` entry point with the same environment.
    """
    from reentry_id_ros.io import messages as m
    env = f'ROS_DOMAIN_ID={domain} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST'
    listener = Path(sys.executable).parent / 'estimate_listener'
    try:
        listener = listener.relative_to(Path.cwd())
    except ValueError:
        pass
    return [f'attach: {env} ros2 topic echo {m.ESTIMATED_PARAMETERS_TOPIC}',
            f'        here, without the ros2 CLI: {env} RMW_IMPLEMENTATION=rmw_fastrtps_cpp '
            f'AMENT_PREFIX_PATH={sys.prefix} {listener} --ros-args '
            '-p "names:=[a42, a43, fitness]"',
            f'        (a controller node: same two variables; topics {m.STATES_TOPIC}, '
            f'{m.CONTROLS_TOPIC}, {m.IMU_TOPIC}, {m.WIND_TOPIC}, {m.TRUTH_PARAMETERS_TOPIC}, '
            f'{m.ESTIMATED_PARAMETERS_TOPIC}, {m.FUSED_PARAMETERS_TOPIC}, {m.STATUS_TOPIC}, '
            f'{m.CLOCK_TOPIC})']


def _run_in_domain(args, output_dir, domain, domain_source):
    bag_name = args.name or 'demo_' + datetime.now(timezone.utc).strftime('%Y%m%d-%H%M%S')
    log_dir = output_dir / f'{bag_name}_logs'
    bag_path = output_dir / bag_name
    try:
        log_dir.mkdir(parents=True, exist_ok=False)
        params_file = log_dir / 'params.yaml'
        counts_file = (log_dir / COUNTS_FILE).resolve()
        params_file.write_text(yaml.safe_dump(
            node_parameters(args, bag_name, output_dir, counts_file), sort_keys=False))
    except OSError as exc:
        print(f'reentry-id demo: error: cannot write {log_dir}: {exc.strerror or exc}',
              file=sys.stderr)
        return 2
    env = ros_environment(domain)
    swarm = '' if args.algorithm in IMU_ALGORITHMS else \
        f' N_p={args.population} N_cm={args.iterations}'
    print(f'demo: {args.windows} windows ({args.windows * WINDOW_S:g} s of flight, wind '
          f'{args.wind}, {args.sensors} sensors, seed {args.seed}) at {args.rate:g}x real time; '
          f'identifier {args.algorithm}{swarm}; ROS_DOMAIN_ID '
          f'{domain} ({domain_source}), localhost only')
    for line in attach_hint(domain):
        print(line)
    print(f'      bag {bag_path}/, logs {log_dir}/')
    started = time.monotonic()
    processes = {}
    status = 1
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        names = ('recorder', 'identifier') + (('controller',) if args.closed_loop else ()) \
            + ('simulator',)
        for name in names:
            processes[name] = NodeProcess(name, None, env, log_dir, params_file=params_file,
                                          name=name)
        status = _supervise(processes, args, started)
    except KeyboardInterrupt:
        print('demo: interrupted; stopping the nodes', file=sys.stderr)
        status = 130
    finally:
        codes = {name: p.stop(timeout=STOP_S) for name, p in processes.items()}
        signal.signal(signal.SIGTERM, previous)
    if status != 0:
        for name, code in codes.items():
            if code not in (0, None):
                _print_tail(processes[name], f'{name} exited with status {code}')
        return status
    if codes.get('recorder') != 0:
        _print_tail(processes['recorder'], f'recorder exited with status {codes["recorder"]}')
        return 1
    published = _published_counts(counts_file)
    elapsed = time.monotonic() - started
    status = _report(bag_path, args.windows, published, elapsed)
    if args.closed_loop:
        _closed_loop_report(processes['controller'], processes['simulator'], bag_path)
    return status


def _closed_loop_report(controller, simulator, bag_path):
    """Print the controller's decisions and the simulator's commands; draw the loop."""
    from reentry_id_ros.experiment.control_study import plot_closed_loop_bag
    from reentry_id_ros.io.bag import BagError
    try:
        figure = plot_closed_loop_bag(bag_path, Path(bag_path) / 'closed_loop.png')
    except (BagError, OSError) as exc:
        print(f'demo: no closed-loop figure: {exc}', file=sys.stderr)
        figure = None
    if figure is not None:
        print(f'figure of the closed loop (alpha, bank, surfaces, gains): {figure}')
    lines = controller.log().splitlines()
    changed = [line for line in lines if ': gains changed' in line]
    kept = [line for line in lines if ': gains kept' in line]
    print(f'closed loop: the controller changed its gains {len(changed)} times and kept them '
          f'{len(kept)} times (its log: {controller.log_path})')
    for line in (changed + kept)[:40]:
        print('  ' + line.split(']: ', 1)[-1])
    control = [line.split('; external control: ', 1)[1] for line in simulator.log().splitlines()
               if '; external control: ' in line]
    if control:
        print(f'simulator, external control: {control[-1]}')


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def _supervise(processes, args, started):
    """Wait for the simulator and the identifier to finish; return 0 or a failure status."""
    identifier = processes['identifier']
    simulator = processes['simulator']
    deadline = started + args.timeout
    while True:
        for line in identifier.new_lines():
            if ']: window ' in line or 'identification failed' in line:
                print('  ' + line.split(']: ', 1)[-1])
        for name, process in processes.items():
            code = process.poll()
            if code not in (None, 0):
                print(f'demo: {name} failed (exit status {code})', file=sys.stderr)
                return 1
        if identifier.poll() == 0 and simulator.poll() == 0:
            for line in identifier.new_lines():
                if ']: window ' in line:
                    print('  ' + line.split(']: ', 1)[-1])
            return 0
        if processes['recorder'].poll() is not None:
            print('demo: the recorder stopped early', file=sys.stderr)
            return 1
        if time.monotonic() > deadline:
            print(f'demo: not finished after {args.timeout:g} s; stopping', file=sys.stderr)
            return 1
        time.sleep(0.1)


def _print_tail(process, headline, lines=15):
    print(f'demo: {headline}; last lines of {process.log_path}:', file=sys.stderr)
    for line in process.log().splitlines()[-lines:]:
        print(f'  | {line}', file=sys.stderr)


def _published_counts(path):
    """Return the simulator's {topic: messages published} (None if it wrote none)."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def read_estimates(bag_path):
    """Return (truth or None, [(stamp_s, params, fitness, std, status dict, sums)], reader).

    ``bag_path`` is a bag folder or an MCAP file. ``sums`` maps the names of the identifiable
    sums (a12+a21, a13+a22) to (value, 1-sigma), read by name from the estimate (empty for a bag
    recorded before the estimates carried them).
    """
    from reentry_id_ros.io import messages as m
    from reentry_id_ros.io.bag import BagReader
    reader = BagReader(bag_path)
    truth = None
    estimates = {}
    statuses = {}
    for topic, _, _, msg in reader:
        if topic == m.TRUTH_PARAMETERS_TOPIC:
            truth = m.read_parameters(msg)[0]
        elif topic == m.ESTIMATED_PARAMETERS_TOPIC:
            estimates[m.stamp_to_ns(msg.header.stamp)] = m.read_parameters(msg) + (
                _sums_by_name(msg),)
        elif topic == m.STATUS_TOPIC:
            statuses[m.stamp_to_ns(msg.header.stamp)] = m.status_fields(msg)
    rows = [(stamp / 1e9, *estimates[stamp][:3], statuses.get(stamp, {}), estimates[stamp][3])
            for stamp in sorted(estimates)]
    return truth, rows, reader


def _sums_by_name(msg):
    """Return {sum name: (value, 1-sigma or NaN)} of an estimate message."""
    from reentry_id_ros.io import messages as m
    from reentry_id_ros.core.model.parameters import SUM_NAMES
    sums, sum_std = m.read_sums(msg)
    if sums is None:
        return {}
    sum_std = np.full(len(SUM_NAMES), np.nan) if sum_std is None else sum_std
    return {name: (float(v), float(e)) for name, v, e in zip(SUM_NAMES, sums, sum_std)}


def report_table(truth, rows):
    """Return the text of the estimates-against-truth table.

    Per window: the estimate, its relative errors and (``<=10%``) which of the 14 identifiable
    quantities lie within :data:`WITHIN` of the truth; the lift-curve slope with its 1-sigma.
    """
    from reentry_id_ros.core.model.parameters import IDENTIFIABLE_NAMES, to_identifiable
    from reentry_id_ros.core.model.parameters import identifiable_sums, PARAMETER_NAMES, SUM_NAMES
    from reentry_id_ros.io.estimates import relative_error
    index = [PARAMETER_NAMES.index(n) for n in KEY_PARAMETERS]
    slope_name = SUM_NAMES[0]   # a12+a21, the lift-curve slope
    lines = []
    head = (f'{"window":>6} {"end s":>6} {"fitness":>10} {"evals":>6} {"opt s":>6} '
            f'{"lat s":>6} ' + ' '.join(f'{n:>10}' for n in KEY_PARAMETERS)
            + f' {"dCL/da":>10} {"1-sigma":>8}')
    lines.append(head)
    if truth is not None:
        lines.append(f'{"truth":>6} {"":>6} {"":>10} {"":>6} {"":>6} {"":>6} '
                     + ' '.join(f'{truth[i]:>10.4g}' for i in index)
                     + f' {identifiable_sums(truth)[0]:>10.4g}')
    errors = []
    for stamp, params, fitness, _, status, sums in rows:
        cells = ' '.join(f'{params[i]:>10.4g}' for i in index)
        slope, slope_std = sums.get(slope_name, (identifiable_sums(params)[0], np.nan))
        lines.append(f'{status.get("window", "?"):>6} {stamp:>6.2f} {fitness:>10.4g} '
                     f'{status.get("evaluations", "?"):>6} '
                     f'{float(status.get("wall_s", "nan")):>6.2f} '
                     f'{float(status.get("latency_s", "nan")):>6.2f} {cells} {slope:>10.4g} '
                     f'{slope_std:>8.2g}')
        if truth is not None:
            error = relative_error(params, truth)
            slope_error = relative_error(slope, identifiable_sums(truth)[0])
            q_error = relative_error(to_identifiable(params), to_identifiable(truth))
            errors.append(q_error)
            lines.append(f'{"":>6} {"rel.err":>6} {"":>10} {"":>6} {"":>6} {"":>6} '
                         + ' '.join(f'{error[i]:>+10.3g}' for i in index)
                         + f' {slope_error:>+10.3g}')
            within = [n for n, e in zip(IDENTIFIABLE_NAMES, q_error) if abs(e) <= WITHIN]
            lines.append(f'{"":>6} {"<=10%":>6} {len(within)}/{len(IDENTIFIABLE_NAMES)}: '
                         + (' '.join(within) or 'none'))
    if errors:
        median = np.median(np.abs(np.array(errors)), axis=0)
        lines.append('median |relative error| over the windows: '
                     + ', '.join(f'{n} {median[k]:.3g}'
                                 for k, n in enumerate(IDENTIFIABLE_NAMES)))
    return '\n'.join(lines)


#: Printed under the table: what its columns are, and what the fitness is worth.
TABLE_LEGEND = (
    'columns: window (index), end s (its last sample, simulation time), fitness (below), evals '
    '(fitness evaluations), opt s',
    '  (identification wall time), lat s (from the last sample to the published estimate), '
    'a32 (C_D slope in alpha),',
    '  a42, a43 (C_m slopes in alpha, elevator), a51, a62 (C_l,beta, C_n,beta), dCL/da (lift-'
    'curve slope a12 + a21, 1/deg)',
    '  and its 1-sigma; rel.err = (estimate - truth) / |truth|; <=10%: the identifiable '
    'quantities within 10 % of the truth.',
    'fitness: for the default pipeline, the stabilised output-error fitness (the model '
    'restarted from the measured state',
    '  every 10 samples) of the published estimate on its window: a model check, not what '
    'equation error minimises; in winds',
    '  the gusts move it between ~0.5 and ~600 from window to window while the estimates stay '
    'good. For lfpio and the other',
    '  optimisers: the fitness they minimised (eq. (15), or its stabilised form with --segment).',
)


def _save_figure(bag_path, algorithm):
    """Draw the recorded estimates into ``<bag>/estimates.png`` (reentry-id identify --plot's)."""
    from reentry_id_ros.experiment.estimate_figure import plot_estimates, tracks_from_bag
    from reentry_id_ros.io.bag import BagError
    path = Path(bag_path) / 'estimates.png'
    try:
        estimates, fused, truth = tracks_from_bag(bag_path)
        if estimates is None:
            return None
        plot_estimates(path, estimates, fused, truth, method=algorithm,
                       title=f'{Path(bag_path).name}: the identifier\'s estimates over the '
                             f'windows, read back from the bag')
    except (BagError, OSError) as exc:
        print(f'demo: no figure: {exc}', file=sys.stderr)
        return None
    print(f'figure of every identifiable quantity over the windows: {path}')
    return path


def _report(bag_path, windows, published, elapsed):
    from reentry_id_ros.io import messages as m
    from reentry_id_ros.io.bag import BagError
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            truth, rows, reader = read_estimates(bag_path)
    except BagError as exc:
        print(f'reentry-id demo: error: {exc}', file=sys.stderr)
        return 1
    print()
    print(f'estimates read back from {bag_path} (fitness: eq. (15) or its stabilised form; '
          f'relative error = (estimate - truth) / |truth|; dCL/da = a12 + a21, 1/deg, with its '
          f'1-sigma; <=10%: the identifiable quantities within 10 % of the truth):')
    print(report_table(truth, rows))
    for line in TABLE_LEGEND:
        print(line)
    _save_figure(bag_path, rows[0][4].get('algorithm', 'estimate') if rows else 'estimate')
    ok = True
    if len(rows) != windows:
        print(f'demo: {len(rows)} estimates in the bag, expected {windows}', file=sys.stderr)
        ok = False
    if published is not None:
        recorded = {t: reader.message_counts.get(t, 0) for t in published
                    if t in (m.STATES_TOPIC, m.CONTROLS_TOPIC, m.WIND_TOPIC, m.IMU_TOPIC,
                             m.TRUTH_PARAMETERS_TOPIC)}
        complete = all(recorded[t] == published[t] for t in recorded)
        print(f'bag holds every published sample: {"yes" if complete else "NO"} ('
              + ', '.join(f'{t} {recorded[t]}/{published[t]}' for t in recorded) + ')')
        ok = ok and complete
    print(f'demo finished in {elapsed:.1f} s; everything shut down cleanly')
    return 0 if ok else 1


if __name__ == '__main__':  # pragma: no cover - run through ``reentry-id demo``
    parser = argparse.ArgumentParser(prog='reentry-id demo')
    add_arguments(parser)
    sys.exit(run(parser.parse_args()))
