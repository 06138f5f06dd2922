"""Plausibility of inputs (core/plausibility.py) and the message conversions that apply it."""

import math

from conftest import ros_imports
import pytest
from smnac_ros.core.errors import ConfigError, SampleError
from smnac_ros.core.messages import odometry_to_state, trajectory_to_reference, twist_to_pair
from smnac_ros.core.plausibility import (
    check_position,
    check_speed,
    Limits,
    RejectionLog,
    VelocityGuard,
)
from smnac_ros.core.stamps import NS
from smnac_ros.core.trajectory import Sample

pytestmark = pytest.mark.no_ros

LIMITS = Limits()
NAMES = ('u', 'omega')


def _guard(reset_gap=0.5):
    return VelocityGuard(LIMITS, 'odometry', NAMES, reset_gap)


def test_the_defaults_are_five_times_the_pioneer_limits_and_the_parameters_match():
    assert LIMITS.speed == (3.75, 8.75)
    with ros_imports():  # nodes.params reads ROS parameters: rclpy
        from smnac_ros.nodes.params import plausibility_limits, PLAUSIBILITY_PARAMS
    defaults = {p.name: p.default for p in PLAUSIBILITY_PARAMS}
    assert plausibility_limits(defaults) == LIMITS


@pytest.mark.parametrize('kwargs, name', [
    ({'speed': (0.0, 1.0)}, 'plausible_speed'),
    ({'acceleration': (1.0, math.inf)}, 'plausible_acceleration'),
    ({'step': (1.0,)}, 'plausible_velocity_step'),
    ({'position': -1.0}, 'plausible_position'),
])
def test_a_bad_bound_is_a_config_error_naming_the_parameter(kwargs, name):
    with pytest.raises(ConfigError, match=name):
        Limits(**kwargs)


@pytest.mark.parametrize('v, field', [((3.76, 0.0), 'u'), ((0.0, -8.8), 'omega'),
                                      ((1e308, 0.0), 'u'), ((math.nan, 0.0), 'u')])
def test_a_speed_beyond_the_bound_is_rejected_naming_field_and_value(v, field):
    with pytest.raises(SampleError, match=f'{field} = '):
        check_speed('odometry', NAMES, v, LIMITS.speed)


def test_a_speed_at_the_bound_passes():
    check_speed('odometry', NAMES, (3.75, -8.75), LIMITS.speed)


def test_a_position_beyond_the_range_is_rejected():
    check_position('odometry', ('x', 'y'), (1e4, -1e4), 1e4)
    with pytest.raises(SampleError, match=r'y = 1e\+30 m beyond the plausible 10000 m'):
        check_position('odometry', ('x', 'y'), (0.0, 1e30), 1e4)


def test_the_guard_allows_acceleration_times_dt_plus_the_step():
    g = _guard()
    g.check(0.0, (0.0, 0.0))
    g.accept(0.0, (0.0, 0.0))
    # in 0.1 s: u may change by 10 * 0.1 + 0.25 = 1.25, omega by 40 * 0.1 + 0.75 = 4.75
    g.check(0.1, (1.25, 4.75))
    with pytest.raises(SampleError, match=r'u went from 0 to 1.26 in 0.1 s'):
        g.check(0.1, (1.26, 0.0))
    with pytest.raises(SampleError, match='omega went from'):
        g.check(0.1, (0.0, -4.76))


def test_a_rejected_sample_changes_nothing_and_a_gap_starts_afresh():
    g = _guard(reset_gap=0.5)
    g.accept(0.0, (0.0, 0.0))
    with pytest.raises(SampleError):
        g.check(0.01, (2.0, 0.0))
    g.check(0.01, (0.2, 0.0))  # still measured against the sample of t = 0
    # more than reset_gap after the last accepted sample: only the speed is checked
    g.check(0.51, (3.0, 0.0))
    # a time that went back: only the speed is checked too
    g.check(-5.0, (3.0, 0.0))
    with pytest.raises(SampleError):
        g.check(0.51, (4.0, 0.0))


def test_the_rejection_log_gives_one_line_per_burst():
    log = RejectionLog('odometry', quiet=2.0)
    assert log.accept(0.0) is None
    first = log.reject(1.0, 'odometry rejected: u = 1e+308 beyond the plausible 3.75')
    assert 'u = 1e+308' in first and '/diagnostics' in first
    assert log.reject(1.1, 'again') is None
    assert log.accept(1.2) is None      # good ones between bad ones do not end the burst
    assert log.reject(2.5, 'again') is None
    assert log.accept(4.4) is None      # not yet quiet for 2 s
    end = log.accept(4.5)
    assert 'after 3 rejected' in end and '(last: again)' in end
    assert log.accept(5.0) is None
    assert log.reject(5.1, 'new burst') is not None
    assert log.total == 4


def _odometry(**fields):
    with ros_imports():  # the message conversions take ROS messages
        from nav_msgs.msg import Odometry
        from smnac_ros.nodes.convert import yaw_to_quaternion
    msg = Odometry()
    msg.header.stamp.sec = 3
    msg.pose.pose.orientation = yaw_to_quaternion(0.5)
    for path, value in fields.items():
        obj = msg
        *parents, leaf = path.split('.')
        for name in parents:
            obj = getattr(obj, name)
        setattr(obj, leaf, value)
    return msg


def test_odometry_within_the_limits_converts():
    t_ns, s = odometry_to_state(_odometry(**{'twist.twist.linear.x': 0.5}), LIMITS)
    assert t_ns == 3 * NS and s.u == 0.5 and s.psi == pytest.approx(0.5, abs=1e-15)


def test_odometry_with_a_guard_is_checked_against_the_last_accepted_sample():
    guard = _guard()
    guard.accept(2.9, (0.0, 0.0))  # 0.1 s before the message's stamp: at most 1.25 m/s more
    t_ns, s = odometry_to_state(_odometry(**{'twist.twist.linear.x': 1.2}), LIMITS, guard)
    assert (t_ns, s.u) == (3 * NS, 1.2)
    with pytest.raises(SampleError, match='odometry rejected'):
        odometry_to_state(_odometry(**{'twist.twist.linear.x': 1.3}), LIMITS, guard)
    assert odometry_to_state(_odometry(**{'twist.twist.linear.x': 1.3}), LIMITS)[1].u == 1.3


@pytest.mark.parametrize('path, value, match', [
    ('twist.twist.linear.x', 1e308, 'twist.twist.linear.x = 1e\\+308'),
    ('twist.twist.angular.z', -20.0, 'twist.twist.angular.z = -20'),
    ('pose.pose.position.x', 1e30, 'pose.pose.position.x = 1e\\+30'),
    ('pose.pose.orientation.w', 1e308, 'not a unit quaternion'),
    ('pose.pose.orientation.z', 0.9, 'norm'),
])
def test_finite_but_absurd_odometry_is_rejected_naming_the_field(path, value, match):
    with pytest.raises(SampleError, match=match):
        odometry_to_state(_odometry(**{path: value}), LIMITS)


def test_without_limits_only_non_finite_odometry_is_rejected():
    odometry_to_state(_odometry(**{'twist.twist.linear.x': 100.0}))
    with pytest.raises(SampleError, match='non-finite'):
        odometry_to_state(_odometry(**{'twist.twist.linear.x': math.inf}))


def test_quaternion_norm_tolerance():
    with ros_imports():
        from smnac_ros.nodes.convert import quaternion_to_yaw, yaw_to_quaternion
    q = yaw_to_quaternion(1.0)
    q.z, q.w = q.z * 1.009, q.w * 1.009
    assert quaternion_to_yaw(q) == pytest.approx(1.0, abs=1e-12)
    q.z, q.w = q.z * 1.01, q.w * 1.01
    with pytest.raises(SampleError, match='not 1'):
        quaternion_to_yaw(q)


def test_a_command_beyond_the_plausible_speed_is_rejected():
    with ros_imports():
        from geometry_msgs.msg import Twist
    tw = Twist()
    tw.linear.x = 3.7
    assert twist_to_pair(tw, LIMITS, 'cmd_vel') == (3.7, 0.0)
    tw.angular.z = 1e308
    with pytest.raises(SampleError, match='cmd_vel rejected: angular.z = 1e\\+308'):
        twist_to_pair(tw, LIMITS, 'cmd_vel')
    # the commands test_nodes_sim drives pioneer_sim with, and the ones it leaves to this test
    for u, w in ((1e308, 0.0), (0.0, -1e30), (3.8, 0.0), (math.inf, 0.0), (0.0, -math.inf)):
        tw.linear.x, tw.angular.z = u, w
        with pytest.raises(SampleError, match='cmd_vel rejected'):
            twist_to_pair(tw, LIMITS, 'cmd_vel')


def _trajectory(points):
    with ros_imports():
        from smnac_ros.nodes.convert import samples_to_trajectory
    samples = [Sample(*p[1:]) for p in points]
    return samples_to_trajectory(0, [int(round(p[0] * NS)) for p in points], samples)


GOOD = [(0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0), (0.1, 0.01, 0.0, 0.1, 0.0, 0.0, 0.0)]


def test_a_plausible_reference_converts():
    ref = trajectory_to_reference(_trajectory(GOOD), LIMITS)
    assert len(ref) == 2


@pytest.mark.parametrize('point, match', [
    ((0.1, 1e30, 0.0, 0.1, 0.0, 0.0, 0.0), r'points\[1\].transforms\[0\].translation.x'),
    ((0.1, 0.01, 0.0, 1e308, 0.0, 0.0, 0.0), r'points\[1\].velocities\[0\].linear.x'),
    ((0.1, 0.01, 0.0, 0.1, 0.0, 0.0, -1e9), r'points\[1\].accelerations\[0\].linear.y'),
    ((0.1, 5.0, 0.0, 0.1, 0.0, 0.0, 0.0), r'points 0 and 1 are 5 m apart in 0.1 s'),
])
def test_an_implausible_reference_point_is_rejected_naming_it(point, match):
    with pytest.raises(SampleError, match=match):
        trajectory_to_reference(_trajectory([GOOD[0], point]), LIMITS)
