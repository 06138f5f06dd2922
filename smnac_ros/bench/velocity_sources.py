"""
Velocity sources for ``smnac bench velocity``: what drives a robot when the SMNAC sits under it.

Pure (no rclpy), so that a test over DDS can publish the same references as the offline bench.
Each source publishes ``(u_ref, omega_ref)`` every :attr:`VelocitySource.period` seconds;
:meth:`VelocitySource.reference` answers the reference of a publication at time ``t`` (s from
the source's start) given the newest odometry (:class:`Odometry`; the open-loop sources ignore
it). Every source stays within :data:`SOURCE_LIMITS`, well inside the robot's speed limits.

- :class:`PurePursuit`: a Nav2-like follower, a regulated pure pursuit (Macenski et al. 2023,
  Nav2's RPP controller, simplified): a lookahead point on a closed path (a rounded square or
  a figure eight as points, :func:`rounded_square_path`, :func:`figure_eight_path`) at a
  distance that grows with the speed, the curvature of the arc through it, the desired speed
  reduced on tight curvature, omega = v kappa capped, and a turn in place when the path lies
  behind; 20 Hz.
- :class:`TeleopSteps`: teleop_twist_keyboard-like key presses: piecewise-constant u and
  omega held for seconds, with a direct reversal (forward to backward) and turns in place
  both ways; 10 Hz.
- :class:`SmoothedRamps`: what Nav2's velocity_smoother makes of set-points: each channel
  ramps towards the set-point at most at its acceleration limit; 20 Hz.

:func:`make_source` builds one by name (:data:`SOURCES`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import NamedTuple, Protocol, Sequence

import numpy as np

__all__ = ['Odometry', 'VelocitySource', 'PurePursuit', 'TeleopSteps', 'SmoothedRamps',
           'SOURCES', 'SOURCE_LIMITS', 'TELEOP_KEYS', 'RAMP_SETPOINTS', 'make_source',
           'rounded_square_path', 'figure_eight_path']

Pair = tuple[float, float]

#: every source's references stay within these (m/s, rad/s): a Pioneer's 0.75 m/s and
#: 1.75 rad/s limits leave the dynamic layer room to drive the base harder than the reference
SOURCE_LIMITS = (0.45, 1.3)


class Odometry(NamedTuple):
    """The newest odometry a source reads: pose of the axle (m, m, rad) and velocities."""

    x: float
    y: float
    psi: float
    u: float
    omega: float


class VelocitySource(Protocol):
    """A velocity source: its name, its publishing period, its references."""

    name: str
    period: float

    def reset(self) -> None:
        """Start again from t = 0 (and the path's start)."""

    def reference(self, t: float, odom: Odometry | None) -> Pair:
        """Return ``(u_ref, omega_ref)`` published at ``t`` with the newest ``odom``."""


# --- paths for the follower -------------------------------------------------------------------

def rounded_square_path(side: float = 2.0, radius: float = 0.3,
                        spacing: float = 0.05) -> np.ndarray:
    """
    Return a closed rounded square as points ``(n, 2)``, counter-clockwise from (0, 0) along +x.

    ``side``: length of a side (m) with its corner arcs of ``radius``; ``spacing``: distance
    between points (m). The first point is where the robot starts, heading along the path.
    """
    straight = side - 2.0 * radius
    arc = 0.5 * math.pi * radius
    lap = 4.0 * (straight + arc)
    ds = 1e-3
    s = np.arange(0.0, lap, ds)
    # curvature along the path: 0 on the sides, 1 / radius on the corners
    kappa = np.where((s % (straight + arc)) < straight, 0.0, 1.0 / radius)
    heading = np.concatenate([[0.0], np.cumsum(kappa[:-1] * ds)])
    x = np.concatenate([[0.0], np.cumsum(np.cos(heading[:-1]) * ds)])
    y = np.concatenate([[0.0], np.cumsum(np.sin(heading[:-1]) * ds)])
    keep = np.arange(0, len(s), max(1, int(round(spacing / ds))))
    return np.stack([x[keep], y[keep]], axis=1)


def figure_eight_path(width: float = 3.0, height: float = 1.6,
                      spacing: float = 0.05) -> np.ndarray:
    """Return a closed figure eight (a lemniscate of Gerono) from (0, 0) heading +x/+y."""
    p = np.linspace(0.0, 2.0 * math.pi, 4000, endpoint=False)
    x = 0.5 * width * np.sin(p)
    y = 0.5 * height * np.sin(2.0 * p)
    seg = np.hypot(np.diff(x, append=x[0]), np.diff(y, append=y[0]))
    s = np.concatenate([[0.0], np.cumsum(seg)[:-1]])
    targets = np.arange(0.0, s[-1] + seg[-1], spacing)
    return np.stack([np.interp(targets, s, x), np.interp(targets, s, y)], axis=1)


@dataclass
class PurePursuit:
    """
    A regulated pure pursuit follower on a closed path of points (module doc).

    The lookahead distance is ``lookahead_time`` x the measured speed within
    ``[min_lookahead, max_lookahead]``; the desired speed ``speed`` is scaled by ``r / r_min``
    where the arc's radius r is below ``regulated_radius`` (not below ``min_speed``); omega is
    v kappa within ``max_angular``, v reduced to keep the curvature when omega is capped; a
    lookahead point more than ``rotate_angle`` off the heading turns the robot in place at
    ``rotate_speed``. The robot is expected at the path's first point, heading along it.
    """

    path: np.ndarray = field(default_factory=rounded_square_path)
    name: str = 'follower'
    period: float = 0.05
    speed: float = 0.35
    min_speed: float = 0.1
    lookahead_time: float = 1.2
    min_lookahead: float = 0.3
    max_lookahead: float = 0.6
    regulated_radius: float = 0.9
    max_angular: float = 1.2
    rotate_angle: float = 0.785
    rotate_speed: float = 0.8
    #: how far ahead of the last nearest point the next one is searched (points)
    window: int = 40

    def __post_init__(self) -> None:
        """Take the path as an ``(n, 2)`` float array and start at its first point."""
        self.path = np.asarray(self.path, dtype=float)
        if self.path.ndim != 2 or self.path.shape[1] != 2 or len(self.path) < 4:
            raise ValueError(f'a path needs (n >= 4, 2) points, got shape {self.path.shape}')
        self.reset()

    def reset(self) -> None:
        """Start at the path's first point."""
        self._i = 0

    def _point(self, i: int) -> np.ndarray:
        return self.path[i % len(self.path)]

    def lookahead(self, odom: Odometry) -> tuple[float, float, float]:
        """Return the lookahead point ``(x, y)`` in the robot's frame and its distance L."""
        pos = np.array([odom.x, odom.y])
        idx = np.arange(self._i, self._i + self.window)
        pts = self.path[idx % len(self.path)]
        self._i = int(idx[int(np.argmin(np.hypot(*(pts - pos).T)))])
        dist = min(max(self.lookahead_time * abs(odom.u), self.min_lookahead),
                   self.max_lookahead)
        j = self._i
        prev = self._point(j)
        for j in range(self._i + 1, self._i + len(self.path)):
            cur = self._point(j)
            d_cur = float(np.hypot(*(cur - pos)))
            if d_cur >= dist:
                # interpolate along the segment to the exact lookahead distance
                d_prev = float(np.hypot(*(prev - pos)))
                r = 0.0 if d_cur == d_prev else (dist - d_prev) / (d_cur - d_prev)
                target = prev + min(max(r, 0.0), 1.0) * (cur - prev)
                break
            prev = cur
        else:
            target = prev
        dx, dy = target - pos
        c, s = math.cos(odom.psi), math.sin(odom.psi)
        return c * dx + s * dy, -s * dx + c * dy, dist

    def reference(self, t: float, odom: Odometry | None) -> Pair:
        """Return the follower's ``(u_ref, omega_ref)`` from the newest odometry (stop: none)."""
        if odom is None:
            return 0.0, 0.0
        lx, ly, _ = self.lookahead(odom)
        angle = math.atan2(ly, lx)
        if abs(angle) > self.rotate_angle:
            return 0.0, math.copysign(self.rotate_speed, angle)
        d2 = lx * lx + ly * ly
        kappa = 2.0 * ly / d2 if d2 > 1e-12 else 0.0
        v = self.speed
        if abs(kappa) > 1e-9:
            radius = 1.0 / abs(kappa)
            if radius < self.regulated_radius:
                v = max(self.min_speed, v * radius / self.regulated_radius)
        w = v * kappa
        if abs(w) > self.max_angular:
            w = math.copysign(self.max_angular, w)
            v = abs(w / kappa)
        return v, w


#: teleop key presses: ``(seconds held, u, omega)``; a cycle of 27 s with a direct reversal
#: (forward 0.3 m/s to backward 0.2 m/s), turns in place both ways and a stop
TELEOP_KEYS: tuple[tuple[float, float, float], ...] = (
    (3.0, 0.3, 0.0), (3.0, 0.3, 0.6), (3.0, -0.2, 0.0), (2.0, 0.0, 0.0), (3.0, 0.0, 1.0),
    (3.0, 0.0, -1.0), (3.0, 0.4, 0.0), (3.0, 0.4, -0.5), (4.0, 0.0, 0.0),
)

#: the velocity smoother's set-points: ``(seconds held, u, omega)``, a cycle of 28 s
RAMP_SETPOINTS: tuple[tuple[float, float, float], ...] = (
    (4.0, 0.35, 0.0), (4.0, 0.35, 0.7), (4.0, 0.15, -0.9), (4.0, -0.25, 0.0),
    (4.0, 0.0, 1.2), (4.0, 0.4, 0.3), (4.0, 0.0, 0.0),
)


def _setpoint(steps: Sequence[tuple[float, float, float]], t: float) -> Pair:
    """Return the set-point of a repeating ``(seconds, u, omega)`` sequence at ``t``."""
    cycle = sum(s[0] for s in steps)
    r = t % cycle
    for held, u, w in steps:
        if r < held:
            return u, w
        r -= held
    return steps[-1][1], steps[-1][2]


@dataclass
class TeleopSteps:
    """Key presses: the repeating :data:`TELEOP_KEYS`, published at 10 Hz."""

    keys: tuple[tuple[float, float, float], ...] = TELEOP_KEYS
    name: str = 'teleop'
    period: float = 0.1

    @property
    def cycle(self) -> float:
        """Return the length of one sequence (s)."""
        return sum(k[0] for k in self.keys)

    def reset(self) -> None:
        """Nothing to forget: the keys are a function of time."""

    def reference(self, t: float, odom: Odometry | None = None) -> Pair:
        """Return the key held at ``t``."""
        return _setpoint(self.keys, t)


@dataclass
class SmoothedRamps:
    """
    Nav2's velocity_smoother on repeating set-points (:data:`RAMP_SETPOINTS`), 20 Hz.

    Each publication moves each channel towards its set-point by at most ``accel`` x the
    time since the previous one (open loop, as the smoother's default feedback mode).
    """

    setpoints: tuple[tuple[float, float, float], ...] = RAMP_SETPOINTS
    accel: Pair = (0.5, 1.5)
    name: str = 'ramp'
    period: float = 0.05

    def __post_init__(self) -> None:
        """Start at rest."""
        self.reset()

    @property
    def cycle(self) -> float:
        """Return the length of one set-point sequence (s)."""
        return sum(s[0] for s in self.setpoints)

    def reset(self) -> None:
        """Start at rest at t = 0."""
        self._v: Pair = (0.0, 0.0)
        self._t: float | None = None

    def reference(self, t: float, odom: Odometry | None = None) -> Pair:
        """Return the smoothed reference at ``t`` (publications in time order)."""
        target = _setpoint(self.setpoints, t)
        dt = self.period if self._t is None else max(0.0, t - self._t)
        self._t = t
        out = []
        for v, goal, a in zip(self._v, target, self.accel):
            out.append(v + max(-a * dt, min(a * dt, goal - v)))
        self._v = (out[0], out[1])
        return self._v


#: the sources by name, each with how long its warm-up and its measured part last (s)
SOURCES = ('follower', 'teleop', 'ramp')


def make_source(name: str) -> VelocitySource:
    """Return a fresh source called ``name`` (one of :data:`SOURCES`)."""
    if name == 'follower':
        return PurePursuit()
    if name == 'follower8':
        return PurePursuit(path=figure_eight_path(), name='follower8')
    if name == 'teleop':
        return TeleopSteps()
    if name == 'ramp':
        return SmoothedRamps()
    raise ValueError(f'unknown velocity source {name!r}; choose one of {", ".join(SOURCES)}')
