"""
pioneer_sim: a simulated Pioneer 2DX that takes ``cmd_vel`` and publishes ``odom``.

A thin adapter around :class:`smnac_ros.core.simulator.Simulator`, which steps a
:class:`smnac_ros.core.model.PioneerModel` (Eqs. 1-2, RK4 at ``internal_step``) behind a
:class:`smnac_ros.core.drive.Drive` (transport delay and the firmware's command watchdog,
``cmd_timeout``) and makes every decision below; the node reads the clocks and publishes. Two
time modes:

- real time (default): a steady-clock timer at ``odom_rate`` advances the model by the wall
  time elapsed since the last tick and publishes ``odom`` and ``pioneer_sim/ground_truth``,
  stamped with the node's clock (or with the sim's own time from 0 when ``publish_clock``);
- lockstep sim time (``publish_clock: true``, ``lockstep: true``): the sim publishes
  ``/clock`` and the odometry of step k at ``t_k = k control_period``, waits until the
  command for step k has arrived (a TwistStamped whose stamp is ``t_k``, or with plain Twist the
  first command after publishing), then advances one ``control_period``. If no command comes
  within ``lockstep_timeout`` (wall seconds) it advances with the last command and counts it.
  At t = 0 it waits for the first command (republishing step 0), so the graph may start in any
  order. A run goes as fast as the graph answers and is exactly repeatable.

``pioneer_sim/pause`` (std_srvs/SetBool) stops and resumes time (``start_paused``, and
``pause_at`` to pause at a given sim time, e.g. to switch Sw1 exactly there); the latched
``pioneer_sim/paused`` (std_msgs/Bool) says which. While it waits at a step (at t = 0, or
paused) the sim repeats that step's messages every 0.2 s for late subscribers; with plain
Twist commands in lockstep the answers to such repeats cannot be told apart, so use
``cmd_vel_stamped`` there (the graph's controllers stamp their commands with the odometry's).

``pioneer_sim/true_theta`` (std_msgs/Float64MultiArray, reliable, transient-local, depth 1:
latched) holds the time and the six numbers of the robot's dynamics in force from then on
(``t, theta1..theta6`` of Eq. 2; the label of its one layout dimension is
``t,theta1,theta2,theta3,theta4,theta5,theta6``, ``t`` the stamp of the odometry of the step
that brought them, in seconds): it is
published at start and again whenever they change, i.e. when the payload is picked up at
``load_change_time`` (then ``loaded_theta``), right after the step that reaches that time. So a
recorder or a report knows the simulated robot's true ``g = (1/theta1, 1/theta2)`` and ``f(x)``
(Eq. 9) at every time, from ``t`` rather than from a receive time that lags under load.

``profile`` selects the odometry a robot gives: ``ideal`` (50 Hz, exact) or
``pioneer2dx_real`` (10 Hz, mm / 1/4096-turn / mm/s quantisation, 30 ms command delay); the
profile only sets the defaults of ``odom_rate``, ``transport_delay`` and the resolutions, which
may still be given one by one. Only one lockstep sim may publish ``/clock`` in a ROS domain: a
second graph must remap it (``-r /clock:=clock`` on each of its nodes).

``plant`` chooses the robot: ``model`` (default, Eqs. 1-2 with ``theta``), ``wheelbase``
(:class:`smnac_ros.core.wheelbase.WheelBase`: a 9 kg chassis on PI wheel-velocity loops with
torque limits, odometry from the wheel speeds, not Eq. 2) or ``mujoco``
(:class:`smnac_ros.plants.mujoco_base.MujocoBase`: such a base in the MuJoCo physics engine,
with the Pioneer firmware's acceleration limits inside; needs ``pip install mujoco``, without
it the node stops at start with one line saying so). The wheelbase and the MuJoCo base carry
``payload`` kg, from the start or from ``payload_change_time``, and have no theta:
``true_theta`` is then never published. ``max_linear_accel`` / ``max_angular_accel`` (m/s^2,
rad/s^2; 0 = no limit, the default) put the firmware's setpoint ramp (a Pioneer's TransAccel /
RotAccel, about 0.3 and 1.745) between the received command and the model or the wheelbase;
the MuJoCo base ramps in its own firmware at ``mujoco.trans_accel`` / ``mujoco.rot_accel``
(0.3 m/s^2 and 100 deg/s^2 by default; the drive's ramp must then stay 0), and
``mujoco.kp``, ``mujoco.ki``, ``mujoco.torque_limit`` set its wheel loops: the fields of
:class:`~smnac_ros.plants.mujoco_base.MujocoBaseParams` of those names
(:data:`~smnac_ros.core.simulator.MUJOCO_OPTIONS`). Every plant is stepped by
:class:`~smnac_ros.core.simulator.Simulator` as the model is (real time or lockstep); the
wall time that costs is in ``/diagnostics`` (``step_wall_ms_mean``, ``step_wall_ms_max``,
``load`` = wall time / sim time of the plant's steps).

Safety: a non-finite command, or one beyond ``plausible_speed`` (|u|, |omega|; the robot
itself saturates at ``max_linear_speed``, ``max_angular_speed``), is rejected, counted in
``/diagnostics`` and logged once per burst: the robot keeps the last good command until
``cmd_timeout`` stops it, as it would with no command at all.

Run::

    pioneer_sim --ros-args --params-file config/pioneer_sim.yaml -p profile:=pioneer2dx_real
"""

from __future__ import annotations

import sys
import time
from typing import Any

from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from smnac_ros.core.drive import PROFILES, quantize_odometry, Resolution
from smnac_ros.core.errors import ConfigError, SampleError
from smnac_ros.core.messages import twist_to_pair
from smnac_ros.core.model import PIONEER_2DX
from smnac_ros.core.plants import plant_payload, plant_setpoint, plant_theta
from smnac_ros.core.plausibility import Limits, RejectionLog
from smnac_ros.core.simulator import (
    MUJOCO_OPTIONS,
    odometry_variances,
    Offer,
    Resume,
    SIM_PLANTS,
    Simulator,
    STARTUP_REPUBLISH,
    StepCost,
    Wait,
)
from smnac_ros.core.stamps import NS
from smnac_ros.nodes.convert import ns_to_time, state_to_odometry, time_to_ns
from smnac_ros.nodes.diagnostics import Diagnostics, steady_clock
from smnac_ros.nodes.params import (
    declare_params,
    Param,
    PLAUSIBILITY_PARAMS,
    THETA_LIMITS,
    validate_updates,
)
from smnac_ros.nodes.qos import CLOCK_QOS, COMMAND_QOS, DATA_QOS, LATCHED_QOS
from smnac_ros.nodes.runner import run_node
from smnac_ros.plants.mujoco_base import MujocoBaseParams
from std_msgs.msg import Bool, Float64MultiArray, MultiArrayDimension
from std_srvs.srv import SetBool

__all__ = ['PioneerSim', 'main', 'parameter_table', 'THETA_LABEL', 'STARTUP_REPUBLISH']

#: how long a pause waits for its subscribers to acknowledge what was published (a recorder
#: that lags the sim takes the last steps then, before anything is stopped)
ACK_TIMEOUT = Duration(seconds=3.0)
#: label of the one layout dimension of ``pioneer_sim/true_theta``
THETA_LABEL = 't,theta1,theta2,theta3,theta4,theta5,theta6'

#: the parameters a running sim takes (checked by :meth:`Simulator.check_update`)
RUNTIME = ['cmd_timeout', 'transport_delay', 'velocity_noise_std', 'process_noise_std',
           'delta_r', 'delta_x', 'lockstep_timeout', 'pause_at', 'plausible_speed']

_THETA = list(PIONEER_2DX.as_tuple())
_LOADED = list(PIONEER_2DX.loaded(2.0).as_tuple())
_MUJOCO = MujocoBaseParams()

#: the rows ``mujoco.<field>`` of :data:`MUJOCO_OPTIONS`: description and range (read-only,
#: default the field's)
_MUJOCO_ROWS = {
    'kp': ("proportional gain of each wheel's PI velocity loop (N m s/rad)", (0.001, 1000.0)),
    'ki': ("integral gain of each wheel's PI velocity loop (N m/rad; 0: P only)",
           (0.0, 100000.0)),
    'torque_limit': ('motor torque limit per wheel (N m)', (0.001, 100.0)),
    'trans_accel': ('firmware TransAccel: the linear velocity setpoint ramps at most this '
                    'fast (m/s^2)', (0.001, 100.0)),
    'rot_accel': ('firmware RotAccel: the angular velocity setpoint ramps at most this fast '
                  '(rad/s^2; 100 deg/s^2 = 1.745)', (0.001, 1000.0)),
}


def parameter_table(profile: str) -> list[Param]:
    """Return the parameters of pioneer_sim; ``profile`` gives the odometry defaults."""
    pr = PROFILES[profile]
    return [
        Param('plant', 'model', 'the simulated robot: model (Eqs. 1-2 with theta), wheelbase '
              '(chassis on PI wheel loops with torque limits, not Eq. 2; no theta) or mujoco '
              '(the same kind of base in the MuJoCo physics engine, firmware acceleration '
              'limits inside; pip install mujoco)',
              read_only=True, constraints=', '.join(SIM_PLANTS)),
        Param('theta', _THETA, 'true dynamic parameters theta1..theta6 of the robot (Eq. 2)',
              THETA_LIMITS, read_only=True, constraints='six numbers'),
        Param('a', 0.2, 'distance of point h ahead of the axle (m)', (0.01, 2.0), True),
        Param('initial_pose', [0.0, 0.0, 0.0], 'initial x (m), y (m), yaw (rad) of the axle '
              'in odom', ((-1e4, 1e4), (-1e4, 1e4), (-1e3, 1e3)), read_only=True,
              constraints='three numbers'),
        Param('odom_rate', pr['odom_rate'], 'odometry rate in real time (Hz); in lockstep the '
              'odometry comes once per control_period', (10.0, 1000.0), True),
        Param('internal_step', 0.005, 'RK4 integration step of the model (s)', (1e-4, 0.05),
              True),
        Param('max_linear_speed', 0.75, 'the robot saturates u commands here (m/s)',
              (0.01, 10.0), True),
        Param('max_angular_speed', 1.75, 'the robot saturates omega commands here (rad/s)',
              (0.01, 20.0), True),
        Param('cmd_timeout', 0.5, 'no cmd_vel for this long: the robot stops, as a real '
              'Pioneer does (s)', (0.01, 60.0)),
        Param('transport_delay', pr['transport_delay'], 'a command takes effect this long '
              'after it is received (s); in lockstep it must be below control_period',
              (0.0, 1.0)),
        Param('velocity_noise_std', [0.0, 0.0], 'standard deviation of the odometry noise on '
              'u (m/s) and omega (rad/s)', (0.0, 10.0), constraints='two numbers'),
        Param('process_noise_std', [0.0, 0.0], 'standard deviation of a white acceleration '
              'disturbance on u and omega (m/s^2, rad/s^2)', (0.0, 100.0),
              constraints='two numbers'),
        Param('delta_r', [0.0, 0.0], 'slip disturbance added to dh/dt, Eq. 1 (m/s)',
              (-10.0, 10.0), constraints='two numbers'),
        Param('delta_x', [0.0, 0.0], 'disturbance added to du/dt, domega/dt, Eq. 2',
              (-100.0, 100.0), constraints='two numbers'),
        Param('load_change_time', -1.0, 'time (s from the start) when a payload is picked '
              'up and theta becomes loaded_theta; < 0: never', (-1.0, 1e9), True),
        Param('loaded_theta', _LOADED, 'theta1..theta6 after the payload change',
              THETA_LIMITS, read_only=True, constraints='six numbers'),
        Param('max_linear_accel', 0.0, "firmware setpoint ramp: the command's u ramps at most "
              'this fast (m/s^2; 0 = no limit; a Pioneer: 0.3)', (0.0, 100.0), True),
        Param('max_angular_accel', 0.0, "firmware setpoint ramp: the command's omega ramps at "
              'most this fast (rad/s^2; 0 = no limit; a Pioneer: 1.745)', (0.0, 1000.0), True),
        Param('payload', 0.0, 'plant wheelbase or mujoco: payload on the chassis (kg), from '
              'the start or from payload_change_time', (0.0, 1000.0), True),
        Param('payload_change_time', -1.0, 'plant wheelbase or mujoco: time (s from the start) '
              'when the payload is picked up; < 0: carried from the start', (-1.0, 1e9), True),
        *(Param(f'mujoco.{name}', float(getattr(_MUJOCO, name)),
                f'plant mujoco: {_MUJOCO_ROWS[name][0]}', _MUJOCO_ROWS[name][1], True)
          for name in MUJOCO_OPTIONS),
        Param('position_resolution', pr['position_resolution'], 'odometry x, y resolution '
              '(m; 0 = exact)', (0.0, 1.0), True),
        Param('yaw_resolution', pr['yaw_resolution'], 'odometry heading resolution (rad; 0 = '
              'exact)', (0.0, 1.0), True),
        Param('linear_velocity_resolution', pr['linear_velocity_resolution'], 'odometry u '
              'resolution (m/s; 0 = exact)', (0.0, 1.0), True),
        Param('angular_velocity_resolution', pr['angular_velocity_resolution'], 'odometry '
              'omega resolution (rad/s; 0 = exact)', (0.0, 1.0), True),
        Param('publish_clock', False, 'publish /clock with the sim time, from 0 (the other '
              'nodes then run with use_sim_time:=true)', read_only=True),
        Param('lockstep', False, 'advance one control_period per command (needs '
              'publish_clock): as fast as the graph answers, repeatable', read_only=True),
        Param('control_period', 0.1, 'lockstep step (s); a real Pioneer takes a command every '
              '0.1 s', (0.001, 0.1), True),
        Param('lockstep_timeout', 1.0, 'lockstep: advance with the last command when none '
              'comes for this long (wall s)', (0.01, 60.0)),
        Param('start_paused', False, 'start paused (time stands still) until the service '
              'pioneer_sim/pause is called with false', read_only=True),
        Param('pause_at', -1.0, 'pause when the sim time reaches this (s): /clock shows it, '
              'the odometry of that step comes on resume (pioneer_sim/pause false); < 0: '
              'never', (-1.0, 1e9)),
        Param('cmd_vel_stamped', False, 'subscribe cmd_vel as geometry_msgs/TwistStamped '
              'instead of Twist', read_only=True),
        Param('seed', 0, 'seed of the noise generators', (0, 2 ** 31 - 1), True),
        PLAUSIBILITY_PARAMS[0],
        Param('odom_frame', 'odom', 'frame of the odometry pose', read_only=True),
        Param('base_frame', 'base_link', 'child frame of the odometry (the axle centre)',
              read_only=True),
    ]


class PioneerSim(Node):
    """Simulated Pioneer: ``cmd_vel`` in; ``odom``, ``~/ground_truth``, ``~/true_theta`` out."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare and validate the parameters, build the model; ConfigError if invalid."""
        super().__init__('pioneer_sim', **kwargs)
        profile = declare_params(self, [Param(
            'profile', 'ideal', 'odometry profile giving the defaults of odom_rate, '
            'transport_delay and the resolutions: ' + ', '.join(PROFILES), read_only=True)])
        profile = profile['profile']
        if profile not in PROFILES:
            raise ConfigError(f'parameter profile must be one of {", ".join(PROFILES)}, '
                              f'got {profile!r}')
        p = declare_params(self, parameter_table(profile))
        self._sim = Simulator.from_parameters(p, time.monotonic_ns())
        self._limits = Limits(speed=p['plausible_speed'])
        self._cmd_log = RejectionLog('cmd_vel')
        self._res = Resolution(p['position_resolution'], p['yaw_resolution'],
                               p['linear_velocity_resolution'],
                               p['angular_velocity_resolution'])
        self._publish_clock = bool(p['publish_clock'])
        self._frames = (p['odom_frame'], p['base_frame'])
        self._pose_var, self._twist_var = odometry_variances(
            self._res, self._sim.model.disturbance.velocity_noise_std)

        self._odom_pub = self.create_publisher(Odometry, 'odom', DATA_QOS)
        self._truth_pub = self.create_publisher(Odometry, '~/ground_truth', DATA_QOS)
        self._clock_pub = (self.create_publisher(Clock, '/clock', CLOCK_QOS)
                           if self._publish_clock else None)
        if p['cmd_vel_stamped']:
            self.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd_stamped,
                                     COMMAND_QOS)
        else:
            self.create_subscription(Twist, 'cmd_vel', self._on_cmd, COMMAND_QOS)
        self._paused_pub = self.create_publisher(Bool, '~/paused', LATCHED_QOS)
        self._paused_pub.publish(Bool(data=self._sim.paused))
        self._theta_pub = self.create_publisher(Float64MultiArray, '~/true_theta', LATCHED_QOS)
        self._publish_theta(0 if self._publish_clock else self.get_clock().now().nanoseconds)
        self.create_service(SetBool, '~/pause', self._on_pause)
        self._published_wall = 0.0
        self._cached: tuple[Odometry, Odometry] | None = None
        self._commands = 0
        self._cost = StepCost()
        self._diag = Diagnostics(self, self._report)
        validate_updates(self, RUNTIME, self._check_update, self._apply_update)
        if self._sim.lockstep:
            self.create_timer(0.01, self._on_lockstep_timer, clock=steady_clock())
            self._publish_step()
            self.get_logger().info(
                f'lockstep sim time, {p["control_period"]} s a step, profile {profile}, '
                f'plant {p["plant"]}: waiting for the first cmd_vel')
        else:
            self.create_timer(1.0 / p['odom_rate'], self._on_tick, clock=steady_clock())
            self.get_logger().info(f'real time, odometry at {p["odom_rate"]} Hz, profile '
                                   f'{profile}, plant {p["plant"]}')

    # -- parameters ----------------------------------------------------------------------------

    def _check_update(self, values: dict[str, Any], changed: set[str]) -> None:
        self._sim.check_update(values)
        Limits(speed=values['plausible_speed'])

    def _apply_update(self, values: dict[str, Any], changed: set[str]) -> None:
        self._sim.update(values)
        self._limits = Limits(speed=values['plausible_speed'])
        self.get_logger().info(f'updated {", ".join(sorted(changed))}')

    # -- commands ------------------------------------------------------------------------------

    def _on_cmd(self, msg: Twist) -> None:
        self._command(msg, None)

    def _on_cmd_stamped(self, msg: TwistStamped) -> None:
        self._command(msg.twist, time_to_ns(msg.header.stamp))

    def _command(self, twist: Twist, stamp_ns: int | None) -> None:
        try:
            u1, u2 = twist_to_pair(twist, self._limits, 'cmd_vel')
        except SampleError as exc:
            self._diag.reject('rejected_commands', self._cmd_log, exc)
            return
        self._diag.accepted(self._cmd_log)
        self._commands += 1
        offer = self._sim.offer(u1, u2, stamp_ns, time.monotonic_ns())
        if offer is Offer.LATE:
            self._diag.count('late_commands')
        elif offer is Offer.UNMATCHED:
            self._diag.count('unmatched_commands')
        elif offer is Offer.STEP:
            self._step((u1, u2))

    def _on_pause(self, request: SetBool.Request, response: SetBool.Response
                  ) -> SetBool.Response:
        pause = bool(request.data)
        sim = self._sim
        response.success = True
        if pause == sim.paused:
            response.message = f'already {"paused" if pause else "running"}'
            return response
        resume = Resume.NOTHING
        if pause:
            sim.pause()
        else:
            resume = sim.resume(time.monotonic_ns())
        self._announce_paused()
        response.message = (f'paused at t={sim.t_ns / NS:.3f} s' if pause
                            else f'running from t={sim.t_ns / NS:.3f} s')
        if pause:  # answer once every reliable subscriber (a recorder) has what was published
            acked = all(pub.wait_for_all_acked(ACK_TIMEOUT) for pub in self.publishers)
            response.message += ('; every subscriber has every message' if acked else
                                 f'; not every message acknowledged within '
                                 f'{ACK_TIMEOUT.nanoseconds / NS:g} s')
        if resume is Resume.PUBLISH_STEP:
            self._publish_step()
        elif resume is Resume.STEP_HELD:
            self._step(sim.take_held())
        return response

    def _announce_paused(self) -> None:
        paused = self._sim.paused
        self._paused_pub.publish(Bool(data=paused))
        self.get_logger().info(f'{"paused" if paused else "running"} at '
                               f't={self._sim.t_ns / NS:.3f} s')

    # -- stepping ------------------------------------------------------------------------------

    def _step(self, cmd: tuple[float, float] | None) -> None:
        """Lockstep: advance one step with ``cmd`` (None: the last), then publish it."""
        t0, wall = self._sim.t_ns, time.perf_counter_ns()
        paused = self._sim.step(cmd)
        self._cost.add(time.perf_counter_ns() - wall, self._sim.t_ns - t0)
        if paused:
            # pause_at: the clock shows the new time, the odometry of this step comes on resume
            t = self._sim.t_ns
            if self._clock_pub is not None:
                self._clock_pub.publish(Clock(clock=ns_to_time(t)))
            self._publish_theta(t)
            self._announce_paused()
            return
        self._publish_step()

    def _publish_theta(self, stamp_ns: int) -> None:
        """
        Publish ``(t, theta)`` on ``~/true_theta`` when the theta in force differs from the last.

        ``t`` is ``stamp_ns`` in seconds, the stamp of the odometry of the step that brought the
        change (the message has no header; a receive time lags under load).
        """
        first = not self._sim.theta_announced
        theta = self._sim.theta_change()
        if theta is None:
            return
        if not first:
            self.get_logger().info(f'theta in force from t={self._sim.t_ns / NS:.3f} s: '
                                   f'{list(theta)} (payload picked up)')
        dim = MultiArrayDimension(label=THETA_LABEL, size=len(theta) + 1, stride=len(theta) + 1)
        msg = Float64MultiArray(data=[stamp_ns / NS, *theta])
        msg.layout.dim = [dim]
        self._theta_pub.publish(msg)

    def _publish_step(self) -> None:
        stamp = self._sim.await_step()
        self._cached = self._messages(stamp)
        self._send(stamp)
        self._publish_theta(stamp)

    def _send(self, stamp: int) -> None:
        if self._clock_pub is not None:
            self._clock_pub.publish(Clock(clock=ns_to_time(stamp)))
        odom, truth = self._cached
        self._odom_pub.publish(odom)
        self._truth_pub.publish(truth)
        self._published_wall = time.monotonic()

    def _messages(self, stamp: int) -> tuple[Odometry, Odometry]:
        model = self._sim.model
        measured = quantize_odometry(model.measure(), self._res)
        odom = state_to_odometry(measured, stamp, *self._frames, self._pose_var,
                                 self._twist_var)
        truth = state_to_odometry(model.state, stamp, *self._frames)
        return odom, truth

    def _on_lockstep_timer(self) -> None:
        sim = self._sim
        wait = sim.wait(time.monotonic() - self._published_wall)
        if wait is Wait.REPEAT:
            # lost messages, late subscribers such as a recorder; the controllers answer a
            # repeated stamp with the same command
            self._send(sim.awaiting)
            if not sim.started:
                self.get_logger().info('waiting for the first cmd_vel',
                                       throttle_duration_sec=10.0)
        elif wait is Wait.TIMEOUT:
            n = self._diag.count('lockstep_timeouts')
            self.get_logger().warning(
                f'no cmd_vel for step t={sim.t_ns / NS:.3f} s within {sim.lockstep_timeout}'
                f' s: advancing with the last command ({n} so far)', throttle_duration_sec=5.0)
            self._step(None)

    def _on_tick(self) -> None:
        t0, wall = self._sim.t_ns, time.perf_counter_ns()
        tick = self._sim.tick(time.monotonic_ns())
        if self._sim.t_ns > t0:
            self._cost.add(time.perf_counter_ns() - wall, self._sim.t_ns - t0)
        if tick.paused:
            self._announce_paused()
        if tick.overrun:
            self._diag.count('overruns')
        t = self._sim.t_ns
        stamp = t if self._publish_clock else self.get_clock().now().nanoseconds
        self._cached = self._messages(stamp)
        self._send(stamp)
        self._publish_theta(stamp)

    # -- diagnostics ---------------------------------------------------------------------------

    def _report(self) -> tuple[int, str, dict[str, Any]]:
        sim = self._sim
        s = sim.model.state
        theta = plant_theta(sim.model)
        extra: dict[str, Any] = {'sim_time_s': sim.t_ns / NS, 'steps': sim.steps,
                                 'commands': self._commands,
                                 'watchdog_stops': sim.drive.timeouts}
        if theta is not None:
            extra['theta'] = list(theta.as_tuple())
        else:
            extra['payload_kg'] = plant_payload(sim.model)
        extra.update(x=s.x, y=s.y, u=s.u, omega=s.omega)
        setpoint = plant_setpoint(sim.model)
        if sim.drive.accel_limits is not None:
            setpoint = sim.drive.setpoint
        if setpoint is not None:
            extra['setpoint'] = list(setpoint)
        extra.update(self._cost.figures())
        if sim.paused:
            return Diagnostics.OK, f'paused at t={sim.t_ns / NS:.3f} s', extra
        if sim.lockstep and not sim.started:
            return Diagnostics.OK, 'lockstep: waiting for the first cmd_vel', extra
        if sim.drive.stopped and self._commands:
            return (Diagnostics.WARN, 'no cmd_vel within cmd_timeout: the robot is stopped',
                    extra)
        if self._diag.counters.get('rejected_commands'):
            return Diagnostics.WARN, 'non-finite commands were rejected', extra
        return Diagnostics.OK, 'running', extra


def main(args: list[str] | None = None) -> int:
    """Run pioneer_sim until Ctrl-C; return 2 on an invalid parameter."""
    return run_node('pioneer_sim', PioneerSim, args)


if __name__ == '__main__':
    sys.exit(main())
