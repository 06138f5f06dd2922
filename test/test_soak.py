"""
Bounded learning over a long run, and Sw1 toggled at random (issue 8, smnac_ros.bench.soak).

The soak here is the shortened span: 6 min of sim time in six 1-min windows (the full hour's
criteria with every window scaled by 1/10; ``smnac bench soak --hours 0.1`` prints it). The
full hour runs with SMNAC_SOAK_HOURS=1 (about 20 s of wall time per hour of sim), or as
``smnac bench soak --hours 1`` (bench/results/soak.md).
"""

from dataclasses import replace
import json
import os
from types import SimpleNamespace

import numpy as np
import pytest

from smnac_ros.bench import soak
from smnac_ros.cli import main
from smnac_ros.core.config import load_params, smnac_config
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.smnac import backend, laws
from smnac_ros.core.switch import Sw1

pytestmark = pytest.mark.no_ros

CI_HOURS = 0.1


@pytest.fixture(scope='module')
def short_soak():
    """Return the soak of the CI span, with its records."""
    return soak.run_soak(soak.SoakConfig.for_hours(CI_HOURS), keep_records=True)


@pytest.fixture(scope='module')
def toggled():
    """Return the run with Sw1 toggled 1000 times."""
    return soak.run_toggles()


def _why(result, name):
    return f'{name}: {json.dumps(result.checks[name], default=float)}'


def test_the_ci_span_scales_the_hour():
    cfg = soak.SoakConfig.for_hours(CI_HOURS)
    assert (cfg.duration, cfg.window, cfg.windows) == (360.0, 60.0, 6)
    hour = soak.SoakConfig.for_hours(1.0)
    assert (hour.duration, hour.window, hour.windows) == (3600.0, 600.0, 6)
    assert soak.SoakConfig.for_hours(2.0).windows == 12
    with pytest.raises(ConfigError):
        soak.SoakConfig.for_hours(0.05)


def test_the_path_is_smooth_and_repeats():
    path = soak.SoakPath()
    t = np.arange(0.0, 2 * soak.BLOCK, 0.01)
    s = np.array([path.sample(x) for x in t])
    assert np.allclose(s[:6000], s[6000:], atol=1e-9)           # one block, then the same
    # velocities are the derivative of the positions, and never step
    assert np.allclose(np.gradient(s[:, 0], t)[1:-1], s[1:-1, 2], atol=1e-4)
    assert np.allclose(np.gradient(s[:, 1], t)[1:-1], s[1:-1, 3], atol=1e-4)
    assert np.max(np.abs(np.diff(s[:, 2:4], axis=0))) < 0.01     # per 10 ms
    assert np.max(np.hypot(s[:, 2], s[:, 3])) < 0.55


def test_disturbances_repeat_every_window():
    base = soak.PIONEER_2DX.loaded(2.0)
    W = 60.0
    for f in np.arange(0.0, 1.0, 0.01):
        assert soak._robot(base, f * W, W) == soak._robot(base, (f + 3.0) * W, W)
    theta, dx = soak._robot(base, 0.65 * W, W)   # friction and more payload together
    assert theta.theta1 == pytest.approx(base.theta1 * 1.5)
    assert theta.theta4 == pytest.approx(base.theta4 * 1.3)
    assert soak._robot(base, 0.25 * W, W)[1] == (-0.05, 0.0)
    assert soak._robot(base, 0.95 * W, W) == (base, (0.0, 0.0))


def test_learning_stays_bounded_without_drift_or_bursts(short_soak):
    r = short_soak
    assert r.finite and r.steps == 3601
    for name, b in r.bounds.items():
        assert b['ok'], f'{name} left [{b["lower"]}, {b["upper"]}]: {b["min"]}..{b["max"]}'
    assert r.checks['bounds']['ok'], _why(r, 'bounds')
    assert r.checks['drift']['ok'], _why(r, 'drift')
    assert r.checks['bursting']['ok'], _why(r, 'bursting')
    assert r.checks['error']['ok'], _why(r, 'error')
    assert r.passed
    # it learned something: the weights moved, and the error after the first window is a
    # fraction of the kinematic start's
    assert r.bounds['weight_norm']['max'] > 1.0
    assert r.windows[-1]['rms_error_m'] < 0.2 * r.windows[0]['rms_error_m']


def test_records_match_the_summary(short_soak):
    rec = short_soak.records
    learned = rec['learned']
    g = soak.LEARNED.index('g1')
    assert learned[:, g].min() == short_soak.bounds['g1']['min']
    assert np.all(np.abs(rec['command']) <= [0.75 + 1e-12, 1.75 + 1e-12])
    assert len(short_soak.slice_rms_m) == 60


def _synthetic(cfg, error=None, weight=None, g=None, kp=None):
    """Return records of a calm soak (constant error and learned state), with edits."""
    scfg, _ = soak._smnac_setup(None, cfg.noise)
    t = np.round(np.arange(0.0, cfg.duration + 1e-9, cfg.control_period), 9)
    err = np.full(len(t), 0.002) if error is None else error(t)
    learned = np.tile([1.6, 1.8, 5.0, 3.0, 1.0, 1.0, 2.0 / 3.0, 1.0, 1.0, 0.5, 0.5],
                      (len(t), 1))
    for name, f in (('weight_norm', weight), ('g1', g), ('kp1', kp)):
        if f is not None:
            learned[:, soak.LEARNED.index(name)] = f(t)
    return soak.judge(cfg, scfg, t, err, learned)


def test_judge_passes_a_calm_run_and_fails_each_fault():
    cfg = soak.SoakConfig.for_hours(CI_HOURS)
    assert _synthetic(cfg).passed
    # a bound broken once
    r = _synthetic(cfg, g=lambda t: np.where(t == 200.0, 25.0, 1.6))
    assert not r.checks['bounds']['ok'] and r.checks['bounds']['outside'] == ['g1']
    # the weights creeping up: 5 -> 10 over the last window (band: 1.5 x 5 + 0.5 = 8)
    r = _synthetic(cfg, weight=lambda t: 5.0 + 5.0 * np.clip((t - 300.0) / 60.0, 0.0, 1.0))
    assert not r.checks['drift']['ok'] and r.checks['bounds']['ok']
    # a gain that moves faster at the end than in window 2
    r = _synthetic(cfg, kp=lambda t: 1.0 + 0.05 * np.clip((t - 300.0) / 60.0, 0.0, 1.0))
    assert not r.checks['drift']['quantities']['kp1']['ok']
    # a burst: one 6 s slice at 3x (the same slice of window 2 is 2 mm)
    r = _synthetic(cfg, error=lambda t: np.where((t > 200.5) & (t < 205.5), 0.008, 0.002))
    assert not r.checks['bursting']['ok'] and r.checks['error']['ok']
    # the last window 20 % worse than window 2
    r = _synthetic(cfg, error=lambda t: np.where(t > 300.0, 0.0024, 0.002))
    assert not r.checks['error']['ok']
    # ... but 5 % is within the tolerance that the noise floor needs
    assert _synthetic(cfg, error=lambda t: np.where(t > 300.0, 0.0021, 0.002)).passed


def test_a_projection_that_misses_g_is_caught(monkeypatch):
    # break-check: the SMNAC's projection (laws.project) skips the clip of g^ (theta_g) and
    # g_max is set below what the loaded 2DX needs (g = 1/theta1 = 1.65): g^ leaves its
    # bounds, the soak says so. Every controller of the run takes the Python backend, which
    # calls the laws by name (the compiled one compiles the same functions)
    scfg = replace(smnac_config(load_params('smnac_controller')), g_max=1.5)
    original = laws.project

    def leaky(g, o, everything):
        theta_g = o.theta_g.copy()
        original(g, o, everything)
        o.theta_g[:] = theta_g

    monkeypatch.setattr(laws, 'project', leaky)
    monkeypatch.setattr(backend, '_compiled', 'the test asks for the Python laws')
    r = soak.run_soak(soak.SoakConfig(duration=180.0, window=60.0, smnac=scfg))
    assert not r.passed
    if r.error is None:
        assert not r.checks['bounds']['ok']
        assert 'g1' in r.checks['bounds']['outside'] and r.bounds['g1']['max'] > 1.5
    else:
        # a controller that checks its own bounds before it commits rejects the sample first
        # (the soak reports the exception and judges nothing after it)
        assert 'g^' in r.error and not r.checks['drift']['ok']
        few = soak.run_toggles(soak.ToggleConfig(toggles=2, reference_blocks=1))
        assert 'the run ended at' in soak.format_report(r, few)


def test_a_least_squares_without_its_safeguards_is_caught():
    # break-check in the real loop: a 2 s memory (0.5 s at the least), no prior and no dead
    # zone (nor the bound guard, which would freeze g^ at the nominal start once it hits
    # g_min): the estimate follows the noise, weights and g^ end up at their bounds, the
    # error bursts; the projection still holds every bound
    scfg = replace(smnac_config(load_params('smnac_controller')), prediction_memory=2.0,
                   prediction_memory_min=0.5, prediction_prior=1e-9, dead_zone_sigmas=1e-6,
                   bound_guard=False)
    r = soak.run_soak(soak.SoakConfig.for_hours(CI_HOURS, smnac=scfg))
    assert r.checks['bounds']['ok'], _why(r, 'bounds')
    assert not r.checks['bursting']['ok'] and not r.passed
    assert r.bounds['g1']['at_bound_fraction'] > 0.01


def test_switch_step_bound_by_hand():
    # T = 0.1 s, B = 1 s: a tenth of the gap plus the normal step
    assert soak.switch_step_bound(0.1, 1.0, [1.5, 3.5], [0.1, 0.3]) == pytest.approx(
        [0.25, 0.65])
    assert soak.switch_step_bound(0.1, 0.0, [1.0, 1.0], [0.0, 0.0]) == [1.0, 1.0]


class _Constant:
    """A dynamic controller that always answers the same command."""

    def __init__(self, u):
        self.u = u

    def update(self, t, x, x_ref, applied=None):
        return SimpleNamespace(u1=self.u[0], u2=self.u[1])


def test_sw1_blend_moves_a_tenth_of_the_gap_per_step():
    # the identity the bound rests on, with constant sources: every step is (T/B) |y - b|
    sw = Sw1(_Constant((0.5, 1.0)), blend_time=1.0)
    sw.step(0.0, (0.0, 0.0), (0.0, 0.0))
    sw.set(True, 0.1)
    cmds = [sw.step(0.1 * k, (0.0, 0.0), (0.0, 0.0))[:2] for k in range(1, 15)]
    steps = np.abs(np.diff(np.array([(0.0, 0.0)] + cmds), axis=0))
    assert np.max(steps[:, 0]) == pytest.approx(0.05) and np.max(steps[:, 1]) == pytest.approx(
        0.1)
    assert steps[0].tolist() == [0.0, 0.0]     # the switch's own step holds the command
    assert cmds[-1] == (0.5, 1.0)


def test_sw1_toggled_1000_times(toggled):
    r = toggled
    assert r.error is None, r.error
    assert r.toggles == 1000 and r.finite
    # most intervals are shorter than the blend, so blends overlap
    ks = np.diff(soak._toggle_times(soak.ToggleConfig()))
    assert np.mean(ks < round(r.blend_time_s / 0.1)) > 0.3 and ks.min() == 1
    for c, lim in zip(r.max_abs_command, r.limits):
        assert c <= lim + 1e-12
    # the step at each switch (its own and the next): within T/B 2 x limit + the normal step
    for name, step, bound in zip(('u', 'omega'), r.max_step_at_switch, r.bound):
        assert step <= bound + 1e-9, f'{name}: step {step} at a switch above the bound {bound}'
    # and it is a fraction of the kick the blend prevents
    assert all(s < 0.5 * k for s, k in zip(r.max_step_at_switch, r.max_kick_without_blend))
    assert r.passed


def test_every_step_in_and_after_a_blend_is_within_the_bound(toggled):
    # switched every 0.1-2 s, the PI gains of Eq. 53 (which only grow) used to wind up to
    # kp_max on the transients of the switches, and the command stepped by up to about 1.4
    # rad/s against the 0.63 of the bound; from the second engagement on they now wait
    # learn_holdoff (1 s) before they adapt (issue 20)
    assert toggled.blends_within_bound, (toggled.max_step_in_blend,
                                         toggled.max_step_after_blend, toggled.bound)


def test_cli_bench_soak(monkeypatch, capsys, tmp_path, short_soak, toggled):
    # the wiring of `smnac bench soak`: the runs are the fixtures' (no second run here)
    calls = []

    def fake_soak(cfg):
        calls.append(cfg)
        return short_soak

    monkeypatch.setattr(soak, 'run_soak', fake_soak)
    monkeypatch.setattr(soak, 'run_toggles', lambda cfg: calls.append(cfg) or toggled)
    out = tmp_path / 'soak.md'
    assert main(['bench', 'soak', '--hours', str(CI_HOURS), '--seed', '3', '--json',
                 '--output', str(out)]) == 0
    assert (calls[0].duration, calls[0].window, calls[0].seed) == (360.0, 60.0, 3)
    assert calls[1].seed == 3 and calls[1].toggles == 1000
    d = json.loads(capsys.readouterr().out)
    assert d['passed'] and d['soak']['passed'] and d['toggles']['toggles'] == 1000
    assert d['toggles']['blends_within_bound']
    text = out.read_text()
    assert text.startswith('# Soak and Sw1 toggles (`smnac bench soak --hours 0.1 --seed 3`)')
    assert '| bounds | yes |' in text and 'largest step at a switch' in text
    assert main(['bench', 'soak', '--hours', '0.05']) == 2
    assert main(['bench', 'soak', '--hours', '1']) == 0        # the printed report
    assert '## Verdict' in capsys.readouterr().out


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get('SMNAC_SOAK_HOURS'),
                    reason='the full soak runs only with SMNAC_SOAK_HOURS set (hours of sim, '
                           'e.g. 1: about 20 s of wall time per hour); the shortened span above '
                           'always runs')
def test_full_soak():
    r = soak.run_soak(soak.SoakConfig.for_hours(float(os.environ['SMNAC_SOAK_HOURS'])))
    for name in ('bounds', 'drift', 'bursting', 'error'):
        assert r.checks[name]['ok'], _why(r, name)
    assert r.passed


def test_the_soak_runs_on_the_one_loop():
    # the soak is core.loop's scenario: its disturbances are the loop's schedules (what
    # _robot gives at every control instant), its Sw1 goes on at switch_at, its robot has the
    # profile's quantisation and delay; a control period the delay does not fit is refused
    from smnac_ros.core.loop import simulate
    cfg = soak.SoakConfig.for_hours(CI_HOURS)
    scfg, blend = soak._smnac_setup(None, cfg.noise)
    scn = soak._scenario(scfg, blend, cfg.base_theta, cfg.noise, cfg.profile,
                         cfg.control_period, cfg.seed, cfg.duration, cfg.window, cfg.switch_at)
    assert scn.profile == 'pioneer2dx_real' and scn.switch_at == 10.0
    seen = []
    simulate(scn, hook=lambda step: seen.append((step.t, step.model.theta,
                                                 step.model.disturbance.delta_x,
                                                 step.odometry.u)) or step.k == 1300)
    for t, theta, dx, _ in seen:
        assert (theta, dx) == soak._robot(cfg.base_theta, t, cfg.window), t
    assert len({s[1] for s in seen}) == 4
    assert {s[2] for s in seen} == {(0.0, 0.0), (-0.05, 0.0)}
    u = np.array([s[3] for s in seen])
    assert np.allclose(u * 1000.0, np.round(u * 1000.0), rtol=0.0, atol=1e-6)
    with pytest.raises(ConfigError, match='30 ms command delay'):
        soak.SoakConfig.for_hours(CI_HOURS, control_period=0.02)
