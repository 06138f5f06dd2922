"""
End to end: the four nodes as separate processes over real DDS (ROS domains 70..75).

Every run goes through smnac_ros.graph.run_graph, the code ``smnac demo`` runs: the nodes
start the way ``ros2 run`` would, the sim paused until the graph is connected, Sw1 through
its service. The figures each test measures are printed (``pytest -s`` shows them).
"""

import numpy as np
import pytest

from rclpy.executors import SingleThreadedExecutor

from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.metrics import distance_error
from smnac_ros.core.model import PIONEER_2DX, point_h
from smnac_ros.core.reference import merge
from smnac_ros.core.trajectory import figure8
from smnac_ros.graph import (
    graph_env,
    graph_processes,
    GraphConfig,
    make_monitor,
    MONITOR_TOPICS,
    ProcessGroup,
    ros_context,
    run_graph,
    run_metrics,
    spin_until,
    start_graph,
)
from std_srvs.srv import SetBool

pytestmark = pytest.mark.timeout(180)

LOADED = PIONEER_2DX.loaded(2.0)
A = 0.2


def test_loaded_robot_figure_eight_with_sw1_switched_on_mid_run(tmp_path):
    cfg = GraphConfig(robot_theta=LOADED, time_scale=3.0)
    run = run_graph(cfg, 70, 40.0, 20.0, topics=MONITOR_TOPICS + ('velref',),
                    log_dir=tmp_path)
    m = run.monitor
    t_sw = m.switch_time()
    assert t_sw == 20.0
    got = run_metrics(m, A, 40.0, t_sw)
    assert got['samples'] == 401
    before, after = got['rms_error_before_switch_m'], got['rms_error_after_switch_m']
    print(f'\nloaded robot (theta1, theta2 x2), figure eight x3, Sw1 at 20 s: RMS error '
          f'before {1000 * before:.2f} mm, after {1000 * after:.2f} mm; '
          f'{run.speedup:.1f}x real time')
    assert after < 0.2 * before
    # before the switch cmd_vel is the kinematic velocity reference, bit for bit
    early = [k for k in m.cmd if k < 20 * 10 ** 9]
    assert len(early) == 200 and all(m.cmd[k] == m.velref[k] for k in early)
    assert any(m.cmd[k] != m.velref[k] for k in m.cmd if k >= 20 * 10 ** 9)
    # no kick at the switch: the first command after it is the last one before it
    assert m.cmd[20 * 10 ** 9] == m.cmd[19_900_000_000]
    # and the graph is the offline loop: to rounding before the switch; after it within 1 %
    # (the SMNAC's dead zone |S| < Phi turns rounding-level differences of the inputs, the
    # yaw through a quaternion, t = k T or stamp / 1e9, into a different adaptation step)
    ref = simulate(Scenario(robot_theta=LOADED, trajectory=figure8(3.0), duration=40.0,
                            switch_at=20.0, control_period=0.1)).metrics
    assert got['rms_error_before_switch_m'] == pytest.approx(
        ref['rms_error_before_switch_m'], rel=1e-9)
    for key in ('rms_error_after_switch_m', 'max_error_m', 'iae_m_s', 'control_effort'):
        assert got[key] == pytest.approx(ref[key], rel=1e-2), key


def test_lockstep_is_repeatable_and_faster_than_real_time(tmp_path):
    cfg = GraphConfig(robot_theta=LOADED, time_scale=4.0, overrides={
        'pioneer_sim': {'velocity_noise_std': [0.005, 0.01], 'seed': 7}})
    runs = [run_graph(cfg, 71, 15.0, 0.0, topics=('truth', 'odom', 'cmd', 'reference'),
                      log_dir=tmp_path / str(i)) for i in range(2)]
    odom = [r.monitor.odom for r in runs]
    stamps = sorted(k for k in odom[0] if k <= 15 * 10 ** 9)
    assert len(stamps) == 151
    assert all(odom[0][k] == odom[1][k] for k in stamps)   # bitwise
    assert all(runs[0].monitor.cmd[k] == runs[1].monitor.cmd[k] for k in stamps)
    speed = min(r.speedup for r in runs)
    print(f'\nlockstep: two runs, identical odometry at all 151 steps; {speed:.1f}x real time')
    assert speed > 2.0


def test_closed_loop_under_the_pioneer2dx_real_profile(tmp_path):
    cfg = GraphConfig(time_scale=3.0, profile='pioneer2dx_real')
    run = run_graph(cfg, 72, 40.0, 20.0, topics=MONITOR_TOPICS + ('odom',),
                    log_dir=tmp_path)
    m = run.monitor
    got = run_metrics(m, A, 40.0, m.switch_time())
    before, after = got['rms_error_before_switch_m'], got['rms_error_after_switch_m']
    print(f'\npioneer2dx_real profile (10 Hz, mm / 1/4096 turn quantisation, 30 ms delay), '
          f'figure eight x3: RMS error before Sw1 {1000 * before:.2f} mm, after '
          f'{1000 * after:.2f} mm, max {1000 * got["max_error_m"]:.1f} mm')
    assert after < 0.01 and after < 0.5 * before
    x = np.array([v[0] for v in m.odom.values()])
    assert np.allclose(x, np.round(x * 1000.0) / 1000.0, atol=1e-12)  # whole millimetres


def test_real_time_graph_under_the_pioneer2dx_real_profile(tmp_path):
    cfg = GraphConfig(lockstep=False, time_scale=4.0, profile='pioneer2dx_real')
    run = run_graph(cfg, 74, 12.0, 0.0, topics=('truth', 'odom', 'reference', 'cmd'),
                    log_dir=tmp_path, timeout=60.0)
    m = run.monitor
    stamps = sorted(m.truth)
    rate = (len(stamps) - 1) / ((stamps[-1] - stamps[0]) / 1e9)
    got = run_metrics(m, A, 12.0, None)
    t = np.array(stamps) / 1e9
    last = t >= t[-1] - 4.0
    ref = merge(m.references())
    h = np.array([point_h(*m.truth[k], A) for k in stamps])
    h_ref = np.array([ref.evaluate(ti)[:2] for ti in t])
    err = distance_error(h_ref, h)
    late = float(np.sqrt(np.mean(err[last] ** 2)))
    print(f'\nreal time, pioneer2dx_real profile: odometry at {rate:.1f} Hz, RMS error over '
          f'the last 4 s {1000 * late:.1f} mm (whole run {1000 * got["rms_error_m"]:.1f} mm, '
          'from a start behind the reference)')
    assert 8.0 < rate < 12.0
    assert late < 0.03


def test_a_namespaced_graph_beside_an_unnamespaced_one(tmp_path):
    """Two lockstep graphs in one domain: each its own topics, references and clock."""
    domain = 73
    cfgs = [GraphConfig(time_scale=4.0, sw1_initially_on=True, start_paused=True),
            GraphConfig(namespace='/robot1', own_clock=True, trajectory='circle',
                        time_scale=2.0, sw1_initially_on=True, start_paused=True)]
    groups = [ProcessGroup(graph_env(domain), tmp_path / str(i)) for i in range(2)]
    duration = 15.0
    with ros_context(domain) as ctx:
        monitors = [make_monitor(ctx, c.namespace, c.stamped, name=f'monitor{i}')
                    for i, c in enumerate(cfgs)]
        ex = SingleThreadedExecutor(context=ctx)
        for mon in monitors:
            ex.add_node(mon)
        try:
            for g, mon, c in zip(groups, monitors, cfgs):
                start_graph(g, ex, mon, graph_processes(c), unpause=False)
            # one /clock publisher per clock topic: the un-namespaced sim's and robot1's own
            assert monitors[0].count_publishers('/clock') == 1
            assert monitors[0].count_publishers('/robot1/clock') == 1
            for mon in monitors:
                future = mon.pause_client.call_async(SetBool.Request(data=False))
                spin_until(ex, future.done, 10.0, groups)
            spin_until(ex, lambda: all(mon.elapsed >= duration for mon in monitors), 90.0,
                       groups, 'both graphs to run 15 s')
        finally:
            for g in groups:
                g.stop()
            ex.shutdown()
    errors = []
    for mon, other in ((monitors[0], monitors[1]), (monitors[1], monitors[0])):
        own = run_metrics(mon, A, duration, None)
        mon_ref = mon.reference_msgs
        mon.reference_msgs = other.reference_msgs
        cross = run_metrics(mon, A, duration, None)
        mon.reference_msgs = mon_ref
        errors.append((own['steady_rms_error_m'], cross['steady_rms_error_m']))
        assert own['samples'] == 151
    print('\nnamespaced graphs: steady RMS error to its own reference / to the other one: '
          f'/ {1000 * errors[0][0]:.2f} / {1000 * errors[0][1]:.0f} mm, '
          f'/robot1 {1000 * errors[1][0]:.2f} / {1000 * errors[1][1]:.0f} mm')
    for own, cross in errors:
        assert own < 0.01 and cross > 0.2
