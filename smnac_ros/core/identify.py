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

A real base is not Eq. 2 everywhere: its firmware ramps the command within acceleration
limits, its wheel loops saturate their torque. Where it does, the base does less than the
command asks: :func:`limited_intervals` finds those stretches per channel (the measured
acceleration at a plateau while the fitted demand asks for more), estimates the plateau (the
acceleration limit), and the fit leaves them out. The result says how well Eq. 2 explains the
rest (the fitted model simulated against the odometry, in units of the odometry's own noise),
which parameters the run determines, and whether the model is usable; a base that follows its
commands within one odometry period is a result ("no dynamic compensation needed"), not an
error.

References
----------
Rossomando, Soria, Carelli (2013), Eq. 2; De La Cruz & Carelli (2006) and Martins et al. (2008)
identified the published Pioneer sets from such a regression. P. C. Young, "Parameter
estimation for continuous-time models - a survey", Automatica 17 (1981).

"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any, Sequence

import numpy as np

from smnac_ros.core.errors import IdentificationError
from smnac_ros.core.model import Theta

__all__ = [
    'Identification',
    'Limited',
    'identify',
    'limited_intervals',
    'odometry_noise',
    'regression',
    'verdict_refusal',
    'DEFAULT_FILTER_TIME_CONSTANT',
    'DEFAULT_MAX_GAP',
    'MAX_DELAY',
    'RELATIVE_ERROR_WARNING',
    'RELATIVE_ERROR_UNUSABLE',
    'EXPLAINED_RATIO',
    'CONDITION_WARNING',
    'MIN_LIMITED_SHARE',
    'LIMITED_SHARE_WARNING',
]

#: time constant 1 / lambda of the state-variable filter (s)
DEFAULT_FILTER_TIME_CONSTANT = 0.5
#: a command older than this (s) is stale; an odometry gap longer than this splits the run
DEFAULT_MAX_GAP = 0.5
#: the delay search covers 0 .. MAX_DELAY seconds
MAX_DELAY = 0.2
#: warn when a parameter's standard error exceeds this fraction of its value
RELATIVE_ERROR_WARNING = 0.10
#: a main parameter (theta1, theta2, theta4, theta6) known worse than this makes it unusable
RELATIVE_ERROR_UNUSABLE = 0.30
#: Eq. 2 does not explain a channel whose simulated velocity is off by more than this many
#: times the odometry noise (RMS): the model is unusable
EXPLAINED_RATIO = 4.0
#: "follows within one odometry period" needs a run whose accelerations stand out of the
#: odometry noise: at most this errors-in-variables bias on theta1, theta2 (towards zero; the
#: upper bound of the time constant is divided by one minus it)
MAX_DERIVATIVE_BIAS = 0.5
#: warn when the (column-scaled) regressor of a channel is worse conditioned than this
CONDITION_WARNING = 1e4
#: below these standard deviations (m/s, rad/s) a channel counts as not excited at all
MIN_VELOCITY_STD = (0.02, 0.05)
#: a channel is acceleration-limited when at least this share of its samples is on a plateau
MIN_LIMITED_SHARE = 0.02
#: ... in at least this many separate stretches (one step response from standstill is not a
#: limiter)
MIN_EVENTS = 3
#: warn (re-record within the limits) when a channel was limited for this share of the run
LIMITED_SHARE_WARNING = 0.25

_CHANNELS = ('linear', 'angular')
_NAMES = (('theta1', 'theta3', 'theta4'), ('theta2', 'theta5', 'theta6'))
_WHAT = (('du/dt (acceleration)', 'omega^2 (turning)', 'u (speed)'),
         ('domega/dt (angular acceleration)', 'u omega (turning while driving)',
          'omega (turn rate)'))
_UNITS = (('m/s', 'm/s^2'), ('rad/s', 'rad/s^2'))


@dataclass(frozen=True)
class Limited:
    """
    Where one channel of the base was acceleration-limited, from :func:`limited_intervals`.

    ``intervals`` ``(K, 2)`` are the excluded stretches (s, merged, sorted), ``excluded_share``
    their share of the run's time; ``share`` the share of the time the base was limited (a
    rate limiter of the limit engaged, or the base did not execute its command);
    ``accel_limit`` the plateau of the measured acceleration there
    (m/s^2 or rad/s^2; None: not limited, or the limit as given when it was given);
    ``speed_share`` the share of the run with the command at the speed limits.
    """

    intervals: np.ndarray
    share: float
    accel_limit: float | None
    speed_share: float = 0.0
    given: bool = False
    excluded_share: float = 0.0


@dataclass(frozen=True)
class Identification:
    """
    Result of :func:`identify`.

    ``theta`` is the model to use (a channel that follows within one odometry period has its
    theta1 or theta2 set to theta4 or theta6 times that period); ``theta_fit`` the least
    squares' values. ``std_error`` are the parameters' standard errors, corrected for the
    correlation that the filter leaves in the residuals (an effective sample count from their
    lag-1 autocorrelation); ``residual_rms`` is the RMS of the filtered equation error per
    channel (m/s, rad/s: units of the command); ``condition`` the condition number of each
    channel's regressor after scaling its columns to unit norm (1: orthogonal; large:
    collinear). ``output_error_rms`` is the RMS of the fitted model's simulated velocity
    against the odometry on the stretches used, ``odometry_noise`` the odometry's noise
    estimated from the run (:func:`odometry_noise`), ``explained_ratio`` their ratio (about 1:
    Eq. 2 explains the run). ``limited_share``, ``excluded_share`` (the limited stretches with
    their margins, left out of the fit), ``speed_limited_share`` and ``accel_limits`` per
    channel from :func:`limited_intervals`. ``time_constant`` theta1/theta4 and
    theta2/theta6 (s) with their upper bounds (estimate + 2 standard errors);
    ``follows_within_period`` per channel; ``usable`` and ``reasons`` the verdict.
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
    theta_fit: tuple[float, ...] = ()
    delay_estimated: bool = False
    delay_at_edge: str = ''
    odometry_period_s: float = 0.0
    odometry_noise: tuple[float, float] = (0.0, 0.0)
    output_error_rms: tuple[float, float] = (0.0, 0.0)
    explained_ratio: tuple[float, float] = (0.0, 0.0)
    limited_share: tuple[float, float] = (0.0, 0.0)
    excluded_share: tuple[float, float] = (0.0, 0.0)
    speed_limited_share: tuple[float, float] = (0.0, 0.0)
    accel_limits: tuple[float | None, float | None] = (None, None)
    accel_limits_given: tuple[bool, bool] = (False, False)
    time_constant: tuple[float, float] = (0.0, 0.0)
    time_constant_upper: tuple[float, float] = (0.0, 0.0)
    follows_within_period: tuple[bool, bool] = (False, False)
    well_determined: tuple[str, ...] = ()
    usable: bool = True
    reasons: tuple[str, ...] = ()
    summary: str = ''
    channel_samples: tuple[int, int] = (0, 0)
    excitation_time_scale: float | None = None

    @property
    def dynamic_compensation_needed(self) -> bool:
        """Return False when both channels follow their commands within one odometry period."""
        return not all(self.follows_within_period)

    def as_dict(self) -> dict[str, Any]:
        """Return the result as plain JSON-able values (the keys of ``smnac identify --json``)."""
        return {'theta': list(self.theta.as_tuple()), 'std_error': list(self.std_error),
                'samples': self.samples, 'residual_rms': list(self.residual_rms),
                'condition': list(self.condition), 'delay_s': self.delay_s,
                'warnings': list(self.warnings), 'segments': self.segments,
                'duration_s': self.duration_s, 'theta_fit': list(self.theta_fit),
                'delay_estimated': self.delay_estimated, 'delay_at_edge': self.delay_at_edge,
                'odometry_period_s': self.odometry_period_s,
                'odometry_noise': list(self.odometry_noise),
                'output_error_rms': list(self.output_error_rms),
                'explained_ratio': list(self.explained_ratio),
                'limited_share': list(self.limited_share),
                'excluded_share': list(self.excluded_share),
                'speed_limited_share': list(self.speed_limited_share),
                'accel_limits': list(self.accel_limits),
                'accel_limits_given': list(self.accel_limits_given),
                'time_constant': list(self.time_constant),
                'time_constant_upper': list(self.time_constant_upper),
                'follows_within_period': list(self.follows_within_period),
                'dynamic_compensation_needed': self.dynamic_compensation_needed,
                'well_determined': list(self.well_determined),
                'usable': self.usable, 'reasons': list(self.reasons), 'summary': self.summary,
                'channel_samples': list(self.channel_samples),
                'excitation_time_scale': self.excitation_time_scale}


@dataclass
class _Regression:
    """Filtered regression rows of both channels (one row per odometry sample used)."""

    y: np.ndarray        # (N, 2): filtered u1, u2
    phi: np.ndarray      # (N, 2, 3): filtered regressors of each channel
    raw: np.ndarray      # (N, 2): u, omega at the rows
    segments: int
    duration: float
    spans: list[tuple[float, float]] = field(default_factory=list)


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
                     limits: tuple[float, float] | None, max_gap: float,
                     exclude: np.ndarray | None = None) -> np.ndarray:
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
    if exclude is not None and len(exclude):
        # merged, sorted stretches: only the last one starting before an interval's end can
        # overlap it
        k = np.searchsorted(exclude[:, 0], grid[1:], side='left') - 1
        ok &= ~((k >= 0) & (exclude[np.clip(k, 0, None), 1] > start))
    return ok


def regression(t: Any, u: Any, omega: Any, cmd_t: Any, u1: Any, u2: Any, delay: float = 0.0,
               filter_time_constant: float = DEFAULT_FILTER_TIME_CONSTANT,
               limits: tuple[float, float] | None = None, max_gap: float = DEFAULT_MAX_GAP,
               min_segment: float = 1.0, exclude: np.ndarray | None = None) -> _Regression:
    """
    Build the filtered regression of Eq. 2 (both channels) for a given transport ``delay``.

    Returns the rows at the odometry samples inside usable segments (outside the ``exclude``
    stretches, ``(K, 2)`` merged and sorted start and end times); raises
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
    if exclude is not None and len(exclude):
        cut = exclude.ravel()
        grid = np.union1d(grid, cut[(cut > t[0]) & (cut < t[-1])])
    ok = _valid_intervals(grid, t, eff, cmd, limits, max_gap, exclude)
    ys, phis, raws, spans = [], [], [], []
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
        spans.append((float(g[0]), float(g[-1])))
        ys.append(held[rows])
        phis.append(np.stack([np.stack([Du, -Fw2, Fu], axis=1),
                              np.stack([Dw, Fuw, Fw], axis=1)], axis=1)[rows])
        raws.append(np.stack([U, W], axis=1)[rows])
    if not ys:
        raise IdentificationError(
            f'no usable stretch of at least {min_segment:g} s: every part of the run lacks a '
            f'command, has a stale one (none for > {max_gap:g} s) or a saturated one, or an '
            'odometry gap' + (', or the base was acceleration-limited there'
                              if exclude is not None and len(exclude) else ''))
    return _Regression(np.concatenate(ys), np.concatenate(phis), np.concatenate(raws),
                       segments, duration, spans)


def _merge(starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Return the union of the intervals ``[starts_i, ends_i]`` as sorted ``(K, 2)`` rows."""
    if starts.size == 0:
        return np.zeros((0, 2))
    order = np.argsort(starts)
    out = [[float(starts[order[0]]), float(ends[order[0]])]]
    for i in order[1:]:
        if starts[i] <= out[-1][1]:
            out[-1][1] = max(out[-1][1], float(ends[i]))
        else:
            out.append([float(starts[i]), float(ends[i])])
    return np.array(out)


def _mismatch(X: np.ndarray, a: np.ndarray, velocity_column: int,
              keep_out: np.ndarray | None = None, slow: float = 0.0,
              form: str = 'forward') -> tuple[np.ndarray, np.ndarray]:
    """
    Return the command the base executed, and where it was not the one it got (one channel).

    ``a`` is the measured acceleration (window means), ``X`` the window means of the command
    (column 0) and of the other two terms of Eq. 2 (``velocity_column`` the velocity). Eq. 2 is
    fitted by least squares on the samples where the base did what it was told (first those
    with the smallest gap between command and velocity, where no limiter can be engaged; then
    those that match), solved for the acceleration, ``a = b0 u_cmd + b1 x1 + b2 x2`` (the
    noisy acceleration on the left: unbiased), which gives the executed command
    ``(a - b1 x1 - b2 x2) / b0``. Where that fit says the base is faster than ``slow`` (theta1
    = 1 / b0, s; it is then ill-conditioned), Eq. 2 as it stands, ``u_cmd = k0 a + k1 x1 + k2
    x2``, gives it instead. Flagged are the samples where the executed command differs from
    the command by more than three standard deviations of that difference where they match.
    ``keep_out`` samples (where a rate limiter of the estimated limit engages) never enter.
    ``form='inverse'`` takes the second form from the start (a fast base behind a limiter: the
    first can settle on a slow base that explains the ramps; :func:`identify` tries both).
    """
    n = a.size
    out = np.zeros(n, bool) if keep_out is None else keep_out
    gap = np.abs(X[:, 0] - X[:, velocity_column])
    start = (gap <= np.quantile(gap[~out], 0.4)) & ~out if (~out).sum() >= 10 else ~out
    Z = np.stack([a, X[:, 1], X[:, 2]], axis=1)

    def run(forward: bool) -> tuple[np.ndarray, np.ndarray, bool]:
        sel, flags, executed = start, np.zeros(n, bool), X[:, 0].copy()
        tau = 0.0
        for _ in range(10):
            if sel.sum() < 10:
                break
            if forward:
                b, *_ = np.linalg.lstsq(X[sel], a[sel], rcond=None)
                if not b[0] > 0.0:
                    return executed, flags, False
                executed = (a - X[:, 1:] @ b[1:]) / b[0]
                tau = 1.0 / b[0]
            else:
                k, *_ = np.linalg.lstsq(Z[sel], X[sel, 0], rcond=None)
                executed = Z @ k
            miss = X[:, 0] - executed
            sig = float(np.sqrt(np.mean(miss[sel] ** 2)))
            new = np.abs(miss) > 3.0 * sig
            if np.array_equal(new, flags):
                break
            flags, sel = new, ~new & ~out
        return executed, flags, not forward or tau >= slow

    ok = False
    if form == 'forward':
        executed, flags, ok = run(True)
    if not ok:
        executed, flags, _ = run(False)
    return executed, flags


def _rate_limited(tf: np.ndarray, cmd: np.ndarray, start: float, limit: float,
                  bad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Run a rate limiter of ``limit`` per second on ``cmd`` (held on the even grid ``tf``).

    Returns its output and where it engages (the output is not the command).
    """
    h = float(tf[1] - tf[0])
    dmax = limit * h
    s = float(start)
    out = np.empty(tf.size)
    engaged = np.zeros(tf.size, bool)
    for k in range(tf.size):
        c = float(cmd[k])
        if bad[k]:
            s = c  # no command (or a stale one): the driver has stopped the base
        elif abs(c - s) > dmax * (1.0 + 1e-6):
            engaged[k] = True
            s += math.copysign(dmax, c - s)
        else:
            s = c
        out[k] = s
    return out, engaged


def _fit_limit(tf: np.ndarray, cmd: np.ndarray, start: float, bad: np.ndarray,
               rows: np.ndarray, hw: float, executed: np.ndarray, guess: float) -> float:
    """
    Return the rate limit whose output on ``cmd`` best matches the ``executed`` command.

    Least squares of the window means of the limiter's output against the executed command
    at ``rows``, over limits from 0.4 to 2.5 times ``guess`` (25 on a log scale, then 15
    between the best one's neighbours).
    """
    h = float(tf[1] - tf[0])

    def cost(limit: float) -> float:
        s, _ = _rate_limited(tf, cmd, start, limit, bad)
        F = np.concatenate([[0.0], np.cumsum(0.5 * (s[1:] + s[:-1]) * h)])
        m = (np.interp(rows + hw, tf, F) - np.interp(rows - hw, tf, F)) / (2 * hw)
        return float(np.mean((m - executed) ** 2))

    grid = guess * np.geomspace(0.4, 2.5, 25)
    costs = [cost(float(v)) for v in grid]
    i = int(np.argmin(costs))
    fine = np.geomspace(grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)], 15)
    costs = [cost(float(v)) for v in fine]
    return float(fine[int(np.argmin(costs))])


def _runs(mask: np.ndarray, tf: np.ndarray) -> np.ndarray:
    """Return the stretches ``[start, end]`` of tf where ``mask`` holds, as ``(K, 2)``."""
    if not mask.any():
        return np.zeros((0, 2))
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    h = float(tf[1] - tf[0])
    s, e = edges[::2], edges[1::2] - 1
    return np.stack([tf[s] - 0.5 * h, tf[e] + 0.5 * h], axis=1)


def limited_intervals(t: Any, u: Any, omega: Any, cmd_t: Any, u1: Any, u2: Any,
                      delay: float = 0.0, limits: tuple[float, float] | None = None,
                      max_gap: float = DEFAULT_MAX_GAP,
                      accel_limits: tuple[float | None, float | None] = (None, None),
                      window: float | None = None,
                      form: str = 'forward') -> tuple[Limited, Limited]:  # noqa: C901
    """
    Return, per channel (linear, angular), where the base was acceleration-limited.

    At each odometry sample the measured acceleration is the mean of du/dt (domega/dt) over a
    window of ``2 hw`` (``window``; default three odometry periods, at least 0.2 s): exactly
    ``(u(t + hw) - u(t - hw)) / 2 hw``, beside the window means of the (delayed, held) command
    and of the other terms of Eq. 2, so that Eq. 2 holds for the means exactly. Solved for
    the command, Eq. 2 gives the command the base executed (:func:`_mismatch`); a firmware that
    ramps the command, or wheels at their torque limit, execute less than they got. Where they
    ramp, the executed command changes at the limit: its median rate there is the estimated
    acceleration limit (m/s^2, rad/s^2), unless ``accel_limits`` gives it. A channel counts as
    limited when at least :data:`MIN_LIMITED_SHARE` of its samples mismatch, in at least
    :data:`MIN_EVENTS` separate stretches, and the executed
    command moves towards the command on most of them (a ramp, not noise), or when its limit
    is given; then a rate limiter of that limit is run on the recorded command, and the
    stretches where it engages, with the windows of the mismatching samples, are returned.
    ``form`` chooses how the executed command is computed (:func:`_mismatch`).
    """
    t, u, omega = _clean(t, u, omega)
    cmd_t, u1, u2 = _clean(cmd_t, u1, u2)
    empty = np.zeros((0, 2))
    if t.size < 10 or cmd_t.size < 1:
        return (Limited(empty, 0.0, accel_limits[0], 0.0, accel_limits[0] is not None),
                Limited(empty, 0.0, accel_limits[1], 0.0, accel_limits[1] is not None))
    dt = float(np.median(np.diff(t)))
    hw = 0.5 * (window if window is not None else max(3.0 * dt, 0.2))
    span = float(t[-1] - t[0])
    n = int(math.ceil(span / (min(dt, hw) / 4.0))) + 1
    tf = np.linspace(t[0], t[-1], n)
    h = tf[1] - tf[0]
    U, W = np.interp(tf, t, u), np.interp(tf, t, omega)
    eff = cmd_t + float(delay)
    cmd = np.stack([u1, u2], axis=1)
    j = np.searchsorted(eff, tf, side='right') - 1
    jj = np.clip(j, 0, None)
    C = cmd[jj]
    bad = (j < 0) | ((tf - eff[jj]) > max_gap + 1e-9)
    C[bad] = 0.0
    i = np.clip(np.searchsorted(t, tf, side='right') - 1, 0, t.size - 2)
    gaps = (t[i + 1] - t[i]) > max_gap + 1e-9
    sat = np.zeros((tf.size, 2), bool)
    if limits is not None:
        sat = (np.abs(C) >= np.asarray(limits, dtype=float) - 1e-6) & ~bad[:, None]
    series = np.stack([C[:, 0], C[:, 1], U, W, W * W, U * W, bad | gaps, sat.any(axis=1)],
                      axis=1).astype(float)
    F = np.concatenate([np.zeros((1, series.shape[1])),
                        np.cumsum(0.5 * (series[1:] + series[:-1]) * h, axis=0)])
    tk = t[(t - hw >= t[0]) & (t + hw <= t[-1])]

    def mean(col: int) -> np.ndarray:
        return (np.interp(tk + hw, tf, F[:, col]) - np.interp(tk - hw, tf, F[:, col])) / (2 * hw)

    ok = (mean(6) < 1e-12) & (mean(7) < 1e-12)
    acc = [(np.interp(tk + hw, t, x) - np.interp(tk - hw, t, x)) / (2 * hw) for x in (u, omega)]
    X = [np.stack([mean(0), mean(2), mean(4)], axis=1),
         np.stack([mean(1), mean(5), mean(3)], axis=1)]
    good = ~bad
    out = []
    for c in range(2):
        speed_share = float(sat[good, c].mean()) if good.any() else 0.0
        given = accel_limits[c] is not None
        limit = accel_limits[c]
        rows = tk[ok]
        flags = np.zeros(rows.size, bool)
        if rows.size >= 20:
            executed, flags = _mismatch(X[c][ok], acc[c][ok], 1 + c, None, 2.0 * dt, form)
            rate = (np.interp(rows + hw, rows, executed)
                    - np.interp(rows - hw, rows, executed)) / (2 * hw)
            towards = flags & ((X[c][ok][:, 0] - executed) * rate > 0.0)
            events = len(_merge(rows[flags] - hw, rows[flags] + hw))
            ramp = (flags.sum() >= MIN_LIMITED_SHARE * rows.size and events >= MIN_EVENTS
                    and towards.sum() >= 0.7 * flags.sum())
            if not ramp:
                flags[:] = False
            elif not given:
                limit = float(np.median(np.abs(rate[towards])))
                start = float((U, W)[c][0])
                for _ in range(3):  # the fit without the rows the limiter makes, again
                    limit = _fit_limit(tf, C[:, c], start, bad, rows, hw, executed, limit)
                    _, on = _rate_limited(tf, C[:, c], start, limit, bad)
                    Fon = np.concatenate([[0.0], np.cumsum(0.5 * (on[1:] + on[:-1]) * h)])
                    near = (np.interp(rows + hw, tf, Fon) - np.interp(rows - hw, tf, Fon)) > 0
                    executed, flags = _mismatch(X[c][ok], acc[c][ok], 1 + c, near,
                                                2.0 * dt, form)
        if not (given or flags.any()) or not limit:
            out.append(Limited(empty, 0.0, limit if given else None, speed_share, given))
            continue
        _, engaged = _rate_limited(tf, C[:, c], float((U, W)[c][0]), float(limit), bad)
        runs = _runs(engaged, tf)

        def share(iv: np.ndarray) -> float:
            iv = _merge(iv[:, 0], iv[:, 1])
            return float(np.sum(np.clip(iv[:, 1], t[0], t[-1])
                                - np.clip(iv[:, 0], t[0], t[-1]))) / span

        iv = _merge(*np.concatenate([runs, np.stack([rows[flags] - hw, rows[flags] + hw],
                                                    axis=1)]).T)
        limited = share(np.concatenate([runs, np.stack([rows[flags] - 0.5 * dt,
                                                        rows[flags] + 0.5 * dt], axis=1)]))
        out.append(Limited(iv, limited, limit, speed_share, given, share(iv)))
    return out[0], out[1]


def odometry_noise(t: Any, u: Any, omega: Any) -> tuple[float, float]:
    """
    Estimate the standard deviation of the odometry's noise on u and omega from the run.

    Third differences of evenly spaced samples (neighbours within 1.5 median periods) remove
    a smooth signal and keep white noise with variance ``20 sigma^2``; the largest 10 % (the
    kinks of a limiter, a bump) are left out and the RMS of the rest is scaled for it.
    """
    t, u, omega = _clean(t, u, omega)
    if t.size < 8:
        return (0.0, 0.0)
    dt = np.diff(t)
    med = float(np.median(dt))
    even = dt < 1.5 * med
    ok = even[:-2] & even[1:-1] & even[2:]
    res = []
    for x in (u, omega):
        d3 = (x[3:] - 3.0 * x[2:-1] + 3.0 * x[1:-2] - x[:-3])[ok]
        if d3.size < 5:
            res.append(0.0)
            continue
        q = float(np.quantile(np.abs(d3), 0.9))
        r = d3[np.abs(d3) <= q]
        # a normal truncated at its 90 % two-sided quantile keeps 0.623 of its variance
        res.append(float(np.sqrt(np.mean(r * r) / 0.6232 / 20.0)))
    return res[0], res[1]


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


def _simulate(c: int, th: np.ndarray, spans: list[tuple[float, float]], t: np.ndarray,
              vel: np.ndarray, eff: np.ndarray, cmd: np.ndarray,
              step: float) -> tuple[np.ndarray, np.ndarray]:
    """
    Simulate channel ``c`` of Eq. 2 with ``th`` on each span from its measured start.

    The other channel's velocity is the measured one; the command is held (the same delay as
    the fit); each step of at most ``step`` is integrated exactly for its inputs held.
    Returns the simulated and the measured velocity at the odometry samples of the spans.
    """
    t1, t2, t3, t4, t5, t6 = th
    sims, meas = [], []
    for s, e in spans:
        n = int(math.ceil((e - s) / step)) + 1
        g = np.linspace(s, e, n)
        h = g[1] - g[0]
        j = np.clip(np.searchsorted(eff, g, side='right') - 1, 0, None)
        C = cmd[j, c]
        U, W = np.interp(g, t, vel[:, 0]), np.interp(g, t, vel[:, 1])
        if c == 0:
            rate = np.full(n, t4 / t1 if t1 > 0.0 else math.inf)
            ss = (C + t3 * W * W) / t4
        else:
            k = np.maximum(t5 * U + t6, 1e-9)
            rate = k / t2 if t2 > 0.0 else np.full(n, math.inf)
            ss = C / k
        decay = np.exp(-rate * h)
        x = np.empty(n)
        x[0] = (U if c == 0 else W)[0]
        for i in range(n - 1):
            x[i + 1] = ss[i] + (x[i] - ss[i]) * decay[i]
        rows = (t > s) & (t <= e)
        sims.append(np.interp(t[rows], g, x))
        meas.append(vel[rows, c])
    return np.concatenate(sims), np.concatenate(meas)


def _channel_fit(reg: _Regression, c: int) -> tuple[np.ndarray, np.ndarray, float, float,
                                                    np.ndarray]:
    p, se, r, cond = _solve(reg.phi[:, c, :], reg.y[:, c])
    return p, se, float(np.sqrt(np.mean(r * r))), cond, r


def _regressions(args: tuple, kwargs: dict[str, Any], delay: float,
                 exclude: tuple[np.ndarray, np.ndarray]) -> tuple[_Regression, _Regression]:
    """Return the regression of each channel, each outside its own limited stretches."""
    if len(exclude[0]) == 0 and len(exclude[1]) == 0:
        reg = regression(*args, delay=delay, **kwargs)
        return reg, reg
    return (regression(*args, delay=delay, exclude=exclude[0], **kwargs),
            regression(*args, delay=delay, exclude=exclude[1], **kwargs))


def _cost(regs: tuple[_Regression, _Regression]) -> float:
    """Sum over channels of the mean squared residual relative to the command's."""
    total = 0.0
    for c, reg in enumerate(regs):
        *_, r = _channel_fit(reg, c)
        total += float(np.mean(r * r) / max(np.mean(reg.y[:, c] ** 2), 1e-12))
    return total


def _estimate_delay(args: tuple, kwargs: dict[str, Any], exclude: tuple[np.ndarray, np.ndarray],
                    max_delay: float, step: float) -> tuple[float, str]:
    """
    Grid search of the delay over ``0 .. max_delay``, refined by a parabola at the minimum.

    Returns the delay and ``'lower'`` or ``'upper'`` when the minimum is at an end of the
    grid (the true delay may lie beyond it), else ``''``.
    """
    delays = np.arange(0.0, max_delay + 1e-9, step)
    costs = []
    for d in delays:
        try:
            costs.append(_cost(_regressions(args, kwargs, float(d), exclude)))
        except IdentificationError:
            costs.append(math.inf)
    costs_a = np.array(costs)
    if not np.any(np.isfinite(costs_a)):
        return 0.0, ''
    i = int(np.argmin(costs_a))
    best = float(delays[i])
    if 0 < i < delays.size - 1 and np.all(np.isfinite(costs_a[i - 1:i + 2])):
        c_m, c_0, c_p = costs_a[i - 1:i + 2]
        den = c_m - 2.0 * c_0 + c_p
        if den > 0.0:
            best += float(np.clip(0.5 * (c_m - c_p) / den, -0.5, 0.5)) * step
    edge = 'lower' if i == 0 else 'upper' if i == delays.size - 1 else ''
    return best, edge


def verdict_refusal(verdict: str, accept: bool) -> str | None:
    """
    Return why a node must not start with a model of this ``verdict``, or None.

    ``verdict`` is the ``identification_verdict`` that ``smnac identify`` writes beside
    ``nominal_theta`` (empty: not written by it); a model whose verdict starts with
    ``unusable`` is refused unless ``accept`` (the ``accept_unusable_model`` parameter).
    """
    text = str(verdict or '').strip()
    if not text.lower().startswith('unusable') or accept:
        return None
    return (f'nominal_theta comes from a model smnac identify marked {text}; fix the run '
            '(docs/identify.md) or start with accept_unusable_model:=true to use it anyway')


def _pct(x: float) -> str:
    return f'{100.0 * x:.0f} %'


def identify(t: Sequence[float], u: Sequence[float], omega: Sequence[float],
             cmd_t: Sequence[float], u1: Sequence[float], u2: Sequence[float], *,
             delay: float | None = 0.0,
             filter_time_constant: float = DEFAULT_FILTER_TIME_CONSTANT,
             limits: tuple[float, float] | None = None, max_gap: float = DEFAULT_MAX_GAP,
             min_segment: float = 1.0, max_delay: float = MAX_DELAY,
             delay_step: float = 0.01,
             accel_limits: tuple[float | None, float | None] = (None, None),
             detect_limits: bool = True) -> Identification:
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
        range and step of that search (s); the minimum is refined by a parabola. A minimum at
        an end of the grid is reported (``delay_at_edge``): at the upper end the model is
        unusable (the delay may be longer, or something else looks like one).
    filter_time_constant
        1 / lambda of the state-variable filter (s); longer averages more odometry noise.
    limits
        the robot's speed limits ``(u_max, omega_max)``: commands at them are skipped.
    max_gap
        a command older than this is stale, an odometry gap longer than this splits the run.
    min_segment
        shorter usable stretches are dropped (s).
    accel_limits
        the base's acceleration limits (m/s^2, rad/s^2) if known (None: estimated from the
        plateaus, :func:`limited_intervals`).
    detect_limits
        False keeps the stretches where the base was acceleration-limited (as before).

    Raises
    ------
    IdentificationError
        too little data, or a channel that the run did not excite (standing still, a straight
        line), or a fit that is not a stable robot (theta4, theta6 <= 0: commands and odometry
        that do not belong together). theta1 or theta2 <= 0 is a base that follows within one
        odometry period, or, where the run cannot tell, an unusable model (its reasons say so).

    """
    kwargs = {'delay': delay, 'filter_time_constant': filter_time_constant, 'limits': limits,
              'max_gap': max_gap, 'min_segment': min_segment, 'max_delay': max_delay,
              'delay_step': delay_step, 'accel_limits': accel_limits}
    if not detect_limits:
        return _identify(t, u, omega, cmd_t, u1, u2, form=None, **kwargs)
    # the executed command two ways (:func:`_mismatch`): the second only where it explains
    # the run clearly better (a fast base behind a limiter, which the first takes for slow)
    first = error = None
    try:
        first = _identify(t, u, omega, cmd_t, u1, u2, form='forward', **kwargs)
    except IdentificationError as exc:
        error = exc
    try:
        second = _identify(t, u, omega, cmd_t, u1, u2, form='inverse', **kwargs)
    except IdentificationError:
        if first is None:
            raise error from None  # type: ignore[misc]
        return first
    if first is None or max(second.explained_ratio) < 0.8 * max(first.explained_ratio):
        return second
    return first


def _identify(t: Sequence[float], u: Sequence[float], omega: Sequence[float],
              cmd_t: Sequence[float], u1: Sequence[float], u2: Sequence[float], *,
              delay: float | None, filter_time_constant: float,
              limits: tuple[float, float] | None, max_gap: float, min_segment: float,
              max_delay: float, delay_step: float,
              accel_limits: tuple[float | None, float | None],
              form: str | None) -> Identification:
    """Identify as :func:`identify` with one ``form`` of the limit detection (None: none)."""
    for name, value in (('filter_time_constant', filter_time_constant),
                        ('max_gap', max_gap), ('max_delay', max_delay),
                        ('delay_step', delay_step)):
        if not (math.isfinite(value) and value > 0.0):
            raise IdentificationError(f'{name} must be a positive number, got {value}')
    for name, value in zip(('linear', 'angular'), accel_limits):
        if value is not None and not (math.isfinite(value) and value > 0.0):
            raise IdentificationError(f'the {name} acceleration limit must be a positive '
                                      f'number, got {value}')
    if delay is not None and not (math.isfinite(delay) and delay >= 0.0):
        raise IdentificationError(f'delay must be a number >= 0 s, got {delay}')
    args = (t, u, omega, cmd_t, u1, u2)
    kwargs = {'filter_time_constant': filter_time_constant, 'limits': limits,
              'max_gap': max_gap, 'min_segment': min_segment}
    tc, uc, wc = _clean(t, u, omega)
    ct, c1, c2 = _clean(cmd_t, u1, u2)
    regression(*args, delay=0.0 if delay is None else float(delay), **kwargs)  # the checks

    def detect(d: float) -> tuple[Limited, Limited]:
        if form is not None:
            return limited_intervals(tc, uc, wc, ct, c1, c2, d, limits, max_gap, accel_limits,
                                     form=form)
        empty = np.zeros((0, 2))
        return (Limited(empty, 0.0, accel_limits[0]), Limited(empty, 0.0, accel_limits[1]))

    lim = detect(0.0 if delay is None else float(delay))
    edge = ''
    estimated = delay is None
    if delay is None:
        delay, edge = _estimate_delay(args, kwargs, (lim[0].intervals, lim[1].intervals),
                                      max_delay, delay_step)
        lim = detect(delay)
    try:
        regs = _regressions(args, kwargs, float(delay), (lim[0].intervals, lim[1].intervals))
    except IdentificationError as exc:
        shares = ', '.join(f'{ch} {_pct(lim[c].share)}' for c, ch in enumerate(_CHANNELS))
        raise IdentificationError(f'{exc} (acceleration-limited: {shares} of the run)') from None
    counts = [regs[c].y.shape[0] for c in range(2)]
    n = min(counts)
    if n < 20:
        raise IdentificationError(f'too little data: {n} usable odometry samples (need at '
                                  'least 20; record a longer run)')
    stds = [float(regs[c].raw[:, c].std()) for c in range(2)]
    dead = [f'{ch} channel ({("u", "omega")[c]} varied by {stds[c]:.3g} '
            f'{("m/s", "rad/s")[c]} std, need >= {MIN_VELOCITY_STD[c]:g})'
            for c, ch in enumerate(_CHANNELS) if stds[c] < MIN_VELOCITY_STD[c]]
    if dead:
        raise IdentificationError(
            'the run does not excite the ' + ' nor the '.join(dead) + '; drive a path that '
            'speeds up, slows down and turns both ways (reference_publisher '
            'trajectory:=excitation)')
    fits = [_channel_fit(regs[c], c) for c in range(2)]
    params = np.array([f[0] for f in fits])
    errs = np.array([f[1] for f in fits])
    rms = [f[2] for f in fits]
    conds = [f[3] for f in fits]
    theta_v = np.array([params[0, 0], params[1, 0], params[0, 1], params[0, 2],
                        params[1, 1], params[1, 2]])
    se_v = np.array([errs[0, 0], errs[1, 0], errs[0, 1], errs[0, 2], errs[1, 1], errs[1, 2]])
    bad = [f'theta{i + 1} = {theta_v[i]:.4g}' for i in (3, 5) if not theta_v[i] > 0.0]
    if bad:
        raise IdentificationError(
            f'the fit is not a stable robot ({", ".join(bad)}, must be > 0): the run is too '
            'poorly excited or the commands and odometry do not belong together (topics, '
            'delay, units?)')
    period = float(np.median(np.diff(tc)))
    noise = odometry_noise(tc, uc, wc)
    lam = 1.0 / float(filter_time_constant)
    tau, upper, fast = [0.0, 0.0], [0.0, 0.0], [False, False]
    for c, (im, idamp) in enumerate(((0, 3), (1, 5))):
        tau[c] = float(theta_v[im] / theta_v[idamp])
        upper[c] = max(tau[c], 0.0) + 2.0 * float(se_v[im] / theta_v[idamp])
        # the noise on the filtered derivative biases theta1, theta2 towards zero by about
        # lambda^2 sigma^2 / var(derivative): a run that accelerates little cannot tell a
        # fast base from a slow one
        bias = lam * lam * noise[c] ** 2 / max(float(np.var(regs[c].phi[:, c, 0])), 1e-300)
        if bias < MAX_DERIVATIVE_BIAS:
            upper[c] /= 1.0 - bias
            fast[c] = upper[c] <= period
    # theta1 or theta2 <= 0 where the run cannot tell that the base follows within a period:
    # not a stable Eq. 2, an unusable model (its bound as the value), not an error
    unstable = [c for c, im in enumerate((0, 1)) if not theta_v[im] > 0.0 and not fast[c]]
    use = theta_v.copy()
    for c, (im, idamp) in enumerate(((0, 3), (1, 5))):
        if fast[c]:  # the slowest base consistent with following within one period
            use[im] = theta_v[idamp] * period
        elif c in unstable:
            use[im] = theta_v[idamp] * max(upper[c], period)
    vel = np.stack([uc, wc], axis=1)
    eff = ct + float(delay)
    cmd = np.stack([c1, c2], axis=1)
    sim_th = theta_v.copy()
    for c, im in enumerate((0, 1)):
        if fast[c] or c in unstable:
            sim_th[im] = max(theta_v[im], 0.0)
    out_rms, ratio = [0.0, 0.0], [0.0, 0.0]
    for c in range(2):
        sim, meas = _simulate(c, sim_th, regs[c].spans, tc, vel, eff, cmd, period / 4.0)
        out_rms[c] = float(np.sqrt(np.mean((sim - meas) ** 2)))
        floor = max(noise[c], 0.01 * stds[c], 1e-9)
        ratio[c] = out_rms[c] / floor
    warnings, reasons, well = [], [], []
    for c in unstable:
        im = c
        reasons.append(
            f'theta{im + 1} = {theta_v[im]:.3g} <= 0: Eq. 2 is not a stable robot here, and the '
            f'run bounds the {_CHANNELS[c]} time constant only below {upper[c]:.2g} s, more '
            f'than one odometry period ({period:.3g} s): record a richer run (the excitation '
            'faster, within the limits) or a longer one')
    for c in range(2):
        limited = lim[c].share > 0.10
        y_rms = float(np.sqrt(np.mean(regs[c].y[:, c] ** 2)))
        col_rms = np.sqrt(np.mean(regs[c].phi[:, c, :] ** 2, axis=0))
        for k in range(3):
            name, what = _NAMES[c][k], _WHAT[c][k]
            idx = int(name[5:]) - 1
            lack = (f'the run has little {what} outside the {_pct(lim[c].share)} of it where '
                    'the base was acceleration-limited (left out)' if limited else
                    f'the run has little {what}')
            if k == 0 and fast[c]:
                well.append(name)  # its bound is the result
                continue
            if k == 1:  # the small coupling terms: poorly known only where it matters
                if se_v[idx] * col_rms[k] > RELATIVE_ERROR_WARNING * y_rms:
                    warnings.append(f'{name} is poorly determined (std error {se_v[idx]:.2g}):'
                                    f' {lack}')
                else:
                    well.append(name)
                continue
            rel = se_v[idx] / abs(theta_v[idx])
            if rel > RELATIVE_ERROR_WARNING:
                warnings.append(f'{name} is poorly determined (std error {100 * rel:.0f} % of '
                                f'its value): {lack}')
            else:
                well.append(name)
            if rel > RELATIVE_ERROR_UNUSABLE:
                reasons.append(f'{name} is not determined by the run (std error '
                               f'{100 * rel:.0f} % of its value > '
                               f'{100 * RELATIVE_ERROR_UNUSABLE:.0f} %)')
        if conds[c] > CONDITION_WARNING:
            warnings.append(f'the {_CHANNELS[c]} channel is ill-conditioned (condition '
                            f'{conds[c]:.3g} > {CONDITION_WARNING:g}): {", ".join(_NAMES[c])} '
                            'are nearly collinear in this run')
        if ratio[c] > EXPLAINED_RATIO:
            reasons.append(
                f'Eq. 2 does not explain the {_CHANNELS[c]} channel: the fitted model gives '
                f'{("u", "omega")[c]} off by {out_rms[c]:.3g} {_UNITS[c][0]} RMS, '
                f'{ratio[c]:.1f} x the odometry noise ({noise[c]:.2g} {_UNITS[c][0]}; '
                f'allowed {EXPLAINED_RATIO:g} x)')
    scale = None
    if any(x.accel_limit is not None and (x.share > 0.0 or x.given) for x in lim):
        from smnac_ros.core.trajectory import excitation_time_scale
        scale = excitation_time_scale(lim[0].accel_limit, lim[1].accel_limit)
    for c in range(2):
        if lim[c].share > LIMITED_SHARE_WARNING:
            a_lim = lim[c].accel_limit
            warnings.append(
                f'the base was acceleration-limited {_pct(lim[c].share)} of the run in the '
                f'{_CHANNELS[c]} channel (at {a_lim:.3g} {_UNITS[c][1]}), left out of the '
                'fit: record the excitation within the limits (reference_publisher -p '
                f'trajectory:=excitation -p time_scale:={scale:.2f}, '
                f'{120.0 / scale:.0f} s)')
    grid = f'0..{max_delay:g} s'
    if edge == 'lower':
        warnings.append(
            f'the estimated delay is 0 s, the lower end of the searched grid ({grid}): the '
            'run shows no transport delay; if you expected one, check that the commands are '
            'stamped when sent (a late stamp looks like a negative delay); give --delay 0 to '
            'take it as such')
    elif edge == 'upper':
        msg = (f'the estimated delay {delay:.3g} s is at the upper end of the searched grid '
               f'({grid}): the true delay may be longer, or something else (an acceleration '
               'limit, a base Eq. 2 does not describe) looks like one; give the delay you '
               'know with --delay S, or widen the grid with --max-delay S')
        warnings.append(msg)
        reasons.append(msg)
    elif estimated and delay > 0.0:
        warnings.append(
            f"the estimated delay {delay:.3g} s is the link's delay and the base's lag "
            'beyond the first order of Eq. 2 together (the P-only MuJoCo base, which has no link '
            'delay, reads 54-75 ms); the fit uses it, the parameter file does not give it to '
            'smnac_controller as transport_delay: give the delay of your link with --delay S '
            '(a Pioneer over its serial link about 0.03 s)')
    figures = (f'velocity within {ratio[0]:.1f}, {ratio[1]:.1f} x the odometry noise; '
               f'acceleration-limited {_pct(lim[0].share)}, {_pct(lim[1].share)} of the run')
    if reasons:
        summary = 'unusable: ' + '; '.join(reasons)
    elif all(fast):
        summary = (f'usable: the base follows its commands within one odometry period '
                   f'({period:.3g} s): no dynamic compensation needed (time constants '
                   f'< {max(upper[0], 0.0):.2g} s, < {max(upper[1], 0.0):.2g} s; {figures})')
    else:
        parts = [f'the {_CHANNELS[c]} channel follows within one odometry period (time '
                 f'constant < {upper[c]:.2g} s)' for c in range(2) if fast[c]]
        summary = ('usable: Eq. 2 explains the run (' + figures + '; well determined: '
                   + ', '.join(sorted(well)) + ')' + (('; ' + '; '.join(parts)) if parts
                                                      else ''))
    return Identification(
        theta=Theta(*(float(v) for v in use)),
        std_error=tuple(float(v) for v in se_v),  # type: ignore[arg-type]
        residual_rms=(float(rms[0]), float(rms[1])), samples=int(n),
        condition=(float(conds[0]), float(conds[1])), delay_s=float(delay),
        warnings=tuple(warnings), segments=max(r.segments for r in regs),
        duration_s=round(min(r.duration for r in regs), 3),
        theta_fit=tuple(float(v) for v in theta_v), delay_estimated=estimated,
        delay_at_edge=edge, odometry_period_s=period,
        odometry_noise=(float(noise[0]), float(noise[1])),
        output_error_rms=(out_rms[0], out_rms[1]), explained_ratio=(ratio[0], ratio[1]),
        limited_share=(lim[0].share, lim[1].share),
        excluded_share=(lim[0].excluded_share, lim[1].excluded_share),
        speed_limited_share=(lim[0].speed_share, lim[1].speed_share),
        accel_limits=(lim[0].accel_limit, lim[1].accel_limit),
        accel_limits_given=(lim[0].given, lim[1].given),
        time_constant=(tau[0], tau[1]), time_constant_upper=(upper[0], upper[1]),
        follows_within_period=(fast[0], fast[1]), well_determined=tuple(sorted(well)),
        usable=not reasons, reasons=tuple(reasons), summary=summary,
        channel_samples=(counts[0], counts[1]), excitation_time_scale=scale)
