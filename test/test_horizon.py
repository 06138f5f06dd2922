"""Unit tests of core/horizon.py (reference_publisher's point times) without ROS."""

from __future__ import annotations

import math

import pytest
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.horizon import HorizonGrid
from smnac_ros.core.stamps import NS
from smnac_ros.core.trajectory import figure8, Sample, Trajectory

pytestmark = pytest.mark.no_ros

MS = 1_000_000


def test_a_streaming_set_point_is_one_point_at_the_clock() -> None:
    grid = HorizonGrid(0.0, 0.05)
    assert grid.streaming
    assert grid.points(7 * NS) == (7 * NS, [7 * NS], False)
    assert grid.t0_ns == 7 * NS                 # time zero: the first publication
    assert grid.points(7 * NS + 3) == (7 * NS + 3, [7 * NS + 3], False)
    assert grid.elapsed() == 3 / NS


def test_a_horizon_lies_on_the_grid_from_two_steps_before_now() -> None:
    grid = HorizonGrid(1.0, 0.05, start_time=10.0)
    # now = 10.123 s: floor(123 / 50) = 2 steps in, so k = 0; n = 20 + 3 points
    stamp, times, back = grid.points(10 * NS + 123 * MS)
    assert not back and stamp == times[0] == 10 * NS
    assert times == [10 * NS + i * 50 * MS for i in range(23)]
    # now = 12.0 s: 40 steps in, k = 38: points from 11.9 s to 13.0 s
    stamp, times, _ = grid.points(12 * NS)
    assert (stamp, times[-1], len(times)) == (11_900 * MS, 13 * NS, 23)
    assert all((t - 10 * NS) % (50 * MS) == 0 for t in times)


def test_successive_horizons_agree_point_by_point() -> None:
    grid = HorizonGrid(1.0, 0.05, start_time=0.0)
    traj = figure8(2.0)
    a = grid.points(2 * NS + 7 * MS).times_ns
    b = grid.points(2 * NS + 61 * MS).times_ns
    common = sorted(set(a) & set(b))
    assert len(common) == 22                    # one grid step later: all but one point shared
    sa = dict(zip(a, grid.samples(traj, a)))
    sb = dict(zip(b, grid.samples(traj, b)))
    assert all(sa[t] == sb[t] for t in common)
    assert sa[common[0]] == traj.sample(common[0] / NS)


def test_before_time_zero_the_horizon_starts_at_time_zero() -> None:
    grid = HorizonGrid(0.2, 0.1, start_time=5.0)
    assert grid.points(NS).times_ns == [5 * NS + i * 100 * MS for i in range(5)]
    assert grid.elapsed() == -4.0


def test_a_clock_that_goes_back_is_reported_and_the_points_follow_it() -> None:
    grid = HorizonGrid(0.0, 0.05)
    grid.points(5 * NS)
    got = grid.points(4 * NS)
    assert got.clock_went_back and got.times_ns == [4 * NS]
    assert not grid.points(4 * NS).clock_went_back


class _Broken(Trajectory):
    """A trajectory that is not finite after 1 s."""

    def sample(self, t: float) -> Sample:
        x = math.nan if t > 1.0 else t
        return Sample(x, 0.0, 1.0, 0.0, 0.0, 0.0)


def test_a_non_finite_sample_withholds_the_message() -> None:
    grid = HorizonGrid(0.0, 0.05, start_time=0.0)
    assert grid.samples(_Broken(), [NS]) == [Sample(1.0, 0.0, 1.0, 0.0, 0.0, 0.0)]
    assert grid.samples(_Broken(), [NS, 2 * NS]) is None


@pytest.mark.parametrize('args,message', [
    ((-1.0, 0.05), 'horizon must be a number of seconds >= 0'),
    ((math.nan, 0.05), 'horizon must be'),
    ((1.0, 0.0), 'horizon_step must be a positive number'),
    ((1.0, 0.05, math.inf), 'start_time must be a finite number'),
])
def test_invalid_values_are_refused(args: tuple[float, ...], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        HorizonGrid(*args)
