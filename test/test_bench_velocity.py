"""``smnac bench velocity``: the sources, the metrics by hand, the quick table's figures."""

import json
import math

import numpy as np
import pytest

from smnac_ros.bench import velocity as vb
from smnac_ros.bench import velocity_sources as vs

pytestmark = pytest.mark.no_ros


def test_follower_keeps_a_unicycle_on_the_rounded_square():
    # a perfect unicycle driven by the follower at 20 Hz stays within 6 cm of the path, at
    # the follower's speed on the sides, within the source limits, and goes round a lap
    src = vs.PurePursuit()
    x = y = psi = u = 0.0
    dt = src.period
    dmax, refs = 0.0, []
    for k in range(int(30.0 / dt)):
        v, w = src.reference(k * dt, vs.Odometry(x, y, psi, u, 0.0))
        refs.append((v, w))
        for _ in range(10):
            x += v * math.cos(psi) * dt / 10
            y += v * math.sin(psi) * dt / 10
            psi += w * dt / 10
        u = v
        dmax = max(dmax, float(np.min(np.hypot(*(src.path - (x, y)).T))))
    refs = np.array(refs)
    assert dmax < 0.06
    assert np.max(np.abs(refs[:, 0])) <= vs.SOURCE_LIMITS[0]
    assert np.max(np.abs(refs[:, 1])) <= vs.SOURCE_LIMITS[1]
    assert np.max(refs[:, 0]) == pytest.approx(src.speed)
    assert psi > 2.0 * math.pi  # more than a lap, counter-clockwise


def test_teleop_and_ramp_sources():
    tele = vs.TeleopSteps()
    t = np.arange(0.0, tele.cycle, tele.period)
    ref = np.array([tele.reference(ti) for ti in t])
    # a direct reversal (forward to backward without a stop) and turns in place both ways
    du = np.diff(ref[:, 0])
    assert np.any((ref[:-1, 0] > 0) & (ref[1:, 0] < 0))
    assert np.any((ref[:, 0] == 0) & (ref[:, 1] > 0))
    assert np.any((ref[:, 0] == 0) & (ref[:, 1] < 0))
    assert np.count_nonzero(du) >= 4
    ramp = vs.SmoothedRamps()
    t = np.arange(0.0, 2 * ramp.cycle, ramp.period)
    ref = np.array([ramp.reference(ti) for ti in t])
    slope = np.abs(np.diff(ref, axis=0)) / ramp.period
    assert np.all(slope <= np.array(ramp.accel) + 1e-9)
    assert np.max(np.abs(ref), axis=0) == pytest.approx([0.4, 1.2])  # the set-points reached
    for r in (ref, np.array([tele.reference(ti) for ti in t])):
        assert np.all(np.abs(r) <= np.array(vs.SOURCE_LIMITS))


def test_step_metrics_and_lag_by_hand():
    # a first-order response (tau 0.3 s) to a step of 0.2 at t = 2 s, 10 % overshoot added
    # once it has settled, and the same signal delayed by 0.25 s for the lag
    dt = 0.01
    t = np.arange(0.0, 6.0, dt)
    ref = np.where(t < 2.0, 0.1, 0.3)
    x = np.where(t < 2.0, 0.1, 0.3 - 0.2 * np.exp(-(t - 2.0) / 0.3))
    x[(t > 4.0) & (t < 4.5)] = 0.32
    steps = vb._steps(t, x, ref, 0.05)
    assert len(steps) == 1
    s = steps[0]
    assert s['step'] == pytest.approx(0.2)
    assert s['t63_s'] == pytest.approx(0.3 + dt, abs=0.015)
    assert s['overshoot'] == pytest.approx(0.02) and s['overshoot_pct'] == pytest.approx(10.0)
    sig = np.sin(0.7 * t) + 0.3 * np.sin(2.3 * t)
    late = np.interp(t - 0.25, t, sig)
    assert vb._xcorr_lag(sig, late, dt) == pytest.approx(0.25, abs=1.5 * dt)
    assert vb._xcorr_lag(np.ones_like(t), late, dt) is None


def test_target_misses_by_hand():
    def row(robot, exact, ratio_u, os_on):
        alone = {'u': {'rms': 0.1, 'overshoot_pct': 1.0}, 'w': {'rms': 0.001,
                                                                'overshoot_pct': None},
                 'beyond_limits': 0}
        on = {'u': {'rms': 0.1 * ratio_u, 'overshoot_pct': os_on},
              'w': {'rms': 0.003, 'overshoot_pct': None}, 'beyond_limits': 0}
        return {'case': f'{robot}/teleop', 'robot': robot, 'source': 'teleop',
                'exact': exact, 'alone': alone, 'smnac': on,
                'smnac/alone_u': ratio_u, 'smnac/alone_w': 3.0}
    misses = vb.target_misses([row('loaded', False, 0.6, 1.5), row('nominal', True, 0.9, 3.0),
                               row('heavy', False, 0.4, 1.0)])
    # w is below the floor everywhere (1 mrad/s): never judged
    assert [m.split(' ')[0] for m in misses['on<=0.5 alone']] == ['loaded/teleop']
    assert misses['on<=alone (exact)'] == []
    assert [m.split(' ')[0] for m in misses['overshoot<=alone']] == ['nominal/teleop']


def test_quick_bench_figures(capsys):
    # the quick table through the command line: its structure, the ratios as the quotients of
    # the RMS, no command beyond the limits, and what the SMNAC is worth where it pays
    from smnac_ros.cli import main
    assert main(['bench', 'velocity', '--quick', '--json', '--jobs', '1']) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {'rows', 'tunings', 'tau', 'wall_time_s', 'misses'}
    assert out['tau'] == vb.DEFAULT_TAU and out['tunings'] == []
    rows = {r['case']: r for r in out['rows']}
    assert set(rows) == {f'{b.name}/{s}' for b, s in vb.cases(quick=True)}
    for r in rows.values():
        for run in vb.RUNS:
            assert r[run]['finite'] and r[run]['beyond_limits'] == 0
            assert r[run]['commands'] > 100
        for ch in ('u', 'w'):
            assert r[f'smnac/alone_{ch}'] == pytest.approx(
                r['smnac'][ch]['rms'] / r['alone'][ch]['rms'])
    # measured (tau_m 0.3 s, package defaults): loaded/teleop u 0.78x, heavy/follower 0.39x
    # and 0.31x, nominal/teleop 0.91x and 0.96x; loaded/ramp 0.51x, 0.55x
    assert rows['loaded/teleop']['smnac/alone_u'] < 0.85
    assert rows['heavy/follower']['smnac/alone_u'] < 0.45
    assert rows['heavy/follower']['smnac/alone_w'] < 0.4
    assert rows['loaded/ramp']['smnac/alone_u'] < 0.6
    assert rows['nominal/teleop']['smnac/alone_u'] <= 1.0
    assert rows['nominal/teleop']['smnac/alone_w'] <= 1.0
    # the adapting SMNAC beats its frozen nominal start where the model is wrong
    heavy = rows['heavy/follower']
    assert heavy['smnac']['w']['rms'] < 0.5 * heavy['frozen']['w']['rms']
    # the deadbeat bound (true theta, 10 Hz, within the limits): teleop steps cannot be halved
    # by any layer on these samples (measured 0.67x, 0.78x), the follower can (0.29x, 0.16x)
    assert rows['loaded/teleop']['bound/alone_u'] > 0.55
    assert rows['loaded/teleop']['bound/alone_w'] > 0.65
    assert rows['heavy/follower']['bound/alone_u'] < 0.35
    assert rows['heavy/follower']['bound/alone_w'] < 0.25
    assert rows['heavy/follower']['bound']['beyond_limits'] == 0


def test_velocity_bench_refuses_a_tracking_plant(capsys):
    from smnac_ros.cli import main
    assert main(['bench', 'velocity', '--plant', 'wheelbase']) == 2
    err = capsys.readouterr().err
    assert err.startswith('smnac bench: error: ') and err.count('\n') == 1, err
