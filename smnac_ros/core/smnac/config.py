"""
The SMNAC's configuration: gains, limits, the network's layout (Eqs. 13, 26-31, 44, 51-55).

:class:`SmnacConfig` is what a controller is made with; ``config/smnac_controller.yaml`` and
the node's parameters carry the same fields. :func:`grid_centres` and :func:`default_centres`
lay out the RBF network's centres (``SmnacConfig.centres``).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import math
from typing import Any

import numpy as np

from smnac_ros.core.errors import ConfigError

__all__ = ['SmnacConfig', 'default_centres', 'grid_centres', 'ADAPTATION_LAWS',
           'CENTRE_LAYOUTS', 'Pair']

#: values of ``SmnacConfig.adaptation``
ADAPTATION_LAWS = ('composite', 'tracking', 'prediction')
#: values of ``SmnacConfig.centres``
CENTRE_LAYOUTS = ('grid', 'axes')

Pair = tuple[float, float]


def default_centres(m: int, max_linear_speed: float = 0.75,
                    max_angular_speed: float = 1.75) -> np.ndarray:
    """
    Return ``m`` RBF centres in the velocity plane ``(u, omega)``.

    For m = 5 (the paper's size): the origin and one centre on each half-axis at 2/3 of the
    speed limits, so that pairs of Gaussians span the linear part of ``f(x)``. Other sizes
    put the centres on an ellipse of those half-axes around the origin.
    """
    cu, cw = 2.0 / 3.0 * max_linear_speed, 2.0 / 3.0 * max_angular_speed
    if m == 5:
        return np.array([[0.0, 0.0], [cu, 0.0], [-cu, 0.0], [0.0, cw], [0.0, -cw]])
    phi = 2.0 * np.pi * np.arange(m) / m
    return np.stack([cu * np.cos(phi), cw * np.sin(phi)], axis=1)


def grid_centres(m: int, max_linear_speed: float = 0.75,
                 max_angular_speed: float = 1.75) -> np.ndarray:
    """
    Return ``m = k^2`` centres on a k x k grid over ``[-v, v] x [-w, w]`` (the speed limits).

    Row ``i k + j`` is ``(u_i, omega_j)``, ``u`` ascending first.
    """
    k = math.isqrt(m)
    if k * k != m:
        raise ConfigError(f'a grid of centres needs a square number of neurons, got {m}')
    us = np.linspace(-max_linear_speed, max_linear_speed, k) if k > 1 else np.zeros(1)
    ws = np.linspace(-max_angular_speed, max_angular_speed, k) if k > 1 else np.zeros(1)
    return np.array([(u, w) for u in us for w in ws])


def _pair(value: Any, name: str, positive: bool = True, allow_zero: bool = False) -> Pair:
    """Coerce a scalar or two numbers into a pair and check its sign."""
    if isinstance(value, (int, float)):
        value = (value, value)
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ConfigError(f'{name} must be one number or two numbers, got {value!r}') from None
    for v in (a, b):
        if not math.isfinite(v):
            raise ConfigError(f'{name} must be finite, got {value!r}')
        if positive and (v < 0.0 or (v == 0.0 and not allow_zero)):
            raise ConfigError(f'{name} must be {">=" if allow_zero else ">"} 0, got {value!r}')
    return (a, b)


@dataclass(frozen=True)
class SmnacConfig:
    """
    Gains and limits of the SMNAC; units follow x: m/s for u, rad/s for omega.

    Defaults are tuned for a Pioneer at a 0.1 s control period (a real Pioneer's) and work
    at 0.01-0.02 s too; ``config/smnac_controller.yaml`` carries the same values.
    """

    #: Lambda of the sliding surface, Eq. 13 (1/s)
    lambda_: Pair = (4.0, 4.0)
    #: boundary-layer thickness Phi of Eq. 44
    boundary_layer: Pair = (0.02, 0.1)
    #: robust gain eta of u_s = -eta sat(S/Phi), Eq. 28
    eta: Pair = (0.02, 0.1)
    #: adaptation rates gamma1..gamma5 of Eqs. 51-55 (weights, g^, PI, centres, spreads)
    gamma: tuple[float, float, float, float, float] = (10.0, 5.0, 5.0, 0.5, 0.5)
    #: which laws adapt f^ and g^: ``composite`` (the S-driven laws of Eqs. 51-52 plus the
    #: prediction-error term), ``tracking`` (Eqs. 51-55 only, the paper) or ``prediction``
    adaptation: str = 'prediction'
    #: memory of the prediction-error least squares while the model predicts within
    #: ``prediction_tolerance``: data older than this fades (s) ...
    prediction_memory: float = 60.0
    #: ... and the shortest memory, when the prediction error is large (a payload change)
    prediction_memory_min: float = 1.0
    #: prediction error (m/s^2, rad/s^2; on top of the noise) taken as a good fit
    prediction_tolerance: Pair = (0.002, 0.004)
    #: weight of the prior (the start of learning) in that least squares, in seconds of
    #: unit-size data: where the data do not excite a direction, the estimate stays there
    prediction_prior: float = 1e-4
    #: time constant of the filter applied to both sides of the prediction regression (s)
    prediction_filter: float = 0.2
    #: odometry velocity noise (m/s, rad/s; std) that the prediction-error dead zone and the
    #: variable forgetting are sized for
    velocity_noise: Pair = (0.0, 0.0)
    #: the prediction-error term also learns while Sw1 is off (the kinematic controller drives)
    learn_while_off: bool = True
    #: dead zone of the prediction-error term, in standard deviations of the noise it sees
    dead_zone_sigmas: float = 1.0
    #: dead zone of the S-driven laws (Eqs. 51-52, 54-55) on |S|, apart from Phi
    tracking_dead_zone: Pair = (0.02, 0.1)
    #: leakage sigma of the weights and of g^ towards their start (1/s; sigma-modification)
    leakage: float = 0.0

    #: number m of RBF neurons, Eq. 26 (``centres: grid`` needs a square: 9, 16, 25, ...)
    neurons: int = 9
    #: ``grid`` (a k x k grid over the velocity plane within the speed limits) or ``axes``
    #: (the origin and points on the half-axes, the paper's m = 5)
    centres: str = 'grid'
    #: f^ = nominal f(x) + network (True), or the network alone as in the paper (False)
    model_prior: bool = True
    #: initial spread zeta of every neuron, on velocities scaled by the speed limits
    spread: float = 1.0
    #: initial PI gains kP, kI of Eq. 31
    kp0: Pair = (1.0, 1.0)
    ki0: Pair = (0.5, 0.5)
    #: projection bounds
    g_min: float = 0.5
    g_max: float = 20.0
    weight_max: float = 50.0
    zeta_min: float = 0.1
    zeta_max: float = 10.0
    kp_max: float = 3.0
    ki_max: float = 3.0
    #: anti-windup clamps of int(e) and int(S)
    integral_limit: Pair = (0.5, 1.0)

    #: time constant tau of the dx_ref/dt filter (s)
    derivative_time_constant: float = 0.05
    #: command saturation (the robot's limits)
    max_linear_speed: float = 0.75
    max_angular_speed: float = 1.75
    #: a sample after a longer gap restarts the integrators and filter, and is not learned
    max_sample_gap: float = 0.5

    def __post_init__(self) -> None:
        """Check every gain and bound; raise :class:`ConfigError` naming the bad one."""
        for name in ('lambda_', 'boundary_layer'):
            object.__setattr__(self, name, _pair(getattr(self, name), name.rstrip('_')))
        for name in ('eta', 'kp0', 'ki0'):
            object.__setattr__(self, name, _pair(getattr(self, name), name, allow_zero=True))
        object.__setattr__(self, 'integral_limit', _pair(self.integral_limit, 'integral_limit'))
        object.__setattr__(self, 'prediction_tolerance',
                           _pair(self.prediction_tolerance, 'prediction_tolerance'))
        if self.prediction_memory_min > self.prediction_memory:
            raise ConfigError(f'prediction_memory_min ({self.prediction_memory_min}) must not '
                              f'exceed prediction_memory ({self.prediction_memory})')
        object.__setattr__(self, 'tracking_dead_zone',
                           _pair(self.tracking_dead_zone, 'tracking_dead_zone', allow_zero=True))
        object.__setattr__(self, 'velocity_noise',
                           _pair(self.velocity_noise, 'velocity_noise', allow_zero=True))
        if self.adaptation not in ADAPTATION_LAWS:
            raise ConfigError(f'adaptation must be one of {", ".join(ADAPTATION_LAWS)}, '
                              f'got {self.adaptation!r}')
        if self.centres not in CENTRE_LAYOUTS:
            raise ConfigError(f'centres must be one of {", ".join(CENTRE_LAYOUTS)}, '
                              f'got {self.centres!r}')
        gamma = tuple(float(g) for g in self.gamma)
        if len(gamma) != 5 or not all(math.isfinite(g) and g >= 0.0 for g in gamma):
            raise ConfigError(f'gamma needs five numbers >= 0 (gamma1..gamma5), got {gamma}')
        object.__setattr__(self, 'gamma', gamma)
        if not (isinstance(self.neurons, int) and 1 <= self.neurons <= 100):
            raise ConfigError(f'neurons must be an integer in 1..100, got {self.neurons!r}')
        if self.centres == 'grid' and math.isqrt(self.neurons) ** 2 != self.neurons:
            raise ConfigError(f'centres: grid needs a square number of neurons (9, 16, 25, '
                              f'...), got {self.neurons}; or use centres: axes')
        positive = ('spread', 'g_min', 'g_max', 'weight_max', 'zeta_min', 'zeta_max',
                    'derivative_time_constant', 'max_linear_speed', 'max_angular_speed',
                    'max_sample_gap', 'prediction_filter', 'dead_zone_sigmas',
                    'prediction_memory', 'prediction_prior', 'prediction_memory_min')
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ConfigError(f'{name} must be a positive number, got {v!r}')
        for name in ('kp_max', 'ki_max', 'leakage'):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ConfigError(f'{name} must be a number >= 0, got {v!r}')
        if self.g_min >= self.g_max:
            raise ConfigError(f'g_min ({self.g_min}) must be below g_max ({self.g_max})')
        if self.zeta_min >= self.zeta_max:
            raise ConfigError(f'zeta_min ({self.zeta_min}) must be below zeta_max')
        if not self.zeta_min <= self.spread <= self.zeta_max:
            raise ConfigError(f'spread {self.spread} must lie in [zeta_min, zeta_max]')
        if max(self.kp0) > self.kp_max or max(self.ki0) > self.ki_max:
            raise ConfigError('kp0 / ki0 must not exceed kp_max / ki_max')

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> SmnacConfig:
        """Build from a mapping; ``lambda`` is accepted for ``lambda_``; unknown keys fail."""
        values = dict(values)
        if 'lambda' in values:
            values['lambda_'] = values.pop('lambda')
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ConfigError(f'unknown SMNAC setting(s): {", ".join(unknown)}')
        for key in ('gamma', 'lambda_', 'boundary_layer', 'eta', 'kp0', 'ki0',
                    'integral_limit', 'velocity_noise', 'tracking_dead_zone',
                    'prediction_tolerance'):
            if key in values and isinstance(values[key], list):
                values[key] = tuple(values[key])
        return cls(**values)
