"""
Figures like the paper's Figs. 5-7, drawn with matplotlib (Agg, no display needed).

Plotting only: every number comes from :mod:`smnac_ros.report.data`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from smnac_ros.report.data import Learning, learning, RunData

__all__ = ['write_figures', 'write_velocity_figure']


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _mark_switch(ax: Any, ts: float | None, label: bool = True) -> None:
    if ts is not None:
        ax.axvline(ts, color='tab:red', linestyle='--', linewidth=1.0,
                   label='Sw1 on' if label else None)


def _mark_changes(ax: Any, changes: list[float], lo: float, hi: float,
                  label: bool = True) -> None:
    """Mark the times the simulated robot's true theta changed (the payload pick-up)."""
    shown = [c for c in changes if lo - 1e-6 <= c <= hi + 1e-6]
    for i, c in enumerate(shown):
        ax.axvline(c, color='tab:purple', linestyle=':', linewidth=1.5,
                   label='payload picked up (true theta changes)' if label and i == 0
                   else None)


#: panels of the SMNAC state figure: (y label, fields of smnac_controller/state)
STATE_PANELS = (
    ('velocity error e\n(m/s, rad/s)', ('e1', 'e2')),
    ('sliding surface S', ('S1', 'S2')),
    ('input gains g^', ('g_hat1', 'g_hat2')),
    ('network weights |W|', ('weight_norm',)),
)


def _span(t: np.ndarray | None, lo: float, hi: float) -> np.ndarray:
    """Return the mask of ``t`` inside ``[lo, hi]`` (1 us slack)."""
    return np.zeros(0, dtype=bool) if t is None else (t >= lo - 1e-6) & (t <= hi + 1e-6)


def write_figures(run: RunData, summary: dict[str, Any], series: dict[str, np.ndarray],
                  out: Path) -> list[Path]:
    """
    Write the report's figures into ``out``; return their paths.

    fig5_velocities.png, fig6_path.png, fig7_error.png, and when the bag has the SMNAC state,
    smnac_state.png and learning.png.
    """
    plt = _pyplot()
    out.mkdir(parents=True, exist_ok=True)
    ts = summary.get('switch_time_s')
    written = []
    # every figure shows the span the numbers are computed over
    lo, hi = float(series['t'][0]), float(series['t'][-1])

    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    tw = _span(run.t, lo, hi)
    vr = _span(run.vref_t, lo, hi)
    cm = _span(run.cmd_t, lo, hi)
    for i, (ax, name, unit) in enumerate(zip(axes, ('linear', 'angular'), ('m/s', 'rad/s'))):
        ax.plot(run.t[tw], run.twist[tw, i], label='robot (odom)', linewidth=1.2)
        if run.vref is not None:
            ax.plot(run.vref_t[vr], run.vref[vr, i], label='kinematic reference x_ref',
                    linewidth=1.0, alpha=0.8)
        ax.step(run.cmd_t[cm], run.cmd[cm, i], where='post', label='command (cmd_vel)',
                linewidth=1.0, alpha=0.8)
        _mark_switch(ax, ts)
        ax.set_ylabel(f'{name} velocity ({unit})')
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc='lower center', ncol=4, fontsize=8)  # below the curves
    axes[1].set_xlabel('time (s)')
    axes[0].set_title('Fig. 5: velocities and control actions, kinematic-only then SMNAC')
    fig.tight_layout()
    written.append(out / 'fig5_velocities.png')
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 5))
    # on top: after the switch the robot's path covers the reference to a fraction of a mm
    ax.plot(series['h_ref'][:, 0], series['h_ref'][:, 1], 'k--', linewidth=1.0,
            label='reference h_d', zorder=3)
    h = series['h']
    t = series['t']
    if ts is not None:
        before = t < ts
        ax.plot(h[before, 0], h[before, 1], color='tab:orange', linewidth=1.2,
                label='robot h, kinematic only')
        ax.plot(h[~before, 0], h[~before, 1], color='tab:blue', linewidth=1.2,
                label='robot h, SMNAC')
    else:
        ax.plot(h[:, 0], h[:, 1], color='tab:blue', linewidth=1.2, label='robot h')
    ax.plot(h[0, 0], h[0, 1], 'go', label='start')
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title('Fig. 6: reference trajectory and trajectory of the robot')
    fig.tight_layout()
    written.append(out / 'fig6_path.png')
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 4))
    err_mm = 1000.0 * series['error']
    floor = 1e-3  # mm: below a micrometre the log axis shows the floor
    ax.plot(t, np.maximum(err_mm, floor), linewidth=1.2, label='|h_ref - h|')
    _mark_switch(ax, ts)
    before, after = summary.get('rms_error_before_switch_m'), summary.get(
        'rms_error_after_switch_m')
    text = [f'RMS after switch {1000.0 * after:.2f} mm' if after is not None else '']
    if before is not None:
        text.insert(0, f'RMS before switch {1000.0 * before:.2f} mm')
    ax.text(0.99, 0.95, '\n'.join(x for x in text if x), transform=ax.transAxes,
            ha='right', va='top', fontsize=9,
            bbox={'boxstyle': 'round', 'facecolor': 'white', 'alpha': 0.8})
    ax.set_yscale('log')
    positive = err_mm[err_mm > floor]
    ax.set_ylim(bottom=max(floor, 0.5 * float(np.min(positive))) if positive.size else floor)
    ax.set_xlabel('time (s)')
    ax.set_ylabel('distance error (mm)')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='lower left', fontsize=8)
    ax.set_title('Fig. 7: norm of the position error')
    fig.tight_layout()
    written.append(out / 'fig7_error.png')
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)

    if run.state and run.state_t is not None:
        st = _span(run.state_t, lo, hi)
        groups = [(title, [k for k in keys if k in run.state]) for title, keys in STATE_PANELS]
        groups = [(title, keys) for title, keys in groups if keys]
        if groups and st.any():
            fig, axes = plt.subplots(len(groups), 1, figsize=(9, 2.2 * len(groups) + 0.6),
                                     sharex=True, squeeze=False)
            for ax, (title, keys) in zip(axes[:, 0], groups):
                for k in keys:  # S and f^ are NaN while Sw1 is off: the line starts at Sw1
                    ax.plot(run.state_t[st], run.state[k][st], label=k, linewidth=1.0)
                _mark_switch(ax, ts)
                ax.set_ylabel(title, fontsize=9)
                ax.grid(True, alpha=0.3)
                ax.legend(fontsize=8, loc='upper right')
            axes[-1, 0].set_xlabel('time (s)')
            axes[0, 0].set_title('SMNAC internal state (smnac_controller/state)')
            fig.tight_layout()
            written.append(out / 'smnac_state.png')
            fig.savefig(written[-1], dpi=110)
            plt.close(fig)
    data = learning(run, summary, lo, hi)
    if data is not None:
        written.append(_learning_figure(plt, data, ts, lo, hi, out / 'learning.png'))
    return written


def _learning_figure(plt: Any, d: Learning, ts: float | None, lo: float, hi: float,
                     path: Path) -> Path:
    """
    Write learning.png: the error in windows after Sw1, g^ and f^ against the true values.

    Panels: (a) RMS distance error over consecutive windows after Sw1; (b) g^1, g^2 and the
    true g = (1/theta1, 1/theta2); (c), (d) f^1 and f^2 at the visited x = (u, omega) and
    the true f(x) of Eq. 9 at the same x; (e) the error of the acceleration the SMNAC models
    for its command, (f^ + g^ u) - (f + g u). The true values need pioneer_sim/true_theta.
    """
    truth = d.g_true is not None
    n = 5 if d.model_error is not None else 4
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.5 * n + 0.5), sharex=True)
    ax = axes[0]
    if d.windows:
        w = np.asarray(d.windows, dtype=float)
        v_mm = 1000.0 * w[:, 2]
        # a log axis when the windows span more than a decade (the switch transient)
        log = bool(np.min(v_mm) > 0.0 and np.max(v_mm) > 10.0 * np.min(v_mm))
        ax.bar(w[:, 0], v_mm, width=w[:, 1] - w[:, 0], align='edge', log=log,
               color='tab:blue', alpha=0.7, edgecolor='k', linewidth=0.5,
               label=f'RMS |h_ref - h| over {w[0, 1] - w[0, 0]:g} s windows after Sw1')
        for (a, b, _), v in zip(w, v_mm):
            ax.text(0.5 * (a + b), v, f'{v:.3g}', ha='center', va='bottom', fontsize=7)
        if log:
            ax.set_ylim(0.5 * float(np.min(v_mm)), 2.0 * float(np.max(v_mm)))
        else:
            ax.set_ylim(0.0, 1.2 * float(np.max(v_mm)))
    else:
        ax.text(0.5, 0.5, 'no Sw1 switch in the run: no windows after it',
                transform=ax.transAxes, ha='center', va='center')
    ax.set_ylabel('distance error\nRMS (mm)', fontsize=9)
    titles = ('input gain g', 'f(x), linear channel (m/s^2)',
              'f(x), angular channel (rad/s^2)')
    pairs = ((d.g_hat, d.g_true, 'g_hat', 'g = 1/theta'),
             (d.f_hat, d.f_true, 'f_hat', 'f(x) true'))
    colors = ('tab:blue', 'tab:orange')
    ax = axes[1]
    est, true, name, true_name = pairs[0]
    for i in range(2):
        if est is not None:
            ax.plot(d.t, est[:, i], color=colors[i], linewidth=1.2, label=f'{name}{i + 1}')
        if true is not None:
            ax.plot(d.t, true[:, i], color=colors[i], linestyle='--', linewidth=1.2,
                    label=f'true g{i + 1} = 1/theta{i + 1}')
    ax.set_ylabel(titles[0], fontsize=9)
    est, true = d.f_hat, d.f_true
    for i, ax in enumerate(axes[2:4]):
        if est is not None:  # NaN while Sw1 is off: the line starts at Sw1
            ax.plot(d.t, est[:, i], color=colors[i], linewidth=1.0,
                    label=f'f_hat{i + 1} at the visited (u, omega)')
        if true is not None:
            ax.plot(d.t, true[:, i], color='k', linestyle='--', linewidth=0.9, alpha=0.8,
                    label=f'true f{i + 1} (Eq. 9) at the same (u, omega)')
        ax.set_ylabel(titles[i + 1], fontsize=9)
    if d.model_error is not None:
        ax = axes[4]
        for i, unit in enumerate(('m/s^2', 'rad/s^2')):
            ax.plot(d.t, d.model_error[:, i], color=colors[i], linewidth=1.0,
                    label=f'channel {i + 1} ({unit})')
        ax.axhline(0.0, color='k', linewidth=0.6)
        ax.set_ylabel('modelled accel. error\n(f^ + g^ u) - (f + g u)', fontsize=9)
    for i, ax in enumerate(axes):  # the markers in the first legend only
        _mark_switch(ax, ts, label=i == 0)
        _mark_changes(ax, d.changes, lo, hi, label=i == 0)
        ax.grid(True, alpha=0.3)
        handles, _ = ax.get_legend_handles_labels()
        if handles:
            ax.legend(fontsize=7, loc='best')
    axes[0].set_xlim(lo, hi)
    axes[-1].set_xlabel('time (s)')
    axes[0].set_title('Learning: error after Sw1, and what the SMNAC estimates '
                      + ("against the simulated robot's true values" if truth else
                         '(no pioneer_sim/true_theta in the bag: estimates only)'),
                      fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_velocity_figure(odom: np.ndarray, sent: np.ndarray, cmds: np.ndarray,
                          windows: dict[str, tuple[float, float]], path: Path,
                          switch_time: float | None = None) -> Path:
    """
    Write the velocity tracking figure of ``smnac demo --source teleop`` to ``path``.

    ``odom``, ``sent``, ``cmds``: rows ``(t, u, omega)`` of the measured velocities, the
    source's references and the commands; ``windows``: ``{title: (start, end)}``, one column
    each (the base alone, with the SMNAC), u above omega.
    """
    plt = _pyplot()
    path.parent.mkdir(parents=True, exist_ok=True)
    cols = list(windows.items())
    fig, axes = plt.subplots(2, len(cols), figsize=(6 * len(cols), 6), squeeze=False,
                             sharey='row')
    for j, (title, (lo, hi)) in enumerate(cols):
        for i, (name, unit) in enumerate((('u', 'm/s'), ('omega', 'rad/s'))):
            ax = axes[i][j]
            so, ss, sc = (_span(a[:, 0], lo, hi) for a in (odom, sent, cmds))
            ax.step(sent[ss, 0], sent[ss, 1 + i], where='post', label=f'{name}_ref (source)',
                    linewidth=1.2, color='black')
            ax.plot(odom[so, 0], odom[so, 1 + i], label=f'{name} (odom)', linewidth=1.4)
            ax.step(cmds[sc, 0], cmds[sc, 1 + i], where='post', label='cmd_vel',
                    linewidth=0.8, alpha=0.7)
            if switch_time is not None and lo <= switch_time <= hi:
                _mark_switch(ax, switch_time)
            ax.set_ylabel(f'{name} ({unit})')
            ax.grid(True, alpha=0.3)
            if i == 0:
                ax.set_title(title)
            else:
                ax.set_xlabel('t (s from the first reference)')
        axes[0][j].legend(loc='best', fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
