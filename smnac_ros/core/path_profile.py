"""
A planner's path (a polyline of robot poses) as a time-parameterised reference of point h.

What ``path_reference`` computes, without ROS. The steps, in order:

1. **Which point.** A planner plans for the robot: the path is for ``base_link`` (the middle
   of the axle). The kinematic controller steers point h, ``a`` ahead of the axle, and a
   unicycle whose axle runs along a path with its heading along the tangent has point h on
   the same path ``a`` further on. So the reference of point h is the path itself, extended
   by a straight piece of length ``a`` beyond the last pose along the last segment
   (:func:`reference_path`): when point h stops at the end of the extension, the axle stands
   at the last pose. The orientations of the poses are not used (many planners leave them
   identity); a single-pose path is extended along the direction from the start to it.
2. **Where it starts** (:func:`project`). A new path starts exactly where point h is asked to
   be now: the current reference point while one is tracked, else point h's measured
   position ``(x + a cos psi, y + a sin psi)``, never the axle's (the axle's projection would
   put the reference ``a`` behind point h). That start is projected on the extended path (the
   nearest point; of several within :data:`PROJECTION_SLACK` of the nearest, the first along
   the path); the reference runs straight from the start to the path point
   ``join_distance`` further along (a chord, so a start a little off the path turns in
   gently) and follows the path from there. So a path whose first poses lie behind the robot
   never sends the reference back: what lies before the projection is dropped. A path wholly
   behind (its nearest point is the end of the extension) brings point h back to that end.
3. **Arc length and curvature.** The polyline is subdivided (:func:`densify`) so that no
   piece is longer than ``resolution`` (the vertices kept); ``s_i`` is the cumulative length
   ``s_{i+1} = s_i + |p_{i+1} - p_i|`` (:func:`arc_length`). The discrete curvature at an
   inner vertex is the turn angle over the mean length of its two pieces,
   ``kappa_i = atan2(d1 x d2, d1 . d2) / ((|d1| + |d2|) / 2)`` (:func:`curvature`): exact
   (1/R) on a densely sampled circle, and ``theta / resolution`` at a sharp corner of
   ``theta``: the turn happens over one piece, so the speed there is the one that turns the
   velocity by ``theta`` with the lateral acceleration ``v^2 kappa``.
4. **The speed profile** (:func:`velocity_profile`). The speed cap at each vertex is
   ``c_i = min(v_max, sqrt(a_lat / |kappa_i|), omega_max / |kappa_i|)`` (:func:`speed_caps`).
   The backward pass from the end at rest, ``w_n = 0``, ``w_i = min(c_i, sqrt(w_{i+1}^2 + 2
   a_max (s_{i+1} - s_i)))``, is the fastest speed from which every later cap can still be
   met braking at ``a_max``; the forward pass from the start speed ``v_0``,
   ``v_{i+1} = min(w_{i+1}, sqrt(v_i^2 + 2 a_max (s_{i+1} - s_i)))``, accelerates at
   ``a_max`` at most. Both are ``v dv/ds <= a_max`` (``d(v^2)/ds = 2 a`` with ``|a| <=
   a_max``), and ``v <= w <= c``. The start speed is the current one and is never changed
   (no jump): when it exceeds ``w_0`` (a lower limit set at runtime, a corner or the end too
   close) the reference brakes at ``a_max`` until it meets ``w`` (``max(w_{i+1},
   sqrt(v_i^2 - 2 a_max ds))``), over a cap for that stretch, and if even that cannot stop
   it by the end, it brakes with the deceleration ``v_0^2 / (2 L)`` that does
   (``over_limit`` is set on the profile in both cases).
5. **Time.** Within a piece the acceleration is constant,
   ``a_i = (v_{i+1}^2 - v_i^2) / (2 ds_i)``, so ``t_{i+1} = t_i + 2 ds_i / (v_i + v_{i+1})``
   and ``s(t) = s_i + v_i tau + a_i tau^2 / 2``. A sample's position is on the polyline, its
   velocity ``v t_hat``, its acceleration ``a_i t_hat + v^2 kappa(s) n_hat`` (tangential plus
   centripetal, ``kappa`` interpolated linearly between vertices, whose integral over a
   corner is its turn angle). After the end: the end point at rest, held.

The start speed is the current velocity's component along the first piece (``max(0, v . t)``):
of the speeds along that direction it is the one closest to the current velocity vector.
:class:`PathFollower` keeps the profiles of successive paths: a new path (or new limits)
starts at the current reference point with the current speed, and the reference before the
switch time stays the old one, so a horizon straddling a replan is continuous.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import NamedTuple, Sequence

import numpy as np

from smnac_ros.core.errors import ConfigError, SampleError
from smnac_ros.core.trajectory import Sample, Trajectory

__all__ = [
    'PROJECTION_SLACK',
    'MAX_POINTS',
    'ProfileLimits',
    'check_path',
    'dedupe',
    'arc_length',
    'densify',
    'curvature',
    'speed_caps',
    'velocity_profile',
    'Projection',
    'project',
    'point_at',
    'reference_path',
    'PathProfile',
    'plan',
    'PathFollower',
]

#: of the path's points within this (m) of the nearest one to the start, the first along the
#: path is the start's projection (a path that passes near the robot twice starts at the
#: first pass)
PROJECTION_SLACK = 0.05
#: at most this many points after subdivision: a longer path is subdivided more coarsely
MAX_POINTS = 100_000
#: points closer than this (m) are one point
_EPS = 1e-9


@dataclass(frozen=True)
class ProfileLimits:
    """
    The limits a profile keeps: speed, acceleration, lateral acceleration, turn rate, spacing.

    ``max_speed`` (m/s), ``max_acceleration`` (m/s^2, speeding up and braking),
    ``max_lateral_acceleration`` (m/s^2, ``v^2 |kappa|``), ``max_angular_speed`` (rad/s,
    ``v |kappa|``), ``resolution`` (m, the longest piece after subdivision).
    """

    max_speed: float = 0.3
    max_acceleration: float = 0.3
    max_lateral_acceleration: float = 0.3
    max_angular_speed: float = 1.0
    resolution: float = 0.05

    def __post_init__(self) -> None:
        """Raise ConfigError when a limit is not a positive finite number."""
        for name in ('max_speed', 'max_acceleration', 'max_lateral_acceleration',
                     'max_angular_speed', 'resolution'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ConfigError(f'{name} must be a positive number, got {value}')


def check_path(xy: Sequence[Sequence[float]], position_bound: float = math.inf) -> np.ndarray:
    """
    Return the path's points as an ``(N, 2)`` array after checking them.

    Raises
    ------
    SampleError
        no point, a non-finite coordinate, or one beyond ``position_bound`` (m); the message
        names the pose.

    """
    p = np.asarray(xy, dtype=float).reshape(-1, 2) if len(xy) else np.zeros((0, 2))
    if p.shape[0] == 0:
        raise SampleError('path rejected: it has no pose')
    bad = ~np.isfinite(p)
    if bad.any():
        i, j = (int(k) for k in np.argwhere(bad)[0])
        raise SampleError(f'path rejected: poses[{i}].pose.position.{"xy"[j]} = {p[i, j]} is '
                          'not finite')
    far = np.abs(p) > position_bound
    if far.any():
        i, j = (int(k) for k in np.argwhere(far)[0])
        raise SampleError(f'path rejected: poses[{i}].pose.position.{"xy"[j]} = '
                          f'{p[i, j]:.6g} m beyond the plausible {position_bound:g} m')
    return p


def dedupe(p: np.ndarray) -> np.ndarray:
    """Return the points ``p`` without a point equal (within 1e-9 m) to the one before it."""
    p = np.asarray(p, dtype=float).reshape(-1, 2)
    if len(p) < 2:
        return p.copy()
    keep = np.concatenate(([True], np.hypot(*np.diff(p, axis=0).T) > _EPS))
    return p[keep]


def arc_length(p: np.ndarray) -> np.ndarray:
    """Return the cumulative length ``s_i`` (m) of the polyline ``p`` at each point, s_0 = 0."""
    p = np.asarray(p, dtype=float).reshape(-1, 2)
    return np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))))


def densify(p: np.ndarray, resolution: float, max_points: int = MAX_POINTS) -> np.ndarray:
    """
    Return the polyline ``p`` with each piece split evenly into pieces <= ``resolution``.

    The vertices are kept (a corner stays a corner), repeated points dropped; a polyline that
    would exceed ``max_points`` is split more coarsely. A polyline of one piece is split in
    two at least, so that a profile from rest to rest has a point where it moves.
    """
    p = dedupe(p)
    if len(p) < 2:
        return p
    lengths = np.hypot(*np.diff(p, axis=0).T)
    res = max(float(resolution), float(lengths.sum()) / max_points)
    counts = np.maximum(np.ceil(lengths / res - 1e-9).astype(int), 1)
    if len(counts) == 1:
        counts[0] = max(counts[0], 2)
    out = [p[:1]]
    for k, n in enumerate(counts):
        f = (np.arange(1, n + 1) / n)[:, None]
        out.append(p[k] + f * (p[k + 1] - p[k]))
    return np.concatenate(out)


def curvature(p: np.ndarray) -> np.ndarray:
    """
    Return the signed discrete curvature at each point of ``p`` (1/m, > 0 turning left).

    ``kappa_i = atan2(d1 x d2, d1 . d2) / ((|d1| + |d2|) / 2)`` with ``d1``, ``d2`` the pieces
    before and after point i; 0 at both ends. ``p`` has no repeated points (:func:`dedupe`).
    """
    p = np.asarray(p, dtype=float).reshape(-1, 2)
    k = np.zeros(len(p))
    if len(p) < 3:
        return k
    d = np.diff(p, axis=0)
    d1, d2 = d[:-1], d[1:]
    turn = np.arctan2(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0],
                      d1[:, 0] * d2[:, 0] + d1[:, 1] * d2[:, 1])
    k[1:-1] = turn / (0.5 * (np.hypot(*d1.T) + np.hypot(*d2.T)))
    return k


def speed_caps(kappa: np.ndarray, limits: ProfileLimits) -> np.ndarray:
    """Return ``min(v_max, sqrt(a_lat / |kappa|), omega_max / |kappa|)`` at each point (m/s)."""
    k = np.abs(np.asarray(kappa, dtype=float))
    cap = np.full(k.shape, float(limits.max_speed))
    bent = k > 0.0
    cap[bent] = np.minimum.reduce([cap[bent], np.sqrt(limits.max_lateral_acceleration / k[bent]),
                                   limits.max_angular_speed / k[bent]])
    return cap


def _passes(s: np.ndarray, cap: np.ndarray, v0: float, accel: float,
            brake: float) -> np.ndarray:
    """Return the forward pass over the backward pass (see :func:`velocity_profile`)."""
    n = len(s)
    ds = np.diff(s)
    w = np.empty(n)
    w[-1] = 0.0
    for i in range(n - 2, -1, -1):
        w[i] = min(cap[i], math.sqrt(w[i + 1] ** 2 + 2.0 * brake * ds[i]))
    v = np.empty(n)
    v[0] = v0
    for i in range(n - 1):
        up = min(w[i + 1], math.sqrt(v[i] ** 2 + 2.0 * accel * ds[i]))
        down = math.sqrt(max(v[i] ** 2 - 2.0 * brake * ds[i], 0.0))
        v[i + 1] = max(up, down)
    return v


def velocity_profile(s: np.ndarray, cap: np.ndarray, v0: float,
                     max_acceleration: float) -> tuple[np.ndarray, float]:
    """
    Return the speeds ``v_i`` at the arc lengths ``s`` from ``v0`` to rest, and the braking used.

    The backward pass from rest at the end under the caps, the forward pass from ``v0``, both
    at ``max_acceleration`` (module docstring, step 4). The braking is ``max_acceleration``
    unless the path is too short to stop from ``v0`` at it: then ``v0^2 / (2 L)``.
    """
    s = np.asarray(s, dtype=float)
    v0 = max(float(v0), 0.0)
    brake = float(max_acceleration)
    length = float(s[-1] - s[0])
    if v0 * v0 > 2.0 * brake * length:
        brake = v0 * v0 / (2.0 * length) * (1.0 + 1e-9)
    v = _passes(s, np.asarray(cap, dtype=float), v0, float(max_acceleration), brake)
    v[-1] = 0.0
    return v, brake


class Projection(NamedTuple):
    """The point of a polyline nearest to a start: piece index, arc length, point, distance."""

    index: int
    s: float
    point: tuple[float, float]
    distance: float


def project(p: np.ndarray, q: Sequence[float], slack: float = PROJECTION_SLACK) -> Projection:
    """
    Return the projection of ``q`` on the polyline ``p`` (the nearest point; the first along it).

    Of the points within ``slack`` (m) of the nearest distance, the first along the polyline.
    """
    p = dedupe(p)
    qx, qy = float(q[0]), float(q[1])
    if len(p) == 1:
        return Projection(0, 0.0, (float(p[0, 0]), float(p[0, 1])),
                          math.hypot(qx - p[0, 0], qy - p[0, 1]))
    a, b = p[:-1], p[1:]
    d = b - a
    ll = np.einsum('ij,ij->i', d, d)
    f = np.clip(((qx - a[:, 0]) * d[:, 0] + (qy - a[:, 1]) * d[:, 1]) / ll, 0.0, 1.0)
    c = a + f[:, None] * d
    dist = np.hypot(c[:, 0] - qx, c[:, 1] - qy)
    i = int(np.flatnonzero(dist <= dist.min() + slack)[0])
    s = arc_length(p)
    return Projection(i, float(s[i] + f[i] * math.sqrt(ll[i])),
                      (float(c[i, 0]), float(c[i, 1])), float(dist[i]))


def point_at(p: np.ndarray, s: float) -> tuple[int, np.ndarray]:
    """Return ``(i, point)``: the point at arc length ``s`` of ``p``, on piece i (clamped)."""
    arc = arc_length(p)
    if len(p) == 1 or s <= 0.0:
        return 0, p[0].copy()
    if s >= arc[-1]:
        return len(p) - 2, p[-1].copy()
    i = int(np.searchsorted(arc, s, side='right')) - 1
    f = (s - arc[i]) / (arc[i + 1] - arc[i])
    return i, p[i] + f * (p[i + 1] - p[i])


def reference_path(p: np.ndarray, extension: float,
                   direction: Sequence[float] | None = None) -> np.ndarray:
    """
    Return the path of point h: the path ``p`` extended by ``extension`` beyond its end.

    Along the last piece, or along ``direction`` for a single point (no extension without
    one). With ``extension`` = ``a``, point h at the end of it puts the axle on the last pose.
    """
    p = dedupe(p)
    if len(p) >= 2:
        d = p[-1] - p[-2]
    elif direction is not None:
        d = np.asarray(direction, dtype=float)
    else:
        return p
    n = math.hypot(d[0], d[1])
    if extension <= 0.0 or n <= _EPS:
        return p
    return np.vstack([p, p[-1] + extension * d / n])


class PathProfile(Trajectory):
    """
    The time-parameterised reference along one polyline: :meth:`sample` gives point h's state.

    Built by :func:`plan`. Arrays over the points: ``xy`` (N, 2), ``s``, ``v``, ``kappa``,
    ``t`` (absolute times, s, ``t[0] = t0``); over the pieces: ``accel`` (the constant
    tangential acceleration) and ``tangent`` (unit). ``braking`` is the deceleration used,
    ``over_limit`` whether a limit had to be exceeded (module docstring, step 4).
    """

    def __init__(self, xy: np.ndarray, v: np.ndarray, t0: float, limits: ProfileLimits,
                 braking: float) -> None:
        """Time the speeds ``v`` at the points ``xy`` from ``t0`` (s)."""
        self.xy = np.asarray(xy, dtype=float)
        self.s = arc_length(self.xy)
        self.kappa = curvature(self.xy)
        self.v = np.asarray(v, dtype=float)
        self.limits = limits
        self.braking = float(braking)
        n = len(self.xy)
        if n >= 2:
            ds = np.diff(self.s)
            d = np.diff(self.xy, axis=0)
            self.tangent = d / ds[:, None]
            self.accel = (self.v[1:] ** 2 - self.v[:-1] ** 2) / (2.0 * ds)
            dt = 2.0 * ds / (self.v[:-1] + self.v[1:])
            self.t = t0 + np.concatenate(([0.0], np.cumsum(dt)))
        else:
            self.tangent = np.zeros((0, 2))
            self.accel = np.zeros(0)
            self.t = np.array([float(t0)])
        caps = speed_caps(self.kappa, limits)
        self.over_limit = bool(braking > limits.max_acceleration * (1.0 + 1e-6)
                               or np.any(self.v > caps * (1.0 + 1e-6) + 1e-12))

    @property
    def t0(self) -> float:
        """Start time (s)."""
        return float(self.t[0])

    @property
    def end_time(self) -> float:
        """Time the reference comes to rest at the end (s)."""
        return float(self.t[-1])

    @property
    def length(self) -> float:
        """Arc length of the reference (m)."""
        return float(self.s[-1])

    def _locate(self, t: float) -> tuple[int, float]:
        i = int(np.searchsorted(self.t, t, side='right')) - 1
        return min(max(i, 0), len(self.accel) - 1), t - float(self.t[max(i, 0)])

    def speed(self, t: float) -> float:
        """Return the reference speed at time ``t`` (m/s)."""
        if len(self.xy) < 2 or t >= self.t[-1]:
            return 0.0
        if t <= self.t[0]:
            return float(self.v[0])
        i, tau = self._locate(t)
        return float(max(self.v[i] + self.accel[i] * tau, 0.0))

    def sample(self, t: float) -> Sample:
        """
        Return point h's desired position, velocity and acceleration at ``t`` (s).

        Before ``t0`` the start point extrapolated with the start velocity; after the end the
        end point at rest.

        Raises
        ------
        SampleError
            ``t`` is not finite.

        """
        if not math.isfinite(t):
            raise SampleError(f'path reference evaluated at a non-finite time {t}')
        if len(self.xy) < 2 or t >= self.t[-1]:
            x, y = self.xy[-1]
            return Sample(float(x), float(y), 0.0, 0.0, 0.0, 0.0)
        if t <= self.t[0]:
            (x, y), v = self.xy[0], float(self.v[0])
            tx, ty = float(self.tangent[0, 0]), float(self.tangent[0, 1])
            dt = t - self.t[0]
            return Sample(float(x + v * tx * dt), float(y + v * ty * dt), v * tx, v * ty,
                          0.0, 0.0)
        i, tau = self._locate(t)
        ds = float(self.s[i + 1] - self.s[i])
        v = max(float(self.v[i] + self.accel[i] * tau), 0.0)
        along = min(max(float(self.v[i]) * tau + 0.5 * float(self.accel[i]) * tau * tau, 0.0), ds)
        tx, ty = float(self.tangent[i, 0]), float(self.tangent[i, 1])
        kappa = float(self.kappa[i] + (self.kappa[i + 1] - self.kappa[i]) * along / ds)
        at, an = float(self.accel[i]), v * v * kappa
        x, y = self.xy[i]
        return Sample(float(x + along * tx), float(y + along * ty), v * tx, v * ty,
                      at * tx - an * ty, at * ty + an * tx)


def plan(path: np.ndarray, start: Sequence[float], start_velocity: Sequence[float], t0: float,
         limits: ProfileLimits, extension: float = 0.0,
         join_distance: float = 0.3) -> PathProfile:
    """
    Return the profile of point h along ``path`` from ``start`` at ``t0`` (s).

    ``path``: the planner's points (checked, :func:`check_path`); ``start``: where point h is
    asked to be now; ``start_velocity``: its velocity now (m/s, odom frame); ``extension``:
    the distance ``a`` of point h ahead of the axle (:func:`reference_path`); the reference
    runs straight from ``start`` to the path ``join_distance`` beyond the start's projection
    (module docstring, step 2).
    """
    q = np.asarray(start, dtype=float)
    p = dedupe(path)
    ref = reference_path(p, extension, p[-1] - q)
    proj = project(ref, q)
    arc = arc_length(ref)
    i, join = point_at(ref, min(proj.s + join_distance, float(arc[-1])))
    tail = ref[i + 1:] if len(ref) > 1 else ref[:0]
    tail = tail[arc[i + 1:] > arc[i] + np.hypot(*(join - ref[i]))] if len(tail) else tail
    xy = densify(np.vstack([q[None, :], join[None, :], tail]), limits.resolution)
    if len(xy) < 2:
        return PathProfile(xy, np.zeros(len(xy)), t0, limits, limits.max_acceleration)
    tangent = (xy[1] - xy[0]) / math.hypot(*(xy[1] - xy[0]))
    v0 = max(0.0, float(np.dot(np.asarray(start_velocity, dtype=float), tangent)))
    s = arc_length(xy)
    v, braking = velocity_profile(s, speed_caps(curvature(xy), limits), v0,
                                  limits.max_acceleration)
    return PathProfile(xy, v, t0, limits, braking)


class PathFollower(Trajectory):
    """
    The reference of point h a sequence of paths gives: profiles joined without a jump.

    :meth:`follow` starts a new path at time ``t``: from the current reference point and
    speed while a reference is active and point h is within ``restart_distance`` of it, else
    from point h itself. Before the switch time the previous profile still answers
    :meth:`sample`, so a horizon that straddles the switch is continuous.
    :meth:`replan` restarts the current path with new limits the same way; :meth:`stop`
    brakes at ``max_acceleration`` along the current reference to rest (a stale odometry).
    """

    def __init__(self, limits: ProfileLimits, extension: float = 0.0,
                 join_distance: float = 0.3, restart_distance: float = 0.5) -> None:
        """Keep the limits, the extension ``a`` (m), the join and restart distances (m)."""
        self.limits = limits
        self.extension = float(extension)
        self.join_distance = float(join_distance)
        self.restart_distance = float(restart_distance)
        self.path: np.ndarray | None = None
        self.current: PathProfile | None = None
        self.previous: PathProfile | None = None
        self.switch_time = -math.inf
        #: whether the last start was from point h rather than from the reference
        self.started_from_robot = False

    def sample(self, t: float) -> Sample:
        """Return the reference at ``t`` (SampleError before a first path)."""
        if self.current is None:
            raise SampleError('no path yet')
        if self.previous is not None and t < self.switch_time:
            return self.previous.sample(t)
        return self.current.sample(t)

    def _start(self, t: float, h: Sequence[float] | None,
               h_velocity: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        if self.current is not None:
            r = self.sample(t)
            here = np.array([r.x, r.y])
            if h is None or math.hypot(h[0] - r.x, h[1] - r.y) <= self.restart_distance:
                self.started_from_robot = False
                return here, np.array([r.vx, r.vy])
        if h is None:
            raise SampleError('no position of point h to start the path from')
        self.started_from_robot = True
        return np.asarray(h, dtype=float), np.asarray(h_velocity, dtype=float)

    def follow(self, path: np.ndarray, t: float, h: Sequence[float] | None,
               h_velocity: Sequence[float] = (0.0, 0.0)) -> PathProfile:
        """Start ``path`` at ``t`` (s); ``h``, ``h_velocity``: point h measured (None: unknown)."""
        start, velocity = self._start(t, h, h_velocity)
        profile = plan(path, start, velocity, t, self.limits, self.extension,
                       self.join_distance)
        self.previous, self.current, self.switch_time = self.current, profile, t
        self.path = np.asarray(path, dtype=float)
        return profile

    def replan(self, t: float, h: Sequence[float] | None = None,
               h_velocity: Sequence[float] = (0.0, 0.0)) -> PathProfile | None:
        """Restart the current path at ``t`` (new limits, a resume); None without a path."""
        if self.path is None:
            return None
        return self.follow(self.path, t, h, h_velocity)

    def forget(self) -> None:
        """Forget the reference (a clock that went back), keep the path: the next start is h."""
        self.current = self.previous = None
        self.switch_time = -math.inf

    def stop(self, t: float) -> PathProfile | None:
        """Brake along the current reference from ``t`` to rest; None without a reference."""
        if self.current is None:
            return None
        r = self.sample(t)
        v = math.hypot(r.vx, r.vy)
        if v <= 0.0:
            return self.current
        cur = self.current
        i = int(np.searchsorted(cur.t, t, side='right')) - 1
        ahead = cur.xy[min(max(i + 1, 1), len(cur.xy) - 1):]
        route = np.vstack([[r.x, r.y], ahead])
        arc = arc_length(route)
        stop_s = min(v * v / (2.0 * self.limits.max_acceleration), float(arc[-1]))
        k, end = point_at(route, stop_s)
        xy = densify(np.vstack([route[:k + 1], end[None, :]]), self.limits.resolution)
        s = arc_length(xy)
        if len(xy) < 2 or s[-1] <= _EPS:
            profile = PathProfile(np.array([[r.x, r.y]]), np.zeros(1), t, self.limits,
                                  self.limits.max_acceleration)
        else:
            speeds, braking = velocity_profile(s, np.full(len(s), np.inf), v,
                                               self.limits.max_acceleration)
            profile = PathProfile(xy, speeds, t, self.limits, braking)
        self.previous, self.current, self.switch_time = self.current, profile, t
        return profile
