"""
Benchmarks of smnac_ros; they print figures and assert nothing.

- :mod:`smnac_ros.bench.cost`: per-sample cost of each controller (``smnac bench cost``).
- :mod:`smnac_ros.bench.tracking`: every controller on the matrix of robots, paths and
  control periods of :mod:`smnac_ros.bench.scenarios` (``smnac bench tracking``).
"""
