"""
Which topics the bag nodes take: the ``topics`` and ``exclude`` parameters, without ROS.

:func:`topic_list` reads a topic-list parameter value as ``bag_recorder`` and ``bag_player``
both take it; :func:`replay_topics` is the player's choice among a bag's topics;
:class:`RecordFilter` the recorder's choice among a graph's topics.
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping

from smnac_ros.core.errors import BagError, ConfigError

__all__ = ['topic_list', 'absolute', 'replay_topics', 'RecordFilter', 'CLOCK']

#: the topic of the sim clock, which a player publishing its own clock does not replay
CLOCK = '/clock'


def topic_list(value: Any, name: str) -> list[str]:
    """
    Return the topic names of a list parameter's ``value``, stripped, empty ones left out.

    ``None`` (a list given as ``[]``, which ROS leaves unset) is no topic; one string is a
    comma-separated list.

    Raises
    ------
    ConfigError
        ``value`` is neither a string nor a sequence of strings.

    """
    if value is None:
        return []
    if isinstance(value, str):
        return [v.strip() for v in value.split(',') if v.strip()]
    if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        return [v.strip() for v in value if v.strip()]
    raise ConfigError(f'parameter {name!r} must be a list of topic names such as '
                      f'"[odom, cmd_vel]", got {value!r}')


def absolute(topic: str) -> str:
    """Return ``topic`` with its leading '/' (a bag stores fully qualified names)."""
    return topic if topic.startswith('/') else '/' + topic


def replay_topics(wanted: Iterable[str], in_bag: Mapping[str, Any] | Iterable[str],
                  publish_clock: bool, bag: object) -> list[str]:
    """
    Return the topics a player replays: ``wanted`` (all of ``in_bag`` when empty), in order.

    A player that publishes its own clock does not replay the bag's ``/clock``.

    Raises
    ------
    BagError
        a wanted topic is not in the bag (the message names ``bag`` and its topics).

    """
    names = [absolute(t) for t in wanted]
    have = set(in_bag)
    missing = [t for t in names if t not in have]
    if missing:
        raise BagError(f'{bag}: topic(s) {", ".join(missing)} not in bag (it has: '
                       f'{", ".join(sorted(have)) or "no topics"})')
    selected = names or sorted(have)
    if publish_clock and CLOCK in selected:
        selected.remove(CLOCK)
    return selected


class RecordFilter:
    """The recorder's choice: the ``explicit`` topics, or every topic except ``exclude``."""

    def __init__(self, explicit: Iterable[str], exclude: Iterable[str]) -> None:
        """Take fully qualified names; an empty ``explicit`` means every topic."""
        self.explicit = list(explicit)
        self.exclude = set(exclude)

    @property
    def everything(self) -> bool:
        """Return True when recording every topic of the graph (no explicit list)."""
        return not self.explicit

    def wants(self, topic: str) -> bool:
        """Return True when ``topic`` (fully qualified) is to be recorded."""
        if self.explicit:
            return topic in self.explicit
        return topic not in self.exclude
