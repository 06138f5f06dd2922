"""
The command ``smnac bench compute``: run the benchmark, print and write its report.

:func:`run` is what :mod:`smnac_ros.cli.bench` calls: it makes the
:class:`~smnac_ros.bench.compute.runner.ComputeConfig` of the options, reports progress on
stderr, and prints the Markdown report (or one JSON object).
"""

from __future__ import annotations

import json
from pathlib import Path
import sys
from typing import Any

from smnac_ros.bench.compute.report import format_report
from smnac_ros.bench.compute.runner import ComputeConfig, run_compute

__all__ = ['run']


def run(quick: bool = False, output: str | None = None, as_json: bool = False,
        domain_id: int | None = None, command: str = 'smnac bench compute',
        executors: tuple[str, ...] | None = None) -> int:
    """
    Run the benchmark, print its report (or one JSON object), write ``output``; return 0.

    ``executors``: the project chain again with each ``SMNAC_EXECUTOR`` (None: the
    configuration's default).
    """
    kwargs: dict[str, Any] = {}
    if domain_id is not None:
        kwargs['domain_id'] = int(domain_id)
    if executors is not None:
        kwargs['executors'] = tuple(executors)
    cfg = ComputeConfig.quick(**kwargs) if quick else ComputeConfig(**kwargs)

    def progress(text: str) -> None:
        if not as_json:
            print(f'  {text}', file=sys.stderr, flush=True)

    result = run_compute(cfg, progress)
    text = format_report(result, command=command)
    if output:
        Path(output).parent.mkdir(parents=True, exist_ok=True)
        Path(output).write_text(text)
    if as_json:
        json.dump(result, sys.stdout)
        sys.stdout.write('\n')
    else:
        print(text)
    return 0
