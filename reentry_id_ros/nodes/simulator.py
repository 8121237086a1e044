"""The simulator node: the paper's "actual system" flying in winds, published over DDS.

Steps :class:`~reentry_id_ros.core.simulation.flight.FlightSimulator` (the trimmed,
stability-augmented Winged-Cone, eq. (8), in the wind of eqs. (5)-(7) with repeated 3-2-1-1
inputs, eq. (9)) and publishes, each 0.03 s step, /clock, /reentry/imu (``sensor_msgs/Imu``, the
``sensors`` level's noise and covariances), /reentry/states, /reentry/controls and /reentry/wind
stamped with simulation time, after /reentry/truth_parameters once (latched). A timer (steady
clock) does the publishing; the node exits when the flight is over, its health on /diagnostics.

Pacing: ``rate`` is the real-time factor (1.0 real time, 10.0 ten times faster; sample k at
wall time t0 + k dt / rate, late samples caught up at once); 0 runs as fast as the subscribers
take the samples. Flow control (:class:`~reentry_id_ros.nodes.pacing.FlowControl`): after
every ``flow_batch`` steps the node holds until every matched reliable subscriber has
acknowledged the batch, at most ``ack_timeout`` s at rate 0; at a real-time factor at most
0.1 s, and a subscriber that does not acknowledge within that leaves the flow control at once
(counted, logged once, WARN on /diagnostics). The first sample is a handshake: it waits the
whole ``ack_timeout`` for every subscriber's acknowledgement, so that each subscriber's side of
the discovery is complete before the flight goes on. A publisher thus keeps far fewer
unacknowledged samples than the contract's keep-last depth of 1000, which also serves the
samples published before a late subscriber's side of the discovery completed (transient local,
docs/topics.md).

External control (``control`` external, :class:`ExternalControl`): a controller node's
deflections on /reentry/surface_commands fly the vehicle, each answering a sample and applied at
the next one, in lockstep (docs/control.md).
"""
import json
import time
from pathlib import Path

import numpy as np
from rclpy.task import Future

from reentry_id_ros.io import messages
from reentry_id_ros.core.model.excitation import ExcitationSchedule, MAX_AMPLITUDE_DEG
from reentry_id_ros.core.simulation.integration import MODELS
from reentry_id_ros.core.simulation.flight import FlightSimulator, SimulationConfig
from reentry_id_ros.core.model.wind import WIND_LEVELS
from reentry_id_ros.core.model.telemetry import INPUT_NAMES
from reentry_id_ros.core.simulation.flight import SURFACE_LIMIT
from reentry_id_ros.nodes.common import (Diagnostics, EXIT_FAILURE, EXIT_OK,
                                         LAST_STATUS_DELIVERY_S, level_of, node_process,
                                         ParameterSpec, ReentryNode, RejectionLog, StartupError,
                                         steady_clock, watch_teardown)
from reentry_id_ros.nodes.pacing import FlowControl, SubscriberWait

NODE_NAME = 'simulator'


def _amplitudes_check(values):
    if len(values) != 3:
        return f'needs 3 values (elevator, aileron, rudder), got {len(values)}'
    bad = [a for a in values if not abs(a) <= MAX_AMPLITUDE_DEG]
    if bad:
        return f'{bad} deg outside the eq. (9) limit of +/-{MAX_AMPLITUDE_DEG:g} deg'
    return None


SPECS = (
    ParameterSpec('wind', 'normal', 'Wind level: none; normal (150 m/s gust, 100 m/s shear, '
                  '20 dB turbulence); strong (240 m/s, 160 m/s, 40 dB).',
                  choices=tuple(WIND_LEVELS), read_only=True),
    ParameterSpec('seed', 1, 'Seed of every random draw (wind, noise): same seed, same flight.',
                  low=0, high=2 ** 31 - 1, read_only=True),
    ParameterSpec('duration', 30.0, 'Flight time, s (samples = duration / dt + 1).',
                  low=0.001, high=86400.0, read_only=True),
    ParameterSpec('dt', 0.03, 'RK4 step = sampling period, s (paper: 0.03).',
                  low=0.001, high=1.0, read_only=True),
    ParameterSpec('truth_model', 'reduced', 'Actual system: reduced (structure of the preset '
                  'model) or full (Keshmiri fifth-order fit: model-structure error).',
                  choices=tuple(MODELS), read_only=True),
    ParameterSpec('excitation_enabled', True, 'Apply the 3-2-1-1 inputs of eq. (9).',
                  read_only=True),
    ParameterSpec('excitation_amplitudes', [1.0, 1.0, 1.0],
                  '3-2-1-1 amplitudes (elevator, aileron, rudder), deg, each within +/-10.',
                  read_only=True, check=_amplitudes_check),
    ParameterSpec('excitation_pulse_width', 0.15, '3-2-1-1 unit pulse width T, s; the '
                  'sequence (7 T) must fit in one 1.5 s window.',
                  low=0.001, high=1.5 / 7, read_only=True),
    ParameterSpec('sensors', 'realistic', 'Sensor level of the states and /reentry/imu: '
                  'realistic (air-data, accelerometer and gyro noise, docs/sensors.md), flight '
                  "(flush-air-data class angles) or ideal (the paper's noise-free states).",
                  choices=('realistic', 'flight', 'ideal'), read_only=True),
    ParameterSpec('vehicle', '', 'Vehicle file (docs/vehicles.md: the actual aerodynamics, '
                  'corrections, scheduled changes); empty: the database with truth_model.',
                  read_only=True),
    ParameterSpec('control', 'internal', 'Who flies the vehicle: internal (the stability '
                  'augmentation) or external (the deflections on /reentry/surface_commands, '
                  'each answering a sample and applied at the next one, in lockstep).',
                  choices=('internal', 'external'), read_only=True),
    ParameterSpec('command_timeout', 1.0, 'External control: longest wait for the command '
                  'answering a sample, s; past it the last good command is held (counted).',
                  low=0.001, high=600.0),
    ParameterSpec('fallback_after', 10, 'External control: consecutive samples without a '
                  'good command after which the internal augmentation takes over for the rest '
                  'of the flight.', low=1, high=100000, read_only=True),
    ParameterSpec('measurement_noise', False, 'With sensors ideal: add the air-data noise to '
                  'the states only (legacy).', read_only=True),
    ParameterSpec('rate', 1.0, 'Real-time factor: 1.0 real time, 10.0 ten times faster, 0 as '
                  'fast as the subscribers acknowledge (see flow_batch).', low=0.0, high=1000.0),
    ParameterSpec('flow_batch', 50, 'Steps between waits for every subscriber to acknowledge '
                  'what was published (0: never wait).', low=0, high=1000),
    ParameterSpec('ack_timeout', 5.0, 'Longest wait for acknowledgements, s (at rate > 0 a '
                  'batch waits 0.1 s at most: a subscriber that does not answer by then leaves '
                  'the flow control).', low=0.01, high=600.0),
    ParameterSpec('wait_for_subscribers', 0, 'Start only when /reentry/states and '
                  '/reentry/controls each have this many subscribers (with control external, '
                  '/reentry/states one more: the controller).',
                  low=0, high=100, read_only=True),
    ParameterSpec('wait_for_wind_subscribers', 0, 'Start only when /reentry/wind has this '
                  'many subscribers.', low=0, high=100, read_only=True),
    ParameterSpec('wait_for_imu_subscribers', 0, 'Start only when /reentry/imu has this many '
                  'subscribers (an identifier running a method that needs the IMU must have '
                  'it from the first sample).', low=0, high=100, read_only=True),
    ParameterSpec('wait_timeout', 30.0, 'Give up (exit status 1) when the subscribers are not '
                  'there after this many s; 0 waits for ever.', low=0.0, high=86400.0,
                  read_only=True),
    ParameterSpec('start_delay', 0.0, 'Pause after the subscribers are there, before the '
                  'first sample, s.', low=0.0, high=3600.0, read_only=True),
    ParameterSpec('publish_wind', True, 'Publish the wind truth on /reentry/wind.',
                  read_only=True),
    ParameterSpec('publish_clock', True, 'Publish simulation time on /clock.', read_only=True),
    ParameterSpec('counts_file', '', 'At the end, write {topic: messages published} as JSON to '
                  'this file (empty: none); the demo compares it with the bag.', read_only=True),
)


#: Period of the timer while waiting for subscribers and at rate 0, s.
WAIT_PERIOD_S = 0.05
PACE_PERIOD_S = 0.001
#: At a real-time factor the timer fires at least this often, s (catching up late samples).
REAL_TIME_PERIOD_S = 0.005
#: Most samples one timer callback publishes (the executor stays responsive).
SAMPLES_PER_TICK = 50


class ExternalControl:
    """The simulator's side of external control: the command answering each sample.

    After sample k is published, :meth:`next_command` says whether sample k + 1 may be flown
    and with which deflections: the command stamped t_k once it came (applied), or, past
    ``command_timeout`` s of wall time (the first sample: ``ack_timeout``, the handshake), the
    last good one held (counted; None: the augmentation flies).  After ``fallback_after``
    samples in a row without a good command the internal augmentation takes over for the
    rest of the flight (:attr:`fallback_at`, logged, WARN).  A command that is malformed,
    non-finite or beyond the surface limits is rejected (counted by kind) and never applied;
    one for a sample already passed is counted as stale.
    """

    def __init__(self, node):
        self._node = node
        self.fallback_after = node.params['fallback_after']
        self.rejections = RejectionLog(node.get_logger())
        self.applied = self.held = self.stale = self.missed_in_row = 0
        self.fallback_at = None
        self.last = None
        self._awaited = self._answer = None
        self._since = 0.0
        self._first = True
        self.subscription = node.create_subscription(
            messages.TOPIC_CLASSES[messages.SURFACE_COMMANDS_TOPIC],
            messages.SURFACE_COMMANDS_TOPIC, self._on_command,
            messages.qos_profile(messages.SURFACE_COMMANDS_TOPIC))

    def connected(self):
        """Tell whether a controller publishes commands (its side of the discovery done)."""
        return self.subscription.get_publisher_count() > 0

    def _on_command(self, msg):
        try:
            u = messages.read_named_vector(msg, INPUT_NAMES)
        except messages.MessageError as exc:
            self.rejections.add(exc.kind, f'rejected a surface command: {exc}')
            return
        if np.any(np.abs(u) > SURFACE_LIMIT):
            self.rejections.add('out_of_range', f'rejected a surface command {u.tolist()} '
                                f'deg: beyond the +/-{SURFACE_LIMIT:g} deg limits')
            return
        if self._awaited is not None and messages.stamp_to_ns(msg.header.stamp) == self._awaited:
            self._answer = u
        else:
            self.stale += 1

    def awaiting(self, t):
        """Start waiting for the command that answers the sample at ``t`` (just published)."""
        self._awaited, self._answer, self._since = messages.time_to_ns(t), None, time.monotonic()

    def next_command(self, t):
        """Return (ready, deflections or None) for the sample at ``t`` (None: augmentation)."""
        if self.fallback_at is not None or self._awaited is None:
            return True, None
        if self._answer is not None:
            self.applied += 1
            self.missed_in_row = 0
            self.last, self._awaited, self._first = self._answer, None, False
            return True, self.last
        params = self._node.params
        timeout = params['ack_timeout'] if self._first else \
            self._node.get_parameter('command_timeout').value
        if time.monotonic() - self._since < timeout:
            return False, None
        self._awaited, self._first = None, False
        self.held += 1
        self.missed_in_row += 1
        if self.missed_in_row >= self.fallback_after:
            self.fallback_at = t
            self._node.get_logger().warning(
                f'no good surface command for {self.missed_in_row} samples: the internal '
                f'augmentation flies from t = {t:g} s on')
            return True, None
        return True, self.last

    def health(self):
        """Return (warnings, fields) of the external control for /diagnostics."""
        warnings = [self.held and f'{self.held} surface commands late (the last good one held)',
                    self.rejections.total and f'{self.rejections.total} surface commands '
                    'rejected',
                    self.fallback_at is not None
                    and f'internal augmentation since t = {self.fallback_at:g} s']
        fields = {'commands_applied': self.applied, 'commands_held': self.held,
                  'commands_stale': self.stale, 'commands_rejected': self.rejections.total,
                  'fallback_at': '' if self.fallback_at is None else self.fallback_at}
        fields.update({f'commands_rejected_{k}': v for k, v in self.rejections.counts.items()})
        return warnings, fields


class SimulatorNode(ReentryNode, name=NODE_NAME, specs=SPECS):
    """Publish a simulated flight: truth once, then clock, IMU, states, controls, wind per step.

    ``done`` (an rclpy Future) gets the exit status when the flight is over (or the
    subscribers never came); ``main`` spins until then.
    """

    def __init__(self):
        super().__init__()
        params = self.params
        try:
            excitation = ExcitationSchedule(amplitudes=tuple(params['excitation_amplitudes']),
                                            pulse_width=params['excitation_pulse_width'],
                                            enabled=params['excitation_enabled'])
            self.config = SimulationConfig(wind=params['wind'], seed=params['seed'],
                                           duration=params['duration'], dt=params['dt'],
                                           truth_model=None if params['vehicle']
                                           else params['truth_model'],
                                           excitation=excitation,
                                           measurement_noise=params['measurement_noise'],
                                           sensors=params['sensors'],
                                           vehicle=params['vehicle'])
        except (ValueError, OSError) as exc:
            raise StartupError(str(exc)) from None
        self.simulator = FlightSimulator(self.config)
        self.external = ExternalControl(self) if params['control'] == 'external' else None
        self._rate = params['rate']
        self.on_parameters_set(self._parameter_set)
        topics = [messages.IMU_TOPIC, messages.STATES_TOPIC, messages.CONTROLS_TOPIC]
        if params['publish_wind']:
            topics.append(messages.WIND_TOPIC)
        if params['publish_clock']:
            topics.append(messages.CLOCK_TOPIC)
        topics.append(messages.TRUTH_PARAMETERS_TOPIC)
        self.publishers_by_topic = {
            topic: self.create_publisher(messages.TOPIC_CLASSES[topic], topic,
                                         messages.qos_profile(topic))
            for topic in topics}
        self.counts = dict.fromkeys(topics, 0)
        self.flow = FlowControl(
            self, [p for t, p in self.publishers_by_topic.items() if t != messages.CLOCK_TOPIC])
        self.done = Future()
        self.steps = 0
        self._failure = None
        self._phase = 'waiting'
        self._subscribers = SubscriberWait(self, self._requirements(), params['wait_timeout'])
        self._wait_started = time.monotonic()
        self._started = self._anchor = None
        self._timer = self.create_timer(WAIT_PERIOD_S, self._tick, clock=steady_clock())
        self.diagnostics = Diagnostics(self, self._health)
        self.get_logger().info(
            f'flight: wind {self.config.wind}, seed {self.config.seed}, '
            f'{self.config.n_samples} samples of {self.config.dt:g} s, truth model '
            f'{self.config.truth_model}, {self.config.sensors} sensors, rate {self._rate:g}')

    def _requirements(self):
        params = self.params
        controller = 1 if params['control'] == 'external' else 0   # it takes the states only
        needed = {messages.STATES_TOPIC: params['wait_for_subscribers'] + controller,
                  messages.CONTROLS_TOPIC: params['wait_for_subscribers'],
                  messages.WIND_TOPIC: params['wait_for_wind_subscribers'],
                  messages.IMU_TOPIC: params['wait_for_imu_subscribers']}
        return {self.publishers_by_topic[t]: n for t, n in needed.items()
                if t in self.publishers_by_topic}

    def _parameter_set(self, name, value):
        if name == 'rate':
            self._rate = float(value)
            self._anchor = None         # the schedule starts again from the current sample
            if self._phase == 'flying':
                self._timer.timer_period_ns = int(self._period() * 1e9)
            self.get_logger().info(f'rate set to {self._rate:g}')

    def _publish(self, topic, msg):
        publisher = self.publishers_by_topic.get(topic)
        if publisher is not None:
            publisher.publish(msg)
            self.counts[topic] += 1

    def _period(self):
        if self._rate > 0:
            return min(self.config.dt / self._rate, REAL_TIME_PERIOD_S)
        return PACE_PERIOD_S

    # --- the timer -----------------------------------------------------------------------
    def _tick(self):
        if self._phase == 'waiting':
            self._wait()
        elif self._phase == 'delay' and time.monotonic() >= self._take_off_at:
            self._take_off()
        elif self._phase == 'flying':
            self._fly()
        elif self._phase == 'landing' and not self.flow.holding():
            self._land()

    def _wait(self):
        try:
            if not self._subscribers.ready():
                return
        except TimeoutError as exc:
            self._failure = str(exc) + ('' if self.external is None else
                                        ' (control external: the controller is one of them)')
            self.get_logger().error(self._failure)
            self._phase = 'failed'
            self.done.set_result(EXIT_FAILURE)
            return
        if self.external is not None and not self.external.connected():
            timeout = self.params['wait_timeout']
            if timeout > 0 and time.monotonic() - self._wait_started > timeout:
                self._failure = (f'control external and no controller on '
                                 f'{messages.SURFACE_COMMANDS_TOPIC} after {timeout:g} s')
                self.get_logger().error(self._failure)
                self._phase = 'failed'
                self.done.set_result(EXIT_FAILURE)
            return
        self._phase = 'delay'
        self._take_off_at = time.monotonic() + self.params['start_delay']

    def _take_off(self):
        sim = self.simulator
        self.get_logger().info(f'flying from t = {sim.time:g} s')
        self._publish(messages.TRUTH_PARAMETERS_TOPIC,
                      messages.parameters_msg(sim.time, sim.truth_parameters))
        self._started = time.monotonic()
        self._phase = 'flying'
        self._timer.timer_period_ns = int(self._period() * 1e9)
        if self.get_parameter('flow_batch').value:
            # the handshake: sample 0, then the whole ack_timeout for every subscriber to
            # acknowledge it. A subscriber counts as matched once this side of the discovery
            # is done; until its own side is, it receives nothing, and at 20x real time the
            # whole flight could pass meanwhile (seen: a recorder with 0 of 101 samples)
            self._step()
            self.flow.start(self._rate > 0, final=True)
        self._fly()

    def _fly(self):
        """Publish the samples that are due (rate > 0) or the next batch (rate 0)."""
        if self.flow.holding():
            return
        sim = self.simulator
        real_time = self._rate > 0
        if real_time and self._anchor is None:
            self._anchor = (time.monotonic(), sim.time)
        batch = self.get_parameter('flow_batch').value
        for _ in range(SAMPLES_PER_TICK):
            if sim.finished:
                break
            if real_time:
                wall, sim_time = self._anchor
                if wall + (sim.time - sim_time) / self._rate > time.monotonic():
                    break
            command = None
            if self.external is not None:
                ready, command = self.external.next_command(sim.time)
                if not ready:
                    break
            self._step(command)
            if batch and self.steps % batch == 0:
                self.flow.start(real_time)
                break
        if sim.finished:
            self._phase = 'landing'
            self.flow.start(real_time, final=True)

    def _step(self, command=None):
        sim = self.simulator
        t, x, u, wind = sim.step(command)
        self._publish(messages.CLOCK_TOPIC, messages.clock_msg(t))
        # before the states: a window is complete when its last state/control pair is in
        self._publish(messages.IMU_TOPIC,
                      messages.imu_msg(t, sim.last_imu, sim.sensors.imu_noise_std))
        self._publish(messages.STATES_TOPIC, messages.states_msg(t, x))
        self._publish(messages.CONTROLS_TOPIC, messages.controls_msg(t, u))
        self._publish(messages.WIND_TOPIC, messages.wind_msg(t, wind))
        self.steps += 1
        if self.external is not None:   # the last sample's answer too: not counted stale
            self.external.awaiting(t)

    def _land(self):
        self._phase = 'landed'
        self.get_logger().info(self._summary('flight done'))
        self.get_logger().info('published ' + json.dumps(self.counts, sort_keys=True))
        self.diagnostics.publish(LAST_STATUS_DELIVERY_S)
        self.done.set_result(self._write_counts())

    def _summary(self, how):
        wall = time.monotonic() - self._started
        flown = max(self.steps - 1, 0) * self.config.dt
        stalled = f', stalled (out of the flow control): {", ".join(self.flow.stalled_topics)}' \
            if self.flow.stalls else ''
        control = ''
        if self.external is not None:
            _, fields = self.external.health()
            control = '; external control: ' + ', '.join(f'{k} {v}' for k, v in fields.items()
                                                         if v != '')
        return (f'{how}: {self.steps} samples ({flown:g} s of flight) in {wall:.2f} s '
                f'({flown / wall if wall > 0 else 0:.1f}x real time), {self.flow.timeouts} '
                f'acknowledgement timeouts, {self.flow.stalls} stalls{stalled}{control}')

    def _health(self):
        flow = self.flow
        control_warnings, control_fields = ([], {}) if self.external is None \
            else self.external.health()
        level, message = level_of(
            errors=[self._failure],
            warnings=[flow.timeouts and f'{flow.timeouts} acknowledgement timeouts',
                      flow.stalls and 'stalled subscriber on ' + ', '.join(flow.stalled_topics)]
            + control_warnings)
        fields = {'phase': self._phase, 'samples_published': self.steps,
                  'samples': self.config.n_samples, 'sim_time': self.simulator.time,
                  'rate': self._rate, 'acknowledgement_timeouts': flow.timeouts,
                  'stalls': flow.stalls, 'stalled_topics': ' '.join(flow.stalled_topics),
                  'wind': self.config.wind, 'seed': self.config.seed,
                  'control': self.params['control']}
        fields.update(control_fields)
        fields.update({f'subscribers{t.replace("/", "_")}': p.get_subscription_count()
                       for t, p in self.publishers_by_topic.items()})
        return level, message, fields

    def _write_counts(self):
        path = self.params['counts_file']
        if not path:
            return EXIT_OK
        try:
            Path(path).write_text(json.dumps(self.counts, sort_keys=True) + '\n')
        except OSError as exc:
            self.get_logger().error(f'cannot write the counts to {path}: {exc.strerror or exc}')
            return EXIT_FAILURE
        return EXIT_OK

    def destroy_node(self):
        """Stop publishing; say how far the flight got when it was stopped early."""
        watch_teardown()
        stopped = self._phase in ('flying', 'landing')
        super().destroy_node()
        if stopped:     # logged once the node is gone: the shut-down context has no /rosout
            self.get_logger().info(self._summary('stopped at shutdown'))


main, entry_point = node_process(SimulatorNode)

if __name__ == '__main__':
    entry_point()
