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
SIGINT or SIGTERM). The timing and the choice of topics are
:mod:`smnac_ros.bag.playback` and :mod:`smnac_ros.bag.topics`.
"""

from __future__ import annotations

import itertools
import sys
import time
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from smnac_ros.bag.playback import begin_ns, latched_state, MAX_SPIN, PlaybackClock, SPIN_MARGIN
from smnac_ros.bag.qos import adapt_qos, qos_is_transient_local, qos_to_rclpy
from smnac_ros.bag.reader import bag_info, BagInfo, iter_raw
from smnac_ros.bag.topics import CLOCK, replay_topics, topic_list
from smnac_ros.bag.typestore import message_class
from smnac_ros.core.errors import BagError, ConfigError
from smnac_ros.nodes.convert import ns_to_time
from smnac_ros.nodes.params import declare_params, Param
from smnac_ros.nodes.runner import run_until_stopped

__all__ = ['BagPlayer', 'main', 'PARAMETERS']

#: the player's parameters (all given at start)
PARAMETERS = [
    Param('bag', '', 'rosbag2 bag directory to replay', read_only=True),
    Param('rate', 1.0, 'playback speed: 1.0 = recorded timing, 2.0 = twice as fast',
          (0.001, 1000.0), True),
    Param('loop', False, 'start again at the end of the bag', read_only=True),
    Param('topics', Parameter.Type.STRING_ARRAY, 'topics to replay (a subset of the bag); '
          'empty = all', read_only=True, constraints='a list of topic names'),
    Param('start_offset', 0.0, 'seconds into the bag to start at', (0.0, 1e9), True),
    Param('publish_clock', False, 'publish rosgraph_msgs/Clock on /clock from the bag time '
          '(the own /clock of the bag is then not replayed)', read_only=True),
    Param('clock_rate', 50.0, 'how often /clock is published, in Hz of wall time',
          (1.0, 1000.0), True),
    Param('wait_for_subscribers', 0, 'before playing, wait until every topic (and /clock) '
          'has this many subscribers', (0, 1000), True),
    Param('wait_timeout', 10.0, 'give up waiting for subscribers after this many seconds',
          (0.0, 3600.0), True),
    Param('start_delay', 0.0, 'seconds to wait (for discovery) before playing', (0.0, 3600.0),
          True),
]


class BagPlayer(Node):
    """Publish the messages of a rosbag2 bag with their recorded timing."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare and validate parameters, open the bag and create publishers."""
        super().__init__('bag_player', **kwargs)
        self._stop_requested = False
        self.published = 0
        self.passes = 0
        p = declare_params(self, PARAMETERS)
        bag = p['bag']
        self._rate = p['rate']
        self._loop = p['loop']
        self._publish_clock = p['publish_clock']
        self._clock_rate = p['clock_rate']
        self._wait_subs = p['wait_for_subscribers']
        self._wait_timeout = p['wait_timeout']
        self._start_delay = p['start_delay']
        if not isinstance(bag, str) or not bag.strip():
            raise ConfigError('parameter bag is required: the rosbag2 directory to replay, '
                              'e.g. -p bag:=run1')
        self.info: BagInfo = bag_info(bag)
        self._bag = self.info.path
        selected = replay_topics(topic_list(p['topics'], 'topics'), self.info.topics,
                                 self._publish_clock, self._bag)
        self._begin_ns = begin_ns(self.info.start_ns, p['start_offset'], self.info.duration_s,
                                  self._bag)
        self._offset = p['start_offset']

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
                Clock, CLOCK, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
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

    def _wait_until(self, executor: Any, target: float, clock: PlaybackClock) -> None:
        """Spin until the steady clock reaches ``target``, publishing /clock on the way."""
        while not self._stop_requested and rclpy.ok(context=self.context):
            now = time.monotonic()
            bag_ns = clock.clock_tick(now)
            if bag_ns is not None:
                self._clock_pub.publish(Clock(clock=ns_to_time(bag_ns)))
            wake = clock.wake(now, target)
            if wake is None:
                return
            if wake > SPIN_MARGIN:
                executor.spin_once(timeout_sec=min(wake - 0.002, MAX_SPIN))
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
                pubs[CLOCK] = self._clock_pub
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
        begin = self._begin_ns
        clock = PlaybackClock(begin, self._rate,
                              self._clock_rate if self._clock_pub is not None else None)
        topics = list(self._pubs)
        while not self._stop_requested and rclpy.ok(context=self.context):
            if self._offset > 0 and self._latched:
                # A latched topic's last value before the offset is the state at the offset.
                for topic, data in latched_state(iter_raw(self._bag, self._latched),
                                                 begin).items():
                    self._pubs[topic].publish(data)
                    self.published += 1
            messages = iter_raw(self._bag, topics, start_ns=begin)
            first = next(messages, None)  # opens the bag: do it before starting the clock
            clock.start(time.monotonic())
            for msg in itertools.chain([first] if first else [], messages):
                self._wait_until(executor, clock.due(msg.timestamp_ns), clock)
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
