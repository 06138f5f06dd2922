"""Generated velocity sources and the velocity error against them (core.source_profiles)."""

import math

import pytest
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.source_profiles import Segment, SourceProfile, TELEOP, velocity_error

pytestmark = pytest.mark.no_ros


def test_steps_hold_each_value_and_ramps_interpolate():
    steps = Segment(2.0, 10.0, 'steps', ((0.1, 0.0), (0.2, 0.5)))
    assert steps.value(0.0) == (0.1, 0.0) and steps.value(0.99) == (0.1, 0.0)
    assert steps.value(1.0) == (0.2, 0.5) and steps.value(5.0) == (0.2, 0.5)
    ramp = Segment(2.0, 20.0, 'ramp', ((0.0, 0.0), (0.4, 0.2), (0.0, 0.0)))
    assert ramp.value(0.5) == pytest.approx((0.2, 0.1))
    assert ramp.value(1.0) == pytest.approx((0.4, 0.2))
    assert ramp.value(1.5) == pytest.approx((0.2, 0.1))


def test_the_schedule_publishes_each_segment_at_its_rate_and_repeats():
    times = [t for t, _ in TELEOP.schedule(2 * TELEOP.period)]
    gaps = {round(b - a, 6) for a, b in zip(times, times[1:])}
    assert gaps == {0.1, 0.05, 0.2}
    first = [t for t in times if t < 4.0]
    assert len(first) == 40  # 10 Hz for 4 s
    assert TELEOP.at(1.5)[0] == TELEOP.at(1.5 + TELEOP.period)[0] == (0.3, 0.6)
    for _, (u, w) in TELEOP.schedule(TELEOP.period):
        assert abs(u) <= 0.75 and abs(w) <= 1.75


def test_the_velocity_error_compares_each_sample_with_the_newest_reference_sent():
    sent = [(0.0, 0.2, 0.0), (1.0, 0.4, 1.0)]
    samples = [(-0.5, 9.0, 9.0), (0.5, 0.1, 0.0), (1.0, 0.4, 0.5), (1.5, 0.5, 1.0)]
    u, w = velocity_error(samples, sent)
    assert u == pytest.approx(math.sqrt((0.01 + 0.0 + 0.01) / 3))
    assert w == pytest.approx(math.sqrt(0.25 / 3))
    assert velocity_error(samples, sent, 1.0, 2.0) == pytest.approx(
        (math.sqrt(0.01 / 2), math.sqrt(0.25 / 2)))
    with pytest.raises(ConfigError):
        velocity_error(samples, sent, 5.0, 6.0)


@pytest.mark.parametrize('args', [(0.0, 10.0, 'steps', ((0.0, 0.0),)),
                                  (1.0, 0.0, 'steps', ((0.0, 0.0),)),
                                  (1.0, 10.0, 'sine', ((0.0, 0.0),)),
                                  (1.0, 10.0, 'ramp', ((0.0, 0.0),))])
def test_a_bad_segment_is_refused(args):
    with pytest.raises(ConfigError):
        Segment(*args)
    with pytest.raises(ConfigError):
        SourceProfile(())
