"""
The learned-state file carries the least squares (issue 8): a reloaded SMNAC resumes learning.

``state_dict`` adds, once the least squares has started, its information matrices ``R``, the
error estimate ``eps2`` of the variable forgetting and the start ``p0`` its prior pulls
towards. A controller loaded from that state goes on bit-identically to the one that wrote it
(after :meth:`Smnac.restart`, the same new time base); a file without those keys still loads,
with the least squares starting from its prior as before; a malformed ``R`` is refused with a
StateFileError that names it.
"""

import json
import struct

import numpy as np
import pytest

from smnac_ros.core.errors import StateFileError
from smnac_ros.core.kinematic import KinematicController
from smnac_ros.core.model import Disturbance, PIONEER_2DX, PioneerModel
from smnac_ros.core.smnac import Smnac, SmnacConfig, STATE_FORMAT
from smnac_ros.core.switch import Sw1
from smnac_ros.core.trajectory import figure8

pytestmark = pytest.mark.no_ros

LOADED = PIONEER_2DX.loaded(2.0)
NOISE = (0.005, 0.01)
T = 0.1
#: the optional keys of the least squares
LS_KEYS = ('R', 'eps2', 'eps2_start', 'eps2_learned', 'p0', 'learned_for', 'band_m')


def _old_format(d):
    """Return ``d`` as a file written before the least squares was saved."""
    return {k: v for k, v in d.items() if k not in LS_KEYS}


def _run(reload_at, after, make_other, noise=NOISE, scale=1.0, **options):
    """
    Drive the loaded 2DX on the figure eight (Sw1 on, noisy odometry), the SMNAC adapting.

    At step ``reload_at`` the state is written, ``make_other(state)`` builds a second SMNAC
    from it, and the first restarts its time base (as a reloaded one starts); for ``after``
    steps both get the same samples, the first in the loop. Return the commands and g^ of
    both from the reload on (row 0: at the reload).
    """
    cfg = SmnacConfig(velocity_noise=noise, **options)
    model = PioneerModel(theta=LOADED, a=0.2, disturbance=Disturbance(velocity_noise_std=noise),
                         seed=1)
    model.reset(0.0, 0.0, 0.0)
    kin = KinematicController(a=0.2)
    traj = figure8(scale)
    ctrl = Smnac(cfg, PIONEER_2DX)
    sw1 = Sw1(ctrl, blend_time=1.0, on=True)
    other = None
    rows = []
    for k in range(reload_at + after):
        t = k * T
        if k == reload_at:
            other = make_other(json.loads(json.dumps(ctrl.state_dict())))
            ctrl.restart()
            rows.append(((0.0, 0.0), ctrl.learned.theta_g, (0.0, 0.0), other.learned.theta_g))
        m = model.measure()
        ref = traj.sample(t)
        u_ref, w_ref, _, _ = kin.compute(m.x, m.y, m.psi, ref.x, ref.y, ref.vx, ref.vy)
        applied = sw1.last
        out = sw1.step(t, (m.u, m.omega), (u_ref, w_ref))
        if other is not None:
            o = other.update(t, (m.u, m.omega), (u_ref, w_ref), applied=applied)
            rows.append(((out.u1, out.u2), ctrl.learned.theta_g, (o.u1, o.u2),
                         other.learned.theta_g))
        model.step(out.u1, out.u2, T)
    cmd = np.array([r[0] for r in rows])
    g = np.array([r[1] for r in rows])
    cmd_other = np.array([r[2] for r in rows])
    g_other = np.array([r[3] for r in rows])
    return cmd, g, cmd_other, g_other, ctrl, other


def _loaded(state, cfg=None):
    ctrl = Smnac(cfg or SmnacConfig(velocity_noise=NOISE), PIONEER_2DX)
    ctrl.load_state_dict(state)
    return ctrl


def _bits(a):
    return [struct.pack('<d', float(v)) for v in np.ravel(a)]


@pytest.mark.parametrize('evidence', [False, True])
def test_a_reloaded_controller_goes_on_bit_identically(tmp_path, evidence):
    # through the file: save_state, load_state, then 30 s of the same samples, learning on;
    # with evidence_authority the file carries its evidence (eps2_start, eps2_learned) too
    def through_file(state):
        path = tmp_path / 'state.json'
        path.write_text(json.dumps(state))
        ctrl = Smnac(SmnacConfig(velocity_noise=NOISE, evidence_authority=evidence),
                     PIONEER_2DX)
        ctrl.load_state(path)
        return ctrl

    cmd, g, cmd_o, g_o, ctrl, other = _run(600, 300, through_file,
                                           evidence_authority=evidence)
    assert _bits(cmd_o[1:]) == _bits(cmd[1:])
    assert _bits(g_o) == _bits(g)
    assert json.dumps(other.state_dict()) == json.dumps(ctrl.state_dict())
    assert np.array_equal(other.state.R, ctrl.state.R)
    assert np.array_equal(other.state.eps2, ctrl.state.eps2)
    assert np.array_equal(other.state.eps2_learned, ctrl.state.eps2_learned)
    assert np.array_equal(other.state.eps2_start, ctrl.state.eps2_start)
    # and the swing trigger's time learned and band (laws.band): it would fire alike
    assert other.state.learned_for == ctrl.state.learned_for > 30.0
    assert np.array_equal(other.state.band_m, ctrl.state.band_m)
    assert np.all(ctrl.state.eps2_learned > 0.0) == evidence  # weighed only with it
    # it did learn meanwhile (g^ moved), so the identity is not that of two frozen ones
    assert np.abs(g[-1] - g[0]).max() > 1e-4


def test_the_state_holds_the_least_squares_once_it_has_started():
    ctrl = Smnac()
    d = ctrl.state_dict()
    assert not set(LS_KEYS) & set(d) and d['format'] == STATE_FORMAT
    for k in range(15):  # past the hold-off (learn_holdoff, 1 s) at the start
        ctrl.update(0.1 * k, (0.1, 0.02 * k), (0.12, 0.0))
    d = ctrl.state_dict()
    m = ctrl.config.neurons
    assert np.array(d['R']).shape == (2, m + 1, m + 1)
    assert np.array(d['eps2']).shape == (2,) and np.array(d['p0']).shape == (2, m + 1)
    assert np.array_equal(d['R'], ctrl.state.R)
    # reset forgets it with the rest
    ctrl.reset()
    assert not set(LS_KEYS) & set(ctrl.state_dict()) and not ctrl.state.has_R


def test_a_file_without_the_least_squares_still_loads_as_before():
    ctrl = Smnac()
    for k in range(30):
        ctrl.update(0.1 * k, (0.1, 0.02 * k), (0.12, 0.0))
    old = _old_format(ctrl.state_dict())
    other = Smnac()
    other.load_state_dict(old)
    assert not other.state.has_R and not np.any(other.state.eps2)
    # what was loaded is the start the prior pulls towards, as before
    assert np.array_equal(other.state.p0[:, :-1], ctrl.learned.theta_f)
    assert np.array_equal(other.state.p0[:, -1], ctrl.learned.theta_g)
    for name in ('theta_f', 'c', 'zeta', 'theta_g', 'kp', 'ki'):
        assert np.array_equal(getattr(other.learned, name), getattr(ctrl.learned, name))


def test_the_jump_of_g_after_a_reload_is_gone():
    # the noisy loaded 2DX on the slow figure eight, reloaded after 120 s of learning: from a
    # file without the least squares, the first adapting samples (after the 1 s hold-off)
    # weigh as much as everything learned before, and g^ omega jumps by 0.18 within 20
    # samples; with it, g^ moves exactly as the uninterrupted controller's (0.004)
    cmd, g, _, g_new, _, _ = _run(1200, 20, _loaded)
    _, _, _, g_old, _, _ = _run(1200, 20, lambda s: _loaded(_old_format(s)))
    jump = {name: np.abs(a - a[0]).max(axis=0) for name, a in
            (('uninterrupted', g), ('with R', g_new), ('without R', g_old))}
    # nothing moves in the hold-off
    assert np.array_equal(g_old[:10], np.repeat(g_old[:1], 10, axis=0))
    print('largest |delta g^| (u, omega) in the 20 samples after the reload: '
          + '; '.join(f'{k} {v[0]:.4f}, {v[1]:.4f}' for k, v in jump.items()))
    assert np.array_equal(jump['with R'], jump['uninterrupted'])
    assert jump['with R'].max() < 0.03
    assert jump['without R'][1] > 0.1  # over twenty times what it is with R


def _good_state():
    ctrl = Smnac()
    for k in range(30):
        ctrl.update(0.1 * k, (0.1, 0.02 * k), (0.12, 0.0))
    return ctrl, ctrl.state_dict()


def _asymmetric(R):
    R = np.array(R)
    R[1, 0, 3] += 1e-3 * np.abs(R[1]).max()
    return R.tolist()


def _indefinite(R):
    R = np.array(R)
    R[0] = -np.eye(len(R[0]))
    return R.tolist()


def _singular(R):
    R = np.array(R)
    R[1] = 0.0
    return R.tolist()


@pytest.mark.parametrize('key, edit, match', [
    ('R', lambda R: np.array(R)[:, :-1, :-1].tolist(), r"'R' has shape \(2, 9, 9\), this "
     r'controller needs \(2, 10, 10\)'),
    ('R', lambda R: np.array(R)[0].tolist(), "'R' has shape"),
    ('R', lambda R: 'many', "'R' is not an array of numbers"),
    ('R', lambda R: np.where(np.eye(10, dtype=bool), np.nan, R).tolist(),
     "'R' holds a non-finite value"),
    ('R', lambda R: (np.array(R) * np.inf).tolist(), "'R' holds a non-finite value"),
    ('R', _asymmetric, "'R' .*channel 1.* is not symmetric"),
    ('R', _indefinite, "'R' .*channel 0.* is not positive definite"),
    ('R', _singular, "'R' .*channel 1.* is not positive definite"),
    ('eps2', lambda e: [-1.0, 0.0], "'eps2' .* must be >= 0"),
    ('eps2', lambda e: [float('nan'), 0.0], "'eps2' holds a non-finite value"),
    ('eps2', lambda e: [0.0], "'eps2' has shape"),
    ('p0', lambda p: np.array(p)[:, :-1].tolist(), "'p0' has shape"),
    ('p0', lambda p: [[float('inf')] * 10] * 2, "'p0' holds a non-finite value"),
    ('learned_for', lambda t: -1.0, "'learned_for' -1.0 must be >= 0"),
    ('learned_for', lambda t: [t], "'learned_for' has shape"),
    ('band_m', lambda b: [[0.0, -1.0, 1.0]] * 2, "'band_m' .* negative mean square"),
    ('band_m', lambda b: [[float('nan')] * 3] * 2, "'band_m' holds a non-finite value"),
    ('band_m', lambda b: 'many', "'band_m' is not an array of numbers"),
])
def test_a_malformed_least_squares_is_refused_by_name(tmp_path, key, edit, match):
    ctrl, d = _good_state()
    d[key] = edit(d[key])
    path = tmp_path / 'state.json'
    path.write_text(json.dumps(d))
    other = Smnac()
    other.update(0.0, (0.1, 0.0), (0.12, 0.0))
    before = (json.dumps(other.state_dict()), other._state.tobytes())
    with pytest.raises(StateFileError, match=match):
        other.load_state(path)
    # nothing of it was installed
    assert (json.dumps(other.state_dict()), other._state.tobytes()) == before


def test_the_swing_triggers_time_without_its_band_is_refused():
    _, d = _good_state()
    assert d['learned_for'] > 0.0 and np.array(d['band_m']).shape == (2, 3)
    del d['band_m']
    with pytest.raises(StateFileError, match="missing 'band_m'"):
        Smnac().load_state_dict(d)
    del d['learned_for']  # a file of an earlier version: the trigger waits its 20 s again
    other = Smnac()
    other.load_state_dict(d)
    assert other.state.learned_for == 0.0 and not other.state.band_m.any()


def test_a_start_outside_the_bounds_is_projected():
    # a runtime change of g_max below the start's g (the node clips theta_g only): p0 follows
    _, d = _good_state()
    other = Smnac(SmnacConfig(g_max=3.0))
    d['theta_g'] = np.clip(d['theta_g'], 0.5, 3.0).tolist()
    other.load_state_dict(d)
    assert np.all(other.state.p0[:, -1] <= 3.0) and np.array_equal(other.state.R, np.array(d['R']))
