"""
The SMNAC's configuration: gains, limits, the network's layout (Eqs. 13, 26-31, 44, 51-55).

:class:`SmnacConfig` is what a controller is made with; ``config/smnac_controller.yaml`` and
the node's parameters carry the same fields. Each field's :class:`Setting` (its description,
range, whether a running node takes it, what a change makes the controller forget) is written
once, in the field's metadata; :func:`settings` returns them, the check of SmnacConfig and the
node's parameter descriptors are made from them. :func:`grid_centres` and :func:`default_centres`
lay out the RBF network's centres (``SmnacConfig.centres``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from enum import Enum
import math
from typing import Any

import numpy as np

from smnac_ros.core.errors import ConfigError

__all__ = ['SmnacConfig', 'Setting', 'Resets', 'settings', 'settings_table', 'default_centres',
           'grid_centres', 'loop_gain', 'ADAPTATION_LAWS', 'CENTRE_LAYOUTS', 'SETTING', 'Pair',
           'SLOWEST_PERIOD', 'LOOP_GAIN_MAX', 'DAMPING']

#: values of ``SmnacConfig.adaptation``
ADAPTATION_LAWS = ('composite', 'tracking', 'prediction')
#: values of ``SmnacConfig.centres``
CENTRE_LAYOUTS = ('grid', 'axes')

Pair = tuple[float, float]

#: the slowest control period the ranges are sized for (s): a real Pioneer's. The bounds
#: that depend on the period (lambda T, the loop gain, gamma T^2, leakage T) hold at every
#: period up to this one (docs/equations.md, "Stability bounds")
SLOWEST_PERIOD = 0.1
#: the largest loop gain per period, :func:`loop_gain`, a channel may have at SLOWEST_PERIOD
LOOP_GAIN_MAX = 1.0
#: ki_max <= DAMPING (kp0 + eta / Phi)^2 on each channel: the PI pair stays damped
DAMPING = 4.0
#: where a refusal of a stability bound sends a user
_WHY = "docs/equations.md, 'Stability bounds'"


def loop_gain(lam: float, kp: float, eta: float, phi: float,
              period: float = SLOWEST_PERIOD) -> float:
    """
    Return ``T (lambda + (kP + eta / Phi)(1 + lambda T))``: e's gain per period in Eq. 28.

    Inside the boundary layer, with ``S = (1 + lambda T) e + lambda int(e)`` of the last
    sample, the command feeds back ``lambda + K (1 + lambda T)`` of ``e``, ``K = kP + eta /
    Phi``; one period later ``e`` has moved by ``T`` times that (the model's g^ exact). Below
    1 the step never overshoots; the discrete loop stays stable while the robot's g is within
    0.45-1.8 times g^ (docs/equations.md, "Stability bounds").
    """
    return period * (lam + (kp + eta / phi) * (1.0 + lam * period))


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


class Resets(Enum):
    """
    What a change of a setting makes a running controller forget (:mod:`.reconfigure`).

    Every level includes the ones before it. ``INTEGRATORS``: the controller is rebuilt with
    the new setting and keeps what it has learned (the weights, centres, spreads, g^, PI
    gains and the least squares' information); its integrators and its dx_ref/dt filter
    restart. ``REGRESSION``: the setting changes the prediction-error regression itself (its
    target, the nominal ``f(x)``, or its basis ``xi(x)``), so the least squares' information
    ``R``, its error estimate ``eps2`` and its start ``p0`` are dropped and learning goes on
    from the prior. ``EVERYTHING``: the setting fixes the shape of what is learned; nothing
    learned carries over (a read-only setting of the node).
    """

    INTEGRATORS = 'integrators'
    REGRESSION = 'regression'
    EVERYTHING = 'everything'

    @property
    def rank(self) -> int:
        """Return 0, 1, 2 for INTEGRATORS, REGRESSION, EVERYTHING (the larger forgets more)."""
        return list(Resets).index(self)


#: what a number's count is called in a message
_COUNT = {2: 'two', 5: 'five'}


def _num(x: float) -> str:
    """Return ``x`` short: ``0.01``, ``100000``, ``1e6``, ``1e-9``."""
    text = f'{x:g}'
    if 'e' in text:
        mantissa, exponent = text.split('e')
        text = f'{mantissa}e{int(exponent)}'
    return text


@dataclass(frozen=True)
class Setting:
    """
    What a user needs to know about one :class:`SmnacConfig` field, written once.

    The node's parameter descriptors (:mod:`smnac_ros.nodes.params`) and the check of
    :class:`SmnacConfig` are made from it. ``kind`` is the type of the value (or of each of
    its ``size`` elements: 2 for a pair of the two channels u, omega); ``low`` .. ``high``
    is the range of a number (of each element), inclusive unless ``low_open``; ``choices``
    the values of a string; ``read_only``: a running node takes it only at start;
    ``resets``: what a change makes the controller forget; ``constraints``: the checks
    against other fields, in words; ``name``: the ROS parameter's name (and the YAML key);
    ``why``: where the range comes from (a stability bound), added to a refusal.
    """

    description: str
    kind: type
    size: int = 1
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    choices: tuple[str, ...] = ()
    read_only: bool = False
    resets: Resets = Resets.INTEGRATORS
    constraints: str = ''
    name: str = ''
    why: str = ''

    @property
    def limits(self) -> tuple[float, float] | None:
        """Return ``(low, high)`` of a number or of each element, or None."""
        if self.low is None or self.high is None:
            return None
        return (self.low, self.high)

    def range_text(self) -> str:
        """Return the range in words, e.g. ``>= 0.01 and <= 100000`` (empty without one)."""
        if self.limits is None:
            return ''
        low = f'{">" if self.low_open else ">="} {_num(self.low)}'
        return f'{low} and <= {_num(self.high)}'

    def allowed(self) -> str:
        """Return what is allowed, in words (a descriptor's ``additional_constraints``)."""
        if self.choices:
            text = 'one of ' + ', '.join(self.choices)
        elif self.size > 1:
            count = _COUNT.get(self.size, str(self.size))
            text = (f'{"one number or " if self.size == 2 else ""}{count} numbers, each '
                    f'{self.range_text()}')
        elif self.kind in (int, float):
            text = self.range_text()
        else:
            text = ''
        return '; '.join(t for t in (text, self.constraints) if t)

    def _in_range(self, v: Any) -> bool:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return False
        if self.limits is None:
            return math.isfinite(v)
        above = v > self.low if self.low_open else v >= self.low
        return bool(above and v <= self.high)

    def check(self, name: str, value: Any) -> Any:
        """
        Return ``value`` as the field holds it (a float, a tuple of floats, ...).

        Raises
        ------
        ConfigError
            naming the field (``name``), the value and what is allowed.

        """
        if self.choices:
            if value not in self.choices:
                raise ConfigError(f'{name} must be one of {", ".join(self.choices)}, '
                                  f'got {value!r}')
            return value
        if self.kind is bool:
            if not isinstance(value, bool):
                raise ConfigError(f'{name} must be true or false, got {value!r}')
            return value
        if self.kind is int:
            if isinstance(value, bool) or not isinstance(value, int) or not self._in_range(value):
                raise ConfigError(f'{name} must be an integer {self.range_text()}, '
                                  f'got {value!r}{self._why()}')
            return value
        if self.size == 1:
            if not self._in_range(value):
                raise ConfigError(f'{name} must be a number {self.range_text()}, got '
                                  f'{value!r}{self._why()}')
            return float(value)
        return self._check_elements(name, value)

    def _why(self) -> str:
        return f': {self.why} ({_WHY})' if self.why else ''

    def _check_elements(self, name: str, value: Any) -> tuple[float, ...]:
        count = _COUNT.get(self.size, str(self.size))
        if self.size == 2 and isinstance(value, (int, float)) and not isinstance(value, bool):
            items: tuple[Any, ...] = (value, value)  # one number for both channels
        else:
            try:
                items = tuple(value)
            except TypeError:
                items = ()
        if len(items) != self.size:
            what = 'one number or two numbers' if self.size == 2 else f'{count} numbers'
            raise ConfigError(f'{name} needs {what}, got {value!r}')
        if not all(self._in_range(v) for v in items):
            shown = value if isinstance(value, (tuple, list)) else list(items)  # array('d', ..)
            raise ConfigError(f'{name} must be {self.range_text()} (each of its {count} '
                              f'numbers), got {shown!r}{self._why()}')
        return tuple(float(v) for v in items)


#: the key of a field's :class:`Setting` in its ``dataclasses.field`` metadata
SETTING = 'smnac_setting'


#: the cross-field bound of lambda, kp_max, eta and Phi (:func:`loop_gain`), in words
_LOOP = 'loop gain <= 1 (with lambda, kp_max, eta, boundary_layer)'
#: why the memories, kP and kI have the ranges they have
_MEMORY = 'at least 5 samples of the slowest control period, 0.1 s'
_KP = 'kP T must stay <= 1 at the slowest control period, 0.1 s'
_KI = 'kI T^2 must stay <= 0.2 at the slowest control period, 0.1 s'


def _setting(default: Any, description: str, low: float | None = None,
             high: float | None = None, **options: Any) -> Any:
    """Return a dataclass field with ``default`` and its :class:`Setting` in its metadata."""
    if isinstance(default, tuple):
        kind, size = float, len(default)
    else:
        kind, size = type(default), 1
    meta = Setting(description, kind, size, low, high, **options)
    return field(default=default, metadata={SETTING: meta})


@dataclass(frozen=True)
class SmnacConfig:
    """
    Gains and limits of the SMNAC; units follow x: m/s for u, rad/s for omega.

    Defaults are tuned for a Pioneer at a 0.1 s control period (a real Pioneer's) and work
    at 0.01-0.02 s too; ``config/smnac_controller.yaml`` carries the same values. What each
    field means, its range, whether a running node takes it and what a change of it makes
    the controller forget are written once, in its :class:`Setting` (:func:`settings`).
    """

    lambda_: Pair = _setting(
        (4.0, 4.0), 'Lambda of the sliding surface S = e + Lambda int(e), Eq. 13 (1/s; u, '
        'omega)', 0.0, 10.0, low_open=True, name='lambda', constraints=_LOOP,
        why='lambda T must stay <= 1 at the slowest control period, 0.1 s')
    boundary_layer: Pair = _setting(
        (0.02, 0.1), 'boundary-layer thickness Phi of Eq. 44 (u, omega)', 0.0, 10.0,
        low_open=True, constraints=_LOOP)
    eta: Pair = _setting((0.02, 0.1), 'robust gain eta of u_s = -eta sat(S / Phi), Eq. 28',
                         0.0, 100.0, constraints=_LOOP)
    gamma: tuple[float, float, float, float, float] = _setting(
        (10.0, 5.0, 5.0, 0.5, 0.5), 'gamma1..gamma5: adaptation rates of Eqs. 51-55 '
        '(weights, g^, PI gains, centres, spreads)', 0.0, 100.0,
        why='gamma T^2 must stay <= 1 at the slowest control period, 0.1 s')
    adaptation: str = _setting(
        'prediction', 'what adapts f^ and g^: prediction (the prediction-error least '
        'squares), tracking (the S-driven laws of Eqs. 51-55, the paper) or composite (both)',
        choices=ADAPTATION_LAWS)
    prediction_memory: float = _setting(
        60.0, 'memory of the prediction-error least squares while the model predicts within '
        'prediction_tolerance: data older than this fades (s)', 0.5, 1e5, why=_MEMORY)
    prediction_memory_min: float = _setting(
        1.0, 'shortest memory of that least squares, when the prediction error is large (a '
        'payload change; s)', 0.5, 1e5, constraints='<= prediction_memory', why=_MEMORY)
    prediction_tolerance: Pair = _setting(
        (0.002, 0.004), 'prediction error taken as a good fit, on top of the noise (m/s^2, '
        'rad/s^2)', 0.0, 100.0, low_open=True)
    prediction_prior: float = _setting(
        1e-4, 'weight of the start of learning in that least squares (s of unit-size data): '
        'where the data do not excite a direction, the estimate stays there', 1e-9, 1e3)
    prediction_filter: float = _setting(
        0.2, 'time constant of the filter on both sides of the prediction regression (s)',
        1e-4, 100.0)
    velocity_noise: Pair = _setting(
        (0.0, 0.0), 'odometry velocity noise (std; m/s, rad/s) that the prediction dead zone '
        'and the variable forgetting are sized for', 0.0, 10.0)
    learn_while_off: bool = _setting(
        True, 'the prediction term learns while Sw1 is off too (the kinematic controller '
        'drives)')
    dead_zone_sigmas: float = _setting(
        1.0, 'dead zone of the prediction-error term, in standard deviations of the noise it '
        'sees', 1e-6, 100.0)
    tracking_dead_zone: Pair = _setting(
        (0.02, 0.1), 'dead zone on |S| of the S-driven laws (Eqs. 51-52, 54-55; u, omega), '
        'apart from Phi', 0.0, 10.0)
    leakage: float = _setting(
        0.0, 'leakage sigma of the weights and g^ towards their start (1/s; '
        'sigma-modification)', 0.0, 10.0,
        why='leakage T must stay <= 1 at the slowest control period, 0.1 s')

    neurons: int = _setting(
        9, 'number m of RBF neurons, Eq. 26 (the shape of what is learned)', 1, 100,
        read_only=True, resets=Resets.EVERYTHING,
        constraints='a square (4, 9, 16, ...) with centres: grid')
    centres: str = _setting(
        'grid', 'layout of the RBF centres: grid (k x k over the speed limits) or axes (the '
        "origin and points on the half-axes, the paper's m = 5)", choices=CENTRE_LAYOUTS,
        read_only=True, resets=Resets.EVERYTHING)
    model_prior: bool = _setting(
        True, 'f^ = nominal f(x) + network (true), or the network alone as in the paper '
        '(false)', resets=Resets.REGRESSION)
    spread: float = _setting(
        1.0, 'initial spread zeta of every neuron, on velocities scaled by the speed limits',
        1e-3, 100.0, constraints='within [zeta_min, zeta_max]')
    kp0: Pair = _setting((1.0, 1.0), 'initial PI gains kP of Eq. 31 (u, omega)', 0.0, 10.0,
                         constraints='<= kp_max', why=_KP)
    ki0: Pair = _setting((0.5, 0.5), 'initial PI gains kI of Eq. 31 (u, omega)', 0.0, 20.0,
                         constraints='<= ki_max', why=_KI)
    g_min: float = _setting(0.5, 'lower projection bound of g^ (Eq. 30 is inverted)',
                            1e-6, 1e6, constraints='below g_max')
    g_max: float = _setting(20.0, 'upper projection bound of g^', 1e-6, 1e6)
    weight_max: float = _setting(50.0, 'projection bound of the network weights |theta_f|',
                                 1e-6, 1e6)
    zeta_min: float = _setting(0.1, 'lower projection bound of the spreads', 1e-6, 1e6,
                               constraints='below zeta_max')
    zeta_max: float = _setting(10.0, 'upper projection bound of the spreads', 1e-6, 1e6)
    kp_max: float = _setting(3.0, 'projection bound of the PI gains kP', 0.0, 10.0,
                             constraints=_LOOP, why=_KP)
    ki_max: float = _setting(3.0, 'projection bound of the PI gains kI', 0.0, 20.0,
                             constraints='<= 4 (kp0 + eta / boundary_layer)^2', why=_KI)
    integral_limit: Pair = _setting(
        (0.5, 1.0), 'anti-windup clamps of int(e) and int(S)', 0.0, 1e3, low_open=True)

    derivative_time_constant: float = _setting(
        0.05, 'time constant tau of the d x_ref / dt filter (s)', 1e-4, 100.0)
    max_linear_speed: float = _setting(
        0.75, "command saturation of u, the robot's limit (m/s); the network's inputs are "
        'scaled by it', 1e-3, 10.0, resets=Resets.REGRESSION)
    max_angular_speed: float = _setting(
        1.75, "command saturation of omega, the robot's limit (rad/s); the network's "
        'inputs are scaled by it', 1e-3, 20.0, resets=Resets.REGRESSION)
    max_sample_gap: float = _setting(
        0.5, 'a longer gap between samples restarts the integrators and the filter, and is '
        'not learned (s)', 1e-3, 100.0)
    evidence_authority: bool = _setting(
        False, 'what the prediction term learned (theta_f, g^) acts on the command only as far '
        'as it predicts better than the start (the nominal model): weight 1 - (e2 - n2) / '
        '(e2_start - n2) per channel, e2 and e2_start the mean square prediction errors of '
        'the two over evidence_window, n2 the part of both that velocity_noise explains; '
        'nothing with adaptation tracking (no prediction term)',
        resets=Resets.INTEGRATORS)
    evidence_window: float = _setting(
        10.0, 'with evidence_authority: the window of the mean square prediction errors that '
        'weigh what was learned against the start (s); a shorter one lets a quiet stretch, '
        'where the start predicts as well, take the authority from a model that predicts '
        'better over the path', 0.1, 1e4, resets=Resets.INTEGRATORS)
    max_linear_acceleration: float = _setting(
        0.0, "the base firmware's acceleration limit on u (m/s^2; a Pioneer's TransAccel): "
        'the command is shaped within it and the prediction term learns from the setpoint '
        'the base executes; 0: no limit', 0.0, 100.0, resets=Resets.REGRESSION)
    max_angular_acceleration: float = _setting(
        0.0, "the base firmware's acceleration limit on omega (rad/s^2; RotAccel); 0: no "
        'limit', 0.0, 1000.0, resets=Resets.REGRESSION)
    transport_delay: float = _setting(
        0.0, 'the time from a command to the servos (s; a Pioneer over its serial link about '
        '0.03; smnac identify --delay writes it): the model of what the base executed over an '
        'interval (its firmware ramp, told or estimated) keeps the command before for that '
        'long into each interval', 0.0, 1.0)
    oscillation_guard: float = _setting(
        1.0, "reversals of a channel's command from one speed limit to the other (within 90 %, "
        'the reference not within 80 % of them), counted fading over about 5 s, at which the '
        'SMNAC backs off: what both channels learned is dropped (back to the nominal start '
        'p0, the PI gains to kp0, ki0), the reference passes for guard_hold, and they learn '
        'no more until reset; 0: no guard', 0.0, 100.0, resets=Resets.INTEGRATORS)
    bound_guard: bool = _setting(
        True, "when the data drive a channel's g^ down to bound_guard_g (a base less responsive "
        'than the model can be: a firmware ramp that Eq. 2 cannot explain), both channels '
        'learn no more until reset and return over 1 s to the nominal start (p0, the PI gains '
        'kp0, ki0), bumpless (int(S) takes up what the learned model added on the calm samples '
        'before): the frozen twin '
        'from then on; only where no acceleration limit is told or estimated (the ramp model '
        'answers the same drift there)', resets=Resets.INTEGRATORS)
    bound_guard_g: float = _setting(
        0.5, 'the g^ at which the bound guard fires (or g_min, if higher); 0.5 is 6.6 times '
        "the 2DX's inertia (g 3.3, 3.6). 0.8 (4 times) catches a ramping base's drift sooner, "
        'but a heavy robot under delay reaches it too (the soak: a 2DX with 3 times its '
        'inertia, 30 ms late, learns g^ down to 0.50)', 1e-6, 1e6)
    learn_holdoff: float = _setting(
        1.0, 'after a first sample, a gap (max_sample_gap), a restart or a reset nothing is '
        'learned for this long while the regression fills with fresh samples (the first '
        "intervals after an outage say nothing of the robot's dynamics); when Sw1 goes on "
        'again, the PI gains (Eq. 53) wait as long, past the switch transient (s)', 0.0, 60.0,
        resets=Resets.INTEGRATORS)
    guard_hold: float = _setting(
        2.0, 'how long a channel the oscillation guard backed off passes the reference (s); '
        'the SMNAC blends back in over its last second', 0.0, 600.0,
        resets=Resets.INTEGRATORS)
    estimate_acceleration_limits: bool = _setting(
        False, 'where max_linear_acceleration or max_angular_acceleration is 0 (not told), '
        "estimate the base's limit online: a bank of ramp models, one per candidate limit of "
        'the acceleration grids and one without a limit, each a least squares of the measured '
        'acceleration on the setpoint that ramp would have executed; the candidate that '
        'predicts best (the largest limit within 5 % of the best mean square error, none '
        'unless a limit predicts clearly better, none the base has broken) limits how fast the '
        'command changes, and the prediction term learns from its setpoint, afresh from the '
        'nominal model at each new limit; once no limit is estimated, that rate grows by half '
        'each period until it no longer binds',
        resets=Resets.REGRESSION)
    linear_acceleration_grid: tuple[float, ...] = _setting(
        (1.0, 0.6, 0.45, 0.3, 0.2, 0.15, 0.1), 'the candidate limits on u of that estimate '
        '(m/s^2), largest first', 1e-3, 100.0, resets=Resets.REGRESSION)
    angular_acceleration_grid: tuple[float, ...] = _setting(
        (3.0, 2.6, 1.745, 1.2, 0.9, 0.6, 0.4), 'the candidate limits on omega of that '
        'estimate (rad/s^2), largest first', 1e-3, 1000.0, resets=Resets.REGRESSION)
    limit_estimate_window: float = _setting(
        20.0, 'the window of the mean square errors that choose the estimate (s); no limit is '
        'estimated before the bank has this much data', 1.0, 600.0, resets=Resets.REGRESSION)

    def __post_init__(self) -> None:
        """Check every field against its :class:`Setting`, then the fields against each other."""
        for name, meta in settings().items():
            object.__setattr__(self, name, meta.check(meta.name, getattr(self, name)))
        if self.prediction_memory_min > self.prediction_memory:
            raise ConfigError(f'prediction_memory_min ({self.prediction_memory_min}) must not '
                              f'exceed prediction_memory ({self.prediction_memory})')
        if self.centres == 'grid' and math.isqrt(self.neurons) ** 2 != self.neurons:
            raise ConfigError(f'centres: grid needs a square number of neurons (9, 16, 25, '
                              f'...), got {self.neurons}; or use centres: axes')
        if self.g_min >= self.g_max:
            raise ConfigError(f'g_min ({self.g_min}) must be below g_max ({self.g_max})')
        if self.zeta_min >= self.zeta_max:
            raise ConfigError(f'zeta_min ({self.zeta_min}) must be below zeta_max')
        if not self.zeta_min <= self.spread <= self.zeta_max:
            raise ConfigError(f'spread {self.spread} must lie in [zeta_min, zeta_max]')
        for name in ('linear_acceleration_grid', 'angular_acceleration_grid'):
            grid = getattr(self, name)
            if any(a <= b for a, b in zip(grid, grid[1:])):
                raise ConfigError(f'{name} {list(grid)} must be in decreasing order (largest '
                                  f'first: the estimate prefers the larger of two limits that '
                                  f'predict alike)')
        if max(self.kp0) > self.kp_max or max(self.ki0) > self.ki_max:
            raise ConfigError('kp0 / ki0 must not exceed kp_max / ki_max')
        self._check_stability()

    @property
    def bound_guard_at(self) -> float:
        """Return the g^ at which the bound guard fires: bound_guard_g, or g_min if higher."""
        return max(self.g_min, self.bound_guard_g)

    def _check_stability(self) -> None:
        """Check the cross-field stability bounds of each channel (docs/equations.md)."""
        for i, channel in enumerate(('u', 'omega')):
            lam, eta, phi = self.lambda_[i], self.eta[i], self.boundary_layer[i]
            gain = loop_gain(lam, self.kp_max, eta, phi)
            if not gain <= LOOP_GAIN_MAX:
                raise ConfigError(
                    f'the loop gain T (lambda + (kp_max + eta / boundary_layer)(1 + lambda T)) '
                    f'on {channel} at the slowest control period T = {SLOWEST_PERIOD:g} s is '
                    f'{gain:.4g} with lambda {lam:g}, kp_max {self.kp_max:g}, eta {eta:g}, '
                    f'boundary_layer {phi:g}; it must not exceed {LOOP_GAIN_MAX:g}: lower '
                    f'lambda, kp_max or eta, or widen boundary_layer ({_WHY})')
            k_min = self.kp0[i] + eta / phi
            if not self.ki_max <= DAMPING * k_min ** 2:
                raise ConfigError(
                    f'ki_max ({self.ki_max:g}) must not exceed {DAMPING:g} (kp0 + eta / '
                    f'boundary_layer)^2 = {DAMPING * k_min ** 2:.3g} on {channel} (kp0 '
                    f'{self.kp0[i]:g}, eta {eta:g}, boundary_layer {phi:g}), or the PI term '
                    f'of Eq. 31 is too little damped: lower ki_max, or raise kp0 or eta '
                    f'({_WHY})')

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> SmnacConfig:
        """Build from a mapping of field or parameter names (``lambda``); unknown keys fail."""
        by_name = {meta.name: name for name, meta in settings().items()}
        known = {by_name.get(key, key): value for key, value in values.items()}
        unknown = sorted(key for key in values if by_name.get(key, key) not in by_name.values())
        if unknown:
            raise ConfigError(f'unknown SMNAC setting(s): {", ".join(unknown)}')
        return cls(**known)


_SETTINGS: dict[str, Setting] = {}


def settings() -> dict[str, Setting]:
    """Return ``{field name: Setting}`` of every :class:`SmnacConfig` field, in field order."""
    if not _SETTINGS:
        for f in fields(SmnacConfig):
            meta = f.metadata[SETTING]
            _SETTINGS[f.name] = replace(meta, name=meta.name or f.name)
    return dict(_SETTINGS)


#: what a change of a setting of each level costs a running node, in words (docs/parameters.md)
_RESETS_TEXT = {
    Resets.INTEGRATORS: 'integrators',
    Resets.REGRESSION: "integrators, the least squares' information",
    Resets.EVERYTHING: 'read-only',
}


def _yaml(value: Any) -> str:
    """Return ``value`` as ``config/smnac_controller.yaml`` writes it."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, tuple):
        return '[' + ', '.join(_yaml(v) for v in value) + ']'
    return str(value)


def settings_table() -> str:
    """
    Return the Markdown table of every setting (docs/parameters.md holds it).

    One row per :class:`SmnacConfig` field: its parameter name, default, what is allowed, what
    a change at run time restarts or drops (:class:`Resets`) and its description.
    """
    defaults = SmnacConfig()
    rows = ['| parameter | default | allowed | a change at run time resets | meaning |',
            '|---|---|---|---|---|']
    for name, m in settings().items():
        allowed = m.allowed() or 'true or false'
        cells = (f'`{m.name}`', f'`{_yaml(getattr(defaults, name))}`', allowed,
                 _RESETS_TEXT[m.resets], m.description)
        rows.append('| ' + ' | '.join(c.replace('|', '\\|') for c in cells) + ' |')
    return '\n'.join(rows) + '\n'
