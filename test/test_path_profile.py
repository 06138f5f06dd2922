"""
Unit tests of core/path_profile.py (path_reference's maths) without ROS, by hand-computed values.

A straight path's trapezoid and triangle, a 90 degree corner's speed (lateral acceleration
and turn rate), the stop at the end and its hold, a replan mid-way (continuity), a path that
starts behind the robot or lies wholly behind it, the braking of a stale odometry, and the
checks of a path's points.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from smnac_ros.core.errors import ConfigError, SampleError
from smnac_ros.core.path_profile import (
    arc_length,
    check_path,
    curvature,
    densify,
    PathFollower,
    plan,
    ProfileLimits,
    project,
    speed_caps,
)

pytestmark = pytest.mark.no_ros

#: a turn rate limit that never binds (the lateral acceleration alone then sets corner speeds)
FREE_TURN = 1e3
LIMITS = ProfileLimits(max_speed=0.5, max_acceleration=0.25, max_lateral_acceleration=0.3,
                       max_angular_speed=FREE_TURN, resolution=0.05)


def straight(length, limits=LIMITS, extension=0.0):
    """Return the profile of a straight path along x of ``length`` from rest at the origin."""
    return plan(np.array([[0.0, 0.0], [length, 0.0]]), (0.0, 0.0), (0.0, 0.0), 0.0, limits,
                extension, join_distance=0.0)


def speeds(profile, t):
    """Return the sampled speed at each time of ``t``."""
    return np.array([math.hypot(s.vx, s.vy) for s in (profile.sample(x) for x in t)])


def test_a_straight_path_is_a_trapezoid():
    # L = 2 m, v_max = 0.5 m/s, a = 0.25 m/s^2: 2 s up (0.5 m), 1 m at 0.5 m/s (2 s),
    # 2 s down (0.5 m): 6 s in all
    p = straight(2.0)
    assert p.end_time == pytest.approx(6.0, abs=1e-9)
    assert not p.over_limit
    for t, x, v in ((1.0, 0.125, 0.25), (2.0, 0.5, 0.5), (3.0, 1.0, 0.5), (4.0, 1.5, 0.5),
                    (5.0, 1.875, 0.25)):
        s = p.sample(t)
        assert (s.x, s.y, s.vx, s.vy) == pytest.approx((x, 0.0, v, 0.0), abs=1e-9), t
    assert p.sample(1.0).ax == pytest.approx(0.25, abs=1e-9)
    assert p.sample(5.0).ax == pytest.approx(-0.25, abs=1e-9)
    assert p.sample(3.0).ax == pytest.approx(0.0, abs=1e-9)


def test_a_short_straight_path_is_a_triangle():
    # L = 0.5 m: the peak sqrt(a L) = 0.35355 m/s < v_max, reached at L/2 after sqrt(L/a) s
    p = straight(0.5)
    assert p.end_time == pytest.approx(2.0 * math.sqrt(2.0), abs=1e-9)
    assert p.speed(math.sqrt(2.0)) == pytest.approx(math.sqrt(0.125), abs=1e-9)
    assert p.v.max() == pytest.approx(math.sqrt(0.125), abs=1e-9)


def test_the_end_is_a_stop_then_a_hold_at_the_last_pose_plus_a():
    a = 0.2
    p = straight(2.0, extension=a)
    # the reference of point h ends a beyond the last pose: the axle stops on the last pose
    assert p.length == pytest.approx(2.0 + a, abs=1e-12)
    assert p.end_time == pytest.approx(6.0 + a / 0.5, abs=1e-9)  # 0.2 m more at 0.5 m/s
    for t in (p.end_time, p.end_time + 0.01, p.end_time + 100.0):
        assert tuple(p.sample(t)) == pytest.approx((2.2, 0.0, 0.0, 0.0, 0.0, 0.0), abs=1e-12)
    # the last second before the stop brakes at a_max: v(t_end - 1) = 0.25 m/s
    assert p.speed(p.end_time - 1.0) == pytest.approx(0.25, abs=1e-9)
    t = np.linspace(0.0, p.end_time, 2001)
    dv = np.diff(speeds(p, t)) / np.diff(t)
    assert np.all(np.abs(dv) <= 0.25 + 1e-6)


def test_a_90_degree_corner_slows_to_the_lateral_acceleration_speed():
    path = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    p = plan(path, (0.0, 0.0), (0.0, 0.0), 0.0, LIMITS, 0.0, join_distance=0.0)
    corner = int(np.argmin(np.hypot(p.xy[:, 0] - 2.0, p.xy[:, 1])))
    # kappa = (pi/2) / 0.05 m = 31.416 1/m; v = sqrt(0.3 / kappa) = 0.097721 m/s
    assert p.kappa[corner] == pytest.approx(math.pi / 2 / 0.05, rel=1e-9)
    assert p.v[corner] == pytest.approx(math.sqrt(0.3 * 0.05 / (math.pi / 2)), abs=1e-9)
    # everywhere: v <= its cap, v^2 |kappa| <= a_lat, |dv/dt| <= a_max
    assert np.all(p.v <= speed_caps(p.kappa, LIMITS) + 1e-12)
    assert np.all(p.v ** 2 * np.abs(p.kappa) <= 0.3 + 1e-9)
    assert np.all(np.abs(p.accel) <= 0.25 + 1e-12)
    # braking into the corner from cruise: 1 m before it the speed is sqrt(vc^2 + 2 a d)
    i = int(np.argmin(np.hypot(p.xy[:, 0] - 1.9, p.xy[:, 1])))
    assert p.v[i] == pytest.approx(math.sqrt(p.v[corner] ** 2 + 2 * 0.25 * 0.1), abs=1e-9)
    # a turn-rate limit of 1 rad/s binds first: v = omega / kappa = 0.031831 m/s
    slow = ProfileLimits(max_speed=0.5, max_acceleration=0.25, max_lateral_acceleration=0.3,
                         max_angular_speed=1.0, resolution=0.05)
    q = plan(path, (0.0, 0.0), (0.0, 0.0), 0.0, slow, 0.0, join_distance=0.0)
    assert q.v[corner] == pytest.approx(1.0 / (math.pi / 2 / 0.05), abs=1e-9)


def test_a_sharp_corner_is_a_near_stop():
    # a hairpin of 170 degrees: kappa = 2.967 / 0.05 = 59.3 1/m, v = 0.0711 m/s
    turn = math.radians(170.0)
    path = np.array([[0.0, 0.0], [2.0, 0.0],
                     [2.0 + 2.0 * math.cos(turn), 2.0 * math.sin(turn)]])
    p = plan(path, (0.0, 0.0), (0.0, 0.0), 0.0, LIMITS, 0.0, join_distance=0.0)
    corner = int(np.argmin(np.hypot(p.xy[:, 0] - 2.0, p.xy[:, 1])))
    assert p.v[corner] == pytest.approx(math.sqrt(0.3 * 0.05 / turn), abs=1e-9)
    assert p.v[corner] < 0.15 * LIMITS.max_speed


def test_curvature_of_a_circle_is_one_over_its_radius():
    phi = np.arange(0.0, math.pi, 0.01)
    circle = np.column_stack([2.0 * np.cos(phi), 2.0 * np.sin(phi)])
    k = curvature(circle)
    assert k[1:-1] == pytest.approx(np.full(len(phi) - 2, 0.5), rel=1e-4)
    assert k[0] == k[-1] == 0.0
    assert curvature(circle[::-1])[5] == pytest.approx(-0.5, rel=1e-4)  # turning right


def test_densify_keeps_the_vertices_and_bounds_the_pieces():
    p = densify(np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [1.0, 0.12]]), 0.05)
    assert len(p) == 1 + 20 + 3     # the repeated point dropped, 1 m in 20, 0.12 m in 3
    assert np.all(np.diff(arc_length(p)) <= 0.05 + 1e-12)
    assert any(np.allclose(q, (1.0, 0.0)) for q in p)
    assert len(densify(np.array([[0.0, 0.0], [0.01, 0.0]]), 0.05)) == 3  # one piece: two


def test_a_replan_mid_way_is_continuous_in_position_and_speed():
    f = PathFollower(LIMITS, extension=0.2, join_distance=0.3)
    f.follow(np.array([[0.0, 0.0], [4.0, 0.0]]), 0.0, (0.2, 0.0))
    t_r = 4.0
    before = f.sample(t_r)
    v = math.hypot(before.vx, before.vy)
    assert v == pytest.approx(0.5, abs=1e-9)   # cruising
    # the planner's new path: 5 cm to the left, turning left 1 m on
    d = 0.05
    new = np.array([[before.x, d], [before.x + 1.0, d], [before.x + 1.0, 2.0]])
    f.follow(new, t_r, (before.x + 0.01, 0.0))
    eps = 1e-6
    a, b = f.sample(t_r - eps), f.sample(t_r + eps)
    # position: continuous (what 2 eps at 0.5 m/s moves)
    assert math.hypot(b.x - a.x, b.y - a.y) <= 2 * eps * v + 1e-9
    assert (f.sample(t_r).x, f.sample(t_r).y) == pytest.approx((before.x, before.y), abs=1e-12)
    # speed: the current speed along the chord to the join point 0.3 m on, atan(d / 0.3)
    # off the old direction: v cos(theta) = 0.49317 m/s, a change of v (1 - cos theta)
    theta = math.atan2(d, 0.3)
    assert math.hypot(b.vx, b.vy) == pytest.approx(v * math.cos(theta), abs=1e-6)
    assert f.current.v[0] == pytest.approx(v * math.cos(theta), abs=1e-12)
    assert not f.started_from_robot
    # the new profile keeps the limits from there: it slows for the corner and stops at its
    # end + a, i.e. (x + 1, 2.2)
    p = f.current
    assert np.all(np.abs(p.accel) <= 0.25 + 1e-12)
    end = f.sample(p.end_time + 1.0)
    assert (end.x, end.y) == pytest.approx((before.x + 1.0, 2.2), abs=1e-12)


def test_a_replan_far_from_the_reference_starts_at_point_h():
    f = PathFollower(LIMITS, extension=0.2, restart_distance=0.5)
    f.follow(np.array([[0.0, 0.0], [4.0, 0.0]]), 0.0, (0.2, 0.0))
    # point h is stuck at 0.2 while the reference ran to x = 1.5 after 4 s
    f.follow(np.array([[0.0, 0.0], [4.0, 0.0]]), 4.0, (0.2, 0.0))
    assert f.started_from_robot
    assert (f.sample(4.0).x, f.sample(4.0).y) == pytest.approx((0.2, 0.0), abs=1e-12)


def test_a_path_starting_behind_the_robot_never_sends_the_reference_back():
    # the path starts 1 m behind the axle (at the origin, heading +x); point h is at 0.2
    f = PathFollower(LIMITS, extension=0.2)
    p = f.follow(np.array([[-1.0, 0.0], [0.0, 0.0], [3.0, 0.0]]), 0.0, (0.2, 0.0))
    t = np.linspace(0.0, p.end_time + 1.0, 3001)
    x = np.array([f.sample(ti).x for ti in t])
    assert x[0] == pytest.approx(0.2, abs=1e-12)        # from point h, not from -1
    assert np.all(np.diff(x) >= -1e-12)                 # never backwards
    assert x[-1] == pytest.approx(3.2, abs=1e-12)       # the end + a
    assert p.length == pytest.approx(3.0, abs=1e-12)


def test_a_path_wholly_behind_brings_point_h_back_to_its_end():
    f = PathFollower(LIMITS, extension=0.2)
    p = f.follow(np.array([[-3.0, 0.0], [-1.0, 0.0]]), 0.0, (0.2, 0.0))
    # the nearest point of the extended path is its end, -1 + 0.2: straight back there
    assert p.length == pytest.approx(1.0, abs=1e-12)
    x = np.array([f.sample(ti).x for ti in np.linspace(0.0, p.end_time, 500)])
    assert np.all(np.diff(x) <= 1e-12)
    assert x.min() == pytest.approx(-0.8, abs=1e-12)


def test_the_projection_takes_the_first_pass_of_a_path_near_the_start_twice():
    # a loop passing the start at s = 0.5 and again at s = 0.5 + 4
    loop = np.array([[-0.5, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, -1.0]])
    pr = project(loop, (0.0, 0.0))
    assert pr.index == 0 and pr.s == pytest.approx(0.5) and pr.distance == pytest.approx(0.0)


def test_a_start_too_fast_for_the_path_brakes_from_its_speed():
    # 0.5 m/s with 0.1 m left: 0.5 m would be needed at 0.25 m/s^2; it brakes at
    # v^2 / (2 L) = 1.25 m/s^2 instead, and says so
    p = plan(np.array([[0.0, 0.0], [0.1, 0.0]]), (0.0, 0.0), (0.5, 0.0), 0.0, LIMITS, 0.0,
             join_distance=0.0)
    assert p.v[0] == pytest.approx(0.5)
    assert p.over_limit and p.braking == pytest.approx(1.25, rel=1e-6)
    assert p.end_time == pytest.approx(2 * 0.1 / 0.5, rel=1e-6)
    assert p.sample(p.end_time + 1.0)[:2] == pytest.approx((0.1, 0.0))


def test_a_stop_brakes_along_the_reference_at_the_acceleration_limit():
    f = PathFollower(LIMITS, extension=0.0)
    f.follow(np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]]), 0.0, (0.0, 0.0))
    r = f.sample(3.0)                                   # cruising at 0.5 m/s, x = 1.0
    p = f.stop(3.0)
    assert p.end_time - 3.0 == pytest.approx(0.5 / 0.25, abs=1e-9)  # v / a
    end = f.sample(100.0)
    assert (end.x - r.x, end.y, end.vx) == pytest.approx((0.5 ** 2 / 0.5, 0.0, 0.0),
                                                         abs=1e-9)  # v^2 / (2 a)
    assert f.sample(3.0 + 1e-9).vx == pytest.approx(0.5, abs=1e-6)  # no jump in speed


def test_samples_stay_finite_on_degenerate_paths():
    f = PathFollower(LIMITS, extension=0.2)
    for path in (np.array([[1.0, 1.0]]), np.array([[0.2, 0.0]]),
                 np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [1.0, 0.0]])):
        p = f.follow(path, 10.0, (0.2, 0.0))
        for t in np.linspace(9.0, p.end_time + 1.0, 200):
            assert all(math.isfinite(v) for v in f.sample(t))
    # a single pose: from point h straight to it, then a beyond it along that line
    p = f.follow(np.array([[1.2, 0.0]]), 20.0, (0.2, 0.0), (0.0, 0.0))
    assert f.sample(p.end_time)[:2] == pytest.approx((1.4, 0.0), abs=1e-12)


def test_a_path_is_checked():
    with pytest.raises(SampleError, match='it has no pose'):
        check_path([])
    with pytest.raises(SampleError, match=r'poses\[1\]\.pose\.position\.y = nan is not finite'):
        check_path([(0.0, 0.0), (1.0, math.nan)])
    with pytest.raises(SampleError, match=r'poses\[0\]\.pose\.position\.x = 20000 m beyond'):
        check_path([(2e4, 0.0)], 1e4)
    assert check_path([(1.0, 2.0)]).shape == (1, 2)


@pytest.mark.parametrize('name', ['max_speed', 'max_acceleration', 'max_lateral_acceleration',
                                  'max_angular_speed', 'resolution'])
def test_the_limits_are_positive(name):
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ConfigError, match=f'{name} must be a positive number'):
            ProfileLimits(**{name: bad})
