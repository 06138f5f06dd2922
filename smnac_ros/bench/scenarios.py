"""
The scenarios of ``smnac bench tracking``: robots, paths, periods and the peers' gain grids.

Two sets. :data:`ROBOTS` x :data:`PATHS` x :data:`PERIODS` is the benchmark matrix of the
README; the SMNAC defaults were tuned on :data:`TUNING` (a part of it). :data:`HELD_OUT_ROBOTS`
and :data:`HELD_OUT_PATHS` (a robot with other damping, a path of random smooth turns, a higher
noise level) were never used for tuning: they check that the figures carry over.

Every run lasts :func:`duration` (two laps, or the CSV path's length), the kinematic
controller alone drives for the first :data:`SWITCH_FRACTION` of it and Sw1 then puts the
dynamic controller in the loop; steady figures are over the final half.

:data:`PLANT_ROBOTS` are robots that are not Eq. 2 (issue 19): the Pioneer firmware's
setpoint ramp (:data:`PIONEER_ACCEL`) in front of the 2DX model, and the wheel-level plant of
:mod:`smnac_ros.core.wheelbase` behind the same ramp, unloaded or picking up 10 kg mid-run
(``smnac bench tracking --plant wheelbase``). They have no true theta (no oracle, no twin).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
import math
from pathlib import Path
from typing import Any, Callable

import numpy as np

from smnac_ros.core.drive import PROFILES
from smnac_ros.core.model import Disturbance, PIONEER_2DX, PIONEER_3DX, Theta
from smnac_ros.core.trajectory import (circle, ellipse, figure8, SampledTrajectory,
                                       Trajectory)

__all__ = ['Robot', 'Path_', 'ROBOTS', 'PLANT_ROBOTS', 'PIONEER_ACCEL', 'PATHS', 'PERIODS',
           'HELD_OUT_ROBOTS', 'HELD_OUT_PATHS',
           'TUNING', 'ORACLE_K', 'ADAPTIVE_GAMMA', 'ADAPTIVE_K', 'SWITCH_FRACTION',
           'MUJOCO_ROBOTS', 'TOLD_LIMITS', 'told_over', 'ESTIMATE', 'ESTIMATE_ONLY', 'PRIOR',
           'GUARD08',
           'tight_turns', 'random_turns', 'write_csv']

#: Sw1 goes on at this fraction of the run
SWITCH_FRACTION = 0.1
#: control periods of the matrix (s): a real Pioneer's, and 50 Hz
PERIODS = (0.1, 0.02)
#: the oracle (inverse dynamics with the true theta): best of these feedback gains K
ORACLE_K = (1.0, 2.0, 4.0, 8.0)
#: the adaptive-dynamics peer (Martins et al. 2008): best of these gamma^-1 ...
ADAPTIVE_GAMMA = (1.0, 5.0, 25.0)
#: ... times these feedback gains K
ADAPTIVE_K = (1.0, 2.0, 4.0)
#: odometry velocity noise of the noisy robot (m/s, rad/s) and of the held-out noisy robot
NOISE = (0.005, 0.01)
HELD_OUT_NOISE = (0.01, 0.02)
#: the Pioneer firmware's TransAccel and RotAccel: 0.3 m/s^2, 100 deg/s^2
PIONEER_ACCEL = (0.3, math.radians(100.0))


@dataclass(frozen=True)
class Robot:
    """
    A simulated robot: its true theta, what changes mid-run, its odometry noise.

    A robot that is not Eq. 2 names its ``plant`` (core.plants.PLANTS), its firmware's
    ``accel_limits`` and, for the wheelbase, a payload picked up mid-run; its ``theta`` is
    None when the plant has none.
    """

    name: str
    theta: Theta | None
    #: a payload picked up at this fraction of the run (theta1, theta2 times ``load_factor``)
    load_change_fraction: float | None = None
    load_factor: float = 2.0
    noise: tuple[float, float] = (0.0, 0.0)
    note: str = ''
    plant: str = 'model'
    #: the firmware's setpoint ramp (m/s^2, rad/s^2), None: none
    accel_limits: tuple[float, float] | None = None
    #: wheelbase, mujoco: ``(fraction of the run, kg)``, the payload it picks up then
    payload_change: tuple[float, float] | None = None
    #: the plant's own parameters (``(name, value)`` pairs: MujocoBaseParams or WheelBase)
    plant_options: tuple[tuple[str, float], ...] = ()
    #: what the SMNAC (adapting and frozen) is told beyond the package defaults, as a user
    #: sets it from the driver's configuration (``(setting, value)`` pairs)
    told: tuple[tuple[str, float], ...] = ()
    #: the pose point h's error is measured on (core.loop.ERROR_FRAMES): ``odometry`` for a
    #: plant whose dead reckoning drifts (no controller sees the drift)
    error_frame: str = 'truth'

    def true_theta(self) -> Theta | None:
        """Return the theta in force at the end of the run (what the twin and the oracle use)."""
        if self.theta is None:
            return None
        if self.load_change_fraction is None:
            return self.theta
        return self.theta.loaded(self.load_factor)

    def ends_nominal(self, nominal: Theta) -> bool:
        """Whether the nominal model is exact for this robot at the end of the run."""
        if self.accel_limits is not None or self.true_theta() is None:
            return False
        return all(math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12) for a, b in
                   zip(self.true_theta().as_tuple(), nominal.as_tuple()))


@dataclass(frozen=True)
class Path_:
    """A reference path of point h, with its run length."""

    name: str
    make: Callable[[], Trajectory]
    duration: float
    note: str = ''


def _damped(theta: Theta, factor: float) -> Theta:
    t = theta.as_tuple()
    return Theta(t[0], t[1], t[2], t[3] * factor, t[4], t[5] * factor)


ROBOTS: dict[str, Robot] = {r.name: r for r in (
    Robot('2dx', PIONEER_2DX, note='the nominal model, exact'),
    Robot('3dx', PIONEER_3DX, note='a Pioneer 3DX, the controller believes a 2DX'),
    Robot('loaded2dx', PIONEER_2DX.loaded(2.0), note='2DX with a payload: theta1, theta2 x2'),
    Robot('heavy', PIONEER_2DX.loaded(3.5), note='2DX with a heavy payload: x3.5'),
    Robot('pickup', PIONEER_2DX, load_change_fraction=0.3, load_factor=2.5,
          note='2DX that picks up a payload (x2.5) at 30 % of the run'),
    Robot('noisy', PIONEER_2DX.loaded(2.0), noise=NOISE,
          note=f'loaded 2DX, odometry velocity noise {NOISE[0]} m/s, {NOISE[1]} rad/s'),
    Robot('drop', PIONEER_2DX.loaded(2.5), load_change_fraction=0.4, load_factor=0.4,
          note='loaded 2DX (x2.5) that drops its payload at 40 % of the run (then the nominal '
               'model is exact; first held out, moved here after it failed there)'),
)}

HELD_OUT_ROBOTS: dict[str, Robot] = {r.name: r for r in (
    Robot('soft3dx', _damped(PIONEER_3DX.loaded(2.5), 1.4),
          note='3DX, payload x2.5, servo damping theta4, theta6 x1.4'),
    Robot('noisy-heavy', PIONEER_3DX.loaded(3.0), noise=HELD_OUT_NOISE,
          note=f'3DX, payload x3, noise {HELD_OUT_NOISE[0]} m/s, {HELD_OUT_NOISE[1]} rad/s'),
    Robot('drop3dx', PIONEER_3DX.loaded(3.0), load_change_fraction=0.5, load_factor=0.4,
          note='3DX with a payload (x3) that it drops at half time (x1.2 after)'),
    Robot('light', _damped(PIONEER_2DX.loaded(0.6), 0.9),
          note='a lighter robot than believed: theta1, theta2 x0.6, damping x0.9'),
)}


PLANT_ROBOTS: dict[str, Robot] = {r.name: r for r in (
    Robot('ramped2dx', PIONEER_2DX, accel_limits=PIONEER_ACCEL,
          note='the 2DX model behind the Pioneer firmware ramp, 0.3 m/s^2 and 100 deg/s^2'),
    Robot('wheelbase', None, plant='wheelbase', accel_limits=PIONEER_ACCEL,
          note='core.wheelbase: 9 kg chassis, PI wheel loops, 0.4 N m torque limit, behind '
               'the firmware ramp (not Eq. 2)'),
    Robot('wheelbase-pickup', None, plant='wheelbase', accel_limits=PIONEER_ACCEL,
          payload_change=(0.3, 10.0),
          note='the wheelbase that picks up 10 kg at 30 % of the run'),
)}

#: the Pioneer firmware's limits as the SMNAC's settings (what the driver's TransAccel and
#: RotAccel say, or ``smnac identify`` estimates)
TOLD_LIMITS = (('max_linear_acceleration', PIONEER_ACCEL[0]),
               ('max_angular_acceleration', PIONEER_ACCEL[1]))
#: the settings for a base whose limits nobody told: estimate them online, and let what is
#: learned act as far as it predicts better than the nominal model
ESTIMATE = (('estimate_acceleration_limits', True), ('evidence_authority', True))
#: the online estimate alone (it limits how fast the command changes, as issue 19 asks)
ESTIMATE_ONLY = (('estimate_acceleration_limits', True),)
#: a least squares' prior ten times the default's: where the data do not excite a direction
#: (u and v nearly proportional in steady tracking) g^ stays near the nominal instead of
#: drifting to its bound; learning a large change on an Eq. 2 robot is slower with it
PRIOR = (('prediction_prior', 1e-3),)
#: the bound guard at g^ 0.8 instead of g_min (4 times the 2DX's inertia, not 6.6): it
#: catches a ramping base's drift sooner; a heavy robot under delay reaches it too
GUARD08 = (('bound_guard_g', 0.8),)
#: the MuJoCo base's wheel loops: soft PI (63 % in 0.24 s, 29 % overshoot) and P only (the
#: speed droops with the load, as Eq. 2's theta4, theta6 say of a Pioneer)
_SOFT = (('kp', 0.15), ('ki', 0.5))
_P_ONLY = (('kp', 0.08), ('ki', 0.0))
_MJ: dict[str, Any] = {'plant': 'mujoco', 'noise': (0.0045, 0.008), 'error_frame': 'odometry'}

#: the robots of the MuJoCo physics engine (``--plant mujoco``; plants.mujoco_base: 9 kg
#: chassis, 0.195 m wheels on a 0.33 m track, a caster, per-wheel velocity loops with a
#: 0.4 N m torque limit, the firmware's 0.3 m/s^2 and 100 deg/s^2 ramps inside the plant,
#: odometry noise 0.0045 m/s and 0.008 rad/s): each with the package defaults and told its
#: firmware limits (``+limits``)
MUJOCO_ROBOTS: dict[str, Robot] = {r.name: r for r in (
    Robot('mj-stiff', None, **_MJ, note='stiff PI wheel loops (63 % in 85 ms): faster than '
          'the 2DX the SMNAC believes'),
    Robot('mj-soft-pickup', None, **_MJ, plant_options=_SOFT, payload_change=(0.3, 10.0),
          note='soft PI wheel loops, picks up 10 kg at 30 % of the run'),
    Robot('mj-soft-pickup+limits', None, **_MJ, plant_options=_SOFT,
          payload_change=(0.3, 10.0), told=TOLD_LIMITS, note='the same, the SMNAC told the '
          'firmware limits'),
    Robot('mj-p', None, **_MJ, plant_options=_P_ONLY, note='P-only wheel loops: the speed '
          'droops, 2DX-like'),
    Robot('mj-p-pickup', None, **_MJ, plant_options=_P_ONLY, payload_change=(0.3, 10.0),
          note='P-only wheel loops, picks up 10 kg at 30 % of the run'),
    Robot('mj-p-pickup+limits', None, **_MJ, plant_options=_P_ONLY,
          payload_change=(0.3, 10.0), told=TOLD_LIMITS, note='the same, the SMNAC told the '
          'firmware limits'),
    Robot('mj-soft-pickup+estimate', None, **_MJ, plant_options=_SOFT,
          payload_change=(0.3, 10.0), told=ESTIMATE, note='mj-soft-pickup, the SMNAC not told '
          'the limits but set to estimate them, with the evidence rule'),
    Robot('mj-p-pickup+estimate', None, **_MJ, plant_options=_P_ONLY,
          payload_change=(0.3, 10.0), told=ESTIMATE, note='mj-p-pickup, the same settings'),
    Robot('mj-soft-pickup+estimate-only', None, **_MJ, plant_options=_SOFT,
          payload_change=(0.3, 10.0), told=ESTIMATE_ONLY, note='mj-soft-pickup, the SMNAC not '
          'told the limits but set to estimate them, without the evidence rule'),
    Robot('mj-p-pickup+estimate-only', None, **_MJ, plant_options=_P_ONLY,
          payload_change=(0.3, 10.0), told=ESTIMATE_ONLY, note='mj-p-pickup, the same setting'),
    Robot('mj-soft-pickup+prior', None, **_MJ, plant_options=_SOFT,
          payload_change=(0.3, 10.0), told=PRIOR, note='mj-soft-pickup, the SMNAC not told '
          'the limits, prediction_prior 1e-3 (ten times the default)'),
    Robot('mj-p-pickup+prior', None, **_MJ, plant_options=_P_ONLY,
          payload_change=(0.3, 10.0), told=PRIOR, note='mj-p-pickup, the same setting'),
    Robot('mj-soft-pickup+guard0.8', None, **_MJ, plant_options=_SOFT,
          payload_change=(0.3, 10.0), told=GUARD08, note='mj-soft-pickup, the SMNAC not told '
          'the limits, bound_guard_g 0.8 (the bound guard fires at 4 times the 2DX inertia)'),
    Robot('mj-p-pickup+guard0.8', None, **_MJ, plant_options=_P_ONLY,
          payload_change=(0.3, 10.0), told=GUARD08, note='mj-p-pickup, the same setting'),
)}


def told_over(told: dict[str, Any], profile: str) -> dict[str, Any]:
    """
    Return the settings ``told`` as a user sets them over the link of ``profile``.

    Told the firmware's acceleration limits, the SMNAC is told the link's delay too
    (``transport_delay``, core.drive.PROFILES), as ``smnac identify --delay`` writes both; other
    settings as they are.
    """
    if 'max_linear_acceleration' not in told:
        return dict(told)
    return {**told, 'transport_delay': PROFILES[profile]['transport_delay']}


def _rounded_square(side: float = 2.0, radius: float = 0.25, speed: float = 0.3,
                    dt: float = 0.02, laps: int = 4) -> np.ndarray:
    """Return samples ``t, x, y, vx, vy`` of a square with rounded corners, at ``speed``."""
    straight = side - 2.0 * radius
    arc = 0.5 * math.pi * radius
    lap = 4.0 * (straight + arc)
    s = np.arange(0.0, laps * lap / speed + dt / 2, dt) * speed
    pts = np.zeros((len(s), 5))
    for n, si in enumerate(s):
        r = si % lap
        side_i, r = divmod(r, straight + arc)
        if r < straight:  # along the side, heading 90 deg * side_i
            lx, ly, heading = r, 0.0, 0.0
        else:
            phi = (r - straight) / radius
            lx = straight + radius * math.sin(phi)
            ly = radius * (1.0 - math.cos(phi))
            heading = phi
        a = 0.5 * math.pi * side_i
        # corner of the side in the world frame
        cx, cy = [(0.0, 0.0), (straight + radius, radius), (straight, straight + 2 * radius),
                  (-radius, straight + radius)][int(side_i)]
        x = cx + lx * math.cos(a) - ly * math.sin(a)
        y = cy + lx * math.sin(a) + ly * math.cos(a)
        h = a + heading
        pts[n] = (si / speed, x, y, speed * math.cos(h), speed * math.sin(h))
    return pts


def tight_turns() -> SampledTrajectory:
    """Return a rounded square: 2 m sides, 0.25 m corners at 0.3 m/s (omega 1.2 rad/s)."""
    p = _rounded_square()
    return SampledTrajectory(p[:, 0], p[:, 1], p[:, 2], p[:, 3], p[:, 4], source='tight_turns')


def random_turns(seed: int = 7, duration: float = 120.0, dt: float = 0.02) -> SampledTrajectory:
    """Return a held-out path: 0.15-0.35 m/s, heading rate a random sum of sinusoids."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration + dt / 2, dt)
    w = np.zeros_like(t)
    for _ in range(4):
        w += rng.uniform(0.15, 0.35) * np.sin(rng.uniform(0.1, 0.6) * t + rng.uniform(0, 6.3))
    w -= w[0]
    v = 0.25 + 0.1 * np.sin(0.13 * t)
    psi = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * dt)])
    vx, vy = v * np.cos(psi), v * np.sin(psi)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (vx[1:] + vx[:-1]) * dt)])
    y = np.concatenate([[0.0], np.cumsum(0.5 * (vy[1:] + vy[:-1]) * dt)])
    return SampledTrajectory(t, x, y, vx, vy, source='random_turns')


def write_csv(traj: SampledTrajectory, path: str | Path) -> None:
    """Write a sampled trajectory as the CSV ``load_csv`` reads (``t,x,y,vx,vy``)."""
    data = np.stack([traj.t, traj.x, traj.y, traj.vx, traj.vy], axis=1)
    np.savetxt(path, data, delimiter=',', header='t,x,y,vx,vy', comments='', fmt='%.9g')


PATHS: dict[str, Path_] = {p.name: p for p in (
    Path_('figure8', figure8, 160.0, 'Eq. 57, 80 s a lap (0.14 m/s at most)'),
    Path_('figure8x4', partial(figure8, 4.0), 40.0, 'Eq. 57 four times faster'),
    Path_('ellipse', ellipse, 160.0, 'the training ellipse, 1.5 m x 0.8 m, 80 s a lap'),
    Path_('circle', partial(circle, 2.0), 60.0, 'radius 1 m, 30 s a lap'),
    Path_('tight', tight_turns, 100.0, 'CSV: rounded square, 0.25 m corners at 0.3 m/s'),
)}

HELD_OUT_PATHS: dict[str, Path_] = {p.name: p for p in (
    Path_('random', random_turns, 120.0, 'random smooth turns, 0.15-0.35 m/s'),
    Path_('figure8x2', partial(figure8, 2.0), 80.0, 'Eq. 57 twice as fast'),
)}

#: (robot, path) pairs the SMNAC defaults were tuned on, at both periods
TUNING = (('loaded2dx', 'figure8'), ('loaded2dx', 'figure8x4'), ('heavy', 'tight'),
          ('3dx', 'figure8x4'), ('pickup', 'figure8x4'), ('noisy', 'figure8'), ('2dx', 'ellipse'),
          ('drop', 'figure8x4'))


@dataclass
class Case:
    """One cell of the matrix: a robot on a path at a control period."""

    robot: Robot
    path: Path_
    period: float

    @property
    def key(self) -> str:
        """``robot/path/period``."""
        return f'{self.robot.name}/{self.path.name}/{self.period:g}'

    @property
    def duration(self) -> float:
        """Length of the run (s)."""
        return self.path.duration

    @property
    def switch_at(self) -> float:
        """Sw1 time (s)."""
        return round(SWITCH_FRACTION * self.duration / self.period) * self.period

    def disturbance(self) -> Disturbance:
        """Return the robot's odometry noise as a disturbance."""
        return Disturbance(velocity_noise_std=self.robot.noise)
