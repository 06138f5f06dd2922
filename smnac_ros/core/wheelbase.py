"""
A robot that is not Eq. 2: a differential-drive chassis on two velocity-controlled wheels.

:class:`WheelBase` takes the same velocity commands ``(u1, u2)`` as
:class:`~smnac_ros.core.model.PioneerModel` (and has the members the offline loop, the
:class:`~smnac_ros.core.drive.Drive` and ``pioneer_sim`` use: :meth:`~WheelBase.reset`,
:meth:`~WheelBase.step`, :meth:`~WheelBase.measure`, :attr:`~WheelBase.state`,
:attr:`~WheelBase.h`, :meth:`~WheelBase.saturate`, ``disturbance``, ``internal_step``), but
nothing in it is Eq. 2. The command, clipped to the speed limits as the firmware does, is the
setpoint of two per-wheel PI velocity loops (the firmware's ramp, when there is one, is the
drive's: ``Drive(accel_limits=...)``); each loop's torque is limited to ``max_torque``; the
torques drive a rigid chassis through wheels that roll without slipping:

- wheel setpoints ``wR* = (u1 + u2 track / 2) / r``, ``wL* = (u1 - u2 track / 2) / r``;
- torque ``tau = clip(kp (w* - w) + ki integral(w* - w), -max_torque, max_torque)``, the
  integral frozen while the torque is saturated in the direction of the error (anti-windup);
- chassis (Lagrange, centre of mass on the axle, no slip), with ``m = mass + payload``,
  ``J = yaw_inertia + payload payload_radius^2`` and ``Jw = wheel_inertia``::

      (m + 2 Jw / r^2) du/dt = (tauR + tauL - b (wR + wL)) / r
      (J + Jw track^2 / (2 r^2)) domega/dt = (tauR - tauL - b (wR - wL)) track / (2 r)

  (``b`` = ``viscous_friction``, per wheel, at the wheel);
- odometry from the wheel speeds: ``u = r (wR + wL) / 2``, ``omega = r (wR - wL) / track``.

Integration: semi-implicit (symplectic) Euler at a fixed internal step of at most
``internal_step`` (1 ms; an interval is split into equal steps no longer than that): torques
from the state at the step's start, then the wheel speeds, then the pose with the new speeds
(heading at the step's midpoint). The PI loops are thereby discrete at 1 kHz, as a motor
driver's are.

Parameters (the defaults, a plausible Pioneer 2DX): ``mass`` 9 kg; ``yaw_inertia`` 0.25 kg m^2
(a 0.44 m x 0.38 m box of 9 kg: ``m (L^2 + W^2) / 12``); ``wheel_radius`` 0.0975 m (0.195 m
wheels); ``track`` 0.33 m; ``wheel_inertia`` 0.005 kg m^2 per wheel (wheel and motor through
the gearbox, at the wheel: 0.53 kg of equivalent mass each); ``viscous_friction``
0.005 N m s/rad per wheel (0.04 N m at 0.75 m/s); ``kp`` 2.4 N m s/rad and ``ki`` 48 N m/rad
(unloaded, either motion: ``omega_n`` 32 rad/s, damping 0.8, so a setpoint ramp is followed
within about 30 ms; +10 kg: 22 rad/s, damping 0.56); ``max_torque`` 0.4 N m per wheel at
the wheel, so the torque caps the linear acceleration at ``(2 max_torque / r) / m``:
0.91 m/s^2 unloaded and 0.43 m/s^2 with 10 kg (less the wheels' inertia and friction), and
with a payload of 10 kg a firmware ramp of 0.3 m/s^2 together with 100 deg/s^2 of turning
needs more torque than the outer wheel has (the limit bites). ``payload`` (kg, at the axle
centre, radius of gyration ``payload_radius`` 0.12 m) can change mid-run: set
:attr:`WheelBase.payload` (the offline loop's ``payload_schedule``), or
``payload_change_time`` / ``loaded_payload`` (``pioneer_sim``'s parameters).

There is no theta: :attr:`WheelBase.theta` and :attr:`WheelBase.active_theta` raise
:class:`~smnac_ros.core.errors.ConfigError`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np

from smnac_ros.core.errors import ConfigError
from smnac_ros.core.model import Disturbance, RobotState, SimulatedBase, Theta

__all__ = ['WheelBase']

_POSITIVE = ('mass', 'yaw_inertia', 'wheel_radius', 'track', 'kp', 'max_torque', 'a',
             'max_linear_speed', 'max_angular_speed', 'internal_step')
_NON_NEGATIVE = ('wheel_inertia', 'viscous_friction', 'ki', 'payload', 'payload_radius')


def _no_theta() -> ConfigError:
    return ConfigError('the wheelbase plant has no theta (it is not Eq. 2): change its mass '
                       'with a payload (payload, payload_schedule), not theta')


@dataclass
class WheelBase(SimulatedBase):
    """A differential-drive base with PI wheel-velocity loops and torque limits (module doc)."""

    mass: float = 9.0
    yaw_inertia: float = 0.25
    wheel_radius: float = 0.0975
    track: float = 0.33
    wheel_inertia: float = 0.005
    viscous_friction: float = 0.005
    kp: float = 2.4
    ki: float = 48.0
    max_torque: float = 0.4
    payload: float = 0.0
    payload_radius: float = 0.12
    #: pioneer_sim's one payload change: ``payload`` becomes ``loaded_payload`` from the first
    #: internal step at or after this time
    payload_change_time: float | None = None
    loaded_payload: float | None = None
    a: float = 0.2
    max_linear_speed: float = 0.75
    max_angular_speed: float = 1.75
    internal_step: float = 0.001
    disturbance: Disturbance = field(default_factory=Disturbance)
    seed: int | None = 0
    state: RobotState = field(default_factory=RobotState)

    def __post_init__(self) -> None:
        """Validate the configuration once (ConfigError), so that :meth:`step` needs no checks."""
        for name in _POSITIVE + _NON_NEGATIVE:
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and math.isfinite(value)
            if not ok or (value <= 0.0 if name in _POSITIVE else value < 0.0):
                raise ConfigError(f'wheelbase {name} must be a number '
                                  f'{"> 0" if name in _POSITIVE else ">= 0"}, got {value!r}')
        if self.internal_step > 0.005:
            raise ConfigError(f'wheelbase internal_step must be <= 0.005 s (the PI loops run '
                              f'at it), got {self.internal_step}')
        if (self.payload_change_time is None) != (self.loaded_payload is None):
            raise ConfigError('payload_change_time and loaded_payload go together: set both or '
                              'none')
        if self.loaded_payload is not None and not (math.isfinite(self.loaded_payload)
                                                    and self.loaded_payload >= 0.0):
            raise ConfigError(f'loaded_payload must be a number >= 0 kg, '
                              f'got {self.loaded_payload}')
        self._rng = np.random.default_rng(self.seed)
        self.reset(self.state.x, self.state.y, self.state.psi, self.state.t)

    # -- what makes no sense here ----------------------------------------------------------------

    @property
    def theta(self) -> Theta:
        """There is none: raises ConfigError (the wheelbase is not Eq. 2)."""
        raise _no_theta()

    @theta.setter
    def theta(self, value: Theta) -> None:
        raise _no_theta()

    @property
    def active_theta(self) -> Theta:
        """There is none: raises ConfigError (the wheelbase is not Eq. 2)."""
        raise _no_theta()

    # -- the robot ---------------------------------------------------------------------------

    @property
    def payload_in_force(self) -> float:
        """Payload (kg) at the current time (after ``payload_change_time``, ``loaded_payload``)."""
        if self.payload_change_time is not None and self.state.t >= self.payload_change_time:
            return float(self.loaded_payload)  # type: ignore[arg-type]
        return float(self.payload)

    def set_payload(self, kg: float) -> None:
        """Carry ``kg`` from now on (ConfigError unless a number >= 0)."""
        if not (isinstance(kg, (int, float)) and math.isfinite(kg) and kg >= 0.0):
            raise ConfigError(f'payload must be a number >= 0 kg, got {kg!r}')
        self.payload = float(kg)

    def inertias(self, payload: float | None = None) -> tuple[float, float]:
        """Return the effective inertias of u (kg) and omega (kg m^2) with ``payload``."""
        p = self.payload_in_force if payload is None else payload
        r2 = self.wheel_radius ** 2
        return (self.mass + p + 2.0 * self.wheel_inertia / r2,
                self.yaw_inertia + p * self.payload_radius ** 2
                + self.wheel_inertia * self.track ** 2 / (2.0 * r2))

    @property
    def wheel_speeds(self) -> tuple[float, float]:
        """Right and left wheel speeds (rad/s)."""
        return self._wr, self._wl

    @property
    def torques(self) -> tuple[float, float]:
        """Right and left motor torques of the last internal step (N m, at the wheel)."""
        return self._tr, self._tl

    def odometry(self, wr: float, wl: float) -> tuple[float, float]:
        """Return ``(u, omega)`` of wheel speeds: ``r (wR + wL) / 2``, ``r (wR - wL) / track``."""
        r = self.wheel_radius
        return r * (wr + wl) / 2.0, r * (wr - wl) / self.track

    def reset(self, x: float = 0.0, y: float = 0.0, psi: float = 0.0, t: float = 0.0) -> None:
        """Place the robot at rest at pose ``(x, y, psi)`` at time ``t`` (loops cleared)."""
        self.state = RobotState(t=t, x=x, y=y, psi=psi)
        self._wr = self._wl = 0.0
        self._ir = self._il = 0.0
        self._tr = self._tl = 0.0
        #: internal steps in which a motor's torque was at its limit
        self.saturated_steps = 0

    def step(self, u1: float, u2: float, duration: float) -> RobotState:
        """
        Hold setpoint ``(u1, u2)`` for ``duration`` seconds; return the new state.

        The interval is split into equal steps no longer than ``internal_step``; a payload
        change (``payload_change_time``) takes effect from the next internal step.
        """
        u1, u2, n, h = self._substeps(u1, u2, duration)
        if n == 0:
            return self.state
        r, half = self.wheel_radius, 0.5 * self.track
        wr_ref, wl_ref = (u1 + half * u2) / r, (u1 - half * u2) / r
        kp, ki, tmax, bw = self.kp, self.ki, self.max_torque, self.viscous_friction
        m_u, j_w = self.inertias()
        change = self.payload_change_time is not None
        changed = change and self.state.t >= self.payload_change_time  # type: ignore[operator]
        dist = self.disturbance
        dr1, dr2 = dist.delta_r
        ps1, ps2 = dist.process_std
        noisy = ps1 > 0.0 or ps2 > 0.0
        s = self.state
        x, y, psi, t = s.x, s.y, s.psi, s.t
        wr, wl, ir, il = self._wr, self._wl, self._ir, self._il
        tr = tl = 0.0
        sat = 0
        cos, sin = math.cos, math.sin
        for _ in range(n):
            if change and not changed and t >= self.payload_change_time:  # type: ignore[operator]
                changed = True
                m_u, j_w = self.inertias(float(self.loaded_payload))  # type: ignore[arg-type]
            er, el = wr_ref - wr, wl_ref - wl
            tr, tl = kp * er + ki * ir, kp * el + ki * il
            # torque limits; the integral is frozen while saturated in the error's direction
            if tr > tmax or tr < -tmax:
                sat += 1
                if er * tr <= 0.0:
                    ir += er * h
                tr = tmax if tr > 0.0 else -tmax
            else:
                ir += er * h
            if tl > tmax or tl < -tmax:
                sat += 1
                if el * tl <= 0.0:
                    il += el * h
                tl = tmax if tl > 0.0 else -tmax
            else:
                il += el * h
            fr, fl = tr - bw * wr, tl - bw * wl
            dx1, dx2 = dist.delta_x
            if noisy:
                dx1 += ps1 * float(self._rng.standard_normal())
                dx2 += ps2 * float(self._rng.standard_normal())
            du = (fr + fl) / (r * m_u) + dx1
            dw = (fr - fl) * half / (r * j_w) + dx2
            v = 0.5 * r * (wr + wl) + h * du
            w = r * (wr - wl) / self.track + h * dw
            wr, wl = (v + half * w) / r, (v - half * w) / r
            pm = psi + 0.5 * h * w
            x += h * (v * cos(pm) + dr1)
            y += h * (v * sin(pm) + dr2)
            psi += h * w
            t += h
            s.t = t
        self._wr, self._wl, self._ir, self._il = wr, wl, ir, il
        self._tr, self._tl = tr, tl
        self.saturated_steps += sat
        u, omega = self.odometry(wr, wl)
        psi = math.atan2(sin(psi), cos(psi))
        self.state = RobotState(t=t, x=x, y=y, psi=psi, u=u, omega=omega)
        return self.state
