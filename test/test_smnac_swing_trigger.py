"""
The bound guard's swing trigger (issue 19): g^ halving as the command swings against the base.

By hand on ``laws.band`` (the band-pass: two sinusoids of one frequency correlate as the cosine
of their phase; a slow ramp and a constant are taken out) and on ``laws.guard_bound`` (each
condition of the trigger on its own); then in closed loop: on the soft PI MuJoCo base whose
fast runaway it was made for it fires where g^ is still far above the bound, and on an Eq. 2
robot that picks up four times its inertia (g^ halves as fast) it does not, though it would
without the correlation's condition (the ``python`` backend, so the constant can be patched).
What it buys in tracking is in bench/results/tracking_mujoco.md.
"""

from __future__ import annotations

from dataclasses import replace
import math

import numpy as np
import pytest

from smnac_ros.bench import scenarios as sc
from smnac_ros.bench.tracking import _scenario, cases
from smnac_ros.core.config import load_params, smnac_config
from smnac_ros.core.loop import simulate
from smnac_ros.core.model import PIONEER_2DX
from smnac_ros.core.smnac import laws, Smnac, SmnacConfig
from smnac_ros.core.smnac.records import make_gains

pytestmark = pytest.mark.no_ros

T = 0.1


def _record(cfg=None):
    """Return the gains and a writable state of a fresh controller (by attribute)."""
    cfg = cfg or SmnacConfig()
    gains = make_gains(cfg, PIONEER_2DX).view(np.recarray)[0]
    return gains, np.array([Smnac(cfg, PIONEER_2DX).state]).view(np.recarray)[0]


def _band(o, u_of, x_of, seconds, learn=True):
    """
    Feed ``laws.band`` the command ``u_of(t)`` and velocity ``x_of(t)`` (both channels).

    Returns the band correlations of each sample (rows: samples, columns: channels).
    """
    out = []
    for k in range(int(round(seconds / T)) + 1):
        t = k * T
        o.u_prev[:] = u_of(t)
        laws.band(o, 0.0 if k == 0 else T, *x_of(t), learn)
        out.append((laws.band_correlation(o, 0), laws.band_correlation(o, 1)))
    return np.array(out)


@pytest.mark.parametrize('phase', [0.0, math.pi / 3, math.pi / 2, 2 * math.pi / 3, math.pi])
def test_two_sinusoids_in_the_band_correlate_as_the_cosine_of_their_phase(phase):
    # 0.5 Hz, in the band, on a constant (taken out with the slow mean); the two channels
    # with the phase and its opposite sign (the cosine is even)
    _, o = _record()
    w = 2 * math.pi * 0.5
    r = _band(o, lambda t: (0.2 + 0.05 * math.sin(w * t), 0.1 * math.sin(w * t)),
              lambda t: (0.2 + 0.03 * math.sin(w * t - phase), 0.2 * math.sin(w * t + phase)),
              40.0)
    # the means over BAND_MEAN (2 s) pass the products' ripple at twice the frequency by
    # 1 / |1 + 2j w BAND_MEAN| = 0.08 of its amplitude: over the last two of its periods it
    # averages out
    last = r[-21:-1]
    assert np.all(np.abs(last - math.cos(phase)) < 0.08 * (1.0 + abs(math.cos(phase))))
    assert last.mean(axis=0) == pytest.approx([math.cos(phase)] * 2, abs=0.01)


def test_the_band_starts_afresh_after_a_gap_and_counts_the_time_learned():
    _, o = _record()
    assert laws.band_correlation(o, 0) == 0.0  # nothing yet: no evidence either way
    assert laws.RECENT == 1.0 and laws.BAND_SLOW == 1.0 and laws.BAND_MEAN == 2.0
    o.theta_g[:] = (1.5, 2.5)
    _band(o, lambda t: (0.3, 0.1), lambda t: (0.3, 0.1), 5.0, learn=False)
    # constants are not in the band; g_recent follows g^; not learning, no time learned
    assert np.allclose(o.band_f[:, (1, 3)], 0.0) and np.allclose(o.band_m, 0.0)
    assert o.g_recent.tolist() == [1.5, 2.5] and o.learned_for == 0.0
    _band(o, lambda t: (0.3 + 0.1 * math.sin(3 * t), 0.1), lambda t: (0.3, 0.1), 2.0)
    assert o.learned_for == pytest.approx(2.0)  # the first sample (dt 0) teaches nothing
    assert laws.band_correlation(o, 0) == 0.0  # a command that moves, a velocity that does not
    # a ramp (a path speeding up) leaves its slope times BAND_SLOW in the band: the slow
    # mean's lag (exactly c tau for the first-order filter), smoothed
    _band(o, lambda t: (0.3 + 0.01 * t, 0.1), lambda t: (0.3, 0.1), 30.0)
    assert o.band_f[0, 1] == pytest.approx(0.01 * laws.BAND_SLOW, rel=1e-6)
    o.theta_g[0] = 0.5
    laws.band(o, T, 0.3, 0.1, True)  # g_recent moves a share T / (RECENT + T) towards g^
    assert o.g_recent[0] == pytest.approx(1.5 + T / (laws.RECENT + T) * (0.5 - 1.5))
    laws.band(o, 0.0, 0.25, 0.05, True)  # a gap: the filters restart at this sample
    assert o.band_f[0].tolist() == [o.u_prev[0], 0.0, 0.25, 0.0]
    assert o.g_recent[0] == 0.5


def _falling(o, corr):
    """Make ``o`` a state whose g^1 fell from 1.4 to 0.69 (below half), its band ``corr``."""
    o.learned_for = laws.SWING_AGE
    o.g_recent[:] = (1.4, 2.0)
    o.theta_g[:] = (0.69, 2.0)
    o.band_m[0] = (corr * 0.1 * 0.2, 0.1 ** 2, 0.2 ** 2)
    o.band_m[1] = (0.02, 0.1 ** 2, 0.2 ** 2)


def test_the_swing_trigger_fires_the_bound_guard_by_hand():
    g, o = _record()
    assert g.guard_g == 0.5 and laws.SWING_FALL == 0.5 and laws.SWING_CORR == -0.25
    _falling(o, -0.3)
    assert laws.band_correlation(o, 0) == pytest.approx(-0.3)
    laws.guard_bound(g, o, (0.0, 0.1))  # that channel learned nothing this step
    assert o.bound_hits == 0.0
    o.int_S[:] = (0.2, -0.1)
    laws.guard_bound(g, o, (0.1, 0.0))
    assert o.latched.tolist() == [1.0, 1.0] and o.backoffs.tolist() == [1.0, 1.0]
    assert o.bound_hits == 1.0 and o.swing_hits == 1.0
    # a swing under way: both channels back off (the oscillation guard's back_off): at the
    # nominal start at once, the integrals cleared, the reference passing for guard_hold
    assert o.bound_return == 0.0 and o.hold.tolist() == [g.guard_hold] * 2
    assert o.theta_g.tolist() == list(PIONEER_2DX.g) and not o.theta_f.any()
    assert not o.int_S.any()


@pytest.mark.parametrize('spoil', ['in phase', 'young', 'not fallen', 'latched', 'guard off'])
def test_each_condition_of_the_swing_trigger_is_needed_by_hand(spoil):
    g, o = _record(SmnacConfig(bound_guard=spoil != 'guard off'))
    _falling(o, -0.2 if spoil == 'in phase' else -0.3)
    if spoil == 'young':
        o.learned_for = laws.SWING_AGE - T
    if spoil == 'not fallen':
        o.theta_g[0] = 0.71
    if spoil == 'latched':
        o.latched[0] = 1.0
    laws.guard_bound(g, o, (0.1, 0.0))
    assert o.bound_hits == 0.0 and o.swing_hits == 0.0 and o.latched[1] == 0.0


@pytest.mark.parametrize('corr', [0.9, -0.9])
def test_a_g_at_the_bound_is_the_bound_guards_own_hit(corr):
    # at the bound the bumpless return, whatever the band says
    g, o = _record()
    _falling(o, corr)
    o.theta_g[0] = 0.5
    laws.guard_bound(g, o, (0.1, 0.0))
    assert o.bound_hits == 1.0 and o.swing_hits == 0.0
    assert o.bound_return == laws.BOUND_RETURN and o.hold.tolist() == [0.0, 0.0]


def _final(scenario):
    res = simulate(scenario, keep_controller=True)
    assert res.finite
    return res, res.controller.state


def test_it_fires_on_the_soft_base_runaway_and_not_on_an_eq2_payload(monkeypatch):
    cfg = smnac_config(load_params('smnac_controller'))
    # the soft PI MuJoCo base's figure eight, seed 3: g^1 falls from 1.35 to 0.56 within
    # 0.8 s at about 99 s, the command swinging against the base; the trigger fires before
    # g^ reaches the bound and the SMNAC backs off (3.85 mm steady without it, 1.66 with it,
    # frozen 1.31)
    case = next(c for c in cases(plant='mujoco') if c.key == 'mj-soft-pickup/figure8/0.1')
    res, st = _final(_scenario(case, cfg, seed=3))
    assert st.swing_hits == 1.0 and st.bound_hits == 1.0 and st.backoffs.tolist() == [1, 1]
    hit = res.t[np.argmax(np.diff(res.g_hat[:, 0]) > 0.3)]  # the back-off's jump to g0
    assert 95.0 < hit < 101.0
    assert np.nanmin(res.g_hat[res.t < hit, 0]) > cfg.g_min + 0.05  # NaN before Sw1
    # the 2DX picking up four times its inertia halfway round the tight turns at 0.1 s, with
    # odometry noise: g^2 halves within a second at about 51 s, the base following its
    # command (band correlation 0.44-0.56); the trigger stays quiet, as the bound
    robot = sc.Robot('x4', PIONEER_2DX, load_change_fraction=0.5, load_factor=4.0,
                     noise=sc.NOISE)
    payload = _scenario(sc.Case(robot, sc.PATHS['tight'], 0.1), cfg, seed=1, backend='python')
    _, st = _final(payload)
    assert st.bound_hits == 0.0 and st.swing_hits == 0.0
    # without the correlation's condition it would have fired on the payload
    monkeypatch.setattr(laws, 'SWING_CORR', 1.1)
    _, st = _final(payload)
    assert st.swing_hits == 1.0


def test_the_controller_and_its_reset_carry_the_band():
    ctrl = Smnac(replace(SmnacConfig(), learn_holdoff=0.0), PIONEER_2DX)
    for k in range(60):
        t = k * T
        ctrl.update(t, (0.2 + 0.02 * math.sin(3 * t), 0.0), (0.2, 0.0))
    assert ctrl.state.learned_for > 0.0 and ctrl.band_correlation != (0.0, 0.0)
    assert all(-1.0 <= c <= 1.0 for c in ctrl.band_correlation)
    ctrl.reset_integrators()
    assert ctrl.state.learned_for == 0.0 and ctrl.band_correlation == (0.0, 0.0)
