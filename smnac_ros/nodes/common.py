"""
Helpers shared by the smnac_ros nodes: parameters, diagnostics, QoS, message conversions.

- :class:`Param` tables declared by :func:`declare_params` (every parameter with a
  ``ParameterDescriptor``: description, range, read-only), and :func:`validate_updates`, the
  pattern every node uses for runtime updates: the candidate values are checked by the same core
  constructors that check the start-up values; a refusal names the reason and changes nothing,
  an accepted update is applied in a post-set callback.
- :class:`Diagnostics`: counters and a ``/diagnostics`` publisher on the steady clock (so health
  keeps flowing while sim time stands still).
- conversions between messages and the core's types: ``nav_msgs/Odometry`` <->
  :class:`~smnac_ros.core.model.RobotState`, ``trajectory_msgs/MultiDOFJointTrajectory`` <->
  :class:`~smnac_ros.core.reference.Reference` / lists of
  :class:`~smnac_ros.core.trajectory.Sample`. Every conversion from a message raises
  :class:`~smnac_ros.core.errors.SampleError` on a non-finite or malformed message, and, given
  :class:`~smnac_ros.core.plausibility.Limits`, on a finite but implausible one (the field,
  its value and the bound named).
- :data:`PLAUSIBILITY_PARAMS`, the ``plausible_*`` parameters of the nodes that check their
  inputs, and :func:`plausibility_limits` from their values.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from typing import Any, Callable, Iterable, NamedTuple, Sequence

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Quaternion, Transform, Twist, Vector3
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import (
    ExternalShutdownException,
    MultiThreadedExecutor,
    SingleThreadedExecutor,
)
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from smnac_ros.core.errors import ConfigError, SmnacError
from smnac_ros.core.messages import (
    all_finite,
    odometry_to_state,
    trajectory_to_reference,
    twist_to_pair,
)
from smnac_ros.core.model import RobotState
from smnac_ros.core.plausibility import Limits, RejectionLog
from smnac_ros.core.stamps import (
    NS,
    quaternion_of_yaw,
    QUATERNION_TOLERANCE,
    split_ns,
    stamp_ns,
    yaw_of,
)
from smnac_ros.core.trajectory import Sample
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

__all__ = [
    'NS',
    'DATA_QOS',
    'CONTROL_QOS',
    'LATCHED_QOS',
    'CLOCK_QOS',
    'Param',
    'declare_params',
    'validate_updates',
    'steady_clock',
    'Diagnostics',
    'time_to_ns',
    'ns_to_time',
    'ns_to_duration',
    'yaw_to_quaternion',
    'quaternion_to_yaw',
    'odometry_to_state',
    'state_to_odometry',
    'twist_to_pair',
    'trajectory_to_reference',
    'samples_to_trajectory',
    'all_finite',
    'QUATERNION_TOLERANCE',
    'PLAUSIBILITY_PARAMS',
    'plausibility_limits',
    'current_params',
    'EXECUTORS',
    'make_executor',
    'run_node',
    'run_until_stopped',
    'install_stop_handlers',
]


#: odometry, references, commands: reliable (lockstep must not lose a step), a short queue
DATA_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
#: what a controller acts on (odometry, velocity references, references, commands): reliable
#: (lockstep must not lose a step) and only the newest unread sample kept, so that a controller
#: that falls behind acts on fresh data rather than working through a queue of old samples
CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
#: latched state such as ``smnac_controller/sw1_state``: a late subscriber gets the last value
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: ``/clock``: reliable keep-last 1 (compatible with rclpy's best-effort time source)
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)

# -- parameters ------------------------------------------------------------------------------


class Param(NamedTuple):
    """
    One row of a node's parameter table.

    ``limits`` is ``(low, high)`` (inclusive) for a scalar number; ``read_only`` parameters can
    only be given at start (``--ros-args -p`` or ``--params-file``); ``constraints`` is shown
    to a user as the descriptor's ``additional_constraints``.
    """

    name: str
    default: Any
    description: str
    limits: tuple[float, float] | None = None
    read_only: bool = False
    constraints: str = ''


def _descriptor(p: Param) -> ParameterDescriptor:
    desc = ParameterDescriptor(name=p.name, description=p.description, read_only=p.read_only,
                               additional_constraints=p.constraints)
    if p.limits is not None:
        lo, hi = p.limits
        if isinstance(p.default, bool):
            pass
        elif isinstance(p.default, int):
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        elif isinstance(p.default, float):
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                            to_value=float(hi), step=0.0)]
    return desc


def _type_hint(default: Any) -> str:
    if isinstance(default, bool):
        return 'true or false'
    if isinstance(default, int):
        return 'an integer'
    if isinstance(default, float):
        return 'a decimal number such as 1.0'
    if isinstance(default, str):
        return 'a string'
    if isinstance(default, (list, tuple)):
        if default and isinstance(default[0], float):
            return 'a list of decimal numbers such as [1.0, 2.0]'
        return 'a list'
    return type(default).__name__


def declare_params(node: Node, table: Sequence[Param]) -> dict[str, Any]:
    """
    Declare every parameter of ``table`` with its descriptor; return ``{name: value}``.

    Raises
    ------
    ConfigError
        a value given at start has the wrong type or lies outside its range (the message
        names the parameter, the value and what is allowed).

    """
    values = {}
    for p in table:
        try:
            values[p.name] = node.declare_parameter(p.name, p.default, _descriptor(p)).value
        except ParameterException as exc:
            allowed = _type_hint(p.default)
            if p.limits is not None:
                allowed += f' in [{p.limits[0]}, {p.limits[1]}]'
            raise ConfigError(f'parameter {p.name} ({p.description}): {exc}; expected '
                              f'{allowed}') from None
    return values


def current_params(node: Node, names: Iterable[str]) -> dict[str, Any]:
    """Return the current values of the parameters ``names``."""
    return {n: node.get_parameter(n).value for n in names}


def validate_updates(node: Node, names: Iterable[str],
                     check: Callable[[dict[str, Any], set[str]], None],
                     apply: Callable[[dict[str, Any], set[str]], None]) -> None:
    """
    Install the runtime-update pattern for the parameters ``names``.

    ``check(candidate, changed)`` gets every parameter's value as it would be after the update
    and the set of names that change; it raises a :class:`SmnacError` (usually ConfigError)
    to refuse the update, whose message becomes the reason returned to the caller, and then
    nothing changes. ``apply(values, changed)`` runs after an accepted update.
    """
    names = list(names)

    def on_set(params: list[Parameter]) -> SetParametersResult:
        candidate = current_params(node, names)
        changed = set()
        for p in params:
            if p.name in candidate:
                candidate[p.name] = p.value
                changed.add(p.name)
        if not changed:
            return SetParametersResult(successful=True)
        try:
            check(candidate, changed)
        except SmnacError as exc:
            node.get_logger().warning(f'refused parameter update of {", ".join(sorted(changed))}'
                                      f': {exc}')
            return SetParametersResult(successful=False, reason=str(exc))
        except (TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=f'invalid value: {exc}')
        return SetParametersResult(successful=True)

    def on_post_set(params: list[Parameter]) -> None:
        changed = {p.name for p in params if p.name in names}
        if changed:
            apply(current_params(node, names), changed)

    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(on_post_set)


#: the plausibility bounds (:class:`~smnac_ros.core.plausibility.Limits`) as node parameters
PLAUSIBILITY_PARAMS = [
    Param('plausible_speed', list(Limits().speed), 'largest plausible |u| (m/s) and |omega| '
          '(rad/s) of an input (odometry, velocity reference, command); beyond: rejected',
          constraints='two numbers > 0'),
    Param('plausible_acceleration', list(Limits().acceleration), 'largest plausible '
          'acceleration (m/s^2, rad/s^2) between two consecutive odometry messages',
          constraints='two numbers > 0'),
    Param('plausible_velocity_step', list(Limits().step), 'change of the odometry velocities '
          'allowed between two messages on top of that acceleration (noise, quantisation; '
          'm/s, rad/s)', constraints='two numbers > 0'),
    Param('plausible_position', Limits().position, 'largest plausible |x|, |y| of a pose or '
          'a reference point in the odom frame (m)', (1e-3, 1e12)),
]


def plausibility_limits(values: dict[str, Any]) -> Limits:
    """Return the :class:`Limits` of the ``plausible_*`` parameter values (ConfigError)."""
    return Limits(speed=values['plausible_speed'],
                  acceleration=values['plausible_acceleration'],
                  step=values['plausible_velocity_step'],
                  position=values['plausible_position'])


def steady_clock() -> Clock:
    """Return a steady (monotonic wall) clock for timers that must run while sim time stops."""
    return Clock(clock_type=ClockType.STEADY_TIME)


# -- diagnostics -----------------------------------------------------------------------------


class Diagnostics:
    """
    Health of one node on ``/diagnostics`` (diagnostic_msgs/DiagnosticArray), about 1 Hz.

    ``counters`` are published as key-values (``rejected_odometry``, ...); ``report()`` of the
    node returns ``(level, message, extra key-values)`` at each publication. The timer runs on
    the steady clock: diagnostics keep coming while sim time stands still.
    """

    OK = DiagnosticStatus.OK
    WARN = DiagnosticStatus.WARN
    ERROR = DiagnosticStatus.ERROR

    def __init__(self, node: Node, report: Callable[[], tuple[int, str, dict[str, Any]]],
                 period: float = 1.0) -> None:
        """Publish the node's ``report()`` every ``period`` seconds (steady clock)."""
        self._node = node
        self._report = report
        self.counters: dict[str, int] = {}
        self._pub = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._timer = node.create_timer(period, self.publish, clock=steady_clock())

    def count(self, key: str, n: int = 1) -> int:
        """Add ``n`` to counter ``key``; return the new value."""
        self.counters[key] = self.counters.get(key, 0) + n
        return self.counters[key]

    def reject(self, key: str, log: RejectionLog, reason: object) -> None:
        """Count a rejected input under ``key``; log ``reason`` if it starts a burst of ``log``."""
        self.count(key)
        line = log.reject(time.monotonic(), str(reason))
        if line is not None:
            self._node.get_logger().warning(line)

    def accepted(self, log: RejectionLog) -> None:
        """Note a good input of ``log``'s stream; log the summary if it ends a burst."""
        line = log.accept(time.monotonic())
        if line is not None:
            self._node.get_logger().info(line)

    def publish(self) -> None:
        """Publish one DiagnosticArray with this node's status."""
        level, message, extra = self._report()
        node = self._node
        status = DiagnosticStatus(level=bytes([level]) if isinstance(level, int) else level,
                                  name=f'{node.get_fully_qualified_name().lstrip("/")}',
                                  message=message, hardware_id='smnac_ros')
        values = {**dict(sorted(self.counters.items())), **extra}
        status.values = [KeyValue(key=str(k), value=_kv(v)) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = node.get_clock().now().to_msg()
        self._pub.publish(msg)


def _kv(v: Any) -> str:
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, float):
        return f'{v:.6g}'
    return str(v)


# -- time ------------------------------------------------------------------------------------


def time_to_ns(stamp: Time) -> int:
    """Return a ``builtin_interfaces/Time`` as integer nanoseconds."""
    return stamp_ns(stamp.sec, stamp.nanosec)


def ns_to_time(t_ns: int) -> Time:
    """Return integer nanoseconds (>= 0) as a ``builtin_interfaces/Time``."""
    sec, nanosec = split_ns(t_ns)
    return Time(sec=sec, nanosec=nanosec)


def ns_to_duration(d_ns: int) -> Duration:
    """Return integer nanoseconds as a ``builtin_interfaces/Duration``."""
    sec, nanosec = split_ns(d_ns)
    return Duration(sec=sec, nanosec=nanosec)


# -- conversions -----------------------------------------------------------------------------


def yaw_to_quaternion(psi: float) -> Quaternion:
    """Return the rotation about z by ``psi`` (rad) as a quaternion."""
    x, y, z, w = quaternion_of_yaw(psi)
    return Quaternion(x=x, y=y, z=z, w=w)


def quaternion_to_yaw(q: Quaternion) -> float:
    """
    Return the heading (rad, in (-pi, pi]) of a unit quaternion (:func:`stamps.yaw_of`).

    Raises
    ------
    SampleError
        a non-finite component, or a norm not close to 1 (a zero or a huge quaternion).

    """
    return yaw_of(q.x, q.y, q.z, q.w)


def state_to_odometry(state: RobotState, stamp_ns: int, frame_id: str = 'odom',
                      child_frame_id: str = 'base_link',
                      pose_variance: Sequence[float] = (0.0, 0.0, 0.0),
                      twist_variance: Sequence[float] = (0.0, 0.0)) -> Odometry:
    """
    Return an Odometry message of ``state`` at ``stamp_ns``.

    ``pose_variance`` is (var x, var y, var yaw), ``twist_variance`` (var u, var omega); all
    zero gives a zero covariance (ground truth). Otherwise the planar robot's z, roll and
    pitch (and lateral, vertical, roll and pitch velocities) get a variance of 1e6: not
    measured.
    """
    msg = Odometry()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose.position.x = float(state.x)
    msg.pose.pose.position.y = float(state.y)
    msg.pose.pose.orientation = yaw_to_quaternion(state.psi)
    msg.twist.twist.linear.x = float(state.u)
    msg.twist.twist.angular.z = float(state.omega)
    if any(pose_variance) or any(twist_variance):
        big = 1e6
        vx, vy, vyaw = pose_variance
        pc = [0.0] * 36
        for i, val in enumerate((vx, vy, big, big, big, vyaw)):
            pc[7 * i] = float(val)
        tc = [0.0] * 36
        vu, vw = twist_variance
        for i, val in enumerate((vu, 1e-6, big, big, big, vw)):
            tc[7 * i] = float(val)
        msg.pose.covariance = pc
        msg.twist.covariance = tc
    return msg


def samples_to_trajectory(stamp_ns: int, offsets_ns: Sequence[int],
                          samples: Sequence[Sample], frame_id: str = 'odom',
                          joint_name: str = 'h') -> MultiDOFJointTrajectory:
    """Return the samples at ``stamp_ns + offsets_ns[i]`` as a MultiDOFJointTrajectory."""
    msg = MultiDOFJointTrajectory()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = frame_id
    msg.joint_names = [joint_name]
    for off, s in zip(offsets_ns, samples):
        pt = MultiDOFJointTrajectoryPoint()
        pt.transforms = [Transform(translation=Vector3(x=s.x, y=s.y, z=0.0),
                                   rotation=Quaternion(w=1.0))]
        pt.velocities = [Twist(linear=Vector3(x=s.vx, y=s.vy, z=0.0))]
        pt.accelerations = [Twist(linear=Vector3(x=s.ax, y=s.ay, z=0.0))]
        pt.time_from_start = ns_to_duration(off)
        msg.points.append(pt)
    return msg


# -- running a node --------------------------------------------------------------------------

#: values of the environment variable ``SMNAC_EXECUTOR``: the rclpy executor the nodes spin in
EXECUTORS = ('single_threaded', 'multi_threaded')


def make_executor(context: Any = None) -> Any:
    """
    Return the executor a node spins in: ``SMNAC_EXECUTOR`` names it (default single_threaded).

    ``single_threaded`` is rclpy's SingleThreadedExecutor, ``multi_threaded`` its
    MultiThreadedExecutor (callbacks of the node's default mutually exclusive group still run
    one at a time). rclpy 7.1's experimental EventsExecutor is not offered: a node spinning in
    it does not stop on SIGINT or SIGTERM and spins a core while idle. ``smnac bench compute``
    measures the choices.
    """
    choice = os.environ.get('SMNAC_EXECUTOR', '') or 'single_threaded'
    if choice not in EXECUTORS:
        raise ConfigError(f'SMNAC_EXECUTOR must be one of {", ".join(EXECUTORS)}, got '
                          f'{choice!r}')
    if choice == 'multi_threaded':
        return MultiThreadedExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def run_node(name: str, factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """
    Run a node the Jazzy way until Ctrl-C or shutdown; return the process exit code.

    ``factory`` builds the node; an invalid parameter (a :class:`SmnacError` from it) prints
    one line ``NAME: error: ...`` and returns 2. Otherwise spin, and on KeyboardInterrupt or
    ExternalShutdownException destroy the node and shut down, returning 0.
    """
    rclpy.init(args=args)
    try:
        executor = make_executor()
        node = factory()
    except SmnacError as exc:
        print(f'{name}: error: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    try:
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # a signal can interrupt rclpy inside take_message; after shutdown that is not an error
        if rclpy.ok(context=node.context):
            raise
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def install_stop_handlers(callback: Callable[[int], None]) -> None:
    """Make SIGINT and SIGTERM call ``callback(signum)`` instead of killing the process."""
    def handler(signum: int, _frame: Any) -> None:
        callback(signum)

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


def run_until_stopped(name: str, factory: Callable[[], Any],
                      run: Callable[[Any, SingleThreadedExecutor], None],
                      args: list[str] | None = None) -> int:
    """
    Run a node that must finish its work on SIGINT or SIGTERM (close a bag, say).

    rclpy's own signal handlers are off: a signal calls the node's ``request_stop(signum)``
    (also when it arrives while the node is being built), and ``run(node, executor)`` returns
    when the node has finished. An invalid parameter (:class:`SmnacError`) prints one line
    ``NAME: error: ...`` and returns 2; a clean stop returns 0.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    stop = {'requested': False}

    def on_signal(signum: int) -> None:
        stop['requested'] = True
        if node is not None:
            node.request_stop(signum)

    install_stop_handlers(on_signal)
    try:
        node = factory()
        if stop['requested']:
            node.request_stop()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        run(node, executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SmnacError as exc:
        print(f'{name}: error: {exc}', file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
