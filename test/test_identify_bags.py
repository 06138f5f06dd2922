"""
``smnac identify`` on bags: offline runs, real graph runs (ROS domain 24), other writers.

Bags of the ``excitation`` reference under the kinematic controller (Sw1 off), from robots of
known theta: ``smnac sim --output`` (ideal odometry, 120 s), and two runs of the ROS graph with
the ``pioneer2dx_real`` profile (10 Hz, quantised odometry, 30 ms command delay) plus velocity
noise, 20 s each, recorded by bag_recorder. Bags written with rosbags directly (plain Twist
without a header, sqlite3; TwistStamped under a namespace) read the same as the arrays.
"""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from ros_harness import running, TestNode
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

from smnac_ros.cli import main
from smnac_ros.core.config import load_params
from smnac_ros.core.identify import identify
from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.model import PioneerModel, ROBOTS
from smnac_ros.core.trajectory import excitation
from smnac_ros.graph import (
    graph_env, GraphConfig, NodeProcess, ProcessGroup, recorder_process, ros_context, run_graph)

pytestmark = pytest.mark.timeout(240)

DOMAIN = 24
NODE_DOMAIN = 26  # the node that loads the parameter file
SMNAC = [sys.executable, '-m', 'smnac_ros.cli']
MAIN = [0, 1, 3, 5]  # theta1, theta2, theta4, theta6
OFFLINE_ROBOTS = ('pioneer2dx', 'pioneer3dx', 'pioneer2dx_loaded')
GRAPH_ROBOTS = ('pioneer2dx', 'pioneer3dx', 'pioneer2dx_loaded')
GRAPH_DURATION = 20.0
VELOCITY_NOISE = [0.005, 0.01]  # m/s, rad/s
EPOCH_NS = 1_765_000_000 * 10**9  # a wall-clock bag: stamps since 1970


def identify_json(capsys, *argv):
    capsys.readouterr()
    rc = main(['identify', *map(str, argv), '--json'])
    out = capsys.readouterr()
    assert rc == 0, out.err
    return json.loads(out.out)


def identify_error(capsys, *argv):
    capsys.readouterr()
    rc = main(['identify', *map(str, argv)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count('\n') == 1 and err.startswith('smnac identify: error: ')
    return err


def rel_errors(theta, name):
    return np.abs(np.array(theta) / np.array(ROBOTS[name].as_tuple()) - 1.0)


@pytest.fixture(scope='module')
def sim_bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('identify_sim')
    bags = {}
    for name in OFFLINE_ROBOTS:
        out = root / name
        proc = subprocess.run([*SMNAC, 'sim', '--controller', 'kinematic', '--trajectory',
                               'excitation', '--duration', '120', '--robot-theta', name,
                               '--output', str(out)], capture_output=True, text=True,
                              timeout=60)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        bags[name] = out / 'bag'
    return bags


@pytest.fixture(scope='module')
def graph_bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('identify_graph')
    bags = {}
    for name in GRAPH_ROBOTS:
        cfg = GraphConfig(trajectory='excitation', profile='pioneer2dx_real',
                          robot_theta=ROBOTS[name],
                          overrides={'pioneer_sim': {'velocity_noise_std': VELOCITY_NOISE}})
        out = root / name
        run_graph(cfg, DOMAIN, GRAPH_DURATION, None, log_dir=out / 'logs', timeout=90.0,
                  extra=[recorder_process(out / 'bag', 'mcap')])
        bags[name] = out / 'bag'
    return bags


@pytest.mark.parametrize('name', OFFLINE_ROBOTS)
def test_offline_bags_give_theta_within_5_percent(sim_bags, capsys, name):
    res = identify_json(capsys, sim_bags[name])
    err = rel_errors(res['theta'], name)
    print(f'\n{name}, smnac sim --output, ideal, 120 s: theta errors (%) '
          + ' '.join(f'{100 * e:.2f}' for e in err))
    assert err[MAIN].max() < 0.05
    assert res['warnings'] == [] and res['delay_s'] == 0.0
    assert res['usable'] and res['limited_share'] == [0.0, 0.0], res['reasons']
    assert res['samples'] > 1000 and len(res['std_error']) == 6
    assert res['cmd_timing'].startswith('receive times')


@pytest.mark.parametrize('name', GRAPH_ROBOTS)
def test_graph_runs_real_profile_with_noise_within_15_percent(graph_bags, capsys, name):
    res = identify_json(capsys, graph_bags[name], '--estimate-delay')
    err = rel_errors(res['theta'], name)
    print(f'\n{name}, ROS graph, pioneer2dx_real + noise {VELOCITY_NOISE}, '
          f'{GRAPH_DURATION:g} s: delay {1000 * res["delay_s"]:.0f} ms, theta errors (%) '
          + ' '.join(f'{100 * e:.2f}' for e in err) + f'; warnings {res["warnings"]}; '
          f'{res["summary"]}')
    assert err[MAIN].max() < 0.15
    assert res['usable'] and res['delay_at_edge'] == '', res['reasons']
    assert res['delay_s'] == pytest.approx(0.03, abs=0.015)
    assert res['cmd_timing'].startswith('header stamps')
    assert res['samples'] >= 150


def test_the_parameter_file_loads_in_smnac_sim_and_a_node(sim_bags, capsys, tmp_path):
    path = tmp_path / 'robot.yaml'
    res = identify_json(capsys, sim_bags['pioneer3dx'], '--output', path)
    assert load_params('smnac_controller', path)['nominal_theta'] == res['theta']
    assert load_params('pioneer_sim', path)['theta'] == res['theta']
    proc = subprocess.run([*SMNAC, 'sim', '--params-file', str(path), '--duration', '10',
                           '--json'], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)['nominal_theta'] == pytest.approx(res['theta'], rel=1e-12)
    # smnac_controller --ros-args --params-file FILE (the file alone: the node's defaults)
    group = ProcessGroup(graph_env(NODE_DOMAIN), tmp_path / 'logs')
    with ros_context(NODE_DOMAIN) as ctx:
        h = TestNode(ctx, 'test_identified_params', 'smnac_controller')
        spec = NodeProcess('smnac_controller', 'smnac_controller', {}, path)
        with running(h, group, spec, h.params.services_are_ready, 'smnac_controller'):
            assert list(h.get_param('nominal_theta')) == pytest.approx(res['theta'],
                                                                       rel=1e-12)


def _run_arrays(theta_name, control_period=0.02, duration=60.0, command=None):
    if command is None:
        run = simulate(Scenario(controller='kinematic', trajectory=excitation(),
                                robot_theta=ROBOTS[theta_name], duration=duration,
                                control_period=control_period))
        return run.t, run.x, run.cmd
    t = np.arange(0.0, duration, control_period)
    m = PioneerModel(theta=ROBOTS[theta_name])
    x, cmd = [], []
    for tk in t:
        x.append((m.state.u, m.state.omega))
        cmd.append(command(tk))
        m.step(*cmd[-1], control_period)
    return t, np.array(x), np.array(cmd)


def write_foreign_bag(path, t, x, cmd, storage='sqlite3', stamped=False, namespace='',
                      receive_lag_ns=0):
    """Write odometry and commands with rosbags' own Writer, as ros2 bag record would."""
    store = get_typestore(Stores.ROS2_JAZZY)
    T = store.types
    plugin = StoragePlugin.SQLITE3 if storage == 'sqlite3' else StoragePlugin.MCAP
    writer = Writer(path, version=9, storage_plugin=plugin)
    writer.open()
    cmd_type = 'geometry_msgs/msg/TwistStamped' if stamped else 'geometry_msgs/msg/Twist'
    odom_c = writer.add_connection(f'{namespace}/odom', 'nav_msgs/msg/Odometry', typestore=store)
    cmd_c = writer.add_connection(f'{namespace}/cmd_vel', cmd_type, typestore=store)

    def vec(a=0.0, b=0.0, c=0.0):
        return T['geometry_msgs/msg/Vector3'](x=a, y=b, z=c)

    def header(ns):
        return T['std_msgs/msg/Header'](
            stamp=T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9),
            frame_id='odom')

    for k, tk in enumerate(t):
        ns = EPOCH_NS + int(round(tk * 1e9))
        pose = T['geometry_msgs/msg/PoseWithCovariance'](
            pose=T['geometry_msgs/msg/Pose'](
                position=T['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0),
                orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)),
            covariance=np.zeros(36))
        twist = T['geometry_msgs/msg/TwistWithCovariance'](
            twist=T['geometry_msgs/msg/Twist'](linear=vec(float(x[k, 0])),
                                               angular=vec(0.0, 0.0, float(x[k, 1]))),
            covariance=np.zeros(36))
        odom = T['nav_msgs/msg/Odometry'](header=header(ns), child_frame_id='base_link',
                                          pose=pose, twist=twist)
        writer.write(odom_c, ns + receive_lag_ns,
                     store.serialize_cdr(odom, 'nav_msgs/msg/Odometry'))
        tw = T['geometry_msgs/msg/Twist'](linear=vec(float(cmd[k, 0])),
                                          angular=vec(0.0, 0.0, float(cmd[k, 1])))
        msg = T[cmd_type](header=header(ns), twist=tw) if stamped else tw
        writer.write(cmd_c, ns + receive_lag_ns, store.serialize_cdr(msg, cmd_type))
    writer.close()
    return path


def test_a_bag_of_another_writer_reads_the_same(capsys, tmp_path):
    t, x, cmd = _run_arrays('pioneer3dx')
    bag = write_foreign_bag(tmp_path / 'plain', t, x, cmd)
    res = identify_json(capsys, bag)
    core = identify(t, x[:, 0], x[:, 1], t, cmd[:, 0], cmd[:, 1], limits=(0.75, 1.75))
    # the bag's epoch stamps are shifted to the first odometry message (ns rounding)
    assert res['theta'] == pytest.approx(list(core.theta.as_tuple()), rel=1e-5, abs=1e-7)
    assert res['samples'] == core.samples
    assert rel_errors(res['theta'], 'pioneer3dx')[MAIN].max() < 0.01


def test_twist_stamped_under_a_namespace_is_timed_by_its_header(capsys, tmp_path):
    t, x, cmd = _run_arrays('pioneer2dx_loaded')
    bag = write_foreign_bag(tmp_path / 'stamped', t, x, cmd, storage='mcap', stamped=True,
                            namespace='/robot1', receive_lag_ns=7_000_000)
    res = identify_json(capsys, bag, '--namespace', 'robot1')
    assert res['cmd'] == '/robot1/cmd_vel' and res['cmd_timing'].startswith('header')
    assert rel_errors(res['theta'], 'pioneer2dx_loaded')[MAIN].max() < 0.01
    res = identify_json(capsys, bag, '--odom', '/robot1/odom', '--cmd', '/robot1/cmd_vel',
                        '--start', '10', '--until', '40')
    assert 0.45 * 1500 < res['samples'] <= 1500


def test_standing_still_and_a_straight_line_are_clear_errors(capsys, tmp_path):
    t, x, cmd = _run_arrays('pioneer2dx', 0.1, 30.0, command=lambda t: (0.0, 0.0))
    err = identify_error(capsys, write_foreign_bag(tmp_path / 'still', t, x, cmd))
    assert 'does not excite the linear channel' in err and 'angular channel' in err
    t, x, cmd = _run_arrays('pioneer2dx', 0.1, 30.0,
                            command=lambda t: (0.3 + 0.1 * math.sin(t), 0.0))
    err = identify_error(capsys, write_foreign_bag(tmp_path / 'line', t, x, cmd))
    assert 'does not excite the angular channel (omega' in err
    assert 'trajectory:=excitation' in err


def test_missing_bag_topics_and_data_are_one_line_errors(sim_bags, capsys, tmp_path):
    assert 'no such bag directory' in identify_error(capsys, tmp_path / 'nothing')
    bag = sim_bags['pioneer2dx']
    err = identify_error(capsys, bag, '--namespace', 'robot9')
    assert 'no topic /robot9/odom in the bag' in err
    assert 'has type nav_msgs/msg/Odometry' in identify_error(capsys, bag, '--cmd', 'odom')
    assert 'no usable stretch' in identify_error(capsys, bag, '--until', '0.5')
    assert 'after --start' in identify_error(capsys, bag, '--start', '5', '--until', '2')


def _synthetic_bag(tmp_path, name, **kwargs):
    """Write a run of test_identify_limits.simulate (a base not Eq. 2) as a foreign bag."""
    from test_identify_limits import simulate

    (t, u, w, ct, c1, c2), truth = simulate(**kwargs)
    assert np.array_equal(t, ct)
    bag = write_foreign_bag(tmp_path / name, t, np.stack([u, w], axis=1),
                            np.stack([c1, c2], axis=1), storage='mcap', stamped=True)
    return bag, truth


def test_an_acceleration_limited_base_gives_a_usable_model_and_says_why(capsys, tmp_path):
    bag, truth = _synthetic_bag(tmp_path, 'limited', seed=1)
    res = identify_json(capsys, bag, '--estimate-delay', '--output', tmp_path / 'r.yaml')
    assert res['usable'] and res['delay_s'] < 0.03
    assert res['limited_share'] == pytest.approx(list(truth), abs=0.05)
    assert res['accel_limits'][0] == pytest.approx(0.3, rel=0.1)
    capsys.readouterr()
    assert main(['identify', str(bag), '--estimate-delay']) == 0
    text = capsys.readouterr().out
    assert 'acceleration-limited (left out): linear ' in text and 'verdict: usable: ' in text


def test_an_unusable_model_is_written_marked_and_the_node_refuses_it(capsys, tmp_path):
    bag, _ = _synthetic_bag(tmp_path, 'limited', seed=1)
    path = tmp_path / 'unusable.yaml'
    capsys.readouterr()
    rc = main(['identify', str(bag), '--estimate-delay', '--keep-limited', '--output',
               str(path)])
    out = capsys.readouterr().out
    assert rc == 1  # written, marked, and a script can tell
    assert 'verdict: unusable: ' in out and 'upper end of the searched grid' in out
    assert load_params('smnac_controller', path)['identification_verdict'].startswith(
        'unusable')
    env = graph_env(NODE_DOMAIN)
    node = [sys.executable, '-m', 'smnac_ros.nodes.smnac_controller', '--ros-args',
            '--params-file', str(path)]
    proc = subprocess.run(node, env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'smnac_controller: error: nominal_theta comes from a model smnac identify marked ' \
           'unusable' in proc.stderr and 'accept_unusable_model:=true' in proc.stderr
    # the override: it starts, with the file's theta, and says so
    theta = load_params('smnac_controller', path)['nominal_theta']
    group = ProcessGroup(env, tmp_path / 'logs')
    with ros_context(NODE_DOMAIN) as ctx:
        h = TestNode(ctx, 'test_unusable_params', 'smnac_controller')
        spec = NodeProcess('smnac_controller', 'smnac_controller',
                           {'accept_unusable_model': True}, path)
        with running(h, group, spec, h.params.services_are_ready, 'smnac_controller'):
            assert list(h.get_param('nominal_theta')) == pytest.approx(theta, rel=1e-12)
            assert h.get_param('accept_unusable_model') is True
    log = (tmp_path / 'logs' / 'smnac_controller.log').read_text()
    assert 'accept_unusable_model: starting with a nominal_theta marked unusable' in log


def test_a_base_faster_than_its_odometry_is_exit_0_and_no_compensation(capsys, tmp_path):
    bag, _ = _synthetic_bag(tmp_path, 'fast', accel=None, first_order=(0.01, 0.01), seed=6)
    path = tmp_path / 'fast.yaml'
    capsys.readouterr()
    assert main(['identify', str(bag), '--output', str(path)]) == 0
    out = capsys.readouterr().out
    assert 'the base follows its commands within one odometry period' in out
    assert 'no dynamic compensation needed' in out
    figures = load_params('smnac_identify', path)
    assert figures['dynamic_compensation_needed'] is False and figures['usable'] is True
    assert max(figures['time_constant_upper_s']) < figures['odometry_period_s']


def test_the_excitation_within_given_limits_is_printed(capsys):
    capsys.readouterr()
    assert main(['identify', '--excitation', '--max-linear-accel', '0.3',
                 '--max-angular-accel', '1.745', '--json']) == 0
    out = json.loads(capsys.readouterr().out)
    assert 0.5 < out['excitation_time_scale'] < 0.7
    assert out['duration_s'] == pytest.approx(120.0 / out['excitation_time_scale'])
    assert main(['identify', '--excitation']) == 2
    assert main(['identify']) == 2
