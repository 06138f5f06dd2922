"""
Keep what a recording can keep: a writer that closes its bag when the disk fails, and recovery.

:class:`CheckpointWriter` is the recorder's writer: when a write, flush or close fails it
closes the bag at the last flush that fits (:meth:`CheckpointWriter.salvage`, giving a
:class:`Salvage`), or leaves the storage file cut there without ``metadata.yaml``.
:func:`recover_bag` copies what survives of such a bag, or of one whose recorder was killed,
into a new, closed bag.
"""

from __future__ import annotations

from collections import defaultdict
from contextlib import suppress
from dataclasses import dataclass
from io import BytesIO
import os
from pathlib import Path
import sqlite3
from struct import error as struct_error
from typing import Any, Iterator

from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import ReaderError, WriterError
from rosbags.typesys import get_typestore, Stores
from rosbags.typesys.base import TypesysError

from smnac_ros.bag.errors import one_line, SQLITE_READ_ERRORS, WRITE_ERRORS
from smnac_ros.bag.storage import storage_plugin, SUFFIXES
from smnac_ros.bag.typestore import jazzy_typestore
from smnac_ros.bag.writer import closed_or_discarded, new_writer
from smnac_ros.core.errors import BagWriteError, CorruptBagError, NotABagError

__all__ = ['recover_bag', 'CheckpointWriter', 'Salvage']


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
    removed again if the copy fails (as :func:`~smnac_ros.bag.writer.write_bag`).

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
    writer = new_writer(dst, storage_plugin(SUFFIXES[storage.suffix]))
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
        with closed_or_discarded(dst, writer):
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
    except (ReaderError, *SQLITE_READ_ERRORS, TypesysError) as exc:
        raise CorruptBagError(f'{storage}: cannot recover, unreadable after {count} '
                              f'message(s) ({one_line(exc)}); {dst} was not kept') from None
    except (WriterError, *WRITE_ERRORS) as exc:
        raise BagWriteError(f'{dst}: cannot write the recovered bag ({one_line(exc)}); it '
                            'was removed') from None
    return count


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
    fails (disk full, a file-size limit, an I/O error:
    :data:`~smnac_ros.bag.errors.WRITE_ERRORS`), :meth:`salvage` cuts the storage back to the
    last checkpoint and closes the bag there (MCAP: summary, footer and ``metadata.yaml``),
    stepping back one checkpoint at a time, freeing a chunk each, when even the index does not
    fit. If nothing fits (or sqlite3 cannot commit its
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

        plugin = storage_plugin(storage)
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
