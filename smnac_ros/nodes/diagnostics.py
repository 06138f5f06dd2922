"""
A node's health on ``/diagnostics``.

Counters, rejection bursts and a status, published on the steady clock (so health keeps
flowing while sim time stands still).
"""

from __future__ import annotations

import time
from typing import Any, Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from smnac_ros.core.plausibility import RejectionLog

__all__ = [
    'steady_clock',
    'Diagnostics',
]


def steady_clock() -> Clock:
    """Return a steady (monotonic wall) clock for timers that must run while sim time stops."""
    return Clock(clock_type=ClockType.STEADY_TIME)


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
