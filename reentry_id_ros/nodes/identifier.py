"""The identifier node: telemetry windows in, estimates of a11..a62 (eq. (4)) out.

Subscribes /reentry/states, /reentry/controls and /reentry/imu, looks the values up by name, pairs
states and controls by stamp and cuts windows of ``window_length`` samples every ``hop`` samples
(:mod:`reentry_id_ros.core.windowing`: no window spans a gap or a stamp going backwards), and
identifies each window with :func:`~reentry_id_ros.core.estimation.identification.identify_window`
on a worker thread, seeded with ``window_seed(seed, window start)``: the estimates equal those of
``reentry-id identify`` on the recorded flight with the same settings (unless ``warm_start``). The
methods that need the IMU (``equation_error``, ``pipeline``, the default) take the IMU samples of
the window's stamps, waiting at most :data:`IMU_WAIT_S` for late ones; a window without them is
rejected (``rejected_missing_imu``, logged once).

Publishes /reentry/estimated_parameters (stamp = window end; a11..a62, the sums a12+a21 and
a13+a22, the fitness; effort = standard errors), /reentry/fused_parameters (the same layout: the
fused estimate after the window,
:class:`~reentry_id_ros.core.estimation.identification.EstimateFusion`) and
/reentry/identifier/status (DiagnosticArray) per window.

Backlog: windows wait in a queue of at most ``max_backlog``; when a new window finds it full,
the oldest waiting window is dropped (counted as ``dropped_windows``): a controller wants the
newest aerodynamics. Rejected messages (MessageError kinds, duplicate stamps) are counted per
kind in the status and logged once per kind; the node's health is on /diagnostics. On SIGINT or
SIGTERM the running optimisation stops at its next iteration (its result is not published) and
the node exits.
"""
import collections
import threading
import time

import numpy as np
from rclpy.duration import Duration
from rclpy.task import Future
from std_srvs.srv import Trigger

from reentry_id_ros.io import messages
from reentry_id_ros.io.estimates import adequacy_values
from reentry_id_ros.core.estimation.identification import (ALGORITHMS, DEFAULT_ALGORITHM,
                                                           EstimateFusion, identify_window,
                                                           IMU_ALGORITHMS, warm_up)
from reentry_id_ros.core.estimation.sensor_knowledge import FlightSensors, sensor_knowledge
from reentry_id_ros.core.model.sensors import sensor_model
from reentry_id_ros.core.model.telemetry import INPUT_NAMES, STATE_NAMES
from reentry_id_ros.core.windowing import (CONTROLS, DEFAULT_SAMPLE_PERIOD, sample_spacing,
                                           STATES, StampPairer, window_seed, WindowAssembler)
from reentry_id_ros.nodes.common import (Diagnostics, EXIT_OK, LAST_STATUS_DELIVERY_S, level_of,
                                         node_process, ParameterSpec, ReentryNode, RejectionLog,
                                         StartupError, watch_teardown)
from reentry_id_ros.nodes.pacing import wait_for_subscribers

NODE_NAME = 'identifier'
#: Rejection kinds counted in the status as ``rejected_<kind>``.
REJECTION_KINDS = messages.MESSAGE_ERROR_KINDS + ('duplicate_stamp', 'missing_imu')
#: Longest wait for the IMU samples of a complete window, s (they are published before the
#: states of the same stamp, but topics are not ordered with respect to each other).
IMU_WAIT_S = 1.0
#: Longest wait for the worker at shutdown, s (an LFPIO iteration takes ~30 ms).
WORKER_JOIN_S = 1.2
#: Longest time destroy_node takes (the worker, then the subscribers' acknowledgements), s.
CLOSE_S = 1.6
#: Methods that run no optimiser iterations of their own (the status leaves ``iterations`` out).
NO_ITERATIONS = ('pipeline', 'equation_error')

SPECS = (
    ParameterSpec('algorithm', DEFAULT_ALGORITHM, "Method: lfpio (the paper's LFPIO on the "
                  'fitness (15)), pio, de (rand/1/bin), scipy_de, lm (output-error '
                  'Levenberg-Marquardt), equation_error or pipeline (equation error, LFPIO and '
                  'LM on the stabilised fitness); the last two need /reentry/imu.',
                  choices=ALGORITHMS),
    ParameterSpec('segment', 0, 'Stabilised output error: samples per restart of the model '
                  "(0: the window length, the paper's fitness, for the optimisers; 10 for "
                  'pipeline).', low=0, high=100000),
    ParameterSpec('sensor_spec', '', 'What the identifier is told of the sensors beyond the '
                  "IMU messages' covariances: a sensor spec file (.yaml, docs/sensors.md) or a "
                  'level (ideal, realistic, flight); empty: nothing, the air data\'s noise is '
                  'measured from the data.', read_only=True),
    ParameterSpec('population', 50, 'Swarm / population size N_p (paper: 50).', low=4,
                  high=100000),
    ParameterSpec('iterations', 50, 'Iterations N_cm (paper: 50).', low=1, high=10 ** 7),
    ParameterSpec('max_evaluations', 0, 'Fitness-evaluation budget per window (0: iterations '
                  'only).', low=0, high=10 ** 12),
    ParameterSpec('seed', 1, 'Base seed; window seed = window_seed(seed, window start).',
                  low=0, high=2 ** 62, read_only=True),
    ParameterSpec('window_length', 50, 'Samples per window (50 = 1.5 s at 0.03 s).', low=2,
                  high=100000, read_only=True),
    ParameterSpec('hop', 0, 'Samples between window starts (0: window_length, no overlap).',
                  low=0, high=100000, read_only=True),
    ParameterSpec('sample_period', DEFAULT_SAMPLE_PERIOD, 'Expected spacing of the samples, '
                  's; any other step is a gap.', low=1e-4, high=60.0, read_only=True),
    ParameterSpec('warm_start', False, 'Start each optimisation from the previous estimate '
                  '(replaces one random candidate; breaks equality with offline runs).'),
    ParameterSpec('uncertainty', True, 'Publish Cramer-Rao standard errors in effort.'),
    ParameterSpec('max_backlog', 10, 'Windows that may wait; when full the oldest is dropped.',
                  low=1, high=100000),
    ParameterSpec('max_pending', 1000, 'Samples of one topic that may wait for their partner.',
                  low=1, high=10 ** 6, read_only=True),
    ParameterSpec('wait_for_subscribers', 0, 'Publish the first estimate only once '
                  '/reentry/estimated_parameters and /reentry/identifier/status each have this '
                  'many subscribers (e.g. 1: the recorder); waits at most wait_timeout s.',
                  low=0, high=100, read_only=True),
    ParameterSpec('wait_timeout', 30.0, 'Longest wait for those subscribers, s; then the '
                  'estimates are published anyway, with a warning.', low=0.0, high=86400.0,
                  read_only=True),
    ParameterSpec('warm_up', True, 'Before the first window, run the optimiser once on a '
                  'steady trimmed flight so that its kernels are compiled (or loaded from '
                  "numba's cache) before telemetry arrives.", read_only=True),
    ParameterSpec('max_windows', 0, 'Exit after publishing this many estimates (0: never).',
                  low=0, high=10 ** 9, read_only=True),
)


#: Parameters that take effect from the next window.
SETTINGS = ('algorithm', 'population', 'iterations', 'max_evaluations', 'warm_start',
            'uncertainty', 'segment')


class WindowQueue:
    """Bounded FIFO of windows; putting into a full queue drops the oldest (returns it)."""

    def __init__(self, capacity):
        self.capacity = capacity
        self._items = collections.deque()
        self._condition = threading.Condition()

    def put(self, item):
        """Append ``item``; return the dropped oldest item, or None."""
        with self._condition:
            dropped = None
            while len(self._items) >= self.capacity:
                dropped = self._items.popleft()
            self._items.append(item)
            self._condition.notify()
            return dropped

    def get(self, timeout):
        """Return the oldest item, or None after ``timeout`` s."""
        with self._condition:
            if not self._items:
                self._condition.wait(timeout)
            return self._items.popleft() if self._items else None

    def __len__(self):
        with self._condition:
            return len(self._items)

    def wake(self):
        """Wake a waiting :meth:`get`."""
        with self._condition:
            self._condition.notify_all()


class IdentifierNode(ReentryNode, name=NODE_NAME, specs=SPECS):
    """Identify a11..a62 window by window from live (or replayed) telemetry."""

    def __init__(self):
        super().__init__()
        params = self.params
        reason = self._budget_reason(params)
        if reason:
            raise StartupError(reason)
        self.seed = params['seed']
        self.warm_up = params['warm_up']
        self._spec_name = params['sensor_spec'] or None
        try:
            self._spec = None if self._spec_name is None else sensor_model(self._spec_name)
        except ValueError as exc:
            raise StartupError(f'sensor_spec: {exc}') from None
        self._sensors = None            # FlightSensors, from the first IMU message's covariances
        self._imu_noise = None
        self._sensor_warnings = 0
        self._resets = {'stamp_reset': 0, 'settings': 0, 'service': 0}
        self._seen_stamp_resets = 0
        self._reset_pending = None
        self._subscribers_needed = params['wait_for_subscribers']
        self._subscribers_timeout = params['wait_timeout']
        self.max_windows = params['max_windows']
        self._settings_lock = threading.Lock()
        self._settings = {k: params[k] for k in SETTINGS}
        try:
            self.pairer = StampPairer(params['max_pending'])
            self.assembler = WindowAssembler(params['window_length'], params['hop'] or None,
                                             params['sample_period'])
        except ValueError as exc:
            raise StartupError(str(exc)) from None
        self.rejections = RejectionLog(self.get_logger(), REJECTION_KINDS)
        self.queue = WindowQueue(params['max_backlog'])
        self._imu = collections.OrderedDict()    # stamp ns -> IMU sample (6,), bounded
        self._imu_lock = threading.Lock()
        self._max_imu = params['max_pending']
        self.fusion = EstimateFusion()
        self.dropped_windows = 0
        self.estimated = 0
        self.failed_windows = 0
        self.stopped_windows = 0
        self._stopped_at = None         # (window, evaluations) of the optimisation stopped
        self._stop = threading.Event()
        self.done = Future()            # set (exit status 0) after max_windows estimates
        self._counts_lock = threading.Lock()
        self._last_fields = {}
        self._estimate_pub = self.create_publisher(
            messages.TOPIC_CLASSES[messages.ESTIMATED_PARAMETERS_TOPIC],
            messages.ESTIMATED_PARAMETERS_TOPIC,
            messages.qos_profile(messages.ESTIMATED_PARAMETERS_TOPIC))
        self._fused_pub = self.create_publisher(
            messages.TOPIC_CLASSES[messages.FUSED_PARAMETERS_TOPIC],
            messages.FUSED_PARAMETERS_TOPIC,
            messages.qos_profile(messages.FUSED_PARAMETERS_TOPIC))
        self._status_pub = self.create_publisher(
            messages.TOPIC_CLASSES[messages.STATUS_TOPIC], messages.STATUS_TOPIC,
            messages.qos_profile(messages.STATUS_TOPIC))
        self.create_subscription(messages.TOPIC_CLASSES[messages.STATES_TOPIC],
                                 messages.STATES_TOPIC, self._on_states,
                                 messages.qos_profile(messages.STATES_TOPIC))
        self.create_subscription(messages.TOPIC_CLASSES[messages.CONTROLS_TOPIC],
                                 messages.CONTROLS_TOPIC, self._on_controls,
                                 messages.qos_profile(messages.CONTROLS_TOPIC))
        self.create_subscription(messages.TOPIC_CLASSES[messages.IMU_TOPIC],
                                 messages.IMU_TOPIC, self._on_imu,
                                 messages.qos_profile(messages.IMU_TOPIC))
        self.on_parameters_set(self._parameter_set)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.diagnostics = Diagnostics(self, self._health)
        self._worker = threading.Thread(target=self._work, name='identifier-worker',
                                        daemon=True)
        self._worker.start()
        a = self.assembler
        self.get_logger().info(
            f'identifying windows of {a.length} samples every {a.hop} (sample period '
            f'{a.sample_period:g} s) with {params["algorithm"]}, population '
            f'{params["population"]}, iterations {params["iterations"]}, seed {self.seed}')

    # --- parameters ----------------------------------------------------------------------
    @staticmethod
    def _budget_reason(values):
        if values['algorithm'] == 'scipy_de' and values['max_evaluations'] and \
                values['max_evaluations'] < values['population']:
            return (f'max_evaluations {values["max_evaluations"]} is below the population '
                    f'{values["population"]} (scipy_de evaluates the whole population first)')
        return None

    def check_combination(self, changed):
        """Reject a budget scipy_de cannot start with."""
        names = ('algorithm', 'population', 'max_evaluations')
        if not any(n in changed for n in names):
            return None
        return self._budget_reason({n: self.current(n, changed) for n in names})

    def _parameter_set(self, name, value):
        if name in SETTINGS:
            with self._settings_lock:
                self._settings[name] = value
                self._reset_pending = self._reset_pending or 'settings'
            self.get_logger().info(f'{name} set to {value} (from the next window; the fused '
                                   'estimate starts over)')
        elif name == 'max_backlog':
            self.queue.capacity = int(value)

    # --- samples -------------------------------------------------------------------------
    def _on_states(self, msg):
        self._add_sample(STATES, msg, STATE_NAMES, messages.STATES_TOPIC)

    def _on_controls(self, msg):
        self._add_sample(CONTROLS, msg, INPUT_NAMES, messages.CONTROLS_TOPIC)

    def _on_imu(self, msg):
        try:
            values = messages.read_imu(msg)
        except messages.MessageError as exc:
            with self._counts_lock:
                self.rejections.add(exc.kind, f'rejected a {messages.IMU_TOPIC} message: {exc}')
            return
        with self._imu_lock:
            if self._imu_noise is None:
                self._imu_noise = messages.read_imu_noise_std(msg)
            self._imu[messages.stamp_to_ns(msg.header.stamp)] = values
            while len(self._imu) > self._max_imu:
                self._imu.popitem(last=False)

    def _window_imu(self, window):
        """Return the IMU samples (n, 6) at the window's stamps, or None after IMU_WAIT_S."""
        deadline = time.monotonic() + IMU_WAIT_S
        while True:
            with self._imu_lock:
                samples = [self._imu.get(int(s)) for s in window.stamps_ns]
            if all(v is not None for v in samples):
                return np.array(samples)
            if time.monotonic() > deadline or self._stop.wait(0.01):
                return None

    def _forget_imu(self, before_ns):
        with self._imu_lock:
            for stamp in [s for s in self._imu if s < before_ns]:
                del self._imu[stamp]

    def _add_sample(self, which, msg, names, topic):
        try:
            values = messages.read_named_vector(msg, names)
        except messages.MessageError as exc:
            with self._counts_lock:
                self.rejections.add(exc.kind, f'rejected a {topic} message: {exc}')
            return
        stamp_ns = messages.stamp_to_ns(msg.header.stamp)
        with self._counts_lock:
            before = self.pairer.counts['duplicate_stamp']
            pairs = self.pairer.add(which, stamp_ns, values)
            if self.pairer.counts['duplicate_stamp'] > before:
                self.rejections.add('duplicate_stamp', f'rejected a {topic} message: stamp '
                                    f'{stamp_ns / 1e9:.3f} s repeated')
            received = time.monotonic()
            for stamp, state, control in pairs:
                before = self.assembler.counts['duplicate_stamp']
                windows = self.assembler.add(stamp, state, control)
                if self.assembler.counts['duplicate_stamp'] > before:
                    self.rejections.add('duplicate_stamp', 'rejected a sample with a repeated '
                                        'stamp')
                for window in windows:
                    dropped = self.queue.put((window, received))
                    if dropped is not None:
                        self.dropped_windows += 1
                        if self.dropped_windows == 1:
                            self.get_logger().warning(
                                f'backlog full ({self.queue.capacity} windows): dropped window '
                                f'{dropped[0].index} (the oldest waiting); further drops are '
                                'counted in the status')

    # --- identification ------------------------------------------------------------------
    def _stopping(self):
        """Return whether the node is going down (destroy_node, or a signal shut rclpy down)."""
        return self._stop.is_set() or not self.context.ok()

    def _should_stop(self, iteration, best_fitness, evaluations):
        return self._stopping()

    def _warm_up(self):
        with self._settings_lock:
            settings = dict(self._settings)
        try:
            wall = warm_up(settings['algorithm'], self.assembler.length,
                           self.assembler.sample_period, settings['uncertainty'],
                           callback=self._should_stop)
        except Exception as exc:  # noqa: B902 - a failed warm-up only costs latency later
            self.get_logger().warning(f'warm-up failed: {type(exc).__name__}: {exc}')
            return
        self.get_logger().info(f'optimiser ready (warm-up {wall:.2f} s)')

    def _work(self):
        if self.warm_up:
            self._warm_up()
        previous = None
        while not self._stopping():
            item = self.queue.get(timeout=0.1)
            if item is None:
                continue
            window, received = item
            with self._settings_lock:
                settings = dict(self._settings)
            seed = window_seed(self.seed, window.start)
            self.get_logger().info(f'identifying window {window.index} [{window.start:.3f}, '
                                   f'{window.end:.3f}] s (backlog {len(self.queue)})')
            imu = self._window_imu(window) if settings['algorithm'] in IMU_ALGORITHMS else None
            self._forget_imu(int(window.stamps_ns[0]))
            if settings['algorithm'] in IMU_ALGORITHMS and imu is None:
                if self._stopping():
                    break
                with self._counts_lock:
                    self.rejections.add('missing_imu', f'window {window.index}: '
                                        f'{settings["algorithm"]} needs /reentry/imu and the '
                                        f'window has no IMU sample at some of its stamps '
                                        f'(waited {IMU_WAIT_S:g} s); not identified')
                continue
            self._reset_if_asked()
            try:
                sensors = None if imu is None else self._window_sensors(window, imu)
                estimate = identify_window(
                    window.times, window.states, window.inputs,
                    algorithm=settings['algorithm'], seed=seed, index=window.index,
                    population=settings['population'], iterations=settings['iterations'],
                    max_evaluations=settings['max_evaluations'] or None,
                    initial=previous if settings['warm_start'] else None,
                    callback=self._should_stop, uncertainty=settings['uncertainty'],
                    imu=imu, segment=settings['segment'] or None, sensors=sensors)
            except Exception as exc:  # noqa: B902 - one bad window must not stop the node
                self.failed_windows += 1
                self.get_logger().error(f'window {window.index}: identification failed: '
                                        f'{type(exc).__name__}: {exc}')
                continue
            if self._stopping():
                self.stopped_windows += 1
                self._stopped_at = (window.index, estimate.evaluations)   # logged at the end
                break
            previous = estimate.parameters
            fused = self.fusion.update(estimate, window.times, window.states, window.inputs,
                                       segment=settings['segment'] or None)
            try:
                self._publish(window, estimate, fused, seed, received)
            except Exception:  # noqa: B902 - rclpy refuses to publish once a signal shut it down
                if self._stopping():
                    break
                raise
            if self.max_windows and self.estimated >= self.max_windows:
                self.done.set_result(EXIT_OK)
                break

    def _window_sensors(self, window, imu):
        """Return what the identifier knows of the sensors for this window (its data counted).

        From the first IMU message's covariances and ``sensor_spec``; a contradiction between
        them is logged once and counted (``sensor_warnings``).
        """
        if self._sensors is None:
            with self._imu_lock:
                noise = self._imu_noise
            known = sensor_knowledge(noise, self._spec, self._spec_name)
            for warning in known.warnings:
                self.get_logger().warning(warning)
            self._sensor_warnings = len(known.warnings)
            self._sensors = FlightSensors(known)
        return self._sensors.for_window(window.states, window.inputs, imu,
                                        sample_spacing(window.times))

    def _on_reset(self, request, response):
        """``~/reset`` (std_srvs/Trigger): start the fused estimate over at the next window."""
        with self._settings_lock:
            self._reset_pending = 'service'
        response.success = True
        response.message = 'the fused estimate and the air-data lag start over at the next window'
        return response

    def _reset_if_asked(self):
        """Start the fusion and the air data's lag over when asked (counted per cause).

        On a stamp going back (a replay restarted), new settings and the ``~/reset`` service;
        the status counts each cause as ``fusion_resets_<cause>``.
        """
        with self._counts_lock:
            resets = self.assembler.counts['stamp_backwards']
        with self._settings_lock:
            cause, self._reset_pending = self._reset_pending, None
        if resets > self._seen_stamp_resets:
            self._seen_stamp_resets, cause = resets, 'stamp_reset'
        if cause is None:
            return
        self._resets[cause] += 1
        self.fusion.reset()
        if self._sensors is not None:
            self._sensors.reset()
        self.get_logger().info(f'fused estimate started over ({cause.replace("_", " ")})')

    def _wait_for_subscribers(self):
        """Before the first publication: wait for the subscribers asked for (bounded)."""
        needed = self._subscribers_needed
        if not needed:
            return
        self._subscribers_needed = 0
        requirements = dict.fromkeys((self._estimate_pub, self._status_pub), needed)
        # wait_timeout 0 means do not wait here (for wait_for_subscribers it means no limit).
        timeout = self._subscribers_timeout or 1e-9
        try:
            wait_for_subscribers(self, requirements, self._stopping, timeout)
        except TimeoutError as exc:
            self.get_logger().warning(f'{exc}; publishing anyway')

    def _publish(self, window, estimate, fused, seed, received):
        self._wait_for_subscribers()
        # inf stays inf: the window does not determine that parameter (docs/nodes.md); the
        # identifiable sums carry their own, finite standard errors.
        std = estimate.standard_errors
        self._estimate_pub.publish(messages.parameters_msg(
            window.end, estimate.parameters, fitness=estimate.fitness, std=std,
            sum_std=estimate.sum_standard_errors))
        if fused is not None:
            self._fused_pub.publish(messages.parameters_msg(
                window.end, fused.parameters, fitness=fused.fitness, std=fused.standard_errors,
                sum_std=fused.sum_standard_errors))
        self.estimated += 1
        latency = time.monotonic() - received
        fields = self.status_fields(window, estimate, seed, latency)
        self._last_fields = fields
        level, message = self._level(fields)
        self._status_pub.publish(messages.status_msg(window.end, fields, level=level,
                                                     message=message))
        self.get_logger().info(
            f'window {window.index} [{window.start:.3f}, {window.end:.3f}] s: '
            f'{estimate.algorithm} fitness {estimate.fitness:.6g}, {estimate.evaluations} '
            f'evaluations, {estimate.wall_s:.2f} s, latency {latency:.2f} s, backlog '
            f'{fields["backlog"]}')

    def _level(self, fields):
        """Return (level, message): ERROR after failed windows, WARN for other trouble.

        WARN: drops, rejections, gaps, a window whose model does not fit its data, sensor
        sources that contradict each other.
        """
        return level_of(
            errors=[fields['failed_windows'] and f'{fields["failed_windows"]} windows failed'],
            warnings=[fields['dropped_windows'] and f'{fields["dropped_windows"]} windows dropped',
                      fields['rejected_samples']
                      and f'{fields["rejected_samples"]} messages rejected',
                      fields['gaps'] and f'{fields["gaps"]} gaps',
                      fields.get('adequate') == 'False' and f'model: {fields.get("reason")}',
                      fields.get('sensor_warnings')
                      and 'the sensor spec contradicts the IMU covariances (the larger used)'])

    def _health(self):
        """Return the /diagnostics status: the counts now and the last window's figures."""
        fields = dict(self._last_fields)
        fields.update(self.counts())
        level, message = self._level(fields)
        if message == 'ok':
            message = f'{self.estimated} windows estimated'
        return level, message, fields

    def counts(self):
        """Return the node's counts since start (windows, rejections, pairing, fusion)."""
        with self._counts_lock:
            rejected = dict(self.rejections.counts)
            pairing = dict(self.pairer.counts)
            windows = dict(self.assembler.counts)
            dropped = self.dropped_windows
        fields = {'backlog': len(self.queue), 'dropped_windows': dropped,
                  'rejected_samples': sum(rejected.values())}
        for kind in REJECTION_KINDS:
            fields[f'rejected_{kind}'] = rejected.get(kind, 0)
        fields.update({
            'stamp_resets': windows['stamp_backwards'],
            'gaps': windows['gaps'], 'unpaired_samples': pairing['unpaired'],
            'discarded_samples': windows['discarded_samples'],
            'windows_estimated': self.estimated, 'failed_windows': self.failed_windows,
            'fused_windows': self.fusion.windows, 'fusion_rejected': self.fusion.rejected,
            'fusion_changes_detected': self.fusion.changes,
            'sensor_warnings': self._sensor_warnings,
        })
        fields.update({f'fusion_resets_{k}': v for k, v in self._resets.items()})
        return fields

    def status_fields(self, window, estimate, seed, latency):
        """Return the key/values of the status published after ``estimate``.

        ``iterations`` only for the methods that iterate (not ``pipeline`` nor
        ``equation_error``); ``stage`` for ``pipeline``: which estimate it published (ee,
        combined, oe; core/estimation/pipeline.py).
        """
        fields = {
            'window': window.index, 'window_start': window.start, 'window_end': window.end,
            'algorithm': estimate.algorithm, 'fitness': estimate.fitness,
            'evaluations': estimate.evaluations}
        if estimate.algorithm not in NO_ITERATIONS:
            fields['iterations'] = estimate.iterations
        if 'stage' in estimate.info and estimate.algorithm == 'pipeline':
            fields['stage'] = estimate.info['stage']
        fields.update({k: v for k, v in adequacy_values(estimate.info).items() if v != ''})
        fields.update({'wall_s': estimate.wall_s, 'latency_s': latency})
        fields.update(self.counts())
        fields['seed'] = seed
        return fields

    # --- life cycle ----------------------------------------------------------------------
    def destroy_node(self):
        """Stop the worker (within one optimiser iteration), deliver what was published, log."""
        watch_teardown()
        deadline = time.monotonic() + CLOSE_S
        self._stop.set()
        self.queue.wake()
        self._worker.join(WORKER_JOIN_S)
        stuck = self._worker.is_alive()
        if self.context.ok():       # done (max_windows): the estimates reach the subscribers
            for publisher in (self._estimate_pub, self._fused_pub, self._status_pub):
                remaining = deadline - time.monotonic()
                if publisher.get_subscription_count() and remaining > 0:
                    publisher.wait_for_all_acked(Duration(seconds=remaining))
            self.diagnostics.publish(LAST_STATUS_DELIVERY_S)
        super().destroy_node()
        # Logged once the node is gone (a signal has shut the context down: no /rosout).
        logger = self.get_logger()
        if self._stopped_at is not None:
            logger.info(f'window {self._stopped_at[0]}: stopped at shutdown after '
                        f'{self._stopped_at[1]} evaluations; not published')
        if stuck:
            logger.warning('the optimiser did not stop in time; exiting anyway')
        with self._counts_lock:
            rejected = {k: v for k, v in self.rejections.counts.items() if v}
        logger.info(
            f'{self.estimated} windows estimated, {self.dropped_windows} dropped, '
            f'{self.failed_windows} failed, {len(self.queue)} left waiting; rejected '
            f'{rejected or "none"}, gaps {self.assembler.counts["gaps"]}')


main, entry_point = node_process(IdentifierNode)

if __name__ == '__main__':
    entry_point()
