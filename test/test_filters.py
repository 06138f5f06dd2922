"""
Tests of smnac_ros.core.filters: hand-computed values, and rejections that change nothing.

The derivative filter is ``y += k (raw - y)`` with ``k = dt / (tau + dt)`` and
``raw = (x - x_prev) / dt``; with tau = 0.125 s and binary-exact times every value below is
worked out by hand.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from smnac_ros.core.errors import ConfigError, SampleError
from smnac_ros.core.filters import (
    check_pair,
    check_sample,
    check_time,
    checked_pair,
    checked_sample,
    DerivativeState,
    FilteredDerivative,
    MAX_TIME,
    MIN_SAMPLE_INTERVAL,
)

pytestmark = pytest.mark.no_ros

#: every value here is a few float operations on binary-exact numbers
TOL = 1e-12
#: PLAUSIBLE_FACTOR x speed limits of (0.5 m/s, 1.0 rad/s)
BOUND = (2.5, 5.0)


def make_filter() -> FilteredDerivative:
    """Return the filter of the hand computation: tau 0.125 s, restart after gaps > 0.5 s."""
    return FilteredDerivative(tau=0.125, max_gap=0.5, size=2, bound=10.0)


def test_filtered_derivative_by_hand() -> None:
    """Six samples: first, two at k = 1/2, one at the gap limit (k = 0.8), a restart, one."""
    f = make_filter()
    # (t, x, dt returned, filtered derivative after it)
    steps = [
        (0.0, (1.0, 2.0), 0.0, (0.0, 0.0)),        # first sample: zero derivative
        (0.125, (2.0, 2.0), 0.125, (4.0, 0.0)),    # raw (8, 0), k = 0.125 / 0.25 = 1/2
        (0.25, (2.0, 3.0), 0.125, (2.0, 4.0)),     # raw (0, 8): 4 + (0 - 4) / 2, 0 + 8 / 2
        (0.75, (3.0, 3.0), 0.5, (2.0, 0.8)),       # dt = max_gap: no restart; k = 0.8, raw (2, 0)
        (1.375, (0.0, 0.0), 0.0, (0.0, 0.0)),      # dt = 0.625 > max_gap: restart from zero
        (1.5, (1.0, -1.0), 0.125, (4.0, -4.0)),    # raw (8, -8) from the restart's sample
    ]
    for t, x, dt, value in steps:
        assert f.update(t, np.array(x)) == pytest.approx(dt, abs=TOL)
        assert f.value.tolist() == pytest.approx(value, abs=TOL), t
        assert f.state.t_prev == t and f.state.prev.tolist() == list(x)


def test_propose_changes_nothing_and_commit_installs() -> None:
    """The next state is proposed aside; the filter moves only at commit."""
    f = make_filter()
    f.update(0.0, (1.0, 2.0))
    before = f.state
    state, dt = f.propose(0.125, (2.0, 2.0))
    assert f.state is before and dt == 0.125
    assert state.value.tolist() == pytest.approx([4.0, 0.0], abs=TOL)
    f.commit(state)
    assert f.state is state


def test_the_callers_array_may_be_reused() -> None:
    """The filter copies its sample: changing the caller's array later changes nothing."""
    f = make_filter()
    x = np.array([1.0, 2.0])
    f.update(0.0, x)
    x[:] = 7.0
    assert f.state.prev.tolist() == [1.0, 2.0]
    f.update(0.125, np.array([2.0, 2.0]))
    assert f.value.tolist() == pytest.approx([4.0, 0.0], abs=TOL)


def test_reset_forgets_the_history() -> None:
    """After reset the next sample is a first one: zero derivative, dt 0."""
    f = make_filter()
    f.update(0.0, (1.0, 2.0))
    f.update(0.125, (2.0, 2.0))
    f.reset()
    assert isinstance(f.state, DerivativeState)
    assert f.state.prev is None and f.state.t_prev is None
    assert f.value.tolist() == [0.0, 0.0]
    assert f.update(0.25, (5.0, 5.0)) == 0.0 and f.value.tolist() == [0.0, 0.0]


def _snapshot(f: FilteredDerivative) -> tuple:
    """Return the filter's state as bytes, to compare bit for bit."""
    s = f.state
    return (s.value.tobytes(), None if s.prev is None else s.prev.tobytes(),
            None if s.t_prev is None else float(s.t_prev).hex())


@pytest.mark.parametrize('t,x,why', [
    (0.25, (math.nan, 0.0), 'not 2 finite numbers'),
    (0.25, (0.0, math.inf), 'not 2 finite numbers'),
    (0.25, (10.5, 0.0), 'within'),                       # beyond the bound of 10
    (0.25, (1.0, 2.0, 3.0), 'not 2 finite numbers'),     # wrong size
    (0.25, ('a', 'b'), 'not numbers'),
    (0.125, (1.0, 1.0), 'not after the previous one'),   # the same time
    (0.1, (1.0, 1.0), 'not after the previous one'),     # back in time
    (0.125 + MIN_SAMPLE_INTERVAL / 2, (1.0, 1.0), 'only'),
    (math.nan, (1.0, 1.0), 'non-finite sample time'),
    (2 * MAX_TIME, (1.0, 1.0), 'which no ROS stamp holds'),
])
def test_a_rejected_sample_leaves_the_state_bit_identical(t: float, x: tuple, why: str) -> None:
    """Every rejection raises SampleError and leaves value, last sample and time as they were."""
    f = make_filter()
    f.update(0.0, (1.0, 2.0))
    f.update(0.125, (2.0, 2.0))
    state, snap = f.state, _snapshot(f)
    with pytest.raises(SampleError, match=why):
        f.update(t, x)
    assert f.state is state and _snapshot(f) == snap
    # and the filter goes on as if the bad sample had never come
    f.update(0.25, (2.0, 3.0))
    assert f.value.tolist() == pytest.approx([2.0, 4.0], abs=TOL)


@pytest.mark.parametrize('bound', [0.0, -1.0, math.inf, math.nan, (1.0, 0.0)])
def test_bad_bound_is_a_config_error(bound: object) -> None:
    """The bound must be positive and finite in every element."""
    with pytest.raises(ConfigError, match='bound must be positive and finite'):
        FilteredDerivative(0.1, 1.0, size=2, bound=bound)


def test_check_time() -> None:
    """Times are floats, after the previous one by at least MIN_SAMPLE_INTERVAL, finite."""
    assert check_time(3, None) == 3.0 and isinstance(check_time(3, None), float)
    assert check_time(-MAX_TIME, None) == -MAX_TIME
    assert check_time(1.0 + 2 * MIN_SAMPLE_INTERVAL, 1.0) == 1.0 + 2 * MIN_SAMPLE_INTERVAL
    with pytest.raises(SampleError, match=r'only .* s after the previous one \(1.0\)'):
        check_time(1.0 + MIN_SAMPLE_INTERVAL / 2, 1.0)
    with pytest.raises(SampleError, match=r'is not after the previous one'):
        check_time(1.0, 1.0)
    with pytest.raises(SampleError, match='beyond 1e\\+10 s'):
        check_time(-MAX_TIME * 1.5, None)
    with pytest.raises(SampleError, match='non-finite sample time inf'):
        check_time(math.inf, None)
    with pytest.raises(SampleError, match="sample time 'soon' is not a number"):
        check_time('soon', None)


def test_checked_pair() -> None:
    """A pair is two floats within the bound; the array version is a new array."""
    assert checked_pair(1.0, 'x', (1, -5), BOUND) == (1.0, -5.0)
    value = np.array([2.5, 0.0])
    out = check_pair(1.0, 'x', value, BOUND)
    assert out.tolist() == [2.5, 0.0] and out is not value
    with pytest.raises(SampleError, match=r'non-finite x_ref \[nan, 0.0\] rejected at t=1.0'):
        checked_pair(1.0, 'x_ref', (math.nan, 0.0), BOUND)
    with pytest.raises(SampleError, match=r'implausible x = \[0.0, 5.5\] rejected at t=1.0: '
                                          r'beyond 5 x the speed limits \[0.5, 1.0\]'):
        checked_pair(1.0, 'x', (0.0, 5.5), BOUND)
    with pytest.raises(SampleError, match=r'x needs two numbers, got \(1.0,\)'):
        checked_pair(1.0, 'x', (1.0,), BOUND)


def test_checked_sample_and_its_order_of_checks() -> None:
    """A sample is checked finite first, then in time, then plausible: the message says so."""
    t, x, x_ref = checked_sample(1.0, 0.5, (0.1, 0.2), [0.3, 0.4], BOUND)
    assert (t, x, x_ref) == (1.0, (0.1, 0.2), (0.3, 0.4))
    t, x, x_ref = check_sample(1.0, 0.5, (0.1, 0.2), [0.3, 0.4], BOUND)
    assert x.tolist() == [0.1, 0.2] and x_ref.tolist() == [0.3, 0.4]
    # non-finite and back in time: non-finite is named
    with pytest.raises(SampleError, match=r'non-finite sample rejected at t=0.1: x=\[0.1, nan\]'):
        checked_sample(0.1, 0.5, (0.1, math.nan), (0.3, 0.4), BOUND)
    # implausible and back in time: the time is named
    with pytest.raises(SampleError, match='is not after the previous one'):
        checked_sample(0.1, 0.5, (9.0, 0.0), (0.3, 0.4), BOUND)
    # implausible, in time: the quantity is named
    with pytest.raises(SampleError, match=r'implausible x_ref = \[0.3, -5.5\]'):
        checked_sample(1.0, 0.5, (0.1, 0.2), (0.3, -5.5), BOUND)
    # plausible, back in time
    with pytest.raises(SampleError, match='is not after the previous one'):
        checked_sample(0.1, 0.5, (0.1, 0.2), (0.3, 0.4), BOUND)
