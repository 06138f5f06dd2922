"""
The report's learning figure and the numbers behind it (report.data), against hand values.

The windows of the distance error after Sw1, the theta in force at each time, the true g and
f(x) of Eq. 9; and learning.png for bags with the SMNAC state, with and without the simulated
robot's ``pioneer_sim/true_theta``.
"""

import json
import math

from conftest import ros_imports
import numpy as np
import pytest
with ros_imports():  # the bags of the report: messages and their serialization
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.metrics import rms
from smnac_ros.core.model import PIONEER_2DX, velocity_derivative
from smnac_ros.report import make_report
from smnac_ros.report.data import (
    learning,
    load_run,
    theta_at,
    theta_changes,
    true_f,
    true_g,
    windowed_rms,
)
from smnac_ros.report.simbag import write_sim_bag

pytestmark = pytest.mark.no_ros

NS = 1_000_000_000
SWITCH, LOAD_CHANGE, DURATION = 20.0, 30.0, 60.0
#: the recorder gets the changed theta one control step after the payload time (the sim
#: publishes it after the step that reaches it); the report takes the receive time
THETA_RECEIVED = LOAD_CHANGE + 0.1
LOADED = PIONEER_2DX.loaded(2.0)
#: a subset of smnac_controller/state, in another order than the node's: fields go by label
STATE_LABELS = ('t', 'sw1', 'u', 'omega', 'u_cmd', 'omega_cmd', 'f_hat1', 'f_hat2', 'g_hat1',
                'g_hat2')


def test_windowed_rms_by_hand():
    # err^2 = t is linear, so the trapezoidal RMS over [a, b] is exactly sqrt((a + b) / 2)
    t = np.arange(0.0, 28.0 + 1e-9, 0.5)
    err = np.sqrt(t)
    w = windowed_rms(t, err, 5.0, 10.0)
    assert [(a, b) for a, b, _ in w] == [(5.0, 15.0), (15.0, 25.0), (25.0, 28.0)]
    for (_, _, value), want in zip(w, (math.sqrt(10.0), math.sqrt(20.0), math.sqrt(26.5))):
        assert value == pytest.approx(want, rel=1e-12)
    # the windows split the integral of err^2 after the start: their time-weighted mean of
    # squares is the RMS after the start
    total = sum((b - a) * v * v for a, b, v in w) / (28.0 - 5.0)
    assert math.sqrt(total) == pytest.approx(rms(t[t >= 5.0], err[t >= 5.0]), rel=1e-12)
    # cut at ``end``; a window with fewer than two samples is left out
    assert [(a, b) for a, b, _ in windowed_rms(t, err, 5.0, 10.0, end=20.0)] == [
        (5.0, 15.0), (15.0, 20.0)]
    assert windowed_rms(np.array([0.0, 10.0]), np.array([1.0, 1.0]), 2.0, 1.0) == []
    assert windowed_rms(t, err, 30.0) == []
    with pytest.raises(ValueError, match='window'):
        windowed_rms(t, err, 5.0, 0.0)


def test_true_g_and_f_of_eq9_by_hand():
    theta = np.array([PIONEER_2DX.as_tuple(), LOADED.as_tuple()])
    # g = (1/0.3037, 1/0.2768); the payload halves it
    assert true_g(theta) == pytest.approx(
        np.array([[3.2927231, 3.6127168], [1.6463615, 1.8063584]]), abs=1e-6)
    # u = 0.2 m/s, omega = 0.5 rad/s:
    # f1 = (-0.0004018 * 0.25 - 0.9835 * 0.2) / 0.3037 = -0.19680045 / 0.3037
    # f2 = (-0.003818 * 0.2 * 0.5 - 1.0725 * 0.5) / 0.2768 = -0.5366318 / 0.2768
    f = true_f(theta, np.array([0.2, 0.2]), np.array([0.5, 0.5]))
    assert f == pytest.approx(np.array([[-0.6480094, -1.9386987],
                                        [-0.3240047, -0.9693494]]), abs=1e-6)
    # the model's own Eq. 2 with no command and no disturbance gives the same
    for row, th in zip(f, (PIONEER_2DX, LOADED)):
        assert tuple(row) == pytest.approx(velocity_derivative(th, 0.2, 0.5, 0.0, 0.0),
                                           abs=1e-15)


def test_the_theta_in_force_at_each_time():
    tt = np.array([0.0, 20.1, 50.0])  # the last message repeats the loaded theta
    th = np.array([PIONEER_2DX.as_tuple(), LOADED.as_tuple(), LOADED.as_tuple()])
    got = theta_at(tt, th, np.array([-1.0, 0.0, 20.0, 20.1, 30.0, 60.0]))
    assert [tuple(r) for r in got] == [PIONEER_2DX.as_tuple()] * 3 + [LOADED.as_tuple()] * 3
    assert theta_changes(tt, th) == [20.1]
    assert theta_changes(tt[:1], th[:1]) == [] and theta_changes(None, None) == []


def _state_messages(res, theta):
    """State samples as a frozen SMNAC that believes ``theta`` would give (f^ NaN before Sw1)."""
    f_nom = true_f(np.array([theta.as_tuple()]), res.x[:, 0], res.x[:, 1])
    g_nom = theta.g
    msgs = []
    for k, t in enumerate(res.t):
        on = bool(res.sw1[k])
        values = {'t': t, 'sw1': float(on), 'u': res.x[k, 0], 'omega': res.x[k, 1],
                  'u_cmd': res.cmd[k, 0], 'omega_cmd': res.cmd[k, 1],
                  'f_hat1': f_nom[k, 0] if on else math.nan,
                  'f_hat2': f_nom[k, 1] if on else math.nan,
                  'g_hat1': g_nom[0], 'g_hat2': g_nom[1]}
        msg = Float64MultiArray(data=[float(values[n]) for n in STATE_LABELS])
        msg.layout.dim = [MultiArrayDimension(label=','.join(STATE_LABELS),
                                              size=len(STATE_LABELS), stride=len(STATE_LABELS))]
        msgs.append(('/smnac_controller/state', 'std_msgs/msg/Float64MultiArray',
                     int(round(t * NS)), serialize_message(msg)))
    return msgs


def _theta_message(t, theta, lag=0.3):
    # as pioneer_sim sends it: (t, theta), received late (a loaded recorder): t counts
    msg = Float64MultiArray(data=[t, *theta.as_tuple()])
    msg.layout.dim = [MultiArrayDimension(label='t,theta1,theta2,theta3,theta4,theta5,theta6',
                                          size=7, stride=7)]
    return ('/pioneer_sim/true_theta', 'std_msgs/msg/Float64MultiArray',
            int(round((t + lag) * NS)), serialize_message(msg))


def test_six_numbers_alone_are_timed_by_their_receive_time():
    from types import SimpleNamespace

    from smnac_ros.report.data import _thetas
    # the report reads message objects (rosbags' or rclpy's: the same field names)
    t, theta = _thetas([(2_500_000_000, SimpleNamespace(data=list(LOADED.as_tuple()))),
                        (3_000_000_000, SimpleNamespace(data=[1.0, *LOADED.as_tuple()])),
                        (4_000_000_000, SimpleNamespace(data=[float('nan')] * 7))])
    assert t.tolist() == [1.0, 2.5]
    assert theta.tolist() == [list(LOADED.as_tuple())] * 2


@pytest.fixture(scope='module')
def payload_run():
    # the nominal 2DX picks up a payload after Sw1; the SMNAC is frozen at the nominal model
    return simulate(Scenario(robot_theta=PIONEER_2DX, switch_at=SWITCH, duration=DURATION,
                             load_change_time=LOAD_CHANGE, loaded_theta=LOADED, adapt=False))


def test_learning_figure_and_true_values_from_a_bag_with_state_and_true_theta(
        payload_run, tmp_path):
    res = payload_run
    extra = _state_messages(res, PIONEER_2DX) + [_theta_message(0.0, PIONEER_2DX),
                                                 _theta_message(THETA_RECEIVED, LOADED)]
    bag = write_sim_bag(res, tmp_path / 'bag', extra=extra)
    summary = make_report(bag, tmp_path / 'report')
    assert summary['figures'][-1] == 'learning.png'
    png = (tmp_path / 'report' / 'learning.png').read_bytes()
    assert png[:8] == b'\x89PNG\r\n\x1a\n' and len(png) > 20_000
    # windows of 10 s from Sw1 to the end, each the core's RMS over its samples
    windows = summary['windowed_rms_after_switch_m']
    assert [(a, b) for a, b, _ in windows] == [(20.0, 30.0), (30.0, 40.0), (40.0, 50.0),
                                               (50.0, 60.0)]
    for a, b, value in windows:
        inside = (res.t >= a - 1e-9) & (res.t <= b + 1e-9)
        assert value == pytest.approx(rms(res.t[inside], res.error[inside]), rel=1e-9)
    on_disk = json.loads((tmp_path / 'report' / 'summary.json').read_text())
    assert on_disk['windowed_rms_after_switch_m'] == windows  # JSON floats round-trip
    assert on_disk['true_theta_change_times_s'] == [THETA_RECEIVED]
    assert on_disk['learning_window_s'] == 10.0

    d = learning(load_run(bag), summary)
    assert d.changes == [THETA_RECEIVED]
    assert np.array_equal(d.t, res.t)
    before, after = d.t < THETA_RECEIVED - 1e-9, d.t >= THETA_RECEIVED - 1e-9
    on = d.t >= SWITCH
    # before the payload the estimates (the nominal model) are the truth; theta1 and theta2
    # doubled halve both g and f(x) at the same x (theta3..theta6 unchanged)
    assert d.g_true[before] == pytest.approx(d.g_hat[before], rel=1e-12)
    assert d.g_true[after] == pytest.approx(0.5 * d.g_hat[after], rel=1e-12)
    assert d.g_true[after] == pytest.approx(np.tile(LOADED.g, (after.sum(), 1)), rel=1e-12)
    assert d.f_true[before & on] == pytest.approx(d.f_hat[before & on], rel=1e-12, abs=1e-15)
    assert d.f_true[after] == pytest.approx(0.5 * d.f_hat[after], rel=1e-12, abs=1e-15)
    assert np.all(np.isnan(d.f_hat[~on]))   # NaN while Sw1 is off, the truth is not
    assert np.all(np.isfinite(d.f_true))
    # the modelled acceleration is exact before the payload, twice the true one after it
    cmd = res.cmd
    assert d.model_error[before & on] == pytest.approx(0.0, abs=1e-12)
    assert d.model_error[after] == pytest.approx(
        0.5 * (d.f_hat[after] + d.g_hat[after] * cmd[after]), rel=1e-9, abs=1e-15)


def test_without_true_theta_the_learning_figure_draws_the_estimates(payload_run, tmp_path):
    bag = write_sim_bag(payload_run, tmp_path / 'bag',
                        extra=_state_messages(payload_run, PIONEER_2DX))
    summary = make_report(bag, tmp_path / 'report')
    assert summary['figures'][-2:] == ['smnac_state.png', 'learning.png']
    assert (tmp_path / 'report' / 'learning.png').stat().st_size > 20_000
    assert 'true_theta_change_times_s' not in summary
    assert len(summary['windowed_rms_after_switch_m']) == 4
    d = learning(load_run(bag), summary)
    assert d.g_hat is not None and d.f_hat is not None
    assert d.g_true is None and d.f_true is None and d.model_error is None and d.changes == []


def test_no_learning_figure_without_smnac_state(payload_run, tmp_path):
    bag = write_sim_bag(payload_run, tmp_path / 'bag')
    summary = make_report(bag, tmp_path / 'report')
    assert 'learning.png' not in summary['figures']
    assert learning(load_run(bag), summary) is None
    # the windows are in the summary all the same
    assert len(summary['windowed_rms_after_switch_m']) == 4
