"""
Tracking metrics of a run: the distance error of Fig. 7 and what summarises it.

The distance error is ``|h_ref(t) - h(t)|``, the instantaneous distance between the
reference and the robot's point h (Rossomando, Soria, Carelli 2013, Sect. 5, Fig. 7).
Integrals use the trapezoidal rule over the sample times.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ['distance_error', 'rms', 'iae', 'summarize', 'command_step_at_switch',
           'windowed_rms', 'LEARNING_WINDOW_S']

#: the learning figure's windows: RMS distance error over consecutive spans this long after Sw1
LEARNING_WINDOW_S = 10.0


def distance_error(h_ref: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Return ``|h_ref - h|`` row by row for arrays of shape ``(N, 2)``."""
    d = np.asarray(h_ref, dtype=float) - np.asarray(h, dtype=float)
    return np.hypot(d[:, 0], d[:, 1])


def _trapz(y: np.ndarray, t: np.ndarray) -> float:
    if len(t) < 2:
        return 0.0
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def rms(t: np.ndarray, err: np.ndarray) -> float:
    """Time-weighted RMS of ``err`` over ``t``; ``nan`` for fewer than two samples."""
    t = np.asarray(t, dtype=float)
    if len(t) < 2 or t[-1] <= t[0]:
        return float('nan')
    return float(np.sqrt(_trapz(np.asarray(err, dtype=float) ** 2, t) / (t[-1] - t[0])))


def iae(t: np.ndarray, err: np.ndarray) -> float:
    """Integral of the absolute error (m s)."""
    return _trapz(np.abs(np.asarray(err, dtype=float)), np.asarray(t, dtype=float))


def command_step_at_switch(t: np.ndarray, cmd: np.ndarray, switch_time: float | None,
                           window: float) -> float | None:
    """
    Return the largest command change between two samples from Sw1 on to ``window`` after.

    ``cmd`` is ``(N, 2)``; the change is the norm of ``(du1, du2)``. None without a switch
    inside the run (``switch_time`` None or 0). Sw1 must not kick the robot: compare this
    with the ordinary steps of the run.
    """
    if switch_time is None or switch_time <= 0.0 or len(t) < 2:
        return None
    t = np.asarray(t, dtype=float)
    steps = np.hypot(*np.diff(np.asarray(cmd, dtype=float), axis=0).T)
    near = (t[1:] >= switch_time - 1e-9) & (t[1:] <= switch_time + window + 1e-9)
    return float(np.max(steps[near])) if np.any(near) else None


def summarize(t: np.ndarray, err: np.ndarray, cmd: np.ndarray | None = None,
              switch_time: float | None = None) -> dict[str, Any]:
    """
    Return the metrics of a run as a JSON-ready dict.

    ``t`` (s) and ``err`` (m, the distance error) are the samples; ``cmd`` an ``(N, 2)``
    array of the commands sent (u1 in m/s, u2 in rad/s); ``switch_time`` the time Sw1 went on.
    Keys: ``rms_error_m``, ``steady_rms_error_m`` (final half), ``max_error_m``, ``iae_m_s``,
    ``rms_error_before_switch_m``, ``rms_error_after_switch_m``, ``control_effort``
    (time-mean of ``u1^2 + u2^2``), ``chattering`` (time-mean of ``|du1/dt| + |du2/dt|``),
    ``switch_time_s``, ``duration_s``, ``samples``.
    """
    t = np.asarray(t, dtype=float)
    err = np.asarray(err, dtype=float)
    out: dict[str, Any] = {
        'samples': int(len(t)),
        'duration_s': float(t[-1] - t[0]) if len(t) else 0.0,
        'rms_error_m': rms(t, err),
        'max_error_m': float(np.max(err)) if len(err) else float('nan'),
        'iae_m_s': iae(t, err),
        'switch_time_s': switch_time,
    }
    if len(t):
        half = t >= t[0] + 0.5 * (t[-1] - t[0])
        out['steady_rms_error_m'] = rms(t[half], err[half])
    else:
        out['steady_rms_error_m'] = float('nan')
    if switch_time is None:
        out['rms_error_before_switch_m'] = None
        out['rms_error_after_switch_m'] = out['rms_error_m']
    else:
        before, after = t < switch_time, t >= switch_time
        out['rms_error_before_switch_m'] = rms(t[before], err[before])
        out['rms_error_after_switch_m'] = rms(t[after], err[after])
    if cmd is not None and len(t) >= 2:
        cmd = np.asarray(cmd, dtype=float)
        duration = t[-1] - t[0]
        out['control_effort'] = _trapz(np.sum(cmd ** 2, axis=1), t) / duration
        # total variation of the command per second (needs no division by a time step)
        out['chattering'] = float(np.sum(np.abs(np.diff(cmd, axis=0))) / duration)
    else:
        out['control_effort'] = None
        out['chattering'] = None
    return {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
            for k, v in out.items()}


def windowed_rms(t: np.ndarray, err: np.ndarray, start: float,
                 window: float = LEARNING_WINDOW_S,
                 end: float | None = None) -> list[list[float]]:
    """
    Return ``[t_start, t_end, rms]`` of ``err`` over consecutive windows from ``start`` on.

    Windows are ``[start + k window, start + (k + 1) window]``, the last one cut at ``end``
    (default: the last sample); each RMS is :func:`rms` (time-weighted,
    trapezoidal) of the samples inside the window, both ends included, so that the windows
    split the integral of ``err^2`` after ``start`` exactly when samples fall on their
    boundaries. A window with fewer than two samples is left out.
    """
    if not (math.isfinite(window) and window > 0.0):
        raise ValueError(f'window must be a positive number of seconds, got {window}')
    t = np.asarray(t, dtype=float)
    err = np.asarray(err, dtype=float)
    if len(t) == 0:
        return []
    end = float(t[-1]) if end is None else float(end)
    out = []
    k = 0
    while True:
        lo = start + k * window
        if lo >= end - 1e-9:
            break
        hi = min(start + (k + 1) * window, end)
        inside = (t >= lo - 1e-9) & (t <= hi + 1e-9)
        value = rms(t[inside], err[inside])
        if inside.sum() >= 2 and math.isfinite(value):
            out.append([float(lo), float(hi), value])
        k += 1
    return out
