"""
Filtered derivative of the velocity reference, dx_ref/dt of Eq. 28, and the rules on sample times.

x_ref is not measured with its derivative: it is differentiated over its sample times and
smoothed by a first-order low-pass filter of time constant ``tau`` (cut-off 1 / (2 pi tau)),
discretised as ``y += dt / (tau + dt) (raw - y)``.

Every sampled-data object of the package (this filter, the SMNAC, the baselines) takes a
sample only at a time that :func:`check_time` accepts, and updates transactionally: the new
state is computed aside and committed only when it is finite; a rejected sample raises
:class:`~smnac_ros.core.errors.SampleError` and leaves the state exactly as it was.
"""

from __future__ import annotations

import math
import operator
from typing import Any, NamedTuple, Sequence

import numpy as np

from smnac_ros.core.errors import ConfigError, SampleError
from smnac_ros.core.smnac.laws import filtered_derivative

__all__ = ['FilteredDerivative', 'DerivativeState', 'all_finite', 'check_time', 'check_sample',
           'check_pair', 'checked_sample', 'checked_pair', 'MAX_TIME', 'MIN_SAMPLE_INTERVAL',
           'PLAUSIBLE_FACTOR', 'DEFAULT_BOUND', 'non_finite_derivative']

#: sample times beyond this magnitude (s) are rejected: a ROS stamp cannot hold them
#: (int32 seconds, or int64 nanoseconds: 9.2e9 s), and at 1e16 s a float no longer advances
#: by a control period
MAX_TIME = 1e10
#: a sample closer than this to the previous one (s) is rejected: a tenth of the shortest
#: control period the package supports (1 ms); the difference quotients over a shorter
#: interval are noise, and the least squares' prior is sized from the first interval
MIN_SAMPLE_INTERVAL = 1e-4
#: velocities (measured, referenced or applied) beyond this multiple of the speed limits are
#: rejected: finite is not enough, what no Pioneer can do must not reach what is learned
PLAUSIBLE_FACTOR = 5.0
#: the derivative filter's default bound on its samples
DEFAULT_BOUND = 1e6


def all_finite(*values: float) -> bool:
    """
    Return True when every one of ``values`` is a finite number.

    A finite sum says so at once (an inf or a NaN makes the sum an inf or a NaN); only a sum
    that is not finite, which finite values can also give by overflowing, asks each value.
    """
    return math.isfinite(sum(values)) or all(map(math.isfinite, values))


def non_finite_derivative(x: Any, t: float, dt: float) -> str:
    """Return the message of a sample whose filtered derivative would not be finite."""
    return (f'derivative filter: sample {list(x)} at t={t} gives a non-finite derivative over '
            f'dt={dt:g} s: rejected')


def check_time(t: float, t_prev: float | None) -> float:
    """
    Return ``t`` as a float if a sample may be taken at it after one at ``t_prev``.

    Raises
    ------
    SampleError
        ``t`` is not a finite number within ``MAX_TIME``, not after ``t_prev``, or closer
        to it than ``MIN_SAMPLE_INTERVAL``.

    """
    try:
        t = float(t)
    except (TypeError, ValueError):
        raise SampleError(f'sample time {t!r} is not a number: rejected') from None
    if not math.isfinite(t):
        raise SampleError(f'non-finite sample time {t} rejected')
    if abs(t) > MAX_TIME:
        raise SampleError(f'sample time {t} rejected: beyond {MAX_TIME:g} s, which no ROS '
                          'stamp holds')
    if t_prev is not None:
        if t <= t_prev:
            raise SampleError(f'sample time {t} is not after the previous one ({t_prev}): '
                              'rejected')
        if t - t_prev < MIN_SAMPLE_INTERVAL:
            raise SampleError(f'sample time {t} is only {t - t_prev:.3g} s after the previous '
                              f'one ({t_prev}), under {MIN_SAMPLE_INTERVAL:g} s: rejected')
    return t


Bound = tuple[float, float]


def _pair(t: float, name: str, value) -> tuple[float, float]:
    try:
        a, b = value
        return float(a), float(b)
    except (TypeError, ValueError):
        raise SampleError(f'{name} needs two numbers, got {value!r}: rejected at t={t}') from None


def _plausible(t: float, name: str, v: tuple[float, float], bound: Bound) -> None:
    if not (math.isfinite(v[0]) and math.isfinite(v[1])):
        raise SampleError(f'non-finite {name} {list(v)} rejected at t={t}')
    if not (abs(v[0]) <= bound[0] and abs(v[1]) <= bound[1]):
        raise SampleError(
            f'implausible {name} = {list(v)} rejected at t={t}: beyond {PLAUSIBLE_FACTOR:g} x '
            f'the speed limits {[b / PLAUSIBLE_FACTOR for b in bound]}')


def checked_pair(t: float, name: str, value, bound: Bound) -> tuple[float, float]:
    """
    Return ``value`` as two floats within ``bound`` (``PLAUSIBLE_FACTOR`` x the limits).

    ``bound`` is two floats.

    Raises
    ------
    SampleError
        ``value`` is not two finite numbers within ``bound``; the message names it ``name``.

    """
    v = _pair(t, name, value)
    if not (abs(v[0]) <= bound[0] and abs(v[1]) <= bound[1]):  # also false for a NaN
        _plausible(t, name, v, bound)
    return v


def check_pair(t: float, name: str, value, bound: Bound) -> np.ndarray:
    """
    Return ``value`` as an array of two numbers within ``bound``, as :func:`checked_pair`.

    The array is new: the caller may reuse ``value``.
    """
    return np.array(checked_pair(t, name, value, bound))


def checked_sample(t: float, t_prev: float | None, x, x_ref,
                   bound: Bound) -> tuple[float, tuple[float, float], tuple[float, float]]:
    """
    Return ``t, x, x_ref`` of a velocity sample as a float and two pairs of floats, checked.

    ``bound`` is two floats: ``PLAUSIBLE_FACTOR`` times the speed limits.

    Raises
    ------
    SampleError
        ``x`` or ``x_ref`` is not two finite numbers, ``t`` is not a time :func:`check_time`
        accepts after ``t_prev``, or ``x`` or ``x_ref`` is beyond ``bound`` (checked in this
        order: the message says the first).

    """
    u, w = v = _pair(t, 'x', x)
    ur, wr = vr = _pair(t, 'x_ref', x_ref)
    b0, b1 = bound
    if not (abs(u) <= b0 and abs(w) <= b1 and abs(ur) <= b0 and abs(wr) <= b1):
        if not all(math.isfinite(a) for a in (u, w, ur, wr)):  # false for a NaN too
            raise SampleError(f'non-finite sample rejected at t={t}: x={list(v)}, '
                              f'x_ref={list(vr)}')
        t = check_time(t, t_prev)
        _plausible(t, 'x', v, bound)
        _plausible(t, 'x_ref', vr, bound)
    return check_time(t, t_prev), v, vr


def check_sample(t: float, t_prev: float | None, x, x_ref,
                 bound: Bound) -> tuple[float, np.ndarray, np.ndarray]:
    """Return ``t, x, x_ref`` as a float and two new arrays, checked as :func:`checked_sample`."""
    t, v, vr = checked_sample(t, t_prev, x, x_ref, bound)
    return t, np.array(v), np.array(vr)


class DerivativeState(NamedTuple):
    """What the filter remembers: never changed in place, replaced by each sample."""

    value: np.ndarray           # the filtered derivative
    prev: np.ndarray | None     # the last sample (None: none yet)
    t_prev: float | None        # its time


class FilteredDerivative:
    """First-order filtered difference quotient of a vector signal over its sample times."""

    def __init__(self, tau: float, max_gap: float, size: int = 2,
                 bound: float | np.ndarray = DEFAULT_BOUND) -> None:
        """
        ``tau``: filter time constant (s); a gap longer than ``max_gap`` restarts it.

        ``bound``: a sample beyond it (in absolute value, per element) is rejected; with a
        bound, every difference quotient over at least ``MIN_SAMPLE_INTERVAL`` is finite.
        """
        self.tau = float(tau)
        self.max_gap = float(max_gap)
        self.size = int(size)
        self.bound = np.broadcast_to(np.asarray(bound, dtype=float), (self.size,)).copy()
        if not (np.all(self.bound > 0.0) and np.all(np.isfinite(self.bound))):
            raise ConfigError(f'derivative filter bound must be positive and finite, '
                              f'got {bound}')
        self.state = DerivativeState(np.zeros(self.size), None, None)

    @property
    def value(self) -> np.ndarray:
        """Return the filtered derivative after the last sample (zero before two samples)."""
        return self.state.value

    def reset(self) -> None:
        """Forget the history: the next sample gives a zero derivative."""
        self.state = DerivativeState(np.zeros(self.size), None, None)

    def propose(self, t: float, x: np.ndarray) -> tuple[DerivativeState, float]:
        """
        Return the state after sample ``x`` at time ``t`` and the interval dt, changing nothing.

        dt is 0 for a first sample or after a gap longer than ``max_gap`` (the filter restarts
        from a zero derivative). Raises :class:`SampleError` for a time :func:`check_time`
        rejects, a sample that is not ``size`` finite numbers within ``bound``, or a
        derivative that would not be finite.
        """
        s = self.state
        t = check_time(t, s.t_prev)
        try:
            x = np.array(x, dtype=float)  # a copy: the caller may reuse its array
        except (TypeError, ValueError):
            raise SampleError(f'derivative filter: sample {x!r} at t={t} is not numbers: '
                              'rejected') from None
        # within the bound, element by element, on floats (false for a NaN)
        if not (x.shape == (self.size,)
                and all(map(operator.le, map(abs, x.tolist()), self.bound.tolist()))):
            raise SampleError(f'derivative filter: sample {x.tolist()} at t={t} is not '
                              f'{self.size} finite numbers within {self.bound.tolist()}: '
                              'rejected')
        state, dt, _ = self._advance(s, x.tolist(), t)
        return state, dt

    def propose_pair(self, t: float, x: tuple[float, float]
                     ) -> tuple[DerivativeState, float, tuple[float, float]]:
        """
        Return :meth:`propose` of a pair already checked, and the new derivative as floats.

        For a filter of size 2 whose caller has checked what :meth:`propose` checks: ``t``
        by :func:`check_time` after this filter's last sample, ``x`` two floats within
        ``bound`` (:func:`checked_sample` with the same bound does both). Then the answer is
        :meth:`propose`'s, on floats, without checking again; the derivative that would not
        be finite still raises :class:`SampleError`.
        """
        return self._advance(self.state, x, t)

    def _advance(self, s: DerivativeState, x: Sequence[float], t: float
                 ) -> tuple[DerivativeState, float, tuple[float, ...]]:
        """
        Return the state after the checked sample ``x`` (floats) at ``t``, dt, and its value.

        dt 0 and a zero derivative for a first sample or after a gap longer than ``max_gap``;
        raises :class:`SampleError` for a derivative that would not be finite (bounded
        samples over at least MIN_SAMPLE_INTERVAL cannot overflow the quotient: this is the
        safety net behind that argument).
        """
        dt = 0.0 if s.t_prev is None else t - s.t_prev
        if s.prev is None or dt > self.max_gap:
            return (DerivativeState(np.zeros(self.size), np.array(x, dtype=float), t), 0.0,
                    (0.0,) * self.size)
        value = self._filtered(s, x, dt)
        if not all(map(math.isfinite, value)):
            raise SampleError(non_finite_derivative(x, t, dt))
        return (DerivativeState(np.array(value, dtype=float), np.array(x, dtype=float), t), dt,
                tuple(value))

    def _filtered(self, s: DerivativeState, x: Sequence[float], dt: float) -> list[float]:
        """Return the filter's new value (the law :func:`.laws.filtered_derivative`)."""
        return [filtered_derivative(v, a, b, dt, self.tau)
                for a, b, v in zip(x, s.prev.tolist(), s.value.tolist())]

    def commit(self, state: DerivativeState) -> None:
        """Install a state returned by :meth:`propose`."""
        self.state = state

    def update(self, t: float, x: np.ndarray) -> float:
        """
        Add sample ``x`` at time ``t``; return dt, 0 for a first sample or after a gap.

        A sample :meth:`propose` rejects raises :class:`SampleError` and changes nothing.
        """
        state, dt = self.propose(t, x)
        self.state = state
        return dt
