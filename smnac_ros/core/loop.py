"""
The offline closed loop of Fig. 2, no middleware.

Reference, kinematic controller, Sw1, dynamic controller and robot model in one loop.

At every control instant ``t_k = k T`` the loop reads the robot's odometry, evaluates the
reference of point h at ``t_k``, computes ``x_ref`` (Eq. 4), lets :class:`~smnac_ros.core.
switch.Sw1` choose between ``x_ref`` and the dynamic controller's command, and holds that
command on the model for one control period ``T`` (0.1 s for a real Pioneer). The ROS nodes
call the same objects, one method per message.

A :class:`Scenario` also says what lies between the controllers and the robot, as
``pioneer_sim`` does in lockstep: its ``profile`` (:data:`~smnac_ros.core.drive.PROFILES`)
quantises the odometry (:func:`~smnac_ros.core.drive.quantize_odometry`) and delays each
command on its way to the servos (:class:`~smnac_ros.core.drive.Drive`); the odometry comes
once per control period, as in the lockstep graph (the profile's ``odom_rate`` is the
real-time sim's). ``accel_limits`` puts the firmware's setpoint limiter into the drive (the
command ramps towards at most ``A`` m/s^2 and ``ALPHA`` rad/s^2). The robot is the scenario's
``plant`` (:data:`~smnac_ros.core.plants.PLANTS`: ``model``, Eqs. 1-2 with ``robot_theta``, or
``wheelbase``, a chassis on PI wheel loops with torque limits, not Eq. 2). Schedules change the
robot (``theta_schedule``, ``payload_schedule``, ``disturbance_schedule``: at their exact
times, within a control period if need be) and switch Sw1 from outside (``sw1_schedule``: at
the first control instant at or after each time). A ``hook`` of :func:`simulate` sees every
control instant (:class:`LoopStep`) and may end the run, e.g. to record what a bench needs or
to inject a fault between two steps.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any, Callable, Sequence

import numpy as np

from smnac_ros.core.baselines import AdaptiveDynamics, InverseDynamics, KinematicOnly
from smnac_ros.core.drive import check_accel_limits, check_control_period, Drive, PROFILES
from smnac_ros.core.drive import quantize_odometry
from smnac_ros.core.drive import Resolution
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.evaluation import evaluate
from smnac_ros.core.filters import all_finite
from smnac_ros.core.kinematic import KinematicController
from smnac_ros.core.model import Disturbance, PIONEER_2DX, Theta
from smnac_ros.core.plants import check_plant_fields, make_plant, Plant
from smnac_ros.core.smnac import Smnac, SmnacConfig
from smnac_ros.core.stamps import to_ns
from smnac_ros.core.switch import Sw1, Sw1Output
from smnac_ros.core.trajectory import figure8, Trajectory

__all__ = ['CONTROLLERS', 'ERROR_FRAMES', 'Hook', 'LoopStep', 'Scenario', 'SimResult',
           'kinematic_from_params', 'make_controller', 'profile_resolution', 'simulate']

#: names of the dynamic controllers ``smnac sim --controller`` accepts
CONTROLLERS = ('kinematic', 'smnac', 'inverse-dynamics', 'adaptive-dynamics')
#: values of ``Scenario.error_frame``
ERROR_FRAMES = ('truth', 'odometry')


def kinematic_from_params(params: dict[str, Any]) -> KinematicController:
    """Return the kinematic controller of ``kinematic_controller``'s parameters (its ``a`` too)."""
    keys = ('a', 'kx', 'ky', 'lx', 'ly')
    return KinematicController(**{k: float(params[k]) for k in keys if k in params})


def profile_resolution(profile: str) -> Resolution:
    """Return the odometry resolutions of ``profile`` (:data:`~smnac_ros.core.drive.PROFILES`)."""
    if profile not in PROFILES:
        raise ConfigError(f'unknown profile {profile!r}; choose one of {", ".join(PROFILES)}')
    p = PROFILES[profile]
    return Resolution(position=p['position_resolution'], yaw=p['yaw_resolution'],
                      linear_velocity=p['linear_velocity_resolution'],
                      angular_velocity=p['angular_velocity_resolution'])


def make_controller(name: str, nominal_theta: Theta = PIONEER_2DX,
                    smnac: SmnacConfig | None = None, adapt: bool = True,
                    initial_state_file: str | None = None, backend: str = 'auto',
                    **options: Any) -> Any:
    """
    Return the dynamic controller called ``name`` (one of :data:`CONTROLLERS`).

    ``backend``: which code runs the SMNAC's laws (``auto``, ``compiled`` or ``python``,
    :mod:`smnac_ros.core.smnac.backend`). ``options`` go to the baselines' constructors: ``K``
    (inverse and adaptive dynamics), ``gamma_inv`` and ``leakage`` (adaptive dynamics).
    """
    cfg = smnac or SmnacConfig()
    limits = {'max_linear_speed': cfg.max_linear_speed,
              'max_angular_speed': cfg.max_angular_speed}
    if name == 'kinematic':
        return KinematicOnly(**limits)
    # the model-based baselines estimate dx_ref/dt exactly as the SMNAC does
    limits.update(derivative_time_constant=cfg.derivative_time_constant,
                  max_sample_gap=cfg.max_sample_gap)
    if name == 'smnac':
        ctrl = Smnac(cfg, nominal_theta, adapt=adapt, backend=backend)
        if initial_state_file:
            ctrl.load_state(initial_state_file)
        return ctrl
    if options and name not in ('inverse-dynamics', 'adaptive-dynamics'):
        raise ConfigError(f'controller {name!r} takes no options, got {sorted(options)}')
    if name == 'inverse-dynamics':
        return InverseDynamics(nominal_theta, **options, **limits)
    if name == 'adaptive-dynamics':
        return AdaptiveDynamics(nominal_theta, **options, **limits)
    raise ConfigError(f'unknown controller {name!r}; choose one of {", ".join(CONTROLLERS)}')


#: slack of the schedules' times against the control instants (s)
_EPS = 1e-9


def _is_time(value: Any) -> bool:
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, (bool, np.bool_)) and math.isfinite(value))


def _check_schedule(name: str, entries: Any, kind: type | tuple[type, ...], what: str,
                    duration: float) -> list[tuple[float, Any]]:
    """Return ``entries`` as ``(time, value)`` pairs, or raise the ConfigError saying why not."""
    try:
        items = list(entries)
    except TypeError:
        raise ConfigError(f'{name} must be a list of (time, {what}) pairs, '
                          f'got {entries!r}') from None
    out: list[tuple[float, Any]] = []
    for i, entry in enumerate(items):
        try:
            t, value = entry
        except (TypeError, ValueError):
            raise ConfigError(f'{name}[{i}] must be a (time, {what}) pair, '
                              f'got {entry!r}') from None
        if not (_is_time(t) and 0.0 <= t <= duration + _EPS):
            raise ConfigError(f'{name}[{i}]: the time must be a number of seconds in '
                              f'[0, duration = {duration:g}], got {t!r}')
        if out and t < out[-1][0]:
            raise ConfigError(f'{name} must be in time order: entry {i} at {t:g} s comes after '
                              f'{out[-1][0]:g} s')
        if not isinstance(value, kind):
            raise ConfigError(f'{name}[{i}] at {t:g} s must be {what}, got {value!r}')
        out.append((float(t), value))
    return out


@dataclass
class Scenario:
    """Everything one offline run needs; defaults are the paper's figure eight on a 2DX."""

    controller: str = 'smnac'
    trajectory: Trajectory = field(default_factory=figure8)
    robot_theta: Theta = PIONEER_2DX
    nominal_theta: Theta = PIONEER_2DX
    #: point h ahead of the axle (m): the model's, the kinematic controller's (which must
    #: agree, see ``kinematic``) and the metrics'
    a: float = 0.2
    duration: float = 160.0
    control_period: float = 0.1
    #: Sw1 goes on at this time (0: the dynamic controller is in the loop from the start;
    #: None: only ``sw1_schedule`` switches it). The before/after metrics split here
    switch_at: float | None = 0.0
    seed: int = 0
    initial_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    disturbance: Disturbance = field(default_factory=Disturbance)
    #: one payload change, as pioneer_sim's parameters of the same names: the model switches
    #: to ``loaded_theta`` from its first internal step at or after this time
    load_change_time: float | None = None
    loaded_theta: Theta | None = None
    smnac: SmnacConfig = field(default_factory=SmnacConfig)
    #: the kinematic controller (default: the package's gains with ``a``); its ``a`` is ``a``
    kinematic: KinematicController | None = None
    adapt: bool = True
    initial_state_file: str | None = None
    #: which code runs the SMNAC's laws: ``auto``, ``compiled`` or ``python``
    backend: str = 'auto'
    #: options of a baseline controller (``K``, ``gamma_inv``, ``leakage``)
    controller_options: dict[str, Any] = field(default_factory=dict)
    blend_time: float = 1.0
    max_linear_speed: float = 0.75
    max_angular_speed: float = 1.75
    #: odometry and command link of core.drive.PROFILES: ``ideal`` (exact, no delay) or
    #: ``pioneer2dx_real`` (odometry in mm, 1/4096 turn, mm/s; commands 30 ms late)
    profile: str = 'ideal'
    #: the firmware's setpoint limiter: ``(A, ALPHA)``, the command ramps towards at most
    #: ``A`` m/s^2 and ``ALPHA`` rad/s^2 before the robot's dynamics act on it (a Pioneer:
    #: about 0.3 m/s^2 and 100 deg/s^2); None: no limiter (the plant gets the command itself)
    accel_limits: tuple[float, float] | None = None
    #: ``(time, Theta)``: the robot's dynamics from that time on (in time order; the more
    #: general form of ``load_change_time``, not to be combined with it)
    theta_schedule: Sequence[tuple[float, Theta]] = ()
    #: the simulated robot (core.plants.PLANTS): ``model`` (PioneerModel, Eqs. 1-2 with
    #: ``robot_theta``) or ``wheelbase`` (core.wheelbase.WheelBase: not Eq. 2; ``robot_theta``
    #: is not used)
    plant: str = 'model'
    #: the wheelbase's own parameters (WheelBase fields: mass, max_torque, kp, ...)
    plant_options: dict[str, Any] = field(default_factory=dict)
    #: ``(time, kg)``: the payload a plant with a mass (``wheelbase``) carries from that time
    payload_schedule: Sequence[tuple[float, float]] = ()
    #: ``(time, Disturbance)``: the disturbances and odometry noise from that time on
    disturbance_schedule: Sequence[tuple[float, Disturbance]] = ()
    #: ``(time, on)``: Sw1 set on (True) or off at the first control instant at or after the
    #: time, as the ``smnac_controller/sw1`` service would (in time order; after ``switch_at``
    #: at the same time)
    sw1_schedule: Sequence[tuple[float, bool]] = ()
    #: the pose the metrics measure point h's error on (:data:`ERROR_FRAMES`): ``truth`` (the
    #: plant's state) or ``odometry`` (the pose the controllers read: without the dead
    #: reckoning's drift, which no controller can see, on a plant whose odometry drifts)
    error_frame: str = 'truth'

    def validate(self) -> None:
        """Raise :class:`ConfigError` for a field out of range or fields that disagree."""
        if not (math.isfinite(self.duration) and self.duration > 0.0):
            raise ConfigError(f'duration must be a positive number of seconds, '
                              f'got {self.duration}')
        if not (math.isfinite(self.control_period) and 0.001 <= self.control_period <= 1.0):
            raise ConfigError(f'control period must be in [0.001, 1] s, '
                              f'got {self.control_period}')
        if self.switch_at is not None and not (_is_time(self.switch_at)
                                               and self.switch_at >= 0.0):
            raise ConfigError(f'switch time must be >= 0 s (or None: never by time), '
                              f'got {self.switch_at}')
        if self.controller not in CONTROLLERS:
            raise ConfigError(f'unknown controller {self.controller!r}; '
                              f'choose one of {", ".join(CONTROLLERS)}')
        if not (_is_time(self.a) and self.a > 0.0):
            raise ConfigError(f'a (point h ahead of the axle) must be a positive number of '
                              f'metres, got {self.a!r}')
        if self.kinematic is not None and self.kinematic.a != self.a:
            raise ConfigError(f'the kinematic controller has a = {self.kinematic.a:g} m but the '
                              f'scenario a = {self.a:g} m: point h must be the same point')
        if self.error_frame not in ERROR_FRAMES:
            raise ConfigError(f'unknown error frame {self.error_frame!r}; choose one of '
                              f'{", ".join(ERROR_FRAMES)}')
        if self.profile not in PROFILES:
            raise ConfigError(f'unknown profile {self.profile!r}; '
                              f'choose one of {", ".join(PROFILES)}')
        check_control_period(self.profile, self.control_period)
        check_accel_limits(self.accel_limits)
        if (self.load_change_time is None) != (self.loaded_theta is None):
            raise ConfigError('load_change_time and loaded_theta go together: set both or none')
        if self.load_change_time is not None:
            if not (_is_time(self.load_change_time) and self.load_change_time >= 0.0):
                raise ConfigError(f'load_change_time must be >= 0 s, '
                                  f'got {self.load_change_time!r}')
            if not isinstance(self.loaded_theta, Theta):
                raise ConfigError(f'loaded_theta must be a Theta, got {self.loaded_theta!r}')
        self.schedules()

    def schedules(self) -> tuple[list[tuple[float, Theta]], list[tuple[float, Disturbance]],
                                 list[tuple[float, bool]]]:
        """Return the theta, disturbance and Sw1 schedules, checked (ConfigError if not)."""
        theta, dist, sw1, _ = self.all_schedules()
        return theta, dist, sw1

    def all_schedules(self) -> tuple[list[tuple[float, Theta]],
                                     list[tuple[float, Disturbance]],
                                     list[tuple[float, bool]], list[tuple[float, float]]]:
        """Return the theta, disturbance, Sw1 and payload schedules, checked."""
        d = self.duration
        theta = _check_schedule('theta_schedule', self.theta_schedule, Theta, 'a Theta', d)
        dist = _check_schedule('disturbance_schedule', self.disturbance_schedule, Disturbance,
                               'a Disturbance', d)
        sw1 = _check_schedule('sw1_schedule', self.sw1_schedule, (bool, np.bool_),
                              'True (on) or False (off)', d)
        if theta and self.load_change_time is not None:
            raise ConfigError('theta_schedule and load_change_time both change the robot: put '
                              'the payload change into theta_schedule')
        if sw1 and self.controller == 'kinematic':
            raise ConfigError('sw1_schedule needs a dynamic controller: with controller '
                              "'kinematic' Sw1 has nothing to switch to")
        payload = _check_schedule('payload_schedule', self.payload_schedule,
                                  (int, float, np.integer, np.floating), 'a payload in kg', d)
        for i, (t, kg) in enumerate(payload):
            if isinstance(kg, (bool, np.bool_)) or not (math.isfinite(kg) and kg >= 0.0):
                raise ConfigError(f'payload_schedule[{i}] at {t:g} s must be a payload in kg '
                                  f'>= 0, got {kg!r}')
        check_plant_fields(self.plant, theta_changes=bool(theta) or self.load_change_time
                           is not None, payload_changes=bool(payload),
                           options=bool(self.plant_options))
        return theta, dist, [(t, bool(on)) for t, on in sw1], [(t, float(kg))
                                                               for t, kg in payload]


@dataclass
class SimResult:
    """Time series of a run (one row per control instant) and its metrics."""

    t: np.ndarray
    pose: np.ndarray      # x, y, psi of the axle (ground truth)
    x: np.ndarray         # measured u, omega (as the odometry of the profile reports them)
    x_ref: np.ndarray     # kinematic controller's u_ref, omega_ref
    cmd: np.ndarray       # command sent to the robot
    h: np.ndarray         # point h (ground truth; the odometry's with error_frame odometry)
    h_ref: np.ndarray     # reference of point h
    error: np.ndarray     # |h_ref - h|
    sw1: np.ndarray       # Sw1 state at each instant
    S: np.ndarray         # sliding surface (nan while the SMNAC is out of the loop)
    g_hat: np.ndarray     # SMNAC g^ (nan elsewhere)
    weight_norm: np.ndarray
    finite: bool
    metrics: dict[str, Any]
    controller: Any = None             # the dynamic controller, when asked to keep it


class LoopStep:
    """
    One control instant as a :data:`Hook` sees it (one object, refilled at every instant).

    ``k``, ``t`` (s), the ``odometry`` the controllers read (a
    :class:`~smnac_ros.core.model.RobotState`, quantised by the profile), the trajectory's
    ``reference`` sample, the kinematic controller's ``x_ref``, Sw1's ``out`` (the command
    and the dynamic controller's output); and the loop's parts: the ``model`` (its ``state``
    is the ground truth at ``t``), the dynamic ``controller``, ``sw1`` and the ``drive`` (None
    without a transport delay or acceleration limits).
    """

    __slots__ = ('k', 't', 'odometry', 'reference', 'x_ref', 'out', 'model', 'controller',
                 'sw1', 'drive')

    def __init__(self, model: Plant, controller: Any, sw1: Sw1,
                 drive: Drive | None) -> None:
        """Hold the loop's parts; the per-instant fields are filled by :func:`simulate`."""
        self.k = 0
        self.t = 0.0
        self.odometry: Any = None
        self.reference: Any = None
        self.x_ref = (0.0, 0.0)
        self.out: Sw1Output | None = None
        self.model = model
        self.controller = controller
        self.sw1 = sw1
        self.drive = drive


#: called at every control instant once Sw1 has chosen the command and before the robot gets
#: it; a true return ends the run after this instant (its row is kept). Changes to the model,
#: the controller or Sw1 act from then on: a fault injected between two steps
Hook = Callable[[LoopStep], Any]


def _apply(model: Plant, plant: list[tuple[float, str, Any]], i: int,
           until: float) -> int:
    """Apply the plant changes from ``plant[i]`` due at ``until`` (s); return the next index."""
    while i < len(plant) and plant[i][0] <= until + _EPS:
        _, what, value = plant[i]
        if what == 'theta':
            model.theta = value
        elif what == 'payload':
            model.set_payload(value)  # type: ignore[union-attr]
        else:
            model.disturbance = value
        i += 1
    return i


def _advance(model: Plant, drive: Drive | None, plant: list[tuple[float, str, Any]],
             i: int, u1: float, u2: float, t: float, T: float, t_ns: int, T_ns: int) -> int:
    """
    Hold ``(u1, u2)`` from ``t`` over one period (through the drive), changing the plant on time.

    Returns the index of the next plant change (those strictly inside the period are applied
    at their times, the model integrated up to each).
    """
    end = t + T
    if drive is not None:
        drive.command(t_ns, u1, u2)
    cur, cur_ns = t, t_ns
    while i < len(plant) and plant[i][0] < end - _EPS:
        te = plant[i][0]
        if drive is not None:
            te_ns = to_ns(te)
            drive.advance(model, cur_ns, te_ns)
            cur_ns = te_ns
        else:
            model.step(u1, u2, te - cur)
        cur = te
        i = _apply(model, plant, i, te)
    if drive is not None:
        drive.advance(model, cur_ns, t_ns + T_ns)
    else:
        model.step(u1, u2, end - cur)
    return i


def simulate(scn: Scenario, keep_controller: bool = False, hook: Hook | None = None) -> SimResult:
    """
    Run the closed loop of ``scn``; never raises on divergence (``finite`` says).

    With ``keep_controller`` the result holds the dynamic controller (to save what it learned).
    ``hook`` is called at every control instant (:data:`Hook`); what it raises, and what the
    controllers raise, propagates.
    """
    scn.validate()
    theta_sched, dist_sched, sw1_sched, payload_sched = scn.all_schedules()
    model = make_plant(scn)
    kin = scn.kinematic or KinematicController(a=scn.a)
    dyn = make_controller(scn.controller, scn.nominal_theta, scn.smnac, scn.adapt,
                          scn.initial_state_file, scn.backend, **scn.controller_options)
    kinematic_only = scn.controller == 'kinematic'
    sw1 = Sw1(dyn, scn.blend_time, on=(scn.switch_at == 0.0 and not kinematic_only))
    T = scn.control_period
    T_ns = to_ns(T)
    n = int(math.floor(scn.duration / T + 1e-9)) + 1
    # the profile: odometry resolutions, and the drive's delay line when there is a delay
    res = profile_resolution(scn.profile)
    quantised = res != Resolution()
    delay = PROFILES[scn.profile]['transport_delay']
    # the offline loop sends a command every period: the watchdog never fires
    limits = check_accel_limits(scn.accel_limits)
    drive = (Drive(delay, cmd_timeout=max(0.5, 3.0 * T), accel_limits=limits)
             if delay > 0.0 or limits is not None else None)
    # Sw1's switchings (switch_at first at a tie), the plant's changes (stable in time order)
    toggles = [] if kinematic_only else sorted(
        ([(float(scn.switch_at), True)] if scn.switch_at else []) + sw1_sched,
        key=lambda e: e[0])
    plant = sorted([(t, 'theta', v) for t, v in theta_sched]
                   + [(t, 'disturbance', v) for t, v in dist_sched]
                   + [(t, 'payload', v) for t, v in payload_sched], key=lambda e: e[0])
    sw_i = pl_i = 0
    sw_next = toggles[0][0] - _EPS if toggles else math.inf
    pl_next = plant[0][0] - _EPS if plant else math.inf
    next_event = min(sw_next, pl_next)
    # a plain period (the model holds the command for T): no delay line and no plant change
    # before the next instant, i.e. while t < plain_until
    plain_until = pl_next - T + 2.0 * _EPS if drive is None else -math.inf
    view = LoopStep(model, dyn, sw1, drive) if hook is not None else None
    finite = True
    nan2 = (math.nan, math.nan)
    measure, sample, compute, step = model.measure, scn.trajectory.sample, kin.compute, sw1.step
    rows = []   # one tuple per control instant: plain floats, one array at the end
    append, model_step, a = rows.append, model.step, scn.a
    cos, sin = math.cos, math.sin
    # which of S, g^ and the weights' norm the controller's output carries, by its type
    carries: dict[type, tuple[bool, bool, bool]] = {}
    for k in range(n):
        t = k * T
        if t >= next_event:
            while sw_i < len(toggles) and t >= toggles[sw_i][0] - _EPS:
                sw1.set(toggles[sw_i][1], t)
                sw_i += 1
            sw_next = toggles[sw_i][0] - _EPS if sw_i < len(toggles) else math.inf
            if t >= pl_next:
                pl_i = _apply(model, plant, pl_i, t)
                pl_next = plant[pl_i][0] - _EPS if pl_i < len(plant) else math.inf
                if drive is None:
                    plain_until = pl_next - T + 2.0 * _EPS
            next_event = min(sw_next, pl_next)
        m = measure()
        if quantised:
            m = quantize_odometry(m, res)
        ref = sample(t)
        u_ref, w_ref, _, _ = compute(m.x, m.y, m.psi, ref.x, ref.y, ref.vx, ref.vy)
        out = step(t, (m.u, m.omega), (u_ref, w_ref))
        s = model.state
        sx, sy, spsi = s.x, s.y, s.psi
        hx, hy = sx + a * cos(spsi), sy + a * sin(spsi)  # point_h
        inner = out.inner
        if inner is None:
            S, g, wn = nan2, nan2, math.nan
        else:
            kind = type(inner)
            has = carries.get(kind)
            if has is None:
                has = carries[kind] = (hasattr(inner, 'S'), hasattr(inner, 'g_hat'),
                                       hasattr(inner, 'weight_norm'))
            S = inner.S if has[0] else nan2
            g = inner.g_hat if has[1] else nan2
            wn = inner.weight_norm if has[2] else math.nan
        u1, u2 = out.u1, out.u2
        append((t, sx, sy, spsi, m.u, m.omega, u_ref, w_ref, u1, u2,
                hx, hy, ref.x, ref.y, float(out.on), S[0], S[1], g[0], g[1], wn,
                m.x, m.y, m.psi))
        if view is not None:
            view.k, view.t, view.odometry, view.reference = k, t, m, ref
            view.x_ref, view.out = (u_ref, w_ref), out
            stop = hook(view)  # type: ignore[misc]
            if not all_finite(t, sx, sy, spsi, m.u, m.omega, u_ref, w_ref, u1, u2, hx, hy,
                              ref.x, ref.y):
                finite = False
                break
            if stop:
                break
        elif not all_finite(t, sx, sy, spsi, m.u, m.omega, u_ref, w_ref, u1, u2, hx, hy, ref.x,
                            ref.y):
            finite = False
            break
        if t < plain_until:
            model_step(u1, u2, T)
        else:
            pl_i = _advance(model, drive, plant, pl_i, u1, u2, t, T, k * T_ns, T_ns)
            pl_next = plant[pl_i][0] - _EPS if pl_i < len(plant) else math.inf
            next_event = min(sw_next, pl_next)
            if drive is None:
                plain_until = pl_next - T + 2.0 * _EPS
    rows = np.array(rows, dtype=float)
    switch_time = None if kinematic_only else scn.switch_at
    pose = rows[:, 20:23] if scn.error_frame == 'odometry' else rows[:, 1:4]
    ev = evaluate(rows[:, 0], pose, rows[:, 12:14], scn.a, cmd=rows[:, 8:10],
                  switch_time=switch_time, step_window=scn.blend_time + T)
    metrics = ev.metrics
    metrics['finite'] = bool(finite and metrics['finite'])
    return SimResult(t=rows[:, 0], pose=rows[:, 1:4], x=rows[:, 4:6], x_ref=rows[:, 6:8],
                     cmd=rows[:, 8:10], h=ev.h, h_ref=ev.h_ref, error=ev.error,
                     sw1=rows[:, 14] > 0.5, S=rows[:, 15:17], g_hat=rows[:, 17:19],
                     weight_norm=rows[:, 19], finite=metrics['finite'], metrics=metrics,
                     controller=dyn if keep_controller else None)
