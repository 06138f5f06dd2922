"""
What lies between a controller and the model of a real Pioneer: link delay, watchdog, encoders.

:class:`Drive` holds the velocity commands on their way to the robot's servos: a command
received at time ``t`` takes effect at ``t + transport_delay`` (serial link and firmware cycle),
and the robot stops by itself when no command has reached it for ``cmd_timeout`` (as a Pioneer's
firmware watchdog does). :meth:`Drive.advance` integrates a :class:`~smnac_ros.core.model.
PioneerModel` over an interval, switching commands exactly at their times, so the same code
serves a real-time simulation (intervals from the wall clock) and a lockstep one (one control
period per step). Times are integer nanoseconds, so that a lockstep run is exactly repeatable
and matches the offline loop step for step.

:func:`quantize_odometry` rounds a state as a Pioneer's odometry reports it (positions in mm,
heading in 1/4096 of a turn, velocities in mm/s); :data:`PROFILES` names sensor settings:
``ideal`` (the default of ``pioneer_sim``) and ``pioneer2dx_real``;
:func:`check_control_period` refuses a control period that a profile's command delay does not
fit in (``smnac demo`` and the offline loop alike).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math

from smnac_ros.core.errors import ConfigError
from smnac_ros.core.model import PioneerModel, RobotState
from smnac_ros.core.stamps import NS, to_ns

__all__ = ['check_control_period', 'Drive', 'Resolution', 'quantize', 'quantize_odometry',
           'PROFILES']


class Drive:
    """Commands on their way to the servos: transport delay, hold, watchdog stop."""

    def __init__(self, transport_delay: float = 0.0, cmd_timeout: float = 0.5) -> None:
        """
        Set the delay (s, >= 0) and the watchdog timeout (s, > 0).

        Raises
        ------
        ConfigError
            a value is negative, zero (timeout) or not finite.

        """
        self.configure(transport_delay, cmd_timeout)
        self._pending: list[tuple[int, tuple[float, float]]] = []
        self.current = (0.0, 0.0)
        self._last_arrival_ns: int | None = None
        #: how many times the watchdog stopped the robot
        self.timeouts = 0
        self._stopped = True

    def configure(self, transport_delay: float, cmd_timeout: float) -> None:
        """Change delay and timeout (validated as in the constructor)."""
        if not (math.isfinite(transport_delay) and 0.0 <= transport_delay <= 1.0):
            raise ConfigError(f'transport_delay must be in [0, 1] s, got {transport_delay}')
        if not (math.isfinite(cmd_timeout) and cmd_timeout > 0.0):
            raise ConfigError(f'cmd_timeout must be a positive number of seconds, '
                              f'got {cmd_timeout}')
        self.delay_ns = to_ns(transport_delay)
        self.timeout_ns = to_ns(cmd_timeout)

    def command(self, t_ns: int, u1: float, u2: float) -> None:
        """Send ``(u1, u2)`` at time ``t_ns``; it reaches the servos ``transport_delay`` later."""
        self._pending.append((int(t_ns) + self.delay_ns, (float(u1), float(u2))))

    @property
    def stopped(self) -> bool:
        """Return True while the watchdog holds the robot (no command within the timeout)."""
        return self._stopped

    def advance(self, model: PioneerModel, t0_ns: int, t1_ns: int) -> RobotState:
        """Integrate ``model`` from ``t0_ns`` to ``t1_ns``, applying commands at their times."""
        t = int(t0_ns)
        t1_ns = int(t1_ns)
        while True:
            self._apply_due(t)
            events = [at for at, _ in self._pending if at > t]
            if self._last_arrival_ns is not None and not self._stopped:
                events.append(self._last_arrival_ns + self.timeout_ns)
            nxt = min([e for e in events if e > t] + [t1_ns])
            if nxt > t:
                model.step(self.current[0], self.current[1], (nxt - t) / NS)
                t = nxt
            if t >= t1_ns:
                self._apply_due(t)
                return model.state

    def _apply_due(self, t: int) -> None:
        due = [c for c in self._pending if c[0] <= t]
        if due:
            self._pending = [c for c in self._pending if c[0] > t]
            at, cmd = max(due, key=lambda c: c[0])
            self.current = cmd
            self._last_arrival_ns = at
            self._stopped = False
        if (not self._stopped and self._last_arrival_ns is not None
                and t >= self._last_arrival_ns + self.timeout_ns):
            self.current = (0.0, 0.0)
            self._stopped = True
            self.timeouts += 1


@dataclass(frozen=True)
class Resolution:
    """Resolutions of reported odometry; 0 leaves a quantity exact."""

    position: float = 0.0           # m
    yaw: float = 0.0                # rad
    linear_velocity: float = 0.0    # m/s
    angular_velocity: float = 0.0   # rad/s

    def __post_init__(self) -> None:
        """Every resolution is a finite number >= 0."""
        for name in ('position', 'yaw', 'linear_velocity', 'angular_velocity'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ConfigError(f'{name} resolution must be a number >= 0, got {v}')


def quantize(value: float, step: float) -> float:
    """Round ``value`` to a multiple of ``step`` (``step`` <= 0: unchanged)."""
    if step <= 0.0:
        return value
    return round(value / step) * step


def quantize_odometry(state: RobotState, res: Resolution) -> RobotState:
    """Return ``state`` rounded as a robot's odometry reports it (heading wrapped to +-pi)."""
    psi = quantize(state.psi, res.yaw)
    psi = math.atan2(math.sin(psi), math.cos(psi)) if res.yaw > 0.0 else psi
    return replace(state, x=quantize(state.x, res.position), y=quantize(state.y, res.position),
                   psi=psi, u=quantize(state.u, res.linear_velocity),
                   omega=quantize(state.omega, res.angular_velocity))


#: Sensor and link settings of ``pioneer_sim`` by profile name. ``pioneer2dx_real``: a
#: Pioneer 2DX as ARIA reports it, odometry packets every 100 ms, positions in mm, heading in
#: 1/4096 of a turn, wheel speeds in mm/s (so omega in 1 mm/s over the 0.33 m track), and
#: about 30 ms from a command on the host to the servos.
PROFILES: dict[str, dict[str, float]] = {
    'ideal': {
        'odom_rate': 50.0, 'transport_delay': 0.0, 'position_resolution': 0.0,
        'yaw_resolution': 0.0, 'linear_velocity_resolution': 0.0,
        'angular_velocity_resolution': 0.0,
    },
    'pioneer2dx_real': {
        'odom_rate': 10.0, 'transport_delay': 0.03, 'position_resolution': 0.001,
        'yaw_resolution': 2.0 * math.pi / 4096.0, 'linear_velocity_resolution': 0.001,
        'angular_velocity_resolution': 0.001 / 0.33,
    },
}


def check_control_period(profile: str, control_period: float, period: str = 'control period',
                         name: str = 'profile') -> None:
    """
    Raise ConfigError unless a command of ``profile`` reaches the servos within one period.

    A command sent at a control instant takes effect ``transport_delay`` later; a period not
    above it would let the next command overtake it (and the lockstep sim refuses a delay not
    below its ``control_period``). ``period`` and ``name`` are how the caller names the control
    period and the profile in the message (e.g. ``--control-period``, ``--profile``).
    """
    if profile not in PROFILES:
        raise ConfigError(f'unknown {name} {profile!r}; choose one of {", ".join(PROFILES)}')
    delay = PROFILES[profile]['transport_delay']
    if delay > 0.0 and not control_period > delay:
        raise ConfigError(f'{name} {profile} has a {1000.0 * delay:g} ms command delay: use a '
                          f'{period} above {delay:g} s, got {control_period:g} s')
