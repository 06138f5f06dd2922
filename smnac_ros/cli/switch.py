"""
``smnac switch on|off``: call the Sw1 service of a running smnac_controller.

The same as ``ros2 service call /smnac_controller/sw1 std_srvs/srv/SetBool "{data: true}"``
for machines without the ``ros2`` command. It joins the ROS domain of ``ROS_DOMAIN_ID`` (or
``--domain-id``), waits up to ``--timeout`` seconds for the service, calls it and prints the
controller's answer. Exit status: 0 when the controller accepted, 1 when it refused or no
service answered within the timeout, 2 for a usage error.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from smnac_ros.cli.types import positive
from smnac_ros.core.errors import ConfigError

__all__ = ['add_parser', 'run', 'service_name']


def service_name(namespace: str = '', node: str = 'smnac_controller') -> str:
    """
    Return the fully qualified name of the Sw1 service of ``node`` in ``namespace``.

    Raises
    ------
    ConfigError
        the namespace is not a valid ROS name.

    """
    ns = namespace.strip().strip('/')
    for part in filter(None, ns.split('/')):
        if not (part[0].isalpha() or part[0] == '_') or not all(
                c.isalnum() or c == '_' for c in part):
            raise ConfigError(f'--namespace {namespace!r} is not a valid ROS namespace '
                              '(letters, digits and _ separated by /)')
    return f'/{ns}/{node}/sw1' if ns else f'/{node}/sw1'


def add_parser(subparsers: Any) -> None:
    """Register ``smnac switch`` and its options."""
    p = subparsers.add_parser(
        'switch', help='put the SMNAC in the loop (on) or take it out (off): Sw1',
        description='Call the smnac_controller/sw1 service (std_srvs/SetBool) of a running '
                    'smnac_controller and print its answer.')
    p.add_argument('state', choices=('on', 'off'), help='on: SMNAC in the loop; off: '
                   'kinematic-only control')
    p.add_argument('--namespace', default='', metavar='NS',
                   help='namespace of the robot graph, e.g. /robot1 (default: none)')
    p.add_argument('--node', default='smnac_controller', help='name of the controller node')
    p.add_argument('--timeout', type=positive, default=5.0, metavar='S',
                   help='seconds to wait for the service (default 5)')
    p.add_argument('--domain-id', type=int, default=None, metavar='N',
                   help='ROS domain (default: ROS_DOMAIN_ID, else 0)')
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Call the service; print its answer; return 0 on success."""
    name = service_name(args.namespace, args.node)
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        raise ConfigError(f'--domain-id must be in 0..232, got {args.domain_id}')
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from std_srvs.srv import SetBool

    ctx = Context()
    rclpy.init(context=ctx, domain_id=args.domain_id)
    node = None
    try:
        node = rclpy.create_node('smnac_switch', context=ctx, start_parameter_services=False)
        client = node.create_client(SetBool, name)
        deadline = time.monotonic() + args.timeout
        if not client.wait_for_service(timeout_sec=args.timeout):
            print(f'smnac switch: error: no service {name} within {args.timeout:g} s (is '
                  'smnac_controller running, in this ROS domain and namespace?)',
                  file=sys.stderr)
            return 1
        future = client.call_async(SetBool.Request(data=args.state == 'on'))
        remaining = max(0.1, deadline - time.monotonic())
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        executor.spin_until_future_complete(future, timeout_sec=remaining)
        if not future.done():
            print(f'smnac switch: error: {name} did not answer within {args.timeout:g} s',
                  file=sys.stderr)
            return 1
        response = future.result()
        print(response.message)
        return 0 if response.success else 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
