"""Unit tests of smnac_ros.core.reference: a received horizon or set-point of point h."""

import math

import numpy as np
import pytest

from smnac_ros.core.errors import SampleError
from smnac_ros.core.reference import merge, Reference
from smnac_ros.core.trajectory import figure8

pytestmark = pytest.mark.no_ros


def _horizon(traj, t0, t1, step, velocities=True, accelerations=True):
    t = np.arange(t0, t1 + 1e-9, step)
    s = traj.sample_many(t)
    return Reference(t, s[:, 0:2], s[:, 2:4] if velocities else None,
                     s[:, 4:6] if accelerations else None), t, s


def test_horizon_is_exact_at_its_points_and_close_between():
    traj = figure8(2.0)
    ref, t, s = _horizon(traj, 3.0, 5.0, 0.05)
    for i in (0, 7, len(t) - 1):
        assert tuple(ref.evaluate(float(t[i]))) == tuple(float(v) for v in s[i])
    for ti in np.linspace(3.0, 5.0, 37):
        want, got = traj.sample(float(ti)), ref.evaluate(float(ti))
        assert math.hypot(got.x - want.x, got.y - want.y) < 1e-6
        assert math.hypot(got.vx - want.vx, got.vy - want.vy) < 1e-5


def test_horizon_without_accelerations_or_velocities_still_interpolates():
    traj = figure8(1.0)
    ref, _, _ = _horizon(traj, 0.0, 2.0, 0.05, accelerations=False)
    got, want = ref.evaluate(1.0125), traj.sample(1.0125)
    assert math.hypot(got.vx - want.vx, got.vy - want.vy) < 1e-5
    ref, _, _ = _horizon(traj, 0.0, 2.0, 0.05, velocities=False, accelerations=False)
    got = ref.evaluate(1.0125)
    assert math.hypot(got.x - want.x, got.y - want.y) < 1e-5
    assert math.hypot(got.vx - want.vx, got.vy - want.vy) < 1e-3


def test_set_point_is_extrapolated_with_velocity_and_acceleration():
    ref = Reference([10.0], [(1.0, 2.0)], [(0.5, -0.25)], [(0.2, 0.0)])
    s = ref.evaluate(10.5)
    assert s.x == pytest.approx(1.0 + 0.5 * 0.5 + 0.5 * 0.2 * 0.25)
    assert s.y == pytest.approx(2.0 - 0.125)
    assert (s.vx, s.vy) == pytest.approx((0.5 + 0.1, -0.25))
    # without a velocity a set-point holds still
    assert Reference([0.0], [(1.0, 2.0)]).evaluate(3.0)[:4] == (1.0, 2.0, 0.0, 0.0)


def test_beyond_either_end_the_end_point_is_extrapolated_and_age_says_how_far():
    traj = figure8(1.0)
    ref, t, s = _horizon(traj, 1.0, 2.0, 0.1)
    assert ref.age(1.5) == 0.0
    assert ref.age(2.3) == pytest.approx(0.3)
    assert ref.age(0.8) == pytest.approx(0.2)
    end = ref.evaluate(2.02)
    assert end.x == pytest.approx(s[-1, 0] + s[-1, 2] * 0.02 + 0.5 * s[-1, 4] * 0.02 ** 2)


@pytest.mark.parametrize('times,pos,vel', [
    ([], np.zeros((0, 2)), None),
    ([0.0, 1.0], [(0.0, 0.0), (math.nan, 0.0)], None),
    ([0.0, 1.0], [(0.0, 0.0), (1.0, 0.0)], [(0.0, 0.0), (math.inf, 0.0)]),
    ([0.0, 0.0], [(0.0, 0.0), (1.0, 0.0)], None),
    ([1.0, 0.5], [(0.0, 0.0), (1.0, 0.0)], None),
    ([0.0, 1.0], [(0.0, 0.0)], None),
    ([0.0, 1.0], [(0.0, 0.0), (1.0, 0.0)], [(0.0, 0.0)]),
])
def test_malformed_references_are_rejected(times, pos, vel):
    with pytest.raises(SampleError):
        Reference(times, pos, vel)


def test_evaluate_at_a_non_finite_time_is_rejected():
    with pytest.raises(SampleError):
        Reference([0.0], [(0.0, 0.0)]).evaluate(math.nan)


def test_merge_joins_overlapping_horizons_into_the_published_reference():
    traj = figure8(1.0)
    parts = [_horizon(traj, t0, t0 + 1.0, 0.05)[0] for t0 in (0.0, 0.5, 1.0, 1.5)]
    ref = merge(parts)
    assert ref.start == 0.0 and ref.end == pytest.approx(2.5)
    assert len(ref) == 51
    got, want = ref.evaluate(1.77), traj.sample(1.77)
    assert math.hypot(got.x - want.x, got.y - want.y) < 1e-6
    # set-points without velocities: the merged reference derives them from the positions
    points = [Reference([float(t)], [traj.sample(float(t))[:2]]) for t in np.arange(0, 3, 0.05)]
    got = merge(points).evaluate(1.5)
    want = traj.sample(1.5)
    assert math.hypot(got.vx - want.vx, got.vy - want.vy) < 1e-3
    with pytest.raises(SampleError):
        merge([])
