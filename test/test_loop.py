"""The offline closed loop: stability matrix, the loaded-robot criterion, Sw1, config defaults."""

import numpy as np
import pytest

from smnac_ros.core.config import load_params, smnac_config
from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.metrics import rms
from smnac_ros.core.model import PIONEER_2DX, PIONEER_3DX
from smnac_ros.core.smnac import SmnacConfig
from smnac_ros.core.switch import Sw1
from smnac_ros.core.trajectory import figure8

pytestmark = pytest.mark.no_ros

ROBOTS = {'2dx': PIONEER_2DX, '3dx': PIONEER_3DX, 'loaded2dx': PIONEER_2DX.loaded(2.0)}
DEFAULTS = smnac_config(load_params('smnac_controller'))


def test_config_file_holds_the_dataclass_defaults():
    assert DEFAULTS == SmnacConfig()


@pytest.mark.parametrize('robot', sorted(ROBOTS))
@pytest.mark.parametrize('period', [0.1, 0.02])
@pytest.mark.parametrize('scale', [1.0, 4.0])
def test_smnac_stays_finite_and_tracks(robot, period, scale):
    duration = 160.0 / scale
    res = simulate(Scenario(robot_theta=ROBOTS[robot], control_period=period,
                            trajectory=figure8(scale), duration=duration, smnac=DEFAULTS))
    assert res.finite
    # bounded: the error never exceeds its initial 0.2 m offset by much, and ends small
    assert res.metrics['max_error_m'] < 0.25
    assert res.metrics['steady_rms_error_m'] < 0.01
    assert np.all(np.abs(res.cmd[:, 0]) <= 0.75) and np.all(np.abs(res.cmd[:, 1]) <= 1.75)
    assert np.all(np.isfinite(res.g_hat)) and np.all(np.isfinite(res.weight_norm))


def test_loaded_2dx_smnac_is_four_times_better_than_kinematic_only():
    common = {'robot_theta': ROBOTS['loaded2dx'], 'control_period': 0.1, 'smnac': DEFAULTS}
    smnac = simulate(Scenario(**common)).metrics['steady_rms_error_m']
    kinematic = simulate(Scenario(controller='kinematic', **common)).metrics[
        'steady_rms_error_m']
    assert smnac <= 0.25 * kinematic, (smnac, kinematic)


@pytest.mark.parametrize('controller', ['inverse-dynamics', 'adaptive-dynamics', 'kinematic'])
def test_baselines_stay_finite(controller):
    res = simulate(Scenario(controller=controller, robot_theta=ROBOTS['loaded2dx'],
                            trajectory=figure8(4.0), duration=40.0))
    assert res.finite and res.metrics['max_error_m'] < 0.5


def test_oracle_inverse_dynamics_beats_kinematic_only_at_100hz():
    common = {'robot_theta': PIONEER_2DX, 'nominal_theta': PIONEER_2DX, 'control_period': 0.01}
    oracle = simulate(Scenario(controller='inverse-dynamics', **common)).metrics
    kin = simulate(Scenario(controller='kinematic', **common)).metrics
    assert oracle['steady_rms_error_m'] < 0.5 * kin['steady_rms_error_m']


def test_sw1_kinematic_before_switch_then_smnac_without_a_kick():
    res = simulate(Scenario(robot_theta=ROBOTS['loaded2dx'], switch_at=40.0, duration=80.0))
    before = res.t < 40.0
    assert np.array_equal(res.cmd[before], res.x_ref[before])   # Sw1 off: cmd = x_ref
    assert not res.sw1[before].any() and res.sw1[~before].all()
    m = res.metrics
    assert m['rms_error_after_switch_m'] < 0.25 * m['rms_error_before_switch_m']
    # the before/after ratio alone holds for kinematic-only control too (the initial 0.2 m
    # offset is before Sw1): after Sw1 the dynamic controller must be in the loop, sending
    # its own command, and track the loaded robot far better than kinematic-only control
    # over the same span (measured 0.36 mm against 5.97 mm)
    after = ~before
    assert np.all(np.isfinite(res.g_hat[after])) and np.all(np.isnan(res.g_hat[before]))
    assert np.max(np.abs(res.cmd[after] - res.x_ref[after])) > 1e-3
    kin = simulate(Scenario(controller='kinematic', robot_theta=ROBOTS['loaded2dx'],
                            switch_at=40.0, duration=80.0))
    assert np.array_equal(kin.t, res.t)
    assert m['rms_error_after_switch_m'] < 0.25 * rms(kin.t[after], kin.error[after])
    # the blended switch steps the command no more than normal tracking does at 10 Hz
    steps = np.hypot(*np.diff(res.cmd, axis=0).T)
    typical = np.max(steps[(res.t[1:] > 20.0) & (res.t[1:] < 39.0)])
    assert m['command_step_at_switch'] <= 1.5 * typical
    no_blend = simulate(Scenario(robot_theta=ROBOTS['loaded2dx'], switch_at=40.0,
                                 duration=80.0, blend_time=0.0)).metrics
    assert m['command_step_at_switch'] < no_blend['command_step_at_switch']


class _Const:
    """A dynamic controller that always commands (1, 1) and keeps what Sw1 says it applied."""

    def __init__(self):
        self.applied = []

    def update(self, t, x, x_ref, applied=None):
        from smnac_ros.core.baselines import Command
        self.applied.append(applied)
        return Command(1.0, 1.0)


def test_sw1_blends_both_ways():
    sw1 = Sw1(_Const(), blend_time=1.0)
    assert sw1.step(0.0, (0.0, 0.0), (0.0, 0.0))[:2] == (0.0, 0.0)
    assert 'on' in sw1.set(True, 0.0)
    out = [sw1.step(t, (0.0, 0.0), (0.0, 0.0))[:2] for t in (0.0, 0.5, 1.0)]
    assert out == [(0.0, 0.0), (0.5, 0.5), (1.0, 1.0)]
    # the controller learns from what the robot got over the last interval: the blend, not
    # its own (1, 1)
    assert sw1.controller.applied == [(0.0, 0.0), (0.0, 0.0), (0.5, 0.5)]
    sw1.set(False, 2.0)
    assert sw1.step(2.5, (0.0, 0.0), (0.0, 0.0))[:2] == (0.5, 0.5)
    assert sw1.step(3.0, (0.0, 0.0), (0.0, 0.0))[:2] == (0.0, 0.0)
    assert 'already off' in sw1.set(False, 3.0)


def test_same_seed_same_run_with_noise():
    from smnac_ros.core.model import Disturbance
    scn = {'disturbance': Disturbance(velocity_noise_std=(0.005, 0.01)), 'duration': 20.0,
           'seed': 7}
    a, b = simulate(Scenario(**scn)), simulate(Scenario(**scn))
    assert np.array_equal(a.pose, b.pose)
    c = simulate(Scenario(**{**scn, 'seed': 8}))
    assert not np.array_equal(a.pose, c.pose)
