"""The excitation reference: bounded, exciting; identification from it closes the loop."""

from dataclasses import replace

from conftest import ros_imports
import numpy as np
import pytest

from smnac_ros.core.identify import identify
from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.model import PIONEER_2DX, PIONEER_3DX
from smnac_ros.core.trajectory import (
    excitation, EXCITATION_DURATION, figure8, make_trajectory, TRAJECTORIES)

pytestmark = pytest.mark.no_ros

#: a robot the package does not know: a loaded 3DX whose servos damp 20 % more
UNKNOWN = replace(PIONEER_3DX.loaded(1.8), theta4=PIONEER_3DX.theta4 * 1.2,
                  theta6=PIONEER_3DX.theta6 * 1.2)


def test_excitation_is_a_named_trajectory_through_the_origin():
    assert 'excitation' in TRAJECTORIES
    traj = make_trajectory('excitation')
    s = traj.sample(0.0)
    assert (s.x, s.y) == (0.0, 0.0)
    assert make_trajectory('excitation', 2.0).sample(5.0).x == pytest.approx(traj.sample(10.0).x)


def test_excitation_stays_in_a_two_metre_square():
    s = excitation().sample_many(np.arange(0.0, 10 * EXCITATION_DURATION, 0.05))
    assert np.abs(s[:, :2]).max() <= 0.95 + 1e-12  # amplitudes sum to 0.95 m per axis
    assert np.ptp(s[:, 0]) > 1.6 and np.ptp(s[:, 1]) > 1.6


def test_excitation_derivatives_are_consistent():
    traj, h = excitation(), 1e-5
    for t in (3.0, 47.0, 101.0):
        a, b = traj.sample(t - h), traj.sample(t + h)
        s = traj.sample(t)
        assert (s.vx, s.vy) == pytest.approx(((b.x - a.x) / 2 / h, (b.y - a.y) / 2 / h),
                                             rel=1e-6)
        assert (s.ax, s.ay) == pytest.approx(((b.vx - a.vx) / 2 / h, (b.vy - a.vy) / 2 / h),
                                             rel=1e-6)


def test_a_pioneer_on_the_excitation_sweeps_its_range():
    run = simulate(Scenario(controller='kinematic', trajectory=excitation(),
                            duration=EXCITATION_DURATION))
    u, w = run.x[:, 0], run.x[:, 1]
    assert 0.45 < u.max() < 0.75 and u.min() < -0.3  # forwards and backwards
    assert w.max() > 1.4 and w.min() < -1.4          # both ways, near the 1.75 rad/s limit
    assert np.std(np.diff(u) / 0.1) > 0.1            # accelerating all the time (m/s^2)
    assert np.mean(np.abs(u) > 0.2) > 0.4 and np.mean(np.abs(w) > 0.5) > 0.3
    assert run.metrics['max_error_m'] < 0.5          # the kinematic controller follows it


def excitation_run(theta, duration=EXCITATION_DURATION):
    run = simulate(Scenario(controller='kinematic', trajectory=excitation(), robot_theta=theta,
                            duration=duration))
    return identify(run.t, run.x[:, 0], run.x[:, 1], run.t, run.cmd[:, 0], run.cmd[:, 1],
                    limits=(0.75, 1.75))


@pytest.mark.parametrize('theta', [PIONEER_2DX, PIONEER_3DX, PIONEER_2DX.loaded(2.0), UNKNOWN],
                         ids=['2dx', '3dx', '2dx_loaded', 'unknown'])
def test_identification_from_an_offline_excitation_run(theta):
    res = excitation_run(theta)
    err = np.abs(np.array(res.theta.as_tuple()) / np.array(theta.as_tuple()) - 1.0)
    assert err[[0, 1, 3, 5]].max() < 0.01, err
    assert res.warnings == ()


def test_closing_the_loop_on_a_robot_the_package_does_not_know():
    ident = excitation_run(UNKNOWN).theta
    rms = {}
    for name, nominal, adapt in (('true', UNKNOWN, True), ('identified', ident, True),
                                 ('2dx', PIONEER_2DX, True), ('true frozen', UNKNOWN, False),
                                 ('identified frozen', ident, False),
                                 ('2dx frozen', PIONEER_2DX, False)):
        res = simulate(Scenario(trajectory=figure8(2.0), robot_theta=UNKNOWN,
                                nominal_theta=nominal, duration=160.0, adapt=adapt))
        rms[name] = res.metrics['steady_rms_error_m']
    print('\nsteady RMS (mm), figure eight x2, 160 s, loaded 3DX with theta4, theta6 x1.2: '
          + ', '.join(f'{k} {1000 * v:.3f}' for k, v in rms.items()))
    assert rms['identified'] <= 1.2 * rms['true']
    assert rms['identified frozen'] <= 1.2 * rms['true frozen']
    assert rms['2dx frozen'] > 3.0 * rms['identified frozen']  # what the identification buys


def test_smnac_demo_runs_the_excitation_at_its_own_time_scale():
    from smnac_ros.cli import build_parser
    from smnac_ros.cli.demo import _options
    from smnac_ros.graph import DEFAULT_TIME_SCALE
    with ros_imports():  # the demo's options check pioneer_sim's parameter table (a node)
        import smnac_ros.nodes.pioneer_sim  # noqa: F401

    parser = build_parser()
    opt = _options(parser.parse_args(['demo', '--trajectory', 'excitation', '--domain-id', '1']))
    assert opt.cfg.time_scale == 1.0 and opt.cfg.trajectory == 'excitation'
    opt = _options(parser.parse_args(['demo', '--domain-id', '1']))
    assert opt.cfg.time_scale == DEFAULT_TIME_SCALE
    opt = _options(parser.parse_args(['demo', '--trajectory', 'excitation', '--time-scale',
                                      '0.5', '--domain-id', '1']))
    assert opt.cfg.time_scale == 0.5
