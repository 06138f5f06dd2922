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


# -- the profile, the schedules and the hook (issue 18: one loop for every scenario) -------

def _odometry(scn):
    """Run ``scn``; return the result and the odometry the controllers read, per instant."""
    seen = []

    def hook(step):
        o = step.odometry
        seen.append((o.x, o.y, o.psi, o.u, o.omega))

    return simulate(scn, hook=hook), np.array(seen)


def _on_grid(values, step):
    return np.allclose(values / step, np.round(values / step), rtol=0.0, atol=1e-6)


def test_pioneer2dx_real_quantises_the_odometry():
    from smnac_ros.core.drive import PROFILES
    p = PROFILES['pioneer2dx_real']
    common = {'controller': 'kinematic', 'duration': 20.0}
    real, odo = _odometry(Scenario(profile='pioneer2dx_real', **common))
    ideal, exact = _odometry(Scenario(**common))
    grids = (p['position_resolution'], p['position_resolution'], p['yaw_resolution'],
             p['linear_velocity_resolution'], p['angular_velocity_resolution'])
    for i, step in enumerate(grids):
        assert _on_grid(odo[:, i], step), i            # 1 mm, 2 pi / 4096, 1 mm/s, ...
        assert not _on_grid(exact[:, i], step), i      # ... which exact odometry is not on
    # the controllers read the quantised velocities (SimResult.x), the pose is ground truth
    assert np.array_equal(real.x, odo[:, 3:5])
    assert not _on_grid(real.pose[:, 0], p['position_resolution'])
    assert np.max(np.abs(real.pose[:, :2] - odo[:, :2])) <= 0.0005 + 1e-12


def test_pioneer2dx_real_delays_each_command_by_30_ms():
    # the robot's trajectory is what the commands give when each reaches the servos 30 ms
    # after its control instant: replayed open loop on a fresh model, exactly; applied on
    # time, they give another trajectory
    from smnac_ros.core.model import PioneerModel
    res = simulate(Scenario(controller='kinematic', duration=10.0, profile='pioneer2dx_real'))

    def replay(commands, delay):
        model = PioneerModel()
        pose, last = [], (0.0, 0.0)
        for cmd in commands:
            s = model.state
            pose.append((s.x, s.y, s.psi))
            if delay:
                model.step(*last, delay)
                model.step(*cmd, round(0.1 - delay, 9))
            else:
                model.step(*cmd, 0.1)
            last = cmd
        return np.array(pose)

    assert np.allclose(replay(res.cmd, 0.03), res.pose, rtol=0.0, atol=1e-12)
    assert np.max(np.abs(replay(res.cmd, 0.0) - res.pose)) > 1e-3
    # the ideal profile applies each command on time
    ideal = simulate(Scenario(controller='kinematic', duration=10.0))
    assert np.allclose(replay(ideal.cmd, 0.0), ideal.pose, rtol=0.0, atol=1e-12)


def test_accel_limits_ramp_the_command_the_robot_gets():
    # the setpoint the model acts on moves at most A T, ALPHA T per period, and is the command
    # replayed through the firmware's ramp; without limits the loop is unchanged
    A, ALPHA = 0.3, np.radians(100.0)
    setpoints = []
    start = {'initial_pose': (0.0, -0.5, 1.0)}      # off the path: hard commands
    scn = Scenario(controller='kinematic', duration=20.0, accel_limits=(A, ALPHA), **start)
    res = simulate(scn, hook=lambda step: setpoints.append(step.drive.setpoint))
    sp = np.array(setpoints)
    steps = np.abs(np.diff(sp, axis=0))
    assert np.max(steps[:, 0]) <= A * 0.1 + 1e-12
    assert np.max(steps[:, 1]) <= ALPHA * 0.1 + 1e-12
    assert np.max(steps[:, 0]) > 0.99 * A * 0.1      # the limits bite at the start
    assert np.max(steps[:, 1]) > 0.99 * ALPHA * 0.1
    assert res.cmd[0, 0] > 2.0 * A * 0.1              # the command itself jumps from rest
    free = simulate(Scenario(controller='kinematic', duration=20.0, **start))
    assert np.max(np.abs(free.pose - res.pose)) > 1e-3
    same = simulate(Scenario(controller='kinematic', duration=20.0, accel_limits=None, **start))
    assert np.array_equal(same.pose, free.pose) and np.array_equal(same.cmd, free.cmd)


def test_a_theta_schedule_changes_the_plant_at_its_times():
    from smnac_ros.core.model import PioneerModel
    heavy = PIONEER_2DX.loaded(3.0)
    seen = []
    scn = Scenario(controller='kinematic', duration=20.0,
                   theta_schedule=[(5.0, heavy), (12.34, PIONEER_3DX)])
    res = simulate(scn, hook=lambda step: seen.append(step.model.theta))
    t = res.t
    assert all(th == PIONEER_2DX for th in np.array(seen, dtype=object)[t < 5.0 - 1e-9])
    assert all(th == heavy for th in np.array(seen, dtype=object)[(t > 4.99) & (t < 12.3)])
    assert all(th == PIONEER_3DX for th in np.array(seen, dtype=object)[t > 12.35])
    # inside a control period (12.34 s) the change comes at its time, not at an instant:
    # replayed open loop with the change at 12.34 s the trajectory is the same, at 12.4 s not

    def replay(at):
        model = PioneerModel()
        pose = []
        for k, cmd in enumerate(res.cmd):
            s = model.state
            pose.append((s.x, s.y, s.psi))
            tk = round(0.1 * k, 9)
            if tk == 5.0:
                model.theta = heavy
            if tk < at < tk + 0.1 - 1e-9:
                model.step(*cmd, round(at - tk, 9))
                model.theta = PIONEER_3DX
                model.step(*cmd, round(tk + 0.1 - at, 9))
            else:
                if abs(tk - at) < 1e-9:
                    model.theta = PIONEER_3DX
                model.step(*cmd, 0.1)
        return np.array(pose)

    assert np.allclose(replay(12.34), res.pose, rtol=0.0, atol=1e-9)
    assert np.max(np.abs(replay(12.4) - res.pose)) > 1e-6
    # before the first change the run is that of the robot without a schedule
    plain = simulate(Scenario(controller='kinematic', duration=20.0))
    upto = t <= 5.0 + 1e-9
    assert np.array_equal(plain.pose[upto], res.pose[upto])
    assert not np.array_equal(plain.pose[t > 6.0], res.pose[t > 6.0])


def test_a_theta_schedule_generalises_load_change_time():
    # the one payload change of load_change_time (pioneer_sim's, done by the model at its
    # first internal step at or after the time), as a schedule: at a control instant, the
    # same run to the last bit
    loaded = PIONEER_2DX.loaded(3.0)
    for controller in ('kinematic', 'smnac'):
        common = {'duration': 80.0, 'switch_at': 10.0, 'controller': controller}
        one = simulate(Scenario(load_change_time=50.0, loaded_theta=loaded, **common))
        sched = simulate(Scenario(theta_schedule=[(50.0, loaded)], **common))
        assert np.array_equal(one.pose, sched.pose) and one.metrics == sched.metrics
        none = simulate(Scenario(**common))
        assert (sched.metrics['steady_rms_error_m']
                > 1.5 * none.metrics['steady_rms_error_m']), controller


def test_a_disturbance_schedule_acts_from_its_time_on():
    from smnac_ros.core.model import Disturbance
    slope = Disturbance(delta_x=(-0.05, 0.0))
    common = {'controller': 'kinematic', 'duration': 20.0}
    plain = simulate(Scenario(**common))
    res = simulate(Scenario(disturbance_schedule=[(10.0, slope), (15.0, Disturbance())],
                            **common))
    upto = res.t <= 10.0 + 1e-9
    assert np.array_equal(plain.pose[upto], res.pose[upto])
    assert np.max(np.abs(plain.x[res.t > 10.5, 0] - res.x[res.t > 10.5, 0])) > 1e-3


def test_an_external_sw1_schedule_toggles_at_its_times():
    seen = []
    scn = Scenario(switch_at=None, duration=20.0,
                   sw1_schedule=[(5.0, True), (8.05, False), (12.0, True), (12.0, False),
                                 (15.0, True)])
    res = simulate(scn, hook=lambda step: seen.append(step.sw1.on))
    t = res.t
    expect = (((t >= 5.0 - 1e-9) & (t < 8.1 - 1e-9))     # 8.05: the next instant, 8.1 s
              | (t >= 15.0 - 1e-9))                       # at 12 s on and off again: off
    assert np.array_equal(res.sw1, expect) and np.array_equal(np.array(seen), expect)
    # the SMNAC is in the loop exactly while Sw1 is on, and the switches blend
    assert np.all(np.isfinite(res.g_hat[expect])) and np.all(np.isnan(res.g_hat[~expect]))
    assert np.array_equal(res.cmd[t < 5.0 - 1e-9], res.x_ref[t < 5.0 - 1e-9])
    # None: Sw1 never goes on by time (no schedule: kinematic control throughout)
    off = simulate(Scenario(switch_at=None, duration=10.0))
    assert not off.sw1.any() and np.array_equal(off.cmd, off.x_ref)
    # switch_at and a schedule together: on at switch_at, then the schedule
    both = simulate(Scenario(switch_at=2.0, duration=10.0, sw1_schedule=[(6.0, False)]))
    assert np.array_equal(both.sw1, (both.t >= 2.0 - 1e-9) & (both.t < 6.0 - 1e-9))


def test_a_hook_ends_the_run_and_sees_the_loop():
    calls = []

    def hook(step):
        calls.append((step.k, step.t, step.out.u1, step.x_ref))
        assert step.drive is not None and step.drive.delay_ns == 30_000_000
        return step.k == 10

    res = simulate(Scenario(duration=20.0, profile='pioneer2dx_real'), hook=hook)
    assert len(res.t) == 11 and [c[0] for c in calls] == list(range(11))
    assert [c[2] for c in calls] == res.cmd[:, 0].tolist()
    assert [c[3] for c in calls] == [tuple(r) for r in res.x_ref.tolist()]


@pytest.mark.parametrize('fields, message', [
    ({'profile': 'pioneer3'}, "unknown profile 'pioneer3'"),
    ({'profile': 'pioneer2dx_real', 'control_period': 0.03}, '30 ms command delay'),
    ({'a': 0.0}, 'a (point h ahead of the axle) must be a positive'),
    ({'a': 0.3}, 'point h must be the same point'),
    ({'switch_at': -1.0}, 'switch time must be >= 0'),
    ({'theta_schedule': [(5.0, PIONEER_3DX), (4.0, PIONEER_2DX)]}, 'must be in time order'),
    ({'theta_schedule': [(-1.0, PIONEER_3DX)]}, 'the time must be a number of seconds'),
    ({'theta_schedule': [(500.0, PIONEER_3DX)]}, 'duration = 160'),
    ({'theta_schedule': [(5.0, (1, 2, 3, 4, 5, 6))]}, 'must be a Theta'),
    ({'theta_schedule': [5.0]}, 'must be a (time, a Theta) pair'),
    ({'disturbance_schedule': [(5.0, PIONEER_3DX)]}, 'must be a Disturbance'),
    ({'sw1_schedule': [(5.0, 1)]}, 'must be True (on) or False (off)'),
    ({'sw1_schedule': [(float('nan'), True)]}, 'sw1_schedule[0]: the time'),
    ({'sw1_schedule': [(5.0, True)], 'controller': 'kinematic'}, 'needs a dynamic controller'),
    ({'theta_schedule': [(5.0, PIONEER_3DX)], 'load_change_time': 8.0,
      'loaded_theta': PIONEER_3DX}, 'put the payload change into theta_schedule'),
    ({'load_change_time': 8.0}, 'go together'),
    ({'accel_limits': (0.0, 1.0)}, 'accel_limits must be positive'),
    ({'accel_limits': 0.3}, 'accel_limits must be two numbers'),
])
def test_scenario_refuses_bad_fields(fields, message):
    from smnac_ros.core.errors import ConfigError
    from smnac_ros.core.kinematic import KinematicController
    if fields.get('a') == 0.3:
        fields = {**fields, 'kinematic': KinematicController(a=0.2)}
    with pytest.raises(ConfigError) as err:
        simulate(Scenario(**fields))
    assert message in str(err.value)


def test_the_offline_loop_and_the_demo_share_the_delay_check():
    # one check (core.drive.check_control_period): the demo refuses what the loop refuses
    import argparse
    from smnac_ros.cli import demo
    from smnac_ros.core.errors import ConfigError
    parser = argparse.ArgumentParser()
    demo.add_parser(parser.add_subparsers())
    for period, ok in ((0.03, False), (0.031, True)):
        args = parser.parse_args(['demo', '--profile', 'pioneer2dx_real', '--control-period',
                                  str(period), '--domain-id', '90'])
        scn = Scenario(profile='pioneer2dx_real', control_period=period, duration=1.0)
        if ok:
            demo._options(args)
            scn.validate()
        else:
            with pytest.raises(ConfigError, match='30 ms command delay'):
                demo._options(args)
            with pytest.raises(ConfigError, match='30 ms command delay'):
                scn.validate()
