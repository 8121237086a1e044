"""What every reentry_id node shares: validated parameters, the start, counted rejections.

Each node's ``main`` is the one of the ROS 2 demos (ros2/demos, ``demo_nodes_py``, jazzy)::

    node = start_node(SimulatorNode, args)     # rclpy.init, the node (None: bad parameter)
    try:
        rclpy.spin(node)                       # or spin_until_future_complete(node, node.done)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()                    # the node finishes its work here
        rclpy.try_shutdown()

rclpy's own signal handlers stop the spin: SIGINT and SIGTERM shut the context down (and SIGINT
raises KeyboardInterrupt), so ``spin`` returns or raises between two callbacks. Each node does
its periodic work in timers or on its own worker thread, and finishes what it holds in its
``destroy_node`` (the recorder closes its bag, the identifier stops LFPIO at its next
iteration), within 2 s of the signal (docs/nodes.md). :class:`ReentryNode` only adds the
parameters: each is declared from a :class:`ParameterSpec` with a descriptor; a value that is
out of range, of the wrong type or otherwise invalid stops the node at start with one line
``<node>: error: parameter <name>: <reason>`` and exit status 2, and is refused on set with
the reason (``SetParametersResult(successful=False, reason=...)``).

Exit status: 0 done or stopped by a signal, 1 failed at run time, 2 bad configuration.
"""
import atexit
import faulthandler
import math
import os
import signal
import sys
import threading
from dataclasses import dataclass
from typing import Any, Callable, Optional, Sequence

import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.node import Node

from reentry_id_ros.io import messages
from reentry_id_ros.nodes.processes import use_fastdds_profiles

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_CONFIGURATION = 2
#: Period of the /diagnostics status, s (diagnostic_updater's default).
DIAGNOSTICS_PERIOD_S = 1.0
#: Longest wait for a node's last status to be acknowledged (:meth:`Diagnostics.publish`), s.
LAST_STATUS_DELIVERY_S = 1.0
#: A node process whose teardown (destroy_node until its end) takes longer has hung, s.
TEARDOWN_WATCHDOG_S = 5.0


class StartupError(Exception):
    """The node cannot start; ``str()`` is a one-line reason."""


# --- parameters ------------------------------------------------------------------------------
@dataclass
class ParameterSpec:
    """One declared parameter: default, documentation, range or choices, and extra checks.

    ``low``/``high`` become a FloatingPointRange or IntegerRange (both ends included, checked
    by rclpy); ``choices`` (strings) and ``check(value) -> reason or None`` are checked here, at
    start and on every set. ``read_only`` parameters can only be given at start.
    """

    name: str
    default: Any
    description: str
    low: Optional[float] = None
    high: Optional[float] = None
    choices: Optional[Sequence[str]] = None
    read_only: bool = False
    check: Optional[Callable[[Any], Optional[str]]] = None
    constraints: str = ''
    #: For an empty-list default: the rclpy Parameter.Type to declare (e.g. STRING_ARRAY).
    array_type: Any = None

    def descriptor(self):
        """Return the ParameterDescriptor of this parameter."""
        constraints = self.constraints
        if self.choices is not None:
            constraints = ' '.join(filter(None, [f'one of: {", ".join(self.choices)}.',
                                                 constraints]))
        descriptor = ParameterDescriptor(description=self.description, read_only=self.read_only,
                                         additional_constraints=constraints)
        if self.low is not None or self.high is not None:
            if isinstance(self.default, bool):
                raise TypeError(f'{self.name}: a boolean parameter has no range')
            if isinstance(self.default, int):
                descriptor.integer_range = [IntegerRange(
                    from_value=int(self.low), to_value=int(self.high), step=1)]
            else:
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(self.low), to_value=float(self.high), step=0.0)]
        return descriptor

    def reason(self, value):
        """Return why ``value`` is not acceptable (None if it is); ranges are rclpy's job."""
        if isinstance(value, float) and not math.isfinite(value):
            return f'{value} is not a finite number'
        if isinstance(value, (list, tuple)) and any(
                isinstance(v, float) and not math.isfinite(v) for v in value):
            return f'{list(value)} holds a non-finite number'
        if self.choices is not None and value not in self.choices:
            return f'{value!r} is not one of {", ".join(self.choices)}'
        if self.check is not None:
            return self.check(value)
        return None


class ReentryNode(Node):
    """A Node whose parameters come from :class:`ParameterSpec` lists, checked at start and set.

    A subclass gives its node name and parameter specs in the class statement,
    ``class SimulatorNode(ReentryNode, name='simulator', specs=SPECS)``; the declared values
    are in ``self.params`` (name -> value) once ``super().__init__()`` returns.
    """

    NODE_NAME = None
    SPECS = ()

    def __init_subclass__(cls, name=None, specs=(), **kwargs):
        """Record the node name and the parameter specs of a node class (PEP 487)."""
        super().__init_subclass__(**kwargs)
        cls.NODE_NAME = name
        cls.SPECS = tuple(specs)

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self._specs = {}
        self._on_set_hooks = []
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._parameters_were_set)
        self.params = self.declare_specs(self.SPECS)

    def declare_specs(self, specs):
        """Declare every spec; return name -> value. Raises StartupError on a bad value."""
        values = {}
        self._specs.update((spec.name, spec) for spec in specs)
        for spec in specs:
            default = spec.default
            if spec.array_type is not None and not default:
                default = spec.array_type      # typed, no value: rclpy cannot type []
            try:
                parameter = self.declare_parameter(spec.name, default, spec.descriptor())
            except InvalidParameterTypeException as exc:
                hint = ' (write e.g. 5.0, not 5, for a floating-point parameter)' \
                    if isinstance(spec.default, float) else ''
                raise StartupError(f'parameter {spec.name}: '
                                   f'{_exception_text(exc, spec.name)}{hint}') from None
            except (InvalidParameterValueException, ParameterException) as exc:
                raise StartupError(f'parameter {spec.name}: '
                                   f'{_exception_text(exc, spec.name)}') from None
            value = parameter.value
            values[spec.name] = spec.default if value is None else value
        return values

    def on_parameters_set(self, hook):
        """Register ``hook(name, value)``, called after a declared parameter was set."""
        self._on_set_hooks.append(hook)

    def _check_parameters(self, parameters):
        for parameter in parameters:
            spec = self._specs.get(parameter.name)
            if spec is None:
                continue
            reason = spec.reason(parameter.value)
            if reason is not None:
                return SetParametersResult(successful=False,
                                           reason=f'{parameter.name}: {reason}')
        reason = self.check_combination({p.name: p.value for p in parameters})
        if reason is not None:
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _parameters_were_set(self, parameters):
        for parameter in parameters:
            if parameter.name in self._specs:
                for hook in self._on_set_hooks:
                    hook(parameter.name, parameter.value)

    def check_combination(self, changed):
        """Return why the ``changed`` values do not fit the others (None if they do)."""
        return None

    @property
    def exit_status(self):
        """Return the exit status: the result of ``done`` once it is set, else 0 (stopped)."""
        return self.done.result() if self.done.done() else EXIT_OK

    def current(self, name, changed=None):
        """Return the value of ``name`` from ``changed`` if there, else the declared one."""
        if changed is not None and name in changed:
            return changed[name]
        if self.has_parameter(name):
            value = self.get_parameter(name).value
            if value is not None:
                return value
        return self._specs[name].default


def _exception_text(exc, name):
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    # rclpy appends ': <name>' to its messages; the caller names the parameter already.
    return text[:-len(name) - 2] if text.endswith(f': {name}') else text


def topic_list_check(known_topics):
    """Return a ``check`` for a list of topics that must be non-empty, unique and known."""
    def check(topics):
        if not topics:
            return 'the list of topics is empty'
        if len(set(topics)) != len(topics):
            return f'{list(topics)} names a topic twice'
        unknown = [t for t in topics if t not in known_topics]
        if unknown:
            return f'unknown topic(s) {unknown}; known: {", ".join(known_topics)}'
        return None
    return check


# --- start and end ------------------------------------------------------------------------
def start_node(node_class, args=None):
    """``rclpy.init`` and make the node; None (one line on stderr, rclpy shut down) if it cannot.

    The Fast DDS profile (:func:`~.processes.use_fastdds_profiles`) and the OpenMP wait policy
    are set first. A :class:`StartupError` (a bad parameter value, an unusable file) is the
    line ``<node>: error: <reason>``; the caller returns :data:`EXIT_CONFIGURATION`.

    The first SIGINT does not raise KeyboardInterrupt in the middle of a callback or of rclpy's
    own code; rclpy's handler, which calls Python's, still shuts the context down, so the spin
    ends between two callbacks. A second SIGINT raises it (a forced stop).  In the main thread
    only (Python's signal handlers are the main thread's); elsewhere Python's stays.
    """
    use_fastdds_profiles()
    # numba's OpenMP workers spin while idle by default; on a loaded machine (the nodes share
    # the cores) that made a parallel kernel ~30x slower.
    os.environ.setdefault('OMP_WAIT_POLICY', 'PASSIVE')
    if threading.current_thread() is threading.main_thread():
        # before rclpy.init: rclpy's handler chains to this one
        signal.signal(signal.SIGINT, _raise_on_second_sigint)
    rclpy.init(args=args)
    try:
        return node_class()
    except StartupError as exc:
        print(f'{node_class.NODE_NAME}: error: {exc}', file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        return None


def spin_node(node_class, args=None):
    """Start ``node_class`` (:func:`start_node`), spin it until it is done; return the exit status.

    The ros2/demos idiom: spin until the node's ``done`` future completes, a signal
    (KeyboardInterrupt, ExternalShutdownException) ending the spin early; then destroy the node
    and ``try_shutdown``. The status is the node's ``exit_status``
    (:attr:`ReentryNode.exit_status`); :data:`EXIT_CONFIGURATION` when it could not start.
    """
    node = start_node(node_class, args)
    if node is None:
        return EXIT_CONFIGURATION
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        executor.spin_until_future_complete(node.done)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:    # RCLError: the signal shut rclpy down while the executor made its
        if rclpy.ok():      # wait set (ros2/rclpy#398; ros2cli catches it too)
            raise
    finally:
        # the executor first (its guard conditions and the wait-set generator it keeps
        # between spins, which refer to the node's entities), then the node. Once a finished
        # simulator stayed 5 s in rclpy's destroy_when_not_in_use (soak test, busy cores);
        # whether this order prevents that is not established (it is rare)
        executor.shutdown(timeout_sec=0)
        node.destroy_node()
        rclpy.try_shutdown()
    return node.exit_status


def node_process(node_class):
    """Return ``(main, entry_point)`` of the module of ``node_class``, a :class:`ReentryNode`.

    ``main(args=None)`` is the ROS 2 demos' (:func:`spin_node`) and returns the exit status;
    ``entry_point()`` is the process's (``ros2 run``, ``python -m``): ``main()``, then a quick
    exit (:func:`run_as_process`).
    """
    name = node_class.NODE_NAME

    def main(args=None):
        return spin_node(node_class, args)

    def entry_point():
        run_as_process(main)

    main.__doc__ = (f'Run the {name} node (``ros2 run reentry_id_ros {name}``); '
                    'return the exit status.')
    entry_point.__doc__ = (f'Process entry (``ros2 run reentry_id_ros {name}``): ``main()``, '
                           'then a quick exit.')
    return main, entry_point


_sigints = []


def _raise_on_second_sigint(signum, frame):
    _sigints.append(signum)
    if len(_sigints) > 1:
        raise KeyboardInterrupt


_as_process = []


def run_as_process(main):
    """Run ``main()`` as the node process (``ros2 run``, ``python -m``), then exit at once.

    ``main`` is the ROS 2 demos' and returns the exit status; meanwhile the node's
    ``destroy_node`` arms the teardown watchdog (:func:`watch_teardown`), and once ``main``
    returned, :func:`exit_now` ends the process.
    """
    _as_process.append(True)
    exit_now(main())


def watch_teardown():
    """In a node process: end it (status 1, every thread's traceback on stderr) if it hangs.

    Called first in the nodes' ``destroy_node``. faulthandler's watchdog is a thread of its
    own in C, so it fires even while a native call (rclpy's and the DDS's hold the GIL) never
    returns: an identifier once stayed 30 s after its last line (test_nodes.py, loaded
    machine; DDS teardown, docs/nodes.md). No effect when the node is not its own process.
    """
    if _as_process:
        faulthandler.dump_traceback_later(TEARDOWN_WATCHDOG_S, exit=True)


def exit_now(status):
    """End the process with ``status`` once ``main`` returned, without the interpreter's teardown.

    ``main()`` has destroyed the node and shut rclpy down; the atexit handlers run and stdout
    and stderr are flushed, then ``os._exit``. What the interpreter's teardown still does
    (freeing numba's compiled kernels, scipy and every other module) took 0.49-0.63 s of the
    0.52-0.92 s from SIGINT to the identifier's exit with two busy cores, and with four groups
    of nodes stopping at once on them (test/test_node_soak.py) the identifier exited 2.17 s
    after its SIGINT, past the 2 s of docs/nodes.md.
    """
    atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


def steady_clock():
    """Return a steady (wall) clock for timers that pace by wall time, whatever use_sim_time."""
    return Clock(clock_type=ClockType.STEADY_TIME)


# --- diagnostics -----------------------------------------------------------------------------
class Diagnostics:
    """The node's health on /diagnostics: one DiagnosticStatus every DIAGNOSTICS_PERIOD_S s.

    ``report()`` returns ``(level, message, fields)``; :func:`level_of` makes the level and
    message from what went wrong. :meth:`publish` also sends one at once (e.g. at the end).
    """

    def __init__(self, node, report):
        self._node = node
        self._report = report
        topic = messages.DIAGNOSTICS_TOPIC
        self._publisher = node.create_publisher(messages.TOPIC_CLASSES[topic], topic,
                                                messages.qos_profile(topic))
        self._timer = node.create_timer(DIAGNOSTICS_PERIOD_S, self.publish, clock=steady_clock())

    def publish(self, deliver_s=0.0):
        """Publish the status now (nothing once the context is shut down).

        ``deliver_s`` > 0 (a node's last status, before it exits): wait up to that long for
        every subscriber to acknowledge it, so that a busy machine does not lose it.
        """
        if not self._node.context.ok():
            return
        level, message, fields = self._report()
        self._publisher.publish(messages.diagnostics_msg(
            self._node.get_clock().now().to_msg(), self._node.get_name(), level, message,
            fields))
        if deliver_s > 0 and self._publisher.get_subscription_count():
            self._publisher.wait_for_all_acked(Duration(seconds=deliver_s))


def level_of(errors=(), warnings=()):
    """Return (level, message): ERROR if any error, WARN if any warning, else OK.

    ``errors`` and ``warnings`` are texts of what is wrong (empty or None ones are skipped).
    """
    errors, warnings = [e for e in errors if e], [w for w in warnings if w]
    if errors:
        return DiagnosticStatus.ERROR, '; '.join(errors + warnings)
    if warnings:
        return DiagnosticStatus.WARN, '; '.join(warnings)
    return DiagnosticStatus.OK, 'ok'


# --- rejections ----------------------------------------------------------------------------
class RejectionLog:
    """Count rejected messages per kind; log the first of each kind only."""

    def __init__(self, logger, kinds=()):
        self._logger = logger
        self.counts = dict.fromkeys(kinds, 0)

    def add(self, kind, detail, count=1):
        """Count ``count`` rejections of ``kind``; log a warning for the first one."""
        if count <= 0:
            return
        first = self.counts.get(kind, 0) == 0
        self.counts[kind] = self.counts.get(kind, 0) + count
        if first:
            self._logger.warning(f'{detail} ({kind}; further ones are counted, not logged)')

    @property
    def total(self):
        """Return the number of rejections of every kind."""
        return sum(self.counts.values())
