"""
core/simulator.py hosting the MuJoCo base (pioneer_sim's ``plant: mujoco``), no ROS traffic.

The simulator must step the MuJoCo base exactly as a :class:`MujocoBase` driven by hand
through a :class:`Drive` (MuJoCo is deterministic in one process: equal means bitwise equal),
build it from pioneer_sim's parameters with the constructor's own names (``mujoco.<field>`` of
MujocoBaseParams, ``payload``, ``payload_change_time``), and refuse what the base cannot take,
before anything changes. Without mujoco the tests skip (under `make test` they fail), except
the one that checks the error a user without mujoco gets.
"""

from __future__ import annotations

import math
import sys
from typing import Any

from conftest import ros_imports, skip_or_fail
import pytest
from smnac_ros.core.drive import Drive
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.model import PIONEER_3DX, PioneerModel
from smnac_ros.core.plants import plant_payload, plant_setpoint
from smnac_ros.core.simulator import MUJOCO_OPTIONS, Simulator, StepCost
from smnac_ros.core.stamps import NS
from smnac_ros.core.wheelbase import WheelBase
from smnac_ros.plants import mujoco_available, mujoco_base, MujocoBase, MujocoBaseParams

from test_simulator import params

pytestmark = pytest.mark.no_ros

PERIOD = NS // 10


@pytest.fixture
def needs_mujoco():
    """Skip (fail under `make test`) without mujoco."""
    if not mujoco_available():
        skip_or_fail('mujoco is not installed (pip install mujoco, or `make venv`)')


def _mujoco(**over: Any) -> dict[str, Any]:
    """Return pioneer_sim's defaults for plant mujoco, ``over`` replacing some."""
    return params(**{'plant': 'mujoco', 'max_linear_accel': 0.0, 'max_angular_accel': 0.0,
                     'payload': 0.0, 'payload_change_time': -1.0, **over})


def test_the_options_are_the_constructors_fields_and_reach_the_base(needs_mujoco):
    assert set(MUJOCO_OPTIONS) <= set(MujocoBaseParams.__dataclass_fields__)
    over = {'mujoco.kp': 2.0, 'mujoco.ki': 0.0, 'mujoco.torque_limit': 0.3,
            'mujoco.trans_accel': 1.0, 'mujoco.rot_accel': 5.0}
    sim = Simulator.from_parameters(_mujoco(initial_pose=[1.0, -2.0, 0.5], **over))
    base = sim.model
    assert type(base) is MujocoBase and sim.drive.accel_limits is None
    assert base.params == MujocoBaseParams(kp=2.0, ki=0.0, torque_limit=0.3, trans_accel=1.0,
                                           rot_accel=5.0)
    # at the initial pose, after the base settled on its contacts (0.1 mm, measured)
    s = base.state
    assert (s.x, s.y, s.psi) == pytest.approx((1.0, -2.0, 0.5), abs=5e-4)
    # absent: the constructor's defaults
    assert Simulator.from_parameters(_mujoco()).model.params == MujocoBaseParams()
    # no theta: never announced
    assert sim.theta_change() is None and not sim.theta_announced


def test_a_lockstep_mujoco_base_steps_as_by_hand(needs_mujoco):
    over = {'payload': 10.0, 'payload_change_time': 0.25, 'transport_delay': 0.03,
            'mujoco.kp': 1.5}
    sim = Simulator.from_parameters(_mujoco(publish_clock=True, lockstep=True, **over))
    base = MujocoBase(MujocoBaseParams(kp=1.5), payload_schedule=[(0.25, 10.0)])
    drive = Drive(0.03, 0.5)
    assert sim.model.payload_schedule == base.payload_schedule
    for k in range(8):
        cmd = (0.5, 0.8 * (-1) ** k)
        sim.await_step()
        sim.step(cmd)
        drive.command(k * PERIOD, *cmd)
        drive.advance(base, k * PERIOD, (k + 1) * PERIOD)
        assert sim.model.state == base.state
        assert sim.model.measure() == base.measure()
    assert plant_payload(sim.model) == 10.0
    # the firmware's ramp inside the base: 0.3 m/s^2 for 0.8 s less the 30 ms delay
    assert plant_setpoint(sim.model)[0] == pytest.approx(0.3 * 0.77, abs=1e-9)


def test_real_time_ticks_advance_the_base_by_the_wall_time(needs_mujoco):
    sim = Simulator.from_parameters(_mujoco(payload=4.0), wall_ns=0)
    sim.offer(0.3, 0.0, None, 0)
    for k in range(1, 11):
        sim.tick(k * 20_000_000)    # 50 Hz
    assert sim.t_ns == 200_000_000 and sim.model.state.t == pytest.approx(0.2)
    # 0.2 s of the 0.3 m/s^2 ramp
    assert plant_setpoint(sim.model)[0] == pytest.approx(0.06, abs=1e-9)
    assert plant_payload(sim.model) == 4.0


@pytest.mark.parametrize('over,message', [
    ({'load_change_time': 3.0}, 'plant mujoco has no theta: load_change_time'),
    ({'theta': list(PIONEER_3DX.as_tuple())}, 'plant mujoco has no theta (it is not Eq. 2)'),
    ({'max_linear_accel': 0.3}, 'plant mujoco ramps the command in its own firmware'),
    ({'max_angular_accel': 1.745}, 'plant mujoco ramps the command in its own firmware'),
    ({'mujoco.kp': 0.0}, 'mujoco base kp must be > 0'),
    ({'mujoco.torque_limit': math.inf}, 'mujoco base torque_limit must be a finite number'),
    ({'delta_r': [0.01, 0.0]}, 'the mujoco plant has no slip term delta_r'),
    ({'payload': -1.0}, 'payload must be a mass >= 0 kg'),
    ({'payload_change_time': math.nan}, 'payload_change_time must be a finite number'),
])
def test_what_the_base_cannot_take_is_refused(needs_mujoco, over, message):
    with pytest.raises(ConfigError, match='^' + message.replace('(', r'\(').replace(')', r'\)')):
        Simulator.from_parameters(_mujoco(**over))


def test_a_runtime_slip_is_refused_before_anything_changes(needs_mujoco):
    sim = Simulator.from_parameters(_mujoco())
    before = sim.model.disturbance
    bad = _mujoco(delta_r=[0.0, 0.02])
    with pytest.raises(ConfigError, match='^the mujoco plant has no slip term delta_r'):
        sim.check_update(bad)
    with pytest.raises(ConfigError):
        sim.update(bad)
    assert sim.model.disturbance == before
    sim.update(_mujoco(delta_x=[0.1, 0.0], velocity_noise_std=[0.01, 0.02]))
    assert sim.model.disturbance.delta_x == (0.1, 0.0)
    # the wheelbase takes a slip
    wb = Simulator.from_parameters(params(plant='wheelbase'))
    wb.update(params(plant='wheelbase', delta_r=[0.0, 0.02]))
    assert wb.model.disturbance.delta_r == (0.0, 0.02)


def test_without_mujoco_the_plant_is_one_line_saying_how_to_get_it(monkeypatch):
    monkeypatch.setitem(sys.modules, 'mujoco', None)     # import mujoco raises ImportError
    monkeypatch.setattr(mujoco_base, '_mujoco', None)
    with pytest.raises(ConfigError) as err:
        Simulator.from_parameters(_mujoco())
    text = str(err.value)
    assert text.startswith('the mujoco plant needs `pip install mujoco`') and '\n' not in text
    # the other plants do not need it
    assert type(Simulator.from_parameters(params()).model) is PioneerModel
    assert type(Simulator.from_parameters(params(plant='wheelbase')).model) is WheelBase


def test_plant_payload_and_setpoint_of_each_plant(needs_mujoco):
    assert plant_payload(PioneerModel()) is None and plant_setpoint(PioneerModel()) is None
    assert plant_payload(WheelBase(payload=3.0)) == 3.0
    assert plant_setpoint(WheelBase()) is None
    base = MujocoBase(payload=2.0)
    assert plant_payload(base) == 2.0 and plant_setpoint(base) == (0.0, 0.0)


def test_step_cost_figures():
    cost = StepCost()
    assert cost.figures() == {}
    cost.add(1_000_000, 20_000_000)
    cost.add(3_000_000, 20_000_000)
    assert cost.figures() == pytest.approx({'step_wall_ms_mean': 2.0, 'step_wall_ms_max': 3.0,
                                            'load': 0.1})
    paused = StepCost()
    paused.add(500, 0)
    assert 'load' not in paused.figures()


def test_pioneer_sims_mujoco_rows_default_to_the_constructors_values():
    with ros_imports():
        from smnac_ros.nodes.pioneer_sim import parameter_table
    rows = {p.name: p for p in parameter_table('ideal')}
    defaults = MujocoBaseParams()
    for name in MUJOCO_OPTIONS:
        row = rows[f'mujoco.{name}']
        assert row.read_only and row.default == getattr(defaults, name)
        lo, hi = row.limits
        assert lo <= row.default <= hi
    assert 'mujoco' in rows['plant'].constraints
