"""
The offline sections of ``smnac bench compute``: what computing costs without middleware.

:func:`update_costs`: the SMNAC update against the kinematic law (Eq. 4) per call, and
their ratios (:func:`smnac_ros.bench.cost.step_costs`). :func:`offline_rtf`: the real-time
factor of each controller of :data:`smnac_ros.core.loop.CONTROLLERS` in
:func:`smnac_ros.core.loop.simulate`, and of the SMNAC on the Python backend (what runs
without numba: the same laws, not compiled); :func:`_offline_runs` lists the rows.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable, Sequence, TypeVar

import numpy as np

__all__ = ['update_costs', 'offline_rtf']

_T = TypeVar('_T')


def update_costs(n: int = 2000) -> dict[str, Any]:
    """Return microseconds per call (:func:`~smnac_ros.bench.cost.step_costs`) and ratios."""
    from smnac_ros.bench.cost import step_costs

    costs = step_costs(n)
    kin = costs['kinematic_controller.compute']
    smnac = costs['smnac.update']
    # the kinematic-only dynamic controller (cmd = x_ref, its sample checked and saturated):
    # the update the SMNAC's stands in for
    kin_update = costs['kinematic.update']
    return {'us': costs, 'smnac_us': smnac, 'kinematic_us': kin,
            'ratio': smnac / kin if kin > 0 else math.inf,
            'kinematic_update_us': kin_update,
            'ratio_kinematic_update': smnac / kin_update if kin_update > 0 else math.inf,
            # what one SMNAC update takes of a 1 kHz control period
            'smnac_share_of_1ms_percent': smnac / 10.0}


def offline_rtf(duration: float = 60.0, period: float = 0.01,
                controllers: Sequence[str] | None = None,
                repeats: int = 3) -> list[dict[str, Any]]:
    """
    Return the offline real-time factor of each controller (sim seconds per wall second).

    :func:`~smnac_ros.core.loop.simulate` of the figure eight on the nominal 2DX for
    ``duration`` sim seconds at ``period``, with the nodes' SMNAC configuration
    (config/smnac_controller.yaml); ``us_per_step``: wall microseconds per control step of
    the whole loop (reference, kinematic law, Sw1, controller, model). Each run is timed
    ``repeats`` times and the shortest counts (``wall_s``; ``wall_s_median``: the median):
    what other processes take of the CPUs only ever adds.
    """
    from smnac_ros.core.config import load_params, smnac_config
    from smnac_ros.core.loop import CONTROLLERS, Scenario, simulate

    cfg = smnac_config(load_params('smnac_controller'))

    def timed(fields: dict[str, Any]) -> tuple[list[float], Any]:
        walls = []
        for _ in range(max(1, int(repeats))):
            scn = Scenario(**{'duration': float(duration), **fields},
                           control_period=float(period), smnac=cfg)
            t0 = time.perf_counter()
            res = simulate(scn, keep_controller=True)
            walls.append(time.perf_counter() - t0)
        return walls, res

    rows = []
    for label, fields, (walls, res) in _offline_runs(controllers or CONTROLLERS, timed,
                                                     float(duration)):
        wall = min(walls)
        steps = len(res.t)
        sim_s = float(fields.get('duration', duration))
        core = res.controller.backend if fields['controller'] == 'smnac' else None
        rows.append({'controller': label, 'sim_s': sim_s, 'period_s': float(period),
                     'steps': steps, 'wall_s': wall, 'repeats': len(walls),
                     'wall_s_median': float(np.median(walls)),
                     'rtf': sim_s / wall if wall > 0 else math.inf,
                     'us_per_step': 1e6 * wall / max(steps, 1), 'finite': bool(res.finite),
                     'smnac_core': core})
    return rows


#: the longest run of the SMNAC on the Python backend (s of sim; about 100x slower)
PYTHON_DURATION = 10.0


def _offline_runs(controllers: Sequence[str], timed: Callable[[dict[str, Any]], _T],
                  duration: float) -> list[tuple[str, dict[str, Any], _T]]:
    """
    Return ``(label, fields, timed(fields))`` of each offline row, in order.

    One row a controller; after ``smnac`` (the ``auto`` backend: compiled where numba is
    there), one more of the SMNAC on the Python backend, what runs without numba, over at most
    :data:`PYTHON_DURATION` of sim. ``fields`` are the :class:`~smnac_ros.core.loop.Scenario`
    fields that choose what runs (``controller``, ``backend``, ``duration``).
    """
    runs = [(name, {'controller': name}) for name in controllers]
    if 'smnac' in controllers:
        at = list(controllers).index('smnac') + 1
        runs.insert(at, ('smnac (Python laws, backend=python)',
                         {'controller': 'smnac', 'backend': 'python',
                          'duration': min(duration, PYTHON_DURATION)}))
    return [(label, fields, timed(fields)) for label, fields in runs]
