"""
The ROS runs of ``smnac bench compute``: the latency chains and the lockstep graph.

:func:`chain_processes` names the processes of each chain (the two controller processes,
the two nodes composed in one, the bare rclpy relays of :mod:`smnac_ros.bench.relay` in
``rclpy.spin`` or the EventsExecutor); :func:`measure_chain` starts one in a ROS domain,
drives it with a :class:`~smnac_ros.bench.compute.driver.Driver` at each rate and returns
its latency (:func:`~smnac_ros.bench.compute.figures.latency_stats`), the CPU share of each
process and its round trips; :func:`lockstep_rate` runs the demo's graph in lockstep sim
time. rclpy is imported only when a run starts.
"""

from __future__ import annotations

import os
from pathlib import Path
import time
from typing import Any, Sequence

from smnac_ros.bench.compute.driver import Driver
from smnac_ros.bench.compute.figures import latency_stats

__all__ = ['chain_processes', 'measure_chain', 'lockstep_rate']


def chain_processes(chain: str) -> list[Any]:
    """
    Return the processes of one chain: ``project``, ``composed``, ``bare`` or ``bare_events``.

    project: ``kinematic_controller`` and ``smnac_controller`` (``sw1_initially_on``,
    ``cmd_vel_stamped``) with their config files; composed: the same two nodes in one process
    (``controllers``; the two parameters reach only smnac_controller, which declares them);
    bare: two relays (odom -> velocity_reference -> cmd_vel) spun by ``rclpy.spin``, the
    yardstick; bare_events: the same relays in rclpy's EventsExecutor.
    """
    from smnac_ros.bench.relay import relay_process
    from smnac_ros.core.config import config_file
    from smnac_ros.graph import NodeProcess

    if chain == 'project':
        return [NodeProcess('kinematic_controller', 'kinematic_controller', {},
                            config_file('kinematic_controller')),
                NodeProcess('smnac_controller', 'smnac_controller',
                            {'sw1_initially_on': True, 'cmd_vel_stamped': True},
                            config_file('smnac_controller'))]
    if chain == 'composed':
        # both files first: a -p given before a later --params-file loses to the file
        return [NodeProcess('controllers', 'controllers', {}, config_file('kinematic_controller'),
                            ['--params-file', str(config_file('smnac_controller')),
                             '-p', 'sw1_initially_on:=true', '-p', 'cmd_vel_stamped:=true'])]
    if chain in ('bare', 'bare_events'):
        executor = 'spin' if chain == 'bare' else 'events'
        return [relay_process('relay_kinematic', 'odom', 'velocity_reference', 'odometry',
                              executor),
                relay_process('relay_smnac', 'velocity_reference', 'cmd_vel',
                              'twist_stamped', executor)]
    raise ValueError(f'unknown chain {chain!r} (project, composed, bare or bare_events)')


#: subscriptions each chain must have before the driver starts: topic -> count
_READY = {'project': {'odom': 2, 'reference_trajectory': 1, 'velocity_reference': 1},
          'composed': {'odom': 2, 'reference_trajectory': 1, 'velocity_reference': 1},
          'bare': {'odom': 1, 'velocity_reference': 1},
          'bare_events': {'odom': 1, 'velocity_reference': 1}}


def measure_chain(chain: str, rates: Sequence[tuple[float, float]], domain_id: int,
                  warmup: float = 1.0, grace: float = 1.0, round_trip_seconds: float = 3.0,
                  log_dir: Path | None = None, timeout: float = 20.0,
                  env: dict[str, str] | None = None) -> dict[str, Any]:
    """
    Start one chain in ``domain_id``; return its latency at each rate and its round trips.

    ``env`` is added to the processes' environment (e.g. ``SMNAC_EXECUTOR``).

    For each ``(rate, seconds)``: drive ``warmup`` seconds unmeasured (and at least until a
    command has come back), then ``seconds`` measured, then wait ``grace`` for the last
    commands; :func:`latency_stats` of what was sent and received. Then
    ``round_trip_seconds`` of round trips. The chain's processes are stopped at the end.

    Raises
    ------
    DemoError
        a process exited, or the chain did not connect or answer within ``timeout``.

    """
    from smnac_ros.graph import DemoError, graph_env, ProcessGroup, ros_context

    out: dict[str, Any] = {'chain': chain, 'env': dict(env or {}), 'rates': []}
    group = ProcessGroup({**graph_env(domain_id), **(env or {})}, log_dir)
    with ros_context(domain_id) as ctx:
        driver = Driver(ctx)
        try:
            for spec in chain_processes(chain):
                group.start(spec)
            deadline = time.monotonic() + timeout
            while not driver.ready(_READY[chain]):
                group.check()
                if time.monotonic() > deadline:
                    raise DemoError(f'timed out waiting for the {chain} chain to connect')
                time.sleep(0.05)
            while driver.last_received is None:  # first commands: the reference is there
                driver.drive(100.0, 0.1, None)
                group.check()
                if time.monotonic() > deadline:
                    raise DemoError(f'the {chain} chain sent no cmd_vel within {timeout:g} s')
            pids = {spec.name: proc.pid for spec, proc in group.procs}
            for rate, seconds in rates:
                driver.drive(rate, warmup, None)
                sent: dict[int, int] = {}
                cpu0 = _cpu_times(pids)
                driver.drive(rate, seconds, sent)
                cpu = _cpu_share(cpu0, _cpu_times(pids))
                driver.spin_for(grace)
                group.check()
                row = latency_stats(sent, driver.received, rate)
                row['seconds'] = seconds
                row['cpu_percent'] = cpu
                out['rates'].append(row)
                driver.received.clear()
            driver.spin_for(0.3)
            driver.received.clear()
            out['round_trips'] = driver.round_trips(round_trip_seconds)
            group.check()
        finally:
            group.stop()
            driver.close()
    return out


def _cpu_times(pids: dict[str, int]) -> dict[str, tuple[float, float]]:
    """Return (wall, CPU seconds) of this process (``driver``) and of each of ``pids``."""
    now = time.monotonic()
    out = {'driver': (now, time.process_time())}
    tick = os.sysconf('SC_CLK_TCK') if hasattr(os, 'sysconf') else 100
    for name, pid in pids.items():
        try:
            fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
            out[name] = (now, (int(fields[11]) + int(fields[12])) / tick)
        except (OSError, IndexError, ValueError):
            continue
    return out


def _cpu_share(before: dict[str, tuple[float, float]],
               after: dict[str, tuple[float, float]]) -> dict[str, float]:
    """Return each process's CPU use between two :func:`_cpu_times` in % of one CPU."""
    out = {}
    for name, (w0, c0) in before.items():
        if name in after and after[name][0] > w0:
            out[name] = 100.0 * (after[name][1] - c0) / (after[name][0] - w0)
    return out


def lockstep_rate(domain_id: int, duration: float = 60.0,
                  log_dir: Path | None = None) -> dict[str, Any]:
    """
    Run the demo's graph in lockstep for ``duration`` sim seconds; return its step rate.

    ``smnac demo``'s processes (:func:`~smnac_ros.graph.run.run_graph` of the default
    :class:`~smnac_ros.graph.table.GraphConfig`: the figure eight at the demo's 0.1 s control
    period, ``pioneer_sim`` publishing /clock in lockstep, the controllers on sim time) with
    Sw1 on from the start and no recorder; steps per wall second from the unpause to the end.
    """
    from smnac_ros.graph import DEFAULT_CONTROL_PERIOD, GraphConfig, run_graph

    cfg = GraphConfig(control_period=DEFAULT_CONTROL_PERIOD)
    # it runs faster than real time, or it is broken: give up after the start and 1x
    res = run_graph(cfg, domain_id, float(duration), switch_at=0.0, log_dir=log_dir,
                    timeout=30.0 + duration)
    steps = int(round(duration / cfg.control_period))
    return {'sim_s': float(duration), 'period_s': cfg.control_period, 'steps': steps,
            'wall_s': res.wall_time_s, 'steps_per_s': steps / res.wall_time_s,
            'speedup': res.speedup, 'samples': len(res.monitor.truth),
            'total_wall_s': res.total_wall_time_s}
