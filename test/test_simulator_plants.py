"""core/simulator.py with pioneer_sim's plant, firmware-ramp and payload parameters, no ROS."""

from __future__ import annotations

import math
from typing import Any

import pytest
from smnac_ros.core.drive import Drive
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.model import PIONEER_2DX, PIONEER_3DX, PioneerModel
from smnac_ros.core.simulator import accel_limits_from, Simulator
from smnac_ros.core.stamps import NS
from smnac_ros.core.wheelbase import WheelBase

from test_simulator import params

pytestmark = pytest.mark.no_ros

PERIOD = NS // 10


def _lockstep(**over: Any) -> Simulator:
    return Simulator.from_parameters(params(publish_clock=True, lockstep=True, **over))


def test_the_defaults_are_the_model_without_a_ramp():
    sim = _lockstep(plant='model', max_linear_accel=0.0, max_angular_accel=0.0, payload=0.0,
                    payload_change_time=-1.0)
    assert type(sim.model) is PioneerModel and sim.drive.accel_limits is None
    assert accel_limits_from(params()) is None        # absent: as before the parameters
    # 0 leaves that channel unlimited
    assert accel_limits_from(params(max_linear_accel=0.0, max_angular_accel=1.0)) == (
        math.inf, 1.0)


def test_a_lockstep_wheelbase_behind_the_ramp_steps_as_by_hand():
    over = {'plant': 'wheelbase', 'max_linear_accel': 0.3, 'max_angular_accel': 0.0,
            'payload': 10.0, 'payload_change_time': 0.25}
    sim = _lockstep(**over)
    assert type(sim.model) is WheelBase and sim.drive.accel_limits == (0.3, math.inf)
    assert sim.theta_change() is None and not sim.theta_announced
    wb = WheelBase(payload_change_time=0.25, loaded_payload=10.0)
    drive = Drive(0.0, 0.5, accel_limits=(0.3, math.inf))
    for k in range(8):
        cmd = (0.5, 0.4 * (-1) ** k)
        sim.await_step()
        sim.step(cmd)
        drive.command(k * PERIOD, *cmd)
        drive.advance(wb, k * PERIOD, (k + 1) * PERIOD)
        assert sim.model.state == wb.state
    assert sim.drive.setpoint[0] == pytest.approx(0.24, abs=1e-12)
    assert sim.model.payload_in_force == 10.0


def test_a_payload_from_the_start():
    sim = Simulator.from_parameters(params(plant='wheelbase', payload=4.0))
    assert sim.model.payload_in_force == 4.0 and sim.model.payload_change_time is None


@pytest.mark.parametrize('over,message', [
    ({'plant': 'mujoco_base'}, 'parameter plant must be one of model, wheelbase, mujoco'),
    ({'plant': 'wheelbase', 'load_change_time': 3.0}, 'plant wheelbase has no theta'),
    ({'plant': 'wheelbase', 'theta': list(PIONEER_3DX.as_tuple())},
     'plant wheelbase has no theta'),
    ({'payload': 5.0}, 'payload (kg) needs plant wheelbase'),
    ({'max_linear_accel': -1.0}, 'max_linear_accel must be a number >= 0'),
    ({'max_angular_accel': math.nan}, 'max_angular_accel must be a number >= 0'),
])
def test_plant_parameters_that_do_not_fit_are_refused(over, message):
    with pytest.raises(ConfigError, match='^' + message.replace('(', r'\(').replace(')', r'\)')):
        Simulator.from_parameters(params(**over))


def test_the_model_keeps_its_theta_behind_the_ramp():
    sim = _lockstep(max_linear_accel=0.3, max_angular_accel=1.745)
    assert sim.theta_change() == PIONEER_2DX.as_tuple()
    sim.await_step()
    sim.step((0.5, 1.0))
    assert sim.drive.setpoint == pytest.approx((0.03, 0.1745), abs=1e-12)
