"""core.evaluation.evaluate: the one evaluation of a run, against values computed by hand."""

import math

import numpy as np
import pytest

from smnac_ros.core.evaluation import evaluate
from smnac_ros.core.reference import Reference

pytestmark = pytest.mark.no_ros

A = 0.5
#: a robot at rest at the origin heading +x: point h is at (0.5, 0)
T = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
POSE = np.zeros((5, 3))


def test_error_of_point_h_against_values_at_the_samples():
    # h_ref 0.3, 0.4, 0, 0, 0.1 m from h: the errors are those distances exactly
    h_ref = np.array([[0.5, 0.3], [0.9, 0.0], [0.5, 0.0], [0.5, 0.0], [0.5, -0.1]])
    ev = evaluate(T, POSE, h_ref, A, switch_time=2.0)
    assert ev.h.tolist() == [[0.5, 0.0]] * 5
    assert ev.error == pytest.approx([0.3, 0.4, 0.0, 0.0, 0.1], abs=1e-15)
    m = ev.metrics
    # trapezoids of e: (0.3+0.4)/2 + 0.4/2 + 0 + 0.1/2 = 0.6 m s
    assert m['iae_m_s'] == pytest.approx(0.6, abs=1e-15)
    # e^2 trapezoids: (0.09+0.16)/2 + 0.16/2 + 0 + 0.01/2 = 0.21 over 4 s
    assert m['rms_error_m'] == pytest.approx(math.sqrt(0.21 / 4.0), abs=1e-15)
    # before Sw1 (t < 2): t = 0, 1: (0.09+0.16)/2 over 1 s
    assert m['rms_error_before_switch_m'] == pytest.approx(math.sqrt(0.125), abs=1e-15)
    # from Sw1 on (t >= 2): t = 2, 3, 4: 0.01/2 over 2 s; the final half is the same span
    assert m['rms_error_after_switch_m'] == pytest.approx(math.sqrt(0.0025), abs=1e-15)
    assert m['steady_rms_error_m'] == pytest.approx(0.05, abs=1e-15)
    assert m['max_error_m'] == pytest.approx(0.4, abs=1e-15)
    assert m['samples'] == 5 and m['duration_s'] == 4.0 and m['switch_time_s'] == 2.0
    assert m['finite'] is True
    assert m['control_effort'] is None and m['chattering'] is None
    assert 'command_step_at_switch' not in m and 'windowed_rms_after_switch_m' not in m


def test_point_h_follows_the_heading():
    pose = np.array([[1.0, 2.0, math.pi / 2], [1.0, 2.0, math.pi]])
    ev = evaluate([0.0, 1.0], pose, [[1.0, 2.5], [0.5, 2.0]], A)
    assert ev.h == pytest.approx(np.array([[1.0, 2.5], [0.5, 2.0]]), abs=1e-15)
    assert ev.error == pytest.approx([0.0, 0.0], abs=1e-15)


def test_a_reference_is_interpolated_by_hermite_and_bounds_the_samples():
    # points at 1 s and 3 s, at rest at (0.5, 0) then moving: (0.5, 0) -> (0.5, 2) with zero
    # end velocities; Hermite at s = 1/2: h00 = h01 = 1/2, h10 = 1/8, h11 = -1/8
    ref = Reference([1.0, 3.0], [[0.5, 0.0], [0.5, 2.0]], [[0.0, 0.0], [0.0, 0.0]])
    ev = evaluate(T, POSE, ref, A)
    assert ev.keep.tolist() == [False, True, True, True, False]   # only inside the points
    assert ev.t.tolist() == [1.0, 2.0, 3.0]
    assert ev.h_ref == pytest.approx(np.array([[0.5, 0.0], [0.5, 1.0], [0.5, 2.0]]),
                                     abs=1e-15)
    assert ev.error == pytest.approx([0.0, 1.0, 2.0], abs=1e-15)
    # linear interpolation would give the same at s = 1/2; at s = 1/4 Hermite gives
    # 2 (3 s^2 - 2 s^3) = 2 (3/16 - 1/32) = 0.3125 m, linear 0.5 m
    quarter = evaluate([1.5, 2.0], np.zeros((2, 3)), ref, A)
    assert quarter.error[0] == pytest.approx(0.3125, abs=1e-15)


def test_start_and_until_keep_a_span_with_a_microsecond_of_slack():
    h_ref = np.tile([0.5, 0.0], (5, 1))
    ev = evaluate(T, POSE, h_ref, A, start=1.0 + 5e-7, until=3.0 - 5e-7)
    assert ev.t.tolist() == [1.0, 2.0, 3.0]
    ev = evaluate(T, POSE, h_ref, A, start=1.0 + 2e-6, until=3.0 - 2e-6)
    assert ev.t.tolist() == [2.0]
    # one sample is not an error: what needs two is None
    assert ev.metrics['rms_error_m'] is None and ev.metrics['samples'] == 1


def test_the_command_in_force_is_the_last_one_sent_and_zero_before_the_first():
    h_ref = np.tile([0.5, 0.0], (5, 1))
    cmd = np.array([[1.0, 0.0], [0.0, 2.0]])
    # sent at 0.5 s and at 3 s minus half a microsecond (stamp rounding): in force at 3 s
    ev = evaluate(T, POSE, h_ref, A, cmd=cmd, cmd_t=[0.5, 3.0 - 5e-7], switch_time=2.0,
                  step_window=1.5)
    assert ev.cmd.tolist() == [[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 2.0], [0.0, 2.0]]
    m = ev.metrics
    # |u|^2: 0, 1, 1, 4, 4; trapezoids 0.5 + 1 + 2.5 + 4 = 8 over 4 s
    assert m['control_effort'] == pytest.approx(2.0, abs=1e-15)
    # total variation |du1| + |du2|: 1 + 0 + (1 + 2) + 0 = 4 over 4 s
    assert m['chattering'] == pytest.approx(1.0, abs=1e-15)
    # steps from 2 s to 3.5 s: |(-1, 2)| = sqrt(5) at 3 s
    assert m['command_step_at_switch'] == pytest.approx(math.sqrt(5.0), abs=1e-15)
    # one command per sample without times
    same = evaluate(T, POSE, h_ref, A, cmd=ev.cmd, switch_time=2.0, step_window=1.5)
    assert same.metrics == m


def test_learning_windows_and_no_switch():
    t = np.arange(0.0, 6.5, 0.5)
    pose = np.zeros((len(t), 3))
    h_ref = np.stack([0.5 + np.where(t < 4.0, 0.2, 0.1), np.zeros(len(t))], axis=1)
    ev = evaluate(t, pose, h_ref, A, switch_time=1.0, learning_window=2.0)
    w = ev.metrics['windowed_rms_after_switch_m']
    # windows [1, 3], [3, 5], [5, 6]: 0.2 constant, then 0.2 -> 0.1 between 3.5 and 4, 0.1
    assert [x[:2] for x in w] == [[1.0, 3.0], [3.0, 5.0], [5.0, 6.0]]
    assert w[0][2] == pytest.approx(0.2, abs=1e-15)
    # [3, 5]: e^2 = 0.04 on 3, 3.5; 0.01 on 4, 4.5, 5: trapezoids 0.02 + 0.0125 + 0.01
    assert w[1][2] == pytest.approx(math.sqrt(0.0425 / 2.0), abs=1e-15)
    assert w[2][2] == pytest.approx(0.1, abs=1e-15)
    assert ev.metrics['learning_window_s'] == 2.0
    none = evaluate(t, pose, h_ref, A, learning_window=2.0, step_window=1.0)
    assert none.metrics['windowed_rms_after_switch_m'] is None
    assert none.metrics['command_step_at_switch'] is None
    assert none.metrics['rms_error_before_switch_m'] is None
    assert none.metrics['rms_error_after_switch_m'] == none.metrics['rms_error_m']


def test_a_non_finite_pose_makes_the_run_not_finite():
    pose = POSE.copy()
    pose[2, 0] = math.nan
    ev = evaluate(T, pose, np.tile([0.5, 0.0], (5, 1)), A)
    assert ev.metrics['finite'] is False


@pytest.mark.parametrize('kwargs, message', [
    ({'pose': np.zeros((4, 3))}, 'poses must be of shape'),
    ({'reference': np.zeros((4, 2))}, 'reference values must be of shape'),
    ({'cmd': np.zeros((4, 2))}, 'commands without times'),
    ({'cmd': np.zeros((2, 2)), 'cmd_t': [0.0]}, '1 command times for 2 commands'),
    ({'cmd': np.zeros((2, 3)), 'cmd_t': [0.0, 1.0]}, 'commands must be of shape'),
])
def test_inconsistent_shapes_are_named(kwargs, message):
    args = {'t': T, 'pose': POSE, 'reference': np.zeros((5, 2)), 'a': A, **kwargs}
    with pytest.raises(ValueError, match=message):
        evaluate(**args)
