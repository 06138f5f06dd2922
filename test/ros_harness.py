"""A test's own rclpy node in a private context: spinning with deadlines, parameters, services."""

from contextlib import contextmanager
import copy
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient

from smnac_ros.graph import DemoError, spin_until


class TestNode:
    """The node a test drives a node under test with; ``target`` is that node's name."""

    __test__ = False  # not a pytest test class

    def __init__(self, ctx, name, target):
        """Create the node and its executor in ``ctx``, and a parameter client of ``target``."""
        self.node = rclpy.create_node(name, context=ctx)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        self.params = AsyncParameterClient(self.node, target)

    def spin_until(self, cond, timeout=5.0, what='a condition'):
        """Spin until ``cond()`` holds; fail after ``timeout`` seconds naming ``what``."""
        spin_until(self.executor, cond, timeout, what=what)

    def spin_for(self, seconds):
        """Spin for ``seconds`` of wall time."""
        end = time.monotonic() + seconds
        self.spin_until(lambda: time.monotonic() >= end, seconds + 1.0)

    def call(self, client, request, timeout=5.0):
        """Call a service and return its response."""
        future = client.call_async(request)
        self.spin_until(future.done, timeout, client.srv_name)
        return future.result()

    def set_param(self, name, value):
        """Set one parameter of the target; return its SetParametersResult."""
        future = self.params.set_parameters([Parameter(name, value=value)])
        self.spin_until(future.done, 5.0, 'set_parameters')
        return future.result().results[0]

    def get_param(self, name, tries=3, each=3.0):
        """
        Return the value of one parameter of the target.

        Asked again when no answer came within ``each`` seconds (``tries`` times in all): right
        after discovery a service can take a request before its response writer has matched
        the client's reader, and that answer goes nowhere (ros2/rmw_fastrtps#392); a read is
        safe to repeat.
        """
        for attempt in range(1, tries + 1):
            future = self.params.get_parameters([name])
            try:
                self.spin_until(future.done, each, f'get_parameters (try {attempt})')
            except DemoError:
                if attempt == tries:
                    raise
                continue
            return parameter_value_to_python(future.result().values[0])


@contextmanager
def running(harness, group, spec, ready, what, timeout=20.0):
    """
    Start the node ``spec`` in ``group``, spin ``harness`` until ``ready()``, yield it.

    On the way out the node is stopped and the harness's executor and node destroyed, whatever
    happened.
    """
    try:
        group.start(spec)
        harness.spin_until(ready, timeout, what)
        yield harness
    finally:
        group.stop()
        harness.executor.shutdown()
        harness.node.destroy_node()


class Recorder:
    """
    Stand in for a node's publisher in an in-process test: keep what it publishes.

    A copy of each message, as a publisher sends the message as it is at the call: a node may
    refill one message object for every publication.
    """

    def __init__(self):
        self.messages = []

    def publish(self, msg):
        self.messages.append(copy.deepcopy(msg))
