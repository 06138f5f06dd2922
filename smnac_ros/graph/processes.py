"""
The graph's processes: one node as a command line, and a group started, watched, stopped.

A :class:`NodeProcess` is one node started the way ``ros2 run`` would (``python -m
smnac_ros.nodes.MODULE --ros-args --params-file config/NAME.yaml -p ...``); a
:class:`ProcessGroup` starts such processes in their own sessions (a terminal's Ctrl-C reaches
only the supervisor), with a parent-death signal (Linux: a child gets SIGTERM when the
supervisor dies), raises :class:`DemoError` when one exits, and stops them all: SIGINT, then
SIGTERM, then SIGKILL, the ``stop_last`` ones (a recorder) once the others are gone.
:func:`graph_env` is the environment of a graph in a ROS domain of its own, localhost only.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass, field
import os
from pathlib import Path
import signal
import subprocess
import sys
import time
from typing import Any, Callable, Protocol, Sequence

from smnac_ros.core.config import config_dir
from smnac_ros.core.errors import ConfigError, SmnacError

__all__ = [
    'DemoError',
    'DOMAIN_IDS',
    'NodeProcess',
    'ProcessGroup',
    'ProcessSpec',
    'default_domain_id',
    'fast_discovery',
    'graph_env',
    'PROFILE_VARIABLES',
    'param_text',
]

#: the ROS domains a graph may run in: those whose DDS ports stay below Linux's ephemeral
#: port range (ROS 2 documentation, "The ROS_DOMAIN_ID": 0 to 101 inclusive)
DOMAIN_IDS = range(0, 102)


class DemoError(SmnacError):
    """The graph did not start or stopped answering (the message says which process)."""


class ProcessSpec(Protocol):
    """What :meth:`ProcessGroup.start` needs of a process description."""

    name: str
    stop_last: bool
    stop_timeout: float | None

    def argv(self) -> list[str]:
        """Return the command line."""


def param_text(value: Any) -> str:
    """Return a parameter value as ``-p name:=TEXT`` wants it (YAML)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(param_text(v) for v in value) + ']'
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
    #: topics (relative to its namespace) the node subscribes to: the graph is connected once
    #: a supervisor sees every one of them (:func:`smnac_ros.graph.readiness.graph_ready`)
    subscribes: tuple[str, ...] = ()

    def argv(self) -> list[str]:
        """Return the command line (what ``ros2 run smnac_ros NAME --ros-args ...`` runs)."""
        cmd = [sys.executable, '-m', f'smnac_ros.nodes.{self.module}', '--ros-args']
        if self.params_file is not None:
            cmd += ['--params-file', str(self.params_file)]
        for key, value in self.params.items():
            cmd += ['-p', f'{key}:={param_text(value)}']
        return cmd + list(self.ros_args)


def default_domain_id() -> int:
    """Return the demo's default ROS domain: 90..99 from the process id."""
    return 90 + os.getpid() % 10


def graph_env(domain_id: int, base: dict[str, str] | None = None) -> dict[str, str]:
    """
    Return the environment of the graph's processes: its domain, localhost only.

    With Fast DDS (the default RMW) and no profile file of the user's, the processes announce
    themselves every 0.2 s (:func:`fast_discovery`).
    """
    env = fast_discovery(dict(os.environ if base is None else base))
    env['ROS_DOMAIN_ID'] = str(int(domain_id))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_STATIC_PEERS', None)
    env['PYTHONUNBUFFERED'] = '1'
    return env


#: Fast DDS's variables naming an XML profile file (the older name first)
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def fast_discovery(env: dict[str, str]) -> dict[str, str]:
    """
    Return ``env`` with Fast DDS pointed at ``config/fastdds_discovery.xml``.

    The profile makes a participant announce itself every 0.2 s instead of 3 s, so that
    processes that missed each other's first announcements connect within 0.2 s: a graph
    connected in 1.5 s or 4.5 s at random before. Nothing changes when another RMW is chosen
    (``RMW_IMPLEMENTATION``), when the user names a profile file, or when the file is not
    installed.
    """
    if env.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp') not in ('', 'rmw_fastrtps_cpp'):
        return env
    if any(env.get(name) for name in PROFILE_VARIABLES):
        return env
    try:
        profile = config_dir() / 'fastdds_discovery.xml'
    except ConfigError:
        return env
    if profile.is_file():
        env = dict(env)
        env[PROFILE_VARIABLES[0]] = str(profile)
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


def _autogroup_nice() -> int:
    """
    Return the nice value of this process's autogroup (0 where the kernel has none).

    Under autogroup scheduling (``/proc/sys/kernel/sched_autogroup_enabled``) a session's
    processes share the CPU as one group, weighted by this value, not by each one's own nice.
    """
    try:
        text = Path('/proc/self/autogroup').read_text()
        return int(text.rsplit('nice', 1)[1])
    except (OSError, IndexError, ValueError):
        return 0


def _pre_exec(death: Callable[[], None] | None, nice: int) -> Callable[[], None] | None:
    """
    Return the child's hook after its new session: ``death``, then the parent's priority.

    A new session is a new autogroup, at nice 0 whatever its parent ran at: a ``nice smnac
    demo`` (or a test worker that yields the CPU) would start its nodes at full priority.
    """
    if nice <= 0:
        return death

    def hook() -> None:
        if death is not None:
            death()
        try:
            Path('/proc/self/autogroup').write_text(f'{nice}\n')
        except OSError:  # no autogroup scheduling: the inherited nice value does it
            pass

    return hook


class ProcessGroup:
    """Node processes started, watched and stopped together (a context manager)."""

    def __init__(self, env: dict[str, str], log_dir: Path | None = None) -> None:
        """Run children with ``env``; their output goes to ``log_dir/NAME.log`` (or nowhere)."""
        self.env = env
        self.log_dir = log_dir
        self.procs: list[tuple[ProcessSpec, subprocess.Popen]] = []
        self._logs: dict[str, Path] = {}
        self._hook = _pre_exec(_parent_death_signal(), _autogroup_nice())

    def start(self, spec: ProcessSpec) -> subprocess.Popen:
        """
        Start one node at this process's CPU priority.

        In its own session, so that a terminal's Ctrl-C reaches only this process; at the
        autogroup nice of this one (:func:`_pre_exec`).
        """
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
