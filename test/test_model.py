"""Pioneer model, Eqs. 1-2: derivatives by hand, integration against closed forms."""

import math

import pytest

from smnac_ros.core.errors import ConfigError
from smnac_ros.core.model import (
    Disturbance, parse_theta, PIONEER_2DX, PIONEER_3DX, PioneerModel, point_h, Theta,
    velocity_derivative)

pytestmark = pytest.mark.no_ros


def test_velocity_derivative_by_hand():
    theta = Theta(0.5, 0.25, 0.1, 1.0, 0.2, 1.5)
    # du = (0.1 * 0.4^2 - 1.0 * 0.3 + 0.6) / 0.5 = (0.016 + 0.3) / 0.5 = 0.632
    # dw = (-0.2 * 0.3 * 0.4 - 1.5 * 0.4 + 0.8) / 0.25 = (-0.024 - 0.6 + 0.8) / 0.25 = 0.704
    du, dw = velocity_derivative(theta, 0.3, 0.4, 0.6, 0.8)
    assert du == pytest.approx(0.632, abs=1e-12)
    assert dw == pytest.approx(0.704, abs=1e-12)
    du, dw = velocity_derivative(theta, 0.3, 0.4, 0.6, 0.8, delta_x1=0.1, delta_x2=-0.2)
    assert (du, dw) == pytest.approx((0.732, 0.504), abs=1e-12)


def test_g_and_loaded():
    assert PIONEER_2DX.g == pytest.approx((1 / 0.3037, 1 / 0.2768))
    loaded = PIONEER_2DX.loaded(2.0)
    assert loaded.theta1 == pytest.approx(0.6074)
    assert loaded.theta2 == pytest.approx(0.5536)
    assert loaded.as_tuple()[2:] == PIONEER_2DX.as_tuple()[2:]


def test_point_h():
    assert point_h(1.0, 2.0, math.pi / 2, 0.2) == pytest.approx((1.0, 2.2))


def test_parse_theta():
    assert parse_theta('pioneer3dx') == PIONEER_3DX
    assert parse_theta('1,2,3,4,5,6').as_tuple() == (1, 2, 3, 4, 5, 6)
    with pytest.raises(ConfigError, match='six numbers.*got 5'):
        parse_theta('1,2,3,4,5')
    with pytest.raises(ConfigError, match='six comma-separated'):
        parse_theta('1,2,x,4,5,6')
    with pytest.raises(ConfigError, match='theta1 must be > 0'):
        parse_theta('-1,2,3,4,5,6')


def test_straight_line_matches_first_order_closed_form():
    # omega = 0: du/dt = (u1 - theta4 u) / theta1, so u(t) = u1/theta4 (1 - exp(-theta4 t/theta1))
    model = PioneerModel(theta=PIONEER_2DX)
    model.reset()
    t1, t4 = PIONEER_2DX.theta1, PIONEER_2DX.theta4
    u1 = 0.3
    for _ in range(10):
        model.step(u1, 0.0, 0.1)
    expected_u = u1 / t4 * (1 - math.exp(-t4 * 1.0 / t1))
    tau = t1 / t4
    expected_x = u1 / t4 * (1.0 - tau * (1 - math.exp(-1.0 / tau)))
    assert model.state.t == pytest.approx(1.0, abs=1e-12)
    assert model.state.u == pytest.approx(expected_u, abs=1e-9)
    assert model.state.x == pytest.approx(expected_x, abs=1e-9)
    assert model.state.y == 0.0 and model.state.omega == 0.0


def test_turning_in_place_matches_closed_form():
    # theta3 = theta5 = 0 decouples the channels: omega is first order with tau = theta2/theta6
    theta = Theta(0.3, 0.28, 0.0, 1.0, 0.0, 1.07)
    model = PioneerModel(theta=theta)
    model.reset()
    t2, t6 = theta.theta2, theta.theta6
    model.step(0.0, 0.5, 2.0)
    tau = t2 / t6
    assert model.state.omega == pytest.approx(0.5 / t6 * (1 - math.exp(-2.0 / tau)), abs=1e-9)
    psi = 0.5 / t6 * (2.0 - tau * (1 - math.exp(-2.0 / tau)))
    assert model.state.psi == pytest.approx(psi, abs=1e-9)
    assert model.state.u == 0.0


def test_saturation_and_non_finite_command():
    model = PioneerModel(max_linear_speed=0.5, max_angular_speed=1.0)
    assert model.saturate(2.0, -3.0) == (0.5, -1.0)
    assert model.saturate(float('nan'), 0.2) == (0.0, 0.0)
    model.step(float('inf'), 0.0, 0.5)
    assert model.state.u == 0.0


def test_payload_change_takes_effect_at_its_time():
    base = PioneerModel(theta=PIONEER_2DX)
    loaded = PioneerModel(theta=PIONEER_2DX, load_change_time=1.0,
                          loaded_theta=PIONEER_2DX.loaded(2.0))
    for m in (base, loaded):
        m.reset()
        m.step(0.3, 0.0, 1.0)
    assert loaded.state.u == pytest.approx(base.state.u, abs=1e-12)
    for m in (base, loaded):
        m.step(0.0, 0.0, 0.5)
    # the heavier robot decays more slowly once loaded
    assert loaded.state.u > base.state.u + 0.01


def test_slip_disturbance_moves_h():
    model = PioneerModel(disturbance=Disturbance(delta_r=(0.1, -0.05)))
    model.reset()
    model.step(0.0, 0.0, 2.0)
    assert (model.state.x, model.state.y) == pytest.approx((0.2, -0.1), abs=1e-9)


def test_noise_only_in_measurement_and_seeded():
    dist = Disturbance(velocity_noise_std=(0.01, 0.02))
    a, b = PioneerModel(disturbance=dist, seed=3), PioneerModel(disturbance=dist, seed=3)
    for m in (a, b):
        m.reset()
        m.step(0.2, 0.1, 0.5)
    ma, mb = a.measure(), b.measure()
    assert (ma.u, ma.omega) == (mb.u, mb.omega)
    assert ma.u != a.state.u


def test_invalid_configuration():
    with pytest.raises(ConfigError, match='internal_step'):
        PioneerModel(internal_step=0.5)
    with pytest.raises(ConfigError, match='go together'):
        PioneerModel(load_change_time=3.0)
    with pytest.raises(ConfigError, match='velocity_noise_std'):
        Disturbance(velocity_noise_std=(-1.0, 0.0))
