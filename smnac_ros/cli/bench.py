"""``smnac bench``: print the per-sample cost and the tracking table of every controller."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ['add_parser', 'run']


def add_parser(subparsers: Any) -> None:
    """Register ``smnac bench``."""
    p = subparsers.add_parser(
        'bench', help='print controller cost per sample and tracking quality',
        description='Time each controller update and tabulate the steady RMS error of every '
                    'controller on the 2DX, 3DX and loaded 2DX at 10 Hz and 50 Hz.')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the benchmarks of :mod:`smnac_ros.bench`."""
    from smnac_ros import bench
    return bench.run(as_json=args.json)
