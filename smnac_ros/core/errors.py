"""Error hierarchy of smnac_ros: every error a user can cause is a :class:`SmnacError`."""

from __future__ import annotations

__all__ = [
    'SmnacError',
    'ConfigError',
    'TrajectoryFileError',
    'StateFileError',
    'BagError',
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


class SampleError(SmnacError, ValueError):
    """A measurement or reference sample was rejected (non-finite, or its time went back)."""


class IdentificationError(SmnacError, ValueError):
    """A run cannot determine theta: too few samples, or a channel the run did not excite."""
