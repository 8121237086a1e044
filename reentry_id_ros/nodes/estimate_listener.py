"""A controller-side example: use the identified aerodynamics, looked up by name.

Subscribes ``topic`` (``/reentry/estimated_parameters``, one estimate per 1.5 s window, or
``/reentry/fused_parameters``, the estimate fused over the windows so far) and keeps the last
estimate (``last``: stamp, values and standard errors by name, fitness). For each one it logs
the lift-curve slope dC_L/dalpha = a12 + a21 (1/deg; eq. (4): C_L,alpha and C_L,delta_e are both
linear in alpha), read by name from the entry 'a12+a21', with its 1-sigma: the standard error
of the sum from the information matrix of the sum, finite although each part alone is
undetermined (its effort is inf). ``names`` adds more entries to the line. A gain-scheduled or
adaptive controller reads its coefficients the same way: by name, never by position.

Copy this file as it is into your own package: it needs rclpy, rcl_interfaces and sensor_msgs,
and from this project only :func:`reentry_id_ros.io.messages.read_sums` (the two identifiable
sums by name, with the checks of the topic contract, docs/topics.md).
"""
import math
import sys
from dataclasses import dataclass, field

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from reentry_id_ros.io.messages import read_sums

NODE_NAME = 'estimate_listener'
#: The topics an estimate comes on: per window, and fused over the windows so far.
TOPICS = ('/reentry/estimated_parameters', '/reentry/fused_parameters')
#: Their QoS (docs/topics.md): reliable, volatile, the last 100 kept.
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                 reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
#: The entries of an estimate (docs/topics.md): a11..a62, the identifiable sums, the fitness.
ESTIMATE_NAMES = ('a11', 'a12', 'a13', 'a21', 'a22', 'a23', 'a31', 'a32', 'a41', 'a42', 'a43',
                  'a51', 'a52', 'a53', 'a61', 'a62', 'a12+a21', 'a13+a22', 'fitness')
#: The estimate entry of the lift-curve slope, a12 + a21.
LIFT_SLOPE = 'a12+a21'
FITNESS = 'fitness'


@dataclass
class Estimate:
    """The last estimate received, by name."""

    stamp: float                                 # window end, s
    values: dict = field(default_factory=dict)   # name -> value (a11..a62, a12+a21, a13+a22)
    std: dict = field(default_factory=dict)      # name -> 1-sigma (inf: undetermined)
    fitness: float = None

    @property
    def lift_curve_slope(self):
        """Return dC_L/dalpha = a12 + a21, 1/deg (the entry 'a12+a21')."""
        return self.values[LIFT_SLOPE]

    @property
    def lift_curve_slope_std(self):
        """Return the 1-sigma of the lift-curve slope, 1/deg (NaN when not available)."""
        return self.std.get(LIFT_SLOPE, math.nan)


def parameter_reason(name, value):
    """Return why ``value`` does not suit parameter ``name`` (None if it does)."""
    if name == 'topic' and value not in TOPICS:
        return f'{value!r} is not one of {", ".join(TOPICS)}'
    if name == 'names':
        unknown = [n for n in value or [] if n not in ESTIMATE_NAMES]
        if unknown:
            return f'unknown name(s) {unknown}; known: {", ".join(ESTIMATE_NAMES)}'
    return None


class EstimateListener(Node):
    """Keep the last estimate and log the lift-curve slope of each one."""

    def __init__(self):
        super().__init__(NODE_NAME)
        self.add_on_set_parameters_callback(self._check_parameters)
        self.topic = self.declare_parameter(
            'topic', TOPICS[0], ParameterDescriptor(
                description='Estimates to listen to: per window or fused over the windows.',
                additional_constraints=f'one of: {", ".join(TOPICS)}.',
                read_only=True)).value
        self.names = list(self.declare_parameter(
            'names', Parameter.Type.STRING_ARRAY, ParameterDescriptor(
                description='More estimate entries to log by name.',
                additional_constraints=f'each one of: {", ".join(ESTIMATE_NAMES)}.')).value
                          or [])
        self.add_post_set_parameters_callback(self._parameters_set)
        self.last = None
        self.received = 0
        self.rejected = {}          # kind -> count
        self.create_subscription(JointState, self.topic, self.on_estimate, QOS)
        self.get_logger().info(f'listening on {self.topic}')

    def _check_parameters(self, parameters):
        for parameter in parameters:
            reason = parameter_reason(parameter.name, parameter.value)
            if reason is not None:
                return SetParametersResult(successful=False,
                                           reason=f'{parameter.name}: {reason}')
        return SetParametersResult(successful=True)

    def _parameters_set(self, parameters):
        for parameter in parameters:
            if parameter.name == 'names':
                self.names = list(parameter.value or [])

    def _reject(self, kind, detail):
        self.rejected[kind] = self.rejected.get(kind, 0) + 1
        if self.rejected[kind] == 1:
            self.get_logger().warning(f'rejected an estimate: {kind} ({detail}); further ones '
                                      'are counted, not logged')

    def on_estimate(self, msg):
        """Read the estimate by name, keep it and log the lift-curve slope."""
        try:
            sums, sum_std = read_sums(msg)      # checks the names and their lengths too
        except ValueError as exc:
            self._reject(getattr(exc, 'kind', 'unreadable'), exc)
            return
        if not all(math.isfinite(v) for v in msg.position):
            self._reject('non_finite', 'a value is NaN or inf')
            return
        self.received += 1
        values = dict(zip(msg.name, msg.position))
        std = dict(zip(msg.name, msg.effort)) if len(msg.effort) == len(msg.name) else {}
        if sums is None:    # an estimate recorded before the sums were published
            values[LIFT_SLOPE] = values['a12'] + values['a21']
            std.pop(LIFT_SLOPE, None)
        elif sum_std is None:
            std.pop(LIFT_SLOPE, None)
        fitness = values.pop(FITNESS, None)
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.last = estimate = Estimate(stamp=stamp, values=values, std=std, fitness=fitness)
        extra = ''.join(f', {name} = {values[name]:.6g}' for name in self.names
                        if name != FITNESS)
        fitness_text = '' if fitness is None else f' (fitness {fitness:.6g})'
        what = 'fused estimate after' if self.topic == TOPICS[1] else 'estimate for'
        self.get_logger().info(
            f'{what} the window ending at {stamp:.3f} s: lift-curve slope dC_L/dalpha = '
            f'a12 + a21 = {estimate.lift_curve_slope:.6g} +/- '
            f'{estimate.lift_curve_slope_std:.2g} 1/deg{fitness_text}{extra}')


def main(args=None):
    """Run the example listener (``ros2 run reentry_id_ros estimate_listener``).

    The ros2/demos form: rclpy is shut down however the node ends, and a signal (Ctrl-C, or the
    context shut down from outside) is a normal end, status 0; a bad parameter is status 2.
    """
    rclpy.init(args=args)
    try:
        node = EstimateListener()
        try:
            rclpy.spin(node)
        except RuntimeError:    # RCLError: the signal shut rclpy down while the executor made
            if rclpy.ok():      # its wait set (ros2/rclpy#398; ros2cli catches it too)
                raise
        finally:
            node.destroy_node()
    except ParameterException as exc:
        # rclpy's text: '<what>: <name>'; a refused value's <what> ends 'Reason: <our reason>'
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
