"""Unit tests of smnac_ros.core.drive: transport delay, command watchdog, odometry quantisation."""

import math

import pytest

from smnac_ros.core.drive import Drive, PROFILES, quantize, quantize_odometry, Resolution
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.model import PioneerModel, RobotState
from smnac_ros.core.stamps import NS

pytestmark = pytest.mark.no_ros

T = NS // 10  # a 0.1 s control period in ns


def test_without_delay_a_step_is_exactly_the_offline_loop_step():
    a, b = PioneerModel(), PioneerModel()
    drive = Drive(0.0, 0.5)
    for k in range(30):
        cmd = (0.3 + 0.01 * k, 0.5 - 0.02 * k)
        drive.command(k * T, *cmd)
        drive.advance(a, k * T, (k + 1) * T)
        b.step(*cmd, 0.1)
        assert a.state == b.state


def test_a_command_takes_effect_transport_delay_after_it_was_sent():
    a, b = PioneerModel(), PioneerModel()
    drive = Drive(0.03, 0.5)
    drive.command(0, 0.4, 0.2)
    drive.advance(a, 0, T)
    b.step(0.0, 0.0, 0.03)
    b.step(0.4, 0.2, 0.07)
    assert a.state.u == pytest.approx(b.state.u, abs=1e-12)
    assert a.state.x == pytest.approx(b.state.x, abs=1e-12)


def test_the_watchdog_stops_the_robot_cmd_timeout_after_the_last_command():
    model = PioneerModel()
    drive = Drive(0.0, 0.5)
    drive.command(0, 0.5, 0.0)
    drive.advance(model, 0, 4 * T)
    assert not drive.stopped and model.state.u > 0.3
    drive.advance(model, 4 * T, 30 * T)
    assert drive.stopped and drive.timeouts == 1 and drive.current == (0.0, 0.0)
    assert abs(model.state.u) < 0.01
    drive.command(30 * T, 0.2, 0.0)
    drive.advance(model, 30 * T, 31 * T)
    assert not drive.stopped and drive.current == (0.2, 0.0)


@pytest.mark.parametrize('delay,timeout', [(-0.1, 0.5), (math.nan, 0.5), (2.0, 0.5),
                                           (0.0, 0.0), (0.0, math.inf)])
def test_invalid_settings_are_refused(delay, timeout):
    with pytest.raises(ConfigError):
        Drive(delay, timeout)


def test_odometry_is_quantised_like_a_pioneer_reports_it():
    res = Resolution(**{k.replace('_resolution', ''): v
                        for k, v in PROFILES['pioneer2dx_real'].items()
                        if k.endswith('_resolution')})
    s = quantize_odometry(RobotState(t=1.0, x=1.23456, y=-0.0004, psi=3.1414, u=0.12345,
                                     omega=0.5), res)
    assert s.x == pytest.approx(1.235) and s.y == pytest.approx(0.0)
    assert s.u == pytest.approx(0.123)
    assert abs(s.psi - round(3.1414 / res.yaw) * res.yaw) < 1e-12
    assert quantize(0.37, 0.0) == 0.37
    with pytest.raises(ConfigError):
        Resolution(position=-1.0)


def test_profiles_name_the_same_settings():
    assert set(PROFILES) >= {'ideal', 'pioneer2dx_real'}
    keys = set(PROFILES['ideal'])
    assert all(set(p) == keys for p in PROFILES.values())
    assert PROFILES['pioneer2dx_real']['odom_rate'] == 10.0
