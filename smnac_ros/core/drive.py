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

With ``accel_limits = (A, ALPHA)`` the drive is also the firmware's setpoint limiter (a
Pioneer's TransAccel / RotAccel, about 0.3 m/s^2 and 100 deg/s^2): the command that reaches the
servos is first saturated by the plant (its ``saturate``: the speed limits) and then the
setpoint the plant's dynamics act on, :attr:`Drive.setpoint`, ramps towards it at no more than
``A`` (m/s^2) and ``ALPHA`` (rad/s^2); the watchdog's stop ramps down the same way. The ramp is
integrated exactly: each interval is cut where a channel reaches its target and into pieces no
longer than the plant's ``internal_step``; on each piece the plant holds the ramp's mean (the
exact integral of the setpoint over the piece), and the setpoint at every piece's end is exact,
so a change of at most ``A dt`` passes unchanged within an interval ``dt``. Without limits
(``None``, the default) the plant holds the delivered command itself, exactly as before.

:func:`quantize_odometry` rounds a state as a Pioneer's odometry reports it (positions in mm,
heading in 1/4096 of a turn, velocities in mm/s); :data:`PROFILES` names sensor settings:
``ideal`` (the default of ``pioneer_sim``) and ``pioneer2dx_real``;
:func:`check_control_period` refuses a control period that a profile's command delay does not
fit in (``smnac demo`` and the offline loop alike).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Any, Sequence

from smnac_ros.core.errors import ConfigError
from smnac_ros.core.model import PioneerModel, RobotState
from smnac_ros.core.stamps import NS, to_ns

__all__ = ['check_accel_limits', 'check_control_period', 'Drive', 'Resolution', 'quantize',
           'quantize_odometry', 'PROFILES']


def check_accel_limits(limits: Sequence[float] | None,
                       name: str = 'accel_limits') -> tuple[float, float] | None:
    """
    Return ``limits`` as ``(A, ALPHA)`` floats, or None for no limit; ConfigError if invalid.

    Each limit is a positive number (m/s^2, rad/s^2); ``math.inf`` leaves that channel
    unlimited.
    """
    if limits is None:
        return None
    try:
        a, alpha = (float(v) for v in limits)
    except (TypeError, ValueError):
        raise ConfigError(f'{name} must be two numbers (m/s^2, rad/s^2) or None, '
                          f'got {limits!r}') from None
    for v in (a, alpha):
        if math.isnan(v) or not v > 0.0:
            raise ConfigError(f'{name} must be positive (inf: no limit), got {limits!r}')
    return a, alpha


#: the shortest piece of a ramp the drive integrates (s): below it the setpoint snaps
_MIN_PIECE = 1e-12


class Drive:
    """Commands on their way to the servos: transport delay, hold, watchdog stop, ramp."""

    def __init__(self, transport_delay: float = 0.0, cmd_timeout: float = 0.5,
                 accel_limits: Sequence[float] | None = None) -> None:
        """
        Set the delay (s, >= 0), the watchdog timeout (s, > 0) and the acceleration limits.

        ``accel_limits``: ``(A, ALPHA)`` in m/s^2 and rad/s^2 (:func:`check_accel_limits`), or
        None: no setpoint limiter.

        Raises
        ------
        ConfigError
            a value is negative, zero (timeout, limits) or not finite.

        """
        self.configure(transport_delay, cmd_timeout)
        self.accel_limits = check_accel_limits(accel_limits)
        #: the setpoint the plant's dynamics act on, ramped towards the command (kept only
        #: with ``accel_limits``)
        self.setpoint = (0.0, 0.0)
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

    def advance(self, model: PioneerModel | Any, t0_ns: int, t1_ns: int) -> RobotState:
        """
        Integrate ``model`` from ``t0_ns`` to ``t1_ns``, applying commands at their times.

        ``model``: a :class:`~smnac_ros.core.model.PioneerModel` or any plant of
        :mod:`smnac_ros.core.plants` (``step``, ``state``, and with limits ``saturate``).
        """
        t = int(t0_ns)
        t1_ns = int(t1_ns)
        while True:
            self._apply_due(t)
            events = [at for at, _ in self._pending if at > t]
            if self._last_arrival_ns is not None and not self._stopped:
                events.append(self._last_arrival_ns + self.timeout_ns)
            nxt = min([e for e in events if e > t] + [t1_ns])
            if nxt > t:
                if self.accel_limits is None:
                    model.step(self.current[0], self.current[1], (nxt - t) / NS)
                else:
                    self._ramp(model, (nxt - t) / NS)
                t = nxt
            if t >= t1_ns:
                self._apply_due(t)
                return model.state

    def _ramp(self, model: Any, duration: float) -> None:
        """Ramp the setpoint to the current command for ``duration`` s, stepping ``model``."""
        lim_u, lim_w = self.accel_limits  # type: ignore[misc]
        tgt_u, tgt_w = model.saturate(*self.current)
        sp_u, sp_w = self.setpoint
        piece_max = float(getattr(model, 'internal_step', 0.005))
        left = duration
        while left > 0.0:
            du, dw = tgt_u - sp_u, tgt_w - sp_w
            if du == 0.0 and dw == 0.0:
                model.step(tgt_u, tgt_w, left)
                break
            # time each ramping channel needs to reach its target (inf: it is there)
            tu = abs(du) / lim_u if du != 0.0 else math.inf
            tw = abs(dw) / lim_w if dw != 0.0 else math.inf
            if tu < _MIN_PIECE or tw < _MIN_PIECE:
                # a residue below the ramp's resolution: that channel is at its target
                sp_u = tgt_u if tu < _MIN_PIECE else sp_u
                sp_w = tgt_w if tw < _MIN_PIECE else sp_w
                continue
            if left < _MIN_PIECE:
                # a residue of the interval below the ramp's resolution: hold the setpoint
                model.step(sp_u, sp_w, left)
                break
            # the piece ends where a ramping channel reaches its target, or earlier
            piece = min(left, piece_max, tu, tw)
            # a channel at its target (d = 0, t = inf) stays there
            nu = tgt_u if du == 0.0 or piece >= tu else sp_u + math.copysign(lim_u * piece, du)
            nw = tgt_w if dw == 0.0 or piece >= tw else sp_w + math.copysign(lim_w * piece, dw)
            # within the piece each channel is linear in time: its mean is its exact integral
            model.step(0.5 * (sp_u + nu), 0.5 * (sp_w + nw), piece)
            sp_u, sp_w = nu, nw
            left -= piece
        self.setpoint = (sp_u, sp_w)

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
