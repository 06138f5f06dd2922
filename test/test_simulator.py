"""
Unit tests of core/simulator.py (pioneer_sim's time, pause and stepping) without ROS.

Each stepping case is checked against a :class:`PioneerModel` driven by hand through a
:class:`Drive`: equal means bitwise equal (both are deterministic floats).
"""

from __future__ import annotations

import math
from typing import Any

import pytest
from smnac_ros.core.drive import Drive, Resolution
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.model import PIONEER_2DX, PioneerModel
from smnac_ros.core.simulator import (
    odometry_variances,
    Offer,
    Resume,
    Simulator,
    STARTUP_REPUBLISH,
    Tick,
    Wait,
)
from smnac_ros.core.stamps import NS

pytestmark = pytest.mark.no_ros

PERIOD = NS // 10


def params(**over: Any) -> dict[str, Any]:
    """Return pioneer_sim's default parameter values with ``over`` replacing some."""
    p = {'theta': list(PIONEER_2DX.as_tuple()), 'a': 0.2, 'initial_pose': [0.0, 0.0, 0.0],
         'internal_step': 0.005, 'max_linear_speed': 0.75, 'max_angular_speed': 1.75,
         'cmd_timeout': 0.5, 'transport_delay': 0.0, 'velocity_noise_std': [0.0, 0.0],
         'process_noise_std': [0.0, 0.0], 'delta_r': [0.0, 0.0], 'delta_x': [0.0, 0.0],
         'load_change_time': -1.0, 'loaded_theta': list(PIONEER_2DX.loaded(2.0).as_tuple()),
         'publish_clock': False, 'lockstep': False, 'control_period': 0.1,
         'lockstep_timeout': 1.0, 'start_paused': False, 'pause_at': -1.0, 'seed': 0}
    p.update(over)
    return p


def lockstep(**over: Any) -> Simulator:
    """Return a lockstep simulator (publish_clock on) with ``over`` parameters."""
    return Simulator.from_parameters(params(publish_clock=True, lockstep=True, **over))


def _same(a: PioneerModel, b: PioneerModel) -> None:
    assert (a.state.t, a.state.x, a.state.y, a.state.psi, a.state.u, a.state.omega) == (
        b.state.t, b.state.x, b.state.y, b.state.psi, b.state.u, b.state.omega)


@pytest.mark.parametrize('over,message', [
    ({'lockstep': True}, 'lockstep needs publish_clock: true'),
    ({'lockstep': True, 'publish_clock': True, 'transport_delay': 0.1},
     'transport_delay (0.1 s) must be below control_period (0.1 s) in lockstep'),
    ({'theta': [0.3, 0.2, 0.0, 1.0, 0.0]}, 'theta needs six numbers'),
    ({'initial_pose': [1.0, 2.0]}, 'initial_pose must be 3 finite numbers'),
    ({'delta_r': [math.nan, 0.0]}, 'delta_r must be 2 finite numbers'),
    ({'cmd_timeout': 0.0}, 'cmd_timeout must be a positive number'),
    ({'lockstep_timeout': math.inf}, 'lockstep_timeout must be a positive number'),
    ({'pause_at': math.nan}, 'pause_at must be a finite number'),
])
def test_invalid_parameters_are_refused_naming_them(over: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError, match='^' + message.replace('(', r'\(').replace(')', r'\)')):
        Simulator.from_parameters(params(**over))


def test_the_model_starts_at_the_initial_pose_with_the_payload_change_set() -> None:
    sim = Simulator.from_parameters(params(initial_pose=[1.0, -2.0, 0.5],
                                           load_change_time=3.0))
    s = sim.model.state
    assert (s.t, s.x, s.y, s.psi, s.u, s.omega) == (0.0, 1.0, -2.0, 0.5, 0.0, 0.0)
    assert sim.model.load_change_time == 3.0
    assert sim.model.loaded_theta == PIONEER_2DX.loaded(2.0)
    no_change = Simulator.from_parameters(params(loaded_theta=[1.0]))  # not read when < 0
    assert no_change.model.load_change_time is None and no_change.model.loaded_theta is None


def test_real_time_ticks_integrate_the_wall_time_with_the_commands_at_their_times() -> None:
    wall0 = 5 * NS
    sim = Simulator.from_parameters(params(transport_delay=0.03), wall_ns=wall0)
    model, drive = PioneerModel(), Drive(0.03, 0.5)
    assert sim.offer(0.3, 0.2, None, wall0 + 40_000_000) is Offer.SENT
    drive.command(40_000_000, 0.3, 0.2)  # sim time = wall time since the start
    assert sim.tick(wall0 + 100_000_000) == Tick(paused=False, overrun=False)
    drive.advance(model, 0, 100_000_000)
    assert sim.t_ns == 100_000_000 and sim.steps == 1
    _same(sim.model, model)
    assert sim.model.state.u > 0.0  # the command took effect at 40 + 30 ms


def test_a_real_time_tick_stops_at_pause_at_and_time_stands_still_while_paused() -> None:
    sim = Simulator.from_parameters(params(pause_at=0.25))
    sim.tick(200_000_000)
    tick = sim.tick(400_000_000)
    assert tick.paused and not tick.overrun
    assert sim.paused and sim.t_ns == 250_000_000 and sim.steps == 2
    assert sim.model.state.t == pytest.approx(0.25, abs=1e-12)
    assert not sim.tick(900_000_000).paused      # paused: nothing advances
    assert sim.t_ns == 250_000_000 and sim.steps == 2
    assert sim.now(950_000_000) == 250_000_000
    assert sim.resume(1_000_000_000) is Resume.NOTHING
    sim.tick(1_100_000_000)                      # runs again from the resume's wall time
    assert sim.t_ns == 350_000_000


def test_a_tick_longer_than_a_second_is_an_overrun() -> None:
    sim = Simulator.from_parameters(params())
    assert not sim.tick(NS).overrun
    assert sim.tick(NS + NS + 1).overrun


def test_lockstep_matches_a_stamped_command_to_its_step_and_steps_exactly_the_model() -> None:
    sim = lockstep()
    assert sim.offer(0.3, 0.1, 0, 0) is Offer.IGNORED   # nothing published yet
    assert sim.await_step() == 0
    assert sim.offer(0.3, 0.1, PERIOD, 0) is Offer.UNMATCHED
    assert sim.offer(0.3, 0.1, 0, 0) is Offer.STEP
    assert not sim.step((0.3, 0.1))
    assert sim.started and sim.awaiting is None and sim.t_ns == PERIOD
    model = PioneerModel()
    model.step(0.3, 0.1, 0.1)
    _same(sim.model, model)
    sim.await_step()
    assert sim.offer(0.5, 0.0, 0, 0) is Offer.LATE
    assert sim.offer(0.5, 0.0, None, 0) is Offer.STEP    # plain Twist: the waiting step's
    assert not sim.step(None)                            # a timeout keeps the last command
    model.step(0.3, 0.1, 0.1)
    _same(sim.model, model)


def test_lockstep_holds_a_command_while_paused_and_steps_with_it_on_resume() -> None:
    sim = lockstep(start_paused=True)
    sim.await_step()
    assert sim.offer(0.2, 0.3, 0, 0) is Offer.HELD
    assert sim.t_ns == 0 and sim.started
    assert sim.resume(0) is Resume.STEP_HELD
    assert sim.take_held() == (0.2, 0.3) and sim.take_held() is None


def test_lockstep_pause_at_withholds_the_step_until_the_resume() -> None:
    sim = lockstep(pause_at=0.2)
    sim.await_step()
    assert not sim.step((0.1, 0.0))
    sim.await_step()
    assert sim.step((0.1, 0.0))                         # reached 0.2 s: paused
    assert sim.paused and sim.awaiting is None and sim.t_ns == 2 * PERIOD
    assert sim.offer(0.1, 0.0, 2 * PERIOD, 0) is Offer.IGNORED
    assert sim.resume(0) is Resume.PUBLISH_STEP
    assert sim.await_step() == 2 * PERIOD
    assert not sim.step((0.1, 0.0))                     # pause_at is spent


def test_lockstep_waits_repeating_the_step_and_times_out_once_started() -> None:
    sim = lockstep(lockstep_timeout=0.3)
    assert sim.wait(10.0) is Wait.NOTHING                # no step published yet
    sim.await_step()
    assert sim.wait(STARTUP_REPUBLISH - 0.01) is Wait.NOTHING
    assert sim.wait(STARTUP_REPUBLISH) is Wait.REPEAT    # waiting for the first command
    assert sim.wait(10.0) is Wait.REPEAT                 # ... never gives up at t = 0
    sim.step((0.1, 0.0))
    sim.await_step()
    assert sim.wait(0.29) is Wait.NOTHING
    assert sim.wait(0.3) is Wait.TIMEOUT
    sim.pause()
    assert sim.wait(10.0) is Wait.REPEAT                 # paused: repeat, no timeout


def test_runtime_updates_are_checked_together_and_applied() -> None:
    sim = lockstep()
    good = params(delta_r=[0.1, 0.0], transport_delay=0.05, cmd_timeout=0.2,
                  lockstep_timeout=0.4, pause_at=3.0)
    with pytest.raises(ConfigError, match='below control_period'):
        sim.check_update({**good, 'transport_delay': 0.1})
    with pytest.raises(ConfigError, match='velocity_noise_std must be >= 0'):
        sim.update({**good, 'velocity_noise_std': [-1.0, 0.0]})
    assert sim.model.disturbance.velocity_noise_std == (0.0, 0.0)  # refused: unchanged
    sim.update(good)
    assert sim.model.disturbance.delta_r == (0.1, 0.0)
    assert (sim.drive.delay_ns, sim.drive.timeout_ns) == (50_000_000, 200_000_000)
    assert sim.lockstep_timeout == 0.4


def test_the_theta_in_force_is_announced_once_and_again_after_the_payload_change() -> None:
    sim = lockstep(load_change_time=0.15)
    assert not sim.theta_announced
    assert sim.theta_change() == PIONEER_2DX.as_tuple()
    assert sim.theta_change() is None and sim.theta_announced
    sim.await_step()
    sim.step((0.2, 0.0))
    assert sim.theta_change() is None                    # 0.1 s: not yet
    sim.await_step()
    sim.step((0.2, 0.0))
    assert sim.theta_change() == PIONEER_2DX.loaded(2.0).as_tuple()
    assert sim.theta_change() is None


def test_odometry_variances_are_the_quantisation_and_noise_variances() -> None:
    res = Resolution(position=0.01, yaw=0.0, linear_velocity=0.002, angular_velocity=0.0)
    pose, twist = odometry_variances(res, (0.01, 0.0))
    assert pose == (0.01 ** 2 / 12.0, 0.01 ** 2 / 12.0, 1e-6)
    assert twist == (0.01 ** 2 + 0.002 ** 2 / 12.0, 1e-6)
    assert odometry_variances(Resolution(), (0.0, 0.0)) == ((1e-6,) * 3, (1e-6,) * 2)
