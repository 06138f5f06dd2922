"""
The ROS graph of Fig. 2 as processes: its table, their supervision, readiness and a run.

- :mod:`~smnac_ros.graph.table`: the one table of the graph's nodes and parameters
  (:class:`GraphConfig` -> :func:`graph_nodes`), from which both ``smnac demo``'s processes
  (:func:`graph_processes`) and ``launch/smnac_sim.launch.py``'s nodes (:func:`launch_nodes`)
  come; :func:`recorder_process` adds ``bag_recorder``.
- :mod:`~smnac_ros.graph.processes`: :class:`NodeProcess`, :class:`ProcessGroup` (start,
  watch, stop), :func:`graph_env`, :class:`DemoError`.
- :mod:`~smnac_ros.graph.monitor`: :class:`GraphMonitor`, the supervisor's node that collects
  a run and calls the Sw1 and pause services; :mod:`~smnac_ros.graph.context`:
  :func:`ros_context`, the supervisor's private rclpy context.
- :mod:`~smnac_ros.graph.readiness`: :func:`graph_ready`, :func:`start_graph` (start, wait
  until connected, unpause), :func:`spin_until`, :data:`STOP`.
- :mod:`~smnac_ros.graph.run`: :func:`run_graph` (all of it, with the Sw1 switch at an exact
  step) -> :class:`GraphRun`, :func:`run_metrics`, and the offline twin
  :func:`offline_scenario` / :func:`frozen_metrics`.
- :mod:`~smnac_ros.graph.teleop`: :func:`run_teleop`, smnac_controller under a teleop-like
  source (``smnac demo --source teleop``) -> :class:`TeleopRun`, :func:`teleop_summary`.
- :mod:`~smnac_ros.graph.defaults`: the demo's default scenario.

Every name is importable from here; a module is imported on first use, so that importing the
package (or the CLI) loads rclpy only where a name needs it (the monitor, a run).
"""

from __future__ import annotations

import importlib
from typing import Any

#: name -> the module of this package that defines it
_WHERE = {
    **dict.fromkeys(('DEFAULT_CONTROL_PERIOD', 'DEFAULT_DURATION', 'DEFAULT_LOAD_CHANGE_TIME',
                     'DEFAULT_LOAD_FACTOR', 'DEFAULT_ROBOT', 'DEFAULT_SWITCH_AT',
                     'DEFAULT_TIME_SCALE', 'DEFAULT_TRAJECTORY'), 'defaults'),
    **dict.fromkeys(('DemoError', 'DOMAIN_IDS', 'NodeProcess', 'ProcessGroup', 'ProcessSpec',
                     'default_domain_id', 'fast_discovery', 'graph_env', 'param_text',
                     'PROFILE_VARIABLES'), 'processes'),
    **dict.fromkeys(('GraphConfig', 'GraphNode', 'LAUNCH_ARGUMENTS', 'LaunchArgument',
                     'RECORDER_TOPICS', 'graph_nodes', 'graph_processes', 'launch_config',
                     'launch_nodes', 'node_process', 'recorder_process'), 'table'),
    **dict.fromkeys(('GraphMonitor', 'MONITOR_TOPICS', 'TOPIC_NAMES', 'make_monitor'),
                    'monitor'),
    'ros_context': 'context',
    **dict.fromkeys(('STOP', 'call_service', 'graph_ready', 'spin_until', 'start_graph',
                     'subscribed'), 'readiness'),
    **dict.fromkeys(('GraphRun', 'frozen_metrics', 'offline_scenario', 'run_graph',
                     'run_metrics'), 'run'),
    **dict.fromkeys(('TeleopRun', 'run_teleop', 'teleop_processes', 'teleop_summary',
                     'TELEOP_ODOM_RATE'), 'teleop'),
}

__all__ = sorted(_WHERE, key=str.lower)


def __getattr__(name: str) -> Any:
    """Return ``name`` from the module of this package that defines it (PEP 562)."""
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    return getattr(importlib.import_module(f'{__name__}.{module}'), name)


def __dir__() -> list[str]:
    """Return the public names of the package."""
    return list(__all__)
