"""
run_metrics without ROS: a collected run is the offline loop's run, sample for sample.

A stand-in monitor holds the offline loop's ground truth, commands (stamped as the graph
stamps them, at the pose's step) and its reference points; run_metrics must give the loop's
own metrics (both go through core.evaluation.evaluate).
"""

from __future__ import annotations

import numpy as np
import pytest
from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.metrics import summarize
from smnac_ros.core.model import PIONEER_2DX
from smnac_ros.core.reference import Reference
from smnac_ros.core.stamps import NS
from smnac_ros.core.trajectory import figure8
from smnac_ros.graph import DemoError, run_metrics

pytestmark = pytest.mark.no_ros

DURATION, SWITCH, PERIOD, A, BLEND = 20.0, 10.0, 0.1, 0.2, 1.0
KEYS = ('rms_error_m', 'rms_error_before_switch_m', 'rms_error_after_switch_m',
        'steady_rms_error_m', 'max_error_m', 'iae_m_s', 'control_effort', 'chattering',
        'command_step_at_switch', 'duration_s')


class Monitor:
    """What run_metrics reads of a GraphMonitor."""

    def __init__(self, truth, cmd, references):
        """Hold ground truth and commands by stamp (ns), and the references received."""
        self.truth, self.cmd, self._references = truth, cmd, references

    def references(self):
        """Return the references received."""
        return list(self._references)


@pytest.fixture(scope='module')
def offline():
    """Return the offline loop's run: a loaded 2DX, Sw1 at 10 s."""
    return simulate(Scenario(robot_theta=PIONEER_2DX.loaded(2.0), trajectory=figure8(2.0),
                             duration=DURATION, switch_at=SWITCH, control_period=PERIOD,
                             blend_time=BLEND))


def monitor_of(res, extra_steps=0):
    """Return a stand-in monitor that received the run ``res`` (and ``extra_steps`` more)."""
    stamps = [int(round(t * NS)) for t in res.t]
    truth = {k: tuple(map(float, p)) for k, p in zip(stamps, res.pose)}
    cmd = {k: tuple(map(float, c)) for k, c in zip(stamps, res.cmd)}
    ref_t, ref_h = list(res.t), [tuple(p) for p in res.h_ref]
    for i in range(1, extra_steps + 1):  # the steps the sim takes before it is stopped
        k = stamps[-1] + i * int(round(PERIOD * NS))
        truth[k], cmd[k] = (9.0, 9.0, 0.0), (1.0, 1.0)
        ref_t.append(k / NS)   # the reference's horizon reaches beyond the run
        ref_h.append((0.0, 0.0))
    return Monitor(truth, cmd, [Reference(ref_t, ref_h)])


def test_a_collected_run_has_the_offline_loops_metrics(offline):
    got = run_metrics(monitor_of(offline, extra_steps=3), A, DURATION, SWITCH, BLEND)
    want = offline.metrics
    assert got['samples'] == len(offline.t) == int(round(DURATION / PERIOD)) + 1
    for key in KEYS:
        assert got[key] is not None and got[key] == pytest.approx(want[key], rel=1e-12,
                                                                  abs=1e-15), key
    assert got['finite'] is True


def test_without_a_command_at_every_sample_there_are_no_command_metrics(offline):
    mon = monitor_of(offline)
    del mon.cmd[min(mon.cmd)]
    got = run_metrics(mon, A, DURATION, SWITCH, BLEND)
    assert got['command_step_at_switch'] is None and got['control_effort'] is None
    assert got['rms_error_m'] == pytest.approx(offline.metrics['rms_error_m'], rel=1e-12)


def test_samples_outside_the_references_are_left_out(offline):
    mon = monitor_of(offline)
    late = offline.t >= 5.0
    mon._references = [Reference(offline.t[late], offline.h_ref[late])]
    got = run_metrics(mon, A, DURATION, SWITCH, BLEND)
    assert got['samples'] == int(np.count_nonzero(late))
    want = summarize(offline.t[late], offline.error[late], offline.cmd[late], SWITCH)
    assert got['rms_error_m'] == pytest.approx(want['rms_error_m'], rel=1e-12)
    assert got['duration_s'] == pytest.approx(DURATION - 5.0)


def test_fewer_than_two_samples_is_a_demo_error(offline):
    mon = monitor_of(offline)
    first = min(mon.truth)
    mon.truth = {first: mon.truth[first]}
    with pytest.raises(DemoError, match='fewer than two ground-truth samples'):
        run_metrics(mon, A, DURATION, SWITCH, BLEND)
