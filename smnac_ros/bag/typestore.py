"""
The message types of a bag: the rosbags typestore of ROS 2 Jazzy and rclpy's message classes.

Bags are read and written with :func:`jazzy_typestore` (rosbags' own definitions, no ROS
install needed); the bag nodes, which publish and subscribe, import the rclpy class of a type
by its name with :func:`message_class`.
"""

from __future__ import annotations

import importlib

from rosbags.typesys import get_typestore, Stores
from rosbags.typesys.store import Typestore

from smnac_ros.core.errors import UnknownMessageTypeError

__all__ = ['jazzy_typestore', 'message_class']

_TYPESTORE: Typestore | None = None


def jazzy_typestore() -> Typestore:
    """Return the (shared, lazily built) rosbags typestore of ROS 2 Jazzy."""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def message_class(msgtype: str) -> type:
    """
    Import the rclpy message class of ``msgtype`` (e.g. ``'nav_msgs/msg/Odometry'``).

    Raises
    ------
    UnknownMessageTypeError
        the type name is malformed or its python package is not installed.

    """
    parts = msgtype.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise UnknownMessageTypeError(
            f'malformed message type name {msgtype!r} (expected pkg/msg/Type)')
    try:
        module = importlib.import_module(f'{parts[0]}.{parts[1]}')
        return getattr(module, parts[2])
    except (ImportError, AttributeError):
        raise UnknownMessageTypeError(
            f'message type {msgtype} is not installed (no python module {parts[0]}.{parts[1]}'
            f' with {parts[2]})') from None
