"""``reentry-id bench --study robustness``: the identifier in worlds it was not built from.

The method is the default pipeline, or another method that needs the IMU (:data:`METHODS`:
``fem``, filter error with LFPIO; ``equation_error`` alone), all scored the same way.

Worlds (:data:`WORLDS`) x winds x seeded flights of ``windows`` windows of 1.5 s.  In every world
the identifier knows only what a real one knows (:mod:`~..core.estimation.sensor_knowledge`): the
IMU messages' covariances and, where the world says so, a sensor spec; its a-priori model is the
Keshmiri fit (:mod:`~..core.estimation.a_priori`).  The worlds:

* ``own`` -- the project's own: the vehicle is the preset (reduced) model, realistic sensors;
* ``off_nominal`` -- every aerodynamic component of the Keshmiri fit x U(0.75, 1.25), a new
  vehicle per flight (docs/vehicles.md);
* ``damaged`` -- the Keshmiri fit whose elevons lose half their rolling (and yawing) power at
  mid flight (``config/vehicles/damaged_elevon.yaml``, at half the flight's duration);
* ``full`` -- the Keshmiri fit itself;
* ``biased`` -- the preset vehicle, air data biased 0.1 deg on alpha and beta and the
  accelerometers 0.03 ft/s^2, not told;
* ``noise_5x`` -- the preset vehicle, air-data noise 5 x the realistic level while the
  identifier is told the realistic level (``--sensor-spec realistic``);
* ``flight_sensors`` -- the Keshmiri fit with the ``flight`` sensors (flush-air-data class
  angles: noise, per-flight biases, a 2-sample lag, IMU biases and wander), not told;
* ``no_metadata`` -- the Keshmiri fit, realistic sensors, the flight written to MCAP and read
  back without its provenance metadata (a recording from elsewhere).

Every window is scored against its local truth (:func:`~..core.simulation.truth.local_truth`:
the tangent of the actual aerodynamics at the window's mean operating point; docs/robustness.md
says why), and windows where the flight is not controlled are counted, not used.  Per world and
wind: the quantities within 10 % (median |relative error| over the windows) and the median per
window, the +/-2-sigma coverage per quantity (min, median), the fused estimate's coverage over
every fused estimate published and its quantities within 10 % after the last window, the
detections of a change, the windows from the damage to the fused C_l,delta_a within 10 % of its
new value, the share of windows each estimate was published from (the pipeline's equation
error, its combination with output error; filter error or its fallback), CPU s per window.
One task per flight on :mod:`~..campaign.engine`.
"""
import json
import os
import tempfile
import time
from dataclasses import dataclass, replace

import numpy as np

from reentry_id_ros.core.estimation.identification import EstimateFusion, identify_flight
from reentry_id_ros.core.model.parameters import IDENTIFIABLE_NAMES, N_IDENTIFIABLE
from reentry_id_ros.core.model.sensors import (AIR_DATA_NOISE_STD, IMU_NOISE_STD, SensorModel,
                                               sensor_model)
from reentry_id_ros.core.model.vehicle_spec import (nominal_vehicle, random_vehicle,
                                                    vehicle_from_mapping)
from reentry_id_ros.core.model.wind import WIND_LEVELS
from reentry_id_ros.core.simulation.actual import ActualVehicle
from reentry_id_ros.core.simulation.flight import SimulationConfig, simulate_world
from reentry_id_ros.core.simulation.trim import trim
from reentry_id_ros.core.simulation.truth import local_truth
from reentry_id_ros.core.windowing import DEFAULT_WINDOW_LENGTH
from reentry_id_ros.experiment.accuracy_cases import controlled

_DEG = np.pi / 180.0
WORLDS = ('own', 'off_nominal', 'damaged', 'full', 'biased', 'noise_5x', 'flight_sensors',
          'no_metadata')
#: The methods the study can score (each identifies from the IMU and the air data).
METHODS = ('pipeline', 'fem', 'equation_error')
#: The quantity the damaged world changes: the aileron's roll power, C_l,delta_a.
DAMAGED_QUANTITY = 'a52'


@dataclass(frozen=True)
class RobustnessSettings:
    """What decides the study's numbers."""

    worlds: tuple = WORLDS
    winds: tuple = tuple(WIND_LEVELS)
    flights: int = 3
    windows: int = 20
    seed: int = 9000
    workers: int = 1
    scheduler: str = None
    method: str = 'pipeline'

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f'method must be one of {list(METHODS)}, not {self.method!r}')
        unknown = [w for w in self.worlds if w not in WORLDS]
        if unknown or not self.worlds:
            raise ValueError(f'worlds must be among {list(WORLDS)}, not {list(self.worlds)}')
        if self.flights < 1 or self.windows < 2:
            raise ValueError('need at least 1 flight and 2 windows')


def _biased_sensors():
    state_bias = np.zeros(10)
    state_bias[3] = state_bias[4] = 0.1 * _DEG
    imu_bias = np.array([0.03, 0.03, 0.03, 0.0, 0.0, 0.0])
    return SensorModel('biased', AIR_DATA_NOISE_STD, IMU_NOISE_STD, state_bias=state_bias,
                       imu_bias=imu_bias, description='realistic, biased air data and IMU')


#: Draws of an off-nominal vehicle tried before a flight gives up (each seeded from the last).
VEHICLE_DRAWS = 10


def trimmable_random_vehicle(seed, spread=0.25):
    """Return the first seeded random vehicle that trims in level flight (docs/vehicles.md).

    A draw whose corrections leave no level trim at the reference condition is no vehicle to
    fly (seen on one draw in 72: the trim's root finder made no progress); the next draw is
    seeded from the flight's seed and the attempt, so the same seed gives the same vehicle.
    """
    for attempt in range(VEHICLE_DRAWS):
        vehicle = random_vehicle(seed if attempt == 0 else seed * 1000 + attempt, spread)
        try:
            ActualVehicle(vehicle)
        except RuntimeError:        # no trim
            continue
        return vehicle
    raise RuntimeError(f'no trimmable vehicle in {VEHICLE_DRAWS} draws from seed {seed}')


def until_lost(flight):
    """Return ``flight`` up to its first non-finite sample (a vehicle lost: nothing to score)."""
    arrays = [flight.states, flight.true_states, flight.imu]
    bad = np.zeros(flight.n_samples, dtype=bool)
    for array in arrays:
        if array is not None:
            bad |= ~np.all(np.isfinite(array), axis=1)
    if not bad.any():
        return flight
    end = int(np.argmax(bad))
    cut = {name: getattr(flight, name)[:end] for name in
           ('time', 'states', 'inputs', 'wind', 'imu', 'true_states', 'true_imu')
           if getattr(flight, name) is not None}
    return replace(flight, **cut)


def world_flight(world, wind, seed, windows):
    """Return (flight, actual vehicle, sensor spec told or None, damage time or None)."""
    duration = windows * DEFAULT_WINDOW_LENGTH * 0.03 + 0.03
    sensors, told, vehicle, damage = 'realistic', None, nominal_vehicle('full'), None
    if world in ('own', 'biased', 'noise_5x'):
        vehicle = nominal_vehicle('reduced')
    if world == 'off_nominal':
        vehicle = trimmable_random_vehicle(seed)
    elif world == 'damaged':
        damage = 0.5 * duration
        vehicle = vehicle_from_mapping({
            'name': 'damaged_elevon', 'model': 'full',
            'schedule': [{'time': damage, 'component': c, 'scale': 0.5}
                         for c in ('Cl_delta_a', 'Cn_delta_a')]}, 'robustness study')
    elif world == 'biased':
        sensors = _biased_sensors()
    elif world == 'noise_5x':
        sensors = SensorModel('noise_5x', 5.0 * AIR_DATA_NOISE_STD, IMU_NOISE_STD)
        told = sensor_model('realistic')
    elif world == 'flight_sensors':
        sensors = 'flight'
    config = SimulationConfig(wind=wind, seed=seed, duration=duration, sensors=sensors,
                              vehicle=vehicle)
    flight, simulator = simulate_world(config)
    flight = until_lost(flight)
    if world == 'no_metadata':
        flight = _without_metadata(flight)
    return flight, simulator.vehicle, told, damage


def _without_metadata(flight):
    """Return ``flight`` written to MCAP and read back with its metadata record removed."""
    from reentry_id_ros.io.bag import read_flight, write_flight
    true_states = flight.true_states
    flight.metadata = {}
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, 'recording.mcap')
        write_flight(path, flight)
        back, _ = read_flight(path)
    back.metadata = {}
    back.true_states = true_states
    return back


def execute_flight(task):
    """Identify one flight of a world (an engine task); return its per-window numbers."""
    world, wind, seed, windows = task['world'], task['wind'], task['seed'], task['windows']
    flight, vehicle, told, damage = world_flight(world, wind, seed, windows)
    trim_alpha = trim().state[3]
    fusion = EstimateFusion()
    rows = []
    started = time.process_time()
    method = task.get('method', 'pipeline')
    failed = []         # windows not identified (a singular window), left out, counted
    for estimate in identify_flight(flight, algorithm=method, seed=seed, sensor_spec=told,
                                    on_failure=lambda *failure: failed.append(failure)):
        span = slice(DEFAULT_WINDOW_LENGTH * estimate.index,
                     DEFAULT_WINDOW_LENGTH * (estimate.index + 1))
        fused = fusion.update(estimate, flight.time[span], flight.states[span],
                              flight.inputs[span]) or estimate
        rows.append({
            'window': estimate.index, 'start': estimate.window_start,
            'end': estimate.window_end,
            'used': controlled(flight.true_states[span], trim_alpha),
            'truth': local_truth(vehicle, flight.time[span], flight.true_states[span],
                                 flight.inputs[span]).tolist(),
            'q': estimate.identifiable.tolist(),
            'sigma': np.sqrt(np.diag(estimate.identifiable_covariance)).tolist(),
            'fused_q': fused.identifiable.tolist(),
            'fused_sigma': np.sqrt(np.diag(fused.identifiable_covariance)).tolist(),
            'changes': fusion.changes, 'stage': estimate.info.get('stage', ''),
            'adequate': bool(estimate.info.get('adequate', True))})
    cpu = (time.process_time() - started) / max(len(rows), 1)
    return {'world': world, 'wind': wind, 'seed': seed, 'damage': damage, 'cpu_s': cpu,
            'windows': rows, 'failed_windows': [list(f) for f in failed]}


def study_tasks(settings):
    """Return the tasks: each world x wind x flight, seeds from ``settings.seed``."""
    tasks = []
    for w, world in enumerate(settings.worlds):
        for v, wind in enumerate(settings.winds):
            for f in range(settings.flights):
                tasks.append({'world': world, 'wind': wind, 'windows': settings.windows,
                              'seed': settings.seed + 1000 * w + 100 * v + f,
                              'method': settings.method})
    return tasks


def run_robustness_study(settings, progress=True):
    """Run every flight on the engine; return the results dictionary."""
    from reentry_id_ros.experiment.running import run_study
    return run_study('robustness', settings, execute_flight, study_tasks(settings),
                     progress=progress)


def _within(q, truth):
    return np.abs(q / truth - 1.0) <= 0.10


def summarise(results, world, wind):
    """Return the figures of one world and wind (module docstring), or None without flights."""
    flights = sorted((f for f in results['flights'] if f['world'] == world and f['wind'] == wind),
                     key=lambda f: f['seed'])    # the engine's order is the order they finished
    rows = [r for f in flights for r in f['windows'] if r['used']]
    if not rows:
        return None
    q, sigma, truth = (np.array([r[k] for r in rows]) for k in ('q', 'sigma', 'truth'))
    fused_q, fused_sigma = np.array([r['fused_q'] for r in rows]), \
        np.array([r['fused_sigma'] for r in rows])
    covered = np.abs(q - truth) <= 2.0 * sigma
    fused_covered = np.abs(fused_q - truth) <= 2.0 * fused_sigma
    error = np.abs(q / truth - 1.0)
    # each flight's last window the study scores (a vehicle out of control is not)
    last = [used[-1] for used in ([r for r in f['windows'] if r['used']] for f in flights)
            if used]
    summary = {
        'world': world, 'wind': wind, 'flights': len(flights), 'windows': len(rows),
        'excluded': sum(1 for f in flights for r in f['windows'] if not r['used']),
        'within_10': int(np.sum(np.median(error, axis=0) <= 0.10)),
        'within_10_per_window': float(np.median(np.sum(error <= 0.10, axis=1))),
        'slope_error': float(np.median(error[:, IDENTIFIABLE_NAMES.index('a12+a21')])),
        'coverage': np.mean(covered, axis=0).tolist(),
        'fused_coverage': float(np.mean(fused_covered)),
        'fused_within_10': float(np.median([np.sum(_within(np.array(r['fused_q']),
                                                           np.array(r['truth'])))
                                            for r in last])),
        'changes': int(sum(f['windows'][-1]['changes'] for f in flights if f['windows'])),
        'inadequate': int(sum(1 for r in rows if not r['adequate'])),
        # which estimate each window published (the pipeline's stage: 'ee', 'combined'; 'fem')
        'published': {stage: sum(1 for r in rows if r['stage'] == stage) / len(rows)
                      for stage in sorted({r['stage'] for r in rows})},
        'cpu_s': float(np.median([f['cpu_s'] for f in flights])),
    }
    summary['coverage_min'] = float(np.min(summary['coverage']))
    summary['coverage_median'] = float(np.median(summary['coverage']))
    if world == 'damaged':
        summary['windows_to_recover'] = _windows_to_recover(flights)
    return summary


def _windows_to_recover(flights):
    """Return per flight the windows from the damage to recovery and to the first detection.

    Counted from the window holding the damage (the first): until the fused C_l,delta_a is
    within 10 % of its new value and stays there (None: never), and to the first detection.
    """
    i = IDENTIFIABLE_NAMES.index(DAMAGED_QUANTITY)
    out = []
    for f in flights:
        after = [r for r in f['windows'] if r['end'] >= f['damage']]
        ok = [abs(r['fused_q'][i] / r['truth'][i] - 1.0) <= 0.10 for r in after]
        recovered = next((k + 1 for k in range(len(ok)) if all(ok[k:])), None)
        before = [r['changes'] for r in f['windows'] if r['end'] < f['damage']]
        detected = next((k + 1 for k, r in enumerate(after)
                         if r['changes'] > (before[-1] if before else 0)), None)
        out.append({'seed': f['seed'], 'recovered_after': recovered,
                    'detected_after': detected})
    return out


def _percent(value):
    return f'{100.0 * value:.0f} %'


def _shares(published):
    """Return 'ee 97 %, combined 3 %': the share of windows each estimate was published from."""
    return ', '.join(f'{stage or "?"} {_percent(share)}' for stage, share
                     in sorted(published.items(), key=lambda item: -item[1]))


def markdown_table(results):
    """Return the study's table (Markdown): one row per world and wind."""
    lines = ['| world | wind | windows | within 10 % (of 14; median per window) | lift-curve '
             'slope error | coverage min / median | worst | fused coverage | fused within '
             '10 % | changes detected | published | CPU s / window |',
             '| --- | --- | ---: | ---: | ---: | --- | --- | ---: | ---: | ---: | --- | ---: |']
    settings = results['settings']
    for world in settings['worlds']:
        for wind in settings['winds']:
            s = summarise(results, world, wind)
            if s is None:
                continue
            worst = np.argsort(s['coverage'])[:2]
            lines.append(
                f'| {world} | {wind} | {s["windows"]} | {s["within_10"]} '
                f'({s["within_10_per_window"]:.0f}) | {_percent(s["slope_error"])} | '
                f'{_percent(s["coverage_min"])} / {_percent(s["coverage_median"])} | '
                + ', '.join(f'{IDENTIFIABLE_NAMES[k]} {_percent(s["coverage"][k])}'
                            for k in worst)
                + f' | {_percent(s["fused_coverage"])} | {s["fused_within_10"]:.0f} | '
                f'{s["changes"]} | {_shares(s["published"])} | {s["cpu_s"]:.2f} |')
    return '\n'.join(lines) + '\n'


def plot_coverage(results, path):
    """Draw each world's per-quantity coverage (min to max over the winds) into ``path``."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    settings = results['settings']
    fig, ax = plt.subplots(figsize=(11, 4.5))
    x = np.arange(N_IDENTIFIABLE)
    for k, world in enumerate(settings['worlds']):
        rows = [summarise(results, world, wind) for wind in settings['winds']]
        rows = [np.array(r['coverage']) for r in rows if r is not None]
        if not rows:
            continue
        low, high = np.min(rows, axis=0), np.max(rows, axis=0)
        offset = (k - len(settings['worlds']) / 2) * 0.09
        ax.vlines(x + offset, low, high, color=f'C{k}', lw=3, label=world)
    ax.axhspan(0.80, 0.99, color='0.9', zorder=0, label='target 80-99 %')
    ax.axhline(0.9545, color='0.4', lw=0.8, ls='--')
    ax.set_xticks(x, IDENTIFIABLE_NAMES, rotation=45)
    ax.set_ylim(0.5, 1.01)
    ax.set_ylabel('+/-2 sigma coverage (range over the winds)')
    ax.legend(ncol=5, fontsize=8, loc='lower left')
    ax.set_title('default pipeline, per window, against the local truth')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(results, out):
    """Write results.json, table.md and coverage.png into ``out``; return the table."""
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, 'results.json'), 'w') as f:
        json.dump(results, f)
    table = markdown_table(results)
    header = (f'# Robustness study\n\n{results["engine"]}; {results["wall_s"]:.0f} s; settings '
              f'{json.dumps(results["settings"])}\n\n')
    with open(os.path.join(out, 'table.md'), 'w') as f:
        f.write(header + table)
        for world in results['settings']['worlds']:
            for wind in results['settings']['winds']:
                s = summarise(results, world, wind)
                if s is not None and 'windows_to_recover' in s:
                    f.write(f'\n{world} {wind}: {s["windows_to_recover"]}\n')
        for flight in results['flights']:
            for index, start, reason in flight.get('failed_windows', []):
                f.write(f'\n{flight["world"]} {flight["wind"]} seed {flight["seed"]}: window '
                        f'{index} at {start:.2f} s not identified, left out: {reason}\n')
    plot_coverage(results, os.path.join(out, 'coverage.png'))
    return table


def load_results(out):
    """Return the results.json of a study written into ``out``."""
    with open(os.path.join(out, 'results.json')) as f:
        return json.load(f)
