"""
The storage formats of a rosbag2 bag: their names, their files in a bag directory, their plugins.

A bag directory holds ``metadata.yaml`` and one or more storage files: ``*.mcap`` (storage
``mcap``) or ``*.db3`` (storage ``sqlite3``), the two formats rosbags reads and writes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from smnac_ros.core.errors import UnknownStorageError

__all__ = ['STORAGES', 'SUFFIXES', 'storage_files', 'storage_file', 'storage_plugin']

#: the storage formats rosbags reads and writes (0.11: DirectoryReader.STORAGE_PLUGINS), by
#: their metadata.yaml identifier
STORAGES = ('mcap', 'sqlite3')
#: the storage format of a storage file, by the file's suffix
SUFFIXES = {'.mcap': 'mcap', '.db3': 'sqlite3'}


def storage_files(bag: Path) -> list[Path]:
    """Return the storage files (``*.mcap``, ``*.db3``) directly in ``bag``, sorted."""
    if not bag.is_dir():
        return []
    return sorted(p for p in bag.iterdir() if p.suffix in SUFFIXES)


def storage_file(bag: Path) -> Path:
    """Return the one storage file of ``bag`` to name in a message (the bag if not one)."""
    files = storage_files(bag)
    return files[0] if len(files) == 1 else bag


def storage_plugin(storage: str) -> Any:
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
