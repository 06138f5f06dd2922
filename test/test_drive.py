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


class _Recorder:
    """A plant that records what it is given: (setpoint, duration) per step."""

    internal_step = 0.005
    max_linear_speed = 0.75
    max_angular_speed = 1.75

    def __init__(self):
        self.steps = []
        self.state = RobotState()

    def saturate(self, u1, u2):
        return PioneerModel.saturate(self, u1, u2)

    def step(self, u1, u2, duration):
        self.steps.append((u1, u2, duration))
        return self.state

    def integral(self):
        """Return the time integrals of both setpoints and the total time."""
        return (sum(u * d for u, _, d in self.steps), sum(w * d for _, w, d in self.steps),
                sum(d for _, _, d in self.steps))


A, ALPHA = 0.3, math.radians(100.0)


def test_a_step_command_ramps_at_exactly_the_limits():
    plant, drive = _Recorder(), Drive(0.0, 5.0, accel_limits=(A, ALPHA))
    drive.command(0, 0.5, 1.0)
    drive.advance(plant, 0, T)
    assert drive.setpoint == pytest.approx((A * 0.1, ALPHA * 0.1), abs=1e-15)
    iu, iw, total = plant.integral()
    assert total == pytest.approx(0.1, abs=1e-15)
    # a linear ramp from rest: its integral is a t^2 / 2
    assert iu == pytest.approx(0.5 * A * 0.01, abs=1e-15)
    assert iw == pytest.approx(0.5 * ALPHA * 0.01, abs=1e-15)
    assert max(d for _, _, d in plant.steps) <= plant.internal_step + 1e-15
    for k in range(1, 10):
        drive.advance(plant, k * T, (k + 1) * T)
    # after 1 s: u at A * 1 s (below 0.5), omega reached 1.0 at 1 / ALPHA = 0.573 s
    assert drive.setpoint[0] == pytest.approx(A, abs=1e-14)
    assert drive.setpoint[1] == 1.0
    iu, iw, total = plant.integral()
    assert iu == pytest.approx(0.5 * A, abs=1e-14)
    t_w = 1.0 / ALPHA
    assert iw == pytest.approx(0.5 * t_w + 1.0 * (1.0 - t_w), abs=1e-14)
    for k in range(10, 20):
        drive.advance(plant, k * T, (k + 1) * T)
    assert drive.setpoint == (0.5, 1.0)
    assert plant.steps[-1][:2] == (0.5, 1.0)


def test_a_small_change_passes_unchanged_within_a_step():
    plant, drive = _Recorder(), Drive(0.0, 5.0, accel_limits=(A, ALPHA))
    drive.command(0, 0.02, -0.1)            # below A T = 0.03 and ALPHA T = 0.175
    drive.advance(plant, 0, T)
    assert drive.setpoint == (0.02, -0.1)
    iu, iw, _ = plant.integral()
    tu, tw = 0.02 / A, 0.1 / ALPHA
    assert iu == pytest.approx(0.02 * (0.1 - tu) + 0.5 * 0.02 * tu, abs=1e-15)
    assert iw == pytest.approx(-0.1 * (0.1 - tw) - 0.5 * 0.1 * tw, abs=1e-15)
    # the held rest of the step is one piece at the command itself
    assert plant.steps[-1][:2] == (0.02, -0.1)


def test_the_limiter_ramps_to_the_saturated_command():
    plant, drive = _Recorder(), Drive(0.0, 5.0, accel_limits=(A, ALPHA))
    drive.command(0, 2.0, 0.0)                 # u saturated at 0.75
    drive.advance(plant, 0, 3 * NS)
    assert drive.setpoint == (0.75, 0.0)       # reached at 2.5 s, held: 0.75, not 0.9
    assert max(u for u, _, _ in plant.steps) == 0.75
    drive.command(3 * NS, 2.0, math.nan)       # a non-finite command: a stop, ramped
    drive.advance(plant, 3 * NS, 4 * NS)
    assert drive.setpoint == pytest.approx((0.75 - A, 0.0), abs=1e-14)


def test_the_watchdog_stop_ramps_down_at_the_limit():
    plant, drive = _Recorder(), Drive(0.0, 0.5, accel_limits=(A, ALPHA))
    drive.command(0, 0.5, 0.0)
    drive.advance(plant, 0, 4 * T)
    drive.command(4 * T, 0.5, 0.0)
    drive.advance(plant, 4 * T, 9 * T)         # the watchdog fires at 0.9 s
    assert drive.stopped and drive.setpoint[0] == pytest.approx(0.9 * A, abs=1e-14)
    drive.advance(plant, 9 * T, 15 * T)
    assert drive.setpoint[0] == pytest.approx(0.9 * A - 0.6 * A, abs=1e-14)
    drive.advance(plant, 15 * T, 20 * T)
    assert drive.setpoint == (0.0, 0.0)


def test_without_limits_the_plant_gets_the_command_itself():
    plant, drive = _Recorder(), Drive(0.0, 5.0)
    drive.command(0, 0.5, 1.0)
    drive.advance(plant, 0, T)
    assert plant.steps == [(0.5, 1.0, 0.1)]


@pytest.mark.parametrize('limits', [(0.0, 1.0), (1.0, -1.0), (math.nan, 1.0), (1.0,),
                                    'fast', (1.0, 2.0, 3.0)])
def test_invalid_accel_limits_are_refused(limits):
    with pytest.raises(ConfigError, match='accel_limits'):
        Drive(0.0, 0.5, accel_limits=limits)


def test_an_infinite_limit_leaves_its_channel_unlimited():
    plant, drive = _Recorder(), Drive(0.0, 5.0, accel_limits=(math.inf, ALPHA))
    drive.command(0, 0.5, 1.0)
    drive.advance(plant, 0, T)
    assert drive.setpoint == pytest.approx((0.5, ALPHA * 0.1), abs=1e-15)
    assert plant.steps[0][0] == 0.5


@pytest.mark.timeout(10)
def test_a_residue_of_an_interval_below_the_ramp_resolution_ends_the_ramp():
    # pieces summed in floats leave such residues: the setpoint is held over them (this
    # once looped for ever)
    plant, drive = _Recorder(), Drive(0.0, 5.0, accel_limits=(A, ALPHA))
    drive.command(0, 0.5, 1.0)
    drive.advance(plant, 0, 1)
    drive._ramp(plant, 1e-13)
    assert plant.steps[-1] == (*drive.setpoint, 1e-13)
    assert drive.setpoint[0] < 0.5
