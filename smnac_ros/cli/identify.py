"""
``smnac identify``: theta of Eq. 2 from any recorded run (a rosbag2 bag, MCAP or sqlite3).

Reads ``nav_msgs/Odometry`` (``twist.twist.linear.x``, ``angular.z``, timed by the header
stamp) and the velocity command (``geometry_msgs/TwistStamped`` by its header, a plain ``Twist``
by its receive time), fits theta by :func:`smnac_ros.core.identify.identify`, prints it with its
standard errors, where the base was acceleration-limited and the verdict (usable or not, and
why), and writes a ROS 2 parameter file for the controllers and the simulator: the verdict goes
with it (``identification_verdict``; smnac_controller refuses an unusable model unless
``accept_unusable_model``). Exit 0 with a usable model, 1 with an unusable one (the file, if
asked for, is written and marked), 2 on an error. ``--excitation`` without a bag prints the
time scale of the excitation reference within ``--max-linear-accel``, ``--max-angular-accel``.
"""

from __future__ import annotations

import argparse
from datetime import datetime, timezone
import json
import math
from pathlib import Path
import sys
from typing import Any

import numpy as np

from smnac_ros.cli.types import non_negative, positive
from smnac_ros.core.errors import BagError, ConfigError, IdentificationError
from smnac_ros.core.identify import (
    DEFAULT_FILTER_TIME_CONSTANT, DEFAULT_MAX_GAP, Identification, identify, MAX_DELAY)
from smnac_ros.core.stamps import seconds, stamp_ns
from smnac_ros.core.trajectory import EXCITATION_DURATION, excitation_time_scale

__all__ = ['add_parser', 'run', 'load_identification_data', 'write_params']

ODOM_TYPE = 'nav_msgs/msg/Odometry'
CMD_TYPES = ('geometry_msgs/msg/Twist', 'geometry_msgs/msg/TwistStamped')


def _limits(text: str) -> tuple[float, float] | None:
    if text.strip().lower() in ('none', 'off', ''):
        return None
    parts = [p for p in text.replace(' ', ',').split(',') if p]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f'needs U_MAX,OMEGA_MAX or none, got {text!r}') from None
    if len(values) != 2 or not all(math.isfinite(v) and v > 0 for v in values):
        raise argparse.ArgumentTypeError(f'needs two positive numbers U_MAX,OMEGA_MAX, '
                                         f'got {text!r}')
    return values  # type: ignore[return-value]


def add_parser(subparsers: Any) -> None:
    """Register ``smnac identify`` and its options."""
    p = subparsers.add_parser(
        'identify', help='estimate theta of Eq. 2 from a recorded run (rosbag2 bag)',
        description='Fit the dynamic parameters theta1..theta6 of Eq. 2 to the odometry and '
                    'velocity commands of a recorded run (least squares on the state-variable-'
                    'filtered regression); print them with standard errors and warnings, and '
                    'optionally write a parameter file for smnac_controller and pioneer_sim. '
                    'Record the run with reference_publisher trajectory:=excitation.')
    p.add_argument('bag', metavar='BAG', nargs='?', default=None,
                   help='rosbag2 bag directory (MCAP or sqlite3); not needed with --excitation')
    p.add_argument('--namespace', default='', metavar='NS',
                   help='namespace of relative topic names, e.g. /robot1')
    p.add_argument('--odom', default='odom', metavar='TOPIC',
                   help='nav_msgs/Odometry topic (default odom)')
    p.add_argument('--cmd', default='cmd_vel', metavar='TOPIC',
                   help='velocity command topic, Twist or TwistStamped (default cmd_vel)')
    p.add_argument('--start', type=non_negative, default=0.0, metavar='S',
                   help='use the run from S seconds after its first odometry message')
    p.add_argument('--until', type=positive, default=None, metavar='S',
                   help='use the run up to S seconds after its first odometry message')
    d = p.add_mutually_exclusive_group()
    d.add_argument('--delay', type=non_negative, default=0.0, metavar='S',
                   help='transport delay from a command to the servos (default 0 s)')
    d.add_argument('--estimate-delay', action='store_true',
                   help='estimate the delay (grid search over 0..--max-delay); an estimate at '
                        'the upper end of the grid makes the model unusable')
    p.add_argument('--max-delay', type=positive, default=MAX_DELAY, metavar='S',
                   help=f'upper end of the delay search (default {MAX_DELAY:g} s)')
    p.add_argument('--max-linear-accel', type=positive, default=None, metavar='A',
                   help="the base's linear acceleration limit (m/s^2, e.g. the firmware's "
                        'TransAccel) if known: the stretches where a ramp of it engages are '
                        'left out (default: estimated from the run); with --excitation, the '
                        'limit the excitation reference respects')
    p.add_argument('--max-angular-accel', type=positive, default=None, metavar='A',
                   help='the same for the angular acceleration (rad/s^2, e.g. RotAccel)')
    p.add_argument('--keep-limited', action='store_true',
                   help='do not look for acceleration-limited stretches: fit the whole run')
    p.add_argument('--excitation', action='store_true',
                   help='print the time scale and length of the excitation reference within '
                        '--max-linear-accel and --max-angular-accel (no bag needed)')
    p.add_argument('--limits', type=_limits, default='0.75,1.75', metavar='U,W',
                   help='speed limits of the robot (m/s, rad/s): commands at them are '
                        'skipped (default 0.75,1.75, as the controllers; none: keep all)')
    p.add_argument('--max-gap', type=positive, default=DEFAULT_MAX_GAP, metavar='S',
                   help='a command older than this is stale (the driver stops the robot), an '
                        f'odometry gap longer than this splits the run (default '
                        f'{DEFAULT_MAX_GAP:g} s, the timeouts of the controllers)')
    p.add_argument('--filter-time-constant', type=positive,
                   default=DEFAULT_FILTER_TIME_CONSTANT, metavar='S',
                   help='time constant of the filter on both sides of the regression '
                        f'(default {DEFAULT_FILTER_TIME_CONSTANT:g} s)')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.add_argument('--output', default=None, metavar='FILE.yaml',
                   help='write a ROS 2 parameter file: nominal_theta for smnac_controller, '
                        'theta for pioneer_sim (for --params-file and --ros-args '
                        '--params-file)')
    p.set_defaults(func=run)


def _topic(name: str, namespace: str) -> str:
    if name.startswith('/'):
        return name
    ns = namespace.strip('/')
    return f'/{ns}/{name}' if ns else f'/{name}'


def load_identification_data(bag: str | Path, odom: str = '/odom', cmd: str = '/cmd_vel'
                             ) -> tuple[np.ndarray, np.ndarray, str]:
    """
    Return odometry ``(N, 3)`` rows ``t, u, omega`` and commands ``(M, 3)`` ``t, u1, u2``.

    Times in seconds on the bag's clock; the third value names how the command is timed.

    Raises
    ------
    BagError
        the bag is unreadable, a topic is missing or has another type, or holds no message.

    """
    from smnac_ros.bag.reader import open_bag

    with open_bag(bag) as opened:  # one open: the summary and the messages
        info = opened.info
        for name, types in ((odom, (ODOM_TYPE,)), (cmd, CMD_TYPES)):
            meta = info.topics.get(name)
            if meta is None:
                raise BagError(f'{info.path}: no topic {name} in the bag (it has: '
                               f'{", ".join(sorted(info.topics)) or "no topics"}; see --odom, '
                               '--cmd, --namespace)')
            if meta.msgtype not in types:
                raise BagError(f'{info.path}: topic {name} has type {meta.msgtype}, expected '
                               f'{" or ".join(types)}')
            if meta.message_count == 0:
                raise BagError(f'{info.path}: no message on {name}')
        msgs = opened.read_messages([odom, cmd])
    stamped = info.topics[cmd].msgtype.endswith('TwistStamped')
    rows = []
    for _, m in msgs[odom]:
        v, s = m['twist']['twist'], m['header']['stamp']
        rows.append((seconds(stamp_ns(s['sec'], s['nanosec'])), float(v['linear']['x']),
                     float(v['angular']['z'])))
    crow = []
    for receive_ns, m in msgs[cmd]:
        tw = m['twist'] if stamped else m
        s = m['header']['stamp'] if stamped else None
        t = seconds(stamp_ns(s['sec'], s['nanosec']) if s is not None else receive_ns)
        crow.append((t, float(tw['linear']['x']), float(tw['angular']['z'])))
    timing = 'header stamps (TwistStamped)' if stamped else 'receive times (Twist)'
    return np.array(rows).reshape(-1, 3), np.array(crow).reshape(-1, 3), timing


def _yaml_list(values: Any) -> str:
    return '[' + ', '.join(repr(float(v)) for v in values) + ']'


def verdict_text(res: Identification) -> str:
    """Return the ``identification_verdict`` of ``res``: ``usable: ...`` or ``unusable: ...``."""
    return res.summary


def write_params(path: str | Path, res: Identification, source: str = '') -> Path:
    """
    Write ``res`` as a ROS 2 parameter file (``nominal_theta`` and the sim's ``theta``).

    The verdict goes with the model: ``identification_verdict`` for smnac_controller (which
    refuses a model marked ``unusable`` unless ``accept_unusable_model``), and the figures in
    a ``smnac_identify`` section (no node reads it; for the recipe's next step and scripts).
    What the run says about the base beyond Eq. 2 goes to the nodes too: the odometry's noise
    as smnac_controller's ``velocity_noise``, and the acceleration limits it found (or was
    given) as its ``max_linear_acceleration`` / ``max_angular_acceleration`` (the command shaped
    within them, learning from what the base executes) and pioneer_sim's firmware ramp, and
    a given delay (``--delay``, the link's) as its ``transport_delay``. Not an estimated one:
    the estimate takes in the base's own lag (on the P-only MuJoCo base, which has no link
    delay, 54-75 ms; told it, the identified model's tracking got worse, 1.24-1.40 -> 1.20-1.78
    mm), and the SMNAC models that lag already.
    """
    path = Path(path)
    theta = _yaml_list(res.theta.as_tuple())
    se = ', '.join(f'{v:.2g}' for v in res.std_error)
    when = datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
    fast = [c for c, f in zip(('theta1', 'theta2'), res.follows_within_period) if f]
    figures = {
        'usable': res.usable,
        'dynamic_compensation_needed': res.dynamic_compensation_needed,
        'reasons': '; '.join(res.reasons) or 'none',
        'delay_s': res.delay_s,
        'delay_at_edge': res.delay_at_edge or 'no',
        'odometry_period_s': res.odometry_period_s,
        'odometry_noise': list(res.odometry_noise),
        'output_error_rms': list(res.output_error_rms),
        'explained_ratio': list(res.explained_ratio),
        'limited_share': list(res.limited_share),
        'speed_limited_share': list(res.speed_limited_share),
        'time_constant_upper_s': [max(v, 0.0) for v in res.time_constant_upper],
        'well_determined': ', '.join(res.well_determined) or 'none',
    }
    for name, value in zip(('linear_acceleration_limit', 'angular_acceleration_limit'),
                           res.accel_limits):
        if value is not None:
            figures[name] = value
    if res.excitation_time_scale is not None:
        figures['excitation_time_scale'] = res.excitation_time_scale

    def yaml_value(v: Any) -> str:
        if isinstance(v, bool):
            return 'true' if v else 'false'
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return _yaml_list(v)
        return repr(float(v))

    text = (
        f'# theta1..theta6 of Eq. 2, identified by smnac identify {source} ({when}):\n'
        f'#   {res.samples} samples, {res.duration_s:g} s in {res.segments} stretch(es), '
        f'delay {res.delay_s:.3f} s\n'
        f'#   standard errors [{se}], residual RMS {res.residual_rms[0]:.3g} m/s, '
        f'{res.residual_rms[1]:.3g} rad/s\n'
        f'#   verdict: {res.summary}\n'
        + ''.join(f'#   warning: {w}\n' for w in res.warnings)
        + (f'#   {" and ".join(fast)} = the damping term times one odometry period '
           f'({res.odometry_period_s:.3g} s): the base follows within it (fit: '
           + ', '.join(f'{v:.3g}' for v in res.theta_fit[:2]) + ')\n' if fast else '')
        + ('#   NOT USABLE: smnac_controller refuses it unless accept_unusable_model:=true\n'
           if not res.usable else '')
        + '# Use: smnac sim --params-file FILE, or any node with --ros-args --params-file FILE\n'
        '# (smnac_controller believes nominal_theta; the baselines of smnac sim read it too).\n'
        'smnac_controller:\n'
        '  ros__parameters:\n'
        f'    nominal_theta: {theta}\n'
        f'    identification_verdict: {json.dumps(verdict_text(res))}\n'
        f'    velocity_noise: {_yaml_list(res.odometry_noise)}\n'
        + ''.join(f'    {name}: {float(value)!r}\n' for name, value in zip(
            ('max_linear_acceleration', 'max_angular_acceleration'), res.accel_limits)
            if value is not None)
        + (f'    transport_delay: {float(res.delay_s)!r}\n' if not res.delay_estimated else '')
        + 'pioneer_sim:\n'
        '  ros__parameters:\n'
        f'    theta: {theta}\n'
        + ''.join(f'    {name}: {float(value)!r}\n' for name, value in zip(
            ('max_linear_accel', 'max_angular_accel'), res.accel_limits) if value is not None)
        + '# what smnac identify found (no node reads this section)\n'
        'smnac_identify:\n'
        '  ros__parameters:\n'
        + ''.join(f'    {k}: {yaml_value(v)}\n' for k, v in figures.items()))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    except OSError as exc:
        raise ConfigError(f'--output {path}: cannot write ({exc.strerror or exc})') from None
    return path


def _excitation(args: argparse.Namespace) -> int:
    """Print the excitation's time scale within the acceleration limits."""
    if args.max_linear_accel is None and args.max_angular_accel is None:
        raise ConfigError('--excitation needs --max-linear-accel or --max-angular-accel')
    k = excitation_time_scale(args.max_linear_accel, args.max_angular_accel)
    out = {'excitation_time_scale': k, 'duration_s': EXCITATION_DURATION / k,
           'max_linear_accel': args.max_linear_accel,
           'max_angular_accel': args.max_angular_accel}
    if args.json:
        json.dump(out, sys.stdout)
        sys.stdout.write('\n')
        return 0
    print(f'smnac identify: the excitation within {args.max_linear_accel} m/s^2, '
          f'{args.max_angular_accel} rad/s^2 (point h 0.2 m ahead, followed exactly): time '
          f'scale {k:.3f}, {EXCITATION_DURATION / k:.0f} s')
    print(f'  reference_publisher --ros-args -p trajectory:=excitation -p time_scale:={k:.3f}')
    return 0


def _pct(v: float) -> str:
    return f'{100.0 * v:.0f} %'


def run(args: argparse.Namespace) -> int:
    """Identify theta from the bag; print it (JSON or text) and write --output."""
    if args.excitation:
        return _excitation(args)
    if args.bag is None:
        raise ConfigError('give a BAG (or --excitation)')
    odom_topic = _topic(args.odom, args.namespace)
    cmd_topic = _topic(args.cmd, args.namespace)
    odom, cmd, timing = load_identification_data(args.bag, odom_topic, cmd_topic)
    if args.until is not None and args.until <= args.start:
        raise ConfigError(f'--until {args.until:g} must be after --start {args.start:g}')
    t0 = float(np.nanmin(odom[:, 0]))
    odom[:, 0] -= t0
    cmd[:, 0] -= t0
    keep = odom[:, 0] >= args.start
    if args.until is not None:
        keep &= odom[:, 0] <= args.until
    odom = odom[keep]
    if len(odom) < 3:
        raise IdentificationError(f'{args.bag}: only {len(odom)} odometry messages on '
                                  f'{odom_topic} between --start and --until')
    res = identify(odom[:, 0], odom[:, 1], odom[:, 2], cmd[:, 0], cmd[:, 1], cmd[:, 2],
                   delay=None if args.estimate_delay else args.delay, limits=args.limits,
                   max_gap=args.max_gap, filter_time_constant=args.filter_time_constant,
                   max_delay=args.max_delay,
                   accel_limits=(args.max_linear_accel, args.max_angular_accel),
                   detect_limits=not args.keep_limited)
    if args.output:
        write_params(args.output, res, str(args.bag))
    rc = 0 if res.usable else 1
    out = res.as_dict()
    out.update({'odom': odom_topic, 'cmd': cmd_topic, 'cmd_timing': timing,
                'output': args.output})
    if args.json:
        json.dump(out, sys.stdout)
        sys.stdout.write('\n')
        return rc
    print(f'smnac identify: {args.bag}: {res.samples} samples of {odom_topic} and '
          f'{cmd_topic} (by {timing}), {res.duration_s:g} s in {res.segments} stretch(es), '
          f'delay {res.delay_s * 1000:.0f} ms' + (' (estimated)' if args.estimate_delay else ''))
    for i, (v, e) in enumerate(zip(res.theta.as_tuple(), res.std_error)):
        rel = f' ({100 * e / abs(v):.2g} %)' if v != 0.0 else ''
        note = (f'  (fit {res.theta_fit[i]:.3g}: follows within one odometry period)'
                if i < 2 and res.follows_within_period[i] else '')
        print(f'  theta{i + 1} = {v: .5g}  +- {e:.2g}{rel}{note}')
    print(f'  residual RMS {res.residual_rms[0]:.3g} m/s, {res.residual_rms[1]:.3g} rad/s; '
          f'condition {res.condition[0]:.3g}, {res.condition[1]:.3g}')
    print(f'  Eq. 2 simulated against the odometry: {res.output_error_rms[0]:.3g} m/s, '
          f'{res.output_error_rms[1]:.3g} rad/s RMS = {res.explained_ratio[0]:.1f}, '
          f'{res.explained_ratio[1]:.1f} x the odometry noise ({res.odometry_noise[0]:.2g} '
          f'm/s, {res.odometry_noise[1]:.2g} rad/s)')
    lims = ', '.join(
        f'{ch} {_pct(sh)}' + (f' at {a:.3g} {unit}' + (' (given)' if g else '') if a else '')
        for ch, sh, a, g, unit in zip(('linear', 'angular'), res.limited_share,
                                      res.accel_limits, res.accel_limits_given,
                                      ('m/s^2', 'rad/s^2')))
    print(f'  acceleration-limited (left out): {lims}; command at the speed limits: '
          f'{_pct(res.speed_limited_share[0])}, {_pct(res.speed_limited_share[1])}')
    print(f'  time constants theta1/theta4 {res.time_constant[0]:.3g} s, theta2/theta6 '
          f'{res.time_constant[1]:.3g} s (odometry period {res.odometry_period_s:.3g} s)')
    for w in res.warnings:
        print(f'  warning: {w}')
    print('  theta: ' + ','.join(f'{v:.6g}' for v in res.theta.as_tuple()))
    print(f'  verdict: {res.summary}')
    if args.output:
        print(f'  parameter file written to {args.output} (nominal_theta, pioneer_sim theta'
              + ('' if res.usable else '; marked unusable: smnac_controller refuses it unless '
                 'accept_unusable_model:=true') + ')')
    return rc
