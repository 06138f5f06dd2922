"""
Read rosbag2 bags: their summary, their serialized messages, their messages decoded.

Pure helpers on top of :mod:`rosbags`: nothing here needs a running ROS graph. A bag is
opened once per read: :func:`open_bag` gives a :class:`Bag` whose summary (:attr:`Bag.info`)
and messages come through the same rosbags reader; :func:`bag_info`, :func:`iter_raw`,
:func:`read_messages` and :func:`read_topic` each open and close one.

Every problem a bag can have is a :class:`~smnac_ros.core.errors.BagError` subclass with one
line naming the file: :func:`resolve_bag_path` refuses what is not a closed bag directory
(:class:`~smnac_ros.core.errors.BagNotFoundError`,
:class:`~smnac_ros.core.errors.NotABagError`,
:class:`~smnac_ros.core.errors.UnclosedBagError`), :func:`smnac_ros.bag.errors.read_error`
classifies what rosbags raised, and :class:`Bag` adds
:class:`~smnac_ros.core.errors.BagTopicError`,
:class:`~smnac_ros.core.errors.UnknownMessageTypeError` and
:class:`~smnac_ros.core.errors.MessageDecodeError`.
"""

from __future__ import annotations

from contextlib import contextmanager, suppress
from dataclasses import dataclass, field, fields, is_dataclass
import os
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import Connection, Qos
from rosbags.serde import SerdeError

from smnac_ros.bag.errors import one_line, read_error, READ_ERRORS
from smnac_ros.bag.storage import storage_files, SUFFIXES
from smnac_ros.bag.typestore import jazzy_typestore
from smnac_ros.core.errors import (
    BagNotFoundError,
    BagTopicError,
    MessageDecodeError,
    NotABagError,
    UnclosedBagError,
    UnknownMessageTypeError,
)
from smnac_ros.core.stamps import seconds

__all__ = [
    'Bag',
    'BagInfo',
    'TopicMeta',
    'RawMessage',
    'resolve_bag_path',
    'open_bag',
    'bag_info',
    'iter_raw',
    'read_messages',
    'read_topic',
    'to_plain',
]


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
    if bag.is_file() and bag.suffix in SUFFIXES and (bag.parent / 'metadata.yaml').is_file():
        bag = bag.parent
    if not bag.exists():
        raise BagNotFoundError(f'{bag}: no such bag directory')
    if not bag.is_dir():
        raise NotABagError(f'{bag}: not a rosbag2 bag (expected a directory holding '
                           'metadata.yaml)')
    meta = bag / 'metadata.yaml'
    if not meta.is_file():
        storage = [p.name for p in storage_files(bag)]
        if storage:
            raise UnclosedBagError(
                f'{meta}: missing, so {bag} was not closed properly (recorder killed?); '
                f'its storage file(s) {", ".join(storage)} may be partly readable with the '
                'mcap or sqlite3 tools, or copied with smnac_ros.bag.recovery.recover_bag')
        raise NotABagError(f'{bag}: not a rosbag2 bag (no metadata.yaml)')
    return bag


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
        for name in storage_files(self.path):
            storage = SUFFIXES[name.suffix]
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
                raise read_error(self.path, exc, f'; after {count} message(s)') from None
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
                f'{conn.msgtype} ({one_line(exc)})') from None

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
        raise read_error(bag, exc) from None
    try:
        opened = Bag(bag, reader)
    except READ_ERRORS as exc:
        with suppress(Exception):
            reader.close()
        raise read_error(bag, exc) from None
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
