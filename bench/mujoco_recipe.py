"""
The real-robot recipe of docs/real_robot.md on the MuJoCo base (issue 19): identify, then use.

For each base (wheel loops: stiff PI, soft PI, P only; the firmware's 0.3 m/s^2 and 100
deg/s^2 ramps inside the plant; odometry at 20 Hz with noise 0.0045 m/s, 0.008 rad/s) and
seed, as a user would:

1. **Record** the excitation within the acceleration limits the user knows from the
   firmware (``excitation(max_linear_accel=0.3, max_angular_accel=1.745)``) under kinematic
   control (Sw1 off).
2. **Identify** it (:func:`smnac_ros.core.identify.identify` with the delay estimated and
   the known limits given, as ``smnac identify --estimate-delay --max-linear-accel 0.3
   --max-angular-accel 1.745``; the parameter file then carries them to smnac_controller).
3. **Track** the figure eight (160 s, Sw1 on at 16 s, +10 kg picked up at 48 s): kinematic
   only; the SMNAC with the package defaults (the 2DX model, told the odometry noise); the
   same told the firmware limits; the SMNAC with the recipe's parameter file (the identified
   theta, the odometry noise and the limits), adapting and frozen ("-" where identify marked
   the model unusable: the recipe does not use it).

Prints a Markdown table: steady RMS of point h's error in the odometry frame (the final half;
no controller sees the dead reckoning's drift), per seed "a / b / c", the largest omega-command
step after the pickup, and what identify said. Nothing here asserts: it prints figures.

    PYTHONPATH=. python bench/mujoco_recipe.py [--seeds 0 1 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from typing import Any

import numpy as np
from smnac_ros.core.errors import IdentificationError
from smnac_ros.core.identify import identify
from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.model import Disturbance, PIONEER_2DX
from smnac_ros.core.smnac import SmnacConfig
from smnac_ros.core.trajectory import excitation, EXCITATION_DURATION, figure8
from smnac_ros.plants import MujocoBaseParams

NOISE = (0.0045, 0.008)
ACCEL = (0.3, math.radians(100.0))
PERIOD = 0.05
BASES = (('stiff PI', 1.0, 10.0), ('soft PI', 0.15, 0.5), ('P only', 0.08, 0.0))
DURATION, SWITCH, PICKUP = 160.0, 16.0, 48.0


def _scenario(params: MujocoBaseParams, seed: int, **kw: Any) -> Scenario:
    base: dict[str, Any] = {
        'plant': 'mujoco', 'plant_options': dataclasses.asdict(params), 'seed': seed,
        'control_period': PERIOD, 'disturbance': Disturbance(velocity_noise_std=NOISE),
        'error_frame': 'odometry'}
    base.update(kw)
    return Scenario(**base)


def identified(params: MujocoBaseParams, seed: int) -> Any:
    """Record the excitation under kinematic control and identify it; the result or the error."""
    traj = excitation(max_linear_accel=ACCEL[0], max_angular_accel=ACCEL[1])
    res = simulate(_scenario(params, seed, controller='kinematic', trajectory=traj,
                             duration=EXCITATION_DURATION / traj.time_scale))
    try:
        return identify(res.t, res.x[:, 0], res.x[:, 1], res.t, res.cmd[:, 0], res.cmd[:, 1],
                        delay=None, limits=(0.75, 1.75), accel_limits=ACCEL)
    except IdentificationError as exc:
        return exc


def track(params: MujocoBaseParams, seed: int, controller: str = 'smnac', adapt: bool = True,
          nominal=PIONEER_2DX, **told: Any) -> tuple[float, float]:
    """Return the steady RMS (mm) and the largest omega-command step after the pickup."""
    cfg = SmnacConfig(velocity_noise=NOISE, **told)
    res = simulate(_scenario(params, seed, controller=controller, adapt=adapt,
                             nominal_theta=nominal, trajectory=figure8(), duration=DURATION,
                             switch_at=SWITCH, smnac=cfg,
                             payload_schedule=[(PICKUP, 10.0)]))
    dw = np.abs(np.diff(res.cmd[:, 1]))[res.t[1:] > PICKUP + 1e-9]
    steady = res.metrics['steady_rms_error_m']
    return (1e3 * steady if res.finite else math.inf), float(dw.max())


def main() -> None:
    """Print one table per base."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--seeds', type=int, nargs='+', default=[0, 1, 2])
    args = ap.parse_args()
    for name, kp, ki in BASES:
        params = MujocoBaseParams(kp=kp, ki=ki)
        ids = [identified(params, s) for s in args.seeds]
        print(f'\n### {name} (kp {kp}, ki {ki})\n')
        for s, r in zip(args.seeds, ids):
            if isinstance(r, Exception):
                print(f'- seed {s}: identify refused: {r}')
                continue
            lims = ', '.join('-' if v is None else f'{v:.3g}' for v in r.accel_limits)
            print(f"- seed {s}: theta {', '.join(f'{v:.3g}' for v in r.theta.as_tuple())}; "
                  f'delay {r.delay_s:.3f} s; limits {lims}; noise '
                  f"{', '.join(f'{v:.2g}' for v in r.odometry_noise)}; {r.summary}")
        print('\n| controller | steady RMS, odometry frame (mm) | max omega-cmd step after '
              'the pickup (rad/s) |\n|---|---|---|')
        rows: list[tuple[str, list[tuple[float, float]]]] = []
        rows.append(('kinematic only', [track(params, s, 'kinematic') for s in args.seeds]))
        for adapt in (True, False):
            what = 'adapting' if adapt else 'frozen'
            rows.append((f'SMNAC, 2DX default, {what}',
                         [track(params, s, adapt=adapt) for s in args.seeds]))
        known = dict(zip(('max_linear_acceleration', 'max_angular_acceleration'), ACCEL))
        for adapt in (True, False):
            what = 'adapting' if adapt else 'frozen'
            rows.append((f'SMNAC, 2DX default + the firmware limits, {what}',
                         [track(params, s, adapt=adapt, **known) for s in args.seeds]))
        for adapt in (True, False):
            what = 'adapting' if adapt else 'frozen'
            out = []
            for s, r in zip(args.seeds, ids):
                if isinstance(r, Exception) or not r.usable:
                    out.append((math.nan, math.nan))
                    continue
                told = {k: v for k, v in zip(('max_linear_acceleration',
                                              'max_angular_acceleration'), r.accel_limits)
                        if v is not None}
                out.append(track(params, s, adapt=adapt, nominal=r.theta, **told))
            rows.append((f'recipe: the identified file (theta, limits, noise), {what}', out))
        for label, vals in rows:
            err = ' / '.join('-' if math.isnan(e) else f'{e:.2f}' for e, _ in vals)
            dw = ' / '.join('-' if math.isnan(d) else f'{d:.2f}' for _, d in vals)
            print(f'| {label} | {err} | {dw} |', flush=True)


if __name__ == '__main__':
    main()
