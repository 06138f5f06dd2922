"""
``smnac demo``: the ROS graph of Fig. 2 as separate processes, in lockstep sim time.

The demo starts ``reference_publisher``, ``kinematic_controller``, ``smnac_controller`` and then
``pioneer_sim`` the way ``ros2 run`` would (``python -m smnac_ros.nodes.NAME --ros-args
--params-file config/NAME.yaml -p ...``), in a ROS domain of its own with localhost-only
discovery, with ``use_sim_time:=true`` everywhere and the sim publishing ``/clock`` in
lockstep (one ``--control-period`` per command). ``bag_recorder`` records every topic of the
graph into DIR/bag (``--no-record`` to skip); the sim is unpaused only once the recorder has
subscribed to the graph's topics. A monitor node in this process collects the ground truth,
the reference and the commands, turns Sw1 on at ``--switch-at`` through the
``smnac_controller/sw1`` service, shows progress, stops after ``--duration`` seconds of sim
time, shuts every process down (SIGINT, then SIGTERM, then SIGKILL; the recorder last, once it
has closed the bag) also on Ctrl-C, and writes ``summary.json`` (distance-error metrics of
:func:`smnac_ros.core.metrics.summarize`, switch time, speed-up) to DIR. Then
:func:`smnac_ros.report.make_report` writes DIR/report from the bag alone (``summary.json``
and the figures), over the same span of sim time, and the demo prints both.

The building blocks are reusable (the tests use them): :class:`GraphConfig` ->
:func:`graph_processes` (a list of :class:`NodeProcess`), :class:`ProcessGroup` (start, watch,
stop), :func:`ros_context`, :func:`make_monitor` (collect), :func:`start_graph` (start, wait
until connected, unpause), :func:`run_graph` (all of it, with the Sw1 switch at an exact
step), :func:`run_metrics`.
Hooks: :func:`recorder_process` adds one more process (``bag_recorder`` into DIR/bag;
:func:`recorder_ready` is what the start waits for), :func:`report_step` writes DIR/report,
and :data:`POST_STEPS` are called with the output directory and the summary once the graph
has stopped (after the report).

The default scenario is one where learning matters: the simulated robot starts as the nominal
Pioneer 2DX (what the SMNAC believes), Sw1 goes on at :data:`DEFAULT_SWITCH_AT`, and at
:data:`DEFAULT_LOAD_CHANGE_TIME` the robot picks up a payload (theta1 and theta2 times
:data:`DEFAULT_LOAD_FACTOR`). After the graph has run, the demo runs the same scenario offline
with the core (:func:`offline_scenario`, :func:`smnac_ros.core.loop.simulate`) with the
adaptation frozen, and puts ``frozen_rms_error_after_switch_m`` and
``frozen_steady_rms_error_m`` next to the graph's own numbers: what the learning bought.
"""

from __future__ import annotations

import argparse
from contextlib import contextmanager
import ctypes
from dataclasses import dataclass, field, replace
import json
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time
from typing import Any, Callable, Iterator, Sequence

import numpy as np

from smnac_ros.cli.types import finite
from smnac_ros.core.config import config_file, load_params
from smnac_ros.core.errors import ConfigError, SmnacError
from smnac_ros.core.metrics import command_step_at_switch, distance_error, summarize
from smnac_ros.core.model import Disturbance, parse_theta, PIONEER_2DX, point_h, ROBOTS, Theta
from smnac_ros.core.trajectory import TRAJECTORIES

__all__ = [
    'add_parser',
    'run',
    'GraphConfig',
    'offline_scenario',
    'frozen_metrics',
    'DEFAULT_ROBOT',
    'DEFAULT_TRAJECTORY',
    'DEFAULT_DURATION',
    'DEFAULT_SWITCH_AT',
    'DEFAULT_LOAD_CHANGE_TIME',
    'DEFAULT_LOAD_FACTOR',
    'DEFAULT_CONTROL_PERIOD',
    'DEFAULT_TIME_SCALE',
    'NodeProcess',
    'graph_processes',
    'graph_ready',
    'start_graph',
    'spin_until',
    'recorder_process',
    'recorder_ready',
    'RECORDER_TOPICS',
    'report_step',
    'ProcessGroup',
    'ros_context',
    'make_monitor',
    'MONITOR_TOPICS',
    'GraphRun',
    'run_graph',
    'run_metrics',
    'graph_env',
    'default_domain_id',
    'POST_STEPS',
    'DemoError',
]

NS = 1_000_000_000

# The default scenario of ``smnac demo`` (retune it here; the tests and the help follow):
#: the simulated robot before the payload change: the nominal 2DX, what the SMNAC believes
DEFAULT_ROBOT = 'pioneer2dx'
DEFAULT_TRAJECTORY = 'figure8'
#: sim-time seconds: four laps of the figure eight at time scale 2
DEFAULT_DURATION = 160.0
#: Sw1 puts the SMNAC in the loop here (s)
DEFAULT_SWITCH_AT = 40.0
#: the robot picks up a payload here (s), after Sw1: the SMNAC must learn the new robot
DEFAULT_LOAD_CHANGE_TIME = 80.0
#: the payload multiplies theta1 and theta2 (mass and inertia terms) by this
DEFAULT_LOAD_FACTOR = 3.0
#: a real Pioneer's control period (s)
DEFAULT_CONTROL_PERIOD = 0.1
#: the figure eight twice as fast as Eq. 57 (0.28 m/s at most): where the payload shows
DEFAULT_TIME_SCALE = 2.0

#: set by the demo's SIGINT / SIGTERM handler; every wait loop checks it and raises
#: KeyboardInterrupt between two callbacks (an exception raised by a signal handler in the
#: middle of rclpy's C++ code would surface as an unrelated RuntimeError)
STOP = threading.Event()

#: called as ``step(output_dir, summary, args)`` after the graph has stopped (e.g. a report)
POST_STEPS: list[Callable[[Path, dict[str, Any], argparse.Namespace], None]] = []


class DemoError(SmnacError):
    """The graph did not start or stopped answering (the message says which process)."""


# -- processes -------------------------------------------------------------------------------


def _param_text(value: Any) -> str:
    """Return a parameter value as ``-p name:=TEXT`` wants it (YAML)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_param_text(v) for v in value) + ']'
    return str(value)


@dataclass
class NodeProcess:
    """One node of the graph, started as ``python -m smnac_ros.nodes.MODULE --ros-args ...``."""

    name: str
    module: str
    params: dict[str, Any] = field(default_factory=dict)
    params_file: Path | None = None
    ros_args: list[str] = field(default_factory=list)
    #: stopped after the others (a recorder must see the last messages)
    stop_last: bool = False
    #: wall seconds it gets after SIGINT before SIGTERM (None: ProcessGroup.stop's timeout)
    stop_timeout: float | None = None

    def argv(self) -> list[str]:
        """Return the command line (what ``ros2 run smnac_ros NAME --ros-args ...`` runs)."""
        cmd = [sys.executable, '-m', f'smnac_ros.nodes.{self.module}', '--ros-args']
        if self.params_file is not None:
            cmd += ['--params-file', str(self.params_file)]
        for key, value in self.params.items():
            cmd += ['-p', f'{key}:={_param_text(value)}']
        return cmd + list(self.ros_args)


@dataclass
class GraphConfig:
    """
    What a run of the four-node graph needs; defaults: a lockstep figure eight on the 2DX.

    ``smnac demo`` adds its payload change (``load_change_time``, ``load_factor``); without it
    the robot keeps ``robot_theta`` all the way.
    """

    namespace: str = ''
    #: lockstep sim time (the sim publishes /clock); False: real time, wall clock
    lockstep: bool = True
    control_period: float = 0.1
    robot_theta: Theta = PIONEER_2DX
    trajectory: str = 'figure8'
    #: replay the reference recorded in this bag (reference_publisher trajectory: bag)
    trajectory_bag: str = ''
    time_scale: float = 1.0
    #: the robot picks up a payload at this time (s; None: never): theta1, theta2 x load_factor
    load_change_time: float | None = None
    load_factor: float = DEFAULT_LOAD_FACTOR
    profile: str = 'ideal'
    sw1_initially_on: bool = False
    #: remap /clock into the namespace (a second lockstep graph in the same domain)
    own_clock: bool = False
    #: cmd_vel as TwistStamped (default: in lockstep, so the sim matches commands to steps)
    cmd_vel_stamped: bool | None = None
    #: extra parameters by node name, e.g. {'smnac_controller': {'adapt': False}}
    overrides: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def stamped(self) -> bool:
        """Return whether cmd_vel is TwistStamped in this graph."""
        return self.lockstep if self.cmd_vel_stamped is None else self.cmd_vel_stamped


def graph_processes(cfg: GraphConfig) -> list[NodeProcess]:
    """Return the four nodes of the graph, ``pioneer_sim`` last (start it when the rest is up)."""
    sim_time = {'use_sim_time': True} if cfg.lockstep else {}
    sim: dict[str, Any] = {'theta': list(cfg.robot_theta.as_tuple()), 'profile': cfg.profile,
                           'cmd_vel_stamped': cfg.stamped, 'start_paused': True}
    if cfg.lockstep:
        sim.update(publish_clock=True, lockstep=True, control_period=float(cfg.control_period))
    if cfg.load_change_time is not None:
        sim.update(load_change_time=float(cfg.load_change_time),
                   loaded_theta=list(cfg.robot_theta.loaded(cfg.load_factor).as_tuple()))
    ref: dict[str, Any] = {'trajectory': cfg.trajectory, 'time_scale': float(cfg.time_scale)}
    if cfg.trajectory_bag:
        ref.update(trajectory='bag', trajectory_bag=str(Path(cfg.trajectory_bag).resolve()))
    if cfg.lockstep:
        # time zero = the sim's; a 2 s horizon twice a second of sim time is plenty and
        # light (the kinematic controller interpolates it at every odometry stamp)
        ref.update(start_time=0.0, rate=2.0, horizon=2.0)
    params = {
        'reference_publisher': {**sim_time, **ref},
        'kinematic_controller': dict(sim_time),
        'smnac_controller': {**sim_time, 'cmd_vel_stamped': cfg.stamped,
                             'sw1_initially_on': cfg.sw1_initially_on},
        'pioneer_sim': {**sim_time, **sim},
    }
    ros_args = []
    if cfg.namespace:
        ros_args += ['-r', f'__ns:={cfg.namespace}']
    if cfg.own_clock:
        ros_args += ['-r', '/clock:=clock']
    out = []
    for name, p in params.items():
        p.update(cfg.overrides.get(name, {}))
        out.append(NodeProcess(name, name, p, config_file(name), list(ros_args)))
    return out


def offline_scenario(cfg: GraphConfig, duration: float, switch_at: float,
                     adapt: bool = True) -> Any:
    """
    Return the :class:`~smnac_ros.core.loop.Scenario` the graph of ``cfg`` runs, for the core.

    The same robot (theta, payload change, ``a``, speed limits, initial pose, disturbances,
    seed), reference (``trajectory``, ``trajectory_bag``, ``time_scale``), control period,
    Sw1 time and blend, kinematic gains and SMNAC configuration (``nominal_theta`` included)
    as the nodes get from ``config/*.yaml`` and ``cfg.overrides``; ``adapt`` False freezes
    the adaptation. It is the lockstep graph's scenario: the odometry ``profile`` (quantisation,
    transport delay) and real time have no offline counterpart.
    """
    from smnac_ros.core.config import smnac_config
    from smnac_ros.core.kinematic import KinematicController
    from smnac_ros.core.loop import Scenario
    from smnac_ros.core.trajectory import make_trajectory

    p = {name: {**load_params(name), **cfg.overrides.get(name, {})}
         for name in ('pioneer_sim', 'kinematic_controller', 'smnac_controller')}
    sim, kin, smn = p['pioneer_sim'], p['kinematic_controller'], p['smnac_controller']
    if cfg.trajectory_bag:
        from smnac_ros.report.data import load_reference
        trajectory = load_reference(cfg.trajectory_bag, time_scale=cfg.time_scale)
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
        max_angular_speed=float(sim.get('max_angular_speed', 1.75)), **load)


def recorder_process(output: Path, storage: str, namespace: str = '') -> NodeProcess:
    """
    Return the ``bag_recorder`` process that records the whole graph into ``output``.

    Every topic (``topics`` empty), on sim time; stopped last, and given 30 s after SIGINT to
    write what it has received and close the bag.
    """
    ros_args = ['-r', f'__ns:={namespace}'] if namespace else []
    return NodeProcess('bag_recorder', 'bag_recorder',
                       {'output': str(output), 'storage': storage, 'use_sim_time': True,
                        'topics': []},
                       config_file('bag_recorder'), ros_args, stop_last=True,
                       stop_timeout=30.0)


def default_domain_id() -> int:
    """Return the demo's default ROS domain: 90..99 from the process id (tests use 60..89)."""
    return 90 + os.getpid() % 10


def graph_env(domain_id: int, base: dict[str, str] | None = None) -> dict[str, str]:
    """Return the environment of the graph's processes: its domain, localhost only."""
    env = dict(os.environ if base is None else base)
    env['ROS_DOMAIN_ID'] = str(int(domain_id))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_STATIC_PEERS', None)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def _parent_death_signal() -> Callable[[], None] | None:
    """Return a pre-exec hook that makes a child get SIGTERM when this process dies (Linux)."""
    if not sys.platform.startswith('linux'):
        return None
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        prctl = libc.prctl
    except (OSError, AttributeError):
        return None

    def hook() -> None:
        prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG

    return hook


class ProcessGroup:
    """Node processes started, watched and stopped together (a context manager)."""

    def __init__(self, env: dict[str, str], log_dir: Path | None = None) -> None:
        """Run children with ``env``; their output goes to ``log_dir/NAME.log`` (or nowhere)."""
        self.env = env
        self.log_dir = log_dir
        self.procs: list[tuple[NodeProcess, subprocess.Popen]] = []
        self._logs: dict[str, Path] = {}
        self._hook = _parent_death_signal()

    def start(self, spec: NodeProcess) -> subprocess.Popen:
        """Start one node; its own session, so a terminal's Ctrl-C reaches only this process."""
        out: Any = subprocess.DEVNULL
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            path = self.log_dir / f'{spec.name}.log'
            self._logs[spec.name] = path
            out = path.open('wb')
        try:
            proc = subprocess.Popen(spec.argv(), env=self.env, stdout=out,
                                    stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                    start_new_session=True, preexec_fn=self._hook)
        finally:
            if out is not subprocess.DEVNULL:
                out.close()
        self.procs.append((spec, proc))
        return proc

    def tail(self, name: str, lines: int = 5) -> str:
        """Return the last lines of a process's log (empty without a log directory)."""
        path = self._logs.get(name)
        if path is None or not path.exists():
            return ''
        text = path.read_text(errors='replace').strip().splitlines()
        return '\n'.join(text[-lines:])

    def check(self) -> None:
        """Raise DemoError when a process has exited."""
        for spec, proc in self.procs:
            rc = proc.poll()
            if rc is not None:
                tail = self.tail(spec.name)
                raise DemoError(f'{spec.name} exited with code {rc}'
                                + (f': {tail.splitlines()[-1]}' if tail else ''))

    def stop(self, timeout: float = 5.0) -> None:
        """
        Stop every process: SIGINT, wait ``timeout``; then SIGTERM, 2 s; then SIGKILL.

        The ``stop_last`` processes (a recorder) only once the others have exited; a process's
        own ``stop_timeout`` replaces ``timeout``.
        """
        for last in (False, True):
            wave = [(s, p) for s, p in self.procs if s.stop_last == last]
            if wave:
                wait = max(timeout if s.stop_timeout is None else s.stop_timeout
                           for s, _ in wave)
                self._stop([p for _, p in wave], wait)

    def exit_codes(self) -> dict[str, int | None]:
        """Return each process's exit code by name (None while it runs)."""
        return {spec.name: proc.poll() for spec, proc in self.procs}

    @staticmethod
    def _stop(procs: Sequence[subprocess.Popen], timeout: float) -> None:
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 2.0),
                          (signal.SIGKILL, 2.0)):
            alive = [p for p in procs if p.poll() is None]
            if not alive:
                return
            for p in alive:
                try:
                    p.send_signal(sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + wait
            for p in alive:
                try:
                    p.wait(max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass

    def __enter__(self) -> ProcessGroup:
        """Return the group."""
        return self

    def __exit__(self, *exc: Any) -> None:
        """Stop every process."""
        self.stop()


# -- the monitor -----------------------------------------------------------------------------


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


#: what :func:`make_monitor` subscribes to by default
MONITOR_TOPICS = ('truth', 'reference', 'cmd', 'state', 'sw1', 'paused')


def make_monitor(context: Any, namespace: str = '', stamped: bool = True,
                 topics: Sequence[str] = MONITOR_TOPICS, name: str = 'smnac_monitor') -> Any:
    """
    Return a node that collects a run of the graph in ``namespace`` and can switch Sw1.

    ``topics`` picks what it subscribes to: ``truth`` (pioneer_sim/ground_truth), ``odom``,
    ``reference`` (reference_trajectory), ``velref`` (velocity_reference), ``cmd``
    (cmd_vel: TwistStamped when ``stamped``), ``state`` (smnac_controller/state), ``sw1``
    (smnac_controller/sw1_state), ``paused`` (pioneer_sim/paused), ``diagnostics``. Its
    callbacks only store (messages are converted afterwards) and its queues are deep, so that
    it keeps every message of a lockstep run that goes many times faster than real time.
    """
    return _monitor_class()(context, namespace, stamped, topics, name)


def _monitor_class() -> type:
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Bool, Float64MultiArray
    from std_srvs.srv import SetBool
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from smnac_ros.nodes.convert import quaternion_to_yaw, time_to_ns
    from smnac_ros.nodes.qos import LATCHED_QOS

    deep = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)

    class _GraphMonitor(Node):
        """Collects ground truth, odometry, references, commands and state of one graph."""

        def __init__(self, context: Any, namespace: str, stamped: bool,
                     topics: Sequence[str], name: str) -> None:
            super().__init__(name, namespace=namespace or '/', context=context,
                             start_parameter_services=False)
            self.topics = tuple(topics)
            self.truth: dict[int, tuple[float, float, float]] = {}
            self.odom: dict[int, tuple[float, ...]] = {}
            self.reference_msgs: list[Any] = []
            self.velref: dict[int, tuple[float, float]] = {}
            self.cmd: dict[int, tuple[float, float]] = {}
            self.cmd_list: list[tuple[float, float]] = []
            self.state: list[Any] = []
            self.state_fields: list[str] = []
            self.sw1_states: list[bool] = []
            self.paused_states: list[bool] = []
            self.diagnostics: list[Any] = []
            self.latest_truth_ns: int | None = None
            self.first_truth_ns: int | None = None
            sub = self.create_subscription
            if 'truth' in topics:
                sub(Odometry, 'pioneer_sim/ground_truth', self._on_truth, deep)
            if 'odom' in topics:
                sub(Odometry, 'odom', self._on_odom, deep)
            if 'reference' in topics:
                sub(MultiDOFJointTrajectory, 'reference_trajectory',
                    self.reference_msgs.append, deep)
            if 'velref' in topics:
                sub(TwistStamped, 'velocity_reference', self._on_velref, deep)
            if 'cmd' in topics:
                if stamped:
                    sub(TwistStamped, 'cmd_vel', self._on_cmd_stamped, deep)
                else:
                    sub(Twist, 'cmd_vel', self._on_cmd, deep)
            if 'state' in topics:
                sub(Float64MultiArray, 'smnac_controller/state', self._on_state, deep)
            if 'sw1' in topics:
                sub(Bool, 'smnac_controller/sw1_state',
                    lambda m: self.sw1_states.append(bool(m.data)), LATCHED_QOS)
            if 'paused' in topics:
                sub(Bool, 'pioneer_sim/paused',
                    lambda m: self.paused_states.append(bool(m.data)), LATCHED_QOS)
            if 'diagnostics' in topics:
                sub(DiagnosticArray, '/diagnostics', self.diagnostics.append, deep)
            self.sw1_client = self.create_client(SetBool, 'smnac_controller/sw1')
            self.pause_client = self.create_client(SetBool, 'pioneer_sim/pause')
            self._yaw = quaternion_to_yaw
            self._ns = time_to_ns

        def _on_truth(self, msg: Any) -> None:
            t_ns = self._ns(msg.header.stamp)
            p = msg.pose.pose
            self.truth[t_ns] = (p.position.x, p.position.y, self._yaw(p.orientation))
            if self.latest_truth_ns is None or t_ns > self.latest_truth_ns:
                self.latest_truth_ns = t_ns
            if self.first_truth_ns is None or t_ns < self.first_truth_ns:
                self.first_truth_ns = t_ns

        def _on_odom(self, msg: Any) -> None:
            p, v = msg.pose.pose, msg.twist.twist
            self.odom[self._ns(msg.header.stamp)] = (
                p.position.x, p.position.y, self._yaw(p.orientation), v.linear.x,
                v.angular.z)

        def _on_velref(self, msg: Any) -> None:
            pair = (msg.twist.linear.x, msg.twist.angular.z)
            self.velref[self._ns(msg.header.stamp)] = pair

        def _on_cmd_stamped(self, msg: Any) -> None:
            pair = (msg.twist.linear.x, msg.twist.angular.z)
            self.cmd[self._ns(msg.header.stamp)] = pair
            self.cmd_list.append(pair)

        def _on_cmd(self, msg: Any) -> None:
            self.cmd_list.append((msg.linear.x, msg.angular.z))

        def _on_state(self, msg: Any) -> None:
            if not self.state_fields and msg.layout.dim:
                self.state_fields = msg.layout.dim[0].label.split(',')
            self.state.append(msg.data)

        @property
        def sim_time(self) -> float:
            """Return the latest ground-truth stamp (s), or -1 before the first."""
            return -1.0 if self.latest_truth_ns is None else self.latest_truth_ns / NS

        @property
        def elapsed(self) -> float:
            """Return the time from the first to the latest ground truth (s), -1 before."""
            if self.latest_truth_ns is None:
                return -1.0
            return (self.latest_truth_ns - self.first_truth_ns) / NS

        def references(self) -> list[Any]:
            """Return the received references as core Reference objects."""
            from smnac_ros.core.errors import SampleError
            from smnac_ros.core.messages import trajectory_to_reference

            out = []
            for m in self.reference_msgs:
                try:
                    out.append(trajectory_to_reference(m))
                except SampleError:
                    pass
            return out

        def state_field(self, name: str) -> np.ndarray:
            """Return one field of every smnac_controller/state message received."""
            if not self.state:
                return np.zeros(0)
            i = self.state_fields.index(name)
            return np.array([row[i] for row in self.state])

        def switch_time(self) -> float | None:
            """Return the stamp of the first state sample with Sw1 on (s), or None."""
            if not self.state:
                return None
            i = self.state_fields.index('sw1')
            for row in self.state:
                if row[i] > 0.5:
                    return float(row[0])
            return None

        def paused_again(self) -> bool:
            """Return True when the sim paused after having run (pause_at was reached)."""
            s = self.paused_states
            return bool(s) and s[-1] and False in s

    return _GraphMonitor


#: subscriptions every graph has, by topic: odom (kinematic, smnac), cmd_vel (the sim),
#: velocity_reference (smnac), reference_trajectory (kinematic)
GRAPH_SUBSCRIBERS = {'odom': 2, 'cmd_vel': 1, 'velocity_reference': 1, 'reference_trajectory': 1,
                     'pioneer_sim/ground_truth': 0, 'smnac_controller/state': 0}
_MONITOR_TOPICS = {'truth': 'pioneer_sim/ground_truth', 'odom': 'odom', 'cmd': 'cmd_vel',
                   'reference': 'reference_trajectory', 'velref': 'velocity_reference',
                   'state': 'smnac_controller/state'}


#: what a recorder of the graph must have subscribed to before the sim runs
RECORDER_TOPICS = ('odom', 'cmd_vel', 'reference_trajectory', 'velocity_reference',
                   'smnac_controller/sw1_state', 'smnac_controller/state',
                   'pioneer_sim/ground_truth', 'pioneer_sim/true_theta')


def recorder_ready(monitor: Any, topics: Sequence[str] = RECORDER_TOPICS,
                   node_name: str = 'bag_recorder') -> bool:
    """Return True once the node ``node_name`` subscribes to every topic of ``topics``."""
    return all(any(info.node_name == node_name
                   for info in monitor.get_subscriptions_info_by_topic(topic))
               for topic in topics)


def graph_ready(monitor: Any, recording: bool = False) -> bool:
    """
    Return True once every node of the graph is up and connected, as the monitor sees it.

    Every subscription of the graph (and of the monitor) is discovered, a recorder (when
    ``recording``) has subscribed to :data:`RECORDER_TOPICS`, the Sw1 and pause services
    answer, and the monitor has received the paused sim's step 0 and a reference.
    """
    own = {_MONITOR_TOPICS[t] for t in monitor.topics if t in _MONITOR_TOPICS}
    for topic, n in GRAPH_SUBSCRIBERS.items():
        n += topic in own
        if monitor.count_subscribers(topic) < n:
            return False
    if recording and not recorder_ready(monitor):
        return False
    if 'truth' in monitor.topics and not monitor.truth:
        return False
    if 'reference' in monitor.topics and not monitor.reference_msgs:
        return False
    return monitor.sw1_client.service_is_ready() and monitor.pause_client.service_is_ready()


def spin_until(executor: Any, cond: Callable[[], bool], timeout: float,
               groups: Sequence[ProcessGroup] = (), what: str = 'a condition') -> None:
    """
    Spin ``executor`` until ``cond()`` holds.

    Raises
    ------
    DemoError
        a process of ``groups`` exited, or ``timeout`` wall seconds passed.

    """
    _wait(executor, groups, cond, time.monotonic() + timeout, what)


def _wait(executor: Any, groups: Sequence[ProcessGroup], cond: Callable[[], bool],
          deadline: float, what: str) -> None:
    while not cond():
        if STOP.is_set():
            raise KeyboardInterrupt
        for g in groups:
            g.check()
        if time.monotonic() > deadline:
            raise DemoError(f'timed out waiting for {what}')
        executor.spin_once(timeout_sec=0.02)


def _call(executor: Any, groups: Sequence[ProcessGroup], client: Any, data: bool,
          deadline: float) -> str:
    from std_srvs.srv import SetBool

    future = client.call_async(SetBool.Request(data=bool(data)))
    _wait(executor, groups, future.done, deadline, f'{client.srv_name} to answer')
    return future.result().message


def start_graph(group: ProcessGroup, executor: Any, monitor: Any,
                specs: Sequence[NodeProcess], recording: bool = False,
                timeout: float = 60.0, settle: float = 0.3, unpause: bool = True) -> None:
    """
    Start the processes (the sim paused), wait until the graph is connected, then unpause.

    Raises
    ------
    DemoError
        a process exited, or the graph was not connected within ``timeout`` wall seconds.

    """
    for spec in specs:
        group.start(spec)
    deadline = time.monotonic() + timeout
    _wait(executor, [group], lambda: graph_ready(monitor, recording), deadline,
          'the graph to start (see the logs of the nodes)')
    settle_end = time.monotonic() + settle
    _wait(executor, [group], lambda: time.monotonic() >= settle_end, deadline, 'settling')
    if unpause:
        _call(executor, [group], monitor.pause_client, False, deadline)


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
              switch_at: float | None = None, *, topics: Sequence[str] = MONITOR_TOPICS,
              log_dir: Path | None = None, extra: Sequence[NodeProcess] = (),
              timeout: float = 120.0, progress: Callable[[float], None] | None = None
              ) -> GraphRun:
    """
    Run the graph of ``cfg`` in ``domain_id`` for ``duration`` seconds of sim time.

    Sw1 goes on at ``switch_at`` through the service, exactly at that control step: the sim
    pauses there (``pause_at``), the service is called, the sim resumes, and the controller
    switches at the next step (``switch_at`` 0: ``sw1_initially_on``). ``extra`` processes (a
    recorder) start first and stop last.

    Raises
    ------
    DemoError
        a process died, or the run did not finish within ``timeout`` wall seconds.

    """
    from rclpy.executors import SingleThreadedExecutor

    overrides = {k: dict(v) for k, v in cfg.overrides.items()}
    sw1_on = cfg.sw1_initially_on
    if switch_at is not None and switch_at <= 0.0:
        sw1_on, switch_at = True, None
    if switch_at is not None:
        overrides.setdefault('pioneer_sim', {})['pause_at'] = float(switch_at)
    specs = list(extra) + graph_processes(replace(cfg, sw1_initially_on=sw1_on,
                                                  overrides=overrides))
    wall0 = time.monotonic()
    deadline = wall0 + timeout
    group = ProcessGroup(graph_env(domain_id), log_dir)
    response = None
    with ros_context(domain_id) as ctx:
        monitor = make_monitor(ctx, cfg.namespace, cfg.stamped, topics)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(monitor)
        try:
            start_graph(group, executor, monitor, specs, recording=bool(extra),
                        timeout=max(1.0, deadline - time.monotonic()))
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
                    response = _call(executor, [group], monitor.sw1_client, True, deadline)
                    _call(executor, [group], monitor.pause_client, False, deadline)
                if progress is not None:
                    progress(monitor.elapsed)
            end = time.monotonic()
            if 'cmd' in topics and cfg.stamped:  # the command of the last step
                last = monitor.latest_truth_ns
                _wait(executor, [group], lambda: last in monitor.cmd or
                      time.monotonic() > end + 1.0, deadline, 'the last command')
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
    Return the metrics of a collected run (core.metrics.summarize) and what they rest on.

    The distance error is ``|h_ref(t) - h(t)|`` at every ground-truth stamp ``t`` up to
    ``duration`` after the first one (in lockstep the first is 0):
    ``h`` from the ground truth, ``h_ref`` from the references received, joined
    (core.reference.merge) and evaluated at ``t``; commands are matched by stamp.
    """
    from smnac_ros.core.reference import merge

    first = min(monitor.truth) if monitor.truth else 0
    stamps = sorted(k for k in monitor.truth if k - first <= int(round(duration * NS)))
    if len(stamps) < 2:
        raise DemoError('fewer than two ground-truth samples were received')
    t = np.array(stamps, dtype=float) / NS
    h = np.array([point_h(*monitor.truth[k], a) for k in stamps])
    ref = merge(monitor.references())
    h_ref = np.array([ref.evaluate(ti)[:2] for ti in t])
    err = distance_error(h_ref, h)
    cmd = None
    if monitor.cmd and all(k in monitor.cmd for k in stamps):
        cmd = np.array([monitor.cmd[k] for k in stamps])
    metrics = summarize(t, err, cmd, switch_time)
    metrics['samples'] = len(stamps)
    # as smnac sim: from the switch to one blend time and one control step after it
    metrics['command_step_at_switch'] = None if cmd is None else command_step_at_switch(
        t, cmd, switch_time, blend_time + (t[1] - t[0]))
    return metrics


# -- the command -----------------------------------------------------------------------------


def add_parser(subparsers: Any) -> None:
    """Register ``smnac demo`` and its options."""
    p = subparsers.add_parser(
        'demo', help='run the ROS graph (sim, reference, controllers) with Sw1 switched on',
        description='Start pioneer_sim, reference_publisher, kinematic_controller, '
                    'smnac_controller and bag_recorder as separate processes in an isolated '
                    'ROS domain, in lockstep sim time; switch Sw1 on through its service; '
                    'print the tracking error before and after the switch, and the same '
                    'scenario run offline with the adaptation frozen; leave summary.json, '
                    'the bag (DIR/bag) and its report (DIR/report: summary.json, figures). '
                    f'Default: the nominal Pioneer 2DX (what the SMNAC believes) picks up a '
                    f'payload at {DEFAULT_LOAD_CHANGE_TIME:g} s, after Sw1 '
                    f'({DEFAULT_SWITCH_AT:g} s).')
    p.add_argument('--duration', type=finite, default=None, metavar='S',
                   help=f'sim-time seconds to run (default {DEFAULT_DURATION:g}: two laps of '
                        'the figure eight; with --trajectory-bag: the recorded reference)')
    p.add_argument('--switch-at', type=finite, default=DEFAULT_SWITCH_AT, metavar='S',
                   help=f'sim time at which Sw1 goes on (default {DEFAULT_SWITCH_AT:g}; 0: on '
                        'from the start)')
    p.add_argument('--output', default='out/demo', metavar='DIR',
                   help='directory for summary.json, bag/, report/ and the logs of the nodes '
                        '(default out/demo)')
    p.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap',
                   help='storage format of DIR/bag (default mcap)')
    p.add_argument('--record', action=argparse.BooleanOptionalAction, default=True,
                   help='record every topic into DIR/bag with bag_recorder and write the '
                        'report DIR/report from it (default: yes; --no-record: neither)')
    p.add_argument('--robot-theta', default=DEFAULT_ROBOT, metavar='T1,...,T6',
                   help='the simulated robot (before a payload change): six numbers or one of '
                        + ', '.join(sorted(ROBOTS))
                        + f' (default {DEFAULT_ROBOT}, what the controller believes)')
    src = p.add_mutually_exclusive_group()
    src.add_argument('--trajectory', choices=sorted(TRAJECTORIES), default='figure8',
                     help='reference of point h (default figure8)')
    src.add_argument('--trajectory-bag', default=None, metavar='BAG',
                     help='replay the reference_trajectory recorded in this bag (e.g. a real '
                          "robot's run) from time zero")
    p.add_argument('--time-scale', type=finite, default=None, metavar='K',
                   help=f'run the trajectory K times faster (default {DEFAULT_TIME_SCALE:g}; '
                        'a recorded reference: 1, as recorded; excitation: 1, as designed)')
    p.add_argument('--control-period', type=finite, default=DEFAULT_CONTROL_PERIOD,
                   metavar='S', help='lockstep step and control period (default '
                                     f'{DEFAULT_CONTROL_PERIOD:g} s, a real Pioneer)')
    load = p.add_mutually_exclusive_group()
    load.add_argument('--load-change-time', type=finite, default=DEFAULT_LOAD_CHANGE_TIME,
                      metavar='S', help='the robot picks up a payload (theta1, theta2 times '
                                        '--load-factor) at this sim time (default '
                                        f'{DEFAULT_LOAD_CHANGE_TIME:g}; < 0: never)')
    load.add_argument('--no-load-change', action='store_true',
                      help='no payload change: the robot keeps --robot-theta all the way')
    p.add_argument('--load-factor', type=finite, default=DEFAULT_LOAD_FACTOR, metavar='K',
                   help='the payload multiplies theta1 and theta2 by K (default '
                        f'{DEFAULT_LOAD_FACTOR:g})')
    p.add_argument('--profile', choices=('ideal', 'pioneer2dx_real'), default='ideal',
                   help='odometry of the simulated robot (default ideal)')
    p.add_argument('--domain-id', type=int, default=None, metavar='N',
                   help='ROS domain of the graph, 0..101 (default: 90-99 from the process id)')
    p.add_argument('--timeout', type=finite, default=None, metavar='S',
                   help='give up after this many wall seconds (default: 60 + the duration)')
    p.set_defaults(func=run)


@dataclass
class _Options:
    cfg: GraphConfig
    duration: float
    switch_at: float
    domain_id: int
    output: Path
    timeout: float


def _options(args: argparse.Namespace) -> _Options:
    """Validate the options; ConfigError (BagError for --trajectory-bag) names the bad one."""
    if args.time_scale is None:  # a recording and the excitation run as they are
        args.time_scale = (1.0 if args.trajectory_bag or args.trajectory == 'excitation'
                           else DEFAULT_TIME_SCALE)
    if not 0.01 <= args.time_scale <= 100.0:
        raise ConfigError(f'--time-scale must be in [0.01, 100], got {args.time_scale:g}')
    duration = args.duration
    if args.trajectory_bag:
        # read it here: a bad bag is one line before any process starts
        from smnac_ros.report.data import load_reference
        recorded = load_reference(args.trajectory_bag, time_scale=args.time_scale)
        if duration is None:
            duration = recorded.duration
    duration = DEFAULT_DURATION if duration is None else duration
    if not duration > 0.0:
        raise ConfigError(f'--duration must be > 0 s, got {duration:g}')
    if not 0.0 <= args.switch_at < duration:
        raise ConfigError(f'--switch-at must be in [0, --duration), got {args.switch_at:g}'
                          + (f' (--duration {duration:g} s)' if args.duration is None else ''))
    if not 0.01 <= args.control_period <= 1.0:
        raise ConfigError(f'--control-period must be in [0.01, 1] s, got '
                          f'{args.control_period:g}')
    load_change = None if args.no_load_change or args.load_change_time < 0.0 else float(
        args.load_change_time)
    if not 0.0 < args.load_factor <= 100.0:
        raise ConfigError(f'--load-factor must be > 0 (and <= 100), got {args.load_factor:g}')
    domain = default_domain_id() if args.domain_id is None else args.domain_id
    if not 0 <= domain <= 101:
        raise ConfigError(f'--domain-id must be in 0..101, got {domain}')
    theta = parse_theta(args.robot_theta, '--robot-theta')
    if args.profile == 'pioneer2dx_real' and args.control_period <= 0.03:
        raise ConfigError('--profile pioneer2dx_real has a 30 ms command delay: use a '
                          '--control-period above 0.03 s')
    timeout = args.timeout if args.timeout is not None else 60.0 + duration
    if not timeout > 0.0:
        raise ConfigError(f'--timeout must be > 0 s, got {timeout:g}')
    cfg = GraphConfig(control_period=float(args.control_period), robot_theta=theta,
                      trajectory='bag' if args.trajectory_bag else args.trajectory,
                      trajectory_bag=args.trajectory_bag or '',
                      time_scale=float(args.time_scale),
                      load_change_time=load_change, load_factor=float(args.load_factor),
                      profile=args.profile)
    return _Options(cfg, float(duration), float(args.switch_at), domain,
                    Path(args.output), float(timeout))


class _Progress:
    """A progress bar on a terminal, else a line every 10 s of sim time."""

    def __init__(self, duration: float, stream: Any = None) -> None:
        self.duration = duration
        self.stream = stream or sys.stdout
        self.tty = self.stream.isatty()
        self._next = 10.0
        self._wall0: float | None = None
        self._shown = -1.0

    def __call__(self, t: float) -> None:
        if t < 0.0 or t == self._shown:
            return
        self._shown = t
        if self._wall0 is None:
            self._wall0 = time.monotonic()
        speed = t / max(time.monotonic() - self._wall0, 1e-9)
        if self.tty:
            frac = min(max(t / self.duration, 0.0), 1.0)
            bar = '#' * int(30 * frac)
            self.stream.write(f'\r  [{bar:<30}] t = {t:6.1f} / {self.duration:g} s sim  '
                              f'({speed:4.1f}x real time)')
            self.stream.flush()
        elif t >= self._next:
            print(f'  t = {t:6.1f} s of {self.duration:g} s  ({speed:.1f}x real time)',
                  file=self.stream, flush=True)
            while self._next <= t:
                self._next += 10.0

    def done(self) -> None:
        if self.tty:
            self.stream.write('\n')


def _request_stop(signum: int, frame: Any) -> None:
    STOP.set()


#: what the report (from the bag) and the demo (from what the monitor received) must agree on
REPORT_KEYS = ('rms_error_before_switch_m', 'rms_error_after_switch_m', 'rms_error_m',
               'max_error_m', 'iae_m_s', 'control_effort', 'switch_time_s')


def report_step(out: Path, summary: dict[str, Any], a: float, start: float | None = None,
                until: float | None = None) -> dict[str, Any]:
    """
    Write DIR/report from DIR/bag alone (:func:`smnac_ros.report.make_report`); return it.

    ``start`` / ``until`` (s of sim time) cut the bag to the demo's span (the recorder keeps
    recording the few steps the sim takes before it is stopped). Adds to ``summary`` where
    the report is, its figures, and ``report_max_abs_difference``: the largest difference
    between the report's and the demo's :data:`REPORT_KEYS`.
    """
    from smnac_ros.report import make_report

    wall0 = time.monotonic()
    report = make_report(out / 'bag', out / 'report', a, start=start, until=until)
    diffs = [abs(report[k] - summary[k]) for k in REPORT_KEYS
             if report.get(k) is not None and summary.get(k) is not None]
    summary.update({'report': str(out / 'report'), 'report_figures': report.get('figures', []),
                    'report_max_abs_difference': max(diffs) if diffs else None,
                    'report_wall_time_s': round(time.monotonic() - wall0, 3)})
    summary.update({f'report_{k}': report.get(k) for k in (
        'rms_error_before_switch_m', 'rms_error_after_switch_m', 'max_error_m',
        'windowed_rms_after_switch_m', 'true_theta_change_times_s')})
    return report


def _check_bag(out: Path, res: GraphRun, log_dir: Path) -> None:
    """Raise DemoError unless bag_recorder exited cleanly and the bag is closed."""
    rc = res.exit_codes.get('bag_recorder')
    if rc != 0 or not (out / 'bag' / 'metadata.yaml').is_file():
        raise DemoError(f'bag_recorder did not close {out / "bag"} (exit code {rc}); see '
                        f'{log_dir / "bag_recorder.log"}')


def run(args: argparse.Namespace) -> int:
    """Run the demo; return 0 when the run completed (and its bag and report were written)."""
    opt = _options(args)
    out = opt.output
    if args.record and (out / 'bag').exists():
        raise ConfigError(f'{out / "bag"} exists (an earlier demo?): remove it, give another '
                          '--output, or --no-record')
    out.mkdir(parents=True, exist_ok=True)
    a = float(load_params('pioneer_sim').get('a', 0.2))
    blend = float(load_params('smnac_controller').get('switch_blend_time', 1.0))
    extra = []
    if args.record:
        extra.append(recorder_process(out / 'bag', args.storage))
    source = (f'the reference recorded in {opt.cfg.trajectory_bag}' if opt.cfg.trajectory_bag
              else opt.cfg.trajectory)
    print(f'smnac demo: ROS domain {opt.domain_id} (localhost only), lockstep sim time at '
          f'{opt.cfg.control_period:g} s, {source}, Sw1 on at {opt.switch_at:g} s, '
          f'{_payload_text(opt)}, {opt.duration:g} s in all; '
          + (f'recording every topic to {out / "bag"} ({args.storage}); ' if args.record
             else '')
          + f'logs in {out / "logs"}\n  (to switch by hand: ROS_DOMAIN_ID={opt.domain_id} '
          'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST smnac switch off)', flush=True)
    STOP.clear()
    previous = {sig: signal.signal(sig, _request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    progress = _Progress(opt.duration)
    try:
        res = run_graph(opt.cfg, opt.domain_id, opt.duration, opt.switch_at,
                        log_dir=out / 'logs', extra=extra, timeout=opt.timeout,
                        progress=progress)
    except KeyboardInterrupt:
        progress.done()
        if args.record and (out / 'bag' / 'metadata.yaml').is_file():
            print(f'  the run so far is in {out / "bag"} (smnac report {out / "bag"})',
                  file=sys.stderr)
        raise
    finally:
        progress.done()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    monitor = res.monitor
    t_sw = monitor.switch_time()
    summary: dict[str, Any] = run_metrics(monitor, a, opt.duration, t_sw, blend)
    summary = _with_frozen(summary, frozen_metrics(opt.cfg, opt.duration, opt.switch_at))
    if opt.cfg.profile != 'ideal':
        summary['frozen_scenario'] += (f' and without the odometry profile {opt.cfg.profile} '
                                       '(the core has exact odometry and no transport delay)')
    summary.update({
        'switch_time_s': t_sw, 'requested_switch_time_s': opt.switch_at,
        'switch_response': res.switch_response,
        'expected_samples': int(round(opt.duration / opt.cfg.control_period)) + 1,
        'wall_time_s': round(res.wall_time_s, 3),
        'total_wall_time_s': round(res.total_wall_time_s, 3),
        'speedup': round(res.speedup, 2),
        'robot_theta': list(opt.cfg.robot_theta.as_tuple()),
        'control_period_s': opt.cfg.control_period, 'trajectory': opt.cfg.trajectory,
        'trajectory_bag': opt.cfg.trajectory_bag or None,
        'time_scale': opt.cfg.time_scale, 'profile': opt.cfg.profile,
        'load_change_time_s': opt.cfg.load_change_time,
        'load_factor': opt.cfg.load_factor if opt.cfg.load_change_time is not None else None,
        'domain_id': opt.domain_id})
    error = None
    if args.record:
        summary['bag'] = str(out / 'bag')
        first = min(monitor.truth) / NS
        try:
            _check_bag(out, res, out / 'logs')
            report_step(out, summary, a, start=first, until=first + opt.duration)
        except SmnacError as exc:
            error = exc
            summary['report_error'] = str(exc)
    for step in POST_STEPS:
        step(out, summary, args)
    (out / 'summary.json').write_text(json.dumps(summary, indent=1) + '\n')
    _print_summary(summary, out)
    if error is not None:
        raise error
    return 0


def _payload_text(opt: _Options) -> str:
    """Return what the header line says about the payload change."""
    t = opt.cfg.load_change_time
    if t is None:
        return 'no payload change'
    if t >= opt.duration:
        return f'payload at {t:g} s (after the end: no change in this run)'
    return f'payload picked up at {t:g} s (theta1, theta2 x{opt.cfg.load_factor:g})'


#: what the offline run with the adaptation frozen adds to summary.json, from its metrics
FROZEN_KEYS = {'frozen_rms_error_after_switch_m': 'rms_error_after_switch_m',
               'frozen_steady_rms_error_m': 'steady_rms_error_m'}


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


def _with_frozen(summary: dict[str, Any], frozen: dict[str, Any]) -> dict[str, Any]:
    """Return ``summary`` with the frozen run's :data:`FROZEN_KEYS` next to their own keys."""
    out: dict[str, Any] = {}
    after = {own: key for key, own in FROZEN_KEYS.items()}
    for k, v in summary.items():
        out[k] = v
        if k in after:
            out[after[k]] = frozen.get(k)
    for key, own in FROZEN_KEYS.items():
        out.setdefault(key, frozen.get(own))
    out['frozen_finite'] = bool(frozen.get('finite', True))
    out['frozen_wall_time_s'] = frozen.get('wall_time_s')
    out['frozen_scenario'] = ('the same scenario run offline by the core '
                              '(smnac_ros.core.loop.simulate, same seed) with adapt=False')
    return out


def _print_summary(s: dict[str, Any], out: Path) -> None:
    def mm(v: Any) -> str:
        return '-' if v is None else f'{1000.0 * v:.2f} mm'

    def mm3(v: Any) -> str:
        return '-' if v is None else f'{1000.0 * v:.3g} mm'

    def vs(key: str, frozen: str) -> str:
        a, b = s.get(key), s.get(frozen)
        ratio = f', {a / b:.2f}x' if a is not None and b else ''
        return f'{mm3(a)} adapting, {mm3(b)} frozen{ratio}'

    sw = s['switch_time_s']
    step = s['command_step_at_switch']
    print(f'  Sw1 on at t = {sw if sw is not None else "-"} s: {s["switch_response"]}')
    print(f'  distance error RMS before Sw1 {mm(s["rms_error_before_switch_m"])}, after '
          f'{mm(s["rms_error_after_switch_m"])}; max {mm(s["max_error_m"])}; command step at '
          f'Sw1 {"-" if step is None else f"{step:.4f}"}')
    print(f'  after Sw1: {vs("rms_error_after_switch_m", "frozen_rms_error_after_switch_m")}; '
          f'steady (final half): {vs("steady_rms_error_m", "frozen_steady_rms_error_m")} '
          '(frozen: the same scenario offline, adaptation off'
          + ('' if s.get('profile', 'ideal') == 'ideal' else
             f', without the odometry profile {s["profile"]}: not comparable') + ')')
    print(f'  {s["duration_s"]:g} s of sim time in {s["wall_time_s"]:g} s of wall time: '
          f'{s["speedup"]}x real time ({s["samples"]} of {s["expected_samples"]} samples; '
          f'{s["total_wall_time_s"]:g} s with start and stop)')
    if s.get('report'):
        print(f'  report from the bag alone ({s["report_wall_time_s"]:g} s): RMS before Sw1 '
              f'{mm(s["report_rms_error_before_switch_m"])}, after '
              f'{mm(s["report_rms_error_after_switch_m"])} (largest difference from the demo: '
              f'{s["report_max_abs_difference"]:.1e}); figures in {s["report"]}: '
              + ', '.join(s['report_figures']))
        windows = s.get('report_windowed_rms_after_switch_m') or []
        changes = s.get('report_true_theta_change_times_s') or []
        if windows:
            span = windows[0][1] - windows[0][0]
            print(f'  RMS error in {span:g} s windows after Sw1 (mm): '
                  + ' '.join(f'{1000.0 * w[2]:.3g}' for w in windows)
                  + (f'; the true theta changed at {", ".join(f"{c:g}" for c in changes)} s'
                     if changes else ''))
    print(f'  wrote {out / "summary.json"}' + (f', {s["bag"]}' if s.get('bag') else '')
          + (f', {s["report"]}' if s.get('report') else ''))
