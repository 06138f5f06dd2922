"""Sw1 keeps every command within the speed limits, in every mode and blend (no ROS)."""

import math

import pytest
from smnac_ros.core.baselines import Command, KinematicOnly
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.smnac import Smnac, SmnacConfig
from smnac_ros.core.switch import Sw1

pytestmark = pytest.mark.no_ros

LIMITS = (0.75, 1.75)


class _Const:
    """A dynamic controller that commands ``cmd`` and has no limits of its own."""

    def __init__(self, cmd=(1.0, 1.0)):
        self.cmd = cmd

    def update(self, t, x, x_ref, applied=None):
        return Command(*self.cmd)


def test_sw1_off_clips_the_reference_channel_by_channel():
    sw1 = Sw1(_Const(), blend_time=1.0, limits=LIMITS)
    out = sw1.step(0.0, (0.0, 0.0), (1.2, -2.65))
    assert (out.u1, out.u2, out.clipped) == (0.75, -1.75, True)
    out = sw1.step(0.1, (0.0, 0.0), (0.3, 0.25))
    assert (out.u1, out.u2, out.clipped) == (0.3, 0.25, False)
    out = sw1.step(0.2, (0.0, 0.0), (-0.75, 1.75))   # at the limits: not clipped
    assert (out.u1, out.u2, out.clipped) == (-0.75, 1.75, False)


def test_the_blend_to_sw1_on_starts_from_the_clipped_reference():
    # the case: x_ref -2.65 rad/s with Sw1 off, then Sw1 on towards a command of 0
    sw1 = Sw1(_Const((0.0, 0.0)), blend_time=1.0, limits=LIMITS)
    sw1.step(0.0, (0.0, 0.0), (0.0, -2.65))
    assert sw1.last == (0.0, -1.75)
    sw1.set(True, 0.0)
    got = [sw1.step(t, (0.0, 0.0), (0.0, -2.65))[:2] for t in (0.0, 0.25, 0.5)]
    # from -1.75 (not -2.65) linearly to 0 over 1 s
    assert got == [(0.0, -1.75), (0.0, -1.3125), (0.0, -0.875)]


def test_the_controllers_command_is_clipped_too_and_the_limits_can_be_lowered_mid_blend():
    sw1 = Sw1(_Const((2.0, -3.0)), blend_time=1.0, on=True, limits=LIMITS)
    out = sw1.step(0.0, (0.0, 0.0), (0.0, 0.0))
    assert (out.u1, out.u2, out.clipped) == (0.75, -1.75, True)
    sw1.set(False, 0.0)
    sw1._limits = (0.5, 1.0)   # lower limits while the blend runs from (0.75, -1.75)
    out = sw1.step(0.5, (0.0, 0.0), (0.0, 0.0))
    # from the start clipped to (0.5, -1.0), halfway to (0, 0)
    assert (out.u1, out.u2, out.clipped) == (0.25, -0.5, True)


def test_without_limits_of_its_own_sw1_takes_the_controllers():
    smnac = Smnac(SmnacConfig(max_linear_speed=0.5, max_angular_speed=1.0))
    assert Sw1(smnac).limits == (0.5, 1.0)
    assert Sw1(KinematicOnly(0.6, 1.2)).limits == (0.6, 1.2)
    assert Sw1(_Const()).limits is None
    # given ones win
    assert Sw1(smnac, limits=LIMITS).limits == LIMITS
    out = Sw1(smnac).step(0.0, (0.0, 0.0), (0.9, 1.5))
    assert out[:2] == (0.5, 1.0)


def test_an_smnac_rebuilt_with_new_limits_is_followed():
    sw1 = Sw1(Smnac(SmnacConfig()))
    assert sw1.limits == LIMITS
    sw1.controller = Smnac(SmnacConfig(max_linear_speed=0.4, max_angular_speed=0.8))
    assert sw1.step(0.0, (0.0, 0.0), (1.0, -1.0))[:2] == (0.4, -0.8)


@pytest.mark.parametrize('limits', [(0.0, 1.0), (1.0, math.inf), (math.nan, 1.0), (1.0,),
                                    'ab'])
def test_bad_limits_are_a_config_error(limits):
    with pytest.raises(ConfigError, match='Sw1 limits'):
        Sw1(_Const(), limits=limits)


def test_many_switches_never_leave_the_limits():
    sw1 = Sw1(_Const((0.7, -1.7)), blend_time=0.3, limits=LIMITS)
    worst = (0.0, 0.0)
    for k in range(400):
        t = 0.05 * k
        if k % 7 == 0:
            sw1.set(not sw1.on, t)
        xref = (3.0 * math.sin(0.3 * k), -5.0 * math.cos(0.7 * k))
        out = sw1.step(t, (0.0, 0.0), xref)
        worst = (max(worst[0], abs(out.u1)), max(worst[1], abs(out.u2)))
    assert worst[0] <= LIMITS[0] and worst[1] <= LIMITS[1]
    assert worst == (0.75, 1.75)   # reached: the references go well beyond them


def test_sw1_says_when_the_base_is_alone():
    # the held modes send the source's own reference only while Sw1 is off and no blend runs
    sw1 = Sw1(KinematicOnly(), blend_time=1.0)
    assert sw1.base_alone(0.0)
    sw1.set(True, 2.0)
    assert sw1.blending(2.5) and not sw1.base_alone(2.5)
    assert not sw1.blending(3.0) and not sw1.base_alone(3.0)  # on
    sw1.set(False, 5.0)
    assert sw1.blending(5.99) and not sw1.base_alone(5.99)
    assert not sw1.blending(6.0) and sw1.base_alone(6.0)
    instant = Sw1(KinematicOnly(), blend_time=0.0)
    instant.set(True, 1.0)
    instant.set(False, 2.0)
    assert instant.base_alone(2.0)
