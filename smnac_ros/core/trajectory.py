"""
Reference trajectories of point h: figure eight (Eq. 57), ellipse, circle, excitation, CSV file.

Every trajectory answers :meth:`Trajectory.sample` with the desired position, velocity and
acceleration of point h in the odom frame. ``time_scale`` k runs a trajectory k times faster:
``p_k(t) = p(k t)``.

References
----------
Rossomando, Soria, Carelli (2013), Eq. 57 (figure eight) and Sect. 5 (training on an ellipse;
the paper gives no ellipse parameters, the ones here are this package's choice).

"""

from __future__ import annotations

import csv
from dataclasses import dataclass
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from smnac_ros.core.errors import ConfigError, TrajectoryFileError

__all__ = [
    'Sample',
    'Trajectory',
    'Lissajous',
    'figure8',
    'ellipse',
    'circle',
    'SumOfSines',
    'excitation',
    'EXCITATION_DURATION',
    'excitation_time_scale',
    'ideal_tracking',
    'SampledTrajectory',
    'load_csv',
    'make_trajectory',
    'TRAJECTORIES',
]


class Sample(NamedTuple):
    """Desired state of point h at one time: position, velocity, acceleration (odom frame)."""

    x: float
    y: float
    vx: float
    vy: float
    ax: float
    ay: float


class Trajectory:
    """A reference for point h: ``sample(t)`` gives a :class:`Sample`."""

    #: run ``time_scale`` times faster than the nominal trajectory
    time_scale: float = 1.0

    def sample(self, t: float) -> Sample:  # pragma: no cover - interface
        """Return the desired position, velocity and acceleration at time ``t``."""
        raise NotImplementedError

    def sample_many(self, t: np.ndarray) -> np.ndarray:
        """Return an ``(N, 6)`` array of samples at the times ``t``."""
        return np.array([self.sample(float(ti)) for ti in np.asarray(t, dtype=float)])


def _check_scale(time_scale: float) -> float:
    if not (math.isfinite(time_scale) and time_scale > 0.0):
        raise ConfigError(f'time_scale must be a positive number, got {time_scale}')
    return float(time_scale)


@dataclass(frozen=True)
class Lissajous(Trajectory):
    """Sinusoids ``x = x0 + Ax sin(wx k t + px)``, ``y = y0 + Ay sin(wy k t + py)``."""

    ax_: float
    wx: float
    ay_: float
    wy: float
    px: float = 0.0
    py: float = 0.0
    x0: float = 0.0
    y0: float = 0.0
    time_scale: float = 1.0

    def __post_init__(self) -> None:
        """Validate the time scale."""
        _check_scale(self.time_scale)

    def sample(self, t: float) -> Sample:
        """Closed-form position, velocity and acceleration at time ``t``."""
        k = self.time_scale
        wx, wy = self.wx * k, self.wy * k
        sx, cx = math.sin(wx * t + self.px), math.cos(wx * t + self.px)
        sy, cy = math.sin(wy * t + self.py), math.cos(wy * t + self.py)
        return Sample(self.x0 + self.ax_ * sx, self.y0 + self.ay_ * sy,
                      self.ax_ * wx * cx, self.ay_ * wy * cy,
                      -self.ax_ * wx * wx * sx, -self.ay_ * wy * wy * sy)


def figure8(time_scale: float = 1.0) -> Lissajous:
    """Figure eight of Eq. 57: ``x = 1.5 sin(0.025 pi t)``, ``y = 0.4 sin(0.05 pi t)`` (80 s)."""
    return Lissajous(1.5, 0.025 * math.pi, 0.4, 0.05 * math.pi, time_scale=time_scale)


def ellipse(time_scale: float = 1.0) -> Lissajous:
    """Return the training ellipse: semi-axes 1.5 m and 0.8 m, 80 s a lap, origin at t = 0."""
    w = 2.0 * math.pi / 80.0
    return Lissajous(1.5, w, 0.8, w, py=-0.5 * math.pi, y0=0.8, time_scale=time_scale)


def circle(time_scale: float = 1.0, radius: float = 1.0, period: float = 60.0) -> Lissajous:
    """Circle of ``radius`` through the origin at t = 0, counter-clockwise, ``period`` s a lap."""
    if not (radius > 0.0 and period > 0.0):
        raise ConfigError(f'circle radius and period must be > 0, got {radius}, {period}')
    w = 2.0 * math.pi / period
    return Lissajous(radius, w, radius, w, py=-0.5 * math.pi, y0=radius, time_scale=time_scale)


@dataclass(frozen=True)
class SumOfSines(Trajectory):
    """``x = sum_i Ax_i sin(wx_i k t)``, ``y = sum_i Ay_i sin(wy_i k t)``: through the origin."""

    x_terms: tuple[tuple[float, float], ...]  # (amplitude m, frequency rad/s) pairs
    y_terms: tuple[tuple[float, float], ...]
    time_scale: float = 1.0

    def __post_init__(self) -> None:
        """Validate the time scale and the terms."""
        _check_scale(self.time_scale)
        for amp, w in (*self.x_terms, *self.y_terms):
            if not (math.isfinite(amp) and math.isfinite(w)):
                raise ConfigError(f'sum of sines: terms must be finite, got {amp}, {w}')

    def sample(self, t: float) -> Sample:
        """Closed-form position, velocity and acceleration at time ``t``."""
        k = self.time_scale

        def axis(terms: tuple[tuple[float, float], ...]) -> tuple[float, float, float]:
            p = v = acc = 0.0
            for amp, w in terms:
                wk = w * k
                s, c = math.sin(wk * t), math.cos(wk * t)
                p += amp * s
                v += amp * wk * c
                acc -= amp * wk * wk * s
            return p, v, acc

        x, vx, ax = axis(self.x_terms)
        y, vy, ay = axis(self.y_terms)
        return Sample(x, y, vx, vy, ax, ay)


#: the length of an identification run on :func:`excitation` (s): four periods of its slowest
#: component, enough for theta of Eq. 2 to within a few percent (``smnac identify``)
EXCITATION_DURATION = 120.0


def excitation(time_scale: float = 1.0, max_linear_accel: float | None = None,
               max_angular_accel: float | None = None, a: float = 0.2) -> SumOfSines:
    """
    Return the identification path: three sinusoids per axis, incommensurate frequencies.

    Within 0.95 m of the origin (a 2 m x 2 m area), point h starts there at t = 0. Under the
    kinematic controller a Pioneer drives forwards and backwards (up to 0.65 m/s, 95 % of the
    time below 0.5 m/s) and turns both ways up to about 1.6 rad/s, accelerating and braking
    all the time: what the regression of Eq. 2 needs. Run it :data:`EXCITATION_DURATION` s.

    With ``max_linear_accel`` (m/s^2) or ``max_angular_accel`` (rad/s^2), the base's
    acceleration limits, it runs slower where needed: at ``min(time_scale,
    excitation_time_scale(...))``, so that a robot whose point h (``a`` m ahead of the axle)
    follows it exactly stays within them (run it ``EXCITATION_DURATION / time_scale`` s).
    Without them the path is the one above, unchanged.
    """
    if max_linear_accel is not None or max_angular_accel is not None:
        time_scale = min(_check_scale(time_scale),
                         excitation_time_scale(max_linear_accel, max_angular_accel, a))
    return SumOfSines(((0.5, 0.2), (0.3, 0.47), (0.15, 1.1)),
                      ((0.5, 0.27), (0.3, 0.66), (0.15, 0.93)), time_scale=time_scale)


def ideal_tracking(traj: Trajectory, duration: float, a: float = 0.2,
                   step: float = 0.01) -> np.ndarray:
    """
    Return ``(N, 5)`` rows ``t, u, omega, du/dt, domega/dt`` of a robot whose point h follows.

    The unicycle with point h ``a`` m ahead of the axle tracks ``traj`` exactly from a heading
    along the reference's velocity at t = 0 (the kinematic controller's steady state):
    ``u = c vx + s vy``, ``a omega = -s vx + c vy`` with ``c, s = cos, sin psi``; then
    ``du/dt = c ax + s ay + a omega^2`` and ``a domega/dt = -s ax + c ay - omega u``. The
    heading is integrated by the classical Runge-Kutta method with ``step`` (s).
    """
    if not (a > 0.0 and step > 0.0 and duration > 0.0):
        raise ConfigError(f'ideal_tracking needs a, step, duration > 0, got {a}, {step}, '
                          f'{duration}')
    n = int(math.ceil(duration / step))
    half = traj.sample_many(np.arange(2 * n + 1) * (0.5 * step))  # samples every step / 2
    vx, vy = half[:, 2], half[:, 3]

    def rate(psi: float, i: int) -> float:
        return (-math.sin(psi) * vx[i] + math.cos(psi) * vy[i]) / a

    psi = np.empty(n + 1)
    psi[0] = math.atan2(vy[0], vx[0]) if (vx[0] or vy[0]) else 0.0
    for k in range(n):
        p, i = float(psi[k]), 2 * k
        k1 = rate(p, i)
        k2 = rate(p + 0.5 * step * k1, i + 1)
        k3 = rate(p + 0.5 * step * k2, i + 1)
        k4 = rate(p + step * k3, i + 2)
        psi[k + 1] = p + step * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
    s = half[::2]
    c, sn = np.cos(psi), np.sin(psi)
    u = c * s[:, 2] + sn * s[:, 3]
    w = (-sn * s[:, 2] + c * s[:, 3]) / a
    du = c * s[:, 4] + sn * s[:, 5] + a * w * w
    dw = (-sn * s[:, 4] + c * s[:, 5] - w * u) / a
    return np.stack([np.arange(n + 1) * step, u, w, du, dw], axis=1)


#: peak |du/dt| (m/s^2) and |domega/dt| (rad/s^2) of the ideal tracking of the excitation at
#: time scale 1, per distance a of point h (computed once)
_EXCITATION_PEAKS: dict[float, tuple[float, float]] = {}


def excitation_time_scale(max_linear_accel: float | None, max_angular_accel: float | None,
                          a: float = 0.2) -> float:
    """
    Return the largest time scale (<= 1) of :func:`excitation` within the acceleration limits.

    The accelerations of :func:`ideal_tracking` grow with the square of the time scale; the
    scale is ``min(1, sqrt(limit / peak))`` over the limits given (None: no limit).
    """
    for name, v in (('max_linear_accel', max_linear_accel),
                    ('max_angular_accel', max_angular_accel)):
        if v is not None and not (math.isfinite(v) and v > 0.0):
            raise ConfigError(f'{name} must be a positive number (or none), got {v}')
    if a not in _EXCITATION_PEAKS:
        rows = ideal_tracking(excitation(), 4.0 * EXCITATION_DURATION, a)
        _EXCITATION_PEAKS[a] = (float(np.abs(rows[:, 3]).max()),
                                float(np.abs(rows[:, 4]).max()))
    scale = 1.0
    for limit, peak in zip((max_linear_accel, max_angular_accel), _EXCITATION_PEAKS[a]):
        if limit is not None and peak > 0.0:
            scale = min(scale, math.sqrt(limit / peak))
    return scale


class SampledTrajectory(Trajectory):
    """
    A trajectory given at sample times: positions interpolated linearly, velocities too.

    Before the first sample it holds the first position, after the last it holds the last
    position with zero velocity. Velocities are derived by central differences when not given;
    accelerations always are.
    """

    def __init__(self, t: np.ndarray, x: np.ndarray, y: np.ndarray,
                 vx: np.ndarray | None = None, vy: np.ndarray | None = None,
                 time_scale: float = 1.0, source: str = 'samples') -> None:
        """Build from arrays of equal length with strictly increasing, finite times."""
        self.time_scale = _check_scale(time_scale)
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise TrajectoryFileError(f'{source}: a trajectory needs at least two samples')
        arrays = [np.asarray(a, dtype=float) for a in (x, y)]
        if vx is not None or vy is not None:
            if vx is None or vy is None:
                raise TrajectoryFileError(f'{source}: give both vx and vy, or neither')
            arrays += [np.asarray(vx, dtype=float), np.asarray(vy, dtype=float)]
        if any(a.shape != t.shape for a in arrays):
            raise TrajectoryFileError(f'{source}: columns have different lengths')
        if not all(np.all(np.isfinite(a)) for a in [t, *arrays]):
            raise TrajectoryFileError(f'{source}: every value must be a finite number')
        if np.any(np.diff(t) <= 0.0):
            bad = int(np.argmax(np.diff(t) <= 0.0)) + 1
            raise TrajectoryFileError(
                f'{source}: times must increase strictly (sample {bad + 1}: '
                f't = {t[bad]} after {t[bad - 1]})')
        self.t = t
        self.x, self.y = arrays[0], arrays[1]
        if len(arrays) == 4:
            self.vx, self.vy = arrays[2], arrays[3]
        else:
            self.vx = np.gradient(self.x, t)
            self.vy = np.gradient(self.y, t)
        self.ax = np.gradient(self.vx, t)
        self.ay = np.gradient(self.vy, t)
        self.source = source

    @property
    def duration(self) -> float:
        """Length of the trajectory in (scaled) seconds."""
        return float(self.t[-1] - self.t[0]) / self.time_scale

    def sample(self, t: float) -> Sample:
        """Interpolated sample at (scaled) time ``t``."""
        k = self.time_scale
        tau = t * k
        ts = self.t
        if tau < ts[0]:
            return Sample(float(self.x[0]), float(self.y[0]), 0.0, 0.0, 0.0, 0.0)
        if tau > ts[-1]:
            return Sample(float(self.x[-1]), float(self.y[-1]), 0.0, 0.0, 0.0, 0.0)
        i = min(int(np.searchsorted(ts, tau, side='right')) - 1, len(ts) - 2)
        r = (tau - ts[i]) / (ts[i + 1] - ts[i])

        def lerp(a: np.ndarray) -> float:
            return float(a[i] + r * (a[i + 1] - a[i]))

        return Sample(lerp(self.x), lerp(self.y), k * lerp(self.vx), k * lerp(self.vy),
                      k * k * lerp(self.ax), k * k * lerp(self.ay))


def load_csv(path: str | Path, time_scale: float = 1.0) -> SampledTrajectory:
    """
    Load a CSV trajectory with header ``t,x,y`` and optional ``vx,vy`` columns.

    Raises :class:`TrajectoryFileError` naming the file (and line) when it is missing, has no
    such header, holds a non-number, or its times do not increase.
    """
    path = Path(path)
    try:
        with path.open(newline='') as fh:
            rows = list(csv.reader(fh))
    except FileNotFoundError:
        raise TrajectoryFileError(f'{path}: no such trajectory file') from None
    except (OSError, UnicodeDecodeError) as exc:
        raise TrajectoryFileError(f'{path}: cannot read trajectory file ({exc})') from None
    rows = [r for r in rows if r and any(c.strip() for c in r) and not r[0].startswith('#')]
    if not rows:
        raise TrajectoryFileError(f'{path}: empty trajectory file (need a header t,x,y)')
    header = [c.strip().lower() for c in rows[0]]
    for col in ('t', 'x', 'y'):
        if col not in header:
            raise TrajectoryFileError(
                f'{path}: header must name columns t,x,y (optional vx,vy), got {",".join(header)}')
    has_v = 'vx' in header or 'vy' in header
    if has_v and not ('vx' in header and 'vy' in header):
        raise TrajectoryFileError(f'{path}: give both vx and vy columns, or neither')
    cols = ['t', 'x', 'y'] + (['vx', 'vy'] if has_v else [])
    index = [header.index(c) for c in cols]
    data = []
    for lineno, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise TrajectoryFileError(
                f'{path}: line {lineno} has {len(row)} fields, the header has {len(header)}')
        try:
            values = [float(row[i]) for i in index]
        except ValueError:
            raise TrajectoryFileError(
                f'{path}: line {lineno} holds a value that is not a number: {",".join(row)}'
            ) from None
        if not all(math.isfinite(v) for v in values):
            raise TrajectoryFileError(f'{path}: line {lineno} holds a non-finite value')
        data.append(values)
    if len(data) < 2:
        raise TrajectoryFileError(f'{path}: a trajectory needs at least two rows of samples')
    arr = np.array(data)
    return SampledTrajectory(arr[:, 0], arr[:, 1], arr[:, 2],
                             arr[:, 3] if has_v else None, arr[:, 4] if has_v else None,
                             time_scale=time_scale, source=str(path))


#: named trajectories for the command line and the reference_publisher parameter
TRAJECTORIES = {'figure8': figure8, 'ellipse': ellipse, 'circle': circle,
                'excitation': excitation}


def make_trajectory(name: str, time_scale: float = 1.0,
                    trajectory_file: str | Path | None = None) -> Trajectory:
    """Return the trajectory ``name``: figure8, ellipse, circle, excitation or file (a CSV)."""
    if name == 'file':
        if not trajectory_file:
            raise ConfigError('trajectory "file" needs a trajectory_file (CSV with t,x,y)')
        return load_csv(trajectory_file, time_scale)
    if name not in TRAJECTORIES:
        raise ConfigError(
            f'unknown trajectory {name!r}; choose one of {", ".join([*TRAJECTORIES, "file"])}')
    return TRAJECTORIES[name](time_scale)
