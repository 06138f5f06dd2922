"""
Plausibility of the samples a node receives: finite is not enough.

A message can hold only finite numbers and still describe what no Pioneer can do: a speed of
1e308 m/s, a pose 1e30 m from the origin, a speed that changed by 3 m/s within 10 ms. Such a
sample, learned or integrated, costs what the controller has learned or leaves it with
overflowing state. The nodes check every sample here before it reaches a controller:

- :class:`Limits`: the bounds, node parameters with sensible defaults (``plausible_*``);
- :class:`VelocityGuard`: speeds of a stream of (u, omega) samples within bounds, and the change
  between consecutive samples within what a bounded acceleration plus a step (noise,
  quantisation) allows; after a gap (no accepted sample for ``reset_gap`` seconds, or a time
  that went back) the next plausible sample starts afresh, so a rejected burst never leaves
  the stream blocked for longer than that gap;
- :class:`StampGuard`: the stamp of a stream of messages near the node's clock (sim time
  included), and not before the last accepted stamp unless the clock went back too (a sim or a
  bag started again); :class:`StampTolerance` holds its bounds;
- :func:`check_position`, :func:`check_speed`: single-sample checks;
- :class:`RejectionLog`: one log line per burst of rejections (the first, with the field and
  the value) and one when the stream is accepted again, with the count.

Every check raises :class:`~smnac_ros.core.errors.SampleError` naming the field, its value and
the bound, and changes nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

from smnac_ros.core.errors import ConfigError, SampleError
from smnac_ros.core.stamps import NS

__all__ = ['Limits', 'VelocityGuard', 'RejectionLog', 'StampGuard', 'StampTolerance',
           'check_position', 'check_speed', 'check_finite', 'positive_pair']

Pair = tuple[float, float]


def positive_pair(value: Sequence[float], name: str) -> Pair:
    """Return ``value`` as two finite numbers > 0, or raise ConfigError naming ``name``."""
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ConfigError(f'{name} must be two numbers, got {value!r}') from None
    if not (math.isfinite(a) and math.isfinite(b) and a > 0.0 and b > 0.0):
        raise ConfigError(f'{name} must be two finite numbers > 0, got {[a, b]}')
    return a, b


@dataclass(frozen=True)
class Limits:
    """
    What a sample may hold; beyond it the sample is rejected.

    ``speed`` (m/s, rad/s): largest |u|, |omega| of odometry, velocity references and commands
    (5 x the Pioneer 2DX's 0.75 m/s and 1.75 rad/s by default). ``acceleration`` (m/s^2,
    rad/s^2) and ``step`` (m/s, rad/s): consecutive measured velocities may differ by at most
    ``acceleration * dt + step`` (the model Pioneer accelerates at about 3 m/s^2 and 15 rad/s^2
    at full command; the step covers noise and quantisation). ``position`` (m): largest |x|,
    |y| of a pose or a reference point in the odom frame.
    """

    speed: Pair = (3.75, 8.75)
    acceleration: Pair = (10.0, 40.0)
    step: Pair = (0.25, 0.75)
    position: float = 1.0e4

    def __post_init__(self) -> None:
        """Every bound must be finite and > 0."""
        object.__setattr__(self, 'speed', positive_pair(self.speed, 'plausible_speed'))
        object.__setattr__(self, 'acceleration',
                           positive_pair(self.acceleration, 'plausible_acceleration'))
        object.__setattr__(self, 'step', positive_pair(self.step, 'plausible_velocity_step'))
        p = self.position
        if not (isinstance(p, (int, float)) and math.isfinite(p) and p > 0.0):
            raise ConfigError(f'plausible_position must be a finite number > 0, got {p!r}')
        object.__setattr__(self, 'position', float(p))


def check_finite(what: str, **values: float) -> None:
    """Raise SampleError naming the first of ``values`` that is not a finite number."""
    for name, v in values.items():
        if not math.isfinite(v):
            raise SampleError(f'{what} rejected: {name} = {v} is not finite')


def check_speed(what: str, names: tuple[str, str], v: Pair, bound: Pair) -> None:
    """Raise SampleError when ``|v[i]| > bound[i]`` (or v is not finite), naming the field."""
    for name, value, b in zip(names, v, bound):
        if not math.isfinite(value):
            raise SampleError(f'{what} rejected: {name} = {value} is not finite')
        if abs(value) > b:
            raise SampleError(f'{what} rejected: {name} = {value:.6g} beyond the plausible '
                              f'{b:g}')


def check_position(what: str, names: tuple[str, str], p: Pair, bound: float) -> None:
    """Raise SampleError when a coordinate of ``p`` is not finite or beyond ``bound`` (m)."""
    for name, value in zip(names, p):
        if not math.isfinite(value):
            raise SampleError(f'{what} rejected: {name} = {value} is not finite')
        if abs(value) > bound:
            raise SampleError(f'{what} rejected: {name} = {value:.6g} m beyond the plausible '
                              f'{bound:g} m')


class VelocityGuard:
    """
    Plausibility of a stream of measured velocities ``(u, omega)`` at stamps ``t``.

    :meth:`check` raises SampleError for a speed beyond ``limits.speed`` or a change from the
    last accepted sample beyond ``limits.acceleration * dt + limits.step``; it changes nothing.
    :meth:`accept` makes a checked sample the new reference. A sample more than ``reset_gap``
    seconds after the last accepted one, or stamped before it, is checked for its speed only.
    """

    def __init__(self, limits: Limits, what: str, names: tuple[str, str],
                 reset_gap: float) -> None:
        """Check the stream ``what`` (fields ``names``) against ``limits``."""
        self.limits = limits
        self.what = what
        self.names = names
        self.reset_gap = float(reset_gap)
        self._last: tuple[float, Pair] | None = None

    def reset(self) -> None:
        """Forget the last accepted sample: the next one is checked for its speed only."""
        self._last = None

    def check(self, t: float, v: Pair) -> None:
        """Raise SampleError if ``v`` at stamp ``t`` (s) is implausible; change nothing."""
        lim = self.limits
        check_speed(self.what, self.names, v, lim.speed)
        if self._last is None:
            return
        t0, v0 = self._last
        dt = t - t0
        if not (0.0 <= dt <= self.reset_gap):
            return
        for name, a, b, acc, step in zip(self.names, v, v0, lim.acceleration, lim.step):
            allowed = acc * dt + step
            if abs(a - b) > allowed:
                raise SampleError(
                    f'{self.what} rejected: {name} went from {b:.6g} to {a:.6g} in {dt:.3g} s, '
                    f'more than the plausible {allowed:.3g} (plausible_acceleration {acc:g} '
                    f'x dt + plausible_velocity_step {step:g})')

    def accept(self, t: float, v: Pair) -> None:
        """Make ``v`` at ``t`` the last accepted sample (call after :meth:`check`)."""
        self._last = (float(t), (float(v[0]), float(v[1])))


@dataclass(frozen=True)
class StampTolerance:
    """
    How far a message's stamp may lie from the node's clock (s), ahead and behind.

    ``lead``: ahead of the clock (what clock skew between machines, and a data message
    overtaking the ``/clock`` tick of its own step, allow: a fraction of a second). ``lag``:
    behind it (transport and processing delay; older data is stale anyway). Both finite > 0.
    """

    lead: float = 0.5
    lag: float = 5.0

    def __post_init__(self) -> None:
        """Both bounds must be finite numbers > 0."""
        for name in ('lead', 'lag'):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ConfigError(f'max_stamp_{name} must be a finite number > 0 (s), got '
                                  f'{v!r}')
            object.__setattr__(self, name, float(v))


def _s(t_ns: int) -> str:
    return f'{t_ns / NS:.9g} s'


class StampGuard:
    """
    Plausibility of the stamps of one stream of messages (odometry, references).

    The node's clock ``now_ns`` (ROS time: sim time under ``use_sim_time``) judges a stamp
    ``t``; the caller passes ``now_ns <= 0`` while that clock has not started (sim time before
    the first ``/clock``). :meth:`check` raises SampleError, and changes nothing, when

    1. the clock runs and ``t`` lies more than ``tolerance.lead`` ahead of it or more than
       ``tolerance.lag`` behind it;
    2. (``monotonic`` streams) ``t`` lies before the last accepted stamp ``L`` while the clock
       has not gone back since ``L`` was accepted (a stamp that goes back is a sim or a bag
       started again only when the node's clock says so; a clock that had not started when
       ``L`` was accepted cannot say, and the clock check alone applies);
    3. the clock has not started and ``t`` lies more than ``tolerance.lag`` after ``L``
       (or, ``monotonic``, before it): nothing else can judge it.

    An equal stamp (a lockstep step repeated) passes. The first stamp with the clock not
    started passes rule 3 (there is no ``L``). :meth:`accept` makes a checked stamp ``L``.
    """

    def __init__(self, tolerance: StampTolerance, what: str, monotonic: bool) -> None:
        """Check the stamps of ``what`` (``header.stamp`` in the messages) within ``tolerance``."""
        self.tolerance = tolerance
        self.what = what
        self.monotonic = bool(monotonic)
        self._last: int | None = None
        self._last_clock: int | None = None

    @property
    def last_ns(self) -> int | None:
        """Return the last accepted stamp (None: none yet)."""
        return self._last

    def reset(self) -> None:
        """Forget the last accepted stamp."""
        self._last = self._last_clock = None

    def check(self, t_ns: int, now_ns: int) -> None:
        """Raise SampleError if stamp ``t_ns`` is implausible at clock ``now_ns``."""
        tol, last = self.tolerance, self._last
        what = f'{self.what} rejected: header.stamp = {_s(t_ns)}'
        if now_ns > 0:
            ahead = (t_ns - now_ns) / NS
            if ahead > tol.lead:
                raise SampleError(f"{what} lies {ahead:.6g} s ahead of the node's clock "
                                  f'({_s(now_ns)}), more than max_stamp_lead {tol.lead:g} s')
            if -ahead > tol.lag:
                raise SampleError(f"{what} lies {-ahead:.6g} s behind the node's clock "
                                  f'({_s(now_ns)}), more than max_stamp_lag {tol.lag:g} s')
            if (self.monotonic and last is not None and t_ns < last
                    and self._last_clock is not None and now_ns >= self._last_clock):
                raise SampleError(f'{what} lies {(last - t_ns) / NS:.6g} s before the last '
                                  f"accepted one ({_s(last)}) while the node's clock did not "
                                  'go back')
            return
        if last is None:
            return
        if t_ns - last > tol.lag * NS:
            raise SampleError(f'{what} lies {(t_ns - last) / NS:.6g} s after the last accepted '
                              f'one ({_s(last)}), more than max_stamp_lag {tol.lag:g} s, and '
                              "the node's clock has not started to judge it")
        if self.monotonic and t_ns < last:
            raise SampleError(f'{what} lies {(last - t_ns) / NS:.6g} s before the last '
                              f"accepted one ({_s(last)}), and the node's clock has not "
                              'started to say that time went back')

    def accept(self, t_ns: int, now_ns: int) -> None:
        """Make ``t_ns`` (checked at clock ``now_ns``) the last accepted stamp."""
        self._last = int(t_ns)
        self._last_clock = int(now_ns) if now_ns > 0 else None


class RejectionLog:
    """
    One log line per burst of rejections of one input stream, not one per message.

    A burst is a run of rejections less than ``quiet`` seconds apart (good samples in between,
    from another publisher say, do not end it). :meth:`reject` returns the line to log for the
    first rejection of a burst (None for the rest); :meth:`accept` returns, at the first good
    sample ``quiet`` seconds after the last rejection, a line with the burst's size.
    """

    def __init__(self, what: str, quiet: float = 2.0) -> None:
        """Name the stream ``what`` in the lines; ``quiet`` (s) ends a burst."""
        self.what = what
        self.quiet = float(quiet)
        self.burst = 0
        self.total = 0
        self.last_reason = ''
        self._last = -math.inf

    def reject(self, now: float, reason: str) -> str | None:
        """Count a rejection at ``now`` (s, steady clock); return a line if it starts a burst."""
        new = self.burst == 0
        self.burst += 1
        self.total += 1
        self.last_reason = reason
        self._last = now
        if new:
            return (f'{reason} (ignored; further rejections of {self.what} are counted in '
                    '/diagnostics and summed up when it has been good for '
                    f'{self.quiet:g} s)')
        return None

    def accept(self, now: float) -> str | None:
        """Note a good sample at ``now``; return the summary line if it ends a burst."""
        if self.burst == 0 or now - self._last < self.quiet:
            return None
        n, self.burst = self.burst, 0
        return (f'{self.what} accepted again after {n} rejected message(s) (last: '
                f'{self.last_reason})')
