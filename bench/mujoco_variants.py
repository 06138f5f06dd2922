"""
The SMNAC's issue-19 settings on the MuJoCo base: the base's limits told, evidence authority.

For each base of bench/mujoco_loop.py (stiff / soft wheel loops, ideal link / pioneer2dx_real),
with and without +10 kg at 35 s, three seeds: the steady RMS error in the odometry frame and
the largest step of the omega command after 35 s, for kinematic only, the SMNAC as it is by
default, told the base's acceleration limits (max_linear_acceleration 0.3 m/s^2,
max_angular_acceleration 100 deg/s^2; over the pioneer2dx_real link its 30 ms delay too, as
transport_delay), with evidence_authority, with both, and frozen.

    PYTHONPATH=. python bench/mujoco_variants.py [--seeds 0 1 2]
"""

from __future__ import annotations

import argparse
import math

from mujoco_loop import run
from smnac_ros.bench.scenarios import told_over
from smnac_ros.core.smnac import SmnacConfig
from smnac_ros.plants import MujocoBaseParams

LIMITS = {'max_linear_acceleration': 0.3, 'max_angular_acceleration': math.radians(100.0)}
VARIANTS = (
    ('kinematic only', 'kinematic', True, {}),
    ('SMNAC (defaults)', 'smnac', True, {}),
    ('SMNAC, limits told', 'smnac', True, LIMITS),
    ('SMNAC, evidence_authority', 'smnac', True, {'evidence_authority': True}),
    ('SMNAC, both', 'smnac', True, {**LIMITS, 'evidence_authority': True}),
    ('SMNAC frozen', 'smnac', False, {}),
)
BASES = (('stiff, ideal', 1.0, 10.0, 'ideal'), ('soft, ideal', 0.15, 0.5, 'ideal'),
         ('stiff, pioneer2dx_real', 1.0, 10.0, 'pioneer2dx_real'),
         ('soft, pioneer2dx_real', 0.15, 0.5, 'pioneer2dx_real'))


def main() -> None:
    """Print one Markdown table per base."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--seeds', type=int, nargs='+', default=[0, 1, 2])
    args = ap.parse_args()
    for base, kp, ki, profile in BASES:
        params = MujocoBaseParams(kp=kp, ki=ki)
        print(f'\n### {base}\n')
        print('| load | controller | steady RMS, odometry frame (mm) | max omega-cmd step '
              'after 35 s (rad/s) |')
        print('|---|---|---|---|')
        for payload in (False, True):
            for name, controller, adapt, settings in VARIANTS:
                told = told_over(settings, profile)  # the limits told: the link's delay too
                rs = [run(controller, adapt, seed, payload, params, profile,
                          smnac=SmnacConfig(**told)) for seed in args.seeds]
                err = ' / '.join(f"{r['steady_rms_odometry_frame_mm']:.2f}" for r in rs)
                dw = ' / '.join(f"{r['max_dw_cmd_after35']:.2f}" for r in rs)
                print(f"| {'+10 kg at 35 s' if payload else 'none'} | {name} | {err} | {dw} |",
                      flush=True)


if __name__ == '__main__':
    main()
