"""Tests of smnac_ros.bag.io: round trip, QoS conversion and clear errors for bad bags."""

from __future__ import annotations

from pathlib import Path

from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosbags.interfaces import QosDurability, QosReliability
from smnac_ros.bag import io
from smnac_ros.core.errors import BagError
from std_msgs.msg import Bool


LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)
VOLATILE = QoSProfile(depth=10)


def odom(i: int) -> bytes:
    """Return a serialized Odometry whose pose encodes ``i``."""
    msg = Odometry()
    msg.header.frame_id = 'odom'
    msg.child_frame_id = 'base_link'
    msg.pose.pose.position.x = float(i)
    msg.pose.pose.position.y = -0.5 * i
    msg.twist.twist.angular.z = 0.1 * i
    msg.pose.covariance[0] = float(i)
    return serialize_message(msg)


def sample_messages(n: int = 10) -> list[tuple[str, str, int, bytes]]:
    """Return n odom messages at 10 Hz, two sw1_state and one cmd_vel, in time order."""
    t0 = 1_700_000_000_000_000_000
    msgs = [('/smnac_controller/sw1_state', 'std_msgs/msg/Bool', t0,
             serialize_message(Bool(data=False)))]
    for i in range(n):
        msgs.append(('/odom', 'nav_msgs/msg/Odometry', t0 + i * 100_000_000 + 1, odom(i)))
    msgs.append(('/smnac_controller/sw1_state', 'std_msgs/msg/Bool', t0 + 500_000_000,
                 serialize_message(Bool(data=True))))
    cmd = Twist()
    cmd.linear.x = 0.25
    msgs.append(('/cmd_vel', 'geometry_msgs/msg/Twist', t0 + 600_000_000, serialize_message(cmd)))
    return sorted(msgs, key=lambda m: m[2])


def make_bag(path: Path, storage: str = 'mcap', n: int = 10,
             messages: list[tuple[str, str, int, bytes]] | None = None) -> Path:
    """Write the sample bag with transient-local QoS for sw1_state."""
    messages = sample_messages(n) if messages is None else messages
    return io.write_bag(path, messages, storage=storage, qos={
        '/smnac_controller/sw1_state': [io.qos_from_rclpy(LATCHED)],
        '/odom': [io.qos_from_rclpy(VOLATILE)],
    })


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_round_trip(tmp_path: Path, storage: str) -> None:
    """Messages written with rosbags come back with the same values, counts and QoS."""
    written = sample_messages()
    bag = make_bag(tmp_path / 'bag', storage, messages=written)
    info = io.bag_info(bag)
    assert info.storage == storage
    assert info.message_count == 13
    assert set(info.topics) == {'/odom', '/smnac_controller/sw1_state', '/cmd_vel'}
    assert info.topics['/odom'].msgtype == 'nav_msgs/msg/Odometry'
    assert info.topics['/odom'].message_count == 10
    assert info.duration_s == pytest.approx(0.900000001, abs=1e-12)
    sw_qos = info.topics['/smnac_controller/sw1_state'].offered_qos
    assert sw_qos[0].durability == QosDurability.TRANSIENT_LOCAL
    assert sw_qos[0].reliability == QosReliability.RELIABLE
    assert io.qos_is_transient_local(sw_qos)
    assert not io.qos_is_transient_local(info.topics['/odom'].offered_qos)

    data = io.read_messages(bag, ['odom', '/smnac_controller/sw1_state'])
    assert set(data) == {'odom', '/smnac_controller/sw1_state'}
    xs = [m['pose']['pose']['position']['x'] for _, m in data['odom']]
    assert xs == [float(i) for i in range(10)]
    first = data['odom'][3][1]
    assert first['child_frame_id'] == 'base_link'
    assert first['header']['frame_id'] == 'odom'
    assert isinstance(first['pose']['covariance'], np.ndarray)
    assert first['pose']['covariance'][0] == 3.0
    assert first['twist']['twist']['angular']['z'] == pytest.approx(0.3)
    assert [m['data'] for _, m in data['/smnac_controller/sw1_state']] == [False, True]
    stamps = [t for t, _ in data['odom']]
    assert stamps == sorted(stamps)

    raw = list(io.iter_raw(bag, ['/odom'], start_ns=stamps[5]))
    # Exact bytes (rclpy's CDR padding bytes are arbitrary, so compare with what was written).
    assert [r.data for r in raw] == [m[3] for m in written if m[0] == '/odom'][5:]
    assert io.read_topic(bag, 'cmd_vel', 'geometry_msgs/msg/Twist')[0][1]['linear']['x'] == 0.25


def test_storage_file_path_is_accepted(tmp_path: Path) -> None:
    """The path of the .mcap file inside a bag resolves to the bag directory."""
    bag = make_bag(tmp_path / 'bag')
    assert io.resolve_bag_path(bag / 'bag.mcap') == bag


def test_qos_round_trip() -> None:
    """Convert rclpy QoS -> rosbags Qos -> rclpy QoS, keeping reliability, durability, depth."""
    qos = io.qos_from_rclpy(LATCHED)
    back = io.qos_to_rclpy(qos)
    assert back.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert back.reliability == ReliabilityPolicy.RELIABLE
    assert back.depth == 1
    best = io.qos_from_rclpy(QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT))
    mixed = io.adapt_qos([qos, best])
    assert mixed.reliability == QosReliability.BEST_EFFORT
    assert mixed.durability == QosDurability.VOLATILE
    assert mixed.depth == 5
    assert io.adapt_qos([]).depth == 10
    assert io.adapt_qos([qos]).durability == QosDurability.TRANSIENT_LOCAL


def test_missing_bag(tmp_path: Path) -> None:
    """A missing directory is named in the error."""
    with pytest.raises(BagError, match=r'nope: no such bag directory'):
        io.bag_info(tmp_path / 'nope')
    with pytest.raises(BagError, match='no bag given'):
        io.bag_info('')


def test_not_a_bag(tmp_path: Path) -> None:
    """An empty directory or a plain file is not a rosbag2 bag."""
    with pytest.raises(BagError, match=r'not a rosbag2 bag \(no metadata.yaml\)'):
        io.bag_info(tmp_path)
    (tmp_path / 'notes.txt').write_text('hello')
    with pytest.raises(BagError, match=r'notes.txt: not a rosbag2 bag'):
        io.bag_info(tmp_path / 'notes.txt')


def test_foreign_metadata(tmp_path: Path) -> None:
    """A metadata.yaml that is not rosbag2's is reported with its directory."""
    bag = tmp_path / 'foreign'
    bag.mkdir()
    (bag / 'metadata.yaml').write_text('name: my robot\nversion: [1, 2]\n')
    with pytest.raises(BagError, match=r'foreign: cannot read bag'):
        io.bag_info(bag)
    (bag / 'metadata.yaml').write_text('{{{ not yaml')
    with pytest.raises(BagError, match=r'foreign'):
        io.bag_info(bag)


def test_missing_metadata_after_kill(tmp_path: Path) -> None:
    """A bag directory with a storage file but no metadata.yaml says it was not closed."""
    bag = make_bag(tmp_path / 'bag')
    (bag / 'metadata.yaml').unlink()
    with pytest.raises(BagError, match=r'metadata.yaml: missing, so .*bag was not closed'):
        io.bag_info(bag)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_truncated_storage(tmp_path: Path, storage: str) -> None:
    """A truncated or overwritten storage file gives one line naming that file."""
    bag = make_bag(tmp_path / 'bag', storage)
    name = 'bag.mcap' if storage == 'mcap' else 'bag.db3'
    data = (bag / name).read_bytes()
    (bag / name).write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError, match=rf'{name}: truncated or corrupt|{name}: cannot read'):
        list(io.iter_raw(bag))
    (bag / name).write_bytes(b'\0garbage' * 64)
    with pytest.raises(BagError) as err:
        io.read_messages(bag)
    assert name in str(err.value) and '\n' not in str(err.value)


def test_missing_storage_file(tmp_path: Path) -> None:
    """metadata.yaml naming a storage file that is gone is reported."""
    bag = make_bag(tmp_path / 'bag')
    (bag / 'bag.mcap').unlink()
    with pytest.raises(BagError, match=r'missing'):
        io.bag_info(bag)


def test_missing_topic_and_wrong_type(tmp_path: Path) -> None:
    """Asking for a topic that is not there, or with another type, names bag and topic."""
    bag = make_bag(tmp_path / 'bag')
    with pytest.raises(BagError, match=r'topic\(s\) /reference_trajectory not in bag'):
        io.read_messages(bag, ['reference_trajectory'])
    with pytest.raises(BagError, match=r'/odom has type nav_msgs/msg/Odometry, expected'):
        io.read_topic(bag, 'odom', 'geometry_msgs/msg/TwistStamped')


def test_message_class() -> None:
    """Message types import; unknown or malformed ones are a BagError."""
    assert io.message_class('nav_msgs/msg/Odometry') is Odometry
    assert io.message_class('std_msgs/Bool') is Bool
    with pytest.raises(BagError, match='not installed'):
        io.message_class('no_such_pkg/msg/Thing')
    with pytest.raises(BagError, match='malformed'):
        io.message_class('Odometry')


def test_write_bag_refuses_existing(tmp_path: Path) -> None:
    """write_bag never overwrites."""
    with pytest.raises(BagError, match='exists'):
        io.write_bag(tmp_path, [], storage='mcap')
