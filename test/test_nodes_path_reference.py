"""
path_reference in-process (a private rclpy Context, no traffic): its callbacks called directly.

What it does with bad input (an empty path, NaN poses, a path or odometry in another frame,
non-finite odometry: rejected, counted, the reference kept, nothing non-finite published), a
path before any odometry (it waits), a stale odometry (the reference brakes to rest, fresh
odometry resumes), a runtime limit (refused with the reason, or applied without a jump).
The messages are taken where the node publishes them.
"""

import math

from conftest import ros_imports
import pytest
with ros_imports():  # in-process nodes: rclpy, the messages and the node's module
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from rclpy.time import Time
    from ros_harness import Recorder
    from smnac_ros.core.messages import trajectory_to_reference
    from smnac_ros.nodes.convert import state_to_odometry
    from smnac_ros.nodes.path_reference import PathReference

from smnac_ros.core.errors import ConfigError
from smnac_ros.core.model import RobotState
from smnac_ros.core.stamps import NS

pytestmark = pytest.mark.no_ros

T0 = 5 * NS   # the node's sim clock at the start (ns)


@pytest.fixture
def node():
    ctx = Context()
    rclpy.init(context=ctx, domain_id=230)  # no traffic: the callbacks are called directly
    n = PathReference(context=ctx, parameter_overrides=[Parameter('use_sim_time', value=True)])
    n.get_clock().set_ros_time_override(Time(nanoseconds=T0))
    n._pub = Recorder()
    try:
        yield n
    finally:
        n.destroy_node()
        rclpy.try_shutdown(context=ctx)


def path_msg(points, frame='odom', pose_frame=''):
    """Return a nav_msgs/Path through ``points`` (x, y)."""
    msg = Path()
    msg.header.frame_id = frame
    for x, y in points:
        pose = PoseStamped()
        pose.header.frame_id = pose_frame
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


def at(node, t_ns):
    node.get_clock().set_ros_time_override(Time(nanoseconds=t_ns))


def odom(node, t_ns, state=RobotState(), frame='odom'):
    at(node, t_ns)
    node._on_odom(state_to_odometry(state, t_ns, frame_id=frame))


def published(node):
    """Return the node's published reference_trajectory messages as core References."""
    return [trajectory_to_reference(m) for m in node._pub.messages]


def test_bad_paths_are_rejected_counted_and_keep_the_reference(node):
    odom(node, T0)
    nan_orientation = path_msg([(0.0, 0.0), (1.0, 0.0)])
    nan_orientation.poses[1].pose.orientation.z = math.nan
    bad = {'it has no pose': path_msg([]),
           'poses[1].pose.position.x = nan is not finite':
               path_msg([(0.0, 0.0), (math.nan, 1.0)]),
           "path rejected: frame 'map' is not the odometry frame 'odom'":
               path_msg([(0.0, 0.0), (1.0, 0.0)], frame='map'),
           "path (poses[0]) rejected: frame 'map'":
               path_msg([(0.0, 0.0), (1.0, 0.0)], pose_frame='map'),
           'poses[1].pose.position.x = 20000 m beyond the plausible 10000 m':
               path_msg([(0.0, 0.0), (2e4, 0.0)]),
           'poses[1] has a non-finite z or orientation': nan_orientation}
    for k, (reason, msg) in enumerate(bad.items(), 1):
        node._on_path(msg)
        assert node._diag.counters['rejected_paths'] == k
        assert reason in node._path_log.last_reason
    node.publish()
    assert node._pub.messages == []             # no path yet: nothing published
    node._on_path(path_msg([(0.0, 0.0), (2.0, 0.0)]))
    node.publish()
    first = published(node)[-1]
    assert first.p[0] == pytest.approx((0.2, 0.0))  # point h of the robot at rest at 0
    at(node, T0 + NS)
    for msg in bad.values():
        node._on_path(msg)
    node.publish()
    ref = published(node)[-1]
    # the reference went on along the good path: 1 s from rest at 0.3 m/s^2 is 0.15 m
    assert ref.evaluate(6.0).x == pytest.approx(0.2 + 0.15, abs=1e-9)
    assert node._diag.counters['rejected_paths'] == 2 * len(bad)


def test_bad_odometry_is_rejected_and_never_reaches_the_reference(node):
    odom(node, T0, frame='map')
    at(node, T0)
    node._on_odom(state_to_odometry(RobotState(x=math.nan), T0))
    assert node._diag.counters['rejected_odometry'] == 2
    node._on_path(path_msg([(0.0, 0.0), (2.0, 0.0)]))
    node.publish()
    assert node._pub.messages == []             # the path waits for a good odometry
    odom(node, T0 + NS // 10, RobotState(x=1.0, y=1.0))
    node.publish()
    ref = published(node)[-1]
    # started from point h, (1.2, 1.0), joined 0.3 m beyond its projection (1.2, 0) on the path
    assert ref.evaluate(5.1)[:2] == pytest.approx((1.2, 1.0), abs=1e-9)
    assert all(math.isfinite(v) for r in published(node) for v in r.p.ravel())


def test_a_stale_odometry_brakes_the_reference_and_fresh_odometry_resumes_it(node):
    odom(node, T0)
    node._on_path(path_msg([(0.0, 0.0), (4.0, 0.0)]))
    t = T0
    while t < T0 + 3 * NS:                      # odometry at 50 Hz for 3 s: cruising
        t += NS // 50
        odom(node, t)
    node._watchdog()
    assert 'stale_odometry' not in node._diag.counters
    v = node._follower.current.speed((t - T0) / NS)
    assert v == pytest.approx(0.3, abs=1e-9)
    at(node, t + int(0.6 * NS))                 # odometry 0.6 s old (> odom_timeout 0.5)
    node._watchdog()  # 0.6 s after the last tick: a stalled process, queued odometry first
    assert 'stale_odometry' not in node._diag.counters
    node._watchdog()                            # the next tick judges
    assert node._diag.counters['stale_odometry'] == 1
    stop = node._follower.current
    # braking from 0.3 m/s at 0.3 m/s^2: at rest 1 s after the stop, 0.15 m on
    assert stop.end_time - stop.t0 == pytest.approx(1.0, abs=1e-9)
    assert stop.length == pytest.approx(0.15, abs=1e-9)
    node._on_path(path_msg([(0.0, 1.0), (4.0, 1.0)]))   # waits while odometry is stale
    assert node._follower.current is stop
    odom(node, t + 2 * NS)                      # fresh: the new path starts
    assert node._follower.current is not stop
    assert node._follower.current.xy[-1] == pytest.approx((4.2, 1.0))


def test_a_runtime_limit_is_refused_with_a_reason_or_applied_without_a_jump(node):
    res = node.set_parameters([Parameter('max_speed', value=4.0)])[0]
    assert not res.successful and 'plausible_speed' in res.reason, res.reason
    res = node.set_parameters([Parameter('max_lateral_acceleration', value=0.0)])[0]
    assert not res.successful                   # below the descriptor's range
    odom(node, T0)
    node._on_path(path_msg([(0.0, 0.0), (4.0, 0.0)]))
    at(node, T0 + 3 * NS)
    before = node._follower.sample(3.0)
    assert node.set_parameters([Parameter('max_speed', value=0.1)])[0].successful
    after = node._follower.sample(3.0 + 1e-6)
    assert (after.x, after.vx) == pytest.approx((before.x, before.vx), abs=1e-6)
    # from 0.3 m/s it brakes at 0.3 m/s^2 (v^2 down by 2 a ds = 0.03 per 0.05 m piece) to the
    # new 0.1 m/s, reached at the third point, 0.15 m on: sum of 2 ds / (v_i + v_i+1) =
    # 0.18350 + 0.23915 + 0.36603 = 0.78868 s later (the last piece brakes at 0.2 m/s^2 only)
    p = node._follower.current
    assert p.v[:4] == pytest.approx([0.3, math.sqrt(0.06), math.sqrt(0.03), 0.1], abs=1e-12)
    assert p.t[3] - 3.0 == pytest.approx(0.78868, abs=1e-5)
    assert p.speed(3.0 + 0.79) == pytest.approx(0.1, abs=1e-9)
    assert max(abs(a) for a in p.accel) <= 0.3 + 1e-12


def test_a_clock_that_goes_back_starts_the_path_again_from_point_h(node):
    odom(node, T0 + 10 * NS)
    node._on_path(path_msg([(0.0, 0.0), (4.0, 0.0)]))
    at(node, T0 + 13 * NS)
    node.publish()
    # under way: 1 s up to 0.3 m/s (0.15 m), 2 s at it (0.6 m), from point h at 0.2
    assert published(node)[-1].evaluate(18.0).x == pytest.approx(0.95, abs=1e-9)
    at(node, T0)                                  # the sim restarted its clock
    node.publish()
    assert node._diag.counters['clock_jumps_back'] == 1
    assert len(node._pub.messages) == 1           # nothing until point h is known again
    odom(node, T0 + NS // 10, RobotState(x=0.5))
    node.publish()
    ref = published(node)[-1]
    # from point h, (0.7, 0), at rest, on the new clock
    start = ref.evaluate((T0 + NS // 10) / NS)
    assert (start.x, start.y, start.vx, start.vy) == pytest.approx((0.7, 0.0, 0.0, 0.0), abs=1e-9)


def test_a_bad_start_value_is_refused_with_the_reason():
    ctx = Context()
    rclpy.init(context=ctx, domain_id=230)
    try:
        with pytest.raises(ConfigError, match=r'max_speed 4.0 is above plausible_speed\[0\] 3.75'):
            PathReference(context=ctx, parameter_overrides=[Parameter('max_speed', value=4.0)])
        with pytest.raises(ConfigError, match='parameter resolution'):
            PathReference(context=ctx, parameter_overrides=[Parameter('resolution', value=0.0)])
    finally:
        rclpy.try_shutdown(context=ctx)
