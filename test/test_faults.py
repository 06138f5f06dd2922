"""
Process faults (issue 8) in one real-time graph as separate processes (ROS domain 84).

pioneer_sim runs in real time (odometry at 50 Hz, ``cmd_timeout`` 0.5 s): what a user meets
when a process dies on a robot; in lockstep a dead controller stalls sim time instead (see
docs/design.md, "Process faults"). reference_publisher (the figure eight), kinematic_controller
and smnac_controller (Sw1 on, adapting, ``state_file`` set) drive a Pioneer 2DX carrying a
payload (theta1, theta2 x 2), so that what the SMNAC learns is far from its nominal model.
In order, on the same graph:

1. bag recorders whose output fails: one that cannot be created (a file where a directory
   should be; a read-only tmpfs as root, a mode 0555 directory otherwise) exits 2 with one
   line; one on a 512 KiB tmpfs (disk full; root only) and two under a file-size limit
   (RLIMIT_FSIZE, MCAP and sqlite3) stop recording with one error line, close their bag at the
   last flush that fits, stay up with ERROR on /diagnostics and exit 1 when stopped. The
   robot tracks throughout.
2. smnac_controller: ``~/save_state``, then SIGKILL. The robot's command drops to zero within
   ``cmd_timeout`` (the sim's watchdog) and it coasts to a stop; restarted with
   ``initial_state_file``, the SMNAC starts from exactly the saved g^ and weights and the robot
   tracks again.
3. kinematic_controller: SIGKILL. smnac_controller's ``reference_timeout`` and the sim's
   ``cmd_timeout`` race to stop the robot (both 0.5 s); restarted, it tracks again.

When the robot's command went to zero is read off the odometry: Eq. 2 solved for the command
over each odometry interval (the sim's dynamics are known), so no node has to report it.
The figures are printed (``pytest -s``).
"""

from __future__ import annotations

from contextlib import contextmanager, ExitStack
import json
import math
import os
from pathlib import Path
import resource
import shutil
import signal
import subprocess
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from smnac_ros.bag.reader import bag_info, read_messages
from smnac_ros.bag.recovery import recover_bag
from smnac_ros.core.config import config_file
from smnac_ros.core.errors import SampleError
from smnac_ros.core.messages import trajectory_to_reference
from smnac_ros.core.model import PIONEER_2DX, point_h
from smnac_ros.core.stamps import NS
from smnac_ros.graph import (
    graph_env,
    graph_processes,
    GraphConfig,
    NodeProcess,
    ProcessGroup,
    ros_context,
    spin_until,
)
from smnac_ros.nodes.convert import quaternion_to_yaw, time_to_ns
from smnac_ros.nodes.smnac_controller import STATE_FIELDS
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory

DOMAIN = 84
pytestmark = pytest.mark.timeout(150)

ROBOT = PIONEER_2DX.loaded(2.0)
A = 0.2                  # point h ahead of the axle (m), config/pioneer_sim.yaml
CMD_TIMEOUT = 0.5        # pioneer_sim's watchdog (s), config/pioneer_sim.yaml
REFERENCE_TIMEOUT = 0.5  # smnac_controller's (s), config/smnac_controller.yaml
#: how much later than cmd_timeout after the kill the robot may still execute a non-zero
#: command, read off the odometry as the start of the last interval in which it did: the
#: commands in flight at the kill, DDS delivery. The start, not the end: the drop falls inside
#: that interval, whose end is the sim's next tick, and on a loaded machine a tick can come
#: late (the test failed once beside a busy CPU with the end 1.84 s after the kill, while the
#: sim's watchdog stops the command exactly cmd_timeout after the last one it received)
STOP_MARGIN = 0.1
#: which watchdog fired first is compared only beyond this (s) plus the spread of the test's
#: own delivery delay of odometry around the kill: the two receive the same commands, each
#: with its own delay
FIRST_MARGIN = 0.02
#: the command the robot executes counts as zero below this (m/s, rad/s); before a kill it is
#: about 0.2
ZERO_CMD = 0.01
#: standing still: |u| and |omega| below these (m/s, rad/s)
STILL = (0.005, 0.01)
#: tracking: the distance of point h from its reference stays below this (m) ...
BOUND = 0.05
#: ... for this long (s)
HOLD = 1.0
#: a restarted controller must bring the error back below BOUND within this (wall s)
RESUME_WITHIN = 20.0
#: tmpfs (disk full) and RLIMIT_FSIZE (file-size limit) of the failing recorders: the graph
#: records about 200 kB/s, so they fill up within a few seconds (the file-size limit stays
#: above Fast DDS's 512 KiB shared-memory segments, which the limit applies to as well)
TMPFS_SIZE = '512k'
FSIZE_LIMIT = 640 * 1024


class Watch:
    """The test's node: odometry, tracking error, commands, SMNAC state and /diagnostics."""

    def __init__(self, ctx):
        """Subscribe in ``ctx``; the error of point h is computed as ground truth arrives."""
        self.node = rclpy.create_node('fault_watch', context=ctx)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        deep = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
        self.odom = []     # (stamp ns, u, omega)
        self.odom_rx = []  # (stamp ns, receive ns)
        self.errors = []   # (stamp ns, |h_ref - h| m)
        self.cmds = []     # (receive ns, u, omega)
        self.states = []   # (receive ns, {field: value})
        self.diag = []     # (receive ns, name, level, message, {key: value})
        self._ref = None
        sub = self.node.create_subscription
        sub(Odometry, 'odom', self._on_odom, deep)
        sub(Odometry, 'pioneer_sim/ground_truth', self._on_truth, deep)
        sub(MultiDOFJointTrajectory, 'reference_trajectory', self._on_reference, deep)
        sub(Twist, 'cmd_vel', self._on_cmd, deep)
        sub(Float64MultiArray, 'smnac_controller/state', self._on_state, deep)
        sub(DiagnosticArray, '/diagnostics', self._on_diag, deep)
        self.save = self.node.create_client(Trigger, 'smnac_controller/save_state')

    def _on_odom(self, msg):
        v = msg.twist.twist
        stamp = time_to_ns(msg.header.stamp)
        self.odom.append((stamp, v.linear.x, v.angular.z))
        self.odom_rx.append((stamp, time.time_ns()))

    def delivery_spread(self, t0_ns, t1_ns):
        """Return the spread (s) of the odometry's delay from stamp to receipt in a window."""
        delays = [rx - t for t, rx in self.odom_rx if t0_ns <= t <= t1_ns]
        return (max(delays) - min(delays)) / NS if delays else 0.0

    def _on_reference(self, msg):
        try:
            self._ref = trajectory_to_reference(msg)
        except SampleError:
            pass

    def _on_truth(self, msg):
        ref = self._ref
        t_ns = time_to_ns(msg.header.stamp)
        if ref is None or ref.age(t_ns / NS) > 0.1:
            return
        p = msg.pose.pose
        h = point_h(p.position.x, p.position.y, quaternion_to_yaw(p.orientation), A)
        s = ref.evaluate(t_ns / NS)
        self.errors.append((t_ns, math.hypot(s.x - h[0], s.y - h[1])))

    def _on_cmd(self, msg):
        self.cmds.append((time.time_ns(), msg.linear.x, msg.angular.z))

    def _on_state(self, msg):
        self.states.append((time.time_ns(), dict(zip(STATE_FIELDS, msg.data))))

    def _on_diag(self, msg):
        now = time.time_ns()
        for st in msg.status:
            level = st.level[0] if isinstance(st.level, (bytes, bytearray)) else int(st.level)
            self.diag.append((now, st.name, level, st.message,
                              {kv.key: kv.value for kv in st.values}))

    def latest_diag(self, name, after_ns=0):
        """Return the last /diagnostics status of ``name`` received after ``after_ns``."""
        found = [d for d in self.diag if d[1] == name and d[0] > after_ns]
        return found[-1] if found else None

    def tracked_from(self, after_ns, hold=HOLD):
        """Return the stamp from which the error stayed below BOUND for ``hold`` s, or None."""
        start = None
        for t_ns, err in self.errors:
            if t_ns < after_ns:
                continue
            if err >= BOUND:
                start = None
            elif start is None:
                start = t_ns
            elif t_ns - start >= hold * NS:
                return start
        return None

    def still_from(self, after_ns):
        """Return the first odometry stamp after ``after_ns`` with the robot standing still."""
        for t_ns, u, w in self.odom:
            if t_ns > after_ns and abs(u) < STILL[0] and abs(w) < STILL[1]:
                return t_ns
        return None

    def moving_from(self, after_ns, speed=0.02):
        """Return the first odometry stamp after ``after_ns`` with |u| above ``speed``."""
        for t_ns, u, _ in self.odom:
            if t_ns > after_ns and abs(u) > speed:
                return t_ns
        return None

    def max_error(self, t0_ns, t1_ns):
        """Return the largest error of point h between two stamps."""
        return max(e for t, e in self.errors if t0_ns <= t <= t1_ns)


def executed_commands(odom, theta=ROBOT):
    """
    Return ``(t0, t1, u1, u2)`` per odometry interval: the command the robot executed in it.

    Eq. 2 solved for the command, with the velocities at the middle of the interval and their
    change over it: ``u1 = theta1 du/dt - theta3 omega^2 + theta4 u``, ``u2 = theta2 domega/dt
    + theta5 u omega + theta6 omega``. Exact to O(dt^2) where the command is constant; an
    interval in which it changed gives a value in between.
    """
    t1, t2, t3, t4, t5, t6 = theta.as_tuple()
    out = []
    for (ta, ua, wa), (tb, ub, wb) in zip(odom, odom[1:]):
        dt = (tb - ta) / NS
        if dt <= 0.0:
            continue
        u, w = 0.5 * (ua + ub), 0.5 * (wa + wb)
        out.append((ta, tb, t1 * (ub - ua) / dt - t3 * w * w + t4 * u,
                    t2 * (wb - wa) / dt + t5 * u * w + t6 * w))
    return out


def command_dropped_in(odom, after_ns, until_ns):
    """
    Return the odometry interval ``(ta, tb)`` in which the executed command dropped for good.

    That is the last interval between ``after_ns`` and ``until_ns`` in which the robot still
    executed a non-zero command: the drop came after ``ta`` and by ``tb``. None if there is
    none.
    """
    last = None
    for ta, tb, u1, u2 in executed_commands([o for o in odom if after_ns <= o[0] <= until_ns]):
        if abs(u1) > ZERO_CMD or abs(u2) > ZERO_CMD:
            last = (ta, tb)
    return last


class Graph:
    """The four nodes in a ProcessGroup, the Watch node, and what the tests do with them."""

    def __init__(self, tmp, ctx):
        """Prepare the processes (not started) and the Watch node in ``ctx``."""
        self.tmp = tmp
        self.state_file = tmp / 'state.json'
        cfg = GraphConfig(lockstep=False, robot_theta=ROBOT, sw1_initially_on=True, overrides={
            'pioneer_sim': {'start_paused': False},
            'smnac_controller': {'state_file': str(self.state_file)}})
        self.specs = {s.name: s for s in graph_processes(cfg)}
        self.env = graph_env(DOMAIN)
        self.group = ProcessGroup(self.env, tmp / 'logs')
        self.w = Watch(ctx)

    def spin_until(self, cond, timeout, what):
        """Spin until ``cond()``; DemoError if a graph process died or on timeout."""
        spin_until(self.w.executor, cond, timeout, [self.group], what)

    def spin_for(self, seconds):
        """Spin for ``seconds`` of wall time (a graph process dying fails the test)."""
        end = time.monotonic() + seconds
        self.spin_until(lambda: time.monotonic() >= end, seconds + 5.0, 'time to pass')

    def start(self):
        """Start the graph: controllers and sim first, the reference once they are connected."""
        for name in ('pioneer_sim', 'kinematic_controller', 'smnac_controller'):
            self.group.start(self.specs[name])
        n = self.w.node

        def connected():
            return (n.count_subscribers('odom') >= 3 and n.count_subscribers('cmd_vel') >= 2
                    and n.count_subscribers('velocity_reference') >= 1
                    and n.count_subscribers('reference_trajectory') >= 2
                    and n.count_publishers('cmd_vel') >= 1 and self.w.save.service_is_ready())

        self.spin_until(connected, 60.0, 'the graph to connect')
        # time zero of the figure eight is the reference's first publication: the robot starts
        # on it, at rest, instead of behind it
        self.group.start(self.specs['reference_publisher'])
        t0 = time.time_ns()
        self.spin_until(lambda: self.w.tracked_from(t0) is not None, 60.0, 'the robot to track')

    def wait_tracking(self):
        """Wait until the robot tracks (again); return the stamp it tracks from."""
        t0 = time.time_ns()
        self.spin_until(lambda: self.w.tracked_from(t0 - int(HOLD * NS)) is not None, 30.0,
                        'the robot to track')
        return self.w.tracked_from(t0 - int(HOLD * NS))

    def process(self, name):
        """Return the running process of node ``name`` (restarted or not)."""
        return next(p for s, p in self.group.procs
                    if s.name in (name, f'{name}_restarted') and p.poll() is None)

    def kill(self, name):
        """SIGKILL node ``name``, drop it from the group; return the wall time (ns) of the kill."""
        proc = self.process(name)
        t_kill = time.time_ns()
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(5.0) == -signal.SIGKILL
        self.group.procs = [(s, p) for s, p in self.group.procs if p is not proc]
        return t_kill

    def stop_figures(self, t_kill):
        """
        Wait for the robot to stand still after a kill; return seconds after the kill.

        ``(drop_after, drop_by, still)``: the command dropped after ``drop_after`` and by
        ``drop_by`` (the odometry interval it dropped in), the robot stood still at ``still``.
        """
        w = self.w
        self.spin_until(lambda: w.still_from(t_kill) is not None, 10.0,
                        'the robot to stand still')
        still = w.still_from(t_kill)
        dropped = command_dropped_in(w.odom, t_kill - int(0.2 * NS), still)
        assert dropped is not None, 'no non-zero command seen around the kill'
        # it stays still: no command reaches it until the restart (0.3 s more)
        self.spin_for(0.3)
        after = [o for o in w.odom if o[0] > still]
        assert after and all(abs(u) < STILL[0] and abs(om) < STILL[1] for _, u, om in after)
        return ((dropped[0] - t_kill) / NS, (dropped[1] - t_kill) / NS,
                (still - t_kill) / NS)

    def restart(self, name, **params):
        """Start node ``name`` again (``params`` added); return the wall time (ns) of the start."""
        spec = self.specs[name]
        t0 = time.time_ns()
        self.group.start(NodeProcess(f'{spec.name}_restarted', spec.module,
                                     {**spec.params, **params}, spec.params_file,
                                     list(spec.ros_args)))
        return t0

    def resume_figures(self, t0):
        """Wait for the robot to move and track again after a restart at ``t0``; seconds."""
        w = self.w
        self.spin_until(lambda: any(rx > t0 and (u, om) != (0.0, 0.0) for rx, u, om in w.cmds),
                        RESUME_WITHIN, 'a non-zero command after the restart')
        first = min(rx for rx, u, om in w.cmds if rx > t0 and (u, om) != (0.0, 0.0))
        self.spin_until(lambda: w.moving_from(t0) is not None, RESUME_WITHIN,
                        'the robot to move after the restart')
        self.spin_until(lambda: w.tracked_from(t0) is not None, RESUME_WITHIN,
                        'the robot to track after the restart')
        back = w.tracked_from(t0)
        worst = max(e for t, e in w.errors if t0 - 5 * NS <= t <= back)
        return ((first - t0) / NS, (w.moving_from(t0) - t0) / NS, (back - t0) / NS, worst)


@pytest.fixture(scope='module')
def graph(tmp_path_factory):
    """Yield the running, tracking graph; stop it after the module's tests."""
    tmp = tmp_path_factory.mktemp('faults')
    with ros_context(DOMAIN) as ctx:
        g = Graph(tmp, ctx)
        try:
            g.start()
            yield g
        finally:
            g.group.stop()
            g.w.executor.shutdown()
            g.w.node.destroy_node()


# -- 1. recorders whose output fails ---------------------------------------------------------


def _can_mount():
    if os.geteuid() != 0 or shutil.which('mount') is None:
        return False
    probe = Path(f'/tmp/smnac_faults_probe_{os.getpid()}')
    probe.mkdir(exist_ok=True)
    try:
        ok = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=64k', 'tmpfs', str(probe)],
                            capture_output=True).returncode == 0
        if ok:
            subprocess.run(['umount', str(probe)], check=True)
        return ok
    finally:
        probe.rmdir()


@contextmanager
def tmpfs(path, options):
    """Mount a tmpfs with ``options`` on ``path`` (created); unmount it on the way out."""
    path.mkdir()
    subprocess.run(['mount', '-t', 'tmpfs', '-o', options, 'tmpfs', str(path)], check=True,
                   capture_output=True)
    try:
        yield path
    finally:
        if subprocess.run(['umount', str(path)], capture_output=True).returncode != 0:
            subprocess.run(['umount', '-l', str(path)], capture_output=True)


def start_recorder(env, log_dir, name, output, storage='mcap', fsize=None):
    """Start a bag_recorder named ``name`` recording every topic; ``fsize``: RLIMIT_FSIZE."""
    spec = NodeProcess(name, 'bag_recorder', {'output': str(output), 'storage': storage,
                                              'topics': []},
                       config_file('bag_recorder'), ['-r', f'__node:={name}'])

    def limit():
        if fsize is not None:
            # the write then fails with EFBIG (File too large) instead of killing the process
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    log = (log_dir / f'{name}.log').open('wb')
    try:
        return subprocess.Popen(spec.argv(), env=env, stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True,
                                preexec_fn=limit)
    finally:
        log.close()


def error_lines(log):
    """Return the ERROR lines and 'error:' lines of a node's log."""
    return [ln for ln in log.read_text(errors='replace').splitlines()
            if '[ERROR]' in ln or ': error: ' in ln]


def check_kept_bag(bag, line, tmp):
    """Check the bag a failed recorder left against its error line; return (kept, closed)."""
    closed = 'is closed with the' in line
    kept = int(line.split(' messages')[0].rsplit(' ', 1)[1])
    if closed:
        info = bag_info(bag)   # an ordinary bag: metadata.yaml, index, footer
        assert info.message_count == kept
        data = read_messages(bag)  # every message decodes
        assert sum(len(v) for v in data.values()) == kept
        assert '/odom' in data
    else:
        assert 'recoverable with smnac_ros.bag.recovery.recover_bag' in line
        assert not (bag / 'metadata.yaml').exists()
        assert recover_bag(bag, tmp / f'{bag.parent.name}_recovered') == kept
    return kept, closed


def test_recorders_whose_output_fails_stop_alone(graph, tmp_path):
    w = graph.w
    root_mounts = _can_mount()
    logs = tmp_path / 'logs'
    logs.mkdir()
    (tmp_path / 'afile').write_text('a file where the bag directory should be\n')
    refused = {'notdir': (tmp_path / 'afile' / 'bag', 'is not a directory')}
    full = {'rlimit_mcap': (tmp_path / 'rlimit_mcap' / 'bag', 'mcap', FSIZE_LIMIT),
            'rlimit_sqlite3': (tmp_path / 'rlimit_sqlite3' / 'bag', 'sqlite3', FSIZE_LIMIT)}
    for name, (bag, _, _) in full.items():
        bag.parent.mkdir()
    procs = {}
    t_start = time.time_ns()
    with ExitStack() as stack:
        if root_mounts:
            ro = stack.enter_context(tmpfs(tmp_path / 'ro', 'ro,size=64k'))
            refused['readonly'] = (ro / 'bag', 'Read-only file system')
            disk = stack.enter_context(tmpfs(tmp_path / 'disk', f'size={TMPFS_SIZE}'))
            full['tmpfs_mcap'] = (disk / 'bag', 'mcap', None)
        elif os.geteuid() != 0:
            ro = tmp_path / 'ro'
            ro.mkdir(mode=0o555)
            refused['readonly'] = (ro / 'bag', 'Permission denied')
        try:
            for name, (bag, _) in refused.items():
                procs[name] = start_recorder(graph.env, logs, name, bag)
            for name, (bag, storage, fsize) in full.items():
                procs[name] = start_recorder(graph.env, logs, name, bag, storage, fsize)
            # an output that cannot be created: exit 2 at start with one line
            for name, (bag, cause) in refused.items():
                assert procs[name].wait(30.0) == 2, (logs / f'{name}.log').read_text()
                lines = error_lines(logs / f'{name}.log')
                assert len(lines) == 1, lines
                assert lines[0].startswith('bag_recorder: error: ') and str(bag) in lines[0]
                assert 'cannot create bag' in lines[0] and cause in lines[0], lines[0]
            # a disk that fills up or a file-size limit: one error line, and the node stays up
            graph.spin_until(lambda: all(error_lines(logs / f'{n}.log')
                                         or procs[n].poll() is not None for n in full), 40.0,
                             'every recorder to hit its full disk or file-size limit')
            t_failed = time.time_ns()
            graph.spin_for(1.5)
            lines = {}
            for name, (bag, storage, _) in full.items():
                assert procs[name].poll() is None, (
                    f'{name} exited: ' + (logs / f'{name}.log').read_text()[-2000:])
                got = error_lines(logs / f'{name}.log')
                assert len(got) == 1, got
                line = got[0].split(f'[{name}]: ', 1)[1]
                lines[name] = line
                storage_file = bag / f'bag.{"db3" if storage == "sqlite3" else "mcap"}'
                assert line.startswith(f'cannot write {storage_file}: '), line
                assert '; recording stopped' in line and str(bag) in line
                diag = w.latest_diag(name)
                assert diag is not None and diag[2] == 2 and diag[3] == line, diag
            causes = {n: ln.split(': ', 1)[1].split(';')[0] for n, ln in lines.items()}
            assert causes['rlimit_mcap'] == 'File too large'
            if 'tmpfs_mcap' in causes:
                assert causes['tmpfs_mcap'] == 'No space left on device'
            # the robot never noticed
            track_end = time.time_ns()
            worst = w.max_error(t_start, track_end)
            assert worst < BOUND, f'the error of point h reached {worst:.3f} m'
            assert w.moving_from(track_end - NS) is not None
            # stopped, it exits 1; what it kept is a bag (or recoverable, as its line says)
            codes = {}
            for name, proc in procs.items():
                if name in full:
                    proc.send_signal(signal.SIGINT)
                    codes[name] = proc.wait(15.0)
            kept = {name: check_kept_bag(full[name][0], lines[name], tmp_path)
                    for name in full}
        finally:
            for proc in procs.values():
                if proc.poll() is None:
                    proc.kill()
                    proc.wait(5.0)
    for name in full:
        log = (logs / f'{name}.log').read_text()
        assert 'Traceback' not in log, log
    assert codes == {name: 1 for name in full}, codes
    print(f'\nrecorders: the graph tracked within {1000 * worst:.1f} mm throughout '
          f'({(t_failed - t_start) / NS:.1f} s until every recorder had failed)')
    for name in refused:
        print(f'  {name}: exit 2: {error_lines(logs / f"{name}.log")[0]}')
    for name in full:
        n, closed = kept[name]
        print(f'  {name}: exit {codes[name]}, bag {"closed" if closed else "left partial"} '
              f'with {n} messages: {lines[name]}')


# -- 2. and 3. a controller killed with SIGKILL ----------------------------------------------


def test_killed_smnac_controller_stops_the_robot_and_resumes_from_its_saved_state(graph):
    w = graph.w
    graph.wait_tracking()
    future = w.save.call_async(Trigger.Request())
    graph.spin_until(future.done, 10.0, 'save_state to answer')
    assert future.result().success, future.result().message
    saved = json.loads(graph.state_file.read_text())
    g_saved = np.array(saved['theta_g'])
    norm_saved = float(np.linalg.norm(saved['theta_f']))
    nominal_g = np.array([1.0 / PIONEER_2DX.theta1, 1.0 / PIONEER_2DX.theta2])
    assert not np.allclose(g_saved, nominal_g, rtol=0.05), 'nothing learned yet'
    watchdog_before = int(w.latest_diag('pioneer_sim')[4]['watchdog_stops'])

    t_kill = graph.kill('smnac_controller')
    dropped, dropped_by, still = graph.stop_figures(t_kill)
    # nothing but the sim's own watchdog can have stopped it: no cmd_vel came after the kill
    # (but those in flight, which the test may receive late on a loaded machine)
    spread = w.delivery_spread(t_kill - NS, t_kill + NS)
    assert not [c for c in w.cmds if c[0] > t_kill + int((0.05 + spread) * NS)]
    graph.spin_until(lambda: w.latest_diag('pioneer_sim', t_kill + int(0.7 * NS)) is not None,
                     5.0, 'a pioneer_sim status after the stop')
    diag = w.latest_diag('pioneer_sim', t_kill + int(0.7 * NS))
    assert diag[3] == 'no cmd_vel within cmd_timeout: the robot is stopped', diag
    assert int(diag[4]['watchdog_stops']) == watchdog_before + 1
    assert dropped <= CMD_TIMEOUT + STOP_MARGIN, (dropped, dropped_by)

    # Restarted frozen (adapt: false): the state rows published before the test's subscription
    # matches the new process are lost, and with adapt on the first samples already move g^
    # (see the figure printed below), so only a frozen start shows exactly what was loaded.
    n_states = len(w.states)
    t0 = graph.restart('smnac_controller', initial_state_file=str(graph.state_file),
                       state_file=str(graph.tmp / 'state2.json'), adapt=False)
    first_cmd, moving, tracking, worst = graph.resume_figures(t0)
    # the new process's state publisher may match the test's subscription after its commands
    # started (discovery on two busy cores): wait for its rows
    graph.spin_until(lambda: len(w.states) > n_states + 5, 15.0,
                     'state rows of the restarted smnac_controller')
    rows = [row for _, row in w.states[n_states:]]
    for row in rows:  # it drives with what was saved: g^ and |theta_f| of the file, exactly
        assert (row['g_hat1'], row['g_hat2']) == pytest.approx(tuple(g_saved), abs=1e-12)
        assert row['weight_norm'] == pytest.approx(norm_saved, abs=1e-12)
    # learning on again: it keeps tracking
    params = AsyncParameterClient(w.node, 'smnac_controller')
    future = params.set_parameters([Parameter('adapt', value=True)])
    graph.spin_until(future.done, 10.0, 'set_parameters adapt:=true')
    assert future.result().results[0].successful
    n_states = len(w.states)
    t_adapt = time.time_ns()
    graph.spin_for(2.0)
    learning = [row for _, row in w.states[n_states:]]
    assert any(row['adapted'] for row in learning)
    assert w.max_error(t_adapt, time.time_ns()) < BOUND
    drift = max(max(abs(row['g_hat1'] - g_saved[0]), abs(row['g_hat2'] - g_saved[1]))
                for row in learning)
    print(f'\nSIGKILL smnac_controller: the command the robot executes dropped to zero '
          f'{dropped:.3f}-{dropped_by:.3f} s after the kill (cmd_timeout {CMD_TIMEOUT} s: the '
          f"sim watchdog; the test's odometry delay spread {spread:.3f} s), it "
          f'stood still {still:.2f} s after the kill; restarted with initial_state_file (g^ '
          f'{g_saved.round(3).tolist()}, |W| {norm_saved:.3f}; nominal g '
          f'{nominal_g.round(3).tolist()}): first command {first_cmd:.2f} s after the start, '
          f'moving at {moving:.2f} s, tracking within {1000 * BOUND:.0f} mm from '
          f'{tracking:.2f} s (the error had grown to {1000 * worst:.0f} mm); with adapt '
          f'back on, g^ moved by up to {drift:.3f} from the saved one within 2 s')


def test_killed_kinematic_controller_stops_the_robot_and_resumes(graph):
    w = graph.w
    graph.wait_tracking()
    watchdog_before = int(w.latest_diag('pioneer_sim')[4]['watchdog_stops'])
    t_kill = graph.kill('kinematic_controller')
    dropped, dropped_by, still = graph.stop_figures(t_kill)
    # smnac_controller's watchdog sends zero commands once no velocity reference came for
    # reference_timeout; the sim's watchdog fires cmd_timeout after the last command before
    last_cmd = max(rx for rx, u, om in w.cmds if rx < t_kill + int(0.1 * NS)
                   and (u, om) != (0.0, 0.0))
    zeros = [rx for rx, u, om in w.cmds if rx > last_cmd and (u, om) == (0.0, 0.0)]
    assert zeros, 'smnac_controller sent no zero command'
    first_zero = (zeros[0] - last_cmd) / NS
    assert not [c for c in w.cmds if c[0] > last_cmd and (c[1], c[2]) != (0.0, 0.0)]
    graph.spin_until(lambda: w.latest_diag('smnac_controller', t_kill + int(0.7 * NS))
                     is not None, 5.0, 'a smnac_controller status after the stop')
    smnac = w.latest_diag('smnac_controller', t_kill + int(0.7 * NS))
    assert smnac[3] == 'no velocity_reference within the timeout: zero command', smnac
    sim = w.latest_diag('pioneer_sim', t_kill + int(0.7 * NS))
    sim_fired = int(sim[4]['watchdog_stops']) - watchdog_before
    assert sim_fired in (0, 1)
    # first_zero is the gap between two commands as the test received them; the sim got the
    # same two with delays of its own: clearly one or the other was first only beyond the
    # spread of the delivery delays (measured on the test's odometry)
    spread = w.delivery_spread(t_kill - NS, t_kill + NS)
    if abs(first_zero - CMD_TIMEOUT) > FIRST_MARGIN + spread:
        assert sim_fired == (first_zero > CMD_TIMEOUT), (sim_fired, first_zero, spread)
    first_stop = ('the sim watchdog (cmd_timeout) fired first' if sim_fired
                  else 'the sim watchdog did not fire')
    assert dropped <= CMD_TIMEOUT + STOP_MARGIN, (dropped, dropped_by)

    t0 = graph.restart('kinematic_controller')
    first_cmd, moving, tracking, worst = graph.resume_figures(t0)
    print(f'\nSIGKILL kinematic_controller: the command the robot executes dropped to zero '
          f'{dropped:.3f}-{dropped_by:.3f} s after the kill, it stood still {still:.2f} s after '
          f"the kill (the test's odometry delay spread {spread:.3f} s); the "
          f'last command came {(last_cmd - t_kill) / NS:+.3f} s from the kill, the first zero '
          f'command of smnac_controller {first_zero:.3f} s after that (reference_timeout '
          f'{REFERENCE_TIMEOUT} s, cmd_timeout {CMD_TIMEOUT} s): {first_stop}; restarted: '
          f'first non-zero '
          f'command {first_cmd:.2f} s after the start, moving at {moving:.2f} s, tracking '
          f'within {1000 * BOUND:.0f} mm from {tracking:.2f} s (the error had grown to '
          f'{1000 * worst:.0f} mm)')
