"""
``smnac bench chaos``: the real graph driven through random faults, one at a time.

- :mod:`~smnac_ros.bench.chaos.schedule`: the faults and their seeded order (no ROS).
- :mod:`~smnac_ros.bench.chaos.judge`: the recovery rule and the per-kind verdicts from the
  recorded samples, the report (no ROS).
- :mod:`~smnac_ros.bench.chaos.run`: the processes, the monitor, the faults (rclpy; imported
  on use).
"""

from __future__ import annotations

__all__: list[str] = []
