"""
reference_publisher: the reference trajectory of point h on ``reference_trajectory``.

A thin adapter around :func:`smnac_ros.core.trajectory.make_trajectory` (figure eight of
Eq. 57 by default, ellipse, circle, or a CSV file) and
:class:`smnac_ros.core.horizon.HorizonGrid` (the point times of each message) publishing
``trajectory_msgs/MultiDOFJointTrajectory`` at ``rate`` on the node's clock, so that it follows
sim time with ``use_sim_time:=true``. Each point: ``transforms[0].translation`` = (x_d, y_d),
``velocities[0].linear`` = (vx_d, vy_d), ``accelerations[0].linear``; point time =
``header.stamp + time_from_start``; ``header.frame_id`` = ``frame_id`` (odom); joint ``h``.

With ``horizon: 0`` each message is one streaming set-point at the current time. With
``horizon > 0`` it is a horizon: points every ``horizon_step`` seconds on a grid fixed at time
zero, from two steps before now to ``horizon`` ahead. Because the grid is fixed, successive
horizons agree point by point, and a controller that interpolates the latest one gets the same
value whichever message it holds (what makes a lockstep run repeatable).

With ``trajectory: bag`` it publishes the reference recorded on ``reference_trajectory`` in
the bag directory ``trajectory_bag`` (under ``trajectory_bag_namespace``, e.g. ``/robot1``):
the recorded points (header stamp + time_from_start) shifted so that the first one is at time
zero, interpolated as the kinematic controller reads a reference (cubic Hermite,
:class:`smnac_ros.core.reference.ReferenceTrajectory` via
:func:`smnac_ros.bag.reference.load_reference`), ``time_scale``
applied. So a run recorded on a real robot can be re-run in simulation against another
controller. After the last recorded point it holds the last position with zero velocity.

Time zero of the trajectory is ``start_time`` (s on the node's clock) when it is >= 0, else
the node's clock at the first publication; in sim time before any ``/clock`` that is 0, the
time a lockstep ``pioneer_sim`` starts at.

Run::

    reference_publisher --ros-args -p trajectory:=ellipse -p time_scale:=2.0
    reference_publisher --ros-args -p trajectory:=bag -p trajectory_bag:=run1
"""

from __future__ import annotations

import sys
import time
from typing import Any

from rclpy.node import Node

from smnac_ros.core.errors import ConfigError
from smnac_ros.core.horizon import HorizonGrid
from smnac_ros.core.trajectory import make_trajectory, TRAJECTORIES, Trajectory
from smnac_ros.nodes.convert import samples_to_trajectory
from smnac_ros.nodes.diagnostics import Diagnostics, steady_clock
from smnac_ros.nodes.params import declare_params, Param
from smnac_ros.nodes.qos import DATA_QOS
from smnac_ros.nodes.runner import run_node
from trajectory_msgs.msg import MultiDOFJointTrajectory

__all__ = ['ReferencePublisher', 'main', 'PARAMETERS', 'load_trajectory']

#: wall seconds after which the reference is repeated while the node clock stands still
STANDSTILL_REPEAT = 0.25

PARAMETERS = [
    Param('trajectory', 'figure8', 'reference of point h: ' + ', '.join(TRAJECTORIES)
          + ', file or bag (restart the node to change it)', read_only=True),
    Param('trajectory_file', '', 'CSV file with header t,x,y and optional vx,vy (for '
          'trajectory: file)', read_only=True),
    Param('trajectory_bag', '', 'rosbag2 bag directory whose reference_trajectory is '
          'replayed from time zero (for trajectory: bag)', read_only=True),
    Param('trajectory_bag_namespace', '', 'namespace of reference_trajectory in the bag, '
          'e.g. /robot1 (for trajectory: bag)', read_only=True),
    Param('time_scale', 1.0, 'run the trajectory this many times faster', (0.01, 100.0), True),
    Param('rate', 20.0, 'publication rate on the node clock (Hz)', (0.1, 1000.0), True),
    Param('horizon', 1.0, 'how far ahead each message reaches (s); 0: one streaming '
          'set-point per message', (0.0, 60.0), True),
    Param('horizon_step', 0.05, 'spacing of the horizon points (s)', (0.001, 10.0), True),
    Param('start_time', -1.0, 'time zero of the trajectory on the node clock (s); < 0: the '
          'clock at the first publication', (-1.0, 1e10), True),
    Param('frame_id', 'odom', 'frame of the reference positions', read_only=True),
]


def load_trajectory(p: dict[str, Any]) -> Trajectory:
    """
    Return the trajectory the parameters ``p`` name (a recorded one for ``trajectory: bag``).

    Raises
    ------
    SmnacError
        an unknown trajectory, a missing or unreadable file or bag, or a bag without
        ``reference_trajectory`` (the message names the file).

    """
    if p['trajectory'] != 'bag':
        return make_trajectory(p['trajectory'], p['time_scale'], p['trajectory_file'] or None)
    if not p['trajectory_bag']:
        raise ConfigError('trajectory "bag" needs a trajectory_bag (a rosbag2 bag directory '
                          'with reference_trajectory), e.g. -p trajectory_bag:=run1')
    from smnac_ros.bag.reference import load_reference
    return load_reference(p['trajectory_bag'], p['trajectory_bag_namespace'],
                          time_scale=p['time_scale'])


class ReferencePublisher(Node):
    """Publish the reference trajectory of point h at ``rate`` on the node's clock."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare the parameters and load the trajectory; ConfigError / file error if bad."""
        super().__init__('reference_publisher', **kwargs)
        p = declare_params(self, PARAMETERS)
        self._trajectory = load_trajectory(p)
        self._name = (p['trajectory'] if p['trajectory'] != 'bag'
                      else f'the reference recorded in {p["trajectory_bag"]}')
        self._grid = HorizonGrid(p['horizon'], p['horizon_step'], p['start_time'])
        self._frame = p['frame_id']
        self._pub = self.create_publisher(MultiDOFJointTrajectory, 'reference_trajectory',
                                          DATA_QOS)
        self._published = 0
        self._diag = Diagnostics(self, self._report)
        self.create_timer(1.0 / p['rate'], self.publish)
        # while the clock stands still (sim time before the first step, a paused bag), the
        # node clock's timer does not fire: repeat the reference on the steady clock
        self._last_wall = 0.0
        self.create_timer(STANDSTILL_REPEAT, self._on_standstill, clock=steady_clock())
        self.get_logger().info(
            f'{self._name} at time scale {p["time_scale"]}, {p["rate"]} Hz, '
            + ('streaming set-point' if self._grid.streaming else f'horizon {p["horizon"]} s'))
        self.publish()

    def _on_standstill(self) -> None:
        if time.monotonic() - self._last_wall >= STANDSTILL_REPEAT:
            self.publish()

    def publish(self) -> None:
        """Publish the reference around the current time of the node's clock."""
        self._last_wall = time.monotonic()
        points = self._grid.points(self.get_clock().now().nanoseconds)
        if points.clock_went_back:
            self._diag.count('clock_jumps_back')
            self.get_logger().warning('the clock went back: publishing from the new time',
                                      throttle_duration_sec=5.0)
        samples = self._grid.samples(self._trajectory, points.times_ns)
        if samples is None:
            self._diag.count('non_finite_samples')
            return
        stamp = points.stamp_ns
        self._pub.publish(samples_to_trajectory(stamp, [t - stamp for t in points.times_ns],
                                                samples, self._frame))
        self._published += 1

    def _report(self) -> tuple[int, str, dict[str, Any]]:
        return (Diagnostics.OK, f'publishing {self._name}',
                {'published': self._published, 'trajectory_time_s': self._grid.elapsed()})


def main(args: list[str] | None = None) -> int:
    """Run reference_publisher until Ctrl-C; return 2 on an invalid parameter or file."""
    return run_node('reference_publisher', ReferencePublisher, args)


if __name__ == '__main__':
    sys.exit(main())
