"""The online estimate of the base's acceleration limits: a bank of ramp models."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smnac_ros.bench.scenarios import tight_turns
from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.model import PIONEER_2DX, PioneerModel
from smnac_ros.core.smnac import laws, Smnac, SmnacConfig
from smnac_ros.core.trajectory import figure8

#: a Pioneer firmware's limits (TransAccel 0.3 m/s^2, RotAccel 100 deg/s^2): on both grids
RAMP = (0.3, 1.745)


def _run(ramp: tuple[float, float] | None, backend: str = 'auto', seconds: float = 60.0,
         **cfg: object) -> Smnac:
    """
    Drive a first-order base (63 % in 0.3 s) with random command steps, Sw1 off, at 10 Hz.

    Behind ``ramp`` (the firmware's setpoint limiter, 1 ms substeps) or without one; the
    controller observes each sample with the command applied over the interval before it.
    """
    ctrl = Smnac(SmnacConfig(**{'estimate_acceleration_limits': True, **cfg}), PIONEER_2DX,
                 backend=backend)
    rng = np.random.default_rng(3)
    x, setpoint, u = np.zeros(2), np.zeros(2), np.zeros(2)
    dt, h = 0.1, 0.001
    for k in range(int(seconds / dt)):
        if k % 20 == 0:  # a new step every 2 s
            u = np.array([rng.uniform(-0.4, 0.4), rng.uniform(-1.2, 1.2)])
        ctrl.observe(k * dt, tuple(u), tuple(x), applied=tuple(u))
        for _ in range(int(round(dt / h))):
            if ramp is None:
                setpoint = u.copy()
            else:
                step = np.array(ramp) * h
                setpoint += np.clip(u - setpoint, -step, step)
            x += h * (setpoint - x) / 0.3
    return ctrl


def test_the_bank_finds_the_firmware_ramp():
    # the grids hold the Pioneer's limits; the command steps (up to 0.8 m/s, 2.4 rad/s) ask
    # far more than the ramp gives in a period
    assert _run(RAMP).acceleration_limits == pytest.approx(RAMP, abs=1e-12)


def test_a_base_without_a_ramp_gets_no_limit():
    assert _run(None).acceleration_limits == (0.0, 0.0)


def test_the_package_s_own_robot_gets_no_limit():
    # Eq. 2 (a loaded 2DX: its omega^2 and u omega terms are not in the bank's first-order
    # models) without a ramp: some ramp fits its nonlinearity a little better, not clearly
    ctrl = Smnac(SmnacConfig(estimate_acceleration_limits=True), PIONEER_2DX)
    robot = PioneerModel(theta=PIONEER_2DX.loaded(2.0))
    robot.reset()
    rng = np.random.default_rng(3)
    x, u = (0.0, 0.0), (0.0, 0.0)
    for k in range(600):
        if k % 20 == 0:
            u = (rng.uniform(-0.4, 0.4), rng.uniform(-1.2, 1.2))
        ctrl.observe(0.1 * k, u, x, applied=u)
        state = robot.step(u[0], u[1], 0.1)
        x = (state.u, state.omega)
    assert ctrl.acceleration_limits == (0.0, 0.0)


def test_tracking_the_figure_eight_on_the_package_s_robot_gets_no_limit():
    # closed loop, the command changes little: every ramp predicts almost alike, and some
    # a little better than none (the bank's models are first order, Eq. 2 is not)
    res = simulate(Scenario(robot_theta=PIONEER_2DX.loaded(2.0), trajectory=figure8(),
                            duration=160.0, control_period=0.1, switch_at=16.0, seed=1,
                            smnac=SmnacConfig(estimate_acceleration_limits=True)),
                   keep_controller=True)
    ctrl = res.controller
    assert ctrl.acceleration_limits == (0.0, 0.0)
    e2 = ctrl.state.bank_e2
    assert np.any(np.min(e2[:, 1:], axis=1) < e2[:, 0])  # ... a little better, not clearly


def test_nothing_is_estimated_before_the_window_nor_without_the_setting():
    assert _run(RAMP, seconds=15.0).acceleration_limits == (0.0, 0.0)  # window 20 s
    assert _run(RAMP, estimate_acceleration_limits=False).acceleration_limits == (0.0, 0.0)


def test_a_told_limit_is_used_and_the_other_estimated():
    ctrl = _run(RAMP, max_linear_acceleration=0.5)
    assert ctrl.acceleration_limits == pytest.approx((0.5, RAMP[1]), abs=1e-12)


def test_learning_takes_the_setpoint_of_the_estimated_ramp():
    # the same run with the estimate and without: g^ of the linear channel is learned from
    # the ramped setpoint (the truth: 1 / 0.3 s) instead of the command the base never had
    # (without the estimate the bound guard would freeze the blind g^ at the 2DX's 3.29 once
    # it reached g_min: off, to compare the learning)
    est, blind = _run(RAMP, seconds=120.0), _run(RAMP, seconds=120.0,
                                                 estimate_acceleration_limits=False,
                                                 bound_guard=False)
    g_true = 1.0 / 0.3
    err_est = abs(est.state.theta_g[0] - g_true)
    err_blind = abs(blind.state.theta_g[0] - g_true)
    assert err_est < 0.5 * err_blind, (est.state.theta_g, blind.state.theta_g)


def test_both_backends_estimate_alike():
    compiled, python = _run(RAMP, 'auto'), _run(RAMP, 'python')
    for key in ('bank_e2', 'bank_th', 'accel_hat', 'theta_g'):
        a, b = compiled.state[key], python.state[key]
        assert np.allclose(a, b, rtol=1e-9, atol=1e-12), key
    assert compiled.backend != python.backend or compiled.backend == 'python'
    assert math.isfinite(float(np.sum(compiled.state.bank_R)))


def test_a_state_file_carries_the_estimate():
    import json
    from smnac_ros.core.errors import StateFileError
    from smnac_ros.core.smnac.reconfigure import reconfigure
    ctrl = _run(RAMP)
    d = json.loads(json.dumps(ctrl.state_dict()))
    assert d['bank']['accel_hat'] == pytest.approx(list(RAMP), abs=1e-12)
    assert d['bank']['time'] == pytest.approx(ctrl.state.bank_time)
    cfg = SmnacConfig(estimate_acceleration_limits=True)
    fresh = Smnac(cfg, PIONEER_2DX)
    assert fresh.acceleration_limits == (0.0, 0.0)
    fresh.load_state_dict(d)
    # chosen at once, as the saving one chose, and judged on from its least squares
    assert fresh.acceleration_limits == pytest.approx(RAMP, abs=1e-12)
    for name in ('bank_R', 'bank_r', 'bank_th', 'bank_e2', 'bank_over'):
        assert np.array_equal(fresh.state[name], ctrl.state[name]), name
    assert np.any(ctrl.state.bank_over > 0.0)  # the random steps broke the smaller limits
    # a file of an earlier version (no 'over'): nothing broken yet
    older = json.loads(json.dumps(d))
    del older['bank']['over']
    legacy = Smnac(cfg, PIONEER_2DX)
    legacy.load_state_dict(older)
    assert not np.any(legacy.state.bank_over) and legacy.acceleration_limits == pytest.approx(
        RAMP, abs=1e-12)
    # other grids, or the estimate off: the bank does not apply (it starts afresh)
    other = Smnac(SmnacConfig(estimate_acceleration_limits=True,
                              linear_acceleration_grid=(0.9, 0.5, 0.45, 0.3, 0.2, 0.15, 0.1)),
                  PIONEER_2DX)
    other.load_state_dict(d)
    assert other.acceleration_limits == (0.0, 0.0) and other.state.bank_time == 0.0
    off = Smnac(SmnacConfig(), PIONEER_2DX)
    off.load_state_dict(d)
    assert off.state.bank_time == 0.0 and 'bank' not in off.state_dict()
    # a change of the regression (here the window) drops it with the least squares
    again = reconfigure(fresh, SmnacConfig(estimate_acceleration_limits=True,
                                           limit_estimate_window=30.0), PIONEER_2DX, True)
    assert again.state.bank_time == 0.0 and again.acceleration_limits == (0.0, 0.0)
    # a malformed bank is refused, naming what is wrong; nothing is installed
    for key, value, what in (('e2', np.full((2, 8), -1.0).tolist(), 'must be >= 0'),
                             ('over', np.full((2, 8), -1.0).tolist(), 'must be >= 0'),
                             ('accel_hat', [0.31, 1.745], 'not on its grid'),
                             ('R', np.zeros((2, 8, 3, 3)).tolist(), 'positive'),
                             ('th', [[1.0]], 'shape')):
        bad = json.loads(json.dumps(d))
        bad['bank'][key] = value
        target = Smnac(cfg, PIONEER_2DX)
        with pytest.raises(StateFileError, match=what):
            target.load_state_dict(bad)
        assert target.state.bank_time == 0.0


def _ramped_run(ramps, estimate=True, seconds=100.0):
    """
    Track the tight turns behind the firmware ramp ``ramps``, Sw1 on at 5 s.

    The rounded square at 0.3 m/s on the loaded 2DX (the bench's ramped2dx/tight at 0.1 s).

    Return the commands, the limits in use and the learned g^ at every control period.
    """
    rows = []

    def hook(step):
        s = step.controller.state
        rows.append((step.t, step.out.u1, step.out.u2, *s.accel_hat, *s.theta_g))

    res = simulate(Scenario(robot_theta=PIONEER_2DX.loaded(2.0), trajectory=tight_turns(),
                            duration=seconds, control_period=0.1, switch_at=5.0, seed=1,
                            accel_limits=ramps,
                            smnac=SmnacConfig(estimate_acceleration_limits=estimate)),
                   hook=hook, keep_controller=True)
    return np.array(rows), res


def test_an_estimated_limit_limits_how_fast_the_command_changes():
    rows, _ = _ramped_run(RAMP)
    cmd, hat = rows[:, 1:3], rows[:, 3:5]
    steps = np.abs(np.diff(cmd, axis=0))
    held = hat[1:] > 0.0           # an estimate in force over the step
    assert held[:, 0].sum() > 100 and held[:, 1].sum() > 100, hat[-1]  # not vacuous
    assert np.all(steps[held] <= hat[1:][held] * 0.1 + 1e-12)
    # without the estimate the same run steps faster than the firmware follows
    blind, _ = _ramped_run(RAMP, estimate=False)
    fast = np.abs(np.diff(blind[:, 1:3], axis=0)) > np.array(RAMP) * 0.1 + 1e-12
    assert fast[blind[1:, 0] > 30.0].any()


def test_a_limit_the_base_broke_is_not_estimated():
    # 60 s behind the firmware's ramp, then the firmware is set 20 times faster (a Pioneer's
    # TransAccel raised): the base accelerates beyond the estimate on u, which then goes (on
    # omega the random steps' fast stretches are short beside that channel's larger error)
    def drive(ctrl, ramp, t0, seconds, state):
        x, setpoint, u, rng = state
        dt, h = 0.1, 0.001
        for k in range(int(seconds / dt)):
            if k % 20 == 0:
                u = np.array([rng.uniform(-0.4, 0.4), rng.uniform(-1.2, 1.2)])
            ctrl.observe(t0 + k * dt, tuple(u), tuple(x), applied=tuple(u))
            for _ in range(int(round(dt / h))):
                step = np.array(ramp) * h
                setpoint += np.clip(u - setpoint, -step, step)
                x += h * (setpoint - x) / 0.3
        return x, setpoint, u, rng

    ctrl = Smnac(SmnacConfig(estimate_acceleration_limits=True), PIONEER_2DX)
    state = (np.zeros(2), np.zeros(2), np.zeros(2), np.random.default_rng(3))
    state = drive(ctrl, RAMP, 0.0, 60.0, state)
    assert ctrl.acceleration_limits == pytest.approx(RAMP, abs=1e-12)
    assert ctrl.state.bank_over[0, 4] == 0.0  # 0.3 m/s^2 (candidate 4) not broken yet
    drive(ctrl, (6.0, 35.0), 60.0, 60.0, state)
    over = ctrl.state.bank_over
    assert over[0, 4] > laws.BROKEN  # 0.3 m/s^2 broken
    assert ctrl.acceleration_limits[0] not in (0.3, 0.2, 0.15, 0.1)
