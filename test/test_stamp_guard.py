"""The stamps of the inputs judged by the node's clock (core.plausibility.StampGuard), no ROS."""

import pytest
from smnac_ros.core.errors import ConfigError, SampleError
from smnac_ros.core.plausibility import StampGuard, StampTolerance
from smnac_ros.core.stamps import NS

pytestmark = pytest.mark.no_ros

TOL = StampTolerance(lead=0.5, lag=5.0)
NOW = 1000 * NS          # the node's clock (ns)


def _guard(monotonic=True):
    return StampGuard(TOL, 'odometry', monotonic)


def _passes(guard, t, now):
    try:
        guard.check(t, now)
    except SampleError:
        return False
    return True


def test_the_defaults_are_half_a_second_ahead_and_five_behind():
    assert StampTolerance() == StampTolerance(0.5, 5.0)


@pytest.mark.parametrize('lead, lag', [(0.0, 5.0), (0.5, -1.0), (float('inf'), 5.0),
                                       (0.5, float('nan')), ('1', 5.0)])
def test_a_bad_tolerance_is_a_config_error_naming_the_parameter(lead, lag):
    with pytest.raises(ConfigError, match='max_stamp_'):
        StampTolerance(lead, lag)


@pytest.mark.parametrize('t, ok', [
    (NOW, True),
    (NOW + NS // 2, True),                 # 0.5 s ahead: the bound, inclusive
    (NOW + NS // 2 + 1, False),            # 1 ns beyond it
    (NOW - 5 * NS, True),                  # 5 s behind: the bound
    (NOW - 5 * NS - 1, False),
    (0, False),                            # stamped at 0: 1000 s behind
    (NOW + 10 ** 6 * NS, False),           # +1e6 s
    (NOW + 10 ** 8 * NS, False),           # +1e8 s
])
def test_a_stamp_is_judged_by_its_distance_from_the_running_clock(t, ok):
    assert _passes(_guard(), t, NOW) is ok
    assert _passes(_guard(monotonic=False), t, NOW) is ok


def test_the_reason_names_the_stamp_the_clock_the_distance_and_the_parameter():
    with pytest.raises(SampleError) as exc:
        _guard().check(NOW + 3 * NS, NOW)
    assert str(exc.value) == (
        "odometry rejected: header.stamp = 1003 s lies 3 s ahead of the node's clock (1000 s), "
        'more than max_stamp_lead 0.5 s')
    with pytest.raises(SampleError, match=r'= 0 s lies 1000 s behind .* max_stamp_lag 5 s'):
        _guard().check(0, NOW)


def test_a_rejected_stamp_changes_nothing():
    g = _guard()
    g.accept(NOW, NOW)
    with pytest.raises(SampleError):
        g.check(0, NOW)
    assert g.last_ns == NOW


def test_odometry_before_the_last_accepted_is_rejected_unless_the_clock_went_back():
    g = _guard()
    g.accept(NOW, NOW)
    g.check(NOW, NOW + 10 ** 7)                  # the same stamp again (a lockstep repeat)
    with pytest.raises(SampleError, match=r'0.1 s before the last accepted one \(1000 s\) '
                                          r"while the node's clock did not go back"):
        g.check(NOW - NS // 10, NOW + 10 ** 7)   # within the clock's lag, but going back
    # a sim started again: the clock is back at 0.02 s, and so is the odometry
    g.check(2 * 10 ** 7, 2 * 10 ** 7)
    g.accept(2 * 10 ** 7, 2 * 10 ** 7)
    assert g.last_ns == 2 * 10 ** 7


def test_references_are_not_checked_for_order_only_for_the_clock():
    g = _guard(monotonic=False)
    g.accept(NOW, NOW)
    g.check(NOW - NS // 10, NOW)  # the matcher decides what an older reference is


def test_before_the_clock_starts_only_the_distance_from_the_last_accepted_one_counts():
    g = _guard()
    g.check(10 ** 8 * NS, 0)      # nothing to judge the first one by
    g.accept(100 * NS, 0)
    g.check(105 * NS, 0)          # 5 s later: the bound
    with pytest.raises(SampleError,
                       match=r'lies 5 s after the last accepted one .* has not started'):
        g.check(105 * NS + 1, 0)
    with pytest.raises(SampleError, match='before the last accepted one'):
        g.check(99 * NS, 0)
    refs = _guard(monotonic=False)
    refs.accept(100 * NS, 0)
    refs.check(99 * NS, 0)
    with pytest.raises(SampleError):
        refs.check(10 ** 6 * NS, 0)


def test_a_stamp_accepted_before_the_clock_started_leaves_the_order_to_the_clock():
    g = _guard()
    g.accept(10 ** 8 * NS, 0)     # a far stamp that nothing could judge
    g.check(NOW, NOW)             # the clock runs now and says this one is right
    g.accept(NOW, NOW)
    with pytest.raises(SampleError):
        g.check(NOW - NS // 10, NOW)


def test_a_changed_tolerance_applies_at_the_next_check():
    g = _guard()
    with pytest.raises(SampleError):
        g.check(NOW + NS, NOW)
    g.tolerance = StampTolerance(lead=2.0, lag=5.0)
    g.check(NOW + NS, NOW)


def test_reset_forgets_the_last_accepted_stamp():
    g = _guard()
    g.accept(NOW, NOW)
    g.reset()
    assert g.last_ns is None
    g.check(NOW - NS, NOW)
