"""
Benchmarks: per-sample cost of the controllers and tracking quality across robots.

``smnac bench`` (or ``python bench/run_all.py``) prints the figures; nothing here asserts.
Timing uses :func:`time.perf_counter` over many calls; tracking uses the offline loop of
:mod:`smnac_ros.core.loop` with the package defaults.
"""

from __future__ import annotations

import json
import time
from typing import Any

import numpy as np

from smnac_ros.core.config import load_params, smnac_config
from smnac_ros.core.kinematic import KinematicController
from smnac_ros.core.loop import CONTROLLERS, make_controller, Scenario, simulate
from smnac_ros.core.model import PIONEER_2DX, PIONEER_3DX, PioneerModel
from smnac_ros.core.trajectory import figure8

__all__ = ['step_costs', 'tracking_table', 'run']

ROBOTS = {'2dx': PIONEER_2DX, '3dx': PIONEER_3DX, 'loaded2dx': PIONEER_2DX.loaded(2.0)}


def _per_call(fn, n: int) -> float:
    """Return the median over 5 repeats of the mean seconds per call of ``fn(k)``."""
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        for k in range(n):
            fn(k)
        times.append((time.perf_counter() - t0) / n)
    return float(np.median(times))


def step_costs(n: int = 2000) -> dict[str, float]:
    """Microseconds per call of each controller's update, the kinematic law and a 0.1 s step."""
    cfg = smnac_config(load_params('smnac_controller'))
    out: dict[str, float] = {}
    rng = np.random.default_rng(0)
    xs = rng.normal(0.1, 0.05, (n, 2))
    refs = xs + rng.normal(0.0, 0.02, (n, 2))
    for name in CONTROLLERS:
        ctrl = make_controller(name, PIONEER_2DX, cfg)
        clock = _Clock()
        out[f'{name}.update'] = 1e6 * _per_call(
            lambda k, c=ctrl, clk=clock: c.update(clk.tick(), xs[k], refs[k]), n)
    kin = KinematicController()
    out['kinematic_controller.compute'] = 1e6 * _per_call(
        lambda k: kin.compute(0.1, 0.2, 0.3, 0.5, 0.4, 0.1, 0.0), n)
    model = PioneerModel()
    model.reset()
    out['pioneer_model.step(0.1 s)'] = 1e6 * _per_call(
        lambda k: model.step(0.2, 0.1, 0.1), n // 10)
    return out


class _Clock:
    """A strictly increasing time base shared by the timing loops."""

    def __init__(self) -> None:
        self.t = 0.0

    def tick(self) -> float:
        """Advance 10 ms and return the new time."""
        self.t += 0.01
        return self.t


def tracking_table() -> list[dict[str, Any]]:
    """Steady RMS distance error of each controller, robot, control period and time scale."""
    cfg = smnac_config(load_params('smnac_controller'))
    rows = []
    for robot, theta in ROBOTS.items():
        for period in (0.1, 0.02):
            for scale in (1.0, 4.0):
                row: dict[str, Any] = {'robot': robot, 'period_s': period, 'time_scale': scale}
                for name in CONTROLLERS:
                    res = simulate(Scenario(controller=name, robot_theta=theta,
                                            control_period=period, trajectory=figure8(scale),
                                            duration=160.0 / scale, smnac=cfg))
                    m = res.metrics
                    row[name] = m['steady_rms_error_m'] if res.finite else float('inf')
                rows.append(row)
    return rows


def run(as_json: bool = False) -> int:
    """Print both benchmarks (a table, or one JSON object)."""
    t0 = time.perf_counter()
    costs = step_costs()
    table = tracking_table()
    wall = time.perf_counter() - t0
    if as_json:
        print(json.dumps({'step_cost_us': costs, 'steady_rms_error_m': table,
                          'wall_time_s': wall}))
        return 0
    print('Per-call cost (microseconds, median of 5 x 2000 calls, this machine):')
    for name, us in costs.items():
        print(f'  {name:34s} {us:8.1f} us')
    print('\nSteady RMS distance error, final half of the run (mm); figure eight, '
          'dynamic controller from t = 0:')
    head = f'  {"robot":10s} {"T (s)":>6s} {"scale":>5s} ' + ' '.join(
        f'{c:>18s}' for c in CONTROLLERS)
    print(head)
    for r in table:
        cells = ' '.join(f'{1000.0 * r[c]:18.3f}' for c in CONTROLLERS)
        print(f'  {r["robot"]:10s} {r["period_s"]:6.2f} {r["time_scale"]:5.0f} {cells}')
    print(f'\n({wall:.1f} s wall)')
    return 0
