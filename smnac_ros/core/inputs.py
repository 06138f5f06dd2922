"""
A controller's inputs, paired and watched without ROS: what a node decides on each message.

- :class:`OdometryHistory`: the odometry of one time base in stamp order, and the sample a
  stamp belongs to (:meth:`OdometryHistory.at`: the newest one not newer than the stamp).
- :class:`ReferenceMatcher` (smnac_controller): pairs each velocity reference with the odometry
  of its stamp. It waits for that odometry when the reference comes first, answers a repeated
  step again, ignores a reference stamped before the last sample, finds the odometry stale when
  the sample of the stamp lies more than the timeout before it, drops a reference older than
  every odometry held, and starts a new time base when the odometry's time goes back (a sim or
  a bag started again).
- :class:`HorizonWait` (kinematic_controller): holds the odometry whose stamp lies beyond the
  received reference horizon for a moment, until a horizon reaching it comes or the wait ends.
- :class:`Watchdog`: says stop when an input has not been received within its timeout, on the
  clock value the caller passes, and which check starts an outage (to count and warn once).

Stamps are integer nanoseconds (:mod:`smnac_ros.core.stamps`). Each decision is returned, not
acted on: the node counts, logs and publishes.
"""

from __future__ import annotations

from collections import deque
from enum import Enum
from typing import Iterator, NamedTuple

from smnac_ros.core.errors import ConfigError
from smnac_ros.core.model import RobotState
from smnac_ros.core.reference import Reference
from smnac_ros.core.stamps import NS

__all__ = [
    'HeldOdometry',
    'HorizonWait',
    'Match',
    'OdometryArrival',
    'OdometryHistory',
    'OdometrySample',
    'ReferenceMatcher',
    'Stop',
    'VelocityReference',
    'Verdict',
    'Watchdog',
    'WATCHDOG_LATE_NS',
    'WATCHDOG_RATE',
]

Pair = tuple[float, float]

#: rate of the nodes' stale-input watchdogs on the node clock (Hz)
WATCHDOG_RATE = 20.0
#: a watchdog tick this late (ns) follows a stall of the process: it lets the queued inputs in
#: (:class:`Watchdog`'s ``late_ns``): three periods
WATCHDOG_LATE_NS = int(3 * NS / WATCHDOG_RATE)


class OdometrySample(NamedTuple):
    """Measured velocities ``x = (u, omega)`` of the odometry stamped ``t_ns``."""

    t_ns: int
    x: Pair


class VelocityReference(NamedTuple):
    """A velocity reference ``x_ref = (u_ref, omega_ref)`` stamped ``t_ns`` in ``frame``."""

    t_ns: int
    xref: Pair
    frame: str


class OdometryHistory:
    """
    The last ``size`` odometry samples of one time base, in increasing stamp order.

    :meth:`append` takes only a sample newer than the latest (the caller decides what an equal
    or older stamp means, :class:`ReferenceMatcher` does).
    """

    def __init__(self, size: int = 50) -> None:
        """Keep the newest ``size`` samples (ConfigError unless ``size >= 1``)."""
        if size < 1:
            raise ConfigError(f'the odometry history needs size >= 1, got {size}')
        self._samples: deque[OdometrySample] = deque(maxlen=size)

    def __len__(self) -> int:
        """Return the number of samples held."""
        return len(self._samples)

    def __iter__(self) -> Iterator[OdometrySample]:
        """Iterate over the samples held, oldest first."""
        return iter(self._samples)

    @property
    def latest(self) -> OdometrySample | None:
        """Return the newest sample, None when empty."""
        return self._samples[-1] if self._samples else None

    def append(self, sample: OdometrySample) -> None:
        """Add a sample newer than every one held (ValueError otherwise); drop the oldest."""
        latest = self.latest
        if latest is not None and sample.t_ns <= latest.t_ns:
            raise ValueError(f'odometry stamped {sample.t_ns} ns is not newer than the latest '
                             f'({latest.t_ns} ns)')
        self._samples.append(sample)

    def clear(self) -> None:
        """Forget every sample (a new time base starts)."""
        self._samples.clear()

    def at(self, t_ns: int) -> OdometrySample | None:
        """
        Return the odometry a sample stamped ``t_ns`` belongs to: the newest not newer than it.

        That is the measurement the robot had at ``t_ns`` (a zero-order hold of the odometry).
        None when every sample held is newer than ``t_ns`` (or none is held): no measurement
        of that time is known, and a later one is not taken for it.
        """
        for sample in reversed(self._samples):
            if sample.t_ns <= t_ns:
                return sample
        return None


class Verdict(Enum):
    """What to do with a velocity reference (:class:`ReferenceMatcher`)."""

    #: compute the command of the sample with the matched odometry
    SAMPLE = 'sample'
    #: the odometry of the stamp lies more than the timeout before it: zero command
    STALE = 'stale'
    #: no odometry of the stamp yet: wait for it (decided when one at or after it comes)
    PENDING = 'pending'
    #: older than every odometry held: it cannot be paired; dropped, no command
    UNMATCHED = 'unmatched'
    #: the stamp of the last sample again (a lockstep step repeated): answer the last command
    REPEAT = 'repeat'
    #: stamped before the last sample: ignored
    OUT_OF_ORDER = 'out_of_order'


class Match(NamedTuple):
    """
    The decision on one velocity reference.

    ``odometry`` is the matched sample (SAMPLE), or the one found too far away (STALE), else
    None. ``replaced`` is a pending reference this one took the place of (it is dropped).
    """

    verdict: Verdict
    reference: VelocityReference
    odometry: OdometrySample | None = None
    replaced: VelocityReference | None = None


class OdometryArrival(NamedTuple):
    """
    What one odometry sample did (:meth:`ReferenceMatcher.odometry`).

    ``repeated``: the stamp of the latest odometry again (a lockstep sim waiting for its
    command), nothing else happened. ``restarted_from``: the latest stamp before this one, when
    this one is older: the time base restarted. ``released``: the decision on the pending
    reference this odometry completed.
    """

    repeated: bool = False
    restarted_from: int | None = None
    released: Match | None = None


class ReferenceMatcher:
    """
    Pair each velocity reference with the odometry of its stamp (smnac_controller's inputs).

    A reference stamped ``t`` is paired with :meth:`OdometryHistory.at` ``(t)``, the newest
    odometry not newer than ``t``; when every odometry held is older than ``t`` and the newest
    lies within ``timeout_ns`` of it, the reference waits (one at most: a newer reference
    replaces a waiting one) for an odometry stamped at or after ``t``. The paired odometry
    more than ``timeout_ns`` before ``t`` is stale. A reference stamped at or before the last
    sample (the last SAMPLE's stamp) is a repeat or out of order. An odometry stamped before
    the latest one restarts the time base: the history, the waiting reference and the last
    sample are forgotten.
    """

    def __init__(self, timeout_ns: int, size: int = 50) -> None:
        """Find odometry ``timeout_ns`` before a reference stale; hold ``size`` samples."""
        self.timeout_ns = int(timeout_ns)
        self.history = OdometryHistory(size)
        self._pending: VelocityReference | None = None
        self._last_sample_ns: int | None = None

    @property
    def pending(self) -> VelocityReference | None:
        """Return the reference waiting for its odometry, if any."""
        return self._pending

    @property
    def last_sample_ns(self) -> int | None:
        """Return the stamp of the last SAMPLE of this time base (None: none yet)."""
        return self._last_sample_ns

    def restart(self) -> None:
        """Start a new time base: forget the odometry, the waiting reference, the last sample."""
        self.history.clear()
        self._pending = None
        self._last_sample_ns = None

    def odometry(self, t_ns: int, x: Pair) -> OdometryArrival:
        """Take an odometry sample; decide the waiting reference it completes."""
        latest = self.history.latest
        restarted_from = None
        if latest is not None and t_ns <= latest.t_ns:
            if t_ns == latest.t_ns:
                return OdometryArrival(repeated=True)
            restarted_from = latest.t_ns
            self.restart()
        self.history.append(OdometrySample(int(t_ns), (float(x[0]), float(x[1]))))
        released = None
        if self._pending is not None and t_ns >= self._pending.t_ns:
            ref, self._pending = self._pending, None
            released = self._decide(ref)
        return OdometryArrival(restarted_from=restarted_from, released=released)

    def reference(self, ref: VelocityReference) -> Match:
        """Decide a velocity reference: SAMPLE, STALE, PENDING, UNMATCHED, REPEAT, OUT_OF_ORDER."""
        last = self._last_sample_ns
        if last is not None and ref.t_ns <= last:
            return Match(Verdict.REPEAT if ref.t_ns == last else Verdict.OUT_OF_ORDER, ref)
        replaced, self._pending = self._pending, None
        return self._decide(ref)._replace(replaced=replaced)

    def _decide(self, ref: VelocityReference) -> Match:
        latest = self.history.latest
        if latest is None or (latest.t_ns < ref.t_ns
                              and ref.t_ns - latest.t_ns <= self.timeout_ns):
            self._pending = ref
            return Match(Verdict.PENDING, ref)
        odom = self.history.at(ref.t_ns)
        if odom is None:
            return Match(Verdict.UNMATCHED, ref)
        if ref.t_ns - odom.t_ns > self.timeout_ns:
            # the stamp does not advance the time base: a reference stamped far ahead of
            # every odometry must not make the good ones that follow look out of order
            return Match(Verdict.STALE, ref, odom)
        self._last_sample_ns = ref.t_ns
        return Match(Verdict.SAMPLE, ref, odom)


class HeldOdometry(NamedTuple):
    """An odometry sample held for a horizon until ``deadline`` (s, the caller's clock)."""

    deadline: float
    t_ns: int
    state: RobotState
    frame: str


class HorizonWait:
    """
    Hold the odometry whose stamp lies beyond the received horizon (kinematic_controller).

    With a lagging reference stream (lockstep sim time, say) the next horizon usually comes
    within a moment; waiting up to ``wait`` seconds for it beats extrapolating the last one.
    One sample at most is held: the caller releases it when a newer odometry comes.
    """

    def __init__(self, wait: float) -> None:
        """Wait up to ``wait`` seconds (0: never wait)."""
        self.wait = float(wait)
        self._held: HeldOdometry | None = None

    @property
    def held(self) -> HeldOdometry | None:
        """Return the odometry held, if any."""
        return self._held

    def needed(self, reference: Reference | None, t: float) -> bool:
        """Return True when odometry stamped ``t`` (s) should wait for a longer horizon."""
        return (reference is not None and len(reference) > 1 and self.wait > 0.0
                and t > reference.end)

    def hold(self, now: float, t_ns: int, state: RobotState, frame: str) -> None:
        """Hold odometry ``state`` stamped ``t_ns`` until ``now + wait``."""
        self._held = HeldOdometry(now + self.wait, int(t_ns), state, frame)

    def release(self) -> HeldOdometry | None:
        """Return the odometry held (None if none) and hold nothing."""
        held, self._held = self._held, None
        return held

    def reached(self, reference: Reference) -> HeldOdometry | None:
        """Release the odometry held when ``reference`` reaches its stamp."""
        if self._held is not None and reference.end >= self._held.t_ns / NS:
            return self.release()
        return None

    def expired(self, now: float) -> HeldOdometry | None:
        """Release the odometry held when its deadline has passed at ``now``."""
        if self._held is not None and now >= self._held.deadline:
            return self.release()
        return None


class Stop(NamedTuple):
    """The watchdog's stop: ``stale`` names the input; ``new`` is the outage's first check."""

    stale: str
    new: bool


class Watchdog:
    """
    Stop when an input has not been received within its timeout.

    ``timeouts_ns`` maps each input's name to its timeout, in the order checked: the first
    stale one names the stop. Nothing stops until ``armed_by`` has been received once (a node
    never commanded leaves its output to others); once armed, an input never received is
    stale. An outage runs from the first check that stops to the first that does not; a stop
    is ``new`` at its first check and whenever the stale input changes.

    With ``late_ns``, a check that comes more than ``late_ns`` after the one before judges
    nothing: the process was not running in between, and the inputs that came meanwhile
    wait in its queue (an rclpy executor runs a ready timer before the subscriptions that
    are ready with it), so their age says nothing yet; the next check judges, late or not. A
    stop comes at most one check later than without it.
    """

    def __init__(self, timeouts_ns: dict[str, int], armed_by: str,
                 late_ns: int | None = None) -> None:
        """Watch the inputs of ``timeouts_ns``; ConfigError if ``armed_by`` is not one."""
        if armed_by not in timeouts_ns:
            raise ConfigError(f'the watchdog is armed by {armed_by!r}, which it does not '
                              f'watch ({", ".join(timeouts_ns)})')
        self.timeouts_ns = {name: int(t) for name, t in timeouts_ns.items()}
        self.armed_by = armed_by
        self.late_ns = None if late_ns is None else int(late_ns)
        self._received: dict[str, int] = {}
        self._outage = ''
        self._checked: int | None = None
        self._deferred = False

    def received(self, name: str, now_ns: int) -> None:
        """Note that input ``name`` came at ``now_ns``."""
        if name not in self.timeouts_ns:
            raise KeyError(name)
        self._received[name] = int(now_ns)

    def last_received(self, name: str) -> int | None:
        """Return when input ``name`` last came (None: never)."""
        return self._received.get(name)

    def fresh(self, name: str, now_ns: int) -> bool:
        """Return True when input ``name`` came within its timeout of ``now_ns``."""
        rx = self._received.get(name)
        return rx is not None and now_ns - rx <= self.timeouts_ns[name]

    def check(self, now_ns: int) -> Stop | None:
        """Return the stop at ``now_ns``, or None while armed inputs are fresh (or unarmed)."""
        last, self._checked = self._checked, int(now_ns)
        late = self.late_ns is not None and last is not None and now_ns - last > self.late_ns
        if late and not self._deferred:  # the queued inputs first, once
            self._deferred = True
            return None
        self._deferred = False
        if self.armed_by not in self._received:
            return None
        for name in self.timeouts_ns:
            if not self.fresh(name, now_ns):
                new = name != self._outage
                self._outage = name
                return Stop(name, new)
        self._outage = ''
        return None
