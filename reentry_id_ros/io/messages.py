"""The topic contract: names, types, QoS and conversions between arrays and ROS 2 messages.

Only standard ``common_interfaces`` types are used, so any ROS 2 tool can read the topics:
named vectors travel as ``sensor_msgs/msg/JointState`` (``name`` and ``position`` are parallel
arrays; the names are always carried in the message and readers look values up by name), solver
status as ``diagnostic_msgs/msg/DiagnosticArray``. Every message is stamped with simulation time.
See ``docs/topics.md`` for the table of topics, rates, field names and units.

This module imports ROS message packages and :mod:`rclpy.qos` but never creates a node.
"""
import array
import struct

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from reentry_id_ros.core.model.parameters import (identifiable_sums, N_PARAMETERS, PARAMETER_NAMES,
                                                  SUM_NAMES)
from reentry_id_ros.core.model.telemetry import (INPUT_NAMES, N_IMU_CHANNELS, NS_PER_S,
                                                 STATE_NAMES, WIND_NAMES)

# --- topic names -----------------------------------------------------------------------------
STATES_TOPIC = '/reentry/states'
CONTROLS_TOPIC = '/reentry/controls'
WIND_TOPIC = '/reentry/wind'
IMU_TOPIC = '/reentry/imu'
TRUTH_PARAMETERS_TOPIC = '/reentry/truth_parameters'
ESTIMATED_PARAMETERS_TOPIC = '/reentry/estimated_parameters'
FUSED_PARAMETERS_TOPIC = '/reentry/fused_parameters'
STATUS_TOPIC = '/reentry/identifier/status'
#: An external controller's deflections (elevator, aileron, rudder, deg), stamped with the
#: sample they answer; the simulator applies them at the next sample (docs/control.md).
SURFACE_COMMANDS_TOPIC = '/reentry/surface_commands'
#: The controller's gains, published when they change.
CONTROLLER_GAINS_TOPIC = '/reentry/controller/gains'
CLOCK_TOPIC = '/clock'
#: Where ROS tools (rqt_robot_monitor, diagnostic_aggregator) look for the nodes' health.
DIAGNOSTICS_TOPIC = '/diagnostics'

#: Name of the extra entry that carries the window's best fitness (eq. (15)) in an estimate.
FITNESS_NAME = 'fitness'
#: An estimate: a11..a62, the identifiable sums a12+a21 and a13+a22 (eq. (4)), the fitness.
ESTIMATE_NAMES = PARAMETER_NAMES + SUM_NAMES + (FITNESS_NAME,)

#: Name of the single DiagnosticStatus in every status message.
STATUS_NAME = 'reentry_identifier'
#: Keys the identifier puts in its status (per-kind rejection counts follow as
#: ``rejected_<kind>`` with the kinds of :data:`MESSAGE_ERROR_KINDS`).
STATUS_KEYS = ('window', 'window_start', 'window_end', 'algorithm', 'fitness', 'evaluations',
               'latency_s', 'backlog', 'dropped_windows', 'rejected_samples')

#: ROS type name ('pkg/msg/Type') of each topic.
TOPIC_TYPES = {
    STATES_TOPIC: 'sensor_msgs/msg/JointState',
    CONTROLS_TOPIC: 'sensor_msgs/msg/JointState',
    WIND_TOPIC: 'sensor_msgs/msg/JointState',
    IMU_TOPIC: 'sensor_msgs/msg/Imu',
    TRUTH_PARAMETERS_TOPIC: 'sensor_msgs/msg/JointState',
    ESTIMATED_PARAMETERS_TOPIC: 'sensor_msgs/msg/JointState',
    FUSED_PARAMETERS_TOPIC: 'sensor_msgs/msg/JointState',
    SURFACE_COMMANDS_TOPIC: 'sensor_msgs/msg/JointState',
    CONTROLLER_GAINS_TOPIC: 'sensor_msgs/msg/JointState',
    STATUS_TOPIC: 'diagnostic_msgs/msg/DiagnosticArray',
    CLOCK_TOPIC: 'rosgraph_msgs/msg/Clock',
    DIAGNOSTICS_TOPIC: 'diagnostic_msgs/msg/DiagnosticArray',
}
#: Message class of each topic.
TOPIC_CLASSES = {
    STATES_TOPIC: JointState,
    CONTROLS_TOPIC: JointState,
    WIND_TOPIC: JointState,
    IMU_TOPIC: Imu,
    TRUTH_PARAMETERS_TOPIC: JointState,
    ESTIMATED_PARAMETERS_TOPIC: JointState,
    FUSED_PARAMETERS_TOPIC: JointState,
    SURFACE_COMMANDS_TOPIC: JointState,
    CONTROLLER_GAINS_TOPIC: JointState,
    STATUS_TOPIC: DiagnosticArray,
    CLOCK_TOPIC: Clock,
    DIAGNOSTICS_TOPIC: DiagnosticArray,
}

# --- QoS -------------------------------------------------------------------------------------
# Every topic is reliable and keep_last; the table gives (depth, durability) of each.
#  * Telemetry (states, controls, wind, IMU): reliable, transient_local, keep_last 1000 = 30 s
#    of samples at 33.3 Hz (h = 0.03 s): a subscriber that stalls for a while loses nothing,
#    and one that asks for transient_local (the recorder, the identifier) gets the samples
#    published before its side of the discovery completed (docs/nodes.md, simulator, Start).
#  * Truth parameters: published once; transient_local depth 1 latches it for late joiners
#    (a subscriber must also ask for transient_local to receive the latched sample).
#  * Estimates, fused estimates and status: one per identification window; volatile with
#    depth 100 so a recorder or plotter that stalls keeps every window, not only the latest.
#  * Surface commands: one per sample, answered in lockstep; volatile, depth 100.  Controller
#    gains: on each change, transient_local depth 1 (a late plotter gets the gains in force).
#  * /clock: rclpy's TimeSource subscribes with best effort, depth 1 (rclpy/time_source.py);
#    a reliable publisher matches both that and default (reliable) subscribers, so the
#    publisher offers reliable, volatile, keep_last 1.
#  * /diagnostics: reliable, volatile, keep_last 10, what diagnostic_aggregator takes.
_QOS = {
    STATES_TOPIC: (1000, DurabilityPolicy.TRANSIENT_LOCAL),
    CONTROLS_TOPIC: (1000, DurabilityPolicy.TRANSIENT_LOCAL),
    WIND_TOPIC: (1000, DurabilityPolicy.TRANSIENT_LOCAL),
    IMU_TOPIC: (1000, DurabilityPolicy.TRANSIENT_LOCAL),
    TRUTH_PARAMETERS_TOPIC: (1, DurabilityPolicy.TRANSIENT_LOCAL),
    ESTIMATED_PARAMETERS_TOPIC: (100, DurabilityPolicy.VOLATILE),
    FUSED_PARAMETERS_TOPIC: (100, DurabilityPolicy.VOLATILE),
    SURFACE_COMMANDS_TOPIC: (100, DurabilityPolicy.VOLATILE),
    CONTROLLER_GAINS_TOPIC: (1, DurabilityPolicy.TRANSIENT_LOCAL),
    STATUS_TOPIC: (100, DurabilityPolicy.VOLATILE),
    CLOCK_TOPIC: (1, DurabilityPolicy.VOLATILE),
    DIAGNOSTICS_TOPIC: (10, DurabilityPolicy.VOLATILE),
}


def qos_profile(topic):
    """Return a new :class:`rclpy.qos.QoSProfile` for contract topic ``topic`` (else KeyError)."""
    try:
        depth, durability = _QOS[topic]
    except KeyError:
        raise KeyError(f'{topic!r} is not a topic of the reentry_id contract') from None
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE, durability=durability)


def _duration_yaml(duration, indent):
    ns = duration.nanoseconds if isinstance(duration, Duration) else int(duration)
    sec, nsec = divmod(ns, NS_PER_S)
    return f'{indent}  sec: {sec}\n{indent}  nsec: {nsec}\n'


def offered_qos_profiles_yaml(profiles):
    """Return the ``offered_qos_profiles`` YAML text of one QoSProfile or a list of them.

    The layout is that of rosbag2's channel metadata: a YAML list, one mapping per publisher,
    with the keys history, depth, reliability, durability, deadline, lifespan, liveliness,
    liveliness_lease_duration, avoid_ros_namespace_conventions. Policies are written in the
    numeric (rmw enum) form; rosbag2 Jazzy detects, per profile, the numeric or the string
    form from its ``history`` value (``rosbag2_storage/src/rosbag2_storage/qos.cpp``) and
    reads either. Durations are {sec, nsec}.
    """
    if isinstance(profiles, QoSProfile):
        profiles = [profiles]
    parts = []
    for p in profiles:
        parts.append(
            f'- history: {int(p.history)}\n'
            f'  depth: {int(p.depth)}\n'
            f'  reliability: {int(p.reliability)}\n'
            f'  durability: {int(p.durability)}\n'
            f'  deadline:\n{_duration_yaml(p.deadline, "  ")}'
            f'  lifespan:\n{_duration_yaml(p.lifespan, "  ")}'
            f'  liveliness: {int(p.liveliness)}\n'
            f'  liveliness_lease_duration:\n{_duration_yaml(p.liveliness_lease_duration, "  ")}'
            f'  avoid_ros_namespace_conventions: '
            f'{"true" if p.avoid_ros_namespace_conventions else "false"}\n')
    return ''.join(parts)


def qos_yaml(topic):
    """Return the ``offered_qos_profiles`` YAML of ``topic``'s contract QoS."""
    return offered_qos_profiles_yaml(qos_profile(topic))


# --- time ------------------------------------------------------------------------------------
def time_to_ns(t):
    """Convert simulation time ``t`` (s, float or array) to integer nanoseconds (rounded)."""
    if np.ndim(t) == 0:
        return int(round(float(t) * 1e9))
    return np.rint(np.asarray(t, dtype=float) * 1e9).astype(np.int64)


def ns_to_time(ns):
    """Convert integer nanoseconds (int or int64 array) to simulation time in s."""
    if np.ndim(ns) == 0:
        return int(ns) / 1e9
    return np.asarray(ns, dtype=np.int64) / 1e9


def time_to_stamp(t):
    """Convert simulation time ``t`` (s) to a ``builtin_interfaces/Time`` at ns resolution.

    Goes through integer nanoseconds, so ``t = k * 0.03`` maps to exactly ``k * 30_000_000`` ns
    and ``stamp_to_time`` gives back the double nearest to that value.
    """
    sec, nanosec = divmod(time_to_ns(t), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def stamp_to_ns(stamp):
    """Return a ``builtin_interfaces/Time`` as integer nanoseconds."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def stamp_to_time(stamp):
    """Convert a ``builtin_interfaces/Time`` to simulation time in s."""
    return (stamp.sec * NS_PER_S + stamp.nanosec) / 1e9


def cdr_stamp_ns(data):
    """Return the leading ``builtin_interfaces/Time`` of serialised CDR ``data`` in ns.

    JointState and DiagnosticArray start with their header, whose first field is the stamp;
    rosgraph_msgs/Clock is that Time alone. After the 4-byte encapsulation header (byte 1
    odd: little endian) come int32 sec and uint32 nanosec. Raises ValueError if too short.
    """
    if len(data) < 12:
        raise ValueError(f'{len(data)} bytes is too short for a stamped CDR message')
    fmt = '<iI' if data[1] & 1 else '>iI'
    sec, nanosec = struct.unpack_from(fmt, data, 4)
    return sec * NS_PER_S + nanosec


# --- errors ----------------------------------------------------------------------------------
#: The kinds of :class:`MessageError`.
MESSAGE_ERROR_KINDS = ('length_mismatch', 'missing_name', 'unknown_name', 'duplicate_name',
                       'non_finite')


class MessageError(ValueError):
    """A received named vector that cannot be used; ``kind`` is one of MESSAGE_ERROR_KINDS.

    length_mismatch: ``len(name) != len(position)`` (or of the field read);
    missing_name: an expected name is absent; unknown_name: the message carries a name that is
    not expected; duplicate_name: a name occurs twice; non_finite: a value is NaN or inf.
    """

    def __init__(self, kind, detail):
        if kind not in MESSAGE_ERROR_KINDS:
            raise ValueError(f'unknown MessageError kind {kind!r}')
        super().__init__(f'{kind}: {detail}')
        self.kind = kind
        self.detail = detail


# --- array -> message ------------------------------------------------------------------------
def _doubles(values):
    """Return ``values`` as an ``array('d')`` (the fast path of the generated field setters)."""
    out = array.array('d')
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def _named_vector_msg(t, names, values, expected_length):
    values = np.asarray(values, dtype=np.float64).ravel()
    if values.size != expected_length:
        raise ValueError(f'expected {expected_length} values, got {values.size}')
    msg = JointState()
    msg.header.stamp = time_to_stamp(t)
    msg.name = list(names)
    msg.position = _doubles(values)
    return msg


def states_msg(t, x):
    """Return the JointState for state vector ``x`` (order and units of STATE_NAMES) at ``t``."""
    return _named_vector_msg(t, STATE_NAMES, x, len(STATE_NAMES))


def controls_msg(t, u):
    """Return the JointState for surface deflections ``u`` (elevator, aileron, rudder; deg)."""
    return _named_vector_msg(t, INPUT_NAMES, u, len(INPUT_NAMES))


def surface_commands_msg(t, u):
    """Return the JointState of a controller's deflections ``u`` (deg) answering sample ``t``."""
    return _named_vector_msg(t, INPUT_NAMES, u, len(INPUT_NAMES))


def controller_gains_msg(t, names, gains):
    """Return the JointState of a controller's gains (``names`` parallel to ``gains``.ravel())."""
    return _named_vector_msg(t, names, gains, len(names))


def wind_msg(t, w):
    """Return the JointState for the wind truth ``w`` (order and units of WIND_NAMES)."""
    return _named_vector_msg(t, WIND_NAMES, w, len(WIND_NAMES))


#: Metres per foot (exact, by definition of the international foot).
METRES_PER_FOOT = 0.3048
#: frame_id of the IMU: the vehicle's body axes x forward, y right, z down (FRD, the paper's
#: and eq. (2)'s), named as REP 147 names a body FRD frame (REP 103's base_link is FLU).
IMU_FRAME_ID = 'base_link_frd'


def imu_msg(t, imu, noise_std=None):
    """Return the ``sensor_msgs/Imu`` of IMU sample ``imu`` (6,) at ``t``.

    ``imu``: body-axis specific force, ft/s^2, then p, q, r, rad/s (:mod:`~.core.sensors`).
    ROS messages are SI (REP 103): ``linear_acceleration`` is the specific force in m/s^2
    (ft/s^2 x :data:`METRES_PER_FOOT`), ``angular_velocity`` the body rates in rad/s, both in the
    body FRD axes (:data:`IMU_FRAME_ID`).  ``noise_std`` (6,) the sensor level's 1-sigma per
    channel (same units as ``imu``): the covariances are diag(sigma^2) in the message's units
    (all zero, which the message reads as "unknown", for ideal sensors or None).  No
    orientation is measured: ``orientation_covariance[0] = -1``, as the message comment asks.
    """
    values = np.asarray(imu, dtype=np.float64).ravel()
    if values.size != N_IMU_CHANNELS:
        raise ValueError(f'expected {N_IMU_CHANNELS} IMU values, got {values.size}')
    std = np.zeros(N_IMU_CHANNELS) if noise_std is None \
        else np.asarray(noise_std, dtype=np.float64).ravel()
    if std.size != N_IMU_CHANNELS:
        raise ValueError(f'expected {N_IMU_CHANNELS} IMU noise levels, got {std.size}')
    msg = Imu()
    msg.header.stamp = time_to_stamp(t)
    msg.header.frame_id = IMU_FRAME_ID
    force = values[:3] * METRES_PER_FOOT
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = \
        (float(v) for v in force)
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = \
        (float(v) for v in values[3:])
    orientation = np.zeros(9)
    orientation[0] = -1.0
    msg.orientation_covariance = _doubles(orientation)
    msg.linear_acceleration_covariance = _doubles(
        np.diag((std[:3] * METRES_PER_FOOT) ** 2).ravel())
    msg.angular_velocity_covariance = _doubles(np.diag(std[3:] ** 2).ravel())
    return msg


def parameters_msg(t, params, fitness=None, std=None, sum_std=None):
    """Return the JointState for parameters a11..a62 (eq. (4)), optionally with fitness and std.

    The truth (``fitness`` None): ``name`` a11..a62 and their values. An estimate (``fitness``
    given): ``name`` :data:`ESTIMATE_NAMES`, i.e. a11..a62, then the identifiable sums
    'a12+a21' (the lift-curve slope, 1/deg) and 'a13+a22' with their values computed from
    ``params``, then 'fitness' (eq. (15)). ``effort``, when ``std`` is given, holds the 1-sigma
    standard error of each entry: inf for a parameter the window does not determine (a12, a21,
    a13, a22, whose sums alone are determined), the sums' own standard errors ``sum_std`` (from
    the information matrix of the sum; NaN when not given), NaN for the fitness; else it is
    empty. ``t`` is the stamp: the window end for an estimate, the first sample for the truth.
    """
    params = np.asarray(params, dtype=np.float64).ravel()
    if params.size != N_PARAMETERS:
        raise ValueError(f'expected {N_PARAMETERS} parameters, got {params.size}')
    msg = JointState()
    msg.header.stamp = time_to_stamp(t)
    if fitness is None:
        msg.name = list(PARAMETER_NAMES)
        msg.position = _doubles(params)
    else:
        msg.name = list(ESTIMATE_NAMES)
        msg.position = _doubles(np.concatenate([params, identifiable_sums(params),
                                                [float(fitness)]]))
    if std is not None:
        std = np.asarray(std, dtype=np.float64).ravel()
        if std.size != N_PARAMETERS:
            raise ValueError(f'expected {N_PARAMETERS} standard errors, got {std.size}')
        if fitness is not None:
            sum_std = (np.full(len(SUM_NAMES), np.nan) if sum_std is None
                       else np.asarray(sum_std, dtype=np.float64).ravel())
            if sum_std.size != len(SUM_NAMES):
                raise ValueError(f'expected {len(SUM_NAMES)} sum standard errors, '
                                 f'got {sum_std.size}')
            std = np.concatenate([std, sum_std, [np.nan]])
        msg.effort = _doubles(std)
    return msg


def _status_value(value):
    if value is None:
        return ''
    if isinstance(value, (bool, np.bool_)):
        return 'true' if value else 'false'
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, np.integer):
        return str(int(value))
    return str(value)


def status_msg(t, fields, level=DiagnosticStatus.OK, message=''):
    """Return a DiagnosticArray with one DiagnosticStatus 'reentry_identifier' at time ``t``.

    ``fields`` maps keys (see STATUS_KEYS) to values; floats are written with ``repr`` so they
    read back exactly, booleans as 'true'/'false', None as ''. ``level`` is a DiagnosticStatus
    level (bytes, or an int 0..3).
    """
    if isinstance(level, int):
        level = bytes([level])
    status = DiagnosticStatus(level=level, name=STATUS_NAME, message=str(message))
    status.values = [KeyValue(key=str(k), value=_status_value(v)) for k, v in fields.items()]
    msg = DiagnosticArray()
    msg.header.stamp = time_to_stamp(t)
    msg.status = [status]
    return msg


#: ``name`` of a node's DiagnosticStatus on /diagnostics: '<package>: <node name>'.
DIAGNOSTIC_PREFIX = 'reentry_id_ros: '
#: ``hardware_id`` of every status: the vehicle whose flight the nodes fly, record, identify.
HARDWARE_ID = 'winged_cone'


def diagnostics_msg(stamp, node_name, level, message, fields, hardware_id=HARDWARE_ID):
    """Return a DiagnosticArray (header ``stamp``) with the status of node ``node_name``.

    The DiagnosticStatus is named ``reentry_id_ros: <node_name>``; ``fields`` become its
    key/values as in :func:`status_msg`; ``level`` is a DiagnosticStatus level (bytes or int).
    """
    if isinstance(level, int):
        level = bytes([level])
    status = DiagnosticStatus(level=level, name=DIAGNOSTIC_PREFIX + node_name,
                              message=str(message), hardware_id=hardware_id)
    status.values = [KeyValue(key=str(k), value=_status_value(v)) for k, v in fields.items()]
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    msg.status = [status]
    return msg


def status_fields(msg):
    """Return the key/values of the 'reentry_identifier' status in ``msg`` as a str dict."""
    for status in msg.status:
        if status.name == STATUS_NAME:
            return {kv.key: kv.value for kv in status.values}
    raise MessageError('missing_name', f'no DiagnosticStatus named {STATUS_NAME!r}')


def clock_msg(t):
    """Return the ``rosgraph_msgs/Clock`` for simulation time ``t`` (s)."""
    return Clock(clock=time_to_stamp(t))


# --- message -> array ------------------------------------------------------------------------
_index_cache = {}


def _name_index(names, expected_names, optional_names=()):
    """Return indices into ``names`` of each expected name then each optional one (-1: absent).

    Raises MessageError for duplicate, unknown or missing names. Results are cached per
    (names, expected, optional) so the steady state costs one tuple and one dict lookup.
    """
    key = (tuple(names), expected_names, optional_names)
    index = _index_cache.get(key)
    if index is not None:
        return index
    names = key[0]
    position = {}
    for i, name in enumerate(names):
        if name in position:
            raise MessageError('duplicate_name', f'{name!r} occurs more than once')
        position[name] = i
    allowed = set(expected_names) | set(optional_names)
    unknown = [n for n in names if n not in allowed]
    if unknown:
        raise MessageError('unknown_name', f'unexpected name(s) {unknown}')
    missing = [n for n in expected_names if n not in position]
    if missing:
        raise MessageError('missing_name', f'missing name(s) {missing}')
    index = np.array([position[n] for n in expected_names]
                     + [position.get(n, -1) for n in optional_names], dtype=np.intp)
    if len(_index_cache) > 256:
        _index_cache.clear()
    _index_cache[key] = index
    return index


def _field_values(msg, field, n_names):
    data = getattr(msg, field)
    if isinstance(data, array.array) and data.typecode == 'd':
        values = np.frombuffer(data, dtype=np.float64)
    else:
        values = np.asarray(data, dtype=np.float64)
    if values.size != n_names:
        raise MessageError('length_mismatch',
                           f'{n_names} names but {values.size} values in {field!r}')
    return values


def read_named_vector(msg, expected_names, field='position', allow_non_finite=False):
    """Return the values of ``expected_names`` from a JointState, looked up by name.

    The order of the names in the message may differ from ``expected_names``; the result is in
    the order of ``expected_names`` (a new float64 array). Raises :class:`MessageError` of kind
    length_mismatch, duplicate_name, unknown_name, missing_name or non_finite.
    """
    expected_names = tuple(expected_names)
    values = _field_values(msg, field, len(msg.name))
    index = _name_index(msg.name, expected_names)
    out = values[index]
    if not allow_non_finite and not np.isfinite(out).all():
        bad = [expected_names[i] for i in np.flatnonzero(~np.isfinite(out))]
        raise MessageError('non_finite', f'non-finite value(s) for {bad}')
    return out


def read_imu(msg):
    """Return the IMU sample (6,) of a ``sensor_msgs/Imu`` in the units of :func:`imu_msg`'s input.

    Specific force back to ft/s^2 (m/s^2 / :data:`METRES_PER_FOOT`), then p, q, r rad/s.
    Raises :class:`MessageError` ``non_finite`` for a NaN or inf value.
    """
    a, w = msg.linear_acceleration, msg.angular_velocity
    out = np.array([a.x, a.y, a.z, w.x, w.y, w.z], dtype=np.float64)
    out[:3] /= METRES_PER_FOOT
    if not np.isfinite(out).all():
        raise MessageError('non_finite', 'non-finite IMU value')
    return out


def read_imu_noise_std(msg):
    """Return the 1-sigma (6,) an IMU message's covariance diagonals state, in ft/s^2 and rad/s."""
    acceleration = np.diag(np.reshape(np.asarray(msg.linear_acceleration_covariance), (3, 3)))
    rates = np.diag(np.reshape(np.asarray(msg.angular_velocity_covariance), (3, 3)))
    return np.concatenate([np.sqrt(np.maximum(acceleration, 0.0)) / METRES_PER_FOOT,
                           np.sqrt(np.maximum(rates, 0.0))])


def read_parameters(msg):
    """Return ``(params, fitness, std)`` from a parameters JointState (see parameters_msg).

    Looked up by name, so the order of the entries does not matter, and an estimate without the
    sums (recorded before they were added) reads as well. ``fitness`` is None when the message
    has no 'fitness' entry; ``std`` is None when ``effort`` is empty (inf and NaN entries are
    kept: undetermined and unavailable standard errors).
    """
    values = _field_values(msg, 'position', len(msg.name))
    index = _name_index(msg.name, PARAMETER_NAMES, SUM_NAMES + (FITNESS_NAME,))
    params = values[index[:N_PARAMETERS]]
    fitness = None if index[-1] < 0 else float(values[index[-1]])
    if not np.isfinite(params).all() or (fitness is not None and not np.isfinite(fitness)):
        raise MessageError('non_finite', 'non-finite parameter or fitness value')
    std = None
    if len(msg.effort):
        std = _field_values(msg, 'effort', len(msg.name))[index[:N_PARAMETERS]]
    return params, fitness, std


def read_sums(msg):
    """Return ``(sums, sum_std)`` of an estimate: the entries 'a12+a21', 'a13+a22' by name.

    ``sums`` (2,) in the order of :data:`~reentry_id_ros.core.model.parameters.SUM_NAMES`, or None
    when the message does not carry them; ``sum_std`` (2,) their standard errors, or None when
    ``effort`` is empty. Raises :class:`MessageError` like :func:`read_parameters`.
    """
    values = _field_values(msg, 'position', len(msg.name))
    index = _name_index(msg.name, PARAMETER_NAMES, SUM_NAMES + (FITNESS_NAME,))
    sums_index = index[N_PARAMETERS:N_PARAMETERS + len(SUM_NAMES)]
    if np.any(sums_index < 0):
        return None, None
    sums = values[sums_index]
    if not np.isfinite(sums).all():
        raise MessageError('non_finite', 'non-finite identifiable sum')
    sum_std = None
    if len(msg.effort):
        sum_std = _field_values(msg, 'effort', len(msg.name))[sums_index]
    return sums, sum_std


def read_estimate_by_name(msg):
    """Return ``(values, std)`` of an estimate as dicts by name: a11..a62 and the sums.

    ``std`` is empty when the estimate carries no standard errors (inf: undetermined, kept).
    Raises :class:`MessageError` like :func:`read_parameters`.
    """
    params, _, std = read_parameters(msg)
    sums, sum_std = read_sums(msg)
    if sums is None:
        sums, sum_std = identifiable_sums(params), None
    values = dict(zip(PARAMETER_NAMES + SUM_NAMES, np.concatenate([params, sums]).tolist()))
    errors = {}
    if std is not None:
        errors = dict(zip(PARAMETER_NAMES, std.tolist()))
        if sum_std is not None:
            errors.update(zip(SUM_NAMES, sum_std.tolist()))
    return values, errors
