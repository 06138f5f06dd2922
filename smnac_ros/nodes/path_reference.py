"""
path_reference: a planner's path (``plan``, nav_msgs/Path) as the reference of point h.

A thin adapter around :class:`smnac_ros.core.path_profile.PathFollower` (arc length,
curvature, the speed profile; the maths is in that module's docstring) and
:class:`smnac_ros.core.horizon.HorizonGrid` (the point times). It publishes on
``reference_trajectory`` what ``reference_publisher`` publishes (trajectory_msgs/
MultiDOFJointTrajectory: a horizon of ``horizon`` s, points every ``horizon_step`` s with
positions, velocities and accelerations of point h, joint ``h``, frame ``frame_id``) at
``rate`` on the node's clock, so ``kinematic_controller`` takes it unchanged.

- The path is for ``base_link``; the reference is for point h: the path extended by ``a``
  beyond its last pose, so that the axle stops on the last pose. A new path starts at the
  current reference point with the current speed (no jump), or at point h's measured position
  (``odom``, ``a`` ahead of the axle) with its speed along the path when there is no
  reference yet or point h is more than ``restart_distance`` from it. The part of a path
  behind its start's projection is dropped.
- Speed within ``max_speed``, ``max_acceleration`` (speeding up and braking),
  ``max_lateral_acceleration`` and ``max_angular_speed`` (``v^2 |kappa|``, ``v |kappa|``): it
  slows for corners and comes to rest at the end, then holds the end. A change of a limit at
  runtime replans the current path from the current reference point and speed.
- Rejected (counted on ``/diagnostics`` as ``rejected_paths``, logged once per burst with
  the reason, the current reference kept): an empty path, a non-finite or implausible
  (``plausible_position``) pose, a path (or pose) whose ``frame_id`` is neither empty nor
  ``frame_id``: no transform is done (run the planner in ``frame_id``, or transform first).
  Odometry that is non-finite, implausible or in another frame is rejected likewise
  (``rejected_odometry``).
- A path that comes before any odometry waits for the first one. Odometry older than
  ``odom_timeout`` (``stale_odometry``): the reference brakes to rest along itself at
  ``max_acceleration``; a path received meanwhile waits; fresh odometry resumes the path
  (from the reference if point h is near it, else from point h).
- Nothing is published before a first path; a non-finite sample is never published
  (``non_finite_samples``). A clock that goes back (a restarted sim time) starts the path
  again from point h at the next odometry (``clock_jumps_back``).

Run::

    path_reference --ros-args --params-file config/path_reference.yaml -r plan:=/plan
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

from nav_msgs.msg import Odometry, Path
import numpy as np
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from smnac_ros.core.errors import ConfigError, SampleError, SmnacError
from smnac_ros.core.horizon import HorizonGrid
from smnac_ros.core.inputs import Watchdog, WATCHDOG_LATE_NS, WATCHDOG_RATE
from smnac_ros.core.messages import odometry_to_state
from smnac_ros.core.model import point_h
from smnac_ros.core.path_profile import check_path, PathFollower, ProfileLimits
from smnac_ros.core.plausibility import Limits, RejectionLog, VelocityGuard
from smnac_ros.core.stamps import NS
from smnac_ros.nodes.convert import samples_to_trajectory
from smnac_ros.nodes.diagnostics import Diagnostics, steady_clock
from smnac_ros.nodes.params import (
    declare_params,
    Param,
    plausibility_limits,
    PLAUSIBILITY_PARAMS,
    validate_updates,
)
from smnac_ros.nodes.qos import CONTROL_QOS, DATA_QOS
from smnac_ros.nodes.runner import run_node
from trajectory_msgs.msg import MultiDOFJointTrajectory

__all__ = ['PathReference', 'main', 'PARAMETERS', 'PATH_QOS', 'profile_limits']

#: wall seconds after which the reference is repeated while the node clock stands still
STANDSTILL_REPEAT = 0.25
#: the planner's path: reliable, the newest only (Nav2's planner_server publishes ``plan``
#: reliable, volatile, depth 1; a transient-local publisher matches it too)
PATH_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)

_LIMITS = ('max_speed', 'max_acceleration', 'max_lateral_acceleration', 'max_angular_speed',
           'resolution')

PARAMETERS = [
    Param('a', 0.2, "distance of point h ahead of the axle (m), the kinematic controller's: "
          'the path (for base_link) is extended by it beyond its last pose; 0: the path is '
          "point h's", (0.0, 2.0)),
    Param('max_speed', 0.3, 'largest reference speed of point h (m/s)', (0.01, 5.0),
          constraints='<= plausible_speed[0]'),
    Param('max_acceleration', 0.3, 'largest tangential acceleration and braking (m/s^2)',
          (0.01, 10.0), constraints='<= plausible_acceleration[0]'),
    Param('max_lateral_acceleration', 0.3, 'largest v^2 |curvature| (m/s^2): the speed in '
          'corners', (0.01, 10.0), constraints='<= plausible_acceleration[0]'),
    Param('max_angular_speed', 1.0, 'largest v |curvature| (rad/s): the turn rate the path '
          'asks for', (0.01, 20.0)),
    Param('resolution', 0.05, 'the path is split into pieces no longer than this (m); a '
          'sharp corner is turned over one piece', (0.001, 1.0)),
    Param('join_distance', 0.3, 'a new path is joined this far (m) along from the projection '
          'of its start point', (0.0, 5.0)),
    Param('restart_distance', 0.5, 'a new path starts from point h, not from the current '
          'reference, when point h is farther than this from it (m)', (0.01, 100.0)),
    Param('odom_timeout', 0.5, 'no odometry for this long (s): the reference brakes to rest',
          (0.01, 60.0)),
    Param('rate', 20.0, 'publication rate on the node clock (Hz)', (0.1, 1000.0), True),
    Param('horizon', 1.0, 'how far ahead each message reaches (s); 0: one streaming '
          'set-point per message', (0.0, 60.0), True),
    Param('horizon_step', 0.05, 'spacing of the horizon points (s)', (0.001, 10.0), True),
    Param('frame_id', 'odom', 'frame of the odometry, of the paths accepted and of the '
          'reference published (no transform is done)', read_only=True),
    *PLAUSIBILITY_PARAMS,
]


def profile_limits(values: dict[str, Any]) -> tuple[ProfileLimits, Limits]:
    """
    Return the profile's limits and the plausibility limits of the parameter ``values``.

    Raises
    ------
    ConfigError
        a limit that is not positive, or a speed or acceleration the kinematic controller's
        plausibility bounds would reject (the reason named).

    """
    limits = ProfileLimits(**{k: float(values[k]) for k in _LIMITS})
    plaus = plausibility_limits(values)
    if limits.max_speed > plaus.speed[0]:
        raise ConfigError(f'max_speed {limits.max_speed} is above plausible_speed[0] '
                          f'{plaus.speed[0]}: such a reference would be rejected')
    for name in ('max_acceleration', 'max_lateral_acceleration'):
        if getattr(limits, name) > plaus.acceleration[0]:
            raise ConfigError(f'{name} {getattr(limits, name)} is above '
                              f'plausible_acceleration[0] {plaus.acceleration[0]}: such a '
                              'reference would be rejected')
    return limits, plaus


class PathReference(Node):
    """``plan`` + ``odom`` -> ``reference_trajectory``: the time-parameterised path of h."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare and validate the parameters; ConfigError if one is invalid."""
        super().__init__('path_reference', **kwargs)
        p = declare_params(self, PARAMETERS)
        limits, self._limits = profile_limits(p)
        self._a = p['a']
        self._follower = PathFollower(limits, p['a'], p['join_distance'], p['restart_distance'])
        self._grid = HorizonGrid(p['horizon'], p['horizon_step'])
        self._frame = p['frame_id']
        self._guard = VelocityGuard(self._limits, 'odometry',
                                    ('twist.twist.linear.x', 'twist.twist.angular.z'),
                                    p['odom_timeout'])
        self._watch = Watchdog({'odometry': int(p['odom_timeout'] * NS)}, armed_by='odometry',
                               late_ns=WATCHDOG_LATE_NS)
        self._path_log = RejectionLog('plan')
        self._odom_log = RejectionLog('odometry')
        self._h: tuple[float, float] | None = None
        self._h_velocity = (0.0, 0.0)
        self._pending: np.ndarray | None = None
        self._stale = False
        self._paths = 0
        self._published = 0
        self._pub = self.create_publisher(MultiDOFJointTrajectory, 'reference_trajectory',
                                          DATA_QOS)
        self.create_subscription(Path, 'plan', self._on_path, PATH_QOS)
        self.create_subscription(Odometry, 'odom', self._on_odom, CONTROL_QOS)
        self._diag = Diagnostics(self, self._report)
        validate_updates(self, [q.name for q in PARAMETERS], self._check_update,
                         self._apply_update)
        self.create_timer(1.0 / p['rate'], self.publish)
        self.create_timer(1.0 / WATCHDOG_RATE, self._watchdog)
        self._last_wall = 0.0
        self.create_timer(STANDSTILL_REPEAT, self._on_standstill, clock=steady_clock())
        self.get_logger().info(f'waiting for a path on {self.resolve_topic_name("plan")} in '
                               f'frame {self._frame!r}')

    # -- parameters ----------------------------------------------------------------------------

    def _check_update(self, values: dict[str, Any], changed: set[str]) -> None:
        profile_limits(values)

    def _apply_update(self, values: dict[str, Any], changed: set[str]) -> None:
        limits, self._limits = profile_limits(values)
        f = self._follower
        f.limits, f.extension = limits, float(values['a'])
        f.join_distance, f.restart_distance = values['join_distance'], values['restart_distance']
        self._a = values['a']
        self._guard.limits = self._limits
        self._guard.reset_gap = float(values['odom_timeout'])
        self._watch.timeouts_ns['odometry'] = int(values['odom_timeout'] * NS)
        if f.current is not None and not self._stale:
            # new limits: the same path from the current reference (continuous, whatever
            # point h does; a new path from the planner decides where point h is)
            self._replan(f.replan)
        self.get_logger().info(f'updated {", ".join(sorted(changed))}')

    # -- inputs --------------------------------------------------------------------------------

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _t(self, now_ns: int) -> float:
        """Return the trajectory time (s) of ``now_ns``: from the grid's time zero."""
        if self._grid.t0_ns is None:
            self._grid.t0_ns = now_ns
        return (now_ns - self._grid.t0_ns) / NS

    def _check_frame(self, what: str, frame: str) -> None:
        if frame and frame != self._frame:
            raise SampleError(f'{what} rejected: frame {frame!r} is not the odometry frame '
                              f'{self._frame!r} (no transform is done: plan in '
                              f'{self._frame!r} or transform the path first)')

    def _path_points(self, msg: Path) -> np.ndarray:
        """Return the path's (x, y) points; SampleError for a message that cannot be used."""
        self._check_frame('path', msg.header.frame_id)
        for i, pose in enumerate(msg.poses):
            self._check_frame(f'path (poses[{i}])', pose.header.frame_id)
            q, z = pose.pose.orientation, pose.pose.position.z
            if not all(math.isfinite(v) for v in (z, q.x, q.y, q.z, q.w)):
                raise SampleError(f'path rejected: poses[{i}] has a non-finite z or '
                                  'orientation')
        xy = [(pose.pose.position.x, pose.pose.position.y) for pose in msg.poses]
        return check_path(xy, self._limits.position)

    def _on_path(self, msg: Path) -> None:
        try:
            xy = self._path_points(msg)
        except SmnacError as exc:
            self._diag.reject('rejected_paths', self._path_log, exc)
            return
        self._diag.accepted(self._path_log)
        self._paths += 1
        f = self._follower
        if self._stale or (self._h is None and f.current is None):
            self._pending = xy
            self.get_logger().info('path received: waiting for fresh odometry to start it',
                                   throttle_duration_sec=5.0)
            return
        self._pending = None
        self._replan(lambda t: f.follow(xy, t, self._h, self._h_velocity))

    def _replan(self, start: Any) -> None:
        """Run ``start(t)`` (a follow, replan or stop at the current time); count failures."""
        try:
            profile = start(self._t(self._now_ns()))
        except (SmnacError, ArithmeticError, ValueError) as exc:
            n = self._diag.count('planning_errors')
            self.get_logger().error(f'could not plan the path ({exc}); the reference is kept '
                                    f'({n} so far)', throttle_duration_sec=5.0)
            return
        if profile is not None and profile.over_limit:
            self._diag.count('over_limit_starts')
            self.get_logger().warning(
                'the reference starts faster than the limits allow before a corner or the '
                f'end: braking at {profile.braking:.3g} m/s^2 from '
                f'{profile.v[0]:.3g} m/s', throttle_duration_sec=5.0)

    def _on_odom(self, msg: Odometry) -> None:
        now = self._now_ns()
        try:
            self._check_frame('odometry', msg.header.frame_id)
            t_ns, s = odometry_to_state(msg, self._limits, self._guard)
        except SmnacError as exc:
            self._diag.reject('rejected_odometry', self._odom_log, exc)
            return
        self._guard.accept(t_ns / NS, (s.u, s.omega))
        self._diag.accepted(self._odom_log)
        self._watch.received('odometry', now)
        c, sn = math.cos(s.psi), math.sin(s.psi)
        self._h = point_h(s.x, s.y, s.psi, self._a)
        self._h_velocity = (s.u * c - self._a * s.omega * sn, s.u * sn + self._a * s.omega * c)
        f = self._follower
        if self._pending is not None:
            xy, self._pending, self._stale = self._pending, None, False
            self._replan(lambda t: f.follow(xy, t, self._h, self._h_velocity))
        elif self._stale:
            self._stale = False
            self.get_logger().info('odometry fresh again: resuming the path')
            self._replan(lambda t: f.replan(t, self._h, self._h_velocity))

    def _watchdog(self) -> None:
        stop = self._watch.check(self._now_ns())
        if stop is None or not stop.new:
            return
        n = self._diag.count('stale_odometry')
        self._stale = True
        self.get_logger().warning(f'odometry stale: the reference brakes to rest ({n} so far)')
        self._replan(self._follower.stop)

    # -- output --------------------------------------------------------------------------------

    def _on_standstill(self) -> None:
        if time.monotonic() - self._last_wall >= STANDSTILL_REPEAT:
            self.publish()

    def publish(self) -> None:
        """Publish the reference around the current time of the node's clock (after a path)."""
        self._last_wall = time.monotonic()
        if self._follower.current is None:
            return
        points = self._grid.points(self._now_ns())
        if points.clock_went_back:
            # the profile's times lie ahead of the new clock: start the path again from point h
            self._diag.count('clock_jumps_back')
            self.get_logger().warning('the clock went back: the path starts again from point h',
                                      throttle_duration_sec=5.0)
            f = self._follower
            f.forget()
            self._pending = f.path
            self._grid.t0_ns = None  # time zero again: the next start
            return
        try:
            samples = self._grid.samples(self._follower, points.times_ns)
        except SmnacError:
            samples = None
        if samples is None:
            self._diag.count('non_finite_samples')
            return
        stamp = points.stamp_ns
        self._pub.publish(samples_to_trajectory(stamp, [t - stamp for t in points.times_ns],
                                                samples, self._frame))
        self._published += 1

    def _report(self) -> tuple[int, str, dict[str, Any]]:
        f = self._follower
        extra: dict[str, Any] = {'published': self._published, 'paths': self._paths}
        if f.current is None:
            return Diagnostics.OK, 'waiting for a path and odometry', extra
        t = self._grid.elapsed()
        t = t if t is not None else f.current.t0
        extra['reference_speed_m_s'] = f.current.speed(t)
        extra['time_to_end_s'] = max(f.current.end_time - t, 0.0)
        if self._stale:
            return Diagnostics.WARN, 'odometry stale: the reference brakes to rest', extra
        if t >= f.current.end_time:
            return Diagnostics.OK, 'holding the end of the path', extra
        return Diagnostics.OK, 'following the path', extra


def main(args: list[str] | None = None) -> int:
    """Run path_reference until Ctrl-C; return 2 on an invalid parameter."""
    return run_node('path_reference', PathReference, args)


if __name__ == '__main__':
    sys.exit(main())
