"""
Baseline dynamic controllers of the same model family, to compare the SMNAC against.

- :class:`KinematicOnly`: ``cmd = x_ref`` (the paper's run before Sw1).
- :class:`InverseDynamics`: De La Cruz & Carelli's model-based compensation with fixed
  parameters; with the true parameters it is the model-matching oracle.
- :class:`AdaptiveDynamics`: Martins et al. (2008), the same law with parameters adapted.

The compensation law, with ``sigma = dx_ref/dt + K tanh(x_ref - x)``::

    cmd = G(sigma, x) theta,
    G = [[sigma1, 0, -omega^2, u, 0, 0], [0, sigma2, 0, 0, u omega, omega]]

and, for the adaptive one, ``d theta^/dt = gamma^-1 G^T (x_ref - x) - gamma^-1 Gamma theta^``.

References
----------
C. De La Cruz, R. Carelli, "Dynamic modeling and centralized formation control of mobile
robots", IECON 2006. F. N. Martins, W. C. Celeste, R. Carelli, M. Sarcinelli-Filho,
T. F. Bastos-Filho, "An adaptive dynamic controller for autonomous mobile robot trajectory
tracking", Control Eng. Practice 16 (2008) 1354-1363.

"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from smnac_ros.core.errors import ConfigError, SampleError
from smnac_ros.core.filters import FilteredDerivative
from smnac_ros.core.model import PIONEER_2DX, Theta

__all__ = ['Command', 'KinematicOnly', 'InverseDynamics', 'AdaptiveDynamics', 'regressor']


class Command(NamedTuple):
    """A velocity command for the robot's servos."""

    u1: float
    u2: float
    saturated: bool = False


def regressor(sigma: np.ndarray, u: float, omega: float) -> np.ndarray:
    """Return ``G(sigma, x)`` (2 x 6) of the linear parametrisation ``cmd = G theta``."""
    return np.array([[sigma[0], 0.0, -omega * omega, u, 0.0, 0.0],
                     [0.0, sigma[1], 0.0, 0.0, u * omega, omega]])


class _Base:
    """Input checks, filtered dx_ref/dt and saturation shared by the model-based baselines."""

    def __init__(self, max_linear_speed: float, max_angular_speed: float,
                 derivative_time_constant: float, max_sample_gap: float) -> None:
        self.limit = np.array([max_linear_speed, max_angular_speed], dtype=float)
        self._xref_dot = FilteredDerivative(derivative_time_constant, max_sample_gap)
        self._t_prev: float | None = None

    def _check(self, t: float, x, x_ref) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float)
        xr = np.asarray(x_ref, dtype=float)
        if not (math.isfinite(t) and np.all(np.isfinite(x)) and np.all(np.isfinite(xr))):
            raise SampleError(f'non-finite sample rejected at t={t}')
        if self._t_prev is not None and t <= self._t_prev:
            raise SampleError(f'sample time {t} is not after the previous one ({self._t_prev})')
        self._t_prev = float(t)
        return x, xr

    def _saturate(self, cmd: np.ndarray) -> Command:
        out = np.clip(cmd, -self.limit, self.limit)
        return Command(float(out[0]), float(out[1]), bool(np.any(out != cmd)))

    def reset(self) -> None:
        """Clear the derivative filter."""
        self._xref_dot.reset()
        self._t_prev = None


class KinematicOnly(_Base):
    """Kinematic control only: the velocity references go straight to the servos."""

    def __init__(self, max_linear_speed: float = 0.75, max_angular_speed: float = 1.75) -> None:
        """Saturate at the robot's limits; nothing else."""
        super().__init__(max_linear_speed, max_angular_speed, 0.2, 0.5)

    def update(self, t: float, x, x_ref, applied=None) -> Command:
        """Return ``cmd = x_ref`` (saturated); ``applied`` is not used."""
        return self._saturate(self._check(t, x, x_ref)[1])


class InverseDynamics(_Base):
    """Model-based dynamic compensation with fixed parameters ``theta`` (De La Cruz, Carelli)."""

    def __init__(self, theta: Theta = PIONEER_2DX, K: tuple[float, float] = (1.0, 1.0),
                 max_linear_speed: float = 0.75, max_angular_speed: float = 1.75,
                 derivative_time_constant: float = 0.2, max_sample_gap: float = 0.5) -> None:
        """``theta``: the parameters it believes; ``K``: gains of the tanh velocity feedback."""
        super().__init__(max_linear_speed, max_angular_speed, derivative_time_constant,
                         max_sample_gap)
        self.theta_hat = np.array(theta.as_tuple(), dtype=float)
        self.K = np.asarray(K, dtype=float)
        if self.K.shape != (2,) or np.any(self.K <= 0) or not np.all(np.isfinite(self.K)):
            raise ConfigError(f'K needs two positive numbers, got {K}')

    def _sigma(self, t: float, x: np.ndarray, xr: np.ndarray) -> tuple[np.ndarray, float]:
        dt = self._xref_dot.update(t, xr)
        return self._xref_dot.value + self.K * np.tanh(xr - x), dt

    def update(self, t: float, x, x_ref, applied=None) -> Command:
        """Return ``G(sigma, x) theta`` (saturated); ``applied`` is not used."""
        x, xr = self._check(t, x, x_ref)
        sigma, _ = self._sigma(t, x, xr)
        return self._saturate(regressor(sigma, x[0], x[1]) @ self.theta_hat)


class AdaptiveDynamics(InverseDynamics):
    """Martins et al. (2008): inverse dynamics with ``theta^`` adapted with leakage."""

    def __init__(self, theta: Theta = PIONEER_2DX, K: tuple[float, float] = (1.0, 1.0),
                 gamma_inv: float | tuple[float, ...] = 5.0,
                 leakage: float | tuple[float, ...] = 1e-4, **kwargs) -> None:
        """``gamma_inv``: adaptation gains (diagonal of gamma^-1); ``leakage``: Gamma."""
        super().__init__(theta, K, **kwargs)
        self.theta0 = self.theta_hat.copy()
        self.gamma_inv = np.broadcast_to(np.asarray(gamma_inv, dtype=float), (6,)).copy()
        self.leakage = np.broadcast_to(np.asarray(leakage, dtype=float), (6,)).copy()
        if np.any(self.gamma_inv < 0) or np.any(self.leakage < 0):
            raise ConfigError('adaptive dynamics gains must be >= 0')

    def reset(self) -> None:
        """Forget the adapted parameters and the filter."""
        super().reset()
        self.theta_hat = self.theta0.copy()

    def update(self, t: float, x, x_ref, applied=None) -> Command:
        """Compensate with the current ``theta^``, then adapt it over the sample interval."""
        x, xr = self._check(t, x, x_ref)
        sigma, dt = self._sigma(t, x, xr)
        G = regressor(sigma, x[0], x[1])
        cmd = self._saturate(G @ self.theta_hat)
        if dt > 0.0 and not cmd.saturated:
            d_theta = self.gamma_inv * (G.T @ (xr - x)) - self.gamma_inv * self.leakage * (
                self.theta_hat)
            self.theta_hat = self.theta_hat + dt * d_theta
            # theta1, theta2, theta4, theta6 are physical: keep them positive
            for i in (0, 1, 3, 5):
                self.theta_hat[i] = max(self.theta_hat[i], 1e-3)
        return cmd
