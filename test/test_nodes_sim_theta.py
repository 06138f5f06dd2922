"""
pioneer_sim publishes the robot's true theta, latched (ROS domain 66).

The test process plays the controllers of a lockstep sim whose robot picks up a payload at
``load_change_time``: a subscriber that joins late still gets the theta in force, a new one
comes right after the step that reaches the payload time, not before, and the robot's motion
(the ground truth) is the model's with the payload from that time on.
"""

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
import pytest
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from ros_harness import running, TestNode

from smnac_ros.core.config import config_file
from smnac_ros.core.messages import odometry_to_state
from smnac_ros.core.model import PIONEER_3DX, PioneerModel
from smnac_ros.graph import graph_env, NodeProcess, ProcessGroup, ros_context
from smnac_ros.nodes.convert import ns_to_time, time_to_ns
from smnac_ros.nodes.pioneer_sim import THETA_LABEL
from smnac_ros.nodes.qos import DATA_QOS, LATCHED_QOS
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

DOMAIN = 66
TOPIC = '/pioneer_sim/true_theta'
#: between two steps of 0.1 s, so that the step that reaches it does not hang on rounding
LOAD_CHANGE = 0.45
ROBOT = PIONEER_3DX
LOADED = PIONEER_3DX.loaded(3.0)  # not the default loaded_theta of config/pioneer_sim.yaml

pytestmark = pytest.mark.timeout(120)


@pytest.fixture(scope='module')
def sim(tmp_path_factory):
    params = {'publish_clock': True, 'lockstep': True, 'cmd_vel_stamped': True,
              'start_paused': True, 'lockstep_timeout': 60.0, 'cmd_timeout': 5.0,
              'theta': list(ROBOT.as_tuple()), 'load_change_time': LOAD_CHANGE,
              'loaded_theta': list(LOADED.as_tuple())}
    group = ProcessGroup(graph_env(DOMAIN), tmp_path_factory.mktemp('theta_logs'))
    with ros_context(DOMAIN) as ctx:
        h = TestNode(ctx, 'test_true_theta', 'pioneer_sim')
        h.odom, h.truth = [], []
        h.node.create_subscription(Odometry, 'odom', h.odom.append, DATA_QOS)
        h.node.create_subscription(Odometry, 'pioneer_sim/ground_truth', h.truth.append, 100)
        h.cmd_pub = h.node.create_publisher(TwistStamped, 'cmd_vel', DATA_QOS)
        h.pause = h.node.create_client(SetBool, 'pioneer_sim/pause')
        spec = NodeProcess('pioneer_sim', 'pioneer_sim', params, config_file('pioneer_sim'))
        with running(h, group, spec, lambda: h.odom and h.pause.service_is_ready(), 'the sim'):
            yield h


COMMAND = (0.2, 0.3)


def _answer(h, stamp_ns):
    cmd = TwistStamped()
    cmd.header.stamp = ns_to_time(stamp_ns)
    cmd.twist.linear.x, cmd.twist.angular.z = COMMAND
    h.cmd_pub.publish(cmd)


def _latest_stamp(h):
    return max(time_to_ns(m.header.stamp) for m in h.odom)


def test_a_late_subscriber_gets_the_true_theta_latched(sim):
    h = sim
    h.spin_for(0.5)  # the sim has been up for a while before anyone subscribes
    got = []
    h.node.create_subscription(Float64MultiArray, TOPIC, got.append, LATCHED_QOS)
    h.spin_until(lambda: got, 5.0, 'the latched true_theta')
    h.spin_for(0.3)
    assert len(got) == 1
    msg = got[0]
    assert tuple(msg.data) == (0.0, *ROBOT.as_tuple())  # in force from t = 0
    assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [(THETA_LABEL, 7, 7)]
    info = h.node.get_publishers_info_by_topic(TOPIC)
    assert len(info) == 1 and info[0].node_name == 'pioneer_sim'
    assert info[0].qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert info[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE


def test_the_true_theta_changes_right_after_the_step_that_reaches_load_change_time(sim):
    h = sim
    got = []  # (message, latest odometry stamp when it came)
    h.node.create_subscription(Float64MultiArray, TOPIC,
                               lambda m: got.append((m, _latest_stamp(h))), LATCHED_QOS)
    h.spin_until(lambda: got, 5.0, 'the latched true_theta')
    assert 'running' in h.call(h.pause, SetBool.Request(data=False)).message
    step = 100_000_000
    # answer steps 0 .. 0.4 s one at a time; the sim then waits at 0.5 s (lockstep_timeout 60)
    for k in range(5):
        h.spin_until(lambda: _latest_stamp(h) >= k * step, 5.0, f'step {k}')
        assert len(got) == 1, f'true_theta changed before {LOAD_CHANGE} s (step {k})'
        _answer(h, k * step)
    h.spin_until(lambda: len(got) == 2, 5.0, 'the changed true_theta')
    h.spin_for(0.3)
    assert [tuple(m.data[1:]) for m, _ in got] == [ROBOT.as_tuple(), LOADED.as_tuple()]
    # in force from the step that reached the payload time, 0.5 s (not from a receive time)
    assert got[1][0].data[0] == pytest.approx(5 * step / 1e9, abs=1e-12)
    assert got[1][0].layout.dim[0].label == THETA_LABEL
    # it came with the step that reached 0.5 s: the sim is still waiting for its command
    assert _latest_stamp(h) == 5 * step
    assert got[1][1] in (4 * step, 5 * step)  # received just before or after that odometry
    # a subscriber joining now gets the loaded robot only
    late = []
    h.node.create_subscription(Float64MultiArray, TOPIC, late.append, LATCHED_QOS)
    h.spin_until(lambda: late, 5.0, 'the latched loaded theta')
    h.spin_for(0.2)
    assert [tuple(m.data) for m in late] == [(0.5, *LOADED.as_tuple())]


def test_from_load_change_time_the_robot_moves_as_the_loaded_model(sim):
    h = sim
    step = 100_000_000
    # the previous test left the sim waiting at 0.5 s; answer 0.5 .. 0.9 s
    for k in range(5, 10):
        h.spin_until(lambda: _latest_stamp(h) >= k * step, 5.0, f'step {k}')
        _answer(h, k * step)
    h.spin_until(lambda: any(time_to_ns(m.header.stamp) == 10 * step for m in h.truth), 5.0,
                 'the ground truth at 1.0 s')
    truth = {time_to_ns(m.header.stamp): odometry_to_state(m)[1] for m in h.truth}
    loaded = PioneerModel(theta=ROBOT, load_change_time=LOAD_CHANGE, loaded_theta=LOADED)
    unloaded = PioneerModel(theta=ROBOT)
    for k in range(11):
        s, m = truth[k * step], loaded.state
        assert (s.x, s.y, s.u, s.omega) == (m.x, m.y, m.u, m.omega), f'step {k}'
        assert s.psi == pytest.approx(m.psi, abs=1e-15)
        if k <= 4:  # before the payload the two models agree ...
            assert (unloaded.state.u, unloaded.state.omega) == (m.u, m.omega)
        if k < 10:
            loaded.step(*COMMAND, 0.1)
            unloaded.step(*COMMAND, 0.1)
    # ... after it the robot moves as the loaded one, not as the one without payload
    assert unloaded.state.t == pytest.approx(1.0, abs=1e-12)
    assert abs(unloaded.state.u - truth[10 * step].u) > 1e-3
