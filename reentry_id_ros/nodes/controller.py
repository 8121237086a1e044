"""The controller node: flies the simulator and re-designs its gains from the identified model.

The example a controller author copies (plain rclpy, one callback per sample, no project base
class).  Each measured sample on /reentry/states gets its answer on /reentry/surface_commands
(elevator, aileron, rudder, deg, stamped with the sample it answers), from the tracking law of
:mod:`reentry_id_ros.core.control.tracking`: LQR state feedback with integral action tracking the
``schedule`` of angle-of-attack offsets and bank angles, its gains designed at start on the
a-priori model at trim.  The simulator, started with ``control:=external``, applies the answer
at the next sample, in lockstep.

With ``adapt`` (the default) each fused estimate (/reentry/fused_parameters) is paired with its
window's status (/reentry/identifier/status, by the window's end) and considered
``update_delay`` s of simulation time after the window's end: a window the identifier flagged
inadequate, or an estimate whose needed quantities are not determined, changes nothing; an
accepted design moves the gains at most ``max_change`` of the way, never farther than
``max_deviation`` from the a-priori design, and only when the blended
gains pass the checks on the identified model (docs/control.md).  Every change goes out on
/reentry/controller/gains, every decision in the log and on /diagnostics.
"""
import math
import sys

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from reentry_id_ros.core.control.closed_loop import a_priori_controller
from reentry_id_ros.core.control.tracking import CommandSchedule, DesignError, TRACKED_STATES
from reentry_id_ros.core.simulation.truth import operating_point
from reentry_id_ros.core.model.telemetry import INPUT_NAMES, STATE_NAMES
from reentry_id_ros.core.windowing import DEFAULT_WINDOW_LENGTH
from reentry_id_ros.io import messages

NODE_NAME = 'controller'
#: Samples kept for the windows' operating points (more than a window and its delay).
RECENT_SAMPLES = 8 * DEFAULT_WINDOW_LENGTH
#: The controller's subscription to the states: reliable, volatile, the last 100.
STATES_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
#: The names of the gain entries on /reentry/controller/gains: '<surface>/<state>'.
GAIN_NAMES = tuple(f'{surface}/{state}' for surface in INPUT_NAMES
                   for state in [STATE_NAMES[i] for i in TRACKED_STATES]
                   + ['integral_alpha', 'integral_mu'])
_DEFAULT_SCHEDULE = CommandSchedule()
DEFAULT_SCHEDULE = [v for row in zip(_DEFAULT_SCHEDULE.times, _DEFAULT_SCHEDULE.alpha,
                                     _DEFAULT_SCHEDULE.bank) for v in row]


class Controller(Node):
    """Answer every sample with deflections; consider every fused estimate for new gains."""

    def __init__(self):
        super().__init__(NODE_NAME)
        schedule = self.declare_parameter(
            'schedule', DEFAULT_SCHEDULE, ParameterDescriptor(
                description='Commands as triples: time from the first sample (s), alpha offset '
                            'from trim (deg), bank angle (deg); each holds until the next.',
                read_only=True)).value
        self.adapt = self.declare_parameter(
            'adapt', True, ParameterDescriptor(
                description='Re-design the gains from the fused estimates (false: the a-priori '
                            'design throughout).', read_only=True)).value
        numbers = [self.declare_parameter(name, default, ParameterDescriptor(
            description=text, read_only=True)).value for name, default, text in (
                ('dt', 0.03, 'Sample period of the simulator, s (the design step).'),
                ('update_delay', 1.5, 'Simulation time after a window ends at which its '
                 'estimate is considered, s.'),
                ('max_change', 0.5, 'Largest relative change of the gains (Frobenius norm) '
                 'per accepted estimate.'),
                ('max_deviation', 0.5, 'Largest relative distance (Frobenius norm) of the gains '
                 'from the a-priori design.'))]
        self.wait_for_subscribers = self.declare_parameter(
            'wait_for_subscribers', 0, ParameterDescriptor(
                description='Take the states only once /reentry/surface_commands has this many '
                            'subscribers (the simulator and a recorder: 2), so that no command '
                            'goes out before they hear it; 0: at once.', read_only=True)).value
        if not (isinstance(self.wait_for_subscribers, int) and self.wait_for_subscribers >= 0):
            raise ParameterException(f'Reason: wait_for_subscribers: must be an integer >= 0, '
                                     f'not {self.wait_for_subscribers!r}', 'wait_for_subscribers')
        for name, value in zip(('dt', 'update_delay', 'max_change', 'max_deviation'), numbers):
            if not (isinstance(value, float) and math.isfinite(value) and value > 0):
                raise ParameterException(
                    f'Reason: {name}: must be a positive number, not {value!r}', name)
        dt, delay, change, deviation = numbers
        try:
            self.law = a_priori_controller(dt, CommandSchedule.from_flat(schedule),
                                           update_delay=delay, max_change=change,
                                           max_deviation=deviation)
        except (ValueError, DesignError) as exc:
            raise ParameterException(f'Reason: schedule: {exc}', 'schedule') from None
        self.commands_sent = self.estimates = self.rejected = self.decided = self.late = 0
        self._statuses = {}         # window end ns -> adequate
        self._samples = {}          # stamp ns -> [state, control], the last RECENT_SAMPLES
        self._fused = {}            # window end ns -> (values, std)
        self._started_at = None
        self._commands = self.create_publisher(
            messages.TOPIC_CLASSES[messages.SURFACE_COMMANDS_TOPIC],
            messages.SURFACE_COMMANDS_TOPIC, messages.qos_profile(messages.SURFACE_COMMANDS_TOPIC))
        self._gains = self.create_publisher(
            messages.TOPIC_CLASSES[messages.CONTROLLER_GAINS_TOPIC],
            messages.CONTROLLER_GAINS_TOPIC, messages.qos_profile(messages.CONTROLLER_GAINS_TOPIC))
        self._diagnostics = self.create_publisher(
            messages.TOPIC_CLASSES[messages.DIAGNOSTICS_TOPIC], messages.DIAGNOSTICS_TOPIC,
            messages.qos_profile(messages.DIAGNOSTICS_TOPIC))
        self._states = None
        if self.wait_for_subscribers:
            # a simulator waiting for the controller's states subscription flies only then;
            # steady time: with use_sim_time no /clock comes before the flight
            self._wait_timer = self.create_timer(0.02, self._subscribe_states_when_heard,
                                                 clock=Clock(clock_type=ClockType.STEADY_TIME))
        else:
            self._subscribe_states()
        if self.adapt:
            self.create_subscription(
                messages.TOPIC_CLASSES[messages.FUSED_PARAMETERS_TOPIC],
                messages.FUSED_PARAMETERS_TOPIC, self.on_fused,
                messages.qos_profile(messages.FUSED_PARAMETERS_TOPIC))
            self.create_subscription(messages.TOPIC_CLASSES[messages.STATUS_TOPIC],
                                     messages.STATUS_TOPIC, self.on_status,
                                     messages.qos_profile(messages.STATUS_TOPIC))
            # the deflections applied, for each window's operating point (docs/control.md)
            self.create_subscription(messages.TOPIC_CLASSES[messages.CONTROLS_TOPIC],
                                     messages.CONTROLS_TOPIC, self.on_control, STATES_QOS)
        self.create_timer(1.0, self.publish_diagnostics)
        self._gains.publish(messages.controller_gains_msg(0.0, GAIN_NAMES, self.law.gain))
        self.get_logger().info(
            f'a-priori design: closed-loop spectral radius {self.law.design.spectral_radius:.4f}'
            f'; {"adapting to" if self.adapt else "ignoring"} the fused estimates')

    def _subscribe_states(self):
        # volatile: a controller acts on the samples from when it joined, never on old ones
        self._states = self.create_subscription(messages.TOPIC_CLASSES[messages.STATES_TOPIC],
                                                messages.STATES_TOPIC, self.on_state, STATES_QOS)

    def _subscribe_states_when_heard(self):
        if self._commands.get_subscription_count() >= self.wait_for_subscribers:
            self.destroy_timer(self._wait_timer)
            self._subscribe_states()
            self.get_logger().info(f'{messages.SURFACE_COMMANDS_TOPIC} has its '
                                   f'{self.wait_for_subscribers} subscribers: taking the states')

    def _reject(self, what, exc):
        self.rejected += 1
        if self.rejected == 1:
            self.get_logger().warning(f'rejected {what}: {exc}; further ones are counted')

    def on_state(self, msg):
        """Answer the measured sample with the deflections (the simulator applies them next)."""
        try:
            state = messages.read_named_vector(msg, STATE_NAMES)
        except messages.MessageError as exc:
            self._reject('a state', exc)
            return
        t = messages.stamp_to_time(msg.header.stamp)
        if self.adapt:
            self._keep(messages.stamp_to_ns(msg.header.stamp), 0, state)
        if self._started_at is None:
            self._started_at = self.law.start_time = t
        changes = len(self.law.changes)
        u = self.law.command(t, state)
        self._commands.publish(messages.surface_commands_msg(t, u))
        self.commands_sent += 1
        for change in self.law.changes[changes:]:
            self.decided += 1
            text = f'estimate of the window ending at {change.window_end:.3f} s'
            late = change.time - change.window_end - self.law.update_delay
            if late > 0.5 * self.law.dt:    # it came after it was due: the loop is not
                self.late += 1              # the same as on replay or in one process
                text += f', {late:.2f} s later than due'
            if change.accepted:
                self._gains.publish(messages.controller_gains_msg(t, GAIN_NAMES, self.law.gain))
                self.get_logger().info(f't = {t:.3f} s: gains changed ({text})')
            else:
                self.get_logger().info(f't = {t:.3f} s: gains kept ({text}: {change.reason})')

    def on_control(self, msg):
        """Keep the deflections applied at a sample (the window's operating point)."""
        try:
            control = messages.read_named_vector(msg, INPUT_NAMES)
        except messages.MessageError as exc:
            self._reject('a control', exc)
            return
        self._keep(messages.stamp_to_ns(msg.header.stamp), 1, control)

    def _keep(self, stamp_ns, which, values):
        self._samples.setdefault(stamp_ns, [None, None])[which] = values
        if len(self._samples) > RECENT_SAMPLES:
            del self._samples[min(self._samples)]

    def _centre(self, end_ns):
        """Return the operating point of the window ending at ``end_ns`` (None: not all in)."""
        stamps = sorted(k for k in self._samples if k <= end_ns)[-DEFAULT_WINDOW_LENGTH:]
        pairs = [self._samples[k] for k in stamps]
        if len(pairs) < DEFAULT_WINDOW_LENGTH or any(v is None for p in pairs for v in p):
            return None
        return operating_point([p[0] for p in pairs], [p[1] for p in pairs])

    def on_fused(self, msg):
        """Keep a fused estimate by name until its window's status is in."""
        try:
            values, std = messages.read_estimate_by_name(msg)
        except messages.MessageError as exc:
            self._reject('a fused estimate', exc)
            return
        self.estimates += 1
        self._fused[messages.stamp_to_ns(msg.header.stamp)] = (values, std)
        self._pair()

    def on_status(self, msg):
        """Keep a window's adequacy ('adequate' False: flagged) by its end."""
        try:
            fields = messages.status_fields(msg)
            end = messages.time_to_ns(float(fields['window_end']))
        except (messages.MessageError, KeyError, ValueError) as exc:
            self._reject('a status', exc)
            return
        self._statuses[end] = fields.get('adequate', 'True') != 'False'
        self._pair()

    def _pair(self):
        for end in sorted(set(self._fused) & set(self._statuses)):
            values, std = self._fused.pop(end)
            adequate, centre = self._statuses.pop(end), self._centre(end)
            if centre is None:      # cannot move it to trim: not used
                self._reject('an estimate', f'the samples of the window ending at '
                             f'{messages.ns_to_time(end):.3f} s are not all here')
                continue
            self.law.offer(messages.ns_to_time(end), values, std, adequate, centre)

    def health(self):
        """Return (level, message, fields) of the controller for /diagnostics."""
        accepted = sum(c.accepted for c in self.law.changes)
        last = self.law.changes[-1].reason if self.law.changes else ''
        message = 'ok'
        if self.adapt and self.estimates == 0:
            message = 'no estimate came: flying the a-priori gains'
        fields = {'commands_sent': self.commands_sent, 'estimates_received': self.estimates,
                  'gain_changes': accepted, 'gains_kept': len(self.law.changes) - accepted,
                  'last_decision': last, 'rejected_messages': self.rejected,
                  'late_estimates': self.late,
                  'adapt': self.adapt}
        if self.late:
            message = f'{self.late} estimates came after they were due (update_delay)'
        level = 1 if self.rejected or self.late else 0
        return level, message, fields

    def destroy_node(self):
        """Say what the controller did (and that no estimate came, if none did)."""
        _, message, fields = self.health()
        super().destroy_node()
        # logged once the node is gone: a context shut down by a signal has no /rosout
        self.get_logger().info(f'{message}; {fields["commands_sent"]} commands sent, '
                               f'{fields["estimates_received"]} estimates received, '
                               f'{fields["gain_changes"]} gain changes, '
                               f'{fields["gains_kept"]} kept')

    def publish_diagnostics(self):
        """Publish the controller's health on /diagnostics (once a second)."""
        level, message, fields = self.health()
        self._diagnostics.publish(messages.diagnostics_msg(
            self.get_clock().now().to_msg(), NODE_NAME, level, message, fields))


def main(args=None):
    """Run the controller (``ros2 run reentry_id_ros controller``).

    The ros2/demos form: rclpy is shut down however the node ends, and a signal (Ctrl-C, or the
    context shut down from outside) is a normal end, status 0; a bad parameter is status 2.
    """
    rclpy.init(args=args)
    try:
        node = Controller()
        try:
            rclpy.spin(node)
        except RuntimeError:    # the signal shut rclpy down while the executor made its wait set
            if rclpy.ok():
                raise
        finally:
            node.destroy_node()
    except ParameterException as exc:
        what, name = str(exc).rsplit(': ', 1)
        reason = what.split('Reason: ', 1)[1] if 'Reason: ' in what else f'{name}: {what}'
        print(f'{NODE_NAME}: error: parameter {reason}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
