"""
Unit tests of the bag nodes' logic without ROS.

bag/topics.py (which topics), bag/playback.py (replay timing) and bag/recording.py (the
recorder's output, failure line and drain).
"""

from __future__ import annotations

import errno
import math
from pathlib import Path
import sqlite3

import pytest
from smnac_ros.bag.playback import begin_ns, latched_state, PlaybackClock
from smnac_ros.bag.reader import RawMessage
from smnac_ros.bag.recording import (
    cause,
    check_output,
    check_storage,
    Drain,
    failure_line,
    why_not_created,
)
from smnac_ros.bag.topics import RecordFilter, replay_topics, topic_list
from smnac_ros.core.errors import BagError, ConfigError

pytestmark = pytest.mark.no_ros

T0 = 1_700_000_000_000_000_000
MS = 1_000_000


# --- topics ----------------------------------------------------------------------------------

@pytest.mark.parametrize('value,expected', [
    (None, []),                                   # '[]' on the command line: ROS leaves unset
    ([], []),
    (['odom', ' /cmd_vel ', ''], ['odom', '/cmd_vel']),
    ('odom, cmd_vel,', ['odom', 'cmd_vel']),
])
def test_a_topic_list_is_stripped_names(value: object, expected: list[str]) -> None:
    assert topic_list(value, 'topics') == expected


@pytest.mark.parametrize('value', [3, [1, 2], b'odom'])
def test_a_topic_list_of_another_type_is_refused(value: object) -> None:
    with pytest.raises(ConfigError, match="parameter 'topics' must be a list of topic names"):
        topic_list(value, 'topics')


def test_the_player_replays_the_wanted_topics_or_all_but_its_own_clock() -> None:
    bag = {'/odom': 1, '/clock': 2, '/cmd_vel': 3}
    assert replay_topics([], bag, False, 'b') == ['/clock', '/cmd_vel', '/odom']
    assert replay_topics([], bag, True, 'b') == ['/cmd_vel', '/odom']
    assert replay_topics(['odom', '/clock'], bag, False, 'b') == ['/odom', '/clock']
    assert replay_topics(['odom', '/clock'], bag, True, 'b') == ['/odom']
    with pytest.raises(BagError, match=r'^b: topic\(s\) /tf, /x not in bag \(it has: /clock, '
                                       r'/cmd_vel, /odom\)$'):
        replay_topics(['tf', 'odom', '/x'], bag, False, 'b')


def test_the_recorder_takes_the_explicit_topics_or_everything_not_excluded() -> None:
    every = RecordFilter([], ['/rosout', '/skip'])
    assert every.everything
    assert [t for t in ('/odom', '/rosout', '/skip', '/a/b') if every.wants(t)] == [
        '/odom', '/a/b']
    some = RecordFilter(['/odom', '/rosout'], ['/rosout'])
    assert not some.everything
    assert [t for t in ('/odom', '/rosout', '/cmd_vel') if some.wants(t)] == [
        '/odom', '/rosout']                       # an explicit list is not filtered


# --- playback ---------------------------------------------------------------------------------

def test_the_replay_begins_at_the_offset_and_not_past_the_end() -> None:
    assert begin_ns(T0, 0.0, 2.0, 'b') == T0
    assert begin_ns(T0, 0.6, 2.0, 'b') == T0 + 600 * MS
    with pytest.raises(ConfigError, match=r'start_offset \(2.5 s\) is past the end of b '
                                          r'\(2.000 s long\)'):
        begin_ns(T0, 2.5, 2.0, 'b')
    with pytest.raises(ConfigError, match='start_offset must be a number of seconds >= 0'):
        begin_ns(T0, math.nan, 2.0, 'b')


def test_the_latched_state_is_the_last_message_of_each_topic_before_the_offset() -> None:
    msgs = [RawMessage('/sw', 'std_msgs/msg/Bool', T0, b'1'),
            RawMessage('/mode', 'std_msgs/msg/Bool', T0 + 100, b'a'),
            RawMessage('/sw', 'std_msgs/msg/Bool', T0 + 200, b'0'),
            RawMessage('/mode', 'std_msgs/msg/Bool', T0 + 300, b'b')]
    assert latched_state(msgs, T0 + 300) == {'/sw': b'0', '/mode': b'a'}
    assert latched_state(msgs, T0) == {}


def test_messages_are_due_at_their_bag_time_over_the_rate_from_the_pass_start() -> None:
    clock = PlaybackClock(T0, 4.0)
    clock.start(100.0)
    assert clock.due(T0) == 100.0
    assert clock.due(T0 + 2_000 * MS) == pytest.approx(100.5, abs=1e-12)
    clock.start(200.0)                            # a new pass (loop) starts from its own w_0
    assert clock.due(T0 + 2_000 * MS) == pytest.approx(200.5, abs=1e-12)
    assert clock.bag_time(200.25) == T0 + 1_000 * MS
    assert clock.clock_tick(200.25) is None       # no /clock without a clock rate
    assert clock.wake(200.0, 200.5) == 0.5
    assert clock.wake(200.5, 200.5) is None


def test_the_clock_is_published_at_its_rate_and_waits_end_at_the_next_tick() -> None:
    clock = PlaybackClock(T0, 2.0, clock_rate=10.0)
    clock.start(50.0)
    assert clock.clock_tick(50.0) == T0           # due at the start
    assert clock.clock_tick(50.05) is None
    assert clock.wake(50.05, 51.0) == pytest.approx(0.05, abs=1e-12)  # the next tick first
    assert clock.clock_tick(50.1) == T0 + 200 * MS
    # late: published now, the next one due at once (no burst to catch up), then periodic
    assert clock.clock_tick(50.75) == T0 + 1_500 * MS
    assert clock.wake(50.75, 51.0) == 0.0
    assert clock.clock_tick(50.8) == T0 + 1_600 * MS
    assert clock.clock_tick(50.84) is None
    assert clock.wake(50.84, 50.86) == pytest.approx(0.01, abs=1e-12)


@pytest.mark.parametrize('rate,clock_rate', [(0.0, None), (math.inf, None), (1.0, -1.0)])
def test_a_rate_that_is_not_positive_is_refused(rate: float, clock_rate: float | None) -> None:
    with pytest.raises(ConfigError, match='must be a positive number'):
        PlaybackClock(T0, rate, clock_rate)


# --- recording --------------------------------------------------------------------------------

def test_the_output_and_storage_are_checked() -> None:
    assert check_output('run1') == 'run1'
    with pytest.raises(ConfigError, match='parameter output is required'):
        check_output('  ')
    assert check_storage('sqlite3') == 'sqlite3'
    with pytest.raises(ConfigError, match="storage must be mcap or sqlite3, got 'rosbag1'"):
        check_storage('rosbag1')


def test_the_cause_is_what_the_system_or_sqlite_says() -> None:
    assert cause(OSError(errno.ENOSPC, 'No space left on device')) == 'No space left on device'
    full = sqlite3.OperationalError('database or disk is full')
    full.sqlite_errorname = 'SQLITE_FULL'
    assert cause(full) == 'database or disk is full (SQLITE_FULL)'
    assert cause(RuntimeError(' two\n lines ')) == 'two lines'
    assert cause(RuntimeError()) == 'RuntimeError'


def test_an_output_that_cannot_be_created_names_the_directory(tmp_path: Path) -> None:
    (tmp_path / 'file').write_text('')
    exc = OSError(errno.ENOTDIR, 'Not a directory')
    assert why_not_created(str(tmp_path / 'file' / 'bag'), exc) == (
        f'{tmp_path / "file"} is not a directory')
    exc = OSError(errno.EACCES, 'Permission denied')
    assert why_not_created(str(tmp_path / 'a' / 'bag'), exc) == f'Permission denied: {tmp_path}'


def test_the_failure_line_says_what_was_kept_and_lost() -> None:
    exc = OSError(errno.ENOSPC, 'No space left on device')
    assert failure_line('run/run.mcap', exc, 'run', 516, 530, True) == (
        'cannot write run/run.mcap: No space left on device; recording stopped, the bag run '
        'is closed with the 516 messages of the last flush that fits (14 later ones lost)')
    assert failure_line('run/run.mcap', exc, 'run', 516, 500, False) == (
        'cannot write run/run.mcap: No space left on device; recording stopped, no room to '
        'close the bag run: its 516 messages up to the last flush are recoverable with '
        'smnac_ros.bag.recovery.recover_bag (0 later ones lost)')


def test_a_drain_ends_when_quiet_or_at_its_deadline() -> None:
    drain = Drain(10.0, 5, timeout=2.0, quiet=0.2)
    assert not drain.done(10.1, 5)
    assert not drain.done(10.15, 6)               # a message came: quiet from 10.15
    assert not drain.done(10.3, 6)
    assert drain.done(10.36, 6)
    busy = Drain(10.0, 0, timeout=2.0, quiet=0.2)
    assert not any(busy.done(10.0 + 0.1 * k, k) for k in range(1, 20))
    assert busy.done(12.0, 20)                    # still busy, but the deadline has come
