"""The QoS profiles of the smnac_ros topics (README "QoS and real time" says why)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = [
    'DATA_QOS',
    'CONTROL_QOS',
    'LATCHED_QOS',
    'CLOCK_QOS',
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
