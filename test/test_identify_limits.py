"""
core.identify on bases that are not Eq. 2 everywhere: limits, delays at the grid's ends, verdicts.

Every run is simulated here by hand with numpy: Eq. 2 (a Pioneer 2DX) behind a rate limiter on
the command, as the Pioneer firmware's TransAccel / RotAccel do, or a first-order base faster
than the odometry period; odometry at 20 Hz with the noise of the issue's base (0.0045 m/s,
0.008 rad/s). The truth the checks use (the share of time the limiter was engaged, its limits,
the delay) comes from the simulation, never from the code under test.
"""

import math

import numpy as np
import pytest

from smnac_ros.cli.identify import write_params
from smnac_ros.core.config import load_params
from smnac_ros.core.identify import (
    identify, limited_intervals, odometry_noise, verdict_refusal)
from smnac_ros.core.model import PIONEER_2DX
from smnac_ros.core.trajectory import (
    excitation, EXCITATION_DURATION, excitation_time_scale, ideal_tracking)

pytestmark = pytest.mark.no_ros

ACCEL = (0.3, math.radians(100.0))  # the Pioneer firmware's defaults (m/s^2, rad/s^2)
NOISE = (0.0045, 0.008)
LIMITS = (0.75, 1.75)
MAIN = [0, 1, 3, 5]


def step_command(duration, seed):
    """Return a command of random steps every 1-3 s with a slow sinusoid on top."""
    rng = np.random.default_rng(seed)
    times, c1, c2, t = [], [], [], 0.0
    while t < duration:
        times.append(t)
        c1.append(rng.uniform(-0.2, 0.6))
        c2.append(rng.uniform(-1.2, 1.2))
        t += rng.uniform(1.0, 3.0)
    times, c1, c2 = map(np.array, (times, c1, c2))

    def cmd(tk):
        i = np.searchsorted(times, tk, side='right') - 1
        return c1[i] + 0.05 * math.sin(1.3 * tk), c2[i] + 0.2 * math.sin(0.9 * tk)

    return cmd


def simulate(duration=120.0, period=0.05, accel=ACCEL, noise=NOISE, seed=1, delay=0.0,
             first_order=None, sub=20, theta=PIONEER_2DX):
    """
    Drive a base with a step command sent each period; sample its odometry.

    The command acts ``delay`` s after it is sent, through a rate limiter of ``accel`` (None:
    none), on Eq. 2 of ``theta`` (Euler, ``sub`` steps per period) or, with ``first_order``
    ``(tau_u, tau_w)``, on two exact first-order lags. Returns the arrays identify takes and
    the share of time the limiter was engaged, per channel.
    """
    rng = np.random.default_rng(seed)
    cmd = step_command(duration, seed)
    t1, t2, t3, t4, t5, t6 = theta.as_tuple()
    h = period / sub
    u = w = 0.0
    s = np.zeros(2)
    applied = np.zeros(2)
    pending = []
    out = {k: [] for k in ('t', 'u', 'w', 'ct', 'c1', 'c2')}
    engaged, total = np.zeros(2), 0
    for k in range(int(round(duration / period))):
        tk = k * period
        out['t'].append(tk)
        out['u'].append(u + rng.normal(0.0, noise[0]))
        out['w'].append(w + rng.normal(0.0, noise[1]))
        c = cmd(tk)
        out['ct'].append(tk)
        out['c1'].append(c[0])
        out['c2'].append(c[1])
        pending.append((tk + delay, np.array(c)))
        for i in range(sub):
            while pending and pending[0][0] <= tk + i * h + 1e-12:
                applied = pending.pop(0)[1]
            if accel is None:
                s = applied.copy()
            else:
                lim = np.array(accel) * h
                engaged += np.abs(applied - s) > lim + 1e-12
                s = s + np.clip(applied - s, -lim, lim)
            total += 1
            if first_order is None:
                du = (s[0] + t3 * w * w - t4 * u) / t1
                dw = (s[1] - t5 * u * w - t6 * w) / t2
                u, w = u + h * du, w + h * dw
            else:
                u += (s[0] - u) * -math.expm1(-h / first_order[0])
                w += (s[1] - w) * -math.expm1(-h / first_order[1])
    data = [np.array(out[k]) for k in ('t', 'u', 'w', 'ct', 'c1', 'c2')]
    return data, engaged / total


def rel_errors(theta_fit, theta=PIONEER_2DX):
    return np.abs(np.array(theta_fit) / np.array(theta.as_tuple()) - 1.0)


@pytest.fixture(scope='module', params=[1, 2], ids=['seed1', 'seed2'])
def limited_run(request):
    return simulate(seed=request.param)


def test_the_limited_stretches_and_the_limits_are_found(limited_run):
    data, truth = limited_run
    assert truth[0] > 0.4 and truth[1] > 0.2  # the limiter is engaged much of the run
    lin, ang = limited_intervals(*data, limits=LIMITS)
    print(f'\nlimited share found {lin.share:.3f}, {ang.share:.3f} (truth {truth[0]:.3f}, '
          f'{truth[1]:.3f}); limits {lin.accel_limit:.4g} m/s^2, {ang.accel_limit:.4g} rad/s^2')
    assert lin.share == pytest.approx(truth[0], abs=0.05)
    assert ang.share == pytest.approx(truth[1], abs=0.05)
    assert lin.accel_limit == pytest.approx(ACCEL[0], rel=0.10)
    assert ang.accel_limit == pytest.approx(ACCEL[1], rel=0.10)
    # what is left out covers the limited time and a little more (the windows' margins)
    assert lin.share <= lin.excluded_share <= lin.share + 0.1


def test_without_the_limited_stretches_the_fit_and_the_delay_hold(limited_run):
    data, truth = limited_run
    res = identify(*data, delay=None, limits=LIMITS)
    err = rel_errors(res.theta_fit)
    print(f'\nestimated delay {1000 * res.delay_s:.0f} ms, theta errors (%) '
          + ' '.join(f'{100 * e:.1f}' for e in err) + f'; {res.summary}')
    assert res.delay_s < 0.03 and res.delay_at_edge != 'upper'  # the base has no delay
    assert err[MAIN].max() < 0.10
    assert res.usable, res.reasons
    assert max(res.explained_ratio) < 1.5
    assert res.limited_share == pytest.approx(tuple(truth), abs=0.05)
    assert res.accel_limits[0] == pytest.approx(ACCEL[0], rel=0.10)
    # > 25 % limited: the warning says how to record within the limits
    assert any('acceleration-limited' in w and 'time_scale:=' in w for w in res.warnings)


def test_keeping_the_limited_stretches_is_the_issues_failure_and_is_unusable(limited_run):
    data, _ = limited_run
    res = identify(*data, delay=None, limits=LIMITS, detect_limits=False)
    assert res.delay_at_edge == 'upper' and res.delay_s == pytest.approx(0.2)
    assert rel_errors(res.theta_fit)[0] > 0.5  # theta1 far off, as in the issue
    assert not res.usable
    assert any(r.startswith('Eq. 2 does not explain the linear channel') for r in res.reasons)
    assert any('upper end of the searched grid' in r and '--delay S' in r
               and '--max-delay S' in r for r in res.reasons)
    assert res.summary.startswith('unusable: ')


def test_given_limits_decide_where_the_base_was_limited(limited_run):
    data, truth = limited_run
    lin, ang = limited_intervals(*data, limits=LIMITS, accel_limits=ACCEL)
    assert lin.given and ang.given and lin.accel_limit == ACCEL[0]
    assert lin.share == pytest.approx(truth[0], abs=0.05)
    assert ang.share == pytest.approx(truth[1], abs=0.05)


def test_an_eq2_base_is_not_limited_and_its_noise_is_estimated():
    data, truth = simulate(accel=None, seed=3)
    assert truth.max() == 0.0
    lin, ang = limited_intervals(*data, limits=LIMITS)
    assert lin.share == 0.0 and ang.share == 0.0 and lin.accel_limit is None
    su, sw = odometry_noise(data[0], data[1], data[2])
    assert su == pytest.approx(NOISE[0], rel=0.15) and sw == pytest.approx(NOISE[1], rel=0.15)
    res = identify(*data, limits=LIMITS)
    assert res.usable and rel_errors(res.theta_fit)[MAIN].max() < 0.05
    assert max(res.explained_ratio) < 1.3  # Eq. 2 explains it: the odometry noise is all


def test_a_delay_at_the_lower_end_of_the_grid_is_a_warning():
    data, _ = simulate(accel=None, seed=4, delay=0.0)
    res = identify(*data, delay=None, limits=LIMITS)
    assert res.delay_s == 0.0 and res.delay_at_edge == 'lower'
    assert res.usable
    assert any('lower end of the searched grid' in w and '--delay 0' in w
               for w in res.warnings), res.warnings


def test_a_delay_at_the_upper_end_of_the_grid_is_not_passed_silently():
    data, _ = simulate(accel=None, seed=5, delay=0.25, duration=60.0)
    res = identify(*data, delay=None, limits=LIMITS)
    assert res.delay_at_edge == 'upper' and not res.usable
    assert any('--max-delay' in r for r in res.reasons)
    wider = identify(*data, delay=None, limits=LIMITS, max_delay=0.4)
    assert wider.delay_at_edge == '' and wider.delay_s == pytest.approx(0.25, abs=0.015)
    assert wider.usable and rel_errors(wider.theta_fit)[MAIN].max() < 0.05


def test_an_estimated_delay_is_used_for_the_fit_but_not_given_to_the_controller(tmp_path):
    data, _ = simulate(accel=None, seed=5, delay=0.1, duration=60.0)
    res = identify(*data, delay=None, limits=LIMITS)
    assert res.delay_at_edge == '' and res.delay_s == pytest.approx(0.1, abs=0.015)
    assert res.usable and rel_errors(res.theta_fit)[MAIN].max() < 0.05
    said = [w for w in res.warnings if w.startswith(f'the estimated delay {res.delay_s:.3g} s')]
    assert len(said) == 1 and '--delay S' in said[0] and 'transport_delay' in said[0]
    estimated = write_params(tmp_path / 'estimated.yaml', res, 'synthetic')
    assert 'transport_delay' not in load_params('smnac_controller', estimated)
    assert said[0] in estimated.read_text()
    given = identify(*data, delay=0.1, limits=LIMITS)
    assert not any(w.startswith('the estimated delay') for w in given.warnings)
    told = load_params('smnac_controller', write_params(tmp_path / 'given.yaml', given, 'x'))
    assert told['transport_delay'] == pytest.approx(0.1)


def test_a_base_faster_than_the_odometry_period_is_a_result_not_an_error():
    data, _ = simulate(accel=None, first_order=(0.01, 0.01), seed=6)
    res = identify(*data, delay=0.0, limits=LIMITS)
    assert res.follows_within_period == (True, True) and not res.dynamic_compensation_needed
    assert res.usable
    assert 'follows its commands within one odometry period' in res.summary
    assert 'no dynamic compensation needed' in res.summary
    assert max(res.time_constant_upper) < res.odometry_period_s == pytest.approx(0.05)
    # the model to use: theta1, theta2 = damping x one odometry period, a stable robot
    th = res.theta.as_tuple()
    assert th[0] == pytest.approx(th[3] * 0.05) and th[1] == pytest.approx(th[5] * 0.05)
    assert res.theta_fit[0] < 0.05  # the fit itself: a time constant far below the period


@pytest.mark.parametrize('seed', [1, 2])
def test_a_fast_base_behind_the_firmware_ramp_needs_no_compensation(seed):
    # the issue's base: wheels that follow within the odometry period, the firmware's ramps
    data, truth = simulate(first_order=(0.01, 0.01), seed=seed)
    res = identify(*data, delay=None, limits=LIMITS)
    assert res.limited_share == pytest.approx(tuple(truth), abs=0.05)
    assert res.accel_limits[0] == pytest.approx(ACCEL[0], rel=0.10)
    assert res.accel_limits[1] == pytest.approx(ACCEL[1], rel=0.10)
    assert res.follows_within_period == (True, True) and res.usable
    assert 'no dynamic compensation needed' in res.summary
    assert res.delay_at_edge != 'upper'


def test_a_slow_base_is_not_called_fast():
    data, _ = simulate(accel=None, seed=7)
    res = identify(*data, limits=LIMITS)
    assert res.follows_within_period == (False, False) and res.dynamic_compensation_needed


def test_the_parameter_file_carries_the_verdict(tmp_path, limited_run):
    data, _ = limited_run
    bad = identify(*data, delay=None, limits=LIMITS, detect_limits=False)
    path = write_params(tmp_path / 'bad.yaml', bad, 'synthetic')
    ctrl = load_params('smnac_controller', path)
    assert ctrl['identification_verdict'].startswith('unusable: ')
    figures = load_params('smnac_identify', path)
    assert figures['usable'] is False and 'upper end' in figures['reasons']
    assert 'NOT USABLE' in path.read_text()
    refusal = verdict_refusal(ctrl['identification_verdict'], False)
    assert refusal and 'accept_unusable_model:=true' in refusal
    assert verdict_refusal(ctrl['identification_verdict'], True) is None
    good = identify(*data, delay=None, limits=LIMITS)
    ctrl = load_params('smnac_controller', write_params(tmp_path / 'good.yaml', good))
    assert ctrl['identification_verdict'].startswith('usable: ')
    assert verdict_refusal(ctrl['identification_verdict'], False) is None
    assert verdict_refusal('', False) is None  # a hand-written nominal_theta
    figures = load_params('smnac_identify', tmp_path / 'good.yaml')
    assert figures['linear_acceleration_limit'] == pytest.approx(ACCEL[0], rel=0.1)
    # the base's limits and noise go to the nodes: the recipe's step 6 needs no -p for them
    assert ctrl['max_linear_acceleration'] == figures['linear_acceleration_limit']
    assert ctrl['max_angular_acceleration'] == figures['angular_acceleration_limit']
    assert ctrl['velocity_noise'] == pytest.approx(figures['odometry_noise'])
    # an estimated delay is the base's lag as much as the link's: not for the SMNAC's ramp
    assert 'transport_delay' not in ctrl
    given = identify(*data, delay=0.03, limits=LIMITS)
    told = load_params('smnac_controller', write_params(tmp_path / 'given.yaml', given))
    assert told['transport_delay'] == 0.03  # the link's, as the user gave it
    sim = load_params('pioneer_sim', tmp_path / 'good.yaml')
    assert sim['max_linear_accel'] == ctrl['max_linear_acceleration']
    assert sim['max_angular_accel'] == ctrl['max_angular_acceleration']
    fast = identify(*simulate(accel=None, first_order=(0.01, 0.01), seed=6)[0], limits=LIMITS)
    figures = load_params('smnac_identify', write_params(tmp_path / 'fast.yaml', fast))
    assert figures['usable'] is True and figures['dynamic_compensation_needed'] is False


def test_the_excitation_respects_given_acceleration_limits():
    assert excitation() == excitation(1.0)  # no limits: the path as designed
    assert excitation(max_linear_accel=10.0, max_angular_accel=50.0) == excitation()
    for lin, ang in ((0.3, math.radians(100.0)), (1.0, math.radians(300.0)), (0.2, None)):
        traj = excitation(max_linear_accel=lin, max_angular_accel=ang)
        k = traj.time_scale
        assert k == pytest.approx(excitation_time_scale(lin, ang)) and k <= 1.0
        rows = ideal_tracking(traj, EXCITATION_DURATION / k)
        assert np.abs(rows[:, 3]).max() <= lin * (1 + 1e-3)
        if ang is not None:
            assert np.abs(rows[:, 4]).max() <= ang * (1 + 1e-3)
        # and no slower than needed: one of the limits is reached, or the design's pace
        reached = max(np.abs(rows[:, 3]).max() / lin,
                      np.abs(rows[:, 4]).max() / ang if ang else 0.0)
        assert reached > 0.97 or (k == 1.0 and lin == 1.0)
    assert excitation(2.0, max_linear_accel=0.3).time_scale == pytest.approx(
        excitation_time_scale(0.3, None))
    assert excitation(0.1, max_linear_accel=0.3).time_scale == 0.1  # slower stays slower


def test_ideal_tracking_matches_its_own_derivatives():
    rows = ideal_tracking(excitation(), 30.0, step=0.005)
    t, u, w, du, dw = rows.T
    assert np.gradient(u, t)[10:-10] == pytest.approx(du[10:-10], abs=2e-3)
    assert np.gradient(w, t)[10:-10] == pytest.approx(dw[10:-10], abs=2e-2)
