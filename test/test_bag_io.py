"""
Tests of smnac_ros.bag: round trip, QoS conversion, one open per read, typed errors.

Each error class of a bad bag is made for real in tmp_path (a truncated or corrupt storage
file, an unknown storage, no metadata.yaml, foreign metadata, a broken definition hash, an
undecodable message); a programming error in or under a read surfaces as itself; a failed
write leaves no bag that reads as complete; the package imports only what it declares.
"""

from __future__ import annotations

import ast
import errno
import importlib.metadata
from pathlib import Path
import re
import shutil
import struct
import sys
from typing import Any, Iterator
from xml.etree import ElementTree

from conftest import REPO_ROOT, ros_imports
import numpy as np
import pytest
with ros_imports():  # the messages of the bags written here, and their QoS
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Bool
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability, QosReliability
from rosbags.rosbag2.storage_mcap import McapReader, McapWriter
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from smnac_ros.bag.qos import adapt_qos, qos_from_rclpy, qos_is_transient_local, qos_to_rclpy
from smnac_ros.bag.reader import (
    bag_info,
    iter_raw,
    open_bag,
    read_messages,
    read_topic,
    resolve_bag_path,
)
from smnac_ros.bag.recovery import CheckpointWriter, recover_bag
from smnac_ros.bag.typestore import message_class
from smnac_ros.bag.writer import write_bag
from smnac_ros.core.errors import (
    BagAccessError,
    BagError,
    BagMetadataError,
    BagNotFoundError,
    BagTopicError,
    BagWriteError,
    CorruptBagError,
    MessageDecodeError,
    MessageDefinitionError,
    NotABagError,
    UnclosedBagError,
    UnknownMessageTypeError,
    UnknownStorageError,
)

pytestmark = pytest.mark.no_ros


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
    return write_bag(path, messages, storage=storage, qos={
        '/smnac_controller/sw1_state': [qos_from_rclpy(LATCHED)],
        '/odom': [qos_from_rclpy(VOLATILE)],
    })


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_round_trip(tmp_path: Path, storage: str) -> None:
    """Messages written with rosbags come back with the same values, counts and QoS."""
    written = sample_messages()
    bag = make_bag(tmp_path / 'bag', storage, messages=written)
    info = bag_info(bag)
    assert info.storage == storage
    assert info.message_count == 13
    assert set(info.topics) == {'/odom', '/smnac_controller/sw1_state', '/cmd_vel'}
    assert info.topics['/odom'].msgtype == 'nav_msgs/msg/Odometry'
    assert info.topics['/odom'].message_count == 10
    assert info.duration_s == pytest.approx(0.900000001, abs=1e-12)
    sw_qos = info.topics['/smnac_controller/sw1_state'].offered_qos
    assert sw_qos[0].durability == QosDurability.TRANSIENT_LOCAL
    assert sw_qos[0].reliability == QosReliability.RELIABLE
    assert qos_is_transient_local(sw_qos)
    assert not qos_is_transient_local(info.topics['/odom'].offered_qos)

    data = read_messages(bag, ['odom', '/smnac_controller/sw1_state'])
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

    raw = list(iter_raw(bag, ['/odom'], start_ns=stamps[5]))
    # Exact bytes (rclpy's CDR padding bytes are arbitrary, so compare with what was written).
    assert [r.data for r in raw] == [m[3] for m in written if m[0] == '/odom'][5:]
    assert read_topic(bag, 'cmd_vel', 'geometry_msgs/msg/Twist')[0][1]['linear']['x'] == 0.25


def storage_file(bag: Path) -> Path:
    """Return the one storage file of ``bag`` (rosbags names it after the directory)."""
    (file,) = [p for p in bag.iterdir() if p.suffix in ('.mcap', '.db3')]
    return file


def test_one_open_per_read(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """read_topic with a type check, and open_bag's info + messages, open the bag once."""
    bag = make_bag(tmp_path / 'bag')
    opens = []
    real_open = AnyReader.open

    def counting_open(self: AnyReader) -> None:
        opens.append(self)
        real_open(self)

    monkeypatch.setattr(AnyReader, 'open', counting_open)
    assert read_topic(bag, 'cmd_vel', 'geometry_msgs/msg/Twist')[0][1]['linear']['x'] == 0.25
    assert len(opens) == 1
    with open_bag(bag) as opened:
        assert opened.info.topics['/odom'].message_count == 10
        assert len(opened.read_messages(['odom'])['odom']) == 10
        assert len(list(opened.iter_raw(['/cmd_vel']))) == 1
    assert len(opens) == 2
    assert opened.info == bag_info(bag)


def test_storage_file_path_is_accepted(tmp_path: Path) -> None:
    """The path of the .mcap file inside a bag resolves to the bag directory."""
    bag = make_bag(tmp_path / 'bag')
    assert resolve_bag_path(storage_file(bag)) == bag


def test_qos_round_trip() -> None:
    """Convert rclpy QoS -> rosbags Qos -> rclpy QoS, keeping reliability, durability, depth."""
    qos = qos_from_rclpy(LATCHED)
    back = qos_to_rclpy(qos)
    assert back.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert back.reliability == ReliabilityPolicy.RELIABLE
    assert back.depth == 1
    best = qos_from_rclpy(QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT))
    mixed = adapt_qos([qos, best])
    assert mixed.reliability == QosReliability.BEST_EFFORT
    assert mixed.durability == QosDurability.VOLATILE
    assert mixed.depth == 5
    assert adapt_qos([]).depth == 10
    assert adapt_qos([qos]).durability == QosDurability.TRANSIENT_LOCAL


def test_missing_bag(tmp_path: Path) -> None:
    """A missing directory, or no path at all, is a BagNotFoundError naming it."""
    with pytest.raises(BagNotFoundError, match=r'nope: no such bag directory'):
        bag_info(tmp_path / 'nope')
    with pytest.raises(BagNotFoundError, match='no bag given'):
        bag_info('')


def test_not_a_bag(tmp_path: Path) -> None:
    """An empty directory or a plain file is not a rosbag2 bag."""
    with pytest.raises(NotABagError, match=r'not a rosbag2 bag \(no metadata.yaml\)'):
        bag_info(tmp_path)
    (tmp_path / 'notes.txt').write_text('hello')
    with pytest.raises(NotABagError, match=r'notes.txt: not a rosbag2 bag'):
        bag_info(tmp_path / 'notes.txt')


def test_missing_metadata_after_kill(tmp_path: Path) -> None:
    """A bag directory with a storage file but no metadata.yaml says it was not closed."""
    bag = make_bag(tmp_path / 'bag')
    (bag / 'metadata.yaml').unlink()
    with pytest.raises(UnclosedBagError,
                       match=r'metadata.yaml: missing, so .*bag was not closed.*recover_bag'):
        bag_info(bag)
    with pytest.raises(UnclosedBagError):
        list(iter_raw(bag))


@pytest.mark.parametrize('text', [
    'name: my robot\nversion: [1, 2]\n',   # YAML, but not rosbag2's
    '{{{ not yaml',                         # not YAML
])
def test_foreign_metadata(tmp_path: Path, text: str) -> None:
    """A metadata.yaml that is not rosbag2's is a BagMetadataError naming that file."""
    bag = tmp_path / 'foreign'
    bag.mkdir()
    (bag / 'metadata.yaml').write_text(text)
    with pytest.raises(BagMetadataError) as err:
        bag_info(bag)
    assert str(err.value).startswith(f'{bag / "metadata.yaml"}: cannot read bag metadata (')
    assert '\n' not in str(err.value)


def test_unsupported_metadata_version(tmp_path: Path) -> None:
    """A rosbag2 version rosbags does not know is a metadata error, not a storage one."""
    bag = make_bag(tmp_path / 'bag')
    meta = bag / 'metadata.yaml'
    meta.write_text(meta.read_text().replace('version: 9', 'version: 99'))
    with pytest.raises(BagMetadataError, match=r'metadata.yaml: cannot read bag metadata.*99') \
            as err:
        bag_info(bag)
    assert not isinstance(err.value, UnknownStorageError)


def test_unknown_storage(tmp_path: Path) -> None:
    """metadata.yaml naming another storage, or a writer asked for one: UnknownStorageError."""
    bag = make_bag(tmp_path / 'bag')
    meta = bag / 'metadata.yaml'
    meta.write_text(meta.read_text().replace('storage_identifier: mcap',
                                             'storage_identifier: hdf5'))
    with pytest.raises(UnknownStorageError,
                       match=r"metadata.yaml: storage 'hdf5' is not one rosbags reads "
                             r'\(mcap, sqlite3\)'):
        read_messages(bag)
    with pytest.raises(UnknownStorageError, match=r"unknown bag storage 'hdf5'"):
        write_bag(tmp_path / 'new', sample_messages(), storage='hdf5')
    assert not (tmp_path / 'new').exists()
    with pytest.raises(UnknownStorageError):
        CheckpointWriter(tmp_path / 'new', storage='hdf5')
    assert not (tmp_path / 'new').exists()


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_truncated_storage(tmp_path: Path, storage: str) -> None:
    """A truncated or overwritten storage file is a one-line CorruptBagError naming it."""
    bag = make_bag(tmp_path / 'bag', storage)
    file = storage_file(bag)
    data = file.read_bytes()
    file.write_bytes(data[: len(data) // 2])   # rosbags refuses it at open
    with pytest.raises(CorruptBagError,
                       match=rf'{file.name}: truncated or corrupt bag storage file \('):
        list(iter_raw(bag))
    file.write_bytes(b'\0garbage' * 64)
    with pytest.raises(CorruptBagError) as err:
        read_messages(bag)
    assert str(err.value).startswith(str(file)) and '\n' not in str(err.value)


def test_sqlite3_corrupt_while_reading(tmp_path: Path) -> None:
    """A .db3 cut at 90 % opens, then fails part-way: apsw's error, typed, with the count."""
    bag = make_bag(tmp_path / 'bag', 'sqlite3')
    file = storage_file(bag)
    data = file.read_bytes()
    file.write_bytes(data[: len(data) * 9 // 10])
    with pytest.raises(CorruptBagError,
                       match=rf'{file.name}: truncated or corrupt .*after \d+ message\(s\)\)$'):
        read_messages(bag)


def _message_record(data: bytes, nth: int) -> int:
    """Return the offset of the ``nth`` message record (op 0x05) in the first MCAP chunk."""
    # magic (8), header record, then the chunk: op (1), length (8), start, end, size (8 each),
    # crc (4), compression (4 + 0 bytes: none), records length (8), its records
    offset = 8 + 9 + struct.unpack_from('<Q', data, 9)[0]
    assert data[offset] == 0x06, 'rosbags wrote no chunk after the header'
    offset += 9 + 8 + 8 + 8 + 4 + 4 + 8
    seen = 0
    while True:
        op, length = data[offset], struct.unpack_from('<Q', data, offset + 1)[0]
        if op == 0x05:
            seen += 1
            if seen == nth:
                return offset
        offset += 9 + length


def test_mcap_bad_record_length(tmp_path: Path) -> None:
    """A message record's length field overwritten: rosbags' struct.error becomes typed."""
    bag = make_bag(tmp_path / 'bag')
    file = storage_file(bag)
    data = bytearray(file.read_bytes())
    struct.pack_into('<Q', data, _message_record(data, 3) + 1, 3)   # under the record's header
    file.write_bytes(bytes(data))
    assert bag_info(bag).message_count == 13                        # the index is intact
    with pytest.raises(CorruptBagError, match=rf'{file.name}: truncated or corrupt'):
        list(iter_raw(bag))


def test_missing_storage_file(tmp_path: Path) -> None:
    """metadata.yaml naming a storage file that is gone is a metadata error naming the file."""
    bag = make_bag(tmp_path / 'bag')
    storage_file(bag).unlink()
    with pytest.raises(BagMetadataError, match=r'metadata.yaml: .*missing.*bag.mcap'):
        bag_info(bag)


def test_unreadable_storage_file(tmp_path: Path) -> None:
    """A storage file that cannot be opened (here a directory) is an access error, not corrupt."""
    bag = make_bag(tmp_path / 'bag')
    file = storage_file(bag)
    file.unlink()
    file.mkdir()
    with pytest.raises(BagAccessError, match=rf'{file}: cannot read bag file'):
        bag_info(bag)


def test_definition_hash_mismatch(tmp_path: Path) -> None:
    """A type hash in metadata.yaml that the definitions do not give: MessageDefinitionError."""
    bag = make_bag(tmp_path / 'bag')
    meta = bag / 'metadata.yaml'
    text = meta.read_text()
    assert 'RIHS01_feb9' in text, 'std_msgs/Bool hash expected in metadata.yaml'
    meta.write_text(text.replace('RIHS01_feb9', 'RIHS01_0000'))
    with pytest.raises(MessageDefinitionError, match=r'bag: the message definitions .*'
                                                     r"'std_msgs/msg/Bool' hash mismatch"):
        read_messages(bag)


def test_undecodable_message(tmp_path: Path) -> None:
    """Bytes that are not the declared type read raw, but not decoded: MessageDecodeError."""
    bag = write_bag(tmp_path / 'bag', [
        ('/odom', 'nav_msgs/msg/Odometry', 5, b'\x00\x01\x00\x00\xff\xff\xff\xff')])
    assert [m.data for m in iter_raw(bag)] == [b'\x00\x01\x00\x00\xff\xff\xff\xff']
    with pytest.raises(MessageDecodeError,
                       match=r'bag: message on /odom at 5 ns does not decode as '
                             r'nav_msgs/msg/Odometry \('):
        read_messages(bag)


def test_missing_topic_and_wrong_type(tmp_path: Path) -> None:
    """Asking for a topic that is not there, or with another type, names bag and topic."""
    bag = make_bag(tmp_path / 'bag')
    with pytest.raises(BagTopicError, match=r'topic\(s\) /reference_trajectory not in bag'):
        read_messages(bag, ['reference_trajectory'])
    with pytest.raises(BagTopicError, match=r'/odom has type nav_msgs/msg/Odometry, expected'):
        read_topic(bag, 'odom', 'geometry_msgs/msg/TwistStamped')


# --- programming errors surface as themselves -----------------------------------------------

def test_error_under_rosbags_surfaces(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """An IndexError or KeyError raised in rosbags (a bug) is not reported as a bad bag."""
    bag = make_bag(tmp_path / 'bag')

    def broken_messages(*args: Any, **kwargs: Any) -> Iterator[Any]:
        raise IndexError('a bug in the storage reader')
        yield  # a generator, as McapReader.messages

    with monkeypatch.context() as patch:
        patch.setattr(McapReader, 'messages', broken_messages)
        with pytest.raises(IndexError, match='a bug in the storage reader'):
            list(iter_raw(bag))

    def broken_deserialize(*args: Any) -> Any:
        raise KeyError('a bug in deserialize')

    monkeypatch.setattr(AnyReader, 'deserialize', broken_deserialize)
    with pytest.raises(KeyError, match='a bug in deserialize'):
        read_messages(bag)


def test_error_of_the_caller_surfaces(tmp_path: Path) -> None:
    """What the caller raises while a bag is open is the caller's, not the bag's."""
    bag = make_bag(tmp_path / 'bag')
    with pytest.raises(AssertionError, match='the caller'):
        with open_bag(bag):
            raise AssertionError('the caller')
    with pytest.raises(TypeError, match='the caller'):
        with open_bag(bag) as opened:
            for _ in opened.iter_raw():
                raise TypeError('the caller')


# --- a failed write leaves no bag that reads as complete ------------------------------------

def test_unknown_type_midway_removes_the_bag(tmp_path: Path) -> None:
    """An unknown type at the 4th message: UnknownMessageTypeError and no bag at all."""
    msgs = sample_messages()
    msgs.insert(3, ('/x', 'my_msgs/msg/Thing', msgs[3][2], b'\0\1\0\0'))
    with pytest.raises(UnknownMessageTypeError, match=r'bag: unknown message type '
                                                      r'my_msgs/msg/Thing \(topic /x\)'):
        make_bag(tmp_path / 'bag', messages=msgs)
    assert not (tmp_path / 'bag').exists()


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_disk_failure_removes_the_bag(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                      storage: str) -> None:
    """The storage writer failing at the 5th message (disk full): BagWriteError, no bag."""
    cls = McapWriter if storage == 'mcap' else Sqlite3Writer
    real_write = cls.write
    calls = []

    def failing_write(self: Any, *args: Any) -> None:
        calls.append(1)
        if len(calls) == 5:
            raise OSError(errno.ENOSPC, 'No space left on device')
        real_write(self, *args)

    monkeypatch.setattr(cls, 'write', failing_write)
    with pytest.raises(BagWriteError, match=r'bag: cannot write message 4 \(.*No space left.*'
                                            r'the partial bag was removed'):
        make_bag(tmp_path / 'bag', storage)
    assert not (tmp_path / 'bag').exists()


@pytest.mark.parametrize('error', [KeyError, KeyboardInterrupt])
def test_error_of_the_messages_removes_the_bag(tmp_path: Path, error: type) -> None:
    """A bug in the caller's messages (or Ctrl-C) surfaces as itself, and leaves no bag."""
    def messages() -> Iterator[tuple[str, str, int, bytes]]:
        yield from sample_messages()[:4]
        raise error('from the messages')

    with pytest.raises(error, match='from the messages'):
        write_bag(tmp_path / 'bag', messages())
    assert not (tmp_path / 'bag').exists()


def test_partial_bag_that_cannot_be_removed_is_not_complete(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """When the removal fails too, the partial bag has no metadata.yaml: never read as whole."""
    def failing_rmtree(path: Any, *args: Any, **kwargs: Any) -> None:
        raise OSError(errno.EBUSY, 'Device or resource busy', str(path))

    monkeypatch.setattr(shutil, 'rmtree', failing_rmtree)
    msgs = sample_messages() + [('/x', 'my_msgs/msg/Thing', 2_000_000_000_000_000_000, b'')]
    with pytest.raises(UnknownMessageTypeError):
        make_bag(tmp_path / 'bag', messages=msgs)
    assert (tmp_path / 'bag').is_dir()
    with pytest.raises(UnclosedBagError):
        bag_info(tmp_path / 'bag')


def test_recover_bag_into_an_existing_path(tmp_path: Path) -> None:
    """recover_bag refuses an existing destination and names it; the source stays."""
    bag = make_bag(tmp_path / 'bag')
    (bag / 'metadata.yaml').unlink()
    (tmp_path / 'out').mkdir()
    with pytest.raises(BagWriteError, match=r'out: cannot create bag \(.*exists'):
        recover_bag(bag, tmp_path / 'out')
    assert list((tmp_path / 'out').iterdir()) == []
    with pytest.raises(NotABagError, match='no .mcap or .db3 storage file'):
        recover_bag(tmp_path / 'out', tmp_path / 'out2')
    assert not (tmp_path / 'out2').exists()


def test_failed_recovery_removes_its_copy(tmp_path: Path) -> None:
    """recover_bag from an unreadable .db3: CorruptBagError, and no copy left at dst."""
    bag = make_bag(tmp_path / 'bag', 'sqlite3')
    (bag / 'metadata.yaml').unlink()
    storage_file(bag).write_bytes(b'\0garbage' * 64)
    with pytest.raises(CorruptBagError, match=r'bag.db3: cannot recover, unreadable after 0 '
                                              r'message\(s\) .*fixed was not kept'):
        recover_bag(bag, tmp_path / 'fixed')
    assert not (tmp_path / 'fixed').exists()
    assert storage_file(bag).read_bytes() == b'\0garbage' * 64


def test_message_class() -> None:
    """Message types import; unknown or malformed ones are an UnknownMessageTypeError."""
    assert message_class('nav_msgs/msg/Odometry') is Odometry
    assert message_class('std_msgs/Bool') is Bool
    with pytest.raises(UnknownMessageTypeError, match='not installed'):
        message_class('no_such_pkg/msg/Thing')
    with pytest.raises(UnknownMessageTypeError, match='malformed'):
        message_class('Odometry')


def test_write_bag_refuses_existing(tmp_path: Path) -> None:
    """write_bag never overwrites, and leaves what was there."""
    (tmp_path / 'keep.txt').write_text('mine')
    with pytest.raises(BagWriteError, match='exists'):
        write_bag(tmp_path, [], storage='mcap')
    assert (tmp_path / 'keep.txt').read_text() == 'mine'


def test_every_bag_error_is_a_bag_error() -> None:
    """Callers that catch BagError catch each of its subclasses."""
    for cls in (BagAccessError, BagMetadataError, BagNotFoundError, BagTopicError,
                BagWriteError, CorruptBagError, MessageDecodeError, MessageDefinitionError,
                NotABagError, UnclosedBagError, UnknownMessageTypeError, UnknownStorageError):
        assert issubclass(cls, BagError)


def _distribution(requirement: str) -> str:
    """Return the normalized distribution name of a requirement ('PyYAML>=6' -> 'pyyaml')."""
    name = re.match(r'[A-Za-z0-9._-]+', requirement.strip()).group(0)
    return re.sub(r'[-_.]+', '-', name).lower()


def _install_requires(setup_py: Path) -> set[str]:
    """Return the distributions setup.py's ``setup(install_requires=...)`` names, normalized."""
    for node in ast.walk(ast.parse(setup_py.read_text())):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', '') == 'setup':
            for kw in node.keywords:
                if kw.arg == 'install_requires':
                    return {_distribution(r) for r in ast.literal_eval(kw.value)}
    raise AssertionError(f'{setup_py}: no setup(install_requires=[...])')


def _third_party_imports(folder: Path) -> dict[str, list[str]]:
    """Return the top-level names a folder's modules import, but the stdlib's and smnac_ros."""
    found: dict[str, list[str]] = {}
    for path in sorted(folder.glob('*.py')):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split('.')[0]
                if top not in sys.stdlib_module_names and top != 'smnac_ros':
                    found.setdefault(top, []).append(f'{path.name}:{node.lineno}')
    return found


def test_the_bag_package_imports_only_declared_dependencies() -> None:
    """
    Each third-party module smnac_ros/bag/*.py imports is declared, at the top or in a function.

    Declared: installed from a distribution that setup.py's install_requires names (so
    rosbags' own dependencies, apsw and ruamel.yaml, count only if named there), or a ROS
    package that package.xml's exec_depend names (rclpy, the message packages).
    """
    requires = _install_requires(REPO_ROOT / 'setup.py')
    ros = {e.text.strip() for e in ElementTree.parse(REPO_ROOT / 'package.xml').getroot()
           .iter('exec_depend')}
    providers = importlib.metadata.packages_distributions()
    imports = _third_party_imports(REPO_ROOT / 'smnac_ros' / 'bag')
    assert {'rosbags', 'apsw', 'numpy'} <= set(imports)  # the scan sees what is there
    undeclared = {
        name: where for name, where in imports.items()
        if name not in ros and not requires & {_distribution(d) for d in providers.get(name, [])}
    }
    assert not undeclared, (
        'smnac_ros/bag imports modules that neither the install_requires of setup.py nor '
        f'the exec_depend of package.xml declares: {undeclared} (installed from '
        f'{ {name: providers.get(name) for name in undeclared} })')
