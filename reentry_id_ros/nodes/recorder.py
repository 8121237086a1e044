"""The recorder node: contract topics, serialised CDR in, a rosbag2 bag folder (MCAP) out.

Subscribes ``topics`` with raw subscriptions (the serialised CDR is written as received, never
decoded) and each topic's contract QoS (``messages.qos_profile``: the latched truth is
received even when the recorder joins late), and writes through
:class:`~reentry_id_ros.io.bag.BagWriter`. The log time of a message is its header stamp
(simulation time), read from the first 12 bytes of the CDR (/clock: the clock value itself).

Files: the bag folder ``<output_dir>/<bag_name>/`` as ``ros2 bag record -s mcap -o NAME``
writes it: ``<bag_name>_0.mcap`` and, with splitting (``max_bag_size`` bytes of messages or
``max_bag_duration`` s of log time per file), ``<bag_name>_1.mcap``, ..., each new file
starting with the last message of every latched topic (transient local, depth 1) so that it
holds the truth parameters too; ``metadata.yaml`` (``io.metadata.write_bag_metadata``) is
written when the recording closes. Every ``flush_period`` s the chunk in progress is closed
and the file flushed, so a recorder killed with SIGKILL leaves a file readable up to its last flush
(``reentry-id recover`` makes it a complete bag). On SIGINT or SIGTERM it takes what is still
queued (up to 1 s), writes the summary, closes the file and writes metadata.yaml. Nothing
received is dropped: received and written counts per topic are logged at the end and stored in
each file's ``reentry_id_recorder`` metadata record; its health is on /diagnostics.
"""
import json
import os
import time
from datetime import datetime, timezone
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.qos import DurabilityPolicy
from rclpy.task import Future

from reentry_id_ros.io import messages
from reentry_id_ros.io.bag import BagError, BagWriter
from reentry_id_ros.io.folder import bag_file_path
from reentry_id_ros.io.metadata import write_bag_metadata
from reentry_id_ros.nodes.common import (Diagnostics, EXIT_FAILURE, EXIT_OK,
                                         LAST_STATUS_DELIVERY_S, level_of, node_process,
                                         ParameterSpec, ReentryNode, RejectionLog, StartupError,
                                         steady_clock, topic_list_check, watch_teardown)

NODE_NAME = 'recorder'
#: Recorded unless ``topics`` says otherwise (/clock is not: it repeats the stamps).
DEFAULT_TOPICS = (messages.STATES_TOPIC, messages.CONTROLS_TOPIC, messages.WIND_TOPIC,
                  messages.IMU_TOPIC, messages.TRUTH_PARAMETERS_TOPIC,
                  messages.ESTIMATED_PARAMETERS_TOPIC, messages.FUSED_PARAMETERS_TOPIC,
                  messages.STATUS_TOPIC)
#: Name of the metadata record with the recorder's counts.
COUNTS_METADATA_NAME = 'reentry_id_recorder'
#: At shutdown: take what is queued until nothing came for DRAIN_QUIET_S (at most DRAIN_S), s.
DRAIN_S = 1.0
DRAIN_QUIET_S = 0.1


def _bag_name_check(name):
    if name and (os.sep in name or name in ('.', '..') or name.startswith('-')):
        return f'{name!r} is not a plain file name'
    return None


def _not_empty(text):
    return None if text else 'must not be empty'


SPECS = (
    ParameterSpec('topics', list(DEFAULT_TOPICS), 'Topics to record; any of the contract topics '
                  '(docs/topics.md).', read_only=True,
                  check=topic_list_check(tuple(messages.TOPIC_TYPES))),
    ParameterSpec('output_dir', 'bags', 'Directory in which the bag folder is created; it '
                  'must exist and be writable unless create_output_dir is true.',
                  read_only=True, check=_not_empty),
    ParameterSpec('create_output_dir', False, 'Create output_dir (with parents) when missing.',
                  read_only=True),
    ParameterSpec('bag_name', '', 'Name of the bag folder <output_dir>/<bag_name>/ and its '
                  'files <bag_name>_<k>.mcap; empty: reentry_<UTC date-time>. An existing '
                  'folder is never overwritten.', read_only=True, check=_bag_name_check),
    ParameterSpec('max_bag_size', 0, 'Start a new file after this many bytes of messages '
                  '(0: never).', low=0, high=2 ** 62, read_only=True),
    ParameterSpec('max_bag_duration', 0.0, 'Start a new file when the current one spans this '
                  'many s of log (simulation) time (0: never).', low=0.0, high=1e9,
                  read_only=True),
    ParameterSpec('flush_period', 1.0, 'Close the chunk in progress and flush the file every '
                  'this many s of wall time.', low=0.01, high=3600.0),
    ParameterSpec('chunk_size', 256 * 1024, 'MCAP chunk size, bytes.', low=1024,
                  high=64 * 1024 * 1024, read_only=True),
    ParameterSpec('compression', 'none', 'Chunk compression.', choices=('none', 'zstd', 'lz4'),
                  read_only=True),
)


class RecorderNode(ReentryNode, name=NODE_NAME, specs=SPECS):
    """Record raw CDR messages of the contract topics into ROS 2 MCAP files."""

    def __init__(self):
        super().__init__()
        params = self.params
        self.topics = list(params['topics'])
        self.output_dir = Path(params['output_dir'])
        self._prepare_output_dir(params['create_output_dir'])
        name = params['bag_name'] or 'reentry_' + datetime.now(timezone.utc).strftime(
            '%Y%m%d-%H%M%S')
        self.bag_name = name
        self.folder = self.output_dir / name
        if self.folder.exists():
            raise StartupError(f'{self.folder} exists; it is not overwritten (choose another '
                               'bag_name)')
        try:
            self.folder.mkdir()
        except OSError as exc:
            raise StartupError(f'cannot create {self.folder}: {exc.strerror or exc}') from None
        self.metadata_written = False
        self.splitting = params['max_bag_size'] > 0 or params['max_bag_duration'] > 0
        self.paths = []
        self.received = dict.fromkeys(self.topics, 0)
        # A message counts as written once the chunk holding it reached the file (a flush or
        # the close succeeded); until then it is pending, and lost if the file then fails.
        self.written = dict.fromkeys(self.topics, 0)
        self._pending = dict.fromkeys(self.topics, 0)
        self.repeated = 0
        self._latched = {}
        self._failed = None
        self.done = Future()            # set (exit status 1) when a write fails
        self._file_bytes = 0
        self._file_first_ns = None
        self._last_ns = 0
        self.rejections = RejectionLog(self.get_logger())
        self.writer = None
        try:
            self._open_next_file()
        except StartupError:
            self.folder.rmdir()         # nothing was written into it
            raise
        self.subscriptions_by_topic = {}
        for topic in self.topics:
            qos = messages.qos_profile(topic)
            # Latched: transient local with depth 1 (the truth, published once); the telemetry
            # is transient local too, but for late joiners (docs/topics.md), not latched.
            if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL and qos.depth == 1:
                self._latched[topic] = None
            self.subscriptions_by_topic[topic] = self.create_subscription(
                messages.TOPIC_CLASSES[topic], topic, self._callback(topic), qos, raw=True)
        self._flush_timer = None
        self._start_flush_timer(params['flush_period'])
        self.on_parameters_set(self._parameter_set)
        self.diagnostics = Diagnostics(self, self._health)
        self.get_logger().info(f'recording {", ".join(self.topics)} to {self.folder}/')

    # --- files ---------------------------------------------------------------------------
    def _prepare_output_dir(self, create):
        directory = self.output_dir
        if not directory.exists():
            if not create:
                raise StartupError(f'output_dir {str(directory)!r} does not exist (create it or '
                                   'set create_output_dir:=true)')
            try:
                directory.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise StartupError(f'cannot create output_dir {str(directory)!r}: '
                                   f'{exc.strerror or exc}') from None
        if not directory.is_dir():
            raise StartupError(f'output_dir {str(directory)!r} is not a directory')
        if not os.access(directory, os.W_OK | os.X_OK):
            raise StartupError(f'output_dir {str(directory)!r} is not writable')

    def _next_path(self):
        return bag_file_path(self.folder, len(self.paths))

    def _open_next_file(self):
        path = self._next_path()
        if path.exists():
            message = f'{path} exists; it is not overwritten (choose another bag_name)'
            if self.writer is None:
                raise StartupError(message)
            raise OSError(message)
        compression = None if self.params['compression'] == 'none' \
            else self.params['compression']
        try:
            writer = BagWriter(path, chunk_size=self.params['chunk_size'],
                               compression=compression)
        except OSError as exc:
            if self.writer is None:
                raise StartupError(f'cannot write {path}: {exc.strerror or exc}') from None
            raise
        except ValueError as exc:
            raise StartupError(str(exc)) from None
        for topic in self.topics:
            writer.register(topic, messages.TOPIC_TYPES[topic], messages.qos_profile(topic))
        self.writer = writer
        self.paths.append(path)
        self._file_bytes = 0
        self._file_first_ns = None
        # A new split starts with the latched messages (e.g. the truth parameters).
        for topic, latched in self._latched.items():
            if latched is not None:
                writer.write(topic, latched[0], latched[1])
                self.repeated += 1

    def _close_file(self):
        writer = self.writer
        if writer is None or writer.closed:
            return
        if self._failed is not None:
            writer.close()      # best effort: what reached the file before the failure stays
            return
        writer.add_metadata(COUNTS_METADATA_NAME, {
            'file_index': str(len(self.paths) - 1),
            'received': json.dumps(self.received, sort_keys=True),
            'written': json.dumps(self._confirmed_and_pending(), sort_keys=True),
            'written_this_file': json.dumps(writer.counts, sort_keys=True),
        })
        writer.close()
        self._confirm_pending()

    def _confirmed_and_pending(self):
        return {t: self.written[t] + self._pending[t] for t in self.topics}

    def _confirm_pending(self):
        for topic in self.topics:
            self.written[topic] += self._pending[topic]
            self._pending[topic] = 0

    def _split_if_due(self, stamp_ns):
        if not self.splitting or self._file_first_ns is None:
            return
        size = self.params['max_bag_size']
        duration = self.params['max_bag_duration']
        if (size and self._file_bytes >= size) or \
                (duration and (stamp_ns - self._file_first_ns) / 1e9 >= duration):
            self._close_file()
            self._open_next_file()
            self.get_logger().info(f'continuing in {self.paths[-1]}')

    # --- messages ------------------------------------------------------------------------
    def _callback(self, topic):
        def record(data):
            self.received[topic] += 1
            if self._failed is not None:
                return
            try:
                stamp_ns = messages.cdr_stamp_ns(data)
            except ValueError as exc:
                stamp_ns = self._last_ns
                self.rejections.add('unreadable_stamp', f'{topic}: {exc}; logged at the last '
                                    'stamp')
            if stamp_ns < 0:
                self.rejections.add('negative_stamp', f'{topic}: stamp before 0 s; logged at 0')
                stamp_ns = 0
            try:
                self._split_if_due(stamp_ns)
                self.writer.write(topic, stamp_ns, data)
            except OSError as exc:
                self._fail(f'cannot write {self.paths[-1]}: {exc.strerror or exc}')
                return
            self._pending[topic] += 1
            self._file_bytes += len(data)
            if self._file_first_ns is None:
                self._file_first_ns = stamp_ns
            self._last_ns = stamp_ns
            if topic in self._latched:
                self._latched[topic] = (stamp_ns, bytes(data))
        return record

    def _start_flush_timer(self, period):
        if self._flush_timer is not None:
            self.destroy_timer(self._flush_timer)
        self._flush_timer = self.create_timer(period, self._flush, clock=steady_clock())

    def _flush(self):
        if self.writer is not None and not self.writer.closed and self._failed is None:
            try:
                self.writer.flush()
            except OSError as exc:
                self._fail(f'cannot write {self.paths[-1]}: {exc.strerror or exc}')
                return
            self._confirm_pending()

    def _fail(self, reason):
        self._failed = reason
        self.get_logger().error(reason)
        self.diagnostics.publish(LAST_STATUS_DELIVERY_S)
        self.done.set_result(EXIT_FAILURE)

    def _parameter_set(self, name, value):
        if name == 'flush_period' and self._flush_timer is not None:
            self._start_flush_timer(value)

    def _health(self):
        received, written = sum(self.received.values()), sum(self.written.values())
        level, message = level_of(
            errors=[self._failed],
            warnings=[f'{kind}: {n}' for kind, n in self.rejections.counts.items() if n])
        if level == DiagnosticStatus.OK:
            message = f'recording into {self.paths[-1].name}'
        fields = {'bag': str(self.folder), 'file': self.paths[-1].name,
                  'files': len(self.paths), 'received': received, 'written': written,
                  'pending': received - written}
        fields.update({f'received{t.replace("/", "_")}': n for t, n in self.received.items()})
        fields.update(self.rejections.counts)
        return level, message, fields

    # --- life cycle ----------------------------------------------------------------------
    def _drain(self):
        """Take what the subscriptions still hold: until none came for DRAIN_QUIET_S s.

        Called once the spin is over, when a signal has shut the context down: the executor
        cannot wait any more, but a subscription can still be taken from (what rclpy's
        executor does, ``Subscription.handle.take_message``).
        """
        deadline = time.monotonic() + DRAIN_S
        quiet_until = time.monotonic() + DRAIN_QUIET_S
        subscriptions = list(self.subscriptions_by_topic.values())
        while time.monotonic() < deadline and self._failed is None:
            taken = 0
            for subscription in subscriptions:
                with subscription.handle:
                    message = subscription.handle.take_message(subscription.msg_type, True)
                if message is not None:
                    subscription.callback(message[0])
                    taken += 1
            if taken:
                quiet_until = time.monotonic() + DRAIN_QUIET_S
            elif time.monotonic() >= quiet_until:
                return
            else:
                time.sleep(0.005)

    def destroy_node(self):
        """Take what is queued, close the recording (summary, footer, metadata.yaml), log it."""
        watch_teardown()
        if self._failed is None:
            self._drain()
        try:
            self._close_file()
            if self._failed is None:
                write_bag_metadata(self.folder)
                self.metadata_written = True
        except (OSError, BagError) as exc:
            reason = getattr(exc, 'strerror', None) or exc
            self._failed = self._failed or f'cannot close {self.folder}: {reason}'
            self.get_logger().error(f'cannot close {self.folder}: {reason}')
        self.diagnostics.publish(LAST_STATUS_DELIVERY_S)
        super().destroy_node()
        # Logged once the node is gone (a signal has shut the context down: no /rosout).
        received = sum(self.received.values())
        written = sum(self.written.values())
        verdict = 'all written' if received == written else \
            f'{received - written} NOT written'
        self.get_logger().info(
            f'recorded {written} of {received} received messages ({verdict}) into '
            f'{self.folder}/ ({", ".join(p.name for p in self.paths)}); received '
            + json.dumps(self.received, sort_keys=True) + ' written '
            + json.dumps(self.written, sort_keys=True))
        if not self.metadata_written:
            self.get_logger().error(
                f'the recording {self.folder} was not closed properly (no metadata.yaml); '
                f'run: reentry-id recover {self.folder} --out {self.folder}_recovered')

    @property
    def exit_status(self):
        """Return 1 if a write failed, else 0."""
        return EXIT_FAILURE if self._failed is not None else EXIT_OK


main, entry_point = node_process(RecorderNode)

if __name__ == '__main__':
    entry_point()
