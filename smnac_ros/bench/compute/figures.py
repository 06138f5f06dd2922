"""
The figures of ``smnac bench compute`` from what it measured: no clock, no process, no rclpy.

:func:`latency_stats` turns the publication and receipt times of one latency run into its
median, percentiles, losses and achieved rate; :func:`compare` sets the project chains
against the bare ones (ratios at each rate) and judges the issue's :data:`TARGETS`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from smnac_ros.core.stamps import NS

__all__ = ['TARGETS', 'latency_stats', 'compare']


#: the targets of issue 9, judged on this run's figures (informational: nothing fails)
TARGETS = (
    ('1 kHz: median <= 1.5x the bare chain', 1000.0, 'median_ratio', 1.5),
    ('1 kHz: < 1 % of odometry without a command', 1000.0, 'lost_percent', 1.0),
    ('100 Hz: median <= 1.25x the bare chain', 100.0, 'median_ratio', 1.25),
)


def latency_stats(sent: dict[int, int], received: dict[int, int],
                  rate: float | None = None) -> dict[str, Any]:
    """
    Return the latency figures of one run.

    ``sent`` maps each odometry stamp to its publication time, ``received`` each command's
    stamp to its receipt time (ns on one monotonic clock); a received stamp not in ``sent``
    (a warm-up message, a watchdog's command) is ignored. Figures in ms: ``median_ms``,
    ``p90_ms``, ``p99_ms``, ``max_ms``, ``mean_ms`` (None without a match); ``sent``,
    ``answered``, ``lost`` (sent without a command) and ``lost_percent``; ``achieved_hz``,
    publications per second from the first to the last (``target_hz`` is ``rate``).
    """
    lat = np.array([received[k] - t for k, t in sent.items() if k in received],
                   dtype=float) / 1e6
    n = len(sent)
    out: dict[str, Any] = {'target_hz': rate, 'sent': n, 'answered': int(lat.size),
                           'lost': n - int(lat.size),
                           'lost_percent': 100.0 * (n - lat.size) / n if n else None}
    for key, q in (('median_ms', 50.0), ('p90_ms', 90.0), ('p99_ms', 99.0)):
        out[key] = float(np.percentile(lat, q)) if lat.size else None
    out['max_ms'] = float(lat.max()) if lat.size else None
    out['mean_ms'] = float(lat.mean()) if lat.size else None
    times = sorted(sent.values())
    span = (times[-1] - times[0]) / NS if n > 1 else 0.0
    out['achieved_hz'] = (n - 1) / span if span > 0.0 else None
    return out


def compare(result: dict[str, Any]) -> dict[str, Any]:
    """Return the project chain against the bare one at each rate, and the issue's targets."""
    chains = result.get('chains', {})
    rows = []
    # against the yardstick (bare: rclpy.spin), then the bare relays in the EventsExecutor
    for against in ('bare', 'bare_events'):
        bare = {r['target_hz']: r for r in chains.get(against, {}).get('rates', [])}
        for label, data in chains.items():
            if data.get('chain', label) not in ('project', 'composed'):
                continue
            project = {r['target_hz']: r for r in data.get('rates', [])}
            for rate in sorted(set(project) & set(bare)):
                p, b = project[rate], bare[rate]
                row: dict[str, Any] = {'chain': label, 'against': against, 'rate_hz': rate}
                for key in ('median_ms', 'p99_ms'):
                    row[key.replace('_ms', '_ratio')] = (p[key] / b[key] if p[key] and b[key]
                                                         else None)
                row['lost_percent'] = p['lost_percent']
                row['bare_lost_percent'] = b['lost_percent']
                rows.append(row)
    # the targets: the project's nodes as they start by default, against the yardstick
    by_rate = {r['rate_hz']: r for r in rows
               if r['chain'] == 'project' and r['against'] == 'bare'}
    targets = []
    for text, rate, key, bound in TARGETS:
        value = by_rate.get(rate, {}).get(key)
        targets.append({'target': text, 'value': value,
                        'met': None if value is None else bool(value <= bound
                                                               if key == 'median_ratio'
                                                               else value < bound)})
    out: dict[str, Any] = {'rates': rows, 'targets': targets}
    lock = result.get('lockstep', {})
    rt = chains.get('bare', {}).get('round_trips', {})
    if lock.get('steps_per_s') and rt.get('per_s'):
        out['lockstep_vs_bare_round_trips'] = lock['steps_per_s'] / rt['per_s']
    return out
