"""
The graph over DDS in real time on the MuJoCo bases (issue 19): kinematic, SMNAC, frozen, repeated.

The issue's runaway was intermittent and was seen over DDS, not offline: this runs the
package's four nodes as separate processes in real time (reference_publisher, kinematic_controller,
smnac_controller with its defaults, pioneer_sim with ``plant: mujoco``), each run in a ROS
domain of its own, and repeats each case. The case is the offline bench's (``smnac bench
tracking --plant mujoco``, rows ``mj-soft-pickup`` and ``mj-p-pickup``) at twice its pace: the
figure eight at time scale 2 (40 s a lap, 0.28 m/s at most), :data:`DURATION` s, Sw1 on at
10 % of the run, 10 kg picked up at 30 %, odometry at 10 Hz with the noise of the offline rows
(0.0045 m/s, 0.008 rad/s), a new noise seed each repeat. Per run: kinematic only (Sw1 never on),
the SMNAC adapting, and frozen (``adapt: false``).

Printed per run: the steady RMS of point h's error (the final half, in the odometry's frame:
the pose the controllers read; the dead reckoning's drift is no controller's to correct), the
RMS over the 10 s after the pickup, the largest step of the omega command between two commands
after Sw1, and the bound guard's and oscillation guard's firings (smnac_controller/state); then
the offline loop's figure of the same scenario (core.loop.simulate; its noise seed is the
repeat's number, another draw than pioneer_sim's) beside it.

Usage: ``PYTHONPATH=. python bench/mujoco_graph.py [--repeats 3] [--robots soft,p]
[--domain-id 150] [--json FILE]``; about 90 s of wall time per run (18 runs: 27 min).
Nothing here asserts: it prints figures.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import json
from pathlib import Path
import time
from typing import Any

import numpy as np
from rclpy.executors import SingleThreadedExecutor
from smnac_ros.core.config import load_params, smnac_config
from smnac_ros.core.evaluation import evaluate
from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.model import Disturbance
from smnac_ros.core.reference import merge
from smnac_ros.core.stamps import NS
from smnac_ros.core.trajectory import figure8
from smnac_ros.graph import (graph_env, graph_processes, GraphConfig, make_monitor,
                             ProcessGroup, ros_context, spin_until)
from std_srvs.srv import SetBool

A = load_params('pioneer_sim')['a']  # point h ahead of the axle (m)
TIME_SCALE = 2.0
DURATION = 80.0          # s of reference
SWITCH_AT = 0.1 * DURATION
PICKUP_AT = 0.3 * DURATION
PAYLOAD = 10.0           # kg
PERIOD = 0.1             # odometry and control period (s)
NOISE = (0.0045, 0.008)  # odometry velocity noise (std; m/s, rad/s)
#: pioneer_sim starts this long before the reference: the graph connects meanwhile (s)
LEAD = 8.0
ROBOTS = {'soft': {'mujoco.kp': 0.15, 'mujoco.ki': 0.5},
          'p': {'mujoco.kp': 0.08, 'mujoco.ki': 0.0}}
CONTROLLERS = ('kinematic', 'smnac', 'frozen')


def sim_params(robot: str, seed: int) -> dict[str, Any]:
    """Return pioneer_sim's parameters for ``robot`` (:data:`ROBOTS`) and noise ``seed``."""
    return {'plant': 'mujoco', **ROBOTS[robot], 'payload': PAYLOAD,
            'payload_change_time': LEAD + PICKUP_AT, 'odom_rate': 1.0 / PERIOD,
            'velocity_noise_std': list(NOISE), 'seed': seed}


def errors(monitor: Any) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the odometry samples' stamps (s) and point h's error there (m), in the odometry frame.

    The package's evaluation of a run (core.evaluation.evaluate, as ``smnac demo`` and
    graph.run_metrics) on the odometry's poses instead of the ground truth, against the
    references received, joined; a sample outside them is left out.
    """
    stamps = sorted(monitor.odom)
    poses = [monitor.odom[k][:3] for k in stamps]
    run = evaluate(np.array(stamps, dtype=float) / NS, poses, merge(monitor.references()), A)
    return run.t, run.error


def run(robot: str, controller: str, seed: int, domain: int, logs: str) -> dict[str, Any]:
    """Run one case over DDS in real time; return its figures."""
    smnac: dict[str, Any] = {'velocity_noise': list(NOISE)}
    if controller == 'frozen':
        smnac['adapt'] = False
    cfg = GraphConfig(lockstep=False, time_scale=TIME_SCALE, control_period=PERIOD,
                      overrides={'pioneer_sim': sim_params(robot, seed),
                                 'smnac_controller': smnac})
    specs = {s.name: s for s in graph_processes(cfg)}
    group = ProcessGroup(graph_env(domain), Path(logs))
    with ros_context(domain) as ctx:
        m = make_monitor(ctx, stamped=False, topics=('odom', 'reference', 'state'),
                         name='mujoco_graph_monitor')
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(m)

        def until(cond: Any, timeout: float, what: str) -> None:
            spin_until(executor, cond, timeout, [group], what)

        try:
            group.start(specs['pioneer_sim'])
            until(lambda: bool(m.odom), 30.0, 'the first odometry')
            first_odom_ns = min(m.odom)
            for name in ('kinematic_controller', 'smnac_controller'):
                group.start(specs[name])
            until(lambda: (m.count_publishers('smnac_controller/state') >= 1
                           and m.count_subscribers('reference_trajectory') >= 1
                           and m.count_subscribers('velocity_reference') >= 1
                           and m.sw1_client.service_is_ready()), 60.0, 'the graph to connect')
            # the reference starts about LEAD s after the sim (the publisher's start-up ~1 s)
            t_ref = first_odom_ns + int((LEAD - 1.0) * NS)
            until(lambda: time.time_ns() >= t_ref, LEAD + 5.0, 'the lead')
            group.start(specs['reference_publisher'])
            until(lambda: bool(m.references()), 30.0, 'the reference')
            t0 = int(m.references()[0].start * NS)  # the figure eight's time zero
            t_switch = None
            if controller != 'kinematic':
                until(lambda: time.time_ns() >= t0 + SWITCH_AT * NS, SWITCH_AT + 5.0, 'Sw1')
                future = m.sw1_client.call_async(SetBool.Request(data=True))
                until(future.done, 10.0, 'smnac_controller/sw1')
                t_switch = time.time_ns()
            until(lambda: time.time_ns() >= t0 + DURATION * NS, DURATION + 5.0, 'the end')
        finally:
            group.stop()
            executor.shutdown()
            m.destroy_node()
    pickup_s = (first_odom_ns + (LEAD + PICKUP_AT) * NS - t0) / NS
    stamp, err = errors(m)
    t = stamp - t0 / NS
    steady = err[t >= DURATION / 2]
    after_pickup = err[(t >= pickup_s) & (t < pickup_s + 10.0)]
    out = {'robot': robot, 'controller': controller, 'seed': seed,
           'steady_rms_mm': 1e3 * float(np.sqrt(np.mean(steady ** 2))),
           'pickup_rms_mm': 1e3 * float(np.sqrt(np.mean(after_pickup ** 2))),
           'pickup_s': pickup_s, 'switch_s': None if t_switch is None else (t_switch - t0) / NS}
    if t_switch is not None:
        stamp = m.state_field('t')  # the state's stamps (s), one row per control step
        on = m.state_field('sw1') > 0.5
        om = m.state_field('omega_cmd')[on]
        out['max_omega_step'] = float(np.abs(np.diff(om)).max())
        after = stamp >= first_odom_ns / NS + LEAD + PICKUP_AT
        g_hat = np.minimum(m.state_field('g_hat1'), m.state_field('g_hat2'))
        out['g_min_after_pickup'] = float(g_hat[after].min())
        out['backed_off'] = bool(m.state_field('backed_off')[after].max() > 0.5)
    return out


def offline(robot: str, controller: str, seed: int) -> float:
    """Return the offline loop's steady RMS (mm, odometry frame) of the same scenario."""
    cfg = replace(smnac_config(load_params('smnac_controller')), velocity_noise=NOISE)
    options = {k.split('.', 1)[1]: v for k, v in ROBOTS[robot].items()}
    scn = Scenario(controller='kinematic' if controller == 'kinematic' else 'smnac',
                   adapt=controller != 'frozen', trajectory=figure8(TIME_SCALE),
                   duration=DURATION, control_period=PERIOD, switch_at=SWITCH_AT,
                   plant='mujoco', plant_options=options,
                   payload_schedule=[(PICKUP_AT, PAYLOAD)], smnac=cfg, seed=seed,
                   error_frame='odometry', disturbance=Disturbance(velocity_noise_std=NOISE))
    return 1e3 * simulate(scn).metrics['steady_rms_error_m']


def _runs(rows: list[dict[str, Any]], key: str, fmt: str = '{:.2f}') -> str:
    values = [r.get(key) for r in rows]
    if all(v is None for v in values):
        return '-'
    return ' / '.join('-' if v is None else fmt.format(v) for v in values)


def table(rows: list[dict[str, Any]]) -> str:
    """Return the runs as a markdown table, a row per robot and controller (repeats a / b / c)."""
    out = ['| robot | controller | steady RMS (mm) | offline | 10 s after the pickup (mm) | '
           'largest omega step (rad/s) | smallest g^ after the pickup | a guard fired |',
           '|---|---|---|---|---|---|---|---|']
    for robot in dict.fromkeys(r['robot'] for r in rows):
        for controller in dict.fromkeys(r['controller'] for r in rows):
            mine = [r for r in rows if r['robot'] == robot and r['controller'] == controller]
            if not mine:
                continue
            fired = [r.get('backed_off') for r in mine]
            out.append(
                f"| {robot} | {controller} | {_runs(mine, 'steady_rms_mm')} | "
                f"{_runs(mine, 'offline_steady_rms_mm')} | {_runs(mine, 'pickup_rms_mm')} | "
                f"{_runs(mine, 'max_omega_step', '{:.3f}')} | "
                f"{_runs(mine, 'g_min_after_pickup')} | "
                + ('-' if fired[0] is None else ' / '.join('yes' if f else 'no' for f in fired))
                + ' |')
    return '\n'.join(out)


def main() -> None:
    """Run the cases and print their figures."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--repeats', type=int, default=3, help='runs per case (noise seeds 1..N)')
    ap.add_argument('--robots', default=','.join(ROBOTS), help='of: ' + ', '.join(ROBOTS))
    ap.add_argument('--controllers', default=','.join(CONTROLLERS),
                    help='of: ' + ', '.join(CONTROLLERS))
    ap.add_argument('--domain-id', type=int, default=150,
                    help='the first of 30 ROS domains the runs take in turn')
    ap.add_argument('--logs', default='out/mujoco_graph', help="the nodes' logs, per run")
    ap.add_argument('--json', default=None, help='write the runs to this file')
    ap.add_argument('--from-json', default=None, help='print the table of the runs in this file')
    args = ap.parse_args()
    if args.from_json:
        with open(args.from_json) as f:
            print(table(json.load(f)))
        return
    rows = []
    domain = args.domain_id
    start = time.monotonic()
    for robot in args.robots.split(','):
        for seed in range(1, args.repeats + 1):
            for controller in args.controllers.split(','):
                logs = f'{args.logs}/{robot}-{controller}-{seed}'
                r = run(robot, controller, seed, domain, logs)
                r['offline_steady_rms_mm'] = offline(robot, controller, seed)
                rows.append(r)
                print(json.dumps(r), flush=True)
                domain = args.domain_id + (domain - args.domain_id + 1) % 30
    print(f'{len(rows)} runs in {time.monotonic() - start:.0f} s')
    print(table(rows))
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(rows, f, indent=1)


if __name__ == '__main__':
    main()
