"""
Time stamps and headings: the one place that converts them (no rclpy, no message types).

Everything here works on plain numbers, so that the nodes (rclpy messages), the bag readers
(rosbags messages or dicts) and the offline tools share one formula each:

- integer nanoseconds <-> ``(sec, nanosec)`` pairs (``builtin_interfaces/Time`` and
  ``Duration``) and seconds;
- a heading ``psi`` <-> a rotation about z as a quaternion ``(x, y, z, w)``.

Times are integer nanoseconds wherever they are compared or stored (a float second cannot hold
a ROS stamp exactly) and become seconds once, with :func:`seconds`.
"""

from __future__ import annotations

import math

from smnac_ros.core.errors import SampleError

__all__ = [
    'NS',
    'QUATERNION_TOLERANCE',
    'stamp_ns',
    'split_ns',
    'seconds',
    'to_ns',
    'yaw_of',
    'quaternion_of_yaw',
]

#: nanoseconds per second
NS = 1_000_000_000

#: a quaternion whose norm is further than this from 1 is not a rotation (tf2's tolerance)
QUATERNION_TOLERANCE = 0.01


def stamp_ns(sec: int, nanosec: int) -> int:
    """Return a ``(sec, nanosec)`` stamp as integer nanoseconds."""
    return int(sec) * NS + int(nanosec)


def split_ns(t_ns: int) -> tuple[int, int]:
    """Return integer nanoseconds as ``(sec, nanosec)`` with ``0 <= nanosec < 1e9``."""
    sec, nanosec = divmod(int(t_ns), NS)
    return sec, nanosec


def seconds(t_ns: int) -> float:
    """Return integer nanoseconds as seconds, rounded once."""
    return int(t_ns) / NS


def to_ns(t: float) -> int:
    """Return seconds as the nearest integer nanoseconds."""
    return int(round(t * NS))


def yaw_of(x: float, y: float, z: float, w: float) -> float:
    """
    Return the heading (rad, in (-pi, pi]) of the rotation the quaternion ``(x, y, z, w)`` is.

    The formula ``atan2(2 (w z + x y), w^2 + x^2 - y^2 - z^2)`` does not depend on the norm;
    a norm within :data:`QUATERNION_TOLERANCE` of 1 is accepted, anything else is not a
    rotation.

    Raises
    ------
    SampleError
        a non-finite component, or a norm not close to 1 (a zero or a huge quaternion).

    """
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z) and math.isfinite(w)):
        raise SampleError('orientation quaternion holds a non-finite value')
    if max(abs(x), abs(y), abs(z), abs(w)) > 2.0:
        raise SampleError(f'orientation quaternion ({x:.6g}, {y:.6g}, {z:.6g}, {w:.6g}) is not '
                          'a unit quaternion')
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if abs(n - 1.0) > QUATERNION_TOLERANCE:
        raise SampleError(f'orientation quaternion ({x:.6g}, {y:.6g}, {z:.6g}, {w:.6g}) has '
                          f'norm {n:.6g}, not 1 (not a rotation)')
    return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


def quaternion_of_yaw(psi: float) -> tuple[float, float, float, float]:
    """Return the rotation about z by ``psi`` (rad) as ``(x, y, z, w)``."""
    return 0.0, 0.0, math.sin(0.5 * psi), math.cos(0.5 * psi)
