"""RBF network, Eqs. 26, 29, 39 (core.smnac.laws): outputs by hand, gradients by differences."""

import math

import numpy as np
import pytest

from smnac_ros.core.smnac import laws

pytestmark = pytest.mark.no_ros

UNSCALED = np.array([1.0, 1.0])


def xi_at(x, c, zeta, scale=UNSCALED):
    out = np.empty(len(zeta))
    laws.activations(x[0], x[1], c, zeta, scale, out)
    return out


def test_activations_by_hand():
    c = np.array([[0.0, 0.0], [1.0, 1.0]])
    zeta = np.array([1.0, 2.0])
    xi = xi_at((0.5, 0.0), c, zeta)
    # |x - c1|^2 = 0.25, |x - c2|^2 = 0.25 + 1 = 1.25
    assert xi == pytest.approx([math.exp(-0.25), math.exp(-4.0 * 1.25)], abs=1e-15)
    # on velocities scaled by 1 / the speed limits: (0.5, 0) against (1, 1) scaled by (2, 0.5)
    # is (-1, -0.5): |.|^2 = 1.25
    xi = xi_at((0.5, 0.0), c, zeta, np.array([2.0, 0.5]))
    assert xi[1] == pytest.approx(math.exp(-4.0 * 1.25), abs=1e-15)


def test_gradients_match_finite_differences():
    rng = np.random.default_rng(1)
    c = rng.normal(size=(5, 2))
    zeta = rng.uniform(0.5, 2.0, size=5)
    x = rng.normal(size=2)
    xi = xi_at(x, c, zeta)
    dxi_dc, dxi_dzeta = np.empty((5, 2)), np.empty(5)
    laws.gradients(x[0], x[1], c, zeta, UNSCALED, xi, dxi_dc, dxi_dzeta)
    h = 1e-6
    for j in range(5):
        for k in range(2):
            cp, cm = c.copy(), c.copy()
            cp[j, k] += h
            cm[j, k] -= h
            fd = (xi_at(x, cp, zeta)[j] - xi_at(x, cm, zeta)[j]) / (2 * h)
            assert dxi_dc[j, k] == pytest.approx(fd, abs=1e-8)
        zp, zm = zeta.copy(), zeta.copy()
        zp[j] += h
        zm[j] -= h
        fd = (xi_at(x, c, zp)[j] - xi_at(x, c, zm)[j]) / (2 * h)
        assert dxi_dzeta[j] == pytest.approx(fd, abs=1e-8)
