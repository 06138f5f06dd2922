"""
``smnac sim``: the offline closed loop of Fig. 2, no middleware.

Gains come from the package's ``config/smnac_controller.yaml`` and
``config/kinematic_controller.yaml`` (the files the nodes load), or from ``--params-file``.
``--profile`` is ``pioneer_sim``'s: ``pioneer2dx_real`` quantises the odometry (1 mm, 1/4096
of a turn, 1 mm/s) and delays every command by 30 ms, as the ROS graph does under
``smnac demo --profile pioneer2dx_real``. ``--plant wheelbase`` simulates a robot that is not
Eq. 2 (:mod:`smnac_ros.core.wheelbase`: PI wheel loops, torque limits, a payload in kg), and
``--accel-limits`` puts the firmware's setpoint ramp in front of either plant.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys
import time
from typing import Any

from smnac_ros.cli.types import non_negative, positive
from smnac_ros.core.config import load_params, smnac_config
from smnac_ros.core.drive import check_control_period, PROFILES
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.loop import CONTROLLERS, kinematic_from_params, Scenario, simulate
from smnac_ros.core.model import Disturbance, parse_theta, ROBOTS
from smnac_ros.core.plants import PLANTS
from smnac_ros.core.smnac.backend import BACKENDS, select
from smnac_ros.core.trajectory import load_csv, make_trajectory, TRAJECTORIES

__all__ = ['add_parser', 'run', 'scenario_from_args']


def _pair(text: str) -> tuple[float, float]:
    parts = [p for p in text.replace(' ', ',').split(',') if p]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f'needs two numbers A,B, got {text!r}') from None
    if len(values) == 1:
        values = values * 2
    if len(values) != 2 or not all(math.isfinite(v) and v >= 0 for v in values):
        raise argparse.ArgumentTypeError(f'needs two numbers >= 0 as A,B, got {text!r}')
    return values  # type: ignore[return-value]


def _limits(text: str) -> tuple[float, float]:
    parts = [p for p in text.replace(' ', ',').split(',') if p]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f'needs two numbers A,ALPHA, got {text!r}') from None
    if len(values) != 2 or not all(v > 0.0 for v in values):
        raise argparse.ArgumentTypeError(f'needs two positive numbers A,ALPHA (m/s^2, '
                                         f'rad/s^2; inf: no limit), got {text!r}')
    return values  # type: ignore[return-value]


def add_parser(subparsers: Any) -> None:
    """Register ``smnac sim`` and its options."""
    robots = ', '.join(sorted(ROBOTS))
    p = subparsers.add_parser(
        'sim', help='run the closed loop offline (no ROS middleware)',
        description='Simulate the Pioneer under kinematic control plus a dynamic controller '
                    '(Fig. 2 of the paper) and print tracking metrics.')
    p.add_argument('--controller', choices=CONTROLLERS, default='smnac',
                   help='dynamic controller after the Sw1 switch (default: smnac)')
    src = p.add_mutually_exclusive_group()
    src.add_argument('--trajectory', choices=sorted(TRAJECTORIES), default='figure8',
                     help='reference of point h (default: figure8, Eq. 57)')
    src.add_argument('--trajectory-file', metavar='PATH.csv',
                     help='CSV reference with header t,x,y and optional vx,vy')
    src.add_argument('--trajectory-bag', metavar='BAG',
                     help='the reference_trajectory recorded in a rosbag2 bag (re-run a '
                          'recorded run against this controller)')
    p.add_argument('--plant', choices=tuple(PLANTS), default='model',
                   help='the simulated robot: model (Eqs. 1-2 with --robot-theta, default), '
                        'wheelbase (chassis, PI wheel loops, torque limits: not Eq. 2) or '
                        'mujoco (the same in the MuJoCo physics engine; pip install mujoco)')
    p.add_argument('--robot-theta', default=None, metavar='T1,...,T6',
                   help=f'the simulated robot of --plant model: six numbers or one of {robots} '
                        '(default pioneer2dx)')
    p.add_argument('--payload', type=non_negative, default=None, metavar='KG',
                   help='--plant wheelbase or mujoco: payload (kg), from the start or from '
                        '--payload-change-time')
    p.add_argument('--payload-change-time', type=non_negative, default=None, metavar='S',
                   help='--plant wheelbase or mujoco: the robot picks up --payload at this time')
    p.add_argument('--nominal-theta', default=None, metavar='T1,...,T6',
                   help='what the controller believes (default: nominal_theta of the '
                        'params file, the Pioneer 2DX)')
    p.add_argument('--time-scale', type=positive, default=1.0, metavar='K',
                   help='run the trajectory K times faster (default 1)')
    p.add_argument('--duration', type=positive, default=None, metavar='S',
                   help='simulated seconds (default 160: two laps; a CSV file: its length)')
    p.add_argument('--control-period', type=positive, default=0.1, metavar='S',
                   help='control period (default 0.1 s, a real Pioneer; 0.01-0.02 for 50-100 Hz)')
    p.add_argument('--profile', choices=sorted(PROFILES), default='ideal',
                   help="odometry and command link, as pioneer_sim's profile (default ideal: "
                        'exact, no delay; pioneer2dx_real: odometry in 1 mm, 1/4096 turn, '
                        '1 mm/s, commands 30 ms late)')
    p.add_argument('--accel-limits', type=_limits, default=None, metavar='A,ALPHA',
                   help="the firmware's setpoint limiter: the command ramps at most A m/s^2 "
                        'and ALPHA rad/s^2 (a Pioneer: 0.3,1.745); default none')
    p.add_argument('--switch-at', type=non_negative, default=0.0, metavar='S',
                   help='time Sw1 puts the dynamic controller in the loop (default 0)')
    p.add_argument('--seed', type=int, default=0, help='seed of the noise generator')
    p.add_argument('--backend', choices=BACKENDS, default='auto',
                   help="which code runs the SMNAC's laws: compiled by numba, or Python "
                        '(default auto: compiled where numba can)')
    p.add_argument('--velocity-noise', type=_pair, default=(0.0, 0.0), metavar='SU,SW',
                   help='odometry velocity noise std (m/s, rad/s); default none')
    p.add_argument('--load-change-time', type=non_negative, default=None, metavar='S',
                   help='the robot picks up a payload at this time (theta1, theta2 times '
                        '--load-factor)')
    p.add_argument('--load-factor', type=positive, default=2.0, metavar='K',
                   help='with --load-change-time: the payload multiplies theta1 and theta2 by '
                        'K (default 2)')
    p.add_argument('--no-adapt', action='store_true', help='freeze the SMNAC adaptation')
    p.add_argument('--params-file', default=None, metavar='YAML',
                   help='ROS 2 parameter file with smnac_controller / kinematic_controller '
                        'sections (default: the package config/)')
    p.add_argument('--initial-state', default=None, metavar='FILE',
                   help='start the SMNAC from a learned state file')
    p.add_argument('--save-state', default=None, metavar='FILE',
                   help='write the SMNAC learned state at the end (e.g. after the ellipse)')
    p.add_argument('--output', default=None, metavar='DIR',
                   help='also write the run as a rosbag2 bag (DIR/bag) and its report '
                        '(DIR/report: summary.json, Figs. 5-7); DIR must not exist')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.set_defaults(func=run)


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """Build the :class:`Scenario` the options describe (raises ConfigError on bad input)."""
    smnac_params = load_params('smnac_controller', args.params_file)
    kin_params = load_params('kinematic_controller', args.params_file)
    plant = getattr(args, 'plant', 'model')
    robot_src = getattr(args, 'robot_theta', None)
    payload = getattr(args, 'payload', None)
    payload_time = getattr(args, 'payload_change_time', None)
    if plant != 'model' and robot_src is not None:
        raise ConfigError(f'--robot-theta is the robot of the model plant: plant {plant} has no '
                          'theta (give it a --payload)')
    if plant == 'model' and (payload is not None or payload_time is not None):
        raise ConfigError('--payload and --payload-change-time need --plant wheelbase or '
                          'mujoco (the model plant changes by --load-change-time)')
    if payload_time is not None and payload is None:
        raise ConfigError('--payload-change-time needs --payload KG')
    robot = parse_theta(robot_src or 'pioneer2dx', '--robot-theta')
    nominal_src = args.nominal_theta or smnac_params.get('nominal_theta', 'pioneer2dx')
    nominal = parse_theta(nominal_src, '--nominal-theta')
    if args.trajectory_file:
        trajectory = load_csv(args.trajectory_file, args.time_scale)
        duration = args.duration or trajectory.duration
    elif args.trajectory_bag:
        from smnac_ros.bag.reference import load_reference
        trajectory = load_reference(args.trajectory_bag, time_scale=args.time_scale)
        duration = args.duration or trajectory.duration
    else:
        trajectory = make_trajectory(args.trajectory, args.time_scale)
        duration = args.duration or 160.0
    kinematic = kinematic_from_params(kin_params)
    cfg = smnac_config(smnac_params)
    check_control_period(args.profile, args.control_period, '--control-period', '--profile')
    load = {}
    if args.load_change_time is not None:
        load = {'load_change_time': args.load_change_time,
                'loaded_theta': robot.loaded(getattr(args, 'load_factor', 2.0))}
    if args.switch_at >= duration:
        raise ConfigError(f'--switch-at {args.switch_at} is not inside the run '
                          f'(--duration {duration:g})')
    return Scenario(
        controller=args.controller, trajectory=trajectory, robot_theta=robot,
        nominal_theta=nominal, a=kinematic.a, duration=duration,
        control_period=args.control_period, switch_at=args.switch_at, seed=args.seed,
        disturbance=Disturbance(velocity_noise_std=args.velocity_noise), smnac=cfg,
        kinematic=kinematic, adapt=not args.no_adapt, initial_state_file=args.initial_state,
        blend_time=float(smnac_params.get('switch_blend_time', 1.0)),
        max_linear_speed=cfg.max_linear_speed, max_angular_speed=cfg.max_angular_speed,
        backend=getattr(args, 'backend', 'auto'), profile=args.profile,
        accel_limits=getattr(args, 'accel_limits', None), plant=plant,
        payload_schedule=[] if payload is None else [(payload_time or 0.0, payload)], **load)


def _fmt(value: Any, scale: float = 1.0, unit: str = '') -> str:
    if value is None:
        return '-'
    return f'{value * scale:.4g}{unit}'


def run(args: argparse.Namespace) -> int:
    """Run the scenario; print metrics (JSON or a summary); 1 when the loop diverged."""
    scn = scenario_from_args(args)
    if args.output and Path(args.output).exists():
        raise ConfigError(f'--output {args.output} exists; give a new directory')
    if scn.controller == 'smnac':
        select(scn.backend)  # numba's import and the laws' load are not the loop's time
    wall = time.perf_counter()
    res = simulate(scn, keep_controller=True)
    wall = time.perf_counter() - wall
    if args.save_state:
        if scn.controller != 'smnac':
            raise ConfigError('--save-state needs --controller smnac')
        res.controller.save_state(args.save_state)
    m = dict(res.metrics)
    m.update({'controller': scn.controller, 'control_period_s': scn.control_period,
              'profile': scn.profile,
              'time_scale': scn.trajectory.time_scale,
              'robot_theta': (list(scn.robot_theta.as_tuple()) if scn.plant == 'model'
                              else None),
              'nominal_theta': list(scn.nominal_theta.as_tuple()),
              'wall_time_s': round(wall, 3)})
    if scn.plant != 'model':
        m['plant'] = scn.plant
        m['payload_schedule'] = [list(e) for e in scn.payload_schedule]
    if scn.accel_limits is not None:
        m['accel_limits'] = list(scn.accel_limits)
    if scn.controller == 'smnac':
        m['backend'] = res.controller.backend
    if args.output:
        from smnac_ros.report import make_report
        from smnac_ros.report.simbag import write_sim_bag
        out = Path(args.output)
        write_sim_bag(res, out / 'bag', a=scn.a)
        make_report(out / 'bag', out / 'report', a=scn.a)
        m['output'] = str(out)
    if args.json:
        json.dump(m, sys.stdout)
        sys.stdout.write('\n')
    else:
        mm = 1000.0
        source = args.trajectory_file or args.trajectory_bag or args.trajectory
        sw1 = ('kinematic only' if scn.controller == 'kinematic'
               else f'Sw1 at {scn.switch_at:g} s')
        print(f'smnac sim: {scn.controller} on {source}, '
              f'{scn.duration:g} s at T = {scn.control_period:g} s ({sw1}), profile '
              f'{scn.profile}, {wall:.2f} s wall')
        print(f'  distance error  RMS {_fmt(m["rms_error_m"], mm, " mm")}, '
              f'steady RMS {_fmt(m["steady_rms_error_m"], mm, " mm")}, '
              f'max {_fmt(m["max_error_m"], mm, " mm")}, IAE {_fmt(m["iae_m_s"], 1, " m s")}')
        print(f'  RMS before Sw1 {_fmt(m["rms_error_before_switch_m"], mm, " mm")}, '
              f'after {_fmt(m["rms_error_after_switch_m"], mm, " mm")}; '
              f'command step at Sw1 {_fmt(m["command_step_at_switch"])}')
        print(f'  control effort {_fmt(m["control_effort"])}, '
              f'chattering {_fmt(m["chattering"])}, finite: {m["finite"]}')
        if args.output:
            print(f'  bag and report written to {args.output}/bag, {args.output}/report')
    if not m['finite']:
        print('smnac sim: error: the closed loop diverged (a state or command became '
              'non-finite)', file=sys.stderr)
        return 1
    return 0
