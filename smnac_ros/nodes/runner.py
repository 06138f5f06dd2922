"""
Running a node.

The executor choice (``SMNAC_EXECUTOR``), the Jazzy spin-and-shutdown idiom, and a run that
finishes its work on SIGINT or SIGTERM.
"""

from __future__ import annotations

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
    'make_executor',
    'spin',
    'run_node',
    'run_nodes',
    'install_stop_handlers',
    'run_until_stopped',
]


#: seconds an executor waits in one ``spin_once``: how soon an idle node sees a shutdown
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


def spin(executor: Any, context: Any) -> None:
    """
    Spin ``executor`` until ``context`` is shut down (rclpy's signal handler does that).

    ``spin_once`` with a timeout of :data:`SPIN_TIMEOUT`, for every executor alike: an idle
    node wakes that often to look, and costs nothing measurable while it waits.
    """
    while context.ok():
        executor.spin_once(timeout_sec=SPIN_TIMEOUT)


def run_node(name: str, factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """
    Run a node the Jazzy way until Ctrl-C or shutdown; return the process exit code.

    ``factory`` builds the node; an invalid parameter (a :class:`SmnacError` from it) prints
    one line ``NAME: error: ...`` and returns 2. Otherwise spin, and on KeyboardInterrupt or
    ExternalShutdownException destroy the node and shut down, returning 0.
    """
    return run_nodes(name, (factory,), args)


def run_nodes(name: str, factories: Sequence[Callable[[], Node]],
              args: list[str] | None = None) -> int:
    """
    Run several nodes in one process and one executor (composition), as :func:`run_node`.

    The nodes share the process's context (one DDS participant) and are spun by one
    executor; their parameters come from the same ``--ros-args`` (a params file keyed by node
    name gives each its own). If building one fails, the ones already built are destroyed.
    """
    rclpy.init(args=args)
    nodes: list[Node] = []
    try:
        executor = make_executor()
        for factory in factories:
            nodes.append(factory())
    except SmnacError as exc:
        print(f'{name}: error: {exc}', file=sys.stderr)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        return 2
    try:
        for node in nodes:
            executor.add_node(node)
        spin(executor, nodes[0].context)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # a signal can interrupt rclpy inside take_message; after shutdown that is not an error
        if rclpy.ok(context=nodes[0].context):
            raise
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def install_stop_handlers(callback: Callable[[int], None]) -> None:
    """Make SIGINT and SIGTERM call ``callback(signum)`` instead of killing the process."""
    def handler(signum: int, _frame: Any) -> None:
        callback(signum)

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


def run_until_stopped(name: str, factory: Callable[[], Any],
                      run: Callable[[Any, Any], None],
                      args: list[str] | None = None) -> int:
    """
    Run a node that must finish its work on SIGINT or SIGTERM (close a bag, say).

    rclpy's own signal handlers are off: a signal calls the node's ``request_stop(signum)``
    (also when it arrives while the node is being built), and ``run(node, executor)`` (the
    executor :func:`make_executor` chooses; ``run`` spins it with ``spin_once``) returns when
    the node has finished. An invalid parameter (:class:`SmnacError`) prints one line
    ``NAME: error: ...`` and returns 2; a clean stop returns 0.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    stop = {'requested': False}

    def on_signal(signum: int) -> None:
        stop['requested'] = True
        if node is not None:
            node.request_stop(signum)

    install_stop_handlers(on_signal)
    try:
        node = factory()
        if stop['requested']:
            node.request_stop()
        executor = make_executor()
        executor.add_node(node)
        run(node, executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SmnacError as exc:
        print(f'{name}: error: {exc}', file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
