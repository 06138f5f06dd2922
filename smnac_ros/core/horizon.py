"""
The times a reference message carries: one streaming set-point, or a horizon on a fixed grid.

:class:`HorizonGrid` is what ``reference_publisher`` computes at each publication, without ROS.
Time zero of the trajectory is ``start_time`` when it is >= 0, else the clock at the first
publication. With ``horizon`` 0 a message is one point at the current time; with ``horizon`` > 0
its points lie every ``horizon_step`` on a grid fixed at time zero, from two steps before now to
``horizon`` ahead: for ``k = max(floor((now - t0) / step) - 2, 0)`` and
``n = ceil(horizon / step) + 3`` the points are ``t0 + (k + i) step``, ``i = 0..n-1``, stamped at
the first. So successive horizons agree point by point, and a controller interpolating the
newest one gets the same value whichever message it holds.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from smnac_ros.core.errors import ConfigError
from smnac_ros.core.stamps import NS
from smnac_ros.core.trajectory import Sample, Trajectory

__all__ = ['Points', 'HorizonGrid', 'GRID_LEAD']

#: grid steps before the current time that a horizon starts at (interpolation around now)
GRID_LEAD = 2


class Points(NamedTuple):
    """The stamp and point times (ns on the node clock) of one reference message."""

    stamp_ns: int
    times_ns: list[int]
    #: the clock went back since the previous call (points are from the new time)
    clock_went_back: bool


class HorizonGrid:
    """Point times of reference messages and the trajectory's samples at them."""

    def __init__(self, horizon: float, horizon_step: float, start_time: float = -1.0) -> None:
        """
        Take ``horizon`` (s; 0: streaming), ``horizon_step`` (s), ``start_time`` (s; < 0: unset).

        Raises
        ------
        ConfigError
            a negative or non-finite horizon, a step that is not positive, a non-finite
            start time.

        """
        if not (math.isfinite(horizon) and horizon >= 0.0):
            raise ConfigError(f'horizon must be a number of seconds >= 0, got {horizon}')
        if not (math.isfinite(horizon_step) and horizon_step > 0.0):
            raise ConfigError(f'horizon_step must be a positive number of seconds, '
                              f'got {horizon_step}')
        if not math.isfinite(start_time):
            raise ConfigError(f'start_time must be a finite number of seconds, got {start_time}')
        self.horizon_ns = int(round(horizon * NS))
        self.step_ns = max(1, int(round(horizon_step * NS)))
        #: time zero of the trajectory on the node clock (ns); None until the first call
        self.t0_ns: int | None = int(round(start_time * NS)) if start_time >= 0.0 else None
        #: the clock of the last call (ns), None before the first
        self.last_ns: int | None = None

    @property
    def streaming(self) -> bool:
        """Return True when each message is one set-point (``horizon`` 0)."""
        return self.horizon_ns == 0

    def points(self, now_ns: int) -> Points:
        """Return the stamp and point times of the message at clock ``now_ns``."""
        if self.t0_ns is None:
            self.t0_ns = now_ns
        went_back = self.last_ns is not None and now_ns < self.last_ns
        self.last_ns = now_ns
        if self.horizon_ns == 0:
            return Points(now_ns, [now_ns], went_back)
        t0, step = self.t0_ns, self.step_ns
        k = max((now_ns - t0) // step - GRID_LEAD, 0)
        n = -(-self.horizon_ns // step) + GRID_LEAD + 1
        times = [t0 + (k + i) * step for i in range(n)]
        return Points(times[0], times, went_back)

    def samples(self, trajectory: Trajectory, times_ns: list[int]) -> list[Sample] | None:
        """Return the trajectory at ``times_ns`` (from time zero), or None if one is not finite."""
        t0 = self.t0_ns if self.t0_ns is not None else 0
        samples = [trajectory.sample((t - t0) / NS) for t in times_ns]
        if not all(math.isfinite(v) for s in samples for v in s):
            return None
        return samples

    def elapsed(self) -> float | None:
        """Return the trajectory time (s) of the last call, None before the first."""
        if self.t0_ns is None or self.last_ns is None:
            return None
        return (self.last_ns - self.t0_ns) / NS
