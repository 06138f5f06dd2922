"""
The driver node of the latency runs: the odometry it publishes, the commands it receives.

:class:`Driver` lives in the benchmark's process (rclpy is imported when one is made): it
publishes nav_msgs/Odometry on ``odom`` at a rate, each with a unique stamp, and a 1 s
reference horizon at 10 Hz on ``reference_trajectory``, and keeps the receipt time of each
cmd_vel stamp on this process's monotonic clock; or, in round trips, sends one odometry and
waits for its command before the next.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np
from smnac_ros.core.stamps import NS, split_ns, stamp_ns

__all__ = ['Driver']

#: the driver restarts its schedule when it is this many periods behind
_BEHIND = 5

#: point h ahead of the axle (m), the reference line's speed (m/s)
_A = 0.2
_SPEED = 0.2


class Driver:
    """
    Publishes odometry (and a reference horizon), receives cmd_vel, keeps the times.

    Two threads: the caller's publishes, paced by ``time.sleep`` on the monotonic clock; a
    receiver thread spins the driver's executor (rclpy's EventsExecutor), so that a command's
    receipt is taken as soon as rclpy hands it over, whatever the publishing side is doing.
    (Waiting in ``spin_once`` until the next publication, in one thread, overslept: about 800
    of 1000 Hz with nothing else running.)
    """

    def __init__(self, ctx: Any) -> None:
        from geometry_msgs.msg import TwistStamped
        from nav_msgs.msg import Odometry
        from rclpy.experimental import EventsExecutor
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from trajectory_msgs.msg import MultiDOFJointTrajectory

        from smnac_ros.core.model import RobotState
        from smnac_ros.nodes.convert import state_to_odometry
        from smnac_ros.nodes.qos import DATA_QOS

        self.node = Node('smnac_bench_driver', context=ctx, start_parameter_services=False)
        # the EventsExecutor takes the least CPU per message (the chains share the CPUs with
        # this process); spun by spin_once with a timeout, as the nodes spin it
        self.executor = EventsExecutor(context=ctx)
        self.executor.add_node(self.node)
        self.odom_pub = self.node.create_publisher(Odometry, 'odom', DATA_QOS)
        self.traj_pub = self.node.create_publisher(MultiDOFJointTrajectory,
                                                   'reference_trajectory', DATA_QOS)
        # a deep queue here: a command lost is the chain's, not the driver's
        deep = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd, deep)
        self.odom = state_to_odometry(RobotState(u=_SPEED), 0)
        self.received: dict[int, int] = {}
        self.last_received: int | None = None
        self._awaited: int | None = None
        self._answer = threading.Event()
        self._last_stamp = 0
        self._t0_ns = time.time_ns()
        self._next_ref = 0
        self._stop = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._spin, name='driver-receiver',
                                        daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        try:
            while not self._stop.is_set():
                self.executor.spin_once(timeout_sec=0.05)
        except ExternalShutdownException:
            pass
        except BaseException as exc:  # noqa: B902 (handed to the caller)
            if not self._stop.is_set():
                self._error = exc

    def _on_cmd(self, msg: Any) -> None:
        now = time.monotonic_ns()
        st = msg.header.stamp
        stamp = stamp_ns(st.sec, st.nanosec)
        if stamp not in self.received:
            self.received[stamp] = now
        self.last_received = stamp
        if stamp == self._awaited:
            self._answer.set()

    def check(self) -> None:
        """Raise what stopped the receiver thread, if anything did."""
        if self._error is not None:
            raise RuntimeError(f'the driver stopped receiving: {self._error!r}')

    def ready(self, subscriptions: dict[str, int]) -> bool:
        """Return True once ``subscriptions`` (topic -> count) and cmd_vel's are seen."""
        node = self.node
        return (all(node.count_subscribers(t) >= n for t, n in subscriptions.items())
                and node.count_publishers('cmd_vel') >= 1
                and node.count_subscribers('cmd_vel') >= 1)

    def next_stamp(self) -> int:
        """Return a new stamp (ns of the system clock, later than every earlier one)."""
        stamp = max(time.time_ns(), self._last_stamp + 1)
        self._last_stamp = stamp
        return stamp

    def publish_odom(self, stamp: int | None = None) -> tuple[int, int]:
        """Publish one odometry (the line at SPEED), a new stamp by default; (stamp, time)."""
        if stamp is None:
            stamp = self.next_stamp()
        msg = self.odom
        msg.header.stamp.sec, msg.header.stamp.nanosec = split_ns(stamp)
        msg.pose.pose.position.x = _SPEED * (stamp - self._t0_ns) / NS
        t = time.monotonic_ns()
        self.odom_pub.publish(msg)
        return stamp, t

    def maybe_reference(self, now: int) -> None:
        """Publish the reference horizon (1 s, 11 points) every 100 ms of ``now`` (ns)."""
        if now < self._next_ref:
            return
        self._next_ref = now + NS // 10
        from smnac_ros.core.trajectory import Sample
        from smnac_ros.nodes.convert import samples_to_trajectory

        stamp = time.time_ns()
        t = (stamp - self._t0_ns) / NS
        samples = [Sample(_A + _SPEED * (t + 0.1 * k), 0.0, _SPEED, 0.0, 0.0, 0.0)
                   for k in range(11)]
        offsets = [k * NS // 10 for k in range(11)]
        self.traj_pub.publish(samples_to_trajectory(stamp, offsets, samples))

    def drive(self, rate: float, seconds: float, sent: dict[int, int] | None) -> None:
        """
        Publish odometry at ``rate`` for ``seconds`` (the reference every 100 ms).

        On a fixed schedule: sleep until the next publication is due, publish, and the next
        is one period after the last due time: late ones go out at once until it has caught
        up, but it never falls more than :data:`_BEHIND` periods behind (then the schedule
        restarts from now, and the achieved rate says so).
        """
        period = int(round(NS / rate))
        now = time.monotonic_ns()
        due = now
        end = now + int(seconds * NS)
        sleep = time.sleep
        while now < end:
            if now < due:
                sleep((due - now) / NS)
            else:
                self.maybe_reference(now)
                stamp, t = self.publish_odom()
                if sent is not None:
                    sent[stamp] = t
                due += period
                if due < now - _BEHIND * period:
                    due = now + period
            now = time.monotonic_ns()
        self.check()

    def spin_for(self, seconds: float) -> None:
        """Let commands come for ``seconds`` of wall time."""
        time.sleep(seconds)
        self.check()

    def round_trips(self, seconds: float, timeout: float = 0.5) -> dict[str, Any]:
        """One odometry, wait for its command (at most ``timeout``), the next; for ``seconds``."""
        done = 0
        missed = 0
        t0 = time.monotonic()
        end = t0 + seconds
        times = []
        while time.monotonic() < end:
            self.maybe_reference(time.monotonic_ns())
            self._answer.clear()
            self._awaited = self.next_stamp()  # announced before its command can come
            stamp, t = self.publish_odom(self._awaited)
            self._answer.wait(timeout)
            if stamp in self.received:
                done += 1
                times.append(self.received[stamp] - t)
            else:
                missed += 1
        self._awaited = None
        self.check()
        wall = time.monotonic() - t0
        rtt = np.array(times, dtype=float) / 1e6
        return {'round_trips': done, 'missed': missed, 'wall_s': wall,
                'per_s': done / wall if wall > 0 else None,
                'median_ms': float(np.median(rtt)) if rtt.size else None}

    def close(self) -> None:
        """Stop the receiver thread, destroy the node and its executor."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.executor.shutdown()
        self.node.destroy_node()
