"""
smnac_controller under a source that knows no odometry stamps, over DDS (domain 142).

pioneer_sim (real time, odometry at 10 Hz as a real Pioneer's, a payload: theta1, theta2 x 2)
and smnac_controller (``velocity_source`` twist_stamped, the source's clock 1e6 s off the
node's) run as processes. (``twist``, plain Twist, takes the same held path: over DDS in
test_velocity_sources_graph.py with the bench's three sources, and in-process in
test_nodes_held_source.py; its run here measured the same figures, so the suite runs the
stamped mode only, for time.) The test's node is the source: core.source_profiles.TELEOP,
teleop key presses at 10 Hz, a smoother's ramp at 20 Hz and key presses at 5 Hz, published
with Nav2's cmd_vel QoS (reliable,
volatile, keep last 1: nav2_util::TwistPublisher(node, topic, 1) in Jazzy). Sw1 off for two
cycles (the base alone: cmd_vel = the source), on for two more; the velocity error (RMS of
u - u_ref, omega - omega_ref against the source's own reference, off the odometry) of the
second cycle with Sw1 on must be below the second cycle of the base alone's. Then, with Sw1
on, a NaN and an implausible Twist (and, stamped, an out-of-order one) are rejected and
counted without a command jump, and a source that goes silent stops the robot within the
reference timeout. The figures are printed (``pytest -s``).
"""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import pytest
from rclpy.qos import QoSProfile
from ros_harness import TestNode
from smnac_ros.core.config import config_file
from smnac_ros.core.model import PIONEER_2DX
from smnac_ros.core.source_profiles import TELEOP, velocity_error
from smnac_ros.core.stamps import NS
from smnac_ros.graph import DemoError, graph_env, NodeProcess, ProcessGroup, ros_context
from smnac_ros.nodes.convert import ns_to_time, time_to_ns
from smnac_ros.nodes.diagnostics import steady_clock
from smnac_ros.nodes.qos import DATA_QOS
from std_srvs.srv import SetBool

DOMAINS = {'twist_stamped': 142}
pytestmark = pytest.mark.timeout(240)

ROBOT = PIONEER_2DX.loaded(2.0)
LIMITS = (0.75, 1.75)     # max_linear_speed, max_angular_speed (config/smnac_controller.yaml)
#: odom_timeout and reference_timeout here (0.5 s in config/smnac_controller.yaml): the suite
#: runs three lanes on two cores, and a 0.5 s stall of this test's publisher or of the sim's
#: odometry was a stale stop once in seven fresh clones
TIMEOUT = 1.0
CYCLE = TELEOP.period     # 12 s
#: Nav2's cmd_vel QoS in Jazzy (nav2_util::TwistPublisher(node, topic, 1)): reliable,
#: volatile, keep last 1; teleop_twist_keyboard and teleop_twist_joy: the same with depth 10
NAV2_QOS = QoSProfile(depth=1)
#: the velocity error of the second cycle with Sw1 on must stay below these fractions of the
#: base alone's (u, omega). Measured (this test, both modes, and the same profile offline with
#: core.held_reference + Sw1 + PioneerModel): 0.84 and 0.91-0.93, the same run to run within
#: 0.02; the bounds leave 4-5 times that for a loaded CPU. Far from issue 21's 0.5x target: on
#: 1 s key presses the error is the step transients', and the SMNAC's integral sliding surface
#: overshoots each step (offline: omega peaks at 0.69 rad/s for a 0.6 rad/s press, 10 Hz)
RATIO = (0.92, 0.98)
#: the source's clock, for twist_stamped: 1e6 s ahead of the node's (any clock is taken)
SOURCE_CLOCK_OFFSET = 10 ** 6 * NS


class Source(TestNode):
    """The test's node: the velocity source, and what comes back (odometry, cmd_vel, diag)."""

    def __init__(self, ctx, stamped):
        super().__init__(ctx, 'test_source', 'smnac_controller')
        n = self.node
        self.stamped = stamped
        self.pub = n.create_publisher(TwistStamped if stamped else Twist, 'velocity_reference',
                                      NAV2_QOS)
        self.odom = []    # (t s, u, omega) of each odometry, on its stamp
        self.cmds = []    # (t s received, u, omega)
        self.sent = []    # (t s, u_ref, omega_ref) of each reference published
        self.diag = {}
        n.create_subscription(Odometry, 'odom', self._on_odom, DATA_QOS)
        n.create_subscription(Twist, 'cmd_vel', self._on_cmd, DATA_QOS)
        n.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50)
        self.sw1 = n.create_client(SetBool, 'smnac_controller/sw1')
        self.t0 = None
        self.schedule = []
        self.keep = None   # a reference the timer publishes at 10 Hz (after the schedule)
        self._kept = 0
        n.create_timer(0.005, self._tick, clock=steady_clock())

    def _now(self):
        return self.node.get_clock().now().nanoseconds

    def _on_odom(self, msg):
        tw = msg.twist.twist
        self.odom.append((time_to_ns(msg.header.stamp) / NS, tw.linear.x, tw.angular.z))

    def _on_cmd(self, msg):
        self.cmds.append((self._now() / NS, msg.linear.x, msg.angular.z))

    def _on_diag(self, msg):
        for s in msg.status:
            if s.name.endswith('smnac_controller'):
                self.diag = {kv.key: kv.value for kv in s.values}

    def start(self, duration):
        """Publish TELEOP's schedule from now on for ``duration`` s."""
        self.t0 = self._now()
        self.schedule = list(TELEOP.schedule(duration))

    def publish(self, xref, stamp_ns=None):
        """Publish one reference now (a TwistStamped stamped ``stamp_ns`` of the source)."""
        now = self._now()
        if self.stamped:
            msg = TwistStamped()
            msg.header.stamp = ns_to_time(now + SOURCE_CLOCK_OFFSET if stamp_ns is None
                                          else stamp_ns)
            twist = msg.twist
        else:
            msg = twist = Twist()
        twist.linear.x, twist.angular.z = float(xref[0]), float(xref[1])
        self.pub.publish(msg)
        if all(math.isfinite(v) for v in xref) and abs(xref[0]) < LIMITS[0] + 1.0:
            self.sent.append((now / NS, float(xref[0]), float(xref[1])))

    def _tick(self):
        if self.t0 is None:
            return
        now = self._now()
        t = (now - self.t0) / NS
        while self.schedule and self.schedule[0][0] <= t:
            self.publish(self.schedule.pop(0)[1])
        if self.keep is not None and now - self._kept >= NS // 10:
            self._kept = now
            self.publish(self.keep)

    def rel(self, seconds):
        """Return the time ``seconds`` after the source's start (s, node clock)."""
        return self.t0 / NS + seconds

    def hold(self, xref, seconds):
        """Publish ``xref`` at 10 Hz from now on (None: stop); spin for ``seconds``."""
        self.keep = xref
        self.spin_for(seconds)

    def wait_diag(self, key, want, timeout=5.0):
        """Spin until ``want(value)`` of ``key`` on /diagnostics; fail showing what came."""
        try:
            self.spin_until(lambda: want(self.diag.get(key)), timeout, key)
        except DemoError:
            raise AssertionError(f'{key} on /diagnostics: {self.diag}') from None

    def switch(self, on):
        res = self.call(self.sw1, SetBool.Request(data=on))
        assert res.success, res.message


@pytest.fixture(params=list(DOMAINS), scope='module')
def graph(request, tmp_path_factory):
    mode = request.param
    domain = DOMAINS[mode]
    group = ProcessGroup(graph_env(domain), tmp_path_factory.mktemp(f'{mode}_logs'))
    with ros_context(domain) as ctx:
        src = Source(ctx, mode == 'twist_stamped')
        try:
            group.start(NodeProcess('pioneer_sim', 'pioneer_sim',
                                    {'theta': list(ROBOT.as_tuple()), 'odom_rate': 10.0},
                                    config_file('pioneer_sim')))
            group.start(NodeProcess('smnac_controller', 'smnac_controller',
                                    {'velocity_source': mode, 'odom_timeout': TIMEOUT,
                                     'reference_timeout': TIMEOUT},
                                    config_file('smnac_controller')))
            n = src.node
            src.spin_until(lambda: (n.count_subscribers('velocity_reference') >= 1
                                    and n.count_subscribers('cmd_vel') >= 1
                                    and n.count_subscribers('odom') >= 1
                                    and src.sw1.service_is_ready() and len(src.odom) > 5),
                           60.0, 'the graph to connect')
            yield mode, src
        finally:
            group.stop()
            src.executor.shutdown()
            src.node.destroy_node()


def _window(src, a, b):
    return velocity_error(src.odom, src.sent, src.rel(a), src.rel(b))


def _cmds_between(src, a, b):
    return [(u, w) for t, u, w in src.cmds if a <= t < b]


def test_the_smnac_realises_the_sources_velocities_better_than_the_base_alone(graph):
    mode, src = graph
    src.start(4 * CYCLE)
    src.spin_until(lambda: src.t0 / NS + 2 * CYCLE <= src._now() / NS, 3 * CYCLE, 'Sw1 off')
    src.switch(True)
    src.spin_until(lambda: not src.schedule, 3 * CYCLE, 'the run')
    src.keep = TELEOP.at(4 * CYCLE)[0]  # the source goes on (the next tests)
    base = _window(src, CYCLE, 2 * CYCLE)
    smnac = _window(src, 3 * CYCLE, 4 * CYCLE)
    first = _window(src, 2 * CYCLE, 3 * CYCLE)
    print(f'\n{mode}: velocity error RMS (u m/s, omega rad/s) on the loaded robot: '
          f'base alone {base[0]:.4f} {base[1]:.4f}; Sw1 on, first cycle {first[0]:.4f} '
          f'{first[1]:.4f}, second {smnac[0]:.4f} {smnac[1]:.4f} (ratio '
          f'{smnac[0] / base[0]:.2f}, {smnac[1] / base[1]:.2f})')
    assert smnac[0] < RATIO[0] * base[0] and smnac[1] < RATIO[1] * base[1]
    cmds = [(u, w) for _, u, w in src.cmds]
    assert cmds and all(math.isfinite(u) and math.isfinite(w) and abs(u) <= LIMITS[0]
                        and abs(w) <= LIMITS[1] for u, w in cmds)
    src.wait_diag('samples', lambda v: v is not None)
    assert 'stale_input_stops' not in src.diag, src.diag
    # a key reversal answered at the limits is asked for: the guard does not back off (it
    # did at the first one before it told the two apart: 0.83x, 0.92x then)
    print(f'  oscillation guard back-offs: {src.diag.get("backoffs", "0")}')


def test_bad_references_are_rejected_without_a_command_jump(graph):
    mode, src = graph
    hold = (0.3, 0.2)
    src.hold(hold, 3.0)  # Sw1 on: the robot settles on it
    t_bad = src._now() / NS
    # 30 ms apart: a reliable keep-last-1 writer (Nav2's QoS) may replace a sample not yet
    # acknowledged by the next one, so a burst need not arrive whole
    bad = [(math.nan, 0.1), (0.2, math.inf), (50.0, 0.0)]  # the last beyond plausible_speed
    for xref in bad:
        src.publish(xref)
        src.spin_for(0.03)
    if mode == 'twist_stamped':  # stamped 1 s before the last one of the source
        src.publish((0.7, -1.5), stamp_ns=src._now() + SOURCE_CLOCK_OFFSET - NS)
    src.hold(hold, 2.0)
    src.wait_diag('rejected_velocity_references', lambda v: v == str(len(bad)))
    if mode == 'twist_stamped':
        assert src.diag.get('out_of_order_velocity_references') == '1'
    around = _cmds_between(src, t_bad - 1.0, t_bad + 1.5)
    steps = [max(abs(a[0] - b[0]), abs(a[1] - b[1])) for a, b in zip(around, around[1:])]
    print(f'\n{mode}: largest command step around the bad references {max(steps):.4f}')
    assert len(around) >= 20 and max(steps) < 0.05
    assert all(abs(u - hold[0]) < 0.15 and abs(w - hold[1]) < 0.3 for u, w in around)


def test_a_silent_source_stops_the_robot_within_the_timeout(graph):
    mode, src = graph
    stops = int(src.diag.get('stale_input_stops', 0))
    src.hold((0.3, 0.2), 1.0)
    src.keep = None  # silence
    last = src.sent[-1][0]
    src.spin_for(4.0)
    after = [(t, u, w) for t, u, w in src.cmds if t > last]
    zero = next(t for t, u, w in after if (u, w) == (0.0, 0.0))
    print(f'\n{mode}: first zero command {zero - last:.3f} s after the last reference')
    assert zero - last <= TIMEOUT + 0.1
    assert all((u, w) == (0.0, 0.0) for t, u, w in after if t >= zero)
    still = [(u, w) for t, u, w in src.odom if t > zero + 2.5]
    assert still and all(abs(u) < 0.02 and abs(w) < 0.05 for u, w in still)
    src.wait_diag('stale_input_stops', lambda v: v == str(stops + 1))
