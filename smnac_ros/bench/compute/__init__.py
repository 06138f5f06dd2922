"""
``smnac bench compute``: what computing costs, offline and through the ROS processes.

In one run, side by side (issue 9):

1. **Update costs**: the SMNAC update against the kinematic law (Eq. 4), per call, and their
   ratio (:func:`smnac_ros.bench.cost.step_costs`).
2. **Offline real-time factor** of each controller of :data:`smnac_ros.core.loop.CONTROLLERS`:
   :func:`smnac_ros.core.loop.simulate` of the figure eight at a 0.01 s control period (100 Hz),
   sim seconds per wall second.
3. **Latency** odom -> cmd_vel through the two controller processes (``kinematic_controller``,
   ``smnac_controller`` with Sw1 on and cmd_vel stamped), through the same two nodes composed
   in one process (``controllers``: one executor) and through a bare rclpy relay chain with
   the same hops and message types (:mod:`smnac_ros.bench.relay`), at 100 Hz and 1 kHz. A
   driver node in this process publishes Odometry at the rate, each with a unique stamp (and,
   for the kinematic controller, a 1 s reference horizon at 10 Hz), and matches the cmd_vel
   stamps: latency = receipt - publication on this process's monotonic clock. Odometry with
   no command by the end of the run and a grace period counts as *without a command*.
   Median, p90, p99, max, the share without a command and the publication rate achieved.
4. **Lockstep**: the demo's graph in lockstep sim time (``smnac demo``'s processes at its
   0.1 s control period, Sw1 on, no recorder) in steps per wall second, against the round
   trips per second of the bare chain (one odometry, wait for its command, the next) and,
   for reference, of the two controller processes alone.

A benchmark, not a test: it prints its figures and the issue's targets (met or not) and
exits 0; :func:`format_report` writes ``bench/results/compute.md``. Every figure depends on
the machine and on what else runs on it: the report gives the load average before and after.

One module a job, each importing only modules listed before it:

- :mod:`~smnac_ros.bench.compute.figures`: the statistics of one latency run, the
  comparison of the project chains with the bare ones, the targets (no rclpy);
- :mod:`~smnac_ros.bench.compute.offline`: the update costs and the offline real-time
  factor (sections 1 and 2);
- :mod:`~smnac_ros.bench.compute.driver`: the driver node of the latency runs;
- :mod:`~smnac_ros.bench.compute.chains`: the chains' processes, a latency run through
  one, the lockstep graph (sections 3 and 4);
- :mod:`~smnac_ros.bench.compute.machine`: the machine, its load and the tree;
- :mod:`~smnac_ros.bench.compute.runner`: the configuration and one whole run;
- :mod:`~smnac_ros.bench.compute.report`: the Markdown report;
- :mod:`~smnac_ros.bench.compute.cli`: the command (:func:`run`).
"""

from __future__ import annotations

from smnac_ros.bench.compute.chains import chain_processes, lockstep_rate, measure_chain
from smnac_ros.bench.compute.cli import run
from smnac_ros.bench.compute.figures import compare, latency_stats, TARGETS
from smnac_ros.bench.compute.machine import machine_info
from smnac_ros.bench.compute.offline import offline_rtf, update_costs
from smnac_ros.bench.compute.report import format_report
from smnac_ros.bench.compute.runner import _chain_runs  # noqa: F401 (the tests use it)
from smnac_ros.bench.compute.runner import ComputeConfig, DEFAULT_DOMAIN, run_compute

__all__ = [
    'ComputeConfig',
    'latency_stats',
    'update_costs',
    'offline_rtf',
    'chain_processes',
    'measure_chain',
    'lockstep_rate',
    'compare',
    'run_compute',
    'format_report',
    'run',
    'machine_info',
    'TARGETS',
    'DEFAULT_DOMAIN',
]
