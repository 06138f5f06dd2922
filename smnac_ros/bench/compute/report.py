"""
The Markdown report of ``smnac bench compute`` (bench/results/compute.md).

:func:`format_report` writes the figures of
:func:`~smnac_ros.bench.compute.runner.run_compute` as one document: the machine and its
load, then a section each (update costs, offline real-time factor, latency with the
comparison tables and the targets, lockstep against round trips); a section whose figures
are missing is left out, one that failed is named with its error.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

__all__ = ['format_report']


def _f(v: Any, spec: str = '.3g', none: str = '-') -> str:
    if v is None:
        return none
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return format(v, spec)


def format_report(result: dict[str, Any], command: str = 'smnac bench compute',
                  wall: float | None = None) -> str:
    """Return the figures of :func:`run_compute` as Markdown (bench/results/compute.md)."""
    m = result.get('machine', {})
    lines = ['# `smnac bench compute`: update costs, real-time factor, latency, lockstep', '']
    lines += [f'Command: `{command}` (from the repository root: `PYTHONPATH=. '
              f'.venv/bin/python -m smnac_ros.cli bench compute`)', '']
    lines += [f'Machine: {m.get("nproc")} CPUs ({m.get("processor") or "?"}), Python '
              f'{m.get("python")}, rclpy {m.get("rclpy") or "?"}, {m.get("rmw")} '
              f'{m.get("rmw_version") or ""}, numpy {m.get("numpy")}; tree '
              f'{m.get("commit") or "?"}.'.replace('  ', ' ')]
    before, after = result.get('load_before'), result.get('load_after')
    lines += ['', f'Load average (1, 5, 15 min) before the run: {_load_text(before)}, after: '
              f'{_load_text(after)}. Figures taken while other processes load the machine '
              'are not representative (every process of a chain competes for the same '
              f'{m.get("nproc")} CPUs): re-run when the machine is quiet.']
    nproc = m.get('nproc') or 1
    if before and before[0] > 0.25 * nproc:
        lines += ['', f'**This run was taken on a loaded machine** (1-min load {before[0]:.2f} on '
                  f'{nproc} CPUs before it started): its latencies, losses and rates say more '
                  'about the competition for the CPUs than about the nodes.']
    lines += ['']
    lines += _costs_section(result.get('costs'))
    lines += _offline_section(result.get('offline'))
    lines += _latency_section(result)
    lines += _lockstep_section(result)
    total = wall if wall is not None else result.get('wall_time_s')
    if total is not None:
        lines += [f'({total:.0f} s wall for the whole run.)', '']
    return '\n'.join(lines).rstrip() + '\n'


def _load_text(load: Sequence[float] | None) -> str:
    return '?' if not load else ', '.join(f'{v:.2f}' for v in load)


def _costs_section(costs: dict[str, Any] | None) -> list[str]:
    if not costs:
        return []
    out = ['## Update costs', '',
           'Per call, median of 5 timings (smnac_ros.bench.cost.step_costs); the kinematic law '
           'is Eq. 4, the SMNAC update one sample of the dynamic controller.', '',
           '| call | us |', '| --- | ---: |']
    out += [f'| {name} | {us:.1f} |' for name, us in costs['us'].items()]
    out += ['', f'SMNAC update / kinematic law: **{costs["ratio"]:.1f}x** '
            f'({costs["smnac_us"]:.1f} us against {costs["kinematic_us"]:.1f} us; the SMNAC '
            f'update is {costs["smnac_share_of_1ms_percent"]:.1f} % of a 1 kHz period).']
    if costs.get('ratio_kinematic_update') is not None:
        out += ['', f'SMNAC update / kinematic-only update (kinematic.update: the sample '
                f'checked, cmd = x_ref saturated): **{costs["ratio_kinematic_update"]:.1f}x** '
                f'({costs["smnac_us"]:.1f} us against {costs["kinematic_update_us"]:.1f} us).']
    out += ['']
    return out


def _offline_section(rows: list[dict[str, Any]] | None) -> list[str]:
    if not rows:
        return []
    r0 = rows[0]
    repeats = (f' Each run timed {r0["repeats"]} times, the shortest counts.'
               if r0.get('repeats', 1) > 1 else '')
    out = ['## Offline real-time factor', '',
           f'smnac_ros.core.loop.simulate, the figure eight on the nominal 2DX, '
           f'{r0["sim_s"]:g} s of sim time at a {r0["period_s"]:g} s control period '
           f'({1.0 / r0["period_s"]:g} Hz, {r0["steps"]} steps); no middleware.{repeats}', '',
           '| controller | real-time factor | us per step | wall s |',
           '| --- | ---: | ---: | ---: |']
    out += [f'| {r["controller"]} | {r["rtf"]:.0f}x | {r["us_per_step"]:.1f} | '
            f'{r["wall_s"]:.2f} |' for r in rows]
    return out + ['']


def _latency_section(result: dict[str, Any]) -> list[str]:
    chains = result.get('chains')
    if not chains:
        return []
    cfg = result.get('config', {})
    out = ['## Latency odom -> cmd_vel', '',
           'A driver node in the benchmark process publishes nav_msgs/Odometry on `odom` at '
           'the rate, each with a unique stamp (and a 1 s reference horizon at 10 Hz on '
           '`reference_trajectory`), and matches the stamps of the geometry_msgs/TwistStamped '
           'on `cmd_vel`: latency = receipt - publication. **project**: kinematic_controller '
           '-> smnac_controller (Sw1 on, cmd_vel stamped), two processes. **composed**: the '
           'same two nodes in one process and one executor (`controllers`). **bare**: two '
           'processes of smnac_ros.bench.relay (rclpy.spin, republish at once, the same '
           "message types and the controllers' QoS: subscriptions "
           f'{result.get("qos", {}).get("subscription", "?")}, publishers '
           f'{result.get("qos", {}).get("publisher", "?")}); the yardstick of the targets. '
           "**bare_events**: the same relays spun by rclpy's EventsExecutor as the "
           "project's nodes spin it. A project chain labelled "
           "`SMNAC_EXECUTOR=X` ran with that environment variable (the nodes' executor; the "
           'one that is their default repeats the first run, and the difference between the '
           'two is run-to-run scatter). '
           'Odometry whose command had not come '
           f'{cfg.get("grace", 1.0):g} s after the last one counts as without a command. '
           f'Each rate: {cfg.get("warmup", 1.0):g} s of warm-up, then the measured seconds.',
           'CPU: % of one CPU while measuring, of the driver (this process), the first and '
           'the second hop (composed: the one process of both).',
           '', '| chain | rate | measured s | sent | achieved Hz | median ms | p90 ms | '
           'p99 ms | max ms | without a command | CPU % driver / hop 1 / hop 2 |',
           '| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |']
    errors = []
    for name, data in chains.items():
        if 'error' in data:
            errors.append(f'- {name}: failed: {data["error"]}')
            continue
        for r in data['rates']:
            out.append(f'| {name} | {r["target_hz"]:g} Hz | {r["seconds"]:g} | {r["sent"]} | '
                       f'{_f(r["achieved_hz"], ".0f")} | {_f(r["median_ms"])} | '
                       f'{_f(r["p90_ms"])} | {_f(r["p99_ms"])} | {_f(r["max_ms"])} | '
                       f'{_f(r["lost_percent"], ".2f")} % | {_cpu_text(r.get("cpu_percent"))} |')
    out += [''] + errors + ([''] if errors else [])
    cmp_ = result.get('comparison', {})
    if cmp_.get('rates'):
        out += ['Project chains against the bare ones:', '',
                '| chain | against | rate | median ratio | p99 ratio | without a command '
                '(project / bare) |',
                '| --- | --- | ---: | ---: | ---: | ---: |']
        out += [f'| {r["chain"]} | {r.get("against", "bare")} | {r["rate_hz"]:g} Hz | '
                f'{_f(r["median_ratio"], ".2f")}x | '
                f'{_f(r["p99_ratio"], ".2f")}x | {_f(r["lost_percent"], ".2f")} % / '
                f'{_f(r["bare_lost_percent"], ".2f")} % |' for r in cmp_['rates']]
        out += ['']
    if cmp_.get('targets'):
        out += ['Targets of issue 9 on this run (the project chain as its nodes start by '
                'default):', '', '| target | this run | met |',
                '| --- | ---: | :---: |']
        for t in cmp_['targets']:
            v = t['value']
            text = '-' if v is None else (f'{v:.2f} %' if 'command' in t['target']
                                          else f'{v:.2f}x')
            met = {True: 'yes', False: '**no**', None: '-'}[t['met']]
            out.append(f'| {t["target"]} | {text} | {met} |')
        out += ['']
    low = [f'{name} at {r["target_hz"]:g} Hz ({r["achieved_hz"]:.0f} Hz)'
           for name, data in chains.items() for r in data.get('rates', [])
           if r.get('achieved_hz') and r['achieved_hz'] < 0.97 * r['target_hz']]
    if low:
        out += ['The driver did not publish at the full rate in: ' + ', '.join(low)
                + ' (it sleeps until each publication is due and receives in a thread of its '
                'own; alone on this machine it keeps 1 kHz, so the processes of the chain or '
                'of others took its CPU).', '']
    return out


def _cpu_text(cpu: dict[str, float] | None) -> str:
    if not cpu:
        return '-'
    return ' / '.join(f'{v:.0f}' for v in cpu.values())


def _lockstep_section(result: dict[str, Any]) -> list[str]:
    lock = result.get('lockstep')
    chains = result.get('chains', {})
    if lock is None and not any('round_trips' in c for c in chains.values()):
        return []
    out = ['## Lockstep step rate against round trips', '',
           "Lockstep: the demo's graph (`smnac demo`'s processes: pioneer_sim publishing "
           '/clock in lockstep, reference_publisher, kinematic_controller, smnac_controller on '
           'sim time, and the monitor; Sw1 on from the start, no recorder), steps per wall '
           'second. Round trips: the driver sends one odometry, waits for its command, sends '
           'the next.', '', '| what | per wall second | median round trip ms | detail |',
           '| --- | ---: | ---: | --- |']
    if lock is not None:
        if 'error' in lock:
            out.append(f'| demo graph, lockstep | failed | - | {lock["error"]} |')
        else:
            out.append(f'| demo graph, lockstep steps | {lock["steps_per_s"]:.0f} | '
                       f'{1000.0 / lock["steps_per_s"]:.2f} | {lock["steps"]} steps of '
                       f'{lock["period_s"]:g} s in {lock["wall_s"]:.2f} s: '
                       f'{lock["speedup"]:.1f}x real time |')
    for name in sorted(chains, key=lambda n: n != 'bare'):
        rt = chains[name].get('round_trips')
        if rt:
            what = ('bare chain round trips' if name == 'bare' else
                    f'{name} chain round trips' if name.startswith('bare') else
                    f'controllers alone ({name} chain) round trips')
            out.append(f'| {what} | {_f(rt["per_s"], ".0f")} | {_f(rt["median_ms"], ".2f")} | '
                       f'{rt["round_trips"]} in {rt["wall_s"]:.1f} s, {rt["missed"]} '
                       'unanswered |')
    ratio = result.get('comparison', {}).get('lockstep_vs_bare_round_trips')
    if ratio is not None:
        out += ['', f'Lockstep steps per second / bare round trips per second: **{ratio:.2f}**.']
    return out + ['']
