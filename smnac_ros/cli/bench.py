"""
``smnac bench cost|tracking|soak|compute|chaos|velocity``: benchmarks that print figures.

cost, tracking, compute and velocity assert nothing (velocity names the targets it misses);
soak judges its run by the criteria of
:mod:`smnac_ros.bench.soak` and exits 1 when one fails; chaos (:mod:`smnac_ros.bench.chaos`)
exits 1 when a fault did not recover or a process died on its own.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time
from typing import Any, Callable

from smnac_ros.cli.types import positive, positive_int

__all__ = ['add_parser', 'run']


def _seed(text: str) -> int:
    """Parse a seed: an integer >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not an integer: {text!r}') from None
    if value < 0:
        raise argparse.ArgumentTypeError(f'must be an integer >= 0, got {text!r}')
    return value


def _seeds(text: str) -> tuple[int, ...]:
    """Parse a list of seeds: integers >= 0, comma-separated, each once."""
    seeds = tuple(_seed(x.strip()) for x in text.split(','))
    if len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f'each seed once, got {text!r}')
    return seeds


def _domain(text: str) -> int:
    """Parse a first ROS domain: an integer in 0..99 (the run uses it and the next two)."""
    value = _seed(text)
    if value > 99:
        raise argparse.ArgumentTypeError(f'must be in 0..99, got {text!r}')
    return value


def add_parser(subparsers: Any) -> None:
    """Register ``smnac bench``."""
    p = subparsers.add_parser(
        'bench', help='benchmarks: controller cost per sample, tracking on a scenario matrix, '
                      'hours of learning (soak), latency through the processes (compute)',
        description='cost: time each controller update. tracking: run every controller '
                    '(kinematic, nominal inverse dynamics, adaptive dynamics at its best '
                    'gains, SMNAC adapting and frozen, the oracle at its best K, the informed '
                    'twin) on robots x paths x control periods and tabulate steady RMS, IAE, '
                    'max, effort, chattering, settling time and the SMNAC ratios. soak: hours '
                    'of sim time with noise, quantised odometry and disturbances (learned '
                    'quantities within their bounds, no drift, no bursting, the last 10 min no '
                    'worse than minutes 10-20), then Sw1 toggled 1000 times at random (the '
                    'largest command step at a switch against its bound); exits 1 when a '
                    'criterion fails. compute: the SMNAC and kinematic update costs, the '
                    'offline real-time factor per controller, the odom -> cmd_vel latency '
                    'through the two controller processes against a bare rclpy relay chain at '
                    '100 Hz and 1 kHz, and the lockstep step rate against the bare round '
                    'trips (ROS domains --domain-id .. +2; about 2 minutes). chaos: the real '
                    'processes (a 2DX with theta1, theta2 x2 and odometry noise, Sw1 on, a state '
                    'file) in real time through random faults one at a time for --duration s '
                    '(SIGKILL and restart, SIGSTOP, bad odometry / velocity references / '
                    'references, Sw1 toggles, reset, save_state, valid and invalid parameter '
                    'changes): per kind tried, recovered, worst recovery, largest command step, '
                    'limits held, full-scale answers, learned state kept, learning jumps. '
                    'velocity: the SMNAC as a dynamic layer under a velocity source '
                    '(velocity_source twist): a pure-pursuit follower, teleop steps and '
                    'smoothed ramps on the nominal, loaded, heavy, real-profile and '
                    'wheelbase robots, base alone against Sw1 on and frozen (RMS of u - u_ref '
                    'and omega - omega_ref, lag, overshoot, limits), and the tuning of '
                    'reference_time_constant.')
    p.add_argument('what', nargs='?',
                   choices=('cost', 'tracking', 'soak', 'compute', 'chaos', 'velocity'),
                   default='cost',
                   help='which benchmark (default: cost)')
    p.add_argument('--quick', action='store_true',
                   help='tracking: a subset of the matrix (18 cases, half a minute); '
                        'compute: short runs (about 40 s); velocity: 4 cases, one measured '
                        'cycle, no tuning')
    p.add_argument('--held-out', action='store_true',
                   help='tracking: the held-out robots and paths (never used for tuning) '
                        'instead of the benchmark matrix')
    p.add_argument('--jobs', type=positive_int, default=None, metavar='N',
                   help='tracking, velocity: worker processes (default: the CPU count)')
    p.add_argument('--plant', choices=('model', 'wheelbase', 'mujoco', 'all'), default=None,
                   help='tracking: the robots: model (Eq. 2 robots, default), wheelbase '
                        '(robots that are not Eq. 2: the firmware ramp, the wheel-level plant, '
                        'a 10 kg pickup), mujoco (the MuJoCo base: wheel loops, torque and '
                        'firmware limits, payload, odometry noise) or all; velocity: default '
                        '(the Eq. 2 robots, the real-robot profile and the wheelbase), mujoco '
                        '(the MuJoCo bases) or all')
    p.add_argument('--tau', type=float, default=None, metavar='S',
                   help='velocity: the shaping time constant reference_time_constant of every '
                        'Sw1-on run (default: the recommended one)')
    p.add_argument('--no-tuning', action='store_true',
                   help='velocity: skip the tuning grid of reference_time_constant')
    p.add_argument('--profile', choices=('ideal', 'pioneer2dx_real'), default='ideal',
                   help="tracking: odometry and command link, as pioneer_sim's profile "
                        '(default ideal; pioneer2dx_real: quantised odometry, commands 30 ms '
                        'late, only the 0.1 s cases)')
    p.add_argument('--hours', type=positive, default=1.0, metavar='H',
                   help='soak: hours of sim time, >= 0.1 (default: 1; 0.1 is the span of '
                        'test/test_soak.py)')
    p.add_argument('--seed', type=_seed, default=0, metavar='N',
                   help='soak: seed of the noise and of the toggle times; chaos: seed of the '
                        'fault schedule and the noise (default: 0)')
    p.add_argument('--seeds', type=_seeds, default=None, metavar='N,N,...',
                   help='tracking: also run the SMNAC, frozen and kinematic-only at each of '
                        'these seeds of the odometry noise (e.g. 1,2,3; the table is seed 1) '
                        'and tabulate each figure per seed with the worst ratios')
    p.add_argument('--duration', type=positive, default=300.0, metavar='S',
                   help='chaos: wall seconds of faults (default: 300; the last fault is '
                        'watched to its end, and the start takes about 30 s more)')
    p.add_argument('--domain-id', type=_domain, default=None, metavar='N',
                   help='compute: the first of its three ROS domains (default 91: 91, 92, 93); '
                        'chaos: its ROS domain (default 79)')
    p.add_argument('--executor', action='append', default=None, metavar='NAME',
                   help='compute: run the project chain again with SMNAC_EXECUTOR=NAME '
                        '(repeatable; default: each executor the nodes offer, none with '
                        '--quick)')
    p.add_argument('--output', default=None, metavar='FILE.md',
                   help='tracking, soak, compute, chaos, velocity: also write the report as '
                        'Markdown (e.g. bench/results/tracking.md, bench/results/soak.md, '
                        'bench/results/compute.md, bench/results/chaos.md, '
                        'bench/results/velocity.md)')
    p.add_argument('--log-dir', default=None, metavar='DIR',
                   help="chaos: keep the nodes' logs, the state file and the raw samples "
                        '(recording.json) in DIR (default: a temporary directory)')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the chosen benchmark."""
    if args.what == 'cost':
        from smnac_ros.bench import cost
        return cost.run(as_json=args.json)
    if args.what == 'soak':
        return _soak(args)
    if args.what == 'chaos':
        return _chaos(args)
    if args.what == 'velocity':
        return _velocity(args)
    if args.what == 'compute':
        from smnac_ros.bench import compute
        command = 'smnac bench compute' + (' --quick' if args.quick else '') + (
            f' --domain-id {args.domain_id}' if args.domain_id is not None else '') + ''.join(
            f' --executor {x}' for x in args.executor or ())
        return compute.run(quick=args.quick, output=args.output, as_json=args.json,
                           domain_id=args.domain_id, command=command,
                           executors=None if args.executor is None else tuple(args.executor))
    from smnac_ros.bench import tracking
    t0 = time.perf_counter()
    plant = getattr(args, 'plant', None) or 'model'
    selected = tracking.cases(held_out=args.held_out, quick=args.quick, profile=args.profile,
                              plant=plant)
    progress = _progress(len(selected), args.json)

    rows = tracking.run_matrix(selected, jobs=args.jobs, progress=progress,
                               profile=args.profile)
    seeds = getattr(args, 'seeds', None)
    repeats = None
    if seeds:
        repeats = tracking.run_repeats(selected, seeds, jobs=args.jobs, profile=args.profile,
                                       progress=_progress(len(selected) * len(seeds),
                                                          args.json))
    wall = time.perf_counter() - t0
    command = 'smnac bench tracking' + ''.join(
        f' --{k.replace("_", "-")}' for k in ('quick', 'held_out') if getattr(args, k)) + (
        f' --profile {args.profile}' if args.profile != 'ideal' else '') + (
        f' --plant {plant}' if plant != 'model' else '') + (
        f' --seeds {",".join(map(str, seeds))}' if seeds else '')
    text = tracking.format_report(rows, command=command, wall=wall, repeats=repeats)
    out: dict[str, Any] = {'rows': rows, 'wall_time_s': wall}
    if repeats is not None:
        out['repeats'] = repeats
    return _report(args, text, out)


def _progress(total: int, quiet: bool) -> Callable[[dict[str, Any]], None]:
    """Return a callback that prints ``[k/total] case`` to stderr per finished row."""
    done = [0]

    def progress(row: dict[str, Any]) -> None:
        done[0] += 1
        if not quiet:
            print(f'  [{done[0]:3d}/{total}] {row["case"]}', file=sys.stderr, flush=True)
    return progress


def _report(args: argparse.Namespace, text: str, data: dict[str, Any]) -> int:
    """Write ``text`` to ``--output`` if given; print ``data`` as JSON or ``text``; 0."""
    if args.output:
        Path(args.output).parent.mkdir(parents=True, exist_ok=True)
        Path(args.output).write_text(text)
    if args.json:
        import json
        json.dump(data, sys.stdout)
        sys.stdout.write('\n')
    else:
        print(text)
    return 0


def _velocity(args: argparse.Namespace) -> int:
    """Run ``smnac bench velocity``: the SMNAC under velocity sources, and the tau_m tuning."""
    from smnac_ros.bench import velocity
    plant = args.plant or 'default'
    if plant not in ('default', 'mujoco', 'all'):
        print(f'smnac bench: error: velocity --plant takes default, mujoco or all, got {plant}',
              file=sys.stderr)
        return 2
    tau = velocity.DEFAULT_TAU if args.tau is None else args.tau
    t0 = time.perf_counter()
    selected = velocity.cases(quick=args.quick, plant=plant)
    progress = _progress(len(selected), args.json)

    rows = velocity.run_matrix(selected, tau=tau, jobs=args.jobs, quick=args.quick,
                               progress=progress)
    tunings, variant = [], []
    if not args.quick:
        if not args.json:
            print('  the same without the oscillation guard ...', file=sys.stderr, flush=True)
        variant = velocity.run_matrix(selected, tau=tau, jobs=args.jobs,
                                      overrides=velocity.GUARD_OFF)
    if not (args.no_tuning or args.quick):
        if not args.json:
            print('  tuning reference_time_constant ...', file=sys.stderr, flush=True)
        tunings = [velocity.tune(jobs=args.jobs),
                   velocity.tune(jobs=args.jobs, overrides=velocity.GUARD_OFF)]
    wall = time.perf_counter() - t0
    command = 'smnac bench velocity' + (' --quick' if args.quick else '') + (
        f' --plant {plant}' if plant != 'default' else '') + (
        f' --tau {args.tau:g}' if args.tau is not None else '') + (
        ' --no-tuning' if args.no_tuning else '')
    text = velocity.format_report(rows, command=command, wall=wall, tunings=tunings, tau=tau,
                                  variant_rows=variant)
    return _report(args, text, {'rows': rows, 'tunings': tunings, 'tau': tau,
                                'wall_time_s': wall, 'misses': velocity.target_misses(rows),
                                'guard_off_rows': variant})


def _soak(args: argparse.Namespace) -> int:
    """Run ``smnac bench soak``: the soak, then the toggles; 1 when a criterion fails."""
    from smnac_ros.bench import soak
    t0 = time.perf_counter()
    cfg = soak.SoakConfig.for_hours(args.hours, seed=args.seed)
    if not args.json:
        print(f'  soak: {cfg.duration / 3600.0:g} h of sim time, {cfg.windows} windows of '
              f'{cfg.window:g} s ...', file=sys.stderr, flush=True)
    result = soak.run_soak(cfg)
    if not args.json:
        print(f'  toggles ({result.wall_time_s:.0f} s so far) ...', file=sys.stderr, flush=True)
    toggles = soak.run_toggles(soak.ToggleConfig(seed=args.seed))
    wall = time.perf_counter() - t0
    command = f'smnac bench soak --hours {args.hours:g}' + (
        f' --seed {args.seed}' if args.seed else '')
    text = soak.format_report(result, toggles, command=command, wall=wall)
    if args.output:
        Path(args.output).parent.mkdir(parents=True, exist_ok=True)
        Path(args.output).write_text(text)
    if args.json:
        import json
        json.dump({'soak': result.to_dict(), 'toggles': toggles.to_dict(), 'wall_time_s': wall,
                   'passed': result.passed and toggles.passed}, sys.stdout)
        sys.stdout.write('\n')
    else:
        print(text)
    return 0 if result.passed and toggles.passed else 1


def _chaos(args: argparse.Namespace) -> int:
    """Run ``smnac bench chaos``; 1 when a fault did not recover or a process died."""
    from smnac_ros.bench.chaos.judge import format_report
    from smnac_ros.bench.chaos.run import DEFAULT_DOMAIN, run_chaos

    domain = DEFAULT_DOMAIN if args.domain_id is None else args.domain_id

    def log(line: str) -> None:
        if not args.json:
            print(line, file=sys.stderr, flush=True)

    log(f'  chaos: {args.duration:g} s of faults, seed {args.seed}, ROS domain {domain} ...')
    result = run_chaos(duration=args.duration, seed=args.seed, domain_id=domain, log=log,
                       out=Path(args.log_dir) if args.log_dir else None)
    command = f'smnac bench chaos --duration {args.duration:g}' + (
        f' --seed {args.seed}' if args.seed else '') + (
        f' --domain-id {args.domain_id}' if args.domain_id is not None else '')
    text = format_report(result, command=command)
    if args.output:
        Path(args.output).parent.mkdir(parents=True, exist_ok=True)
        Path(args.output).write_text(text)
    tot = result['totals']
    ok = tot['recovered'] == tot['faults'] and not tot['exits']
    if args.json:
        import json
        json.dump({**result, 'passed': ok}, sys.stdout, allow_nan=False, default=str)
        sys.stdout.write('\n')
    else:
        print(text)
    return 0 if ok else 1
