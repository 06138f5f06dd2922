"""
The offline closed loop of Fig. 2, no middleware.

Reference, kinematic controller, Sw1, dynamic controller and robot model in one loop.

At every control instant ``t_k = k T`` the loop reads the robot's odometry, evaluates the
reference of point h at ``t_k``, computes ``x_ref`` (Eq. 4), lets :class:`~smnac_ros.core.
switch.Sw1` choose between ``x_ref`` and the dynamic controller's command, and holds that
command on the model for one control period ``T`` (0.1 s for a real Pioneer). The ROS nodes
call the same objects, one method per message.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any

import numpy as np

from smnac_ros.core.baselines import AdaptiveDynamics, InverseDynamics, KinematicOnly
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.evaluation import evaluate
from smnac_ros.core.filters import all_finite
from smnac_ros.core.kinematic import KinematicController
from smnac_ros.core.model import Disturbance, PIONEER_2DX, PioneerModel, Theta
from smnac_ros.core.smnac import Smnac, SmnacConfig
from smnac_ros.core.switch import Sw1
from smnac_ros.core.trajectory import figure8, Trajectory

__all__ = ['CONTROLLERS', 'Scenario', 'SimResult', 'make_controller', 'simulate']

#: names of the dynamic controllers ``smnac sim --controller`` accepts
CONTROLLERS = ('kinematic', 'smnac', 'inverse-dynamics', 'adaptive-dynamics')


def make_controller(name: str, nominal_theta: Theta = PIONEER_2DX,
                    smnac: SmnacConfig | None = None, adapt: bool = True,
                    initial_state_file: str | None = None, backend: str = 'auto',
                    **options: Any) -> Any:
    """
    Return the dynamic controller called ``name`` (one of :data:`CONTROLLERS`).

    ``backend``: which code runs the SMNAC's laws (``auto``, ``compiled`` or ``python``,
    :mod:`smnac_ros.core.smnac.backend`). ``options`` go to the baselines' constructors: ``K``
    (inverse and adaptive dynamics), ``gamma_inv`` and ``leakage`` (adaptive dynamics).
    """
    cfg = smnac or SmnacConfig()
    limits = {'max_linear_speed': cfg.max_linear_speed,
              'max_angular_speed': cfg.max_angular_speed}
    if name == 'kinematic':
        return KinematicOnly(**limits)
    # the model-based baselines estimate dx_ref/dt exactly as the SMNAC does
    limits.update(derivative_time_constant=cfg.derivative_time_constant,
                  max_sample_gap=cfg.max_sample_gap)
    if name == 'smnac':
        ctrl = Smnac(cfg, nominal_theta, adapt=adapt, backend=backend)
        if initial_state_file:
            ctrl.load_state(initial_state_file)
        return ctrl
    if options and name not in ('inverse-dynamics', 'adaptive-dynamics'):
        raise ConfigError(f'controller {name!r} takes no options, got {sorted(options)}')
    if name == 'inverse-dynamics':
        return InverseDynamics(nominal_theta, **options, **limits)
    if name == 'adaptive-dynamics':
        return AdaptiveDynamics(nominal_theta, **options, **limits)
    raise ConfigError(f'unknown controller {name!r}; choose one of {", ".join(CONTROLLERS)}')


@dataclass
class Scenario:
    """Everything one offline run needs; defaults are the paper's figure eight on a 2DX."""

    controller: str = 'smnac'
    trajectory: Trajectory = field(default_factory=figure8)
    robot_theta: Theta = PIONEER_2DX
    nominal_theta: Theta = PIONEER_2DX
    a: float = 0.2
    duration: float = 160.0
    control_period: float = 0.1
    #: Sw1 goes on at this time (0: the dynamic controller is in the loop from the start)
    switch_at: float = 0.0
    seed: int = 0
    initial_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    disturbance: Disturbance = field(default_factory=Disturbance)
    load_change_time: float | None = None
    loaded_theta: Theta | None = None
    smnac: SmnacConfig = field(default_factory=SmnacConfig)
    kinematic: KinematicController | None = None
    adapt: bool = True
    initial_state_file: str | None = None
    #: which code runs the SMNAC's laws: ``auto``, ``compiled`` or ``python``
    backend: str = 'auto'
    #: options of a baseline controller (``K``, ``gamma_inv``, ``leakage``)
    controller_options: dict[str, Any] = field(default_factory=dict)
    blend_time: float = 1.0
    max_linear_speed: float = 0.75
    max_angular_speed: float = 1.75

    def validate(self) -> None:
        """Raise :class:`ConfigError` for a duration, period or switch time out of range."""
        if not (math.isfinite(self.duration) and self.duration > 0.0):
            raise ConfigError(f'duration must be a positive number of seconds, '
                              f'got {self.duration}')
        if not (math.isfinite(self.control_period) and 0.001 <= self.control_period <= 1.0):
            raise ConfigError(f'control period must be in [0.001, 1] s, '
                              f'got {self.control_period}')
        if not (math.isfinite(self.switch_at) and self.switch_at >= 0.0):
            raise ConfigError(f'switch time must be >= 0 s, got {self.switch_at}')
        if self.controller not in CONTROLLERS:
            raise ConfigError(f'unknown controller {self.controller!r}; '
                              f'choose one of {", ".join(CONTROLLERS)}')


@dataclass
class SimResult:
    """Time series of a run (one row per control instant) and its metrics."""

    t: np.ndarray
    pose: np.ndarray      # x, y, psi of the axle (ground truth)
    x: np.ndarray         # measured u, omega
    x_ref: np.ndarray     # kinematic controller's u_ref, omega_ref
    cmd: np.ndarray       # command sent to the robot
    h: np.ndarray         # point h (ground truth)
    h_ref: np.ndarray     # reference of point h
    error: np.ndarray     # |h_ref - h|
    sw1: np.ndarray       # Sw1 state at each instant
    S: np.ndarray         # sliding surface (nan while the SMNAC is out of the loop)
    g_hat: np.ndarray     # SMNAC g^ (nan elsewhere)
    weight_norm: np.ndarray
    finite: bool
    metrics: dict[str, Any]
    controller: Any = None             # the dynamic controller, when asked to keep it


def simulate(scn: Scenario, keep_controller: bool = False) -> SimResult:
    """
    Run the closed loop of ``scn``; never raises on divergence (``finite`` says).

    With ``keep_controller`` the result holds the dynamic controller (to save what it learned).
    """
    scn.validate()
    model = PioneerModel(theta=scn.robot_theta, a=scn.a,
                         max_linear_speed=scn.max_linear_speed,
                         max_angular_speed=scn.max_angular_speed,
                         disturbance=scn.disturbance, load_change_time=scn.load_change_time,
                         loaded_theta=scn.loaded_theta, seed=scn.seed)
    model.reset(*scn.initial_pose)
    kin = scn.kinematic or KinematicController(a=scn.a)
    dyn = make_controller(scn.controller, scn.nominal_theta, scn.smnac, scn.adapt,
                          scn.initial_state_file, scn.backend, **scn.controller_options)
    kinematic_only = scn.controller == 'kinematic'
    sw1 = Sw1(dyn, scn.blend_time, on=(scn.switch_at == 0.0 and not kinematic_only))
    T = scn.control_period
    n = int(math.floor(scn.duration / T + 1e-9)) + 1
    finite = True
    nan2 = (math.nan, math.nan)
    measure, sample, compute, step = model.measure, scn.trajectory.sample, kin.compute, sw1.step
    rows = []   # one tuple per control instant: plain floats, one array at the end
    append, model_step, a = rows.append, model.step, scn.a
    cos, sin = math.cos, math.sin
    # which of S, g^ and the weights' norm the controller's output carries, by its type
    carries: dict[type, tuple[bool, bool, bool]] = {}
    switch_at = scn.switch_at - 1e-9
    for k in range(n):
        t = k * T
        if not kinematic_only and not sw1.on and t >= switch_at:
            sw1.set(True, t)
        m = measure()
        ref = sample(t)
        u_ref, w_ref, _, _ = compute(m.x, m.y, m.psi, ref.x, ref.y, ref.vx, ref.vy)
        out = step(t, (m.u, m.omega), (u_ref, w_ref))
        s = model.state
        sx, sy, spsi = s.x, s.y, s.psi
        hx, hy = sx + a * cos(spsi), sy + a * sin(spsi)  # point_h
        inner = out.inner
        if inner is None:
            S, g, wn = nan2, nan2, math.nan
        else:
            kind = type(inner)
            has = carries.get(kind)
            if has is None:
                has = carries[kind] = (hasattr(inner, 'S'), hasattr(inner, 'g_hat'),
                                       hasattr(inner, 'weight_norm'))
            S = inner.S if has[0] else nan2
            g = inner.g_hat if has[1] else nan2
            wn = inner.weight_norm if has[2] else math.nan
        u1, u2 = out.u1, out.u2
        append((t, sx, sy, spsi, m.u, m.omega, u_ref, w_ref, u1, u2,
                hx, hy, ref.x, ref.y, float(out.on), S[0], S[1], g[0], g[1], wn))
        if not all_finite(t, sx, sy, spsi, m.u, m.omega, u_ref, w_ref, u1, u2, hx, hy, ref.x,
                          ref.y):
            finite = False
            break
        model_step(u1, u2, T)
    rows = np.array(rows, dtype=float)
    switch_time = None if kinematic_only else scn.switch_at
    ev = evaluate(rows[:, 0], rows[:, 1:4], rows[:, 12:14], scn.a, cmd=rows[:, 8:10],
                  switch_time=switch_time, step_window=scn.blend_time + T)
    metrics = ev.metrics
    metrics['finite'] = bool(finite and metrics['finite'])
    return SimResult(t=rows[:, 0], pose=rows[:, 1:4], x=rows[:, 4:6], x_ref=rows[:, 6:8],
                     cmd=rows[:, 8:10], h=ev.h, h_ref=ev.h_ref, error=ev.error,
                     sw1=rows[:, 14] > 0.5, S=rows[:, 15:17], g_hat=rows[:, 17:19],
                     weight_norm=rows[:, 19], finite=metrics['finite'], metrics=metrics,
                     controller=dyn if keep_controller else None)
