"""
Velocity sources as a user's robot meets them, generated: teleop key presses, a smoothed ramp.

A :class:`SourceProfile` is a cycle of :class:`Segment` s, each a velocity reference
``(u_ref, omega_ref)`` over time and the rate a source publishes it at: held steps (a teleop
node's key presses, one value per press), or a piecewise-linear ramp (a velocity smoother's
output). :meth:`SourceProfile.schedule` gives the publications, the times and values a
source sends, so that a test or the demo publishes them on ``velocity_reference`` and
:func:`velocity_error` compares the robot's measured velocities with what was sent: the
velocity tracking error of smnac_controller's held modes (``velocity_source`` twist,
twist_stamped), measured against the source's own reference, as a user sees it.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass
import math
from typing import Iterator, Sequence

from smnac_ros.core.errors import ConfigError

__all__ = ['Pair', 'Segment', 'SourceProfile', 'TELEOP', 'velocity_error']

Pair = tuple[float, float]

#: the kinds of :class:`Segment`
KINDS = ('steps', 'ramp')


@dataclass(frozen=True)
class Segment:
    """
    ``duration`` s of a source publishing at ``rate`` Hz.

    ``kind`` ``steps``: each of ``values`` held for ``duration / len(values)`` (key presses);
    ``ramp``: linear between consecutive ``values``, spread evenly over ``duration``.
    """

    duration: float
    rate: float
    kind: str
    values: tuple[Pair, ...]

    def __post_init__(self) -> None:
        """Refuse a segment without time, rate or values (ConfigError)."""
        if not (math.isfinite(self.duration) and self.duration > 0.0):
            raise ConfigError(f'a segment needs a duration > 0, got {self.duration}')
        if not (math.isfinite(self.rate) and self.rate > 0.0):
            raise ConfigError(f'a segment needs a rate > 0 (Hz), got {self.rate}')
        if self.kind not in KINDS:
            raise ConfigError(f'a segment is one of {", ".join(KINDS)}, got {self.kind!r}')
        if len(self.values) < (2 if self.kind == 'ramp' else 1):
            raise ConfigError(f'a {self.kind} segment needs more values, got {self.values}')

    def value(self, t: float) -> Pair:
        """Return the reference ``t`` s into the segment (clamped to it)."""
        t = min(max(t, 0.0), self.duration)
        n = len(self.values)
        if self.kind == 'steps':
            return self.values[min(int(t / self.duration * n), n - 1)]
        pos = t / self.duration * (n - 1)
        i = min(int(pos), n - 2)
        r = pos - i
        (a, b), (c, d) = self.values[i], self.values[i + 1]
        return (a + r * (c - a), b + r * (d - b))


class SourceProfile:
    """A cycle of segments, repeated (module doc)."""

    def __init__(self, segments: Sequence[Segment]) -> None:
        """Repeat ``segments`` in order (ConfigError when there is none)."""
        if not segments:
            raise ConfigError('a source profile needs at least one segment')
        self.segments = tuple(segments)
        self.period = sum(s.duration for s in self.segments)

    def at(self, t: float) -> tuple[Pair, float]:
        """Return the reference at ``t`` s (t >= 0) and the rate the source then publishes at."""
        local = math.fmod(max(t, 0.0), self.period)
        for seg in self.segments:
            if local < seg.duration:
                return seg.value(local), seg.rate
            local -= seg.duration
        seg = self.segments[-1]
        return seg.value(seg.duration), seg.rate

    def schedule(self, duration: float) -> Iterator[tuple[float, Pair]]:
        """Yield ``(t, reference)`` of each publication in ``[0, duration)``, at each rate."""
        t = 0.0
        while t < duration:
            value, rate = self.at(t)
            yield t, value
            t += 1.0 / rate


#: teleop key presses at 10 Hz, a smoother's ramp at 20 Hz, key presses at 5 Hz: 12 s a cycle,
#: within a Pioneer 2DX's limits (0.75 m/s, 1.75 rad/s)
TELEOP = SourceProfile((
    Segment(4.0, 10.0, 'steps', ((0.3, 0.0), (0.3, 0.6), (0.5, -0.4), (0.1, 0.0))),
    Segment(4.0, 20.0, 'ramp', ((0.1, 0.0), (0.5, 0.4), (0.1, 0.0))),
    Segment(4.0, 5.0, 'steps', ((0.4, 0.3), (0.2, -0.6), (0.0, 0.5), (0.3, 0.0))),
))


def velocity_error(samples: Sequence[tuple[float, float, float]],
                   sent: Sequence[tuple[float, float, float]],
                   start: float = -math.inf, end: float = math.inf) -> tuple[float, float]:
    """
    Return the RMS of ``u - u_ref`` and ``omega - omega_ref`` over the samples in the window.

    ``samples``: ``(t, u, omega)`` measured; ``sent``: ``(t, u_ref, omega_ref)`` the source
    published, in time order; each sample is compared with the newest reference sent at or
    before its time (what the robot was asked for then). Samples before the first reference
    or outside ``[start, end)`` are left out; ConfigError if none is left.
    """
    times = [s[0] for s in sent]
    su = sw = 0.0
    n = 0
    for t, u, w in samples:
        if not start <= t < end:
            continue
        i = bisect_right(times, t) - 1
        if i < 0:
            continue
        su += (u - sent[i][1]) ** 2
        sw += (w - sent[i][2]) ** 2
        n += 1
    if n == 0:
        raise ConfigError(f'no sample with a reference in [{start}, {end})')
    return math.sqrt(su / n), math.sqrt(sw / n)
