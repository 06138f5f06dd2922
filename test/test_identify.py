"""core.identify: Eq. 2 by the state-variable filter on synthetic runs of known theta."""

import math

import numpy as np
import pytest

from smnac_ros.core.errors import IdentificationError
from smnac_ros.core.identify import identify
from smnac_ros.core.model import Disturbance, PIONEER_2DX, PIONEER_3DX, PioneerModel, Theta

pytestmark = pytest.mark.no_ros

MAIN = (0, 1, 3, 5)  # theta1, theta2, theta4, theta6


def command(t):
    """Return a rich command: two incommensurate sinusoids per channel."""
    return (0.3 + 0.2 * math.sin(0.7 * t) + 0.1 * math.sin(2.3 * t),
            1.2 * math.sin(0.5 * t) + 0.3 * math.sin(1.9 * t))


def record(theta, period=0.1, duration=60.0, delay=0.0, noise=(0.0, 0.0), cmd=command,
           gap=None, max_linear_speed=0.75):
    """Drive the model with ``cmd`` held each period (applied ``delay`` late); sample odometry."""
    m = PioneerModel(theta=theta, disturbance=Disturbance(velocity_noise_std=noise), seed=3,
                     max_linear_speed=max_linear_speed)
    out = {k: [] for k in ('t', 'u', 'w', 'ct', 'c1', 'c2')}
    prev = (0.0, 0.0)
    for k in range(int(round(duration / period))):
        tk = k * period
        s = m.measure()
        out['t'].append(tk)
        out['u'].append(s.u)
        out['w'].append(s.omega)
        c = cmd(tk)
        if gap is not None and gap[0] <= tk < gap[1]:
            # nothing was sent: the driver holds the last command, its timeout (0.5 s) stops it
            c = prev if tk < gap[0] + 0.5 - 1e-9 else (0.0, 0.0)
        else:
            out['ct'].append(tk)
            out['c1'].append(c[0])
            out['c2'].append(c[1])
        if delay > 0.0:
            m.step(*prev, delay)
        m.step(*c, period - delay)
        prev = c
    return [np.array(out[k]) for k in ('t', 'u', 'w', 'ct', 'c1', 'c2')]


def rel_errors(res, theta):
    return np.abs(np.array(res.theta.as_tuple()) / np.array(theta.as_tuple()) - 1.0)


@pytest.mark.parametrize('theta', [PIONEER_2DX, PIONEER_3DX, PIONEER_2DX.loaded(2.0)],
                         ids=['2dx', '3dx', '2dx_loaded'])
@pytest.mark.parametrize('period', [0.02, 0.1])
def test_exact_data_give_theta(theta, period):
    res = identify(*record(theta, period))
    err = rel_errors(res, theta)
    # 50 Hz: the filters integrate the held command exactly, the velocities linearly between
    # samples (0.05 %); 10 Hz: the linear interpolation costs up to 1 % on theta1, theta2
    assert err[list(MAIN)].max() < (0.002 if period == 0.02 else 0.012), err
    assert res.warnings == ()
    assert res.samples == pytest.approx(60.0 / period, abs=2)
    assert res.delay_s == 0.0
    assert max(res.condition) < 20.0
    assert res.segments == 1


def test_a_transport_delay_is_estimated():
    data = record(PIONEER_2DX, 0.1, 120.0, delay=0.03)
    naive = identify(*data, delay=0.0)
    assert rel_errors(naive, PIONEER_2DX)[0] > 0.05  # ignored, 30 ms bias theta1 by ~9 %
    res = identify(*data, delay=None)
    assert res.delay_s == pytest.approx(0.03, abs=0.005)
    assert rel_errors(res, PIONEER_2DX)[list(MAIN)].max() < 0.015
    given = identify(*data, delay=0.03)
    assert rel_errors(given, PIONEER_2DX)[list(MAIN)].max() < 0.015


def test_noisy_odometry_stays_within_a_few_percent():
    res = identify(*record(PIONEER_3DX, 0.1, 120.0, delay=0.03, noise=(0.005, 0.01)),
                   delay=None)
    err = rel_errors(res, PIONEER_3DX)
    assert err[list(MAIN)].max() < 0.08, err
    # the standard errors are honest: each main parameter within 4 of them (or 5 %: the
    # errors-in-variables bias of the noisy derivative is not in the standard error)
    for i in MAIN:
        assert abs(res.theta.as_tuple()[i] - PIONEER_3DX.as_tuple()[i]) < max(
            4.0 * res.std_error[i], 0.05 * PIONEER_3DX.as_tuple()[i])


def test_saturated_commands_are_skipped():
    def fast(t):
        u, w = command(t)
        return u + 0.25, w  # above 0.75 m/s now and then: the firmware clips

    data = record(PIONEER_2DX, 0.02, 60.0, cmd=fast)
    assert (data[4] >= 0.75).any()
    clipped = identify(*data)  # as if the robot had received what was sent
    res = identify(*data, limits=(0.75, 1.75))
    assert rel_errors(res, PIONEER_2DX)[list(MAIN)].max() < 0.002
    assert rel_errors(clipped, PIONEER_2DX)[list(MAIN)].max() > 0.01
    assert res.samples < clipped.samples and res.segments > 1


def test_a_stale_stretch_splits_the_run():
    data = record(PIONEER_3DX, 0.02, 60.0, gap=(20.0, 25.0))
    res = identify(*data)
    assert res.segments == 2
    assert res.duration_s == pytest.approx(55.0, abs=0.6)
    assert rel_errors(res, PIONEER_3DX)[list(MAIN)].max() < 0.002


def test_standing_still_is_an_error():
    with pytest.raises(IdentificationError, match='not excite the linear channel.*angular'):
        identify(*record(PIONEER_2DX, 0.1, 30.0, cmd=lambda t: (0.0, 0.0)))


def test_a_straight_line_is_an_error_naming_the_angular_channel():
    with pytest.raises(IdentificationError, match=r'not excite the angular channel \(omega'):
        identify(*record(PIONEER_2DX, 0.1, 30.0, cmd=lambda t: (command(t)[0], 0.0)))


def test_a_slow_arc_warns_what_is_poorly_excited():
    # slow commands: the angular acceleration is small against the odometry noise
    res = identify(*record(PIONEER_2DX, 0.1, 30.0, noise=(0.005, 0.01),
                           cmd=lambda t: (0.3 + 0.05 * math.sin(0.05 * t),
                                          0.5 * math.sin(0.05 * t))))
    assert any(w.startswith('theta2 is poorly determined') and 'domega/dt' in w
               for w in res.warnings), res.warnings


def test_too_little_data_and_bad_options():
    t, u, w, ct, c1, c2 = record(PIONEER_2DX, 0.1, 1.5)
    with pytest.raises(IdentificationError, match='too little data|no usable stretch'):
        identify(t, u, w, ct, c1, c2)
    with pytest.raises(IdentificationError, match='too few odometry samples'):
        identify(t[:2], u[:2], w[:2], ct, c1, c2)
    with pytest.raises(IdentificationError, match='no velocity command'):
        identify(t, u, w, [], [], [])
    with pytest.raises(IdentificationError, match='delay must be'):
        identify(t, u, w, ct, c1, c2, delay=-0.1)


def test_a_non_physical_fit_is_an_error():
    t, u, w, ct, c1, c2 = record(Theta(0.3, 0.28, 0.0, 1.0, 0.0, 1.0), 0.1, 30.0)
    with pytest.raises(IdentificationError, match='not a stable robot'):
        identify(t, u, w, ct, -c1, -c2)  # the command's sign flipped (a wrong topic)


def test_result_as_dict():
    res = identify(*record(PIONEER_2DX, 0.1, 30.0))
    d = res.as_dict()
    assert len(d['theta']) == 6 and len(d['std_error']) == 6
    assert len(d['residual_rms']) == 2 and len(d['condition']) == 2
    assert d['samples'] == res.samples and d['warnings'] == []
