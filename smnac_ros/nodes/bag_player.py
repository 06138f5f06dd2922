"""
bag_player: replay a rosbag2 bag into the ROS graph with its recorded timing.

Messages are published as the serialized bytes stored in the bag (nothing is decoded), each
topic with the QoS recorded in the bag metadata, so transient-local topics such as
``smnac_controller/sw1_state`` are latched again for late subscribers.

Run::

    bag_player --ros-args -p bag:=run1 -p rate:=2.0 -p publish_clock:=true

Timing: message ``k`` with bag time ``t_k`` is published at wall (steady) time
``w_0 + (t_k - t_start) / rate``, computed from the start of each pass, so that delays do not
accumulate. The player exits when playback ends (never with ``loop:=true``; stop it with
SIGINT or SIGTERM).
"""

from __future__ import annotations

import itertools
import sys
import time
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from smnac_ros.bag.io import (
    adapt_qos,
    bag_info,
    BagInfo,
    iter_raw,
    message_class,
    qos_is_transient_local,
    qos_to_rclpy,
)
from smnac_ros.core.errors import BagError, ConfigError
from smnac_ros.nodes.bag_recorder import declare, string_list_param
from smnac_ros.nodes.runner import run_until_stopped

__all__ = ['BagPlayer', 'main']


class BagPlayer(Node):
    """Publish the messages of a rosbag2 bag with their recorded timing."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare and validate parameters, open the bag and create publishers."""
        super().__init__('bag_player', **kwargs)
        self._stop_requested = False
        self.published = 0
        self.passes = 0
        bag = declare(self, 'bag', '', 'rosbag2 bag directory to replay')
        self._rate = declare(self, 'rate', 1.0, 'playback speed: 1.0 = recorded timing, '
                             '2.0 = twice as fast', float_range=(0.001, 1000.0))
        self._loop = declare(self, 'loop', False, 'start again at the end of the bag')
        declare(self, 'topics', [], 'topics to replay (a subset of the bag); empty = all',
                dynamic=True)
        self._offset = declare(self, 'start_offset', 0.0, 'seconds into the bag to start at',
                               float_range=(0.0, 1e9))
        self._publish_clock = declare(
            self, 'publish_clock', False,
            "publish rosgraph_msgs/Clock on /clock from the bag time (the bag's own /clock is "
            'then not replayed)')
        self._clock_rate = declare(self, 'clock_rate', 50.0,
                                   'how often /clock is published, in Hz of wall time',
                                   float_range=(1.0, 1000.0))
        self._wait_subs = declare(
            self, 'wait_for_subscribers', 0,
            'before playing, wait until every topic (and /clock) has this many subscribers',
            int_range=(0, 1000))
        self._wait_timeout = declare(self, 'wait_timeout', 10.0,
                                     'give up waiting for subscribers after this many seconds',
                                     float_range=(0.0, 3600.0))
        self._start_delay = declare(self, 'start_delay', 0.0,
                                    'seconds to wait (for discovery) before playing',
                                    float_range=(0.0, 3600.0))
        if not isinstance(bag, str) or not bag.strip():
            raise ConfigError('parameter bag is required: the rosbag2 directory to replay, '
                              'e.g. -p bag:=run1')
        self.info: BagInfo = bag_info(bag)
        self._bag = self.info.path
        wanted = string_list_param(self, 'topics')
        names = [t if t.startswith('/') else '/' + t for t in wanted]
        missing = [t for t in names if t not in self.info.topics]
        if missing:
            raise BagError(f'{self._bag}: topic(s) {", ".join(missing)} not in bag (it has: '
                           f'{", ".join(sorted(self.info.topics)) or "no topics"})')
        selected = names or sorted(self.info.topics)
        if self._publish_clock and '/clock' in selected:
            selected.remove('/clock')
        if self._offset > self.info.duration_s:
            raise ConfigError(f'parameter start_offset ({self._offset} s) is past the end of '
                              f'{self._bag} ({self.info.duration_s:.3f} s long)')

        self._pubs: dict[str, Any] = {}
        self._latched: list[str] = []
        for topic in selected:
            meta = self.info.topics[topic]
            try:
                cls = message_class(meta.msgtype)
            except BagError as exc:
                self.get_logger().warning(f'not replaying {topic}: {exc}')
                continue
            latched = qos_is_transient_local(meta.offered_qos)
            qos = qos_to_rclpy(adapt_qos(meta.offered_qos, default_depth=1 if latched else 10))
            self._pubs[topic] = self.create_publisher(cls, topic, qos)
            if latched:
                self._latched.append(topic)
        if not self._pubs:
            raise BagError(f'{self._bag}: nothing to replay (no topic with an installed type)')
        self._clock_pub = None
        if self._publish_clock:
            self._clock_pub = self.create_publisher(
                Clock, '/clock', QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.get_logger().info(
            f'playing {self._bag} ({self.info.message_count} messages, '
            f'{self.info.duration_s:.3f} s) at rate {self._rate}: {", ".join(self._pubs)}')

    @property
    def stop_requested(self) -> bool:
        """Return True once SIGINT/SIGTERM (or request_stop) asked the player to stop."""
        return self._stop_requested

    def request_stop(self, signum: int = 0) -> None:
        """Ask the player to stop (called from the signal handler)."""
        self._stop_requested = True

    def _publish_clock_at(self, bag_ns: int) -> None:
        """Publish /clock with the given bag time."""
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(int(bag_ns), 1_000_000_000)
        self._clock_pub.publish(msg)

    def _wait_until(self, executor: Any, target: float, wall0: float, bag0: int) -> None:
        """Spin until the steady clock reaches ``target``, publishing /clock on the way."""
        period = 1.0 / self._clock_rate
        while not self._stop_requested and rclpy.ok(context=self.context):
            now = time.monotonic()
            if self._clock_pub is not None and now >= self._next_clock:
                self._publish_clock_at(bag0 + (now - wall0) * self._rate * 1e9)
                self._next_clock = max(self._next_clock + period, now)
            remaining = target - now
            if remaining <= 0:
                return
            wake = min(remaining, self._next_clock - now if self._clock_pub else remaining)
            if wake > 0.003:
                executor.spin_once(timeout_sec=min(wake - 0.002, 0.05))
            elif wake > 0:
                time.sleep(wake)

    def _wait_for_subscribers(self, executor: Any) -> None:
        """Wait (bounded) until every publisher has ``wait_for_subscribers`` subscribers."""
        deadline = time.monotonic() + self._start_delay
        while time.monotonic() < deadline and not self._stop_requested:
            executor.spin_once(timeout_sec=0.05)
        if self._wait_subs <= 0:
            return
        deadline = time.monotonic() + self._wait_timeout
        while not self._stop_requested:
            pubs = dict(self._pubs)
            if self._clock_pub is not None:
                pubs['/clock'] = self._clock_pub
            lacking = [t for t, p in pubs.items() if p.get_subscription_count() < self._wait_subs]
            if not lacking:
                return
            if time.monotonic() > deadline:
                self.get_logger().warning(
                    f'playing although {", ".join(lacking)} have fewer than '
                    f'{self._wait_subs} subscribers after {self._wait_timeout} s')
                return
            executor.spin_once(timeout_sec=0.05)

    def play(self, executor: Any) -> int:
        """Play the bag (repeatedly with loop); return the number of messages published."""
        self._wait_for_subscribers(executor)
        begin = self.info.start_ns + int(round(self._offset * 1e9))
        topics = list(self._pubs)
        while not self._stop_requested and rclpy.ok(context=self.context):
            if self._offset > 0 and self._latched:
                # A latched topic's last value before the offset is the state at the offset.
                last: dict[str, bytes] = {}
                for msg in iter_raw(self._bag, self._latched):
                    if msg.timestamp_ns >= begin:
                        break
                    last[msg.topic] = msg.data
                for topic, data in last.items():
                    self._pubs[topic].publish(data)
                    self.published += 1
            messages = iter_raw(self._bag, topics, start_ns=begin)
            first = next(messages, None)  # opens the bag: do it before starting the clock
            wall0 = time.monotonic()
            self._next_clock = wall0
            for msg in itertools.chain([first] if first else [], messages):
                target = wall0 + (msg.timestamp_ns - begin) / 1e9 / self._rate
                self._wait_until(executor, target, wall0, begin)
                if self._stop_requested:
                    break
                self._pubs[msg.topic].publish(msg.data)
                self.published += 1
            self.passes += 1
            if not self._loop:
                break
        self._flush()
        self.get_logger().info(
            f'playback finished: {self.published} messages in {self.passes} pass(es)')
        return self.published

    def _flush(self, timeout: float = 2.0) -> None:
        """Wait (bounded) until reliable subscribers acknowledged what was published."""
        deadline = time.monotonic() + timeout
        for pub in list(self._pubs.values()):
            left = deadline - time.monotonic()
            if left <= 0:
                break
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))


def main(args: list[str] | None = None) -> int:
    """Run the player; return 0 when playback ended, 2 on a bad parameter or bag."""
    return run_until_stopped('bag_player', BagPlayer,
                             lambda node, executor: node.play(executor), args)


if __name__ == '__main__':
    sys.exit(main())
