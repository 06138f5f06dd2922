"""
``smnac demo``: the ROS graph of Fig. 2 as separate processes, in lockstep sim time.

The demo starts ``reference_publisher``, ``kinematic_controller``, ``smnac_controller`` and then
``pioneer_sim`` the way ``ros2 run`` would (``python -m smnac_ros.nodes.NAME --ros-args
--params-file config/NAME.yaml -p ...``), in a ROS domain of its own with localhost-only
discovery, with ``use_sim_time:=true`` everywhere and the sim publishing ``/clock`` in
lockstep (one ``--control-period`` per command). ``bag_recorder`` records every topic of the
graph into DIR/bag (``--no-record`` to skip); the sim is unpaused only once the recorder has
subscribed to the graph's topics. A monitor node in this process collects the ground truth,
the reference and the commands, turns Sw1 on at ``--switch-at`` through the
``smnac_controller/sw1`` service, shows progress, stops after ``--duration`` seconds of sim
time, shuts every process down (SIGINT, then SIGTERM, then SIGKILL; the recorder last, once it
has closed the bag) also on Ctrl-C, and writes ``summary.json`` (distance-error metrics of
:func:`smnac_ros.core.metrics.summarize`, switch time, speed-up) to DIR. Then
:func:`smnac_ros.report.make_report` writes DIR/report from the bag alone (``summary.json``
and the figures), over the same span of sim time, and the demo prints both.

This module is the command: its options, progress and printing. The graph, its processes,
the monitor, readiness and the run are :mod:`smnac_ros.graph` (:func:`~smnac_ros.graph.run.
run_graph`, :func:`~smnac_ros.graph.run.run_metrics`); the default scenario is
:mod:`smnac_ros.graph.defaults`. After the graph has run, the demo runs the same scenario
offline with the core (:func:`~smnac_ros.graph.run.frozen_metrics`) with the adaptation
frozen, and puts ``frozen_rms_error_after_switch_m`` and ``frozen_steady_rms_error_m`` next to
the graph's own numbers: what the learning bought.

``--source teleop`` runs smnac_controller as a dynamic layer under a teleop-like source
instead (:mod:`smnac_ros.graph.teleop`): pioneer_sim in real time at 10 Hz odometry with a
payload (theta1, theta2 x ``--load-factor``, default 2) and smnac_controller with
``velocity_source:=twist``; this process publishes key presses at 10 Hz, a ramp at 20 Hz and
presses at 5 Hz (:data:`~smnac_ros.core.source_profiles.TELEOP`) as Twist on
``velocity_reference``, switches Sw1 on at ``--switch-at`` (default 24 s of 48 s), prints the
velocity error (RMS of u - u_ref, omega - omega_ref against the source) of the base alone and
with the SMNAC, and writes DIR/summary.json and DIR/report/velocity_tracking.png (no bag).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import json
from pathlib import Path
import signal
import sys
import time
from typing import Any

from smnac_ros.cli.types import finite
from smnac_ros.core.config import load_params
from smnac_ros.core.drive import check_control_period
from smnac_ros.core.errors import ConfigError, SmnacError
from smnac_ros.core.model import parse_theta, ROBOTS
from smnac_ros.core.source_profiles import TELEOP
from smnac_ros.core.stamps import NS
from smnac_ros.core.trajectory import TRAJECTORIES
from smnac_ros.graph import (
    DEFAULT_CONTROL_PERIOD,
    default_domain_id,
    DEFAULT_DURATION,
    DEFAULT_LOAD_CHANGE_TIME,
    DEFAULT_LOAD_FACTOR,
    DEFAULT_ROBOT,
    DEFAULT_SWITCH_AT,
    DEFAULT_TIME_SCALE,
    DemoError,
    DOMAIN_IDS,
    frozen_metrics,
    GraphConfig,
    GraphRun,
    recorder_process,
    run_graph,
    run_metrics,
    STOP,
)

__all__ = ['add_parser', 'run', 'report_step']

#: the period of the teleop profile (s)
TELEOP_PERIOD = TELEOP.period
#: ``--source teleop``: four cycles of the teleop profile, Sw1 on after two (s)
TELEOP_DURATION = 4 * TELEOP_PERIOD
TELEOP_SWITCH_AT = 2 * TELEOP_PERIOD
#: ``--source teleop``: the payload's default factor on theta1, theta2 (from the start)
TELEOP_LOAD_FACTOR = 2.0


def _control_period_limits() -> tuple[float, float]:
    """Return the range of pioneer_sim's ``control_period`` (its parameter table)."""
    from smnac_ros.nodes.pioneer_sim import parameter_table

    row = next(p for p in parameter_table('ideal') if p.name == 'control_period')
    low, high = row.limits or (0.0, float('inf'))
    return float(low), float(high)


# -- the command -----------------------------------------------------------------------------


def add_parser(subparsers: Any) -> None:
    """Register ``smnac demo`` and its options."""
    p = subparsers.add_parser(
        'demo', help='run the ROS graph (sim, reference, controllers) with Sw1 switched on',
        description='Start pioneer_sim, reference_publisher, kinematic_controller, '
                    'smnac_controller and bag_recorder as separate processes in an isolated '
                    'ROS domain, in lockstep sim time; switch Sw1 on through its service; '
                    'print the tracking error before and after the switch, and the same '
                    'scenario run offline with the adaptation frozen; leave summary.json, '
                    'the bag (DIR/bag) and its report (DIR/report: summary.json, figures). '
                    f'Default: the nominal Pioneer 2DX (what the SMNAC believes) picks up a '
                    f'payload at {DEFAULT_LOAD_CHANGE_TIME:g} s, after Sw1 '
                    f'({DEFAULT_SWITCH_AT:g} s).')
    p.add_argument('--duration', type=finite, default=None, metavar='S',
                   help=f'sim-time seconds to run (default {DEFAULT_DURATION:g}: two laps of '
                        'the figure eight; with --trajectory-bag: the recorded reference)')
    p.add_argument('--switch-at', type=finite, default=None, metavar='S',
                   help=f'sim time at which Sw1 goes on (default {DEFAULT_SWITCH_AT:g}; '
                        f'--source teleop: {TELEOP_SWITCH_AT:g}; 0: on from the start)')
    p.add_argument('--source', choices=('kinematic', 'teleop'), default='kinematic',
                   help='kinematic (default: the graph of Fig. 2 in lockstep) or teleop: '
                        'smnac_controller (velocity_source twist) under teleop-like key '
                        'presses and a ramp published as Twist, in real time, on a loaded '
                        'robot; it uses --duration (default '
                        f'{TELEOP_DURATION:g}), --switch-at, --output, --robot-theta, '
                        '--load-factor (default 2), --domain-id (0..232), --timeout')
    p.add_argument('--output', default='out/demo', metavar='DIR',
                   help='directory for summary.json, bag/, report/ and the logs of the nodes '
                        '(default out/demo)')
    p.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap',
                   help='storage format of DIR/bag (default mcap)')
    p.add_argument('--record', action=argparse.BooleanOptionalAction, default=True,
                   help='record every topic into DIR/bag with bag_recorder and write the '
                        'report DIR/report from it (default: yes; --no-record: neither)')
    p.add_argument('--robot-theta', default=DEFAULT_ROBOT, metavar='T1,...,T6',
                   help='the simulated robot (before a payload change): six numbers or one of '
                        + ', '.join(sorted(ROBOTS))
                        + f' (default {DEFAULT_ROBOT}, what the controller believes)')
    src = p.add_mutually_exclusive_group()
    src.add_argument('--trajectory', choices=sorted(TRAJECTORIES), default='figure8',
                     help='reference of point h (default figure8)')
    src.add_argument('--trajectory-bag', default=None, metavar='BAG',
                     help='replay the reference_trajectory recorded in this bag (e.g. a real '
                          "robot's run) from time zero")
    p.add_argument('--time-scale', type=finite, default=None, metavar='K',
                   help=f'run the trajectory K times faster (default {DEFAULT_TIME_SCALE:g}; '
                        'a recorded reference: 1, as recorded; excitation: 1, as designed)')
    p.add_argument('--control-period', type=finite, default=DEFAULT_CONTROL_PERIOD,
                   metavar='S', help='lockstep step and control period (default '
                                     f'{DEFAULT_CONTROL_PERIOD:g} s, a real Pioneer)')
    load = p.add_mutually_exclusive_group()
    load.add_argument('--load-change-time', type=finite, default=DEFAULT_LOAD_CHANGE_TIME,
                      metavar='S', help='the robot picks up a payload (theta1, theta2 times '
                                        '--load-factor) at this sim time (default '
                                        f'{DEFAULT_LOAD_CHANGE_TIME:g}; < 0: never)')
    load.add_argument('--no-load-change', action='store_true',
                      help='no payload change: the robot keeps --robot-theta all the way')
    p.add_argument('--load-factor', type=finite, default=None, metavar='K',
                   help='the payload multiplies theta1 and theta2 by K (default '
                        f'{DEFAULT_LOAD_FACTOR:g})')
    p.add_argument('--profile', choices=('ideal', 'pioneer2dx_real'), default='ideal',
                   help='odometry of the simulated robot (default ideal)')
    p.add_argument('--domain-id', type=int, default=None, metavar='N',
                   help=f'ROS domain of the graph, {DOMAIN_IDS[0]}..{DOMAIN_IDS[-1]} '
                        '(default: 90-99 from the process id)')
    p.add_argument('--timeout', type=finite, default=None, metavar='S',
                   help='give up after this many wall seconds (default: 60 + the duration)')
    p.set_defaults(func=run)


@dataclass
class _Options:
    cfg: GraphConfig
    duration: float
    switch_at: float
    domain_id: int
    output: Path
    timeout: float


def _options(args: argparse.Namespace) -> _Options:
    """Validate the options; ConfigError (BagError for --trajectory-bag) names the bad one."""
    if args.switch_at is None:
        args.switch_at = DEFAULT_SWITCH_AT
    if args.load_factor is None:
        args.load_factor = DEFAULT_LOAD_FACTOR
    if args.time_scale is None:  # a recording and the excitation run as they are
        args.time_scale = (1.0 if args.trajectory_bag or args.trajectory == 'excitation'
                           else DEFAULT_TIME_SCALE)
    if not 0.01 <= args.time_scale <= 100.0:
        raise ConfigError(f'--time-scale must be in [0.01, 100], got {args.time_scale:g}')
    duration = args.duration
    if args.trajectory_bag:
        # read it here: a bad bag is one line before any process starts
        from smnac_ros.bag.reference import load_reference
        recorded = load_reference(args.trajectory_bag, time_scale=args.time_scale)
        if duration is None:
            duration = recorded.duration
    duration = DEFAULT_DURATION if duration is None else duration
    if not duration > 0.0:
        raise ConfigError(f'--duration must be > 0 s, got {duration:g}')
    if not 0.0 <= args.switch_at < duration:
        raise ConfigError(f'--switch-at must be in [0, --duration), got {args.switch_at:g}'
                          + (f' (--duration {duration:g} s)' if args.duration is None else ''))
    low, high = _control_period_limits()
    if not low <= args.control_period <= high:
        raise ConfigError(f'--control-period must be in [{low:g}, {high:g}] s (pioneer_sim '
                          f'control_period), got {args.control_period:g}')
    load_change = None if args.no_load_change or args.load_change_time < 0.0 else float(
        args.load_change_time)
    if not 0.0 < args.load_factor <= 100.0:
        raise ConfigError(f'--load-factor must be > 0 (and <= 100), got {args.load_factor:g}')
    domain = default_domain_id() if args.domain_id is None else args.domain_id
    if domain not in DOMAIN_IDS:
        raise ConfigError(f'--domain-id must be in {DOMAIN_IDS[0]}..{DOMAIN_IDS[-1]}, got '
                          f'{domain}')
    theta = parse_theta(args.robot_theta, '--robot-theta')
    check_control_period(args.profile, args.control_period, '--control-period', '--profile')
    timeout = args.timeout if args.timeout is not None else 60.0 + duration
    if not timeout > 0.0:
        raise ConfigError(f'--timeout must be > 0 s, got {timeout:g}')
    cfg = GraphConfig(control_period=float(args.control_period), robot_theta=theta,
                      trajectory='bag' if args.trajectory_bag else args.trajectory,
                      trajectory_bag=args.trajectory_bag or '',
                      time_scale=float(args.time_scale),
                      load_change_time=load_change, load_factor=float(args.load_factor),
                      profile=args.profile)
    return _Options(cfg, float(duration), float(args.switch_at), domain,
                    Path(args.output), float(timeout))


class _Progress:
    """A progress bar on a terminal, else a line every 10 s of sim time."""

    def __init__(self, duration: float, stream: Any = None) -> None:
        self.duration = duration
        self.stream = stream or sys.stdout
        self.tty = self.stream.isatty()
        self._next = 10.0
        self._wall0: float | None = None
        self._shown = -1.0

    def __call__(self, t: float) -> None:
        if t < 0.0 or t == self._shown:
            return
        self._shown = t
        if self._wall0 is None:
            self._wall0 = time.monotonic()
        speed = t / max(time.monotonic() - self._wall0, 1e-9)
        if self.tty:
            frac = min(max(t / self.duration, 0.0), 1.0)
            bar = '#' * int(30 * frac)
            self.stream.write(f'\r  [{bar:<30}] t = {t:6.1f} / {self.duration:g} s sim  '
                              f'({speed:4.1f}x real time)')
            self.stream.flush()
        elif t >= self._next:
            print(f'  t = {t:6.1f} s of {self.duration:g} s  ({speed:.1f}x real time)',
                  file=self.stream, flush=True)
            while self._next <= t:
                self._next += 10.0

    def done(self) -> None:
        if self.tty:
            self.stream.write('\n')


def _request_stop(signum: int, frame: Any) -> None:
    STOP.set()


def _run_teleop(args: argparse.Namespace) -> int:
    """``smnac demo --source teleop``: run, print and write what the module doc says."""
    from smnac_ros.graph.teleop import run_teleop, teleop_summary

    if args.trajectory_bag or args.profile != 'ideal':
        raise ConfigError('--source teleop takes no --trajectory-bag or --profile (its robot '
                          'gives ideal odometry at 10 Hz)')
    duration = TELEOP_DURATION if args.duration is None else float(args.duration)
    switch_at = TELEOP_SWITCH_AT if args.switch_at is None else float(args.switch_at)
    factor = TELEOP_LOAD_FACTOR if args.load_factor is None else float(args.load_factor)
    if not duration > 0.0:
        raise ConfigError(f'--duration must be > 0 s, got {duration:g}')
    if not 0.0 <= switch_at < duration:
        raise ConfigError(f'--switch-at must be in [0, --duration), got {switch_at:g}')
    if not 0.0 < factor <= 100.0:
        raise ConfigError(f'--load-factor must be > 0 (and <= 100), got {factor:g}')
    domain = default_domain_id() if args.domain_id is None else args.domain_id
    if not 0 <= domain <= 232:  # as smnac switch: 102..232 work, ports may meet ephemeral ones
        raise ConfigError(f'--domain-id must be in 0..232, got {domain}')
    robot = parse_theta(args.robot_theta, '--robot-theta').loaded(factor)
    timeout = args.timeout if args.timeout is not None else 60.0 + duration
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    print(f'smnac demo --source teleop: ROS domain {domain} (localhost only), real time; '
          f'pioneer_sim at 10 Hz odometry carrying a payload (theta1, theta2 x{factor:g}); '
          'teleop-like key presses at 10 Hz, a ramp at 20 Hz, presses at 5 Hz as Twist on '
          'velocity_reference; smnac_controller velocity_source twist; Sw1 on at '
          f'{switch_at:g} s, {duration:g} s in all; logs in {out / "logs"}', flush=True)
    STOP.clear()
    previous = {sig: signal.signal(sig, _request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    progress = _Progress(duration)
    try:
        res = run_teleop(robot, domain, duration, switch_at,
                         log_dir=out / 'logs', timeout=timeout, progress=progress)
    finally:
        progress.done()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    summary = teleop_summary(res, duration, TELEOP_PERIOD)
    summary.update({'source': 'teleop', 'robot_theta': list(robot.as_tuple()),
                    'load_factor': factor, 'domain_id': domain})
    figure = out / 'report' / 'velocity_tracking.png'
    _teleop_figure(res, summary, figure)
    summary['report_figures'] = [str(figure)]
    (out / 'summary.json').write_text(json.dumps(summary, indent=1) + '\n')
    _print_teleop(summary, out)
    return 0


def _teleop_figure(res: Any, summary: dict[str, Any], path: Path) -> None:
    """Draw the teleop run's velocities in the summary's windows (report.plots)."""
    import numpy as np

    from smnac_ros.report.plots import write_velocity_figure

    windows = {}
    if 'smnac_window_s' in summary:
        windows['base alone (Sw1 off)'] = tuple(summary['base_alone_window_s'])
        windows['with the SMNAC (Sw1 on)'] = tuple(summary['smnac_window_s'])
    else:
        windows['base alone (Sw1 off)'] = tuple(summary['base_alone_window_s'])
    write_velocity_figure(np.array(res.odom).reshape(-1, 3), np.array(res.sent).reshape(-1, 3),
                          np.array(res.cmds).reshape(-1, 3), windows, path,
                          summary.get('switch_time_s'))


def _print_teleop(s: dict[str, Any], out: Path) -> None:
    def window(name: str) -> str:
        a, b = s[f'{name}_window_s']
        return (f'{s[f"{name}_rms_u_error_m_s"]:.4f} m/s, '
                f'{s[f"{name}_rms_omega_error_rad_s"]:.4f} rad/s ({a:g}-{b:g} s)')

    if s.get('switch_time_s') is not None:
        print(f'  Sw1 on at t = {s["switch_time_s"]:.2f} s: {s["switch_response"]}')
    line = f'  velocity error RMS (u, omega) against the source: base alone {window("base_alone")}'
    if 'smnac_window_s' in s:
        line += (f'; with the SMNAC {window("smnac")}: {s["ratio_u"]:.2f}x, '
                 f'{s["ratio_omega"]:.2f}x')
    print(line)
    print(f'  {s["commands"]} commands, every one within the speed limits and finite: '
          f'{"yes" if s["commands_within_limits"] else "NO"}; oscillation guard back-offs '
          f'{s["backoffs"]}, rejected references {s["rejected_velocity_references"]}')
    print(f'  wrote {out / "summary.json"}, {", ".join(s["report_figures"])}')


#: what the report (from the bag) and the demo (from what the monitor received) must agree on
REPORT_KEYS = ('rms_error_before_switch_m', 'rms_error_after_switch_m', 'rms_error_m',
               'max_error_m', 'iae_m_s', 'control_effort', 'switch_time_s')


def report_step(out: Path, summary: dict[str, Any], a: float, start: float | None = None,
                until: float | None = None) -> dict[str, Any]:
    """
    Write DIR/report from DIR/bag alone (:func:`smnac_ros.report.make_report`); return it.

    ``start`` / ``until`` (s of sim time) cut the bag to the demo's span (the recorder keeps
    recording the few steps the sim takes before it is stopped). Adds to ``summary`` where
    the report is, its figures, and ``report_max_abs_difference``: the largest difference
    between the report's and the demo's :data:`REPORT_KEYS`.
    """
    from smnac_ros.report import make_report

    wall0 = time.monotonic()
    report = make_report(out / 'bag', out / 'report', a, start=start, until=until)
    diffs = [abs(report[k] - summary[k]) for k in REPORT_KEYS
             if report.get(k) is not None and summary.get(k) is not None]
    summary.update({'report': str(out / 'report'), 'report_figures': report.get('figures', []),
                    'report_max_abs_difference': max(diffs) if diffs else None,
                    'report_wall_time_s': round(time.monotonic() - wall0, 3)})
    summary.update({f'report_{k}': report.get(k) for k in (
        'rms_error_before_switch_m', 'rms_error_after_switch_m', 'max_error_m',
        'windowed_rms_after_switch_m', 'true_theta_change_times_s')})
    return report


def _check_bag(out: Path, res: GraphRun, log_dir: Path) -> None:
    """Raise DemoError unless bag_recorder exited cleanly and the bag is closed."""
    rc = res.exit_codes.get('bag_recorder')
    if rc != 0 or not (out / 'bag' / 'metadata.yaml').is_file():
        raise DemoError(f'bag_recorder did not close {out / "bag"} (exit code {rc}); see '
                        f'{log_dir / "bag_recorder.log"}')


def run(args: argparse.Namespace) -> int:
    """Run the demo; return 0 when the run completed (and its bag and report were written)."""
    if args.source == 'teleop':
        return _run_teleop(args)
    opt = _options(args)
    out = opt.output
    if args.record and (out / 'bag').exists():
        raise ConfigError(f'{out / "bag"} exists (an earlier demo?): remove it, give another '
                          '--output, or --no-record')
    out.mkdir(parents=True, exist_ok=True)
    a = float(load_params('pioneer_sim').get('a', 0.2))
    blend = float(load_params('smnac_controller').get('switch_blend_time', 1.0))
    extra = []
    if args.record:
        extra.append(recorder_process(out / 'bag', args.storage))
    source = (f'the reference recorded in {opt.cfg.trajectory_bag}' if opt.cfg.trajectory_bag
              else opt.cfg.trajectory)
    print(f'smnac demo: ROS domain {opt.domain_id} (localhost only), lockstep sim time at '
          f'{opt.cfg.control_period:g} s, {source}, Sw1 on at {opt.switch_at:g} s, '
          f'{_payload_text(opt)}, {opt.duration:g} s in all; '
          + (f'recording every topic to {out / "bag"} ({args.storage}); ' if args.record
             else '')
          + f'logs in {out / "logs"}\n  (to switch by hand: ROS_DOMAIN_ID={opt.domain_id} '
          'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST smnac switch off)', flush=True)
    STOP.clear()
    previous = {sig: signal.signal(sig, _request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    progress = _Progress(opt.duration)
    try:
        res = run_graph(opt.cfg, opt.domain_id, opt.duration, opt.switch_at,
                        log_dir=out / 'logs', extra=extra, timeout=opt.timeout,
                        progress=progress)
    except KeyboardInterrupt:
        progress.done()
        if args.record and (out / 'bag' / 'metadata.yaml').is_file():
            print(f'  the run so far is in {out / "bag"} (smnac report {out / "bag"})',
                  file=sys.stderr)
        raise
    finally:
        progress.done()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    monitor = res.monitor
    t_sw = monitor.switch_time()
    summary: dict[str, Any] = run_metrics(monitor, a, opt.duration, t_sw, blend)
    summary = _with_frozen(summary, frozen_metrics(opt.cfg, opt.duration, opt.switch_at))
    if opt.cfg.profile != 'ideal':
        summary['frozen_scenario'] += f' under the odometry profile {opt.cfg.profile}'
    summary.update({
        'switch_time_s': t_sw, 'requested_switch_time_s': opt.switch_at,
        'switch_response': res.switch_response,
        'expected_samples': int(round(opt.duration / opt.cfg.control_period)) + 1,
        'wall_time_s': round(res.wall_time_s, 3),
        'total_wall_time_s': round(res.total_wall_time_s, 3),
        'speedup': round(res.speedup, 2),
        'robot_theta': list(opt.cfg.robot_theta.as_tuple()),
        'control_period_s': opt.cfg.control_period, 'trajectory': opt.cfg.trajectory,
        'trajectory_bag': opt.cfg.trajectory_bag or None,
        'time_scale': opt.cfg.time_scale, 'profile': opt.cfg.profile,
        'load_change_time_s': opt.cfg.load_change_time,
        'load_factor': opt.cfg.load_factor if opt.cfg.load_change_time is not None else None,
        'domain_id': opt.domain_id})
    error = None
    if args.record:
        summary['bag'] = str(out / 'bag')
        first = min(monitor.truth) / NS
        try:
            _check_bag(out, res, out / 'logs')
            report_step(out, summary, a, start=first, until=first + opt.duration)
        except SmnacError as exc:
            error = exc
            summary['report_error'] = str(exc)
    (out / 'summary.json').write_text(json.dumps(summary, indent=1) + '\n')
    _print_summary(summary, out)
    if error is not None:
        raise error
    return 0


def _payload_text(opt: _Options) -> str:
    """Return what the header line says about the payload change."""
    t = opt.cfg.load_change_time
    if t is None:
        return 'no payload change'
    if t >= opt.duration:
        return f'payload at {t:g} s (after the end: no change in this run)'
    return f'payload picked up at {t:g} s (theta1, theta2 x{opt.cfg.load_factor:g})'


#: what the offline run with the adaptation frozen adds to summary.json, from its metrics
FROZEN_KEYS = {'frozen_rms_error_after_switch_m': 'rms_error_after_switch_m',
               'frozen_steady_rms_error_m': 'steady_rms_error_m'}


def _with_frozen(summary: dict[str, Any], frozen: dict[str, Any]) -> dict[str, Any]:
    """Return ``summary`` with the frozen run's :data:`FROZEN_KEYS` next to their own keys."""
    out: dict[str, Any] = {}
    after = {own: key for key, own in FROZEN_KEYS.items()}
    for k, v in summary.items():
        out[k] = v
        if k in after:
            out[after[k]] = frozen.get(k)
    for key, own in FROZEN_KEYS.items():
        out.setdefault(key, frozen.get(own))
    out['frozen_finite'] = bool(frozen.get('finite', True))
    out['frozen_wall_time_s'] = frozen.get('wall_time_s')
    out['frozen_scenario'] = ('the same scenario run offline by the core '
                              '(smnac_ros.core.loop.simulate, same seed) with adapt=False')
    return out


def _print_summary(s: dict[str, Any], out: Path) -> None:
    def mm(v: Any) -> str:
        return '-' if v is None else f'{1000.0 * v:.2f} mm'

    def mm3(v: Any) -> str:
        return '-' if v is None else f'{1000.0 * v:.3g} mm'

    def vs(key: str, frozen: str) -> str:
        a, b = s.get(key), s.get(frozen)
        ratio = f', {a / b:.2f}x' if a is not None and b else ''
        return f'{mm3(a)} adapting, {mm3(b)} frozen{ratio}'

    sw = s['switch_time_s']
    step = s['command_step_at_switch']
    print(f'  Sw1 on at t = {sw if sw is not None else "-"} s: {s["switch_response"]}')
    print(f'  distance error RMS before Sw1 {mm(s["rms_error_before_switch_m"])}, after '
          f'{mm(s["rms_error_after_switch_m"])}; max {mm(s["max_error_m"])}; command step at '
          f'Sw1 {"-" if step is None else f"{step:.4f}"}')
    print(f'  after Sw1: {vs("rms_error_after_switch_m", "frozen_rms_error_after_switch_m")}; '
          f'steady (final half): {vs("steady_rms_error_m", "frozen_steady_rms_error_m")} '
          '(frozen: the same scenario offline, adaptation off'
          + ('' if s.get('profile', 'ideal') == 'ideal' else
             f', under the odometry profile {s["profile"]}') + ')')
    print(f'  {s["duration_s"]:g} s of sim time in {s["wall_time_s"]:g} s of wall time: '
          f'{s["speedup"]}x real time ({s["samples"]} of {s["expected_samples"]} samples; '
          f'{s["total_wall_time_s"]:g} s with start and stop)')
    if s.get('report'):
        print(f'  report from the bag alone ({s["report_wall_time_s"]:g} s): RMS before Sw1 '
              f'{mm(s["report_rms_error_before_switch_m"])}, after '
              f'{mm(s["report_rms_error_after_switch_m"])} (largest difference from the demo: '
              f'{s["report_max_abs_difference"]:.1e}); figures in {s["report"]}: '
              + ', '.join(s['report_figures']))
        windows = s.get('report_windowed_rms_after_switch_m') or []
        changes = s.get('report_true_theta_change_times_s') or []
        if windows:
            span = windows[0][1] - windows[0][0]
            print(f'  RMS error in {span:g} s windows after Sw1 (mm): '
                  + ' '.join(f'{1000.0 * w[2]:.3g}' for w in windows)
                  + (f'; the true theta changed at {", ".join(f"{c:g}" for c in changes)} s'
                     if changes else ''))
    print(f'  wrote {out / "summary.json"}' + (f', {s["bag"]}' if s.get('bag') else '')
          + (f', {s["report"]}' if s.get('report') else ''))
