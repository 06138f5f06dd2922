"""Error hierarchy of smnac_ros: every error a user can cause is a :class:`SmnacError`."""

from __future__ import annotations

__all__ = [
    'SmnacError',
    'ConfigError',
    'TrajectoryFileError',
    'StateFileError',
    'BagError',
    'BagNotFoundError',
    'NotABagError',
    'UnclosedBagError',
    'BagMetadataError',
    'UnknownStorageError',
    'CorruptBagError',
    'BagAccessError',
    'MessageDefinitionError',
    'MessageDecodeError',
    'UnknownMessageTypeError',
    'BagTopicError',
    'BagWriteError',
    'SampleError',
    'IdentificationError',
]


class SmnacError(Exception):
    """Base of every error smnac_ros raises on bad input; its message is one actionable line."""


class ConfigError(SmnacError, ValueError):
    """A parameter or option has an invalid value (the message names it and the valid range)."""


class TrajectoryFileError(SmnacError):
    """A trajectory CSV file is missing or malformed (the message names file and line)."""


class StateFileError(SmnacError):
    """A learned-state file is missing, malformed or does not fit the controller."""


class BagError(SmnacError):
    """A rosbag2 bag is missing, truncated, foreign, or lacks a topic that is needed."""


class BagNotFoundError(BagError):
    """No path was given, or nothing exists at the path given as a bag."""


class NotABagError(BagError):
    """The path exists but is not a rosbag2 bag directory (a plain file, no metadata.yaml)."""


class UnclosedBagError(BagError):
    """A bag directory holds storage files but no metadata.yaml: its writer never closed it."""


class BagMetadataError(BagError):
    """A bag's metadata.yaml does not parse, is not rosbag2's, or names what rosbags lacks."""


class UnknownStorageError(BagError):
    """A storage other than mcap and sqlite3, named in metadata.yaml or asked of a writer."""


class CorruptBagError(BagError):
    """A bag's storage file (``*.mcap``, ``*.db3``) is truncated or corrupt."""


class BagAccessError(BagError):
    """A file of a bag cannot be opened or read (permissions, an I/O error)."""


class MessageDefinitionError(BagError):
    """The message definitions a bag carries do not parse, or their type hash does not match."""


class MessageDecodeError(BagError):
    """A message in a bag does not deserialize as the type its topic declares."""


class UnknownMessageTypeError(BagError):
    """A message type is malformed, not in the typestore, or its python package is missing."""


class BagTopicError(BagError):
    """A topic that is needed is not in the bag, or has another type than expected."""


class BagWriteError(BagError):
    """A bag cannot be created or written; the partial bag has been removed."""


class SampleError(SmnacError, ValueError):
    """A measurement or reference sample was rejected (non-finite, or its time went back)."""


class IdentificationError(SmnacError, ValueError):
    """A run cannot determine theta: too few samples, or a channel the run did not excite."""
