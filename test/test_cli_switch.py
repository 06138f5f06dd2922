"""
``smnac switch off`` against a real smnac_controller process (ROS domain 34, localhost).

The test process plays the robot and the kinematic controller: it publishes ``odom`` and
``velocity_reference`` at 20 Hz, watches ``cmd_vel`` and the latched ``sw1_state``, and runs
the ``smnac`` command as a separate process while it keeps publishing. The controller starts
with Sw1 on, so that switching it off shows in what it sends: the velocity reference itself.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import time
from typing import Callable, Iterator

from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from smnac_ros.cli import main
from smnac_ros.core.config import config_file
from smnac_ros.core.model import RobotState
from smnac_ros.nodes.convert import ns_to_time, state_to_odometry
from smnac_ros.nodes.qos import DATA_QOS, LATCHED_QOS
from std_msgs.msg import Bool

DOMAIN = 34
XREF = (0.3, 0.25)
BLEND = 0.2   # switch_blend_time of the controller under test (s)
#: prctl option: the signal a child gets when its parent dies (linux/prctl.h)
PR_SET_PDEATHSIG = 1

pytestmark = pytest.mark.timeout(120)


def ros_env() -> dict[str, str]:
    """Return the environment of a process in this test's domain, on localhost only."""
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    env.pop('ROS_STATIC_PEERS', None)
    return env


def _die_with_the_test() -> None:
    """In the child before exec: get SIGTERM when the test process dies (Linux prctl)."""
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


class Robot:
    """The test's node: publishes odometry and references, records cmd_vel and sw1_state."""

    def __init__(self) -> None:
        """Create the node in a private context of DOMAIN and its 20 Hz publishing timer."""
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        self.context = Context()
        rclpy.init(context=self.context, domain_id=DOMAIN,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('test_cli_switch', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.odom_pub = self.node.create_publisher(Odometry, 'odom', DATA_QOS)
        self.ref_pub = self.node.create_publisher(TwistStamped, 'velocity_reference', DATA_QOS)
        self.cmds: list[tuple[float, float]] = []
        self.sw1: list[bool] = []
        self.node.create_subscription(
            Twist, 'cmd_vel', lambda m: self.cmds.append((m.linear.x, m.angular.z)), DATA_QOS)
        self.node.create_subscription(Bool, 'smnac_controller/sw1_state',
                                      lambda m: self.sw1.append(m.data), LATCHED_QOS)
        self.node.create_timer(0.05, self._publish)

    def _publish(self) -> None:
        stamp = self.node.get_clock().now().nanoseconds
        self.odom_pub.publish(state_to_odometry(RobotState(u=0.2, omega=0.1), stamp))
        ref = TwistStamped()
        ref.header.stamp = ns_to_time(stamp)
        ref.twist.linear.x, ref.twist.angular.z = XREF
        self.ref_pub.publish(ref)

    def spin_until(self, cond: Callable[[], bool], timeout: float, what: str) -> None:
        """Spin until ``cond()`` holds; fail after ``timeout`` seconds naming ``what``."""
        end = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > end:
                pytest.fail(f'no {what} within {timeout:g} s')
            self.executor.spin_once(timeout_sec=0.02)

    def last_cmds(self, n: int) -> list[tuple[float, float]]:
        """Return the next ``n`` commands the controller sends."""
        self.cmds.clear()
        self.spin_until(lambda: len(self.cmds) >= n, 5.0, f'{n} commands')
        return self.cmds[:n]

    def smnac(self, *args: str) -> subprocess.CompletedProcess:
        """Run ``smnac ARGS`` as a process, publishing meanwhile; return what it did."""
        proc = subprocess.Popen([sys.executable, '-m', 'smnac_ros.cli', *args], env=ros_env(),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            self.spin_until(lambda: proc.poll() is not None, 60.0, f'end of smnac {args}')
            out, err = proc.communicate()
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)

    def close(self) -> None:
        """Destroy the node and shut the context down."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture(scope='module')
def robot(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Robot]:
    """Start smnac_controller with Sw1 on; yield the test's node once commands flow."""
    log = (tmp_path_factory.mktemp('switch') / 'smnac_controller.log').open('w')
    controller = subprocess.Popen(
        [sys.executable, '-m', 'smnac_ros.nodes.smnac_controller', '--ros-args',
         '--params-file', str(config_file('smnac_controller')),
         '-p', 'sw1_initially_on:=true', '-p', f'switch_blend_time:={BLEND!r}'],
        env=ros_env(), stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
        preexec_fn=_die_with_the_test if sys.platform.startswith('linux') else None)
    r = Robot()
    try:
        r.spin_until(lambda: r.sw1 and len(r.cmds) > 5, 30.0, 'commands of smnac_controller')
        yield r
    finally:
        r.close()
        controller.terminate()
        try:
            controller.wait(10.0)
        except subprocess.TimeoutExpired:
            controller.kill()
            controller.wait()
        log.close()


def test_switch_off_takes_the_smnac_out_of_the_loop(robot: Robot) -> None:
    """Sw1 on sends the SMNAC's command; after `smnac switch off` cmd_vel is x_ref itself."""
    assert robot.sw1[-1] is True
    assert all(c != XREF for c in robot.last_cmds(5))
    done = robot.smnac('switch', 'off', '--domain-id', str(DOMAIN), '--timeout', '20')
    assert done.returncode == 0, done.stderr
    assert done.stdout == ('Sw1 off: kinematic-only control (cmd_vel = x_ref) from the next '
                           f'control step, blending from the last command over {BLEND:g} s\n')
    robot.spin_until(lambda: robot.sw1[-1] is False, 5.0, 'sw1_state false')
    end = time.monotonic() + 2 * BLEND + 0.3
    robot.spin_until(lambda: time.monotonic() > end, 5.0, 'the end of the blend')
    assert robot.last_cmds(5) == [XREF] * 5


def test_switch_off_again_says_so(robot: Robot) -> None:
    """A second `smnac switch off` is accepted and changes nothing."""
    done = robot.smnac('switch', 'off', '--domain-id', str(DOMAIN), '--timeout', '20')
    assert done.returncode == 0, done.stderr
    assert done.stdout == 'Sw1 already off: kinematic-only control (cmd_vel = x_ref)\n'
    assert robot.sw1[-1] is False and robot.last_cmds(3) == [XREF] * 3


def test_switch_off_without_a_controller(robot: Robot) -> None:
    """No service in that namespace: exit 1 after the timeout, one line naming the service."""
    done = robot.smnac('switch', 'off', '--namespace', '/nobody', '--domain-id', str(DOMAIN),
                       '--timeout', '1')
    assert done.returncode == 1 and done.stdout == ''
    assert done.stderr == ('smnac switch: error: no service /nobody/smnac_controller/sw1 '
                           'within 1 s (is smnac_controller running, in this ROS domain and '
                           'namespace?)\n')


@pytest.mark.parametrize('args,message', [
    (['--domain-id', '233'], '--domain-id must be in 0..232, got 233'),
    (['--namespace', '/1robot'], "--namespace '/1robot' is not a valid ROS namespace"),
])
def test_switch_usage_errors(args: list[str], message: str,
                             capsys: pytest.CaptureFixture[str]) -> None:
    """A bad domain or namespace is refused before joining ROS: exit 2, one line."""
    assert main(['switch', 'off', *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f'smnac switch: error: {message}') and err.count('\n') == 1, err
