"""
The supervisor's own node: it collects a run of the graph and calls its services.

:class:`GraphMonitor` subscribes to what a run is judged by (ground truth, odometry, the
references, the commands, the SMNAC's state, Sw1 and pause states, diagnostics: a choice of
:data:`MONITOR_TOPICS`) with deep queues and callbacks that only store, so that it keeps every
message of a lockstep run many times faster than real time; it holds the clients of
``smnac_controller/sw1`` and ``pioneer_sim/pause``. It lives in a private rclpy context
(:func:`smnac_ros.graph.context.ros_context`).
"""

from __future__ import annotations

from typing import Any, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from smnac_ros.core.errors import SampleError
from smnac_ros.core.messages import trajectory_to_reference
from smnac_ros.core.reference import Reference
from smnac_ros.core.stamps import NS
from smnac_ros.nodes.convert import quaternion_to_yaw, time_to_ns
from smnac_ros.nodes.qos import LATCHED_QOS
from std_msgs.msg import Bool, Float64MultiArray
from std_srvs.srv import SetBool
from trajectory_msgs.msg import MultiDOFJointTrajectory

__all__ = ['GraphMonitor', 'MONITOR_TOPICS', 'TOPIC_NAMES', 'make_monitor']

#: what :class:`GraphMonitor` subscribes to by default
MONITOR_TOPICS = ('truth', 'reference', 'cmd', 'state', 'sw1', 'paused')

#: the topic (relative to the graph's namespace) of each data topic the monitor can collect
TOPIC_NAMES = {'truth': 'pioneer_sim/ground_truth', 'odom': 'odom', 'cmd': 'cmd_vel',
               'reference': 'reference_trajectory', 'velref': 'velocity_reference',
               'state': 'smnac_controller/state', 'sw1': 'smnac_controller/sw1_state',
               'paused': 'pioneer_sim/paused', 'diagnostics': '/diagnostics'}

#: deep and reliable: a lockstep run many times faster than real time loses nothing
_DEEP = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)


class GraphMonitor(Node):
    """
    Collects ground truth, odometry, references, commands and state of one graph.

    ``topics`` picks what it subscribes to: ``truth`` (pioneer_sim/ground_truth), ``odom``,
    ``reference`` (reference_trajectory), ``velref`` (velocity_reference), ``cmd``
    (cmd_vel: TwistStamped when ``stamped``), ``state`` (smnac_controller/state), ``sw1``
    (smnac_controller/sw1_state), ``paused`` (pioneer_sim/paused), ``diagnostics``. Messages
    are stored as they come and converted afterwards.
    """

    def __init__(self, context: Context, namespace: str = '', stamped: bool = True,
                 topics: Sequence[str] = MONITOR_TOPICS, name: str = 'smnac_monitor') -> None:
        """Create the node in ``namespace`` of ``context`` with the subscriptions ``topics``."""
        super().__init__(name, namespace=namespace or '/', context=context,
                         start_parameter_services=False)
        unknown = sorted(set(topics) - set(TOPIC_NAMES))
        if unknown:
            raise ValueError(f'unknown monitor topics: {", ".join(unknown)}')
        self.topics = tuple(topics)
        self.truth: dict[int, tuple[float, float, float]] = {}
        self.odom: dict[int, tuple[float, ...]] = {}
        self.reference_msgs: list[Any] = []
        self.velref: dict[int, tuple[float, float]] = {}
        self.cmd: dict[int, tuple[float, float]] = {}
        self.cmd_list: list[tuple[float, float]] = []
        self.state: list[Any] = []
        self.state_fields: list[str] = []
        self.sw1_states: list[bool] = []
        self.paused_states: list[bool] = []
        self.diagnostics: list[Any] = []
        self.latest_truth_ns: int | None = None
        self.first_truth_ns: int | None = None
        sub, name_of = self.create_subscription, TOPIC_NAMES
        if 'truth' in topics:
            sub(Odometry, name_of['truth'], self._on_truth, _DEEP)
        if 'odom' in topics:
            sub(Odometry, name_of['odom'], self._on_odom, _DEEP)
        if 'reference' in topics:
            sub(MultiDOFJointTrajectory, name_of['reference'], self.reference_msgs.append,
                _DEEP)
        if 'velref' in topics:
            sub(TwistStamped, name_of['velref'], self._on_velref, _DEEP)
        if 'cmd' in topics:
            if stamped:
                sub(TwistStamped, name_of['cmd'], self._on_cmd_stamped, _DEEP)
            else:
                sub(Twist, name_of['cmd'], self._on_cmd, _DEEP)
        if 'state' in topics:
            sub(Float64MultiArray, name_of['state'], self._on_state, _DEEP)
        if 'sw1' in topics:
            sub(Bool, name_of['sw1'], lambda m: self.sw1_states.append(bool(m.data)),
                LATCHED_QOS)
        if 'paused' in topics:
            sub(Bool, name_of['paused'], lambda m: self.paused_states.append(bool(m.data)),
                LATCHED_QOS)
        if 'diagnostics' in topics:
            sub(DiagnosticArray, name_of['diagnostics'], self.diagnostics.append, _DEEP)
        self.sw1_client = self.create_client(SetBool, 'smnac_controller/sw1')
        self.pause_client = self.create_client(SetBool, 'pioneer_sim/pause')

    @property
    def subscribed_topics(self) -> tuple[str, ...]:
        """Return the topics of its own subscriptions (relative to its namespace)."""
        return tuple(TOPIC_NAMES[t] for t in self.topics)

    def _on_truth(self, msg: Odometry) -> None:
        t_ns = time_to_ns(msg.header.stamp)
        p = msg.pose.pose
        self.truth[t_ns] = (p.position.x, p.position.y, quaternion_to_yaw(p.orientation))
        if self.latest_truth_ns is None or t_ns > self.latest_truth_ns:
            self.latest_truth_ns = t_ns
        if self.first_truth_ns is None or t_ns < self.first_truth_ns:
            self.first_truth_ns = t_ns

    def _on_odom(self, msg: Odometry) -> None:
        p, v = msg.pose.pose, msg.twist.twist
        self.odom[time_to_ns(msg.header.stamp)] = (
            p.position.x, p.position.y, quaternion_to_yaw(p.orientation), v.linear.x,
            v.angular.z)

    def _on_velref(self, msg: TwistStamped) -> None:
        self.velref[time_to_ns(msg.header.stamp)] = (msg.twist.linear.x, msg.twist.angular.z)

    def _on_cmd_stamped(self, msg: TwistStamped) -> None:
        pair = (msg.twist.linear.x, msg.twist.angular.z)
        self.cmd[time_to_ns(msg.header.stamp)] = pair
        self.cmd_list.append(pair)

    def _on_cmd(self, msg: Twist) -> None:
        self.cmd_list.append((msg.linear.x, msg.angular.z))

    def _on_state(self, msg: Float64MultiArray) -> None:
        if not self.state_fields and msg.layout.dim:
            self.state_fields = msg.layout.dim[0].label.split(',')
        self.state.append(msg.data)

    @property
    def sim_time(self) -> float:
        """Return the latest ground-truth stamp (s), or -1 before the first."""
        return -1.0 if self.latest_truth_ns is None else self.latest_truth_ns / NS

    @property
    def elapsed(self) -> float:
        """Return the time from the first to the latest ground truth (s), -1 before."""
        if self.latest_truth_ns is None or self.first_truth_ns is None:
            return -1.0
        return (self.latest_truth_ns - self.first_truth_ns) / NS

    def references(self) -> list[Reference]:
        """Return the received references as core Reference objects (bad messages skipped)."""
        out = []
        for m in self.reference_msgs:
            try:
                out.append(trajectory_to_reference(m))
            except SampleError:
                pass
        return out

    def state_field(self, name: str) -> np.ndarray:
        """Return one field of every smnac_controller/state message received."""
        if not self.state:
            return np.zeros(0)
        i = self.state_fields.index(name)
        return np.array([row[i] for row in self.state])

    def switch_time(self) -> float | None:
        """Return the stamp of the first state sample with Sw1 on (s), or None."""
        if not self.state:
            return None
        i = self.state_fields.index('sw1')
        for row in self.state:
            if row[i] > 0.5:
                return float(row[0])
        return None

    def paused_again(self) -> bool:
        """Return True when the sim paused after having run (pause_at was reached)."""
        s = self.paused_states
        return bool(s) and s[-1] and False in s


def make_monitor(context: Context, namespace: str = '', stamped: bool = True,
                 topics: Sequence[str] = MONITOR_TOPICS,
                 name: str = 'smnac_monitor') -> GraphMonitor:
    """Return a :class:`GraphMonitor` of the graph in ``namespace`` (see the class)."""
    return GraphMonitor(context, namespace, stamped, topics, name)
