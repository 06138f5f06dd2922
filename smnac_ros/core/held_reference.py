r"""
A velocity reference from a source that knows nothing of odometry stamps, held and shaped.

smnac_controller's ``velocity_source`` ``twist`` and ``twist_stamped`` (Nav2's velocity
smoother, a teleop node, twist_mux): the source publishes x_ref = (u_ref, omega_ref) at its own
rate, in steps, on its own clock. The SMNAC runs on each odometry sample instead, with

- the newest reference held (a zero-order hold; its age is the :class:`~smnac_ros.core.
  inputs.Watchdog`'s business: a stale one stops the robot), and
- a *shaped* copy of it as the reference the SMNAC tracks: a first-order reference model

  .. math:: \dot x_m = (x_h - x_m) / \tau_m, \qquad |\dot x_m| \le (A, \alpha)

  discretised exactly over each odometry interval ``dt`` (``x_m += (1 - exp(-dt / tau_m))
  (x_h - x_m)``), its change then clipped to the acceleration limits ``(A dt, alpha dt)``.
  A teleop key press (a step of x_h) becomes a ramp the base can follow; the SMNAC's
  d x_ref / dt filter sees a slope bounded by ``|step| / tau_m`` and by the limits instead of
  a step's impulse; a source slower or faster than the odometry (a 20 Hz staircase under 10 Hz
  odometry) is smoothed the same way. ``tau_m = 0`` passes x_h unfiltered (then only the
  limits shape it).

The reference model starts (and starts again after a stop, a restart of the time base or a
gap) at the measured velocity ``x``, so the first reference the SMNAC sees is where the robot
is, not a jump. Sw1 off sends :attr:`Held.raw`, the source's reference itself (within the
speed limits: core.switch clips it): what the base gets without the package.

Stamps are integer nanoseconds (:mod:`smnac_ros.core.stamps`).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import NamedTuple

from smnac_ros.core.errors import ConfigError
from smnac_ros.core.stamps import NS

__all__ = ['Held', 'HeldReference', 'Shaping', 'VELOCITY_SOURCES']

Pair = tuple[float, float]

#: values of smnac_controller's ``velocity_source``: ``kinematic`` pairs each TwistStamped with
#: the odometry of its stamp (core.inputs.ReferenceMatcher); the others are held
#: (:class:`HeldReference`)
VELOCITY_SOURCES = ('kinematic', 'twist', 'twist_stamped')


@dataclass(frozen=True)
class Shaping:
    """
    The reference model of a held reference.

    ``time_constant``: tau_m (s; 0: no filter). ``accel_limits``: (A m/s^2, alpha rad/s^2)
    bounding d x_m / dt, 0 on a channel: no bound there. ``max_gap``: a longer odometry
    interval (s) starts the model again at the measured velocity.
    """

    time_constant: float = 0.1
    accel_limits: Pair = (0.0, 0.0)
    max_gap: float = 0.5

    def __post_init__(self) -> None:
        """Refuse a negative or non-finite time constant, limit or gap (ConfigError)."""
        values = {'time_constant': self.time_constant, 'max_gap': self.max_gap,
                  'accel_limits[0]': self.accel_limits[0],
                  'accel_limits[1]': self.accel_limits[1]}
        for name, value in values.items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f'the held reference needs {name} >= 0 (finite), got {value}')
        if self.max_gap <= 0.0:
            raise ConfigError(f'the held reference needs max_gap > 0, got {self.max_gap}')


class Held(NamedTuple):
    """The held reference at one odometry sample: the source's ``raw`` and its ``shaped``."""

    raw: Pair
    shaped: Pair


class HeldReference:
    """
    The newest velocity reference of a source, held, and its reference model (module doc).

    :meth:`receive` takes each reference the node accepted; :meth:`step` advances the model to
    an odometry sample and returns the :class:`Held` pair, None while no reference is held
    (never received, or :meth:`clear` ed after a stop).
    """

    def __init__(self, shaping: Shaping | None = None) -> None:
        """Hold nothing yet; shape with ``shaping`` (default :class:`Shaping`)."""
        self.shaping = shaping or Shaping()
        self._raw: Pair | None = None
        self._model: Pair | None = None
        self._t_ns: int | None = None

    @property
    def raw(self) -> Pair | None:
        """Return the newest reference received (None: none held)."""
        return self._raw

    def receive(self, xref: Pair) -> None:
        """Hold ``xref`` (u_ref, omega_ref), the newest reference of the source."""
        self._raw = (float(xref[0]), float(xref[1]))

    def clear(self) -> None:
        """Forget the held reference and the model (a stop: the source must speak again)."""
        self._raw = None
        self.restart()

    def restart(self) -> None:
        """Start the model again at the next sample's measured velocity (a new time base)."""
        self._model = None
        self._t_ns = None

    def step(self, t_ns: int, x: Pair) -> Held | None:
        """
        Advance the reference model to the odometry sample at ``t_ns`` measuring ``x``.

        The first sample (and one after :meth:`restart`, a gap longer than ``max_gap`` or a
        stamp that went back) starts the model at ``x``. Returns None while no reference is
        held.
        """
        if self._raw is None:
            return None
        t_prev, self._t_ns = self._t_ns, int(t_ns)
        dt = None if t_prev is None else (t_ns - t_prev) / NS
        if self._model is None or dt is None or not 0.0 <= dt <= self.shaping.max_gap:
            self._model = (float(x[0]), float(x[1]))
            dt = 0.0
        self._model = self._advance(self._model, self._raw, dt)
        return Held(self._raw, self._model)

    def _advance(self, xm: Pair, xh: Pair, dt: float) -> Pair:
        """Return x_m after ``dt`` seconds towards ``xh`` (exact first order, rate-clipped)."""
        tau = self.shaping.time_constant
        alpha = 1.0 if tau == 0.0 else -math.expm1(-dt / tau)
        out = []
        for m, h, limit in zip(xm, xh, self.shaping.accel_limits):
            change = alpha * (h - m)
            if limit > 0.0:
                change = max(-limit * dt, min(limit * dt, change))
            out.append(m + change)
        return (out[0], out[1])
