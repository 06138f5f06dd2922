"""
Figures like the paper's Figs. 5-7, drawn with matplotlib (Agg, no display needed).

Plotting only: every number comes from :mod:`smnac_ros.report.data`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from smnac_ros.report.data import RunData

__all__ = ['write_figures']


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _mark_switch(ax: Any, ts: float | None) -> None:
    if ts is not None:
        ax.axvline(ts, color='tab:red', linestyle='--', linewidth=1.0, label='Sw1 on')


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
    """Write fig5_velocities.png, fig6_path.png, fig7_error.png, smnac_state.png; return paths."""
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
    return written
