"""
``smnac bench compute``: what computing costs, offline and through the ROS processes.

In one run, side by side (issue 9):

1. **Update costs**: the SMNAC update against the kinematic law (Eq. 4), per call, and their
   ratio (:func:`smnac_ros.bench.cost.step_costs`).
2. **Offline real-time factor** of each controller of :data:`smnac_ros.core.loop.CONTROLLERS`:
   :func:`smnac_ros.core.loop.simulate` of the figure eight at a 0.01 s control period (100 Hz),
   sim seconds per wall second.
3. **Latency** odom -> cmd_vel through the two controller processes (``kinematic_controller``,
   ``smnac_controller`` with Sw1 on and cmd_vel stamped), through the same two nodes composed
   in one process (``controllers``: one executor) and through a bare rclpy relay chain with
   the same hops and message types (:mod:`smnac_ros.bench.relay`), at 100 Hz and 1 kHz. A
   driver node in this process publishes Odometry at the rate, each with a unique stamp (and,
   for the kinematic controller, a 1 s reference horizon at 10 Hz), and matches the cmd_vel
   stamps: latency = receipt - publication on this process's monotonic clock. Odometry with
   no command by the end of the run and a grace period counts as *without a command*.
   Median, p90, p99, max, the share without a command and the publication rate achieved.
4. **Lockstep**: the demo's graph in lockstep sim time (``smnac demo``'s processes at its
   0.1 s control period, Sw1 on, no recorder) in steps per wall second, against the round
   trips per second of the bare chain (one odometry, wait for its command, the next) and,
   for reference, of the two controller processes alone.

A benchmark, not a test: it prints its figures and the issue's targets (met or not) and
exits 0; :func:`format_report` writes ``bench/results/compute.md``. Every figure depends on
the machine and on what else runs on it: the report gives the load average before and after.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
import json
import math
import os
from pathlib import Path
import platform
import subprocess
import sys
import tempfile
import threading
import time
from typing import Any, Callable, Sequence

import numpy as np
from smnac_ros.core.stamps import NS, split_ns, stamp_ns

__all__ = [
    'ComputeConfig',
    'latency_stats',
    'update_costs',
    'offline_rtf',
    'measure_chain',
    'lockstep_rate',
    'run_compute',
    'format_report',
    'machine_info',
    'TARGETS',
    'DEFAULT_DOMAIN',
]


#: the first of the three ROS domains the benchmark uses (controllers, bare chain, lockstep)
DEFAULT_DOMAIN = 91

#: the targets of issue 9, judged on this run's figures (informational: nothing fails)
TARGETS = (
    ('1 kHz: median <= 1.5x the bare chain', 1000.0, 'median_ratio', 1.5),
    ('1 kHz: < 1 % of odometry without a command', 1000.0, 'lost_percent', 1.0),
    ('100 Hz: median <= 1.25x the bare chain', 100.0, 'median_ratio', 1.25),
)

#: the driver restarts its schedule when it is this many periods behind
_BEHIND = 5

#: point h ahead of the axle (m), the reference line's speed (m/s)
_A = 0.2
_SPEED = 0.2


@dataclass
class ComputeConfig:
    """What one run measures; :meth:`quick` is a short run (a smoke test, ~40 s)."""

    #: (rate in Hz, measured seconds) of each latency run
    rates: tuple[tuple[float, float], ...] = ((100.0, 10.0), (1000.0, 5.0))
    #: seconds driven at the rate before measuring (discovery, first messages, JIT of caches)
    warmup: float = 1.0
    #: seconds after the last odometry for its command to come
    grace: float = 1.0
    #: seconds of round trips (one odometry, wait for its command, the next)
    round_trip_seconds: float = 3.0
    #: calls per timing of the update costs
    cost_calls: int = 2000
    #: sim seconds of each offline run, and its control period
    offline_duration: float = 60.0
    offline_period: float = 0.01
    #: sim seconds of the lockstep graph (the demo's 0.1 s period); 0 skips it
    lockstep_duration: float = 60.0
    #: ROS domains: this one (the controllers), +1 (the bare chain), +2 (lockstep)
    domain_id: int = DEFAULT_DOMAIN
    #: which chains the latency runs use (in this order)
    chains: tuple[str, ...] = ('project', 'composed', 'bare', 'bare_events')
    #: the project chain again with each of these ``SMNAC_EXECUTOR`` values (None: every
    #: value of ``smnac_ros.nodes.runner.EXECUTORS`` where the nodes have that choice)
    executors: tuple[str, ...] | None = None
    #: directory of the node processes' logs (None: a temporary one)
    log_dir: Path | None = None

    @classmethod
    def quick(cls, **kwargs: Any) -> ComputeConfig:
        """Return a short run: 3 s at 100 Hz, 2 s at 1 kHz, 20 s of lockstep, one executor."""
        base: dict[str, Any] = {
            'rates': ((100.0, 3.0), (1000.0, 2.0)), 'warmup': 0.5, 'grace': 0.5,
            'round_trip_seconds': 1.0, 'cost_calls': 500, 'offline_duration': 10.0,
            'lockstep_duration': 20.0, 'executors': ()}
        base.update(kwargs)
        return cls(**base)


# -- statistics ------------------------------------------------------------------------------


def latency_stats(sent: dict[int, int], received: dict[int, int],
                  rate: float | None = None) -> dict[str, Any]:
    """
    Return the latency figures of one run.

    ``sent`` maps each odometry stamp to its publication time, ``received`` each command's
    stamp to its receipt time (ns on one monotonic clock); a received stamp not in ``sent``
    (a warm-up message, a watchdog's command) is ignored. Figures in ms: ``median_ms``,
    ``p90_ms``, ``p99_ms``, ``max_ms``, ``mean_ms`` (None without a match); ``sent``,
    ``answered``, ``lost`` (sent without a command) and ``lost_percent``; ``achieved_hz``,
    publications per second from the first to the last (``target_hz`` is ``rate``).
    """
    lat = np.array([received[k] - t for k, t in sent.items() if k in received],
                   dtype=float) / 1e6
    n = len(sent)
    out: dict[str, Any] = {'target_hz': rate, 'sent': n, 'answered': int(lat.size),
                           'lost': n - int(lat.size),
                           'lost_percent': 100.0 * (n - lat.size) / n if n else None}
    for key, q in (('median_ms', 50.0), ('p90_ms', 90.0), ('p99_ms', 99.0)):
        out[key] = float(np.percentile(lat, q)) if lat.size else None
    out['max_ms'] = float(lat.max()) if lat.size else None
    out['mean_ms'] = float(lat.mean()) if lat.size else None
    times = sorted(sent.values())
    span = (times[-1] - times[0]) / NS if n > 1 else 0.0
    out['achieved_hz'] = (n - 1) / span if span > 0.0 else None
    return out


# -- offline ---------------------------------------------------------------------------------


def update_costs(n: int = 2000) -> dict[str, Any]:
    """Return microseconds per call (:func:`~smnac_ros.bench.cost.step_costs`) and ratios."""
    from smnac_ros.bench.cost import step_costs

    costs = step_costs(n)
    kin = costs['kinematic_controller.compute']
    smnac = costs['smnac.update']
    # the kinematic-only dynamic controller (cmd = x_ref, its sample checked and saturated):
    # the update the SMNAC's stands in for
    kin_update = costs['kinematic.update']
    return {'us': costs, 'smnac_us': smnac, 'kinematic_us': kin,
            'ratio': smnac / kin if kin > 0 else math.inf,
            'kinematic_update_us': kin_update,
            'ratio_kinematic_update': smnac / kin_update if kin_update > 0 else math.inf,
            # what one SMNAC update takes of a 1 kHz control period
            'smnac_share_of_1ms_percent': smnac / 10.0}


def offline_rtf(duration: float = 60.0, period: float = 0.01,
                controllers: Sequence[str] | None = None,
                repeats: int = 3) -> list[dict[str, Any]]:
    """
    Return the offline real-time factor of each controller (sim seconds per wall second).

    :func:`~smnac_ros.core.loop.simulate` of the figure eight on the nominal 2DX for
    ``duration`` sim seconds at ``period``, with the nodes' SMNAC configuration
    (config/smnac_controller.yaml); ``us_per_step``: wall microseconds per control step of
    the whole loop (reference, kinematic law, Sw1, controller, model). Each run is timed
    ``repeats`` times and the shortest counts (``wall_s``; ``wall_s_median``: the median):
    what other processes take of the CPUs only ever adds.
    """
    from smnac_ros.core.config import load_params, smnac_config
    from smnac_ros.core.loop import CONTROLLERS, Scenario, simulate
    from smnac_ros.core.smnac import jit_enabled, jit_problem

    cfg = smnac_config(load_params('smnac_controller'))
    runs = [(name, name, False) for name in controllers or CONTROLLERS]
    if jit_enabled() and any(name == 'smnac' for name, _, _ in runs):
        # the SMNAC's numpy path too (SMNAC_JIT=0: without numba, the nodes run that)
        at = [name for name, _, _ in runs].index('smnac') + 1
        runs.insert(at, ('smnac (numpy path, SMNAC_JIT=0)', 'smnac', True))
    rows = []
    for label, name, numpy_path in runs:
        walls = []
        saved = os.environ.get('SMNAC_JIT')
        if numpy_path:
            os.environ['SMNAC_JIT'] = '0'
        try:
            # which core the SMNAC's samples ran on (None: not the SMNAC)
            core = ('numpy' if jit_problem() else 'kernel') if name == 'smnac' else None
            for _ in range(max(1, int(repeats))):
                scn = Scenario(controller=name, duration=float(duration),
                               control_period=float(period), smnac=cfg)
                t0 = time.perf_counter()
                res = simulate(scn)
                walls.append(time.perf_counter() - t0)
        finally:
            if numpy_path:
                if saved is None:
                    os.environ.pop('SMNAC_JIT', None)
                else:
                    os.environ['SMNAC_JIT'] = saved
        wall = min(walls)
        steps = len(res.t)
        rows.append({'controller': label, 'sim_s': float(duration), 'period_s': float(period),
                     'steps': steps, 'wall_s': wall, 'repeats': len(walls),
                     'wall_s_median': float(np.median(walls)),
                     'rtf': float(duration) / wall if wall > 0 else math.inf,
                     'us_per_step': 1e6 * wall / max(steps, 1), 'finite': bool(res.finite),
                     'smnac_core': core})
    return rows


# -- the chains ------------------------------------------------------------------------------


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


class _Driver:
    """
    Publishes odometry (and a reference horizon), receives cmd_vel, keeps the times.

    Two threads: the caller's publishes, paced by ``time.sleep`` on the monotonic clock; a
    receiver thread spins the driver's executor (rclpy's EventsExecutor), so that a command's
    receipt is taken as soon as rclpy hands it over, whatever the publishing side is doing.
    (Waiting in ``spin_once`` until the next publication, in one thread, overslept: about 800
    of 1000 Hz with nothing else running.)
    """

    def __init__(self, ctx: Any) -> None:
        from geometry_msgs.msg import TwistStamped
        from nav_msgs.msg import Odometry
        from rclpy.experimental import EventsExecutor
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from trajectory_msgs.msg import MultiDOFJointTrajectory

        from smnac_ros.core.model import RobotState
        from smnac_ros.nodes.convert import state_to_odometry
        from smnac_ros.nodes.qos import DATA_QOS

        self.node = Node('smnac_bench_driver', context=ctx, start_parameter_services=False)
        # the EventsExecutor takes the least CPU per message (the chains share the CPUs with
        # this process); spun by spin_once with a timeout, as the nodes spin it
        self.executor = EventsExecutor(context=ctx)
        self.executor.add_node(self.node)
        self.odom_pub = self.node.create_publisher(Odometry, 'odom', DATA_QOS)
        self.traj_pub = self.node.create_publisher(MultiDOFJointTrajectory,
                                                   'reference_trajectory', DATA_QOS)
        # a deep queue here: a command lost is the chain's, not the driver's
        deep = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd, deep)
        self.odom = state_to_odometry(RobotState(u=_SPEED), 0)
        self.received: dict[int, int] = {}
        self.last_received: int | None = None
        self._awaited: int | None = None
        self._answer = threading.Event()
        self._last_stamp = 0
        self._t0_ns = time.time_ns()
        self._next_ref = 0
        self._stop = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._spin, name='driver-receiver',
                                        daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        try:
            while not self._stop.is_set():
                self.executor.spin_once(timeout_sec=0.05)
        except ExternalShutdownException:
            pass
        except BaseException as exc:  # noqa: B902 (handed to the caller)
            if not self._stop.is_set():
                self._error = exc

    def _on_cmd(self, msg: Any) -> None:
        now = time.monotonic_ns()
        st = msg.header.stamp
        stamp = stamp_ns(st.sec, st.nanosec)
        if stamp not in self.received:
            self.received[stamp] = now
        self.last_received = stamp
        if stamp == self._awaited:
            self._answer.set()

    def check(self) -> None:
        """Raise what stopped the receiver thread, if anything did."""
        if self._error is not None:
            raise RuntimeError(f'the driver stopped receiving: {self._error!r}')

    def ready(self, chain: str) -> bool:
        """Return True once the chain's subscriptions and cmd_vel's publisher are seen."""
        node = self.node
        return (all(node.count_subscribers(t) >= n for t, n in _READY[chain].items())
                and node.count_publishers('cmd_vel') >= 1
                and node.count_subscribers('cmd_vel') >= 1)

    def next_stamp(self) -> int:
        """Return a new stamp (ns of the system clock, later than every earlier one)."""
        stamp = max(time.time_ns(), self._last_stamp + 1)
        self._last_stamp = stamp
        return stamp

    def publish_odom(self, stamp: int | None = None) -> tuple[int, int]:
        """Publish one odometry (the line at SPEED), a new stamp by default; (stamp, time)."""
        if stamp is None:
            stamp = self.next_stamp()
        msg = self.odom
        msg.header.stamp.sec, msg.header.stamp.nanosec = split_ns(stamp)
        msg.pose.pose.position.x = _SPEED * (stamp - self._t0_ns) / NS
        t = time.monotonic_ns()
        self.odom_pub.publish(msg)
        return stamp, t

    def maybe_reference(self, now: int) -> None:
        """Publish the reference horizon (1 s, 11 points) every 100 ms of ``now`` (ns)."""
        if now < self._next_ref:
            return
        self._next_ref = now + NS // 10
        from smnac_ros.core.trajectory import Sample
        from smnac_ros.nodes.convert import samples_to_trajectory

        stamp = time.time_ns()
        t = (stamp - self._t0_ns) / NS
        samples = [Sample(_A + _SPEED * (t + 0.1 * k), 0.0, _SPEED, 0.0, 0.0, 0.0)
                   for k in range(11)]
        offsets = [k * NS // 10 for k in range(11)]
        self.traj_pub.publish(samples_to_trajectory(stamp, offsets, samples))

    def drive(self, rate: float, seconds: float, sent: dict[int, int] | None) -> None:
        """
        Publish odometry at ``rate`` for ``seconds`` (the reference every 100 ms).

        On a fixed schedule: sleep until the next publication is due, publish, and the next
        is one period after the last due time: late ones go out at once until it has caught
        up, but it never falls more than :data:`_BEHIND` periods behind (then the schedule
        restarts from now, and the achieved rate says so).
        """
        period = int(round(NS / rate))
        now = time.monotonic_ns()
        due = now
        end = now + int(seconds * NS)
        sleep = time.sleep
        while now < end:
            if now < due:
                sleep((due - now) / NS)
            else:
                self.maybe_reference(now)
                stamp, t = self.publish_odom()
                if sent is not None:
                    sent[stamp] = t
                due += period
                if due < now - _BEHIND * period:
                    due = now + period
            now = time.monotonic_ns()
        self.check()

    def spin_for(self, seconds: float) -> None:
        """Let commands come for ``seconds`` of wall time."""
        time.sleep(seconds)
        self.check()

    def round_trips(self, seconds: float, timeout: float = 0.5) -> dict[str, Any]:
        """One odometry, wait for its command (at most ``timeout``), the next; for ``seconds``."""
        done = 0
        missed = 0
        t0 = time.monotonic()
        end = t0 + seconds
        times = []
        while time.monotonic() < end:
            self.maybe_reference(time.monotonic_ns())
            self._answer.clear()
            self._awaited = self.next_stamp()  # announced before its command can come
            stamp, t = self.publish_odom(self._awaited)
            self._answer.wait(timeout)
            if stamp in self.received:
                done += 1
                times.append(self.received[stamp] - t)
            else:
                missed += 1
        self._awaited = None
        self.check()
        wall = time.monotonic() - t0
        rtt = np.array(times, dtype=float) / 1e6
        return {'round_trips': done, 'missed': missed, 'wall_s': wall,
                'per_s': done / wall if wall > 0 else None,
                'median_ms': float(np.median(rtt)) if rtt.size else None}

    def close(self) -> None:
        """Stop the receiver thread, destroy the node and its executor."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.executor.shutdown()
        self.node.destroy_node()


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
        driver = _Driver(ctx)
        try:
            for spec in chain_processes(chain):
                group.start(spec)
            deadline = time.monotonic() + timeout
            while not driver.ready(chain):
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


# -- the run ---------------------------------------------------------------------------------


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
        root = Path(__file__).resolve().parents[2]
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


def _load() -> list[float] | None:
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None


def run_compute(cfg: ComputeConfig,
                progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """
    Run every section of the benchmark; return its figures (JSON-ready).

    A section whose processes fail gets ``{'error': message}`` and the run goes on.
    """
    from smnac_ros.core.errors import SmnacError

    say = progress or (lambda text: None)
    t0 = time.perf_counter()
    log_root = cfg.log_dir
    tmp = None
    if log_root is None:
        tmp = tempfile.TemporaryDirectory(prefix='smnac_bench_compute_')
        log_root = Path(tmp.name)
    result: dict[str, Any] = {'config': _config_dict(cfg), 'machine': machine_info(),
                              'qos': _qos_text(), 'load_before': _load()}
    try:
        say('update costs ...')
        result['costs'] = update_costs(cfg.cost_calls)
        say('offline real-time factor ...')
        result['offline'] = offline_rtf(cfg.offline_duration, cfg.offline_period)
        chains: dict[str, Any] = {}
        for label, chain, env in _chain_runs(cfg):
            say(f'latency: {label} at ' + ', '.join(f'{r:g} Hz' for r, _ in cfg.rates)
                + ' ...')
            logs = log_root / label.replace(' ', '_').replace('=', '_')
            try:
                chains[label] = measure_chain(
                    chain, cfg.rates, cfg.domain_id + chain.startswith('bare'), cfg.warmup,
                    cfg.grace, cfg.round_trip_seconds, logs, env=env)
            except SmnacError as exc:
                chains[label] = {'chain': chain, 'env': env,
                                 'error': _with_log(str(exc), logs)}
        result['chains'] = chains
        if cfg.lockstep_duration > 0.0:
            say(f'lockstep: {cfg.lockstep_duration:g} s of sim time ...')
            try:
                result['lockstep'] = lockstep_rate(cfg.domain_id + 2, cfg.lockstep_duration,
                                                   log_root / 'lockstep')
            except SmnacError as exc:
                result['lockstep'] = {'error': _with_log(str(exc), log_root / 'lockstep')}
    finally:
        if tmp is not None:
            tmp.cleanup()
    result['comparison'] = compare(result)
    result['load_after'] = _load()
    result['wall_time_s'] = time.perf_counter() - t0
    return result


def _qos_text() -> dict[str, str]:
    """Return the QoS of the chains' subscriptions and publishers, as words."""
    from smnac_ros.bench.relay import relay_qos

    def words(q: Any) -> str:
        return (f'{q.reliability.name.lower()}, {q.history.name.lower()} {q.depth}, '
                f'{q.durability.name.lower()}')

    sub, pub = relay_qos()
    return {'subscription': words(sub), 'publisher': words(pub)}


def _chain_runs(cfg: ComputeConfig) -> list[tuple[str, str, dict[str, str]]]:
    """Return (label, chain, environment) of each latency run, project variants included."""
    executors = cfg.executors
    if executors is None:
        from smnac_ros.nodes.runner import EXECUTORS
        executors = EXECUTORS
    runs = []
    for chain in cfg.chains:
        runs.append((chain, chain, {}))
        if chain == 'project':
            runs += [(f'project SMNAC_EXECUTOR={x}', 'project', {'SMNAC_EXECUTOR': x})
                     for x in executors]
    return runs


def _with_log(message: str, log_dir: Path) -> str:
    """Return ``message`` with the last lines of the logs in ``log_dir``."""
    tails = []
    for log in sorted(log_dir.glob('*.log')) if log_dir.is_dir() else []:
        lines = log.read_text(errors='replace').strip().splitlines()
        if lines:
            tails.append(f'{log.stem}: {lines[-1]}')
    return message + (' [' + '; '.join(tails) + ']' if tails else '')


def _config_dict(cfg: ComputeConfig) -> dict[str, Any]:
    d = asdict(cfg)
    d['log_dir'] = None if cfg.log_dir is None else str(cfg.log_dir)
    return d


def compare(result: dict[str, Any]) -> dict[str, Any]:
    """Return the project chain against the bare one at each rate, and the issue's targets."""
    chains = result.get('chains', {})
    rows = []
    # against the yardstick (bare: rclpy.spin), then the bare relays in the EventsExecutor
    for against in ('bare', 'bare_events'):
        bare = {r['target_hz']: r for r in chains.get(against, {}).get('rates', [])}
        for label, data in chains.items():
            if data.get('chain', label) not in ('project', 'composed'):
                continue
            project = {r['target_hz']: r for r in data.get('rates', [])}
            for rate in sorted(set(project) & set(bare)):
                p, b = project[rate], bare[rate]
                row: dict[str, Any] = {'chain': label, 'against': against, 'rate_hz': rate}
                for key in ('median_ms', 'p99_ms'):
                    row[key.replace('_ms', '_ratio')] = (p[key] / b[key] if p[key] and b[key]
                                                         else None)
                row['lost_percent'] = p['lost_percent']
                row['bare_lost_percent'] = b['lost_percent']
                rows.append(row)
    # the targets: the project's nodes as they start by default, against the yardstick
    by_rate = {r['rate_hz']: r for r in rows
               if r['chain'] == 'project' and r['against'] == 'bare'}
    targets = []
    for text, rate, key, bound in TARGETS:
        value = by_rate.get(rate, {}).get(key)
        targets.append({'target': text, 'value': value,
                        'met': None if value is None else bool(value <= bound
                                                               if key == 'median_ratio'
                                                               else value < bound)})
    out: dict[str, Any] = {'rates': rows, 'targets': targets}
    lock = result.get('lockstep', {})
    rt = chains.get('bare', {}).get('round_trips', {})
    if lock.get('steps_per_s') and rt.get('per_s'):
        out['lockstep_vs_bare_round_trips'] = lock['steps_per_s'] / rt['per_s']
    return out


# -- the report ------------------------------------------------------------------------------


def _f(v: Any, spec: str = '.3g', none: str = '-') -> str:
    if v is None:
        return none
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return format(v, spec)


def format_report(result: dict[str, Any], command: str = 'smnac bench compute',
                  wall: float | None = None) -> str:
    """Return the figures of :func:`run_compute` as Markdown (bench/results/compute.md)."""
    m = result.get('machine', {})
    lines = ['# `smnac bench compute`: update costs, real-time factor, latency, lockstep', '']
    lines += [f'Command: `{command}` (from the repository root: `PYTHONPATH=. '
              f'.venv/bin/python -m smnac_ros.cli bench compute`)', '']
    lines += [f'Machine: {m.get("nproc")} CPUs ({m.get("processor") or "?"}), Python '
              f'{m.get("python")}, rclpy {m.get("rclpy") or "?"}, {m.get("rmw")} '
              f'{m.get("rmw_version") or ""}, numpy {m.get("numpy")}; tree '
              f'{m.get("commit") or "?"}.'.replace('  ', ' ')]
    before, after = result.get('load_before'), result.get('load_after')
    lines += ['', f'Load average (1, 5, 15 min) before the run: {_load_text(before)}, after: '
              f'{_load_text(after)}. Figures taken while other processes load the machine '
              'are not representative (every process of a chain competes for the same '
              f'{m.get("nproc")} CPUs): re-run when the machine is quiet.']
    nproc = m.get('nproc') or 1
    if before and before[0] > 0.25 * nproc:
        lines += ['', f'**This run was taken on a loaded machine** (1-min load {before[0]:.2f} on '
                  f'{nproc} CPUs before it started): its latencies, losses and rates say more '
                  'about the competition for the CPUs than about the nodes.']
    lines += ['']
    lines += _costs_section(result.get('costs'))
    lines += _offline_section(result.get('offline'))
    lines += _latency_section(result)
    lines += _lockstep_section(result)
    total = wall if wall is not None else result.get('wall_time_s')
    if total is not None:
        lines += [f'({total:.0f} s wall for the whole run.)', '']
    return '\n'.join(lines).rstrip() + '\n'


def _load_text(load: Sequence[float] | None) -> str:
    return '?' if not load else ', '.join(f'{v:.2f}' for v in load)


def _costs_section(costs: dict[str, Any] | None) -> list[str]:
    if not costs:
        return []
    out = ['## Update costs', '',
           'Per call, median of 5 timings (smnac_ros.bench.cost.step_costs); the kinematic law '
           'is Eq. 4, the SMNAC update one sample of the dynamic controller.', '',
           '| call | us |', '| --- | ---: |']
    out += [f'| {name} | {us:.1f} |' for name, us in costs['us'].items()]
    out += ['', f'SMNAC update / kinematic law: **{costs["ratio"]:.1f}x** '
            f'({costs["smnac_us"]:.1f} us against {costs["kinematic_us"]:.1f} us; the SMNAC '
            f'update is {costs["smnac_share_of_1ms_percent"]:.1f} % of a 1 kHz period).']
    if costs.get('ratio_kinematic_update') is not None:
        out += ['', f'SMNAC update / kinematic-only update (kinematic.update: the sample '
                f'checked, cmd = x_ref saturated): **{costs["ratio_kinematic_update"]:.1f}x** '
                f'({costs["smnac_us"]:.1f} us against {costs["kinematic_update_us"]:.1f} us).']
    out += ['']
    return out


def _offline_section(rows: list[dict[str, Any]] | None) -> list[str]:
    if not rows:
        return []
    r0 = rows[0]
    repeats = (f' Each run timed {r0["repeats"]} times, the shortest counts.'
               if r0.get('repeats', 1) > 1 else '')
    out = ['## Offline real-time factor', '',
           f'smnac_ros.core.loop.simulate, the figure eight on the nominal 2DX, '
           f'{r0["sim_s"]:g} s of sim time at a {r0["period_s"]:g} s control period '
           f'({1.0 / r0["period_s"]:g} Hz, {r0["steps"]} steps); no middleware.{repeats}', '',
           '| controller | real-time factor | us per step | wall s |',
           '| --- | ---: | ---: | ---: |']
    out += [f'| {r["controller"]} | {r["rtf"]:.0f}x | {r["us_per_step"]:.1f} | '
            f'{r["wall_s"]:.2f} |' for r in rows]
    return out + ['']


def _latency_section(result: dict[str, Any]) -> list[str]:
    chains = result.get('chains')
    if not chains:
        return []
    cfg = result.get('config', {})
    out = ['## Latency odom -> cmd_vel', '',
           'A driver node in the benchmark process publishes nav_msgs/Odometry on `odom` at '
           'the rate, each with a unique stamp (and a 1 s reference horizon at 10 Hz on '
           '`reference_trajectory`), and matches the stamps of the geometry_msgs/TwistStamped '
           'on `cmd_vel`: latency = receipt - publication. **project**: kinematic_controller '
           '-> smnac_controller (Sw1 on, cmd_vel stamped), two processes. **composed**: the '
           'same two nodes in one process and one executor (`controllers`). **bare**: two '
           'processes of smnac_ros.bench.relay (rclpy.spin, republish at once, the same '
           "message types and the controllers' QoS: subscriptions "
           f'{result.get("qos", {}).get("subscription", "?")}, publishers '
           f'{result.get("qos", {}).get("publisher", "?")}); the yardstick of the targets. '
           "**bare_events**: the same relays spun by rclpy's EventsExecutor as the "
           "project's nodes spin it. A project chain labelled "
           "`SMNAC_EXECUTOR=X` ran with that environment variable (the nodes' executor; the "
           'one that is their default repeats the first run, and the difference between the '
           'two is run-to-run scatter). '
           'Odometry whose command had not come '
           f'{cfg.get("grace", 1.0):g} s after the last one counts as without a command. '
           f'Each rate: {cfg.get("warmup", 1.0):g} s of warm-up, then the measured seconds.',
           'CPU: % of one CPU while measuring, of the driver (this process), the first and '
           'the second hop (composed: the one process of both).',
           '', '| chain | rate | measured s | sent | achieved Hz | median ms | p90 ms | '
           'p99 ms | max ms | without a command | CPU % driver / hop 1 / hop 2 |',
           '| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |']
    errors = []
    for name, data in chains.items():
        if 'error' in data:
            errors.append(f'- {name}: failed: {data["error"]}')
            continue
        for r in data['rates']:
            out.append(f'| {name} | {r["target_hz"]:g} Hz | {r["seconds"]:g} | {r["sent"]} | '
                       f'{_f(r["achieved_hz"], ".0f")} | {_f(r["median_ms"])} | '
                       f'{_f(r["p90_ms"])} | {_f(r["p99_ms"])} | {_f(r["max_ms"])} | '
                       f'{_f(r["lost_percent"], ".2f")} % | {_cpu_text(r.get("cpu_percent"))} |')
    out += [''] + errors + ([''] if errors else [])
    cmp_ = result.get('comparison', {})
    if cmp_.get('rates'):
        out += ['Project chains against the bare ones:', '',
                '| chain | against | rate | median ratio | p99 ratio | without a command '
                '(project / bare) |',
                '| --- | --- | ---: | ---: | ---: | ---: |']
        out += [f'| {r["chain"]} | {r.get("against", "bare")} | {r["rate_hz"]:g} Hz | '
                f'{_f(r["median_ratio"], ".2f")}x | '
                f'{_f(r["p99_ratio"], ".2f")}x | {_f(r["lost_percent"], ".2f")} % / '
                f'{_f(r["bare_lost_percent"], ".2f")} % |' for r in cmp_['rates']]
        out += ['']
    if cmp_.get('targets'):
        out += ['Targets of issue 9 on this run (the project chain as its nodes start by '
                'default):', '', '| target | this run | met |',
                '| --- | ---: | :---: |']
        for t in cmp_['targets']:
            v = t['value']
            text = '-' if v is None else (f'{v:.2f} %' if 'command' in t['target']
                                          else f'{v:.2f}x')
            met = {True: 'yes', False: '**no**', None: '-'}[t['met']]
            out.append(f'| {t["target"]} | {text} | {met} |')
        out += ['']
    low = [f'{name} at {r["target_hz"]:g} Hz ({r["achieved_hz"]:.0f} Hz)'
           for name, data in chains.items() for r in data.get('rates', [])
           if r.get('achieved_hz') and r['achieved_hz'] < 0.97 * r['target_hz']]
    if low:
        out += ['The driver did not publish at the full rate in: ' + ', '.join(low)
                + ' (it sleeps until each publication is due and receives in a thread of its '
                'own; alone on this machine it keeps 1 kHz, so the processes of the chain or '
                'of others took its CPU).', '']
    return out


def _cpu_text(cpu: dict[str, float] | None) -> str:
    if not cpu:
        return '-'
    return ' / '.join(f'{v:.0f}' for v in cpu.values())


def _lockstep_section(result: dict[str, Any]) -> list[str]:
    lock = result.get('lockstep')
    chains = result.get('chains', {})
    if lock is None and not any('round_trips' in c for c in chains.values()):
        return []
    out = ['## Lockstep step rate against round trips', '',
           "Lockstep: the demo's graph (`smnac demo`'s processes: pioneer_sim publishing "
           '/clock in lockstep, reference_publisher, kinematic_controller, smnac_controller on '
           'sim time, and the monitor; Sw1 on from the start, no recorder), steps per wall '
           'second. Round trips: the driver sends one odometry, waits for its command, sends '
           'the next.', '', '| what | per wall second | median round trip ms | detail |',
           '| --- | ---: | ---: | --- |']
    if lock is not None:
        if 'error' in lock:
            out.append(f'| demo graph, lockstep | failed | - | {lock["error"]} |')
        else:
            out.append(f'| demo graph, lockstep steps | {lock["steps_per_s"]:.0f} | '
                       f'{1000.0 / lock["steps_per_s"]:.2f} | {lock["steps"]} steps of '
                       f'{lock["period_s"]:g} s in {lock["wall_s"]:.2f} s: '
                       f'{lock["speedup"]:.1f}x real time |')
    for name in sorted(chains, key=lambda n: n != 'bare'):
        rt = chains[name].get('round_trips')
        if rt:
            what = ('bare chain round trips' if name == 'bare' else
                    f'{name} chain round trips' if name.startswith('bare') else
                    f'controllers alone ({name} chain) round trips')
            out.append(f'| {what} | {_f(rt["per_s"], ".0f")} | {_f(rt["median_ms"], ".2f")} | '
                       f'{rt["round_trips"]} in {rt["wall_s"]:.1f} s, {rt["missed"]} '
                       'unanswered |')
    ratio = result.get('comparison', {}).get('lockstep_vs_bare_round_trips')
    if ratio is not None:
        out += ['', f'Lockstep steps per second / bare round trips per second: **{ratio:.2f}**.']
    return out + ['']


def run(quick: bool = False, output: str | None = None, as_json: bool = False,
        domain_id: int | None = None, command: str = 'smnac bench compute',
        executors: tuple[str, ...] | None = None) -> int:
    """
    Run the benchmark, print its report (or one JSON object), write ``output``; return 0.

    ``executors``: the project chain again with each ``SMNAC_EXECUTOR`` (None: the
    configuration's default).
    """
    kwargs: dict[str, Any] = {}
    if domain_id is not None:
        kwargs['domain_id'] = int(domain_id)
    if executors is not None:
        kwargs['executors'] = tuple(executors)
    cfg = ComputeConfig.quick(**kwargs) if quick else ComputeConfig(**kwargs)

    def progress(text: str) -> None:
        if not as_json:
            print(f'  {text}', file=sys.stderr, flush=True)

    result = run_compute(cfg, progress)
    text = format_report(result, command=command)
    if output:
        Path(output).parent.mkdir(parents=True, exist_ok=True)
        Path(output).write_text(text)
    if as_json:
        json.dump(result, sys.stdout)
        sys.stdout.write('\n')
    else:
        print(text)
    return 0
