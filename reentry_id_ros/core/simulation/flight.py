"""The "actual system": a trimmed, stability-augmented Winged-Cone flight in winds, with 3-2-1-1s.

Each 0.03 s step (Step 1 of the paper: step size = sampling period):

1. the recorded sample at t_k is the state x_k (plus optional measurement noise) and the total
   surface deflection u_k = trim + stability augmentation(x_k) + 3-2-1-1 excitation(t_k), clipped
   to the surface limits -- the inputs actually applied;
2. the wind field gives V_W(t_k) and the wind rate held over the step (eqs. (5)-(7), (6));
3. RK4 advances eq. (8) with u_k and the wind held over [t_k, t_k+1).

The IMU sample at t_k (:func:`~.sensors.imu_sample`) is the specific force and the body rates at
x_k, u_k, on the same stamp as the state; the sensors (``sensors``: a level, a spec file or a
:class:`~.sensors.SensorModel`) add their errors to both (:class:`~.sensors.SensorReadout`).
The vehicle (``vehicle``: a :class:`~..model.vehicle_spec.VehicleSpec` or its file, None for the
database with ``truth_model``) is the :class:`~.actual.ActualVehicle`: its corrections, and the
scheduled changes in force at t_k, hold over the step like the inputs.  The flight keeps the
true states and IMU beside the measured ones (:attr:`~.telemetry.Flight.true_states`).
"""
from dataclasses import dataclass, field, fields
import json

import numpy as np

from ..model.excitation import ExcitationSchedule
from .integration import MODELS, rk4_step
from ..model.sensors import AIR_DATA_NOISE_STD, imu_sample, N_IMU, SensorReadout, sensor_model
from ..model.telemetry import Flight, N_STATES
from ..model.vehicle_spec import load_vehicle, VehicleSpec
from .actual import ActualVehicle
from .trim import design_stability_augmentation
from ..model.wind import WIND_LEVELS, WindField

#: Surface deflection limits, deg (beyond them the Keshmiri fit is extrapolating).
SURFACE_LIMIT = 30.0
#: 1-sigma measurement noise per output when enabled (V ft/s, angles rad, rates rad/s, h ft):
#: the air-data levels of the ``realistic`` sensors.
MEASUREMENT_NOISE_STD = AIR_DATA_NOISE_STD
#: The sensor levels whose name alone is a flight's provenance (as before the spec files).
_NAMED_METADATA_LEVELS = ('ideal', 'realistic')


@dataclass
class SimulationConfig:
    """Everything that defines a simulated flight: same config and seed, same flight.

    ``vehicle``: None or '' (the database, ``truth_model`` 'reduced' by default or 'full'), a
    :class:`~..model.vehicle_spec.VehicleSpec` or the path of its YAML file (loaded here);
    ``truth_model``, when given with a vehicle, must be the vehicle's model.  ``sensors``: a
    level name (``ideal``, ``realistic``, ``flight``), the path of a sensor spec file (loaded
    here into its :class:`~..model.sensors.SensorModel`) or a SensorModel.
    """

    wind: str = 'none'                 # 'none' | 'normal' | 'strong'
    seed: int = 1
    duration: float = 30.0             # s
    dt: float = 0.03                   # s, RK4 step = sampling period
    truth_model: str = None            # 'reduced' (default) | 'full' (Keshmiri); or the vehicle's
    excitation: ExcitationSchedule = field(default_factory=ExcitationSchedule)
    measurement_noise: bool = False    # legacy switch: state noise MEASUREMENT_NOISE_STD
    sensors: object = 'ideal'          # level name | spec file | SensorModel (core/sensors.py)
    start_time: float = 0.0            # s, simulation time of the first sample
    vehicle: object = None             # None | VehicleSpec | vehicle file (docs/vehicles.md)

    def __post_init__(self):
        if self.wind not in WIND_LEVELS:
            raise ValueError(f"wind must be one of {sorted(WIND_LEVELS)}, not '{self.wind}'")
        if isinstance(self.vehicle, str):   # a node's parameter: '' for none
            self.vehicle = load_vehicle(self.vehicle) if self.vehicle else None
        if self.vehicle is not None and not isinstance(self.vehicle, VehicleSpec):
            raise ValueError(f'vehicle must be a VehicleSpec or a file, not {self.vehicle!r}')
        if self.vehicle is None:
            self.truth_model = 'reduced' if self.truth_model is None else self.truth_model
        elif self.truth_model not in (None, self.vehicle.model):
            raise ValueError(f"truth_model '{self.truth_model}' disagrees with vehicle "
                             f"'{self.vehicle.name}' (model '{self.vehicle.model}')")
        else:
            self.truth_model = self.vehicle.model
        if self.truth_model not in MODELS:
            raise ValueError(f"truth_model must be one of {sorted(MODELS)}, "
                             f"not '{self.truth_model}'")
        model = sensor_model(self.sensors)  # validates the level or loads the file
        if isinstance(self.sensors, str) and self.sensors not in ('ideal', 'realistic', 'flight'):
            self.sensors = model
        if self.measurement_noise and self.sensors_name != 'ideal':
            raise ValueError('measurement_noise adds state noise on top of ideal sensors; with '
                             f"sensors='{self.sensors_name}' the sensor level sets the noise")
        if not self.dt > 0:
            raise ValueError(f'dt must be positive, not {self.dt}')
        if not self.duration > 0:
            raise ValueError(f'duration must be positive, not {self.duration}')

    @property
    def sensor_model(self):
        """Return the :class:`~..model.sensors.SensorModel` of :attr:`sensors`."""
        return sensor_model(self.sensors)

    @property
    def sensors_name(self):
        """Return the name of the sensors (the level's, or the spec's own ``name``)."""
        return self.sensors if isinstance(self.sensors, str) else self.sensors.name

    @property
    def n_samples(self):
        """Return the number of samples of the flight, the first at ``start_time``."""
        return int(round(self.duration / self.dt)) + 1

    def metadata(self):
        """Return the string metadata to store with a recorded flight (provenance).

        As before the worlds for the database vehicle and the ``ideal`` and ``realistic``
        levels; another vehicle adds ``vehicle`` (its name) and ``vehicle_spec`` (JSON), other
        sensors give ``sensor_spec`` (JSON) instead of ``sensors``, so no identifier that
        reads a level from ``sensors`` learns them from the recording.
        """
        d = {f.name: getattr(self, f.name) for f in fields(self)
             if f.name not in ('vehicle', 'sensors')}
        d['excitation'] = repr(self.excitation)
        out = {k: str(v) for k, v in d.items()}
        name = self.sensors_name
        if isinstance(self.sensors, str) and name in _NAMED_METADATA_LEVELS:
            out['sensors'] = name
        else:
            out['sensor_spec'] = self.sensor_model.to_json()
        if self.vehicle is not None:
            out['vehicle'] = self.vehicle.name
            out['vehicle_spec'] = self.vehicle.to_json()
        order = [f.name for f in fields(self)]
        return dict(sorted(out.items(), key=lambda kv: order.index(kv[0]) if kv[0] in order
                           else len(order)))


class FlightSimulator:
    """Steps the actual system one sample at a time (used by the simulator node and the CLI).

    :attr:`vehicle` the :class:`~.actual.ActualVehicle` (its trim, corrections and K in force
    at each time), :attr:`sensors` the :class:`~..model.sensors.SensorModel` (its white noise is
    what an IMU message states as covariance), :attr:`readout` the flight's
    :class:`~..model.sensors.SensorReadout` (its per-flight draws), :attr:`last_imu` the
    measured IMU sample of the last step and :attr:`last_true_imu` the true one.
    """

    def __init__(self, config=None):
        self.config = config or SimulationConfig()
        cfg = self.config
        self.vehicle = ActualVehicle(cfg.vehicle, cfg.start_time, cfg.truth_model)
        self.trim_point = self.vehicle.trim_point
        self.truth_parameters = self.vehicle.truth_parameters
        self.fixed_matrix = self.vehicle.fixed_matrix
        self._matrix = self.vehicle.matrix(cfg.start_time)
        self.augmentation = design_stability_augmentation(
            self.trim_point, cfg.dt, self.vehicle.corrections(cfg.start_time))
        streams = np.random.SeedSequence(cfg.seed).spawn(5)
        self._wind = WindField(cfg.wind, int(streams[0].generate_state(1)[0]),
                               dt=cfg.dt, airspeed=self.trim_point.state[0])
        self._noise_rng = np.random.default_rng(streams[1])
        self.sensors = cfg.sensor_model
        self.readout = SensorReadout(self.sensors, cfg.dt, np.random.default_rng(streams[3]),
                                     np.random.default_rng(streams[2]),
                                     np.random.default_rng(streams[4]))
        self.last_imu = None
        self.last_true_imu = None
        self.last_true_state = None
        self.state = self.trim_point.state.copy()
        self.index = 0

    @property
    def time(self):
        """Return the simulation time of the next sample, s."""
        return self.config.start_time + self.index * self.config.dt

    @property
    def finished(self):
        """Tell whether all samples of the configured duration have been produced."""
        return self.index >= self.config.n_samples

    def step(self, command=None):
        """Produce the sample at :attr:`time` and advance: returns (t, x, u, wind (6,)).

        ``command`` (3,) deg: an external controller's deflections for this sample, in place of
        the stability augmentation's (None: the augmentation flies); the excitation is added
        to either.  The measured IMU sample on the same stamp is left in :attr:`last_imu`
        (6,), the true state and IMU in :attr:`last_true_state`, :attr:`last_true_imu`.
        """
        cfg = self.config
        t = self.time
        x = self.state
        base = self.augmentation.command(x) if command is None else np.asarray(command, float)
        u = base + cfg.excitation.deflection(t - cfg.start_time)
        u = np.clip(u, -SURFACE_LIMIT, SURFACE_LIMIT)
        wind, wind_rate = self._wind.step(t - cfg.start_time, x[0])
        corrections = self.vehicle.corrections(t)
        matrix = self.vehicle.matrix(t)
        measured = x.copy()
        if cfg.measurement_noise:
            measured += self._noise_rng.normal(0.0, MEASUREMENT_NOISE_STD)
        imu = imu_sample(cfg.truth_model, matrix, x, u, corrections)
        self.last_true_state, self.last_true_imu = x.copy(), imu.copy()
        if not self.sensors.noise_free:
            measured, imu = self.readout.measure(measured, imu)
        self.last_imu = imu
        wind_input = np.array([wind_rate[0], wind_rate[1], wind_rate[2], wind[2]])
        self.state = rk4_step(cfg.truth_model, matrix, x, u, wind_input, cfg.dt, corrections)
        self.index += 1
        return t, measured, u, np.concatenate([wind, wind_rate])


def simulate_flight(config=None):
    """Simulate a whole flight and return it as a :class:`~.telemetry.Flight`.

    Beside the measured states and IMU it keeps the true ones (``true_states``,
    ``true_imu``) and the IMU noise the sensors state (``imu_noise_std``, the covariances of
    the IMU messages).
    """
    return simulate_world(config)[0]


def simulate_world(config=None):
    """Simulate a whole flight; return ``(flight, simulator)``, the simulator after the flight.

    ``simulator.vehicle`` is the :class:`~.actual.ActualVehicle` flown (for the window truths,
    :func:`~.truth.window_truths`), ``simulator.readout`` the sensors' per-flight draws.
    """
    sim = FlightSimulator(config)
    n = sim.config.n_samples
    time = np.empty(n)
    states = np.empty((n, N_STATES))
    inputs = np.empty((n, 3))
    wind = np.empty((n, 6))
    imu = np.empty((n, N_IMU))
    true_states = np.empty((n, N_STATES))
    true_imu = np.empty((n, N_IMU))
    for k in range(n):
        time[k], states[k], inputs[k], wind[k] = sim.step()
        imu[k] = sim.last_imu
        true_states[k], true_imu[k] = sim.last_true_state, sim.last_true_imu
    metadata = sim.config.metadata()
    if not sim.sensors.white_only:
        metadata['sensor_draws'] = json.dumps(sim.readout.draws(), sort_keys=True)
    return Flight(time, states, inputs, wind, sim.truth_parameters.copy(), metadata=metadata,
                  imu=imu, true_states=true_states, true_imu=true_imu,
                  imu_noise_std=sim.sensors.imu_noise_std.copy()), sim
