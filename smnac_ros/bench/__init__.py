"""Benchmarks of smnac_ros: per-sample cost (:mod:`.cost`) and tracking (:mod:`.tracking`)."""

from smnac_ros.bench.cost import run, step_costs, tracking_table

__all__ = ['run', 'step_costs', 'tracking_table']
