"""
Carry-over through the node: a learned state goes in at start and comes back out (domain 67).

smnac_controller starts from a state learned offline on the ellipse (``initial_state_file``),
drives with it, and ``save_state`` writes it back; a separate process over real DDS.
"""

import json

from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest

from ros_harness import running, TestNode
from smnac_ros.core.config import config_file
from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.model import PIONEER_2DX, RobotState
from smnac_ros.core.trajectory import ellipse
from smnac_ros.graph import graph_env, NodeProcess, ProcessGroup, ros_context
from smnac_ros.nodes.convert import ns_to_time, state_to_odometry
from smnac_ros.nodes.diagnostics import steady_clock
from smnac_ros.nodes.qos import DATA_QOS
from smnac_ros.nodes.smnac_controller import STATE_FIELDS
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

DOMAIN = 67

pytestmark = pytest.mark.timeout(120)


class Harness(TestNode):
    """Plays the robot and the kinematic controller at 20 Hz; keeps the controller's state."""

    def __init__(self, ctx):
        super().__init__(ctx, 'test_carry_over', 'smnac_controller')
        n = self.node
        self.odom_pub = n.create_publisher(Odometry, 'odom', DATA_QOS)
        self.ref_pub = n.create_publisher(TwistStamped, 'velocity_reference', DATA_QOS)
        self.states = []
        self.cmds = []
        n.create_subscription(Float64MultiArray, 'smnac_controller/state', self.states.append,
                              DATA_QOS)
        n.create_subscription(Twist, 'cmd_vel', self.cmds.append, DATA_QOS)
        self.save_client = n.create_client(Trigger, 'smnac_controller/save_state')
        n.create_timer(0.05, self._publish, clock=steady_clock())

    def _publish(self):
        stamp = self.node.get_clock().now().nanoseconds
        self.odom_pub.publish(state_to_odometry(RobotState(u=0.2, omega=0.1), stamp))
        ref = TwistStamped()
        ref.header.stamp = ns_to_time(stamp)
        ref.twist.linear.x, ref.twist.angular.z = 0.21, 0.1
        self.ref_pub.publish(ref)


@pytest.fixture(scope='module')
def trained(tmp_path_factory):
    """Return a state learned offline on the ellipse by the loaded 2DX, as the paper trains."""
    path = tmp_path_factory.mktemp('carry') / 'ellipse.json'
    res = simulate(Scenario(robot_theta=PIONEER_2DX.loaded(2.0), trajectory=ellipse(),
                            duration=80.0), keep_controller=True)
    res.controller.save_state(path)
    return path, json.loads(path.read_text())


def test_the_node_starts_from_a_trained_state_and_saves_it_back(trained, tmp_path):
    path, learned = trained
    # what the ellipse taught is not the nominal start
    assert np.linalg.norm(learned['theta_f']) > 0.1
    assert not np.allclose(learned['theta_g'], PIONEER_2DX.g, rtol=0.05)
    logs = tmp_path / 'logs'
    logs.mkdir()
    group = ProcessGroup(graph_env(DOMAIN), logs)
    saved = tmp_path / 'saved.json'
    with ros_context(DOMAIN) as ctx:
        h = Harness(ctx)
        spec = NodeProcess('smnac_controller', 'smnac_controller',
                           {'initial_state_file': str(path), 'adapt': False,
                            'sw1_initially_on': True, 'state_file': str(saved)},
                           config_file('smnac_controller'))
        with running(h, group, spec,
                     lambda: len(h.states) > 10 and h.save_client.service_is_ready(),
                     'the controller to run from the trained state'):
            row = dict(zip(STATE_FIELDS, h.states[-1].data))
            # it drives with what was learned: g^ and |theta_f| of the file, exactly
            assert (row['g_hat1'], row['g_hat2']) == pytest.approx(learned['theta_g'], abs=1e-12)
            assert row['weight_norm'] == pytest.approx(np.linalg.norm(learned['theta_f']),
                                                       abs=1e-12)
            assert all(np.isfinite([c.linear.x, c.angular.z]).all() for c in h.cmds)
            res = h.call(h.save_client, Trigger.Request())
            assert res.success, res.message
    back = json.loads(saved.read_text())
    for key in ('theta_f', 'theta_g', 'c', 'zeta', 'kp', 'ki'):
        assert np.array_equal(back[key], learned[key]), key
