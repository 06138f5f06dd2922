"""
Build ROS messages from the core's types, and the stamp and quaternion messages of rclpy.

Reading messages into the core's types is :mod:`smnac_ros.core.messages` (the same parser
serves the nodes and the bag readers); the numbers behind stamps and headings are
:mod:`smnac_ros.core.stamps`.
"""

from __future__ import annotations

from typing import Sequence

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Quaternion, Transform, Twist, Vector3
from nav_msgs.msg import Odometry
from smnac_ros.core.model import RobotState
from smnac_ros.core.stamps import quaternion_of_yaw, split_ns, stamp_ns, yaw_of
from smnac_ros.core.trajectory import Sample
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

__all__ = [
    'time_to_ns',
    'ns_to_time',
    'ns_to_duration',
    'yaw_to_quaternion',
    'quaternion_to_yaw',
    'state_to_odometry',
    'samples_to_trajectory',
]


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
