"""
Unit tests of smnac_ros.core.inputs (no DDS): pairing, the horizon wait and the watchdog.

Every case is computed by hand: stamps in milliseconds (``ms(k)`` ns), a 300 ms timeout.
"""

import pytest

from smnac_ros.core.errors import ConfigError
from smnac_ros.core.inputs import (
    HorizonWait,
    OdometryHistory,
    OdometrySample,
    ReferenceMatcher,
    Stop,
    VelocityReference,
    Verdict,
    Watchdog,
)
from smnac_ros.core.model import RobotState
from smnac_ros.core.reference import Reference

pytestmark = pytest.mark.no_ros


def ms(k):
    """Return ``k`` milliseconds in nanoseconds."""
    return k * 1_000_000


TIMEOUT = ms(300)


def ref(t_ms, xref=(0.3, 0.1)):
    return VelocityReference(ms(t_ms), xref, 'base_link')


def matcher(*odom_ms, size=50):
    """Return a matcher that has taken odometry at ``odom_ms`` (x = (stamp in s, -stamp))."""
    m = ReferenceMatcher(TIMEOUT, size)
    for t in odom_ms:
        m.odometry(ms(t), (t / 1000, -t / 1000))
    return m


# -- OdometryHistory -----------------------------------------------------------------------------


def test_the_history_gives_the_newest_odometry_not_newer_than_the_stamp():
    h = OdometryHistory()
    for t in (100, 150, 200):
        h.append(OdometrySample(ms(t), (t, 0.0)))
    assert h.at(ms(150)).t_ns == ms(150)         # the stamp itself
    assert h.at(ms(199)).t_ns == ms(150)         # between two: the older
    assert h.at(ms(10_000)).t_ns == ms(200)      # after all: the latest
    assert h.at(ms(100) - 1) is None             # before all: none, never a newer one
    assert OdometryHistory().at(ms(5)) is None


def test_the_history_keeps_the_newest_size_samples_in_stamp_order():
    h = OdometryHistory(3)
    for t in (10, 20, 30, 40):
        h.append(OdometrySample(ms(t), (0.0, 0.0)))
    assert [s.t_ns for s in h] == [ms(20), ms(30), ms(40)] and len(h) == 3
    assert h.latest.t_ns == ms(40)
    with pytest.raises(ValueError, match='not newer than the latest'):
        h.append(OdometrySample(ms(40), (0.0, 0.0)))
    with pytest.raises(ConfigError, match='size >= 1'):
        OdometryHistory(0)


# -- ReferenceMatcher ----------------------------------------------------------------------------


def test_a_reference_is_paired_with_the_odometry_of_its_stamp():
    m = matcher(100, 150, 200)
    match = m.reference(ref(150))
    assert match.verdict is Verdict.SAMPLE
    assert match.odometry == OdometrySample(ms(150), (0.15, -0.15))
    assert m.last_sample_ns == ms(150)


def test_a_reference_between_two_odometries_takes_the_older_never_the_newer():
    m = matcher(100, 150, 200)
    match = m.reference(ref(170))
    assert match.verdict is Verdict.SAMPLE and match.odometry.t_ns == ms(150)


def test_a_reference_older_than_every_odometry_held_is_unmatched():
    # the old _odometry_at paired it with the oldest odometry (100 ms), newer than the stamp
    m = matcher(100, 150)
    match = m.reference(ref(60))
    assert match.verdict is Verdict.UNMATCHED and match.odometry is None
    assert m.last_sample_ns is None and m.pending is None


def test_a_reference_older_than_what_the_history_still_holds_is_unmatched():
    m = matcher(10, 20, 30, 40, size=3)   # 10 ms has been dropped
    assert m.reference(ref(15)).verdict is Verdict.UNMATCHED
    assert m.reference(ref(25)).odometry.t_ns == ms(20)


def test_a_reference_ahead_of_the_odometry_waits_and_the_next_odometry_decides_it():
    m = matcher(100, 150)
    match = m.reference(ref(180))
    assert match.verdict is Verdict.PENDING and m.pending == ref(180)
    arrival = m.odometry(ms(170), (0.0, 0.0))   # still before the stamp: keeps waiting
    assert arrival.released is None and m.pending == ref(180)
    arrival = m.odometry(ms(200), (0.2, 0.0))   # past it: the odometry of 180 is that of 170
    assert arrival.released.verdict is Verdict.SAMPLE
    assert arrival.released.odometry.t_ns == ms(170) and m.pending is None
    assert m.last_sample_ns == ms(180)


def test_the_odometry_of_exactly_the_stamp_completes_a_waiting_reference():
    m = matcher(100)
    m.reference(ref(130))
    released = m.odometry(ms(130), (0.13, 0.0)).released
    assert released.verdict is Verdict.SAMPLE and released.odometry == OdometrySample(
        ms(130), (0.13, 0.0))


def test_a_reference_waiting_on_an_empty_history_is_unmatched_by_a_later_odometry():
    m = ReferenceMatcher(TIMEOUT)
    assert m.reference(ref(100)).verdict is Verdict.PENDING
    released = m.odometry(ms(120), (0.0, 0.0)).released
    assert released.verdict is Verdict.UNMATCHED


def test_a_newer_reference_replaces_a_waiting_one():
    m = matcher(100)
    m.reference(ref(150))
    match = m.reference(ref(160))
    assert match.verdict is Verdict.PENDING and match.replaced == ref(150)
    assert m.pending == ref(160)


def test_odometry_more_than_the_timeout_before_the_stamp_is_stale():
    m = matcher(0, 1000)
    match = m.reference(ref(500))   # its odometry is that of 0 ms, 500 ms before it
    assert match.verdict is Verdict.STALE and match.odometry.t_ns == 0
    assert m.last_sample_ns is None  # a stale sample does not advance the time base


def test_the_timeout_is_inclusive_on_both_sides_of_the_latest_odometry():
    m = matcher(0, 1000)
    assert m.reference(ref(300)).verdict is Verdict.SAMPLE               # 300 ms: not stale
    m = matcher(0, 1000)
    assert m.reference(VelocityReference(TIMEOUT + 1, (0.0, 0.0), '')).verdict \
        is Verdict.STALE
    m = matcher(100)
    assert m.reference(ref(400)).verdict is Verdict.PENDING              # may still come
    m = matcher(100)
    match = m.reference(VelocityReference(ms(400) + 1, (0.0, 0.0), ''))
    assert match.verdict is Verdict.STALE and match.odometry.t_ns == ms(100)


def test_a_reference_far_ahead_is_stale_and_leaves_the_good_ones_in_order():
    m = matcher(100, 150)
    assert m.reference(ref(10 ** 9)).verdict is Verdict.STALE
    assert m.reference(ref(150)).verdict is Verdict.SAMPLE


def test_the_stamp_of_the_last_sample_is_a_repeat_and_an_older_one_out_of_order():
    m = matcher(100, 150, 200)
    m.reference(ref(150))
    assert m.reference(ref(150)).verdict is Verdict.REPEAT
    assert m.reference(ref(120)).verdict is Verdict.OUT_OF_ORDER
    assert m.last_sample_ns == ms(150)


def test_repeated_odometry_changes_nothing():
    m = matcher(100, 150)
    m.reference(ref(180))
    arrival = m.odometry(ms(150), (9.0, 9.0))
    assert arrival.repeated and arrival.released is None
    assert len(m.history) == 2 and m.history.latest.x == (0.15, -0.15)
    assert m.pending == ref(180)


def test_odometry_that_goes_back_starts_a_new_time_base():
    m = matcher(100, 150)
    m.reference(ref(150))
    m.reference(ref(180))  # waiting
    arrival = m.odometry(ms(20), (0.02, 0.0))
    assert arrival.restarted_from == ms(150) and not arrival.repeated
    assert [s.t_ns for s in m.history] == [ms(20)]
    assert m.pending is None and m.last_sample_ns is None
    # a reference of the new time base is a sample, not out of order
    assert m.reference(ref(20)).verdict is Verdict.SAMPLE


# -- HorizonWait ---------------------------------------------------------------------------------

HORIZON = Reference([1.0, 1.5, 2.0], [[0.0, 0.0], [0.1, 0.0], [0.2, 0.0]])
POSE = RobotState(x=0.1)


def test_odometry_beyond_a_horizon_waits_and_never_for_a_set_point():
    w = HorizonWait(0.2)
    assert w.needed(HORIZON, 2.01) and not w.needed(HORIZON, 2.0)
    assert not w.needed(None, 5.0)
    assert not w.needed(Reference([1.0], [[0.0, 0.0]]), 5.0)   # a set-point: extrapolated
    assert not HorizonWait(0.0).needed(HORIZON, 5.0)            # 0: never wait


def test_a_held_odometry_is_released_by_a_horizon_reaching_it():
    w = HorizonWait(0.2)
    w.hold(10.0, 2_500_000_000, POSE, 'base')
    assert w.reached(HORIZON) is None and w.held is not None      # ends at 2.0 s < 2.5 s
    held = w.reached(Reference([2.0, 2.5], [[0.0, 0.0], [0.1, 0.0]]))
    assert (held.t_ns, held.state, held.frame) == (2_500_000_000, POSE, 'base')
    assert w.held is None


def test_a_held_odometry_is_released_at_its_deadline():
    w = HorizonWait(0.2)
    w.hold(10.0, 2_500_000_000, POSE, 'base')
    assert w.held.deadline == pytest.approx(10.2, abs=1e-12)
    assert w.expired(w.held.deadline - 1e-6) is None
    assert w.expired(w.held.deadline).t_ns == 2_500_000_000
    assert w.held is None and w.release() is None


# -- Watchdog ------------------------------------------------------------------------------------


def watchdog():
    return Watchdog({'velocity_reference': ms(300), 'odometry': ms(500)},
                    armed_by='velocity_reference')


def test_the_watchdog_waits_until_armed():
    w = watchdog()
    w.received('odometry', 0)
    assert w.check(ms(10_000)) is None   # never commanded: nothing to stop


def test_the_watchdog_stops_after_a_timeout_and_names_the_first_stale_input():
    w = watchdog()
    w.received('velocity_reference', 0)
    assert w.check(0) == Stop('odometry', True)              # armed, odometry never came
    w.received('odometry', 0)
    assert w.check(ms(300)) is None                           # both within (inclusive)
    assert w.check(ms(300) + 1) == Stop('velocity_reference', True)
    assert w.check(ms(600)) == Stop('velocity_reference', False)   # the same outage
    w.received('velocity_reference', ms(600))
    assert w.check(ms(600)) == Stop('odometry', True)          # 600 > 500: another input
    w.received('odometry', ms(650))
    assert w.check(ms(700)) is None                            # the outage is over
    assert w.check(ms(901)) == Stop('velocity_reference', True)  # a new outage
    assert w.fresh('odometry', ms(1150)) and not w.fresh('odometry', ms(1150) + 1)


def test_a_changed_timeout_applies_at_the_next_check():
    w = watchdog()
    w.received('velocity_reference', 0)
    w.received('odometry', 0)
    w.timeouts_ns['velocity_reference'] = ms(100)
    assert w.check(ms(101)) == Stop('velocity_reference', True)


def test_a_late_check_lets_the_queued_inputs_in_first():
    # checks every 50 ms; the process stalls 1.2 s: its first check after the stall sees the
    # inputs 1.2 s old, but they came meanwhile and wait in its queue (rclpy runs the timer
    # first). That check judges nothing; the inputs are taken; the next check finds them fresh
    late = Watchdog({'velocity_reference': ms(300), 'odometry': ms(500)},
                    armed_by='velocity_reference', late_ns=ms(150))
    plain = watchdog()
    for w in (late, plain):
        w.received('velocity_reference', 0)
        w.received('odometry', 0)
        assert w.check(ms(50)) is None
    assert plain.check(ms(1250)) == Stop('velocity_reference', True)  # the false stop
    assert late.check(ms(1250)) is None
    late.received('velocity_reference', ms(1251))
    late.received('odometry', ms(1251))
    assert late.check(ms(1300)) is None
    # a real outage still stops, one check later; late checks in a row judge from the second
    assert late.check(ms(1700)) is None                       # late (400 ms): deferred
    assert late.check(ms(2100)) == Stop('velocity_reference', True)  # late again: judged
    assert late.check(ms(2150)) == Stop('velocity_reference', False)


def test_the_watchdog_refuses_an_unknown_input():
    with pytest.raises(ConfigError, match="armed by 'cmd'"):
        Watchdog({'odometry': 1}, armed_by='cmd')
    with pytest.raises(KeyError):
        watchdog().received('cmd', 0)
