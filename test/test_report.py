"""``smnac report``: numbers equal the core's for the same run; one-line errors on bad bags."""

import dataclasses
import json
import subprocess
import sys

from conftest import ros_imports
import numpy as np
import pytest

from smnac_ros.bag.reader import iter_raw
from smnac_ros.bag.writer import write_bag
from smnac_ros.core.errors import BagError
from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.model import PIONEER_2DX
from smnac_ros.report import make_report
from smnac_ros.report.data import analyse, load_run, switch_time
from smnac_ros.report.simbag import write_sim_bag

pytestmark = pytest.mark.no_ros

KEYS = ('rms_error_m', 'steady_rms_error_m', 'max_error_m', 'iae_m_s',
        'rms_error_before_switch_m', 'rms_error_after_switch_m', 'control_effort',
        'chattering', 'switch_time_s')


@pytest.fixture(scope='module')
def sim_run():
    return simulate(Scenario(robot_theta=PIONEER_2DX.loaded(2.0), switch_at=20.0,
                             duration=60.0))


@pytest.fixture(scope='module')
def sim_bag(sim_run, tmp_path_factory):
    with ros_imports():  # the bag's messages, serialized by rclpy
        return write_sim_bag(sim_run, tmp_path_factory.mktemp('bags') / 'bag')


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_report_equals_core_metrics(sim_run, tmp_path, storage):
    with ros_imports():
        bag = write_sim_bag(sim_run, tmp_path / 'bag', storage=storage)
    summary = make_report(bag, tmp_path / 'report')
    for key in KEYS:
        assert summary[key] == pytest.approx(sim_run.metrics[key], rel=1e-9, abs=1e-12), key
    on_disk = json.loads((tmp_path / 'report' / 'summary.json').read_text())
    for key in ('rms_error_before_switch_m', 'rms_error_after_switch_m', 'max_error_m',
                'switch_time_s'):
        assert on_disk[key] == pytest.approx(sim_run.metrics[key], rel=1e-9)
    for name in ('fig5_velocities.png', 'fig6_path.png', 'fig7_error.png'):
        png = (tmp_path / 'report' / name).read_bytes()
        assert png[:8] == b'\x89PNG\r\n\x1a\n' and len(png) > 10_000


def test_run_data_holds_the_recorded_series(sim_run, sim_bag):
    run = load_run(sim_bag)
    assert run.pose_source == 'pioneer_sim/ground_truth'
    assert np.allclose(run.t, sim_run.t) and np.allclose(run.pose, sim_run.pose)
    assert np.array_equal(run.sw1, [False, True])
    assert run.sw1_t[1] == pytest.approx(20.0)


def _report_cli(*args):
    return subprocess.run([sys.executable, '-m', 'smnac_ros.cli', 'report', *args],
                          capture_output=True, text=True, timeout=120)


def test_cli_prints_summary_and_json(sim_bag, tmp_path):
    proc = _report_cli(str(sim_bag), '--output', str(tmp_path / 'r'), '--json',
                       '--no-figures')
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)['switch_time_s'] == pytest.approx(20.0)
    proc = _report_cli(str(sim_bag), '--output', str(tmp_path / 'r2'), '--no-figures')
    assert proc.returncode == 0 and 'RMS before' in proc.stdout


def _one_line_error(proc, *fragments):
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert 'Traceback' not in proc.stderr
    for f in fragments:
        assert f in lines[0], lines[0]


def test_missing_bag(tmp_path):
    _one_line_error(_report_cli(str(tmp_path / 'nope')), str(tmp_path / 'nope'))


def test_corrupt_bag(sim_bag, tmp_path):
    import shutil
    bad = tmp_path / 'corrupt'
    shutil.copytree(sim_bag, bad)
    storage = next(p for p in bad.iterdir() if p.suffix == '.mcap')
    data = storage.read_bytes()
    storage.write_bytes(data[: len(data) // 2])
    _one_line_error(_report_cli(str(bad), '--no-figures'), str(bad))


def test_missing_topic(tmp_path):
    with ros_imports():
        from std_msgs.msg import Bool
        from rclpy.serialization import serialize_message
    bag = write_bag(tmp_path / 'only_sw1', [
        ('/smnac_controller/sw1_state', 'std_msgs/msg/Bool', 0, serialize_message(Bool()))])
    _one_line_error(_report_cli(str(bag), '--no-figures'), 'no topic /odom')


def test_wrong_message_type(tmp_path):
    with ros_imports():
        from std_msgs.msg import Bool
        from rclpy.serialization import serialize_message
    data = serialize_message(Bool())
    msgs = [(f'/{name}', 'std_msgs/msg/Bool', 0, data)
            for name in ('odom', 'reference_trajectory', 'cmd_vel',
                         'smnac_controller/sw1_state')]
    bag = write_bag(tmp_path / 'wrong', msgs)
    _one_line_error(_report_cli(str(bag), '--no-figures'),
                    '/odom has type std_msgs/msg/Bool', 'nav_msgs/msg/Odometry')
    with pytest.raises(BagError, match='expected nav_msgs/msg/Odometry'):
        load_run(bag)


def test_recorded_reference_replays_as_a_trajectory(sim_run, sim_bag):
    from smnac_ros.core.trajectory import figure8
    from smnac_ros.bag.reference import load_reference
    traj = load_reference(sim_bag)
    fig8 = figure8()
    for t in (0.0, 7.3, 33.35, 59.9):
        s, ref = traj.sample(t), fig8.sample(t)
        # the Hermite interpolation of core.reference between points 0.1 s apart (linear
        # interpolation would be 1e-5 m off), velocities derived by central differences
        assert (s.x, s.y) == pytest.approx((ref.x, ref.y), abs=1e-7)
        assert (s.vx, s.vy) == pytest.approx((ref.vx, ref.vy), abs=1e-5)
    assert traj.duration == pytest.approx(60.0)
    with pytest.raises(BagError, match='no topic /robot1/reference_trajectory'):
        load_reference(sim_bag, namespace='robot1')


def test_sim_reruns_a_recorded_reference(sim_bag):
    proc = subprocess.run([sys.executable, '-m', 'smnac_ros.cli', 'sim', '--trajectory-bag',
                           str(sim_bag), '--json'], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    m = json.loads(proc.stdout)
    assert m['duration_s'] == pytest.approx(60.0) and m['steady_rms_error_m'] < 0.005


def test_cli_start_until_limit_the_span(sim_run, sim_bag, tmp_path):
    proc = _report_cli(str(sim_bag), '--output', str(tmp_path / 'r'), '--json',
                       '--no-figures', '--until', '30')
    assert proc.returncode == 0, proc.stderr
    m = json.loads(proc.stdout)
    assert m['duration_s'] == pytest.approx(30.0)
    keep = sim_run.t <= 30.0 + 1e-9
    assert m['max_error_m'] == pytest.approx(float(np.max(sim_run.error[keep])))
    _one_line_error(_report_cli(str(sim_bag), '--start', '20', '--until', '10'),
                    'must be after --start')


def test_cli_namespace_reads_the_topics_under_it(sim_bag, tmp_path):
    ns_bag = write_bag(tmp_path / 'ns_bag', [(f'/robot1{m.topic}', m.msgtype, m.timestamp_ns,
                                              m.data) for m in iter_raw(sim_bag)])
    plain = _report_cli(str(sim_bag), '--output', str(tmp_path / 'r'), '--json',
                        '--no-figures')
    under = _report_cli(str(ns_bag), '--output', str(tmp_path / 'r_ns'), '--json',
                        '--no-figures', '--namespace', '/robot1')
    assert plain.returncode == 0 and under.returncode == 0, plain.stderr + under.stderr
    plain, under = json.loads(plain.stdout), json.loads(under.stdout)
    assert under.pop('bag') != plain.pop('bag')
    assert under == plain
    _one_line_error(_report_cli(str(ns_bag), '--no-figures', '--output', str(tmp_path / 'x')),
                    'no topic /odom')
    _one_line_error(_report_cli(str(sim_bag), '--no-figures', '--namespace', 'robot1',
                                '--output', str(tmp_path / 'y')), 'no topic /robot1/odom')


def test_the_switch_time_is_the_controllers_not_the_recorders(sim_run, sim_bag):
    """sw1_state received late (a loaded recorder) does not move the switch: state rows do."""
    run = load_run(sim_bag)
    assert switch_time(run) == pytest.approx(20.0) and not run.state  # from sw1_state
    # the controller's state rows: the SMNAC in the loop from the sample at 20 s on
    rows = {'t': run.t, 'sw1': (run.t >= 20.0 - 1e-9).astype(float)}
    late = dataclasses.replace(run, sw1_t=run.sw1_t + 1.3, state_t=run.t, state=rows)
    assert switch_time(late) == pytest.approx(20.0)
    summary, _ = analyse(late)
    for key in ('rms_error_before_switch_m', 'rms_error_after_switch_m', 'switch_time_s'):
        assert summary[key] == pytest.approx(sim_run.metrics[key], rel=1e-9), key
    # without the state rows the receipt of sw1_state is all a bag has
    bare = dataclasses.replace(late, state_t=None, state={})
    assert switch_time(bare) == pytest.approx(21.3)
