"""
The chaos bench's run: the real graph as processes, one fault at a time, everything recorded.

:func:`run_chaos` starts pioneer_sim (a 2DX with theta1 and theta2 doubled, odometry velocity
noise), kinematic_controller, smnac_controller (Sw1 on, adapting, ``state_file`` set, told the
noise) and then reference_publisher (the figure eight, time zero fixed at its first start so
that a restart resumes the same reference), in real time, in ROS domain ``domain_id`` with
localhost-only discovery (:func:`~smnac_ros.graph.processes.graph_env`), as
:class:`~smnac_ros.graph.processes.ProcessGroup` processes. A :class:`ChaosMonitor` node in
this process records cmd_vel, odom, ground truth, the SMNAC state and /diagnostics, sends the
bad messages and calls the services and parameter services. Once the robot tracks, the faults
of :func:`~smnac_ros.bench.chaos.schedule.make_schedule` come one at a time until ``duration``
wall seconds have passed; each is watched until it has recovered by the rule of
:class:`~smnac_ros.bench.chaos.judge.Rules` or its window has run out. The verdicts come from
:func:`~smnac_ros.bench.chaos.judge.judge_run` on what was recorded.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
import signal
import tempfile
import time
from typing import Any, Callable

from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from smnac_ros.bench.chaos.judge import FaultRecord, judge_run, Recording, Rules, SUBSCRIBERS
from smnac_ros.bench.chaos.schedule import BAD_INPUTS, Fault, make_schedule
from smnac_ros.bench.scenarios import NOISE
from smnac_ros.core.config import load_params
from smnac_ros.core.model import PIONEER_2DX, point_h
from smnac_ros.core.stamps import NS
from smnac_ros.core.trajectory import make_trajectory
from smnac_ros.graph.context import ros_context
from smnac_ros.graph.processes import graph_env, NodeProcess, ProcessGroup
from smnac_ros.graph.table import graph_processes, GraphConfig
from smnac_ros.nodes.convert import quaternion_to_yaw, samples_to_trajectory, time_to_ns
from smnac_ros.nodes.qos import CONTROL_QOS
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory

__all__ = ['ChaosMonitor', 'DEFAULT_DOMAIN', 'ROBOT', 'TIME_SCALE', 'run_chaos']

#: the simulated robot: a 2DX with theta1, theta2 doubled (a payload the SMNAC must learn)
ROBOT = PIONEER_2DX.loaded(2.0)
#: the figure eight twice as fast as Eq. 57 (the demo's)
TIME_SCALE = 2.0
#: point h ahead of the axle (m), config/kinematic_controller.yaml
A = 0.2
#: the CLI's default ROS domain
DEFAULT_DOMAIN = 79
#: wall seconds of tracking and learning before the first fault
WARM_UP = 5.0
_DEEP = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)


def _real_odom(msg: Odometry, now: float) -> bool:
    """Return True for odometry the sim could have sent (not one of the bench's bad ones)."""
    p, v, q = msg.pose.pose.position, msg.twist.twist, msg.pose.pose.orientation
    vals = (p.x, p.y, v.linear.x, v.angular.z, q.z, q.w)
    if not all(math.isfinite(x) for x in vals):
        return False
    t = time_to_ns(msg.header.stamp) / NS
    return (abs(t - now) < 2.0 and abs(v.linear.x) < 2.0 and abs(v.angular.z) < 5.0
            and abs(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w - 1.0) < 1e-3)


class ChaosMonitor(Node):
    """Records the graph and sends the bench's bad messages, service calls, parameters."""

    def __init__(self, context: Any, rec: Recording, start_time: Callable[[], float | None]
                 ) -> None:
        """Subscribe and create the publishers and clients in ``context``."""
        super().__init__('smnac_chaos', context=context, start_parameter_services=False)
        self.rec = rec
        self.limits = rec.limits
        self._start_time = start_time
        self._traj = make_trajectory('figure8', TIME_SCALE)
        self.odom: Odometry | None = None
        self.velref: TwistStamped | None = None
        #: stamps (s) of the latest real velocity reference, reference, state row: a message
        #: of a restarted process is stamped after its start (unlike one of the killed process
        #: still queued here)
        self.velref_at = 0.0
        self.reference_at = 0.0
        self.state_at = 0.0
        #: node name -> (receive time, sum of its rejected_* counters)
        self.rejected: dict[str, tuple[float, int]] = {}
        sub = self.create_subscription
        sub(Twist, 'cmd_vel', self._on_cmd, _DEEP)
        sub(Odometry, 'odom', self._on_odom, _DEEP)
        sub(Odometry, 'pioneer_sim/ground_truth', self._on_truth, _DEEP)
        sub(TwistStamped, 'velocity_reference', self._on_velref, _DEEP)
        sub(MultiDOFJointTrajectory, 'reference_trajectory', self._on_reference, _DEEP)
        sub(Float64MultiArray, 'smnac_controller/state', self._on_state, _DEEP)
        from diagnostic_msgs.msg import DiagnosticArray
        sub(DiagnosticArray, '/diagnostics', self._on_diag, _DEEP)
        self.pubs = {'bad_odometry': self.create_publisher(Odometry, 'odom', CONTROL_QOS),
                     'bad_velocity_reference': self.create_publisher(
                         TwistStamped, 'velocity_reference', CONTROL_QOS),
                     'bad_reference': self.create_publisher(
                         MultiDOFJointTrajectory, 'reference_trajectory', CONTROL_QOS)}
        self.sw1 = self.create_client(SetBool, 'smnac_controller/sw1')
        self.reset = self.create_client(Trigger, 'smnac_controller/reset')
        self.save = self.create_client(Trigger, 'smnac_controller/save_state')
        self.params = {n: AsyncParameterClient(self, n)
                       for n in ('smnac_controller', 'kinematic_controller')}
        self._fields: list[str] = []
        #: a bad message to send as soon as the next odometry comes: a velocity reference
        #: stamped 1 ms after it is then a step of its own for smnac_controller (not one it has
        #: already passed), whatever the delays
        self.on_odom: tuple[str, str] | None = None
        self.sent_at = 0.0

    def _on_cmd(self, msg: Twist) -> None:
        self.rec.cmds.append((time.time(), float(msg.linear.x), float(msg.angular.z)))

    def _on_odom(self, msg: Odometry) -> None:
        if _real_odom(msg, time.time()):
            self.odom = msg
            if self.on_odom is not None:
                kind, variant = self.on_odom
                self.on_odom = None
                self.send(kind, variant)

    def send(self, kind: str, variant: str) -> None:
        """Publish one bad message of ``kind`` and ``variant`` now; note when."""
        self.pubs[kind].publish(self.bad_message(kind, variant))
        self.sent_at = time.time()

    def _on_velref(self, msg: TwistStamped) -> None:
        t = time_to_ns(msg.header.stamp) / NS
        vals = (msg.twist.linear.x, msg.twist.angular.z)
        if abs(t - time.time()) < 2.0 and all(math.isfinite(x) and abs(x) < 5.0 for x in vals):
            self.velref = msg
            self.velref_at = t

    def _on_reference(self, msg: MultiDOFJointTrajectory) -> None:
        t = time_to_ns(msg.header.stamp) / NS
        if msg.points and abs(t - time.time()) < 2.0:
            self.reference_at = t

    def _on_truth(self, msg: Odometry) -> None:
        t0 = self._start_time()
        if t0 is None:
            return
        t = time_to_ns(msg.header.stamp) / NS
        p = msg.pose.pose
        h = point_h(p.position.x, p.position.y, quaternion_to_yaw(p.orientation), A)
        s = self._traj.sample(max(0.0, t - t0))
        self.rec.errors.append((t, math.hypot(s.x - h[0], s.y - h[1])))

    def _on_state(self, msg: Float64MultiArray) -> None:
        if not self._fields and msg.layout.dim:
            self._fields = msg.layout.dim[0].label.split(',')
        if not self._fields:
            return
        f = self._fields
        d = msg.data
        self.state_at = float(d[0])
        self.rec.states.append((time.time(), float(d[f.index('g_hat1')]),
                                float(d[f.index('g_hat2')]), float(d[f.index('weight_norm')])))

    def _on_diag(self, msg: Any) -> None:
        now = time.time()
        for st in msg.status:
            total = 0
            for kv in st.values:
                if kv.key.startswith('rejected'):
                    try:
                        total += int(kv.value)
                    except ValueError:
                        pass
            self.rejected[st.name.lstrip('/')] = (now, total)

    # -- bad messages ------------------------------------------------------------------------

    def bad_message(self, kind: str, variant: str) -> Any:
        """Return a bad message of ``kind`` (a BAD_INPUTS key) and ``variant``."""
        now_ns = time.time_ns()
        base_ns = time_to_ns(self.odom.header.stamp) if self.odom is not None else now_ns
        if kind == 'bad_velocity_reference':
            # 1 ms after the latest odometry: a step of its own, not a repeat of the one the
            # kinematic controller has already answered
            base_ns += NS // 1000
        far = {'stamp_zero': 0, 'stamp_future': base_ns + 10 ** 6 * NS}
        stamp_ns = far.get(variant, base_ns)
        nan, inf = float('nan'), float('inf')
        if kind == 'bad_odometry':
            msg = Odometry()
            if self.odom is not None:
                src = self.odom
                msg.header.frame_id, msg.child_frame_id = src.header.frame_id, src.child_frame_id
                msg.pose, msg.twist = src.pose, src.twist
            else:
                msg.pose.pose.orientation.w = 1.0
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, NS)
            if variant == 'nan':
                msg.pose.pose.position.x = nan
            elif variant == 'inf':
                msg.twist.twist.linear.x = inf
            elif variant == 'implausible':
                msg.twist.twist.linear.x = 100.0
            elif variant == 'malformed':  # not a rotation
                q = msg.pose.pose.orientation
                q.x = q.y = q.z = q.w = 0.0
            return msg
        if kind == 'bad_velocity_reference':
            msg = TwistStamped()
            msg.header.frame_id = 'base_link'
            if self.velref is not None:
                msg.twist = self.velref.twist
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, NS)
            if variant == 'nan':
                msg.twist.linear.x = nan
            elif variant == 'inf':
                msg.twist.angular.z = inf
            elif variant == 'implausible':
                msg.twist.linear.x = 100.0
            elif variant == 'beyond_limits':
                sign = 1.0 if msg.twist.angular.z >= 0.0 else -1.0
                msg.twist.linear.x = 1.5 * self.limits[0]
                msg.twist.angular.z = sign * 1.5 * self.limits[1]
            return msg
        t0 = self._start_time() or now_ns / NS
        t = base_ns / NS - t0
        offsets = [int(k * 0.05 * NS) for k in range(21)]
        samples = [self._traj.sample(max(0.0, t + o / NS)) for o in offsets]
        msg = samples_to_trajectory(stamp_ns, offsets, samples)
        if variant == 'nan':
            msg.points[3].transforms[0].translation.x = nan
        elif variant == 'inf':
            msg.points[2].velocities[0].linear.y = inf
        elif variant == 'malformed':  # a point without a transform, one without a velocity
            msg.points[1].transforms = []
            msg.points[4].velocities = []
        return msg


class _Runner:
    """One chaos run: the processes, the monitor, the faults."""

    def __init__(self, ctx: Any, domain_id: int, out: Path, seed: int, rules: Rules,
                 log: Callable[[str], None]) -> None:
        self.out, self.seed, self.rules, self.log = out, seed, rules, log
        self.state_file = out / 'state.json'
        self.start_time: float | None = None
        params = load_params('smnac_controller')
        self.limits = (float(params['max_linear_speed']), float(params['max_angular_speed']))
        theta = ROBOT.as_tuple()
        self.rec = Recording(limits=self.limits, true_g=(1.0 / theta[0], 1.0 / theta[1]))
        cfg = GraphConfig(lockstep=False, robot_theta=ROBOT, sw1_initially_on=True,
                          time_scale=TIME_SCALE, overrides={
                              'pioneer_sim': {'start_paused': False,
                                              'velocity_noise_std': list(NOISE),
                                              'seed': int(seed)},
                              'smnac_controller': {'state_file': str(self.state_file),
                                                   'velocity_noise': list(NOISE)}})
        self.specs = {s.name: s for s in graph_processes(cfg)}
        self.group = ProcessGroup(graph_env(domain_id), out / 'logs')
        self.mon = ChaosMonitor(ctx, self.rec, lambda: self.start_time)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.mon)
        self.proc: dict[str, Any] = {}
        self.starts: dict[str, int] = {}
        self.died: list[str] = []

    # -- processes ---------------------------------------------------------------------------

    def launch(self, name: str, **extra: Any) -> None:
        spec = self.specs[name]
        n = self.starts.get(name, 0)
        self.starts[name] = n + 1
        params = {**spec.params, **extra}
        if name == 'reference_publisher':
            params['start_time'] = float(self.start_time or 0.0)
        proc_spec = NodeProcess(name if n == 0 else f'{name}_{n}', spec.module, params,
                                spec.params_file, list(spec.ros_args),
                                subscribes=spec.subscribes)
        self.proc[name] = self.group.start(proc_spec)

    def restart_kwargs(self, name: str) -> dict[str, Any]:
        if name == 'smnac_controller' and self.state_file.exists():
            return {'initial_state_file': str(self.state_file)}
        return {}

    def check(self) -> None:
        """Note and restart a process that exited on its own."""
        for name, proc in list(self.proc.items()):
            rc = proc.poll()
            if rc is not None:
                self.log(f'  {name} exited on its own with code {rc}: restarted')
                self.rec.exits[name] = rc
                self.died.append(name)
                self.group.procs = [(s, p) for s, p in self.group.procs if p is not proc]
                self.launch(name, **self.restart_kwargs(name))

    def spin_until(self, cond: Callable[[], bool], timeout: float) -> bool:
        end = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > end:
                return False
            self.check()
            self.executor.spin_once(timeout_sec=0.02)
        return True

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        self.spin_until(lambda: time.monotonic() >= end, seconds + 1.0)

    def call(self, client: Any, request: Any, timeout: float = 10.0) -> Any:
        if not self.spin_until(client.service_is_ready, timeout):
            return None
        future = client.call_async(request)
        if not self.spin_until(future.done, timeout):
            return None
        return future.result()

    def set_param(self, node: str, name: str, value: Any) -> tuple[bool | None, str]:
        client = self.mon.params[node]
        if not self.spin_until(lambda: client.services_are_ready(), 10.0):
            return None, 'parameter service not ready'
        future = client.set_parameters([Parameter(name, value=value)])
        if not self.spin_until(future.done, 10.0):
            return None, 'set_parameters did not answer'
        res = future.result().results[0]
        return bool(res.successful), res.reason

    # -- start -------------------------------------------------------------------------------

    def start(self) -> None:
        for name in ('pioneer_sim', 'kinematic_controller', 'smnac_controller'):
            self.launch(name)
        n = self.mon

        def connected() -> bool:
            return (n.count_subscribers('odom') >= 3 and n.count_subscribers('cmd_vel') >= 2
                    and n.count_subscribers('velocity_reference') >= 2
                    and n.count_subscribers('reference_trajectory') >= 1
                    and n.count_publishers('cmd_vel') >= 1 and n.save.service_is_ready()
                    and n.odom is not None)

        t_launch = time.monotonic()
        if not self.spin_until(connected, 60.0):
            raise RuntimeError('the graph did not connect within 60 s (see the logs in '
                               f'{self.out / "logs"})')
        self.log(f'  connected after {time.monotonic() - t_launch:.1f} s')
        self.start_time = time.time()
        self.launch('reference_publisher')
        t0 = time.time()
        if not self.spin_until(lambda: self.recovered_since(t0), 60.0):
            raise RuntimeError('the robot did not track within 60 s of the reference')
        self.log(f'  tracking {time.time() - t0:.1f} s after the reference started')
        self.spin_for(WARM_UP)

    def recovered_since(self, t: float) -> bool:
        from smnac_ros.bench.chaos.judge import recovered_at
        return recovered_at(self.rec, t, math.inf, self.rules) is not None

    # -- faults ------------------------------------------------------------------------------

    def rejected(self, nodes: tuple[str, ...], after: float, timeout: float = 4.0
                 ) -> dict[str, int]:
        """Return each node's rejected_* total from a /diagnostics status received after."""
        self.spin_until(lambda: all(self.mon.rejected.get(n, (0.0, 0))[0] > after
                                    for n in nodes), timeout)
        return {n: self.mon.rejected[n][1] for n in nodes
                if self.mon.rejected.get(n, (0.0, 0))[0] > after}

    def do(self, f: Fault) -> FaultRecord:
        fr = FaultRecord(f, time.time(), 0.0, 0.0)
        t_launch = 0.0
        died_before = len(self.died)
        if f.kind == 'kill':
            if f.target == 'smnac_controller':
                res = self.call(self.mon.save, Trigger.Request())
                if res is not None and res.success:
                    data = json.loads(self.state_file.read_text())
                    g = data['theta_g']
                    fr.saved = (float(g[0]), float(g[1]),
                                float(np.linalg.norm(np.asarray(data['theta_f'], float))))
                else:
                    fr.error = 'save_state before the kill failed'
            fr.t_start = time.time()
            proc = self.proc[f.target]
            proc.send_signal(signal.SIGKILL)
            proc.wait(5.0)
            self.group.procs = [(s, p) for s, p in self.group.procs if p is not proc]
            t_launch = time.time()
            smnac = f.target == 'smnac_controller'
            self.launch(f.target, **self.restart_kwargs(f.target), **(
                {'adapt': False} if smnac else {}))
            seen = {'smnac_controller': lambda: self.mon.state_at,
                    'kinematic_controller': lambda: self.mon.velref_at,
                    'reference_publisher': lambda: self.mon.reference_at}[f.target]
            if self.spin_until(lambda: seen() > t_launch, self.rules.within['kill']):
                fr.t_back = time.time()
            if smnac:
                ok, why = self.set_param('smnac_controller', 'adapt', True)
                fr.t_learn = time.time()
                if not ok:
                    fr.error = f'could not set adapt back to true: {why}'
        elif f.kind == 'stall':
            proc = self.proc[f.target]
            proc.send_signal(signal.SIGSTOP)
            try:
                self.spin_for(f.seconds)
            finally:
                proc.send_signal(signal.SIGCONT)
        elif f.kind in BAD_INPUTS:
            nodes = SUBSCRIBERS[f.kind]
            fr.rejected_before = self.rejected(nodes, time.time() - 1.5)
            for i, variant in enumerate(f.messages):
                if i:
                    self.spin_for(f.spacing)
                before = self.mon.sent_at
                self.mon.on_odom = (f.kind, variant)
                if not self.spin_until(lambda: self.mon.sent_at > before, 1.0):
                    self.mon.on_odom = None
                    self.mon.send(f.kind, variant)
                fr.sent.append(self.mon.sent_at)
        elif f.kind == 'sw1':
            res = self.call(self.mon.sw1, SetBool.Request(data=f.sw1_on))
            fr.accepted = None if res is None else bool(res.success)
            fr.answer = '' if res is None else res.message
        elif f.kind in ('reset', 'save_state'):
            res = self.call(self.mon.reset if f.kind == 'reset' else self.mon.save,
                            Trigger.Request())
            fr.accepted = None if res is None else bool(res.success)
            fr.answer = '' if res is None else res.message
        else:
            fr.accepted, fr.answer = self.set_param(f.target, f.parameter, f.value)
            if fr.accepted:
                self.spin_for(f.seconds)
                back = load_params(f.target)[f.parameter]
                ok, why = self.set_param(f.target, f.parameter, back)
                if not ok:
                    fr.error = f'could not put {f.parameter} back: {why}'
        if fr.accepted is None and f.kind not in ('kill', 'stall', *BAD_INPUTS):
            fr.error = fr.error or fr.answer or 'no answer'
        fr.t_end = t_launch if f.kind == 'kill' else time.time()
        within = self.rules.within.get(f.kind, 15.0)
        deadline = fr.t_end + within
        from smnac_ros.bench.chaos.judge import recovered_at
        self.spin_until(lambda: time.time() > deadline or recovered_at(
            self.rec, fr.t_back or fr.t_end, math.inf, self.rules) is not None
            and time.time() > fr.t_end + 1.2, within + 5.0)
        if f.kind in BAD_INPUTS:
            fr.rejected_after = self.rejected(SUBSCRIBERS[f.kind], fr.sent[-1] + 0.2)
        fr.t_watch_end = time.time()
        fr.died = self.died[died_before:]
        return fr


def run_chaos(duration: float = 300.0, seed: int = 0, domain_id: int = DEFAULT_DOMAIN,
              out: Path | None = None, rules: Rules | None = None,
              log: Callable[[str], None] = lambda s: None) -> dict[str, Any]:
    """
    Run the chaos bench for ``duration`` wall seconds of faults; return its judged result.

    The result is :func:`~smnac_ros.bench.chaos.judge.judge_run`'s dict plus ``config``
    (seed, domain, duration, robot, noise) and ``schedule`` (every fault tried, in order).
    ``out``: where the nodes' logs, the state file and the raw samples (``recording.json``)
    are kept (default: a temporary directory, removed).
    """
    rules = rules or Rules()
    tmp = None
    if out is None:
        tmp = tempfile.TemporaryDirectory(prefix='smnac_chaos_')
        out = Path(tmp.name)
    out.mkdir(parents=True, exist_ok=True)
    schedule = make_schedule(seed, 10_000)
    try:
        with ros_context(domain_id) as ctx:
            r = _Runner(ctx, domain_id, out, seed, rules, log)
            try:
                r.rec.t_begin = time.time()
                r.start()
                log(f'  tracking {time.time() - r.rec.t_begin:.1f} s after the start; '
                    'faults ...')
                t_stop = time.monotonic() + duration
                for f in schedule:
                    if time.monotonic() >= t_stop:
                        break
                    r.spin_for(f.settle)
                    fr = r.do(f)
                    r.rec.faults.append(fr)
                    log(f'  [{f.index:3d}] {f.describe()}: {fr.t_watch_end - fr.t_start:.1f} s')
                r.rec.t_finish = time.time()
            finally:
                for proc in r.proc.values():
                    if proc.poll() is None:
                        proc.send_signal(signal.SIGCONT)
                r.group.stop()
                r.executor.shutdown()
                r.mon.destroy_node()
        result = judge_run(r.rec, rules)
        result['config'] = {'seed': seed, 'domain_id': domain_id, 'duration_s': duration,
                            'robot_theta': list(ROBOT.as_tuple()), 'noise': list(NOISE),
                            'time_scale': TIME_SCALE, 'trajectory': 'figure8'}
        result['schedule'] = [fr.fault.to_dict() for fr in r.rec.faults]
        if tmp is None:  # the raw samples, to look again at what was judged
            raw = {'cmds': r.rec.cmds, 'errors': r.rec.errors, 'states': r.rec.states,
                   'faults': [{'index': fr.fault.index, 't_start': fr.t_start,
                               't_end': fr.t_end, 't_watch_end': fr.t_watch_end,
                               't_back': fr.t_back, 't_learn': fr.t_learn,
                               'sent': fr.sent} for fr in r.rec.faults]}
            (out / 'recording.json').write_text(json.dumps(raw))
        return result
    finally:
        if tmp is not None:
            tmp.cleanup()
