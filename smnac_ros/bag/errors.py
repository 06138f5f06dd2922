"""
What rosbags raises for a bad bag or a failing disk, and the BagError each one becomes.

The error classes are :mod:`smnac_ros.core.errors`' (every one a
:class:`~smnac_ros.core.errors.BagError` with one line naming the file); this module tells
them apart for a read, by the type of what rosbags raised and where it was raised (never by
the words of its message): :class:`~smnac_ros.core.errors.BagAccessError`,
:class:`~smnac_ros.core.errors.CorruptBagError`,
:class:`~smnac_ros.core.errors.BagMetadataError`,
:class:`~smnac_ros.core.errors.UnknownStorageError`,
:class:`~smnac_ros.core.errors.MessageDefinitionError` (:func:`read_error`). The readers
(:mod:`smnac_ros.bag.reader`) add :class:`~smnac_ros.core.errors.BagNotFoundError`,
:class:`~smnac_ros.core.errors.NotABagError`, :class:`~smnac_ros.core.errors.UnclosedBagError`,
:class:`~smnac_ros.core.errors.MessageDecodeError`,
:class:`~smnac_ros.core.errors.UnknownMessageTypeError` and
:class:`~smnac_ros.core.errors.BagTopicError`; the writers
(:mod:`smnac_ros.bag.writer`, :mod:`smnac_ros.bag.recovery`)
:class:`~smnac_ros.core.errors.BagWriteError`. Only rosbags' own calls are guarded, and only
for the errors a bad file makes them raise (:data:`READ_ERRORS`, :data:`WRITE_ERRORS`): an
AssertionError, KeyError, TypeError or IndexError (a bug, here or in rosbags) surfaces as
itself.

rosbags (0.11) reads a ``.db3`` file with :mod:`apsw` and lets apsw's errors out of a read
unwrapped, and names no class of its own for them: so this module, the only one of the package
that imports apsw, guards for apsw's (setup.py declares apsw: that rosbags requires it today
is rosbags' choice, not a promise). What ``storage_identifier`` a rejected metadata.yaml
declares is read with PyYAML, the package's YAML library (rosbags' own is ruamel.yaml).
"""

from __future__ import annotations

from contextlib import suppress
from pathlib import Path
import sqlite3
from struct import error as struct_error

import apsw
from rosbags.highlevel import AnyReaderError
from rosbags.rosbag2 import ReaderError
from rosbags.serde import SerdeError
from rosbags.typesys.base import TypesysError

from smnac_ros.bag.storage import storage_file, STORAGES
from smnac_ros.core.errors import (
    BagAccessError,
    BagError,
    BagMetadataError,
    CorruptBagError,
    MessageDefinitionError,
    UnknownStorageError,
)
import yaml

__all__ = ['READ_ERRORS', 'SQLITE_READ_ERRORS', 'WRITE_ERRORS', 'read_error', 'one_line']

#: what rosbags' sqlite3 storage plugin lets escape when it reads a bad ``.db3`` file: the
#: errors of apsw, which it reads with
SQLITE_READ_ERRORS = (apsw.Error,)
#: what rosbags' reader raises for a bad file: its own errors (AnyReaderError wraps the
#: rosbag2 reader's and the type system's), the sqlite3 storage plugin's apsw errors, and
#: OSError; its MCAP plugin lets a corrupt length field escape as OverflowError or
#: struct.error. A rosbags call is guarded for these only, and they are classified by the
#: module that raised them (:func:`read_error`).
READ_ERRORS = (AnyReaderError, ReaderError, TypesysError, SerdeError, *SQLITE_READ_ERRORS,
               OSError, OverflowError, struct_error)
#: what rosbags wraps in a ReaderError when a file cannot be opened or read at all
_ACCESS_ERRORS = (OSError, apsw.CantOpenError, apsw.IOError)
#: exceptions a storage file's write, flush or commit raises when the disk fails under it
#: (rosbags writes sqlite3 with the standard library's module, reads it with apsw)
WRITE_ERRORS = (OSError, sqlite3.Error)


def one_line(exc: BaseException) -> str:
    """Return the text of ``exc`` on one line (its type's name when it has none)."""
    return ' '.join(str(exc).split()) or type(exc).__name__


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


def _declared_storage(meta: Path) -> str | None:
    """Return the ``storage_identifier`` metadata.yaml declares (None if it cannot say)."""
    with suppress(OSError, ValueError, yaml.YAMLError, TypeError, KeyError, AttributeError):
        value = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information'][
            'storage_identifier']
        return value if isinstance(value, str) else None
    return None


def read_error(bag: Path, exc: BaseException, doing: str = '') -> BagError:
    """
    Return the BagError for ``exc``, one of :data:`READ_ERRORS` a rosbags call raised.

    The storage plugins' errors (and apsw's) mean the storage file is truncated or corrupt;
    the rosbag2 reader's and its metadata parser's mean metadata.yaml; the type system's and
    AnyReader's own mean the message definitions. An OSError, or an error rosbags raised for
    one (or for apsw's CantOpenError or IOError), is an access problem whatever the module.
    ``doing`` is added to the message (e.g. where in the bag the read stopped).
    """
    text = one_line(exc) + doing
    original, module = _raised_in(exc)
    # what the original was raised for ('raise ... from err', or inside 'except ...:')
    reason = original.__cause__ or original.__context__
    if isinstance(original, OSError) or isinstance(reason, _ACCESS_ERRORS):
        filename = getattr(original, 'filename', None) or getattr(reason, 'filename', None)
        return BagAccessError(f'{filename or storage_file(bag)}: cannot read bag file ({text})')
    if isinstance(original, SQLITE_READ_ERRORS) or module.startswith('rosbags.rosbag2.storage_'):
        return CorruptBagError(
            f'{storage_file(bag)}: truncated or corrupt bag storage file ({text})')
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
    return CorruptBagError(f'{storage_file(bag)}: cannot read bag ({text})')
