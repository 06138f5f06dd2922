"""Unit tests of smnac_ros.core.wheelbase and core.plants: a robot that is not Eq. 2."""

import math

import numpy as np
import pytest

from smnac_ros.core.drive import Drive
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.model import Disturbance, PIONEER_3DX, PioneerModel
from smnac_ros.core.plants import make_plant, plant_theta, PLANTS
from smnac_ros.core.stamps import NS
from smnac_ros.core.wheelbase import WheelBase

pytestmark = pytest.mark.no_ros

R, TRACK, TAU = 0.0975, 0.33, 0.4


def test_a_constant_setpoint_is_reached_exactly_after_the_transient():
    wb = WheelBase()
    wb.step(0.4, -0.6, 3.0)
    assert wb.state.u == pytest.approx(0.4, abs=1e-9)
    assert wb.state.omega == pytest.approx(-0.6, abs=1e-9)
    # the integral carries the viscous friction: torque = friction at the steady speeds
    (wr, wl), (tr, tl) = wb.wheel_speeds, wb.torques
    assert tr == pytest.approx(wb.viscous_friction * wr, abs=1e-9)
    assert tl == pytest.approx(wb.viscous_friction * wl, abs=1e-9)
    assert wb.saturated_steps > 0         # a step from rest hits the torque limit first


def test_odometry_comes_from_the_wheel_speeds():
    wb = WheelBase()
    wb.step(0.3, 0.8, 0.37)
    wr, wl = wb.wheel_speeds
    assert wb.state.u == pytest.approx(R * (wr + wl) / 2.0, abs=1e-15)
    assert wb.state.omega == pytest.approx(R * (wr - wl) / TRACK, abs=1e-15)
    assert wb.odometry(10.0, 2.0) == pytest.approx((R * 6.0, R * 8.0 / TRACK))
    spin = WheelBase()
    spin.step(0.0, 1.0, 2.0)             # a turn on the spot: the wheels turn opposite ways
    wr, wl = spin.wheel_speeds
    assert wr == pytest.approx(-wl, abs=1e-12)
    assert wr == pytest.approx(1.0 * TRACK / 2.0 / R, abs=1e-9)


@pytest.mark.parametrize('payload', [0.0, 10.0])
def test_the_torque_limit_caps_the_acceleration(payload):
    # massless, frictionless wheels: the chassis accelerates at (2 tau_max / r) / mass
    wb = WheelBase(payload=payload, wheel_inertia=0.0, viscous_friction=0.0)
    wb.step(0.75, 0.0, 0.02)
    assert wb.torques == (TAU, TAU)
    cap = (2.0 * TAU / R) / (9.0 + payload)
    assert wb.state.u == pytest.approx(cap * 0.02, rel=1e-12)
    # with the wheels' inertia and friction: M du/dt = 2 tau / r - 2 b u / r^2 from rest
    wb = WheelBase(payload=payload)
    wb.step(0.75, 0.0, 0.02)
    m = 9.0 + payload + 2.0 * wb.wheel_inertia / R ** 2
    k = 2.0 * wb.viscous_friction / (R ** 2 * m)
    exact = (2.0 * TAU / R) / m / k * (1.0 - math.exp(-k * 0.02))
    assert wb.state.u == pytest.approx(exact, rel=1e-3)


def test_unloaded_it_follows_the_firmware_ramp_within_tens_of_ms():
    a_lim = 0.3
    wb, drive = WheelBase(), Drive(0.0, 5.0, accel_limits=(a_lim, math.radians(100.0)))
    drive.command(0, 0.3, 0.0)
    lag = []
    for k in range(150):
        drive.advance(wb, k * NS // 100, (k + 1) * NS // 100)
        lag.append(drive.setpoint[0] - wb.state.u)
    assert max(abs(v) for v in lag) / a_lim < 0.03    # behind by less than 30 ms of ramp
    assert wb.saturated_steps == 0
    # with 10 kg, accelerating while turning at the firmware's limits saturates a motor
    for payload, saturates in ((0.0, False), (10.0, True)):
        wb, drive = WheelBase(payload=payload), Drive(0.0, 5.0, accel_limits=(0.3, 1.745))
        drive.command(0, 0.5, 1.5)
        drive.advance(wb, 0, NS)
        assert (wb.saturated_steps > 0) == saturates, payload


def _rise_time(wb, target=0.5, level=0.9):
    t = 0.0
    while wb.state.u < level * target:
        wb.step(target, 0.0, 0.001)
        t += 0.001
        assert t < 5.0
    return t


def test_a_payload_slows_the_response():
    light, heavy = _rise_time(WheelBase()), _rise_time(WheelBase(payload=10.0))
    assert heavy > 1.5 * light
    # picked up mid-run: the same robot until the change, slower after it
    a, b = WheelBase(), WheelBase(payload_change_time=1.0, loaded_payload=10.0)
    a.step(0.2, 0.0, 1.0)
    b.step(0.2, 0.0, 1.0)
    assert a.state == b.state and b.payload_in_force == 10.0
    assert _rise_time(b) > _rise_time(a) * 1.2
    # a change inside one step call acts from its time on, as one at a call's boundary
    inside = WheelBase(payload_change_time=0.2, loaded_payload=10.0)
    inside.step(0.6, 0.0, 0.5)
    split, never = WheelBase(), WheelBase()
    split.step(0.6, 0.0, 0.2)
    split.set_payload(10.0)
    split.step(0.6, 0.0, 0.3)
    never.step(0.6, 0.0, 0.5)
    assert inside.state.u == pytest.approx(split.state.u, abs=2e-4)
    assert abs(never.state.u - split.state.u) > 0.02
    c = WheelBase()
    c.set_payload(10.0)
    assert c.inertias() == WheelBase(payload=10.0).inertias()
    with pytest.raises(ConfigError, match='payload'):
        c.set_payload(-1.0)


def test_the_wheelbase_has_no_theta():
    wb = WheelBase()
    with pytest.raises(ConfigError, match='no theta'):
        wb.theta
    with pytest.raises(ConfigError, match='no theta'):
        wb.theta = PIONEER_3DX
    with pytest.raises(ConfigError, match='no theta'):
        wb.active_theta
    assert plant_theta(wb) is None and plant_theta(PioneerModel()) is not None


@pytest.mark.parametrize('fields', [{'mass': 0.0}, {'max_torque': -1.0}, {'kp': math.nan},
                                    {'payload': -2.0}, {'internal_step': 0.01},
                                    {'payload_change_time': 3.0}, {'track': 'wide'},
                                    {'payload_change_time': 3.0, 'loaded_payload': -1.0}])
def test_invalid_parameters_are_refused(fields):
    with pytest.raises(ConfigError):
        WheelBase(**fields)


def test_noise_and_disturbances_act_as_on_the_model():
    quiet = WheelBase()
    noisy = WheelBase(disturbance=Disturbance(velocity_noise_std=(0.01, 0.02)), seed=3)
    pushed = WheelBase(disturbance=Disturbance(delta_x=(0.05, 0.0)))
    for wb in (quiet, noisy, pushed):
        wb.step(0.3, 0.0, 1.0)
    first = noisy.measure()
    assert noisy.state == quiet.state and first.u != quiet.measure().u
    assert pushed.state.u > quiet.state.u          # until the integral catches up
    again = WheelBase(disturbance=Disturbance(velocity_noise_std=(0.01, 0.02)), seed=3)
    again.step(0.3, 0.0, 1.0)
    assert again.measure() == first


def test_the_registry_builds_each_plant():
    assert set(PLANTS) == {'model', 'wheelbase', 'mujoco'}  # mujoco: test_mujoco_base
    scn = Scenario(initial_pose=(1.0, 2.0, 0.5), seed=4, a=0.25,
                   kinematic=None, max_linear_speed=0.6)
    model = make_plant(scn)
    expected = PioneerModel(theta=scn.robot_theta, a=0.25, max_linear_speed=0.6, seed=4)
    expected.reset(1.0, 2.0, 0.5)
    assert type(model) is PioneerModel and model == expected
    wb = make_plant(Scenario(plant='wheelbase', initial_pose=(1.0, 2.0, 0.5), a=0.25,
                             max_linear_speed=0.6, plant_options={'max_torque': 0.8}))
    assert type(wb) is WheelBase and wb.max_torque == 0.8 and wb.a == 0.25
    assert wb.max_linear_speed == 0.6 and (wb.state.x, wb.state.y) == (1.0, 2.0)
    with pytest.raises(ConfigError, match='unknown wheelbase option'):
        make_plant(Scenario(plant='wheelbase', plant_options={'theta': 1.0}))


@pytest.mark.parametrize('fields,message', [
    ({'plant': 'gazebo'}, 'unknown plant'),
    ({'plant': 'wheelbase', 'theta_schedule': [(1.0, PIONEER_3DX)]}, 'has no theta'),
    ({'plant': 'wheelbase', 'load_change_time': 1.0, 'loaded_theta': PIONEER_3DX},
     'has no theta'),
    ({'payload_schedule': [(1.0, 10.0)]}, 'the model plant has no mass'),
    ({'plant_options': {'mass': 12.0}}, "plant 'model' takes none"),
    ({'plant': 'wheelbase', 'payload_schedule': [(1.0, -3.0)]}, 'payload in kg >= 0'),
    ({'plant': 'wheelbase', 'payload_schedule': [(1.0, 'heavy')]}, 'a payload in kg'),
    ({'plant': 'wheelbase', 'plant_options': {'mass': -1.0}}, 'mass must be'),
])
def test_scenarios_that_do_not_fit_the_plant_are_refused(fields, message):
    with pytest.raises(ConfigError, match=message):
        simulate(Scenario(duration=1.0, **fields))


def test_the_loop_applies_the_payload_schedule_at_its_time():
    seen = []
    scn = Scenario(controller='kinematic', plant='wheelbase', duration=12.0,
                   payload_schedule=[(5.05, 10.0)], accel_limits=(0.3, 1.745))
    res = simulate(scn, hook=lambda step: seen.append(step.model.payload_in_force))
    seen = np.array(seen)
    assert np.all(seen[res.t < 5.05] == 0.0) and np.all(seen[res.t > 5.05] == 10.0)
    # inside a period (5.05 s) the change comes at its time: not the run of a change at 5.1 s
    late = simulate(Scenario(controller='kinematic', plant='wheelbase', duration=12.0,
                             payload_schedule=[(5.1, 10.0)], accel_limits=(0.3, 1.745)))
    early = res.t <= 5.05
    assert np.array_equal(res.pose[early], late.pose[early])
    assert np.max(np.abs(res.pose - late.pose)) > 0.0
    # and the wheelbase is a robot the kinematic controller tracks
    assert res.finite and res.metrics['steady_rms_error_m'] < 0.01
