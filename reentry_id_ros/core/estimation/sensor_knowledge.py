"""What the identifier is told of its sensors: the recording's IMU covariances and a spec.

A real identifier knows its sensors from two places only (never from a simulator's settings):

* the covariance fields of the IMU messages (``sensor_msgs/Imu``: a driver fills in its
  datasheet's noise; all zeros means "unknown", ROS REP 145 / the message's definition);
* an air-data (and IMU) spec: a sensor spec file or a named level
  (:func:`~..model.sensors.sensor_model`), as ``reentry-id identify --sensor-spec`` and the
  identifier's ``sensor_spec`` parameter.

:func:`sensor_knowledge` combines them into a :class:`SensorKnowledge`; where the spec's IMU
noise and the recording's covariances disagree, the larger is used and a warning says so.
Equation error then checks every stated level against the data itself
(:mod:`.equation_error`, "Noise").
"""
from dataclasses import dataclass, field, replace

import numpy as np

from ..model.telemetry import N_IMU_CHANNELS, N_STATES, STATE_NAMES
from .reconstruction import (air_data_delay, aligned, delay_scores, explained_channels,
                             MAX_AIR_DATA_DELAY, plausible_delays, window_ratios)

_DEG = np.pi / 180.0
#: 1-sigma of constant biases considered when less is stated: flush-air-data class angles
#: (0.1 deg), a tactical-grade accelerometer (1 mg) (docs/sensors.md).  A spec that states no
#: bias is not taken as a promise of none: a recording's covariances say nothing of biases.
DEFAULT_STATE_BIAS_STD = np.array([0, 0, 0, 0.1 * _DEG, 0.1 * _DEG, 0, 0, 0, 0, 0], dtype=float)
DEFAULT_IMU_BIAS_STD = np.array([0.032, 0.032, 0.032, 0, 0, 0], dtype=float)
#: Relative difference between the spec's IMU noise and the covariances that counts as a
#: contradiction (the covariances travel in m/s^2 and back).
CONTRADICTION_TOLERANCE = 1e-6


@dataclass(frozen=True)
class SensorKnowledge:
    """What the identifier is told of its sensors.

    ``state_noise_std`` (10,): the stated white noise of the air-data channels (0: not stated;
    the data decide); ``imu_noise_std`` (6,): the IMU's (0: unknown, measured from the data);
    ``state_bias_std`` (10,), ``imu_bias_std`` (6,): 1-sigma of a constant bias per channel;
    ``source``: where the levels came from, for the status and the CSV; ``warnings``: the
    contradictions found between the sources; ``air_data_delay`` the air data's lag.
    """

    state_noise_std: np.ndarray
    imu_noise_std: np.ndarray
    state_bias_std: np.ndarray = field(default_factory=DEFAULT_STATE_BIAS_STD.copy)
    imu_bias_std: np.ndarray = field(default_factory=DEFAULT_IMU_BIAS_STD.copy)
    source: str = 'stated'
    warnings: tuple = ()
    #: lag of the air data behind the IMU, samples (None: not known; each window's own data
    #: decide, :func:`~.reconstruction.delay_scores`)
    air_data_delay: int = None
    #: the lags the data do not exclude (:func:`~.reconstruction.plausible_delays`; empty: the
    #: lag is stated), whose moves of the estimate widen its covariance
    air_data_delays: tuple = ()
    #: the air-data channels the kinematics explain over the flight's windows so far
    #: (:func:`~.reconstruction.explained_channels`), the ones reconstructed; None: each window
    #: decides by its own data
    explained_channels: tuple = None

    def __post_init__(self):
        for name, size in (('state_noise_std', N_STATES), ('imu_noise_std', N_IMU_CHANNELS),
                           ('state_bias_std', N_STATES), ('imu_bias_std', N_IMU_CHANNELS)):
            value = np.array(getattr(self, name), dtype=float)
            if value.shape != (size,) or not np.all(np.isfinite(value)) or np.any(value < 0):
                raise ValueError(f'{name} must be {size} finite numbers >= 0, not {value}')
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, 'warnings', tuple(self.warnings))
        object.__setattr__(self, 'air_data_delays', tuple(int(d) for d in self.air_data_delays))
        if self.explained_channels is not None:
            object.__setattr__(self, 'explained_channels',
                               tuple(int(c) for c in self.explained_channels))
        if self.air_data_delay is not None and not 0 <= int(self.air_data_delay) <= 50:
            raise ValueError(f'air_data_delay must be 0..50 samples, not {self.air_data_delay}')

    def biases(self):
        """Return the bias unknowns [(kind, channel, sigma)] with a sigma > 0."""
        return ([('state', int(c), float(self.state_bias_std[c]))
                 for c in np.flatnonzero(self.state_bias_std)]
                + [('imu', int(c), float(self.imu_bias_std[c]))
                   for c in np.flatnonzero(self.imu_bias_std)])


class FlightSensors:
    """What the identifier knows of a flight's sensors, window after window.

    Two properties of the flight, not of a window, are found from the windows seen so far (the
    window itself included), so an identifier online and one replaying the recording decide
    alike at every window: the air data's lag behind the IMU, from the mean
    :func:`~.reconstruction.delay_scores` (unless the sensors state it), and which air-data
    channels the kinematics explain (:func:`~.reconstruction.explained_channels`, from each
    window's most likely Q / R at that lag): the wind of a flight decides that, and one window
    is too short to tell.
    """

    def __init__(self, sensors):
        self.sensors = sensors
        self.reset()

    def reset(self):
        """Forget the windows seen (a new flight)."""
        self._scores = []
        self._ratios = []

    def for_window(self, states, inputs, imu, dt):
        """Return the :class:`SensorKnowledge` for this window (its data counted first)."""
        usable = len(states) > 2 * MAX_AIR_DATA_DELAY and np.all(np.isfinite(imu)) \
            and np.all(np.isfinite(states))
        known, notes = self.sensors, []
        if known.air_data_delay is None:
            if usable:
                self._scores.append(delay_scores(states, inputs, imu))
            if self._scores:
                delay = air_data_delay(np.mean(self._scores, axis=0))
                lags = plausible_delays(self._scores, delay)
                known = replace(known, air_data_delay=delay, air_data_delays=lags)
                notes.append(f'air-data lag {delay} samples (the data leave '
                             f'{lags[0]}-{lags[-1]}) from the data ({len(self._scores)} '
                             f'windows)')
        if usable and known.air_data_delay is not None:
            aligned_states, _, aligned_imu = aligned(states, inputs, imu, known.air_data_delay)
            self._ratios.append(window_ratios(aligned_states, aligned_imu, dt))
        if self._ratios:
            explained = explained_channels(self._ratios)
            known = replace(known, explained_channels=explained)
            names = ', '.join(STATE_NAMES[c] for c in explained) or 'none'
            notes.append(f'reconstructed from the IMU: {names} ({len(self._ratios)} windows)')
        if not notes:
            return known
        return replace(known, source='; '.join([known.source] + notes))


def _bias_std(fixed, drawn, default):
    """Return the 1-sigma of a bias per channel: a fixed bias counts as its size."""
    return np.maximum(np.hypot(np.asarray(fixed, float), np.asarray(drawn, float)), default)


def sensor_knowledge(imu_noise_std=None, spec=None, spec_name=None):
    """Return the :class:`SensorKnowledge` of a recording's IMU covariances and a spec.

    ``imu_noise_std`` (6,) or None: the noise the IMU messages state
    (:func:`~...io.messages.read_imu_noise_std`; zeros or None: unknown); ``spec`` a
    :class:`~..model.sensors.SensorModel` or None (the air data's noise is then the data's).
    The biases considered are the spec's (fixed bias or its 1-sigma), never less than the
    defaults (:data:`DEFAULT_STATE_BIAS_STD`, :data:`DEFAULT_IMU_BIAS_STD`).
    """
    recorded = np.zeros(N_IMU_CHANNELS) if imu_noise_std is None \
        else np.asarray(imu_noise_std, dtype=float)
    if recorded.shape != (N_IMU_CHANNELS,) or not np.all(np.isfinite(recorded)):
        raise ValueError(f'the IMU noise must be {N_IMU_CHANNELS} finite numbers, not '
                         f'{recorded}')
    recorded = np.maximum(recorded, 0.0)
    imu_source = 'IMU covariances' if np.any(recorded > 0) else 'IMU noise from the data'
    warnings = []
    if spec is None:
        return SensorKnowledge(np.zeros(N_STATES), recorded,
                               source=f'air data from the data; {imu_source}')
    name = spec_name or spec.name
    imu = recorded
    stated = np.asarray(spec.imu_noise_std, dtype=float)
    if np.any(stated > 0):
        if np.any(recorded > 0):
            differs = np.abs(stated - recorded) > CONTRADICTION_TOLERANCE * np.maximum(
                stated, recorded)
            if np.any(differs):
                warnings.append(f'the sensor spec {name} states IMU noise {stated.tolist()}, '
                                f'the IMU covariances {recorded.tolist()}: the larger used')
            imu = np.maximum(stated, recorded)
        else:
            imu, imu_source = stated, f'IMU noise from {name}'
    state_bias = _bias_std(spec.state_bias, spec.state_bias_std, DEFAULT_STATE_BIAS_STD)
    imu_bias = _bias_std(spec.imu_bias, spec.imu_bias_std, DEFAULT_IMU_BIAS_STD)
    # the air data's lag behind the IMU: alpha's, less the IMU's own
    delay = int(spec.state_delay[3]) - int(np.min(spec.imu_delay))
    return SensorKnowledge(spec.state_noise_std, imu, state_bias, imu_bias,
                           source=f'air data from {name}; {imu_source}', warnings=warnings,
                           air_data_delay=max(delay, 0))
