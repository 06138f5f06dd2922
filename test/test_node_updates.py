"""
smnac_controller's runtime updates, in-process (a private rclpy Context, no traffic).

The node's callbacks are driven directly with messages; what is checked is what the rebuilt
SMNAC keeps after a gain update (the learned state always, the least squares' information
unless the regression itself changes: nominal_theta, model_prior, a speed limit), that
``adapt: false`` freezes what was learned while the node goes on controlling, and that a new
``switch_blend_time`` is the blend of the next switch. The commands are taken where the node
publishes them. And nodes/params.py's declare_params: a wrong start value names the type.
"""

from conftest import ros_imports
import numpy as np
import pytest
with ros_imports():  # in-process nodes: rclpy, the messages and the nodes' modules
    from geometry_msgs.msg import TwistStamped
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from rclpy.time import Time
    from ros_harness import Recorder
    from smnac_ros.nodes.convert import ns_to_time, state_to_odometry
    from smnac_ros.nodes.params import declare_params, Param
    from smnac_ros.nodes.smnac_controller import SmnacControllerNode, STATE_FIELDS
    from std_srvs.srv import SetBool

from smnac_ros.core.errors import ConfigError
from smnac_ros.core.model import RobotState

pytestmark = pytest.mark.no_ros

XREF = (0.22, 0.12)   # the velocity reference _drive sends
PERIOD = 0.02         # of _drive's samples (s)
#: what the SMNAC learns (core.smnac.Smnac.state_dict)
LEARNED = ('theta_f', 'theta_g', 'c', 'zeta', 'kp', 'ki')


@pytest.fixture
def node():
    ctx = Context()
    rclpy.init(context=ctx, domain_id=230)  # no traffic: the callbacks are called directly
    # sim time, its clock set to each sample's stamp by _drive (the node rejects stamps far
    # from its clock)
    # _drive's odometry ignores the commands, which swing from limit to limit once the SMNAC
    # has learned from it: the oscillation guard (which acts while adapt is false too) off;
    # and a robot that does not answer its command drives g^ down: the bound guard off
    n = SmnacControllerNode(context=ctx,
                            parameter_overrides=[Parameter('sw1_initially_on', value=True),
                                                 Parameter('use_sim_time', value=True),
                                                 Parameter('oscillation_guard', value=0.0),
                                                 Parameter('bound_guard', value=False)])
    try:
        yield n
    finally:
        n.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _drive(node, samples=60, t0=0):
    for k in range(samples):
        stamp = 10 ** 9 + (t0 + k) * 20_000_000
        node.get_clock().set_ros_time_override(Time(nanoseconds=stamp))
        u = 0.2 + 0.05 * np.sin(0.3 * k)
        node._on_odom(state_to_odometry(RobotState(u=u, omega=0.1 * np.cos(0.2 * k)), stamp))
        ref = TwistStamped()
        ref.header.stamp = ns_to_time(stamp)
        ref.twist.linear.x, ref.twist.angular.z = XREF
        node._on_reference(ref)


def _learned(node):
    d = node.controller.state_dict()
    return {key: np.array(d[key]) for key in LEARNED}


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


def test_adapt_false_freezes_what_was_learned_while_the_node_goes_on_controlling(node):
    node._state_pub = states = Recorder()
    _drive(node)
    learning = _learned(node)
    _drive(node, samples=20, t0=60)
    assert any(not np.array_equal(_learned(node)[k], learning[k]) for k in LEARNED)
    assert node.set_parameters([Parameter('adapt', value=False)])[0].successful
    frozen = _learned(node)
    states.messages.clear()
    _drive(node, t0=80)
    for key in LEARNED:
        assert np.array_equal(_learned(node)[key], frozen[key]), key
    # it controlled all along (Sw1 on: the SMNAC's commands), and the state rows say frozen
    rows = [dict(zip(STATE_FIELDS, m.data)) for m in states.messages]
    assert len(rows) == 60 and all(r['sw1'] == 1.0 and r['adapted'] == 0.0 for r in rows)
    assert all(np.isfinite([r['u_cmd'], r['omega_cmd']]).all() for r in rows)
    assert node.set_parameters([Parameter('adapt', value=True)])[0].successful
    _drive(node, samples=20, t0=140)
    assert any(not np.array_equal(_learned(node)[k], frozen[k]) for k in LEARNED)


def test_the_bound_guard_fires_in_the_node_and_the_state_row_says_so():
    # the node with its defaults but the oscillation guard: _drive's odometry does not answer
    # the command, which drives g^ down to bound_guard_g; the guard freezes the SMNAC (the
    # node's own branch that names it in a warning) and backed_off goes to 1
    ctx = Context()
    rclpy.init(context=ctx, domain_id=230)
    n = SmnacControllerNode(context=ctx,
                            parameter_overrides=[Parameter('sw1_initially_on', value=True),
                                                 Parameter('use_sim_time', value=True),
                                                 Parameter('oscillation_guard', value=0.0)])
    try:
        n._state_pub = states = Recorder()
        warned = []  # which warning the node chose: (bound, swing)
        chosen = n._backoff_warning
        n._backoff_warning = lambda t, b, s, learned: warned.append((b, s)) or chosen(
            t, b, s, learned)
        _drive(n, samples=600)
        assert warned == [(True, False)]
        assert n.controller.learned.bound_hits == 1.0 and n._bound_hits == 1.0
        # at the bound (g^ drifting, not halving within a second): not the swing trigger
        assert n.controller.learned.swing_hits == 0.0 and n._swing_hits == 0.0
        rows = [dict(zip(STATE_FIELDS, m.data)) for m in states.messages]
        assert rows[0]['backed_off'] == 0.0 and rows[-1]['backed_off'] == 1.0
        assert n._diag.counters.get('backoffs') == 1
        # the rows carry the band's correlation, the controller's own
        corr = [(r['band_corr1'], r['band_corr2']) for r in rows]
        assert all(-1.0 <= c <= 1.0 for pair in corr for c in pair)
        assert min(min(pair) for pair in corr) < -0.9  # a deaf base: the command answers it
        assert corr[-1] == n.controller.band_correlation
        # each trigger's warning says what it did
        learned = n.controller.learned
        bound = n._backoff_warning(12.5, True, False, learned)
        swing = n._backoff_warning(12.5, True, True, learned)
        assert 'drove g^ down to 0.5' in bound and 'returns over 1 s' in bound
        assert 'band_corr' in swing and 'moved against each other' in swing
        assert 'passing the reference for 2 s' in swing and 't=12.500 s' in swing
    finally:
        n.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_a_runtime_switch_blend_time_is_the_blend_of_the_next_switch(node):
    blend = 0.25   # s; the default is 1.0 (config/smnac_controller.yaml)
    node._cmd_pub = cmds = Recorder()
    _drive(node, samples=30)
    assert node.set_parameters([Parameter('switch_blend_time', value=blend)])[0].successful
    last = (cmds.messages[-1].linear.x, cmds.messages[-1].angular.z)
    res = node._on_sw1(SetBool.Request(data=False), SetBool.Response())
    assert res.success, res.message
    cmds.messages.clear()
    _drive(node, samples=16, t0=30)
    # Sw1 off: the target is x_ref; the blend (core.switch.Sw1) starts at the next step from
    # the last command and reaches x_ref linearly in switch_blend_time: after k steps,
    # cmd = last + r (x_ref - last), r = min(k dt / blend, 1)
    assert max(abs(a - b) for a, b in zip(last, XREF)) > 1e-3   # a blend one can see
    for k, msg in enumerate(cmds.messages):
        r = min(k * PERIOD / blend, 1.0)
        expected = [b + r * (x - b) for b, x in zip(last, XREF)]
        assert (msg.linear.x, msg.angular.z) == pytest.approx(expected, abs=1e-9), k
    assert f'over {blend:g} s' in res.message, res.message


@pytest.mark.parametrize('param, given, expected', [
    (Param('names', Parameter.Type.STRING_ARRAY, 'names'), [1.0, 2.0],
     "expected a list of strings such as ['a', 'b']"),
    (Param('exclude', ['/rosout'], 'exclude'), 3, "expected a list of strings such as ['a', 'b']"),
    (Param('gains', [1.0, 2.0], 'gains'), 'x',
     'expected a list of decimal numbers such as [1.0, 2.0]'),
    (Param('rate', 1.0, 'rate', (0.1, 10.0)), 20.0, 'expected a decimal number such as 1.0 in '
     '[0.1, 10.0]'),
    (Param('count', 3, 'count'), True, 'expected an integer'),
])
def test_a_wrong_start_value_names_the_parameter_and_the_type_expected(param, given, expected):
    ctx = Context()
    rclpy.init(context=ctx, domain_id=230)
    try:
        n = rclpy.create_node('params', context=ctx,
                              parameter_overrides=[Parameter(param.name, value=given)])
        with pytest.raises(ConfigError, match=f'parameter {param.name} .*') as err:
            declare_params(n, [param])
        assert str(err.value).endswith(expected), str(err.value)
        n.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_a_typed_parameter_without_a_default_is_none_unless_given():
    ctx = Context()
    rclpy.init(context=ctx, domain_id=230)
    try:
        n = rclpy.create_node('params', context=ctx,
                              parameter_overrides=[Parameter('given', value=['/a'])])
        table = [Param('absent', Parameter.Type.STRING_ARRAY, 'absent'),
                 Param('given', Parameter.Type.STRING_ARRAY, 'given')]
        assert declare_params(n, table) == {'absent': None, 'given': ['/a']}
        n.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
