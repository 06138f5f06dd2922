"""
reference_publisher as separate processes over real DDS (ROS domain 65).

Three publishers side by side in namespaces: a horizon on the wall clock, a streaming
set-point, and a horizon on sim time driven by the test's ``/clock``.
"""

import subprocess
import sys

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rosgraph_msgs.msg import Clock

from smnac_ros.core.config import config_file
from smnac_ros.core.stamps import NS
from smnac_ros.core.trajectory import figure8, load_csv
from smnac_ros.graph import graph_env, NodeProcess, ProcessGroup, ros_context, spin_until
from smnac_ros.nodes.convert import ns_to_time, time_to_ns
from smnac_ros.nodes.qos import CLOCK_QOS, DATA_QOS
from trajectory_msgs.msg import MultiDOFJointTrajectory

DOMAIN = 65
TRAJ = figure8(2.0)

pytestmark = pytest.mark.timeout(120)


@pytest.fixture(scope='module')
def ros(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('ref')
    csv = tmp / 'line.csv'
    csv.write_text('t,x,y\n0,0,0\n100,100,50\n')
    common = {'trajectory': 'figure8', 'time_scale': 2.0, 'start_time': 0.0}
    specs = [
        NodeProcess('horizon', 'reference_publisher', dict(common),
                    config_file('reference_publisher'), ['-r', '__ns:=/horizon']),
        NodeProcess('stream', 'reference_publisher', {**common, 'horizon': 0.0},
                    config_file('reference_publisher'), ['-r', '__ns:=/stream']),
        NodeProcess('sim', 'reference_publisher', {**common, 'use_sim_time': True},
                    config_file('reference_publisher'), ['-r', '__ns:=/sim']),
        NodeProcess('file', 'reference_publisher', {'trajectory': 'file',
                                                    'trajectory_file': str(csv)},
                    config_file('reference_publisher'), ['-r', '__ns:=/file']),
    ]
    group = ProcessGroup(graph_env(DOMAIN), tmp / 'logs')
    with ros_context(DOMAIN) as ctx:
        node = rclpy.create_node('test_reference', context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        got = {s.name: [] for s in specs}
        for name in got:
            node.create_subscription(MultiDOFJointTrajectory, f'/{name}/reference_trajectory',
                                     got[name].append, DATA_QOS)
        clock = node.create_publisher(Clock, '/clock', CLOCK_QOS)
        try:
            for s in specs:
                group.start(s)
            spin_until(ex, lambda: all(len(v) > 3 for v in got.values()), 20.0, [group],
                       'all four publishers')
            yield node, ex, got, clock, csv
        finally:
            group.stop()
            ex.shutdown()
            node.destroy_node()


def _points(msg):
    t0 = time_to_ns(msg.header.stamp)
    for p in msg.points:
        yield (t0 + time_to_ns(p.time_from_start), p.transforms[0].translation,
               p.velocities[0].linear, p.accelerations[0].linear)


def test_a_horizon_lies_on_a_fixed_grid_and_holds_the_core_trajectory(ros):
    node, ex, got, _, _ = ros
    msgs = got['horizon']
    n = len(msgs)
    spin_until(ex, lambda: len(msgs) >= n + 20, 3.0)  # 20 Hz
    msg = msgs[-1]
    assert msg.header.frame_id == 'odom' and msg.joint_names == ['h']
    times = [t for t, *_ in _points(msg)]
    assert all(t % 50_000_000 == 0 for t in times)
    assert times[-1] - times[0] >= 1.0 * NS
    for t, pos, vel, acc in _points(msg):
        s = TRAJ.sample(t / NS)
        assert (pos.x, pos.y, vel.x, vel.y, acc.x, acc.y) == s


def test_a_streaming_set_point_is_one_point_at_its_stamp(ros):
    _, _, got, _, _ = ros
    msg = got['stream'][-1]
    assert len(msg.points) == 1
    (t, pos, vel, _), = _points(msg)
    assert t == time_to_ns(msg.header.stamp)
    s = TRAJ.sample(t / NS)
    assert (pos.x, pos.y, vel.x, vel.y) == s[:4]


def test_a_csv_trajectory_is_published_as_loaded_from_the_first_publication(ros):
    _, _, got, _, csv = ros
    assert load_csv(csv).sample(10.0)[:4] == (10.0, 5.0, 1.0, 0.5)
    points = list(_points(got['file'][-1]))
    t0 = points[0][0] / NS - points[0][1].x  # time zero: the first publication
    for t, pos, vel, _ in points:
        assert pos.x == pytest.approx(t / NS - t0, abs=1e-6)
        assert pos.y == pytest.approx(pos.x / 2.0, abs=1e-9)
        assert (vel.x, vel.y) == pytest.approx((1.0, 0.5))


def test_on_sim_time_it_follows_the_clock_also_while_it_stands_still(ros):
    node, ex, got, clock, _ = ros
    msgs = got['sim']
    for t in (12.3, 12.35, 12.4):
        clock.publish(Clock(clock=ns_to_time(int(t * NS))))
        n = len(msgs)
        spin_until(ex, lambda: len(msgs) > n + 1, 3.0, what='the reference on the new time')
    stamps = [time_to_ns(m.header.stamp) / NS for m in msgs[-2:]]
    # points from two grid steps before the clock
    assert all(12.25 <= s <= 12.4 for s in stamps), stamps
    # the clock stands still: the same horizon comes again (about every 0.25 s)
    n = len(msgs)
    spin_until(ex, lambda: len(msgs) >= n + 2, 2.0)
    assert msgs[-1].header.stamp == msgs[-2].header.stamp


def test_the_trajectory_is_read_only_at_runtime(ros):
    node, ex, _, _, _ = ros
    client = AsyncParameterClient(node, '/horizon/reference_publisher')
    future = client.set_parameters([Parameter('time_scale', value=3.0)])
    spin_until(ex, future.done, 5.0)
    res = future.result().results[0]
    assert not res.successful and 'read-only' in res.reason


@pytest.mark.parametrize('args,expected', [
    (['-p', 'trajectory:=file', '-p', 'trajectory_file:=/nonexistent.csv'],
     '/nonexistent.csv: no such trajectory file'),
    (['-p', 'trajectory:=spiral'], "unknown trajectory 'spiral'"),
    (['-p', 'trajectory:=file'], 'needs a trajectory_file'),
    (['-p', 'rate:=0.0'], 'rate'),
])
def test_a_bad_trajectory_is_a_one_line_error(args, expected):
    proc = subprocess.run([sys.executable, '-m', 'smnac_ros.nodes.reference_publisher',
                           '--ros-args', *args], env=graph_env(DOMAIN + 1),
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    line = proc.stderr.strip().splitlines()[-1]
    assert line.startswith('reference_publisher: error: ') and expected in line, proc.stderr
