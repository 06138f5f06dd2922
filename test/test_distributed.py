"""
The graph across two hosts over DDS: the robot driver on one, the controllers on the other.

Two network namespaces on this machine are the two hosts (test/netns.py): "robot" runs
``pioneer_sim`` in real time (a real robot has no lockstep), "pc" runs
``reference_publisher``, ``kinematic_controller`` and ``smnac_controller``, with the
parameters a plain-Twist robot needs (``cmd_vel_stamped: false``, wall clocks). They find each
other with ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` (multicast over the link) or
``ROS_STATIC_PEERS``; each side has a probe node that writes what it receives as JSON lines
(the robot's ground truth is read inside the robot namespace). The two closed loops on a
clean link (tests 1 and 3) run at the same time, each on its own two hosts
(:func:`clean_runs`); the delayed lossy link and the link cut have theirs. Every process is
killed and every namespace deleted when the runs end, also on failure.

Needs root and ``ip netns`` (iproute2): skipped otherwise, a failure under
``SMNAC_TEST_STRICT=1`` (``make test``, as test/conftest.py says); a skip also there only where
the kernel or container forbids network namespaces (conftest.skip_forbidden).
The figures are printed (``pytest -s``) and quoted in docs/distributed.md.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack
from dataclasses import dataclass, field
import os
from pathlib import Path
import shutil
import subprocess
import sys
import time
from typing import Any, Callable

from conftest import skip_forbidden, skip_or_fail
import netns
from netns import all_finite, ProbeLog, TwoHosts
import numpy as np
import pytest
from smnac_ros.core.config import config_file, load_params
from smnac_ros.core.model import point_h
from smnac_ros.core.reference import merge, Reference
from smnac_ros.graph import NodeProcess, ProcessGroup, PROFILE_VARIABLES

pytestmark = [pytest.mark.slow, pytest.mark.timeout(120)]

NETNS_PY = Path(netns.__file__).resolve()
A = float(load_params('pioneer_sim')['a'])
CMD_TIMEOUT = float(load_params('pioneer_sim')['cmd_timeout'])
ODOM_TIMEOUT = max(float(load_params('kinematic_controller')['odom_timeout']),
                   float(load_params('smnac_controller')['odom_timeout']))
TIME_SCALE = 3.0
#: the closed loop (tests 1, 2, 4), times in s from when the loop closed (the first command
#: reached the robot): kinematic control only until SWITCH_CALL_AT, when ``smnac switch on``
#: starts in the pc namespace (it takes effect 1-4 s later: a new DDS participant has to be
#: discovered); the run stops at DURATION (SMNAC_DISTRIBUTED_DURATION=S for a longer run).
#: RMS errors: kinematic only over KINEMATIC (the same stretch of the figure eight in every
#: test, after the start transient: the reference starts before the loop across the link is
#: connected), with the SMNAC over the last SMNAC_WINDOW s
KINEMATIC = (3.0, 5.0)
#: a normal start: the reference at most this many s ahead of the loop (check_kinematic)
NORMAL_LEAD = 1.5
#: ... and, until the end of KINEMATIC, no longer stretch without a moving command at the
#: robot (s): a loop that opened again after its first command is a discovery still settling
NORMAL_GAP = 0.5
SWITCH_CALL_AT = 5.0
DURATION = float(os.environ.get('SMNAC_DISTRIBUTED_DURATION', '18'))
SMNAC_WINDOW = 5.0
#: the link cut (test 3): the loop runs CUT_AT s, the link is down for CUT_FOR s
CUT_AT = 3.0
CUT_FOR = 3.0
#: the robot's velocity counts as zero below these (m/s, rad/s)
STILL = (0.01, 0.02)
#: deceleration allowance after the watchdog zeroes the command: the model's velocity time
#: constants are theta1/theta4 = 0.31 s and theta2/theta6 = 0.26 s, so 0.4 m/s decays below
#: STILL in about 1.2 s
STOP_MARGIN = 1.5


def need_namespaces() -> None:
    """Skip (or fail, under SMNAC_TEST_STRICT) where network namespaces cannot be made."""
    problem = netns.netns_problem()
    if problem is not None:
        reason, kernel_forbids = problem
        if kernel_forbids:
            skip_forbidden(reason)
        skip_or_fail(reason)
    netns.remove_stale_namespaces()


@pytest.fixture
def hosts():
    """Two fresh network namespaces joined by a veth pair; deleted afterwards."""
    need_namespaces()
    with TwoHosts() as h:
        yield h


@dataclass
class InNetns(NodeProcess):
    """A process for demo.ProcessGroup, run inside a network namespace (``prefix``)."""

    prefix: list[str] = field(default_factory=list)
    cmd: list[str] = field(default_factory=list)

    def argv(self) -> list[str]:
        """Return the full command line."""
        return self.prefix + self.cmd


def node(hosts: TwoHosts, ns: str, name: str, params: dict[str, Any],
         namespace: str) -> InNetns:
    """Return node ``name`` as ``ros2 run`` starts it (its config file, ``-p`` overrides)."""
    ros_args = ['-r', f'__ns:={namespace}'] if namespace else []
    spec = NodeProcess(name, name, params, config_file(name), ros_args)
    return InNetns(name, name, prefix=hosts.prefix(ns), cmd=spec.argv())


def smnac_command() -> list[str]:
    """Return the ``smnac`` command of this installation."""
    exe = shutil.which('smnac', path=str(Path(sys.executable).parent))
    return [exe] if exe else [sys.executable, '-m', 'smnac_ros.cli']


@dataclass
class Deployment:
    """The robot side and the pc side of the graph, each in its namespace."""

    hosts: TwoHosts
    domain: int
    log_dir: Path
    namespace: str = ''
    sw1_initially_on: bool = False
    #: 'subnet' (multicast) or 'static' (ROS_STATIC_PEERS=the other end, LOCALHOST range)
    discovery: str = 'subnet'
    groups: dict[str, ProcessGroup] = field(default_factory=dict)
    t0: float = 0.0
    started_in: float = 0.0

    def env(self, ns: str) -> dict[str, str]:
        """Return the environment of the processes in namespace ``ns``."""
        env = dict(os.environ)
        env.pop('ROS_STATIC_PEERS', None)
        for name in PROFILE_VARIABLES:  # Fast DDS's defaults across hosts, not the suite's
            env.pop(name, None)          # localhost profile (conftest, fast_discovery)
        env.update(ROS_DOMAIN_ID=str(self.domain), PYTHONUNBUFFERED='1')
        if self.discovery == 'subnet':
            env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
        else:
            env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
            env['ROS_STATIC_PEERS'] = self.hosts.peer_address(ns)
        return env

    def probe(self, side: str, topics: str) -> InNetns:
        """Return the probe of the robot or the pc side, writing to LOG_DIR/SIDE.jsonl."""
        ns = self.hosts.robot if side == 'robot' else self.hosts.pc
        out = self.log_dir / f'{side}.jsonl'
        cmd = [sys.executable, str(NETNS_PY), 'probe', '--out', str(out), '--namespace',
               self.namespace, '--name', f'probe_{side}', '--topics', topics]
        return InNetns(f'probe_{side}', 'probe', prefix=self.hosts.prefix(ns), cmd=cmd)

    def start(self, timeout: float = 40.0) -> None:
        """
        Start both sides; return once the robot moves under the pc's commands.

        All at once, as two launch files on two machines would; ``t0`` is when the first
        command reached the robot.
        """
        h = self.hosts
        self.log_dir.mkdir(parents=True, exist_ok=True)
        wall0 = time.monotonic()
        self.robot_log = ProbeLog(self.log_dir / 'robot.jsonl')
        self.pc_log = ProbeLog(self.log_dir / 'pc.jsonl')
        self.groups = {'robot': ProcessGroup(self.env(h.robot), self.log_dir / 'robot'),
                       'pc': ProcessGroup(self.env(h.pc), self.log_dir / 'pc')}
        robot, pc = self.groups['robot'], self.groups['pc']
        robot.start(self.probe('robot', 'truth,cmd,diag'))
        robot.start(node(h, h.robot, 'pioneer_sim', {'cmd_vel_stamped': False},
                         self.namespace))
        pc.start(self.probe('pc', 'odom,cmd,ref,diag,state,sw1'))
        pc.start(node(h, h.pc, 'kinematic_controller', {}, self.namespace))
        pc.start(node(h, h.pc, 'smnac_controller',
                      {'cmd_vel_stamped': False, 'sw1_initially_on': self.sw1_initially_on},
                      self.namespace))
        pc.start(node(h, h.pc, 'reference_publisher', {'time_scale': TIME_SCALE},
                      self.namespace))
        deadline = time.monotonic() + timeout
        self.wait(lambda: (self.robot_log['cmd'] and self.robot_log['truth']
                           and self.robot_log['truth'][-1]['u'] > 0.05),
                  deadline, 'the robot to move under the commands of the pc')
        self.t0 = self.robot_log['cmd'][0]['rx']
        self.started_in = time.monotonic() - wall0

    def update(self) -> None:
        """Read what the probes wrote; DemoError when a process has exited."""
        for g in self.groups.values():
            g.check()
        self.robot_log.update()
        self.pc_log.update()

    def wait(self, cond: Callable[[], Any], deadline: float, what: str) -> None:
        """Poll the probes until ``cond()``; fail at the wall-clock ``deadline``."""
        while True:
            self.update()
            if cond():
                return
            if time.monotonic() > deadline:
                raise AssertionError(f'timed out waiting for {what}; logs in {self.log_dir}')
            time.sleep(0.02)

    def run_until(self, t: float, what: str, margin: float = 15.0) -> None:
        """Let the graph run until ``t0 + t`` (wall clock)."""
        end = self.t0 + t
        self.wait(lambda: time.time() >= end, time.monotonic() + (end - time.time()) + margin,
                  what)

    def switch(self, state: str) -> subprocess.Popen:
        """Start ``smnac switch STATE`` inside the pc namespace (see :meth:`finish`)."""
        cmd = smnac_command() + ['switch', state, '--timeout', '10']
        if self.namespace:
            cmd += ['--namespace', self.namespace]
        return subprocess.Popen(self.hosts.prefix(self.hosts.pc) + cmd,
                                env=self.env(self.hosts.pc), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)

    def finish(self, proc: subprocess.Popen, timeout: float = 20.0) -> tuple[int, str, str]:
        """Wait for a command started by :meth:`switch` while the graph runs; its result."""
        try:
            self.wait(lambda: proc.poll() is not None, time.monotonic() + timeout,
                      'smnac switch to return')
        finally:
            if proc.poll() is None:
                proc.kill()
        out, err = proc.communicate()
        return proc.returncode, out, err

    def stop(self) -> None:
        """Stop every process (SIGINT, SIGTERM, SIGKILL) and read the probes one last time."""
        for g in self.groups.values():
            g.stop(timeout=3.0)
        if self.groups:
            self.robot_log.update()
            self.pc_log.update()

    def unclean_exits(self) -> dict[str, str]:
        """Return the processes that did not exit with 0 after SIGINT: code and last line."""
        out = {}
        for g in self.groups.values():
            for spec, proc in g.procs:
                if proc.returncode not in (0, None):
                    out[spec.name] = f'exit {proc.returncode}: {g.tail(spec.name, 1)}'
        return out


# -- analysis ------------------------------------------------------------------------------


def references(log: ProbeLog) -> Reference:
    """Return the references the pc published, joined into one."""
    return merge([Reference(r['t'], r['p'], r['v'], r['a']) for r in log['ref']])


def tracking_error(dep: Deployment, t_from: float, t_to: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Return the robot's ground-truth stamps in ``t0 + [t_from, t_to]`` and |h_ref - h|."""
    rows = [r for r in dep.robot_log['truth'] if t_from <= r['t'] - dep.t0 <= t_to]
    ref = references(dep.pc_log)
    t = np.array([r['t'] for r in rows])
    h = np.array([point_h(r['x'], r['y'], r['yaw'], A) for r in rows])
    h_ref = np.array([ref.evaluate(float(ti))[:2] for ti in t])
    return t - dep.t0, np.hypot(*(h_ref - h).T)


def longest_gap(dep: Deployment, t_to: float) -> tuple[float, float]:
    """
    Return the longest stretch (s) and its start (s after t0) without a moving command.

    Over the robot's commands from the loop's first one to ``t0 + t_to``: the time between
    consecutive commands received, a run of zero commands (a controller's stale stop) counted
    as no command.
    """
    times = [r['rx'] - dep.t0 for r in dep.robot_log['cmd']
             if r['rx'] - dep.t0 <= t_to and (r['u'], r['w']) != (0.0, 0.0)]
    times = [0.0, *times, t_to]
    gaps = np.diff(times)
    k = int(np.argmax(gaps))
    return float(gaps[k]), float(times[k])


def rms(t: np.ndarray, err: np.ndarray, t_from: float, t_to: float) -> float:
    """Return the RMS of ``err`` over ``t_from <= t < t_to``."""
    sel = (t >= t_from) & (t < t_to)
    assert sel.sum() > 10, f'too few samples in [{t_from}, {t_to})'
    return float(np.sqrt(np.mean(err[sel] ** 2)))


def latencies(dep: Deployment) -> dict[str, float]:
    """
    Return latencies through DDS and the link (ms), median and 99th percentile.

    ``odom``: the robot's stamp to the arrival at the pc probe (one way, plus the probe's own
    delay). ``loop``: the stamp of the odometry a command was computed from (the SMNAC state
    sample with that command) to the command's arrival at the robot: robot -> pc, both
    controllers, pc -> robot. Both hosts read the same kernel clock (namespaces share it).
    """
    odom = np.array([r['rx'] - r['t'] for r in dep.pc_log['odom']])
    fields = dep.pc_log['fields'][0]['names'] if dep.pc_log['fields'] else []
    loop = np.zeros(0)
    if fields:
        it, iu, iw = (fields.index(f) for f in ('t', 'u_cmd', 'omega_cmd'))
        stamp = {(r['v'][iu], r['v'][iw]): r['v'][it] for r in dep.pc_log['state']}
        loop = np.array([r['rx'] - stamp[(r['u'], r['w'])] for r in dep.robot_log['cmd']
                         if (r['u'], r['w']) in stamp and (r['u'], r['w']) != (0.0, 0.0)])
    out = {}
    for name, v in (('odom', odom), ('loop', loop)):
        if v.size:
            out[f'{name}_median_ms'] = 1000 * float(np.median(v))
            out[f'{name}_p99_ms'] = 1000 * float(np.percentile(v, 99))
    return out


def sw1_switch_time(dep: Deployment) -> float | None:
    """Return the stamp (s from t0) of the first SMNAC state sample with Sw1 on."""
    fields = dep.pc_log['fields'][0]['names'] if dep.pc_log['fields'] else []
    if 'sw1' not in fields:
        return None
    i, it = fields.index('sw1'), fields.index('t')
    for r in dep.pc_log['state']:
        if r['v'][i] > 0.5:
            return r['v'][it] - dep.t0
    return None


def check_finite(dep: Deployment) -> int:
    """Assert that no command, odometry or SMNAC state (Sw1 on) was non-finite; count them."""
    n = 0
    for log, kinds in ((dep.robot_log, ('truth', 'cmd')), (dep.pc_log, ('odom', 'cmd'))):
        for kind in kinds:
            for r in log[kind]:
                vals = [r[k] for k in ('t', 'x', 'y', 'yaw', 'u', 'w', 'rx') if k in r]
                assert all_finite(vals), (kind, r)
                n += 1
    fields = dep.pc_log['fields'][0]['names'] if dep.pc_log['fields'] else []
    for r in dep.pc_log['state']:
        on = r['v'][fields.index('sw1')] > 0.5
        vals = r['v'] if on else [v for f, v in zip(fields, r['v'])
                                  if not f.startswith(('S', 'f_hat'))]
        assert all_finite(vals), r
        n += 1
    assert not dep.pc_log['bad_ref']
    return n


def rejected(dep: Deployment) -> dict[str, int]:
    """Return the rejected-input counters of the last diagnostics of every node, both sides."""
    out: dict[str, int] = {}
    for log in (dep.robot_log, dep.pc_log):
        for r in log['diag']:
            for k, v in r['values'].items():
                if k.startswith('rejected') or k.startswith('non_finite'):
                    out[f'{r["name"]}/{k}'] = int(v)
    return out


# -- the tests -----------------------------------------------------------------------------


def closed_loop(hosts: TwoHosts, tmp_path: Path, domain: int, namespace: str = '',
                discovery: str = 'subnet') -> dict[str, Any]:
    """Run the figure eight across the link, Sw1 switched on from the pc; return figures."""
    dep = Deployment(hosts, domain, tmp_path, namespace=namespace, discovery=discovery)
    try:
        dep.start()
        dep.run_until(SWITCH_CALL_AT, 'the time to switch')
        called = time.time() - dep.t0
        rc, out, err = dep.finish(dep.switch('on'))
        answered = time.time() - dep.t0
        dep.run_until(DURATION, 'the end of the run')
    finally:
        dep.stop()
    assert rc == 0, f'smnac switch on: exit {rc}: {out} {err}'
    assert out.startswith('Sw1 on'), out
    t_sw = sw1_switch_time(dep)
    assert t_sw is not None and called <= t_sw <= answered + 0.1, (called, t_sw, answered)
    assert dep.pc_log['sw1'][-1]['on'] is True
    t, err = tracking_error(dep, 0.0, DURATION)
    return {'started_in_s': dep.started_in,
            'reference_lead_s': dep.t0 - dep.pc_log['ref'][0]['t'][0],
            'switch_at_s': t_sw, 'switch_call_s': answered - called,
            'rms_kinematic_m': rms(t, err, *KINEMATIC),
            'rms_smnac_m': rms(t, err, DURATION - SMNAC_WINDOW, DURATION + 1.0),
            'max_error_m': float(err[t >= KINEMATIC[0]].max()),
            'kinematic_gap_s': longest_gap(dep, KINEMATIC[1]),
            'max_smnac_m': float(err[t >= DURATION - SMNAC_WINDOW].max()),
            'truth_rate_hz': (t.size - 1) / (t[-1] - t[0]),
            'checked_finite': check_finite(dep), 'rejected': rejected(dep),
            'unclean_exits': dep.unclean_exits(), **latencies(dep)}


def _report(title: str, fig: dict[str, Any]) -> None:
    nan = float('nan')
    print(f'\n{title}:\n'
          f'  loop closed {fig["started_in_s"]:.1f} s after the first process started '
          f'(the reference had started {fig["reference_lead_s"]:.2f} s before; no moving '
          f'command for at most {fig["kinematic_gap_s"][0]:.2f} s until t = {KINEMATIC[1]:g} s)'
          '\n'
          f'  RMS distance error, kinematic only (t = {KINEMATIC[0]:g}-{KINEMATIC[1]:g} s): '
          f'{1000 * fig["rms_kinematic_m"]:.1f} mm; with the SMNAC (last {SMNAC_WINDOW:g} s of '
          f'{DURATION:g} s): {1000 * fig["rms_smnac_m"]:.1f} mm (max '
          f'{1000 * fig["max_smnac_m"]:.1f} mm); max from t = {KINEMATIC[0]:g} s on '
          f'{1000 * fig["max_error_m"]:.0f} mm\n'
          f'  smnac switch on (in the pc namespace) answered in {fig["switch_call_s"]:.1f} s, '
          f'Sw1 on at t = {fig["switch_at_s"]:.2f} s\n'
          f'  latency: odometry robot -> pc probe median {fig.get("odom_median_ms", nan):.1f} '
          f'ms, p99 {fig.get("odom_p99_ms", nan):.1f} ms; loop (odometry stamp -> its command at '
          f'the robot) median {fig.get("loop_median_ms", nan):.1f} ms, p99 '
          f'{fig.get("loop_p99_ms", nan):.1f} ms\n'
          f'  ground truth at {fig["truth_rate_hz"]:.1f} Hz; {fig["checked_finite"]} samples '
          'checked finite')
    _note_unclean(fig['unclean_exits'])


def check_kinematic(fig: dict[str, Any], bound: float) -> None:
    """
    Assert the kinematic-only RMS below ``bound`` (m) after a normal start; else say why not.

    The reference starts with the other processes, as two launch files would start it, and
    runs from its first publication. When a discovery misses its first announcements (Fast
    DDS's default period is then 3 s) the loop closes seconds later: 8.2 s once over the lossy
    link, the robot then 1.1 m from a reference well into the figure eight, and KINEMATIC
    measured that catch-up (190 mm, 26 mm at t = 5 s) rather than control across the link.
    Such a start is reported, and the rest of the run judged as usual; so is one whose loop
    opened again after its first command (no moving command at the robot for more than
    NORMAL_GAP s before the end of KINEMATIC: once over the lossy link the robot then fell
    0.66 m behind and KINEMATIC measured 411 mm, the SMNAC 1.0 mm at the end).
    """
    lead = fig['reference_lead_s']
    gap, at = fig['kinematic_gap_s']
    if lead <= NORMAL_LEAD and gap <= NORMAL_GAP:
        assert fig['rms_kinematic_m'] < bound, fig
    elif lead > NORMAL_LEAD:
        print(f'  NOTE: kinematic phase not judged (bound {1000 * bound:.0f} mm): the reference '
              f'started {lead:.1f} s before the loop closed (more than {NORMAL_LEAD:g} s)')
    else:
        print(f'  NOTE: kinematic phase not judged (bound {1000 * bound:.0f} mm): no moving '
              f'command reached the robot for {gap:.2f} s from t = {at:.2f} s (more than '
              f'{NORMAL_GAP:g} s: the discovery was still settling)')


def _note_unclean(exits: dict[str, str]) -> None:
    # not this test's subject (a node's own shutdown), but worth seeing
    for name, what in sorted(exits.items()):
        print(f'  NOTE: {name} did not shut down cleanly on SIGINT: {what}')


@dataclass
class Run:
    """One closed-loop run of :func:`clean_runs`: its figures, or what it raised."""

    figures: dict[str, Any] | None = None
    error: BaseException | None = None

    def result(self) -> dict[str, Any]:
        """Return the figures, or raise what the run raised."""
        if self.error is not None:
            raise self.error
        assert self.figures is not None
        return self.figures


#: the closed loops on a clean link (tests 1 and 3): name -> ROS domain, namespace, discovery
CLEAN_RUNS = {'subnet': (11, '', 'subnet'), 'static': (14, '/robot1', 'static')}
#: s between their starts (both starting at once, the loop took up to 5.3 s to close, and the
#: reference, started with the others, was once 3 s ahead of the robot)
STAGGER = 4.0


@pytest.fixture(scope='module')
def clean_runs(tmp_path_factory):
    """
    Run the closed loops of tests 1 and 3 at the same time, each on its own two hosts.

    Each run has its own pair of namespaces (its own network stacks: what one sends never
    reaches the other) and its own ROS domain; started STAGGER s apart, together they cost
    about 24 s of wall time and 1.4 of the 2 CPUs. The delayed lossy link runs alone: beside
    them its loop degraded (kinematic-only error 49-66 mm instead of 24-36, in one of three
    runs 102 mm with the SMNAC).
    """
    need_namespaces()

    def one(name: str, h: TwoHosts) -> Run:
        domain, namespace, discovery = CLEAN_RUNS[name]
        try:
            return Run(figures=closed_loop(h, tmp_path_factory.mktemp(name), domain,
                                           namespace=namespace, discovery=discovery))
        except BaseException as exc:  # re-raised by the test that reads this run
            return Run(error=exc)

    with ExitStack() as stack:
        pairs = {name: stack.enter_context(TwoHosts()) for name in CLEAN_RUNS}
        with ThreadPoolExecutor(len(pairs)) as pool:
            futures = {}
            for name, h in pairs.items():
                if futures:  # one start-up at a time: six processes starting take both CPUs
                    time.sleep(STAGGER)
                futures[name] = pool.submit(one, name, h)
            yield {name: f.result() for name, f in futures.items()}


def test_the_longest_gap_by_hand():
    # commands at 50 Hz from t0 = 100 s, none from 1.0 to 1.6 s, zeros (a stale stop) from
    # 3.0 to 3.8 s: the zeros are the longer stretch, from the last moving command at 2.98 s
    cmd = [{'rx': 100.0 + 0.02 * k, 'u': 0.0 if 150 <= k < 190 else 0.1, 'w': 0.0}
           for k in range(300) if not 50 < k < 80]
    dep = type('D', (), {'t0': 100.0, 'robot_log': {'cmd': cmd}})()
    gap, at = longest_gap(dep, 5.0)
    assert gap == pytest.approx(0.82, abs=1e-9) and at == pytest.approx(2.98, abs=1e-9)
    assert longest_gap(dep, 2.5) == pytest.approx((0.6, 1.0), abs=1e-9)


def test_two_hosts_track_the_figure_eight_and_switch_sw1(clean_runs):
    fig = clean_runs['subnet'].result()
    _report('two hosts over a veth link, ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET', fig)
    check_kinematic(fig, 0.05)
    assert fig['rms_smnac_m'] < 0.01 and fig['rms_smnac_m'] < 0.5 * fig['rms_kinematic_m']
    assert fig['loop_median_ms'] < 25.0
    assert not any(fig['rejected'].values()), fig['rejected']


def test_a_delayed_lossy_link_still_tracks(hosts, tmp_path):
    """
    30 +- 5 ms each way and 2 % loss: a loop latency of about 70 ms (p99 about 250 ms).

    Kinematic control hardly notices. The SMNAC ends up as accurate as on a clean link, but
    its adaptation transient after Sw1 can be long: switched on where the figure eight speeds
    up (t = 8-10 s here), its linear channel swings at about 0.8 Hz for some 10 s (up to
    50-80 mm of error) before it settles; switched on at t = 5-7 s it settles within 2 s.
    Hence the looser bounds; nothing non-finite either way.
    """
    try:
        how = hosts.impair(30.0, 5.0, 2.0)
    except netns.NetnsError as exc:
        skip_or_fail(f'cannot impair the link (neither tc netem nor a TUN device): {exc}')
    fig = closed_loop(hosts, tmp_path, 12)
    stats = hosts.stop_wire()
    _report(f'two hosts over {how}', fig)
    if stats:
        print(f'  wire: {stats}')
    # the impairment is there: at least 25 ms each way
    assert fig['loop_median_ms'] > 50.0
    check_kinematic(fig, 0.1)
    assert fig['rms_smnac_m'] < 0.08 and fig['max_smnac_m'] < 0.15
    assert not any(fig['rejected'].values()), fig['rejected']


def test_a_namespaced_robot_with_static_peers(clean_runs):
    fig = clean_runs['static'].result()
    _report('namespace /robot1 on both hosts, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST + '
            'ROS_STATIC_PEERS=<the other end>', fig)
    check_kinematic(fig, 0.05)
    assert fig['rms_smnac_m'] < 0.01
    assert not any(fig['rejected'].values()), fig['rejected']


def test_link_cut_stops_the_robot_and_control_resumes(hosts, tmp_path):
    """The link goes down for CUT_FOR s with the SMNAC in the loop, then up again."""
    dep = Deployment(hosts, 13, tmp_path, sw1_initially_on=True)
    try:
        dep.start()
        dep.run_until(CUT_AT, 'the cut')
        cut = time.time()
        hosts.cut()
        dep.run_until(CUT_AT + CUT_FOR, 'the end of the cut')
        restored = time.time()
        hosts.restore()
        dep.wait(lambda: any(r['rx'] > restored and abs(r['u']) > 0.05
                             for r in dep.robot_log['truth'][-50:]),
                 time.monotonic() + 15.0, 'the robot to move again after the link came back')
        moving = time.time()
        dep.run_until(moving - dep.t0 + 1.0, 'a second of control after the restore')
    finally:
        dep.stop()
    robot, pc = dep.robot_log, dep.pc_log
    # the robot side, read inside the robot namespace: it ran on its last command until the
    # watchdog, then stopped, and nothing reached it while the link was down
    truth = [r for r in robot['truth'] if cut <= r['rx'] <= restored]
    assert truth and truth[-1]['rx'] > restored - 0.2, 'no ground truth during the cut'
    u_cut = abs(truth[0]['u'])
    assert u_cut > 0.05, 'the robot was not moving when the link went down'
    last_cmd = max(r['rx'] for r in robot['cmd'] if r['rx'] <= restored)
    assert last_cmd < cut + 0.05, 'commands reached the robot while the link was down'
    still = [r for r in truth if abs(r['u']) < STILL[0] and abs(r['w']) < STILL[1]]
    assert still, f'the robot did not stop: |u| {min(abs(r["u"]) for r in truth):.3f} m/s'
    t_still = still[0]['rx'] - cut
    assert all(abs(r['u']) < STILL[0] and abs(r['w']) < STILL[1] for r in truth
               if r['rx'] >= still[0]['rx']), 'the robot moved again while the link was down'
    assert t_still < CMD_TIMEOUT + STOP_MARGIN
    # it kept its last command until the watchdog (a real Pioneer does the same)
    held = [abs(r['u']) for r in truth if r['rx'] - cut < CMD_TIMEOUT - 0.05]
    assert min(held) > 0.5 * u_cut
    slow = next(r['rx'] - cut for r in truth if abs(r['u']) < 0.5 * u_cut)
    sim_diag = [r for r in robot['diag'] if r['name'].endswith('pioneer_sim')
                and cut + CMD_TIMEOUT + 0.1 < r['rx'] < restored]
    assert sim_diag and all(r['level'] == 1 and 'cmd_timeout' in r['msg'] for r in sim_diag)
    assert int(sim_diag[-1]['values']['watchdog_stops']) >= 1
    # the pc side: stale odometry in /diagnostics, zero commands
    stale = {}
    for r in pc['diag']:
        if cut + ODOM_TIMEOUT + 0.1 < r['rx'] < restored and r['level'] == 1:
            stale.setdefault(r['name'], r['msg'])
    assert 'odometry' in stale.get('kinematic_controller', ''), stale
    assert 'odometry' in stale.get('smnac_controller', ''), stale
    zeros = [(r['u'], r['w']) for r in pc['cmd']
             if cut + ODOM_TIMEOUT + 0.1 < r['rx'] < restored]
    assert zeros and set(zeros) == {(0.0, 0.0)}, set(zeros)
    first_zero = next(r['rx'] - cut for r in pc['cmd']
                      if r['rx'] > cut and (r['u'], r['w']) == (0.0, 0.0))
    # the link back: commands reach the robot again and it moves
    back = next(r['rx'] - restored for r in robot['cmd']
                if r['rx'] > restored and (r['u'], r['w']) != (0.0, 0.0))
    fresh_odom = next(r['rx'] - restored for r in pc['odom']
                      if r['rx'] > restored and r['t'] > restored)
    n = check_finite(dep)
    assert not any(rejected(dep).values()), rejected(dep)
    t, err = tracking_error(dep, 0.0, moving - dep.t0 + 1.0)
    e_cut = float(np.interp(cut - dep.t0, t, err))
    print(f'\nlink cut for {CUT_FOR:g} s (ip link set down), SMNAC in the loop:\n'
          f'  robot: last command {1000 * (cut - last_cmd):.0f} ms before the cut; |u| '
          f'{u_cut:.2f} m/s held until the watchdog (cmd_timeout {CMD_TIMEOUT:g} s), half of it '
          f'at {slow:.2f} s, standstill (|u| < {STILL[0]:g} m/s, |omega| < {STILL[1]:g} rad/s) '
          f'{t_still:.2f} s after the cut; pioneer_sim diagnostics: "{sim_diag[-1]["msg"]}"\n'
          f'  pc: zero commands from {first_zero:.2f} s after the cut; diagnostics: '
          f'{"; ".join(f"{k}: {v}" for k, v in sorted(stale.items()))}\n'
          f'  link up: fresh odometry at the pc after {fresh_odom:.2f} s, the first non-zero '
          f'command at the robot after {back:.2f} s, moving (|u| > 0.05 m/s) after '
          f'{moving - restored:.2f} s; tracking error at the cut {1000 * e_cut:.0f} mm, '
          f'1 s after moving again {1000 * err[-1]:.0f} mm; {n} samples checked finite')
    _note_unclean(dep.unclean_exits())
    assert back < 3.0
