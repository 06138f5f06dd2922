"""
The package's offline closed loop on the MuJoCo base (issue 19): kinematic, SMNAC, frozen.

Runs :func:`smnac_ros.core.loop.simulate` with :class:`smnac_ros.plants.MujocoBase` in place
of the Eq. 2 model (``smnac_ros.core.loop.PioneerModel`` patched for the run, until the plant
registry of ``core/plants.py`` takes it): the figure eight, Sw1 on at 20 s, 80 s, a 0.1 s
control period, odometry noise 0.0045 m/s and 0.008 rad/s, with and without +10 kg on the
chassis at 35 s, three seeds. Prints per run the steady RMS of point h's error (the final
half, the package's ``steady_rms_error_m``, of the ground truth; and the same in the odometry's
frame, i.e. without the dead reckoning's drift, which no controller can see), the RMS over
35-45 s (the pickup), the largest step of the omega command between two control instants
after 20 s and after 35 s, the smallest g^ after 35 s and the share of that time g^ sits at
its lower bound, and the share of control periods after 35 s at whose end the firmware's
setpoint still trailed the command (the acceleration limiter engaged all period).

Usage: ``PYTHONPATH=. python bench/mujoco_loop.py [--seeds 0 1 2] [--kp KP --ki KI]
[--profile pioneer2dx_real] [--time-scale 4] [--json FILE]``.
Nothing here asserts: it prints figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from typing import Any

import numpy as np
from smnac_ros.core import loop
from smnac_ros.core.model import Disturbance
from smnac_ros.core.smnac import SmnacConfig
from smnac_ros.core.trajectory import figure8
from smnac_ros.plants import MujocoBaseParams

NOISE = Disturbance(velocity_noise_std=(0.0045, 0.008))
CASES = (('kinematic only', 'kinematic', True), ('SMNAC', 'smnac', True),
         ('SMNAC frozen', 'smnac', False))


def run(controller: str, adapt: bool, seed: int, payload: bool,
        params: MujocoBaseParams, profile: str = 'ideal',
        time_scale: float = 1.0, smnac: SmnacConfig | None = None) -> dict[str, Any]:
    """Return the figures of one run."""
    schedule = [(35.0, 10.0)] if payload else []
    odo_err, limited = [], []
    last = [(0.0, 0.0)]

    def hook(step: loop.LoopStep) -> None:
        m, r = step.odometry, step.reference
        odo_err.append(math.hypot(r.x - m.x - scn.a * math.cos(m.psi),
                                  r.y - m.y - scn.a * math.sin(m.psi)))
        # the firmware's setpoint has not reached the command of the last period: the
        # acceleration limiter trailed it all period long
        sp, cmd = step.model.setpoint, step.model.saturate(*last[0])
        limited.append(abs(sp[0] - cmd[0]) > 1e-9 or abs(sp[1] - cmd[1]) > 1e-9)
        last[0] = (step.out.u1, step.out.u2)

    scn = loop.Scenario(controller=controller, adapt=adapt, duration=80.0,
                        control_period=0.1, switch_at=20.0, seed=seed, disturbance=NOISE,
                        profile=profile, trajectory=figure8(time_scale),
                        smnac=smnac or SmnacConfig(), plant='mujoco',
                        plant_options=dataclasses.asdict(params), payload_schedule=schedule)
    t0 = time.perf_counter()
    res = loop.simulate(scn, hook=hook)
    wall = time.perf_counter() - t0
    t, err = res.t, res.error
    dw = np.abs(np.diff(res.cmd[:, 1]))
    after20, after35 = t[1:] > 20.0 + 1e-9, t[1:] > 35.0 + 1e-9
    pickup = (t >= 35.0) & (t <= 45.0)
    g = res.g_hat[t >= 35.0, 1]
    odo = np.array(odo_err)
    out = {'steady_rms_mm': 1e3 * res.metrics['steady_rms_error_m'],
           'steady_rms_odometry_frame_mm': 1e3 * float(np.sqrt(np.mean(odo[t >= 40.0] ** 2))),
           'rms_35_45_mm': 1e3 * float(np.sqrt(np.mean(err[pickup] ** 2))),
           'max_dw_cmd_after20': float(dw[after20].max()),
           'max_dw_cmd_after35': float(dw[after35].max()),
           'limited_share_after35': float(np.mean(np.array(limited)[t >= 35.0])),
           'finite': bool(res.finite), 'wall_s': wall}
    if np.isfinite(g).any():
        out['g_omega_min_after35'] = float(np.nanmin(g))
        out['g_omega_at_bound_share'] = float(np.mean(g <= 0.5 + 1e-6))
        gu = res.g_hat[t >= 35.0, 0]
        out['g_u_min_after35'] = float(np.nanmin(gu))
    return out


def main() -> None:
    """Run every case and print a table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--seeds', type=int, nargs='+', default=[0, 1, 2])
    ap.add_argument('--json', help='write the figures to this file')
    ap.add_argument('--kp', type=float, default=MujocoBaseParams.kp, help='wheel PI gain')
    ap.add_argument('--ki', type=float, default=MujocoBaseParams.ki, help='wheel PI gain')
    ap.add_argument('--profile', default='ideal', help='odometry and link (core.drive.PROFILES)')
    ap.add_argument('--time-scale', type=float, default=1.0,
                    help='run the figure eight this many times faster (4: 20 s a lap)')
    ap.add_argument('--smnac', nargs='*', default=[], metavar='NAME=VALUE',
                    help='SMNAC settings (YAML values), e.g. max_linear_acceleration=0.3')
    ap.add_argument('--payload-only', action='store_true', help='only the +10 kg runs')
    args = ap.parse_args()
    params = MujocoBaseParams(kp=args.kp, ki=args.ki)
    import yaml
    smnac = SmnacConfig.from_dict({k: yaml.safe_load(v) for k, v in
                                   (item.split('=', 1) for item in args.smnac)})
    rows = []
    for payload in (True,) if args.payload_only else (False, True):
        for name, controller, adapt in CASES:
            for seed in args.seeds:
                r = run(controller, adapt, seed, payload, params, args.profile, args.time_scale,
                        smnac)
                r.update(case=name, payload=payload, seed=seed)
                rows.append(r)
                g = (f"g^w min {r['g_omega_min_after35']:.3f} at bound "
                     f"{100 * r['g_omega_at_bound_share']:.0f} % g^u min "
                     f"{r['g_u_min_after35']:.3f}" if 'g_omega_min_after35' in r else '')
                print(f"{'+10 kg' if payload else 'no load':8s} {name:15s} seed {seed}: "
                      f"steady {r['steady_rms_mm']:6.2f} mm (odometry frame "
                      f"{r['steady_rms_odometry_frame_mm']:5.2f}), "
                      f"35-45 s {r['rms_35_45_mm']:7.2f} mm, max |d omega_cmd| "
                      f"{r['max_dw_cmd_after20']:.3f} (after 35 s "
                      f"{r['max_dw_cmd_after35']:.3f}) rad/s, limiter after 35 s "
                      f"{100 * r['limited_share_after35']:.0f} % {g} [{r['wall_s']:.1f} s]",
                      flush=True)
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as f:
            json.dump(rows, f, indent=1, default=lambda v: None if not math.isfinite(v) else v)


if __name__ == '__main__':
    main()
