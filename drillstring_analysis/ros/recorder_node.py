"""``mcap_recorder``: every topic of the graph into one MCAP file in rosbag2's layout.

    ros2 run drillstring_vibration mcap_recorder                   # all topics -> runs/<start>.mcap
    ros2 run drillstring_vibration mcap_recorder --ros-args -p output:=run.mcap \\
        -p topics:="['/drillstring/modal_state', '/drillstring/model']" -p compression:=lz4

Topics are discovered as they appear (``get_topic_names_and_types`` polled every
``discovery_period_s``) and subscribed with ``raw=True``: the CDR bytes are written as received.
The subscription QoS is matched to the publishers as rosbag2 does (reliable / transient-local
only when every publisher offers it), so latched topics such as ``/drillstring/model`` are
recorded. File layout, flushing and failure handling: :mod:`drillstring_analysis.recording.mcap`.

The subscriptions belong to a second node (``drillstring_recorder_capture``, no parameter
services, no rosout) that no executor spins; a 10 ms timer of the main node takes every
message that arrived (``take_message``, in C), orders the batch by receive time and writes it.
An executor round per message costs about 80 µs in rclpy, which is what limits a Python
recorder at 5,000 messages/s (bench/recorder.py).

Health on ``/diagnostics`` as ``drillstring_recorder: recording``. A write failure (disk full,
unwritable path) is reported there (ERROR) and in the log; the node then exits with status 1,
leaving what was written readable. SIGINT/SIGTERM write the summary and index and exit 0.
"""
from __future__ import annotations

import re
import sys
import time
from dataclasses import replace
from pathlib import Path

import rclpy
import rclpy.logging

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile

from drillstring_sim import interface
from drillstring_sim.parameters import ParameterSpec
from drillstring_sim.ros.support import (DEFAULT_QOS, ERROR, OK, WARN, declare_parameters, diagnostic_array,
                                         diagnostic_status, qos_profile, spin_nodes)

from drillstring_analysis.recording.mcap import (COMPRESSION, BagWriter, RecordingError, message_class,
                                                 qos_dict, qos_for_offers)

NODE_NAME = 'drillstring_recorder'
#: Period of taking the received messages [s] (at most 5 % of flush_period_s).
DRAIN_PERIOD_S = 0.01
#: Messages taken from one subscription per drain, so one busy topic cannot starve the rest.
MAX_TAKE_PER_DRAIN = 5000
TASK = 'recording'

PARAMETERS = (
    ParameterSpec('output', '', 'MCAP file to write; empty: runs/<node start, UTC>.mcap',
                  read_only=True, read_only_reason='the file is opened at start'),
    ParameterSpec('compression', 'zstd', 'chunk compression', choices=tuple(COMPRESSION),
                  read_only=True, read_only_reason='the file is opened at start'),
    ParameterSpec('flush_period_s', 1.0, 'longest time a message waits in an open chunk '
                  '(what a crash can lose)', unit='s', low=0.05, high=60.0, read_only=True),
    ParameterSpec('exclude_regex', '', 'topics matching this regular expression are not recorded',
                  read_only=True),
    ParameterSpec('discovery_period_s', 0.5, 'how often the graph is polled for new topics',
                  unit='s', low=0.05, high=60.0, read_only=True),
    ParameterSpec('queue_depth', 1000, 'subscription history depth of best-effort topics (reliable: keep all)',
                  unit='messages',
                  low=1, high=100000, read_only=True),
)


def offered_qos(profile: QoSProfile) -> dict:
    """A publisher's QoS in rosbag2's YAML form (rclpy's policy names, lower case: 'unknown'
    for a policy rclpy does not know)."""
    return qos_dict(profile.history.name.lower(), profile.depth, profile.reliability.name.lower(),
                    profile.durability.name.lower(), deadline_ns=profile.deadline.nanoseconds,
                    lifespan_ns=profile.lifespan.nanoseconds, liveliness=profile.liveliness.name.lower(),
                    liveliness_lease_ns=profile.liveliness_lease_duration.nanoseconds,
                    avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


def subscription_qos(offers: list[dict], depth: int) -> QoSProfile:
    """The strictest QoS every publisher can serve (:func:`qos_for_offers`).

    Reliable topics are subscribed with KEEP_ALL history (rosbag2: keep-last 10), so a recorder
    that falls behind for a moment loses nothing: the samples wait in its reader queue.
    """
    spec = qos_for_offers(offers, depth)
    return qos_profile(replace(spec, history='keep_all') if spec.reliability == 'reliable' else spec)


def _unused(_msg):
    raise AssertionError('the capture node is never spun')   # messages are taken by _drain


def _arrival(item) -> int:
    return item[0]


def default_output(start: float) -> Path:
    return Path('runs') / (time.strftime('%Y%m%dT%H%M%SZ', time.gmtime(start)) + '.mcap')


class McapRecorder(Node):
    """The recorder node: discovery, raw subscriptions, the :class:`BagWriter`, diagnostics."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._started = time.time()
        self.params = declare_parameters(self, PARAMETERS)
        topics = self.declare_parameter(
            'topics', Parameter.Type.STRING_ARRAY, ParameterDescriptor(
                type=ParameterType.PARAMETER_STRING_ARRAY, read_only=True,
                description='topics to record; not set or empty: every topic of the graph')).value
        self._wanted = {t for t in topics or () if t}
        try:
            self._exclude = re.compile(self.params['exclude_regex']) if self.params['exclude_regex'] else None
        except re.error as err:
            raise ValueError(f'parameter exclude_regex: not a regular expression ({err})') from None
        self._diagnostics = self.create_publisher(
            type(diagnostic_array(self.get_clock().now().to_msg())), interface.DIAGNOSTICS, DEFAULT_QOS)
        self._recorded: dict[str, object] = {}
        self._refused: set[str] = set()
        self._bytes = 0
        self.writer = None
        output = Path(self.params['output']) if self.params['output'] else default_output(self._started)
        try:
            self.writer = BagWriter(output, self.params['compression'], self.params['flush_period_s'])
        except RecordingError as err:
            self._fail(err)
        self._capture = None
        try:
            self._start_capture()
        except BaseException:   # a signal during start-up (bringup): the file still gets its summary
            self.close()
            raise

    def _start_capture(self):
        self.get_logger().info(f'recording to {self.writer.path} ({self.params["compression"]}, '
                               f'chunks closed every {self.params["flush_period_s"]} s)')
        self.create_timer(self.params['discovery_period_s'], self._discover)
        # The subscriptions live on a node no executor spins: one timer takes what arrived on
        # all of them (a C call per message instead of an executor round per message, ~4x less
        # CPU at 5,000 messages/s) and closes chunks that are due.
        self._capture = rclpy.create_node(NODE_NAME + '_capture', context=self.context,
                                          start_parameter_services=False, enable_rosout=False)
        self.create_timer(min(DRAIN_PERIOD_S, 0.05 * self.params['flush_period_s']), self._drain)
        # Publishers of nodes built before this one in the same process (bringup) are in the
        # graph already: subscribed now, their first messages are recorded.
        self._discover()
        self.create_timer(1.0, self._publish_diagnostics)

    # -- discovery --
    def _records(self, topic: str) -> bool:
        if self._wanted and topic not in self._wanted:
            return False
        return not (self._exclude and self._exclude.search(topic))

    def _discover(self):
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or topic in self._refused or not self._records(topic):
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue   # only our own or other subscribers so far
            if len(types) != 1:
                self._refuse(topic, f'{len(types)} types on one topic ({", ".join(types)})')
                continue
            self._subscribe(topic, types[0], publishers)

    def _refuse(self, topic: str, why: str):
        self._refused.add(topic)
        self.get_logger().warning(f'not recording {topic}: {why}')

    def _subscribe(self, topic: str, type_name: str, publishers):
        try:
            msg_class = message_class(type_name)
        except (ImportError, AttributeError, ValueError) as err:
            self._refuse(topic, f'type {type_name} not importable ({err})')
            return
        offers = [offered_qos(p.qos_profile) for p in publishers]
        try:
            self.writer.add_topic(topic, type_name, offers, str(publishers[0].topic_type_hash))
        except RecordingError as err:
            self._fail(err)
        qos = subscription_qos(offers, self.params['queue_depth'])
        self._recorded[topic] = self._capture.create_subscription(msg_class, topic, _unused, qos, raw=True)
        self.get_logger().info(f'recording {topic} [{type_name}] '
                               f'({qos.reliability.name.lower()}, {qos.durability.name.lower()})')

    # -- data --
    def _take(self) -> list:
        """Everything the subscriptions hold, in order of arrival: (receive time [ns], topic, CDR)."""
        batch = []
        for topic, sub in self._recorded.items():
            with sub.handle:
                for _ in range(MAX_TAKE_PER_DRAIN):
                    taken = sub.handle.take_message(sub.msg_type, True)
                    if taken is None:
                        break
                    data, info = taken
                    batch.append((info.get('received_timestamp') or time.time_ns(), topic, data))
        batch.sort(key=_arrival)
        return batch

    def _drain(self):
        try:
            for received, topic, data in self._take():
                self.writer.write(topic, data, received)
                self._bytes += len(data)
            self.writer.flush_if_due()
        except RecordingError as err:
            self._fail(err)

    # -- health --
    def _status(self, level: int, message: str):
        values = {'messages': self.writer.message_count if self.writer else 0,
                  'topics': len(self._recorded), 'bytes': self._bytes,
                  'output': str(self.writer.path) if self.writer else self.params['output'],
                  'elapsed_s': time.time() - self._started}
        return diagnostic_status(NODE_NAME, TASK, level, message, values)

    def _publish_diagnostics(self):
        if self.writer is None or self.writer.error is not None:
            return
        level, message = (OK, f'recording {len(self._recorded)} topics') if self._recorded \
            else (WARN, 'no topic to record yet')
        self._diagnostics.publish(diagnostic_array(self.get_clock().now().to_msg(), self._status(level, message)))

    def _fail(self, err: RecordingError):
        """Report a write failure (log, /diagnostics) and end the node with it."""
        self.get_logger().error(f'recording stopped: {err.strerror}')
        deadline = time.monotonic() + 3.0   # give a monitoring subscriber the chance to match
        while self._diagnostics.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        status = self._status(ERROR, f'recording stopped: {err.strerror}')
        for _ in range(4):   # /diagnostics is volatile: repeat it while late subscribers match
            self._diagnostics.publish(diagnostic_array(self.get_clock().now().to_msg(), status))
            time.sleep(0.2)
        raise err

    def close(self):
        """Summary and index (the file is complete); called on SIGINT/SIGTERM and on failure."""
        if self.writer is not None and not self.writer.closed:
            if self.writer.error is None:
                try:
                    for received, topic, data in self._take():   # what arrived since the last drain
                        self.writer.write(topic, data, received)
                except Exception:  # noqa: BLE001 - handles gone at shutdown, or the disk: close anyway
                    pass
            self.writer.close()
            if self._capture is not None:
                self._capture.destroy_node()
            # after a signal the node's context is shut down: log without the /rosout publisher
            rclpy.logging.get_logger('mcap_recorder').info(f'wrote {self.writer.message_count} messages on '
                                   f'{len(self.writer.topics)} topics to {self.writer.path}')


def main(args=None) -> int:
    try:
        return spin_nodes(lambda: [McapRecorder()], args)
    except RecordingError:
        return 1   # already in the log and on /diagnostics


if __name__ == '__main__':
    sys.exit(main())
