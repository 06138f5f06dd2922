"""
kinematic_controller: Eq. 4, odometry and the reference of point h to velocity references.

A thin adapter around :class:`smnac_ros.core.kinematic.KinematicController`. It computes on
each ``odom`` message (not on a timer): the reference is evaluated at the odometry's stamp
(a received horizon is interpolated, a single set-point extrapolated with its velocity, see
:mod:`smnac_ros.core.reference`), so a slower reference stream adds no lag, and the
``velocity_reference`` (geometry_msgs/TwistStamped: ``linear.x`` = u_ref, ``angular.z`` =
omega_ref) carries the odometry's stamp. Odometry beyond a received horizon waits up to
``horizon_wait`` for the next one (:class:`smnac_ros.core.inputs.HorizonWait`).

Safety: a malformed, non-finite or implausible message (a pose, speed, velocity change or
reference point beyond the ``plausible_*`` parameters, see
:mod:`smnac_ros.core.plausibility`), or one stamped more than ``max_stamp_lead`` ahead of the
node's clock (sim time under ``use_sim_time``) or ``max_stamp_lag`` behind it, or odometry
stamped before the last accepted one while the clock did not go back
(:class:`smnac_ros.core.plausibility.StampGuard`), is rejected and counted
(``/diagnostics``), logged once per burst with the field and its value, and never used.
Until a first reference has come nothing is published. A reference older than
``reference_timeout`` (by its receipt or by the distance of the odometry stamp from its
points) gives zero velocity references; so does, on a watchdog
(:class:`smnac_ros.core.inputs.Watchdog`), odometry older than ``odom_timeout``.

Run::

    kinematic_controller --ros-args --params-file config/kinematic_controller.yaml
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node

from smnac_ros.core.errors import SampleError
from smnac_ros.core.filters import all_finite
from smnac_ros.core.inputs import (HeldOdometry, HorizonWait, Watchdog, WATCHDOG_LATE_NS,
                                   WATCHDOG_RATE)
from smnac_ros.core.kinematic import KinematicController
from smnac_ros.core.messages import odometry_to_state, trajectory_to_reference
from smnac_ros.core.model import RobotState
from smnac_ros.core.plausibility import RejectionLog, StampGuard, StampTolerance, VelocityGuard
from smnac_ros.core.reference import Reference
from smnac_ros.core.stamps import NS, split_ns
from smnac_ros.nodes.convert import time_to_ns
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

__all__ = ['KinematicControllerNode', 'main', 'PARAMETERS']

PARAMETERS = [
    Param('a', 0.2, "distance of point h ahead of the axle (m); the robot's value",
          (0.01, 2.0)),
    Param('kx', 0.7, 'gain on the x error of point h (1/s), Eq. 4', (0.0, 10.0),
          constraints='> 0; kx T <= 1 at the slowest control period, 0.1 s'),
    Param('ky', 0.7, 'gain on the y error of point h (1/s), Eq. 4', (0.0, 10.0),
          constraints='> 0; ky T <= 1 at the slowest control period, 0.1 s'),
    Param('lx', 0.3, 'saturation of the corrective x velocity (m/s)', (0.0, 10.0),
          constraints='> 0'),
    Param('ly', 0.3, 'saturation of the corrective y velocity (m/s)', (0.0, 10.0),
          constraints='> 0'),
    Param('odom_timeout', 0.5, 'no odometry for this long: publish zero velocity references '
          '(s)', (0.01, 60.0)),
    Param('reference_timeout', 1.0, 'an odometry stamp this far beyond the last point of '
          'the reference (a set-point: its stamp) finds it stale: zero velocity references (s)',
          (0.01, 60.0)),
    Param('horizon_wait', 0.2, 'when an odometry stamp lies beyond the received horizon, wait '
          'this long (wall s) for the next one before extrapolating; 0: never wait',
          (0.0, 5.0)),
    Param('max_stamp_lead', StampTolerance().lead, 'an odometry or reference_trajectory '
          "stamped more than this ahead of the node's clock (s; sim time under use_sim_time) "
          'is rejected', (0.001, 60.0)),
    Param('max_stamp_lag', StampTolerance().lag, 'an odometry or reference_trajectory stamped '
          "more than this behind the node's clock (s) is rejected", (0.001, 3600.0)),
    *PLAUSIBILITY_PARAMS,
]

_GAINS = ('a', 'kx', 'ky', 'lx', 'ly')


class KinematicControllerNode(Node):
    """Eq. 4 on every odometry message: ``odom`` + ``reference_trajectory`` -> velocity refs."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare and validate the parameters; ConfigError if a gain is invalid."""
        super().__init__('kinematic_controller', **kwargs)
        p = declare_params(self, PARAMETERS)
        self._kin = KinematicController(**{k: p[k] for k in _GAINS})
        self._limits = plausibility_limits(p)
        self._guard = VelocityGuard(self._limits, 'odometry',
                                    ('twist.twist.linear.x', 'twist.twist.angular.z'),
                                    p['odom_timeout'])
        self._odom_log = RejectionLog('odometry')
        self._ref_log = RejectionLog('reference_trajectory')
        tolerance = StampTolerance(p['max_stamp_lead'], p['max_stamp_lag'])
        self._odom_stamps = StampGuard(tolerance, 'odometry', monotonic=True)
        # a trajectory's header stamp is its first point, which a horizon may put before the
        # stamp of the set-point received before it: only the clock judges it
        self._ref_stamps = StampGuard(tolerance, 'reference', monotonic=False)
        self._watch = Watchdog({'odometry': int(p['odom_timeout'] * NS)}, armed_by='odometry',
                               late_ns=WATCHDOG_LATE_NS)
        self._ref_timeout = p['reference_timeout']
        self._wait = HorizonWait(p['horizon_wait'])  # odometry held for a horizon
        self._msg = TwistStamped()
        self._pub = self.create_publisher(TwistStamped, 'velocity_reference', DATA_QOS)
        self.create_subscription(Odometry, 'odom', self._on_odom, CONTROL_QOS)
        self.create_subscription(MultiDOFJointTrajectory, 'reference_trajectory',
                                 self._on_reference, CONTROL_QOS)
        self._reference: Reference | None = None
        self._frame = 'base_link'
        self._state = 'waiting for odometry and reference_trajectory'
        self._level = Diagnostics.OK
        self._error = float('nan')
        self._published = 0
        self._diag = Diagnostics(self, self._report)
        validate_updates(self, [q.name for q in PARAMETERS], self._check_update,
                         self._apply_update)
        self.create_timer(1.0 / WATCHDOG_RATE, self._watchdog)
        self.create_timer(0.01, self._on_wait_timer, clock=steady_clock())

    # -- parameters ----------------------------------------------------------------------------

    def _check_update(self, values: dict[str, Any], changed: set[str]) -> None:
        KinematicController(**{k: values[k] for k in _GAINS})
        plausibility_limits(values)
        StampTolerance(values['max_stamp_lead'], values['max_stamp_lag'])

    def _apply_update(self, values: dict[str, Any], changed: set[str]) -> None:
        self._kin = KinematicController(**{k: values[k] for k in _GAINS})
        self._limits = plausibility_limits(values)
        self._guard.limits = self._limits
        self._guard.reset_gap = float(values['odom_timeout'])
        self._watch.timeouts_ns['odometry'] = int(values['odom_timeout'] * NS)
        self._ref_timeout = values['reference_timeout']
        self._wait.wait = values['horizon_wait']
        tolerance = StampTolerance(values['max_stamp_lead'], values['max_stamp_lag'])
        self._odom_stamps.tolerance = self._ref_stamps.tolerance = tolerance
        self.get_logger().info(f'updated {", ".join(sorted(changed))}')

    # -- inputs --------------------------------------------------------------------------------

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_reference(self, msg: MultiDOFJointTrajectory) -> None:
        now = self._now_ns()
        t_ns = time_to_ns(msg.header.stamp)
        try:
            self._ref_stamps.check(t_ns, now)
            reference = trajectory_to_reference(msg, self._limits)
        except SampleError as exc:
            self._diag.reject('rejected_references', self._ref_log, exc)
            return
        self._ref_stamps.accept(t_ns, now)
        self._reference = reference
        self._diag.accepted(self._ref_log)
        self._release(self._wait.reached(self._reference))

    def _on_wait_timer(self) -> None:
        held = self._wait.expired(time.monotonic())
        if held is not None:
            n = self._diag.count('late_horizons')
            self.get_logger().warning(
                f'no horizon reaching t={held.t_ns / NS:.3f} s came within '
                f'{self._wait.wait} s: extrapolating ({n} so far)', throttle_duration_sec=5.0)
        self._release(held)

    def _release(self, held: HeldOdometry | None) -> None:
        if held is not None:
            self._compute(held.t_ns, held.state, held.frame)

    def _on_odom(self, msg: Odometry) -> None:
        now = self._now_ns()
        try:
            self._odom_stamps.check(time_to_ns(msg.header.stamp), now)
            t_ns, s = odometry_to_state(msg, self._limits, self._guard)
        except SampleError as exc:
            self._diag.reject('rejected_odometry', self._odom_log, exc)
            return
        self._odom_stamps.accept(t_ns, now)
        self._guard.accept(t_ns / NS, (s.u, s.omega))
        self._diag.accepted(self._odom_log)
        self._watch.received('odometry', now)
        frame = msg.child_frame_id or 'base_link'
        self._release(self._wait.release())  # a newer odometry: do not wait any longer
        if self._wait.needed(self._reference, t_ns / NS):
            # the horizon does not reach this stamp yet (a lagging reference stream, e.g. in
            # lockstep sim time): wait a moment for the next one rather than extrapolate
            self._wait.hold(time.monotonic(), t_ns, s, frame)
            return
        self._compute(t_ns, s, frame)

    def _compute(self, t_ns: int, s: RobotState, frame: str) -> None:
        """Publish the velocity reference of the odometry ``s`` at ``t_ns``."""
        self._frame = frame
        ref = self._reference
        if ref is None:
            self._state, self._level = 'no reference_trajectory yet', Diagnostics.WARN
            self.get_logger().info('waiting for reference_trajectory',
                                   throttle_duration_sec=10.0)
            return
        t = t_ns / NS
        gap = ref.age(t)
        if gap > self._ref_timeout:
            n = self._diag.count('stale_reference')
            where = (f'its points end {gap:.3g} s before the odometry stamp' if t > ref.end
                     else f'its points start {gap:.3g} s after the odometry stamp')
            self._state, self._level = (f'reference stale ({where}): zero velocity references',
                                        Diagnostics.WARN)
            self.get_logger().warning(f'{self._state} ({n} so far)', throttle_duration_sec=5.0)
            self._publish(t_ns, 0.0, 0.0)
            return
        try:
            r = ref.evaluate(t)
            u, w, ex, ey = self._kin.compute(s.x, s.y, s.psi, r.x, r.y, r.vx, r.vy)
        except SampleError as exc:
            u, w, ex, ey = math.nan, math.nan, math.nan, math.nan
            self.get_logger().warning(f'{exc}: zero velocity references',
                                      throttle_duration_sec=5.0)
        if not all_finite(u, w):
            self._diag.count('non_finite_outputs')
            u, w = 0.0, 0.0
        self._error = math.hypot(ex, ey)
        self._state, self._level = 'tracking', Diagnostics.OK
        self._publish(t_ns, u, w)

    def _publish(self, t_ns: int, u: float, w: float) -> None:
        # one message, refilled: publish copies it out before it returns
        msg = self._msg
        stamp = msg.header.stamp
        stamp.sec, stamp.nanosec = split_ns(t_ns)
        msg.header.frame_id = self._frame
        msg.twist.linear.x = float(u)
        msg.twist.angular.z = float(w)
        self._pub.publish(msg)
        self._published += 1

    def _watchdog(self) -> None:
        now = self._now_ns()
        stop = self._watch.check(now)
        if stop is None:
            return
        if stop.new:
            self._diag.count('stale_odometry')
            self.get_logger().warning('odometry stale: publishing zero velocity references')
        self._state, self._level = ('odometry stale: zero velocity references',
                                    Diagnostics.WARN)
        self._publish(now, 0.0, 0.0)

    def _report(self) -> tuple[int, str, dict[str, Any]]:
        extra = {'published': self._published, 'h_error_m': self._error}
        if self._reference is not None:
            extra['reference_points'] = len(self._reference)
        return self._level, self._state, extra


def main(args: list[str] | None = None) -> int:
    """Run kinematic_controller until Ctrl-C; return 2 on an invalid parameter."""
    return run_node('kinematic_controller', KinematicControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
