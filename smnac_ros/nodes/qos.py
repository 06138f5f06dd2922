"""The QoS profiles of the smnac_ros topics (README "QoS and real time" says why)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = [
    'DATA_QOS',
    'CONTROL_QOS',
    'COMMAND_QOS',
    'LATCHED_QOS',
    'CLOCK_QOS',
]


#: odometry, references, commands: reliable (lockstep must not lose a step), a short queue
DATA_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
#: what a controller acts on (odometry, velocity references, references, commands): reliable
#: (lockstep must not lose a step) and at most the 3 newest unread samples kept, so that a
#: controller that falls behind works through at most 2 older samples before the newest (about
#: 1 ms at 1 kHz) instead of a long queue, and a scheduling hiccup of up to 3 periods loses
#: nothing (keep-last 1 dropped 2-15 % of the odometry at 1 kHz on 2 CPUs, keep-last 3 0.2-3 %)
CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=3,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
#: ``cmd_vel`` into the robot (pioneer_sim): reliable, only the newest unread command kept (the
#: robot executes the newest; an older one queued behind it would only be overwritten)
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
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
