"""
Read ROS messages into the core's types: one parser each, for the nodes and the bag readers.

The functions read fields by name and import no message type, so they take an rclpy message
and a rosbags message alike (the same field names): ``nav_msgs/Odometry`` ->
:class:`~smnac_ros.core.model.RobotState`, ``geometry_msgs/Twist`` -> ``(u, omega)``,
``trajectory_msgs/MultiDOFJointTrajectory`` -> :class:`~smnac_ros.core.reference.Reference`
(interpolated by :meth:`Reference.evaluate`, the one interpolation of a reference). Every reader
raises :class:`~smnac_ros.core.errors.SampleError` on a non-finite or malformed message and,
given :class:`~smnac_ros.core.plausibility.Limits`, on a finite but implausible one (the
field, its value and the bound named): a message is taken whole or not at all.
"""

from __future__ import annotations

import math
from typing import Any

from smnac_ros.core.errors import SampleError
from smnac_ros.core.filters import all_finite
from smnac_ros.core.model import RobotState
from smnac_ros.core.plausibility import check_position, check_speed, Limits, VelocityGuard
from smnac_ros.core.reference import Reference
from smnac_ros.core.stamps import NS, stamp_ns, yaw_of

__all__ = ['odometry_to_state', 'twist_to_pair', 'trajectory_to_reference']


def odometry_to_state(msg: Any, limits: Limits | None = None,
                      guard: VelocityGuard | None = None) -> tuple[int, RobotState]:
    """
    Return ``(stamp_ns, state)`` of an Odometry message (pose in odom, twist in base_link).

    With ``limits``, a position or a speed beyond them is rejected too; with ``guard``, a
    velocity change from the guard's last accepted sample beyond its bounds
    (:meth:`VelocityGuard.check`; accepting the sample is the caller's, once it has used it).

    Raises
    ------
    SampleError
        a non-finite or implausible position, orientation or velocity (the field named).

    """
    p = msg.pose.pose.position
    v = msg.twist.twist
    if not all_finite(p.x, p.y, v.linear.x, v.angular.z):
        raise SampleError(f'odometry rejected: non-finite pose or twist (x={p.x}, y={p.y}, '
                          f'u={v.linear.x}, omega={v.angular.z})')
    if limits is not None:
        check_position('odometry', ('pose.pose.position.x', 'pose.pose.position.y'),
                       (p.x, p.y), limits.position)
        check_speed('odometry', ('twist.twist.linear.x', 'twist.twist.angular.z'),
                    (v.linear.x, v.angular.z), limits.speed)
    try:
        q = msg.pose.pose.orientation
        psi = yaw_of(q.x, q.y, q.z, q.w)
    except SampleError as exc:
        raise SampleError(f'odometry rejected: {exc}') from None
    t_ns = stamp_ns(msg.header.stamp.sec, msg.header.stamp.nanosec)
    u, omega = float(v.linear.x), float(v.angular.z)
    if guard is not None:
        guard.check(t_ns / NS, (u, omega))
    return t_ns, RobotState(t=t_ns / NS, x=float(p.x), y=float(p.y), psi=psi, u=u, omega=omega)


def twist_to_pair(twist: Any, limits: Limits | None = None,
                  what: str = 'velocity') -> tuple[float, float]:
    """
    Return ``(linear.x, angular.z)`` of a Twist.

    Raises
    ------
    SampleError
        either is not finite, or (with ``limits``) beyond ``limits.speed``.

    """
    u, w = float(twist.linear.x), float(twist.angular.z)
    if not all_finite(u, w):
        raise SampleError(f'{what} rejected: non-finite linear.x={u} or angular.z={w}')
    if limits is not None:
        check_speed(what, ('linear.x', 'angular.z'), (u, w), limits.speed)
    return u, w


def trajectory_to_reference(msg: Any, limits: Limits | None = None
                            ) -> Reference:
    """
    Return the reference of point h that a MultiDOFJointTrajectory carries.

    Point times are ``header.stamp + time_from_start``; positions ``transforms[0].translation``;
    velocities ``velocities[0].linear`` when every point has one (else derived from the
    positions); accelerations likewise. With ``limits``, a position beyond
    ``limits.position``, a velocity component or the speed implied by two consecutive points
    beyond ``limits.speed[0]``, or an acceleration component beyond ``limits.acceleration[0]``
    is rejected too.

    Raises
    ------
    SampleError
        no point, a point without a transform, non-finite or implausible values (the point
        and field named), times not increasing.

    """
    if not msg.points:
        raise SampleError('reference rejected: the trajectory has no point')
    t0 = stamp_ns(msg.header.stamp.sec, msg.header.stamp.nanosec)
    times, pos, vel, acc = [], [], [], []
    for i, pt in enumerate(msg.points):
        if not pt.transforms:
            raise SampleError(f'reference rejected: point {i} has no transform')
        tr = pt.transforms[0].translation
        times.append((t0 + stamp_ns(pt.time_from_start.sec, pt.time_from_start.nanosec)) / NS)
        pos.append((tr.x, tr.y))
        if pt.velocities:
            vel.append((pt.velocities[0].linear.x, pt.velocities[0].linear.y))
        if pt.accelerations:
            acc.append((pt.accelerations[0].linear.x, pt.accelerations[0].linear.y))
    n = len(times)
    ref = Reference(times, pos, vel if len(vel) == n else None,
                    acc if len(acc) == n and len(vel) == n else None)
    if limits is not None:
        _check_reference(ref, limits, pos, vel, acc)
    return ref


def _check_reference(ref: Reference, limits: Limits, pos: list, vel: list, acc: list) -> None:
    what = 'reference'
    v_max = limits.speed[0]
    for i, p in enumerate(pos):
        check_position(what, (f'points[{i}].transforms[0].translation.x',
                              f'points[{i}].transforms[0].translation.y'), p, limits.position)
    for i, v in enumerate(vel):
        check_speed(what, (f'points[{i}].velocities[0].linear.x',
                           f'points[{i}].velocities[0].linear.y'), v, (v_max, v_max))
    a_max = limits.acceleration[0]
    for i, a in enumerate(acc):
        check_speed(what, (f'points[{i}].accelerations[0].linear.x',
                           f'points[{i}].accelerations[0].linear.y'), a, (a_max, a_max))
    for i in range(1, len(pos)):
        dt = float(ref.t[i] - ref.t[i - 1])
        speed = math.hypot(pos[i][0] - pos[i - 1][0], pos[i][1] - pos[i - 1][1]) / dt
        if speed > v_max:
            raise SampleError(f'reference rejected: points {i - 1} and {i} are '
                              f'{speed * dt:.6g} m apart in {dt:.3g} s ({speed:.6g} m/s, beyond '
                              f'the plausible {v_max:g} m/s)')
