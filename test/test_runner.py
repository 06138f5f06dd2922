"""
The executor a node spins in (``SMNAC_EXECUTOR``): idle cost, stop on a signal, a bad value.

rclpy 7.1's EventsExecutor, the default, ignores shutdown in its own ``spin()`` and keeps a core
busy while idle; :func:`smnac_ros.nodes.runner.spin` spins it with ``spin_once`` and a timeout
instead. These tests start kinematic_controller as a process under each executor and check
what that promises: next to no CPU while idle, and a clean exit on SIGINT and SIGTERM.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from smnac_ros.graph import graph_env, ros_context
from smnac_ros.nodes.runner import EXECUTORS, make_executor, SPIN_TIMEOUT

pytestmark = pytest.mark.timeout(60)

DOMAIN = 47
#: share of one CPU an idle node may use, per executor (the events executor's own spin()
#: takes 100 %, a busy spin_once loop 35-38 %): the single-threaded executor rebuilds its wait
#: set in Python on every wake-up, 6 % alone here and 9-12 % inside the suite's load
IDLE_CPU = {'events': 0.10, 'single_threaded': 0.20}
#: seconds a node may take to exit after SIGINT or SIGTERM
STOP_S = 3.0


def _cpu_s(pid: int) -> float:
    """Return the CPU seconds (user + system) process ``pid`` has used."""
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _start(executor: str) -> subprocess.Popen:
    env = graph_env(DOMAIN)
    env['SMNAC_EXECUTOR'] = executor
    return subprocess.Popen([sys.executable, '-m', 'smnac_ros.nodes.kinematic_controller'],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)


def _wait_ready(proc: subprocess.Popen, timeout: float = 20.0) -> None:
    """Wait until the node's odom subscription is seen in the domain."""
    with ros_context(DOMAIN) as ctx:
        from rclpy.node import Node

        node = Node('runner_probe', context=ctx, start_parameter_services=False)
        try:
            deadline = time.monotonic() + timeout
            while node.count_subscribers('odom') < 1:
                assert proc.poll() is None, proc.stderr.read()
                assert time.monotonic() < deadline, 'kinematic_controller never subscribed'
                time.sleep(0.05)
        finally:
            node.destroy_node()


@pytest.mark.parametrize('executor', ['events', 'single_threaded'])
@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_a_node_idles_cheaply_and_stops_on_a_signal(executor, signum):
    proc = _start(executor)
    try:
        _wait_ready(proc)
        time.sleep(1.0)  # past start-up work
        # the median of four 1 s windows: a start-up tail on a loaded machine (the suite's
        # other worker) is no idle cost (alone: 6 % single_threaded, 2 % events over 8 s;
        # the 2 s window after 1 s read 10.5 % twice in fresh clones)
        shares = []
        for _ in range(4):
            cpu0, t0 = _cpu_s(proc.pid), time.monotonic()
            time.sleep(1.0)
            shares.append((_cpu_s(proc.pid) - cpu0) / (time.monotonic() - t0))
        share = sorted(shares)[1:3]
        share = 0.5 * (share[0] + share[1])
        assert share < IDLE_CPU[executor], f'{executor}: {share:.0%} of a CPU while idle ' \
            f'({shares})'
        proc.send_signal(signum)
        t_sig = time.monotonic()
        code = proc.wait(timeout=STOP_S + 5.0)
        took = time.monotonic() - t_sig
        assert code == 0, proc.stderr.read()
        assert took < STOP_S, f'{executor}: {took:.2f} s to stop on {signum.name}'
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_an_unknown_executor_is_refused_in_one_line():
    proc = _start('events_fast')
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 2, err
    line = err.strip().splitlines()[-1]
    assert line == ('kinematic_controller: error: SMNAC_EXECUTOR must be one of '
                    f"{', '.join(EXECUTORS)}, got 'events_fast'"), err


def test_the_default_is_the_events_executor(monkeypatch):
    from rclpy.executors import SingleThreadedExecutor

    monkeypatch.delenv('SMNAC_EXECUTOR', raising=False)
    with ros_context(230) as ctx:
        ex = make_executor(ctx)
        try:
            assert type(ex).__name__ == 'EventsExecutor'
        finally:
            ex.shutdown()
        monkeypatch.setenv('SMNAC_EXECUTOR', 'single_threaded')
        ex = make_executor(ctx)
        try:
            assert isinstance(ex, SingleThreadedExecutor)
        finally:
            ex.shutdown()
    assert EXECUTORS[0] == 'events' and 0.0 < SPIN_TIMEOUT <= 0.5
