"""RBF network, Eqs. 26, 29, 39: outputs by hand, gradients against finite differences."""

import math

import numpy as np
import pytest

from smnac_ros.core import rbf

pytestmark = pytest.mark.no_ros


def test_activations_by_hand():
    c = np.array([[0.0, 0.0], [1.0, 1.0]])
    zeta = np.array([1.0, 2.0])
    xi = rbf.activations(np.array([0.5, 0.0]), c, zeta)
    # |x - c1|^2 = 0.25, |x - c2|^2 = 0.25 + 1 = 1.25
    assert xi == pytest.approx([math.exp(-0.25), math.exp(-4.0 * 1.25)], abs=1e-15)
    theta_f = np.array([[1.0, 2.0], [-1.0, 0.5]])
    assert rbf.output(theta_f, xi) == pytest.approx(
        [xi[0] + 2 * xi[1], -xi[0] + 0.5 * xi[1]], abs=1e-15)


def test_gradients_match_finite_differences():
    rng = np.random.default_rng(1)
    c = rng.normal(size=(5, 2))
    zeta = rng.uniform(0.5, 2.0, size=5)
    x = rng.normal(size=2)
    xi = rbf.activations(x, c, zeta)
    dxi_dc, dxi_dzeta = rbf.gradients(x, c, zeta, xi)
    h = 1e-6
    for j in range(5):
        for k in range(2):
            cp, cm = c.copy(), c.copy()
            cp[j, k] += h
            cm[j, k] -= h
            fd = (rbf.activations(x, cp, zeta)[j] - rbf.activations(x, cm, zeta)[j]) / (2 * h)
            assert dxi_dc[j, k] == pytest.approx(fd, abs=1e-8)
        zp, zm = zeta.copy(), zeta.copy()
        zp[j] += h
        zm[j] -= h
        fd = (rbf.activations(x, c, zp)[j] - rbf.activations(x, c, zm)[j]) / (2 * h)
        assert dxi_dzeta[j] == pytest.approx(fd, abs=1e-8)
