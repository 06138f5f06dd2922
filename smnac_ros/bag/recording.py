"""
What ``bag_recorder`` decides without ROS: its output and storage, its failure line, the drain.

- :func:`check_output` and :func:`check_storage`: the start-up parameters;
- :func:`cause`, :func:`why_not_created` and :func:`failure_line`: the one line a failed
  recording logs (the storage file, the cause as the system says it, what was kept);
- :class:`Drain`: after a stop, when the recorder has taken every queued message (nothing new
  for :data:`QUIET` seconds, bounded).
"""

from __future__ import annotations

from pathlib import Path

from smnac_ros.core.errors import ConfigError

__all__ = ['STORAGES', 'QUIET', 'check_output', 'check_storage', 'cause', 'why_not_created',
           'failure_line', 'Drain']

#: the storage plugins the recorder writes
STORAGES = ('mcap', 'sqlite3')
#: a drain ends when no message arrived for this long (wall s)
QUIET = 0.2


def check_output(output: object) -> str:
    """
    Return the bag directory to create, ``output`` (a non-empty string).

    Raises
    ------
    ConfigError
        no output given.

    """
    if not isinstance(output, str) or not output.strip():
        raise ConfigError('parameter output is required: the bag directory to create, '
                          'e.g. -p output:=run1')
    return output


def check_storage(storage: object) -> str:
    """Return ``storage`` if it is one of :data:`STORAGES`, else raise ConfigError."""
    if storage not in STORAGES:
        raise ConfigError(f'parameter storage must be mcap or sqlite3, got {storage!r}')
    return str(storage)


def cause(exc: BaseException) -> str:
    """Return what went wrong in a write error, as the system (or SQLite) says it."""
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    text = ' '.join(str(exc).split()) or type(exc).__name__
    name = getattr(exc, 'sqlite_errorname', None)
    return f'{text} ({name})' if name else text


def why_not_created(output: str, exc: BaseException) -> str:
    """Return why ``output`` could not be created, naming the directory it was to go in."""
    for parent in Path(output).expanduser().absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                return f'{parent} is not a directory'
            return f'{cause(exc)}: {parent}'
    return cause(exc)


def failure_line(storage_file: object, exc: BaseException, output: str, kept: int,
                 received: int, closed: bool) -> str:
    """
    Return the error line of a recording stopped by ``exc``.

    ``kept`` messages are in the bag (``closed``: at its last flush that fits; else
    recoverable from the storage file up to that flush), ``received - kept`` are lost.
    """
    lost = max(0, received - kept)
    where = f'cannot write {storage_file}: {cause(exc)}; recording stopped'
    if closed:
        return (f'{where}, the bag {output} is closed with the {kept} messages of the last '
                f'flush that fits ({lost} later ones lost)')
    return (f'{where}, no room to close the bag {output}: its {kept} messages up to the last '
            f'flush are recoverable with smnac_ros.bag.recovery.recover_bag ({lost} later '
            'ones lost)')


class Drain:
    """
    After a stop: take queued messages until none came for ``quiet`` s, at most ``timeout`` s.

    The caller spins, then asks :meth:`done` with the wall time and the messages written.
    """

    def __init__(self, now: float, written: int, timeout: float = 2.0,
                 quiet: float = QUIET) -> None:
        """Start draining at wall time ``now`` (s) with ``written`` messages so far."""
        self.deadline = now + timeout
        self.quiet = quiet
        self._count = written
        self._last_change = now

    def done(self, now: float, written: int) -> bool:
        """Return True when the drain is over: past the deadline, or quiet for ``quiet`` s."""
        if now >= self.deadline:
            return True
        if written != self._count:
            self._count, self._last_change = written, now
            return False
        return now - self._last_change > self.quiet
