"""
bag_recorder: record ROS 2 topics into a rosbag2 bag (MCAP by default, sqlite3 on request).

Subscriptions are raw (serialized CDR), so no message is decoded or re-encoded. Each topic is
written with its type, message definition and the QoS its publishers offer, so a replay
re-latches transient-local topics such as ``smnac_controller/sw1_state``.

Run::

    bag_recorder --ros-args -p output:=run1 -p storage:=mcap
    bag_recorder --ros-args -p output:=run1 -p "topics:=[odom, cmd_vel]"

SIGINT (Ctrl-C) and SIGTERM stop it cleanly: messages still queued are taken and written,
then the bag is closed (footer, index and ``metadata.yaml``); exit code 0.

A disk that fills up, a file-size limit or an I/O error while recording stops the recording,
never the node: it logs one error line naming the storage file, the cause and what was kept,
closes the bag at the last flush that fits
(:class:`smnac_ros.bag.recovery.CheckpointWriter`; when not even the index fits, the storage
file is left ending at that flush, for :func:`smnac_ros.bag.recovery.recover_bag`), stops
subscribing, and stays up idle reporting ERROR on ``/diagnostics``, so a launch or ``smnac
demo`` keeps the robot's graph running. Stopped after that, it exits with code 1. An output
that cannot be created at all (read-only, no permission, not a directory) is refused at start:
one line, exit code 2. The choice of topics, the failure line and the drain are
:mod:`smnac_ros.bag.topics` and :mod:`smnac_ros.bag.recording`.
"""

from __future__ import annotations

from pathlib import Path
import sys
import time
from typing import Any, Callable

import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosbags.rosbag2 import WriterError

from smnac_ros.bag.errors import WRITE_ERRORS
from smnac_ros.bag.qos import adapt_qos, qos_from_rclpy, qos_is_transient_local, qos_to_rclpy
from smnac_ros.bag.recording import (
    check_output,
    check_storage,
    Drain,
    failure_line,
    why_not_created,
)
from smnac_ros.bag.recovery import CheckpointWriter
from smnac_ros.bag.topics import RecordFilter, topic_list
from smnac_ros.bag.typestore import jazzy_typestore, message_class
from smnac_ros.core.errors import BagError, ConfigError
from smnac_ros.nodes.diagnostics import Diagnostics, steady_clock
from smnac_ros.nodes.params import declare_params, Param
from smnac_ros.nodes.runner import run_until_stopped

__all__ = ['BagRecorder', 'main', 'PARAMETERS']

#: the recorder's parameters (all given at start)
PARAMETERS = [
    Param('output', '', 'bag directory to create; must not exist yet', read_only=True),
    Param('storage', 'mcap', 'storage format of the bag: mcap or sqlite3', read_only=True),
    Param('topics', Parameter.Type.STRING_ARRAY, 'topics to record (relative names resolve '
          'in the node namespace); empty = every topic of the graph, including topics '
          'appearing later', read_only=True, constraints='a list of topic names'),
    Param('exclude', ['/rosout', '/parameter_events'], 'topics never recorded when recording '
          'every topic', read_only=True, constraints='a list of topic names'),
    Param('discovery_period', 0.5, 'seconds between two scans of the graph for new topics',
          (0.05, 60.0), True),
    Param('status_period', 5.0, 'seconds between two "messages written" log lines (0 = never)',
          (0.0, 3600.0), True),
    Param('flush_period', 1.0, 'seconds between two flushes of written messages to disk, so '
          'that a killed recorder loses at most this much (0 = only on close)', (0.0, 3600.0),
          True),
    Param('queue_depth', 1000, 'depth of each recording subscription', (1, 100000), True),
]


class BagRecorder(Node):
    """Record topics of the graph into a new rosbag2 bag."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare and validate parameters, then create the bag; raises SmnacError if bad."""
        super().__init__('bag_recorder', **kwargs)
        self._writer: CheckpointWriter | None = None
        self._stop_requested = False
        self._failed = ''
        self._received = 0
        self._diag: Diagnostics | None = None
        self._subs: dict[str, Any] = {}
        self._conns: dict[str, Any] = {}
        self._counts: dict[str, int] = {}
        self._skipped: set[str] = set()
        self._written = 0
        self._warned_zero_time = False

        p = declare_params(self, PARAMETERS)
        output = check_output(p['output'])
        self._storage = check_storage(p['storage'])
        self._queue_depth = p['queue_depth']
        self._filter = RecordFilter([self._resolve(t) for t in topic_list(p['topics'], 'topics')],
                                    [self._resolve(t) for t in topic_list(p['exclude'],
                                                                          'exclude')])
        if Path(output).exists():
            raise BagError(f'{output}: refusing to record, the output path already exists; '
                           'choose a new directory')
        try:
            self._writer = CheckpointWriter(output, self._storage)
        except WriterError as exc:
            self._writer = None
            raise BagError(f'{output}: cannot create bag ({exc})') from None
        except WRITE_ERRORS as exc:
            self._writer = None
            raise BagError(f'{output}: cannot create bag ({why_not_created(output, exc)})'
                           ) from None
        self._output = output
        self._typestore = jazzy_typestore()

        # Wall-clock (steady) timers: with use_sim_time they must run before /clock starts.
        steady = steady_clock()
        self.create_timer(p['discovery_period'], self._on_discovery, clock=steady)
        if p['status_period'] > 0:
            self.create_timer(p['status_period'], self._on_status, clock=steady)
        if p['flush_period'] > 0:
            self.create_timer(p['flush_period'], self._on_flush, clock=steady)
        what = 'every topic' if self._filter.everything else ', '.join(self._filter.explicit)
        self.get_logger().info(f'recording {what} to {output} ({self._storage})')
        self._on_discovery()

    # -- helpers -------------------------------------------------------------------------------

    def _resolve(self, name: str) -> str:
        """Return the fully qualified name of a topic name; ConfigError if invalid."""
        try:
            return self.resolve_topic_name(name)
        except Exception as exc:  # noqa: B902 - rclpy raises several types for bad names
            raise ConfigError(f'invalid topic name {name!r}: {exc}') from None

    @property
    def message_count(self) -> int:
        """Return how many messages have been written so far."""
        return self._written

    @property
    def failed(self) -> str:
        """Return the error line of a write failure that stopped the recording ('' if none)."""
        return self._failed

    @property
    def stop_requested(self) -> bool:
        """Return True once SIGINT/SIGTERM (or request_stop) asked the recorder to stop."""
        return self._stop_requested

    def request_stop(self, signum: int = 0) -> None:
        """Ask the recorder to stop (called from the signal handler)."""
        self._stop_requested = True

    def _subscribe(self, topic: str, types: list[str]) -> None:
        """Subscribe to ``topic`` if it has publishers and a recordable type."""
        if self._writer is None or topic in self._subs or topic in self._skipped:
            return
        pubs = self.get_publishers_info_by_topic(topic)
        if not pubs:
            return
        msgtype = types[0]
        if len(types) > 1:
            self.get_logger().warning(
                f'{topic} has several types {types}; recording only {msgtype}')
        try:
            cls = message_class(msgtype)
            if msgtype not in self._typestore.types:
                raise BagError(f'{msgtype} has no message definition in the ROS 2 Jazzy '
                               'typestore of rosbags')
        except BagError as exc:
            self._skipped.add(topic)
            self.get_logger().warning(f'not recording {topic}: {exc}')
            return
        offered = [qos_from_rclpy(p.qos_profile) for p in pubs if p.topic_type == msgtype]
        try:
            conn = self._writer.add_connection(
                topic, msgtype, typestore=self._typestore, serialization_format='cdr',
                offered_qos_profiles=offered)
        except WRITE_ERRORS as exc:
            self._fail(exc)
            return
        qos = qos_to_rclpy(adapt_qos(offered), depth=self._queue_depth)
        self._conns[topic] = conn
        self._counts[topic] = 0
        self._subs[topic] = self.create_subscription(
            cls, topic, lambda data, t=topic: self._on_message(t, data), qos, raw=True)
        latched = ' (transient-local)' if qos_is_transient_local(offered) else ''
        self.get_logger().info(f'recording {topic} [{msgtype}]{latched}')

    # -- callbacks ------------------------------------------------------------------------------

    def _on_discovery(self) -> None:
        """Subscribe to topics that appeared in the graph since the last scan."""
        if self._writer is None:
            return
        for topic, types in self.get_topic_names_and_types():
            if self._filter.wants(topic):
                self._subscribe(topic, types)

    def _on_message(self, topic: str, data: bytes) -> None:
        """Write one serialized message, stamped with the node clock (sim time aware)."""
        if self._writer is None:
            return
        self._received += 1
        stamp = self.get_clock().now().nanoseconds
        if stamp == 0 and not self._warned_zero_time:
            self._warned_zero_time = True
            self.get_logger().warning('use_sim_time is set but no /clock received yet: '
                                      'messages are stamped 0 until it arrives')
        try:
            self._writer.write(self._conns[topic], stamp, data)
        except WRITE_ERRORS as exc:
            self._fail(exc)
            return
        self._counts[topic] += 1
        self._written += 1

    def _on_status(self) -> None:
        """Log how many messages have been written."""
        if self._writer is None:
            return
        self.get_logger().info(
            f'{self._written} messages written on {len(self._conns)} topics to {self._output}')

    def _on_flush(self) -> None:
        """Push written messages to disk so that a SIGKILL loses as little as possible."""
        if self._writer is None:
            return
        try:
            self._writer.flush()
        except WRITE_ERRORS as exc:
            self._fail(exc)

    # -- write failures -------------------------------------------------------------------------

    def _stop_recording(self) -> CheckpointWriter | None:
        """Unsubscribe from everything; return the writer (None if already stopped)."""
        writer, self._writer = self._writer, None
        for sub in self._subs.values():
            self.destroy_subscription(sub)
        self._subs.clear()
        return writer

    def _fail(self, exc: BaseException, writer: CheckpointWriter | None = None) -> None:
        """
        Stop recording after a failed write: close what fits, log one error line, go idle.

        The node stays up (the rest of the graph is not its business) and reports ERROR on
        ``/diagnostics``; ``main`` exits with 1 once it is stopped.
        """
        writer = writer or self._stop_recording()
        if writer is None:
            return
        got = writer.salvage()
        self._failed = failure_line(got.storage_file, exc, self._output, got.kept,
                                    self._received, got.closed)
        self.get_logger().error(self._failed)
        if self._diag is None:
            self._diag = Diagnostics(self, self._report)
            self._diag.publish()

    def _report(self) -> tuple[int, str, dict[str, Any]]:
        """Return the /diagnostics status: published only once recording has failed."""
        return (Diagnostics.ERROR, self._failed or 'recording',
                {'output': self._output, 'messages_received': self._received})

    # -- run / close ----------------------------------------------------------------------------

    def spin_until_stopped(self, executor: Any, drain_timeout: float = 2.0) -> None:
        """Spin until a stop is requested, then take and write every queued message."""
        while rclpy.ok(context=self.context) and not self._stop_requested:
            executor.spin_once(timeout_sec=0.1)
        drain = Drain(time.monotonic(), self._written, drain_timeout)
        while rclpy.ok(context=self.context):
            executor.spin_once(timeout_sec=0.05)
            if drain.done(time.monotonic(), self._written):
                break

    def close_bag(self) -> None:
        """Close the bag (idempotent): writes index/footer and metadata.yaml."""
        writer = self._stop_recording()
        if writer is None:
            return
        try:
            writer.close()
        except WRITE_ERRORS as exc:
            self._fail(exc, writer)
            return
        per_topic = ', '.join(f'{t}: {n}' for t, n in sorted(self._counts.items()))
        self.get_logger().info(
            f'bag closed: {self._output}, {self._written} messages ({per_topic or "none"})')

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node."""
        self.close_bag()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """
    Run the recorder until SIGINT/SIGTERM.

    Return 0 on a clean stop, 1 when a write failure stopped the recording (see the module
    docstring), 2 on bad parameters or an output path that cannot be created.
    """
    nodes: list[BagRecorder] = []

    def factory() -> BagRecorder:
        nodes.append(BagRecorder())
        return nodes[-1]

    run: Callable[[BagRecorder, Any], None] = (
        lambda node, executor: node.spin_until_stopped(executor))
    code = run_until_stopped('bag_recorder', factory, run, args)
    if code == 0 and nodes and nodes[0].failed:
        return 1
    return code


if __name__ == '__main__':
    sys.exit(main())
