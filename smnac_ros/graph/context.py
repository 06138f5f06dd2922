"""A supervisor's private rclpy context: its own ROS domain, localhost-only discovery."""

from __future__ import annotations

from contextlib import contextmanager
import os
from typing import Any, Iterator

__all__ = ['ros_context']


@contextmanager
def ros_context(domain_id: int) -> Iterator[Any]:
    """Yield an rclpy Context in ``domain_id`` with localhost-only discovery; shut it down."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    ctx = Context()
    # Ctrl-C stays Python's KeyboardInterrupt, so that the caller stops its processes first
    rclpy.init(context=ctx, domain_id=int(domain_id),
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)
