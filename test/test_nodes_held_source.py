"""
smnac_controller's held modes (``velocity_source`` twist, twist_stamped), in-process.

The node is built with real rclpy in a private Context (domain 230, no traffic: the callbacks
are called directly and the publishers are recorders), on sim time whose clock the test sets
to each odometry sample's stamp. The source publishes at its own rate, unpaired with the
odometry: the node computes on each odometry sample with the newest reference held.
"""

import math

from conftest import ros_imports
import numpy as np
import pytest
with ros_imports():  # in-process nodes: rclpy, the messages and the nodes' modules
    from geometry_msgs.msg import Twist, TwistStamped
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from rclpy.qos import (
        DurabilityPolicy,
        qos_check_compatible,
        QoSCompatibility,
        QoSProfile,
        ReliabilityPolicy,
    )
    from rclpy.time import Time
    from ros_harness import Recorder
    from smnac_ros.nodes.convert import ns_to_time, state_to_odometry
    from smnac_ros.nodes.qos import CONTROL_QOS
    from smnac_ros.nodes.smnac_controller import SmnacControllerNode, STATE_FIELDS
    from std_srvs.srv import SetBool

from smnac_ros.core.errors import ConfigError
from smnac_ros.core.model import RobotState
from smnac_ros.core.stamps import NS

pytestmark = pytest.mark.no_ros

DOMAIN = 230           # NO_TRAFFIC_DOMAIN of conftest.py: the callbacks are called directly
LIMITS = (0.75, 1.75)  # max_linear_speed, max_angular_speed (SmnacConfig's defaults)
ODOM = NS // 10        # 10 Hz odometry
T0 = 100 * NS          # stamp of the first odometry (sim time)
TIMEOUT = 0.5          # reference_timeout, odom_timeout (the defaults)


@pytest.fixture
def make():
    """Give a builder of smnac_controllers with ``params``, each in its own context."""
    made = []

    def build(**params):
        ctx = Context()
        rclpy.init(context=ctx, domain_id=DOMAIN)
        overrides = [Parameter('use_sim_time', value=True)]
        overrides += [Parameter(k, value=v) for k, v in params.items()]
        node = SmnacControllerNode(context=ctx, parameter_overrides=overrides)
        node._cmd_pub = Recorder()
        node._state_pub = Recorder()
        made.append((node, ctx))
        return node

    yield build
    for node, ctx in made:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _twist(xref, stamp=None):
    """Return ``xref`` as a Twist, or as a TwistStamped stamped ``stamp`` (ns)."""
    if stamp is None:
        msg = Twist()
        msg.linear.x, msg.angular.z = map(float, xref)
        return msg
    msg = TwistStamped()
    msg.header.stamp = ns_to_time(stamp)
    msg.twist.linear.x, msg.twist.angular.z = map(float, xref)
    return msg


class Run:
    """
    A robot following the commands with a first-order lag, and a source at its own rate.

    ``source(t)`` gives the source's reference at ``t`` (s from T0); it publishes every
    ``1 / rate`` s on the sim clock, between the odometry samples.
    """

    def __init__(self, node, source, rate=20.0, stamp=None):
        self.node = node
        self.source = source
        self.period = int(NS / rate)
        self.next_ns = T0
        self.x = (0.0, 0.0)
        self.t_ns = T0
        self.stamp = stamp  # stamp(t_ns) of a twist_stamped source; None: plain Twist
        self.sent = []      # (t_ns, xref) of each reference published
        self.speak = True

    def odometry(self):
        node = self.node
        cmds = _cmds(node)
        if cmds:
            self.x = tuple(a + 0.3 * (b - a) for a, b in zip(self.x, cmds[-1]))
        node.get_clock().set_ros_time_override(Time(nanoseconds=self.t_ns))
        node._on_odom(state_to_odometry(RobotState(u=self.x[0], omega=self.x[1]), self.t_ns))

    def run(self, seconds):
        end = self.t_ns + int(seconds * NS)
        while self.t_ns < end:
            while self.next_ns <= self.t_ns + ODOM:  # the source's messages of this interval
                if self.speak:
                    self.node.get_clock().set_ros_time_override(Time(nanoseconds=self.next_ns))
                    xref = self.source((self.next_ns - T0) / NS)
                    stamp = None if self.stamp is None else self.stamp(self.next_ns)
                    self.node._on_held_reference(_twist(xref, stamp))
                    self.sent.append((self.next_ns, xref))
                self.next_ns += self.period
            self.t_ns += ODOM
            self.odometry()


def _cmds(node):
    twists = (getattr(m, 'twist', m) for m in node._cmd_pub.messages)
    return [(t.linear.x, t.angular.z) for t in twists]


def _rows(node):
    return [dict(zip(STATE_FIELDS, m.data)) for m in node._state_pub.messages]


def _sw1(node, on):
    res = node._on_sw1(SetBool.Request(data=on), SetBool.Response())
    assert res.success, res.message


def _steps(t, beyond=False):
    """Teleop-like key presses: a new (u, omega) every 1.5 s (one beyond the limits)."""
    seq = ((0.3, 0.0), (0.3, 0.6), (0.0, 0.0), (0.5, -0.5),
           (0.9, 2.5) if beyond else (0.5, 0.5), (0.0, 1.0))
    return seq[int(t // 1.5) % len(seq)]


def _within_limits(cmds):
    return all(math.isfinite(u) and math.isfinite(w) and abs(u) <= LIMITS[0] + 1e-12
               and abs(w) <= LIMITS[1] + 1e-12 for u, w in cmds)


def test_an_unknown_velocity_source_is_refused_naming_the_choices(make):
    with pytest.raises(ConfigError, match='one of kinematic, twist, twist_stamped'):
        make(velocity_source='cmd_vel')


@pytest.mark.parametrize('value', [-0.1, 50.0])
def test_reference_time_constant_out_of_range_is_refused(make, value):
    with pytest.raises(ConfigError, match='reference_time_constant'):
        make(velocity_source='twist', reference_time_constant=value)


def test_sw1_off_sends_the_source_itself_within_the_limits(make):
    node = make(velocity_source='twist')
    run = Run(node, lambda t: _steps(t, beyond=True), rate=20.0)
    run.odometry()
    assert _cmds(node) == []  # no reference yet: cmd_vel is left to others
    run.run(9.0)
    cmds = _cmds(node)
    assert len(cmds) == 90 and _within_limits(cmds)
    # each command is the newest reference the source sent before its odometry, clipped
    sent = dict(run.sent)
    for row, cmd in zip(_rows(node), cmds):
        newest = max(t for t in sent if t <= T0 + round((row['t'] - T0 / NS) * NS) + 1000)
        want = tuple(min(max(v, -lim), lim) for v, lim in zip(sent[newest], LIMITS))
        assert cmd == pytest.approx(want, abs=1e-12)
    assert node._diag.counters.get('clipped_commands', 0) > 0  # the (0.9, 2.5) press


@pytest.mark.parametrize('rate', [5.0, 10.0, 20.0])
def test_sw1_on_mid_run_tracks_the_shaped_reference_within_the_limits(make, rate):
    node = make(velocity_source='twist', reference_time_constant=0.1)
    run = Run(node, _steps, rate=rate)
    run.run(4.0)
    _sw1(node, True)
    run.run(12.0)
    cmds, rows = _cmds(node), _rows(node)
    assert _within_limits(cmds) and len(cmds) == 160
    on = [r for r in rows if r['sw1'] == 1.0]
    assert len(on) == 120 and all(math.isfinite(r['S1']) for r in on)
    # the state's reference is the shaped one: after a key press it moves towards the new
    # value over tau_m instead of stepping there
    refs = np.array([(r['u_ref'], r['omega_ref']) for r in on])
    jumps = np.abs(np.diff(refs, axis=0)).max(axis=0)
    assert jumps[1] < 0.7 * 1.1  # the largest omega step (1.1 rad/s) not taken at once
    # no command before the switch blends from the last one: the first with Sw1 on equals it
    k = next(i for i, r in enumerate(rows) if r['sw1'] == 1.0)
    assert cmds[k] == pytest.approx(cmds[k - 1], abs=1e-12)


def test_a_stale_source_stops_the_robot_and_its_old_reference_never_comes_back(make):
    node = make(velocity_source='twist', sw1_initially_on=True)
    run = Run(node, lambda t: (0.3, 0.2))
    run.run(3.0)
    assert _cmds(node)[-1] != (0.0, 0.0)
    run.speak = False
    run.run(1.0)
    cmds = _cmds(node)
    stopped = [i for i, c in enumerate(cmds) if i >= 30 and c == (0.0, 0.0)]
    # the last reference came at 3.0 s: every sample more than 0.5 s after it is a stop
    assert stopped and stopped[0] <= 30 + int(TIMEOUT * 10) + 1
    assert all(c == (0.0, 0.0) for c in cmds[stopped[0]:])
    assert node._diag.counters['stale_input_stops'] == 1
    assert node._source.held.raw is None  # cleared
    # a longer timeout would make the old reference fresh again: it must not drive the robot
    assert node.set_parameters([Parameter('reference_timeout', value=30.0)])[0].successful
    n = len(_cmds(node))
    run.run(1.0)
    assert all(c == (0.0, 0.0) for c in _cmds(node)[n:])
    # the source speaks again: the robot moves again
    run.speak = True
    run.run(2.0)
    assert _cmds(node)[-1] != (0.0, 0.0)


def test_stale_odometry_stops_the_robot_through_the_watchdog(make):
    node = make(velocity_source='twist')
    run = Run(node, lambda t: (0.3, 0.2))
    run.run(2.0)
    n = len(_cmds(node))
    node.get_clock().set_ros_time_override(Time(nanoseconds=run.t_ns + NS))
    node._on_held_reference(_twist((0.3, 0.2)))
    node._watchdog()  # 1 s after the last tick: a stalled process, queued odometry first
    assert _cmds(node)[n:] == []
    node._watchdog()  # the next tick judges
    assert _cmds(node)[n:] == [(0.0, 0.0)]
    assert 'odometry' in node._stale


@pytest.mark.parametrize('bad', [(math.nan, 0.1), (0.2, math.inf), (50.0, 0.0)])
def test_a_non_finite_or_implausible_twist_is_rejected_without_a_command_jump(make, bad):
    node = make(velocity_source='twist', sw1_initially_on=True)
    clean = make(velocity_source='twist', sw1_initially_on=True)
    runs = [Run(n, lambda t: (0.3, 0.2)) for n in (node, clean)]
    for r in runs:
        r.run(3.0)
    node._on_held_reference(_twist(bad))
    assert node._diag.counters['rejected_velocity_references'] == 1
    assert node._source.held.raw == (0.3, 0.2)
    for r in runs:
        r.run(1.0)
    # the rejected one changed nothing: the commands are the clean run's, bit for bit
    assert len(_cmds(node)) == 40 and _cmds(node) == _cmds(clean)
    assert _within_limits(_cmds(node))


def test_twist_stamped_drops_an_older_stamp_and_takes_any_clock(make):
    node = make(velocity_source='twist_stamped', cmd_vel_stamped=True)
    # the source's clock is 1e6 s ahead of the node's: its stamps are for order only
    run = Run(node, lambda t: (0.3, 0.2), rate=20.0, stamp=lambda t_ns: t_ns + 10 ** 6 * NS)
    run.run(2.0)
    assert 'rejected_velocity_references' not in node._diag.counters
    msg = node._cmd_pub.messages[-1]
    assert msg.twist.linear.x == pytest.approx(0.3)
    # cmd_vel carries the odometry's stamp
    assert msg.header.stamp.sec * NS + msg.header.stamp.nanosec == run.t_ns
    last = node._source.last_stamp_ns
    node._on_held_reference(_twist((0.7, -1.0), last - 1))  # older: dropped, counted
    assert node._diag.counters['out_of_order_velocity_references'] == 1
    assert node._source.held.raw == (0.3, 0.2)
    node._on_held_reference(_twist((0.1, 0.0), last))  # the same stamp: taken
    assert node._source.held.raw == (0.1, 0.0)
    run.t_ns += ODOM
    run.odometry()
    assert node._cmd_pub.messages[-1].twist.linear.x == pytest.approx(0.1)


def test_reference_time_constant_changes_at_runtime_and_a_bad_value_is_refused(make):
    node = make(velocity_source='twist', max_linear_acceleration=0.3)
    assert node._source.shaping.accel_limits == (0.3, 0.0)
    assert node.set_parameters([Parameter('reference_time_constant', value=0.3)])[0].successful
    assert node._source.shaping.time_constant == 0.3
    res = node.set_parameters([Parameter('reference_time_constant', value=-1.0)])[0]
    assert not res.successful and node._source.shaping.time_constant == 0.3
    # a rebuilt SMNAC with other acceleration limits shapes within them
    assert node.set_parameters([Parameter('max_linear_acceleration', value=0.5)])[0].successful
    assert node._source.shaping.accel_limits == (0.5, 0.0)


def test_the_kinematic_default_still_subscribes_twist_stamped(make):
    node = make()
    assert node._source is None
    types = {t for name, t in ((s.topic_name, s.msg_type) for s in node.subscriptions)
             if name.endswith('velocity_reference')}
    assert types == {TwistStamped}


def test_a_repeated_odometry_is_answered_again_in_a_held_mode(make):
    # a lockstep sim waiting for its command sends the same step again: the odometry is the
    # step in a held mode, so the node answers it with the same command, counted
    node = make(velocity_source='twist', sw1_initially_on=True)
    run = Run(node, lambda t: (0.3, 0.2))
    run.run(2.0)
    n = len(_cmds(node))
    node._on_odom(state_to_odometry(RobotState(u=run.x[0], omega=run.x[1]), run.t_ns))
    assert len(_cmds(node)) == n + 1 and _cmds(node)[-1] == _cmds(node)[-2]
    assert node._diag.counters['repeated_steps'] == 1


#: what the sources of docs/graph.md publish cmd_vel with: Nav2 Jazzy's
#: nav2_util::TwistPublisher(node, topic, 1) and twist_mux's QoS(KeepLast(1)) (reliable,
#: volatile, keep last 1), teleop_twist_keyboard's and teleop_twist_joy's depth 10
SOURCE_QOS = {
    'nav2': QoSProfile(depth=1),
    'twist_mux': QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.VOLATILE),
    'teleop': QoSProfile(depth=10),
    'transient local': QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL),
}


@pytest.mark.parametrize('source', SOURCE_QOS)
def test_the_velocity_reference_subscription_matches_the_sources(source):
    compatible, why = qos_check_compatible(SOURCE_QOS[source], CONTROL_QOS)
    assert compatible != QoSCompatibility.ERROR, why


def test_a_best_effort_source_does_not_match_as_docs_graph_md_says():
    best_effort = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    assert qos_check_compatible(best_effort, CONTROL_QOS)[0] == QoSCompatibility.ERROR
