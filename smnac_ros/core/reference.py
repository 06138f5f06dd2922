"""
A received reference of point h: one streaming set-point or a time-stamped horizon.

The ``reference_trajectory`` topic carries either a single point (a streaming set-point) or
many time-stamped points (a horizon). The kinematic controller evaluates the reference at the
stamp of each odometry message, so that a slower reference stream adds no lag:

- inside a horizon, position is a cubic Hermite interpolation of the positions and
  velocities of the two neighbouring points (exact at the points themselves), velocity the
  Hermite interpolation of velocities and accelerations when accelerations were given, else
  the derivative of the position interpolant;
- outside the points (a single set-point, or beyond either end of a horizon) the nearest end
  point is extrapolated with its velocity and acceleration:
  ``p(t) = p0 + v0 dt + a0 dt^2 / 2``, ``v(t) = v0 + a0 dt``.

Missing velocities are derived from the positions (finite differences; zero for a single
point), missing accelerations from the velocities (zero for a single point).
A recorded reference is replayed by :class:`ReferenceTrajectory` (``smnac sim
--trajectory-bag``, the reference_publisher's ``trajectory: bag``) with the same
interpolation.
Everything is pure Python and numpy: the ROS message conversion lives in
``smnac_ros.core.messages``.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from smnac_ros.core.errors import ConfigError, SampleError
from smnac_ros.core.trajectory import Sample, Trajectory

__all__ = ['Reference', 'ReferenceTrajectory', 'merge']


class Reference:
    """Points ``(t_i, x_i, y_i, vx_i, vy_i, ax_i, ay_i)`` of the desired path of point h."""

    def __init__(self, times: Sequence[float], positions: Sequence[Sequence[float]],
                 velocities: Sequence[Sequence[float]] | None = None,
                 accelerations: Sequence[Sequence[float]] | None = None) -> None:
        """
        Build from point times (s) and ``(x, y)`` positions, optional velocities, accelerations.

        Raises
        ------
        SampleError
            no point, a non-finite value, times that do not increase strictly, or arrays of
            different lengths.

        """
        t = np.asarray(times, dtype=float).reshape(-1)
        p = np.asarray(positions, dtype=float)
        if t.size == 0:
            raise SampleError('reference rejected: it has no point')
        if p.shape != (t.size, 2):
            raise SampleError(f'reference rejected: {t.size} times but positions of shape '
                              f'{p.shape}')
        arrays = {'times': t, 'positions': p}
        v = a = None
        if velocities is not None:
            v = np.asarray(velocities, dtype=float)
            arrays['velocities'] = v
        if accelerations is not None:
            a = np.asarray(accelerations, dtype=float)
            arrays['accelerations'] = a
        for name, arr in arrays.items():
            if name not in ('times', 'positions') and arr.shape != (t.size, 2):
                raise SampleError(f'reference rejected: {name} of shape {arr.shape} for '
                                  f'{t.size} points')
            if not np.all(np.isfinite(arr)):
                raise SampleError(f'reference rejected: its {name} hold a non-finite value')
        if t.size > 1 and np.any(np.diff(t) <= 0.0):
            raise SampleError('reference rejected: point times must increase strictly')
        self.velocities_given = v is not None
        if v is None:
            v = np.zeros((t.size, 2)) if t.size == 1 else np.gradient(p, t, axis=0)
        self.accelerations_given = a is not None
        if a is None:
            a = np.zeros((t.size, 2)) if t.size == 1 else np.gradient(v, t, axis=0)
        self.t, self.p, self.v, self.a = t, p, v, a

    def __len__(self) -> int:
        """Return the number of points."""
        return int(self.t.size)

    @property
    def start(self) -> float:
        """Time of the first point (s)."""
        return float(self.t[0])

    @property
    def end(self) -> float:
        """Time of the last point (s)."""
        return float(self.t[-1])

    def shifted(self, dt: float) -> Reference:
        """
        Return the same points ``dt`` seconds later (derived velocities kept as they were).

        Raises
        ------
        SampleError
            ``dt`` is not finite, or the shift merged two points (float rounding).

        """
        if not math.isfinite(dt):
            raise SampleError(f'reference shifted by a non-finite time {dt}')
        t = self.t + dt
        if t.size > 1 and np.any(np.diff(t) <= 0.0):
            raise SampleError(f'reference rejected: shifting by {dt} s merged two points')
        out = object.__new__(Reference)
        out.t, out.p, out.v, out.a = t, self.p, self.v, self.a
        out.velocities_given = self.velocities_given
        out.accelerations_given = self.accelerations_given
        return out

    def age(self, t: float) -> float:
        """Return how far ``t`` lies outside the points (0 inside a horizon), in seconds."""
        return max(0.0, t - self.end, self.start - t)

    def _extrapolate(self, i: int, t: float) -> Sample:
        dt = t - float(self.t[i])
        (x, y), (vx, vy), (ax, ay) = self.p[i], self.v[i], self.a[i]
        return Sample(float(x + vx * dt + 0.5 * ax * dt * dt),
                      float(y + vy * dt + 0.5 * ay * dt * dt),
                      float(vx + ax * dt), float(vy + ay * dt), float(ax), float(ay))

    def evaluate(self, t: float) -> Sample:
        """
        Return the desired position, velocity and acceleration of point h at time ``t``.

        Raises
        ------
        SampleError
            ``t`` is not finite.

        """
        if not math.isfinite(t):
            raise SampleError(f'reference evaluated at a non-finite time {t}')
        n = self.t.size
        if n == 1 or t <= self.t[0]:
            return self._extrapolate(0, t)
        if t >= self.t[-1]:
            return self._extrapolate(n - 1, t)
        i = int(np.searchsorted(self.t, t, side='right')) - 1
        t0, t1 = float(self.t[i]), float(self.t[i + 1])
        if t == t0:
            return self._point(i)
        h = t1 - t0
        s = (t - t0) / h
        s2, s3 = s * s, s * s * s
        h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
        d00, d10 = (6 * s2 - 6 * s) / h, 3 * s2 - 4 * s + 1
        d01, d11 = (-6 * s2 + 6 * s) / h, 3 * s2 - 2 * s
        p0, p1, v0, v1, a0, a1 = self.p[i], self.p[i + 1], self.v[i], self.v[i + 1], \
            self.a[i], self.a[i + 1]
        pos = h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1
        if self.accelerations_given:
            vel = h00 * v0 + h10 * h * a0 + h01 * v1 + h11 * h * a1
            acc = d00 * v0 + d10 * a0 + d01 * v1 + d11 * a1
        else:
            vel = d00 * p0 + d10 * v0 + d01 * p1 + d11 * v1
            acc = a0 + s * (a1 - a0)
        return Sample(float(pos[0]), float(pos[1]), float(vel[0]), float(vel[1]),
                      float(acc[0]), float(acc[1]))

    def _point(self, i: int) -> Sample:
        return Sample(float(self.p[i, 0]), float(self.p[i, 1]), float(self.v[i, 0]),
                      float(self.v[i, 1]), float(self.a[i, 0]), float(self.a[i, 1]))


def merge(references: Sequence[Reference]) -> Reference:
    """
    Join references received one after another into one (later points win at equal times).

    Used to evaluate a whole run afterwards (``smnac demo``): the union of overlapping
    horizons, or of a stream of set-points, is the reference that was published.

    Raises
    ------
    SampleError
        ``references`` is empty.

    """
    if not references:
        raise SampleError('no reference was received')
    # points are the same when their times agree to a microsecond (stamps are nanoseconds,
    # a float second of wall-clock time resolves about 0.2 microseconds)
    points: dict[int, tuple[float, np.ndarray, np.ndarray, np.ndarray]] = {}
    with_v = all(r.velocities_given for r in references)
    with_a = with_v and all(r.accelerations_given for r in references)
    for r in references:
        for i in range(len(r)):
            points[round(float(r.t[i]) * 1e6)] = (float(r.t[i]), r.p[i], r.v[i], r.a[i])
    rows = [points[k] for k in sorted(points)]
    return Reference([p[0] for p in rows], [p[1] for p in rows],
                     [p[2] for p in rows] if with_v else None,
                     [p[3] for p in rows] if with_a else None)


class ReferenceTrajectory(Trajectory):
    """
    A recorded :class:`Reference` replayed as a trajectory from its first point on.

    Between its points, :meth:`Reference.evaluate` (the cubic Hermite interpolation the
    kinematic controller uses, so that a replay and the graph read the points alike); before
    the first point it holds the first position, after the last the last position, at rest
    (a replay does not extrapolate a recording). ``time_scale`` k replays k times faster:
    ``p_k(t) = p(k t)``, ``v_k = k v``, ``a_k = k^2 a``.
    """

    def __init__(self, reference: Reference, time_scale: float = 1.0,
                 source: str = 'reference') -> None:
        """
        Replay ``reference`` (its first point at t = 0) ``time_scale`` times faster.

        Raises
        ------
        ConfigError
            ``time_scale`` is not a positive number.
        SampleError
            the reference has fewer than two points.

        """
        if not (math.isfinite(time_scale) and time_scale > 0.0):
            raise ConfigError(f'time_scale must be a positive number, got {time_scale}')
        if len(reference) < 2:
            raise SampleError(f'{source}: a trajectory needs at least two reference points')
        self.reference = reference.shifted(-reference.start)
        self.time_scale = float(time_scale)
        self.source = source

    @property
    def duration(self) -> float:
        """Length of the replay in (scaled) seconds."""
        return self.reference.end / self.time_scale

    def sample(self, t: float) -> Sample:
        """Return the reference at (scaled) time ``t``."""
        k = self.time_scale
        tau = t * k
        ref = self.reference
        if tau < 0.0 or tau > ref.end:
            i = 0 if tau < 0.0 else len(ref) - 1
            return Sample(float(ref.p[i, 0]), float(ref.p[i, 1]), 0.0, 0.0, 0.0, 0.0)
        s = ref.evaluate(tau)
        return Sample(s.x, s.y, k * s.vx, k * s.vy, k * k * s.ax, k * k * s.ay)
