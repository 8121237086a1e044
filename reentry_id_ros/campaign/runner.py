"""A campaign: every window of many recorded flights, identified on one engine.

``reentry-id identify BAG_OR_FOLDER... --out-dir DIR`` (docs/campaigns.md).  The bags are read
here, one after the other, and cut into windows (:func:`~.core.identification.
contiguous_window_starts`); each window -- its stamps, states and inputs, its seed
:func:`~.core.identification.window_seed` (seed, start stamp) and the settings -- is one task for
the engine (:mod:`reentry_id_ros.campaign.engine`), submitted while earlier windows run.  Bags do
not travel.  As a bag's last window comes back, ``DIR/<bag name>.csv`` is written (the columns of
``reentry-id identify --out``, :mod:`.io.estimates`, in window order) with a sidecar ``DIR/<bag
name>.settings.json`` (the settings, their SHA-256, the bag's size and modification time, the CSV's
SHA-256 and the bag's summary), and ``DIR/campaign.csv`` (one row per bag) is rewritten.  A rerun
skips a bag whose CSV and sidecar match its settings and bag.
"""
import csv
import hashlib
import json
import os
import sys
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from reentry_id_ros.core.estimation.identification import (DEFAULT_ALGORITHM, identify_window,
                                                           IMU_ALGORITHMS)
from reentry_id_ros.core.estimation.sensor_knowledge import FlightSensors, sensor_knowledge
from reentry_id_ros.core.model.sensors import sensor_model
from reentry_id_ros.core.windowing import contiguous_window_starts, sample_spacing, window_seed
from reentry_id_ros.core.model.parameters import PARAMETER_NAMES, SUM_NAMES
from reentry_id_ros.io.estimates import determined_relative_errors, EstimatesCsv, estimate_row

CAMPAIGN_CSV = 'campaign.csv'
SETTINGS_SUFFIX = '.settings.json'
#: Bump when the meaning of a per-bag CSV changes, so old results are not resumed.
FORMAT_VERSION = 2
BAG_SUFFIX = '.mcap'
ROSBAG2_METADATA = 'metadata.yaml'

#: campaign.csv: status of a bag
IDENTIFIED, RESUMED, UNREADABLE, INCOMPLETE = 'identified', 'resumed', 'unreadable', 'incomplete'


@dataclass(frozen=True)
class CampaignSettings:
    """What decides a bag's numbers (and so whether a previous CSV can be resumed)."""

    algorithm: str = DEFAULT_ALGORITHM
    seed: int = 1
    population: int = 50
    iterations: int = 50
    max_evaluations: int = None
    window_length: int = 50
    hop: int = 50
    max_windows: int = None
    segment: int = None
    #: the air-data (and IMU) spec the identifier is told: a level or a spec file (None: none)
    sensor_spec: str = None
    #: recorded topic -> topic of the contract, ((FROM, TO), ...)
    remap: tuple = ()

    def digest(self):
        """Return the SHA-256 (hex) of the settings and the CSV format version."""
        text = json.dumps({'format': FORMAT_VERSION, **asdict(self)}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


# --- finding the bags -------------------------------------------------------------------------

def is_bag_folder(path):
    """Return True for a rosbag2 bag folder (it holds ``metadata.yaml``)."""
    return Path(path, ROSBAG2_METADATA).is_file()


def discover_bags(inputs):
    """Expand files and folders into bag paths; return ``(bags, problems)``.

    A file is a bag; a folder holding ``metadata.yaml`` is one rosbag2 bag; any other folder is
    searched (recursively, sorted) for bag folders and loose ``.mcap`` files, never looking
    inside a bag folder.  The same bag given twice counts once.  ``problems`` lists
    ``(path, one-line reason)`` for inputs that do not exist or hold no bag.
    """
    bags, problems, seen = [], [], set()

    def add(path):
        key = os.path.realpath(path)
        if key not in seen:
            seen.add(key)
            bags.append(Path(path))

    def search(folder):
        found = 0
        for entry in sorted(Path(folder).iterdir()):
            if entry.is_dir():
                if is_bag_folder(entry):
                    add(entry)
                    found += 1
                else:
                    found += search(entry)
            elif entry.suffix == BAG_SUFFIX and entry.is_file():
                add(entry)
                found += 1
        return found

    for item in inputs:
        path = Path(item)
        if not path.exists():
            problems.append((path, f'{path}: no such file or folder'))
        elif path.is_dir() and not is_bag_folder(path):
            if not search(path):
                problems.append((path, f'{path}: no bag in this folder (no {BAG_SUFFIX} file, '
                                       f'no folder with {ROSBAG2_METADATA})'))
        else:
            add(path)
    return bags, problems


def campaign_windows(inputs, settings):
    """Return about how many windows the bags of ``inputs`` hold (their summaries), or None.

    From the count of /reentry/states messages of each bag (resumable bags included); None when
    a bag has no summary (a recording that was not closed) or cannot be read.
    """
    from reentry_id_ros.io import messages as m
    from reentry_id_ros.io.bag import BagError, message_count
    bags, _ = discover_bags(inputs)
    length = settings.window_length
    hop = settings.hop or length
    total = 0
    for bag in bags:
        try:
            count = message_count(bag, m.STATES_TOPIC)
        except (BagError, OSError, ValueError):
            return None
        if count is None:
            return None
        if count >= length:
            total += (count - length) // hop + 1
    if settings.max_windows is not None:
        total = min(total, settings.max_windows * len(bags))
    return total


def bag_names(paths):
    """Return ``{path: output name}``, each name unique.

    A bag's name is its file stem or folder name, with as many parent folder names prefixed
    (joined by ``-``) as it takes to tell bags of the same name apart; ``campaign`` is taken.
    """
    def name(path, depth):
        parts = list(path.resolve().parts)
        parts[-1] = path.stem if path.suffix == BAG_SUFFIX else path.name
        return '-'.join(p for p in parts[-depth:] if p not in ('/', ''))

    depth = {path: 1 for path in paths}
    while True:
        names = {path: name(path, depth[path]) for path in paths}
        clashes = {}
        for path, n in names.items():
            clashes.setdefault(n, []).append(path)
        clashed = [p for group in clashes.values() if len(group) > 1 for p in group]
        reserved = [p for p, n in names.items() if n == Path(CAMPAIGN_CSV).stem]
        if not clashed and not reserved:
            return names
        for path in clashed + reserved:
            if depth[path] >= len(path.resolve().parts):
                raise ValueError(f'cannot name the output of {path} uniquely')
            depth[path] += 1


def bag_fingerprint(path):
    """Size (bytes) and latest modification time (ns) of a bag file or bag folder."""
    path = Path(path)
    files = [f for f in sorted(path.rglob('*')) if f.is_file()] if path.is_dir() else [path]
    stats = [f.stat() for f in files]
    return {'bytes': sum(s.st_size for s in stats),
            'modified_ns': max((s.st_mtime_ns for s in stats), default=0)}


# --- one window: the task that travels -------------------------------------------------------

def identify_window_task(task):
    """Identify one window of a campaign (runs on an engine's worker).

    ``task`` holds the window's stamps (s), states (n, 10), inputs (n, 3, deg), IMU samples
    (n, 6, or None), what the identifier knows of the bag's sensors
    (:class:`~.core.estimation.sensor_knowledge.SensorKnowledge`), its seed, its bag and window
    numbers and the settings.  Returns ``{'bag', 'window', 'estimate',
    'error'}``: a :class:`~.core.identification.WindowEstimate`, or None and a one-line error.
    """
    settings = task['settings']
    result = {'bag': task['bag'], 'window': task['window'], 'estimate': None, 'error': None}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            result['estimate'] = identify_window(
                task['times'], task['states'], task['inputs'], algorithm=settings.algorithm,
                seed=task['seed'], index=task['window'], population=settings.population,
                iterations=settings.iterations, max_evaluations=settings.max_evaluations,
                imu=task['imu'], segment=settings.segment, sensors=task['sensors'])
    except Exception as exc:  # noqa: BLE001 - counted as the bag's failure, the others go on
        result['error'] = f'{type(exc).__name__}: {exc}'.splitlines()[0]
    return result


def window_tasks(flight, settings, bag):
    """Return the tasks of a flight's windows (at most ``settings.max_windows``).

    The sensors are known from the flight's IMU covariances and ``settings.sensor_spec``
    (ValueError, one line, for a spec that cannot be read), with the air data's lag as the
    windows so far show it, as :func:`~.core.estimation.identification.identify_flight`.
    """
    starts, _ = contiguous_window_starts(flight.time, settings.window_length, settings.hop)
    spec = None if settings.sensor_spec is None else sensor_model(settings.sensor_spec)
    sensors = FlightSensors(sensor_knowledge(flight.imu_noise_std, spec, settings.sensor_spec))
    if settings.max_windows is not None:
        starts = starts[:settings.max_windows]
    tasks = []
    for w, start in enumerate(starts):
        stop = start + settings.window_length
        imu = None if flight.imu is None else flight.imu[start:stop]
        known = None
        if imu is not None and settings.algorithm in IMU_ALGORITHMS:
            known = sensors.for_window(flight.states[start:stop], flight.inputs[start:stop], imu,
                                       sample_spacing(flight.time[start:stop]))
        tasks.append({'bag': bag, 'window': w, 'seed': window_seed(settings.seed,
                                                                   flight.time[start]),
                      'times': flight.time[start:stop], 'states': flight.states[start:stop],
                      'inputs': flight.inputs[start:stop], 'settings': settings,
                      'imu': imu, 'sensors': known})
    return tasks


# --- the campaign ------------------------------------------------------------------------------

def summary_columns():
    """Column names of campaign.csv."""
    return (['bag', 'path', 'status', 'windows', 'failures', 'median_fitness']
            + [f'median_abs_relerr_{n}' for n in PARAMETER_NAMES + SUM_NAMES]
            + ['wall_s', 'compute_s', 'error'])


@dataclass
class BagRun:
    """A bag in the campaign: what is known of it, and what has come back."""

    name: str
    path: Path
    status: str = None
    windows: int = 0
    truth: np.ndarray = None
    started: float = None
    estimates: dict = field(default_factory=dict)    # window -> WindowEstimate
    failures: list = field(default_factory=list)     # one-line reasons of failed windows
    lost: list = field(default_factory=list)         # tasks the engine could not complete
    returned: set = field(default_factory=set)       # windows that came back, any way
    error: str = ''
    summary: dict = None


def _median_row(run, wall_s):
    estimates = [run.estimates[w] for w in sorted(run.estimates)]
    row = {'bag': run.name, 'path': str(run.path), 'status': run.status,
           'windows': run.windows, 'failures': len(run.failures) + len(run.lost),
           'wall_s': f'{wall_s:.3f}', 'error': run.error}
    row['compute_s'] = f'{sum(e.wall_s for e in estimates):.3f}'
    if estimates:
        row['median_fitness'] = repr(float(np.median([e.fitness for e in estimates])))
        if run.truth is not None:
            # the median over the windows that determine the quantity; none: empty
            errors = np.abs([determined_relative_errors(e, run.truth) for e in estimates])
            for k, name in enumerate(PARAMETER_NAMES + SUM_NAMES):
                determined = errors[:, k][~np.isnan(errors[:, k])]
                row[f'median_abs_relerr_{name}'] = \
                    repr(float(np.median(determined))) if len(determined) else ''
    return row


def _write_atomically(path, write):
    temporary = path.with_name(path.name + '.partial')
    write(temporary)
    os.replace(temporary, path)


def _file_sha256(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class Campaign:
    """Identify every window of ``bags`` into ``out_dir`` on ``engine``; see :func:`run`."""

    def __init__(self, inputs, out_dir, settings, engine, log=None, progress=True,
                 on_outcome=None):
        self.inputs = list(inputs)
        self.out_dir = Path(out_dir)
        self.settings = settings
        self.engine = engine
        self.log = log or (lambda line: print(line, file=sys.stderr))
        self.progress = progress
        self.on_outcome = on_outcome
        self.runs = []
        self._submitted = []    # (bag, window) of each task, in the order given to the engine

    # -- resuming

    def _sidecar(self, name):
        return self.out_dir / f'{name}{SETTINGS_SUFFIX}'

    def _csv(self, name):
        return self.out_dir / f'{name}.csv'

    def _key(self, run):
        return {'settings': asdict(self.settings), 'settings_sha256': self.settings.digest(),
                'bag': str(run.path), 'bag_fingerprint': bag_fingerprint(run.path)}

    def _resumable(self, run):
        """Return the stored summary if the bag's CSV matches these settings and this bag."""
        try:
            stored = json.loads(self._sidecar(run.name).read_text())
            key = self._key(run)
            if (stored.get('settings_sha256') == key['settings_sha256']
                    and stored.get('bag_fingerprint') == key['bag_fingerprint']
                    and stored.get('csv_sha256') == _file_sha256(self._csv(run.name))):
                return stored['summary']
        except (OSError, ValueError, KeyError):
            pass
        return None

    # -- reading the bags, feeding the engine

    def _tasks(self, bar):
        from reentry_id_ros.io.bag import BagError, read_flight
        for number, run in enumerate(self.runs):
            if run.status is not None:      # unreadable input found while discovering
                continue
            stored = self._resumable(run)
            if stored is not None:
                run.status, run.summary = RESUMED, dict(stored, status=RESUMED)
                self.log(f'{run.name}: skipped, {self._csv(run.name)} exists with the same '
                         f'settings (sha256 {self.settings.digest()[:12]})')
                self._write_summary()
                continue
            run.started = time.perf_counter()
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter('ignore')
                    flight, report = read_flight(run.path,
                                                 min_samples=self.settings.window_length,
                                                 remap=dict(self.settings.remap))
            except (BagError, OSError, ValueError) as exc:
                self._unreadable(run, str(exc).splitlines()[0] if str(exc) else repr(exc))
                continue
            if report.truncated:
                self.log(f'{run.name}: warning: truncated at t = {report.truncated_at} s; '
                         f'identifying the {report.samples} complete samples before the cut')
            tasks = window_tasks(flight, self.settings, number)
            if not tasks:
                self._unreadable(run, f'{run.path}: no complete window of '
                                      f'{self.settings.window_length} equally spaced samples')
                continue
            run.windows, run.truth = len(tasks), flight.truth_parameters
            bar.total = (bar.total or 0) + len(tasks)
            bar.refresh()
            for task in tasks:
                self._submitted.append((number, task['window']))
                yield task

    def _unreadable(self, run, reason):
        run.status, run.error = UNREADABLE, reason
        self.log(f'{run.name}: cannot be read, skipped: {reason}')
        run.summary = _median_row(run, 0.0)
        self._write_summary()

    # -- results

    def _finish(self, run):
        """Write the bag's CSV and sidecar (complete bags only), then campaign.csv."""
        wall = time.perf_counter() - run.started
        if run.lost:
            run.status = INCOMPLETE
            run.error = f'{len(run.lost)} window(s) lost: {run.lost[0]}'
            self.log(f'{run.name}: incomplete, no CSV written ({run.error}); a rerun redoes it')
        else:
            run.status = IDENTIFIED
            if run.failures:
                run.error = f'{len(run.failures)} window(s) failed: {run.failures[0]}'
                self.log(f'{run.name}: {run.error}')
        run.summary = _median_row(run, wall)
        if run.status == IDENTIFIED:
            csv_path = self._csv(run.name)
            sidecar = self._sidecar(run.name)
            sidecar.unlink(missing_ok=True)

            def write_rows(path):
                with EstimatesCsv(path, run.truth is not None) as out:
                    for w in sorted(run.estimates):
                        out.write(estimate_row(run.estimates[w], self.settings.seed, run.truth))
            _write_atomically(csv_path, write_rows)
            stored = dict(self._key(run), csv_sha256=_file_sha256(csv_path),
                          summary=run.summary)
            _write_atomically(sidecar, lambda p: p.write_text(json.dumps(stored, indent=1)))
        run.estimates.clear()
        self._write_summary()

    def _write_summary(self):
        def write(path):
            with open(path, 'w', newline='') as f:
                writer = csv.DictWriter(f, fieldnames=summary_columns())
                writer.writeheader()
                for run in self.runs:
                    if run.summary is not None:
                        writer.writerow(run.summary)
        _write_atomically(self.out_dir / CAMPAIGN_CSV, write)

    def run(self):
        """Run the campaign; return the list of :class:`BagRun` (one per bag or bad input)."""
        from tqdm import tqdm
        bags, problems = discover_bags(self.inputs)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        names = bag_names(bags)
        self.runs = [BagRun(names[path], path) for path in bags]
        bar = tqdm(total=0, unit='window', disable=not self.progress, file=sys.stderr,
                   desc='windows')
        for path, reason in problems:
            run = BagRun(path.name or str(path), path)
            self.runs.append(run)
            self._unreadable(run, reason)
        try:
            for outcome in self.engine.map(identify_window_task, self._tasks(bar), progress=bar):
                self._take(outcome)
        finally:
            bar.close()
            self._write_summary()
        return self.runs

    def _take(self, outcome):
        if self.on_outcome is not None:
            self.on_outcome(outcome)
        bag, window = self._submitted[outcome.index]
        run = self.runs[bag]
        if window in run.returned:
            raise RuntimeError(f'{run.name}: window {window} came back twice')
        run.returned.add(window)
        if outcome.error is not None:
            run.lost.append(f'window {window}: {outcome.error}')
        elif outcome.value['error'] is not None:
            run.failures.append(f'window {window}: {outcome.value["error"]}')
        else:
            run.estimates[window] = outcome.value['estimate']
        if len(run.returned) == run.windows:
            self._finish(run)
