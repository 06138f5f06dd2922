"""``smnac report BAG``: metrics, summary.json and the paper's figures from a recorded run."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys
from typing import Any

from smnac_ros.core.errors import ConfigError

__all__ = ['add_parser', 'run', 'default_output']


def default_output(bag: Path) -> Path:
    """Return ``report/`` beside the bag directory (``DIR/bag`` gives ``DIR/report``)."""
    bag = bag.resolve()
    if bag.is_file():
        bag = bag.parent
    return bag.parent / ('report' if bag.name == 'bag' else f'{bag.name}_report')


def add_parser(subparsers: Any) -> None:
    """Register ``smnac report``."""
    p = subparsers.add_parser(
        'report', help='report a recorded run (metrics, summary.json, figures)',
        description='Read a rosbag2 bag holding odom, reference_trajectory, cmd_vel and '
                    'smnac_controller/sw1_state (a real robot run included), compute the '
                    'distance error before and after the Sw1 switch and draw Figs. 5-7.')
    p.add_argument('bag', help='bag directory (or its .mcap / .db3 file)')
    p.add_argument('--output', default=None, metavar='DIR',
                   help='where to write summary.json and the PNGs (default: report/ beside '
                        'the bag)')
    p.add_argument('--namespace', default='', help='topics under this namespace (/robot1)')
    p.add_argument('--a', type=float, default=0.2, metavar='M',
                   help='distance of point h ahead of the axle (default 0.2 m)')
    p.add_argument('--start', type=float, default=None, metavar='S',
                   help='analyse poses from this time on (seconds of the run clock)')
    p.add_argument('--until', type=float, default=None, metavar='S',
                   help='analyse poses up to this time (smnac demo cuts at its duration)')
    p.add_argument('--no-figures', action='store_true', help='numbers only')
    p.add_argument('--json', action='store_true', help='print the summary as JSON')
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the report; print a summary (or JSON)."""
    from smnac_ros.report import make_report
    if not (math.isfinite(args.a) and args.a > 0.0):
        raise ConfigError(f'--a must be a positive distance in metres, got {args.a}')
    bag = Path(args.bag)
    out = Path(args.output) if args.output else default_output(bag)
    for name in ('start', 'until'):
        value = getattr(args, name)
        if value is not None and not math.isfinite(value):
            raise ConfigError(f'--{name} must be a finite time in seconds, got {value}')
    if args.start is not None and args.until is not None and args.until <= args.start:
        raise ConfigError(f'--until ({args.until}) must be after --start ({args.start})')
    summary = make_report(bag, out, args.a, args.namespace, figures=not args.no_figures,
                          start=args.start, until=args.until)
    if args.json:
        json.dump({k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                   for k, v in summary.items()}, sys.stdout)
        sys.stdout.write('\n')
        return 0

    def mm(key: str) -> str:
        v = summary.get(key)
        return '-' if v is None else f'{1000.0 * v:.2f} mm'

    ts = summary.get('switch_time_s')
    print(f'smnac report: {summary["bag"]} ({summary["duration_s"]:.1f} s, '
          f'{summary["samples"]} poses from {summary["pose_source"]})')
    print(f'  Sw1 on at {"-" if ts is None else f"{ts:.2f} s"}; distance error RMS before '
          f'{mm("rms_error_before_switch_m")}, after {mm("rms_error_after_switch_m")}, '
          f'max {mm("max_error_m")}')
    print(f'  control effort {summary["control_effort"]:.4g}, chattering '
          f'{summary["chattering"]:.4g}; written to {out}')
    return 0
