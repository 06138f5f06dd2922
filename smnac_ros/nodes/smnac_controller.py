"""
smnac_controller: the SMNAC dynamic controller of Fig. 2 with the Sw1 switch.

A thin adapter around one :class:`smnac_ros.core.switch.Sw1` holding one
:class:`smnac_ros.core.smnac.Smnac` (built by :func:`smnac_ros.core.loop.make_controller`
from :func:`smnac_ros.core.config.smnac_config` of the parameters): the objects the offline
loop (``smnac sim``) uses. It computes on each ``velocity_reference`` with the odometry of its
stamp, the newest not newer than it (it waits for that odometry when the reference comes
first; a reference older than every odometry held is dropped and counted), and publishes
``cmd_vel`` stamped with that stamp; :class:`smnac_ros.core.inputs.ReferenceMatcher` pairs
them and :class:`smnac_ros.core.inputs.Watchdog` judges the inputs' age. Sw1 off:
``cmd_vel`` is the velocity reference clipped to ``max_linear_speed``, ``max_angular_speed``
(counted in ``clipped_commands``). Sw1 on: the SMNAC command. At each switch the command
blends from what the robot last got (within the limits too) over ``switch_blend_time``
(core.switch does the blend and the clipping); a switch requested through the service takes
effect at the next control step, so the first command after it equals the last one.

``velocity_source`` (read-only) says what ``velocity_reference`` is: ``kinematic`` (the
default, above: TwistStamped stamped with its odometry, kinematic_controller's), ``twist``
(geometry_msgs/Twist from any source: Nav2's velocity smoother, teleop, twist_mux) or
``twist_stamped`` (TwistStamped stamped by any clock: its stamp is read for its order only,
an older one than the last accepted is dropped and counted). In ``twist`` and
``twist_stamped`` the node computes on each accepted odometry sample with the newest
reference held (:mod:`smnac_ros.core.held_source`), stamps ``cmd_vel`` and the state with the
odometry's stamp, judges the reference's age by its arrival on the node's clock
(``reference_timeout``) and, on a stale-reference stop, forgets it (the source must speak
again before the robot moves). Sw1 off and no blend running: ``cmd_vel`` is the source's
reference (within the speed limits); else the SMNAC tracks (and the blend runs towards) the
shaped reference of :class:`smnac_ros.core.held_reference.HeldReference`, a first-order model
of time constant ``reference_time_constant`` within ``max_linear_acceleration``,
``max_angular_acceleration`` (when > 0); the state's ``u_ref``, ``omega_ref`` are the
reference Sw1 stepped.

Topics: ``cmd_vel`` (geometry_msgs/Twist, or TwistStamped with ``cmd_vel_stamped``),
``smnac_controller/sw1_state`` (std_msgs/Bool, reliable, transient-local, depth 1: published
at start and on every change), ``smnac_controller/state`` (std_msgs/Float64MultiArray, one
element per name of :data:`STATE_FIELDS`; the names, comma-separated, are the label of its
one layout dimension), ``/diagnostics``.
Services: ``smnac_controller/sw1`` (std_srvs/SetBool), ``smnac_controller/reset`` and
``smnac_controller/save_state`` (std_srvs/Trigger; writes to the parameter ``state_file``).

Parameters: every :class:`~smnac_ros.core.smnac.SmnacConfig` field (``lambda``,
``boundary_layer``, ``eta``, ``gamma``, ...; defaults = SmnacConfig's = config/
smnac_controller.yaml), its description, range and read-only taken from the field's
:class:`~smnac_ros.core.smnac.config.Setting`; ``nominal_theta``, ``switch_blend_time``,
``sw1_initially_on``, ``adapt``, ``state_file``, ``initial_state_file``, ``cmd_vel_stamped``,
``velocity_source``, ``reference_time_constant``, ``identification_verdict`` with
``accept_unusable_model`` (a model ``smnac identify`` marked unusable is refused at start
unless accepted),
``odom_timeout``, ``reference_timeout``, ``state_period``, ``max_stamp_lead``,
``max_stamp_lag``, ``plausible_*``. A gain changed at
runtime is validated by SmnacConfig (a refusal names the reason and changes nothing); an
accepted change rebuilds the SMNAC with the new gains, and
:func:`smnac_ros.core.smnac.reconfigure.reconfigure` decides from the Settings what it keeps:
what it has learned (weights, centres, spreads, g^ clipped into the new bounds, PI gains) and
the least squares' information unless ``nominal_theta``, ``model_prior`` or a speed limit
changed, which make a new regression; its integrators and derivative filter restart.
``neurons`` and ``centres`` (the shape of what is learned) are read-only.

Safety: a non-finite, malformed or implausible message (a speed, velocity change or pose
beyond the ``plausible_*`` parameters, see :mod:`smnac_ros.core.plausibility`), or one
stamped more than ``max_stamp_lead`` ahead of the node's clock or ``max_stamp_lag`` behind
it (odometry also: before the last accepted one while the clock did not go back;
:class:`smnac_ros.core.plausibility.StampGuard`) is rejected, counted and logged once per
burst with the field and its value; a sample the core rejects
(SampleError) is counted and never learned, and leaves the core as it was; stale odometry or
references give a zero command (on the sample, and on a watchdog while no input comes); a
non-finite command is never sent, nor one beyond the speed limits. When the odometry's time
goes back with the node's clock (a sim or a bag started again), the controller restarts its
time base and integrators and keeps what it has learned.
"""

from __future__ import annotations

import math
import sys
from typing import Any

from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node

from smnac_ros.core.config import smnac_config
from smnac_ros.core.errors import ConfigError, SampleError, StateFileError
from smnac_ros.core.filters import all_finite
from smnac_ros.core.held_reference import Shaping, VELOCITY_SOURCES
from smnac_ros.core.held_source import held_source
from smnac_ros.core.identify import verdict_refusal
from smnac_ros.core.inputs import (
    Match,
    ReferenceMatcher,
    Stop,
    VelocityReference,
    Verdict,
    Watchdog,
    WATCHDOG_LATE_NS,
    WATCHDOG_RATE,
)
from smnac_ros.core.loop import make_controller
from smnac_ros.core.messages import odometry_to_state, twist_to_pair
from smnac_ros.core.model import parse_theta, PIONEER_2DX
from smnac_ros.core.plausibility import RejectionLog, StampGuard, StampTolerance, VelocityGuard
from smnac_ros.core.smnac import default_backend, Smnac, SmnacConfig
from smnac_ros.core.smnac.config import Resets, settings
from smnac_ros.core.smnac.laws import BOUND_RETURN
from smnac_ros.core.smnac.reconfigure import reconfigure, what_resets
from smnac_ros.core.stamps import NS, split_ns, to_ns
from smnac_ros.core.switch import Sw1
from smnac_ros.nodes.convert import time_to_ns
from smnac_ros.nodes.diagnostics import Diagnostics
from smnac_ros.nodes.params import (
    declare_params,
    Param,
    plausibility_limits,
    PLAUSIBILITY_PARAMS,
    setting_params,
    THETA_LIMITS,
    validate_updates,
)
from smnac_ros.nodes.qos import CONTROL_QOS, DATA_QOS, LATCHED_QOS
from smnac_ros.nodes.runner import run_node
from std_msgs.msg import Bool, Float64MultiArray, MultiArrayDimension
from std_srvs.srv import SetBool, Trigger

__all__ = ['SmnacControllerNode', 'main', 'parameter_table', 'STATE_FIELDS']

#: names of the elements of ``smnac_controller/state``, in order. ``t``: stamp of the sample
#: (s); ``sw1``, ``blending``, ``saturated``, ``adapted``: 0 or 1; ``u, omega``: measured
#: velocities; ``u_ref, omega_ref``: velocity reference; ``u_cmd, omega_cmd``: command sent;
#: ``e = x - x_ref``; ``S``, ``S_D``, ``f_hat``: NaN while the SMNAC is out of the loop;
#: ``g_hat`` and ``weight_norm``: what the SMNAC has learned; ``eps2_1, eps2_2``: the mean
#: square prediction error of its least squares (what its variable forgetting sees);
#: ``limited``: 1 when the base's acceleration limits held its setpoint back over the last
#: interval (that interval was not learned from); ``backed_off``: 1 once the oscillation
#: or the bound guard has backed the SMNAC off (it learns no more until reset); ``accel_limit1``,
#: ``accel_limit2``: the acceleration limits it learns with, told or estimated (0: none);
#: ``band_corr1``, ``band_corr2``: how the command and the measured velocity move together in
#: a swing's band (near 1: the base follows; below -0.25 as g^ halves: the swing trigger).
STATE_FIELDS = ('t', 'sw1', 'blending', 'u', 'omega', 'u_ref', 'omega_ref', 'u_cmd',
                'omega_cmd', 'e1', 'e2', 'S1', 'S2', 'S_D1', 'S_D2', 'f_hat1', 'f_hat2',
                'g_hat1', 'g_hat2', 'weight_norm', 'saturated', 'adapted', 'eps2_1', 'eps2_2',
                'limited', 'backed_off', 'accel_limit1', 'accel_limit2', 'band_corr1',
                'band_corr2')

#: the SmnacConfig fields: {field name: Setting}, whose parameters (name, description, range,
#: read-only) are made from it (nodes.params.setting_params)
_SETTINGS = settings()


def parameter_table() -> list[Param]:
    """Return the parameters of smnac_controller (SMNAC gains with SmnacConfig's defaults)."""
    table = [Param('nominal_theta', list(PIONEER_2DX.as_tuple()),
                   'theta1..theta6 the controller believes (the nominal model of f^, g^)',
                   THETA_LIMITS, constraints='six numbers')]
    table += setting_params(SmnacConfig())
    table += [
        Param('switch_blend_time', 1.0, 'Sw1 blends the command from the last one over this '
              'time (s)', (0.0, 60.0)),
        Param('sw1_initially_on', False, 'start with the SMNAC in the loop', read_only=True),
        Param('adapt', True, 'adapt (false freezes what was learned)'),
        Param('state_file', '', 'file that save_state writes the learned state to (JSON)'),
        Param('initial_state_file', '', 'learned state to start from (written by save_state)',
              read_only=True),
        Param('identification_verdict', '', 'the verdict smnac identify wrote beside '
              'nominal_theta (usable: ... or unusable: ...); empty: not from smnac identify',
              read_only=True),
        Param('accept_unusable_model', False, 'start even with a nominal_theta that smnac '
              'identify marked unusable (identification_verdict)', read_only=True),
        Param('cmd_vel_stamped', False, 'publish cmd_vel as TwistStamped (as the Jazzy '
              'diff_drive_controller wants) instead of Twist', read_only=True),
        Param('velocity_source', 'kinematic', 'what velocity_reference is: kinematic '
              '(TwistStamped stamped with the odometry it was computed from, kinematic_'
              "controller's), twist (geometry_msgs/Twist from any source: Nav2, teleop, "
              'twist_mux) or twist_stamped (TwistStamped stamped by any clock); twist and '
              'twist_stamped are held and computed on each odometry sample', read_only=True,
              constraints='one of ' + ', '.join(VELOCITY_SOURCES)),
        Param('reference_time_constant', 0.1, 'velocity_source twist or twist_stamped: time '
              'constant of the reference model the SMNAC tracks (s; a step of the source '
              'becomes a first-order ramp, within max_linear_acceleration and '
              'max_angular_acceleration when > 0); 0: the source unfiltered', (0.0, 5.0)),
        Param('odom_timeout', 0.5, 'odometry older than this (s) gives a zero command',
              (0.01, 60.0)),
        Param('reference_timeout', 0.5, 'no velocity reference for this long (s): zero '
              'command', (0.01, 60.0)),
        Param('state_period', 0.01, 'publish smnac_controller/state at most once per this '
              'much of the sample stamps (s); 0: every sample', (0.0, 60.0)),
        Param('max_stamp_lead', StampTolerance().lead, 'an odometry or velocity reference '
              "stamped more than this ahead of the node's clock (s; sim time under "
              'use_sim_time) is rejected', (0.001, 60.0)),
        Param('max_stamp_lag', StampTolerance().lag, 'an odometry or velocity reference '
              "stamped more than this behind the node's clock (s) is rejected",
              (0.001, 3600.0)),
        *PLAUSIBILITY_PARAMS,
    ]
    return table


#: what the log of an accepted gain update says the rebuilt SMNAC kept (core.smnac.reconfigure)
_KEPT = {
    Resets.INTEGRATORS: 'learned state kept, integrators restarted',
    Resets.REGRESSION: 'learned state kept, integrators restarted, least squares from its prior',
    Resets.EVERYTHING: 'back at the nominal start',
}

#: the parameters of the SMNAC a running node takes: the read-only ones fix the shape of what
#: is learned
_GAIN_NAMES = ['nominal_theta'] + [m.name for m in _SETTINGS.values() if not m.read_only]
_RUNTIME = (_GAIN_NAMES + ['switch_blend_time', 'adapt', 'state_file', 'odom_timeout',
                           'reference_timeout', 'state_period', 'max_stamp_lead',
                           'max_stamp_lag', 'reference_time_constant']
            + [q.name for q in PLAUSIBILITY_PARAMS])


def _shaping(time_constant: float, config: SmnacConfig) -> Shaping:
    """Return the held reference's model: ``time_constant``, the SMNAC's acceleration limits."""
    return Shaping(float(time_constant),
                   (config.max_linear_acceleration, config.max_angular_acceleration),
                   config.max_sample_gap)


class SmnacControllerNode(Node):
    """Sw1 + SMNAC: ``velocity_reference`` and ``odom`` in, ``cmd_vel`` out."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare the parameters, build Sw1 and the SMNAC; SmnacError if invalid."""
        super().__init__('smnac_controller', **kwargs)
        p = declare_params(self, parameter_table())
        nominal = parse_theta(p['nominal_theta'], 'nominal_theta')
        refusal = verdict_refusal(p['identification_verdict'], p['accept_unusable_model'])
        if refusal:
            raise ConfigError(refusal)
        if p['identification_verdict'].lower().startswith('unusable'):
            self.get_logger().warning('accept_unusable_model: starting with a nominal_theta '
                                      'marked ' + p['identification_verdict'])
        ctrl = make_controller('smnac', nominal, smnac_config(p), p['adapt'],
                               p['initial_state_file'] or None, backend=default_backend())
        self._sw1 = Sw1(ctrl, p['switch_blend_time'], on=p['sw1_initially_on'])
        # velocity_source twist, twist_stamped: the newest reference held (core.held_source);
        # None: kinematic, each reference paired with the odometry of its stamp
        self._source = held_source(p['velocity_source'],
                                   _shaping(p['reference_time_constant'], ctrl.config))
        self._source_name = p['velocity_source']
        self._sw1_requested = bool(p['sw1_initially_on'])
        self._switch_request: bool | None = None
        self._inputs = ReferenceMatcher(int(p['odom_timeout'] * NS))
        self._watch = Watchdog({'velocity_reference': int(p['reference_timeout'] * NS),
                                'odometry': int(p['odom_timeout'] * NS)},
                               armed_by='velocity_reference', late_ns=WATCHDOG_LATE_NS)
        self._stamped = bool(p['cmd_vel_stamped'])
        self._state_period_ns = to_ns(p['state_period'])
        self._state_ns: int | None = None  # stamp of the last published state
        self._limits = plausibility_limits(p)
        self._guard = VelocityGuard(self._limits, 'odometry',
                                    ('twist.twist.linear.x', 'twist.twist.angular.z'),
                                    p['odom_timeout'])
        self._odom_log = RejectionLog('odometry')
        self._ref_log = RejectionLog('velocity_reference')
        tolerance = StampTolerance(p['max_stamp_lead'], p['max_stamp_lag'])
        # odometry goes forward unless the clock goes back; the order of the velocity
        # references is the matcher's (a repeat, out of order)
        self._odom_stamps = StampGuard(tolerance, 'odometry', monotonic=True)
        self._ref_stamps = StampGuard(tolerance, 'velocity_reference', monotonic=False)

        self._cmd_msg = TwistStamped() if self._stamped else Twist()
        self._cmd_pub = self.create_publisher(TwistStamped if self._stamped else Twist,
                                              'cmd_vel', DATA_QOS)
        self._sw1_pub = self.create_publisher(Bool, '~/sw1_state', LATCHED_QOS)
        self._state_pub = self.create_publisher(Float64MultiArray, '~/state', DATA_QOS)
        self.create_subscription(Odometry, 'odom', self._on_odom, CONTROL_QOS)
        if self._source is None:
            self.create_subscription(TwistStamped, 'velocity_reference', self._on_reference,
                                     CONTROL_QOS)
        else:
            stamped = self._source.ordered
            self.create_subscription(TwistStamped if stamped else Twist, 'velocity_reference',
                                     self._on_held_reference, CONTROL_QOS)
        self.create_service(SetBool, '~/sw1', self._on_sw1)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(Trigger, '~/save_state', self._on_save_state)

        self._last_cmd: tuple[float, float] = (0.0, 0.0)
        self._frame = 'base_link'
        self._stale = ''
        self._samples = 0
        self._saturated = 0
        self._backoffs = 0.0  # the guards' back-offs seen (logged once each)
        self._bound_hits = 0.0  # ... of them the bound guard's
        self._swing_hits = 0.0  # ... of those its swing trigger's
        self._last_inner: Any = None
        self._layout = Float64MultiArray().layout
        self._layout.dim = [MultiArrayDimension(label=','.join(STATE_FIELDS),
                                                size=len(STATE_FIELDS),
                                                stride=len(STATE_FIELDS))]
        self._diag = Diagnostics(self, self._report)
        validate_updates(self, _RUNTIME, self._check_update, self._apply_update)
        self.create_timer(1.0 / WATCHDOG_RATE, self._watchdog)
        self._publish_sw1()
        src = p['initial_state_file'] or 'the nominal model'
        self.get_logger().info(f'Sw1 {"on" if self._sw1_requested else "off"}, learning from '
                               f'{src}, adapt={p["adapt"]}, velocity_source '
                               f'{self._source_name}; {self.controller.describe_backend()}')

    @property
    def controller(self) -> Smnac:
        """Return the SMNAC that Sw1 holds."""
        return self._sw1.controller

    # -- parameters ----------------------------------------------------------------------------

    def _config(self, values: dict[str, Any]) -> SmnacConfig:
        """Return the SmnacConfig of ``values``, the read-only fields as the SMNAC has them."""
        cfg = self.controller.config
        fixed = {m.name: getattr(cfg, name) for name, m in _SETTINGS.items() if m.read_only}
        return smnac_config({**values, **fixed})

    def _check_update(self, values: dict[str, Any], changed: set[str]) -> None:
        if changed & set(_GAIN_NAMES):
            parse_theta(values['nominal_theta'], 'nominal_theta')
            self._config(values)
        if not isinstance(values['state_file'], str):
            raise ConfigError('state_file must be a path (string)')
        plausibility_limits(values)
        StampTolerance(values['max_stamp_lead'], values['max_stamp_lag'])
        _shaping(values['reference_time_constant'], self.controller.config)

    def _apply_update(self, values: dict[str, Any], changed: set[str]) -> None:
        kept = ''
        if changed & set(_GAIN_NAMES):
            # the core decides what the new settings make the SMNAC forget
            old, cfg = self.controller, self._config(values)
            nominal = parse_theta(values['nominal_theta'])
            kept = _KEPT[what_resets(old, cfg, nominal)]
            self._sw1.controller = reconfigure(old, cfg, nominal, values['adapt'])
        self.controller.adapt = bool(values['adapt'])
        self._sw1.blend_time = float(values['switch_blend_time'])
        self._inputs.timeout_ns = int(values['odom_timeout'] * NS)
        self._watch.timeouts_ns['odometry'] = int(values['odom_timeout'] * NS)
        self._watch.timeouts_ns['velocity_reference'] = int(values['reference_timeout'] * NS)
        self._state_period_ns = to_ns(values['state_period'])
        self._limits = plausibility_limits(values)
        self._guard.limits = self._limits
        self._guard.reset_gap = float(values['odom_timeout'])
        tolerance = StampTolerance(values['max_stamp_lead'], values['max_stamp_lag'])
        self._odom_stamps.tolerance = self._ref_stamps.tolerance = tolerance
        if self._source is not None:  # the time constant, or acceleration limits rebuilt
            self._source.shaping = _shaping(values['reference_time_constant'],
                                            self.controller.config)
        what = ', '.join(sorted(changed))
        if kept:
            what += f' (SMNAC rebuilt, {kept})'
        self.get_logger().info(f'updated {what}')

    # -- inputs --------------------------------------------------------------------------------

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_odom(self, msg: Odometry) -> None:
        now = self._now_ns()
        try:
            self._odom_stamps.check(time_to_ns(msg.header.stamp), now)
            t_ns, s = odometry_to_state(msg, self._limits, self._guard)
        except SampleError as exc:
            self._diag.reject('rejected_odometry', self._odom_log, exc)
            return
        self._odom_stamps.accept(t_ns, now)
        self._diag.accepted(self._odom_log)
        self._watch.received('odometry', now)
        arrival = self._inputs.odometry(t_ns, (s.u, s.omega))
        if arrival.repeated:
            # the same step again (a lockstep sim waiting for its command): in a held mode the
            # odometry is the step, so it is answered again
            if self._source is not None and self._watch.fresh('velocity_reference', now):
                self._diag.count('repeated_steps')
                self._publish_cmd(t_ns, self._last_cmd)
            return
        if arrival.restarted_from is not None:
            self._restart_time(t_ns, arrival.restarted_from)
        self._guard.accept(t_ns / NS, (s.u, s.omega))
        if self._source is not None:
            self._held_sample(t_ns, (s.u, s.omega), now)
        elif arrival.released is not None:
            self._act(arrival.released)

    def _on_held_reference(self, msg: Twist | TwistStamped) -> None:
        """Hold a source's reference (velocity_source twist, twist_stamped; core.held_source)."""
        now = self._now_ns()
        stamped = self._source.ordered
        try:
            xref = twist_to_pair(msg.twist if stamped else msg, self._limits,
                                 'velocity_reference')
        except SampleError as exc:
            self._diag.reject('rejected_velocity_references', self._ref_log, exc)
            return
        self._diag.accepted(self._ref_log)
        stamp = time_to_ns(msg.header.stamp) if stamped else None
        if not self._source.receive(xref, stamp):
            self._diag.count('out_of_order_velocity_references')
            self.get_logger().warning(
                f'velocity reference stamped {stamp / NS:.3f} s, before the last one '
                f'({self._source.last_stamp_ns / NS:.3f} s): ignored',
                throttle_duration_sec=5.0)
            return
        if stamped:
            self._frame = msg.header.frame_id or 'base_link'
        self._watch.received('velocity_reference', now)

    def _held_sample(self, t_ns: int, x: tuple[float, float], now: int) -> None:
        """Compute on an odometry sample with the held reference (a stale one: zero)."""
        stop = self._watch.check(now)
        if stop is not None:
            self._stop(stop, t_ns)
            return
        t = t_ns / NS
        self._apply_switch(t)
        step = self._source.step(t_ns, x, self._sw1.base_alone(t))
        if step is None:
            return  # never commanded: cmd_vel is left to others
        self._stale = ''
        self._compute(t_ns, x, step[0])

    def _on_reference(self, msg: TwistStamped) -> None:
        now = self._now_ns()
        t_ns = time_to_ns(msg.header.stamp)
        try:
            self._ref_stamps.check(t_ns, now)
            xref = twist_to_pair(msg.twist, self._limits, 'velocity_reference')
        except SampleError as exc:
            self._diag.reject('rejected_velocity_references', self._ref_log, exc)
            return
        self._ref_stamps.accept(t_ns, now)
        self._diag.accepted(self._ref_log)
        match = self._inputs.reference(
            VelocityReference(t_ns, xref, msg.header.frame_id or 'base_link'))
        if match.verdict is Verdict.REPEAT:  # the same step again: answer it again
            self._diag.count('repeated_steps')
            self._publish_cmd(t_ns, self._last_cmd)
            return
        if match.verdict is Verdict.OUT_OF_ORDER:
            self._diag.count('out_of_order_velocity_references')
            self.get_logger().warning(
                f'velocity reference stamped {t_ns / NS:.3f} s, before the last one '
                f'({self._inputs.last_sample_ns / NS:.3f} s): ignored',
                throttle_duration_sec=5.0)
            return
        self._watch.received('velocity_reference', now)
        if match.replaced is not None:
            self._diag.count('unmatched_velocity_references')
        self._act(match)

    def _restart_time(self, t_ns: int, last_ns: int) -> None:
        """Odometry stamped before the last one: start a new time base, keep the learning."""
        n = self._diag.count('odometry_time_jumps_back')
        self.get_logger().warning(
            f'odometry stamped {t_ns / NS:.3f} s, before the last one '
            f'({last_ns / NS:.3f} s): time went back (a sim or bag started again?); '
            f'restarting the time base and integrators, keeping what was learned ({n} so far)')
        self._guard.reset()
        self.controller.restart()
        if self._source is not None:
            self._source.restart()

    def _act(self, match: Match) -> None:
        """Carry out the matcher's decision on a velocity reference."""
        verdict, ref, odom = match.verdict, match.reference, match.odometry
        if verdict is Verdict.PENDING:
            return
        if verdict is Verdict.UNMATCHED:
            # older than every odometry held (at start, after a restart, or behind by more
            # than the history): no measurement of its time, so no command of its time
            self._diag.count('unmatched_velocity_references')
            return
        self._frame = ref.frame
        t_ns = ref.t_ns
        if verdict is Verdict.STALE:
            n = self._diag.count('stale_odometry')
            self._stale = (f'odometry {(t_ns - odom.t_ns) / NS:.3g} s away from the velocity '
                           'reference: zero command')
            self.get_logger().warning(f'{self._stale} ({n} so far)', throttle_duration_sec=5.0)
            self._send(t_ns, (0.0, 0.0))
            self._outage()
            return
        self._stale = ''
        self._compute(t_ns, odom.x, ref.xref)

    def _apply_switch(self, t: float) -> None:
        """Carry out a switch the service asked for, at the sample time ``t`` (s)."""
        if self._switch_request is not None:
            message = self._sw1.set(self._switch_request, t)
            self._switch_request = None
            self.get_logger().info(f'{message} (at t={t:.3f} s)')

    def _compute(self, t_ns: int, x: tuple[float, float], xref: tuple[float, float]) -> None:
        """Step Sw1 on the sample at ``t_ns`` and send its command."""
        t = t_ns / NS
        self._apply_switch(t)
        try:
            out = self._sw1.step(t, x, xref)
        except SampleError as exc:
            self._diag.count('rejected_samples')
            self.get_logger().warning(f'{exc}: zero command', throttle_duration_sec=5.0)
            self._send(t_ns, (0.0, 0.0))
            self._outage()
            return
        cmd = (out.u1, out.u2)
        if out.clipped:  # x_ref (Sw1 off) or a blend's start beyond the speed limits
            self._diag.count('clipped_commands')
        if not all_finite(*cmd):
            self._diag.count('non_finite_commands')
            cmd = (0.0, 0.0)
        self._samples += 1
        inner = out.inner
        self._last_inner = inner
        learned = self.controller.learned
        backoffs = float(max(learned.backoffs))
        if backoffs > self._backoffs:
            bound = float(learned.bound_hits) > self._bound_hits
            swing = float(learned.swing_hits) > self._swing_hits
            self._backoffs, self._bound_hits = backoffs, float(learned.bound_hits)
            self._swing_hits = float(learned.swing_hits)
            self._diag.count('backoffs')
            self.get_logger().warning(self._backoff_warning(t, bound, swing, learned))
        elif backoffs < self._backoffs:  # a reset
            self._backoffs, self._bound_hits = backoffs, float(learned.bound_hits)
            self._swing_hits = float(learned.swing_hits)
        if inner is not None and inner.saturated:
            self._saturated += 1
        self._send(t_ns, cmd)
        last = self._state_ns
        # decimated on the samples' stamps (1 us of slack for rounded periods)
        if last is None or t_ns - last >= self._state_period_ns - 1000 or t_ns < last:
            self._state_ns = t_ns
            self._publish_state(t, x, xref, cmd, out)

    # -- outputs -------------------------------------------------------------------------------

    def _backoff_warning(self, t: float, bound: bool, swing: bool, learned: Any) -> str:
        """Return the log line of a guard's back-off at ``t``: the bound guard's or the swing's."""
        cfg = self.controller.config
        limits = ('A base whose firmware limits its acceleration (a Pioneer: 0.3 m/s^2, 100 '
                  'deg/s^2) needs them as max_linear_acceleration and max_angular_acceleration')
        g_hat = ', '.join(f'{g:.3g}' for g in learned.theta_g)
        if swing:  # g^ fell fast while the command swung against the base
            corr = ', '.join(f'{c:.2f}' for c in self.controller.band_correlation)
            return (f'g^ fell below half its mean over the last second (g^ {g_hat}) at '
                    f't={t:.3f} s while the command and the measured velocity moved against '
                    f'each other (band_corr {corr}): a swing, not a heavier robot. The SMNAC '
                    f'backed off, dropping what it learned, passing the reference for '
                    f'{cfg.guard_hold:g} s, and learns no more until reset (the bound guard; '
                    f'bound_guard: false turns it off). {limits}, or '
                    'estimate_acceleration_limits')
        if bound:  # g^ still at the bound: the return to the start begins with the next sample
            return (f'the data drove g^ down to {cfg.bound_guard_at:g} (bound_guard_g, or g_min '
                    f'if higher; g^ {g_hat}) at '
                    f't={t:.3f} s: a base less responsive than the model can be, as one whose '
                    'firmware ramps its setpoint. The SMNAC learns no more until reset and '
                    f'returns over {BOUND_RETURN:g} s to the nominal model, frozen. {limits}, '
                    'or estimate_acceleration_limits; a base truly that slow, a lower '
                    'bound_guard_g')
        return (f'the command swung from one speed limit to the other (t={t:.3f} s): the SMNAC '
                f'backed off, dropping what it learned, passing the reference for '
                f'{cfg.guard_hold:g} s, and learns no more until reset. {limits} (now '
                f'{cfg.max_linear_acceleration:g}, {cfg.max_angular_acceleration:g}; '
                "smnac identify's parameter file carries them)")

    def _send(self, t_ns: int, cmd: tuple[float, float]) -> None:
        self._last_cmd = cmd
        self._publish_cmd(t_ns, cmd)

    def _publish_cmd(self, t_ns: int, cmd: tuple[float, float]) -> None:
        # one message, refilled: publish copies it out before it returns
        msg = self._cmd_msg
        twist = msg.twist if self._stamped else msg
        twist.linear.x, twist.angular.z = float(cmd[0]), float(cmd[1])
        if self._stamped:
            stamp = msg.header.stamp
            stamp.sec, stamp.nanosec = split_ns(t_ns)
            msg.header.frame_id = self._frame
        self._cmd_pub.publish(msg)

    def _publish_state(self, t: float, x: tuple[float, float], xref: tuple[float, float],
                       cmd: tuple[float, float], out: Any) -> None:
        nan = (math.nan, math.nan)
        inner = out.inner
        learned = self.controller.learned
        values = (t, float(out.on), float(out.blending), x[0], x[1], xref[0], xref[1],
                  cmd[0], cmd[1], x[0] - xref[0], x[1] - xref[1],
                  *(inner.S if inner is not None else nan),
                  *(inner.S_D if inner is not None else nan),
                  *(inner.f_hat if inner is not None else nan),
                  float(learned.theta_g[0]), float(learned.theta_g[1]),
                  self.controller.weight_norm,
                  float(bool(inner is not None and inner.saturated)),
                  float(bool(inner is not None and inner.adapted)),
                  float(learned.eps2[0]), float(learned.eps2[1]), float(learned.limited),
                  float(max(learned.latched)), *self.controller.acceleration_limits,
                  *self.controller.band_correlation)
        self._state_pub.publish(Float64MultiArray(layout=self._layout,
                                                  data=[float(v) for v in values]))

    def _publish_sw1(self) -> None:
        self._sw1_pub.publish(Bool(data=self._sw1_requested))

    def _outage(self) -> None:
        """
        Restart the SMNAC's time base after a zero command the node sent by itself.

        The intervals after it would pair the SMNAC's last command with a robot that got zero;
        like a gap, the next sample starts the regression afresh and nothing is learned for
        ``learn_holdoff`` (what was learned and the least squares' information stay).
        """
        self.controller.restart()

    def _watchdog(self) -> None:
        now = self._now_ns()
        stop = self._watch.check(now)
        if stop is None:
            return  # inputs fresh, or never commanded: leave cmd_vel to others
        self._stop(stop, now)

    def _stop(self, stop: Stop, t_ns: int) -> None:
        """Send a zero command stamped ``t_ns`` for the watchdog's ``stop``."""
        reason = f'no {stop.stale}'
        # count and warn once per outage (the sample path may rewrite self._stale meanwhile)
        if stop.new:
            self._diag.count('stale_input_stops')
            self.get_logger().warning(f'{reason} within the timeout: zero command')
            self._outage()
        if self._source is not None and stop.stale == 'velocity_reference':
            self._source.clear()  # an old command never comes back: the source must speak
        self._stale = f'{reason} within the timeout: zero command'
        self._send(t_ns, (0.0, 0.0))

    # -- services ------------------------------------------------------------------------------

    def _active(self) -> bool:
        return self._watch.fresh('velocity_reference', self._now_ns())

    def _on_sw1(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        on = bool(request.data)
        what = 'SMNAC in the loop' if on else 'kinematic-only control (cmd_vel = x_ref)'
        response.success = True
        if on == self._sw1_requested:
            response.message = f'Sw1 already {"on" if on else "off"}: {what}'
            return response
        self._sw1_requested = on
        blend = self._sw1.blend_time
        if self._active():
            self._switch_request = on
            response.message = (f'Sw1 {"on" if on else "off"}: {what} from the next control '
                                f'step, blending from the last command over {blend:g} s')
        else:
            self._switch_request = None
            latest = self._inputs.history.latest
            if self._source is None or latest is None:
                t = (self._inputs.last_sample_ns or 0) / NS
            else:  # a held mode: the time base is the odometry's
                t = latest.t_ns / NS
            self._sw1.set(on, t)
            response.message = (f'Sw1 {"on" if on else "off"}: {what} (no control step is '
                                'running: it takes over at the first one)')
        self.get_logger().info(response.message)
        self._publish_sw1()
        return response

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        self.controller.reset()
        response.success = True
        response.message = ('forgot what was learned: weights, centres, spreads, g^, PI gains '
                            'and integrators are back at the start (the nominal model)')
        if self._sw1.on:
            response.message += '; Sw1 is on, so the command may change at the next step'
        self.get_logger().info(response.message)
        return response

    def _on_save_state(self, request: Trigger.Request, response: Trigger.Response
                       ) -> Trigger.Response:
        path = self.get_parameter('state_file').value
        if not path:
            response.success = False
            response.message = ('parameter state_file is empty: set it first, e.g. ros2 param '
                                f'set {self.get_fully_qualified_name()} state_file '
                                '/tmp/smnac_state.json')
            return response
        try:
            self.controller.save_state(path)
        except StateFileError as exc:
            response.success = False
            response.message = str(exc)
            return response
        response.success = True
        response.message = f'saved the learned state to {path}'
        self.get_logger().info(response.message)
        return response

    # -- diagnostics ---------------------------------------------------------------------------

    def _report(self) -> tuple[int, str, dict[str, Any]]:
        ctrl = self.controller
        g = ctrl.learned.theta_g
        extra = {'sw1': self._sw1_requested, 'adapt': ctrl.adapt, 'samples': self._samples,
                 'velocity_source': self._source_name,
                 'saturated_samples': self._saturated, 'g_hat': [float(g[0]), float(g[1])],
                 'weight_norm': ctrl.weight_norm}
        if self._stale:
            return Diagnostics.WARN, self._stale, extra
        rejected = sum(v for k, v in self._diag.counters.items() if k.startswith('rejected'))
        if rejected:
            return Diagnostics.WARN, f'{rejected} input(s) rejected so far', extra
        if self._samples and self._saturated > 0.2 * self._samples:
            return Diagnostics.WARN, 'the command saturates often', extra
        if not ctrl.adapt:
            return Diagnostics.OK, 'adaptation frozen (adapt: false)', extra
        return Diagnostics.OK, 'running', extra


def main(args: list[str] | None = None) -> int:
    """Run smnac_controller until Ctrl-C; return 2 on an invalid parameter or state file."""
    return run_node('smnac_controller', SmnacControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
