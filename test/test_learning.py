"""
Learning: the prediction-error least squares by hand, and what it buys in closed loop.

The estimator of ``laws.predict`` against the batch least squares it is the recursion
of; its fit of a robot it can excite; then, on the offline loop, the criteria of docs/design.md
("When it learns"): adapting beats frozen on the slow figure eight, under noise and a payload
change the least squares' gain stays bounded and g^ follows, and a state trained on the
ellipse carries over to the figure eight (the projection's bounds: test_smnac.py).
"""

from dataclasses import replace
import math

import numpy as np
import pytest

from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.metrics import rms
from smnac_ros.core.model import Disturbance, PIONEER_2DX, velocity_derivative
from smnac_ros.core.smnac import laws, Smnac, SmnacConfig
from smnac_ros.core.smnac.records import make_gains
from smnac_ros.core.trajectory import ellipse, figure8

pytestmark = pytest.mark.no_ros

LOADED = PIONEER_2DX.loaded(2.0)


def _record(cfg):
    """Return the gains and a writable state of a fresh controller of ``cfg`` (by attribute)."""
    gains = make_gains(cfg, PIONEER_2DX).view(np.recarray)[0]
    return gains, np.array([Smnac(cfg).state]).view(np.recarray)[0]


def _xi(g, o, x):
    xi = np.empty(o.zeta.shape[0])
    laws.activations(*x, o.c, o.zeta, g.scale, xi)
    return xi


def _remember(g, o, x):
    """Make ``x`` the start of the next interval's regression (what a sample leaves)."""
    o.x_prev, o.xi_prev, o.f_nom_prev = x, _xi(g, o, x), laws.f_nominal(g, *x)
    o.has_x_prev = True


def _drive(cfg, theta, steps, T=0.1, seed=0):
    """
    Feed the least squares (laws.predict) with a robot ``theta`` under an exciting command.

    Returns the gains, the state the regression left and its filtered rows (y, xi, u).
    """
    g, o = _record(cfg)
    rng = np.random.default_rng(seed)
    x = np.array([0.2, 0.3])
    _remember(g, o, x)
    rows = []
    for k in range(steps):
        u = np.array([0.3 + 0.1 * math.sin(0.3 * k * T), 0.6 * math.sin(0.2 * k * T)])
        u += rng.normal(0.0, 0.05, 2)
        xn = x.copy()
        for _ in range(40):   # the robot between two samples, command held
            xn = xn + T / 40 * np.array(velocity_derivative(theta, xn[0], xn[1], *u))
        ready = bool(o.reg_ready)
        status = laws.predict(g, o, T, *xn, _xi(g, o, xn), *laws.f_nominal(g, *xn), *u)
        assert status == laws.OK
        if ready:
            rows.append((o.reg_y.copy(), o.reg_xi.copy(), o.reg_u.copy()))
        _remember(g, o, xn)
        x = xn
    return g, o, rows


def test_recursion_is_the_batch_regularised_least_squares():
    # constant forgetting (memory_min = memory): after n samples the estimate must be the
    # minimiser of sum lambda^(n-j) eps_j^2 + rho |p - p0|^2, exactly
    cfg = SmnacConfig(prediction_memory=5.0, prediction_memory_min=5.0, prediction_prior=0.01)
    _, o, rows = _drive(cfg, LOADED, 300)
    T, m = 0.1, cfg.neurons
    lam, rho = math.exp(-T / 5.0), 0.01 / T
    w = lam ** np.arange(len(rows))[::-1]
    p0 = Smnac(cfg).nominal_start()
    for i in range(2):
        A = np.array([np.concatenate([r[1], [r[2][i]]]) for r in rows])
        y = np.array([r[0][i] for r in rows])
        # the first regression row initialises the filter without an update
        R = (A.T * w) @ A + rho * np.eye(m + 1)
        start = np.concatenate([p0.theta_f[i], [p0.theta_g[i]]])
        p = np.linalg.solve(R, (A.T * w) @ y + rho * start)
        got = np.concatenate([o.theta_f[i], [o.theta_g[i]]])
        assert np.allclose(o.R[i], R, rtol=1e-9, atol=1e-9)
        assert got == pytest.approx(p, abs=1e-8)


def test_prediction_term_identifies_g_of_an_excited_robot():
    # the trapezoidal, filtered regression is exact for this model: with the command excited
    # independently of x, g^ converges to the true 1/theta1, 1/theta2 within 2 % (2DX believed:
    # 3.29, 3.61; the network's residual misfit takes the rest)
    g, o, _ = _drive(SmnacConfig(), LOADED, 600)
    assert o.theta_g == pytest.approx(LOADED.g, rel=0.02)
    x = np.array([0.25, 0.2])
    f_hat = np.array(laws.f_nominal(g, *x)) + o.theta_f @ _xi(g, o, x)
    assert f_hat == pytest.approx(velocity_derivative(LOADED, *x, 0.0, 0.0), abs=0.01)


def _steady(**kw):
    res = simulate(Scenario(**kw))
    assert res.finite
    return res.metrics['steady_rms_error_m']


def test_adapting_beats_frozen_on_the_slow_figure_eight():
    # the paper's figure eight at a real Pioneer's 0.1 s, on the loaded 2DX the controller
    # does not know: learning must help where it used to tie (0.048 mm against 0.162 mm)
    common = {'robot_theta': LOADED, 'duration': 160.0, 'switch_at': 16.0}
    adapting = _steady(**common)
    frozen = _steady(adapt=False, **common)
    assert adapting < 0.5 * frozen, (adapting, frozen)


def test_the_paper_laws_still_adapt_the_right_way():
    # adaptation: tracking (Eqs. 51-55 alone) keeps its sign: on the loaded 2DX at time scale 4
    # the S-driven laws of f^ and g^ (Eqs. 51-52) beat the same controller with only its PI
    # gains adapting (4.6 mm against 8.7 mm; frozen 14.2 mm)
    # (without the oscillation guard: the S-driven laws swing the command from limit to
    # limit once after Sw1 here, which backs the guard off, and this is about the laws)
    common = {'robot_theta': LOADED, 'trajectory': figure8(4.0), 'duration': 40.0}
    laws = SmnacConfig(adaptation='tracking', oscillation_guard=0.0)
    paper = _steady(smnac=laws, **common)
    pi_only = _steady(smnac=replace(laws, gamma=(0.0, 0.0, 5.0, 0.5, 0.5)), **common)
    assert paper < 0.7 * pi_only, (paper, pi_only)
    assert paper < 0.5 * _steady(smnac=laws, adapt=False, **common)
    # the evidence rule weighs what the prediction term learned: it leaves these laws alone
    assert _steady(smnac=replace(laws, evidence_authority=True), **common) == paper


def test_under_noise_and_a_payload_change_the_gain_stays_bounded_and_g_follows():
    cfg = SmnacConfig(velocity_noise=(0.005, 0.01))
    res = simulate(Scenario(robot_theta=PIONEER_2DX, trajectory=figure8(2.0), duration=120.0,
                            switch_at=10.0, load_change_time=50.0,
                            loaded_theta=PIONEER_2DX.loaded(3.0), smnac=cfg,
                            disturbance=Disturbance(velocity_noise_std=(0.005, 0.01))),
                   keep_controller=True)
    assert res.finite
    # nothing here comes near the projection's bounds (g^ within 1.45-3.53 of [0.5, 20], |theta_f|
    # 3.6 of 212, zeta and the PI gains hardly move): test_smnac.py's
    # test_projection_keeps_bounds_under_forced_adaptation drives each one to its bound
    L = res.controller.learned
    # the information matrices stay symmetric and at least the prior: the gain is bounded
    rho = cfg.prediction_prior / 0.1
    for R in res.controller.state.R:
        assert np.allclose(R, R.T)
        assert np.linalg.eigvalsh(R).min() >= rho * (1.0 - 1e-9)
    # and g^ follows the payload most of the way from the believed 2DX to the loaded robot
    # (an ordinary path excites g^ weakly; the network absorbs the rest along the path)
    g_nom, g_true = np.array(PIONEER_2DX.g), np.array(PIONEER_2DX.loaded(3.0).g)
    assert np.all(np.abs(L.theta_g - g_true) < 0.3 * np.abs(g_nom - g_true)), L.theta_g


def _first_30_s(tmp_path, cfg, **kw):
    """RMS over the first 30 s after Sw1 (20 s) of a figure eight, from a fresh start or F."""
    res = simulate(Scenario(robot_theta=LOADED, duration=80.0, switch_at=20.0, smnac=cfg, **kw))
    sel = (res.t >= 20.0) & (res.t <= 50.0)
    return rms(res.t[sel], res.error[sel])


@pytest.mark.parametrize('model_prior', [True, False])
def test_carry_over_from_the_ellipse(tmp_path, model_prior):
    # the paper's procedure: learn on the ellipse, start the figure eight from what was learned
    cfg = SmnacConfig(model_prior=model_prior, learn_while_off=False)
    trained = simulate(Scenario(robot_theta=LOADED, trajectory=ellipse(), duration=160.0,
                                smnac=cfg), keep_controller=True)
    state = tmp_path / 'ellipse.json'
    trained.controller.save_state(state)
    fresh = _first_30_s(tmp_path, cfg)
    carried = _first_30_s(tmp_path, cfg, initial_state_file=str(state))
    fresh_frozen = _first_30_s(tmp_path, cfg, adapt=False)
    carried_frozen = _first_30_s(tmp_path, cfg, adapt=False, initial_state_file=str(state))
    print(f'model_prior {model_prior}: first 30 s after Sw1, adapting {1000 * carried:.3f} mm '
          f'from the ellipse state, {1000 * fresh:.3f} mm fresh; frozen '
          f'{1000 * carried_frozen:.3f} mm from it, {1000 * fresh_frozen:.3f} mm fresh')
    if not model_prior:
        # the network alone: what the ellipse taught is most of the model, and it carries over
        # (frozen: 0.59 mm against 6.1 mm from untrained weights; adapting: 0.57 mm against
        # 0.67 mm)
        assert carried < 0.9 * fresh, (carried, fresh)
        assert carried_frozen < 0.2 * fresh_frozen, (carried_frozen, fresh_frozen)
        return
    # with the model prior, the ellipse state frozen does not generalise (0.92 mm against
    # 0.62 mm from the nominal start, docs/equations.md): the slow ellipse visits a narrow band
    # of velocities. What it costs frozen is the scale of the claim that, adapting, it costs
    # nothing: at most a tenth of that (measured: 0.600 mm carried, 0.601 mm fresh, against a
    # cost of 0.30 mm frozen). The two adapting runs are the same to 0.2 %, which measures no
    # effect: neither `carried <= fresh` nor a margin of that size says anything
    cost = carried_frozen - fresh_frozen
    assert cost > 0.2 * fresh_frozen, (carried_frozen, fresh_frozen)  # the state was used
    assert carried - fresh < 0.1 * cost, (carried, fresh, cost)
