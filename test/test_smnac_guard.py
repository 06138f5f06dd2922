"""
The oscillation guard (a limit-to-limit swing backs the SMNAC off) and the hold-offs.

The swings here are measured on no robot (``x`` ignores the command), data that drive g^ to
g_min: the bound guard, which they would trip first, is off in each (its own tests:
test_smnac_bound_guard.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from smnac_ros.core.model import PIONEER_2DX
from smnac_ros.core.smnac import laws
from smnac_ros.core.smnac import Smnac, SmnacConfig

pytestmark = pytest.mark.no_ros

LIMIT = 0.75
FADE = 1.0 - 0.1 / 5.1  # one 0.1 s sample of the 5 s fading


def test_reversals_count_limit_to_limit_swings_by_hand():
    n, last, ref = 0.0, 0.0, 0.0

    def step(u, near=False, xr=0.1):
        return laws.reversals(n, last, ref, u, xr, LIMIT, near, 0.1)

    n, last, ref = step(0.70)                 # 93 %: at the limit
    assert (n, last, ref) == (0.0, 1.0, 0.1)  # a first limit: no reversal
    n, last, ref = step(0.0)
    assert n == 0.0 and last == pytest.approx(FADE)  # inside: it remembers, fading
    n, last, ref = step(-0.68)                # 90.7 %: the other limit
    assert n == pytest.approx(1.0) and last == -1.0
    n, last, ref = step(-0.75)                # the same side: no count
    assert n == pytest.approx(FADE) and last == -1.0
    n, last, ref = step(0.66)                 # 88 %: not at the limit
    assert n == pytest.approx(FADE ** 2) and last == pytest.approx(-FADE)
    n, last, ref = step(0.75, near=True)      # the reference asks for it
    assert n == pytest.approx(FADE ** 3) and last == pytest.approx(-FADE ** 2)
    n, last, ref = step(0.75)
    assert n == pytest.approx(FADE ** 4 + 1.0) and last == 1.0
    for _ in range(40):                       # 4 s inside: the last limit fades below 1/2
        n, last, ref = step(0.0)
    assert last == pytest.approx(FADE ** 40) and FADE ** 40 < 0.5
    n0 = n
    n, last, ref = step(-0.75)                # two manoeuvres, not a swing: no count
    assert n == pytest.approx(n0 * FADE) and last == -1.0


def test_a_reversal_the_reference_asked_for_is_not_counted():
    # a turn in place to one side at the limit, then the key to the other side: the reference
    # went from +1 to -1 rad/s (more than a tenth of the 1.75 rad/s limit that way)
    n, last, ref = laws.reversals(0.0, 0.0, 0.0, 1.75, 1.0, 1.75, False, 0.1)
    n, last, ref = laws.reversals(n, last, ref, -1.75, -1.0, 1.75, False, 0.1)
    assert n == 0.0 and (last, ref) == (-1.0, -1.0)
    # the same swing with the reference still (within a tenth of the limit): counted
    n, last, ref = laws.reversals(0.0, 0.0, 0.0, 1.75, 0.5, 1.75, False, 0.1)
    n, last, ref = laws.reversals(n, last, ref, -1.75, 0.4, 1.75, False, 0.1)
    assert n == pytest.approx(1.0)


def _swing(ctrl, k0, k1, x_ref=(0.1, 0.1)):
    """Measure x far on alternate sides of the reference: the command swings limit to limit."""
    outs = []
    for k in range(k0, k1):
        s = 1.0 if k % 20 < 10 else -1.0
        outs.append(ctrl.update(0.1 * k, (x_ref[0] + 0.6 * s, x_ref[1] + 1.5 * s), x_ref))
    return outs


def _calm(ctrl, k0, k1, x_ref=(0.1, 0.1)):
    outs = []
    for k in range(k0, k1):
        x = (x_ref[0] + 0.02 * math.sin(0.7 * k), x_ref[1] + 0.05 * math.cos(0.5 * k))
        outs.append(ctrl.update(0.1 * k, x, x_ref))
    return outs


def test_a_swinging_command_backs_off_drops_the_model_and_passes_the_reference():
    cfg = SmnacConfig(guard_hold=2.0, bound_guard=False)
    ctrl = Smnac(cfg, PIONEER_2DX)
    _calm(ctrl, 0, 50)
    p0 = np.array(ctrl.state.p0)
    outs = _swing(ctrl, 50, 80)
    st = ctrl.state
    assert st.backoffs.tolist() == [1.0, 1.0] and st.latched.tolist() == [1.0, 1.0]
    # what was learned is the nominal start again, the PI gains their start
    m = st.theta_f.shape[1]
    assert np.array_equal(st.theta_f, p0[:, :m]) and np.array_equal(st.theta_g, p0[:, m])
    assert st.kp.tolist() == list(cfg.kp0) and st.ki.tolist() == list(cfg.ki0)
    # the sample after the back-off: the reference, unchanged (the blend starts 1 s later)
    k = next(i for i, o in enumerate(outs) if abs(o.u1 - 0.1) < 1e-12)
    after = outs[k:k + 10]
    assert all((o.u1, o.u2) == (0.1, 0.1) for o in after), [(o.u1, o.u2) for o in after]
    # and it learns no more: the calm samples after the hold move nothing
    before = (np.array(ctrl.state.theta_f), np.array(ctrl.state.theta_g),
              np.array(ctrl.state.kp), np.array(ctrl.state.ki))
    _calm(ctrl, 80, 200)
    st = ctrl.state
    assert np.array_equal(st.theta_f, before[0]) and np.array_equal(st.theta_g, before[1])
    assert np.array_equal(st.kp, before[2]) and np.array_equal(st.ki, before[3])
    assert st.backoffs.tolist() == [1.0, 1.0]
    # reset learns again
    ctrl.reset()
    assert ctrl.state.latched.tolist() == [0.0, 0.0]


def test_the_blend_back_takes_the_last_second_of_the_hold():
    ctrl = Smnac(SmnacConfig(guard_hold=2.0, bound_guard=False), PIONEER_2DX)
    _calm(ctrl, 0, 50)
    outs = _swing(ctrl, 50, 80)
    k = next(i for i, o in enumerate(outs) if abs(o.u1 - 0.1) < 1e-12)
    hold = outs[k:] + _calm(ctrl, 80, 100)
    # 2 s of hold at 0.1 s: the reference for the first second, then a blend to the SMNAC's
    # own command, which it reaches when the hold ends
    assert all(o.u1 == 0.1 for o in hold[:10])
    assert any(o.u1 != 0.1 for o in hold[11:21])
    assert ctrl.state.hold.tolist() == [0.0, 0.0]


def test_without_the_guard_the_same_swing_keeps_learning():
    ctrl = Smnac(SmnacConfig(oscillation_guard=0.0, bound_guard=False), PIONEER_2DX)
    _calm(ctrl, 0, 50)
    _swing(ctrl, 50, 80)
    assert ctrl.state.backoffs.tolist() == [0.0, 0.0]
    assert ctrl.state.latched.tolist() == [0.0, 0.0]


def test_a_reference_at_the_limits_is_no_oscillation():
    ctrl = Smnac(SmnacConfig(bound_guard=False), PIONEER_2DX)
    for k in range(200):  # the reference itself swings between the limits: commands follow
        s = 1.0 if k % 20 < 10 else -1.0
        ctrl.update(0.1 * k, (0.7 * s, 1.6 * s), (0.72 * s, 1.7 * s))
    assert ctrl.state.backoffs.tolist() == [0.0, 0.0]


# -- the hold-offs after an outage and on a switch back (issue 20) ---------------------------

def _drive(ctrl, k0, k1, gap=0.0):
    outs = []
    for k in range(k0, k1):
        x = (0.2 + 0.05 * math.sin(0.3 * k), 0.1 * math.cos(0.2 * k))
        outs.append(ctrl.update(gap + 0.1 * k, x, (0.22, 0.12)))
    return outs


def test_nothing_is_learned_for_the_holdoff_after_a_gap():
    # the drive's x ignores the commands, which swing once it has learned: no guard here
    ctrl = Smnac(SmnacConfig(learn_holdoff=1.0, oscillation_guard=0.0, bound_guard=False),
                 PIONEER_2DX)
    outs = _drive(ctrl, 0, 30)
    # a first sample, then nine more (0.9 s) learn nothing; the eleventh (1.0 s) does
    assert [o.adapted for o in outs[:11]] == [False] * 10 + [True]
    before = ctrl.state_dict()
    outs = _drive(ctrl, 30, 60, gap=2.0)  # a 2 s gap (a stall): the same again
    assert [o.adapted for o in outs[:11]] == [False] * 10 + [True]
    assert list(outs[9].g_hat) == before['theta_g'] and ctrl.state_dict() != before
    # no hold-off: the second sample after the gap learns
    ctrl = Smnac(SmnacConfig(learn_holdoff=0.0, bound_guard=False), PIONEER_2DX)
    assert [o.adapted for o in _drive(ctrl, 0, 3)] == [False, True, True]


def _kp_track(ctrl, k0, k1):
    """Drive Sw1-on samples with a steady velocity error; return kP after each."""
    kps = []
    for k in range(k0, k1):
        ctrl.update(0.1 * k, (0.1, 0.0), (0.3, 0.2))
        kps.append(ctrl.learned.kp.copy())
    return kps


def test_the_pi_gains_wait_after_a_switch_back_not_after_the_first():
    ctrl = Smnac(SmnacConfig(learn_holdoff=1.0, bound_guard=False), PIONEER_2DX)
    for k in range(20):  # Sw1 off, past the start's hold-off
        ctrl.observe(0.1 * k, (0.3, 0.2), (0.1, 0.0), applied=(0.3, 0.2))
    ctrl.engage(2.0, (0.3, 0.2))
    kp0 = ctrl.learned.kp.copy()
    kps = _kp_track(ctrl, 20, 23)
    assert not np.array_equal(kps[0], kp0)  # the first engagement: Eq. 53 at once
    for k in range(23, 30):
        ctrl.observe(0.1 * k, (0.3, 0.2), (0.1, 0.0), applied=(0.3, 0.2))
    ctrl.engage(3.0, (0.3, 0.2))
    kp1 = ctrl.learned.kp.copy()
    kps = _kp_track(ctrl, 30, 45)
    # switched back on: for a second (the first sample and the nine after it) the PI gains
    # hold, then they adapt again
    assert all(np.array_equal(kp, kp1) for kp in kps[:10])
    assert not np.array_equal(kps[10], kp1)


def test_the_regression_filters_run_while_nothing_is_learned():
    # frozen (adapt false) and in the hold-off the filters run, so that learning starts from
    # fresh samples, not from one raw difference quotient; the error estimate waits
    ctrl = Smnac(SmnacConfig(learn_holdoff=1.0, oscillation_guard=0.0, bound_guard=False),
                 PIONEER_2DX, adapt=False)
    _drive(ctrl, 0, 5)
    s = ctrl.state
    assert bool(s.reg_ready) and s.eps2.tolist() == [0.0, 0.0]
    ctrl.adapt = True
    ctrl.restart()
    outs = _drive(ctrl, 5, 10, gap=2.0)  # in the hold-off after the gap
    assert not any(o.adapted for o in outs)
    assert bool(ctrl.state.reg_ready) and ctrl.state.eps2.tolist() == [0.0, 0.0]
