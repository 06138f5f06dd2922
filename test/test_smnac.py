"""SMNAC, Eqs. 12-31, 44, 51-55: one step by hand, boundary layer, projection, adaptation sign."""

import json
import math

import numpy as np
import pytest

from smnac_ros.core.errors import ConfigError, SampleError, StateFileError
from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.model import PIONEER_2DX
from smnac_ros.core.smnac import laws, Smnac, SmnacConfig
from smnac_ros.core.trajectory import figure8

pytestmark = pytest.mark.no_ros

FROZEN = (0.0, 0.0, 0.0, 0.0, 0.0)


def test_first_step_by_hand():
    # first sample: dt = 0, integrals zero, dx_ref/dt = 0, weights zero, so
    # u = (-f_nom(x) - lambda e - kP S - eta sat(S / Phi)) / g, with S = e
    cfg = SmnacConfig(lambda_=(2.0, 3.0), boundary_layer=(0.1, 0.1), eta=(0.05, 0.05),
                      kp0=(1.0, 0.5), ki0=(0.0, 0.0))
    ctrl = Smnac(cfg, PIONEER_2DX)
    x, x_ref = (0.2, 0.1), (0.25, 0.0)
    out = ctrl.update(0.0, x, x_ref)
    t1, t2, t3, t4, t5, t6 = PIONEER_2DX.as_tuple()
    f1 = (t3 * 0.1 ** 2 - t4 * 0.2) / t1
    f2 = (-t5 * 0.2 * 0.1 - t6 * 0.1) / t2
    e1, e2 = -0.05, 0.1
    u1 = (-f1 - 2.0 * e1 - 1.0 * e1 - 0.05 * (e1 / 0.1)) * t1
    u2 = (-f2 - 3.0 * e2 - 0.5 * e2 - 0.05 * 1.0) * t2
    assert out.e == pytest.approx((e1, e2), abs=1e-15)
    assert out.S == pytest.approx((e1, e2), abs=1e-15)
    assert out.S_D == pytest.approx((0.0, 0.0), abs=1e-15)   # |S| <= Phi
    assert (out.u1, out.u2) == pytest.approx((u1, u2), abs=1e-12)
    assert not out.adapted   # nothing is learned from a first sample (dt = 0)


def test_boundary_layer_distance():
    ctrl = Smnac(SmnacConfig(boundary_layer=(0.1, 0.1)))
    out = ctrl.update(0.0, (0.5, 0.0), (0.2, 0.05))
    # S = e = (0.3, -0.05): S_D = S - Phi sat(S/Phi) = (0.2, 0)
    assert out.S_D == pytest.approx((0.2, 0.0), abs=1e-12)


def test_eq51_moves_the_weights_by_gamma1_s_xi_toward_the_error():
    # adaptation: tracking (under the default, prediction, Eq. 51 is off): one adapted sample
    # moves theta_f by dt gamma1 S_L xi(x)^T (the dead zone's S_L = S - clip(S, -dz, dz)),
    # with the plus sign: S > 0 persists when f > f^, so f^ rises at x. Only Eq. 51 acts
    # (gamma2..5 and the leakage zero), far inside the weights' bound
    gamma1, dt, dz = 10.0, 0.1, (0.02, 0.01)
    ctrl = Smnac(SmnacConfig(adaptation='tracking', gamma=(gamma1, 0.0, 0.0, 0.0, 0.0),
                             leakage=0.0, boundary_layer=(0.01, 0.01), eta=(0.002, 0.002),
                             tracking_dead_zone=dz, kp0=(1.0, 1.0), ki0=(0.5, 0.5),
                             learn_holdoff=0.0))
    x, x_ref = (0.3, 0.2), (0.1, 0.05)
    ctrl.update(0.0, x, x_ref)   # a first sample: nothing learned (no hold-off beyond it)
    theta_f, xi = ctrl.learned.theta_f.copy(), ctrl.activations(x)
    f_hat = ctrl.f_hat(x)
    out = ctrl.update(dt, x, x_ref)
    assert out.adapted and not out.saturated
    S = np.array(out.S)
    assert (S > np.array(dz)).all()   # both channels outside the dead zone, S > 0
    S_L = S - np.array(dz)
    expected = theta_f + dt * gamma1 * np.outer(S_L, xi)
    assert ctrl.learned.theta_f == pytest.approx(expected, abs=1e-12)
    assert (ctrl.learned.theta_f - theta_f > 0.0).all()   # the sign of Eq. 51
    assert (ctrl.f_hat(x) > f_hat).all()   # f^ rises toward f at x


def test_saturation_freezes_adaptation_and_integrals():
    # the paper's laws: nothing is learned while the command saturates
    ctrl = Smnac(SmnacConfig(max_linear_speed=0.1, adaptation='tracking'))
    ctrl.update(0.0, (0.0, 0.0), (0.5, 0.0))
    kp = ctrl.learned.kp.copy()
    out = ctrl.update(0.1, (0.0, 0.0), (0.5, 0.0))
    assert out.saturated and abs(out.u1) == pytest.approx(0.1)
    assert not out.adapted
    assert ctrl.state.int_e[0] == 0.0
    assert np.array_equal(ctrl.learned.kp, kp)


def test_saturation_freezes_the_pi_gains_not_the_prediction_term():
    # the prediction term learns from what was applied over the last interval, saturated or
    # not; the PI gains (Eq. 53) and the integrals hold
    ctrl = Smnac(SmnacConfig(max_linear_speed=0.1, learn_holdoff=0.0))
    ctrl.update(0.0, (0.0, 0.0), (0.5, 0.0))
    ctrl.update(0.1, (0.05, 0.0), (0.5, 0.0), applied=(0.1, 0.0))
    kp, ki, int_e = ctrl.learned.kp.copy(), ctrl.learned.ki.copy(), ctrl.state.int_e.copy()
    g = ctrl.learned.theta_g.copy()
    out = ctrl.update(0.2, (0.08, 0.0), (0.5, 0.0), applied=(0.1, 0.0))
    assert out.saturated and out.adapted
    assert np.array_equal(ctrl.learned.kp, kp) and np.array_equal(ctrl.learned.ki, ki)
    assert np.array_equal(ctrl.state.int_e, int_e)
    assert ctrl.learned.theta_g[0] != g[0]


def test_projection_keeps_bounds_under_forced_adaptation():
    # composite: the prediction term and the S-driven laws (Eqs. 51-55) both push, so that
    # every bound is reached (counted below: a bound never reached would prove nothing)
    cfg = SmnacConfig(gamma=(100.0,) * 5, weight_max=2.0, g_min=1.0, g_max=4.0,
                      zeta_min=0.5, zeta_max=2.0, kp_max=1.5, ki_max=1.0, leakage=0.0,
                      max_linear_speed=10.0, max_angular_speed=20.0,  # the largest allowed
                      adaptation='composite', bound_guard=False)  # g^ at g_min: no freeze
    ctrl = Smnac(cfg)
    rng = np.random.default_rng(0)
    t = 0.0
    reached = set()
    for _ in range(200):
        t += 0.1
        ctrl.update(t, rng.normal(0, 0.5, 2), rng.normal(0, 0.5, 2))
        L = ctrl.learned
        assert np.all(np.abs(L.theta_f) <= 2.0)
        assert np.all((L.theta_g >= 1.0) & (L.theta_g <= 4.0))
        assert np.all((L.zeta >= 0.5) & (L.zeta <= 2.0))
        assert np.all((L.kp >= 0.0) & (L.kp <= 1.5)) and np.all(L.ki <= 1.0)
        assert np.all(np.abs(ctrl.state.int_e) <= np.array(cfg.integral_limit))
        for name, at in (('weight_max', np.abs(L.theta_f) == 2.0), ('g_min', L.theta_g == 1.0),
                         ('g_max', L.theta_g == 4.0), ('zeta_min', L.zeta == 0.5),
                         ('zeta_max', L.zeta == 2.0), ('kp_max', L.kp == 1.5),
                         ('ki_max', L.ki == 1.0)):
            if at.any():
                reached.add(name)
    assert reached == {'weight_max', 'g_min', 'g_max', 'zeta_min', 'zeta_max', 'kp_max',
                       'ki_max'}


def test_bad_sample_changes_nothing():
    ctrl = Smnac()
    ctrl.update(0.0, (0.1, 0.0), (0.1, 0.0))
    ctrl.update(0.1, (0.1, 0.0), (0.2, 0.1))
    before = json.dumps(ctrl.state_dict())
    int_e = ctrl.state.int_e.copy()
    for bad in [((float('nan'), 0.0), (0.1, 0.0)), ((0.1, 0.0), (float('inf'), 0.0))]:
        with pytest.raises(SampleError, match='non-finite'):
            ctrl.update(0.2, *bad)
    with pytest.raises(SampleError, match='not after the previous'):
        ctrl.update(0.1, (0.1, 0.0), (0.2, 0.0))
    assert json.dumps(ctrl.state_dict()) == before
    assert np.array_equal(ctrl.state.int_e, int_e)
    out = ctrl.update(0.2, (0.1, 0.0), (0.2, 0.1))
    assert np.isfinite([out.u1, out.u2]).all()


def test_a_finite_but_absurd_sample_is_rejected_and_poisons_nothing():
    # a twist of 1e308 is finite; it must not reach the least squares or the filters
    ctrl = Smnac()
    t = 0.0
    for k in range(20):
        t += 0.1
        ctrl.update(t, (0.1, 0.05 * k), (0.12, 0.0), applied=(0.1, 0.0))
    before = json.dumps(ctrl.state_dict())
    R = ctrl.state.R.copy()
    for bad in [((1e308, 0.0), (0.1, 0.0)), ((0.1, 0.0), (0.1, -1e308)), ((4.0, 0.0), (0.1, 0.0))]:
        with pytest.raises(SampleError, match='implausible'):
            ctrl.update(t + 0.1, *bad)
    # a non-finite applied command, Sw1 on or off, is rejected before it is learned from
    with pytest.raises(SampleError, match='applied command'):
        ctrl.update(t + 0.1, (0.1, 0.0), (0.12, 0.0), applied=(float('nan'), 0.0))
    with pytest.raises(SampleError, match='applied command'):
        ctrl.observe(t + 0.1, (0.12, 0.0), (0.1, 0.0), applied=(0.1, float('inf')))
    assert json.dumps(ctrl.state_dict()) == before and np.array_equal(ctrl.state.R, R)
    out = ctrl.update(t + 0.1, (0.1, 0.0), (0.12, 0.0), applied=(0.1, 0.0))
    assert np.isfinite([out.u1, out.u2]).all() and np.all(np.isfinite(ctrl.state.R))


def test_save_load_reset_round_trip(tmp_path):
    ctrl = Smnac(SmnacConfig(gamma=(50.0, 5.0, 5.0, 1.0, 1.0)))
    t = 0.0
    for k in range(50):
        t += 0.1
        ctrl.update(t, (0.1, 0.2 * np.sin(k)), (0.15, 0.0))
    path = tmp_path / 'state.json'
    ctrl.save_state(path)
    other = Smnac(ctrl.config)
    other.load_state(path)
    for name in ('theta_f', 'c', 'zeta', 'theta_g', 'kp', 'ki'):
        assert np.array_equal(getattr(other.learned, name), getattr(ctrl.learned, name))
    ctrl.reset()
    fresh = Smnac(ctrl.config)
    assert np.array_equal(ctrl.learned.theta_f, fresh.learned.theta_f)
    assert np.array_equal(ctrl.learned.theta_g, fresh.learned.theta_g)


def test_state_file_errors(tmp_path):
    ctrl = Smnac()
    with pytest.raises(StateFileError, match='no such learned-state file'):
        ctrl.load_state(tmp_path / 'missing.json')
    bad = tmp_path / 'bad.json'
    bad.write_text('{not json')
    with pytest.raises(StateFileError, match='cannot read'):
        ctrl.load_state(bad)
    d = ctrl.state_dict()
    d['theta_f'] = [[0.0] * 4, [0.0] * 4]
    bad.write_text(json.dumps(d))
    with pytest.raises(StateFileError, match="'theta_f' has shape"):
        ctrl.load_state(bad)
    d = ctrl.state_dict()
    d['theta_g'] = [100.0, 1.0]
    bad.write_text(json.dumps(d))
    with pytest.raises(StateFileError, match='outside'):
        ctrl.load_state(bad)


def test_config_validation():
    with pytest.raises(ConfigError, match='gamma needs five'):
        SmnacConfig(gamma=(1.0, 2.0, 3.0, 4.0))
    with pytest.raises(ConfigError, match='boundary_layer must be > 0'):
        SmnacConfig(boundary_layer=(0.0, 0.1))
    with pytest.raises(ConfigError, match='g_min'):
        SmnacConfig(g_min=5.0, g_max=1.0)
    with pytest.raises(ConfigError, match='unknown SMNAC setting'):
        SmnacConfig.from_dict({'lamda': 1.0})


def _steady(controller='smnac', **kw):
    scn = Scenario(controller=controller, **kw)
    res = simulate(scn)
    assert res.finite
    return res.metrics['steady_rms_error_m']


def test_adaptation_beats_frozen_on_a_mismatched_robot():
    # the loaded 2DX (theta1, theta2 x2) on the figure eight four times faster: adaptation on
    # must track better than the same controller frozen (the sign of Eqs. 51-55)
    common = {'robot_theta': PIONEER_2DX.loaded(2.0), 'trajectory': figure8(4.0), 'duration': 40.0}
    adaptive = _steady(**common)
    frozen = _steady(adapt=False, **common)
    assert adaptive < 0.5 * frozen, (adaptive, frozen)


def test_the_network_alone_learns_what_the_nominal_model_would_give():
    # model_prior off (the paper's pure network, zero initial weights): frozen, the servos'
    # damping is not compensated at all; learning must recover most of it
    cfg = SmnacConfig(model_prior=False)
    common = {'robot_theta': PIONEER_2DX, 'duration': 80.0}
    adaptive = _steady(smnac=cfg, **common)
    frozen = _steady(smnac=cfg, adapt=False, **common)
    assert adaptive < 0.5 * frozen, (adaptive, frozen)


# -- the base's acceleration limits (issue 19) -------------------------------------------------

def test_the_firmware_ramp_by_hand():
    # from 0.2 towards 1.0 at 0.3 m/s^2 over 0.1 s: held back, it ends at 0.23 and averages
    # 0.215; towards 0.21 it gets there after 1/30 s: mean 0.21 - 0.01 * 0.01 / (2 * 0.03)
    assert laws.ramp(0.2, 1.0, 0.3, 0.1) == pytest.approx((0.215, 0.23, True), abs=1e-15)
    assert laws.ramp(0.2, -1.0, 0.3, 0.1) == pytest.approx((0.185, 0.17, True), abs=1e-15)
    mean, end, held = laws.ramp(0.2, 0.21, 0.3, 0.1)
    assert (end, held) == (0.21, False) and mean == pytest.approx(0.21 - 1e-4 / 0.06, abs=1e-15)
    assert laws.ramp(0.2, 1.0, 0.0, 0.1) == (1.0, 1.0, False)  # no limit


def test_the_firmware_ramp_of_a_late_command_by_hand():
    # 30 ms of the 0.1 s interval the setpoint still heads for the command before (-0.2), then
    # for 0.5, at 1 m/s^2: -0.015 mean to -0.03, then 0.005 mean to 0.04; the interval's mean
    # (0.03 * -0.015 + 0.07 * 0.005) / 0.1 = -0.001, where the command at once gives 0.05
    assert laws.delayed_ramp(0.0, -0.2, 0.5, 1.0, 0.1, 0.03) == pytest.approx(
        (-0.001, 0.04, True), abs=1e-15)
    assert laws.ramp(0.0, 0.5, 1.0, 0.1) == pytest.approx((0.05, 0.1, True), abs=1e-15)
    # no limit: the command before for 30 ms, then this one
    assert laws.delayed_ramp(0.0, 0.2, 0.5, 0.0, 0.1, 0.03) == pytest.approx(
        (0.41, 0.5, False), abs=1e-15)
    # a delay of the whole interval: only the command before; none: the ramp itself
    assert laws.delayed_ramp(0.0, 0.2, 0.5, 0.0, 0.1, 0.2) == (0.2, 0.2, False)
    assert laws.delayed_ramp(0.2, -0.2, 1.0, 0.3, 0.1, 0.0) == laws.ramp(0.2, 1.0, 0.3, 0.1)


def test_the_setpoint_the_smnac_models_waits_for_the_link():
    # told 0.3 m/s^2 and a 30 ms link: the command 0.5 after 0 moves the modelled setpoint
    # only over the last 70 ms of the interval (0.021, not 0.03); -0.5 after it then keeps
    # rising for 30 ms (to 0.03) and falls for 70 (0.009, not 0)
    limits = {'max_linear_acceleration': 0.3, 'max_angular_acceleration': 1.0}
    late = Smnac(SmnacConfig(transport_delay=0.03, **limits))
    at_once = Smnac(SmnacConfig(**limits))
    for ctrl, want in ((late, (0.021, 0.009)), (at_once, (0.03, 0.0))):
        ctrl.observe(0.0, (0.0, 0.0), (0.0, 0.0), applied=(0.0, 0.0))
        ctrl.observe(0.1, (0.0, 0.0), (0.0, 0.0), applied=(0.5, 0.0))
        assert ctrl.state.u_exec[0] == pytest.approx(want[0], abs=1e-12)
        ctrl.observe(0.2, (0.0, 0.0), (0.0, 0.0), applied=(-0.5, 0.0))
        assert ctrl.state.u_exec[0] == pytest.approx(want[1], abs=1e-12)


def test_the_command_stays_within_what_the_base_can_reach():
    # a large error asks for a big change of u at once; with the limit 0.3 m/s^2 at 0.1 s the
    # command moves at most 0.03 m/s a sample from the setpoint the base has reached, and the
    # shaped channel counts as saturated (its integrals are kept, nothing S-driven learned)
    cfg = SmnacConfig(max_linear_acceleration=0.3, max_angular_acceleration=1.0)
    ctrl, free = Smnac(cfg), Smnac(SmnacConfig())
    out = ctrl.update(0.0, (0.0, 0.0), (0.5, 0.0), applied=(0.0, 0.0))
    setpoint = 0.0  # a first sample: the base is taken to have reached its last command
    for k in range(1, 6):
        # the base's setpoint after the interval: the last command through the ramp
        setpoint = laws.ramp(setpoint, out.u1, 0.3, 0.1)[1]
        int_e = ctrl.state.int_e.copy()
        out = ctrl.update(0.1 * k, (0.0, 0.0), (0.5, 0.0), applied=(out.u1, out.u2))
        assert abs(out.u1 - setpoint) <= 0.03 + 1e-12 and out.saturated
        assert ctrl.state.int_e[0] == int_e[0]
    # without the limit the same error commands the saturated speed at once
    assert free.update(0.1, (0.0, 0.0), (0.5, 0.0)).u1 == pytest.approx(0.75)


def test_an_interval_the_limit_held_back_teaches_nothing():
    # Sw1 off, the kinematic controller's command steps by 0.5 m/s: the base (limit 0.3 m/s^2)
    # needs 1.7 s to follow; those intervals are flagged and the least squares keeps p and R
    # (x here does not answer the command: the bound guard, which that trips, off)
    cfg = SmnacConfig(max_linear_acceleration=0.3, max_angular_acceleration=1.0,
                      bound_guard=False)
    ctrl = Smnac(cfg)
    u = 0.1
    for k in range(40):  # settle, the least squares started
        ctrl.observe(0.1 * k, (u, 0.1 * math.sin(0.3 * k)), (u, 0.1 * math.sin(0.3 * k)),
                     applied=(u, 0.1 * math.sin(0.3 * (k - 1))))
    assert ctrl.state.has_R and not ctrl.state.limited
    before = ctrl.state_dict()
    ctrl.observe(4.0, (0.6, 0.0), (0.1, 0.0), applied=(0.6, 0.0))
    assert ctrl.state.limited
    after = ctrl.state_dict()
    for key in ('theta_f', 'theta_g', 'R'):
        assert np.array_equal(after[key], before[key]), key
    # within the limit the same sample teaches (theta_g moves)
    twin = Smnac(cfg)
    for k in range(40):
        twin.observe(0.1 * k, (u, 0.1 * math.sin(0.3 * k)), (u, 0.1 * math.sin(0.3 * k)),
                     applied=(u, 0.1 * math.sin(0.3 * (k - 1))))
    twin.observe(4.0, (0.12, 0.0), (0.1, 0.0), applied=(0.12, 0.0))
    assert not twin.state.limited and twin.state_dict()['R'] != before['R']


def test_the_authority_of_what_was_learned_follows_the_evidence():
    # 1 - eps2 / eps2_start, within [0, 1]; none without evidence
    assert laws.authority(0.25, 1.0, 0.0) == 0.75
    assert laws.authority(2.0, 1.0, 0.0) == 0.0 and laws.authority(0.0, 1.0, 0.0) == 1.0
    assert laws.authority(0.1, 0.0, 0.0) == 0.0
    # the noise floor explains part of both errors: 1 - (0.35 - 0.1) / (1.1 - 0.1)
    assert laws.authority(0.35, 1.1, 0.1) == pytest.approx(0.75, abs=1e-12)
    assert laws.authority(0.05, 1.1, 0.1) == 1.0  # within the noise: nothing left to explain
    # the start explains all but the noise: the learned model only if it does as well
    assert laws.authority(0.09, 0.08, 0.1) == 1.0 and laws.authority(0.2, 0.08, 0.1) == 0.0
    # with evidence_authority and no evidence yet (eps2_start 0: a fresh regression) the
    # command is the start's (p0, here the nominal model), whatever was learned
    nominal = Smnac(SmnacConfig(evidence_authority=True))
    d = nominal.state_dict()
    d['p0'] = np.concatenate([nominal.state.theta_f, nominal.state.theta_g[:, None]], 1).tolist()
    d['theta_g'], d['theta_f'] = [1.5, 2.0], np.full((2, 9), 0.3).tolist()
    learned = Smnac(SmnacConfig(evidence_authority=True))
    plain = Smnac(SmnacConfig(evidence_authority=False))
    for ctrl in (learned, plain):
        ctrl.load_state_dict(d)
        assert np.array_equal(ctrl.state.p0, np.array(d['p0']))
    outs = []
    for ctrl in (learned, nominal, plain):
        out = ctrl.update(0.0, (0.1, 0.05), (0.12, 0.06))
        outs.append(ctrl.update(0.1, (0.1, 0.05), (0.12, 0.06), applied=(out.u1, out.u2)))
    a, b, c = outs
    assert (a.u1, a.u2) == (b.u1, b.u2)  # no evidence: the nominal model's command
    assert (a.u1, a.u2) != (c.u1, c.u2)  # the learned state acts without the evidence rule


@pytest.mark.parametrize('window', [1.0, 10.0])
def test_the_evidence_is_weighed_over_evidence_window(window):
    # the first sample the least squares judges (from a fresh state: every mean square 0),
    # nothing learned yet, so the learned model and the start make the same error e:
    # eps2 (the variable forgetting, over 1 s) = beta e^2 with beta = T / (1 + T); the
    # evidence's two = T / (window + T) e^2 each
    T = 0.1
    ctrl = Smnac(SmnacConfig(evidence_authority=True, evidence_window=window), PIONEER_2DX)
    u = (0.0, 0.0)
    for k in range(40):
        x = (0.1 + 0.02 * math.sin(0.7 * k), 0.05 * math.cos(0.5 * k))
        out = ctrl.update(k * T, x, (0.12, 0.06), applied=u)
        u = (out.u1, out.u2)
        s = ctrl.state
        if s.eps2[0] > 0.0:
            break
    e2 = s.eps2 / (T / (1.0 + T))
    assert np.all(e2 > 0.0)
    assert s.eps2_learned == pytest.approx(T / (window + T) * e2, rel=1e-9)
    assert s.eps2_start == pytest.approx(s.eps2_learned, rel=1e-9)
