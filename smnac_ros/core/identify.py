"""
Identify theta1..theta6 of Eq. 2 from a recorded run, by least squares (no middleware).

Eq. 2 is linear in theta. Written for the commands ``(u1, u2)`` the robot received:

    u1 = theta1 du/dt - theta3 omega^2 + theta4 u
    u2 = theta2 domega/dt + theta5 u omega + theta6 omega

Differentiating sampled, quantised or noisy odometry is avoided by the state-variable-filter
method (Young 1981; Garnier, Mensler and Richard 2003): the same stable first-order low-pass
``F(s) = lambda / (s + lambda)`` is applied to both sides. It commutes with the (constant)
parameters, so the filtered relation holds exactly, and the derivative of the filtered velocity
is ``d(F x)/dt = lambda (x - F x)``: no difference quotient is ever taken.

Commands are held from their (delayed) arrival until the next one. Stretches without a command,
with a saturated command (at the given limits, where the firmware clips what it received) or a
stale one (no new command for longer than ``max_gap``: the driver's timeout stops the robot),
and odometry gaps, split the run into segments; each segment restarts the filters from its own
first sample, so nothing outside it leaks in. The filters are integrated exactly for velocities
linear between odometry samples and commands constant between arrivals.

References
----------
Rossomando, Soria, Carelli (2013), Eq. 2; De La Cruz & Carelli (2006) and Martins et al. (2008)
identified the published Pioneer sets from such a regression. P. C. Young, "Parameter
estimation for continuous-time models - a survey", Automatica 17 (1981).

"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Sequence

import numpy as np

from smnac_ros.core.errors import IdentificationError
from smnac_ros.core.model import Theta

__all__ = [
    'Identification',
    'identify',
    'regression',
    'DEFAULT_FILTER_TIME_CONSTANT',
    'DEFAULT_MAX_GAP',
    'MAX_DELAY',
    'RELATIVE_ERROR_WARNING',
    'CONDITION_WARNING',
]

#: time constant 1 / lambda of the state-variable filter (s)
DEFAULT_FILTER_TIME_CONSTANT = 0.5
#: a command older than this (s) is stale; an odometry gap longer than this splits the run
DEFAULT_MAX_GAP = 0.5
#: the delay search covers 0 .. MAX_DELAY seconds
MAX_DELAY = 0.2
#: warn when a parameter's standard error exceeds this fraction of its value
RELATIVE_ERROR_WARNING = 0.10
#: warn when the (column-scaled) regressor of a channel is worse conditioned than this
CONDITION_WARNING = 1e4
#: below these standard deviations (m/s, rad/s) a channel counts as not excited at all
MIN_VELOCITY_STD = (0.02, 0.05)

_CHANNELS = ('linear', 'angular')
_NAMES = (('theta1', 'theta3', 'theta4'), ('theta2', 'theta5', 'theta6'))
_WHAT = (('du/dt (acceleration)', 'omega^2 (turning)', 'u (speed)'),
         ('domega/dt (angular acceleration)', 'u omega (turning while driving)',
          'omega (turn rate)'))


@dataclass(frozen=True)
class Identification:
    """
    Result of :func:`identify`.

    ``std_error`` are the parameters' standard errors, corrected for the correlation that the
    filter leaves in the residuals (an effective sample count from their lag-1
    autocorrelation); ``residual_rms`` is the RMS of the filtered equation error per channel
    (m/s, rad/s: units of the command); ``condition`` the condition number of each channel's
    regressor after scaling its columns to unit norm (1: orthogonal; large: collinear).
    """

    theta: Theta
    std_error: tuple[float, float, float, float, float, float]
    residual_rms: tuple[float, float]
    samples: int
    condition: tuple[float, float]
    delay_s: float
    warnings: tuple[str, ...]
    segments: int = 1
    duration_s: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        """Return the result as plain JSON-able values (the keys of ``smnac identify --json``)."""
        return {'theta': list(self.theta.as_tuple()), 'std_error': list(self.std_error),
                'samples': self.samples, 'residual_rms': list(self.residual_rms),
                'condition': list(self.condition), 'delay_s': self.delay_s,
                'warnings': list(self.warnings), 'segments': self.segments,
                'duration_s': self.duration_s}


@dataclass
class _Regression:
    """Filtered regression rows of both channels (one row per odometry sample used)."""

    y: np.ndarray        # (N, 2): filtered u1, u2
    phi: np.ndarray      # (N, 2, 3): filtered regressors of each channel
    raw: np.ndarray      # (N, 2): u, omega at the rows
    segments: int
    duration: float


def _clean(t: Any, *cols: Any) -> tuple[np.ndarray, ...]:
    """Return finite samples in strictly increasing time (of repeated times, the last)."""
    arrs = [np.asarray(c, dtype=float).ravel() for c in (t, *cols)]
    n = arrs[0].size
    if any(a.size != n for a in arrs):
        raise IdentificationError('times and values have different lengths')
    ok = np.all([np.isfinite(a) for a in arrs], axis=0) if n else np.zeros(0, bool)
    arrs = [a[ok] for a in arrs]
    order = np.argsort(arrs[0], kind='stable')
    arrs = [a[order] for a in arrs]
    if arrs[0].size:
        keep = np.append(np.diff(arrs[0]) > 0.0, True)
        arrs = [a[keep] for a in arrs]
    return tuple(arrs)


def _filter(grid: np.ndarray, lam: float, linear: np.ndarray, held: np.ndarray) -> tuple[
        np.ndarray, np.ndarray]:
    """
    Integrate ``dy/dt = lam (x - y)`` from ``y = 0`` exactly over ``grid``.

    ``linear`` (K, m) are inputs linear between grid points, ``held`` (K, n) inputs constant
    from each grid point to the next.
    """
    h = np.diff(grid)
    a = np.exp(-lam * h)
    r = -np.expm1(-lam * h) / (lam * h)  # (1 - a) / (lam h), accurate for small lam h
    c0, c1 = r - a, 1.0 - r
    b = np.concatenate([c0[:, None] * linear[:-1] + c1[:, None] * linear[1:],
                        (1.0 - a)[:, None] * held[:-1]], axis=1)
    y = np.zeros((grid.size, b.shape[1]))
    acc = np.zeros(b.shape[1])
    for k in range(h.size):
        acc = a[k] * acc + b[k]
        y[k + 1] = acc
    m = linear.shape[1]
    return y[:, :m], y[:, m:]


def _valid_intervals(grid: np.ndarray, t: np.ndarray, eff: np.ndarray, cmd: np.ndarray,
                     limits: tuple[float, float] | None, max_gap: float) -> np.ndarray:
    """Return, per interval ``[grid_k, grid_k+1)``, whether its held command can be used."""
    start = grid[:-1]
    j = np.searchsorted(eff, start, side='right') - 1
    ok = j >= 0
    jj = np.clip(j, 0, None)
    ok &= (grid[1:] - eff[jj]) <= max_gap + 1e-9
    if limits is not None:
        lim = np.asarray(limits, dtype=float) - 1e-6
        ok &= np.all(np.abs(cmd[jj]) < lim, axis=1)
    i = np.clip(np.searchsorted(t, start, side='right') - 1, 0, t.size - 2)
    ok &= (t[i + 1] - t[i]) <= max_gap + 1e-9
    return ok


def regression(t: Any, u: Any, omega: Any, cmd_t: Any, u1: Any, u2: Any, delay: float = 0.0,
               filter_time_constant: float = DEFAULT_FILTER_TIME_CONSTANT,
               limits: tuple[float, float] | None = None, max_gap: float = DEFAULT_MAX_GAP,
               min_segment: float = 1.0) -> _Regression:
    """
    Build the filtered regression of Eq. 2 (both channels) for a given transport ``delay``.

    Returns the rows at the odometry samples inside usable segments; raises
    :class:`IdentificationError` when there are none.
    """
    t, u, omega = _clean(t, u, omega)
    cmd_t, u1, u2 = _clean(cmd_t, u1, u2)
    if t.size < 3:
        raise IdentificationError(f'too few odometry samples: {t.size} (need a run of '
                                  'several seconds)')
    if cmd_t.size < 1:
        raise IdentificationError('no velocity command in the run')
    lam = 1.0 / float(filter_time_constant)
    eff = cmd_t + float(delay)
    cmd = np.stack([u1, u2], axis=1)
    inside = eff[(eff > t[0]) & (eff < t[-1])]
    grid = np.union1d(t, inside)
    ok = _valid_intervals(grid, t, eff, cmd, limits, max_gap)
    ys, phis, raws = [], [], []
    segments, duration = 0, 0.0
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(np.int8), [0]])))
    for s, e in zip(edges[::2], edges[1::2]):  # intervals s..e-1, grid points s..e
        g = grid[s:e + 1]
        if g[-1] - g[0] < min_segment:
            continue
        U = np.interp(g, t, u)
        W = np.interp(g, t, omega)
        j = np.searchsorted(eff, g, side='right') - 1
        C = cmd[np.clip(j, 0, None)]
        lin, held = _filter(g, lam, np.stack([U, W, W * W, U * W], axis=1), C)
        Fu, Fw, Fw2, Fuw = lin.T
        decay = np.exp(-lam * (g - g[0]))
        Du = lam * (U - (Fu + U[0] * decay))   # d/dt of the filtered u: lambda (u - F u)
        Dw = lam * (W - (Fw + W[0] * decay))
        rows = np.isin(g, t)
        rows[0] = False  # the filters' start: all zero
        if rows.sum() < 3:
            continue
        segments += 1
        duration += float(g[-1] - g[0])
        ys.append(held[rows])
        phis.append(np.stack([np.stack([Du, -Fw2, Fu], axis=1),
                              np.stack([Dw, Fuw, Fw], axis=1)], axis=1)[rows])
        raws.append(np.stack([U, W], axis=1)[rows])
    if not ys:
        raise IdentificationError(
            f'no usable stretch of at least {min_segment:g} s: every part of the run lacks a '
            f'command, has a stale one (none for > {max_gap:g} s) or a saturated one, or an '
            'odometry gap')
    return _Regression(np.concatenate(ys), np.concatenate(phis), np.concatenate(raws),
                       segments, duration)


def _solve(phi: np.ndarray,
           y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Least squares of one channel: parameters, standard errors, residuals, condition."""
    scale = np.linalg.norm(phi, axis=0)
    scale = np.where(scale > 0.0, scale, 1.0)
    ps = phi / scale
    p, *_ = np.linalg.lstsq(ps, y, rcond=None)
    resid = y - ps @ p
    sv = np.linalg.svd(ps, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0.0 else math.inf
    n, k = ps.shape
    dof = max(n - k, 1)
    sigma2 = float(resid @ resid) / dof
    rho = 0.0
    if n > 2 and float(resid @ resid) > 0.0:
        rho = float(np.clip(resid[1:] @ resid[:-1] / (resid @ resid), 0.0, 0.999))
    inflate = (1.0 + rho) / (1.0 - rho)  # n / n_eff for AR(1)-like residuals
    try:
        cov = np.linalg.inv(ps.T @ ps) * sigma2 * inflate
        se = np.sqrt(np.clip(np.diag(cov), 0.0, None)) / scale
    except np.linalg.LinAlgError:
        se = np.full(k, math.inf)
    return p / scale, se, resid, cond


def _fit(reg: _Regression) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                    list[np.ndarray]]:
    params, errs, rms, conds, resids = [], [], [], [], []
    for c in range(2):
        p, se, r, cond = _solve(reg.phi[:, c, :], reg.y[:, c])
        params.append(p)
        errs.append(se)
        rms.append(float(np.sqrt(np.mean(r * r))))
        conds.append(cond)
        resids.append(r)
    return np.array(params), np.array(errs), np.array(rms), np.array(conds), resids


def _cost(reg: _Regression) -> float:
    """Sum over channels of the mean squared residual relative to the command's."""
    *_, resids = _fit(reg)
    return float(sum(np.mean(r * r) / max(np.mean(reg.y[:, c] ** 2), 1e-12)
                     for c, r in enumerate(resids)))


def _estimate_delay(args: tuple, kwargs: dict[str, Any], max_delay: float,
                    step: float) -> float:
    """Grid search of the delay over ``0 .. max_delay``, refined by a parabola at the minimum."""
    delays = np.arange(0.0, max_delay + 1e-9, step)
    costs = []
    for d in delays:
        try:
            costs.append(_cost(regression(*args, delay=float(d), **kwargs)))
        except IdentificationError:
            costs.append(math.inf)
    costs_a = np.array(costs)
    if not np.any(np.isfinite(costs_a)):
        return 0.0
    i = int(np.argmin(costs_a))
    best = float(delays[i])
    if 0 < i < delays.size - 1 and np.all(np.isfinite(costs_a[i - 1:i + 2])):
        c_m, c_0, c_p = costs_a[i - 1:i + 2]
        den = c_m - 2.0 * c_0 + c_p
        if den > 0.0:
            best += float(np.clip(0.5 * (c_m - c_p) / den, -0.5, 0.5)) * step
    return best


def identify(t: Sequence[float], u: Sequence[float], omega: Sequence[float],
             cmd_t: Sequence[float], u1: Sequence[float], u2: Sequence[float], *,
             delay: float | None = 0.0,
             filter_time_constant: float = DEFAULT_FILTER_TIME_CONSTANT,
             limits: tuple[float, float] | None = None, max_gap: float = DEFAULT_MAX_GAP,
             min_segment: float = 1.0, max_delay: float = MAX_DELAY,
             delay_step: float = 0.01) -> Identification:
    """
    Estimate theta of Eq. 2 from odometry ``(t, u, omega)`` and commands ``(cmd_t, u1, u2)``.

    Parameters
    ----------
    t, u, omega
        odometry sample times (s) and measured velocities (m/s, rad/s).
    cmd_t, u1, u2
        times the commands were sent (s, the same clock) and their values.
    delay
        transport delay from a command's time to the servos (s); None estimates it by a grid
        search over ``0 .. max_delay`` (steps of ``delay_step``) minimising the residual.
    max_delay, delay_step
        range and step of that search (s); the minimum is refined by a parabola.
    filter_time_constant
        1 / lambda of the state-variable filter (s); longer averages more odometry noise.
    limits
        the robot's speed limits ``(u_max, omega_max)``: commands at them are skipped.
    max_gap
        a command older than this is stale, an odometry gap longer than this splits the run.
    min_segment
        shorter usable stretches are dropped (s).

    Raises
    ------
    IdentificationError
        too little data, or a channel that the run did not excite (standing still, a straight
        line), or a fit that is not a stable robot (theta1, theta2, theta4, theta6 <= 0).

    """
    for name, value in (('filter_time_constant', filter_time_constant),
                        ('max_gap', max_gap), ('max_delay', max_delay),
                        ('delay_step', delay_step)):
        if not (math.isfinite(value) and value > 0.0):
            raise IdentificationError(f'{name} must be a positive number, got {value}')
    args = (t, u, omega, cmd_t, u1, u2)
    kwargs = {'filter_time_constant': filter_time_constant, 'limits': limits,
              'max_gap': max_gap, 'min_segment': min_segment}
    if delay is None:
        delay = _estimate_delay(args, kwargs, max_delay, delay_step)
    elif not (math.isfinite(delay) and delay >= 0.0):
        raise IdentificationError(f'delay must be a number >= 0 s, got {delay}')
    reg = regression(*args, delay=float(delay), **kwargs)
    n = reg.y.shape[0]
    if n < 20:
        raise IdentificationError(f'too little data: {n} usable odometry samples (need at '
                                  'least 20; record a longer run)')
    stds = reg.raw.std(axis=0)
    dead = [f'{ch} channel ({("u", "omega")[c]} varied by {stds[c]:.3g} '
            f'{("m/s", "rad/s")[c]} std, need >= {MIN_VELOCITY_STD[c]:g})'
            for c, ch in enumerate(_CHANNELS) if stds[c] < MIN_VELOCITY_STD[c]]
    if dead:
        raise IdentificationError(
            'the run does not excite the ' + ' nor the '.join(dead) + '; drive a path that '
            'speeds up, slows down and turns both ways (reference_publisher '
            'trajectory:=excitation)')
    params, errs, rms, conds, _ = _fit(reg)
    theta_v = np.array([params[0, 0], params[1, 0], params[0, 1], params[0, 2],
                        params[1, 1], params[1, 2]])
    se_v = np.array([errs[0, 0], errs[1, 0], errs[0, 1], errs[0, 2], errs[1, 1], errs[1, 2]])
    bad = [f'theta{i + 1} = {theta_v[i]:.4g}' for i in (0, 1, 3, 5) if not theta_v[i] > 0.0]
    if bad:
        raise IdentificationError(
            f'the fit is not a stable robot ({", ".join(bad)}, must be > 0): the run is too '
            'poorly excited or the commands and odometry do not belong together (topics, '
            'delay, units?)')
    warnings = []
    for c in range(2):
        y_rms = float(np.sqrt(np.mean(reg.y[:, c] ** 2)))
        col_rms = np.sqrt(np.mean(reg.phi[:, c, :] ** 2, axis=0))
        for k in range(3):
            name, what = _NAMES[c][k], _WHAT[c][k]
            idx = int(name[5:]) - 1
            if k == 1:  # the small coupling terms: poorly known only where it matters
                if se_v[idx] * col_rms[k] > RELATIVE_ERROR_WARNING * y_rms:
                    warnings.append(f'{name} is poorly determined (std error {se_v[idx]:.2g}):'
                                    f' the run has little {what}')
            elif se_v[idx] > RELATIVE_ERROR_WARNING * abs(theta_v[idx]):
                warnings.append(f'{name} is poorly determined (std error '
                                f'{100 * se_v[idx] / abs(theta_v[idx]):.0f} % of its value): '
                                f'the run has little {what}')
        if conds[c] > CONDITION_WARNING:
            warnings.append(f'the {_CHANNELS[c]} channel is ill-conditioned (condition '
                            f'{conds[c]:.3g} > {CONDITION_WARNING:g}): {", ".join(_NAMES[c])} '
                            'are nearly collinear in this run')
    return Identification(
        theta=Theta(*(float(v) for v in theta_v)),
        std_error=tuple(float(v) for v in se_v),  # type: ignore[arg-type]
        residual_rms=(float(rms[0]), float(rms[1])), samples=int(n),
        condition=(float(conds[0]), float(conds[1])), delay_s=float(delay),
        warnings=tuple(warnings), segments=reg.segments, duration_s=round(reg.duration, 3))
