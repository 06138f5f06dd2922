"""
Every numeric parameter of every node has a range, enforced at start and at run time.

A scalar number's range is its descriptor's (ROS enforces it); an array's applies to each
element (nodes.params.check_elements, at start and on every update; the SmnacConfig fields
through their Setting). Here: every table has a range on every number (a new parameter without
one fails), the descriptors of the running nodes carry them, and a real smnac_controller (in
process, a private rclpy Context) refuses the issue's ``lambda=[1e308, 4.0]`` with the reason
SmnacConfig gives offline, as it arrives from ``ros2 param set`` too; a loop gain beyond its
bound and array elements of other nodes are refused by name; every config/*.yaml value lies inside.
"""

import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter

from smnac_ros.core.config import load_params
from smnac_ros.core.drive import PROFILES
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.smnac import SmnacConfig
from smnac_ros.nodes import bag_player, bag_recorder, kinematic_controller, path_reference, \
    pioneer_sim, reference_publisher, smnac_controller
from smnac_ros.nodes.params import check_elements, element_limits, Param

DOMAIN = 232  # no traffic: the nodes are only asked about their parameters
#: the reason of the issue's lambda, as SmnacConfig gives it offline (test_smnac_ranges)
LAMBDA_REASON = ('lambda must be > 0 and <= 10 (each of its two numbers), got [1e+308, 4.0]: '
                 'lambda T must stay <= 1 at the slowest control period, 0.1 s '
                 "(docs/equations.md, 'Stability bounds')")

TABLES = {
    'smnac_controller': smnac_controller.parameter_table(),
    'kinematic_controller': kinematic_controller.PARAMETERS,
    'reference_publisher': reference_publisher.PARAMETERS,
    'path_reference': path_reference.PARAMETERS,
    'bag_recorder': bag_recorder.PARAMETERS,
    'bag_player': bag_player.PARAMETERS,
    **{f'pioneer_sim ({profile})': pioneer_sim.parameter_table(profile)
       for profile in PROFILES},
}


def _number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _numeric(p):
    """Return 'scalar', 'array' or '' for the kind of number the parameter ``p`` holds."""
    if isinstance(p.default, Parameter.Type):
        return {Parameter.Type.DOUBLE: 'scalar', Parameter.Type.INTEGER: 'scalar',
                Parameter.Type.DOUBLE_ARRAY: 'array',
                Parameter.Type.INTEGER_ARRAY: 'array'}.get(p.default, '')
    if _number(p.default):
        return 'scalar'
    if isinstance(p.default, (list, tuple)) and p.default and all(map(_number, p.default)):
        return 'array'
    return ''


def unranged(table):
    """Return the names of the numeric parameters of ``table`` without a range."""
    bad = []
    for p in table:
        kind = _numeric(p)
        if kind == 'scalar' and not (p.limits is not None and len(p.limits) == 2
                                     and all(map(_number, p.limits))):
            bad.append(p.name)
        elif kind == 'array':
            default = [] if isinstance(p.default, Parameter.Type) else p.default
            limits = element_limits(p, len(default))
            if limits is None or (default and len(limits) != len(default)) or not all(
                    lo <= v <= hi for v, (lo, hi) in zip(default, limits)):
                bad.append(p.name)
    return bad


@pytest.mark.parametrize('node', sorted(TABLES))
def test_every_numeric_parameter_has_a_range_holding_its_default(node):
    table = TABLES[node]
    assert any(_numeric(p) for p in table)
    assert unranged(table) == [], node
    for p in table:
        if _numeric(p) == 'scalar' and _number(p.default):
            assert p.limits[0] <= p.default <= p.limits[1], p.name


def test_a_parameter_without_a_range_is_found():
    # break-check of the test above: a new number, or array, without a range fails it
    table = [Param('a', 1.0, 'x', (0.0, 2.0)), Param('b', 3, 'x'), Param('c', [1.0, 2.0], 'x'),
             Param('d', [1.0, 2.0], 'x', (0.0, 1.5)), Param('e', 'text', 'x'),
             Param('f', Parameter.Type.DOUBLE_ARRAY, 'x'), Param('g', True, 'x'),
             Param('h', [1.0], 'x', ((0.0, 2.0), (0.0, 2.0)))]
    assert unranged(table) == ['b', 'c', 'd', 'f', 'h']


def test_an_array_element_is_checked_by_name():
    p = Param('velocity_noise_std', [0.0, 0.0], 'noise', (0.0, 10.0))
    check_elements(p, [0.0, 10.0])
    with pytest.raises(ConfigError, match=r'velocity_noise_std \(each of its two numbers\) '
                       r'must be >= 0 and <= 10, got -1.0 in \[-1.0, 0.0\]'):
        check_elements(p, [-1.0, 0.0])
    theta = next(q for q in TABLES['smnac_controller'] if q.name == 'nominal_theta')
    with pytest.raises(ConfigError, match=r'nominal_theta \(element 4 of six\) must be >= 1e-06 '
                       r'and <= 1000, got 0.0'):
        check_elements(theta, [0.3, 0.3, 0.0, 0.0, 0.0, 1.0])
    # a wrong length is the node's own check to name (parse_theta: theta1..theta6)
    check_elements(theta, [0.3, 0.3, 0.0, 1.0, 0.0])


# -- running nodes -------------------------------------------------------------------------

@pytest.fixture
def context():
    ctx = Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.fixture
def smnac(context):
    n = smnac_controller.SmnacControllerNode(context=context)
    try:
        yield n
    finally:
        n.destroy_node()


def _from_the_service(name, value):
    """Return the Parameter as ``ros2 param set`` delivers it (arrays as array.array)."""
    return Parameter.from_parameter_msg(Parameter(name, value=value).to_parameter_msg())


def test_lambda_1e308_at_run_time_is_refused_with_the_offline_reason(smnac):
    before = smnac.controller.config
    for param in (Parameter('lambda', value=[1e308, 4.0]),
                  _from_the_service('lambda', [1e308, 4.0])):
        res = smnac.set_parameters([param])[0]
        assert not res.successful
        assert res.reason == LAMBDA_REASON, res.reason
    assert smnac.get_parameter('lambda').value == [4.0, 4.0]
    assert smnac.controller.config == before
    with pytest.raises(ConfigError) as err:
        SmnacConfig.from_dict({'lambda': [1e308, 4.0]})
    assert str(err.value) == LAMBDA_REASON
    # the edge is taken (lambda 4.28 with the default kp_max, eta, Phi: loop gain 0.999)
    res = smnac.set_parameters([_from_the_service('lambda', [4.28, 4.0])])[0]
    assert res.successful, res.reason
    assert smnac.controller.config.lambda_ == (4.28, 4.0)


def test_a_loop_gain_beyond_its_bound_is_refused_at_run_time(smnac):
    res = smnac.set_parameters([Parameter('eta', value=[0.05, 0.1])])[0]
    assert not res.successful
    assert res.reason.startswith('the loop gain T (lambda + (kp_max + eta / boundary_layer)'
                                 '(1 + lambda T)) on u at the slowest control period T = 0.1 s '
                                 'is 1.17'), res.reason
    assert 'lower lambda, kp_max or eta, or widen boundary_layer' in res.reason
    assert smnac.controller.config.eta == (0.02, 0.1)
    res = smnac.set_parameters([Parameter('ki_max', value=17.0)])[0]
    assert not res.successful and 'ki_max (17) must not exceed 4 (kp0 + eta' in res.reason


def test_lambda_1e308_at_start_is_a_config_error_with_the_reason(context):
    with pytest.raises(ConfigError) as err:
        smnac_controller.SmnacControllerNode(
            context=context, parameter_overrides=[Parameter('lambda', value=[1e308, 4.0])])
    assert LAMBDA_REASON in str(err.value)


def test_the_descriptors_of_the_running_nodes_carry_the_ranges(context, smnac):
    nodes = [smnac, kinematic_controller.KinematicControllerNode(context=context),
             pioneer_sim.PioneerSim(context=context)]
    tables = [TABLES['smnac_controller'], TABLES['kinematic_controller'],
              TABLES['pioneer_sim (ideal)']]
    try:
        for node, table in zip(nodes, tables):
            for p in table:
                d = node.describe_parameter(p.name)
                if _numeric(p) == 'scalar':
                    ranges = [(r.from_value, r.to_value)
                              for r in (*d.floating_point_range, *d.integer_range)]
                    assert ranges == [p.limits], (node.get_name(), p.name)
                elif _numeric(p) == 'array':
                    # ROS has no ranges for arrays: the words say it, the node checks it
                    assert ('each' in d.additional_constraints
                            or 'elements in' in d.additional_constraints), p.name
    finally:
        for node in nodes[1:]:
            node.destroy_node()


def test_array_elements_of_the_sim_and_a_kinematic_gain_are_refused_by_name(context):
    sim = pioneer_sim.PioneerSim(context=context)
    kin = kinematic_controller.KinematicControllerNode(context=context)
    try:
        res = sim.set_parameters([_from_the_service('velocity_noise_std', [0.0, 11.0])])[0]
        assert not res.successful
        assert res.reason == ('velocity_noise_std (each of its two numbers) must be >= 0 and '
                              '<= 10, got 11.0 in [0.0, 11.0]'), res.reason
        assert sim.get_parameter('velocity_noise_std').value == [0.0, 0.0]
        assert sim.set_parameters([Parameter('delta_x', value=[1.0, -1.0])])[0].successful
        res = kin.set_parameters([Parameter('kx', value=20.0)])[0]
        assert not res.successful and res.reason, res.reason
        assert kin.get_parameter('kx').value == 0.7
    finally:
        sim.destroy_node()
        kin.destroy_node()
    with pytest.raises(ConfigError, match=r'parameter theta .*theta \(element 1 of six\) must be '
                       r'>= 1e-06 and <= 1000, got 0.0'):
        pioneer_sim.PioneerSim(context=context, parameter_overrides=[
            Parameter('theta', value=[0.0, 0.3, 0.0, 1.0, 0.0, 1.0])])
    with pytest.raises(ConfigError, match='parameter control_period'):
        pioneer_sim.PioneerSim(context=context, parameter_overrides=[
            Parameter('control_period', value=0.2)])


@pytest.mark.parametrize('node, table', [
    ('smnac_controller', 'smnac_controller'), ('kinematic_controller', 'kinematic_controller'),
    ('reference_publisher', 'reference_publisher'), ('bag_recorder', 'bag_recorder'),
    ('bag_player', 'bag_player'), ('pioneer_sim', 'pioneer_sim (ideal)'),
    ('path_reference', 'path_reference')])
def test_the_yaml_values_lie_inside_the_ranges(node, table):
    params = load_params(node)
    rows = {p.name: p for p in TABLES[table]}
    checked = 0
    for name, value in params.items():
        if name == 'profile':   # pioneer_sim's first, string parameter: the table's key
            assert value in PROFILES
            continue
        p = rows[name]
        if _numeric(p) == 'scalar' and _number(value):
            assert p.limits[0] <= value <= p.limits[1], (node, name, value)
            checked += 1
        elif _numeric(p) == 'array':
            check_elements(p, value)
            checked += 1
    assert checked, node
