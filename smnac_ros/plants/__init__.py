"""
Plants that are not Eq. 2: robots simulated by a physics engine, for tests and benchmarks.

:class:`~smnac_ros.plants.mujoco_base.MujocoBase` is a differential-drive base in MuJoCo with
per-wheel PI velocity loops, motor torque limits and the Pioneer firmware's acceleration
limits; it has the interface of :class:`~smnac_ros.core.model.PioneerModel` that the offline
loop uses. MuJoCo is an optional dependency (``pip install mujoco`` or the ``mujoco`` extra):
this package imports without it, and building the plant without it raises a ConfigError.
"""

from __future__ import annotations

from smnac_ros.plants.mujoco_base import mujoco_available, MujocoBase, MujocoBaseParams

__all__ = ['MujocoBase', 'MujocoBaseParams', 'mujoco_available']
