"""A closed-loop flight in one process: the simulator, a tracking controller, identification.

The same loop the nodes close over DDS (docs/control.md): the simulator publishes sample k (the
measured state), the controller answers it with its deflections, and the simulator applies them
at sample k + 1, one sample late as a flight computer is (the excitation added); sample 0 is
flown by the simulator's own augmentation, as before any command has come.  The controllers
(:data:`CONTROLLERS`):

* ``fixed`` -- designed once on the a-priori model (the Keshmiri fit) at its trim;
* ``identified`` -- starts as ``fixed``; each window is identified as the identifier node does
  (the default pipeline, fused over the windows) and the fused estimate, with the window's
  adequacy, is offered to :class:`~.tracking.TrackingController`;
* ``oracle`` -- designed on the actual vehicle at its trim, again at each scheduled change.

A flight whose alpha error passes :data:`LOSS_ALPHA_DEG`, whose sideslip passes
:data:`LOSS_BETA_DEG` or whose state is not finite is a loss of control: it ends there.
"""
from dataclasses import dataclass, field

import numpy as np

from ..estimation.a_priori import preset_model
from ..estimation.identification import EstimateFusion, identify_window
from ..estimation.sensor_knowledge import FlightSensors, sensor_knowledge
from ..model.parameters import IDENTIFIABLE_NAMES, PARAMETER_NAMES, SUM_NAMES
from ..model.telemetry import Flight
from ..simulation.flight import FlightSimulator
from ..simulation.trim import trim
from ..simulation.truth import operating_point
from ..windowing import DEFAULT_WINDOW_LENGTH, sample_spacing, window_seed
from .tracking import CommandSchedule, GainChange, TrackingController, vehicle_design

CONTROLLERS = ('fixed', 'identified', 'oracle')
#: Loss of control: |alpha - alpha command| above this, deg.
LOSS_ALPHA_DEG = 10.0
#: Loss of control: |beta| above this, deg.
LOSS_BETA_DEG = 5.0
_DEG = np.pi / 180.0


@dataclass
class ClosedLoopFlight:
    """One closed-loop flight: the telemetry, the commands, the controller's decisions."""

    controller: str
    flight: Flight
    commands: np.ndarray            # (n, 2): alpha (absolute) and bank commanded, deg
    changes: list = field(default_factory=list)     # GainChange, in order
    estimates: list = field(default_factory=list)   # (window_end, fused WindowEstimate, adequate)
    lost_at: float = None           # s, simulation time of the loss of control (None: none)
    gains: list = field(default_factory=list)       # (time, gain) whenever it changed

    def metrics(self, damage_time=None):
        """Return the tracking figures of the flight (deg, deg/s, s) as a dict.

        ``damage_time``: the simulation time of a scheduled change, for the time from it to the
        first accepted gain change after it.
        """
        states = self.flight.true_states
        alpha_error = states[:, 3] / _DEG - self.commands[:, 0]
        bank_error = states[:, 5] / _DEG - self.commands[:, 1]
        rates = np.diff(self.flight.inputs, axis=0) / np.diff(self.flight.time)[:, None]
        out = {'alpha_rms_deg': float(np.sqrt(np.mean(alpha_error ** 2))),
               'bank_rms_deg': float(np.sqrt(np.mean(bank_error ** 2))),
               'alpha_peak_deg': float(np.max(np.abs(alpha_error))),
               'beta_peak_deg': float(np.max(np.abs(states[:, 4]))) / _DEG,
               'surface_rate_rms_deg_s': float(np.sqrt(np.mean(rates ** 2))),
               'lost_control': self.lost_at is not None,
               'gain_changes': sum(c.accepted for c in self.changes),
               'refused_changes': sum(not c.accepted for c in self.changes)}
        first = [c.time for c in self.changes if c.accepted and damage_time is not None
                 and c.time >= damage_time]
        out['first_update_after_damage_s'] = first[0] - damage_time if first else float('nan')
        return out


def estimate_by_name(estimate):
    """Return (values, std) by name of a fused WindowEstimate (as the estimate topics carry)."""
    values = dict(zip(PARAMETER_NAMES, estimate.parameters))
    std = dict(zip(PARAMETER_NAMES, estimate.standard_errors))
    q = estimate.identifiable
    for i, name in enumerate(IDENTIFIABLE_NAMES):
        if name in SUM_NAMES:
            values[name] = float(q[i])
    std.update(zip(SUM_NAMES, estimate.sum_standard_errors))
    return values, std


def a_priori_controller(dt, schedule=None, start_time=0.0, **options):
    """Return the :class:`~.tracking.TrackingController` designed on the a-priori model."""
    point = trim()
    parameters, fixed = preset_model()
    return TrackingController(vehicle_design(point, dt), point, dt,
                              schedule or CommandSchedule(), fixed_matrix=fixed,
                              a_priori=parameters, start_time=start_time, **options)


def _oracle_design(vehicle, t, dt):
    return vehicle_design(vehicle.trim_point, dt, vehicle.corrections(t), vehicle.model,
                          vehicle.matrix(t))


class _Identification:
    """The identifier node's work in this process: windows, sensors, estimates, fusion."""

    def __init__(self, imu_noise_std, seed, algorithm, length=DEFAULT_WINDOW_LENGTH):
        self.length, self.seed, self.algorithm = length, seed, algorithm
        self.sensors = FlightSensors(sensor_knowledge(imu_noise_std))
        self.fusion = EstimateFusion()
        self.failed = 0         # windows not identified (the node logs and counts them too)

    def window(self, index, times, states, inputs, imu):
        """Identify and fuse one window; return (fused WindowEstimate or None, adequate).

        A window that cannot be identified (ValueError) is counted and gives no estimate: the
        controller keeps its gains.
        """
        sensors = self.sensors.for_window(states, inputs, imu, sample_spacing(times))
        try:
            estimate = identify_window(times, states, inputs, algorithm=self.algorithm,
                                       seed=window_seed(self.seed, times[0]), index=index,
                                       imu=imu, sensors=sensors)
        except ValueError:
            self.failed += 1
            return None, False
        fused = self.fusion.update(estimate, times, states, inputs)
        return fused, bool(estimate.info.get('adequate', True))


def fly_closed_loop(config, controller='identified', schedule=None, algorithm='pipeline',
                    imu_noise_std=None, imu_received=None, **options):
    """Fly ``config`` (a :class:`~..simulation.flight.SimulationConfig`) with ``controller``.

    ``imu_noise_std`` (6,): the IMU noise the identification is told (None: what the sensors
    state; an IMU message's covariances carry it rounded through m/s^2, so the identifier node
    is told that, :func:`~...io.messages.read_imu_noise_std`); ``imu_received``: a function of
    an IMU sample (6,) giving what the identification receives (None: the sample itself; over
    DDS the specific force goes through m/s^2 and back, :func:`~...io.messages.read_imu`, the
    last bit of the identifier node's IMU).  ``options`` go to
    :class:`~.tracking.TrackingController` (``update_delay``, ``max_change``).  Returns a
    :class:`ClosedLoopFlight`.
    """
    if controller not in CONTROLLERS:
        raise ValueError(f'controller must be one of {", ".join(CONTROLLERS)}, '
                         f'not {controller!r}')
    sim = FlightSimulator(config)
    cfg = sim.config
    schedule = schedule or CommandSchedule()
    law = a_priori_controller(cfg.dt, schedule, cfg.start_time, **options)
    segment = sim.vehicle.segment(cfg.start_time)
    if controller == 'oracle':
        law = TrackingController(_oracle_design(sim.vehicle, cfg.start_time, cfg.dt),
                                 sim.vehicle.trim_point, cfg.dt, schedule,
                                 start_time=cfg.start_time)
    stated = sim.sensors.imu_noise_std if imu_noise_std is None else imu_noise_std
    identification = _Identification(stated, cfg.seed, algorithm) \
        if controller == 'identified' else None
    n = cfg.n_samples
    rows = {k: [] for k in ('time', 'states', 'inputs', 'wind', 'imu', 'true_states',
                            'true_imu', 'commands')}
    result = ClosedLoopFlight(controller, None, None, gains=[(cfg.start_time, law.gain.copy())])
    command = None
    for k in range(n):
        t, measured, u, wind = sim.step(command)
        imu = sim.last_imu if imu_received is None else imu_received(sim.last_imu)
        for key, value in (('time', t), ('states', measured), ('inputs', u), ('wind', wind),
                           ('imu', imu), ('true_states', sim.last_true_state),
                           ('true_imu', sim.last_true_imu)):
            rows[key].append(value)
        alpha_offset, bank = schedule.at(t - cfg.start_time)
        rows['commands'].append((law.point.state[3] / _DEG + alpha_offset, bank))
        if controller == 'oracle' and sim.vehicle.segment(t) != segment:
            segment = sim.vehicle.segment(t)
            law.gain = _oracle_design(sim.vehicle, t, cfg.dt).gain
            law.changes.append(GainChange(t, float('nan'), True, 'the actual vehicle changed',
                                          law.gain.copy()))
            result.gains.append((t, law.gain.copy()))
        decided = len(law.changes)
        command = law.command(t, measured)
        if any(c.accepted for c in law.changes[decided:]):
            result.gains.append((t, law.gain.copy()))
        if identification is not None and (k + 1) % identification.length == 0:
            w = slice(k + 1 - identification.length, k + 1)
            fused, adequate = identification.window(
                (k + 1) // identification.length - 1, np.array(rows['time'][w]),
                np.array(rows['states'][w]), np.array(rows['inputs'][w]),
                np.array(rows['imu'][w]))
            if fused is not None:
                result.estimates.append((t, fused, adequate))
                law.offer(t, *estimate_by_name(fused), adequate,
                          operating_point(rows['states'][w], rows['inputs'][w]))
        if _lost(sim.last_true_state, rows['commands'][-1]):
            result.lost_at = t
            break
    arrays = {k: np.array(v) for k, v in rows.items()}
    result.flight = Flight(arrays['time'], arrays['states'], arrays['inputs'], arrays['wind'],
                           sim.truth_parameters.copy(), metadata=cfg.metadata(),
                           imu=arrays['imu'], true_states=arrays['true_states'],
                           true_imu=arrays['true_imu'],
                           imu_noise_std=sim.sensors.imu_noise_std.copy())
    result.commands = arrays['commands']
    result.changes = list(law.changes)
    return result


def _lost(state, commands):
    if not np.all(np.isfinite(state)):
        return True
    return (abs(state[3] / _DEG - commands[0]) > LOSS_ALPHA_DEG
            or abs(state[4] / _DEG) > LOSS_BETA_DEG)
