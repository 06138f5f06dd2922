"""
Filtered derivative of the velocity reference, dx_ref/dt of Eq. 28.

x_ref is not measured with its derivative: it is differentiated over its sample times and
smoothed by a first-order low-pass filter of time constant ``tau`` (cut-off 1 / (2 pi tau)),
discretised as ``y += dt / (tau + dt) (raw - y)``.
"""

from __future__ import annotations

import numpy as np

__all__ = ['FilteredDerivative']


class FilteredDerivative:
    """First-order filtered difference quotient of a vector signal over its sample times."""

    def __init__(self, tau: float, max_gap: float, size: int = 2) -> None:
        """``tau``: filter time constant (s); a gap longer than ``max_gap`` restarts it."""
        self.tau = float(tau)
        self.max_gap = float(max_gap)
        self.value = np.zeros(size)
        self._prev: np.ndarray | None = None
        self._t_prev: float | None = None

    def reset(self) -> None:
        """Forget the history: the next sample gives a zero derivative."""
        self.value[:] = 0.0
        self._prev = None
        self._t_prev = None

    def update(self, t: float, x: np.ndarray) -> float:
        """Add sample ``x`` at time ``t``; return dt, 0 for a first sample or after a gap."""
        dt = 0.0 if self._t_prev is None else t - self._t_prev
        if self._prev is None or dt <= 0.0 or dt > self.max_gap:
            self.value[:] = 0.0
            dt = 0.0
        else:
            raw = (x - self._prev) / dt
            self.value += dt / (self.tau + dt) * (raw - self.value)
        self._prev = np.array(x, dtype=float)
        self._t_prev = float(t)
        return dt
