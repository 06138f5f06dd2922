"""
Sw1 of Fig. 2: kinematic-only control or the dynamic controller, switched without a kick.

With Sw1 off the robot gets the kinematic velocity references (``cmd = x_ref``); with Sw1 on
it gets the dynamic controller's command. Either way, the command blends linearly from what the
robot last received to the new source over ``blend_time`` seconds, so a switch never steps the
servos' set-point. The offline loop and the ``smnac_controller`` node both use this class, so
they switch identically.

The speed limits hold in every mode: each source (``x_ref`` with Sw1 off, the controller's
command with Sw1 on) is clipped to :attr:`Sw1.limits` channel by channel, and so is the start
of a blend (a blend of two values within the limits stays within them), so the command never
leaves ``|u| <= max_linear_speed``, ``|omega| <= max_angular_speed``, also right after the
limits were lowered.

A sample that the switch or the controller rejects raises
:class:`~smnac_ros.core.errors.SampleError` and changes nothing: neither the controller
(its update is transactional) nor the switch's own state (the last command, the blend).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

from smnac_ros.core.errors import ConfigError, SampleError
from smnac_ros.core.filters import all_finite
from smnac_ros.core.plausibility import positive_pair

__all__ = ['Sw1', 'Sw1Output']


class Sw1Output(NamedTuple):
    """The command sent to the robot, and the dynamic controller's output when it ran."""

    u1: float
    u2: float
    on: bool
    blending: bool
    inner: Any
    #: the source (x_ref with Sw1 off, the controller's command with Sw1 on) or the start of
    #: the blend lay beyond :attr:`Sw1.limits` and was clipped
    clipped: bool = False


def _clip(v: tuple[float, float], limits: tuple[float, float] | None
          ) -> tuple[tuple[float, float], bool]:
    """Return ``v`` clipped channel by channel to ``[-limits, limits]``, and whether it was."""
    if limits is None:
        return v, False
    a, b = v
    la, lb = limits
    ca, cb = min(max(a, -la), la), min(max(b, -lb), lb)
    return (ca, cb), (ca != a or cb != b)


class Sw1:
    """Select kinematic-only control or ``controller``; blend at every switch."""

    def __init__(self, controller: Any, blend_time: float = 1.0, on: bool = False,
                 limits: tuple[float, float] | None = None) -> None:
        """
        Wrap ``controller``: ``update(t, x, x_ref, applied)``, optional ``observe``, ``engage``.

        ``applied`` is what this switch sent over the last interval (the controller learns
        from the command the robot actually got, a blend included). While Sw1 is off, a
        controller without ``observe`` but with ``check(t, x, x_ref)`` checks the sample.
        ``engage(t, command)`` is called when Sw1 goes on; it must take effect with the
        controller's next accepted sample (the SMNAC's does). ``limits``: ``(max_linear_speed,
        max_angular_speed)`` every command is clipped to; None: the controller's own
        (:attr:`limits`).
        """
        if not (math.isfinite(blend_time) and blend_time >= 0.0):
            raise ConfigError(f'switch blend time must be a number >= 0, got {blend_time}')
        if limits is not None:
            limits = positive_pair(limits, 'Sw1 limits')
        self._limits = limits
        self.controller = controller
        self.blend_time = float(blend_time)
        self.on = bool(on)
        self.last = (0.0, 0.0)
        self._blend_from: tuple[float, float] | None = None
        self._blend_start = 0.0
        if self.on:
            self._engage(0.0)

    @property
    def limits(self) -> tuple[float, float] | None:
        """
        Return ``(max_linear_speed, max_angular_speed)`` every command is clipped to.

        The ones given to the constructor; else the controller's own, read at every step (so
        they follow a controller rebuilt with new limits): ``config.max_linear_speed`` and
        ``config.max_angular_speed`` (the SMNAC), or ``limit`` (the baselines); None (no
        clipping) for a controller that has neither.
        """
        if self._limits is not None:
            return self._limits
        ctrl = self.controller
        cfg = getattr(ctrl, 'config', None)
        if cfg is not None and hasattr(cfg, 'max_linear_speed'):
            return float(cfg.max_linear_speed), float(cfg.max_angular_speed)
        limit = getattr(ctrl, 'limit', None)
        if limit is not None:
            return float(limit[0]), float(limit[1])
        return None

    def _engage(self, t: float) -> None:
        if hasattr(self.controller, 'engage'):
            self.controller.engage(t, self.last)

    def set(self, on: bool, t: float) -> str:  # noqa: A003
        """Switch at time ``t``; return a sentence saying what happened."""
        on = bool(on)
        if on == self.on:
            return f'Sw1 already {"on" if on else "off"}'
        self.on = on
        if self.blend_time > 0.0:
            self._blend_from = self.last
            self._blend_start = float(t)
        if on:
            self._engage(t)
        what = 'SMNAC in the loop' if on else 'kinematic-only control'
        return f'Sw1 {"on" if on else "off"}: {what}, blending over {self.blend_time:g} s'

    def blending(self, t: float) -> bool:
        """Return True while a blend started by :meth:`set` runs at time ``t``."""
        if self._blend_from is None:
            return False
        r = (t - self._blend_start) / self.blend_time if self.blend_time > 0.0 else 1.0
        return 0.0 <= r < 1.0

    def base_alone(self, t: float) -> bool:
        """Return True when the command at ``t`` is the reference itself: off, no blend."""
        return not self.on and not self.blending(t)

    @staticmethod
    def _parse(t: Any, x: Any, x_ref: Any) -> tuple[float, tuple[float, ...], tuple[float, ...]]:
        """Return ``t, x, x_ref`` as floats, or raise the :class:`SampleError` saying why not."""
        try:
            t = float(t)
            x = tuple(map(float, x))
            x_ref = tuple(map(float, x_ref))
        except (TypeError, ValueError):
            raise SampleError(f'a sample needs a time and two pairs of numbers, got t={t!r}, '
                              f'x={x!r}, x_ref={x_ref!r}') from None
        if len(x) != 2 or len(x_ref) != 2:
            raise SampleError(f'x and x_ref need two numbers each, got {x}, {x_ref}')
        return t, x, x_ref

    def step(self, t: float, x: tuple[float, float],
             x_ref: tuple[float, float]) -> Sw1Output:
        """Return the command for time ``t`` (raises :class:`SampleError` on a bad sample)."""
        try:  # two pairs: unpacked and converted at once
            (a, b), (c, d) = x, x_ref
            t, a, b, c, d = float(t), float(a), float(b), float(c), float(d)
        except (TypeError, ValueError):  # what is wrong, said as the full check says it
            t, (a, b), (c, d) = self._parse(t, x, x_ref)
        if not all_finite(t, a, b, c, d):
            raise SampleError(f'non-finite sample rejected at t={t}')
        x, x_ref = (a, b), (c, d)
        # the controller first: if it rejects the sample, nothing here has changed
        inner = None
        if self.on:
            inner = self.controller.update(t, x, x_ref, applied=self.last)
            target = (inner.u1, inner.u2)
        else:
            if hasattr(self.controller, 'observe'):
                self.controller.observe(t, x_ref, x, applied=self.last)
            elif hasattr(self.controller, 'check'):
                self.controller.check(t, x, x_ref)
            target = x_ref
        limits = self.limits
        target, clipped = _clip(target, limits)
        blending = False
        blend_from = self._blend_from
        if blend_from is not None:
            r = (t - self._blend_start) / self.blend_time if self.blend_time > 0.0 else 1.0
            if not 0.0 <= r < 1.0:  # over (or a non-finite start): the blend ends
                blend_from = None
            else:
                blending = True
                # the start too: it may lie beyond limits lowered since
                b, start_clipped = _clip(blend_from, limits)
                clipped = clipped or start_clipped
                target = (b[0] + r * (target[0] - b[0]), b[1] + r * (target[1] - b[1]))
                target = _clip(target, limits)[0]  # within them already, to the last bit
        self._blend_from = blend_from
        self.last = target
        return Sw1Output(target[0], target[1], self.on, blending, inner, clipped)
