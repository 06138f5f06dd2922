"""
When a graph is up: every subscription of the graph discovered, then the sim unpaused.

What to wait for comes from the processes started (their ``subscribes``, from the graph's
table, :mod:`smnac_ros.graph.table`, and a recorder's :data:`~smnac_ros.graph.table.
RECORDER_TOPICS`) and from the monitor's own subscriptions, not from counts of other nodes'
subscriptions. Every wait spins the supervisor's executor, checks the process groups (a
process that died is a :class:`~smnac_ros.graph.processes.DemoError` naming it) and
:data:`STOP` (set by a supervisor's SIGINT / SIGTERM handler).
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable, Sequence

from smnac_ros.graph.processes import DemoError, NodeProcess, ProcessGroup

__all__ = ['STOP', 'call_service', 'graph_ready', 'spin_until', 'start_graph', 'subscribed']

#: set by a supervisor's SIGINT / SIGTERM handler; every wait loop checks it and raises
#: KeyboardInterrupt between two callbacks (an exception raised by a signal handler in the
#: middle of rclpy's C++ code would surface as an unrelated RuntimeError)
STOP = threading.Event()


def subscribed(monitor: Any, node_name: str, topics: Sequence[str]) -> bool:
    """Return True once the node ``node_name`` subscribes to every topic of ``topics``."""
    return all(any(info.node_name == node_name
                   for info in monitor.get_subscriptions_info_by_topic(topic))
               for topic in topics)


def graph_ready(monitor: Any, specs: Sequence[NodeProcess]) -> bool:
    """
    Return True once every process of ``specs`` is up and connected, as the monitor sees it.

    Every subscription each process declares (``subscribes``) and the monitor's own are
    discovered, the Sw1 and pause services answer, and the monitor has received the paused
    sim's step 0 and a reference (when it collects them).
    """
    if not subscribed(monitor, monitor.get_name(), monitor.subscribed_topics):
        return False
    if not all(subscribed(monitor, spec.name, spec.subscribes) for spec in specs):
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
    KeyboardInterrupt
        :data:`STOP` was set.

    """
    wait(executor, groups, cond, time.monotonic() + timeout, what)


def wait(executor: Any, groups: Sequence[ProcessGroup], cond: Callable[[], bool],
         deadline: float, what: str) -> None:
    """Spin ``executor`` until ``cond()`` holds, or raise as :func:`spin_until` (a deadline)."""
    while not cond():
        if STOP.is_set():
            raise KeyboardInterrupt
        for g in groups:
            g.check()
        if time.monotonic() > deadline:
            raise DemoError(f'timed out waiting for {what}')
        executor.spin_once(timeout_sec=0.02)


def call_service(executor: Any, groups: Sequence[ProcessGroup], client: Any, data: bool,
                 deadline: float) -> str:
    """Call a std_srvs/SetBool service with ``data``; return the message it answers."""
    from std_srvs.srv import SetBool

    future = client.call_async(SetBool.Request(data=bool(data)))
    wait(executor, groups, future.done, deadline, f'{client.srv_name} to answer')
    return future.result().message


def start_graph(group: ProcessGroup, executor: Any, monitor: Any,
                specs: Sequence[NodeProcess], timeout: float = 60.0, settle: float = 0.3,
                unpause: bool = True) -> None:
    """
    Start the processes (the sim paused), wait until the graph is connected, then unpause.

    Connected: :func:`graph_ready` of ``specs``. ``unpause`` False leaves the sim paused (it
    must have been started with ``start_paused``).

    Raises
    ------
    DemoError
        a process exited, or the graph was not connected within ``timeout`` wall seconds.

    """
    for spec in specs:
        group.start(spec)
    deadline = time.monotonic() + timeout
    wait(executor, [group], lambda: graph_ready(monitor, specs), deadline,
         'the graph to start (see the logs of the nodes)')
    settle_end = time.monotonic() + settle
    wait(executor, [group], lambda: time.monotonic() >= settle_end, deadline, 'settling')
    if unpause:
        call_service(executor, [group], monitor.pause_client, False, deadline)
