"""
Write rosbag2 bags all or nothing: :func:`write_bag`, and the writer's creation and removal.

A bag :func:`write_bag` could not close is removed (:func:`discard`): a partial bag would read
as a complete one with fewer messages. The recorder, whose messages cannot be written again,
keeps what it has instead (:class:`smnac_ros.bag.recovery.CheckpointWriter`).
"""

from __future__ import annotations

from contextlib import contextmanager, suppress
import os
from pathlib import Path
import shutil
from typing import Any, Iterable, Iterator, Sequence

from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import WriterError
from rosbags.serde import SerdeError

from smnac_ros.bag.errors import one_line, WRITE_ERRORS
from smnac_ros.bag.storage import storage_plugin
from smnac_ros.bag.typestore import jazzy_typestore
from smnac_ros.core.errors import BagWriteError, UnknownMessageTypeError

__all__ = ['write_bag', 'new_writer', 'discard', 'closed_or_discarded']


def new_writer(path: Path, plugin: Any) -> Any:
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
        raise BagWriteError(f'{path}: cannot create bag ({one_line(exc)})') from None
    try:
        writer.open()
    except (WriterError, *WRITE_ERRORS) as exc:
        discard(path, writer)
        raise BagWriteError(f'{path}: cannot create bag ({one_line(exc)})') from None
    return writer


def discard(path: Path, writer: Any) -> None:
    """
    Remove the partial bag ``path`` that ``writer`` created (it refuses existing paths).

    The writer is aborted first (no index, no ``metadata.yaml``), so that if the removal fails
    too (an I/O error, a file held open), what is left is a bag without ``metadata.yaml``: one
    that :func:`~smnac_ros.bag.reader.resolve_bag_path` refuses as not closed, never one that
    reads as complete.
    """
    with suppress(Exception):  # the writer is being thrown away: only the removal matters
        writer.abort()
    with suppress(OSError):
        shutil.rmtree(path)


@contextmanager
def closed_or_discarded(path: Path, writer: Any) -> Iterator[Any]:
    """
    Close ``writer`` after the block; if the block or the close raises, :func:`discard` ``path``.

    The exception then goes on as it is (the caller turns the disk's into a BagWriteError).
    """
    try:
        yield writer
        writer.close()
    except BaseException:
        discard(path, writer)
        raise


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
    has instead (:class:`~smnac_ros.bag.recovery.CheckpointWriter`).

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
    plugin = storage_plugin(storage)
    store = jazzy_typestore()
    qos = qos or {}
    writer = new_writer(path, plugin)
    conns: dict[tuple[str, str], Connection] = {}
    index = 0
    try:
        with closed_or_discarded(path, writer):
            for index, (topic, msgtype, stamp, msg) in enumerate(messages):
                key = (topic, msgtype)
                if key not in conns:
                    if msgtype not in store.types:
                        raise UnknownMessageTypeError(
                            f'{path}: unknown message type {msgtype} (topic {topic}): not in '
                            'the ROS 2 Jazzy typestore; nothing written')
                    conns[key] = writer.add_connection(
                        topic, msgtype, typestore=store,
                        offered_qos_profiles=list(qos.get(topic, ())))
                data = msg if isinstance(msg, (bytes, bytearray, memoryview)) \
                    else store.serialize_cdr(msg, msgtype)
                writer.write(conns[key], int(stamp), bytes(data))
    except (WriterError, SerdeError, *WRITE_ERRORS) as exc:
        raise BagWriteError(f'{path}: cannot write message {index} ({one_line(exc)}); the '
                            'partial bag was removed') from None
    return path
