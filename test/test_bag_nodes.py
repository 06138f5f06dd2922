"""
End-to-end tests of bag_recorder and bag_player as separate processes over DDS.

Each test uses its own ROS domain (31..33, 40..59; all below 102, the IDs whose ports stay out of
Linux's ephemeral range) on localhost. The test side is an
in-process node in a private rclpy Context. Waits are conditions with deadlines, never bare
sleeps.
"""

from __future__ import annotations

import os
from pathlib import Path
import signal
import sqlite3
import struct
import subprocess
import sys
import time
from typing import Callable, Iterator

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Message as McapMessage
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Odometry
import pytest
import rclpy
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosbags.interfaces import QosDurability
from rosbags.rosbag2 import Reader, ReaderError
from rosgraph_msgs.msg import Clock
from smnac_ros.bag.qos import qos_from_rclpy
from smnac_ros.bag.reader import bag_info, iter_raw, read_messages
from smnac_ros.bag.recovery import recover_bag
from smnac_ros.bag.writer import write_bag
from smnac_ros.core.errors import BagError
from std_msgs.msg import Bool


ROOT = Path(__file__).resolve().parents[1]
SW1 = '/smnac_controller/sw1_state'
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)
T0 = 1_700_000_000_000_000_000


def env_for(domain: int) -> dict[str, str]:
    """Return the environment of a node process in ``domain`` on localhost only."""
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=f'{ROOT}{os.pathsep}{env.get("PYTHONPATH", "")}',
               PYTHONUNBUFFERED='1')
    env.pop('ROS_STATIC_PEERS', None)
    return env


def start(module: str, domain: int, tmp: Path, **params: str) -> subprocess.Popen:
    """Start ``python -m smnac_ros.nodes.<module> --ros-args -p k:=v ...``."""
    cmd = [sys.executable, '-m', f'smnac_ros.nodes.{module}', '--ros-args']
    for key, value in params.items():
        cmd += ['-p', f'{key}:={value}']
    log = open(tmp / f'{module}.log', 'w')
    return subprocess.Popen(cmd, env=env_for(domain), stdout=log, stderr=subprocess.STDOUT,
                            cwd=tmp)


def finish(proc: subprocess.Popen, sig: int | None = None, timeout: float = 15.0) -> int:
    """Optionally signal ``proc``, wait for it (bounded) and return its exit code."""
    if sig is not None:
        proc.send_signal(sig)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(5)
        raise


class Peer:
    """An in-process node in a private context and domain, spun by hand."""

    def __init__(self, domain: int) -> None:
        """Create the context, node and executor."""
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node('bag_test_peer', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def wait_for(self, cond: Callable[[], bool], timeout: float, what: str) -> None:
        """Spin until ``cond()`` holds; fail with ``what`` after ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > deadline:
                raise AssertionError(f'timed out after {timeout} s waiting for {what}')
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        """Destroy everything."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def peer_factory() -> Iterator[Callable[[int], Peer]]:
    """Create Peers and close them after the test."""
    peers: list[Peer] = []

    def make(domain: int) -> Peer:
        peers.append(Peer(domain))
        return peers[-1]

    yield make
    for p in peers:
        p.close()


def odom_msg(i: int) -> Odometry:
    """Return an Odometry whose pose encodes ``i``."""
    msg = Odometry()
    msg.header.frame_id = 'odom'
    msg.child_frame_id = 'base_link'
    msg.pose.pose.position.x = float(i)
    msg.twist.twist.linear.x = 0.01 * i
    return msg


# --- recorder --------------------------------------------------------------------------------

@pytest.mark.parametrize('storage,sig,domain', [
    ('mcap', signal.SIGINT, 40),
    ('sqlite3', signal.SIGTERM, 41),
])
def test_recorder_end_to_end(tmp_path: Path, peer_factory: Callable[[int], Peer],
                             storage: str, sig: int, domain: int) -> None:
    """Record every topic; after SIGINT/SIGTERM the bag holds exactly what was published."""
    n_odom = 40
    peer = peer_factory(domain)
    sw = peer.node.create_publisher(Bool, 'smnac_controller/sw1_state', LATCHED)
    sw.publish(Bool(data=False))  # latched before the recorder exists: must still be recorded
    proc = start('bag_recorder', domain, tmp_path, output=str(tmp_path / 'bag'),
                 storage=storage, discovery_period='0.2')
    try:
        # A topic that appears after the recorder started is discovered and recorded too.
        odom = peer.node.create_publisher(Odometry, 'odom', 10)
        peer.wait_for(lambda: sw.get_subscription_count() > 0
                      and odom.get_subscription_count() > 0, 20.0, 'recorder subscriptions')
        # Keep-last-1 history: the latched False must reach the recorder before True replaces it.
        assert sw.wait_for_all_acked(Duration(seconds=5))
        for i in range(n_odom):
            odom.publish(odom_msg(i))
        sw.publish(Bool(data=True))
        assert odom.wait_for_all_acked(Duration(seconds=5))
        assert sw.wait_for_all_acked(Duration(seconds=5))
        assert finish(proc, sig) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    log = (tmp_path / 'bag_recorder.log').read_text()
    assert 'bag closed' in log, log

    bag = tmp_path / 'bag'
    info = bag_info(bag)
    assert info.storage == storage
    assert set(info.topics) == {'/odom', SW1}, info.topics  # no /rosout, /parameter_events
    assert info.topics['/odom'].message_count == n_odom
    assert info.topics[SW1].message_count == 2
    assert info.topics[SW1].offered_qos[0].durability == QosDurability.TRANSIENT_LOCAL
    assert info.topics['/odom'].offered_qos[0].durability == QosDurability.VOLATILE
    data = read_messages(bag, ['odom', SW1])
    assert [m['pose']['pose']['position']['x'] for _, m in data['odom']] == [
        float(i) for i in range(n_odom)]
    assert [m['data'] for _, m in data[SW1]] == [False, True]
    stamps = [t for t, _ in data['odom']]
    assert stamps == sorted(stamps)
    assert abs(stamps[0] / 1e9 - time.time()) < 60  # node clock (wall time, no sim time)

    if storage == 'mcap':
        # Cross-check with the mcap library and its ROS 2 decoder (not ours).
        counts: dict[str, int] = {}
        xs, sws, qos_meta = [], [], {}
        with open(bag / 'bag.mcap', 'rb') as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _, channel, message, decoded in reader.iter_decoded_messages():
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
                qos_meta[channel.topic] = channel.metadata['offered_qos_profiles']
                if channel.topic == '/odom':
                    xs.append(decoded.pose.pose.position.x)
                    assert decoded.child_frame_id == 'base_link'
                else:
                    sws.append(decoded.data)
                assert message.log_time in (
                    stamps if channel.topic == '/odom' else [t for t, _ in data[SW1]])
        assert counts == {'/odom': n_odom, SW1: 2}
        assert xs == [float(i) for i in range(n_odom)]
        assert sws == [False, True]
        assert 'durability: transient_local' in qos_meta[SW1]


def test_recorder_refuses_existing_output(tmp_path: Path) -> None:
    """An existing output path is refused with one clear line and exit code 2."""
    (tmp_path / 'bag').mkdir()
    proc = start('bag_recorder', 42, tmp_path, output=str(tmp_path / 'bag'))
    assert finish(proc) == 2
    log = (tmp_path / 'bag_recorder.log').read_text()
    assert 'refusing to record, the output path already exists' in log
    assert str(tmp_path / 'bag') in log and 'Traceback' not in log
    assert list((tmp_path / 'bag').iterdir()) == []


def test_recorder_rejects_bad_storage(tmp_path: Path) -> None:
    """A bad storage name is refused with a reason and nothing is created."""
    proc = start('bag_recorder', 42, tmp_path, output=str(tmp_path / 'bag'), storage='rosbag1')
    assert finish(proc) == 2
    log = (tmp_path / 'bag_recorder.log').read_text()
    assert "storage must be mcap or sqlite3, got 'rosbag1'" in log and 'Traceback' not in log
    assert not (tmp_path / 'bag').exists()


# --- player ----------------------------------------------------------------------------------

def player_bag(path: Path, duration: float = 1.5, hz: float = 20.0) -> Path:
    """Write a bag: odom at ``hz`` for ``duration`` s, sw1_state True at 0, False at 0.525 s."""
    msgs = [(SW1, 'std_msgs/msg/Bool', T0, serialize_message(Bool(data=True))),
            (SW1, 'std_msgs/msg/Bool', T0 + 525_000_000, serialize_message(Bool(data=False)))]
    n = int(duration * hz) + 1
    for i in range(n):
        msgs.append(('/odom', 'nav_msgs/msg/Odometry', T0 + 100_000_000 + int(i * 1e9 / hz),
                     serialize_message(odom_msg(i))))
    msgs.sort(key=lambda m: m[2])
    return write_bag(path, msgs, qos={
        SW1: [qos_from_rclpy(LATCHED)], '/odom': [qos_from_rclpy(QoSProfile(depth=10))]})


@pytest.mark.parametrize('rate,domain,tolerance', [(1.0, 43, 0.020), (4.0, 44, 0.020)])
def test_replay_then_rerecord(tmp_path: Path, rate: float, domain: int,
                              tolerance: float) -> None:
    """Replay a bag into the recorder: same messages on the same topics, timing / rate."""
    src = player_bag(tmp_path / 'src')
    rec = start('bag_recorder', domain, tmp_path, output=str(tmp_path / 'copy'),
                topics=f'[odom, {SW1}]', discovery_period='0.1')
    try:
        play = start('bag_player', domain, tmp_path, bag=str(src), rate=f'{rate}',
                     wait_for_subscribers='1', wait_timeout='20.0')
        assert finish(play, timeout=30) == 0, (tmp_path / 'bag_player.log').read_text()
        assert finish(rec, signal.SIGINT) == 0
    finally:
        for p in (rec,):
            if p.poll() is None:
                p.kill()
    orig = list(iter_raw(src))
    copy = list(iter_raw(tmp_path / 'copy'))
    assert [(m.topic, m.msgtype, m.data) for m in copy] == [
        (m.topic, m.msgtype, m.data) for m in orig]
    # Timing: intervals between recorded stamps vs bag intervals / rate.
    errors = [abs((c.timestamp_ns - copy[0].timestamp_ns)
                  - (o.timestamp_ns - orig[0].timestamp_ns) / rate) / 1e9
              for o, c in zip(orig, copy)]
    span = (copy[-1].timestamp_ns - copy[0].timestamp_ns) / 1e9
    expected = (orig[-1].timestamp_ns - orig[0].timestamp_ns) / 1e9 / rate
    print(f'rate {rate}: {len(copy)} messages, span {span:.4f} s (expected {expected:.4f} s), '
          f'timing error median {sorted(errors)[len(errors) // 2] * 1e3:.2f} ms, '
          f'max {max(errors) * 1e3:.2f} ms')
    assert max(errors) < tolerance
    assert bag_info(tmp_path / 'copy').topics[SW1].offered_qos[0].durability == \
        QosDurability.TRANSIENT_LOCAL


def test_rerecord_with_sim_time(tmp_path: Path) -> None:
    """With use_sim_time the recorder stamps messages with the player's /clock (bag time)."""
    src = player_bag(tmp_path / 'src', duration=1.0)
    rec = start('bag_recorder', 52, tmp_path, output=str(tmp_path / 'copy'), topics='[odom]',
                discovery_period='0.1', use_sim_time='true')
    try:
        play = start('bag_player', 52, tmp_path, bag=str(src), publish_clock='true',
                     clock_rate='100.0', topics='[odom]', wait_for_subscribers='1',
                     wait_timeout='20.0')
        assert finish(play, timeout=30) == 0, (tmp_path / 'bag_player.log').read_text()
        assert finish(rec, signal.SIGINT) == 0
    finally:
        if rec.poll() is None:
            rec.kill()
    orig = list(iter_raw(src, ['odom']))
    copy = list(iter_raw(tmp_path / 'copy'))
    assert [m.data for m in copy] == [m.data for m in orig]
    # The sim clock advances in 10 ms steps (clock_rate 100 Hz): stamps lag by < 1 step + jitter.
    lags = [(o.timestamp_ns - c.timestamp_ns) / 1e9 for o, c in zip(orig, copy)]
    print(f'sim time: {len(copy)} messages, stamp lag {min(lags) * 1e3:.1f}..'
          f'{max(lags) * 1e3:.1f} ms behind the bag time')
    assert all(-0.005 < lag < 0.030 for lag in lags), lags


def test_player_relatches_and_publishes_clock(tmp_path: Path,
                                              peer_factory: Callable[[int], Peer]) -> None:
    """A late transient-local subscriber gets the last sw1_state; /clock follows bag time."""
    src = player_bag(tmp_path / 'src', duration=3.0)
    peer = peer_factory(45)
    odoms: list[float] = []
    clocks: list[int] = []
    peer.node.create_subscription(
        Odometry, '/odom', lambda m: odoms.append(m.pose.pose.position.x), 10)
    peer.node.create_subscription(
        Clock, '/clock', lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec), 10)
    play = start('bag_player', 45, tmp_path, bag=str(src), publish_clock='true')
    try:
        # odom index 12 is at 0.1 + 12 / 20 = 0.7 s, after sw1_state went False at 0.525 s.
        peer.wait_for(lambda: any(x >= 12 for x in odoms), 20.0, 'odom past 0.7 s')
        late: list[bool] = []
        peer.node.create_subscription(Bool, SW1, lambda m: late.append(m.data), LATCHED)
        peer.wait_for(lambda: late, 5.0, 'latched sw1_state')
        assert late == [False]
        assert finish(play, timeout=20) == 0
    finally:
        if play.poll() is None:
            play.kill()
    assert clocks and clocks == sorted(clocks)
    assert T0 <= clocks[0] and clocks[-1] <= T0 + int(3.2e9)


def test_player_start_offset_and_subset(tmp_path: Path,
                                        peer_factory: Callable[[int], Peer]) -> None:
    """start_offset skips the beginning but still latches the state at the offset."""
    src = player_bag(tmp_path / 'src', duration=1.0)
    peer = peer_factory(46)
    odoms: list[float] = []
    sws: list[bool] = []
    peer.node.create_subscription(
        Odometry, '/odom', lambda m: odoms.append(m.pose.pose.position.x), 100)
    peer.node.create_subscription(Bool, SW1, lambda m: sws.append(m.data), LATCHED)
    play = start('bag_player', 46, tmp_path, bag=str(src), start_offset='0.6', rate='2.0',
                 wait_for_subscribers='1')
    try:
        assert finish(play, timeout=20) == 0
        peer.wait_for(lambda: len(odoms) >= 11 and sws, 5.0, 'replayed messages')
    finally:
        if play.poll() is None:
            play.kill()
    # odom i is at 0.1 + i / 20 s: i >= 10 are at or after 0.6 s; sw1 False is latched state.
    assert odoms == [float(i) for i in range(10, 21)]
    assert sws == [False]


def test_player_loops_until_stopped(tmp_path: Path, peer_factory: Callable[[int], Peer]) -> None:
    """With loop the bag is played again and again, each pass whole and in order."""
    src = player_bag(tmp_path / 'src', duration=0.5)   # odom 0..10
    peer = peer_factory(31)
    odoms: list[float] = []
    peer.node.create_subscription(
        Odometry, '/odom', lambda m: odoms.append(m.pose.pose.position.x), 100)
    play = start('bag_player', 31, tmp_path, bag=str(src), topics='[odom]', loop='true',
                 rate='2.0', wait_for_subscribers='1', wait_timeout='20.0')
    try:
        peer.wait_for(lambda: len(odoms) >= 33, 20.0, 'three passes')
        assert play.poll() is None                  # still playing: a loop never ends
        assert finish(play, signal.SIGINT) == 0
    finally:
        if play.poll() is None:
            play.kill()
    one = [float(i) for i in range(11)]
    assert odoms[:33] == one * 3
    log = (tmp_path / 'bag_player.log').read_text()
    passes = int(log.rsplit(' pass(es)', 1)[0].rsplit(' in ', 1)[1])
    assert passes >= 3, log


def _log_time(log: str, text: str) -> float:
    """Return the time stamp (s, system clock) of the first ROS log line containing ``text``."""
    line = next(x for x in log.splitlines() if text in x)
    return float(line.split('] [', 2)[1])


def test_player_waits_start_delay_before_playing(tmp_path: Path,
                                                 peer_factory: Callable[[int], Peer]) -> None:
    """start_delay: nothing is played for that long after start, so nothing is lost."""
    delay = 1.0
    src = player_bag(tmp_path / 'src', duration=0.5)   # first odom 0.1 s into the bag
    peer = peer_factory(32)
    got: list[tuple[float, float]] = []
    peer.node.create_subscription(
        Odometry, '/odom', lambda m: got.append((time.time(), m.pose.pose.position.x)), 100)
    play = start('bag_player', 32, tmp_path, bag=str(src), topics='[odom]',
                 start_delay=f'{delay}')
    try:
        peer.wait_for(lambda: len(got) >= 11, 30.0, 'the replayed odometry')
        assert finish(play, timeout=20) == 0
    finally:
        if play.poll() is None:
            play.kill()
    assert [x for _, x in got] == [float(i) for i in range(11)]   # discovery had time
    ready = _log_time((tmp_path / 'bag_player.log').read_text(), 'playing ')
    assert got[0][0] - ready >= delay + 0.1 - 0.05, (got[0][0] - ready)


def test_recorder_leaves_out_the_excluded_topics(tmp_path: Path,
                                                 peer_factory: Callable[[int], Peer]) -> None:
    """A topic of ``exclude`` (a relative name too) is never subscribed nor recorded."""
    peer = peer_factory(33)
    odom = peer.node.create_publisher(Odometry, 'odom', 10)
    skip = peer.node.create_publisher(Odometry, 'skip', 10)
    bag = tmp_path / 'bag'
    proc = start('bag_recorder', 33, tmp_path, output=str(bag), discovery_period='0.1',
                 exclude='[/rosout, /parameter_events, skip]')
    try:
        peer.wait_for(lambda: odom.get_subscription_count() > 0, 20.0, 'recorder subscription')
        deadline = time.monotonic() + 1.0          # ten discovery scans
        peer.wait_for(lambda: time.monotonic() > deadline, 2.0, 'a second')
        assert skip.get_subscription_count() == 0
        for i in range(5):
            odom.publish(odom_msg(i))
            skip.publish(odom_msg(100 + i))
        assert odom.wait_for_all_acked(Duration(seconds=5))
        assert finish(proc, signal.SIGINT) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    info = bag_info(bag)
    assert set(info.topics) == {'/odom'}, info.topics
    assert info.topics['/odom'].message_count == 5


@pytest.mark.parametrize('what', ['missing', 'truncated', 'foreign', 'topic', 'rate'])
def test_player_bad_bag(tmp_path: Path, what: str) -> None:
    """A missing, truncated or foreign bag, a missing topic, a bad rate: one line, exit 2."""
    bag = tmp_path / 'bag'
    params = {'bag': str(bag)}
    if what == 'truncated':
        player_bag(bag)
        data = (bag / 'bag.mcap').read_bytes()
        (bag / 'bag.mcap').write_bytes(data[: len(data) // 3])
        expect = 'bag.mcap: truncated or corrupt'
    elif what == 'foreign':
        bag.mkdir()
        (bag / 'metadata.yaml').write_text('hello: world\n')
        expect = 'cannot read bag'
    elif what == 'topic':
        player_bag(bag)
        params['topics'] = '[cmd_vel]'
        expect = 'topic(s) /cmd_vel not in bag'
    elif what == 'rate':
        player_bag(bag)
        params['rate'] = '-1.0'
        expect = 'parameter rate (playback speed'
    else:
        expect = 'no such bag directory'
    proc = start('bag_player', 47, tmp_path, **params)
    assert finish(proc) == 2
    lines = (tmp_path / 'bag_player.log').read_text().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('bag_player: error: '), lines
    assert expect in lines[0] and (what == 'rate' or str(bag) in lines[0])


def _on_disk(bag: Path, storage: str) -> list[tuple[int, bytes]]:
    """
    Return (stamp, data) of the messages on disk in a bag that is still being written.

    Read with the storage's own library, not with smnac_ros.bag.recovery (which is under
    test): the mcap library's stream reader up to the truncated tail, or SQLite's committed
    rows.
    """
    if storage == 'sqlite3':
        db3 = bag / f'{bag.name}.db3'
        if not db3.exists():
            return []
        try:
            with sqlite3.connect(f'file:{db3}?mode=ro', uri=True) as conn:
                return [(t, bytes(d)) for t, d in conn.execute(
                    'SELECT timestamp, data FROM messages ORDER BY id')]
        except sqlite3.Error:
            return []
    path = bag / f'{bag.name}.mcap'
    got: list[tuple[int, bytes]] = []
    if not path.exists():
        return got
    with open(path, 'rb') as f:
        try:
            for rec in StreamReader(f).records:
                if isinstance(rec, McapMessage):
                    got.append((rec.log_time, bytes(rec.data)))
        except (McapError, EOFError, ValueError, struct.error):
            pass  # the tail that was never flushed
    return got


@pytest.mark.parametrize('storage,domain', [('mcap', 50), ('sqlite3', 51)])
def test_sigkill_survival_and_recovery(tmp_path: Path, peer_factory: Callable[[int], Peer],
                                       storage: str, domain: int) -> None:
    """After SIGKILL: no metadata.yaml; what was flushed is recovered by recover_bag."""
    n_odom = 30
    peer = peer_factory(domain)
    odom = peer.node.create_publisher(Odometry, 'odom', 10)
    bag = tmp_path / 'bag'
    proc = start('bag_recorder', domain, tmp_path, output=str(bag), storage=storage,
                 topics='[odom]', flush_period='0.2', discovery_period='0.1')
    try:
        peer.wait_for(lambda: odom.get_subscription_count() > 0, 20.0, 'recorder subscription')
        for i in range(n_odom):
            odom.publish(odom_msg(i))
        assert odom.wait_for_all_acked(Duration(seconds=5))
        peer.wait_for(lambda: len(_on_disk(bag, storage)) == n_odom, 10.0, 'periodic flush')
        proc.send_signal(signal.SIGKILL)
        assert finish(proc) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(BagError, match='not closed properly'):
        bag_info(bag)
    if storage == 'mcap':
        with pytest.raises(ReaderError, match='end magic'):  # no footer: rosbags refuses
            with Reader(bag / 'bag.mcap'):
                pass
    else:
        with Reader(bag / 'bag.db3') as reader:  # committed rows are readable as a raw file
            assert reader.message_count == n_odom
    on_disk = _on_disk(bag, storage)
    published = [serialize_message(odom_msg(i)) for i in range(n_odom)]
    assert [d for _, d in on_disk] == published
    assert recover_bag(bag, tmp_path / 'fixed') == n_odom
    # the recovered bag, read by rosbags: what the test published, at the stamps on disk
    with Reader(tmp_path / 'fixed') as reader:
        assert reader.message_count == n_odom
        got = [(c.topic, c.msgtype, t, bytes(d)) for c, t, d in reader.messages()]
    assert got == [('/odom', 'nav_msgs/msg/Odometry', t, d) for t, d in on_disk]
