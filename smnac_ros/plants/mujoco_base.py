"""
A differential-drive base simulated by MuJoCo: a plant nobody wrote as Eq. 2.

The robot (MJCF in :func:`mjcf`; 10.1 kg in all): a 9 kg chassis box whose body frame sits at
the axle centre, two wheels of 0.195 m diameter on a 0.33 m track, each on a hinge driven by a
torque motor with a torque limit (``ctrlrange``), and a passive caster (a sphere fixed under
the tail of the chassis, low friction, ``priority`` so that its friction wins the contact with
the floor), on a plane of friction 1. Each wheel is a cylinder (its mass and inertia) that
touches the floor through a sphere of the wheel's radius: one contact point, as a narrow tyre
has. A cylinder's collision gives two contact points 4 cm apart whose scrubbing made the base
spin in place at 0.81 rad/s at the torque limit for a 1 rad/s command; the sphere turns it at
1.00 rad/s with 0.05 N m. The friction cone is elliptic: MuJoCo's default pyramid is not
isotropic, and on it the base drove straight only along the world's axes (3.7 mrad of heading
lost in 10 s at 0.3 m/s on a heading of 0.5 rad). The contact's softness (about 1 mm) makes the
rolling radius a little smaller than the wheel's: the odometry reads about 0.5 % fast, as on a
real tyre.

What a Pioneer's firmware does, in Python at the servo rate ``servo_period`` (5 ms, the
Pioneer's PID cycle; MuJoCo steps at ``timestep`` = 1 ms, ``servo_period / timestep`` steps
per servo tick):

- the velocity command ``(u1, u2)`` is clipped to ``max_linear_speed`` / ``max_angular_speed``
  and becomes the setpoint through the acceleration limits (TransAccel ``trans_accel``,
  0.3 m/s^2, RotAccel ``rot_accel``, 100 deg/s^2): the setpoint moves towards the command by at
  most ``limit * servo_period`` per tick, speeding up and slowing down alike;
- per wheel a PI loop on the wheel's joint velocity, the torque clipped to ``torque_limit``
  (conditional integration: while the torque is clipped the integrator only moves back
  towards the range, so it does not wind up);
- odometry as a Pioneer computes it: ``u = r (wR + wL) / 2``, ``omega = r (wR - wL) / track``
  from the wheel joint velocities ``wR``, ``wL`` (rad/s), the pose dead-reckoned from the wheel
  angles' increments at every servo tick. :meth:`MujocoBase.measure` returns it (with the
  odometry noise of ``disturbance.velocity_noise_std``; ``odometry_pose='truth'`` reports the
  true pose instead); :attr:`MujocoBase.state` is the ground
  truth of the chassis body (axle centre pose, forward speed, yaw rate).

A payload (:attr:`MujocoBase.payload`, kg, changeable mid-run, or ``payload_schedule``) is a
mass added to the chassis body (``model.body_mass``, its inertia scaled with it: the load is
spread like the chassis), followed by ``mj_setConst`` on a scratch ``MjData`` so that MuJoCo's
derived constants (subtree masses, inverse weights) follow.

The interface is the part of :class:`~smnac_ros.core.model.PioneerModel` that the offline
loop (:mod:`smnac_ros.core.loop`), :class:`~smnac_ros.core.drive.Drive` and the simulator use:
``reset``, ``step``, ``measure``, ``state``, ``h``, ``a``, ``saturate``, the speed limits,
``disturbance``, ``theta`` and ``active_theta``. ``theta`` does not apply (the dynamics are
MuJoCo's): reading or setting it (or ``active_theta``) raises a ConfigError, and so does a
disturbance with a slip ``delta_r`` (Eq. 1's term has no place in a rigid-body model).
``delta_x`` and ``process_std`` become a force along the heading and a yaw torque on the
chassis (the mass and yaw inertia times the acceleration).

MuJoCo is imported on first use: without it this module imports, and building a
:class:`MujocoBase` raises ConfigError ("the mujoco plant needs `pip install mujoco`").
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import importlib
import math
from typing import Any, Sequence

import numpy as np

from smnac_ros.core.errors import ConfigError
from smnac_ros.core.model import Disturbance, RobotState, SimulatedBase

__all__ = ['MujocoBase', 'MujocoBaseParams', 'check_disturbance', 'mjcf', 'mujoco_available',
           'MISSING_MUJOCO', 'ODOMETRY_POSES']

#: the message of the ConfigError raised when mujoco cannot be imported
MISSING_MUJOCO = ('the mujoco plant needs `pip install mujoco` (or the smnac_ros[mujoco] '
                  'extra)')

#: where :meth:`MujocoBase.measure` takes the pose from: the wheels' dead reckoning (as a
#: Pioneer; it drifts from the truth, e.g. 26 mm over the 80 s figure eight from the rolling
#: radius' 0.5 %), or the ground truth (as PioneerModel: only the dynamics differ)
ODOMETRY_POSES = ('dead_reckoning', 'truth')

_mujoco: Any = None


def _import_mujoco() -> Any:
    """Return the mujoco module, importing it on first use; ConfigError when it is missing."""
    global _mujoco
    if _mujoco is None:
        try:
            _mujoco = importlib.import_module('mujoco')
        except ImportError as exc:
            raise ConfigError(f'{MISSING_MUJOCO}: {exc}') from None
    return _mujoco


def mujoco_available() -> bool:
    """Tell whether mujoco can be imported here."""
    try:
        _import_mujoco()
    except ConfigError:
        return False
    return True


@dataclass(frozen=True)
class MujocoBaseParams:
    """
    The base's build and its firmware's settings (SI units; angles of limits in rad).

    The PI gains act on wheel speeds in rad/s and give torques in N m. With the chassis' mass
    reflected to a wheel (about ``m r^2 / 2`` = 0.047 kg m^2 for 9 kg), ``kp`` = 1 N m s/rad
    gives a wheel loop of about 20 rad/s bandwidth; ``ki`` = 10 N m/rad removes the steady
    error of rolling and bearing friction. ``torque_limit`` = 0.4 N m per wheel lets the empty
    base accelerate at about 0.8 m/s^2 and with +10 kg at about 0.4 m/s^2: above the firmware's
    0.3 m/s^2 in both, with little margin for the PI's corrections once loaded.
    """

    chassis_mass: float = 9.0
    wheel_mass: float = 0.5
    caster_mass: float = 0.1
    wheel_diameter: float = 0.195
    wheel_width: float = 0.04
    track: float = 0.33
    caster_radius: float = 0.025
    #: caster's distance behind the axle (m)
    caster_offset: float = 0.19
    torque_limit: float = 0.4
    kp: float = 1.0
    ki: float = 10.0
    #: firmware acceleration limit of the linear velocity setpoint (m/s^2)
    trans_accel: float = 0.3
    #: firmware acceleration limit of the angular velocity setpoint (rad/s^2, 100 deg/s^2)
    rot_accel: float = math.radians(100.0)
    servo_period: float = 0.005
    timestep: float = 0.001
    floor_friction: float = 1.0
    wheel_friction: float = 1.0
    caster_friction: float = 0.02
    #: viscous friction of each wheel's bearing and gearbox (N m s/rad)
    wheel_damping: float = 0.005

    def __post_init__(self) -> None:
        """Reject a value that is not a positive finite number, or a servo period off-grid."""
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ConfigError(f'mujoco base {f.name} must be a finite number >= 0, got {v!r}')
            if v == 0.0 and f.name not in ('ki', 'wheel_damping', 'caster_friction'):
                raise ConfigError(f'mujoco base {f.name} must be > 0, got {v!r}')
        ratio = self.servo_period / self.timestep
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError(f'servo_period ({self.servo_period:g} s) must be a whole multiple '
                              f'of the MuJoCo timestep ({self.timestep:g} s)')
        if self.timestep > 0.005:
            raise ConfigError(f'timestep must be <= 0.005 s for stable wheel contacts, '
                              f'got {self.timestep:g}')

    @property
    def wheel_radius(self) -> float:
        """Return the wheel radius (m)."""
        return 0.5 * self.wheel_diameter


def mjcf(p: MujocoBaseParams) -> str:
    """Return the MJCF of the base built to ``p``: chassis body frame at the axle centre."""
    r, half = p.wheel_radius, 0.5 * p.track
    cz = -(r - p.caster_radius)
    return f"""
<mujoco model="smnac_diff_drive">
  <compiler angle="radian"/>
  <option timestep="{p.timestep!r}" integrator="implicitfast" cone="elliptic"/>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" friction="{p.floor_friction!r} 0.005 0.0001"/>
    <body name="chassis" pos="0 0 {r!r}">
      <freejoint name="root"/>
      <geom name="chassis" type="box" size="0.2 0.12 0.06" pos="-0.04 0 0.05"
            mass="{p.chassis_mass!r}" contype="0" conaffinity="0"/>
      <geom name="caster" type="sphere" size="{p.caster_radius!r}"
            pos="{-p.caster_offset!r} 0 {cz!r}" mass="{p.caster_mass!r}"
            friction="{p.caster_friction!r} 0 0" priority="1"/>
      <body name="left_wheel" pos="0 {half!r} 0">
        <joint name="left" type="hinge" axis="0 1 0" damping="{p.wheel_damping!r}"/>
        <geom name="left_tyre" type="cylinder" size="{r!r} {0.5 * p.wheel_width!r}"
              zaxis="0 1 0" mass="{p.wheel_mass!r}" contype="0" conaffinity="0"/>
        <geom name="left_contact" type="sphere" size="{r!r}" mass="0"
              friction="{p.wheel_friction!r} 0.005 0.0001"/>
      </body>
      <body name="right_wheel" pos="0 {-half!r} 0">
        <joint name="right" type="hinge" axis="0 1 0" damping="{p.wheel_damping!r}"/>
        <geom name="right_tyre" type="cylinder" size="{r!r} {0.5 * p.wheel_width!r}"
              zaxis="0 1 0" mass="{p.wheel_mass!r}" contype="0" conaffinity="0"/>
        <geom name="right_contact" type="sphere" size="{r!r}" mass="0"
              friction="{p.wheel_friction!r} 0.005 0.0001"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="left" joint="left" gear="1" ctrllimited="true"
           ctrlrange="{-p.torque_limit!r} {p.torque_limit!r}"/>
    <motor name="right" joint="right" gear="1" ctrllimited="true"
           ctrlrange="{-p.torque_limit!r} {p.torque_limit!r}"/>
  </actuator>
</mujoco>
"""


def check_disturbance(value: Any) -> Disturbance:
    """Return ``value`` if the base can take it (a Disturbance, no delta_r); else ConfigError."""
    if not isinstance(value, Disturbance):
        raise ConfigError(f'disturbance must be a Disturbance, got {value!r}')
    if value.delta_r != (0.0, 0.0):
        raise ConfigError(f'the mujoco plant has no slip term delta_r (Eq. 1): its wheels roll '
                          f'on MuJoCo contacts; got delta_r = {value.delta_r}')
    return value


def _check_payload(kg: Any) -> float:
    if not (isinstance(kg, (int, float, np.integer, np.floating))
            and not isinstance(kg, bool) and math.isfinite(kg) and kg >= 0.0):
        raise ConfigError(f'payload must be a mass >= 0 kg, got {kg!r}')
    return float(kg)


class MujocoBase(SimulatedBase):
    """
    The MuJoCo differential-drive base behind the interface of ``PioneerModel``.

    ``a`` is the distance of point h ahead of the axle; ``max_linear_speed`` /
    ``max_angular_speed`` clip the commands as the firmware does; ``disturbance`` as in
    :class:`~smnac_ros.core.model.Disturbance` (no ``delta_r``); ``seed`` seeds the odometry
    noise and the process disturbance; ``payload`` (kg) is on the chassis from the start and
    ``payload_schedule`` ``[(time, kg), ...]`` (in time order) sets it from the first servo tick
    at or after each time. A command holds from the first servo tick at or after the time it
    is given: :meth:`step` runs ``round(duration / servo_period)`` ticks, carrying the rounding.
    ``odometry_pose`` (:data:`ODOMETRY_POSES`): the pose :meth:`measure` reports.
    """

    def __init__(self, params: MujocoBaseParams | None = None, *, a: float = 0.2,
                 max_linear_speed: float = 0.75, max_angular_speed: float = 1.75,
                 disturbance: Disturbance | None = None, seed: int | None = 0,
                 payload: float = 0.0,
                 payload_schedule: Sequence[tuple[float, float]] = (),
                 odometry_pose: str = 'dead_reckoning') -> None:
        """Build the model; ConfigError for a bad value or when mujoco is missing."""
        if odometry_pose not in ODOMETRY_POSES:
            raise ConfigError(f'odometry_pose must be one of {", ".join(ODOMETRY_POSES)}, '
                              f'got {odometry_pose!r}')
        self.odometry_pose = odometry_pose
        mj = _import_mujoco()
        self.params = params if params is not None else MujocoBaseParams()
        if not isinstance(self.params, MujocoBaseParams):
            raise ConfigError(f'params must be MujocoBaseParams, got {params!r}')
        for name, value in (('a', a), ('max_linear_speed', max_linear_speed),
                            ('max_angular_speed', max_angular_speed)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ConfigError(f'{name} must be a positive number, got {value!r}')
        self.a = float(a)
        self.max_linear_speed = float(max_linear_speed)
        self.max_angular_speed = float(max_angular_speed)
        self._disturbance = check_disturbance(disturbance or Disturbance())
        self.seed = seed
        sched = []
        for i, entry in enumerate(payload_schedule):
            try:
                t, kg = entry
            except (TypeError, ValueError):
                raise ConfigError(f'payload_schedule[{i}] must be a (time, kg) pair, '
                                  f'got {entry!r}') from None
            if not (isinstance(t, (int, float)) and math.isfinite(t)):
                raise ConfigError(f'payload_schedule[{i}]: time must be a number, got {t!r}')
            if sched and t < sched[-1][0]:
                raise ConfigError('payload_schedule must be in time order')
            sched.append((float(t), _check_payload(kg)))
        self.payload_schedule = sched
        self._initial_payload = _check_payload(payload)
        self._mj = mj
        self.model = mj.MjModel.from_xml_string(mjcf(self.params))
        self.data = mj.MjData(self.model)
        self._scratch = mj.MjData(self.model)
        m = self.model
        self._body = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, 'chassis')
        self._inertia0 = m.body_inertia[self._body].copy()
        self._mass0 = float(m.body_mass[self._body])    # the box and the caster
        joints = [mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, n) for n in ('left', 'right')]
        self._qv = [int(m.jnt_dofadr[j]) for j in joints]
        self._qp = [int(m.jnt_qposadr[j]) for j in joints]
        acts = [mj.mj_name2id(m, mj.mjtObj.mjOBJ_ACTUATOR, n) for n in ('left', 'right')]
        self._act = acts
        self._nstep = int(round(self.params.servo_period / self.params.timestep))
        self._payload = -1.0
        self.reset()

    # -- construction from the offline loop's scenario --------------------------------------

    @classmethod
    def from_scenario(cls, scn: Any, params: MujocoBaseParams | None = None,
                      payload_schedule: Sequence[tuple[float, float]] = ()) -> MujocoBase:
        """
        Return the base for a :class:`~smnac_ros.core.loop.Scenario` (``a``, limits, seed).

        The scenario's ``robot_theta`` does not describe this plant and is not used; a
        ``load_change_time`` or a ``theta_schedule`` (changes of Eq. 2's parameters) raise
        ConfigError: give the payload as ``payload_schedule`` (kg) instead.
        """
        if getattr(scn, 'load_change_time', None) is not None or getattr(
                scn, 'theta_schedule', ()):
            raise ConfigError('the mujoco plant has no theta to change: give a payload in kg '
                              '(payload_schedule) instead of load_change_time/theta_schedule')
        base = cls(params, a=scn.a, max_linear_speed=scn.max_linear_speed,
                   max_angular_speed=scn.max_angular_speed, disturbance=scn.disturbance,
                   seed=scn.seed, payload_schedule=payload_schedule)
        base.reset(*scn.initial_pose)
        return base

    # -- what does not apply -----------------------------------------------------------------

    @property
    def theta(self) -> Any:
        """Eq. 2's parameters: not defined for this plant (ConfigError)."""
        raise ConfigError("the mujoco plant has no theta: its dynamics are MuJoCo's, not "
                          'Eq. 2; change the payload (kg) instead')

    @theta.setter
    def theta(self, value: Any) -> None:
        raise ConfigError("the mujoco plant has no theta to set: its dynamics are MuJoCo's, "
                          'not Eq. 2; change the payload (kg) instead')

    @property
    def active_theta(self) -> Any:
        """Theta in force (PioneerModel's, for ``pioneer_sim/true_theta``): ConfigError."""
        return self.theta

    # -- disturbance and payload -------------------------------------------------------------

    @property
    def disturbance(self) -> Disturbance:
        """Disturbances and odometry noise (Disturbance; ``delta_r`` must be zero)."""
        return self._disturbance

    @disturbance.setter
    def disturbance(self, value: Disturbance) -> None:
        self._disturbance = check_disturbance(value)

    @property
    def payload(self) -> float:
        """Mass (kg) added to the chassis body; setting it acts from the next servo tick."""
        return self._payload

    @payload.setter
    def payload(self, kg: float) -> None:
        kg = _check_payload(kg)
        if kg == self._payload:
            return
        m, b, p = self.model, self._body, self.params
        total = self._mass0 + kg
        m.body_mass[b] = total
        m.body_inertia[b] = self._inertia0 * (total / self._mass0)
        # derived constants (subtree masses, dof_invweight0, ...) from the new masses; on a
        # scratch MjData, since mj_setConst overwrites the state of the data it is given
        self._mj.mj_setConst(m, self._scratch)
        self._payload = kg
        half = 0.5 * p.track
        self._mass = float(m.body_subtreemass[b])
        self._yaw_inertia = float(m.body_inertia[b][2]) + 2.0 * p.wheel_mass * half * half

    # -- the interface of PioneerModel ------------------------------------------------------

    def set_payload(self, kg: float) -> None:
        """Carry ``kg`` from the next servo tick (the loop's ``payload_schedule`` calls this)."""
        self.payload = kg

    def reset(self, x: float = 0.0, y: float = 0.0, psi: float = 0.0, t: float = 0.0) -> None:
        """Place the base at rest at ``(x, y, psi)`` at time ``t``, settled on its contacts."""
        mj, m, d = self._mj, self.model, self.data
        mj.mj_resetData(m, d)
        self.payload = self._initial_payload
        self._sched_i = 0
        d.qpos[0:3] = (x, y, self.params.wheel_radius)
        d.qpos[3:7] = (math.cos(0.5 * psi), 0.0, 0.0, math.sin(0.5 * psi))
        self._rng = np.random.default_rng(self.seed)
        self._integ = [0.0, 0.0]
        self._sp = (0.0, 0.0)
        # settle 0.2 s on the contacts with the wheels held at zero speed, then start the clock
        mj.mj_forward(m, d)
        for _ in range(int(round(0.2 / self.params.servo_period))):
            self._servo(0.0, 0.0, 0.0, 0.0)
            mj.mj_step(m, d, nstep=self._nstep)
        d.qvel[:] = 0.0
        d.qacc_warmstart[:] = 0.0
        d.time = 0.0
        mj.mj_forward(m, d)
        self._integ = [0.0, 0.0]
        self._t0 = float(t)
        self._ticks = 0
        self._t = float(t)
        truth = self._truth()
        self._odo = [truth.x, truth.y, truth.psi]
        self._wheel_angle = [float(d.qpos[i]) for i in self._qp]
        self.state = truth

    def step(self, u1: float, u2: float, duration: float) -> RobotState:
        """Hold command ``(u1, u2)`` for ``duration`` seconds (servo ticks); return the state."""
        if not (math.isfinite(duration) and duration >= 0.0):
            raise ConfigError(f'step duration must be a finite number >= 0, got {duration}')
        u1, u2 = self.saturate(u1, u2)
        self._t += duration
        T = self.params.servo_period
        target = int(round((self._t - self._t0) / T + 1e-9))
        mj, m, d = self._mj, self.model, self.data
        dist = self._disturbance
        ps1, ps2 = dist.process_std
        noisy = ps1 > 0.0 or ps2 > 0.0
        while self._ticks < target:
            tick_t = self._t0 + self._ticks * T
            sched = self.payload_schedule
            while self._sched_i < len(sched) and sched[self._sched_i][0] <= tick_t + 1e-9:
                self.payload = sched[self._sched_i][1]
                self._sched_i += 1
            dx1, dx2 = dist.delta_x
            if noisy:
                dx1 += ps1 * float(self._rng.standard_normal())
                dx2 += ps2 * float(self._rng.standard_normal())
            self._servo(u1, u2, dx1, dx2)
            mj.mj_step(m, d, nstep=self._nstep)
            self._ticks += 1
            self._dead_reckon()
        self.state = self._truth()
        return self.state

    def measure(self) -> RobotState:
        """Return the odometry: pose (``odometry_pose``), wheel-speed velocities with noise."""
        u, w = self.wheel_odometry()
        su, sw = self._disturbance.velocity_noise_std
        if su > 0.0:
            u += su * float(self._rng.standard_normal())
        if sw > 0.0:
            w += sw * float(self._rng.standard_normal())
        if self.odometry_pose == 'truth':
            s = self.state
            x, y, psi = s.x, s.y, s.psi
        else:
            x, y, psi = self._odo
        return RobotState(t=self._t, x=x, y=y, psi=psi, u=u, omega=w)

    # -- inside ------------------------------------------------------------------------------

    @property
    def wheel_speeds(self) -> tuple[float, float]:
        """Return the wheel joint velocities ``(wL, wR)`` (rad/s, positive forwards)."""
        qv = self.data.qvel
        return float(qv[self._qv[0]]), float(qv[self._qv[1]])

    def wheel_odometry(self) -> tuple[float, float]:
        """Return ``(u, omega)`` from the wheel speeds as a Pioneer computes it (no noise)."""
        wl, wr = self.wheel_speeds
        r = self.params.wheel_radius
        return r * (wr + wl) / 2.0, r * (wr - wl) / self.params.track

    @property
    def setpoint(self) -> tuple[float, float]:
        """Return the firmware's current ``(u, omega)`` setpoint, after the acceleration limits."""
        return self._sp

    @property
    def torques(self) -> tuple[float, float]:
        """Return the motor torques ``(left, right)`` of the last servo tick (N m)."""
        c = self.data.ctrl
        return float(c[self._act[0]]), float(c[self._act[1]])

    def _servo(self, u1: float, u2: float, dx1: float, dx2: float) -> None:
        """One firmware tick: ramp the setpoint, run both wheels' PI, set the forces."""
        p, d = self.params, self.data
        T = p.servo_period
        su, sw = self._sp
        du, dw = p.trans_accel * T, p.rot_accel * T
        su += min(max(u1 - su, -du), du)
        sw += min(max(u2 - sw, -dw), dw)
        self._sp = (su, sw)
        r, half = p.wheel_radius, 0.5 * p.track
        targets = ((su - sw * half) / r, (su + sw * half) / r)
        lim = p.torque_limit
        for i in (0, 1):
            e = targets[i] - float(d.qvel[self._qv[i]])
            integ = self._integ[i] + e * T
            tau = p.kp * e + p.ki * integ
            if -lim <= tau <= lim:
                self._integ[i] = integ
            else:
                tau = lim if tau > 0.0 else -lim
                # integrate only towards the unsaturated side (conditional integration)
                if (tau > 0.0) != (e > 0.0):
                    self._integ[i] = integ
            d.ctrl[self._act[i]] = tau
        if dx1 != 0.0 or dx2 != 0.0:
            psi = self._yaw()
            f = self._mass * dx1
            d.xfrc_applied[self._body] = (f * math.cos(psi), f * math.sin(psi), 0.0,
                                          0.0, 0.0, self._yaw_inertia * dx2)
        else:
            d.xfrc_applied[self._body] = 0.0

    def _dead_reckon(self) -> None:
        """Advance the odometry pose by the wheel angles' increments over the last tick."""
        qp = self.data.qpos
        r, track = self.params.wheel_radius, self.params.track
        left, right = float(qp[self._qp[0]]), float(qp[self._qp[1]])
        sl = r * (left - self._wheel_angle[0])
        sr = r * (right - self._wheel_angle[1])
        self._wheel_angle = [left, right]
        ds, dpsi = 0.5 * (sr + sl), (sr - sl) / track
        x, y, psi = self._odo
        mid = psi + 0.5 * dpsi
        psi += dpsi
        self._odo = [x + ds * math.cos(mid), y + ds * math.sin(mid),
                     math.atan2(math.sin(psi), math.cos(psi))]

    def _yaw(self) -> float:
        """Return the chassis' yaw from the free joint's quaternion (current, unlike xquat)."""
        w, x, y, z = (float(v) for v in self.data.qpos[3:7])
        return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))

    def _truth(self) -> RobotState:
        """Ground truth of the chassis body: axle-centre pose, forward speed, yaw rate."""
        d = self.data
        x, y, psi = float(d.qpos[0]), float(d.qpos[1]), self._yaw()
        vx, vy = float(d.qvel[0]), float(d.qvel[1])
        u = vx * math.cos(psi) + vy * math.sin(psi)
        # the free joint's angular velocity is in the body frame: its z is the yaw rate on
        # flat ground
        return RobotState(t=self._t, x=x, y=y, psi=psi, u=u, omega=float(d.qvel[5]))
