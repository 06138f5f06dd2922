"""Kinematic controller, Eq. 4: feed-forward, closed form at chosen poses, Eq. 8."""

import math

import pytest

from smnac_ros.core.errors import ConfigError
from smnac_ros.core.kinematic import KinematicController

pytestmark = pytest.mark.no_ros


def test_zero_error_is_pure_feed_forward():
    kin = KinematicController(a=0.2)
    psi = 0.3
    x, y = 1.0, -0.5
    hx, hy = x + 0.2 * math.cos(psi), y + 0.2 * math.sin(psi)
    u, w, ex, ey = kin.compute(x, y, psi, hx, hy, 0.1, 0.05)
    assert (ex, ey) == pytest.approx((0.0, 0.0), abs=1e-15)
    assert u == pytest.approx(math.cos(psi) * 0.1 + math.sin(psi) * 0.05, abs=1e-15)
    assert w == pytest.approx((-math.sin(psi) * 0.1 + math.cos(psi) * 0.05) / 0.2, abs=1e-14)


def test_closed_form_at_origin():
    # h = (0.2, 0); h_d = (0.3, 0.1): h~ = (0.1, 0.1); L = 0.3 tanh(0.7 / 0.3 * 0.1)
    kin = KinematicController(a=0.2, kx=0.7, ky=0.7, lx=0.3, ly=0.3)
    u, w, ex, ey = kin.compute(0.0, 0.0, 0.0, 0.3, 0.1, 0.0, 0.0)
    corr = 0.3 * math.tanh(0.7 / 0.3 * 0.1)
    assert corr == pytest.approx(0.0687567, abs=1e-6)
    assert (ex, ey) == pytest.approx((0.1, 0.1))
    assert u == pytest.approx(corr, abs=1e-12)
    assert w == pytest.approx(corr / 0.2, abs=1e-12)


def test_closed_form_facing_up():
    # psi = pi/2: u_ref = vy, omega_ref = -vx / a
    kin = KinematicController(a=0.5, kx=1.0, ky=2.0, lx=1.0, ly=1.0)
    u, w, ex, ey = kin.compute(0.0, 0.0, math.pi / 2, 0.2, 0.5, 0.1, 0.0)
    assert (ex, ey) == pytest.approx((0.2, 0.0), abs=1e-12)
    vx = 0.1 + math.tanh(0.2)
    assert u == pytest.approx(0.0, abs=1e-12)
    assert w == pytest.approx(-vx / 0.5, abs=1e-12)


def test_saturation_bounds_the_correction():
    kin = KinematicController(a=0.2, lx=0.3, ly=0.3)
    u, w, _, _ = kin.compute(0.0, 0.0, 0.0, 100.0, 0.0, 0.0, 0.0)
    assert u == pytest.approx(0.3, abs=1e-9)


def test_error_decays_as_eq8_under_perfect_velocity_tracking():
    # dh/dt = H x_ref exactly: dh~/dt = -L(h~) for a fixed target; integrate with small steps
    kin = KinematicController(a=0.2, kx=0.7, ky=0.7, lx=10.0, ly=10.0)
    x, y, psi = 0.0, 0.0, 0.0
    dt = 1e-3
    for _ in range(1000):
        u, w, ex, ey = kin.compute(x, y, psi, 0.5, 0.3, 0.0, 0.0)
        x += dt * u * math.cos(psi)
        y += dt * u * math.sin(psi)
        psi += dt * w
    _, _, ex, ey = kin.compute(x, y, psi, 0.5, 0.3, 0.0, 0.0)
    # with lx, ly large, L(h~) ~ 0.7 h~: h~(1 s) = h~(0) exp(-0.7)
    assert ex == pytest.approx(0.3 * math.exp(-0.7), rel=2e-3)
    assert ey == pytest.approx(0.3 * math.exp(-0.7), rel=2e-3)


def test_rejects_bad_gain():
    with pytest.raises(ConfigError, match='kx must be > 0'):
        KinematicController(kx=-1.0)
