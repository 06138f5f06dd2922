"""
``smnac bench cost``: per-sample cost of each controller, the kinematic law and a model step.

Nothing here asserts: it prints figures. Timing uses :func:`time.perf_counter` over many calls.
"""

from __future__ import annotations

import json
import time

import numpy as np

from smnac_ros.core.config import load_params, smnac_config
from smnac_ros.core.kinematic import KinematicController
from smnac_ros.core.loop import CONTROLLERS, make_controller
from smnac_ros.core.model import PIONEER_2DX, PioneerModel

__all__ = ['step_costs', 'run']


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


def run(as_json: bool = False) -> int:
    """Print the per-call costs (a table, or one JSON object)."""
    t0 = time.perf_counter()
    costs = step_costs()
    wall = time.perf_counter() - t0
    smnac, kin = costs['smnac.update'], costs['kinematic.update']
    ratios = {'smnac/kinematic.update': smnac / kin,
              'smnac/kinematic_controller.compute': smnac / costs['kinematic_controller.compute']}
    if as_json:
        print(json.dumps({'step_cost_us': costs, 'ratios': ratios, 'wall_time_s': wall}))
        return 0
    print('Per-call cost (microseconds, median of 5 x 2000 calls, this machine):')
    for name, us in costs.items():
        print(f'  {name:34s} {us:8.1f} us')
    print(f'\nSMNAC update / kinematic-only update: {ratios["smnac/kinematic.update"]:.1f}x; '
          f'/ the kinematic law: {ratios["smnac/kinematic_controller.compute"]:.0f}x')
    print(f'({wall:.1f} s wall)')
    return 0
