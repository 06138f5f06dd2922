"""The held velocity reference of a source that knows no odometry stamps (core.held_reference)."""

from __future__ import annotations

import math

import pytest

from smnac_ros.core.errors import ConfigError
from smnac_ros.core.held_reference import HeldReference, Shaping
from smnac_ros.core.stamps import NS

T = NS // 10  # 10 Hz odometry


def test_nothing_held_until_a_reference_comes():
    held = HeldReference()
    assert held.step(0, (0.0, 0.0)) is None
    held.receive((0.4, 0.2))
    assert held.raw == (0.4, 0.2)


def test_the_model_starts_at_the_measured_velocity_and_follows_first_order():
    held = HeldReference(Shaping(time_constant=0.1))
    held.receive((0.5, 1.0))
    first = held.step(0, (0.1, -0.2))
    assert first.raw == (0.5, 1.0)
    assert first.shaped == (0.1, -0.2)  # where the robot is, not a jump
    second = held.step(T, (0.1, -0.2))
    a = 1.0 - math.exp(-1.0)  # dt = tau
    assert second.shaped[0] == pytest.approx(0.1 + a * 0.4, abs=1e-12)
    assert second.shaped[1] == pytest.approx(-0.2 + a * 1.2, abs=1e-12)


def test_the_acceleration_limits_bound_the_slope():
    held = HeldReference(Shaping(time_constant=0.0, accel_limits=(0.3, 1.0)))
    held.receive((0.5, -1.0))
    held.step(0, (0.0, 0.0))
    shaped = [held.step(k * T, (0.0, 0.0)).shaped for k in range(1, 4)]
    assert [s[0] for s in shaped] == pytest.approx([0.03, 0.06, 0.09], abs=1e-12)
    assert [s[1] for s in shaped] == pytest.approx([-0.1, -0.2, -0.3], abs=1e-12)


def test_without_filter_or_limits_the_source_passes():
    held = HeldReference(Shaping(time_constant=0.0))
    held.receive((0.3, 0.4))
    assert held.step(0, (0.0, 0.0)).shaped == (0.3, 0.4)


def test_a_gap_or_a_stamp_back_starts_the_model_again_at_the_robot():
    held = HeldReference(Shaping(time_constant=0.1, max_gap=0.5))
    held.receive((0.5, 0.0))
    for k in range(20):
        held.step(k * T, (0.0, 0.0))
    assert held.step(20 * T, (0.0, 0.0)).shaped[0] == pytest.approx(0.5, abs=1e-6)
    assert held.step(20 * T + NS, (0.2, 0.0)).shaped == (0.2, 0.0)  # 1 s gap
    assert held.step(5 * T, (0.1, 0.0)).shaped == (0.1, 0.0)  # went back


def test_clear_forgets_the_reference():
    held = HeldReference()
    held.receive((0.5, 0.0))
    held.step(0, (0.0, 0.0))
    held.clear()
    assert held.raw is None and held.step(T, (0.0, 0.0)) is None


@pytest.mark.parametrize('bad', [{'time_constant': -0.1}, {'max_gap': 0.0},
                                 {'accel_limits': (math.nan, 0.0)},
                                 {'time_constant': math.inf}])
def test_bad_shaping_is_refused(bad):
    with pytest.raises(ConfigError, match='held reference'):
        Shaping(**bad)
