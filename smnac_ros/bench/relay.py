r"""
A bare rclpy relay: the yardstick of ``smnac bench compute``.

It subscribes one topic and republishes each message on another as soon as it arrives,
keeping the header (stamp and frame): nothing else, no timers, no checks, no parameters of
its own. It has the project nodes' QoS (:func:`relay_qos`: the controllers' subscription
profile, ``CONTROL_QOS`` of :mod:`smnac_ros.nodes.qos`; their
publisher profile ``DATA_QOS``) and spins the plain rclpy way (``rclpy.spin``: a
SingleThreadedExecutor, whatever executor the project's nodes choose), so that it stays the
same yardstick while the nodes change. ``--executor events`` spins it in rclpy's
EventsExecutor instead, as the project's nodes spin by default: a second yardstick, the
least that rclpy itself costs per message. A chain of two of them has the hops of the
controllers' chain, ``odom`` -> ``velocity_reference`` -> ``cmd_vel``, and the same message
types (nav_msgs/Odometry in; geometry_msgs/TwistStamped out of both hops)::

    python -m smnac_ros.bench.relay --input odom --output velocity_reference \
        --input-type odometry
    python -m smnac_ros.bench.relay --input velocity_reference --output cmd_vel \
        --input-type twist_stamped

ROS arguments follow ``--ros-args`` as for any node. :func:`relay_process` returns a process
description (:class:`RelayProcess`) for :meth:`smnac_ros.graph.ProcessGroup.start`.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import sys
from typing import Any

__all__ = ['INPUT_TYPES', 'RELAY_EXECUTORS', 'RelayProcess', 'relay_process', 'relay_qos',
           'make_relay', 'main']

#: what ``--input-type`` accepts; the output is geometry_msgs/TwistStamped either way
INPUT_TYPES = ('odometry', 'twist_stamped')
#: what ``--executor`` accepts: ``spin`` is ``rclpy.spin`` (the yardstick), ``events`` rclpy's
#: EventsExecutor spun as the project's nodes spin it (:func:`smnac_ros.nodes.runner.spin`)
RELAY_EXECUTORS = ('spin', 'events')


def relay_qos() -> tuple[Any, Any]:
    """Return the (subscription, publisher) QoS profiles: the project controllers'."""
    from smnac_ros.nodes.qos import CONTROL_QOS, DATA_QOS

    return CONTROL_QOS, DATA_QOS


def make_relay(input_topic: str, output_topic: str, input_type: str,
               name: str = 'relay', **kwargs: Any) -> Any:
    """Return the relay node (an rclpy Node; ``kwargs`` go to its constructor)."""
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node

    if input_type not in INPUT_TYPES:
        raise ValueError(f'input type must be one of {", ".join(INPUT_TYPES)}, '
                         f'got {input_type!r}')
    sub_qos, pub_qos = relay_qos()
    node = Node(name, **kwargs)
    pub = node.create_publisher(TwistStamped, output_topic, pub_qos)
    publish = pub.publish
    if input_type == 'odometry':
        def relay(msg: Odometry) -> None:
            publish(TwistStamped(header=msg.header, twist=msg.twist.twist))

        node.create_subscription(Odometry, input_topic, relay, sub_qos)
    else:
        node.create_subscription(TwistStamped, input_topic, publish, sub_qos)
    return node


@dataclass
class RelayProcess:
    """One relay as a process of a :class:`~smnac_ros.graph.ProcessGroup`."""

    name: str
    input_topic: str
    output_topic: str
    input_type: str
    stop_last: bool = False
    stop_timeout: float | None = None

    executor: str = 'spin'

    def argv(self) -> list[str]:
        """Return the command line: ``python -m smnac_ros.bench.relay ...``."""
        return [sys.executable, '-m', 'smnac_ros.bench.relay', '--input', self.input_topic,
                '--output', self.output_topic, '--input-type', self.input_type,
                '--name', self.name, '--executor', self.executor]


def relay_process(name: str, input_topic: str, output_topic: str,
                  input_type: str, executor: str = 'spin') -> RelayProcess:
    """Return the process of one relay (for :meth:`ProcessGroup.start`)."""
    if input_type not in INPUT_TYPES:
        raise ValueError(f'input type must be one of {", ".join(INPUT_TYPES)}, '
                         f'got {input_type!r}')
    if executor not in RELAY_EXECUTORS:
        raise ValueError(f'executor must be one of {", ".join(RELAY_EXECUTORS)}, '
                         f'got {executor!r}')
    return RelayProcess(name, input_topic, output_topic, input_type, executor=executor)


def main(argv: list[str] | None = None) -> int:
    """Run one relay until Ctrl-C or shutdown (``rclpy.spin`` or the EventsExecutor); 0."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv if argv is None else argv)
    p = argparse.ArgumentParser(prog='python -m smnac_ros.bench.relay',
                                description='Republish each message of one topic on another '
                                            'at once (the header kept), as TwistStamped.')
    p.add_argument('--input', required=True, metavar='TOPIC')
    p.add_argument('--output', required=True, metavar='TOPIC')
    p.add_argument('--input-type', choices=INPUT_TYPES, required=True)
    p.add_argument('--name', default='relay', help='node name (default relay)')
    p.add_argument('--executor', choices=RELAY_EXECUTORS, default='spin',
                   help="spin: rclpy.spin, the plain rclpy way (default); events: rclpy's "
                        'EventsExecutor')
    args = p.parse_args(remove_ros_args(argv)[1:])
    rclpy.init(args=argv)
    node = make_relay(args.input, args.output, args.input_type, args.name)
    try:
        if args.executor == 'events':
            from rclpy.experimental import EventsExecutor
            from smnac_ros.nodes.runner import spin

            executor = EventsExecutor()
            executor.add_node(node)
            spin(executor, node.context)
        else:
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
