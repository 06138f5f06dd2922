"""
The timing of a replay, without ROS: when each message is due and what ``/clock`` shows.

Message ``k`` with bag time ``t_k`` is due at wall (steady) time
``w_0 + (t_k - t_begin) / rate``, computed from the start ``w_0`` of each pass, so that delays
do not accumulate; ``/clock`` shows ``t_begin + (w - w_0) rate`` at wall time ``w``, published
every ``1 / clock_rate`` wall seconds. :func:`latched_state` is the state of the latched topics
at a start offset: the last message of each before it.
"""

from __future__ import annotations

import math
from typing import Iterable

from smnac_ros.bag.reader import RawMessage
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.stamps import to_ns

__all__ = ['begin_ns', 'latched_state', 'PlaybackClock', 'SPIN_MARGIN', 'MAX_SPIN']

#: below this many wall seconds to the next event the player sleeps instead of spinning
SPIN_MARGIN = 0.003
#: the longest single spin of the executor while waiting (s), so that a stop is seen soon
MAX_SPIN = 0.05


def begin_ns(start_ns: int, start_offset: float, duration_s: float, bag: object) -> int:
    """
    Return the bag time (ns) a replay starts at: ``start_offset`` seconds into the bag.

    Raises
    ------
    ConfigError
        the offset is negative, not finite, or past the end of the bag (``duration_s`` long).

    """
    if not (math.isfinite(start_offset) and start_offset >= 0.0):
        raise ConfigError(f'parameter start_offset must be a number of seconds >= 0, got '
                          f'{start_offset}')
    if start_offset > duration_s:
        raise ConfigError(f'parameter start_offset ({start_offset} s) is past the end of '
                          f'{bag} ({duration_s:.3f} s long)')
    return start_ns + to_ns(start_offset)


def latched_state(messages: Iterable[RawMessage], before_ns: int) -> dict[str, bytes]:
    """Return the last message of each topic stamped before ``before_ns`` (time-ordered input)."""
    last: dict[str, bytes] = {}
    for msg in messages:
        if msg.timestamp_ns >= before_ns:
            break
        last[msg.topic] = msg.data
    return last


class PlaybackClock:
    """Wall time against bag time for one pass, and the pacing of ``/clock``."""

    def __init__(self, begin_ns: int, rate: float, clock_rate: float | None = None) -> None:
        """
        Replay from bag time ``begin_ns`` at ``rate``; ``clock_rate`` (Hz) None: no ``/clock``.

        Raises
        ------
        ConfigError
            a rate that is not a positive number.

        """
        for name, value in (('rate', rate), ('clock_rate', clock_rate)):
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f'{name} must be a positive number, got {value}')
        self.begin_ns = int(begin_ns)
        self.rate = float(rate)
        self.clock_period = None if clock_rate is None else 1.0 / clock_rate
        self.wall0 = 0.0
        self.next_clock = 0.0

    def start(self, wall0: float) -> None:
        """Start a pass at wall time ``wall0`` (s): bag time ``begin_ns``, ``/clock`` due now."""
        self.wall0 = wall0
        self.next_clock = wall0

    def due(self, timestamp_ns: int) -> float:
        """Return the wall time (s) the message stamped ``timestamp_ns`` is due at."""
        return self.wall0 + (timestamp_ns - self.begin_ns) / 1e9 / self.rate

    def bag_time(self, wall: float) -> int:
        """Return the bag time (ns) at wall time ``wall`` (s)."""
        return int(self.begin_ns + (wall - self.wall0) * self.rate * 1e9)

    def clock_tick(self, now: float) -> int | None:
        """Return the bag time to publish on ``/clock`` at wall time ``now``, None if not due."""
        if self.clock_period is None or now < self.next_clock:
            return None
        self.next_clock = max(self.next_clock + self.clock_period, now)
        return self.bag_time(now)

    def wake(self, now: float, target: float) -> float | None:
        """Return the wall seconds from ``now`` to the next event; None: ``target`` is due."""
        remaining = target - now
        if remaining <= 0:
            return None
        if self.clock_period is None:
            return remaining
        return min(remaining, self.next_clock - now)
