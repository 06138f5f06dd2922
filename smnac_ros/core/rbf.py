"""
Gaussian radial basis functions of the SMNAC network, Eqs. 26, 29 and 38-39.

References
----------
Rossomando, Soria, Carelli (2013): activation ``xi_j(x) = exp(-zeta_j^2 |x - c_j|^2)``
(Eq. 26), network output ``f^ = theta_f^T xi(x)`` (Eq. 29), derivatives ``Xi`` and ``Phi`` of
``xi`` with respect to the centres and spreads (Eq. 39).

"""

from __future__ import annotations

import numpy as np

__all__ = ['activations', 'output', 'gradients']


def activations(x: np.ndarray, c: np.ndarray, zeta: np.ndarray,
                neg_zeta2: np.ndarray | None = None) -> np.ndarray:
    """
    Return ``xi`` (shape ``(m,)``): ``xi_j = exp(-zeta_j^2 |x - c_j|^2)``, Eq. 26.

    ``x`` has shape ``(n,)``, the centres ``c`` shape ``(m, n)``, the spreads ``zeta``
    shape ``(m,)``; ``neg_zeta2``: ``-(zeta * zeta)`` when the caller has it already.
    """
    if neg_zeta2 is None:
        neg_zeta2 = -(zeta * zeta)
    d = x - c
    if d.ndim == 2 and d.shape[1] == 2:
        # the velocity plane: the squared distance on the two columns (einsum's numbers,
        # in fewer calls)
        d *= d
        return np.exp(neg_zeta2 * (d[:, 0] + d[:, 1]))
    return np.exp(neg_zeta2 * np.einsum('ij,ij->i', d, d))


def output(theta_f: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """Return ``f^ = theta_f xi`` (Eq. 29); ``theta_f`` has shape ``(outputs, m)``."""
    return theta_f @ xi


def gradients(x: np.ndarray, c: np.ndarray, zeta: np.ndarray,
              xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Return ``(dxi/dc, dxi/dzeta)`` of Eq. 39 at ``x``.

    ``dxi_j/dc_j = 2 zeta_j^2 (x - c_j) xi_j`` (shape ``(m, n)``) and
    ``dxi_j/dzeta_j = -2 zeta_j |x - c_j|^2 xi_j`` (shape ``(m,)``); ``xi`` is
    :func:`activations` at the same point.
    """
    d = x - c
    dxi_dc = (2.0 * zeta * zeta * xi)[:, None] * d
    dxi_dzeta = -2.0 * zeta * np.einsum('ij,ij->i', d, d) * xi
    return dxi_dc, dxi_dzeta
