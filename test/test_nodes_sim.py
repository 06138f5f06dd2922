"""
pioneer_sim as a separate process over real DDS (ROS domains 63 and 64).

Real time: odometry format and rate, commands, the cmd_timeout stop, rejected commands,
parameter updates. Lockstep: the test process plays the controllers and checks that every step
is exactly the model's step with that command, timeouts, stamps that do not match, pause.
"""

import math
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import pytest
from ros_harness import TestNode
from rosgraph_msgs.msg import Clock

from smnac_ros.core.config import config_file
from smnac_ros.core.drive import Drive
from smnac_ros.core.messages import odometry_to_state
from smnac_ros.core.model import PioneerModel
from smnac_ros.core.wheelbase import WheelBase
from smnac_ros.graph import graph_env, NodeProcess, ProcessGroup, ros_context
from smnac_ros.nodes.convert import ns_to_time, quaternion_to_yaw, time_to_ns
from smnac_ros.nodes.diagnostics import steady_clock
from smnac_ros.nodes.qos import DATA_QOS, LATCHED_QOS
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

REAL_TIME, LOCKSTEP, WHEELBASE = 63, 64, 77

pytestmark = pytest.mark.timeout(120)


class Harness(TestNode):
    """A test node in one domain: records odometry, ground truth, /clock and diagnostics."""

    def __init__(self, ctx, stamped=False):
        super().__init__(ctx, 'test_sim_stamped' if stamped else 'test_sim', 'pioneer_sim')
        n = self.node
        self.odom, self.truth, self.clock = [], [], []
        self.diag = {}
        self.on_odom = None
        n.create_subscription(Odometry, 'odom', self._on_odom, DATA_QOS)
        n.create_subscription(Odometry, 'pioneer_sim/ground_truth', self.truth.append, DATA_QOS)
        n.create_subscription(Clock, '/clock', self.clock.append, 100)  # keep every step
        n.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50)
        self.cmd_pub = n.create_publisher(TwistStamped if stamped else Twist, 'cmd_vel',
                                          DATA_QOS)
        self.pause = n.create_client(SetBool, 'pioneer_sim/pause')

    def _on_odom(self, msg):
        self.odom.append(msg)
        if self.on_odom is not None:
            self.on_odom(msg)

    def _on_diag(self, msg):
        for s in msg.status:
            if s.name.endswith('pioneer_sim'):
                self.diag = {kv.key: kv.value for kv in s.values}
                self.diag['_message'] = s.message

    def call(self, client, data):
        return super().call(client, SetBool.Request(data=data))


@pytest.fixture(scope='module')
def real_time(tmp_path_factory):
    group = ProcessGroup(graph_env(REAL_TIME), tmp_path_factory.mktemp('sim_logs'))
    with ros_context(REAL_TIME) as ctx:
        h = Harness(ctx)
        h.cmd = (0.0, 0.0)
        h.send = False

        def publish():
            if h.send:
                msg = Twist()
                msg.linear.x, msg.angular.z = h.cmd
                h.cmd_pub.publish(msg)

        h.node.create_timer(0.05, publish, clock=steady_clock())
        try:
            group.start(NodeProcess('pioneer_sim', 'pioneer_sim', {'cmd_timeout': 0.3},
                                    config_file('pioneer_sim')))
            h.spin_until(lambda: len(h.odom) > 5 and h.diag, 20.0, 'pioneer_sim to start')
            yield h
        finally:
            group.stop()
            h.executor.shutdown()
            h.node.destroy_node()


def test_odometry_is_a_planar_robot_in_odom_at_odom_rate(real_time):
    h = real_time
    h.odom.clear()
    h.spin_for(1.0)
    assert 40 <= len(h.odom) <= 60
    msg = h.odom[-1]
    assert (msg.header.frame_id, msg.child_frame_id) == ('odom', 'base_link')
    cov = msg.pose.covariance
    assert cov[0] > 0 and cov[7] > 0 and cov[35] > 0 and cov[14] >= 1e3
    assert msg.twist.covariance[0] > 0 and msg.twist.covariance[35] > 0
    truth = h.truth[-1]
    assert all(c == 0.0 for c in truth.pose.covariance)
    stamps = [time_to_ns(m.header.stamp) for m in h.odom]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))


def test_a_command_drives_the_robot_and_cmd_timeout_stops_it(real_time):
    h = real_time
    h.cmd, h.send = (0.3, 0.5), True
    try:
        h.spin_until(lambda: h.odom[-1].twist.twist.linear.x > 0.28, 4.0, 'u near 0.3 m/s')
        yaw = quaternion_to_yaw(h.odom[-1].pose.pose.orientation)
        h.spin_for(0.3)
        assert quaternion_to_yaw(h.odom[-1].pose.pose.orientation) != yaw
    finally:
        h.send = False
    t0 = time.monotonic()
    h.spin_until(lambda: abs(h.odom[-1].twist.twist.linear.x) < 0.01, 4.0, 'the robot to stop')
    assert time.monotonic() - t0 < 0.3 + 2.0
    h.spin_until(lambda: 'stopped' in h.diag.get('_message', ''), 3.0, 'diagnostics: stopped')


def test_non_finite_commands_are_rejected_counted_and_are_no_command(real_time):
    h = real_time
    h.spin_until(lambda: 'watchdog_stops' in h.diag, 3.0, 'diagnostics')
    stops = int(h.diag['watchdog_stops'])
    rejected = int(h.diag.get('rejected_commands', 0))
    h.cmd, h.send = (0.3, 0.0), True
    try:
        h.spin_until(lambda: h.truth[-1].twist.twist.linear.x > 0.28, 4.0, 'u near 0.3 m/s')
        h.cmd = (math.nan, 0.2)
        h.spin_until(lambda: int(h.diag.get('rejected_commands', 0)) >= rejected + 3, 4.0,
                     'rejections')
        # a rejected command is no command: the robot keeps the last good one until the
        # watchdog stops it (a NaN reaching the model would stop it at once, the model
        # saturating it to zero, with commands arriving and the watchdog never firing)
        h.spin_until(lambda: int(h.diag['watchdog_stops']) > stops, 4.0,
                     'the watchdog to stop the robot')
    finally:
        h.send = False
    h.spin_until(lambda: abs(h.truth[-1].twist.twist.linear.x) < 0.01, 4.0, 'the robot to stop')
    _, s = odometry_to_state(h.truth[-1])  # raises on a non-finite message
    assert abs(s.omega) < 0.05


# the node's path is one for every bad command (twist_to_pair raises, the sim takes it as no
# command); test_plausibility checks twist_to_pair on -1e30, +-inf too
@pytest.mark.parametrize('bad', [(1e308, 0.0), (3.8, 0.0)])
def test_an_absurd_command_is_no_command_and_good_ones_drive_again(real_time, bad):
    h = real_time
    rejected = int(h.diag.get('rejected_commands', 0))
    h.cmd, h.send = (0.3, 0.0), True
    try:
        h.spin_until(lambda: h.odom[-1].twist.twist.linear.x > 0.28, 4.0, 'u near 0.3 m/s')
        # rejected, never saturated into full speed: as with no command, cmd_timeout stops it
        h.cmd = bad
        h.spin_until(lambda: abs(h.odom[-1].twist.twist.linear.x) < 0.01, 3.0, 'a stop')
        assert max(o.twist.twist.linear.x for o in h.odom[-100:]) < 0.31
        h.spin_until(lambda: int(h.diag.get('rejected_commands', 0)) > rejected + 2, 4.0,
                     'the absurd commands counted')
        h.cmd = (0.3, 0.0)
        t0 = time.monotonic()
        h.spin_until(lambda: h.odom[-1].twist.twist.linear.x > 0.05, 3.0, 'a good command')
        assert time.monotonic() - t0 < 0.5
    finally:
        h.send = False
    h.spin_until(lambda: abs(h.odom[-1].twist.twist.linear.x) < 0.01, 4.0, 'the robot to stop')


@pytest.mark.parametrize('name,value,reason', [
    ('cmd_timeout', -1.0, 'out of range'),
    ('velocity_noise_std', [-1.0, 0.0], 'velocity_noise_std must be >= 0'),
    ('delta_r', [0.1, 0.2, 0.3], 'delta_r must be 2 finite numbers'),
    ('theta', [0.6, 0.5, 0.0, 1.0, 0.0, 1.0], 'read-only'),
    ('lockstep', True, 'read-only'),
])
def test_a_refused_update_names_the_reason_and_changes_nothing(
        real_time, name, value, reason):
    before = real_time.get_param(name)
    res = real_time.set_param(name, value)
    assert not res.successful and reason in res.reason, res.reason
    assert real_time.get_param(name) == before


def test_a_disturbance_can_be_switched_on_and_off_at_runtime(real_time):
    h = real_time
    assert h.set_param('delta_r', [0.1, 0.0]).successful
    try:
        x0 = h.truth[-1].pose.pose.position.x
        h.spin_for(0.5)
        assert h.truth[-1].pose.pose.position.x - x0 > 0.03  # slips at 0.1 m/s
    finally:
        assert h.set_param('delta_r', [0.0, 0.0]).successful


def _lockstep_sim(domain, logs, params, watch_theta=False):
    """Yield a harness beside a paused lockstep pioneer_sim of ``params`` in ``domain``."""
    group = ProcessGroup(graph_env(domain), logs)
    params = {'publish_clock': True, 'lockstep': True, 'cmd_vel_stamped': True,
              'lockstep_timeout': 0.3, 'start_paused': True, **params}
    with ros_context(domain) as ctx:
        h = Harness(ctx, stamped=True)
        if watch_theta:
            h.theta = []
            h.node.create_subscription(Float64MultiArray, 'pioneer_sim/true_theta',
                                       h.theta.append, LATCHED_QOS)
        try:
            group.start(NodeProcess('pioneer_sim', 'pioneer_sim', params,
                                    config_file('pioneer_sim')))
            h.spin_until(lambda: h.odom and h.pause.service_is_ready(), 20.0, 'the sim')
            yield h
        finally:
            group.stop()
            h.executor.shutdown()
            h.node.destroy_node()


@pytest.fixture(scope='module')
def lockstep(tmp_path_factory):
    yield from _lockstep_sim(LOCKSTEP, tmp_path_factory.mktemp('lockstep_logs'),
                             {'cmd_timeout': 0.25})


def _command(k):
    return (0.02 * (k % 20), 0.3 * math.sin(0.2 * k))


def test_lockstep_steps_exactly_the_model_with_each_steps_command(lockstep):
    h = lockstep
    # paused at t = 0: step 0 is repeated, nothing advances even when answered
    h.spin_for(0.5)
    assert {time_to_ns(m.header.stamp) for m in h.odom} == {0}

    def answer(msg):
        stamp = time_to_ns(msg.header.stamp)
        k = stamp // 100_000_000
        cmd = TwistStamped()
        cmd.header.stamp = ns_to_time(stamp)
        cmd.twist.linear.x, cmd.twist.angular.z = _command(k)
        h.cmd_pub.publish(cmd)

    h.on_odom = answer
    # exactness needs every answer in time: a loaded machine can take 0.3 s to answer
    assert h.set_param('lockstep_timeout', 10.0).successful
    try:
        assert 'running' in h.call(h.pause, False).message
        h.spin_until(lambda: time_to_ns(h.truth[-1].header.stamp) >= 3 * 10 ** 9, 20.0,
                     '30 steps')
        assert int(h.diag.get('lockstep_timeouts', 0)) == 0
    finally:
        h.on_odom = None
        assert h.set_param('lockstep_timeout', 0.3).successful
    model = PioneerModel()
    truth = {time_to_ns(m.header.stamp): m for m in h.truth}
    for k in range(31):
        s = truth[k * 100_000_000].pose.pose
        assert (s.position.x, s.position.y) == (model.state.x, model.state.y)
        assert quaternion_to_yaw(s.orientation) == pytest.approx(model.state.psi, abs=1e-15)
        model.step(*_command(k), 0.1)
    assert {time_to_ns(c.clock) for c in h.clock} >= {k * 100_000_000 for k in range(1, 30)}


def test_lockstep_ignores_a_foreign_stamp_and_advances_after_the_timeout(lockstep):
    h = lockstep
    h.spin_for(0.1)
    start = time_to_ns(h.odom[-1].header.stamp)
    wrong = TwistStamped()
    wrong.header.stamp = ns_to_time(start + 10 ** 9)
    wrong.twist.linear.x = 0.5
    h.cmd_pub.publish(wrong)
    h.spin_until(lambda: int(h.diag.get('unmatched_commands', 0)) >= 1, 3.0, 'unmatched')
    # no answer: one step per lockstep_timeout (0.3 s wall), counted
    h.spin_until(lambda: int(h.diag.get('lockstep_timeouts', 0)) >= 2, 5.0, 'timeouts')
    assert time_to_ns(h.odom[-1].header.stamp) >= start + 2 * 10 ** 8
    # and after cmd_timeout of sim time without commands the robot stops
    h.spin_until(lambda: abs(h.truth[-1].twist.twist.linear.x) < 0.05, 10.0, 'a stop')
    message = h.call(h.pause, True).message
    assert 'paused' in message and 'every subscriber has every message' in message, message


def test_lockstep_a_non_finite_command_is_no_command_and_the_model_steps_with_the_last(
        lockstep):
    h = lockstep
    good = (0.3, 0.4)
    h.spin_until(lambda: h.diag, 3.0, 'diagnostics')
    rejected = int(h.diag.get('rejected_commands', 0))
    timeouts = int(h.diag.get('lockstep_timeouts', 0))
    plan = {}

    def answer(msg):
        stamp = time_to_ns(msg.header.stamp)
        plan.setdefault('nan_at', stamp + 3 * 100_000_000)
        if stamp > plan['nan_at']:
            return
        cmd = TwistStamped()
        cmd.header.stamp = ns_to_time(stamp)
        cmd.twist.linear.x, cmd.twist.angular.z = (
            (math.nan, 0.1) if stamp == plan['nan_at'] else good)
        h.cmd_pub.publish(cmd)

    h.on_odom = answer
    h.truth.clear()
    assert 'running' in h.call(h.pause, False).message  # running from ... or already running
    h.spin_until(lambda: 'nan_at' in plan and any(
        time_to_ns(m.header.stamp) == plan['nan_at'] + 100_000_000 for m in h.truth),
        10.0, 'the step after the non-finite command')
    h.on_odom = None
    truth = {time_to_ns(m.header.stamp): m for m in h.truth}
    before, after = truth[plan['nan_at']], truth[plan['nan_at'] + 100_000_000]

    def stepped(cmd):
        model = PioneerModel()
        _, s = odometry_to_state(before)
        model.reset(s.x, s.y, s.psi, s.t)
        model.state.u, model.state.omega = s.u, s.omega
        return model.step(*cmd, 0.1)

    _, got = odometry_to_state(after)
    held, stopped = stepped(good), stepped((0.0, 0.0))
    assert abs(held.u - stopped.u) > 1e-3           # the two cases can be told apart
    # the model advanced with the last good command, after lockstep_timeout
    assert (got.x, got.y, got.u, got.omega) == pytest.approx(
        (held.x, held.y, held.u, held.omega), abs=1e-9)
    assert got.psi == pytest.approx(held.psi, abs=1e-9)
    h.spin_until(lambda: int(h.diag.get('rejected_commands', 0)) > rejected
                 and int(h.diag.get('lockstep_timeouts', 0)) > timeouts, 3.0,
                 'the rejection and the timeout counted')
    assert 'paused' in h.call(h.pause, True).message


#: the wheelbase behind the Pioneer firmware's ramp, picking up 10 kg at 1 s of sim time
WHEEL_PARAMS = {'plant': 'wheelbase', 'max_linear_accel': 0.3, 'max_angular_accel': 1.745,
                'payload': 10.0, 'payload_change_time': 1.0}


@pytest.fixture(scope='module')
def wheelbase(tmp_path_factory):
    # exactness needs every answer in time, even from a loaded machine
    yield from _lockstep_sim(WHEELBASE, tmp_path_factory.mktemp('wheelbase_logs'),
                             {**WHEEL_PARAMS, 'lockstep_timeout': 10.0}, watch_theta=True)


def test_lockstep_wheelbase_steps_exactly_the_plant_behind_the_ramp(wheelbase):
    h = wheelbase

    def answer(msg):
        stamp = time_to_ns(msg.header.stamp)
        cmd = TwistStamped()
        cmd.header.stamp = ns_to_time(stamp)
        cmd.twist.linear.x, cmd.twist.angular.z = _command(stamp // 100_000_000)
        h.cmd_pub.publish(cmd)

    h.on_odom = answer
    assert 'running' in h.call(h.pause, False).message
    h.spin_until(lambda: time_to_ns(h.truth[-1].header.stamp) >= 2 * 10 ** 9, 10.0,
                 '20 steps')
    h.on_odom = None
    assert 'paused' in h.call(h.pause, True).message
    plant = WheelBase(payload_change_time=1.0, loaded_payload=10.0)
    drive = Drive(0.0, 0.5, accel_limits=(0.3, 1.745))
    free = PioneerModel()
    truth = {time_to_ns(m.header.stamp): m for m in h.truth}
    for k in range(21):
        s = truth[k * 100_000_000]
        pose = s.pose.pose
        assert (pose.position.x, pose.position.y) == (plant.state.x, plant.state.y), k
        assert (s.twist.twist.linear.x, s.twist.twist.angular.z) == (plant.state.u,
                                                                     plant.state.omega), k
        assert quaternion_to_yaw(pose.orientation) == pytest.approx(plant.state.psi,
                                                                    abs=1e-15)
        drive.command(k * 100_000_000, *_command(k))
        drive.advance(plant, k * 100_000_000, (k + 1) * 100_000_000)
        free.step(*_command(k), 0.1)
    # not the Eq. 2 robot the default sim would have been
    assert abs(free.state.x - truth[2 * 10 ** 9].pose.pose.position.x) > 1e-3
    # no theta to announce; the diagnostics say the payload in force
    h.spin_until(lambda: h.diag.get('payload_kg') == '10', 5.0, 'payload_kg in diagnostics')
    assert 'theta' not in h.diag and h.theta == []


@pytest.mark.parametrize('args,expected', [
    (['-p', 'plant:=wheelbase', '-p', 'load_change_time:=3.0'], 'plant wheelbase has no theta'),
    (['-p', 'plant:=tank'], 'parameter plant must be one of model, wheelbase'),
    (['-p', 'lockstep:=true'], 'lockstep needs publish_clock: true'),
    (['-p', 'profile:=gazebo'], 'parameter profile must be one of ideal, pioneer2dx_real'),
    (['-p', 'theta:=[0.3, 0.2, 0.0, 1.0, 0.0]'], 'theta needs six numbers'),
    (['-p', 'initial_pose:=[1.0, 2.0]'], 'initial_pose must be 3 finite numbers'),
    (['-p', 'odom_rate:=0.0'], 'odom_rate'),
])
def test_a_bad_start_up_parameter_is_a_one_line_error(args, expected):
    proc = subprocess.run([sys.executable, '-m', 'smnac_ros.nodes.pioneer_sim', '--ros-args',
                           *args], env=graph_env(REAL_TIME + 20), capture_output=True,
                          text=True, timeout=30)
    assert proc.returncode == 2
    line = proc.stderr.strip().splitlines()[-1]
    assert line.startswith('pioneer_sim: error: ') and expected in line, proc.stderr
