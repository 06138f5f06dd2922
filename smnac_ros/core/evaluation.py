"""
The evaluation of a run: the distance error of point h and the metrics that summarise it.

One function for every caller (the offline loop, the graph's run, the report of a bag), so
that a run's figures mean the same wherever they are printed. At each pose sample ``t_k``:

- ``h(t_k) = (x + a cos psi, y + a sin psi)`` (Eq. 1, :func:`~smnac_ros.core.model.point_h`);
- ``h_ref(t_k)``: the reference of point h at ``t_k``, given either as the values at the
  samples (the offline loop samples its trajectory there) or as a
  :class:`~smnac_ros.core.reference.Reference` (the points received, joined by
  :func:`~smnac_ros.core.reference.merge`), evaluated with its cubic Hermite interpolation,
  the one the kinematic controller uses. A sample outside the reference's points is left out:
  the error is measured only where a reference was published;
- ``e(t_k) = |h_ref(t_k) - h(t_k)|`` (Fig. 7);
- the command in force at ``t_k``: the last one sent at or before ``t_k`` (1 us slack for
  stamp rounding), zero before the first.

The metrics are :func:`~smnac_ros.core.metrics.summarize`'s, plus ``finite``, on request the
RMS error in consecutive windows after Sw1 (:func:`~smnac_ros.core.metrics.windowed_rms`) and
the largest command step from Sw1 on (:func:`~smnac_ros.core.metrics.command_step_at_switch`).

References
----------
Rossomando, Soria, Carelli (2013), Eq. 1, Sect. 5 and Fig. 7.

"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from smnac_ros.core.metrics import (
    command_step_at_switch, distance_error, summarize, windowed_rms,
)
from smnac_ros.core.model import point_h
from smnac_ros.core.reference import Reference

__all__ = ['Evaluation', 'evaluate', 'STAMP_SLACK_S']

#: slack of a time comparison (s): stamps are integer nanoseconds turned into float seconds
STAMP_SLACK_S = 1e-6


@dataclass
class Evaluation:
    """The error series of a run (one row per pose sample kept) and its metrics."""

    t: np.ndarray          # sample times kept (s)
    h: np.ndarray          # (N, 2) point h
    h_ref: np.ndarray      # (N, 2) reference of point h
    error: np.ndarray      # (N,) |h_ref - h|
    cmd: np.ndarray | None  # (N, 2) command in force at each sample, None without commands
    keep: np.ndarray       # which of the samples given were kept (bool, one per sample)
    metrics: dict[str, Any]


def _commands_at(t: np.ndarray, cmd: np.ndarray, cmd_t: np.ndarray | None,
                 keep: np.ndarray) -> np.ndarray:
    if cmd.ndim != 2 or cmd.shape[1] != 2:
        raise ValueError(f'commands must be of shape (M, 2), got {cmd.shape}')
    if cmd_t is None:
        if len(cmd) != len(keep):
            raise ValueError(f'{len(cmd)} commands without times for {len(keep)} samples '
                             '(give cmd_t, or one command per sample)')
        return cmd[keep]
    cmd_t = np.asarray(cmd_t, dtype=float).reshape(-1)
    if len(cmd_t) != len(cmd):
        raise ValueError(f'{len(cmd_t)} command times for {len(cmd)} commands')
    idx = np.searchsorted(cmd_t, t + STAMP_SLACK_S, side='right') - 1
    if len(cmd) == 0:
        return np.zeros((len(t), 2))
    return np.where(idx[:, None] >= 0, cmd[np.clip(idx, 0, None)], 0.0)


def evaluate(t: Any, pose: Any, reference: Reference | Any, a: float,
             cmd: Any | None = None, cmd_t: Any | None = None,
             switch_time: float | None = None, *, start: float | None = None,
             until: float | None = None, step_window: float | None = None,
             learning_window: float | None = None) -> Evaluation:
    """
    Return the distance error of point h and the metrics of a run.

    Parameters
    ----------
    t, pose
        the pose samples: times (s, increasing) and ``(x, y, psi)`` of the axle, ``(N, 3)``.
    reference
        a :class:`Reference` (evaluated at each ``t``; samples outside its points are left
        out), or ``(N, 2)`` values of ``h_ref`` at the samples themselves.
    a
        distance of point h ahead of the axle (m).
    cmd, cmd_t
        the commands sent, ``(M, 2)`` ``(u1, u2)``, and their times (s, increasing); without
        ``cmd_t``, one command per pose sample. None: no command metrics.
    switch_time
        when Sw1 went on (s), None for a run without the dynamic controller.
    start, until
        keep only the samples in ``[start, until]`` (1 us slack).
    step_window
        add ``command_step_at_switch`` over ``[switch_time, switch_time + step_window]``.
    learning_window
        add ``windowed_rms_after_switch_m`` (windows this long from Sw1 on, None without a
        switch) and ``learning_window_s``.

    Fewer than two samples kept is not an error: the metrics that need two are None, and the
    caller, who knows what the samples were, says what was missing.

    Raises
    ------
    ValueError
        arrays of inconsistent shapes.

    """
    t = np.asarray(t, dtype=float).reshape(-1)
    pose = np.asarray(pose, dtype=float)
    if pose.shape != (len(t), 3):
        raise ValueError(f'poses must be of shape ({len(t)}, 3) for {len(t)} times, '
                         f'got {pose.shape}')
    keep = np.ones(len(t), dtype=bool)
    if isinstance(reference, Reference):
        keep &= (t >= reference.start) & (t <= reference.end)
    else:
        reference = np.asarray(reference, dtype=float)
        if reference.shape != (len(t), 2):
            raise ValueError(f'reference values must be of shape ({len(t)}, 2), one per '
                             f'sample, got {reference.shape}')
    if start is not None:
        keep &= t >= start - STAMP_SLACK_S
    if until is not None:
        keep &= t <= until + STAMP_SLACK_S
    tk = t[keep]
    h = np.array([point_h(x, y, psi, a) for x, y, psi in pose[keep].tolist()],
                 dtype=float).reshape(-1, 2)
    if isinstance(reference, Reference):
        h_ref = np.array([reference.evaluate(ti)[:2] for ti in tk.tolist()],
                         dtype=float).reshape(-1, 2)
    else:
        h_ref = reference[keep]
    err = distance_error(h_ref, h)
    u = None
    if cmd is not None:
        u = _commands_at(tk, np.asarray(cmd, dtype=float), cmd_t, keep)
    metrics = summarize(tk, err, u, switch_time)
    if learning_window is not None:
        metrics['windowed_rms_after_switch_m'] = (
            None if switch_time is None else windowed_rms(tk, err, switch_time,
                                                          learning_window))
        metrics['learning_window_s'] = learning_window
    metrics['finite'] = bool(np.all(np.isfinite(err)))
    if step_window is not None:
        metrics['command_step_at_switch'] = (
            None if u is None else command_step_at_switch(tk, u, switch_time, step_window))
    return Evaluation(t=tk, h=h, h_ref=h_ref, error=err, cmd=u, keep=keep, metrics=metrics)
