"""
The bound guard (issue 19): data that drive g^ down freeze the SMNAC at its nominal start.

By hand on ``laws.guard_bound``, ``laws.bound_return`` (bumpless: int(S) takes up what the
learned model added) and ``laws.model_gap``; through ``Smnac.update`` on measurements that
ignore the command (what a base that ramps its setpoint looks like to Eq. 2, taken to the
extreme); off with ``estimate_acceleration_limits`` and with ``bound_guard: false``; and in
closed loop on the MuJoCo base it was made for (P-only wheel loops, firmware ramps, a payload
picked up), where it fires, against the loaded Eq. 2 robot, where it does not; not where an
acceleration limit is told or estimated. What it buys in tracking is in
bench/results/tracking_mujoco.md, not here.
"""

from __future__ import annotations

from dataclasses import replace
import math

import numpy as np
import pytest

from smnac_ros.bench.tracking import _scenario, cases
from smnac_ros.core.config import load_params, smnac_config
from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.model import PIONEER_2DX
from smnac_ros.core.smnac import laws, Smnac, SmnacConfig
from smnac_ros.core.smnac.records import make_gains
from smnac_ros.core.trajectory import figure8

pytestmark = pytest.mark.no_ros


def _record(cfg):
    """Return the gains and a writable state of a fresh controller of ``cfg`` (by attribute)."""
    gains = make_gains(cfg, PIONEER_2DX).view(np.recarray)[0]
    return gains, np.array([Smnac(cfg, PIONEER_2DX).state]).view(np.recarray)[0]


def _learned_somewhat(o):
    o.theta_f[:] = 0.3
    o.theta_g[:] = (1.7, 2.4)
    o.kp[:] = (1.4, 1.2)
    o.ki[:] = (0.9, 0.8)
    o.int_e[:] = (0.01, -0.02)


def test_a_channel_at_the_guard_bound_freezes_both_and_starts_their_return_by_hand():
    cfg = SmnacConfig(bound_guard_g=0.8)
    assert cfg.g_min == 0.5
    g, o = _record(cfg)
    _learned_somewhat(o)
    o.theta_g[1] = 0.81
    laws.guard_bound(g, o, (0.0, 0.1))  # above bound_guard_g: nothing
    assert o.latched.tolist() == [0.0, 0.0] and o.bound_hits == 0.0
    o.theta_g[1] = 0.8
    laws.guard_bound(g, o, (0.1, 0.0))  # at it, but that channel learned nothing this step
    assert o.latched.tolist() == [0.0, 0.0]
    laws.guard_bound(g, o, (0.0, 0.1))
    assert o.latched.tolist() == [1.0, 1.0] and o.backoffs.tolist() == [1.0, 1.0]
    assert o.bound_hits == 1.0 and o.bound_return == laws.BOUND_RETURN == 1.0
    assert o.theta_g.tolist() == [1.7, 0.8]  # the return is by samples, not at once
    o.theta_g[0] = 0.8  # latched: once
    laws.guard_bound(g, o, (0.1, 0.1))
    assert o.bound_hits == 1.0


@pytest.mark.parametrize('g_min, bound, fires_at',
                         [(0.5, 0.5, 0.5), (1.0, 0.8, 1.0), (0.2, 0.5, 0.5)])
def test_the_guard_fires_at_the_higher_of_g_min_and_its_bound(g_min, bound, fires_at):
    assert SmnacConfig().bound_guard_g == SmnacConfig().g_min == 0.5  # the defaults
    cfg = SmnacConfig(g_min=g_min, bound_guard_g=bound)
    assert cfg.bound_guard_at == fires_at  # what the node's warning names
    g, o = _record(cfg)
    _learned_somewhat(o)
    o.theta_g[0] = fires_at + 0.01
    laws.guard_bound(g, o, (0.1, 0.0))
    assert o.bound_hits == 0.0
    o.theta_g[0] = fires_at
    laws.guard_bound(g, o, (0.1, 0.0))
    assert o.bound_hits == 1.0


def _xi(o):
    return np.full(o.theta_f.shape[1], 0.5)


def test_the_return_to_the_start_by_hand():
    cfg = SmnacConfig()
    g, o = _record(cfg)
    _learned_somewhat(o)
    o.theta_g[1] = cfg.g_min
    laws.guard_bound(g, o, (0.0, 0.1))
    p0 = np.array(o.p0)
    m = o.theta_f.shape[1]
    # 1/6 s of a 1/3 s time constant (BOUND_RETURN / 3): half the way; 1.7 -> 2.49636...
    laws.bound_return(g, o, 1.0 / 6.0, False)
    assert o.bound_return == pytest.approx(5.0 / 6.0)
    assert o.theta_g[0] == pytest.approx(1.7 + 0.5 * (p0[0, m] - 1.7), abs=1e-12)
    assert o.theta_f[1, 0] == pytest.approx(0.15, abs=1e-12)  # 0.3 -> 0
    assert o.kp[0] == pytest.approx(1.4 + 0.5 * (cfg.kp0[0] - 1.4), abs=1e-12)
    assert o.int_e.tolist() == [0.01, -0.02]  # the integrals stay
    assert o.int_S.tolist() == [0.0, 0.0]  # not in control (Sw1 off): nothing to keep
    laws.bound_return(g, o, 1.0, False)  # its end: onto the start exactly
    assert o.bound_return == 0.0
    assert np.array_equal(o.theta_f, p0[:, :m]) and np.array_equal(o.theta_g, p0[:, m])
    assert o.kp.tolist() == list(cfg.kp0) and o.ki.tolist() == list(cfg.ki0)


def test_the_return_is_bumpless_by_hand():
    # at the start of the return: int(S) (0.02, -0.01), S (0.01, 0), what the learned model
    # added on the calm samples before the hit gap_mean (-0.4, 0.05); kP (1.4, 1.2), kI
    # (0.9, 0.8), the start's kP 1.0 and kI 0.5. 1/6 s of a 1/3 s time constant: half the way
    #   channel 0: d = -0.5 * -0.4 + (1.2 - 1.4) * 0.01 = 0.198 (the change of g u + f + kP S),
    #              int(S) = (0.9 * 0.02 - 0.198) / 0.7 = -0.257142...
    #   channel 1: d = -0.5 * 0.05 = -0.025, int(S) = (0.8 * -0.01 + 0.025) / 0.65 = 0.026153...
    cfg = SmnacConfig()
    g, o = _record(cfg)
    _learned_somewhat(o)
    o.int_S[:] = (0.02, -0.01)
    o.S[:] = (0.01, 0.0)
    o.gap_mean[:] = (-0.4, 0.05)
    o.theta_g[1] = cfg.g_min
    laws.guard_bound(g, o, (0.0, 0.1))
    assert o.return_left == 1.0
    laws.bound_return(g, o, 1.0 / 6.0, True)
    assert o.return_left == pytest.approx(0.5, abs=1e-12)
    assert o.ki.tolist() == pytest.approx([0.7, 0.65], abs=1e-12)
    assert o.int_S[0] == pytest.approx(-0.257142857, abs=1e-8)
    assert o.int_S[1] == pytest.approx(0.026153846, abs=1e-8)
    o.S[:] = (0.0, 0.0)
    laws.bound_return(g, o, 1.0 / 6.0, True)  # a quarter of the way more
    assert o.return_left == pytest.approx(0.25, abs=1e-12)
    laws.bound_return(g, o, 1.0, True)  # the end: the rest of the way
    assert o.return_left == 0.0 and o.bound_return == 0.0
    # over the whole return the integral took up the whole gap: kI int(S) at the start's kI
    # is what it was, plus what the learned model added (channel 1, no clamp, S 0 since)
    assert cfg.ki0[1] * o.int_S[1] == pytest.approx(0.8 * -0.01 + 0.05, abs=1e-12)
    o2 = _record(cfg)[1]
    _learned_somewhat(o2)
    o2.gap_mean[:] = (-1.0, 0.0)
    o2.theta_g[1] = cfg.g_min
    laws.guard_bound(g, o2, (0.0, 0.1))
    laws.bound_return(g, o2, 1.0, True)  # at once: int(S) -1.0 / 0.5 = -2, clamped
    assert o2.int_S[0] == -cfg.integral_limit[0] == -0.5


def test_the_gap_mean_moves_on_calm_samples_only_by_hand():
    # channel 0 learned weights 0.2 above the start's and a g^ 1.0 below it; every activation
    # 0.5: its gap at a command u is (m * 0.5 * 0.2) - 1.0 * u; channel 1 is at the start
    cfg = SmnacConfig()
    g, o = _record(cfg)
    m = o.theta_f.shape[1]
    o.theta_f[0] = o.p0[0, :m] + 0.2
    o.theta_g[0] = o.p0[0, m] - 1.0
    o.u_prev[:] = (0.3, -0.2)
    none = (0.0, 0.0)
    laws.model_gap(g, o, 0.0, _xi(o), none)  # a first sample: this sample's gap
    assert o.gap_mean[0] == pytest.approx(0.1 * m - 0.3, abs=1e-12)
    assert o.gap_mean[1] == pytest.approx(0.0, abs=1e-12)
    o.u_prev[:] = (0.5, 0.0)
    o.S[:] = (0.0, 0.0)
    laws.model_gap(g, o, 0.1, _xi(o), none)  # 0.1 s of a 1 s mean: 1/11 of the way
    assert o.gap_mean[0] == pytest.approx(0.1 * m - 0.3 - 0.2 / 11, abs=1e-12)
    before = o.gap_mean.tolist()
    o.S[:] = (1.01 * cfg.boundary_layer[0], 0.0)  # channel 0 swings: its mean stays
    o.theta_g[1] = o.p0[1, m] - 1.0
    o.u_prev[1] = 0.2  # channel 1's gap now -0.2
    laws.model_gap(g, o, 0.1, _xi(o), none)
    assert o.gap_mean[0] == before[0] and o.gap_mean[1] != before[1]
    o.S[:] = (0.0, 0.0)
    for what in ('saturated', 'bound_return', 'latched'):  # a shaped command, a return, a
        o2 = o.copy()                                       # backed-off channel: both stay
        if what == 'latched':
            o2.latched[1] = 1.0
        else:
            setattr(o2, what, True if what == 'saturated' else 0.5)
        before = o2.gap_mean.tolist()
        o2.u_prev[:] = (0.0, 0.4)
        laws.model_gap(g, o2, 0.1, _xi(o2), none)
        assert o2.gap_mean.tolist() == before, what


def _deaf(ctrl, k0, k1):
    """Feed samples whose x does not answer the command: the least squares reads g -> 0."""
    for k in range(k0, k1):
        x = (0.2 + 0.05 * math.sin(0.3 * k), 0.1 * math.cos(0.2 * k))
        ctrl.update(0.1 * k, x, (0.22, 0.12))


def _config(**kw):
    # the oscillation guard off: the commands on these samples swing from limit to limit, and
    # it would back off first
    return SmnacConfig(oscillation_guard=0.0, learn_holdoff=0.0, **kw)


def test_data_that_drive_g_to_g_min_freeze_the_smnac_until_reset():
    ctrl = Smnac(_config(), PIONEER_2DX)
    _deaf(ctrl, 0, 200)  # the hit within the first 10 s, then 1 s of return
    st = ctrl.state
    assert st.bound_hits == 1.0 and st.latched.tolist() == [1.0, 1.0]
    assert st.theta_g.tolist() == list(PIONEER_2DX.g) and not st.theta_f.any()
    before = ctrl.state_dict()
    _deaf(ctrl, 200, 260)  # frozen: nothing learned moves
    after = ctrl.state_dict()
    for key in ('theta_f', 'theta_g', 'kp', 'ki', 'c', 'zeta'):
        assert after[key] == before[key], key
    ctrl.reset()
    assert ctrl.state.latched.tolist() == [0.0, 0.0] and ctrl.state.bound_hits == 0.0


@pytest.mark.parametrize('kw', [{'bound_guard': False},
                                {'estimate_acceleration_limits': True},
                                {'max_linear_acceleration': 0.3},
                                {'max_angular_acceleration': 1.745}])
def test_without_the_guard_or_with_a_limit_known_g_goes_on_at_its_bound(kw):
    ctrl = Smnac(_config(**kw), PIONEER_2DX)
    lowest = math.inf
    for k in range(200):
        _deaf(ctrl, k, k + 1)
        lowest = min(lowest, *ctrl.state.theta_g)
    st = ctrl.state
    assert st.bound_hits == 0.0 and st.latched.tolist() == [0.0, 0.0]
    assert lowest == pytest.approx(ctrl.config.g_min)


def _run(scenario):
    """Return the final state of the SMNAC over ``scenario`` and the lowest g^ it held."""
    lowest = [math.inf]

    def hook(step):
        inner = getattr(step.controller, 'smnac', step.controller)
        st = getattr(inner, '_state', None)
        if st is not None:
            lowest[0] = min(lowest[0], *st[0]['theta_g'])

    res = simulate(scenario, keep_controller=True, hook=hook)
    assert res.finite
    return getattr(res.controller, 'smnac', res.controller).state, lowest[0]


def test_the_guard_fires_on_the_ramping_base_and_not_on_an_eq2_robot():
    cfg = smnac_config(load_params('smnac_controller'))
    assert cfg.bound_guard  # the default
    # the P-only MuJoCo base that picks up 10 kg: g^1 drifts to g_min 0.5 by about 31 s of
    # this circle (seed 1; the frozen twin tracks it at 1.7 mm); to 0.8 by about 25 s
    case = next(c for c in cases(plant='mujoco') if c.key == 'mj-p-pickup/circle/0.1')
    st, lowest = _run(_scenario(case, cfg, seed=1))
    assert st.bound_hits == 1.0 and lowest < cfg.g_min + 0.05  # seen the sample before
    st, lowest = _run(_scenario(case, replace(cfg, bound_guard_g=0.8), seed=1))
    assert st.bound_hits == 1.0 and cfg.g_min + 0.2 < lowest <= 0.8
    # without it g^ stays at g_min, until the loop swings limit to limit and the
    # oscillation guard backs off (at about 41 s, after a 160 mm burst)
    st, lowest = _run(_scenario(case, replace(cfg, bound_guard=False), seed=1))
    assert st.bound_hits == 0.0 and lowest == pytest.approx(cfg.g_min)
    assert st.backoffs.tolist() == [1.0, 1.0]
    # the 2DX with twice its inertia (g 1.65, 1.81: well inside), and with 3.5 times (the
    # bench's heavy robot, g 0.94, 1.03: above even a bound of 0.8), on the figure eight
    for load, low in ((2.0, 1.0), (3.5, 0.8)):
        st, lowest = _run(Scenario(robot_theta=PIONEER_2DX.loaded(load),
                                   trajectory=figure8(1.0), duration=60.0, switch_at=6.0,
                                   smnac=cfg))
        assert st.bound_hits == 0.0 and st.latched.tolist() == [0.0, 0.0] and lowest > low, load
