"""
The simulated Pioneer's time: a plant (e.g. a :class:`PioneerModel`) behind a :class:`Drive`.

:class:`Simulator` is what ``pioneer_sim`` runs, without ROS: it keeps the sim time (integer
nanoseconds from 0), advances the model by the wall time between two ticks (real time) or by
one ``control_period`` per command (lockstep), pauses and resumes (also at ``pause_at``), and
decides what an incoming command is for (the step it belongs to, late, unmatched, held while
paused). The node publishes what it says and owns the clocks; every decision is here, with
unit tests that need no DDS.

Also: the parameters of ``pioneer_sim`` as core objects (:func:`plant_from`, :func:`model_from`,
:func:`wheelbase_from`, :func:`mujoco_from`, :func:`accel_limits_from`,
:func:`disturbance_from`, :meth:`Simulator.from_parameters`) and the odometry covariance of a
quantising, noisy sensor (:func:`odometry_variances`). ``plant`` chooses the robot
(:data:`SIM_PLANTS`: ``model``: Eqs. 1-2 with ``theta``; ``wheelbase``:
:class:`~smnac_ros.core.wheelbase.WheelBase`, not Eq. 2, with its ``payload``; ``mujoco``:
:class:`~smnac_ros.plants.mujoco_base.MujocoBase`, the same kind of base in the MuJoCo physics
engine, with its ``payload`` and the options ``mujoco.<name>`` of :data:`MUJOCO_OPTIONS`),
``max_linear_accel`` / ``max_angular_accel`` the firmware's setpoint ramp in front of the model
or the wheelbase (0: none; the MuJoCo base ramps in its own firmware, ``mujoco.trans_accel``,
``mujoco.rot_accel``).

References
----------
Rossomando, Soria, Carelli (2013), Eqs. 1-2 (the model the drive integrates).

"""

from __future__ import annotations

from dataclasses import dataclass
import enum
import math
from typing import Any, Mapping

from smnac_ros.core.drive import Drive, Resolution
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.model import Disturbance, parse_theta, PIONEER_2DX, PioneerModel
from smnac_ros.core.plants import check_plant_disturbance, Plant, plant_theta, PLANTS
from smnac_ros.core.stamps import NS, to_ns
from smnac_ros.core.wheelbase import WheelBase
from smnac_ros.plants.mujoco_base import MujocoBase, MujocoBaseParams

__all__ = [
    'Offer',
    'Resume',
    'Wait',
    'Tick',
    'StepCost',
    'Simulator',
    'accel_limits_from',
    'disturbance_from',
    'model_from',
    'plant_from',
    'wheelbase_from',
    'mujoco_from',
    'odometry_variances',
    'STARTUP_REPUBLISH',
    'SIM_PLANTS',
    'MUJOCO_OPTIONS',
]

#: how often (wall s) the lockstep sim repeats a step while it waits (at t = 0, or paused)
STARTUP_REPUBLISH = 0.2

#: the smallest variance an odometry covariance reports (so that no axis looks exact)
MIN_VARIANCE = 1e-6


class Offer(enum.Enum):
    """What :meth:`Simulator.offer` did with a command."""

    #: real time: the command was sent to the drive at the current sim time
    SENT = 'sent'
    #: lockstep, no step is waiting (paused by ``pause_at`` before publishing it): dropped
    IGNORED = 'ignored'
    #: lockstep, stamped before the step that waits: dropped, counted ``late_commands``
    LATE = 'late'
    #: lockstep, stamped after the step that waits: dropped, counted ``unmatched_commands``
    UNMATCHED = 'unmatched'
    #: lockstep, paused: kept, applied to the waiting step on resume
    HELD = 'held'
    #: lockstep: it is the waiting step's command: advance with it (:meth:`Simulator.step`)
    STEP = 'step'


class Resume(enum.Enum):
    """What the node has to do after :meth:`Simulator.resume`."""

    NOTHING = 'nothing'
    #: lockstep, paused by ``pause_at``: the odometry of the current step is still to come
    PUBLISH_STEP = 'publish step'
    #: lockstep: a command was held while paused; step with :meth:`Simulator.take_held`
    STEP_HELD = 'step held'


class Wait(enum.Enum):
    """What the lockstep sim does on its timer while it waits for a command."""

    NOTHING = 'nothing'
    #: repeat the waiting step's messages (lost messages, late subscribers)
    REPEAT = 'repeat'
    #: no command within ``lockstep_timeout``: advance with the last command, counted
    TIMEOUT = 'timeout'


@dataclass(frozen=True)
class Tick:
    """What one real-time tick did: ``paused`` it reached ``pause_at``; ``overrun`` > 1 s."""

    paused: bool = False
    overrun: bool = False


class StepCost:
    """
    What advancing the plant costs: wall time per step against the sim time it covered.

    The node reads a monotonic clock around each :meth:`Simulator.tick` or
    :meth:`Simulator.step` and calls :meth:`add`; :meth:`figures` is what its diagnostics
    report. A ``load`` below 1 keeps real time (the plant alone; DDS and the node's own work
    come on top).
    """

    def __init__(self) -> None:
        """Start with no step."""
        self.steps = 0
        self.wall_ns = 0
        self.sim_ns = 0
        self.max_wall_ns = 0

    def add(self, wall_ns: int, sim_ns: int) -> None:
        """Count one step that took ``wall_ns`` and advanced the sim time by ``sim_ns``."""
        self.steps += 1
        self.wall_ns += int(wall_ns)
        self.sim_ns += max(int(sim_ns), 0)
        self.max_wall_ns = max(self.max_wall_ns, int(wall_ns))

    def figures(self) -> dict[str, float]:
        """
        Return ``step_wall_ms_mean``, ``step_wall_ms_max`` and ``load`` (wall / sim time).

        Empty before the first step; ``load`` only once the sim time advanced.
        """
        if not self.steps:
            return {}
        out = {'step_wall_ms_mean': self.wall_ns / self.steps / 1e6,
               'step_wall_ms_max': self.max_wall_ns / 1e6}
        if self.sim_ns:
            out['load'] = self.wall_ns / self.sim_ns
        return out


def _numbers(values: Any, n: int, name: str) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ConfigError(f'{name} must be {n} numbers, got {values!r}') from None
    if len(out) != n or not all(math.isfinite(v) for v in out):
        raise ConfigError(f'{name} must be {n} finite numbers, got {list(out)}')
    return out


def disturbance_from(values: Mapping[str, Any]) -> Disturbance:
    """
    Return the :class:`Disturbance` of ``delta_r``, ``delta_x`` and the two noise parameters.

    Raises
    ------
    ConfigError
        a pair is not two finite numbers, or a standard deviation is negative.

    """
    return Disturbance(delta_r=_numbers(values['delta_r'], 2, 'delta_r'),
                       delta_x=_numbers(values['delta_x'], 2, 'delta_x'),
                       process_std=_numbers(values['process_noise_std'], 2,
                                            'process_noise_std'),
                       velocity_noise_std=_numbers(values['velocity_noise_std'], 2,
                                                   'velocity_noise_std'))


def model_from(values: Mapping[str, Any]) -> PioneerModel:
    """
    Return the validated :class:`PioneerModel` of ``pioneer_sim``'s parameters, at its pose.

    ``load_change_time`` < 0 means no payload change (``loaded_theta`` is then not read).

    Raises
    ------
    ConfigError
        an invalid theta, loaded_theta, speed limit, step, disturbance or initial pose.

    """
    theta = parse_theta(values['theta'], 'theta')
    loaded = None
    change = values['load_change_time']
    if change >= 0.0:
        loaded = parse_theta(values['loaded_theta'], 'loaded_theta')
    model = PioneerModel(theta=theta, a=values['a'], max_linear_speed=values['max_linear_speed'],
                         max_angular_speed=values['max_angular_speed'],
                         internal_step=values['internal_step'],
                         disturbance=disturbance_from(values),
                         load_change_time=change if loaded is not None else None,
                         loaded_theta=loaded, seed=values['seed'])
    model.reset(*_numbers(values['initial_pose'], 3, 'initial_pose'))
    return model


def _payload_of(values: Mapping[str, Any], plant: str, base: str) -> tuple[float, float]:
    """
    Return ``(payload, payload_change_time)`` of a plant with a mass and no theta.

    Refuses what only the model plant has: a ``load_change_time`` or a ``theta`` other than
    the default (``plant`` and ``base`` name the plant in the message), and a change time that
    is not finite.
    """
    if values['load_change_time'] >= 0.0:
        raise ConfigError(f'plant {plant} has no theta: load_change_time is the model '
                          "plant's payload change; use payload and payload_change_time")
    if parse_theta(values['theta'], 'theta') != PIONEER_2DX:
        raise ConfigError(f'plant {plant} has no theta (it is not Eq. 2): leave theta at its '
                          f'default, give {base} a payload')
    change = float(values.get('payload_change_time', -1.0))
    if not math.isfinite(change):
        raise ConfigError(f'payload_change_time must be a finite number, got {change}')
    return float(values.get('payload', 0.0)), change


def wheelbase_from(values: Mapping[str, Any]) -> WheelBase:
    """
    Return the validated :class:`WheelBase` of ``pioneer_sim``'s parameters, at its pose.

    ``payload`` (kg) is carried from the start, or from ``payload_change_time`` when that is
    >= 0; the model's ``theta``, ``loaded_theta``, ``load_change_time`` and ``internal_step``
    are not the wheelbase's (it steps its PI loops at 1 ms).

    Raises
    ------
    ConfigError
        a payload change of theta (``load_change_time`` >= 0) or a ``theta`` other than the
        default, an invalid payload, speed limit, disturbance or initial pose.

    """
    payload, change = _payload_of(values, 'wheelbase', 'the wheelbase')
    load: dict[str, Any] = {'payload': payload}
    if change >= 0.0:
        load = {'payload': 0.0, 'payload_change_time': change, 'loaded_payload': payload}
    wb = WheelBase(a=values['a'], max_linear_speed=values['max_linear_speed'],
                   max_angular_speed=values['max_angular_speed'],
                   disturbance=disturbance_from(values), seed=values['seed'], **load)
    wb.reset(*_numbers(values['initial_pose'], 3, 'initial_pose'))
    return wb


#: the plants pioneer_sim hosts: every plant of the registry
SIM_PLANTS = tuple(PLANTS)

#: the fields of :class:`~smnac_ros.plants.mujoco_base.MujocoBaseParams` that pioneer_sim
#: takes, as the parameters ``mujoco.<field>`` (the same names as the offline loop's
#: ``plant_options``); the other fields keep their defaults
MUJOCO_OPTIONS = ('kp', 'ki', 'torque_limit', 'trans_accel', 'rot_accel')


def mujoco_from(values: Mapping[str, Any]) -> MujocoBase:
    """
    Return the validated :class:`MujocoBase` of ``pioneer_sim``'s parameters, at its pose.

    ``payload`` (kg) is carried from the start, or from ``payload_change_time`` when that is
    >= 0 (the base's ``payload_schedule``); ``mujoco.<field>`` (:data:`MUJOCO_OPTIONS`) are
    the fields of :class:`MujocoBaseParams`, absent ones its defaults. The base ramps the
    command in its own firmware (``mujoco.trans_accel``, ``mujoco.rot_accel``), so the
    drive's ramp ``max_linear_accel`` / ``max_angular_accel`` must stay 0; the model's
    ``theta``, ``loaded_theta``, ``load_change_time`` and ``internal_step`` are not the base's
    (MuJoCo steps at 1 ms, the firmware at 5 ms).

    Raises
    ------
    ConfigError
        mujoco is not installed (one line: ``pip install mujoco``), a payload change of theta
        or a ``theta`` other than the default, a drive ramp, an invalid option, payload,
        disturbance (a slip ``delta_r``) or initial pose.

    """
    payload, change = _payload_of(values, 'mujoco', 'the base')
    if accel_limits_from(values) is not None:
        raise ConfigError('plant mujoco ramps the command in its own firmware '
                          '(mujoco.trans_accel, mujoco.rot_accel): leave max_linear_accel '
                          'and max_angular_accel at 0')
    options = {}
    for name in MUJOCO_OPTIONS:
        key = f'mujoco.{name}'
        if key in values:
            options[name] = float(values[key])
    params = MujocoBaseParams(**options)
    load: dict[str, Any] = {'payload': payload}
    if change >= 0.0:
        load = {'payload': 0.0, 'payload_schedule': [(change, payload)]}
    base = MujocoBase(params, a=values['a'], max_linear_speed=values['max_linear_speed'],
                      max_angular_speed=values['max_angular_speed'],
                      disturbance=disturbance_from(values), seed=values['seed'], **load)
    base.reset(*_numbers(values['initial_pose'], 3, 'initial_pose'))
    return base


def plant_from(values: Mapping[str, Any]) -> Plant:
    """Return the plant ``plant`` names (default ``model``: :func:`model_from`), validated."""
    name = values.get('plant', 'model')
    if name not in SIM_PLANTS:
        raise ConfigError(f'parameter plant must be one of {", ".join(SIM_PLANTS)}, '
                          f'got {name!r}')
    if name == 'model':
        if float(values.get('payload', 0.0)) != 0.0:
            raise ConfigError('payload (kg) needs plant wheelbase or mujoco: plant model '
                              'changes by load_change_time and loaded_theta')
        return model_from(values)
    if name == 'mujoco':
        return mujoco_from(values)
    return wheelbase_from(values)


def accel_limits_from(values: Mapping[str, Any]) -> tuple[float, float] | None:
    """
    Return the firmware ramp of ``max_linear_accel``, ``max_angular_accel`` (0: no limit).

    None when both are 0 (or absent): no limiter, the plant gets the commands themselves.
    """
    lin = float(values.get('max_linear_accel', 0.0))
    ang = float(values.get('max_angular_accel', 0.0))
    for name, v in (('max_linear_accel', lin), ('max_angular_accel', ang)):
        if not (math.isfinite(v) and v >= 0.0):
            raise ConfigError(f'{name} must be a number >= 0 (0: no limit), got {v}')
    if lin == 0.0 and ang == 0.0:
        return None
    return (lin or math.inf, ang or math.inf)


def odometry_variances(res: Resolution, velocity_noise_std: tuple[float, float]
                       ) -> tuple[tuple[float, float, float], tuple[float, float]]:
    """
    Return ``((var x, var y, var yaw), (var u, var omega))`` of the odometry a sim reports.

    Rounding to a step ``q`` adds a uniform error of variance ``q^2 / 12``; the velocity noise
    adds ``std^2``; each variance is at least :data:`MIN_VARIANCE`.
    """
    su, sw = velocity_noise_std
    pose = (max(res.position ** 2 / 12.0, MIN_VARIANCE),) * 2 + (
        max(res.yaw ** 2 / 12.0, MIN_VARIANCE),)
    twist = (max(su * su + res.linear_velocity ** 2 / 12.0, MIN_VARIANCE),
             max(sw * sw + res.angular_velocity ** 2 / 12.0, MIN_VARIANCE))
    return pose, twist  # type: ignore[return-value]


def _pause_at_ns(pause_at: float) -> int | None:
    if not math.isfinite(pause_at):
        raise ConfigError(f'pause_at must be a finite number of seconds, got {pause_at}')
    return to_ns(pause_at) if pause_at >= 0.0 else None


def _check_timeout(lockstep_timeout: float) -> float:
    if not (math.isfinite(lockstep_timeout) and lockstep_timeout > 0.0):
        raise ConfigError(f'lockstep_timeout must be a positive number of seconds, '
                          f'got {lockstep_timeout}')
    return float(lockstep_timeout)


class Simulator:
    """
    Sim time, pause and stepping of a plant (e.g. :class:`PioneerModel`) behind a :class:`Drive`.

    Real time: :meth:`tick` advances the model by the wall time since the last tick and
    :meth:`offer` sends a command at the current sim time. Lockstep: the step at
    :attr:`awaiting` (set by :meth:`await_step` when its odometry is published) waits for its
    command; :meth:`offer` advances it by one ``period_ns`` with a matching command,
    :meth:`wait` says when to repeat it or give up waiting. Times are integer nanoseconds, wall
    times those of a monotonic clock the caller reads.
    """

    def __init__(self, model: Plant, drive: Drive, *, lockstep: bool = False,
                 period_ns: int = NS // 10, lockstep_timeout: float = 1.0,
                 paused: bool = False, pause_at: float = -1.0, wall_ns: int = 0) -> None:
        """
        Start at sim time 0 (paused or not); ``pause_at`` < 0: never pause by time.

        Raises
        ------
        ConfigError
            ``period_ns`` <= 0, in lockstep a transport delay not below the period, a
            ``lockstep_timeout`` that is not a positive number, a non-finite ``pause_at``.

        """
        if int(period_ns) <= 0:
            raise ConfigError(f'control_period must be positive, got {period_ns} ns')
        self.model = model
        self.drive = drive
        self.lockstep = bool(lockstep)
        self.period_ns = int(period_ns)
        self.check_delay(drive.delay_ns / NS)
        self.lockstep_timeout = _check_timeout(lockstep_timeout)
        self._pause_at_ns = _pause_at_ns(pause_at)
        #: sim time (ns since the start)
        self.t_ns = 0
        #: steps (lockstep) or ticks that advanced the model
        self.steps = 0
        self.paused = bool(paused)
        #: lockstep: a first command has arrived (until then the sim waits at t = 0)
        self.started = False
        #: lockstep: stamp of the step whose command is awaited (None: none published)
        self.awaiting: int | None = None
        self._held: tuple[float, float] | None = None
        self._wall_ns = int(wall_ns)
        self._theta_sent: tuple[float, ...] | None = None

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any], wall_ns: int = 0) -> Simulator:
        """
        Return the simulator ``pioneer_sim``'s parameter values describe.

        Raises
        ------
        ConfigError
            an invalid plant, drive or timing parameter; lockstep without publish_clock; in
            lockstep a transport_delay not below control_period.

        """
        model = plant_from(values)
        drive = Drive(values['transport_delay'], values['cmd_timeout'],
                      accel_limits=accel_limits_from(values))
        lockstep = bool(values['lockstep'])
        if lockstep and not values['publish_clock']:
            raise ConfigError('lockstep needs publish_clock: true (in lockstep the sim drives '
                              'the clock of the whole graph)')
        period_ns = to_ns(values['control_period'])
        if lockstep and drive.delay_ns >= period_ns:
            raise ConfigError(f'transport_delay ({values["transport_delay"]} s) must be below '
                              f'control_period ({values["control_period"]} s) in lockstep')
        return cls(model, drive, lockstep=lockstep, period_ns=period_ns,
                   lockstep_timeout=values['lockstep_timeout'],
                   paused=bool(values['start_paused']), pause_at=values['pause_at'],
                   wall_ns=wall_ns)

    # -- parameters ----------------------------------------------------------------------------

    def check_delay(self, transport_delay: float) -> None:
        """Raise ConfigError if ``transport_delay`` (s) is not below the lockstep period."""
        if self.lockstep and to_ns(transport_delay) >= self.period_ns:
            raise ConfigError('transport_delay must stay below control_period in lockstep')

    def check_update(self, values: Mapping[str, Any]) -> None:
        """Raise ConfigError unless the runtime parameters ``values`` are valid together."""
        check_plant_disturbance(self.model, disturbance_from(values))
        Drive(values['transport_delay'], values['cmd_timeout'])
        self.check_delay(values['transport_delay'])
        _check_timeout(values['lockstep_timeout'])
        _pause_at_ns(values['pause_at'])

    def update(self, values: Mapping[str, Any]) -> None:
        """Apply the runtime parameters ``values`` (checked first; ConfigError changes nothing)."""
        self.check_update(values)
        self.model.disturbance = disturbance_from(values)
        self.drive.configure(values['transport_delay'], values['cmd_timeout'])
        self.lockstep_timeout = float(values['lockstep_timeout'])
        self._pause_at_ns = _pause_at_ns(values['pause_at'])

    # -- real time -----------------------------------------------------------------------------

    def now(self, wall_ns: int) -> int:
        """Return the sim time at ``wall_ns`` (real time; it stands still while paused)."""
        if self.paused:
            return self.t_ns
        return self.t_ns + int(wall_ns) - self._wall_ns

    def tick(self, wall_ns: int) -> Tick:
        """
        Real time: advance the model to the sim time at ``wall_ns`` (not while paused).

        At ``pause_at`` the sim stops there (:attr:`paused` becomes True); an interval longer
        than 1 s is an overrun (the model still integrates it, in internal steps).
        """
        tick = Tick()
        if not self.paused:
            now = self.t_ns + int(wall_ns) - self._wall_ns
            if self._pause_at_ns is not None and now >= self._pause_at_ns:
                now = max(self._pause_at_ns, self.t_ns)
                self._pause_at_ns = None
                self.paused = True
            tick = Tick(paused=self.paused, overrun=now - self.t_ns > NS)
            self.drive.advance(self.model, self.t_ns, now)
            self.t_ns = now
            self.steps += 1
        self._wall_ns = int(wall_ns)
        return tick

    # -- commands ------------------------------------------------------------------------------

    def offer(self, u1: float, u2: float, stamp_ns: int | None, wall_ns: int) -> Offer:
        """
        Take a validated command ``(u1, u2)``; ``stamp_ns`` is its stamp (None: plain Twist).

        Real time: sent to the drive now. Lockstep: a stamped command belongs to the step with
        its stamp; a matching (or unstamped) command is for the waiting step (the caller
        steps with it), or is held while paused.
        """
        if not self.lockstep:
            self.drive.command(self.now(wall_ns), u1, u2)
            return Offer.SENT
        if self.awaiting is None:
            return Offer.IGNORED
        if stamp_ns is not None:
            if stamp_ns < self.awaiting:
                return Offer.LATE
            if stamp_ns > self.awaiting:
                return Offer.UNMATCHED
        if self.paused:
            self._held = (u1, u2)
            self.started = True
            return Offer.HELD
        return Offer.STEP

    def step(self, cmd: tuple[float, float] | None) -> bool:
        """
        Lockstep: apply the current step's command (None: keep the last), advance one period.

        Return True when the new time reached ``pause_at``: the sim is paused and no step is
        awaited (its odometry comes on resume); else False: publish the step, then
        :meth:`await_step`.
        """
        t0 = self.t_ns
        if cmd is not None:
            self.drive.command(t0, *cmd)
            self.started = True
        self.drive.advance(self.model, t0, t0 + self.period_ns)
        self.t_ns = t0 + self.period_ns
        self.steps += 1
        self.awaiting = None
        if self._pause_at_ns is not None and self.t_ns >= self._pause_at_ns:
            self._pause_at_ns = None
            self.paused = True
            return True
        return False

    def await_step(self) -> int:
        """Lockstep: mark the current step as published; return its stamp (ns)."""
        self.awaiting = self.t_ns
        return self.t_ns

    def wait(self, waited: float) -> Wait:
        """Lockstep: what to do ``waited`` wall seconds after the last publication."""
        if not self.started or self.paused:
            if waited >= STARTUP_REPUBLISH and self.awaiting is not None:
                return Wait.REPEAT
            return Wait.NOTHING
        if waited >= self.lockstep_timeout:
            return Wait.TIMEOUT
        return Wait.NOTHING

    # -- pause ---------------------------------------------------------------------------------

    def pause(self) -> None:
        """Stop the sim time."""
        self.paused = True

    def resume(self, wall_ns: int) -> Resume:
        """Let the sim time run again from ``wall_ns``; return what the node has to do."""
        self.paused = False
        if not self.lockstep:
            self._wall_ns = int(wall_ns)
            return Resume.NOTHING
        if self.awaiting is None:
            return Resume.PUBLISH_STEP
        if self._held is not None:
            return Resume.STEP_HELD
        return Resume.NOTHING

    def take_held(self) -> tuple[float, float] | None:
        """Return the command held while paused (and forget it)."""
        held, self._held = self._held, None
        return held

    # -- the robot's parameters ----------------------------------------------------------------

    def theta_change(self) -> tuple[float, ...] | None:
        """
        Return theta1..theta6 in force if they differ from the last returned, else None.

        A plant without theta (the wheelbase) never returns one.
        """
        active = plant_theta(self.model)
        if active is None:
            return None
        theta = tuple(float(v) for v in active.as_tuple())
        if theta == self._theta_sent:
            return None
        self._theta_sent = theta
        return theta

    @property
    def theta_announced(self) -> bool:
        """Return True once :meth:`theta_change` has returned a theta."""
        return self._theta_sent is not None
