"""
The benches' one way of running their cases over processes, in order.

:func:`run_in_order` maps a case function over the work list, in ``jobs`` processes (one: in
this process), and hands each result to ``progress`` as it comes, in the order of ``work``.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
import os
from typing import Any, Callable, Sequence

__all__ = ['run_in_order']


def run_in_order(fn: Callable[[Any], dict[str, Any]], work: Sequence[Any],
                 jobs: int | None = None,
                 progress: Callable[[dict[str, Any]], None] | None = None
                 ) -> list[dict[str, Any]]:
    """Return ``[fn(w) for w in work]``, over ``jobs`` processes (default: the CPU count)."""
    jobs = jobs or os.cpu_count() or 1
    rows: list[dict[str, Any]] = []
    if jobs == 1:
        results: Any = map(fn, work)
        for row in results:
            rows.append(row)
            if progress:
                progress(row)
        return rows
    with ProcessPoolExecutor(jobs) as pool:
        for row in pool.map(fn, work):
            rows.append(row)
            if progress:
                progress(row)
    return rows
