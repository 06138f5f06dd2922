"""
smnac_controller's runtime gain updates, in-process (a private rclpy Context, no traffic).

The node's callbacks are driven directly with messages; what is checked is what the rebuilt
SMNAC keeps: the learned state always, the least squares' information unless the regression
itself changes (nominal_theta, model_prior, a speed limit).
"""

from geometry_msgs.msg import TwistStamped
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter

from smnac_ros.core.model import RobotState
from smnac_ros.nodes.convert import ns_to_time, state_to_odometry
from smnac_ros.nodes.smnac_controller import SmnacControllerNode


@pytest.fixture
def node():
    ctx = Context()
    rclpy.init(context=ctx, domain_id=230)  # no traffic: the callbacks are called directly
    n = SmnacControllerNode(context=ctx,
                            parameter_overrides=[Parameter('sw1_initially_on', value=True)])
    try:
        yield n
    finally:
        n.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _drive(node, samples=60, t0=0):
    for k in range(samples):
        stamp = 10 ** 9 + (t0 + k) * 20_000_000
        u = 0.2 + 0.05 * np.sin(0.3 * k)
        node._on_odom(state_to_odometry(RobotState(u=u, omega=0.1 * np.cos(0.2 * k)), stamp))
        ref = TwistStamped()
        ref.header.stamp = ns_to_time(stamp)
        ref.twist.linear.x, ref.twist.angular.z = 0.22, 0.12
        node._on_reference(ref)


@pytest.mark.parametrize('name, value, keeps', [
    ('lambda', [2.0, 2.0], True),
    ('prediction_memory', 30.0, True),
    ('nominal_theta', [0.3, 0.3, -0.0005, 1.0, 0.003, 1.1], False),
    ('model_prior', False, False),
    ('max_linear_speed', 0.7, False),
])
def test_a_gain_update_keeps_the_learning_and_the_information_unless_the_regression_changes(
        node, name, value, keeps):
    _drive(node)
    before = node.controller.state_dict()
    assert 'R' in before  # the least squares has started
    res = node.set_parameters([Parameter(name, value=value)])[0]
    assert res.successful, res.reason
    after = node.controller.state_dict()
    assert np.array_equal(after['theta_f'], before['theta_f'])
    assert np.array_equal(after['theta_g'], before['theta_g'])
    if keeps:
        assert np.array_equal(after['R'], before['R'])
        assert np.array_equal(after['eps2'], before['eps2'])
    else:
        assert 'R' not in after
    _drive(node, t0=100)  # and it goes on controlling
    assert 'R' in node.controller.state_dict()
