"""
smnac_controller's held modes without ROS: what it does with a source's references.

``velocity_source`` ``twist`` and ``twist_stamped`` (:data:`~smnac_ros.core.held_reference.
VELOCITY_SOURCES`): a source that knows nothing of odometry stamps (Nav2's velocity smoother, a
teleop node, twist_mux). :class:`HeldSource` holds its newest reference in a
:class:`~smnac_ros.core.held_reference.HeldReference` and says, on each odometry sample, which
reference Sw1 steps:

- the source's own (``raw``) while Sw1 is off and no blend runs: the base alone gets exactly
  what the source sent (within the speed limits, which core.switch applies);
- the shaped one (the reference model's) otherwise: the SMNAC tracks a reference the base can
  follow, and a blend runs towards it.

The stamp of a ``twist_stamped`` reference is read for its order only (:meth:`HeldSource.
receive`): the source's clock may differ from the node's (another machine, a sim's clock, a
zero stamp), so its value is never compared with the node's clock; one older than the last
accepted is out of order and dropped; an equal one is taken (a source that stamps zero, or a
burst of one instant). The age of the held reference is judged by its arrival on the node's
clock (:class:`~smnac_ros.core.inputs.Watchdog`, the node's business); on a stale-reference
stop the node calls :meth:`HeldSource.clear`, which forgets the reference and the last stamp,
so an old command never comes back and a source whose clock started again is heard again.

Stamps are integer nanoseconds (:mod:`smnac_ros.core.stamps`).
"""

from __future__ import annotations

from smnac_ros.core.errors import ConfigError
from smnac_ros.core.held_reference import HeldReference, Shaping, VELOCITY_SOURCES

__all__ = ['HeldSource', 'held_source', 'Pair']

Pair = tuple[float, float]


def held_source(name: str, shaping: Shaping | None = None) -> HeldSource | None:
    """
    Return the :class:`HeldSource` of ``velocity_source`` ``name`` (None for ``kinematic``).

    Raises
    ------
    ConfigError
        ``name`` is not one of :data:`VELOCITY_SOURCES` (the message lists them).

    """
    if name not in VELOCITY_SOURCES:
        raise ConfigError(f'velocity_source must be one of {", ".join(VELOCITY_SOURCES)}, '
                          f'got {name!r}')
    if name == 'kinematic':
        return None
    return HeldSource(shaping, ordered=name == 'twist_stamped')


class HeldSource:
    """
    The held reference of a source and the order of its stamps (module doc).

    ``ordered``: the references carry stamps (``twist_stamped``) whose order is checked.
    """

    def __init__(self, shaping: Shaping | None = None, ordered: bool = False) -> None:
        """Hold nothing yet; shape with ``shaping``; check the stamps' order if ``ordered``."""
        self.held = HeldReference(shaping)
        self.ordered = bool(ordered)
        self._last_stamp_ns: int | None = None

    @property
    def shaping(self) -> Shaping:
        """Return the reference model's shaping."""
        return self.held.shaping

    @shaping.setter
    def shaping(self, shaping: Shaping) -> None:
        """Shape with ``shaping`` from the next sample on (the model's state is kept)."""
        self.held.shaping = shaping

    @property
    def last_stamp_ns(self) -> int | None:
        """Return the stamp of the last reference accepted (None: none, or cleared)."""
        return self._last_stamp_ns

    def receive(self, xref: Pair, stamp_ns: int | None = None) -> bool:
        """
        Hold ``xref``, a reference the node found plausible; False: out of order, dropped.

        With ``ordered``, a ``stamp_ns`` older than the last accepted one is out of order
        (the reference held is kept); ``stamp_ns`` is ignored otherwise.
        """
        if self.ordered and stamp_ns is not None:
            last = self._last_stamp_ns
            if last is not None and stamp_ns < last:
                return False
            self._last_stamp_ns = int(stamp_ns)
        self.held.receive(xref)
        return True

    def clear(self) -> None:
        """Forget the reference, the model and the last stamp (a stale-reference stop)."""
        self.held.clear()
        self._last_stamp_ns = None

    def restart(self) -> None:
        """Start the reference model again at the next sample (the odometry's time went back)."""
        self.held.restart()

    def step(self, t_ns: int, x: Pair, base_alone: bool) -> tuple[Pair, Pair] | None:
        """
        Advance to the odometry sample at ``t_ns`` measuring ``x``; None: nothing held.

        Returns ``(xref, raw)``: the reference Sw1 steps (``raw`` when ``base_alone``, Sw1
        off and no blend running; else the shaped one) and the source's own.
        """
        out = self.held.step(t_ns, x)
        if out is None:
            return None
        return (out.raw if base_alone else out.shaped), out.raw
