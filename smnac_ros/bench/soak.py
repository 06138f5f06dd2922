"""
``smnac bench soak``: hours of learning, and Sw1 toggled at random, offline.

**Soak.** One long run of the SMNAC (the package defaults, ``config/smnac_controller.yaml``)
on a Pioneer 2DX as the real one reports itself (:data:`~smnac_ros.core.drive.PROFILES`
``pioneer2dx_real``: odometry quantised to 1 mm, 1/4096 of a turn, 1 mm/s; commands reach the
servos 30 ms late), with odometry velocity noise and disturbances that come and go: the
payload drops off and comes back, the servos' damping rises (friction), more payload, a slope.
The path (:class:`SoakPath`) repeats every :data:`BLOCK` s (a figure eight that turns into an
ellipse and back, fast and slow), and the disturbance schedule repeats every *window* (10 min
in an hour's run), so that two windows see the same conditions and differ only in what the
controller has learned by then. Every control step records each learned quantity; the
criteria (:class:`Criteria`) are: every learned quantity within its projection bound at every
sample; no drift (the weight norm and g^ of the last window within a band of their range in
window 2; the PI gains moving no faster there than in window 2); no bursting (no slice, a
tenth of a window, with an RMS error above ``k`` times the same slice of window 2, nor above
``k_median`` times the median slice); and the RMS error of the last window no worse than
that of window 2 (to within a tolerance: noise sets a floor under both).

**Toggles.** One run with Sw1 switched at :attr:`ToggleConfig.toggles` random times (seeded,
intervals of 1-20 control steps, some longer, so most blends overlap): no exception, every
command finite and within the speed limits, and the largest command step at a switch
compared with the bound of the blend (:func:`switch_step_bound`).

Nothing here asserts: the functions return the figures and the verdict of each criterion;
``test/test_soak.py`` asserts them on a shortened span.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
import math
import time
from typing import Any, Sequence

import numpy as np

from smnac_ros.bench.scenarios import NOISE
from smnac_ros.core.config import load_params, smnac_config
from smnac_ros.core.drive import check_control_period, PROFILES
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.loop import kinematic_from_params, LoopStep, Scenario, simulate
from smnac_ros.core.metrics import distance_error, rms
from smnac_ros.core.model import Disturbance, PIONEER_2DX, point_h, Theta
from smnac_ros.core.smnac import Smnac, SmnacConfig
from smnac_ros.core.trajectory import Sample, Trajectory

__all__ = ['BLOCK', 'SoakPath', 'Phase', 'SCHEDULE', 'SoakConfig', 'Criteria', 'SoakResult',
           'run_soak', 'judge', 'ToggleConfig', 'ToggleResult', 'run_toggles', 'switch_step_bound',
           'format_report', 'LEARNED']

#: period of the soak's path (s): two laps, figure eight to ellipse and back
BLOCK = 60.0
#: what each recorded column of the learned state is, with its bounds' names in SmnacConfig
LEARNED = ('g1', 'g2', 'weight_norm', 'weight_abs_max', 'zeta_min', 'zeta_max',
           'centre_ratio', 'kp1', 'kp2', 'ki1', 'ki2')


class SoakPath(Trajectory):
    """
    The soak's path: a figure eight that turns into the ellipse and back, fast and slow.

    ``x = 1.5 sin(theta)``, ``y = 0.4 (1 - beta) sin(2 theta) + 0.8 beta (1 - cos(theta))``:
    at ``beta = 0`` the figure eight of Eq. 57, at ``beta = 1`` the ellipse of
    :func:`~smnac_ros.core.trajectory.ellipse`; ``beta = (1 - cos(2 pi t / BLOCK)) / 2``. The
    phase ``theta = 2 pi (2 t / BLOCK + a sin(2 pi t / BLOCK) / (2 pi))`` makes two laps a block
    at a varying pace: the figure eight at 1.6-3.7 times the speed of Eq. 57. Everything is
    smooth and repeats every :data:`BLOCK` s, so the reference velocity never steps (a step
    would be a disturbance of its own, the same in every window). Speeds up to about
    0.5 m/s, turns both ways while it is an eight, one way while it is an ellipse.
    """

    #: amplitude of the pace's variation (2 +- 2 pi a / (2 pi) laps a block, as a rate)
    pace = 0.8

    def _pos(self, t: float) -> tuple[float, float]:
        w = 2.0 * math.pi / BLOCK
        theta = 2.0 * w * t + self.pace * math.sin(w * t)
        beta = 0.5 - 0.5 * math.cos(w * t)
        return (1.5 * math.sin(theta),
                0.4 * (1.0 - beta) * math.sin(2.0 * theta) + 0.8 * beta * (1.0 - math.cos(theta)))

    def _vel(self, t: float) -> tuple[float, float]:
        w = 2.0 * math.pi / BLOCK
        theta = 2.0 * w * t + self.pace * math.sin(w * t)
        dtheta = 2.0 * w + self.pace * w * math.cos(w * t)
        beta = 0.5 - 0.5 * math.cos(w * t)
        dbeta = 0.5 * w * math.sin(w * t)
        vx = 1.5 * math.cos(theta) * dtheta
        vy = (-0.4 * dbeta * math.sin(2.0 * theta)
              + 0.8 * (1.0 - beta) * math.cos(2.0 * theta) * dtheta
              + 0.8 * dbeta * (1.0 - math.cos(theta)) + 0.8 * beta * math.sin(theta) * dtheta)
        return vx, vy

    def sample(self, t: float) -> Sample:
        """Return the desired state of point h at time ``t`` (acceleration by differences)."""
        x, y = self._pos(t)
        vx, vy = self._vel(t)
        h = 1e-4
        (vx1, vy1), (vx0, vy0) = self._vel(t + h), self._vel(t - h)
        return Sample(x, y, vx, vy, (vx1 - vx0) / (2.0 * h), (vy1 - vy0) / (2.0 * h))


@dataclass(frozen=True)
class Phase:
    """A disturbance in force over ``[start, end)`` of every window (fractions of it)."""

    name: str
    start: float
    end: float
    #: theta1, theta2 (mass, inertia) times this
    payload: float = 1.0
    #: theta4, theta6 (servo damping) times this
    damping: float = 1.0
    #: added to du/dt, domega/dt (m/s^2, rad/s^2): a slope
    delta_x: tuple[float, float] = (0.0, 0.0)


#: disturbances of every window, on top of the base robot (a 2DX with a payload: theta1,
#: theta2 x2); at most two overlap. The payload factors multiply the base: x0.5 is the bare 2DX
SCHEDULE = (
    Phase('payload off (x0.5: the bare 2DX)', 0.10, 0.30, payload=0.5),
    Phase('slope (-0.05 m/s^2 on du/dt)', 0.20, 0.35, delta_x=(-0.05, 0.0)),
    Phase('friction (theta4, theta6 x1.3)', 0.45, 0.85, damping=1.3),
    Phase('more payload (x1.5)', 0.60, 0.75, payload=1.5),
)


def _robot(base: Theta, t: float, window: float) -> tuple[Theta, tuple[float, float]]:
    """Return the theta and the slope in force at ``t`` under :data:`SCHEDULE`."""
    f = math.fmod(t, window) / window
    payload, damping, dx1, dx2 = 1.0, 1.0, 0.0, 0.0
    for ph in SCHEDULE:
        if ph.start <= f + 1e-12 < ph.end:
            payload *= ph.payload
            damping *= ph.damping
            dx1 += ph.delta_x[0]
            dx2 += ph.delta_x[1]
    t1, t2, t3, t4, t5, t6 = base.as_tuple()
    theta = Theta(t1 * payload, t2 * payload, t3, t4 * damping, t5, t6 * damping)
    return theta, (dx1, dx2)


@dataclass(frozen=True)
class Criteria:
    """The soak's pass criteria (fixed before the hour was run; see the module docstring)."""

    #: drift: max over the last window <= band x max over window 2 + floor (and the min alike)
    band: float = 1.5
    #: absolute floors of that band: weight norm (same units as theta_f), g^ (1/theta)
    weight_floor: float = 0.5
    g_floor: float = 0.1
    #: the PI gains move over the last window by at most as much as over window 2 + this
    gain_change_floor: float = 0.01
    #: bursting: a slice's RMS <= k x the same slice of window 2 + floor ...
    burst_k: float = 2.0
    #: ... and <= k_median x the median slice after the first window
    burst_k_median: float = 4.0
    burst_floor: float = 0.0005
    #: RMS error of the last window <= tolerance x that of window 2
    error_tolerance: float = 1.1


@dataclass(frozen=True)
class SoakConfig:
    """One soak run: its length, windows, control period, sensors and disturbances."""

    duration: float = 3600.0
    #: the windows of the criteria (window 2 is the reference, the last is judged), and the
    #: period of the disturbance schedule; a multiple of BLOCK
    window: float = 600.0
    #: the RMS error is tabulated per slice (a tenth of a window: a minute in an hour's run)
    slices_per_window: int = 10
    control_period: float = 0.1
    seed: int = 0
    #: odometry velocity noise (m/s, rad/s; std), told to the SMNAC as ``velocity_noise``
    noise: tuple[float, float] = NOISE
    #: sensor profile of core.drive.PROFILES: quantisation and transport delay
    profile: str = 'pioneer2dx_real'
    #: the base robot, before the disturbances (a 2DX with a payload, theta1 and theta2 x2)
    base_theta: Theta = PIONEER_2DX.loaded(2.0)
    #: Sw1 goes on here (s); before, the kinematic controller drives and the SMNAC learns
    switch_at: float = 10.0
    #: the SMNAC's settings; None: the package defaults (config/smnac_controller.yaml)
    smnac: SmnacConfig | None = None
    criteria: Criteria = field(default_factory=Criteria)

    def __post_init__(self) -> None:
        """Check the span: at least three windows, whole blocks and slices."""
        if self.profile not in PROFILES:
            raise ConfigError(f'unknown sensor profile {self.profile!r}; '
                              f'choose one of {", ".join(PROFILES)}')
        if not (math.isfinite(self.window) and self.window >= BLOCK
                and abs(self.window / BLOCK - round(self.window / BLOCK)) < 1e-9):
            raise ConfigError(f'soak window must be a multiple of {BLOCK:g} s, '
                              f'got {self.window}')
        n = self.duration / self.window
        if not (math.isfinite(n) and n >= 3.0 - 1e-9 and abs(n - round(n)) < 1e-9):
            raise ConfigError(f'soak duration must be a whole number >= 3 of windows '
                              f'({self.window:g} s), got {self.duration} s')
        if not (0.001 <= self.control_period <= 0.5):
            raise ConfigError(f'control period must be in [0.001, 0.5] s, '
                              f'got {self.control_period}')
        check_control_period(self.profile, self.control_period)

    @classmethod
    def for_hours(cls, hours: float, **kw: Any) -> SoakConfig:
        """
        Return the soak of ``hours`` (>= 0.1): 10 min windows, shorter ones for spans < 1 h.

        The window is a sixth of the span, rounded down to whole blocks, at most 10 min: 1 h
        gives six 10-min windows (the issue's "last 10 min vs minutes 10-20"), 0.1 h six
        1-min windows (the CI span of ``test/test_soak.py``), 2 h twelve 10-min windows.
        """
        duration = 3600.0 * hours
        window = BLOCK * math.floor(min(600.0, duration / 6.0) / BLOCK + 1e-9)
        if not (math.isfinite(duration) and window >= BLOCK):
            raise ConfigError(f'a soak needs at least 0.1 h, got {hours} h')
        duration = window * math.floor(duration / window + 1e-9)
        return cls(duration=duration, window=window, **kw)

    @property
    def windows(self) -> int:
        """Return the number of windows."""
        return int(round(self.duration / self.window))


def _smnac_setup(cfg_smnac: SmnacConfig | None,
                 noise: tuple[float, float]) -> tuple[SmnacConfig, float]:
    """Return the SMNAC settings told the noise, and Sw1's blend time (the node's defaults)."""
    params = load_params('smnac_controller')
    base = cfg_smnac or smnac_config(params)
    return replace(base, velocity_noise=noise), float(params.get('switch_blend_time', 1.0))


def _learned_row(ctrl: Smnac, centre_bound: np.ndarray) -> tuple[float, ...]:
    """Return the columns of :data:`LEARNED` for the controller's current state."""
    L = ctrl.learned
    tf = L.theta_f
    return (float(L.theta_g[0]), float(L.theta_g[1]), float(np.linalg.norm(tf)),
            float(np.max(np.abs(tf))), float(np.min(L.zeta)), float(np.max(L.zeta)),
            float(np.max(np.abs(L.c) / centre_bound)), float(L.kp[0]), float(L.kp[1]),
            float(L.ki[0]), float(L.ki[1]))


def _schedules(base: Theta, noise: tuple[float, float], window: float, duration: float
               ) -> tuple[list[tuple[float, Theta]], list[tuple[float, Disturbance]]]:
    """
    Return :data:`SCHEDULE` over ``duration`` as the loop's theta and disturbance schedules.

    One entry wherever a phase starts or ends and what :func:`_robot` gives changes; the value
    is :func:`_robot`'s in the middle of the span that starts there.
    """
    cuts = sorted({0.0, 1.0} | {ph.start for ph in SCHEDULE} | {ph.end for ph in SCHEDULE})
    theta_s: list[tuple[float, Theta]] = []
    dist_s: list[tuple[float, Disturbance]] = []
    theta, dx = _robot(base, 0.0, window)
    for i in range(int(round(duration / window))):
        for lo, hi in zip(cuts[:-1], cuts[1:]):
            at = i * window + lo * window
            th, d = _robot(base, i * window + 0.5 * (lo + hi) * window, window)
            if th != theta:
                theta_s.append((at, th))
            if d != dx:
                dist_s.append((at, Disturbance(velocity_noise_std=noise, delta_x=d)))
            theta, dx = th, d
    return theta_s, dist_s


def _scenario(cfg_smnac: SmnacConfig, blend: float, base: Theta, noise: tuple[float, float],
              profile: str, period: float, seed: int, duration: float, window: float | None,
              switch_at: float | None,
              sw1_schedule: Sequence[tuple[float, bool]] = ()) -> Scenario:
    """
    Return the soak's scenario for :func:`~smnac_ros.core.loop.simulate` (validated).

    The SMNAC (believing the nominal 2DX) on :class:`SoakPath`, the kinematic controller of
    ``config/kinematic_controller.yaml`` (its ``a`` is point h for the model and the error),
    odometry and commands as ``profile`` says, velocity ``noise``; with ``window``, the
    disturbances of :data:`SCHEDULE` repeated every window.
    """
    kin = kinematic_from_params(load_params('kinematic_controller'))
    theta_s, dist_s = _schedules(base, noise, window, duration) if window else ([], [])
    scn = Scenario(controller='smnac', trajectory=SoakPath(), robot_theta=base,
                   nominal_theta=PIONEER_2DX, a=kin.a, kinematic=kin, duration=duration,
                   control_period=period, switch_at=switch_at, seed=seed,
                   disturbance=Disturbance(velocity_noise_std=noise), smnac=cfg_smnac,
                   blend_time=blend, max_linear_speed=cfg_smnac.max_linear_speed,
                   max_angular_speed=cfg_smnac.max_angular_speed, profile=profile,
                   theta_schedule=theta_s, disturbance_schedule=dist_s,
                   sw1_schedule=sw1_schedule)
    scn.validate()   # a bad configuration raises here, before the run that reports errors
    return scn


class _SoakRecorder:
    """The soak's hook of the loop: error, command and learned state at every step."""

    def __init__(self, n: int, a: float, cfg_smnac: SmnacConfig) -> None:
        self.t = np.empty(n)
        self.err = np.empty(n)
        self.cmd = np.empty((n, 2))
        self.learned = np.empty((n, len(LEARNED)))
        self.a = a
        self.centre_bound = 1.5 * np.array([cfg_smnac.max_linear_speed,
                                            cfg_smnac.max_angular_speed])
        self.done = 0
        self.finite = True

    def __call__(self, step: LoopStep) -> bool:
        """Record instant ``step.k``; return True (end the run) on a non-finite value."""
        k, out, ref, s = step.k, step.out, step.reference, step.model.state
        assert out is not None
        self.t[k] = step.t
        self.err[k] = err = float(distance_error(
            np.array([[ref.x, ref.y]]), np.array([point_h(s.x, s.y, s.psi, self.a)]))[0])
        self.cmd[k] = (out.u1, out.u2)
        self.learned[k] = row = _learned_row(step.controller, self.centre_bound)
        self.done = k + 1
        if not (math.isfinite(out.u1) and math.isfinite(out.u2) and math.isfinite(err)
                and np.all(np.isfinite(row))):
            self.finite = False
        return not self.finite


@dataclass
class SoakResult:
    """The figures of a soak and the verdict of each criterion."""

    config: dict[str, Any]
    steps: int
    wall_time_s: float
    finite: bool
    #: per learned quantity: its min and max over the run, its bounds, within them at every step
    bounds: dict[str, dict[str, Any]]
    #: per window: RMS error (m) and the min/max of each learned quantity
    windows: list[dict[str, Any]]
    #: RMS error of each slice (m), in order
    slice_rms_m: list[float]
    slice_length_s: float
    #: each criterion: its figures and whether it holds
    checks: dict[str, dict[str, Any]]
    #: the exception that ended the run early, if one did
    error: str | None = None
    #: with ``run_soak(keep_records=True)``: the time series ``t``, ``error``, ``learned``
    #: (columns :data:`LEARNED`), ``command`` (not in :meth:`to_dict`)
    records: dict[str, np.ndarray] | None = None

    @property
    def passed(self) -> bool:
        """Whether every criterion holds."""
        return (self.error is None and self.finite
                and all(c['ok'] for c in self.checks.values()))

    def to_dict(self) -> dict[str, Any]:
        """Return the result as a JSON-ready dict."""
        d = asdict(self)
        d.pop('records')
        d['passed'] = self.passed
        return d


def _bounds_of(cfg: SmnacConfig) -> dict[str, tuple[float, float]]:
    """Return the projection bounds of each column of :data:`LEARNED`."""
    w = cfg.weight_max
    return {'g1': (cfg.g_min, cfg.g_max), 'g2': (cfg.g_min, cfg.g_max),
            'weight_norm': (0.0, w * math.sqrt(2 * cfg.neurons)),
            'weight_abs_max': (0.0, w), 'zeta_min': (cfg.zeta_min, cfg.zeta_max),
            'zeta_max': (cfg.zeta_min, cfg.zeta_max), 'centre_ratio': (0.0, 1.0),
            'kp1': (0.0, cfg.kp_max), 'kp2': (0.0, cfg.kp_max),
            'ki1': (0.0, cfg.ki_max), 'ki2': (0.0, cfg.ki_max)}


def run_soak(cfg: SoakConfig | None = None, keep_records: bool = False) -> SoakResult:
    """Run the soak of ``cfg`` (default: one hour) and judge it by ``cfg.criteria``."""
    cfg = cfg or SoakConfig()
    t0 = time.perf_counter()
    scfg, blend = _smnac_setup(cfg.smnac, cfg.noise)
    n = int(round(cfg.duration / cfg.control_period)) + 1
    scn = _scenario(scfg, blend, cfg.base_theta, cfg.noise, cfg.profile, cfg.control_period,
                    cfg.seed, (n - 1) * cfg.control_period, cfg.window, cfg.switch_at)
    rec = _SoakRecorder(n, scn.a, scfg)
    error = None
    try:
        finite = simulate(scn, hook=rec).finite and rec.finite
    except Exception as exc:  # noqa: BLE001 - the run reports a crash instead of raising it
        finite = rec.finite
        error = f'{type(exc).__name__} at t = {rec.done * cfg.control_period:g} s: {exc}'
    done = rec.done
    t, err, learned, cmd = rec.t, rec.err, rec.learned, rec.cmd
    t, err, learned, cmd = t[:done], err[:done], learned[:done], cmd[:done]
    wall = time.perf_counter() - t0
    result = judge(cfg, scfg, t, err, learned, finite, wall, command=cmd)
    result.error = error
    if keep_records:
        result.records = {'t': t, 'error': err, 'learned': learned, 'command': cmd}
    return result


def judge(cfg: SoakConfig, scfg: SmnacConfig, t: np.ndarray, err: np.ndarray,
          learned: np.ndarray, finite: bool = True, wall: float = 0.0,
          command: np.ndarray | None = None) -> SoakResult:
    """
    Tabulate a soak's records and apply ``cfg.criteria``.

    ``t`` (s) and ``err`` (m) per control step, ``learned`` one row of :data:`LEARNED` per
    step, ``scfg`` the SMNAC settings whose bounds apply; with ``command`` (``(N, 2)``) each
    window also gets its largest command step and its chattering (nothing judges them).
    """
    crit = cfg.criteria
    W = cfg.window
    bounds_of = _bounds_of(scfg)
    bounds = {}
    for j, name in enumerate(LEARNED):
        lo, hi = bounds_of[name]
        col = learned[:, j]
        if not len(col):
            bounds[name] = {'min': math.nan, 'max': math.nan, 'lower': lo, 'upper': hi,
                            'ok': True, 'at_bound_fraction': 0.0}
            continue
        # the weights' and centres' lower "bound" 0 is no projection bound: only |.| <= max
        lower_clips = name not in ('weight_norm', 'weight_abs_max', 'centre_ratio')
        pinned = (lower_clips & (np.abs(col - lo) <= 1e-9 * max(1.0, abs(lo)))) | (
            np.abs(col - hi) <= 1e-9 * max(1.0, abs(hi)))
        # a norm of weights all at the bound may round a last bit above it
        tol = 1e-12 * max(1.0, abs(hi))
        bounds[name] = {'min': float(col.min()), 'max': float(col.max()), 'lower': lo,
                        'upper': hi,
                        'ok': bool(np.all(col >= lo - tol) and np.all(col <= hi + tol)),
                        'at_bound_fraction': float(np.mean(pinned))}

    def sel(a: float, b: float) -> np.ndarray:
        return (t >= a - 1e-9) & (t <= b + 1e-9)

    windows = []
    for i in range(cfg.windows):
        s = sel(i * W, (i + 1) * W)
        row: dict[str, Any] = {'start_s': i * W, 'end_s': (i + 1) * W,
                               'rms_error_m': rms(t[s], err[s]) if np.any(s) else math.nan}
        for j, name in enumerate(LEARNED):
            col = learned[s, j]
            row[name] = ((float(col.min()), float(col.max()), float(col[0]), float(col[-1]))
                         if len(col) else (math.nan,) * 4)
        if command is not None and np.count_nonzero(s) > 1:
            d = np.abs(np.diff(command[s], axis=0))
            row['command_step_max'] = [float(v) for v in d.max(axis=0)]
            # total variation of the command per second, as core.metrics.summarize
            row['chattering'] = float(d.sum() / (np.count_nonzero(s) - 1) / cfg.control_period)
        windows.append(row)
    L = cfg.slices_per_window
    slice_len = W / L
    n_slices = cfg.windows * L
    slices = [rms(t[sel(i * slice_len, (i + 1) * slice_len)],
                  err[sel(i * slice_len, (i + 1) * slice_len)]) for i in range(n_slices)]
    slices = [s if math.isfinite(s) else math.inf for s in slices]
    checks: dict[str, dict[str, Any]] = {}
    checks['bounds'] = {'ok': all(b['ok'] for b in bounds.values()),
                        'outside': [k for k, b in bounds.items() if not b['ok']]}
    if len(t) < 2 or t[-1] < cfg.duration - 1e-6:
        ended = f'the run ended at t = {t[-1] if len(t) else 0.0:g} s of {cfg.duration:g} s'
        for name in ('drift', 'bursting', 'error'):
            checks[name] = {'ok': False, 'reason': ended}
        return _result(cfg, scfg, len(t), wall, finite, bounds, windows, slices, slice_len,
                       checks)
    ref, last = windows[1], windows[-1]
    drift: dict[str, Any] = {}
    for name, floor in (('weight_norm', crit.weight_floor), ('g1', crit.g_floor),
                        ('g2', crit.g_floor)):
        r_lo, r_hi = ref[name][:2]
        l_lo, l_hi = last[name][:2]
        hi_band = crit.band * r_hi + floor
        lo_band = r_lo / crit.band - floor
        drift[name] = {'window2': [r_lo, r_hi], 'last': [l_lo, l_hi],
                       'band': [lo_band, hi_band], 'ok': bool(lo_band <= l_lo and l_hi <= hi_band)}
    for name in ('kp1', 'kp2', 'ki1', 'ki2'):
        change_ref = ref[name][3] - ref[name][2]
        change_last = last[name][3] - last[name][2]
        drift[name] = {'change_window2': change_ref, 'change_last': change_last,
                       'at_end': last[name][3],
                       'ok': bool(abs(change_last) <= abs(change_ref) + crit.gain_change_floor)}
    checks['drift'] = {'ok': all(d['ok'] for d in drift.values()), 'quantities': drift}
    after = np.array(slices[L:])
    median = float(np.median(after))
    ref_slices = np.array(slices[L:2 * L])
    phase_ratio = [float(s / ref_slices[i % L]) for i, s in enumerate(after)]
    limit_phase = crit.burst_k * np.tile(ref_slices, cfg.windows - 1) + crit.burst_floor
    limit_median = crit.burst_k_median * median + crit.burst_floor
    worst = int(np.argmax(after / limit_phase))
    checks['bursting'] = {
        'ok': bool(np.all(after <= limit_phase) and np.all(after <= limit_median)),
        'median_slice_rms_m': median, 'max_slice_rms_m': float(after.max()),
        'max_over_median': float(after.max() / median),
        'max_over_same_slice_of_window2': float(max(phase_ratio)),
        'worst_slice': L + worst}
    e_ref, e_last = ref['rms_error_m'], last['rms_error_m']
    checks['error'] = {'window2_rms_m': e_ref, 'last_rms_m': e_last,
                       'ratio': e_last / e_ref if e_ref else math.inf,
                       'ok': bool(e_last <= crit.error_tolerance * e_ref)}
    return _result(cfg, scfg, len(t), wall, finite, bounds, windows, slices, slice_len, checks)


def _result(cfg: SoakConfig, scfg: SmnacConfig, steps: int, wall: float, finite: bool,
            bounds: dict[str, Any], windows: list[dict[str, Any]], slices: list[float],
            slice_len: float, checks: dict[str, Any]) -> SoakResult:
    """Return the SoakResult, its configuration as plain values."""
    conf = {k: v for k, v in asdict(cfg).items() if k not in ('smnac', 'criteria', 'base_theta')}
    conf['base_theta'] = list(cfg.base_theta.as_tuple())
    conf['criteria'] = asdict(cfg.criteria)
    conf['smnac'] = {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(scfg).items()}
    return SoakResult(config=conf, steps=steps, wall_time_s=wall, finite=finite,
                      bounds=bounds, windows=windows, slice_rms_m=slices,
                      slice_length_s=slice_len, checks=checks)


# -- toggles --------------------------------------------------------------------------------


@dataclass(frozen=True)
class ToggleConfig:
    """Sw1 toggled at random: how many times, how often, on what."""

    toggles: int = 1000
    #: most intervals between toggles: uniform over these control steps (blends overlap) ...
    short_steps: tuple[int, int] = (1, 20)
    #: ... and this fraction of them over ``long_steps`` (blends complete, the SMNAC settles)
    long_fraction: float = 0.1
    long_steps: tuple[int, int] = (20, 60)
    #: the robot drives this long before the first toggle (s); the reference runs skip it too
    lead_in: float = 20.0
    #: the reference runs (Sw1 on throughout, off throughout) that give the controllers'
    #: normal step-to-step change: this many path blocks after the lead-in
    reference_blocks: int = 5
    control_period: float = 0.1
    seed: int = 0
    noise: tuple[float, float] = NOISE
    profile: str = 'pioneer2dx_real'
    base_theta: Theta = PIONEER_2DX.loaded(2.0)
    smnac: SmnacConfig | None = None


@dataclass
class ToggleResult:
    """The figures of the toggle run, per channel ``[u (m/s), omega (rad/s)]``."""

    config: dict[str, Any]
    toggles: int
    steps: int
    wall_time_s: float
    error: str | None
    finite: bool
    max_abs_command: list[float]
    limits: list[float]
    blend_time_s: float
    #: largest ``|cmd_k - cmd_k-1|`` at the step of a switch and the step after it
    max_step_at_switch: list[float]
    #: largest step ending inside a blend (or ending it)
    max_step_in_blend: list[float]
    #: largest step within ``blend_time`` after a blend ended
    max_step_after_blend: list[float]
    #: the controllers' normal step-to-step change: largest step of the reference runs
    #: (Sw1 on throughout: the SMNAC; off throughout: the kinematic controller)
    normal_step_smnac: list[float]
    normal_step_kinematic: list[float]
    #: largest ``|y - b|``: the new source against the command its blend started from
    max_gap: list[float]
    #: what the step after a switch would have been without the blend (the kick)
    max_kick_without_blend: list[float]
    #: :func:`switch_step_bound` with the gap at its worst (twice the speed limits) ...
    bound: list[float]
    #: ... and with the largest gap of this run
    bound_observed_gap: list[float]
    #: steps in or after a blend above ``bound``, per channel, and how many such steps
    steps_above_bound: list[int]
    steps_in_or_after_blend: int = 0

    @property
    def passed(self) -> bool:
        """No exception, finite, within the limits, the step at each switch within the bound."""
        return (self.error is None and self.finite
                and all(c <= lim + 1e-12 for c, lim in zip(self.max_abs_command, self.limits))
                and all(s <= b + 1e-9 for s, b in zip(self.max_step_at_switch, self.bound)))

    @property
    def blends_within_bound(self) -> bool:
        """Whether every step in a blend and within ``blend_time`` after it is within the bound."""
        return all(max(i, a) <= b + 1e-9 for i, a, b in
                   zip(self.max_step_in_blend, self.max_step_after_blend, self.bound))

    def to_dict(self) -> dict[str, Any]:
        """Return the result as a JSON-ready dict."""
        d = asdict(self)
        d['passed'] = self.passed
        d['blends_within_bound'] = self.blends_within_bound
        return d


def switch_step_bound(period: float, blend_time: float, gap: Sequence[float],
                      normal_step: Sequence[float]) -> list[float]:
    """
    Return the bound on the command step at a switch, per channel.

    Sw1 blends ``cmd_j = b + r_j (y_j - b)``, ``r_j = (t_j - t_s) / B``, from the command
    ``b`` the robot last got to the new source's output ``y_j``; a switch during a blend
    restarts it from the blended command. So ``cmd_j - cmd_j-1 = (T/B)(y_j - b) + r_j-1 (y_j
    - y_j-1)`` with ``0 <= r_j-1 < 1``, and while the new source changes by no more than its
    normal step ``delta``::

        |cmd_j - cmd_j-1| <= (T / B) max|y - b| + delta

    At the switch's own step ``r = 0`` (the command holds) and at the next ``r_j-1 = 0``: the
    step is ``(T/B) |y - b|`` alone. With both sources within the speed limits ``|y - b|`` is
    at most twice the limit: 0.15 m/s and 0.35 rad/s at T = 0.1 s, B = 1 s, plus ``delta``.
    """
    r = period / blend_time if blend_time > 0.0 else 1.0
    return [r * g + d for g, d in zip(gap, normal_step)]


def _toggle_times(cfg: ToggleConfig) -> list[int]:
    """Return the control steps at which Sw1 toggles (seeded)."""
    rng = np.random.default_rng(cfg.seed)
    k = int(round(cfg.lead_in / cfg.control_period))
    out = []
    for _ in range(cfg.toggles):
        if rng.random() < cfg.long_fraction:
            k += int(rng.integers(cfg.long_steps[0], cfg.long_steps[1] + 1))
        else:
            k += int(rng.integers(cfg.short_steps[0], cfg.short_steps[1] + 1))
        out.append(k)
    return out


def _chan_max(a: np.ndarray) -> list[float]:
    return [float(np.max(a[:, i])) if len(a) else 0.0 for i in range(2)]


def _normal_step(cfg: ToggleConfig, scfg: SmnacConfig, blend: float, on: bool) -> list[float]:
    """Return the largest command step of a run with Sw1 on (or off) throughout."""
    skip = int(round(cfg.lead_in / cfg.control_period))
    n = skip + int(round(cfg.reference_blocks * BLOCK / cfg.control_period)) + 1
    res = simulate(_scenario(scfg, blend, cfg.base_theta, cfg.noise, cfg.profile,
                             cfg.control_period, cfg.seed, (n - 1) * cfg.control_period,
                             window=None, switch_at=0.0 if on else None))
    return _chan_max(np.abs(np.diff(res.cmd[skip:], axis=0)))


class _ToggleRecorder:
    """The toggle run's hook of the loop: command, source, blend state at every step."""

    def __init__(self, n: int, toggles: Sequence[int]) -> None:
        self.at = set(toggles)
        self.cmd = np.full((n, 2), np.nan)
        self.src = np.full((n, 2), np.nan)
        self.start = np.full((n, 2), np.nan)   # b: the command a running blend started from
        self.blending = np.zeros(n, dtype=bool)
        self.switched = np.zeros(n, dtype=bool)
        self.b = (math.nan, math.nan)
        self.last = (0.0, 0.0)                 # what Sw1 sent last (its ``last``)
        self.done = 0

    def __call__(self, step: LoopStep) -> None:
        """Record instant ``step.k`` (Sw1 has switched there if the schedule said so)."""
        k, out = step.k, step.out
        assert out is not None
        if k in self.at:
            self.switched[k] = True
            self.b = self.last                 # a switch blends from the last command
        self.cmd[k] = self.last = (out.u1, out.u2)
        self.src[k] = (out.inner.u1, out.inner.u2) if out.inner is not None else step.x_ref
        self.start[k] = self.b
        self.blending[k] = out.blending
        self.done = k + 1


def run_toggles(cfg: ToggleConfig | None = None) -> ToggleResult:
    """
    Drive the soak's path and toggle Sw1 at ``cfg.toggles`` random steps; never raises.

    An exception inside the loop ends the run and is reported in ``error``.
    """
    cfg = cfg or ToggleConfig()
    t0 = time.perf_counter()
    scfg, blend = _smnac_setup(cfg.smnac, cfg.noise)
    toggles = _toggle_times(cfg)
    after_steps = int(round(blend / cfg.control_period))
    n = toggles[-1] + 2 * after_steps + 2
    # Sw1 starts off: the first toggle puts it on, the next off, and so on
    schedule = [(k * cfg.control_period, i % 2 == 0) for i, k in enumerate(toggles)]
    scn = _scenario(scfg, blend, cfg.base_theta, cfg.noise, cfg.profile, cfg.control_period,
                    cfg.seed, (n - 1) * cfg.control_period, window=None, switch_at=None,
                    sw1_schedule=schedule)
    rec = _ToggleRecorder(n, toggles)
    error = None
    try:
        simulate(scn, hook=rec)
    except Exception as exc:  # noqa: BLE001 - the run reports a crash instead of raising it
        error = f'{type(exc).__name__} at step {rec.done}: {exc}'
    done = rec.done
    cmd, src, start = rec.cmd, rec.src, rec.start
    blending, switched = rec.blending, rec.switched
    cmd, src, start = cmd[:done], src[:done], start[:done]
    blending, switched = blending[:done], switched[:done]
    finite = bool(np.all(np.isfinite(cmd)))
    d = np.abs(np.diff(cmd, axis=0))              # d[j - 1]: the step ending at sample j
    at_switch = switched[1:] | switched[:-1]      # the switch's step and the one after
    in_blend = blending[1:] | switched[1:] | blending[:-1]
    # samples since the last one inside a blend
    idx = np.arange(done)
    last_in = np.maximum.accumulate(np.where(blending | switched, idx, -10 ** 9))
    after = ~in_blend & (idx[1:] - last_in[1:] <= after_steps)
    kick = np.abs(src[1:] - cmd[:-1])[switched[1:]]
    gaps = _chan_max(np.abs(src[1:] - start[1:])[in_blend])
    normal_on = _normal_step(cfg, scfg, blend, on=True)
    normal_off = _normal_step(cfg, scfg, blend, on=False)
    normal = [max(a, c) for a, c in zip(normal_on, normal_off)]
    limits = [scfg.max_linear_speed, scfg.max_angular_speed]
    bound = switch_step_bound(cfg.control_period, blend, [2.0 * v for v in limits], normal)
    near = d[in_blend | after]
    conf = {k: v for k, v in asdict(cfg).items() if k not in ('smnac', 'base_theta')}
    conf['base_theta'] = list(cfg.base_theta.as_tuple())
    return ToggleResult(
        config=conf, toggles=int(np.count_nonzero(switched)), steps=done,
        wall_time_s=time.perf_counter() - t0, error=error, finite=finite,
        max_abs_command=_chan_max(np.abs(cmd)), limits=limits, blend_time_s=blend,
        max_step_at_switch=_chan_max(d[at_switch]), max_step_in_blend=_chan_max(d[in_blend]),
        max_step_after_blend=_chan_max(d[after]), normal_step_smnac=normal_on,
        normal_step_kinematic=normal_off, max_gap=gaps,
        max_kick_without_blend=_chan_max(kick), bound=bound,
        bound_observed_gap=switch_step_bound(cfg.control_period, blend, gaps, normal),
        steps_above_bound=[int(np.count_nonzero(near[:, i] > bound[i] + 1e-9))
                           for i in range(2)],
        steps_in_or_after_blend=len(near))


# -- report ---------------------------------------------------------------------------------


def _mm(v: float) -> str:
    return f'{1000.0 * v:.2f}'


def format_report(soak: SoakResult, toggles: ToggleResult, command: str = 'smnac bench soak',
                  wall: float | None = None) -> str:
    """Return the Markdown report of a soak and a toggle run."""
    c = soak.config
    W = c['window']
    unit = 'min' if W >= 60.0 else 's'
    scale = 60.0 if unit == 'min' else 1.0

    def span(a: float, b: float) -> str:
        return f'{a / scale:g}-{b / scale:g} {unit}'

    ok = {True: 'yes', False: '**NO**'}
    lines = [f'# Soak and Sw1 toggles (`{command}`)', '']
    if wall is not None:
        lines.append(f'Wall time {wall:.0f} s (soak {soak.wall_time_s:.0f} s for '
                     f'{soak.steps} control steps, toggles {toggles.wall_time_s:.0f} s).')
        lines.append('')
    lines += [
        f'**Soak**: {c["duration"] / 3600:g} h of sim time at a {c["control_period"]:g} s '
        f'control period, seed {c["seed"]}. The SMNAC has the package defaults '
        f'(config/smnac_controller.yaml, adaptation: {c["smnac"]["adaptation"]}) and is told '
        f'the odometry noise ({c["noise"][0]:g} m/s, {c["noise"][1]:g} rad/s std). The robot: '
        f'a 2DX with a payload (theta1, theta2 x2), its odometry quantised as the '
        f'`{c["profile"]}` profile says (1 mm, 2 pi/4096 rad, 1 mm/s, 1 mm/s over the 0.33 m '
        f'track) and its commands 30 ms late. Sw1 goes on at {c["switch_at"]:g} s. Path '
        f'(`SoakPath`): two laps every {BLOCK:g} s of a figure eight (Eq. 57) that turns into '
        'the ellipse and back, at 1.6-3.7 times the pace of Eq. 57 (up to 0.5 m/s), smooth '
        f'throughout. Every {span(0, W).split("-")[1]} window repeats the disturbances:', '']
    for ph in SCHEDULE:
        lines.append(f'- {ph.name}: {span(ph.start * W, ph.end * W)} of each window')
    cr = c['criteria']
    lines += [
        '', f'Criteria (window 2 = {span(W, 2 * W)} is the reference, the last window '
        f'{span(c["duration"] - W, c["duration"])} is judged; a slice is a tenth of a window, '
        f'{soak.slice_length_s:g} s):', '',
        '- bounds: every learned quantity within its projection bound at every control step;',
        f'- drift: the weight norm and each g^ over the last window within [min / {cr["band"]:g}'
        f' - floor, {cr["band"]:g} max + floor] of their range over window 2 (floors '
        f'{cr["weight_floor"]:g} and {cr["g_floor"]:g}); each PI gain (Eq. 53: kP only grows, '
        f'kI either way) changes over the last window by at most as much as over window 2 + '
        f'{cr["gain_change_floor"]:g};',
        f'- bursting: every slice after the first window has an RMS error <= {cr["burst_k"]:g}'
        f' x the same slice of window 2 (same path, same disturbance) + '
        f'{_mm(cr["burst_floor"])} mm, and <= {cr["burst_k_median"]:g} x the median slice + '
        'that floor;',
        f'- error: RMS of the last window <= {cr["error_tolerance"]:g} x that of window 2 (the '
        'noise sets a floor under both, so a tie must pass).', '',
        '## Verdict', '', '| criterion | holds | figures |', '|---|---|---|']
    ch = soak.checks
    figures = {'bounds': f'outside: {ch["bounds"]["outside"] or "none"}'}
    if 'reason' in ch['drift']:
        figures.update({k: ch[k]['reason'] for k in ('drift', 'bursting', 'error')})
    else:
        b = ch['bursting']
        e = ch['error']
        dq = ch['drift']['quantities']
        figures['drift'] = '; '.join(
            f'{k} last [{v["last"][0]:.3g}, {v["last"][1]:.3g}] in band [{v["band"][0]:.3g}, '
            f'{v["band"][1]:.3g}]' for k, v in dq.items() if 'band' in v) + '; ' + '; '.join(
            f'{k} {v["change_last"]:+.3g} (window 2: {v["change_window2"]:+.3g})'
            for k, v in dq.items() if 'band' not in v)
        figures['bursting'] = (
            f'worst slice {b["max_over_same_slice_of_window2"]:.2f} x its twin in window 2; '
            f'max slice {_mm(b["max_slice_rms_m"])} mm = {b["max_over_median"]:.2f} x the '
            f'median {_mm(b["median_slice_rms_m"])} mm')
        figures['error'] = (f'last {_mm(e["last_rms_m"])} mm vs window 2 '
                            f'{_mm(e["window2_rms_m"])} mm: x{e["ratio"]:.3f}')
    lines += [f'| {k} | {ok[ch[k]["ok"]]} | {figures[k]} |'
              for k in ('bounds', 'drift', 'bursting', 'error')]
    lines += [
        f'| finite, no exception | {ok[soak.finite and soak.error is None]} | {soak.steps} '
        f'steps{"; " + soak.error if soak.error else ""} |', '',
        '## Learned quantities vs their bounds (whole run)', '',
        '| quantity | min | max | bounds | time at a bound |', '|---|---|---|---|---|']
    names = {'g1': 'g^ u', 'g2': 'g^ omega', 'weight_norm': '\\|theta_f\\| (Frobenius)',
             'weight_abs_max': 'max \\|theta_f,ij\\|', 'zeta_min': 'smallest spread',
             'zeta_max': 'largest spread', 'centre_ratio': 'max \\|c\\| / (1.5 x limit)',
             'kp1': 'kP u', 'kp2': 'kP omega', 'ki1': 'kI u', 'ki2': 'kI omega'}
    for k, v in soak.bounds.items():
        lines.append(f'| {names[k]} | {v["min"]:.4g} | {v["max"]:.4g} | '
                     f'[{v["lower"]:.4g}, {v["upper"]:.4g}] | '
                     f'{100.0 * v["at_bound_fraction"]:.2g} % |')
    lines += ['', '## Per window', '',
              '| window | RMS error (mm) | g^ u | g^ omega | \\|theta_f\\| | kP u, omega | '
              'kI u, omega | largest step u, omega | chattering |',
              '|---|---|---|---|---|---|---|---|---|']
    for w in soak.windows:
        step = w.get('command_step_max')
        lines.append(
            f'| {span(w["start_s"], w["end_s"])} | {_mm(w["rms_error_m"])} | '
            f'{w["g1"][0]:.3f}-{w["g1"][1]:.3f} | {w["g2"][0]:.3f}-{w["g2"][1]:.3f} | '
            f'{w["weight_norm"][0]:.3f}-{w["weight_norm"][1]:.3f} | '
            f'{w["kp1"][3]:.3f}, {w["kp2"][3]:.3f} | {w["ki1"][3]:.3f}, {w["ki2"][3]:.3f} | '
            + (f'{step[0]:.3f}, {step[1]:.3f} | {w["chattering"]:.3f} |' if step else '- | - |'))
    L = c['slices_per_window']
    lines += ['', 'kP, kI at the end of each window; the largest command step (m/s, rad/s per '
              f'{c["control_period"]:g} s) and the chattering (time mean of |du1/dt| + |du2/dt|) '
              'are not judged. RMS error (mm) per slice of '
              f'{soak.slice_length_s:g} s, one row per window:', '',
              '| window | ' + ' | '.join(str(i + 1) for i in range(L)) + ' |',
              '|---' * (L + 1) + '|']
    for i in range(len(soak.windows)):
        row = soak.slice_rms_m[i * L:(i + 1) * L]
        lines.append(f'| {i + 1} | ' + ' | '.join(_mm(s) for s in row) + ' |')
    tg = toggles
    tc = tg.config
    lines += [
        '', '## Sw1 toggled at random', '',
        f'{tg.toggles} toggles (seed {tc["seed"]}) over {tg.steps} control steps of '
        f'{tc["control_period"]:g} s on the same path, robot and sensors (no disturbance '
        f'schedule), after {tc["lead_in"]:g} s of kinematic control; intervals uniform over '
        f'{tc["short_steps"][0]}-{tc["short_steps"][1]} steps, {100 * tc["long_fraction"]:g} % '
        f'over {tc["long_steps"][0]}-{tc["long_steps"][1]}, so most blends '
        f'({tg.blend_time_s:g} s) overlap. Exception: {tg.error or "none"}; finite: '
        f'{ok[tg.finite]}. The normal steps come from two runs of {tc["reference_blocks"]} '
        f'blocks on the same path with Sw1 on (SMNAC) and off (kinematic) throughout.', '',
        '| per channel | u (m/s) | omega (rad/s) |', '|---|---|---|']
    rows = (('largest \\|command\\| (limit)', tg.max_abs_command, tg.limits),
            ('**largest step at a switch** (its step and the next)', tg.max_step_at_switch,
             None),
            ('**bound**: (T/B) 2 x limit + normal step', tg.bound, None),
            ('bound with the largest gap of this run', tg.bound_observed_gap, None),
            ('normal step, SMNAC (Sw1 on throughout)', tg.normal_step_smnac, None),
            ('normal step, kinematic (Sw1 off throughout)', tg.normal_step_kinematic, None),
            ('largest gap \\|new source - blend start\\|', tg.max_gap, None),
            ('kick without the blend (new source at once)', tg.max_kick_without_blend, None),
            ('largest step inside a blend', tg.max_step_in_blend, None),
            (f'largest step within {tg.blend_time_s:g} s after a blend', tg.max_step_after_blend,
             None),
            (f'steps in or after a blend above the bound (of {tg.steps_in_or_after_blend})',
             tg.steps_above_bound, None))
    for label, vals, lim in rows:
        cells = [(f'{v:.4f}' if isinstance(v, float) else str(v))
                 + (f' ({lim[i]:g})' if lim else '') for i, v in enumerate(vals)]
        lines.append(f'| {label} | {cells[0]} | {cells[1]} |')
    lines += ['', f'Step at every switch within the bound: {ok[tg.passed]}. Every step in and '
              f'after the blends within it: {ok[tg.blends_within_bound]}. The bound '
              '(`switch_step_bound`): Sw1 moves the command by T/B of the gap between the new '
              'source and the command its blend started from per step, plus what the new source '
              'itself changes; at the switch and the step after it, only the first term.', '']
    return '\n'.join(lines)
