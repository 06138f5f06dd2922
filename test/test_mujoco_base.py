"""
Tests of the MuJoCo differential-drive base (smnac_ros.plants.mujoco_base).

Every number is a measured property of the plant against what its firmware and geometry say
it must do; the tolerances are justified where they are used. Without mujoco the tests skip
(``pip install mujoco``), and under `make test` (SMNAC_TEST_STRICT) they fail instead.
"""

from __future__ import annotations

import math
import sys

from conftest import skip_or_fail
import numpy as np
import pytest
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.model import Disturbance
from smnac_ros.plants import mujoco_available, MujocoBase, MujocoBaseParams
from smnac_ros.plants import mujoco_base

pytestmark = pytest.mark.no_ros


@pytest.fixture(autouse=True)
def _needs_mujoco():
    if not mujoco_available():
        skip_or_fail('mujoco is not installed (pip install mujoco, or `make venv`)')


def run(base: MujocoBase, u1: float, u2: float, seconds: float, dt: float = 0.1):
    """Hold ``(u1, u2)`` for ``seconds`` in steps of ``dt``; return truth and odometry rows."""
    truth, odo = [], []
    for _ in range(int(round(seconds / dt))):
        s = base.step(u1, u2, dt)
        m = base.measure()
        truth.append((s.t, s.x, s.y, s.psi, s.u, s.omega))
        odo.append((m.t, m.x, m.y, m.psi, m.u, m.omega))
    return np.array(truth), np.array(odo)


def test_constant_command_reaches_steady_velocities():
    # the ramps take 0.3/0.3 = 1 s (u) and 0.4/1.745 = 0.23 s (omega); 4 s later the PI
    # loops' integrators have removed the mean error of the wheel speeds, so the odometry
    # (from the wheel speeds) matches the command to within the contact's ripple: measured
    # |mean error| < 3e-4 m/s and 5e-4 rad/s, peak-to-peak < 0.01: the tolerances below are
    # 10x the mean error and well under the 1 mm/s of a Pioneer's reported speed x 5. The
    # ground truth is up to 0.5 % off (the soft contact shortens the rolling radius), so it
    # gets 1 % (0.003 m/s, 0.004 rad/s)
    base = MujocoBase()
    truth, odo = run(base, 0.3, 0.4, 6.0)
    steady = slice(-20, None)   # the last 2 s
    assert abs(odo[steady, 4].mean() - 0.3) < 0.003
    assert abs(odo[steady, 5].mean() - 0.4) < 0.005
    assert np.ptp(odo[steady, 4]) < 0.02 and np.ptp(odo[steady, 5]) < 0.04
    assert abs(truth[steady, 4].mean() - 0.3) < 0.003
    assert abs(truth[steady, 5].mean() - 0.4) < 0.004
    # not at the command before the ramp has had the time (break-check of the window)
    assert odo[4, 4] < 0.2


def test_acceleration_limits_cap_the_rise_of_u_and_omega():
    # from rest to 0.6 m/s: the setpoint rises at exactly 0.3 m/s^2, the wheels follow it
    # within their loops' lag. The wheel speeds ripple by about +-0.003 m/s (contact), so
    # the rise is taken over 0.5 s: at most 0.15 m/s plus twice the ripple (0.33 m/s^2)
    base = MujocoBase()
    _, odo = run(base, 0.6, 0.0, 3.0)
    du = (odo[5:, 4] - odo[:-5, 4]) / 0.5
    assert du.max() < 0.33
    assert 0.27 < du[2:10].mean() < 0.33      # it does accelerate at the limit, not below
    assert base.setpoint[0] == pytest.approx(0.6)
    # omega: 100 deg/s^2 = 1.745 rad/s^2 to 1.5 rad/s takes 0.86 s. The setpoint rises by
    # exactly limit x servo period per tick; the wheels, whose PI loops catch up the lag they
    # built at the ramp's start, may rise faster for a moment: measured 1.09x the limit over
    # 0.3 s, hence 1.15x
    base = MujocoBase()
    setpoints, odo = [], []
    for _ in range(300):
        base.step(0.0, 1.5, 0.005)
        setpoints.append(base.setpoint[1])
        odo.append(base.wheel_odometry()[1])
    rise = np.diff(np.r_[0.0, setpoints])
    limit = math.radians(100.0)
    assert rise.max() == pytest.approx(limit * 0.005, rel=1e-9)
    assert np.count_nonzero(rise > 0.0) == math.ceil(1.5 / (limit * 0.005))
    odo = np.array(odo[::20])   # every 0.1 s
    dw = (odo[3:] - odo[:-3]) / 0.3
    assert dw.max() < 1.15 * limit and dw[1:5].mean() > 0.9 * limit
    assert odo[-1] == pytest.approx(1.5, abs=0.02)
    # the limit is the parameter: twice the limit, twice the rise
    base = MujocoBase(MujocoBaseParams(trans_accel=0.6))
    _, odo = run(base, 0.6, 0.0, 3.0)
    assert 0.54 < (odo[5, 4] - odo[1, 4]) / 0.4 < 0.66


def _rise_time(payload: float) -> tuple[float, float]:
    """Return the time from 0.05 to 0.45 m/s on a hard step, and the peak torque (N m)."""
    base = MujocoBase(MujocoBaseParams(trans_accel=5.0), payload=payload)
    u, tau = [], []
    for _ in range(300):
        base.step(0.5, 0.0, 0.005)
        u.append(base.wheel_odometry()[0])
        tau.append(max(abs(t) for t in base.torques))
    u = np.array(u)
    return (np.argmax(u > 0.45) - np.argmax(u > 0.05)) * 0.005, max(tau)


def test_a_payload_makes_the_torque_limit_bite():
    # a hard step (firmware limit 5 m/s^2, so the motors' 0.4 N m decide): 2 tau / (r m)
    # gives about 0.8 m/s^2 empty (10 kg with wheels and caster) and 0.4 with +10 kg;
    # measured 0.71 and 0.35 m/s^2 (the PI's lag, rolling friction)
    empty, tau_empty = _rise_time(0.0)
    loaded, tau_loaded = _rise_time(10.0)
    assert empty < 0.7 and loaded > 1.0
    assert loaded / empty > 1.7
    assert tau_loaded == pytest.approx(0.4)   # at the limit while it accelerates
    # under the firmware's 0.3 m/s^2 the payload hardly shows: both follow the ramp
    base = MujocoBase(payload=10.0)
    _, odo = run(base, 0.6, 0.0, 3.0)
    assert 0.27 < (np.diff(odo[:, 4]) / 0.1)[3:15].mean() < 0.33


def test_payload_changes_mass_mid_run_without_a_jump():
    base = MujocoBase()
    run(base, 0.3, 0.2, 2.0)
    before = base.state
    qpos = base.data.qpos.copy()
    base.payload = 10.0
    # mj_setConst ran on a scratch MjData: the state is untouched
    assert np.array_equal(base.data.qpos, qpos) and base.state == before
    b = base.model.body('chassis')
    assert b.mass[0] == pytest.approx(9.0 + 0.1 + 10.0)     # box, caster, payload
    assert base.model.body_subtreemass[b.id] == pytest.approx(19.1 + 2 * 0.5)
    assert base._inertia0[2] * 19.1 / 9.1 == pytest.approx(b.inertia[2])
    # a schedule sets it at its time (the first servo tick at or after it)
    base = MujocoBase(payload_schedule=[(0.5, 10.0), (1.0, 0.0)])
    base.step(0.0, 0.0, 0.5)
    assert base.payload == 0.0
    base.step(0.0, 0.0, 0.005)
    assert base.payload == 10.0
    base.step(0.0, 0.0, 0.5)
    assert base.payload == 0.0
    with pytest.raises(ConfigError, match='payload'):
        base.payload = -1.0


def test_odometry_is_the_pioneer_formula_of_the_wheel_joint_velocities():
    base = MujocoBase()
    run(base, 0.25, -0.6, 2.0)
    # the joints' velocities through MuJoCo's named access, not the class's own indices
    wl = float(base.data.joint('left').qvel[0])
    wr = float(base.data.joint('right').qvel[0])
    r, track = 0.195 / 2.0, 0.33
    m = base.measure()
    assert m.u == pytest.approx(r * (wr + wl) / 2.0, abs=1e-12)
    assert m.omega == pytest.approx(r * (wr - wl) / track, abs=1e-12)
    assert wr < wl    # turning clockwise: the right wheel is the slower one
    # the dead-reckoned pose stays with the truth on a clean floor (<= 1 cm, 0.02 rad in 2 s)
    s = base.state
    assert math.hypot(m.x - s.x, m.y - s.y) < 0.01 and abs(m.psi - s.psi) < 0.02
    assert math.hypot(s.x, s.y) > 0.2     # and it did move
    assert (m.x, m.y, m.psi) != (s.x, s.y, s.psi)
    # the ground truth's pose instead, on request
    base = MujocoBase(odometry_pose='truth')
    run(base, 0.25, -0.6, 2.0)
    m, s = base.measure(), base.state
    assert (m.x, m.y, m.psi) == (s.x, s.y, s.psi)
    assert m.u == pytest.approx(base.wheel_odometry()[0], abs=1e-12)
    with pytest.raises(ConfigError, match='odometry_pose'):
        MujocoBase(odometry_pose='gps')


def test_straight_line():
    base = MujocoBase()
    base.reset(1.0, 2.0, 0.5)
    truth, _ = run(base, 0.3, 0.0, 10.0)
    x, y, psi = truth[-1, 1:4]
    along = (x - 1.0) * math.cos(0.5) + (y - 2.0) * math.sin(0.5)
    across = -(x - 1.0) * math.sin(0.5) + (y - 2.0) * math.cos(0.5)
    # 10 s at 0.3 m/s less the 1 s ramp's 0.15 m: 2.85 m, within the rolling radius' 0.5 %
    assert along == pytest.approx(2.85, rel=0.01)
    assert abs(across) < 1e-3 and abs(psi - 0.5) < 1e-3


def test_turning_in_place():
    base = MujocoBase()
    truth, odo = run(base, 0.0, 1.0, 4.0)
    # the ramp to 1 rad/s takes 1/1.745 = 0.573 s and loses 0.287 rad: 3.713 rad in 4 s
    turned = float(np.sum(np.diff(np.unwrap(np.r_[0.0, truth[:, 3]]))))
    assert turned == pytest.approx(4.0 - 0.5 / math.radians(100.0), rel=0.01)
    assert np.hypot(truth[:, 1], truth[:, 2]).max() < 0.005     # the axle stays put
    assert abs(odo[-1, 4]) < 0.003 and odo[-1, 5] == pytest.approx(1.0, abs=0.01)


def test_same_inputs_same_outputs():
    noise = Disturbance(velocity_noise_std=(0.0045, 0.008), process_std=(0.05, 0.1))

    def trace(seed):
        base = MujocoBase(disturbance=noise, seed=seed, payload_schedule=[(1.0, 5.0)])
        base.reset(0.1, -0.2, 0.3)
        rows = []
        for k in range(30):
            s = base.step(0.3 * math.sin(0.2 * k), 0.5 * math.cos(0.3 * k), 0.1)
            m = base.measure()
            rows.append((s.x, s.y, s.psi, s.u, s.omega, m.x, m.y, m.psi, m.u, m.omega))
        return np.array(rows)

    a, b = trace(3), trace(3)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, trace(4))   # the seed matters: the comparison can fail
    # reset restarts the same run
    base = MujocoBase(seed=1)
    first = run(base, 0.2, 0.3, 1.0)[0]
    base.reset()
    assert np.array_equal(first, run(base, 0.2, 0.3, 1.0)[0])


def test_what_does_not_apply_says_why():
    base = MujocoBase()
    with pytest.raises(ConfigError, match='no theta'):
        base.theta
    with pytest.raises(ConfigError, match='no theta'):
        base.theta = None
    with pytest.raises(ConfigError, match='no theta'):
        base.active_theta
    with pytest.raises(ConfigError, match='delta_r'):
        base.disturbance = Disturbance(delta_r=(0.01, 0.0))
    with pytest.raises(ConfigError, match='duration'):
        base.step(0.1, 0.0, -0.1)
    with pytest.raises(ConfigError, match='multiple'):
        MujocoBaseParams(servo_period=0.0055)
    # a non-finite command is a stop, as PioneerModel's
    assert base.saturate(math.nan, 1.0) == (0.0, 0.0)
    assert base.saturate(2.0, -3.0) == (0.75, -1.75)


def test_delta_x_pushes_the_chassis():
    # delta_x1 = 0.5 m/s^2 forwards against a robot told to stand still: the PI loops hold
    # it with at most m delta_x1 r / 2 = 10.1 * 0.5 * 0.0975 / 2 = 0.246 N m per wheel, less
    # what the caster's static friction takes (0.02 of its load, < 0.02 N m); measured 0.225
    base = MujocoBase(disturbance=Disturbance(delta_x=(0.5, 0.0)))
    truth, _ = run(base, 0.0, 0.0, 3.0)
    left, right = base.torques
    assert -0.246 <= left < -0.2 and right == pytest.approx(left, abs=0.01)
    assert abs(truth[-1, 1]) < 0.01       # held in place
    base.disturbance = Disturbance()
    run(base, 0.0, 0.0, 1.0)
    assert abs(base.torques[0]) < 0.02    # and released


def test_the_offline_loop_runs_on_it_through_the_plants_registry():
    from smnac_ros.core import loop
    from smnac_ros.core.model import PIONEER_2DX

    res = loop.simulate(loop.Scenario(controller='kinematic', duration=20.0, plant='mujoco'),
                        keep_controller=True)
    assert res.finite
    # kinematic-only control on this base tracks the figure eight within a few cm
    assert float(np.sqrt(np.mean(res.error[-50:] ** 2))) < 0.05
    assert res.error.max() < 0.3
    # the scenario's payload schedule reaches the base (the loop calls set_payload), its
    # options are MujocoBaseParams', and what it has not (theta, an unknown option) is refused
    seen = []

    def hook(step):
        seen.append(step.model.payload)

    loop.simulate(loop.Scenario(controller='kinematic', duration=2.0, plant='mujoco',
                                plant_options={'kp': 0.5}, payload_schedule=[(1.0, 4.0)]),
                  hook=hook)
    assert seen[0] == 0.0 and seen[-1] == 4.0
    with pytest.raises(ConfigError, match='unknown mujoco option'):
        loop.simulate(loop.Scenario(duration=1.0, plant='mujoco', plant_options={'kq': 1.0}))
    with pytest.raises(ConfigError, match='no theta'):
        loop.simulate(loop.Scenario(duration=1.0, plant='mujoco',
                                    theta_schedule=[(0.5, PIONEER_2DX.loaded(2.0))]))


def test_from_scenario_takes_what_applies_and_refuses_theta_changes():
    from smnac_ros.core.loop import Scenario
    from smnac_ros.core.model import PIONEER_2DX
    noise = Disturbance(velocity_noise_std=(0.01, 0.0))
    scn = Scenario(a=0.15, initial_pose=(0.5, -0.5, 1.0), max_linear_speed=0.4, seed=7,
                   disturbance=noise)
    base = MujocoBase.from_scenario(scn, payload_schedule=[(1.0, 5.0)])
    s = base.state
    assert (base.a, base.max_linear_speed, base.seed, base.disturbance) == (0.15, 0.4, 7, noise)
    assert s.x == pytest.approx(0.5, abs=1e-3) and s.y == pytest.approx(-0.5, abs=1e-3)
    assert s.psi == pytest.approx(1.0, abs=1e-6)
    assert base.h == pytest.approx((0.5 + 0.15 * math.cos(1.0), -0.5 + 0.15 * math.sin(1.0)),
                                   abs=1e-3)
    assert base.payload_schedule == [(1.0, 5.0)]
    for bad in (Scenario(load_change_time=10.0, loaded_theta=PIONEER_2DX.loaded(2.0)),
                Scenario(theta_schedule=[(10.0, PIONEER_2DX.loaded(2.0))])):
        with pytest.raises(ConfigError, match='payload_schedule'):
            MujocoBase.from_scenario(bad)


def test_missing_mujoco_is_a_config_error(monkeypatch):
    monkeypatch.setattr(mujoco_base, '_mujoco', None)
    monkeypatch.setitem(sys.modules, 'mujoco', None)    # import mujoco raises ImportError
    assert not mujoco_available()
    with pytest.raises(ConfigError, match='pip install mujoco'):
        MujocoBase()
