# noqa: A005 (the design names this module io; import it as smnac_ros.bag.io)
"""
Read, write and validate rosbag2 bags, and convert QoS profiles to and from bag metadata.

Pure helpers on top of :mod:`rosbags`: nothing here needs a running ROS graph, and
:mod:`rclpy` is imported only by the two QoS functions that produce or take an rclpy
:class:`~rclpy.qos.QoSProfile`.

A bag is opened once per read: :func:`open_bag` gives a :class:`Bag` whose summary
(:attr:`Bag.info`) and messages come through the same rosbags reader; :func:`bag_info`,
:func:`iter_raw`, :func:`read_messages` and :func:`read_topic` each open and close one.

Every problem a bag can have is a :class:`~smnac_ros.core.errors.BagError` subclass with one
line naming the file, built from the type of what rosbags raised and where it was raised
(never from the words of its message): :class:`~smnac_ros.core.errors.BagNotFoundError`,
:class:`~smnac_ros.core.errors.NotABagError`, :class:`~smnac_ros.core.errors.UnclosedBagError`,
:class:`~smnac_ros.core.errors.BagMetadataError`,
:class:`~smnac_ros.core.errors.UnknownStorageError`,
:class:`~smnac_ros.core.errors.CorruptBagError`, :class:`~smnac_ros.core.errors.BagAccessError`,
:class:`~smnac_ros.core.errors.MessageDefinitionError`,
:class:`~smnac_ros.core.errors.MessageDecodeError`,
:class:`~smnac_ros.core.errors.UnknownMessageTypeError`,
:class:`~smnac_ros.core.errors.BagTopicError`, :class:`~smnac_ros.core.errors.BagWriteError`.
Only rosbags' own calls are guarded, and only for the errors a bad file makes them raise:
an AssertionError, KeyError, TypeError or IndexError (a bug, here or in rosbags) surfaces as
itself.
"""

from __future__ import annotations

from collections import defaultdict
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field, fields, is_dataclass
from io import BytesIO
import os
from pathlib import Path
import shutil
import sqlite3
from struct import error as struct_error
from typing import Any, Iterable, Iterator, Sequence

import apsw
import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import ReaderError, WriterError
from rosbags.serde import SerdeError
from rosbags.typesys import get_typestore, Stores
from rosbags.typesys.base import TypesysError
from rosbags.typesys.store import Typestore
from ruamel.yaml import YAML, YAMLError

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
from smnac_ros.core.stamps import seconds, split_ns, stamp_ns

__all__ = [
    'Bag',
    'BagInfo',
    'TopicMeta',
    'RawMessage',
    'READ_ERRORS',
    'STORAGES',
    'jazzy_typestore',
    'resolve_bag_path',
    'open_bag',
    'bag_info',
    'iter_raw',
    'read_messages',
    'read_topic',
    'to_plain',
    'qos_from_rclpy',
    'qos_to_rclpy',
    'adapt_qos',
    'qos_is_transient_local',
    'message_class',
    'write_bag',
    'recover_bag',
    'CheckpointWriter',
    'Salvage',
    'WRITE_ERRORS',
]

#: exceptions a storage file's write, flush or commit raises when the disk fails under it
#: (rosbags writes sqlite3 with the standard library's module, reads it with apsw)
WRITE_ERRORS = (OSError, sqlite3.Error)

_NS_INFINITE = 2**63 - 1
_TYPESTORE: Typestore | None = None

#: the storage formats rosbags reads and writes (0.11: DirectoryReader.STORAGE_PLUGINS), by
#: their metadata.yaml identifier
STORAGES = ('mcap', 'sqlite3')
_SUFFIX = {'.mcap': 'mcap', '.db3': 'sqlite3'}

#: what rosbags' reader raises for a bad file: its own errors (AnyReaderError wraps the
#: rosbag2 reader's and the type system's), the sqlite3 storage plugin's apsw errors, and
#: OSError; its MCAP plugin lets a corrupt length field escape as OverflowError or
#: struct.error. A rosbags call is guarded for these only, and they are classified by the
#: module that raised them (:func:`_raised_in`).
READ_ERRORS = (AnyReaderError, ReaderError, TypesysError, SerdeError, apsw.Error, OSError,
               OverflowError, struct_error)
#: what rosbags wraps in a ReaderError when a file cannot be opened or read at all
_ACCESS_ERRORS = (OSError, apsw.CantOpenError, apsw.IOError)


def jazzy_typestore() -> Typestore:
    """Return the (shared, lazily built) rosbags typestore of ROS 2 Jazzy."""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


@dataclass(frozen=True)
class TopicMeta:
    """One topic of a bag: name, type, message count and the QoS its publishers offered."""

    name: str
    msgtype: str
    message_count: int
    offered_qos: tuple[Qos, ...] = ()


@dataclass(frozen=True)
class BagInfo:
    """Summary of a bag, from its metadata and storage file."""

    path: Path
    storage: str
    start_ns: int
    end_ns: int
    message_count: int
    topics: dict[str, TopicMeta] = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        """Return the time between the first and the last message, in seconds."""
        if self.message_count == 0:
            return 0.0
        return seconds(max(0, self.end_ns - self.start_ns))


@dataclass(frozen=True)
class RawMessage:
    """A serialized (CDR) message as stored in a bag."""

    topic: str
    msgtype: str
    timestamp_ns: int
    data: bytes


def _storage_files(bag: Path) -> list[Path]:
    """Return the storage files (``*.mcap``, ``*.db3``) directly in ``bag``, sorted."""
    if not bag.is_dir():
        return []
    return sorted(p for p in bag.iterdir() if p.suffix in _SUFFIX)


def resolve_bag_path(path: str | os.PathLike[str]) -> Path:
    """
    Check that ``path`` looks like a rosbag2 bag directory and return it as a Path.

    A path to the storage file inside a bag directory (``*.mcap``, ``*.db3``) is accepted and
    resolved to its directory.

    Raises
    ------
    BagNotFoundError
        no path, or nothing at it.
    NotABagError
        the path is not a directory, or a directory without ``metadata.yaml`` nor storage.
    UnclosedBagError
        storage files but no ``metadata.yaml`` (the writer was killed).

    """
    if str(path) == '':
        raise BagNotFoundError('no bag given: pass the path of a rosbag2 bag directory')
    bag = Path(path).expanduser()
    if bag.is_file() and bag.suffix in _SUFFIX and (bag.parent / 'metadata.yaml').is_file():
        bag = bag.parent
    if not bag.exists():
        raise BagNotFoundError(f'{bag}: no such bag directory')
    if not bag.is_dir():
        raise NotABagError(f'{bag}: not a rosbag2 bag (expected a directory holding '
                           'metadata.yaml)')
    meta = bag / 'metadata.yaml'
    if not meta.is_file():
        storage = [p.name for p in _storage_files(bag)]
        if storage:
            raise UnclosedBagError(
                f'{meta}: missing, so {bag} was not closed properly (recorder killed?); '
                f'its storage file(s) {", ".join(storage)} may be partly readable with the '
                'mcap or sqlite3 tools, or copied with smnac_ros.bag.io.recover_bag')
        raise NotABagError(f'{bag}: not a rosbag2 bag (no metadata.yaml)')
    return bag


def _raised_in(exc: BaseException) -> tuple[BaseException, str]:
    """
    Return the exception rosbags raised for ``exc`` and the rosbags module that raised it.

    AnyReader re-raises the rosbag2 reader's and the type system's errors as
    ``AnyReaderError(*args) from None``: the original is then its ``__context__``. The module
    is that of the innermost rosbags frame of the original's traceback (so a standard-library
    or C function that rosbags called counts as rosbags' caller); '' when no rosbags code ran.
    """
    if isinstance(exc, AnyReaderError) and exc.__context__ is not None:
        exc = exc.__context__
    module = ''
    tb = exc.__traceback__
    while tb is not None:
        name = tb.tb_frame.f_globals.get('__name__', '')
        if name.startswith('rosbags.'):
            module = name
        tb = tb.tb_next
    return exc, module


def _one_line(exc: BaseException) -> str:
    """Return the text of ``exc`` on one line (its type's name when it has none)."""
    return ' '.join(str(exc).split()) or type(exc).__name__


def _declared_storage(meta: Path) -> str | None:
    """Return the ``storage_identifier`` metadata.yaml declares (None if it cannot say)."""
    with suppress(OSError, YAMLError, TypeError, KeyError, AttributeError):
        value = YAML(typ='safe').load(meta.read_text())['rosbag2_bagfile_information'][
            'storage_identifier']
        return value if isinstance(value, str) else None
    return None


def _storage_file(bag: Path) -> Path:
    """Return the one storage file of ``bag`` to name in a message (the bag if not one)."""
    files = _storage_files(bag)
    return files[0] if len(files) == 1 else bag


def _read_error(bag: Path, exc: BaseException, doing: str = '') -> BagError:
    """
    Return the BagError for ``exc``, one of :data:`READ_ERRORS` a rosbags call raised.

    The storage plugins' errors (and apsw's) mean the storage file is truncated or corrupt;
    the rosbag2 reader's and its metadata parser's mean metadata.yaml; the type system's and
    AnyReader's own mean the message definitions. An OSError, or an error rosbags raised for
    one (or for apsw's CantOpenError or IOError), is an access problem whatever the module.
    ``doing`` is added to the message (e.g. where in the bag the read stopped).
    """
    text = _one_line(exc) + doing
    original, module = _raised_in(exc)
    # what the original was raised for ('raise ... from err', or inside 'except ...:')
    reason = original.__cause__ or original.__context__
    if isinstance(original, OSError) or isinstance(reason, _ACCESS_ERRORS):
        filename = getattr(original, 'filename', None) or getattr(reason, 'filename', None)
        return BagAccessError(f'{filename or _storage_file(bag)}: cannot read bag file ({text})')
    if isinstance(original, apsw.Error) or module.startswith('rosbags.rosbag2.storage_'):
        return CorruptBagError(
            f'{_storage_file(bag)}: truncated or corrupt bag storage file ({text})')
    meta = bag / 'metadata.yaml'
    if module.startswith(('rosbags.rosbag2.reader', 'rosbags.rosbag2.metadata')):
        storage = _declared_storage(meta)
        if storage is not None and storage not in STORAGES:
            return UnknownStorageError(
                f'{meta}: storage {storage!r} is not one rosbags reads ({", ".join(STORAGES)})')
        return BagMetadataError(f'{meta}: cannot read bag metadata ({text})')
    if module.startswith(('rosbags.typesys', 'rosbags.highlevel')):
        return MessageDefinitionError(
            f'{bag}: the message definitions in the bag do not fit their types ({text})')
    return CorruptBagError(f'{_storage_file(bag)}: cannot read bag ({text})')


class Bag:
    """
    An open bag (see :func:`open_bag`): its summary and its messages through one reader.

    ``reader`` is the rosbags AnyReader, for what this class does not offer.
    """

    def __init__(self, path: Path, reader: AnyReader) -> None:
        """Wrap the open ``reader`` of the bag directory ``path``; read its summary."""
        self.path = path
        self.reader = reader
        self.info = self._summary()

    def _summary(self) -> BagInfo:
        reader = self.reader
        topics: dict[str, TopicMeta] = {}
        for conn in reader.connections:
            old = topics.get(conn.topic)
            qos = _connection_qos(conn)
            if old is None:
                topics[conn.topic] = TopicMeta(conn.topic, conn.msgtype, conn.msgcount, qos)
            else:
                topics[conn.topic] = TopicMeta(
                    conn.topic, old.msgtype, old.message_count + conn.msgcount,
                    old.offered_qos + qos)
        storage = 'unknown'
        for name in _storage_files(self.path):
            storage = _SUFFIX[name.suffix]
        count = reader.message_count
        return BagInfo(
            path=Path(self.path),
            storage=storage,
            start_ns=reader.start_time if count else 0,
            end_ns=reader.end_time - 1 if count else 0,  # rosbags: exclusive
            message_count=count,
            topics=topics,
        )

    def connections(self, topics: Iterable[str] | None = None) -> list[Connection]:
        """
        Return the connections of ``topics`` (names with or without leading '/'; None: all).

        Raises
        ------
        BagTopicError
            a topic is not in the bag.

        """
        conns = list(self.reader.connections)
        if topics is None:
            return conns
        wanted = {_absolute(t) for t in topics}
        present = {c.topic for c in conns}
        missing = sorted(wanted - present)
        if missing:
            raise BagTopicError(
                f'{self.path}: topic(s) {", ".join(missing)} not in bag '
                f'(it has: {", ".join(sorted(present)) or "no topics"})')
        return [c for c in conns if c.topic in wanted]

    def check_type(self, topic: str, msgtype: str) -> None:
        """
        Check that ``topic`` (if in the bag) has type ``msgtype``.

        Raises
        ------
        BagTopicError
            it has another type.

        """
        name = _absolute(topic)
        meta = self.info.topics.get(name)
        if meta is not None and meta.msgtype != msgtype:
            raise BagTopicError(
                f'{self.path}: topic {name} has type {meta.msgtype}, expected {msgtype}')

    def _messages(self, conns: list[Connection],
                  start_ns: int | None) -> Iterator[tuple[Connection, int, bytes]]:
        """Yield rosbags' messages of ``conns``; a bad storage file raises its BagError."""
        messages = self.reader.messages(connections=conns, start=start_ns)
        count = 0
        while True:
            try:
                conn, stamp, data = next(messages)
            except StopIteration:
                return
            except READ_ERRORS as exc:
                raise _read_error(self.path, exc, f'; after {count} message(s)') from None
            count += 1
            yield conn, stamp, data

    def iter_raw(self, topics: Iterable[str] | None = None,
                 start_ns: int | None = None) -> Iterator[RawMessage]:
        """Yield the serialized messages of ``topics`` (all when None) in timestamp order."""
        conns = self.connections(topics)
        if not conns:
            return
        for conn, stamp, data in self._messages(conns, start_ns):
            yield RawMessage(conn.topic, conn.msgtype, stamp, bytes(data))

    def deserialize(self, conn: Connection, stamp: int, data: bytes) -> Any:
        """
        Return the rosbags message object of one serialized message of ``conn``.

        Raises
        ------
        UnknownMessageTypeError
            the bag carries no definition of its type and the Jazzy typestore has none.
        MessageDecodeError
            the data does not deserialize as its type.

        """
        if conn.msgtype not in self.reader.typestore.types:
            raise UnknownMessageTypeError(
                f'{self.path}: no definition of {conn.msgtype} (topic {conn.topic}) in the bag '
                'nor in the ROS 2 Jazzy typestore')
        try:
            return self.reader.deserialize(data, conn.msgtype)
        except (AnyReaderError, SerdeError) as exc:
            raise MessageDecodeError(
                f'{self.path}: message on {conn.topic} at {stamp} ns does not decode as '
                f'{conn.msgtype} ({_one_line(exc)})') from None

    def read_messages(self, topics: Sequence[str] | None = None,
                      plain: bool = True) -> dict[str, list[tuple[int, Any]]]:
        """Return the messages of ``topics`` by topic, as :func:`read_messages` does."""
        conns = self.connections(topics)
        alias = {_absolute(name): name for name in topics or [c.topic for c in conns]}
        out: dict[str, list[tuple[int, Any]]] = {alias[c.topic]: [] for c in conns}
        for conn, stamp, data in self._messages(conns, None):
            msg = self.deserialize(conn, stamp, data)
            out[alias[conn.topic]].append((stamp, to_plain(msg) if plain else msg))
        return out

    def read_topic(self, topic: str, msgtype: str | None = None) -> list[tuple[int, Any]]:
        """Return one topic's plain messages, as :func:`read_topic` does."""
        if msgtype is not None:
            self.check_type(topic, msgtype)
        return self.read_messages([topic])[topic]


def _absolute(topic: str) -> str:
    """Return ``topic`` with its leading '/'."""
    return topic if topic.startswith('/') else '/' + topic


@contextmanager
def open_bag(path: str | os.PathLike[str]) -> Iterator[Bag]:
    """
    Open the bag at ``path`` once, for its summary and its messages; close it on the way out.

    Raises
    ------
    BagError
        a subclass naming the file: the bag is missing, not a bag, not closed, or its
        metadata, storage file or message definitions are bad (see the module's list).

    """
    bag = resolve_bag_path(path)
    try:
        reader = AnyReader([bag], default_typestore=jazzy_typestore())
        reader.open()
    except READ_ERRORS as exc:
        raise _read_error(bag, exc) from None
    try:
        opened = Bag(bag, reader)
    except READ_ERRORS as exc:
        with suppress(Exception):
            reader.close()
        raise _read_error(bag, exc) from None
    try:
        yield opened
    finally:
        # a read-only reader loses nothing when its close fails; the caller's error wins
        with suppress(*READ_ERRORS):
            reader.close()


def _connection_qos(conn: Connection) -> tuple[Qos, ...]:
    """Return the offered QoS profiles recorded for a connection (empty when unknown)."""
    ext = conn.ext
    profiles = getattr(ext, 'offered_qos_profiles', None) or []
    return tuple(profiles)


def bag_info(path: str | os.PathLike[str]) -> BagInfo:
    """
    Return a summary of the bag at ``path`` (topics, types, counts, QoS, time span).

    To read messages too, open it once with :func:`open_bag` and use :attr:`Bag.info`.

    Raises
    ------
    BagError
        the bag is missing, foreign, truncated or corrupt (see :func:`open_bag`).

    """
    with open_bag(path) as bag:
        return bag.info


def iter_raw(path: str | os.PathLike[str], topics: Iterable[str] | None = None,
             start_ns: int | None = None) -> Iterator[RawMessage]:
    """
    Yield the serialized messages of ``topics`` (all when None) in timestamp order.

    Parameters
    ----------
    path
        bag directory.
    topics
        topic names (a leading '/' is optional); None for all topics.
    start_ns
        skip messages stamped before this bag time (ns since epoch).

    Raises
    ------
    BagError
        the bag is unreadable (see :func:`open_bag`), or a requested topic is not in it
        (:class:`~smnac_ros.core.errors.BagTopicError`).

    """
    with open_bag(path) as bag:
        yield from bag.iter_raw(topics, start_ns)


def to_plain(msg: Any) -> Any:
    """
    Convert a deserialized rosbags message into plain python values.

    Messages become dicts (field name -> value), sequences of messages become lists, numeric
    arrays stay numpy arrays, and scalars stay python/numpy scalars.
    """
    if is_dataclass(msg) and not isinstance(msg, type):
        return {f.name: to_plain(getattr(msg, f.name)) for f in fields(msg)
                if not f.name.startswith('__')}
    if isinstance(msg, np.ndarray):
        return msg
    if isinstance(msg, (list, tuple)):
        return [to_plain(x) for x in msg]
    return msg


def read_messages(path: str | os.PathLike[str], topics: Sequence[str] | None = None,
                  plain: bool = True) -> dict[str, list[tuple[int, Any]]]:
    """
    Read and deserialize messages, grouped by topic.

    Parameters
    ----------
    path
        bag directory.
    topics
        topic names (a leading '/' is optional); None for all topics. Keys of the
        result are the names as given (or the bag's names when None).
    plain
        True to return :func:`to_plain` dicts, False for rosbags message objects.

    Returns
    -------
    ``{topic: [(timestamp_ns, message), ...]}`` in timestamp order.

    Raises
    ------
    BagError
        the bag is unreadable (see :func:`open_bag`), a topic is missing
        (:class:`~smnac_ros.core.errors.BagTopicError`), or a message does not decode
        (:class:`~smnac_ros.core.errors.MessageDecodeError`).

    """
    with open_bag(path) as bag:
        return bag.read_messages(topics, plain)


def read_topic(path: str | os.PathLike[str], topic: str,
               msgtype: str | None = None) -> list[tuple[int, Any]]:
    """
    Read one topic as ``[(timestamp_ns, plain message dict), ...]`` (one open of the bag).

    Raises
    ------
    BagError
        the bag is unreadable, the topic is missing or has another type than
        ``msgtype`` (e.g. ``'nav_msgs/msg/Odometry'``) when that is given.

    """
    with open_bag(path) as bag:
        return bag.read_topic(topic, msgtype)


# --- QoS ------------------------------------------------------------------------------------

def _time_from_ns(nanoseconds: int) -> QosTime:
    """Split nanoseconds into a rosbags QosTime (sec, nsec)."""
    return QosTime(*split_ns(nanoseconds))


def _enum_by_name(enum_cls: Any, name: str, default: Any) -> Any:
    """Return the member of ``enum_cls`` called ``name`` (case-insensitive), else default."""
    return enum_cls.__members__.get(name.upper(), default)


def qos_from_rclpy(profile: Any) -> Qos:
    """Convert an rclpy QoSProfile (e.g. from ``get_publishers_info_by_topic``) to rosbags Qos."""
    return Qos(
        history=_enum_by_name(QosHistory, profile.history.name, QosHistory.UNKNOWN),
        depth=int(profile.depth),
        reliability=_enum_by_name(QosReliability, profile.reliability.name,
                                  QosReliability.UNKNOWN),
        durability=_enum_by_name(QosDurability, profile.durability.name,
                                 QosDurability.UNKNOWN),
        deadline=_time_from_ns(profile.deadline.nanoseconds),
        lifespan=_time_from_ns(profile.lifespan.nanoseconds),
        liveliness=_enum_by_name(QosLiveliness, profile.liveliness.name, QosLiveliness.UNKNOWN),
        liveliness_lease_duration=_time_from_ns(profile.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def qos_is_transient_local(profiles: Sequence[Qos]) -> bool:
    """Return True when every offered profile is transient-local (and there is at least one)."""
    return bool(profiles) and all(
        p.durability == QosDurability.TRANSIENT_LOCAL for p in profiles)


def adapt_qos(profiles: Sequence[Qos], default_depth: int = 10) -> Qos:
    """
    Choose one profile compatible with all offered ``profiles``, as ``ros2 bag`` does.

    Reliable only if every publisher is reliable, transient-local only if every publisher is
    transient-local; keep-last with the largest offered depth (at least 1, ``default_depth``
    when nothing is known). Deadline, lifespan and liveliness are left at their defaults so
    that the result never conflicts with a publisher or subscriber.
    """
    reliable = bool(profiles) and all(
        p.reliability == QosReliability.RELIABLE for p in profiles)
    depths = [p.depth for p in profiles if p.depth > 0]
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=max(depths) if depths else default_depth,
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=(QosDurability.TRANSIENT_LOCAL if qos_is_transient_local(profiles)
                    else QosDurability.VOLATILE),
        deadline=QosTime(0, 0),
        lifespan=QosTime(0, 0),
        liveliness=QosLiveliness.SYSTEM_DEFAULT,
        liveliness_lease_duration=QosTime(0, 0),
        avoid_ros_namespace_conventions=False,
    )


def qos_to_rclpy(qos: Qos, depth: int | None = None) -> Any:
    """
    Convert a rosbags Qos into an rclpy QoSProfile (``depth`` overrides the depth).

    Unknown or ``best_available`` history/reliability/durability become the ROS defaults
    (keep-last, reliable, volatile); zero or infinite times become 'unspecified'.
    """
    from rclpy.duration import Duration
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    def duration(t: QosTime) -> Duration:
        ns = stamp_ns(t.sec, t.nsec)
        if ns <= 0 or ns >= _NS_INFINITE or t.sec >= 9223372036:
            return Duration(nanoseconds=0)
        return Duration(nanoseconds=ns)

    history = {QosHistory.KEEP_ALL: HistoryPolicy.KEEP_ALL}.get(
        qos.history, HistoryPolicy.KEEP_LAST)
    reliability = {QosReliability.BEST_EFFORT: ReliabilityPolicy.BEST_EFFORT}.get(
        qos.reliability, ReliabilityPolicy.RELIABLE)
    durability = {QosDurability.TRANSIENT_LOCAL: DurabilityPolicy.TRANSIENT_LOCAL}.get(
        qos.durability, DurabilityPolicy.VOLATILE)
    liveliness = {
        QosLiveliness.AUTOMATIC: LivelinessPolicy.AUTOMATIC,
        QosLiveliness.MANUAL_BY_TOPIC: LivelinessPolicy.MANUAL_BY_TOPIC,
    }.get(qos.liveliness, LivelinessPolicy.SYSTEM_DEFAULT)
    depth = depth if depth is not None else qos.depth
    return QoSProfile(
        history=history,
        depth=max(1, int(depth)),
        reliability=reliability,
        durability=durability,
        deadline=duration(qos.deadline),
        lifespan=duration(qos.lifespan),
        liveliness=liveliness,
        liveliness_lease_duration=duration(qos.liveliness_lease_duration),
        avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions,
    )


def message_class(msgtype: str) -> type:
    """
    Import the rclpy message class of ``msgtype`` (e.g. ``'nav_msgs/msg/Odometry'``).

    Raises
    ------
    UnknownMessageTypeError
        the type name is malformed or its python package is not installed.

    """
    parts = msgtype.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise UnknownMessageTypeError(
            f'malformed message type name {msgtype!r} (expected pkg/msg/Type)')
    import importlib
    try:
        module = importlib.import_module(f'{parts[0]}.{parts[1]}')
        return getattr(module, parts[2])
    except (ImportError, AttributeError):
        raise UnknownMessageTypeError(
            f'message type {msgtype} is not installed (no python module {parts[0]}.{parts[1]}'
            f' with {parts[2]})') from None


def _storage_plugin(storage: str) -> Any:
    """
    Return the rosbags StoragePlugin of ``storage`` (``'mcap'`` or ``'sqlite3'``).

    Raises
    ------
    UnknownStorageError
        another name.

    """
    from rosbags.rosbag2 import StoragePlugin

    plugins = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
    if storage not in plugins:
        raise UnknownStorageError(f'unknown bag storage {storage!r}: use mcap or sqlite3')
    return plugins[storage]


def _new_writer(path: Path, plugin: Any) -> Any:
    """
    Create the bag directory ``path`` and open a rosbags Writer (rosbag2 version 9) in it.

    Raises
    ------
    BagWriteError
        ``path`` exists, or the directory or its storage file cannot be created.

    """
    from rosbags.rosbag2 import Writer

    try:
        writer = Writer(path, version=9, storage_plugin=plugin)
    except WriterError as exc:
        raise BagWriteError(f'{path}: cannot create bag ({_one_line(exc)})') from None
    try:
        writer.open()
    except (WriterError, *WRITE_ERRORS) as exc:
        _discard(path, writer)
        raise BagWriteError(f'{path}: cannot create bag ({_one_line(exc)})') from None
    return writer


def _discard(path: Path, writer: Any) -> None:
    """
    Remove the partial bag ``path`` that ``writer`` created (it refuses existing paths).

    The writer is aborted first (no index, no ``metadata.yaml``), so that if the removal fails
    too (an I/O error, a file held open), what is left is a bag without ``metadata.yaml``: one
    that :func:`resolve_bag_path` refuses as not closed, never one that reads as complete.
    """
    with suppress(Exception):  # the writer is being thrown away: only the removal matters
        writer.abort()
    with suppress(OSError):
        shutil.rmtree(path)


def write_bag(path: str | os.PathLike[str],
              messages: Iterable[tuple[str, str, int, Any]],
              storage: str = 'mcap',
              qos: dict[str, Sequence[Qos]] | None = None) -> Path:
    """
    Write a new rosbag2 (version 9) bag, e.g. for tests or converted data.

    The bag is all or nothing: if anything fails before it is closed (a bad message, the
    disk, an exception from ``messages`` itself, Ctrl-C), the directory is removed and the
    error raised. A partial bag would read as a complete one with fewer messages, and
    ``messages`` can be written again; the recorder, whose messages cannot, keeps what it
    has instead (:class:`CheckpointWriter`).

    Parameters
    ----------
    path
        bag directory to create (must not exist).
    messages
        ``(topic, msgtype, timestamp_ns, message)`` where message is a rosbags
        message object of the Jazzy typestore or already serialized CDR ``bytes``.
    storage
        ``'mcap'`` or ``'sqlite3'``.
    qos
        offered QoS profiles per topic (default: none recorded).

    Raises
    ------
    UnknownStorageError
        ``storage`` is not mcap nor sqlite3 (nothing is created).
    UnknownMessageTypeError
        a message type is not in the Jazzy typestore.
    BagWriteError
        the path exists, or a message cannot be serialized or written.

    """
    path = Path(path)
    plugin = _storage_plugin(storage)
    store = jazzy_typestore()
    qos = qos or {}
    writer = _new_writer(path, plugin)
    conns: dict[tuple[str, str], Connection] = {}
    index = 0
    try:
        for index, (topic, msgtype, stamp, msg) in enumerate(messages):
            key = (topic, msgtype)
            if key not in conns:
                if msgtype not in store.types:
                    raise UnknownMessageTypeError(
                        f'{path}: unknown message type {msgtype} (topic {topic}): not in the '
                        'ROS 2 Jazzy typestore; nothing written')
                conns[key] = writer.add_connection(
                    topic, msgtype, typestore=store,
                    offered_qos_profiles=list(qos.get(topic, ())))
            data = msg if isinstance(msg, (bytes, bytearray, memoryview)) \
                else store.serialize_cdr(msg, msgtype)
            writer.write(conns[key], int(stamp), bytes(data))
        writer.close()
    except (WriterError, SerdeError, *WRITE_ERRORS) as exc:
        _discard(path, writer)
        raise BagWriteError(f'{path}: cannot write message {index} ({_one_line(exc)}); the '
                            'partial bag was removed') from None
    except BaseException:
        _discard(path, writer)
        raise
    return path


def _recover_connections_sqlite(db3: Path) -> Iterator[tuple[Connection, int, bytes]]:
    """Yield (connection, timestamp, data) of the committed rows of a raw .db3 file."""
    from rosbags.rosbag2 import Reader

    with Reader(db3) as reader:
        for conn, stamp, data in reader.messages():
            yield conn, stamp, bytes(data)


def _recover_mcap(mcap_file: Path) -> Iterator[tuple[str, str, str, str, int, bytes]]:
    """Yield (topic, msgtype, msgdef, qos_yaml, timestamp, data) of the complete records."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    with open(mcap_file, 'rb') as stream:
        try:
            for rec in StreamReader(stream, skip_magic=False).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message) and rec.channel_id in channels:
                    chan = channels[rec.channel_id]
                    schema = schemas.get(chan.schema_id)
                    if schema is None:
                        continue
                    yield (chan.topic, schema.name, schema.data.decode(),
                           chan.metadata.get('offered_qos_profiles', ''), rec.log_time, rec.data)
        except (McapError, EOFError, ValueError, struct_error):
            return  # the truncated tail (the part that was never flushed) ends the scan


def recover_bag(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> int:
    """
    Copy what survives of a bag whose recorder was killed (no metadata.yaml) into a new bag.

    MCAP: every complete record up to the truncated tail is read with the ``mcap`` library's
    stream reader (the file has no footer or summary, so seeking readers and rosbags refuse
    it). sqlite3: the committed rows are read (an open transaction is rolled back by SQLite).
    The original is left untouched; ``dst`` is written in the same storage format, and
    removed again if the copy fails (as :func:`write_bag`).

    Parameters
    ----------
    src
        the damaged bag directory (or its storage file).
    dst
        the bag directory to create.

    Returns
    -------
    The number of messages recovered.

    Raises
    ------
    BagError
        nothing to recover from (:class:`~smnac_ros.core.errors.NotABagError`), the
        storage file is unreadable where a complete record should be
        (:class:`~smnac_ros.core.errors.CorruptBagError`), or ``dst`` exists or cannot be
        written (:class:`~smnac_ros.core.errors.BagWriteError`).

    """
    from rosbags.rosbag2.metadata import parse_qos
    from rosbags.typesys import get_types_from_msg

    src = Path(src)
    bag = src.parent if src.is_file() else src
    files = sorted(bag.glob('*.mcap')) + sorted(bag.glob('*.db3')) if bag.is_dir() else []
    if not files:
        raise NotABagError(f'{src}: no .mcap or .db3 storage file to recover from')
    storage = files[0]
    dst = Path(dst)
    writer = _new_writer(dst, _storage_plugin(_SUFFIX[storage.suffix]))
    conns: dict[tuple[str, str], Connection] = {}
    count = 0

    def connection(topic: str, msgtype: str, msgdef: str, qos: list[Qos]) -> Connection:
        key = (topic, msgtype)
        if key not in conns:
            store = jazzy_typestore()
            if msgtype not in store.types:
                store = get_typestore(Stores.EMPTY)
                store.register(get_types_from_msg(msgdef, msgtype))
            conns[key] = writer.add_connection(topic, msgtype, typestore=store,
                                               offered_qos_profiles=qos)
        return conns[key]

    try:
        if storage.suffix == '.mcap':
            for topic, msgtype, msgdef, qos_yaml, stamp, data in _recover_mcap(storage):
                qos = parse_qos(qos_yaml) if qos_yaml else []
                writer.write(connection(topic, msgtype, msgdef, qos), stamp, data)
                count += 1
        else:
            for conn, stamp, data in _recover_connections_sqlite(storage):
                qos = list(getattr(conn.ext, 'offered_qos_profiles', []) or [])
                writer.write(connection(conn.topic, conn.msgtype, conn.msgdef.data, qos),
                             stamp, data)
                count += 1
        writer.close()
    except (ReaderError, apsw.Error, TypesysError) as exc:
        _discard(dst, writer)
        raise CorruptBagError(f'{storage}: cannot recover, unreadable after {count} '
                              f'message(s) ({_one_line(exc)}); {dst} was not kept') from None
    except (WriterError, *WRITE_ERRORS) as exc:
        _discard(dst, writer)
        raise BagWriteError(f'{dst}: cannot write the recovered bag ({_one_line(exc)}); it '
                            'was removed') from None
    except BaseException:
        _discard(dst, writer)
        raise
    return count


# --- a writer that survives a full disk -----------------------------------------------------


@dataclass(frozen=True)
class _Checkpoint:
    """How far the storage file is complete: its end (MCAP) and the messages it holds."""

    offset: int
    chunks: int
    counts: dict[int, int]
    min_ns: int
    max_ns: int

    @property
    def messages(self) -> int:
        """Return the number of messages complete on disk at this checkpoint."""
        return sum(self.counts.values())


@dataclass(frozen=True)
class Salvage:
    """What :meth:`CheckpointWriter.salvage` left on disk."""

    #: the storage file (``*.mcap`` or ``*.db3``)
    storage_file: Path
    #: messages in the bag as it was left
    kept: int
    #: True: index, footer and ``metadata.yaml`` written (an ordinary, readable bag); False:
    #: the storage file ends at the last checkpoint, no ``metadata.yaml`` (use recover_bag)
    closed: bool


class CheckpointWriter:
    """
    A rosbags :class:`~rosbags.rosbag2.Writer` that can close its bag when the disk fails.

    Every :meth:`flush` (MCAP: the pending chunk written and the file flushed; sqlite3: the
    transaction committed), and every chunk MCAP closes by itself, is a checkpoint: the storage
    file is complete up to there, holding that many messages. When a write, flush or close
    fails (disk full, a file-size limit, an I/O error: :data:`WRITE_ERRORS`), :meth:`salvage`
    cuts the storage back to the last checkpoint and closes the bag there (MCAP: summary,
    footer and ``metadata.yaml``), stepping back one checkpoint at a time, freeing a chunk
    each, when even the index does not fit. If nothing fits (or sqlite3 cannot commit its
    metadata), the storage file is left cut at the last checkpoint without ``metadata.yaml``:
    :func:`recover_bag` reads it. Messages after the last checkpoint are lost.

    It reaches into the rosbags 0.11 storage writers (``McapWriter.bio``, ``chunks``,
    ``chunk``, ``channel_stats``; ``Sqlite3Writer.conn``); :meth:`salvage` falls back to
    leaving the file at the checkpoint if that layout changes.
    """

    #: checkpoints kept for stepping back
    KEEP = 4

    def __init__(self, path: str | os.PathLike[str], storage: str = 'mcap') -> None:
        """
        Create the bag directory ``path`` and its storage file, and write its header.

        Raises
        ------
        UnknownStorageError
            ``storage`` is not mcap nor sqlite3.
        rosbags.rosbag2.WriterError
            ``path`` exists.
        OSError, sqlite3.Error
            the directory or the storage file cannot be created or written.

        """
        from rosbags.rosbag2 import Writer

        plugin = _storage_plugin(storage)
        self.storage = storage
        self.writer = Writer(path, version=9, storage_plugin=plugin)
        self.writer.open()
        self._storage = self.writer.storage
        self.storage_file = Path(self._storage.path)
        self._checkpoints: list[_Checkpoint] = []
        try:
            self.flush()  # the header on disk: the first checkpoint, an empty bag
        except BaseException:
            with suppress(Exception):
                self.writer.abort()
            raise

    @property
    def message_count(self) -> int:
        """Return how many messages have been handed to the writer."""
        return sum(self.writer.counts.values())

    @property
    def checkpoint_count(self) -> int:
        """Return how many messages were complete on disk at the last checkpoint."""
        return self._checkpoints[-1].messages if self._checkpoints else 0

    def add_connection(self, topic: str, msgtype: str, **kwargs: Any) -> Connection:
        """Add a connection (arguments of rosbags ``Writer.add_connection``)."""
        return self.writer.add_connection(topic, msgtype, **kwargs)

    def write(self, connection: Connection, timestamp: int, data: bytes) -> None:
        """Write one serialized message; a chunk MCAP closes meanwhile is a checkpoint."""
        chunks = getattr(self._storage, 'chunks', None)
        before = len(chunks) if chunks is not None else 0
        self.writer.write(connection, timestamp, data)
        if chunks is not None and len(chunks) > before:
            self._storage.bio.flush()
            self._checkpoint()

    def flush(self) -> None:
        """Put everything written so far on disk and note a checkpoint."""
        st = self._storage
        if self.storage == 'sqlite3':
            st.conn.commit()
        else:
            if st.chunk.bio.tell():
                st.close_chunk()
            st.bio.flush()
        self._checkpoint()

    def close(self) -> None:
        """Close the bag: index, footer, ``metadata.yaml`` (raises what the disk raises)."""
        self.writer.close()

    def _checkpoint(self) -> None:
        st, w = self._storage, self.writer
        offset = st.bio.tell() if self.storage == 'mcap' else 0
        chunks = len(st.chunks) if self.storage == 'mcap' else 0
        self._checkpoints.append(_Checkpoint(offset, chunks, dict(w.counts), w.min_timestamp,
                                             w.max_timestamp))
        del self._checkpoints[:-self.KEEP]

    def _restore(self, cp: _Checkpoint) -> None:
        """Set the writer's counts and time range back to ``cp`` (MCAP: its chunks too)."""
        st, w = self._storage, self.writer
        w.counts = {cid: cp.counts.get(cid, 0) for cid in w.counts}
        w.min_timestamp, w.max_timestamp = cp.min_ns, cp.max_ns
        w.storage = st
        if self.storage == 'mcap':
            del st.chunks[cp.chunks:]
            st.chunk = type(st.chunk)(2**63 - 1, 0, BytesIO(), defaultdict(list))
            st.channel_stats = {cid: cp.counts.get(cid, 0) for cid in st.channel_stats}
            st.message_start_time, st.message_end_time = cp.min_ns, cp.max_ns

    def _drop_metadata_tmp(self) -> None:
        with suppress(OSError):
            (self.writer.path / 'metadata.yaml.tmp').unlink()

    def salvage(self) -> Salvage:
        """
        After a failed write, flush or close: close the bag at the last checkpoint that fits.

        Never raises on the disk's account; returns what was left (see :class:`Salvage`).
        """
        if not self._checkpoints:
            return Salvage(self.storage_file, 0, False)
        last = self._checkpoints[-1]
        if self.storage == 'sqlite3':
            return self._salvage_sqlite3(last)
        st = self._storage
        with suppress(Exception):
            st.bio.close()  # its buffer may still go out: the file is cut back below
        for cp in reversed(self._checkpoints):
            try:
                os.truncate(self.storage_file, cp.offset)
                self._restore(cp)
                st.bio = self.storage_file.open('r+b')
                st.bio.seek(cp.offset)
                self.writer.close()
                return Salvage(self.storage_file, cp.messages, True)
            except (*WRITE_ERRORS, AttributeError, TypeError, ValueError):
                with suppress(Exception):
                    st.bio.close()
                self._drop_metadata_tmp()
        with suppress(OSError):
            os.truncate(self.storage_file, last.offset)
        with suppress(OSError):
            (self.writer.path / 'metadata.yaml').unlink()
        self.writer.storage = None
        return Salvage(self.storage_file, last.messages, False)

    def _salvage_sqlite3(self, last: _Checkpoint) -> Salvage:
        """sqlite3: roll back to the last commit and try to close there."""
        conn = self._storage.conn
        with suppress(sqlite3.Error):
            conn.rollback()
        try:
            self._restore(last)
            self.writer.close()
            return Salvage(self.storage_file, last.messages, True)
        except (*WRITE_ERRORS, AttributeError, TypeError, ValueError):
            with suppress(sqlite3.Error):
                conn.rollback()
            with suppress(sqlite3.Error):
                conn.close()
            self._drop_metadata_tmp()
            with suppress(OSError):
                (self.writer.path / 'metadata.yaml').unlink()
            self.writer.storage = None
            return Salvage(self.storage_file, last.messages, False)
