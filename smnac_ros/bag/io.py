# noqa: A005 (the design names this module io; import it as smnac_ros.bag.io)
"""
Read and validate rosbag2 bags, and convert QoS profiles to and from bag metadata.

Pure helpers on top of :mod:`rosbags`: nothing here needs a running ROS graph, and
:mod:`rclpy` is imported only by the two QoS functions that produce or take an rclpy
:class:`~rclpy.qos.QoSProfile`.

Every problem a user can cause (missing directory, no ``metadata.yaml``, truncated or corrupt
storage file, a directory that is not a rosbag2 bag, a missing topic) is raised as
:class:`smnac_ros.core.errors.BagError` with a one-line message that names the file.
"""

from __future__ import annotations

from collections import defaultdict
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field, fields, is_dataclass
from io import BytesIO
import os
from pathlib import Path
import sqlite3
from struct import error as struct_error
from typing import Any, Iterable, Iterator, Sequence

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
from rosbags.rosbag2 import ReaderError
from rosbags.serde import SerdeError
from rosbags.typesys import get_typestore, Stores
from rosbags.typesys.store import Typestore

from smnac_ros.core.errors import BagError

__all__ = [
    'BagInfo',
    'TopicMeta',
    'RawMessage',
    'jazzy_typestore',
    'resolve_bag_path',
    'bag_info',
    'open_reader',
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
]

_NS_INFINITE = 2**63 - 1
_TYPESTORE: Typestore | None = None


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
        return max(0, self.end_ns - self.start_ns) / 1e9


@dataclass(frozen=True)
class RawMessage:
    """A serialized (CDR) message as stored in a bag."""

    topic: str
    msgtype: str
    timestamp_ns: int
    data: bytes


def resolve_bag_path(path: str | os.PathLike[str]) -> Path:
    """
    Check that ``path`` looks like a rosbag2 bag directory and return it as a Path.

    A path to the storage file inside a bag directory (``*.mcap``, ``*.db3``) is accepted and
    resolved to its directory.

    Raises
    ------
    BagError
        the path is missing, is not a directory, has no ``metadata.yaml`` or names
        storage files that are missing.

    """
    if str(path) == '':
        raise BagError('no bag given: pass the path of a rosbag2 bag directory')
    bag = Path(path).expanduser()
    if bag.is_file() and bag.suffix in {'.mcap', '.db3'} and (
            bag.parent / 'metadata.yaml').is_file():
        bag = bag.parent
    if not bag.exists():
        raise BagError(f'{bag}: no such bag directory')
    if not bag.is_dir():
        raise BagError(f'{bag}: not a rosbag2 bag (expected a directory holding metadata.yaml)')
    meta = bag / 'metadata.yaml'
    if not meta.is_file():
        storage = sorted(p.name for p in bag.iterdir() if p.suffix in {'.mcap', '.db3'})
        if storage:
            raise BagError(
                f'{meta}: missing, so {bag} was not closed properly (recorder killed?); '
                f'its storage file(s) {", ".join(storage)} may be partly readable with the '
                'mcap or sqlite3 tools')
        raise BagError(f'{bag}: not a rosbag2 bag (no metadata.yaml)')
    return bag


def _bag_error(bag: Path, exc: BaseException) -> BagError:
    """Turn a rosbags / sqlite3 / parsing exception into a one-line BagError naming the file."""
    text = ' '.join(str(exc).split()) or type(exc).__name__
    storage = sorted(p.name for p in bag.iterdir() if p.suffix in {'.mcap', '.db3'}) \
        if bag.is_dir() else []
    where = bag / storage[0] if len(storage) == 1 else bag
    if isinstance(exc, (sqlite3.DatabaseError, OSError)) or 'magic' in text.lower() \
            or 'truncat' in text.lower() or 'footer' in text.lower():
        return BagError(f'{where}: truncated or corrupt bag storage file ({text})')
    return BagError(f'{where}: cannot read bag ({text})')


@contextmanager
def open_reader(path: str | os.PathLike[str]) -> Iterator[AnyReader]:
    """
    Open a bag with rosbags' AnyReader (Jazzy typestore as fallback) as a context manager.

    Raises
    ------
    BagError
        the bag is missing, foreign, truncated or corrupt.

    """
    bag = resolve_bag_path(path)
    reader = AnyReader([bag], default_typestore=jazzy_typestore())
    try:
        reader.open()
    except (AnyReaderError, ReaderError, sqlite3.Error, OSError, KeyError, ValueError,
            TypeError, IndexError, AssertionError, FileNotFoundError) as exc:
        raise _bag_error(bag, exc) from None
    try:
        yield reader
    except (ReaderError, sqlite3.Error, OSError, AssertionError, IndexError,
            ValueError) as exc:
        raise _bag_error(bag, exc) from None
    finally:
        try:
            reader.close()
        except Exception:  # noqa: B902 - closing a broken reader must not mask the error
            pass


def _connection_qos(conn: Connection) -> tuple[Qos, ...]:
    """Return the offered QoS profiles recorded for a connection (empty when unknown)."""
    ext = conn.ext
    profiles = getattr(ext, 'offered_qos_profiles', None) or []
    return tuple(profiles)


def bag_info(path: str | os.PathLike[str]) -> BagInfo:
    """
    Return a summary of the bag at ``path`` (topics, types, counts, QoS, time span).

    Raises
    ------
    BagError
        the bag is missing, foreign, truncated or corrupt.

    """
    with open_reader(path) as reader:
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
        for name in reader.paths[0].iterdir():
            if name.suffix == '.mcap':
                storage = 'mcap'
            elif name.suffix == '.db3':
                storage = 'sqlite3'
        return BagInfo(
            path=Path(reader.paths[0]),
            storage=storage,
            start_ns=reader.start_time if reader.message_count else 0,
            end_ns=reader.end_time - 1 if reader.message_count else 0,  # rosbags: exclusive
            message_count=reader.message_count,
            topics=topics,
        )


def _normalize_topics(reader: AnyReader, topics: Iterable[str] | None) -> list[Connection]:
    """Select the connections of ``topics`` (names with or without leading '/')."""
    conns = list(reader.connections)
    if topics is None:
        return conns
    wanted = {t if t.startswith('/') else '/' + t for t in topics}
    present = {c.topic for c in conns}
    missing = sorted(wanted - present)
    if missing:
        raise BagError(
            f'{reader.paths[0]}: topic(s) {", ".join(missing)} not in bag '
            f'(it has: {", ".join(sorted(present)) or "no topics"})')
    return [c for c in conns if c.topic in wanted]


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
        the bag is unreadable, or a requested topic is not in it.

    """
    with open_reader(path) as reader:
        conns = _normalize_topics(reader, topics)
        if not conns:
            return
        for conn, stamp, data in reader.messages(connections=conns, start=start_ns):
            yield RawMessage(conn.topic, conn.msgtype, stamp, bytes(data))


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
        the bag is unreadable, a topic is missing, or a message does not decode.

    """
    with open_reader(path) as reader:
        conns = _normalize_topics(reader, topics)
        alias = {}
        for name in topics or [c.topic for c in conns]:
            alias[name if name.startswith('/') else '/' + name] = name
        out: dict[str, list[tuple[int, Any]]] = {alias[c.topic]: [] for c in conns}
        for conn, stamp, data in reader.messages(connections=conns):
            try:
                msg = reader.deserialize(data, conn.msgtype)
            except (SerdeError, KeyError, ValueError, IndexError, AssertionError) as exc:
                raise BagError(
                    f'{reader.paths[0]}: message on {conn.topic} at {stamp} ns does not decode '
                    f'as {conn.msgtype} ({exc})') from None
            out[alias[conn.topic]].append((stamp, to_plain(msg) if plain else msg))
        return out


def read_topic(path: str | os.PathLike[str], topic: str,
               msgtype: str | None = None) -> list[tuple[int, Any]]:
    """
    Read one topic as ``[(timestamp_ns, plain message dict), ...]``.

    Raises
    ------
    BagError
        the bag is unreadable, the topic is missing or has another type than
        ``msgtype`` (e.g. ``'nav_msgs/msg/Odometry'``) when that is given.

    """
    if msgtype is not None:
        info = bag_info(path)
        name = topic if topic.startswith('/') else '/' + topic
        meta = info.topics.get(name)
        if meta is not None and meta.msgtype != msgtype:
            raise BagError(
                f'{info.path}: topic {name} has type {meta.msgtype}, expected {msgtype}')
    return read_messages(path, [topic])[topic]


# --- QoS ------------------------------------------------------------------------------------

def _time_from_ns(nanoseconds: int) -> QosTime:
    """Split nanoseconds into a rosbags QosTime (sec, nsec)."""
    return QosTime(int(nanoseconds // 1_000_000_000), int(nanoseconds % 1_000_000_000))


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
        ns = t.sec * 1_000_000_000 + t.nsec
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
    BagError
        the type name is malformed or its python package is not installed.

    """
    parts = msgtype.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise BagError(f'malformed message type name {msgtype!r} (expected pkg/msg/Type)')
    import importlib
    try:
        module = importlib.import_module(f'{parts[0]}.{parts[1]}')
        return getattr(module, parts[2])
    except (ImportError, AttributeError):
        raise BagError(
            f'message type {msgtype} is not installed (no python module {parts[0]}.{parts[1]}'
            f' with {parts[2]})') from None


def write_bag(path: str | os.PathLike[str],
              messages: Iterable[tuple[str, str, int, Any]],
              storage: str = 'mcap',
              qos: dict[str, Sequence[Qos]] | None = None) -> Path:
    """
    Write a new rosbag2 (version 9) bag, e.g. for tests or converted data.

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
    BagError
        the path exists, or storage or a message type is unknown.

    """
    from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

    plugins = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
    if storage not in plugins:
        raise BagError(f'unknown bag storage {storage!r}: use mcap or sqlite3')
    store = jazzy_typestore()
    qos = qos or {}
    try:
        writer = Writer(path, version=9, storage_plugin=plugins[storage])
        writer.open()
    except WriterError as exc:
        raise BagError(f'{path}: cannot create bag ({exc})') from None
    conns: dict[tuple[str, str], Connection] = {}
    try:
        for topic, msgtype, stamp, msg in messages:
            key = (topic, msgtype)
            if key not in conns:
                if msgtype not in store.types:
                    raise BagError(f'{path}: unknown message type {msgtype}')
                conns[key] = writer.add_connection(
                    topic, msgtype, typestore=store,
                    offered_qos_profiles=list(qos.get(topic, ())))
            data = msg if isinstance(msg, (bytes, bytearray, memoryview)) \
                else store.serialize_cdr(msg, msgtype)
            writer.write(conns[key], int(stamp), bytes(data))
    finally:
        writer.close()
    return Path(path)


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
    The original is left untouched; ``dst`` is written in the same storage format.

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
        nothing to recover from, or ``dst`` exists.

    """
    from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
    from rosbags.rosbag2.metadata import parse_qos
    from rosbags.typesys import get_types_from_msg

    src = Path(src)
    bag = src.parent if src.is_file() else src
    files = sorted(bag.glob('*.mcap')) + sorted(bag.glob('*.db3')) if bag.is_dir() else []
    if not files:
        raise BagError(f'{src}: no .mcap or .db3 storage file to recover from')
    storage = files[0]
    try:
        writer = Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP
                        if storage.suffix == '.mcap' else StoragePlugin.SQLITE3)
        writer.open()
    except WriterError as exc:
        raise BagError(f'{dst}: cannot create bag ({exc})') from None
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
    except (ReaderError, sqlite3.Error, OSError) as exc:
        writer.close()
        raise BagError(f'{storage}: cannot recover ({exc})') from None
    writer.close()
    return count


# --- a writer that survives a full disk -----------------------------------------------------

#: exceptions a storage file's write, flush or commit raises when the disk fails under it
WRITE_ERRORS = (OSError, sqlite3.Error)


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
        rosbags.rosbag2.WriterError
            ``path`` exists.
        OSError, sqlite3.Error
            the directory or the storage file cannot be created or written.

        """
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugins = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
        if storage not in plugins:
            raise BagError(f'unknown bag storage {storage!r}: use mcap or sqlite3')
        self.storage = storage
        self.writer = Writer(path, version=9, storage_plugin=plugins[storage])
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
