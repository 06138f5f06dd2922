"""Tracking metrics against hand-computed values."""

import numpy as np
import pytest

from smnac_ros.core.metrics import distance_error, iae, rms, summarize

pytestmark = pytest.mark.no_ros


def test_distance_error():
    err = distance_error(np.array([[3.0, 4.0], [1.0, 1.0]]), np.array([[0.0, 0.0], [1.0, 1.0]]))
    assert err == pytest.approx([5.0, 0.0])


def test_rms_and_iae_of_a_ramp():
    t = np.linspace(0.0, 2.0, 2001)
    err = t.copy()
    # integral of t^2 over [0, 2] / 2 = 4/3; IAE = 2
    assert rms(t, err) == pytest.approx(np.sqrt(4.0 / 3.0), rel=1e-6)
    assert iae(t, err) == pytest.approx(2.0, rel=1e-9)


def test_summary_split_at_switch():
    t = np.arange(0.0, 10.01, 0.1)
    err = np.where(t < 4.0, 0.2, 0.05)
    cmd = np.zeros((len(t), 2))
    cmd[:, 0] = 0.1
    m = summarize(t, err, cmd, switch_time=4.0)
    assert m['rms_error_before_switch_m'] == pytest.approx(0.2, abs=1e-12)
    assert m['rms_error_after_switch_m'] == pytest.approx(0.05, abs=1e-12)
    assert m['steady_rms_error_m'] == pytest.approx(0.05, abs=1e-12)
    assert m['max_error_m'] == 0.2
    assert m['control_effort'] == pytest.approx(0.01, abs=1e-12)
    assert m['chattering'] == pytest.approx(0.0, abs=1e-12)
    assert m['switch_time_s'] == 4.0


def test_chattering_of_a_square_wave():
    t = np.arange(0.0, 1.0001, 0.1)
    cmd = np.zeros((len(t), 2))
    cmd[::2, 1] = 0.5  # alternates 0.5, 0: ten jumps of 0.5 in 1 s
    m = summarize(t, np.zeros(len(t)), cmd)
    assert m['chattering'] == pytest.approx(5.0, abs=1e-9)
    assert m['rms_error_before_switch_m'] is None
