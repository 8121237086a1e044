"""The closed-loop study (``reentry-id bench --study control``): what the estimates are worth.

Vehicles (:data:`VEHICLES`) x winds x flights; in each flight, on the same wind and sensor draws,
three controllers (:mod:`~reentry_id_ros.core.control.closed_loop`): the fixed a-priori design,
identification in the loop, and the oracle designed on the actual vehicle.

* ``nominal`` -- the Keshmiri fit itself (the a-priori model is right);
* ``off_nominal`` -- the Keshmiri fit with every component off by U(0.75, 1.25) (seeded);
* ``damaged`` -- the Keshmiri fit whose elevons lose 70 % of their rolling and yawing power at
  mid flight (C_l,delta_a and C_n,delta_a x 0.3).  Chosen because it degrades the fixed design:
  at x 0.5 (``config/vehicles/damaged_elevon.yaml``) the fixed design's bank-tracking RMS was
  within 5 % of the oracle's (measured, normal winds), nothing for a controller to gain.

Per flight and controller: alpha and bank tracking RMS over the whole flight and after the
damage time (mid flight for every vehicle, so the figures compare), peak alpha error and
sideslip, surface activity, loss of control, gain changes and the time from the damage to the
first accepted change.  Runs on the campaign engine (:func:`~.running.run_study`).
"""
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reentry_id_ros.core.control.closed_loop import CONTROLLERS, fly_closed_loop
from reentry_id_ros.core.model.aerodynamics import identifiable_from_matrix
from reentry_id_ros.core.model.parameters import IDENTIFIABLE_NAMES
from reentry_id_ros.core.model.vehicle_spec import (nominal_vehicle, random_vehicle,
                                                    vehicle_from_mapping)
from reentry_id_ros.core.simulation.flight import SimulationConfig

VEHICLES = ('nominal', 'off_nominal', 'damaged')
#: The damaged vehicle's elevon power left (rolling and yawing) from mid flight.
DAMAGE_SCALE = 0.3
#: The figures a flight gives per controller, in the table's order.
#: The quantity the figure follows: the aileron's roll power C_l,delta_a (the damage's).
FIGURE_QUANTITY = 'a52'
#: Every how many samples the figure's time histories are kept.
_FIGURE_STRIDE = 3
FIGURES = ('bank_rms_deg', 'bank_rms_after_deg', 'alpha_rms_deg', 'alpha_rms_after_deg',
           'alpha_peak_deg', 'beta_peak_deg', 'surface_rate_rms_deg_s')


@dataclass(frozen=True)
class ControlSettings:
    """What decides the study's numbers."""

    vehicles: tuple = VEHICLES
    winds: tuple = ('normal', 'strong')
    flights: int = 3
    duration: float = 30.0
    seed: int = 9500
    workers: int = 1
    scheduler: str = None

    def __post_init__(self):
        unknown = [v for v in self.vehicles if v not in VEHICLES]
        if unknown or not self.vehicles:
            raise ValueError(f'vehicles must be among {list(VEHICLES)}, '
                             f'not {list(self.vehicles)}')
        if self.flights < 1 or not self.duration >= 6.0:
            raise ValueError('need at least 1 flight of at least 6 s')


def study_vehicle(name, seed, damage_time):
    """Return the :class:`~..core.model.vehicle_spec.VehicleSpec` of a study vehicle."""
    if name == 'off_nominal':
        return random_vehicle(seed, 0.25)
    if name == 'damaged':
        return vehicle_from_mapping({
            'name': 'damaged_elevon_severe', 'model': 'full',
            'schedule': [{'time': damage_time, 'component': c, 'scale': DAMAGE_SCALE}
                         for c in ('Cl_delta_a', 'Cn_delta_a')]}, 'control study')
    return nominal_vehicle('full')


def execute_flight(task):
    """Fly one task's vehicle, wind and seed with each controller; return its figures."""
    damage = 0.5 * task['duration']
    out = dict(task, damage_time=damage, controllers={})
    for controller in CONTROLLERS:
        config = SimulationConfig(wind=task['wind'], seed=task['seed'],
                                  duration=task['duration'], sensors='realistic',
                                  vehicle=study_vehicle(task['vehicle'], task['seed'], damage))
        run = fly_closed_loop(config, controller)
        figures = run.metrics(damage_time=damage)
        after = run.flight.time >= damage
        states = run.flight.true_states[after]
        for name, column, command in (('alpha', 3, 0), ('bank', 5, 1)):   # nan: lost before
            error = np.degrees(states[:, column]) - run.commands[after, command]
            figures[f'{name}_rms_after_deg'] = float(np.sqrt(np.mean(error ** 2))) \
                if error.size else float('nan')
        figures['decisions'] = [(c.time, c.accepted, c.reason) for c in run.changes]
        out['controllers'][controller] = figures
        if task.get('figure'):
            out.setdefault('history', {})[controller] = _history(run, config)
    return out


def _history(run, config):
    """Return the figure's time histories of one controller's flight (lists, deg)."""
    f, k = run.flight, slice(None, None, _FIGURE_STRIDE)
    i = IDENTIFIABLE_NAMES.index(FIGURE_QUANTITY)
    out = {'time': f.time[k].tolist(), 'alpha': np.degrees(f.true_states[k, 3]).tolist(),
           'bank': np.degrees(f.true_states[k, 5]).tolist(),
           'alpha_command': run.commands[k, 0].tolist(),
           'bank_command': run.commands[k, 1].tolist(),
           'gain_time': [t for t, _ in run.gains],
           'bank_gain': [float(g[1, 2]) for _, g in run.gains]}
    from reentry_id_ros.core.simulation.actual import ActualVehicle
    vehicle = ActualVehicle(config.vehicle, config.start_time)
    out['truth_time'] = f.time[k].tolist()
    out['truth'] = [float(identifiable_from_matrix(vehicle.trim_tangent(t))[i])
                    for t in f.time[k]]
    out['estimates'] = [(end, float(e.identifiable[i]),
                         float(np.sqrt(e.identifiable_covariance[i, i])), ok)
                        for end, e, ok in run.estimates]
    return out


def study_tasks(settings):
    """Return one task per vehicle, wind and flight (seeds from ``settings.seed``)."""
    return [{'vehicle': vehicle, 'wind': wind, 'duration': settings.duration,
             'seed': settings.seed + 1000 * v + 100 * w + f,
             'figure': f == 0 and vehicle == 'damaged' and wind == settings.winds[0]}
            for v, vehicle in enumerate(settings.vehicles)
            for w, wind in enumerate(settings.winds) for f in range(settings.flights)]


def run_control_study(settings, progress=True):
    """Run every flight on the engine; return the results dictionary."""
    from reentry_id_ros.experiment.running import run_study
    return run_study('control', settings, execute_flight, study_tasks(settings),
                     progress=progress)


def markdown_table(results):
    """Return the study's table: per vehicle and wind, each controller's median figures."""
    head = ('| vehicle | wind | controller | bank RMS (after damage time) deg | alpha RMS '
            '(after) deg | peak alpha error deg | peak beta deg | surface rate RMS deg/s | '
            'losses of control | gain changes (kept) | first change after damage s |')
    lines = [head, '|' + ' --- |' * 10]
    for vehicle in results['settings']['vehicles']:
        for wind in results['settings']['winds']:
            flights = [f for f in results['flights']
                       if f['vehicle'] == vehicle and f['wind'] == wind]
            if not flights:
                continue
            for controller in CONTROLLERS:
                rows = [f['controllers'][controller] for f in flights]
                med = {k: float(np.median([r[k] for r in rows])) for k in FIGURES}
                first = [r['first_update_after_damage_s'] for r in rows
                         if np.isfinite(r['first_update_after_damage_s'])]
                lines.append(
                    f'| {vehicle} | {wind} | {controller} | {med["bank_rms_deg"]:.2f} '
                    f'({med["bank_rms_after_deg"]:.2f}) | {med["alpha_rms_deg"]:.2f} '
                    f'({med["alpha_rms_after_deg"]:.2f}) | {med["alpha_peak_deg"]:.2f} | '
                    f'{med["beta_peak_deg"]:.2f} | {med["surface_rate_rms_deg_s"]:.0f} | '
                    f'{sum(r["lost_control"] for r in rows)} of {len(rows)} | '
                    f'{np.median([r["gain_changes"] for r in rows]):.0f} '
                    f'({np.median([r["refused_changes"] for r in rows]):.0f}) | '
                    f'{np.median(first) if first else float("nan"):.2f} |')
    return '\n'.join(lines) + '\n'


def plot_history(results, path):
    """Figure of the first damaged flight: commands and responses, the estimate, the gain."""
    flight = next((f for f in results['flights'] if f.get('history')), None)
    if flight is None:
        return None
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    for controller, style in zip(CONTROLLERS, ('-', '-', ':')):
        h = flight['history'][controller]
        axes[0].plot(h['time'], h['alpha'], style, label=controller)
        axes[1].plot(h['time'], h['bank'], style, label=controller)
        axes[3].step(h['gain_time'] + [h['time'][-1]], h['bank_gain'] + h['bank_gain'][-1:],
                     style, where='post', label=controller)
    h = flight['history']['identified']
    axes[0].plot(h['time'], h['alpha_command'], 'k--', lw=0.8, label='command')
    axes[1].plot(h['time'], h['bank_command'], 'k--', lw=0.8, label='command')
    if h['estimates']:
        end, value, sigma, ok = (np.array(c) for c in zip(*h['estimates']))
        axes[2].errorbar(end, value, yerr=2 * sigma, fmt='o', ms=3, capsize=2,
                         label='fused estimate +/- 2 sigma')
        axes[2].plot(end[~ok.astype(bool)], value[~ok.astype(bool)], 'rx',
                     label='window flagged inadequate')
    axes[2].plot(h['truth_time'], h['truth'], 'k-', lw=0.8, label='actual (trim tangent)')
    for ax, label in zip(axes, ('alpha, deg', 'bank angle, deg',
                                f'{FIGURE_QUANTITY} (C_l,delta_a), 1/deg',
                                'aileron gain on bank, deg/rad')):
        ax.set_ylabel(label)
        ax.axvline(flight['damage_time'], color='grey', lw=0.8)
        ax.legend(fontsize=7, loc='best')
    axes[-1].set_xlabel('time, s (grey: the damage)')
    fig.suptitle(f'closed loop, {flight["vehicle"]} vehicle, {flight["wind"]} winds, seed '
                 f'{flight["seed"]}')
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def plot_closed_loop_bag(bag_path, path, schedule=None):
    """Figure of a recorded closed-loop flight: alpha and bank against their commands, gains.

    ``schedule``: the controller's :class:`~..core.control.tracking.CommandSchedule` (None: the
    default one); the commands are drawn from it and the a-priori trim.  Returns ``path``, or
    None when the bag holds no controller gains.
    """
    from reentry_id_ros.core.control.tracking import CommandSchedule
    from reentry_id_ros.core.simulation.trim import trim
    from reentry_id_ros.io import messages
    from reentry_id_ros.io.bag import read_flight, read_messages
    gains = [(messages.stamp_to_time(msg.header.stamp), dict(zip(msg.name, msg.position)))
             for topic, _, _, msg in read_messages(bag_path)
             if topic == messages.CONTROLLER_GAINS_TOPIC]
    if not gains:
        return None
    flight, _ = read_flight(bag_path)
    schedule = schedule or CommandSchedule()
    commands = np.array([schedule.at(t - flight.time[0]) for t in flight.time])
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    axes[0].plot(flight.time, np.degrees(flight.states[:, 3]), label='measured')
    axes[0].plot(flight.time, np.degrees(trim().state[3]) + commands[:, 0], 'k--', lw=0.8,
                 label='command')
    axes[1].plot(flight.time, np.degrees(flight.states[:, 5]), label='measured')
    axes[1].plot(flight.time, commands[:, 1], 'k--', lw=0.8, label='command')
    axes[2].plot(flight.time, flight.inputs, lw=0.8)
    axes[2].legend(['elevator', 'aileron', 'rudder'], fontsize=7)
    end = float(flight.time[-1])
    for name in ('elevator/angle_of_attack', 'aileron/bank_angle', 'rudder/sideslip_angle'):
        times = [t for t, _ in gains] + [end]
        values = [g[name] / gains[0][1][name] for _, g in gains]
        axes[3].step(times, values + values[-1:], where='post', label=name)
    for ax, label in zip(axes, ('alpha, deg', 'bank angle, deg', 'surfaces, deg',
                                'gain / a-priori design\'s')):
        ax.set_ylabel(label)
    for ax in (axes[0], axes[1], axes[3]):
        ax.legend(fontsize=7)
    axes[-1].set_xlabel('time, s')
    fig.suptitle(f'{Path(bag_path).name}: the closed loop, read back from the bag')
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def write_report(results, out):
    """Write results.json, table.md and history.png into ``out``; return the table."""
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, 'results.json'), 'w') as f:
        json.dump(results, f)
    table = markdown_table(results)
    with open(os.path.join(out, 'table.md'), 'w') as f:
        f.write(f'# Closed-loop study\n\n{results["engine"]}; {results["wall_s"]:.0f} s; '
                f'settings {json.dumps(results["settings"])}\n\n{table}')
    plot_history(results, os.path.join(out, 'history.png'))
    return table


def load_results(out):
    """Return the results.json of a study written into ``out``."""
    with open(os.path.join(out, 'results.json')) as f:
        return json.load(f)
