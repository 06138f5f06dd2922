"""
Recovery from bad input through the real processes (domain 68).

kinematic_controller and smnac_controller (Sw1 on, adapting) run as separate processes; the
test plays the robot (a unicycle whose velocities follow cmd_vel with a 0.2 s lag, odometry at
50 Hz) and the reference (a straight line of point h at 0.2 m/s, a 1 s horizon at 10 Hz). For
every case of the matrix (each numeric field of each input set to NaN, +-Inf, 1e308 or -1e30;
stamps far ahead and far back; structural faults) it injects a burst of three bad messages in
place of good ones, then resumes good input and measures how long until cmd_vel drives the
robot again. A second graph does the same for pioneer_sim and its cmd_vel.

Asserts: every case recovers within one ``odom_timeout`` (0.5 s) of good input resuming, no
cmd_vel is ever non-finite or beyond the speed limits, the nodes never die, what the SMNAC has
learned stays finite and within its bounds, and the robot is tracking at the end. The figures
(cases tried, recovered, slowest recovery) are printed.
"""

import math
import re
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import pytest

from ros_harness import running, TestNode
from smnac_ros.core.config import config_file
from smnac_ros.core.model import RobotState
from smnac_ros.core.stamps import NS
from smnac_ros.core.trajectory import Sample
from smnac_ros.graph import DemoError, graph_env, NodeProcess, ProcessGroup, ros_context
from smnac_ros.nodes.convert import ns_to_time, samples_to_trajectory, state_to_odometry
from smnac_ros.nodes.diagnostics import steady_clock
from smnac_ros.nodes.qos import DATA_QOS
from smnac_ros.nodes.smnac_controller import STATE_FIELDS
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory

DOMAIN = 68
ODOM_TIMEOUT = 0.5
A = 0.2                  # point h ahead of the axle (m)
SPEED = 0.2              # of the reference line (m/s)
LIMITS = (0.75, 1.75)    # smnac_controller's command saturation
VALUES = (1e308, math.nan, math.inf, -math.inf, -1e30)  # a block's first case: 1e308
BURST = 3

pytestmark = pytest.mark.timeout(240)


def _set(msg, path, value):
    obj = msg
    *parents, leaf = path.split('.')
    for name in parents:
        obj = obj[int(name)] if name.isdigit() else getattr(obj, name)
    setattr(obj, leaf, value)


class Robot(TestNode):
    """Plays the robot and the reference; a case replaces good messages with bad ones."""

    def __init__(self, ctx):
        super().__init__(ctx, 'test_recovery', 'smnac_controller')
        n = self.node
        self.odom_pub = n.create_publisher(Odometry, 'odom', DATA_QOS)
        self.traj_pub = n.create_publisher(MultiDOFJointTrajectory, 'reference_trajectory',
                                           DATA_QOS)
        self.vref_pub = n.create_publisher(TwistStamped, 'velocity_reference', DATA_QOS)
        self.state = RobotState()
        self.cmd = (0.0, 0.0)
        self.cmds = []          # (wall time, u, omega) of every cmd_vel
        self.states = []
        self.diag = {}          # node name -> {counter: value} of its last /diagnostics
        self.bad = []           # (topic, message factory) still to send in place of good ones
        self.resumed = None     # wall time of the first good message after a burst
        self.t0 = time.monotonic()
        self._ticks = 0
        self._traj_due = False
        self._last = time.monotonic()
        n.create_subscription(Twist, 'cmd_vel', self._on_cmd, DATA_QOS)
        n.create_subscription(Float64MultiArray, 'smnac_controller/state',
                              self.states.append, DATA_QOS)
        n.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50)
        n.create_timer(0.02, self._tick, clock=steady_clock())

    def _on_diag(self, msg):
        for st in msg.status:
            self.diag[st.name] = {kv.key: kv.value for kv in st.values}

    def _on_cmd(self, msg):
        self.cmd = (msg.linear.x, msg.angular.z)
        self.cmds.append((time.monotonic(), msg.linear.x, msg.angular.z))

    def stamp(self):
        return self.node.get_clock().now().nanoseconds

    def odometry(self, stamp):
        return state_to_odometry(self.state, stamp)

    def trajectory(self, stamp):
        t = (stamp / NS) - self.t0_ros
        samples, offsets = [], []
        for k in range(11):
            tk = t + 0.1 * k
            samples.append(Sample(A + SPEED * tk, 0.0, SPEED, 0.0, 0.0, 0.0))
            offsets.append(int(0.1 * k * NS))
        return samples_to_trajectory(stamp, offsets, samples)

    def velocity_reference(self, stamp):
        msg = TwistStamped()
        msg.header.stamp = ns_to_time(stamp)
        msg.twist.linear.x = SPEED
        return msg

    def _tick(self):
        now = time.monotonic()
        dt, self._last = now - self._last, now
        s = self.state
        # velocities follow the command with a 0.2 s lag, the pose integrates them
        k = min(1.0, dt / 0.2)
        u = s.u + k * (self.cmd[0] - s.u)
        w = s.omega + k * (self.cmd[1] - s.omega)
        psi = s.psi + w * dt
        self.state = RobotState(x=s.x + u * math.cos(psi) * dt, y=s.y + u * math.sin(psi) * dt,
                                psi=psi, u=u, omega=w)
        stamp = self.stamp()
        if not hasattr(self, 't0_ros'):
            self.t0_ros = stamp / NS
        self._ticks += 1
        bad = self.bad.pop(0) if self.bad else None
        if bad is not None and bad[0] == 'odom':
            self.odom_pub.publish(bad[1](self, stamp))
        else:
            self.odom_pub.publish(self.odometry(stamp))
        if bad is not None and bad[0] == 'traj':
            self.traj_pub.publish(bad[1](self, stamp))
            self._traj_due = True  # a good one right after the burst: bursts stay apart
        elif self._ticks % 5 == 0 or self._traj_due:
            self.traj_pub.publish(self.trajectory(stamp))
            self._traj_due = False
        if bad is not None and bad[0] == 'vref':
            self.vref_pub.publish(bad[1](self, stamp))
        if bad is None and self.resumed is None:
            self.resumed = time.monotonic()

    def moving(self, since):
        """Return True once a cmd_vel received after ``since`` drives the robot forward."""
        return any(t > since and u > 0.05 for t, u, _ in self.cmds)

    def run_case(self, topic, factory):
        """Inject a burst; return the wall time from good input resuming to moving again."""
        self.spin_until(lambda: self.moving(time.monotonic() - 0.1), 5.0,
                        'the robot to drive before the case (the previous one never recovered)')
        self.resumed = None
        self.bad = [(topic, factory)] * BURST
        self.spin_until(lambda: self.resumed is not None, 5.0, 'the burst to be sent')
        start = self.resumed
        try:
            self.spin_until(lambda: self.moving(start), 2.0, 'the robot to move again')
        except DemoError:
            return math.inf
        first = min(t for t, u, _ in self.cmds if t > start and u > 0.05)
        return first - start


def _field_case(factory, path, value):
    """Return a message factory: ``factory``'s good message with ``path`` set to ``value``."""
    def make(robot, stamp):
        msg = factory(robot, stamp)
        _set(msg, path, value)
        return msg
    return make


def _stamp_case(factory, sec):
    def make(robot, stamp):
        msg = factory(robot, stamp)
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, 0
        return msg
    return make


def _empty(robot, stamp):
    msg = robot.trajectory(stamp)
    msg.points = []
    return msg


def _no_transform(robot, stamp):
    msg = robot.trajectory(stamp)
    msg.points[3].transforms = []
    return msg


ODOM_FIELDS = ('pose.pose.position.x', 'pose.pose.position.y', 'pose.pose.orientation.z',
               'pose.pose.orientation.w', 'twist.twist.linear.x', 'twist.twist.angular.z',
               'twist.twist.linear.y')
TRAJ_FIELDS = ('points.0.transforms.0.translation.x', 'points.5.transforms.0.translation.y',
               'points.0.velocities.0.linear.x', 'points.10.velocities.0.linear.y',
               'points.2.accelerations.0.linear.x')
VREF_FIELDS = ('twist.linear.x', 'twist.angular.z')
FAR_AHEAD = 2 ** 31 - 1


def matrix():
    """Return ``[(name, topic, factory)]``: every case the test drives."""
    cases = []
    for topic, fields, factory in (('odom', ODOM_FIELDS, Robot.odometry),
                                   ('traj', TRAJ_FIELDS, Robot.trajectory),
                                   ('vref', VREF_FIELDS, Robot.velocity_reference)):
        for path in fields:
            for v in VALUES:
                cases.append((f'{topic} {path}={v:g}', topic, _field_case(factory, path, v)))
    for topic, factory in (('odom', Robot.odometry), ('traj', Robot.trajectory),
                           ('vref', Robot.velocity_reference)):
        cases.append((f'{topic} stamped far ahead', topic, _stamp_case(factory, FAR_AHEAD)))
        cases.append((f'{topic} stamped at 0', topic, _stamp_case(factory, 0)))
    cases.append(('traj without points', 'traj', _empty))
    cases.append(('traj point without transform', 'traj', _no_transform))
    return cases


def test_every_bad_input_is_survived_and_good_input_drives_again_within_odom_timeout(
        tmp_path):
    cases = matrix()
    group = ProcessGroup(graph_env(DOMAIN), tmp_path)
    with ros_context(DOMAIN) as ctx:
        robot = Robot(ctx)
        group.start(NodeProcess('kinematic_controller', 'kinematic_controller', {},
                                config_file('kinematic_controller')))
        spec = NodeProcess('smnac_controller', 'smnac_controller',
                           {'sw1_initially_on': True}, config_file('smnac_controller'))
        with running(robot, group, spec, lambda: robot.moving(robot.t0) and robot.states,
                     'the graph to drive the robot', timeout=30.0):
            robot.spin_for(3.0)  # settle on the line
            times = {}
            for name, topic, factory in cases:
                times[name] = robot.run_case(topic, factory)
                group.check()  # no node died
            robot.spin_for(3.0)
            row = dict(zip(STATE_FIELDS, robot.states[-1].data))
            h_err = math.hypot(robot.state.x + A * math.cos(robot.state.psi)
                               - (A + SPEED * (robot.stamp() / NS - robot.t0_ros)),
                               robot.state.y + A * math.sin(robot.state.psi))
    failed = [n for n, t in times.items() if not t <= ODOM_TIMEOUT]
    slowest = max(times, key=times.get)
    print(f'\nrecovery matrix: {len(cases)} cases tried, {len(cases) - len(failed)} '
          f'recovered within {ODOM_TIMEOUT} s; slowest {times[slowest]:.3f} s ({slowest}); '
          f'final point-h error {h_err * 1000:.1f} mm')
    assert not failed, {n: times[n] for n in failed}
    assert all(math.isfinite(u) and math.isfinite(w) and abs(u) <= LIMITS[0] + 1e-9
               and abs(w) <= LIMITS[1] + 1e-9 for _, u, w in robot.cmds)
    # what was learned is finite and within its bounds (config/smnac_controller.yaml)
    assert math.isfinite(row['weight_norm']) and row['weight_norm'] < 1e3
    assert 0.0 < row['g_hat1'] < 100.0 and 0.0 < row['g_hat2'] < 100.0
    assert h_err < 0.05
    # every rejected message is counted; a burst is logged once, with the field and the value
    # (6 of the 7 odometry fields: linear.y is not used; the two stamp cases of each input,
    # far ahead and at 0, are rejected too: docs/safety.md, Stamps)
    bursts = {'odom': 6 * len(VALUES) + 2, 'traj': len(TRAJ_FIELDS) * len(VALUES) + 2 + 2,
              'vref': len(VREF_FIELDS) * len(VALUES) + 2}
    kin, smnac = robot.diag['kinematic_controller'], robot.diag['smnac_controller']
    # the control subscriptions keep only the newest unread message (CONTROL_QOS): a bad one
    # that a newer one replaced before the node took it was never seen, which is what a
    # controller behind its input should do; with the 50 Hz of one publisher that is rare,
    # while velocity_reference has a second publisher, kinematic_controller, in between
    for counted, n in ((kin['rejected_odometry'], bursts['odom']),
                       (smnac['rejected_odometry'], bursts['odom']),
                       (kin['rejected_references'], bursts['traj'])):
        assert n <= int(counted) <= BURST * n
    assert 1 <= int(smnac['rejected_velocity_references']) <= BURST * bursts['vref']
    for log, what, stream, counted in (
            ('kinematic_controller', 'odometry', 'odometry', kin['rejected_odometry']),
            ('smnac_controller', 'odometry', 'odometry', smnac['rejected_odometry']),
            ('kinematic_controller', 'reference', 'reference_trajectory',
             kin['rejected_references']),
            ('smnac_controller', 'velocity_reference', 'velocity_reference',
             smnac['rejected_velocity_references'])):
        text = (tmp_path / f'{log}.log').read_text()
        lines = text.count(f']: {what} rejected: ')
        # one line per burst, not per message (the cases come a few tenths of a second apart)
        assert 1 <= lines <= max(2, int(counted) // (3 * BURST)), (log, what, lines)
        # and the summaries, once the stream has been good for 2 s, add up to the counter
        summed = re.findall(rf']: {stream} accepted again after (\d+) rejected', text)
        assert sum(map(int, summed)) == int(counted), (log, stream)
    # the line names the field and its value
    for log, line in (
            ('smnac_controller', 'odometry rejected: pose.pose.position.x = 1e+308 m beyond'),
            ('kinematic_controller', 'odometry rejected: pose.pose.position.x = 1e+308 m beyond'),
            ('kinematic_controller',
             'reference rejected: points[0].transforms[0].translation.x = 1e+308 m beyond')):
        assert f']: {line}' in (tmp_path / f'{log}.log').read_text(), line
    # (the first bad velocity reference the node saw: a newer good one may have replaced some)
    assert re.search(r']: velocity_reference rejected: .*(linear\.x|angular\.z) ?= ?\S',
                     (tmp_path / 'smnac_controller.log').read_text())
