"""
Write an offline run (:class:`smnac_ros.core.loop.SimResult`) as a rosbag2 bag.

The bag holds what the ROS graph would record: ``odom``, ``pioneer_sim/ground_truth``,
``reference_trajectory`` (one set-point per control instant), ``velocity_reference``,
``cmd_vel`` and the latched ``smnac_controller/sw1_state``, all on the run's sim-time clock. It
lets ``smnac report`` be checked against the core's own metrics for the same run.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable

from smnac_ros.bag.writer import write_bag
from smnac_ros.core.loop import SimResult
from smnac_ros.core.stamps import quaternion_of_yaw, split_ns, to_ns

__all__ = ['write_sim_bag']


def write_sim_bag(res: SimResult, path: str | os.PathLike[str], a: float = 0.2,
                  storage: str = 'mcap',
                  extra: Iterable[tuple[str, str, int, bytes]] = ()) -> Path:
    """
    Write ``res`` to a new bag at ``path``; return the path.

    ``extra`` messages ``(topic, msgtype, receive time ns, serialized data)`` are written
    too, e.g. ``smnac_controller/state`` or ``pioneer_sim/true_theta``.
    """
    from builtin_interfaces.msg import Duration, Time
    from geometry_msgs.msg import Transform, Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Bool
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

    def stamp(t: float) -> Time:
        sec, nanosec = split_ns(to_ns(t))
        return Time(sec=sec, nanosec=nanosec)

    msgs = []
    prev_sw1 = None
    for k, t in enumerate(res.t):
        ns = to_ns(t)
        odom = Odometry()
        odom.header.stamp = stamp(t)
        odom.header.frame_id = 'odom'
        odom.child_frame_id = 'base_link'
        x, y, psi = res.pose[k]
        odom.pose.pose.position.x, odom.pose.pose.position.y = float(x), float(y)
        _, _, odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = quaternion_of_yaw(
            float(psi))
        odom.twist.twist.linear.x = float(res.x[k, 0])
        odom.twist.twist.angular.z = float(res.x[k, 1])
        data = serialize_message(odom)
        msgs.append(('/odom', 'nav_msgs/msg/Odometry', ns, data))
        msgs.append(('/pioneer_sim/ground_truth', 'nav_msgs/msg/Odometry', ns, data))
        traj = MultiDOFJointTrajectory()
        traj.header.stamp = stamp(t)
        traj.header.frame_id = 'odom'
        traj.joint_names = ['h']
        pt = MultiDOFJointTrajectoryPoint()
        tf = Transform()
        tf.translation.x, tf.translation.y = float(res.h_ref[k, 0]), float(res.h_ref[k, 1])
        tf.rotation.w = 1.0
        pt.transforms = [tf]
        pt.time_from_start = Duration()
        traj.points = [pt]
        msgs.append(('/reference_trajectory', 'trajectory_msgs/msg/MultiDOFJointTrajectory',
                     ns, serialize_message(traj)))
        vref = TwistStamped()
        vref.header.stamp = stamp(t)
        vref.twist.linear.x, vref.twist.angular.z = (float(v) for v in res.x_ref[k])
        msgs.append(('/velocity_reference', 'geometry_msgs/msg/TwistStamped', ns,
                     serialize_message(vref)))
        cmd = Twist()
        cmd.linear.x, cmd.angular.z = (float(v) for v in res.cmd[k])
        msgs.append(('/cmd_vel', 'geometry_msgs/msg/Twist', ns, serialize_message(cmd)))
        if bool(res.sw1[k]) != prev_sw1:
            prev_sw1 = bool(res.sw1[k])
            msgs.append(('/smnac_controller/sw1_state', 'std_msgs/msg/Bool', ns,
                         serialize_message(Bool(data=prev_sw1))))
    msgs.extend(extra)
    msgs.sort(key=lambda m: m[2])  # stable: in time order, each instant as written
    return write_bag(path, msgs, storage=storage)
