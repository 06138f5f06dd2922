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

Like the SMNAC, each takes a sample transactionally: a sample that is not finite, implausible
(beyond ``PLAUSIBLE_FACTOR`` x the speed limits) or at a time that does not advance, or whose
command or adapted parameters would not be finite, raises :class:`SampleError` and leaves the
controller exactly as it was.

References
----------
C. De La Cruz, R. Carelli, "Dynamic modeling and centralized formation control of mobile
robots", IECON 2006. F. N. Martins, W. C. Celeste, R. Carelli, M. Sarcinelli-Filho,
T. F. Bastos-Filho, "An adaptive dynamic controller for autonomous mobile robot trajectory
tracking", Control Eng. Practice 16 (2008) 1354-1363.

"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from smnac_ros.core.errors import ConfigError, SampleError
from smnac_ros.core.filters import (check_sample, DerivativeState, FilteredDerivative,
                                    PLAUSIBLE_FACTOR)
from smnac_ros.core.model import PIONEER_2DX, Theta

__all__ = ['Command', 'KinematicOnly', 'InverseDynamics', 'AdaptiveDynamics', 'regressor']

#: the floor of the adapted theta^: theta1, theta2, theta4, theta6 are physical, kept positive
_FLOOR = np.array([1e-3, 1e-3, -np.inf, 1e-3, -np.inf, 1e-3])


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
        self._bound = PLAUSIBLE_FACTOR * self.limit
        self._bounds = (float(self._bound[0]), float(self._bound[1]))
        self._xref_dot = FilteredDerivative(derivative_time_constant, max_sample_gap,
                                            bound=self._bound)
        self._t_prev: float | None = None

    def check(self, t: float, x, x_ref) -> tuple[float, np.ndarray, np.ndarray]:
        """
        Return ``t, x, x_ref`` checked, changing nothing.

        Raises
        ------
        SampleError
            ``x`` or ``x_ref`` is not two finite numbers or beyond ``PLAUSIBLE_FACTOR`` x
            the speed limits, or :func:`~smnac_ros.core.filters.check_time` rejects ``t``.

        """
        return check_sample(t, self._t_prev, x, x_ref, self._bounds)

    def _saturate(self, t: float, cmd: np.ndarray) -> Command:
        out = np.clip(cmd, -self.limit, self.limit)
        if not (np.abs(out) <= self.limit).all():  # false for a NaN
            raise SampleError(f'sample at t={t} rejected: its command {cmd.tolist()} is not '
                              'finite; the controller is left as it was')
        return Command(float(out[0]), float(out[1]), bool((out != cmd).any()))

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
        t, _, xr = self.check(t, x, x_ref)
        cmd = self._saturate(t, xr)
        self._t_prev = t
        return cmd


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

    def _sigma(self, t: float, x: np.ndarray,
               xr: np.ndarray) -> tuple[np.ndarray, float, DerivativeState]:
        """Return sigma, dt and the filter's new state (not committed)."""
        dx, dt = self._xref_dot.propose(t, xr)
        return dx.value + self.K * np.tanh(xr - x), dt, dx

    def update(self, t: float, x, x_ref, applied=None) -> Command:
        """
        Return ``G(sigma, x) theta`` (saturated); ``applied`` is not used.

        A rejected sample raises :class:`SampleError` and changes nothing.
        """
        t, x, xr = self.check(t, x, x_ref)
        sigma, _, dx = self._sigma(t, x, xr)
        cmd = self._saturate(t, regressor(sigma, x[0], x[1]) @ self.theta_hat)
        self._t_prev = t
        self._xref_dot.commit(dx)
        return cmd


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
        """
        Compensate with the current ``theta^``, then adapt it over the sample interval.

        Transactional: a rejected sample, or one that would make ``theta^`` non-finite,
        raises :class:`SampleError` and changes nothing.
        """
        t, x, xr = self.check(t, x, x_ref)
        sigma, dt, dx = self._sigma(t, x, xr)
        G = regressor(sigma, x[0], x[1])
        cmd = self._saturate(t, G @ self.theta_hat)
        theta = self.theta_hat
        if dt > 0.0 and not cmd.saturated:
            d_theta = self.gamma_inv * (G.T @ (xr - x)) - self.gamma_inv * self.leakage * (
                theta)
            theta = theta + dt * d_theta
            # theta1, theta2, theta4, theta6 are physical: keep them positive
            theta = np.maximum(theta, _FLOOR)
            if not np.isfinite(theta).all():
                raise SampleError(f'sample at t={t} rejected: theta^ would not be finite; the '
                                  'controller is left as it was')
        self._t_prev = t
        self._xref_dot.commit(dx)
        self.theta_hat = theta
        return cmd
