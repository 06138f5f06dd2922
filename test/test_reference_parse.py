"""
The graph, ``smnac sim --trajectory-bag`` and the report read one bag's reference alike.

The bag holds 2 s horizons twice a second (as the demo's reference_publisher sends them), each
re-planning the instants of the one before with slightly other values, one horizon with a
non-finite point and one with a point without a transform. The graph reads the messages with
core.messages.trajectory_to_reference (the nodes' parser; the demo's monitor joins them with
core.reference.merge), the report with report.data.load_run, ``smnac sim --trajectory-bag``
with bag.reference.load_reference; all three must give the same reference at the same times.
"""

import math

from conftest import ros_imports
import numpy as np
import pytest

from smnac_ros.bag.reference import load_reference
from smnac_ros.bag.writer import write_bag
from smnac_ros.core.errors import SampleError
from smnac_ros.core.messages import trajectory_to_reference
from smnac_ros.core.reference import merge
from smnac_ros.core.stamps import NS, quaternion_of_yaw, split_ns
from smnac_ros.core.trajectory import figure8, Sample
from smnac_ros.report.data import load_run

pytestmark = pytest.mark.no_ros

#: first horizon's stamp (s): a sim-time bag whose reference does not start at 0
START = 3.0
HORIZONS = 16
PERIOD, HORIZON, STEP = 0.5, 2.0, 0.1
#: the horizons with a bad point (left out whole by every reader)
NAN_POINT, NO_TRANSFORM = 5, 9
#: same reference values from the three readers (float rounding of the time shift)
SAME = 1e-12


def _horizon(k):
    with ros_imports():  # the horizons are trajectory_msgs messages
        from smnac_ros.nodes.convert import samples_to_trajectory
    traj = figure8(2.0)
    stamp = int(round((START + k * PERIOD) * NS))
    offsets = [int(round(i * STEP * NS)) for i in range(int(round(HORIZON / STEP)) + 1)]
    # each horizon re-plans the instants of the one before, 0.1 mm further: later ones win
    samples = []
    for off in offsets:
        s = traj.sample((stamp + off) / NS)
        samples.append(Sample(s.x + 1e-4 * k, s.y, s.vx, s.vy, s.ax, s.ay))
    if k == NAN_POINT:
        samples[3] = samples[3]._replace(x=math.nan)
    msg = samples_to_trajectory(stamp, offsets, samples)
    if k == NO_TRANSFORM:
        msg.points[4].transforms = []
    return stamp, msg


@pytest.fixture(scope='module')
def horizons():
    return [_horizon(k) for k in range(HORIZONS)]


@pytest.fixture(scope='module')
def bag(horizons, tmp_path_factory):
    with ros_imports():
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from rclpy.serialization import serialize_message
        from std_msgs.msg import Bool
    msgs = [('/reference_trajectory', 'trajectory_msgs/msg/MultiDOFJointTrajectory',
             stamp, serialize_message(msg)) for stamp, msg in horizons]
    for i in range(int((HORIZONS * PERIOD + HORIZON) / STEP)):
        t_ns = int(round((START + i * STEP) * NS))
        odom = Odometry()
        odom.header.stamp.sec, odom.header.stamp.nanosec = split_ns(t_ns)
        q = quaternion_of_yaw(0.3)
        odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = q[2], q[3]
        msgs.append(('/odom', 'nav_msgs/msg/Odometry', t_ns, serialize_message(odom)))
        msgs.append(('/cmd_vel', 'geometry_msgs/msg/Twist', t_ns, serialize_message(Twist())))
    msgs.append(('/smnac_controller/sw1_state', 'std_msgs/msg/Bool', int(START * NS),
                 serialize_message(Bool(data=False))))
    msgs.sort(key=lambda m: m[2])
    return write_bag(tmp_path_factory.mktemp('refparse') / 'bag', msgs)


def _graph_reference(horizons):
    """Read the messages as the nodes do; join them as the demo's monitor does."""
    refs = []
    for _, msg in horizons:
        try:
            refs.append(trajectory_to_reference(msg))
        except SampleError:
            continue
    return merge(refs)


#: inside the points, on and between them (0.1 s apart)
TIMES = START + np.concatenate([np.arange(0.0, 9.0, 0.1), np.arange(0.013, 9.0, 0.37)])


def test_the_nodes_reject_a_horizon_with_a_bad_point_whole(horizons):
    for k in (NAN_POINT, NO_TRANSFORM):
        with pytest.raises(SampleError):
            trajectory_to_reference(horizons[k][1])


def test_graph_report_and_sim_read_the_same_reference(horizons, bag):
    graph = _graph_reference(horizons)
    run = load_run(bag)
    replay = load_reference(bag)
    assert run.t0 == 0.0 and run.rejected_references == 2
    assert graph.start == pytest.approx(START, abs=1e-12)
    assert run.reference.t.tolist() == graph.t.tolist()
    assert replay.duration == pytest.approx(graph.end - graph.start, abs=1e-12)
    worst = 0.0
    for t in TIMES:
        g = graph.evaluate(float(t))
        r = run.reference.evaluate(float(t))
        s = replay.sample(float(t) - START)
        for values in (r[:4], s[:4]):
            worst = max(worst, float(np.max(np.abs(np.subtract(values, g[:4])))))
    assert worst <= SAME, worst


def test_the_reference_is_the_latest_good_horizon_hermite_interpolated(horizons, bag):
    run = load_run(bag)
    ref = run.reference
    # an instant of the bad horizon NAN_POINT: the one before it (k - 1) planned it last
    t_bad = START + NAN_POINT * PERIOD + 0.3
    assert ref.evaluate(t_bad).x == pytest.approx(figure8(2.0).sample(t_bad).x
                                                  + 1e-4 * (NAN_POINT - 1), abs=1e-12)
    # between two points: the cubic Hermite of the points and their velocities, not linear
    t = START + 2.05
    i = int(np.searchsorted(ref.t, t)) - 1
    h = ref.t[i + 1] - ref.t[i]
    s = (t - ref.t[i]) / h
    hermite = ((2 * s**3 - 3 * s**2 + 1) * ref.p[i] + (s**3 - 2 * s**2 + s) * h * ref.v[i]
               + (-2 * s**3 + 3 * s**2) * ref.p[i + 1] + (s**3 - s**2) * h * ref.v[i + 1])
    linear = ref.p[i] + s * (ref.p[i + 1] - ref.p[i])
    got = np.array(ref.evaluate(t)[:2])
    assert got == pytest.approx(hermite, abs=1e-12)
    assert np.max(np.abs(got - linear)) > 1e-6
