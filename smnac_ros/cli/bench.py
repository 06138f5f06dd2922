"""``smnac bench cost|tracking``: benchmarks that print their figures (nothing is asserted)."""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time
from typing import Any

from smnac_ros.cli.types import positive_int

__all__ = ['add_parser', 'run']


def add_parser(subparsers: Any) -> None:
    """Register ``smnac bench``."""
    p = subparsers.add_parser(
        'bench', help='benchmarks: controller cost per sample, tracking on a scenario matrix',
        description='cost: time each controller update. tracking: run every controller '
                    '(kinematic, nominal inverse dynamics, adaptive dynamics at its best '
                    'gains, SMNAC adapting and frozen, the oracle at its best K, the informed '
                    'twin) on robots x paths x control periods and tabulate steady RMS, IAE, '
                    'max, effort, chattering, settling time and the SMNAC ratios.')
    p.add_argument('what', nargs='?', choices=('cost', 'tracking'), default='cost',
                   help='which benchmark (default: cost)')
    p.add_argument('--quick', action='store_true',
                   help='tracking: a subset of the matrix (18 cases, half a minute)')
    p.add_argument('--held-out', action='store_true',
                   help='tracking: the held-out robots and paths (never used for tuning) '
                        'instead of the benchmark matrix')
    p.add_argument('--jobs', type=positive_int, default=None, metavar='N',
                   help='tracking: worker processes (default: the CPU count)')
    p.add_argument('--output', default=None, metavar='FILE.md',
                   help='tracking: also write the tables as Markdown (e.g. '
                        'bench/results/tracking.md)')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the chosen benchmark."""
    if args.what == 'cost':
        from smnac_ros.bench import cost
        return cost.run(as_json=args.json)
    from smnac_ros.bench import tracking
    t0 = time.perf_counter()
    selected = tracking.cases(held_out=args.held_out, quick=args.quick)
    done = []

    def progress(row: dict[str, Any]) -> None:
        done.append(row)
        if not args.json:
            print(f'  [{len(done):3d}/{len(selected)}] {row["case"]}', file=sys.stderr,
                  flush=True)

    rows = tracking.run_matrix(selected, jobs=args.jobs, progress=progress)
    wall = time.perf_counter() - t0
    command = 'smnac bench tracking' + ''.join(
        f' --{k.replace("_", "-")}' for k in ('quick', 'held_out') if getattr(args, k))
    text = tracking.format_report(rows, command=command, wall=wall)
    if args.output:
        Path(args.output).parent.mkdir(parents=True, exist_ok=True)
        Path(args.output).write_text(text)
    if args.json:
        import json
        json.dump({'rows': rows, 'wall_time_s': wall}, sys.stdout)
        sys.stdout.write('\n')
    else:
        print(text)
    return 0
