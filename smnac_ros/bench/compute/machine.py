"""
What the figures of ``smnac bench compute`` depend on: the machine, its load, the tree.

:func:`machine_info`: CPUs, Python, rclpy and the RMW, numpy and the git commit of the
tree; :func:`load_average`: the 1, 5 and 15 minute load, taken before and after a run.
"""

from __future__ import annotations

import os
from pathlib import Path
import platform
import subprocess
from typing import Any

import numpy as np

__all__ = ['machine_info', 'load_average']


def machine_info() -> dict[str, Any]:
    """Return what the figures depend on: CPUs, Python, rclpy and RMW, load, the tree."""
    import importlib.metadata as md

    def version(*names: str) -> str | None:
        for name in names:
            try:
                return md.version(name)
            except md.PackageNotFoundError:
                continue
        return None

    info: dict[str, Any] = {
        'nproc': os.cpu_count(), 'python': platform.python_version(),
        'platform': platform.platform(), 'processor': _cpu_model(),
        'rclpy': version('ros-jazzy-rclpy', 'ros-rclpy', 'rclpy'),
        'rmw': os.environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp (default)'),
        'rmw_version': version('ros-jazzy-rmw-fastrtps-cpp', 'ros-rmw-fastrtps-cpp'),
        'numpy': np.__version__,
    }
    try:
        # the tree this package is in: smnac_ros/bench/compute/machine.py -> the root
        root = Path(__file__).resolve().parents[3]
        rev = subprocess.run(['git', '-C', str(root), 'rev-parse', '--short', 'HEAD'],
                             capture_output=True, text=True, timeout=5)
        if rev.returncode == 0:
            dirty = subprocess.run(['git', '-C', str(root), 'status', '--porcelain',
                                    '--untracked-files=no'],
                                   capture_output=True, text=True, timeout=5)
            info['commit'] = rev.stdout.strip() + (' (with uncommitted changes)'
                                                   if dirty.stdout.strip() else '')
    except (OSError, subprocess.SubprocessError):
        pass
    return info


def _cpu_model() -> str | None:
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or None


def load_average() -> list[float] | None:
    """Return the load average over 1, 5 and 15 minutes (None where the system has none)."""
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None
