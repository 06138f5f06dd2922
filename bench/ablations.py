"""
The design choices of docs/equations.md, one at a time: each row undoes one of them.

Runs the SMNAC (adapting and frozen) on the tuning cases of ``smnac_ros.bench.scenarios.TUNING``
at 0.1 s and 0.02 s with the package defaults and with one setting changed, and prints the
geometric mean and the largest ratio of its steady RMS to the oracle's (inverse dynamics with
the true theta at its best K), and the largest ratio adapting / frozen. A benchmark: it prints
figures and asserts nothing. About three minutes on two cores::

    python bench/ablations.py
"""

from __future__ import annotations

from dataclasses import replace
import sys
import time

import numpy as np

from smnac_ros.bench import scenarios as sc
from smnac_ros.bench import tracking
from smnac_ros.core.config import load_params, smnac_config

#: (what is undone, the settings that undo it)
ABLATIONS = (
    ('package defaults', {}),
    ("the paper's S-driven laws only (adaptation: tracking)", {'adaptation': 'tracking'}),
    ('S-driven laws and prediction term (adaptation: composite)', {'adaptation': 'composite'}),
    ('composite, S-driven dead zone 1/4 of Phi', {'adaptation': 'composite',
                                                  'tracking_dead_zone': (0.005, 0.025)}),
    ('fixed memory of 6 s (no variable forgetting)', {'prediction_memory': 6.0,
                                                      'prediction_memory_min': 6.0}),
    ('fixed memory of 60 s', {'prediction_memory_min': 60.0}),
    ('a strong prior (prediction_prior 0.5 s)', {'prediction_prior': 0.5}),
    ('leakage 0.1 /s towards the start', {'leakage': 0.1}),
    ('no regression filter (prediction_filter 0.001 s)', {'prediction_filter': 0.001}),
    ("the paper's m = 5 centres on the axes", {'centres': 'axes', 'neurons': 5}),
    ('a 5 x 5 grid', {'neurons': 25}),
    ('dx_ref/dt filter 0.2 s (the earlier default)', {'derivative_time_constant': 0.2}),
)


def main() -> int:
    """Print one line per ablation."""
    base = smnac_config(load_params('smnac_controller'))
    cases = [sc.Case(sc.ROBOTS[r], sc.PATHS[p], T) for r, p in sc.TUNING for T in sc.PERIODS]
    t0 = time.perf_counter()
    oracle = {r['case']: r['oracle']['steady_rms_error_m']
              for r in tracking.run_matrix(cases, base, controllers=['oracle'])}
    print(f'{len(cases)} tuning cases: {", ".join(c.key for c in cases)}\n')
    print(f'{"setting":58s} {"gmean S/oracle":>14s} {"max S/oracle":>13s} '
          f'{"max S/frozen":>13s}')
    for label, change in ABLATIONS:
        rows = tracking.run_matrix(cases, replace(base, **change),
                                   controllers=['smnac', 'frozen'])
        s = np.array([r['smnac']['steady_rms_error_m'] for r in rows])
        o = np.array([oracle[r['case']] for r in rows])
        f = np.array([r['frozen']['steady_rms_error_m'] for r in rows])
        worst = rows[int(np.argmax(s / o))]['case']
        print(f'{label:58s} {np.exp(np.mean(np.log(s / o))):14.2f} {np.max(s / o):13.2f} '
              f'{np.max(s / f):13.2f}   worst: {worst}', flush=True)
    print(f'\n({time.perf_counter() - t0:.0f} s wall)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
