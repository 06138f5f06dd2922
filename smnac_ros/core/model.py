"""
The Pioneer model of Eqs. 1-2: kinematics of point h and the velocity-servo dynamics.

The model takes velocity commands ``(u1, u2)`` (what ``cmd_vel`` carries: the robot's own
velocity servos are part of the dynamics) and evolves the axle pose ``(x, y, psi)`` and the
velocities ``x = (u, omega)``.

References
----------
Rossomando, Soria, Carelli (2013), Eqs. 1-3 and 9. Parameter sets: De La Cruz & Carelli (2006)
for the Pioneer 2DX, Martins et al., Control Eng. Practice 16 (2008) for the Pioneer 3DX.

"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
from typing import Sequence

import numpy as np

from smnac_ros.core.errors import ConfigError

__all__ = [
    'Theta',
    'PIONEER_2DX',
    'PIONEER_3DX',
    'ROBOTS',
    'parse_theta',
    'velocity_derivative',
    'point_h',
    'Disturbance',
    'RobotState',
    'PioneerModel', 'SimulatedBase']


@dataclass(frozen=True)
class Theta:
    """
    Identified dynamic parameters theta1..theta6 of Eq. 2.

    theta1 and theta2 are mass and inertia terms (a payload raises them), theta3 and theta5
    couple the two velocities, theta4 and theta6 are the servos' damping. Eq. 9 follows with
    ``f(x) = (theta3/theta1 omega^2 - theta4/theta1 u, -theta5/theta2 u omega
    - theta6/theta2 omega)`` and ``g = diag(1/theta1, 1/theta2)``.
    """

    theta1: float
    theta2: float
    theta3: float
    theta4: float
    theta5: float
    theta6: float

    def __post_init__(self) -> None:
        """Reject values that do not describe a stable, controllable robot."""
        values = self.as_tuple()
        if not all(math.isfinite(v) for v in values):
            raise ConfigError(f'theta must be finite, got {list(values)}')
        for i in (0, 1, 3, 5):
            if values[i] <= 0.0:
                raise ConfigError(
                    f'theta{i + 1} must be > 0 (mass, inertia and damping terms), '
                    f'got {values[i]}')

    def as_tuple(self) -> tuple[float, float, float, float, float, float]:
        """Return ``(theta1, ..., theta6)``."""
        return (self.theta1, self.theta2, self.theta3, self.theta4, self.theta5, self.theta6)

    def loaded(self, factor: float = 2.0) -> Theta:
        """Return the robot with a payload: theta1 and theta2 (mass, inertia) times ``factor``."""
        if not (math.isfinite(factor) and factor > 0.0):
            raise ConfigError(f'load factor must be a positive number, got {factor}')
        return replace(self, theta1=self.theta1 * factor, theta2=self.theta2 * factor)

    @property
    def g(self) -> tuple[float, float]:
        """Input gains g = (1/theta1, 1/theta2) of Eq. 9."""
        return (1.0 / self.theta1, 1.0 / self.theta2)


#: Pioneer 2DX, De La Cruz & Carelli (2006) family, used with a = 0.2 m.
PIONEER_2DX = Theta(0.3037, 0.2768, -0.0004018, 0.9835, 0.003818, 1.0725)
#: Pioneer 3DX, Martins et al. (2008).
PIONEER_3DX = Theta(0.2604, 0.2509, -0.000499, 0.9965, 0.00263, 1.0768)

#: Named robots for the command line and parameter files.
ROBOTS: dict[str, Theta] = {
    'pioneer2dx': PIONEER_2DX,
    'pioneer3dx': PIONEER_3DX,
    'pioneer2dx_loaded': PIONEER_2DX.loaded(2.0),
}


def parse_theta(value: str | Sequence[float], name: str = 'theta') -> Theta:
    """Parse a robot name, ``'T1,T2,T3,T4,T5,T6'`` or a sequence of six numbers into Theta."""
    if isinstance(value, str):
        key = value.strip().lower()
        if key in ROBOTS:
            return ROBOTS[key]
        parts = [p for p in key.replace(' ', ',').split(',') if p]
        try:
            numbers = [float(p) for p in parts]
        except ValueError:
            raise ConfigError(
                f'{name} must be six comma-separated numbers or one of '
                f'{", ".join(sorted(ROBOTS))}, got {value!r}') from None
    else:
        numbers = [float(v) for v in value]
    if len(numbers) != 6:
        raise ConfigError(
            f'{name} needs six numbers theta1..theta6, got {len(numbers)}: {numbers}')
    return Theta(*numbers)


def velocity_derivative(theta: Theta, u: float, omega: float, u1: float, u2: float,
                        delta_x1: float = 0.0, delta_x2: float = 0.0) -> tuple[float, float]:
    """
    Return ``(du/dt, domega/dt)`` of the dynamic model, Eq. 2.

    ``du/dt = theta3/theta1 omega^2 - theta4/theta1 u + u1/theta1 + delta_x1`` and
    ``domega/dt = -theta5/theta2 u omega - theta6/theta2 omega + u2/theta2 + delta_x2``.
    """
    t1, t2, t3, t4, t5, t6 = theta.as_tuple()
    du = (t3 * omega * omega - t4 * u + u1) / t1 + delta_x1
    domega = (-t5 * u * omega - t6 * omega + u2) / t2 + delta_x2
    return du, domega


def point_h(x: float, y: float, psi: float, a: float) -> tuple[float, float]:
    """Return point h = (x + a cos psi, y + a sin psi), the point the controller steers (Eq. 1)."""
    return x + a * math.cos(psi), y + a * math.sin(psi)


@dataclass(frozen=True)
class Disturbance:
    """
    Disturbances of Eqs. 1-2 and measurement noise.

    ``delta_r`` (m/s) adds to dh/dt (slip, Eq. 1); ``delta_x`` (m/s^2, rad/s^2) adds to the
    velocity derivatives (Eq. 2); ``process_std`` is the standard deviation of a white
    acceleration disturbance added to ``delta_x`` at each internal step;
    ``velocity_noise_std`` (m/s, rad/s) is the noise of the *measured* velocities (odometry).
    """

    delta_r: tuple[float, float] = (0.0, 0.0)
    delta_x: tuple[float, float] = (0.0, 0.0)
    process_std: tuple[float, float] = (0.0, 0.0)
    velocity_noise_std: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        """Check that every term is finite and every standard deviation non-negative."""
        for name in ('delta_r', 'delta_x', 'process_std', 'velocity_noise_std'):
            pair = getattr(self, name)
            if len(pair) != 2 or not all(math.isfinite(float(v)) for v in pair):
                raise ConfigError(f'disturbance {name} must be two finite numbers, got {pair}')
        for name in ('process_std', 'velocity_noise_std'):
            if min(getattr(self, name)) < 0.0:
                raise ConfigError(f'disturbance {name} must be >= 0, got {getattr(self, name)}')


@dataclass
class RobotState:
    """Pose of the axle centre in ``odom`` and body velocities at time ``t``."""

    t: float = 0.0
    x: float = 0.0
    y: float = 0.0
    psi: float = 0.0
    u: float = 0.0
    omega: float = 0.0

    def copy(self) -> RobotState:
        """Return an independent copy."""
        return RobotState(self.t, self.x, self.y, self.psi, self.u, self.omega)


class SimulatedBase:
    """
    What every simulated robot gives the loop alike: its command limits, odometry, point h.

    For a class with ``max_linear_speed``, ``max_angular_speed``, ``disturbance``, ``a``,
    ``internal_step``, a ``state`` (:class:`RobotState`) and a generator ``_rng``:
    :class:`PioneerModel`, :class:`~smnac_ros.core.wheelbase.WheelBase` and
    :class:`~smnac_ros.plants.mujoco_base.MujocoBase` (which reads its odometry otherwise and
    steps its own way).
    """

    def _substeps(self, u1: float, u2: float,
                  duration: float) -> tuple[float, float, int, float]:
        """
        Return the command saturated and the interval's internal steps ``(n, h)``.

        ``n`` steps of ``h`` no longer than ``internal_step`` (``n`` 0 for a zero duration);
        ConfigError for a duration that is not a finite number >= 0.
        """
        if not (math.isfinite(duration) and duration >= 0.0):
            raise ConfigError(f'step duration must be a finite number >= 0, got {duration}')
        u1, u2 = self.saturate(u1, u2)
        if duration == 0.0:
            return u1, u2, 0, 0.0
        n = max(1, math.ceil(duration / self.internal_step - 1e-9))
        return u1, u2, n, duration / n

    def saturate(self, u1: float, u2: float) -> tuple[float, float]:
        """Clip a command to the speed limits; a non-finite command becomes a stop."""
        if not (math.isfinite(u1) and math.isfinite(u2)):
            return 0.0, 0.0
        vmax, wmax = self.max_linear_speed, self.max_angular_speed
        return min(max(u1, -vmax), vmax), min(max(u2, -wmax), wmax)

    def measure(self) -> RobotState:
        """Return the state as odometry reports it: velocities with ``velocity_noise_std``."""
        s = self.state.copy()
        su, sw = self.disturbance.velocity_noise_std
        if su > 0.0:
            s.u += su * float(self._rng.standard_normal())
        if sw > 0.0:
            s.omega += sw * float(self._rng.standard_normal())
        return s

    @property
    def h(self) -> tuple[float, float]:
        """Point h of the current state."""
        s = self.state
        return point_h(s.x, s.y, s.psi, self.a)


@dataclass
class PioneerModel(SimulatedBase):
    """
    Simulated Pioneer: Eqs. 1-2 integrated by RK4 at ``internal_step``, command held.

    Commands are saturated at ``max_linear_speed`` / ``max_angular_speed`` as the robot's
    firmware does. At ``load_change_time`` the robot's parameters switch from ``theta`` to
    ``loaded_theta`` (a payload picked up mid-run).
    """

    theta: Theta = PIONEER_2DX
    a: float = 0.2
    max_linear_speed: float = 0.75
    max_angular_speed: float = 1.75
    internal_step: float = 0.005
    disturbance: Disturbance = field(default_factory=Disturbance)
    load_change_time: float | None = None
    loaded_theta: Theta | None = None
    seed: int | None = 0
    state: RobotState = field(default_factory=RobotState)

    def __post_init__(self) -> None:
        """Validate the configuration once, so that :meth:`step` needs no checks."""
        for name in ('a', 'max_linear_speed', 'max_angular_speed', 'internal_step'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f'{name} must be a positive number, got {value}')
        if self.internal_step > 0.05:
            raise ConfigError(
                f'internal_step must be <= 0.05 s for an accurate integration, '
                f'got {self.internal_step}')
        if (self.load_change_time is None) != (self.loaded_theta is None):
            raise ConfigError('load_change_time and loaded_theta go together: set both or none')
        self._rng = np.random.default_rng(self.seed)

    @property
    def active_theta(self) -> Theta:
        """Theta in force at the current time (after a payload change, ``loaded_theta``)."""
        if self.load_change_time is not None and self.state.t >= self.load_change_time:
            return self.loaded_theta  # type: ignore[return-value]
        return self.theta

    def reset(self, x: float = 0.0, y: float = 0.0, psi: float = 0.0, t: float = 0.0) -> None:
        """Place the robot at rest at pose ``(x, y, psi)`` at time ``t``."""
        self.state = RobotState(t=t, x=x, y=y, psi=psi)

    def step(self, u1: float, u2: float, duration: float) -> RobotState:
        """
        Hold command ``(u1, u2)`` for ``duration`` seconds; return the new state.

        The interval is split into equal RK4 steps no longer than ``internal_step``; a payload
        change inside the interval takes effect from the next internal step.
        """
        u1, u2, n, h = self._substeps(u1, u2, duration)
        if n == 0:
            return self.state
        dist = self.disturbance
        dr1, dr2 = dist.delta_r
        ps1, ps2 = dist.process_std
        noisy = ps1 > 0.0 or ps2 > 0.0
        s = self.state
        x, y, psi, u, w, t = s.x, s.y, s.psi, s.u, s.omega, s.t
        cos, sin = math.cos, math.sin
        theta = self.theta
        t1, t2, t3, t4, t5, t6 = theta.as_tuple()
        dx1, dx2 = dist.delta_x
        change = self.load_change_time is not None
        hh, h6 = 0.5 * h, h / 6.0
        for _ in range(n):
            if change and self.active_theta is not theta:
                theta = self.active_theta
                t1, t2, t3, t4, t5, t6 = theta.as_tuple()
            dx1, dx2 = dist.delta_x
            if noisy:
                dx1 += ps1 * float(self._rng.standard_normal())
                dx2 += ps2 * float(self._rng.standard_normal())
            # RK4 on Eqs. 1-2 (velocity_derivative written out, every stage inline: this is
            # the inner loop); the stages in the order and grouping of the same expressions
            # as a function f(psi, u, w) -> (dx, dy, dpsi, du, domega) would give
            a1 = (t3 * w * w - t4 * u + u1) / t1 + dx1
            b1 = (-t5 * u * w - t6 * w + u2) / t2 + dx2
            x1, y1 = u * cos(psi) + dr1, u * sin(psi) + dr2
            p_, u_, w_ = psi + hh * w, u + hh * a1, w + hh * b1
            a2 = (t3 * w_ * w_ - t4 * u_ + u1) / t1 + dx1
            b2 = (-t5 * u_ * w_ - t6 * w_ + u2) / t2 + dx2
            x2, y2, w2 = u_ * cos(p_) + dr1, u_ * sin(p_) + dr2, w_
            p_, u_, w_ = psi + hh * w2, u + hh * a2, w + hh * b2
            a3 = (t3 * w_ * w_ - t4 * u_ + u1) / t1 + dx1
            b3 = (-t5 * u_ * w_ - t6 * w_ + u2) / t2 + dx2
            x3, y3, w3 = u_ * cos(p_) + dr1, u_ * sin(p_) + dr2, w_
            p_, u_, w_ = psi + h * w3, u + h * a3, w + h * b3
            a4 = (t3 * w_ * w_ - t4 * u_ + u1) / t1 + dx1
            b4 = (-t5 * u_ * w_ - t6 * w_ + u2) / t2 + dx2
            x4, y4 = u_ * cos(p_) + dr1, u_ * sin(p_) + dr2
            x += h6 * (x1 + 2.0 * x2 + 2.0 * x3 + x4)
            y += h6 * (y1 + 2.0 * y2 + 2.0 * y3 + y4)
            psi += h6 * (w + 2.0 * w2 + 2.0 * w3 + w_)
            u += h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            w += h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
            t += h
            s.t = t
        psi = math.atan2(sin(psi), cos(psi))
        self.state = RobotState(t=t, x=x, y=y, psi=psi, u=u, omega=w)
        return self.state
