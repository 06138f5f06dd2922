"""
A run of the graph: start it, switch Sw1 at an exact step, stop after a span of sim time.

:func:`run_graph` starts the processes of :func:`~smnac_ros.graph.table.graph_processes`
(and ``extra`` ones: a recorder) in a :class:`~smnac_ros.graph.processes.ProcessGroup`, with a
:class:`~smnac_ros.graph.monitor.GraphMonitor` in this process, and returns a
:class:`GraphRun`; :func:`run_metrics` is the distance error and metrics of what the monitor
collected. Its offline twin: :func:`offline_scenario` is the same scenario for the core's loop
(:func:`smnac_ros.core.loop.simulate`), :func:`frozen_metrics` runs it with the adaptation
frozen.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
from pathlib import Path
import time
from typing import Any, Callable, Sequence

import numpy as np

from smnac_ros.core.config import load_params
from smnac_ros.core.model import Disturbance, parse_theta
from smnac_ros.core.stamps import NS, to_ns
from smnac_ros.graph.processes import DemoError, graph_env, NodeProcess, ProcessGroup
from smnac_ros.graph.readiness import call_service, start_graph, STOP, wait
from smnac_ros.graph.table import graph_processes, GraphConfig

__all__ = ['EXTRA_SETTLE', 'EXTRA_START_SETTLE', 'GraphRun', 'frozen_metrics',
           'offline_scenario', 'run_graph', 'run_metrics']

#: wall seconds the graph stays up, the sim paused, after a run with ``extra`` processes (a
#: recorder), before it is stopped: what the recorder has not taken when the sim exits is lost.
#: 0.5 s lost the last 4 of 301 samples once, in a fresh clone's `make test` (the recorder at
#: nice 19 in the lockstep lane, beside the real-time graphs, on two cores)
EXTRA_SETTLE = 2.0
#: wall seconds between a connected graph and the sim's first step when ``extra`` processes (a
#: recorder) run: the monitor seeing the recorder's subscriptions is not the sim's publishers
#: matching them. 0.3 s (start_graph's default) lost the first 3 of 301 samples once, in a
#: fresh clone's `make test` (the recorder at nice 19 in the lockstep lane, two cores)
EXTRA_START_SETTLE = 1.5


@dataclass
class GraphRun:
    """A finished run of :func:`run_graph`: the monitor's data and the timing."""

    monitor: Any
    #: wall seconds from the start of the sim to ``duration`` of sim time
    wall_time_s: float
    #: sim seconds per wall second
    speedup: float
    #: what the Sw1 service answered (None without a switch)
    switch_response: str | None
    #: wall seconds from the first process started to the end
    total_wall_time_s: float
    #: each process's exit code after the stop, by name
    exit_codes: dict[str, int | None] = field(default_factory=dict)


def run_graph(cfg: GraphConfig, domain_id: int, duration: float,
              switch_at: float | None = None, *, topics: Sequence[str] | None = None,
              log_dir: Path | None = None, extra: Sequence[NodeProcess] = (),
              timeout: float = 120.0, progress: Callable[[float], None] | None = None
              ) -> GraphRun:
    """
    Run the graph of ``cfg`` in ``domain_id`` for ``duration`` seconds of sim time.

    The sim starts paused and runs once the graph is connected. Sw1 goes on at ``switch_at``
    through the service, exactly at that control step: the sim pauses there (``pause_at``),
    the service is called, the sim resumes, and the controller switches at the next step
    (``switch_at`` 0: ``sw1_initially_on``). ``extra`` processes (a recorder) start first and
    stop last; the sim's first step waits :data:`EXTRA_START_SETTLE` s after the graph is
    connected, and after the run the sim is paused for :data:`EXTRA_SETTLE` s before anything
    stops, so that they take the last messages. ``topics``: what the monitor collects (default
    :data:`~smnac_ros.graph.monitor.MONITOR_TOPICS`).

    Raises
    ------
    DemoError
        a process died, or the run did not finish within ``timeout`` wall seconds.

    """
    from rclpy.executors import SingleThreadedExecutor

    from smnac_ros.graph.context import ros_context
    from smnac_ros.graph.monitor import make_monitor, MONITOR_TOPICS

    topics = MONITOR_TOPICS if topics is None else tuple(topics)
    overrides = {k: dict(v) for k, v in cfg.overrides.items()}
    sw1_on = cfg.sw1_initially_on
    if switch_at is not None and switch_at <= 0.0:
        sw1_on, switch_at = True, None
    if switch_at is not None:
        overrides.setdefault('pioneer_sim', {})['pause_at'] = float(switch_at)
    specs = list(extra) + graph_processes(replace(cfg, sw1_initially_on=sw1_on,
                                                  start_paused=True, overrides=overrides))
    wall0 = time.monotonic()
    deadline = wall0 + timeout
    group = ProcessGroup(graph_env(domain_id), log_dir)
    response = None
    with ros_context(domain_id) as ctx:
        monitor = make_monitor(ctx, cfg.namespace, cfg.stamped, topics)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(monitor)
        try:
            start_graph(group, executor, monitor, specs,
                        timeout=max(1.0, deadline - time.monotonic()),
                        **({'settle': EXTRA_START_SETTLE} if extra else {}))
            start = time.monotonic()
            if not cfg.lockstep:  # real time: what came while paused is not part of the run
                monitor.truth.clear()
                monitor.first_truth_ns = monitor.latest_truth_ns = None
            while monitor.elapsed < duration - 1e-9:
                if STOP.is_set():
                    raise KeyboardInterrupt
                executor.spin_once(timeout_sec=0.02)
                group.check()
                if time.monotonic() > deadline:
                    raise DemoError(f'the run did not finish within {timeout:g} s of wall '
                                    f'time (at {monitor.elapsed:.1f} s of {duration:g} s)')
                if switch_at is not None and response is None and monitor.paused_again():
                    response = call_service(executor, [group], monitor.sw1_client, True,
                                            deadline)
                    call_service(executor, [group], monitor.pause_client, False, deadline)
                if progress is not None:
                    progress(monitor.elapsed)
            end = time.monotonic()
            if 'cmd' in topics and cfg.stamped:  # the command of the last step
                last = monitor.latest_truth_ns
                wait(executor, [group], lambda: last in monitor.cmd or
                     time.monotonic() > end + 1.0, deadline, 'the last command')
            if extra:
                # a recorder may lag the sim by a few steps; what a process has not yet taken
                # when its publisher exits is lost, so pause the sim and give it time first
                call_service(executor, [group], monitor.pause_client, True, deadline)
                settled = time.monotonic() + EXTRA_SETTLE
                wait(executor, [group], lambda: time.monotonic() > settled, deadline,
                     'the extra processes to take the last messages')
        finally:
            group.stop()
            executor.shutdown()
            monitor.destroy_node()
    wall = end - start
    return GraphRun(monitor, wall, duration / wall if wall > 0 else math.inf, response,
                    end - wall0, group.exit_codes())


def run_metrics(monitor: Any, a: float, duration: float, switch_time: float | None,
                blend_time: float = 1.0) -> dict[str, Any]:
    """
    Return the metrics of a collected run (:func:`smnac_ros.core.evaluation.evaluate`).

    The samples are the ground-truth stamps ``t`` up to ``duration`` after the first one (in
    lockstep the first is 0); the distance error is ``|h_ref(t) - h(t)|`` with ``h`` from the
    ground truth and ``h_ref`` from the references received, joined (core.reference.merge)
    and evaluated at ``t`` (a stamp outside them is left out); the commands are matched by
    stamp (none unless every sample has one). Besides the evaluation's metrics: ``samples``,
    and ``command_step_at_switch`` from the switch to one blend time and one control step
    after it, as ``smnac sim``.

    Raises
    ------
    DemoError
        fewer than two ground-truth samples were received (inside the references).

    """
    from smnac_ros.core.evaluation import evaluate
    from smnac_ros.core.reference import merge

    first = min(monitor.truth) if monitor.truth else 0
    stamps = sorted(k for k in monitor.truth if k - first <= to_ns(duration))
    if len(stamps) < 2:
        raise DemoError('fewer than two ground-truth samples were received')
    t = np.array(stamps, dtype=float) / NS
    cmd = None
    if monitor.cmd and all(k in monitor.cmd for k in stamps):
        cmd = np.array([monitor.cmd[k] for k in stamps])
    run = evaluate(t, [monitor.truth[k] for k in stamps], merge(monitor.references()), a,
                   cmd, switch_time=switch_time, step_window=blend_time + (t[1] - t[0]))
    if len(run.t) < 2:
        raise DemoError(f'fewer than two of the {len(stamps)} ground-truth samples lie inside '
                        'the references received')
    metrics = dict(run.metrics)
    step = metrics.pop('command_step_at_switch')
    metrics['samples'] = len(run.t)
    metrics['command_step_at_switch'] = step
    return metrics


def offline_scenario(cfg: GraphConfig, duration: float, switch_at: float,
                     adapt: bool = True) -> Any:
    """
    Return the :class:`~smnac_ros.core.loop.Scenario` the graph of ``cfg`` runs, for the core.

    The same robot (theta, payload change, ``a``, speed limits, initial pose, disturbances,
    seed), reference (``trajectory``, ``trajectory_bag``, ``time_scale``), control period,
    Sw1 time and blend, kinematic gains and SMNAC configuration (``nominal_theta`` included)
    as the nodes get from ``config/*.yaml`` and ``cfg.overrides``; ``adapt`` False freezes
    the adaptation. It is the lockstep graph's scenario, the odometry ``profile`` included
    (quantisation, transport delay: the loop's drive); real time has no offline counterpart.
    """
    from smnac_ros.core.config import smnac_config
    from smnac_ros.core.kinematic import KinematicController
    from smnac_ros.core.loop import Scenario
    from smnac_ros.core.trajectory import make_trajectory

    p = {name: {**load_params(name), **cfg.overrides.get(name, {})}
         for name in ('pioneer_sim', 'kinematic_controller', 'smnac_controller')}
    sim, kin, smn = p['pioneer_sim'], p['kinematic_controller'], p['smnac_controller']
    if cfg.trajectory_bag:
        from smnac_ros.bag.reference import load_reference
        trajectory = load_reference(cfg.trajectory_bag, cfg.trajectory_bag_namespace,
                                    time_scale=cfg.time_scale)
    else:
        trajectory = make_trajectory(cfg.trajectory, cfg.time_scale)
    load: dict[str, Any] = {}
    if cfg.load_change_time is not None:
        load = {'load_change_time': float(cfg.load_change_time),
                'loaded_theta': cfg.robot_theta.loaded(cfg.load_factor)}

    def pair(name: str) -> tuple[float, float]:
        a, b = (float(v) for v in sim.get(name, (0.0, 0.0)))
        return a, b

    a = float(sim.get('a', 0.2))
    x0, y0, psi0 = (float(v) for v in sim.get('initial_pose', (0.0, 0.0, 0.0)))
    return Scenario(
        controller='smnac', trajectory=trajectory, robot_theta=cfg.robot_theta,
        nominal_theta=parse_theta(smn.get('nominal_theta', 'pioneer2dx'), 'nominal_theta'),
        a=a, duration=float(duration), control_period=float(cfg.control_period),
        switch_at=max(0.0, float(switch_at)), seed=int(sim.get('seed', 0)),
        initial_pose=(x0, y0, psi0),
        disturbance=Disturbance(delta_r=pair('delta_r'), delta_x=pair('delta_x'),
                                process_std=pair('process_noise_std'),
                                velocity_noise_std=pair('velocity_noise_std')),
        smnac=smnac_config(smn),
        kinematic=KinematicController(**{k: float(kin[k]) for k in ('a', 'kx', 'ky', 'lx', 'ly')
                                         if k in kin}),
        adapt=bool(adapt) and bool(smn.get('adapt', True)),
        initial_state_file=str(smn.get('initial_state_file') or '') or None,
        blend_time=float(smn.get('switch_blend_time', 1.0)),
        max_linear_speed=float(sim.get('max_linear_speed', 0.75)),
        max_angular_speed=float(sim.get('max_angular_speed', 1.75)), profile=cfg.profile,
        **load)


def frozen_metrics(cfg: GraphConfig, duration: float, switch_at: float) -> dict[str, Any]:
    """
    Return the metrics of the graph's scenario run offline with the adaptation frozen.

    :func:`offline_scenario` with ``adapt=False`` through :func:`smnac_ros.core.loop.simulate`
    (the same seed): what the SMNAC gives on this scenario when it does not learn. Besides
    the core's metrics: ``wall_time_s``.
    """
    from smnac_ros.core.loop import simulate

    wall0 = time.monotonic()
    res = simulate(offline_scenario(cfg, duration, switch_at, adapt=False))
    metrics = dict(res.metrics)
    metrics['wall_time_s'] = round(time.monotonic() - wall0, 3)
    return metrics
