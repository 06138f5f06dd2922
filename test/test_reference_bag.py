"""
Replay a recorded reference: ``reference_publisher`` with ``trajectory: bag`` (ROS domains 21..23).

The recorded run is an offline ellipse (core.loop.simulate) written as a bag
(report.simbag.write_sim_bag): one set-point of point h every 0.1 s. Publishers on sim time,
driven by the test's ``/clock``, must publish the recorded points (and between them their
Hermite interpolation, as the kinematic controller reads a reference); ``smnac demo
--trajectory-bag`` must run the graph on it as the offline loop runs on it; a missing bag or a
bag without the reference is one line and exit status 2.
"""

import json
import subprocess
import sys

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock

from smnac_ros.bag.reader import iter_raw, read_messages
from smnac_ros.bag.reference import load_reference
from smnac_ros.bag.writer import write_bag
from smnac_ros.cli import main as smnac_main
from smnac_ros.core.config import config_file
from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.model import parse_theta
from smnac_ros.core.stamps import NS
from smnac_ros.core.trajectory import ellipse
from smnac_ros.graph import (
    DEFAULT_LOAD_CHANGE_TIME,
    DEFAULT_LOAD_FACTOR,
    DEFAULT_ROBOT,
    graph_env,
    NodeProcess,
    ProcessGroup,
    ros_context,
    spin_until,
)
from smnac_ros.nodes.convert import ns_to_time, time_to_ns
from smnac_ros.nodes.qos import CLOCK_QOS, DATA_QOS
from smnac_ros.report.simbag import write_sim_bag
from trajectory_msgs.msg import MultiDOFJointTrajectory

pytestmark = pytest.mark.timeout(180)

DOMAIN = 21
RECORDED = 30.0
SMNAC = [sys.executable, '-m', 'smnac_ros.cli']
#: a published point on a recorded instant against the recorded value (m): float rounding
EXACT = 1e-9
#: between two recorded instants (0.1 s apart) against the true ellipse: the cubic Hermite
#: interpolation of the kinematic controller (core.reference) over the recorded positions and
#: their central-difference velocities (measured 1.2e-8 m and 1.2e-6 m/s; linear interpolation
#: of the positions would be 1.2e-5 m off)
BETWEEN_M, VELOCITY_M_S = 1e-7, 1e-5


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('refbag')
    res = simulate(Scenario(trajectory=ellipse(), duration=RECORDED, switch_at=10.0))
    bag = write_sim_bag(res, tmp / 'run1')
    # the same run recorded under a namespace
    ns_bag = write_bag(tmp / 'run1_ns', [(f'/robot1{m.topic}', m.msgtype, m.timestamp_ns,
                                          m.data) for m in iter_raw(bag)])
    points = {}
    for _, msg in read_messages(bag, ['reference_trajectory'])['reference_trajectory']:
        s = msg['header']['stamp']
        tr = msg['points'][0]['transforms'][0]['translation']
        points[s['sec'] * NS + s['nanosec']] = (tr['x'], tr['y'])
    assert len(points) == 301
    return tmp, bag, ns_bag, points


@pytest.fixture(scope='module')
def publishers(recorded):
    tmp, bag, ns_bag, _ = recorded
    common = {'trajectory': 'bag', 'trajectory_bag': str(bag), 'use_sim_time': True,
              'start_time': 0.0}
    specs = {
        'sim': common,
        'fast': {**common, 'time_scale': 2.0},
        'ns': {**common, 'trajectory_bag': str(ns_bag), 'trajectory_bag_namespace': '/robot1'},
    }
    group = ProcessGroup(graph_env(DOMAIN), tmp / 'logs')
    with ros_context(DOMAIN) as ctx:
        node = rclpy.create_node('test_reference_bag', context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        got = {name: [] for name in specs}
        for name in got:
            node.create_subscription(MultiDOFJointTrajectory, f'/{name}/reference_trajectory',
                                     got[name].append, DATA_QOS)
        clock = node.create_publisher(Clock, '/clock', CLOCK_QOS)
        try:
            for name, params in specs.items():
                group.start(NodeProcess(name, 'reference_publisher', params,
                                        config_file('reference_publisher'),
                                        ['-r', f'__ns:=/{name}']))
            spin_until(ex, lambda: all(len(v) > 2 for v in got.values()), 20.0, [group],
                       'the three publishers')
            t = 12.3
            clock.publish(Clock(clock=ns_to_time(int(t * NS))))
            spin_until(ex, lambda: all(time_to_ns(v[-1].header.stamp) > 12 * NS
                                       for v in got.values()), 5.0, [group],
                       'the references at the new time')
            yield got, t
        finally:
            group.stop()
            ex.shutdown()
            node.destroy_node()


def _points(msg):
    t0 = time_to_ns(msg.header.stamp)
    for p in msg.points:
        yield (t0 + time_to_ns(p.time_from_start), p.transforms[0].translation,
               p.velocities[0].linear)


def _check(msg, points, scale):
    """Compare one published horizon with the recorded points; return the largest errors."""
    true = ellipse(scale)
    exact = between = vel = 0.0
    n_exact = 0
    for t, pos, v in _points(msg):
        rec_ns = int(round(t * scale))
        s = true.sample(t / NS)
        if rec_ns in points:  # a recorded instant: the recorded value
            n_exact += 1
            exact = max(exact, float(np.hypot(pos.x - points[rec_ns][0],
                                              pos.y - points[rec_ns][1])))
        else:
            between = max(between, float(np.hypot(pos.x - s.x, pos.y - s.y)))
        vel = max(vel, float(np.hypot(v.x - s.vx, v.y - s.vy)))
    return n_exact, exact, between, vel


def test_the_recorded_reference_is_published_from_time_zero(publishers, recorded):
    got, t = publishers
    points = recorded[3]
    msg = got['sim'][-1]
    times = [p[0] for p in _points(msg)]
    assert times[0] <= t * NS <= times[-1] and times[-1] - times[0] >= 1.0 * NS
    n_exact, exact, between, vel = _check(msg, points, 1.0)
    print(f'\nreference from a bag: {len(times)} points, {n_exact} on recorded instants '
          f'(largest difference {exact:.1e} m), between them {between:.1e} m from the true '
          f'ellipse; velocities {vel:.1e} m/s')
    assert n_exact >= len(times) // 2 - 1
    assert exact < EXACT and between < BETWEEN_M and vel < VELOCITY_M_S
    # recorded under a namespace (trajectory_bag_namespace): the same
    n_ns, exact_ns, _, _ = _check(got['ns'][-1], points, 1.0)
    assert n_ns >= len(times) // 2 - 1 and exact_ns < EXACT


def test_time_scale_applies_to_a_recorded_reference(publishers, recorded):
    got, _ = publishers
    msg = got['fast'][-1]
    n_exact, exact, _, vel = _check(msg, recorded[3], 2.0)
    # on a 0.05 s grid at twice the speed every point is a recorded instant
    assert n_exact == len(msg.points) and exact < EXACT and vel < 2 * VELOCITY_M_S


def test_smnac_demo_runs_the_graph_on_a_recorded_reference(recorded, tmp_path):
    _, bag, _, _ = recorded
    out = tmp_path / 'replay'
    proc = subprocess.run([*SMNAC, 'demo', '--trajectory-bag', str(bag), '--switch-at', '10',
                           '--no-record', '--domain-id', str(DOMAIN + 2), '--output', str(out)],
                          env=graph_env(DOMAIN + 2), capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert not (out / 'bag').exists() and not (out / 'report').exists()
    demo = json.loads((out / 'summary.json').read_text())
    assert demo['duration_s'] == RECORDED and demo['samples'] == 301  # the recorded length
    assert demo['trajectory'] == 'bag' and demo['trajectory_bag'] == str(bag)
    # the graph on the recorded reference is the offline loop on it: to rounding before the
    # switch, 1 % after it (README: the SMNAC's dead zone). The demo's default robot is the
    # nominal 2DX; its payload change (DEFAULT_LOAD_CHANGE_TIME) comes after this short run.
    assert demo['load_change_time_s'] == DEFAULT_LOAD_CHANGE_TIME > RECORDED
    sim = simulate(Scenario(trajectory=load_reference(bag), duration=RECORDED, switch_at=10.0,
                            robot_theta=parse_theta(DEFAULT_ROBOT),
                            load_change_time=DEFAULT_LOAD_CHANGE_TIME,
                            loaded_theta=parse_theta(DEFAULT_ROBOT).loaded(
                                DEFAULT_LOAD_FACTOR))).metrics
    print(f'\nsmnac demo --trajectory-bag: RMS error before Sw1 '
          f'{1000 * demo["rms_error_before_switch_m"]:.3f} mm (offline '
          f'{1000 * sim["rms_error_before_switch_m"]:.3f}), after '
          f'{1000 * demo["rms_error_after_switch_m"]:.4f} mm (offline '
          f'{1000 * sim["rms_error_after_switch_m"]:.4f})')
    assert demo['rms_error_before_switch_m'] == pytest.approx(
        sim['rms_error_before_switch_m'], rel=1e-9)
    for key in ('rms_error_after_switch_m', 'max_error_m', 'iae_m_s'):
        assert demo[key] == pytest.approx(sim[key], rel=1e-2), key
    assert demo['rms_error_after_switch_m'] < 0.2 * demo['rms_error_before_switch_m']


def _one_line(proc, *fragments):
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in proc.stderr, proc.stderr
    for f in fragments:
        assert f in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize('case', ['missing', 'no_reference', 'no_bag_given', 'namespace'])
def test_a_bad_trajectory_bag_is_a_one_line_error(case, recorded, tmp_path):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Bool
    bag = recorded[1]
    args, expected = {
        'missing': (['-p', f'trajectory_bag:={tmp_path / "nope"}'],
                    f'{tmp_path / "nope"}: no such bag directory'),
        'no_reference': (['-p', f'trajectory_bag:={tmp_path / "sw1"}'],
                         'no topic /reference_trajectory in the bag'),
        'no_bag_given': ([], 'needs a trajectory_bag'),
        'namespace': (['-p', f'trajectory_bag:={bag}', '-p',
                       'trajectory_bag_namespace:=robot2'],
                      'no topic /robot2/reference_trajectory'),
    }[case]
    write_bag(tmp_path / 'sw1', [('/smnac_controller/sw1_state', 'std_msgs/msg/Bool', 0,
                                  serialize_message(Bool()))])
    proc = subprocess.run([sys.executable, '-m', 'smnac_ros.nodes.reference_publisher',
                           '--ros-args', '-p', 'trajectory:=bag', *args],
                          env=graph_env(DOMAIN + 1), capture_output=True, text=True,
                          timeout=30)
    line = _one_line(proc, expected)
    assert line.startswith('reference_publisher: error: ')


def test_smnac_demo_with_a_bad_trajectory_bag_starts_nothing(tmp_path, capsys):
    out = tmp_path / 'x'
    assert smnac_main(['demo', '--trajectory-bag', str(tmp_path / 'nope'),
                       '--output', str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f'{tmp_path / "nope"}: no such bag directory' in err[0], err
    assert not out.exists()
    with pytest.raises(SystemExit) as exc:  # one source of the reference
        smnac_main(['demo', '--trajectory-bag', 'run1', '--trajectory', 'ellipse'])
    assert exc.value.code == 2
    assert 'not allowed with argument' in capsys.readouterr().err
