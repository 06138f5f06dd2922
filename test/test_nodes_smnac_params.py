"""
smnac_controller's parameters, read from a real node (in-process, a private rclpy Context).

Every SmnacConfig field is declared with the descriptor its Setting gives (description,
range of a scalar number, read-only, what is allowed), the node-only ones keep theirs, and
``config/smnac_controller.yaml`` names exactly the node's parameters; a value outside a range
is refused, at start and at run time, with a reason that names it.
"""

import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter

from smnac_ros.core.config import load_params
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.smnac import SmnacConfig
from smnac_ros.core.smnac.config import settings
from smnac_ros.nodes.smnac_controller import parameter_table, SmnacControllerNode

SETTINGS = settings()
DOMAIN = 231  # no traffic: the node is only asked about its parameters


@pytest.fixture
def context():
    ctx = Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.fixture
def node(context):
    n = SmnacControllerNode(context=context)
    try:
        yield n
    finally:
        n.destroy_node()


def test_every_smnacconfig_field_is_declared_with_the_descriptor_of_its_setting(node):
    defaults = SmnacConfig()
    for name, m in SETTINGS.items():
        assert node.has_parameter(m.name), m.name
        d = node.describe_parameter(m.name)
        assert d.name == m.name
        assert d.description == m.description, m.name
        assert d.read_only == m.read_only, m.name
        assert d.additional_constraints == m.allowed(), m.name
        value = node.get_parameter(m.name).value
        default = getattr(defaults, name)
        assert value == (list(default) if isinstance(default, tuple) else default), m.name
        floats = [(r.from_value, r.to_value) for r in d.floating_point_range]
        ints = [(r.from_value, r.to_value) for r in d.integer_range]
        if m.size == 1 and m.kind is float:
            assert floats == [m.limits] and not ints, m.name
        elif m.kind is int:
            assert ints == [m.limits] and not floats, m.name
        else:  # pairs, gamma, strings, booleans: SmnacConfig checks them (in the words above)
            assert not floats and not ints, m.name
    # e.g. the one range of prediction_memory, which the node and the core once disagreed on
    d = node.describe_parameter('prediction_memory')
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (
        0.5, 1e5)
    assert 'each > 0 and <= 10;' in node.describe_parameter('lambda').additional_constraints


def test_the_yaml_names_exactly_the_nodes_parameters(node):
    names = {p.name for p in parameter_table()}
    assert all(node.has_parameter(n) for n in names)
    assert set(load_params('smnac_controller')) == names


@pytest.mark.parametrize('name, value, reason', [
    ('prediction_memory', 2e5, 'out of range'),          # ROS's range, from the Setting
    ('neurons', 16, 'read-only'),
    ('velocity_noise', [0.0, 11.0], 'velocity_noise must be >= 0 and <= 10 (each of its two '
     'numbers), got [0.0, 11.0]'),                      # SmnacConfig's check of a pair
    ('prediction_memory_min', 100.0, 'must not exceed prediction_memory'),
])
def test_a_value_outside_its_range_is_refused_at_run_time_with_the_reason(
        node, name, value, reason):
    before = node.get_parameter(name).value
    res = node.set_parameters([Parameter(name, value=value)])[0]
    assert not res.successful and reason in res.reason, res.reason
    assert node.get_parameter(name).value == before


def test_a_start_value_outside_its_range_is_a_config_error(context):
    with pytest.raises(ConfigError, match=r'lambda must be > 0 and <= 10 \(each of its two '):
        SmnacControllerNode(context=context,
                            parameter_overrides=[Parameter('lambda', value=[0.0, 4.0])])
    with pytest.raises(ConfigError, match='parameter spread .*expected a decimal number such '
                       r'as 1.0 in \[0.001, 100.0\]'):
        SmnacControllerNode(context=context,
                            parameter_overrides=[Parameter('spread', value=200.0)])


def test_a_node_started_with_centres_axes_takes_gain_updates(context):
    # the read-only fields stay as the SMNAC has them when an update is checked and applied
    n = SmnacControllerNode(context=context,
                            parameter_overrides=[Parameter('centres', value='axes'),
                                                 Parameter('neurons', value=5)])
    try:
        res = n.set_parameters([Parameter('eta', value=[0.01, 0.05])])[0]
        assert res.successful, res.reason
        assert n.controller.config.centres == 'axes' and n.controller.config.eta == (0.01, 0.05)
    finally:
        n.destroy_node()
