"""
Running a node.

The executor choice (``SMNAC_EXECUTOR``), the spin loop, and the one way every node of the
package stops on SIGINT or SIGTERM.

**How a node stops.** rclpy's own signal handlers are never installed
(``SignalHandlerOptions.NO``). rclpy 7.1's handler shuts the context down from a thread of its
own (``rclpy::shutdown_contexts`` in its deferred signal thread) and chains Python's SIGINT
handler, which raises KeyboardInterrupt wherever the main thread is: a timer or subscription
callback that was running at that moment then failed inside ``publish`` (``publisher's
context is invalid``, or a bare KeyboardInterrupt), and the executor logged ``[FATAL] ...
Exception in 'timers' callback:``; no check before ``publish`` can close that window, since
the other thread may shut down between the check and the call. Here the handler
(:class:`StopRequest`, a Python handler, so it runs in the main thread between two bytecodes)
only records the signal; the spin loop sees it after the callback in progress has returned
(within :data:`SPIN_TIMEOUT` when idle), and the main thread then tears down in order
(:func:`close`): no more callbacks (the executor shut down, a MultiThreadedExecutor's workers
joined), the nodes destroyed (their timers, subscriptions and publishers with them), and only
then the context. So no callback can run, let alone publish, after the context is gone, and
a stop by either signal exits 0 with no FATAL or ERROR line (``test/test_clean_stop.py``).
Repeated signals (a launch's SIGINT followed by the terminal's) change nothing; SIGKILL is the
way out of a node that hangs.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
import os
import signal
import sys
from typing import Any, Callable, Sequence

import rclpy
from rclpy.executors import (
    ExternalShutdownException,
    MultiThreadedExecutor,
    SingleThreadedExecutor,
)
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from smnac_ros.core.errors import ConfigError, SmnacError

__all__ = [
    'EXECUTORS',
    'SPIN_TIMEOUT',
    'StopRequest',
    'close',
    'make_executor',
    'spin',
    'run_node',
    'run_nodes',
    'install_stop_handlers',
    'run_until_stopped',
]


#: seconds an executor waits in one ``spin_once``: how soon an idle node sees a shutdown or a
#: stop request
SPIN_TIMEOUT = 0.1

#: values of the environment variable ``SMNAC_EXECUTOR``: the rclpy executor the nodes spin in
EXECUTORS = ('events', 'single_threaded', 'multi_threaded')


def make_executor(context: Any = None) -> Any:
    """
    Return the executor a node spins in: ``SMNAC_EXECUTOR`` names it (default events).

    ``events`` is rclpy's EventsExecutor (``rclpy.experimental``, in C++: no wait set rebuilt
    per callback), ``single_threaded`` its SingleThreadedExecutor, ``multi_threaded`` its
    MultiThreadedExecutor (callbacks of the node's default mutually exclusive group still run
    one at a time). Events is the default by the numbers of ``smnac bench compute``: less CPU
    per message and a lower latency at 1 kHz than the single-threaded executor, which lost
    about twice as many odometry samples there (bench/results/compute.md). Spin it with
    :func:`spin`, never with its own ``spin()``: in rclpy 7.1 that ignores shutdown, so
    SIGINT and SIGTERM do not stop the node, and it keeps a core busy while idle.
    """
    choice = os.environ.get('SMNAC_EXECUTOR', '') or 'events'
    if choice not in EXECUTORS:
        raise ConfigError(f'SMNAC_EXECUTOR must be one of {", ".join(EXECUTORS)}, got '
                          f'{choice!r}')
    if choice == 'multi_threaded':
        return MultiThreadedExecutor(context=context)
    if choice == 'single_threaded':
        return SingleThreadedExecutor(context=context)
    from rclpy.experimental import EventsExecutor

    return EventsExecutor(context=context)


def spin(executor: Any, context: Any, stopped: Callable[[], bool] | None = None) -> None:
    """
    Spin ``executor`` until ``context`` is shut down or ``stopped()`` returns True.

    ``spin_once`` with a timeout of :data:`SPIN_TIMEOUT`, for every executor alike: an idle
    node wakes that often to look, and costs nothing measurable while it waits. A callback in
    progress always completes first: ``stopped`` is read between two ``spin_once``.
    """
    while context.ok() and not (stopped is not None and stopped()):
        executor.spin_once(timeout_sec=SPIN_TIMEOUT)


class StopRequest:
    """
    The SIGINT or SIGTERM a process was sent, recorded by its Python signal handler.

    Calling the object is the handler: it records the first signal (and calls ``on_stop``
    with it, if given) and returns, raising nothing, so the callback the signal interrupted
    completes as if no signal had come. Later signals are ignored.
    """

    def __init__(self, on_stop: Callable[[int], None] | None = None) -> None:
        """Create the request, not yet made; ``on_stop(signum)`` is told of the first signal."""
        self.signum: int | None = None
        self._on_stop = on_stop

    @property
    def requested(self) -> bool:
        """Return True once a signal came."""
        return self.signum is not None

    def __call__(self, signum: int, _frame: Any = None) -> None:
        """Record ``signum`` (the first one only) and tell ``on_stop``."""
        if self.signum is not None:
            return
        self.signum = signum
        if self._on_stop is not None:
            self._on_stop(signum)


def install_stop_handlers(callback: Callable[[int], None]) -> None:
    """Make SIGINT and SIGTERM call ``callback(signum)`` instead of stopping the process."""
    def handler(signum: int, _frame: Any) -> None:
        callback(signum)

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


def close(executor: Any, nodes: Sequence[Node]) -> None:
    """
    Tear down in the order that leaves no callback running without its context.

    The executor first: no callback starts after it (a MultiThreadedExecutor's worker threads
    are joined, since rclpy 7.1's ``Executor.shutdown`` does not wait for the callbacks it
    handed them); then the nodes, with their timers, subscriptions and publishers; then the
    context (``rclpy.try_shutdown``). ``executor`` may be None (it was never made).
    """
    try:
        if executor is not None:
            pool = getattr(executor, '_executor', None)
            if isinstance(pool, ThreadPoolExecutor):
                pool.shutdown(wait=True)
            executor.shutdown()
    finally:
        try:
            for node in nodes:
                node.destroy_node()
        finally:
            rclpy.try_shutdown()


def run_node(name: str, factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """
    Run a node until SIGINT, SIGTERM or shutdown; return the process exit code.

    ``factory`` builds the node; an invalid parameter (a :class:`SmnacError` from it) prints
    one line ``NAME: error: ...`` and returns 2. Otherwise spin until a signal (see the module
    docstring) or an external shutdown, tear down with :func:`close` and return 0.
    """
    return run_nodes(name, (factory,), args)


def run_nodes(name: str, factories: Sequence[Callable[[], Node]],
              args: list[str] | None = None) -> int:
    """
    Run several nodes in one process and one executor (composition), as :func:`run_node`.

    The nodes share the process's context (one DDS participant) and are spun by one
    executor; their parameters come from the same ``--ros-args`` (a params file keyed by node
    name gives each its own). If building one fails, the ones already built are destroyed. A
    signal while they are being built stops the process once they are.
    """
    stop = StopRequest()
    install_stop_handlers(stop)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    nodes: list[Node] = []
    executor = None
    try:
        executor = make_executor()
        for factory in factories:
            nodes.append(factory())
    except SmnacError as exc:
        print(f'{name}: error: {exc}', file=sys.stderr)
        close(executor, nodes)
        return 2
    except BaseException:
        close(executor, nodes)
        raise
    try:
        for node in nodes:
            executor.add_node(node)
        spin(executor, nodes[0].context, lambda: stop.requested)
    except ExternalShutdownException:
        pass  # the context was shut down by someone else (rclpy.shutdown in the process)
    finally:
        close(executor, nodes)
    return 0


def run_until_stopped(name: str, factory: Callable[[], Any],
                      run: Callable[[Any, Any], None],
                      args: list[str] | None = None) -> int:
    """
    Run a node that must finish its work on SIGINT or SIGTERM (close a bag, say).

    As :func:`run_nodes`, a signal is only recorded (:class:`StopRequest`): it calls the
    node's ``request_stop(signum)`` (also when it arrives while the node is being built),
    and ``run(node, executor)`` (the executor :func:`make_executor` chooses; ``run`` spins it
    with ``spin_once``) returns when the node has finished; then :func:`close`. An invalid
    parameter (:class:`SmnacError`) prints one line ``NAME: error: ...`` and returns 2; a
    clean stop returns 0.
    """
    node = None
    executor = None
    code = 0

    def on_signal(signum: int) -> None:
        if node is not None:
            node.request_stop(signum)

    stop = StopRequest(on_signal)
    install_stop_handlers(stop)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = factory()
        if stop.requested:
            node.request_stop(stop.signum)
        executor = make_executor()
        executor.add_node(node)
        run(node, executor)
    except ExternalShutdownException:
        pass
    except SmnacError as exc:
        print(f'{name}: error: {exc}', file=sys.stderr)
        code = 2
    finally:
        close(executor, [node] if node is not None else [])
    return code
