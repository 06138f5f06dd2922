"""
Reports of recorded runs: metrics, ``summary.json`` and the paper's figures from a bag.

References
----------
Rossomando, Soria, Carelli (2013), Sect. 5 and Figs. 5-7.

"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from smnac_ros.report.data import analyse, load_run, RunData

__all__ = ['make_report', 'load_run', 'analyse', 'RunData']


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def make_report(bag: str | os.PathLike[str], output: str | os.PathLike[str],
                a: float = 0.2, namespace: str = '', figures: bool = True,
                start: float | None = None, until: float | None = None) -> dict[str, Any]:
    """
    Analyse the run in ``bag``; write ``summary.json`` and the figures to ``output``.

    ``start`` / ``until`` (s on the run's clock) limit the poses analysed (see
    :func:`~smnac_ros.report.data.analyse`); the figures show the same span.
    """
    run = load_run(bag, namespace)
    summary, series = analyse(run, a, start, until)
    summary['bag'] = str(run.path)
    out = Path(output)
    out.mkdir(parents=True, exist_ok=True)
    if figures:
        from smnac_ros.report.plots import write_figures
        summary['figures'] = [p.name for p in write_figures(run, summary, series, out)]
    (out / 'summary.json').write_text(
        json.dumps({k: _jsonable(v) for k, v in summary.items()}, indent=2) + '\n')
    return summary
