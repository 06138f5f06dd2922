"""
Two hosts on one machine for the distributed tests: network namespaces joined by a link.

Not part of the package: a helper of ``test/test_distributed.py``. Everything it creates lives
in network namespaces it made itself (``smnac-robot-PID-N``, ``smnac-pc-PID-N``); the host's
own interfaces, addresses and routes are never touched, and :meth:`TwoHosts.close` deletes the
namespaces (and kills whatever still runs in them) also after a failure.

- :class:`TwoHosts`: the namespaces "robot" and "pc", a veth pair between them (10.213.X.1/30
  on the robot end, .2 on the pc end, loopback up in both). :meth:`TwoHosts.impair` gives the
  link delay, jitter and loss with ``tc netem`` on both ends when the kernel has it, otherwise
  it replaces the veth pair by the userspace :func:`wire` (two TUN devices, same addresses,
  the same netem-style impairment in both directions). :meth:`TwoHosts.cut` and
  :meth:`TwoHosts.restore` take the link down and up.
- ``python test/netns.py probe ...``: a ROS node run inside one namespace that writes what it
  receives (ground truth, odometry, commands, references, diagnostics, SMNAC state, Sw1 state)
  as JSON lines to a file, each with its wall-clock receive time ``rx``; :class:`ProbeLog`
  reads such a file incrementally.
- ``python test/netns.py wire A B ...``: the userspace link (run by :meth:`TwoHosts.impair`).
"""

from __future__ import annotations

import argparse
import ctypes
import fcntl
import heapq
import itertools
import json
import math
import os
from pathlib import Path
import random
import re
import select
import signal
import struct
import subprocess
import sys
import time
from typing import Any, Sequence

__all__ = ['NetnsError', 'netns_problem', 'TwoHosts', 'ProbeLog', 'main']

#: where ``ip netns add`` puts its namespaces
NETNS_DIR = Path('/var/run/netns')
#: the namespaces this helper creates: smnac-robot-<pid>-<n>, smnac-pc-<pid>-<n>
NAME_RE = re.compile(r'^smnac-(robot|pc)-(\d+)-(\d+)$')
_SEQ = itertools.count()


class NetnsError(RuntimeError):
    """An ``ip`` / ``tc`` command failed (the message has its stderr)."""


def ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    """Run ``ip ARGS`` (or ``tc`` when the first argument is 'tc'); NetnsError on failure."""
    argv = list(args) if args[0] == 'tc' else ['ip', *args]
    res = subprocess.run(argv, capture_output=True, text=True, timeout=10)
    if check and res.returncode != 0:
        raise NetnsError(f'{" ".join(argv)}: {res.stderr.strip() or res.returncode}')
    return res


def netns_problem() -> tuple[str, bool] | None:
    """
    Return why network namespaces cannot be used here, or None when they can.

    The answer is ``(reason, kernel_forbids)``: ``kernel_forbids`` is True when the kernel or
    the container refused the namespace itself (nothing an installation could fix).
    """
    if os.geteuid() != 0:
        return 'network namespaces need root (run the tests as root, as CI does)', False
    try:
        ver = subprocess.run(['ip', '-V'], capture_output=True, text=True, timeout=10)
    except FileNotFoundError:
        return ('the ip command (iproute2) is not installed: apt-get install -y iproute2',
                False)
    if ver.returncode != 0:
        return f'ip -V failed: {ver.stderr.strip()}', False
    name = f'smnac-check-{os.getpid()}'
    res = ip('netns', 'add', name, check=False)
    if res.returncode != 0:
        msg = res.stderr.strip()
        forbidden = any(s in msg for s in ('Operation not permitted', 'Permission denied',
                                           'Invalid argument', 'not supported'))
        return f'ip netns add failed: {msg}', forbidden
    try:
        link = ip('-n', name, 'link', 'add', 'chk0', 'type', 'veth', 'peer', 'name', 'chk1',
                  check=False)
        if link.returncode != 0:
            msg = link.stderr.strip()
            return f'cannot create a veth pair in a namespace: {msg}', 'not supported' in msg
    finally:
        ip('netns', 'del', name, check=False)
    return None


def remove_stale_namespaces() -> list[str]:
    """Delete namespaces of this helper left by a test process that no longer exists."""
    removed = []
    if not NETNS_DIR.is_dir():
        return removed
    for entry in NETNS_DIR.iterdir():
        m = NAME_RE.match(entry.name)
        if m and not Path(f'/proc/{m.group(2)}').exists():
            _kill_namespace_processes(entry.name)
            if ip('netns', 'del', entry.name, check=False).returncode == 0:
                removed.append(entry.name)
    return removed


def _kill_namespace_processes(name: str) -> None:
    """SIGKILL the processes still running in namespace ``name`` (all started by a test)."""
    res = ip('netns', 'pids', name, check=False)
    for pid in res.stdout.split():
        try:
            os.kill(int(pid), signal.SIGKILL)
        except (ProcessLookupError, ValueError):
            pass


class TwoHosts:
    """Namespaces ``robot`` and ``pc`` joined by a veth pair; a context manager."""

    ROBOT_DEV = 'veth-robot'
    PC_DEV = 'veth-pc'
    WIRE_DEV = 'wire0'

    def __init__(self) -> None:
        """Choose unique names and a /30 of 10.213.0.0/16 (nothing is created yet)."""
        seq = next(_SEQ)
        pid = os.getpid()
        self.robot = f'smnac-robot-{pid}-{seq}'
        self.pc = f'smnac-pc-{pid}-{seq}'
        block = (pid * 7 + seq) % 64
        self.robot_addr = f'10.213.{block}.1'
        self.pc_addr = f'10.213.{block}.2'
        self.link = 'veth'
        self._wire: subprocess.Popen | None = None
        self.wire_stats: dict[str, Any] | None = None
        self._created: list[str] = []

    def __enter__(self) -> TwoHosts:
        """Create the namespaces and the link; everything is undone on failure."""
        try:
            self.create()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: Any) -> None:
        """Delete everything."""
        self.close()

    def create(self) -> None:
        """Create both namespaces, the veth pair (made inside them), addresses, lo up."""
        for ns in (self.robot, self.pc):
            ip('netns', 'add', ns)
            self._created.append(ns)
            ip('-n', ns, 'link', 'set', 'lo', 'up')
        # created inside the robot namespace with its peer moved straight into the pc one:
        # neither end ever exists in the host's namespace
        ip('-n', self.robot, 'link', 'add', self.ROBOT_DEV, 'type', 'veth', 'peer', 'name',
           self.PC_DEV, 'netns', self.pc)
        self._address(self.ROBOT_DEV, self.PC_DEV)

    def _address(self, robot_dev: str, pc_dev: str, timeout: float = 5.0) -> None:
        ends = ((self.robot, robot_dev, self.robot_addr), (self.pc, pc_dev, self.pc_addr))
        for ns, dev, addr in ends:
            ip('-n', ns, 'addr', 'add', f'{addr}/30', 'dev', dev)
            ip('-n', ns, 'link', 'set', dev, 'up')
        # Fast DDS uses the interfaces that are running when a participant starts: a node
        # started before the carrier is up would never use this link
        deadline = time.monotonic() + timeout
        for ns, dev, _ in ends:
            self.wait_running(ns, dev, deadline)

    @staticmethod
    def wait_running(ns: str, dev: str, deadline: float) -> None:
        """Wait until ``dev`` in ``ns`` is up with a carrier; NetnsError at ``deadline``."""
        while True:
            flags = ip('-n', ns, '-o', 'link', 'show', 'dev', dev).stdout
            if 'LOWER_UP' in flags and 'NO-CARRIER' not in flags:
                return
            if time.monotonic() > deadline:
                raise NetnsError(f'{dev} in {ns} did not come up: {flags.strip()}')
            time.sleep(0.01)

    def peer_address(self, ns: str) -> str:
        """Return the address of the other end, as seen from namespace ``ns``."""
        return self.pc_addr if ns == self.robot else self.robot_addr

    def prefix(self, ns: str) -> list[str]:
        """Return the argv prefix that runs a command inside namespace ``ns``."""
        return ['ip', 'netns', 'exec', ns]

    # -- the link ----------------------------------------------------------------------------

    def cut(self) -> None:
        """Take the link down (the robot end; the pc end loses its carrier)."""
        if not self.link.startswith('veth'):
            raise NetnsError('cut() works on the veth link only')
        ip('-n', self.robot, 'link', 'set', self.ROBOT_DEV, 'down')

    def restore(self) -> None:
        """Bring the link up again (the kernel restores the connected routes)."""
        ip('-n', self.robot, 'link', 'set', self.ROBOT_DEV, 'up')

    def impair(self, delay_ms: float, jitter_ms: float, loss_pct: float,
               seed: int = 1) -> str:
        """
        Delay and drop the traffic in both directions, as netem would; return what did it.

        First ``tc qdisc add dev <veth> root netem delay D J loss L%`` on both ends. A kernel
        without sch_netem ("Specified qdisc kind is unknown") gets the userspace wire instead:
        the veth pair is deleted, a TUN device with the same address appears in each
        namespace, and :func:`wire` forwards between them with a uniform delay in
        ``[D - J, D + J]`` and an independent loss of L % per packet (netem's defaults).
        """
        netem = ['netem', 'delay', f'{delay_ms:g}ms', f'{jitter_ms:g}ms',
                 'loss', f'{loss_pct:g}%']
        res = ip('tc', '-n', self.robot, 'qdisc', 'add', 'dev', self.ROBOT_DEV, 'root',
                 *netem, check=False)
        if res.returncode == 0:
            ip('tc', '-n', self.pc, 'qdisc', 'add', 'dev', self.PC_DEV, 'root', *netem)
            self.link = 'veth+netem'
            return f'tc netem {" ".join(netem[1:])} on both veth ends'
        if 'unknown' not in res.stderr:
            raise NetnsError(f'tc netem failed: {res.stderr.strip()}')
        ip('-n', self.robot, 'link', 'del', self.ROBOT_DEV)
        argv = [sys.executable, str(Path(__file__).resolve()), 'wire', self.robot, self.pc,
                '--dev', self.WIRE_DEV, '--delay', str(delay_ms / 1000.0),
                '--jitter', str(jitter_ms / 1000.0), '--loss', str(loss_pct / 100.0),
                '--seed', str(seed)]
        self._wire = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      stdin=subprocess.DEVNULL, text=True,
                                      start_new_session=True, preexec_fn=_die_with_parent)
        ready, _, _ = select.select([self._wire.stdout], [], [], 10.0)
        line = self._wire.stdout.readline() if ready else ''
        if line.strip() != 'ready':
            self._stop_wire()
            raise NetnsError(f'the userspace wire did not start: {line!r} '
                             f'{(self.wire_stats or {}).get("stderr", "")}')
        self._address(self.WIRE_DEV, self.WIRE_DEV)
        self.link = 'wire'
        return (f'userspace wire (this kernel has no sch_netem): delay {delay_ms:g} ms '
                f'+- {jitter_ms:g} ms uniform, loss {loss_pct:g} % per packet, each way')

    def stop_wire(self) -> dict[str, Any] | None:
        """Stop the userspace wire (if any); return its counts (None without a wire)."""
        self._stop_wire()
        return self.wire_stats

    def _stop_wire(self) -> None:
        proc, self._wire = self._wire, None
        if proc is None:
            return
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            out, err = proc.communicate(timeout=3.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
        stats: dict[str, Any] = {'stderr': err.strip()[-500:]}
        for line in out.splitlines():
            if line.startswith('{'):
                stats.update(json.loads(line))
        self.wire_stats = stats

    def close(self) -> None:
        """Stop the wire, kill what still runs in the namespaces, delete them."""
        try:
            self._stop_wire()
        finally:
            for ns in self._created:
                _kill_namespace_processes(ns)
            for ns in self._created:
                ip('netns', 'del', ns, check=False)
            self._created = []


# -- the userspace wire ----------------------------------------------------------------------


def _die_with_parent() -> None:
    """Pre-exec hook: the child gets SIGTERM when the test process dies (PR_SET_PDEATHSIG)."""
    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)


_CLONE_NEWNET = 0x40000000
_TUNSETIFF = 0x400454CA
_IFF_TUN = 0x0001
_IFF_NO_PI = 0x1000


def _setns(name: str) -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    fd = os.open(NETNS_DIR / name, os.O_RDONLY)
    try:
        if libc.setns(fd, _CLONE_NEWNET) != 0:
            err = ctypes.get_errno()
            raise OSError(err, f'setns {name}: {os.strerror(err)}')
    finally:
        os.close(fd)


def _tun(dev: str) -> int:
    fd = os.open('/dev/net/tun', os.O_RDWR)
    fcntl.ioctl(fd, _TUNSETIFF, struct.pack('16sH', dev.encode(), _IFF_TUN | _IFF_NO_PI))
    return fd


def wire(a: str, b: str, dev: str, delay: float, jitter: float, loss: float,
         seed: int) -> int:
    """
    Forward IP packets between a TUN device in namespace ``a`` and one in ``b``, impaired.

    Each packet is dropped with probability ``loss``, else delivered after a delay drawn
    uniformly from ``[delay - jitter, delay + jitter]`` (so packets may be reordered, as with
    netem). The devices exist only while this runs. Prints ``ready``, and at SIGTERM / SIGINT
    one JSON line of counts and the measured delays.
    """
    _setns(a)
    fa = _tun(dev)
    _setns(b)
    fb = _tun(dev)
    stop = []
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.append(1))
    print('ready', flush=True)
    other = {fa: fb, fb: fa}
    names = {fa: 'robot_to_pc', fb: 'pc_to_robot'}
    stats = {k: {'packets': 0, 'dropped': 0, 'delivered': 0, 'delay_sum': 0.0,
                 'delay_max': 0.0} for k in names.values()}
    rng = random.Random(seed)
    queue: list[tuple[float, int, int, float, bytes]] = []
    count = itertools.count()
    while not stop:
        now = time.monotonic()
        while queue and queue[0][0] <= now:
            _, _, src, t_in, pkt = heapq.heappop(queue)
            try:
                os.write(other[src], pkt)
            except OSError:  # the device is down: the packet is lost
                continue
            s = stats[names[src]]
            d = time.monotonic() - t_in
            s['delivered'] += 1
            s['delay_sum'] += d
            s['delay_max'] = max(s['delay_max'], d)
        timeout = min(1.0, max(0.0, queue[0][0] - now)) if queue else 1.0
        try:
            ready, _, _ = select.select([fa, fb], [], [], timeout)
        except InterruptedError:
            continue
        for fd in ready:
            try:
                pkt = os.read(fd, 65536)
            except OSError:
                continue
            s = stats[names[fd]]
            s['packets'] += 1
            if rng.random() < loss:
                s['dropped'] += 1
                continue
            t_in = time.monotonic()
            d = max(0.0, delay + rng.uniform(-jitter, jitter))
            heapq.heappush(queue, (t_in + d, next(count), fd, t_in, pkt))
    for s in stats.values():
        n = s.pop('delivered')
        s['delivered'] = n
        s['mean_delay_ms'] = round(1000.0 * s.pop('delay_sum') / n, 2) if n else None
        s['max_delay_ms'] = round(1000.0 * s.pop('delay_max'), 2)
    print(json.dumps(stats), flush=True)
    return 0


# -- the probe -------------------------------------------------------------------------------

#: what a probe can subscribe to
PROBE_TOPICS = ('truth', 'odom', 'cmd', 'ref', 'diag', 'state', 'sw1')


def probe(out: str, namespace: str, topics: Sequence[str], name: str) -> int:
    """Run a node that writes every message of ``topics`` to ``out`` as a JSON line."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from smnac_ros.core.errors import SampleError
    from smnac_ros.core.messages import trajectory_to_reference
    from smnac_ros.nodes.convert import quaternion_to_yaw, time_to_ns
    from smnac_ros.nodes.qos import LATCHED_QOS
    from std_msgs.msg import Bool, Float64MultiArray
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    # SIGINT / SIGTERM set a flag checked between callbacks: rclpy's own SIGINT handling can
    # raise inside a take and end the process with a RuntimeError traceback
    stop: list[int] = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _frame: stop.append(signum))
    ctx = Context()
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(name, namespace=namespace or '/', context=ctx,
                             start_parameter_services=False)
    deep = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
    stream = open(out, 'w', buffering=1)

    def emit(row: dict[str, Any]) -> None:
        row['rx'] = time.time()
        stream.write(json.dumps(row) + '\n')

    def on_odom(kind: str) -> Any:
        def cb(msg: Any) -> None:
            p, v = msg.pose.pose, msg.twist.twist
            emit({'k': kind, 't': time_to_ns(msg.header.stamp) / 1e9, 'x': p.position.x,
                  'y': p.position.y, 'yaw': quaternion_to_yaw(p.orientation),
                  'u': v.linear.x, 'w': v.angular.z})
        return cb

    def on_ref(msg: Any) -> None:
        try:
            r = trajectory_to_reference(msg)
        except SampleError as exc:
            emit({'k': 'bad_ref', 'error': str(exc)})
            return
        emit({'k': 'ref', 't': r.t.tolist(), 'p': r.p.tolist(), 'v': r.v.tolist(),
              'a': r.a.tolist()})

    def on_diag(msg: Any) -> None:
        for s in msg.status:
            level = s.level[0] if isinstance(s.level, (bytes, bytearray)) else int(s.level)
            emit({'k': 'diag', 'name': s.name, 'level': level, 'msg': s.message,
                  'values': {kv.key: kv.value for kv in s.values}})

    fields: list[str] = []

    def on_state(msg: Any) -> None:
        if not fields and msg.layout.dim:
            fields.extend(msg.layout.dim[0].label.split(','))
            emit({'k': 'fields', 'names': fields})
        emit({'k': 'state', 'v': list(msg.data)})

    sub = node.create_subscription
    if 'truth' in topics:
        sub(Odometry, 'pioneer_sim/ground_truth', on_odom('truth'), deep)
    if 'odom' in topics:
        sub(Odometry, 'odom', on_odom('odom'), deep)
    if 'cmd' in topics:
        sub(Twist, 'cmd_vel', lambda m: emit({'k': 'cmd', 'u': m.linear.x,
                                              'w': m.angular.z}), deep)
    if 'ref' in topics:
        sub(MultiDOFJointTrajectory, 'reference_trajectory', on_ref, deep)
    if 'diag' in topics:
        sub(DiagnosticArray, '/diagnostics', on_diag, deep)
    if 'state' in topics:
        sub(Float64MultiArray, 'smnac_controller/state', on_state, deep)
    if 'sw1' in topics:
        sub(Bool, 'smnac_controller/sw1_state', lambda m: emit({'k': 'sw1', 'on': m.data}),
            LATCHED_QOS)
    emit({'k': 'ready', 'node': node.get_fully_qualified_name()})
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    try:
        while not stop:  # checked between callbacks (see the signal handlers above)
            executor.spin_once(timeout_sec=0.1)
    finally:
        stream.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return 0


class ProbeLog:
    """The JSON lines a probe wrote, read incrementally; rows by kind in ``rows``."""

    def __init__(self, path: Path) -> None:
        """Read ``path`` (it may not exist yet)."""
        self.path = Path(path)
        self._offset = 0
        self._partial = b''
        self.rows: dict[str, list[dict[str, Any]]] = {}

    def update(self) -> ProbeLog:
        """Read the lines written since the last call; return self."""
        try:
            with self.path.open('rb') as f:
                f.seek(self._offset)
                data = f.read()
        except FileNotFoundError:
            return self
        self._offset += len(data)
        lines = (self._partial + data).split(b'\n')
        self._partial = lines.pop()
        for line in lines:
            if line.strip():
                row = json.loads(line)
                self.rows.setdefault(row['k'], []).append(row)
        return self

    def __getitem__(self, kind: str) -> list[dict[str, Any]]:
        """Return the rows of one kind (empty list when none came)."""
        return self.rows.get(kind, [])


def all_finite(values: Sequence[float]) -> bool:
    """Return True when every value is a finite number."""
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)


# -- command line ----------------------------------------------------------------------------


def main(argv: Sequence[str] | None = None) -> int:
    """``probe`` or ``wire`` (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    sp = p.add_subparsers(dest='cmd', required=True)
    pr = sp.add_parser('probe', help='record topics as JSON lines')
    pr.add_argument('--out', required=True)
    pr.add_argument('--namespace', default='')
    pr.add_argument('--name', default='probe')
    pr.add_argument('--topics', default=','.join(PROBE_TOPICS))
    w = sp.add_parser('wire', help='impaired link between two namespaces')
    w.add_argument('a')
    w.add_argument('b')
    w.add_argument('--dev', default=TwoHosts.WIRE_DEV)
    w.add_argument('--delay', type=float, default=0.0)
    w.add_argument('--jitter', type=float, default=0.0)
    w.add_argument('--loss', type=float, default=0.0)
    w.add_argument('--seed', type=int, default=1)
    args = p.parse_args(argv)
    if args.cmd == 'probe':
        return probe(args.out, args.namespace, args.topics.split(','), args.name)
    return wire(args.a, args.b, args.dev, args.delay, args.jitter, args.loss, args.seed)


if __name__ == '__main__':
    sys.exit(main())
