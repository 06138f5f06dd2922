"""
kinematic_controller as a separate process over real DDS (ROS domain 62).

The test process publishes ``odom`` (20 Hz, stamped 0.3 s in the past, as a slow driver
would) and ``reference_trajectory`` (a 1 s horizon at 5 Hz, or streaming set-points) and checks
every ``velocity_reference`` against Eq. 4 with the reference evaluated at the odometry stamp.
``horizon_wait`` is tested in-process (a private rclpy Context, domain 35, the callbacks called
directly): odometry beyond the received horizon waits for the next one, or for the wait.
"""

import math
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.time import Time

from ros_harness import Recorder, TestNode
from smnac_ros.core.config import config_file
from smnac_ros.core.kinematic import KinematicController
from smnac_ros.core.messages import trajectory_to_reference
from smnac_ros.core.model import RobotState
from smnac_ros.core.stamps import NS
from smnac_ros.core.trajectory import figure8
from smnac_ros.graph import graph_env, NodeProcess, ProcessGroup, ros_context
from smnac_ros.nodes.convert import samples_to_trajectory, state_to_odometry, time_to_ns
from smnac_ros.nodes.diagnostics import steady_clock
from smnac_ros.nodes.kinematic_controller import KinematicControllerNode
from smnac_ros.nodes.qos import DATA_QOS
from trajectory_msgs.msg import MultiDOFJointTrajectory

DOMAIN = 62
IN_PROCESS_DOMAIN = 35  # no traffic: the in-process node's callbacks are called directly
TIMEOUT = 0.3
DELAY_NS = 300_000_000
POSE = RobotState(x=0.1, y=-0.05, psi=0.3, u=0.1, omega=0.0)
TRAJ = figure8(2.0)

pytestmark = pytest.mark.timeout(120)


class Harness(TestNode):
    """Publishes odometry and the reference; records velocity references."""

    def __init__(self, ctx):
        super().__init__(ctx, 'test_kinematic', 'kinematic_controller')
        n = self.node
        self.odom_pub = n.create_publisher(Odometry, 'odom', DATA_QOS)
        self.ref_pub = n.create_publisher(MultiDOFJointTrajectory, 'reference_trajectory',
                                          DATA_QOS)
        self.out = []
        self.diag = {}
        n.create_subscription(TwistStamped, 'velocity_reference', self.out.append, DATA_QOS)
        n.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50)
        self.t0 = n.get_clock().now().nanoseconds
        self.mode = 'none'   # none, horizon, setpoint
        self.horizons = 0
        self.send_odom = True
        self.nan_odom = 0
        self.nan_ref = 0
        n.create_timer(0.05, self._publish_odom, clock=steady_clock())
        n.create_timer(0.2, lambda: self._publish_ref('horizon'), clock=steady_clock())
        n.create_timer(0.05, lambda: self._publish_ref('setpoint'), clock=steady_clock())

    def _on_diag(self, msg):
        for s in msg.status:
            if s.name.endswith('kinematic_controller'):
                self.diag = {kv.key: kv.value for kv in s.values}
                self.diag['_message'] = s.message

    def _publish_odom(self):
        if not self.send_odom:
            return
        msg = state_to_odometry(POSE, self.node.get_clock().now().nanoseconds - DELAY_NS)
        if self.nan_odom:
            self.nan_odom -= 1
            msg.pose.pose.position.y = math.nan
        self.odom_pub.publish(msg)

    def _publish_ref(self, mode):
        if mode != self.mode:
            return
        now = self.node.get_clock().now().nanoseconds
        step = 50_000_000
        if self.mode == 'horizon':
            k = (now - self.t0) // step - 10
            times = [self.t0 + (k + i) * step for i in range(32)]
        elif self.mode == 'setpoint':
            times = [now - DELAY_NS]
        else:
            return
        samples = [TRAJ.sample((t - self.t0) / NS) for t in times]
        msg = samples_to_trajectory(times[0], [t - times[0] for t in times], samples)
        if self.nan_ref:
            self.nan_ref -= 1
            msg.points[-1].transforms[0].translation.x = math.nan
        self.ref_pub.publish(msg)
        self.horizons += mode == 'horizon'

    def use_horizon(self):
        """Publish horizons again, and wait until one has been published."""
        self.mode = 'horizon'
        n = self.horizons
        self.spin_until(lambda: self.horizons > n, 2.0, 'a horizon')
        self.fresh(2)

    def fresh(self, n):
        self.out.clear()
        self.spin_until(lambda: len(self.out) >= n, 5.0, f'{n} velocity references')
        return list(self.out[-n:])


@pytest.fixture(scope='module')
def ros(tmp_path_factory):
    group = ProcessGroup(graph_env(DOMAIN), tmp_path_factory.mktemp('kin_logs'))
    with ros_context(DOMAIN) as ctx:
        h = Harness(ctx)
        try:
            group.start(NodeProcess('kinematic_controller', 'kinematic_controller',
                                    {'odom_timeout': TIMEOUT, 'reference_timeout': TIMEOUT},
                                    config_file('kinematic_controller')))
            h.spin_until(lambda: h.node.count_publishers('velocity_reference') > 0
                         and h.diag, 20.0, 'kinematic_controller to start')
            yield h
        finally:
            group.stop()
            h.executor.shutdown()
            h.node.destroy_node()


def _expected(stamp_ns, t0):
    r = TRAJ.sample((stamp_ns - t0) / NS)
    return KinematicController().compute(POSE.x, POSE.y, POSE.psi, r.x, r.y, r.vx, r.vy)[:2]


def test_nothing_is_published_before_a_first_reference(ros):
    ros.out.clear()
    t_end = time.monotonic() + 0.6
    ros.spin_until(lambda: time.monotonic() > t_end, 2.0)
    assert ros.out == []
    assert 'no reference' in ros.diag['_message']


def test_the_reference_is_interpolated_at_the_odometry_stamp(ros):
    ros.mode = 'horizon'
    for msg in ros.fresh(10):
        stamp = time_to_ns(msg.header.stamp)
        u, w = _expected(stamp, ros.t0)
        assert msg.twist.linear.x == pytest.approx(u, abs=1e-6)
        assert msg.twist.angular.z == pytest.approx(w, abs=1e-5)
        # not at the time it was received: 0.3 s later the reference is elsewhere
        u_now, w_now = _expected(stamp + DELAY_NS, ros.t0)
        assert abs(msg.twist.angular.z - w_now) + abs(msg.twist.linear.x - u_now) > 1e-2
        assert msg.header.frame_id == 'base_link'


def test_a_streaming_set_point_is_extrapolated_with_its_velocity(ros):
    ros.mode = 'setpoint'
    ros.fresh(3)
    for msg in ros.fresh(6):
        u, w = _expected(time_to_ns(msg.header.stamp), ros.t0)
        # at most 0.05 s (and jitter) of second-order extrapolation of the figure eight
        assert msg.twist.linear.x == pytest.approx(u, abs=1e-3)
        assert msg.twist.angular.z == pytest.approx(w, abs=1e-2)
    ros.use_horizon()


def test_non_finite_input_is_rejected_and_counted(ros):
    ros.mode = 'horizon'
    ros.nan_odom, ros.nan_ref = 2, 2  # (3 or more at 20 Hz would trip the 0.3 s watchdog)
    ros.spin_until(lambda: int(ros.diag.get('rejected_odometry', 0)) >= 2
                   and int(ros.diag.get('rejected_references', 0)) >= 2, 5.0,
                   'the rejections in /diagnostics')
    out = ros.fresh(10)
    assert all(math.isfinite(m.twist.linear.x) and math.isfinite(m.twist.angular.z)
               for m in out)
    assert all(m.twist.linear.x != 0.0 for m in out)


def test_a_stale_reference_gives_zero_velocity_references(ros):
    ros.mode = 'none'  # the last horizon reaches 1.05 s past its stamp
    try:
        ros.spin_until(lambda: ros.out and ros.out[-1].twist.linear.x == 0.0, 3.0,
                       'zero references')
        assert ros.out[-1].twist.angular.z == 0.0
        ros.spin_until(lambda: 'reference stale' in ros.diag.get('_message', ''), 3.0)
    finally:
        ros.use_horizon()
    ros.spin_until(lambda: ros.out and ros.out[-1].twist.linear.x != 0.0, 3.0, 'tracking')


def test_stale_odometry_gives_zero_velocity_references_within_the_timeout(ros):
    ros.fresh(2)
    ros.send_odom = False
    t0 = time.monotonic()
    try:
        ros.spin_until(lambda: ros.out and ros.out[-1].twist.linear.x == 0.0, 3.0,
                       'zero references')
        assert time.monotonic() - t0 < TIMEOUT + 0.3
        ros.spin_until(lambda: 'odometry stale' in ros.diag.get('_message', ''), 3.0)
    finally:
        ros.send_odom = True
    ros.spin_until(lambda: ros.out and ros.out[-1].twist.linear.x != 0.0, 3.0, 'tracking')


@pytest.mark.parametrize('name,value,reason', [
    ('kx', -1.0, 'out of range'),
    ('kx', 0.0, 'kx must be > 0'),
    ('ly', 0.0, 'ly must be > 0'),
    ('odom_timeout', 0.0, 'out of range'),
    ('a', 'far', 'Wrong parameter type'),
])
def test_a_refused_update_names_the_reason_and_changes_nothing(ros, name, value, reason):
    before = ros.get_param(name)
    res = ros.set_param(name, value)
    assert not res.successful and reason in res.reason, res.reason
    assert ros.get_param(name) == before


def test_an_accepted_gain_changes_the_law(ros):
    ros.mode = 'horizon'
    assert ros.set_param('kx', 1.4).successful
    try:
        ros.fresh(2)
        msg = ros.fresh(1)[0]
        r = TRAJ.sample((time_to_ns(msg.header.stamp) - ros.t0) / NS)
        u, _, _, _ = KinematicController(kx=1.4).compute(POSE.x, POSE.y, POSE.psi, r.x, r.y,
                                                         r.vx, r.vy)
        assert msg.twist.linear.x == pytest.approx(u, abs=1e-6)
    finally:
        assert ros.set_param('kx', 0.7).successful


def test_a_bad_start_up_gain_is_a_one_line_error():
    proc = subprocess.run([sys.executable, '-m', 'smnac_ros.nodes.kinematic_controller',
                           '--ros-args', '-p', 'kx:=0.0'], env=graph_env(DOMAIN + 1),
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1] == (
        'kinematic_controller: error: kinematic controller kx must be > 0, got 0.0')


# -- horizon_wait, in-process ------------------------------------------------------------------

WAIT = 0.05   # horizon_wait of the in-process node (s)


@pytest.fixture
def kin():
    ctx = Context()
    rclpy.init(context=ctx, domain_id=IN_PROCESS_DOMAIN)
    # sim time, its clock at each odometry's stamp (_odom): the node rejects stamps far from it
    node = KinematicControllerNode(context=ctx, parameter_overrides=[
        Parameter('horizon_wait', value=WAIT), Parameter('use_sim_time', value=True)])
    node.get_clock().set_ros_time_override(Time(nanoseconds=NS))
    node._pub = out = Recorder()
    try:
        yield node, out.messages
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _horizon(start, end):
    """Return the figure eight from ``start`` to ``end`` (s) at 50 ms as a trajectory message."""
    times = [int(round(t * NS)) for t in np.arange(start, end + 1e-9, 0.05)]
    samples = [TRAJ.sample(t / NS) for t in times]
    return samples_to_trajectory(times[0], [t - times[0] for t in times], samples)


def _law(msg, t):
    """Return (u_ref, omega_ref) of Eq. 4 at POSE with the reference of ``msg`` at ``t`` (s)."""
    r = trajectory_to_reference(msg).evaluate(t)
    return KinematicController().compute(POSE.x, POSE.y, POSE.psi, r.x, r.y, r.vx, r.vy)[:2]


def _odom(node, t):
    node.get_clock().set_ros_time_override(Time(nanoseconds=int(round(t * NS))))
    node._on_odom(state_to_odometry(POSE, int(round(t * NS))))


def test_odometry_beyond_the_horizon_waits_for_the_next_one_and_uses_it(kin):
    node, out = kin
    first, second = _horizon(1.0, 1.5), _horizon(1.0, 2.0)
    node._on_reference(first)
    _odom(node, 1.6)          # 0.1 s beyond the horizon: held, not extrapolated
    assert out == []
    node._on_reference(second)
    assert len(out) == 1 and time_to_ns(out[0].header.stamp) == int(round(1.6 * NS))
    got = (out[0].twist.linear.x, out[0].twist.angular.z)
    assert got == pytest.approx(_law(second, 1.6), abs=1e-12)
    # what extrapolating the first horizon would have given is another command
    assert max(abs(a - b) for a, b in zip(got, _law(first, 1.6))) > 1e-4


def test_a_held_odometry_is_extrapolated_when_the_wait_ends_or_a_newer_one_comes(kin):
    node, out = kin
    first = _horizon(1.0, 1.5)
    node._on_reference(first)
    _odom(node, 1.6)
    node._on_wait_timer()     # within the wait: still held
    assert out == []
    time.sleep(WAIT + 0.01)
    node._on_wait_timer()
    assert len(out) == 1 and node._diag.counters['late_horizons'] == 1
    assert (out[0].twist.linear.x, out[0].twist.angular.z) == pytest.approx(
        _law(first, 1.6), abs=1e-12)
    _odom(node, 1.65)         # held again; a newer odometry releases it at once
    _odom(node, 1.7)
    assert [time_to_ns(m.header.stamp) for m in out[1:]] == [int(round(1.65 * NS))]
    assert node._diag.counters['late_horizons'] == 1   # released by odometry: not late


def test_horizon_wait_zero_never_waits(kin):
    node, out = kin
    assert node.set_parameters([Parameter('horizon_wait', value=0.0)])[0].successful
    first = _horizon(1.0, 1.5)
    node._on_reference(first)
    _odom(node, 1.6)
    assert len(out) == 1
    assert (out[0].twist.linear.x, out[0].twist.angular.z) == pytest.approx(
        _law(first, 1.6), abs=1e-12)
