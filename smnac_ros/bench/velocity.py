"""
``smnac bench velocity``: what the SMNAC is worth as a dynamic layer under a velocity source.

Issue 21: under Nav2, a teleop node or a smoother the SMNAC's job is to make the base realise
the commanded velocities. :func:`run_held` is the offline loop of smnac_controller's
``velocity_source: twist`` (no middleware): the source (:mod:`smnac_ros.bench.
velocity_sources`) publishes at its own rate, at a phase of its own, reading the newest
odometry; the odometry comes at the robot's rate (every ``odom_period``, 10 Hz, the profile's);
at each odometry sample the newest source reference goes through
:class:`~smnac_ros.core.held_reference.HeldReference`, and :class:`~smnac_ros.core.switch.Sw1`
sends its ``raw`` (Sw1 off: the base alone, what the node publishes without the SMNAC) or the
SMNAC's command tracking its ``shaped`` copy (Sw1 on); the drive and the plant of
:mod:`smnac_ros.core.loop` (:func:`~smnac_ros.core.plants.make_plant`, :class:`~smnac_ros.core.
drive.Drive`, :func:`~smnac_ros.core.loop.make_controller`) execute it. The plant is stepped
between all events (odometry, publications, a 100 Hz metric grid), so a lag between samples
counts.

Per robot and source three runs, same source, same seed: ``alone`` (Sw1 never on),
``smnac`` (adapting: Sw1 off for the warm-up, :func:`warmup`, while the SMNAC observes and
learns from the base driven by the raw reference, ``learn_while_off``; Sw1 on at its end) and
``frozen`` (the same SMNAC frozen at its nominal start, ``adapt`` false, Sw1 on at the same
time). Measured over ``[warm-up + 1 s blend, end]``: the RMS of u - u_ref and omega - omega_ref
(u_ref the source's raw reference, the newest published), the lag (the delay in [0, 1] s
maximising the cross-correlation of x with x_ref), on holds of the raw reference after a change
(a key press, a smoother's set-point): the time to 63 % and the overshoot beyond the commanded
value, and the commands beyond the speed limits.

Targets (issue 21): Sw1 on <= 0.5 x the base alone's RMS on every robot that differs from the
nominal model, never worse where it is exact, no overshoot beyond the base alone's, no command
beyond the limits (:func:`target_misses`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
from typing import Any, Callable, NamedTuple, Sequence

import numpy as np

from smnac_ros.bench.pool import run_in_order
from smnac_ros.bench.scenarios import PIONEER_ACCEL, Robot, TOLD_LIMITS
from smnac_ros.bench.velocity_sources import make_source, Odometry, SOURCES
from smnac_ros.core.config import load_params, smnac_config
from smnac_ros.core.drive import Drive, PROFILES, quantize_odometry, Resolution
from smnac_ros.core.held_reference import Shaping
from smnac_ros.core.held_source import HeldSource
from smnac_ros.core.loop import make_controller, profile_resolution, Scenario
from smnac_ros.core.model import Disturbance, PIONEER_2DX, Theta
from smnac_ros.core.plants import make_plant
from smnac_ros.core.smnac import SmnacConfig
from smnac_ros.core.stamps import NS, to_ns
from smnac_ros.core.switch import Sw1

__all__ = ['Base', 'BASES', 'MUJOCO_BASES', 'HeldRun', 'RUNS', 'TAU_GRID', 'TUNING_PAIRS',
           'DEFAULT_TAU', 'GUARD_OFF', 'BOUND', 'Deadbeat', 'run_held', 'measure', 'run_case',
           'cases', 'run_matrix', 'tune', 'within_reach', 'target_misses', 'format_report',
           'warmup']

#: the shaping time constants tried (s), and the one the node runs with (its default,
#: config/smnac_controller.yaml: what this bench's tuning chose)
TAU_GRID = (0.0, 0.1, 0.2, 0.3, 0.4)
DEFAULT_TAU = float(load_params('smnac_controller')['reference_time_constant'])
#: the SMNAC settings of the report's second table and tuning: the oscillation guard off
GUARD_OFF: dict[str, Any] = {'oscillation_guard': 0.0}
#: the columns: base alone, SMNAC adapting, SMNAC frozen at its nominal start
RUNS = ('alone', 'smnac', 'frozen')
#: ... and the bound (:class:`Deadbeat`, the true theta), on the robots with a theta
BOUND = 'bound'
#: RMS floors below which a channel's ratio is not judged (m/s, rad/s): no error to halve
FLOOR = (0.002, 0.005)
#: a hold of the raw reference counts as a step when it lasts this long (s) and moved this
#: far (m/s, rad/s) from the previous hold
HOLD_MIN = 1.0
STEP_MIN = (0.05, 0.1)
#: slack of the overshoot target: percentage points of the step
OVERSHOOT_SLACK = 1.0


@dataclass(frozen=True)
class Base:
    """A robot under the source: a :class:`~smnac_ros.bench.scenarios.Robot` and its profile."""

    robot: Robot
    profile: str = 'ideal'

    @property
    def name(self) -> str:
        """Return the robot's name."""
        return self.robot.name

    def exact(self) -> bool:
        """Whether the SMNAC's nominal model is exact here (the 2DX, ideal link, no ramp)."""
        return self.profile == 'ideal' and self.robot.ends_nominal(PIONEER_2DX)


def _robot(name: str, theta: Any, note: str, **kw: Any) -> Robot:
    return Robot(name, theta, note=note, **kw)


#: the robots of the default table
BASES: dict[str, Base] = {b.name: b for b in (
    Base(_robot('nominal', PIONEER_2DX, 'the 2DX the SMNAC believes: its model exact')),
    Base(_robot('loaded', PIONEER_2DX.loaded(2.0), '2DX with a payload: theta1, theta2 x2')),
    Base(_robot('heavy', PIONEER_2DX.loaded(3.5), '2DX with a heavy payload: x3.5')),
    Base(_robot('real', PIONEER_2DX, 'the 2DX under the real-robot profile pioneer2dx_real '
                '(odometry in mm, 1/4096 turn, mm/s; commands 30 ms late)'),
         'pioneer2dx_real'),
    Base(_robot('real-loaded', PIONEER_2DX.loaded(2.0), 'the loaded 2DX (x2) under '
                'pioneer2dx_real'), 'pioneer2dx_real'),
    Base(_robot('wheelbase', None, 'core.wheelbase (not Eq. 2): 9 kg chassis, PI wheel loops, '
                '0.4 N m torque limit, no firmware ramp', plant='wheelbase')),
    Base(_robot('wheelbase+ramp', None, 'the wheelbase behind the Pioneer firmware ramp '
                '(0.3 m/s^2, 100 deg/s^2), the SMNAC told the limits', plant='wheelbase',
                accel_limits=PIONEER_ACCEL, told=TOLD_LIMITS)),
)}

_MJ: dict[str, Any] = {'plant': 'mujoco', 'noise': (0.0045, 0.008)}
#: the MuJoCo robots (``--plant mujoco``): P-only wheel loops (the speed droops, 2DX-like) and
#: soft PI loops, each behind the firmware ramp inside the plant, told its limits
MUJOCO_BASES: dict[str, Base] = {b.name: b for b in (
    Base(_robot('mj-p', None, 'MuJoCo base, P-only wheel loops, firmware ramp inside, noise '
                '0.0045 m/s, 0.008 rad/s, the SMNAC told the limits', **_MJ,
                plant_options=(('kp', 0.08), ('ki', 0.0)), told=TOLD_LIMITS)),
    Base(_robot('mj-soft', None, 'MuJoCo base, soft PI wheel loops (29 % overshoot), ramp '
                'inside, told the limits', **_MJ, plant_options=(('kp', 0.15), ('ki', 0.5)),
                told=TOLD_LIMITS)),
)}

#: (robot, source) pairs the shaping time constant was tuned on; the others are held out
TUNING_PAIRS = (('loaded', 'teleop'), ('heavy', 'follower'), ('nominal', 'ramp'),
                ('real-loaded', 'ramp'))


def warmup(source: str) -> tuple[float, float]:
    """Return ``(Sw1 on time, run length)`` of ``source``: one cycle off, two measured."""
    if source.startswith('follower'):
        return 29.0, 90.0
    cycle = make_source(source).cycle  # type: ignore[attr-defined]
    return cycle - 1.0, 3.0 * cycle


@dataclass
class HeldRun:
    """A run's samples: the 100 Hz grid and the commands at the odometry instants."""

    #: t, u, omega (the plant's true velocities), u_ref, omega_ref (the newest raw reference)
    grid: np.ndarray
    #: t, u1, u2 (the command sent), Sw1 on, raw u, raw omega, the u, omega Sw1 stepped
    cmd: np.ndarray
    limits: tuple[float, float]
    switch_at: float | None
    extra: dict[str, Any] = field(default_factory=dict)


class _Command(NamedTuple):
    u1: float
    u2: float


class Deadbeat:
    """
    The bound of a layer that knows the robot: one-step deadbeat on Eq. 2 with the true theta.

    At each odometry sample the command (within the speed limits) that brings the model's
    velocities exactly to the reference one period later, the coupling terms frozen over the
    period. Not an SMNAC: what any dynamic layer on the same odometry samples, limits and
    reference could at best do (it ignores the profile's command delay and quantisation).
    """

    def __init__(self, theta: Theta, period: float, limits: tuple[float, float]) -> None:
        """Know ``theta``, the odometry ``period`` (s) and the speed ``limits``."""
        self.theta = theta.as_tuple()
        self.period = float(period)
        self.limit = limits

    def update(self, t: float, x: tuple[float, float], x_ref: tuple[float, float],
               applied: Any = None) -> _Command:
        """Return the deadbeat command for the reference ``x_ref`` from ``x``."""
        t1, t2, t3, t4, t5, t6 = self.theta
        u0, w0 = x
        T = self.period
        out = []
        # u' = (c1 + t3 w^2 - t4 u) / t1;  w' = (c2 - (t5 u + t6) w) / t2
        for r, x0, mass, damp, extra in ((x_ref[0], u0, t1, t4, t3 * w0 * w0),
                                         (x_ref[1], w0, t2, t5 * u0 + t6, 0.0)):
            decay = math.exp(-damp * T / mass) if damp > 0.0 else 1.0
            if damp > 0.0 and decay < 1.0:
                steady = (r - x0 * decay) / (1.0 - decay)
                out.append(damp * steady - extra)
            else:
                out.append(mass * (r - x0) / T - extra)
        lu, lw = self.limit
        return _Command(max(-lu, min(lu, out[0])), max(-lw, min(lw, out[1])))


def _scenario(base: Base, cfg: SmnacConfig, duration: float, odom_period: float,
              seed: int) -> Scenario:
    r = base.robot
    kw: dict[str, Any] = {}
    if r.plant != 'model':
        kw['plant'] = r.plant
    if r.plant_options:
        kw['plant_options'] = dict(r.plant_options)
    return Scenario(controller='smnac', robot_theta=r.theta or PIONEER_2DX, duration=duration,
                    control_period=odom_period, switch_at=None, smnac=cfg, seed=seed,
                    profile=base.profile, accel_limits=r.accel_limits,
                    disturbance=Disturbance(velocity_noise_std=r.noise), **kw)


def run_held(base: Base, source: str, duration: float, switch_at: float | None,
             cfg: SmnacConfig, shaping: Shaping | None = None, adapt: bool = True,
             odom_period: float = 0.1, metric_period: float = 0.01, phase: float = 0.37,
             seed: int = 1, oracle: bool = False) -> HeldRun:
    """
    Run ``source`` driving ``base`` through the held reference for ``duration`` s.

    ``switch_at``: Sw1 on at the first odometry sample at or after it (None: never, the base
    alone). ``phase``: the source's first publication at ``phase`` of its period (the source
    and the odometry are not synchronised). ``shaping``: the held reference's time constant
    (default :data:`DEFAULT_TAU`); its acceleration limits are the SMNAC's
    ``max_linear_acceleration`` and ``max_angular_acceleration``, as smnac_controller sets
    them. ``oracle``: Sw1 switches to :class:`Deadbeat` (the true theta, the raw reference)
    instead of the SMNAC (a robot with a theta only). Raises what the controllers raise.
    """
    shaping = shaping or Shaping(DEFAULT_TAU)
    # told the odometry noise and what the robot's row says, as bench tracking does
    cfg = replace(cfg, velocity_noise=base.robot.noise, **dict(base.robot.told))
    # as smnac_controller shapes it: within the SMNAC's acceleration limits (0: none)
    shaping = replace(shaping, accel_limits=(cfg.max_linear_acceleration,
                                             cfg.max_angular_acceleration))
    scn = _scenario(base, cfg, duration, odom_period, seed)
    scn.validate()
    model = make_plant(scn)
    if oracle:
        if base.robot.theta is None:
            raise ValueError(f'{base.name} has no theta: no deadbeat bound')
        dyn: Any = Deadbeat(base.robot.theta, odom_period,
                            (cfg.max_linear_speed, cfg.max_angular_speed))
    else:
        dyn = make_controller('smnac' if switch_at is not None else 'kinematic',
                              scn.nominal_theta, cfg, adapt, backend=scn.backend)
    sw1 = Sw1(dyn, scn.blend_time, on=False)
    src = make_source(source)
    src.reset()
    held = HeldSource(shaping)
    res = profile_resolution(scn.profile)
    quantised = res != Resolution()
    delay = PROFILES[scn.profile]['transport_delay']
    drive = (Drive(delay, cmd_timeout=max(0.5, 3.0 * odom_period),
                   accel_limits=scn.accel_limits)
             if delay > 0.0 or scn.accel_limits is not None else None)
    T_ns, S_ns, M_ns = to_ns(odom_period), to_ns(src.period), to_ns(metric_period)
    end_ns = to_ns(duration)
    next_odom, next_src, next_met = 0, to_ns(phase * src.period), 0
    t_ns = 0
    cmd = (0.0, 0.0)
    odom: Odometry | None = None
    raw = (0.0, 0.0)
    grid: list[tuple[float, ...]] = []
    rows: list[tuple[float, ...]] = []
    switched = False
    while True:
        t_next = min(next_odom, next_src, next_met)
        if t_next > end_ns:
            break
        if t_next > t_ns:
            if drive is not None:
                drive.advance(model, t_ns, t_next)
            else:
                model.step(cmd[0], cmd[1], (t_next - t_ns) / NS)
            t_ns = t_next
        t = t_ns / NS
        if t_ns == next_met:
            s = model.state
            grid.append((t, s.u, s.omega, raw[0], raw[1]))
            next_met += M_ns
        if t_ns == next_odom:
            m = model.measure()
            if quantised:
                m = quantize_odometry(m, res)
            odom = Odometry(m.x, m.y, m.psi, m.u, m.omega)
            if switch_at is not None and not switched and t >= switch_at - 1e-9:
                sw1.set(True, t)
                switched = True
            # as smnac_controller picks it: the source's own while the base is alone, else
            # the shaped one (the deadbeat bound takes the source's own)
            h = held.step(t_ns, (m.u, m.omega), oracle or sw1.base_alone(t))
            if h is not None:
                track, own = h
                out = sw1.step(t, (m.u, m.omega), track)
                cmd = (out.u1, out.u2)
                rows.append((t, cmd[0], cmd[1], float(sw1.on), *own, *track))
                if drive is not None:
                    drive.command(t_ns, *cmd)
            next_odom += T_ns
        if t_ns == next_src:
            raw = src.reference(t, odom)
            held.receive(raw)
            next_src += S_ns
    limits = (cfg.max_linear_speed, cfg.max_angular_speed)
    extra: dict[str, Any] = {}
    if switch_at is not None and not oracle:  # how often the SMNAC's guard backed off
        st = dyn.state
        extra = {'backoffs': [float(v) for v in st['backoffs']],
                 'latched': [bool(v) for v in st['latched']]}
    return HeldRun(np.array(grid), np.array(rows), limits, switch_at, extra)


def _xcorr_lag(ref: np.ndarray, x: np.ndarray, dt: float, max_lag: float = 1.0) -> float | None:
    """Return the delay in [0, max_lag] s maximising the correlation of ref(t) with x(t + d)."""
    r = ref - ref.mean()
    if float(np.dot(r, r)) <= 1e-12:
        return None
    y = x - x.mean()
    best, best_d = -math.inf, 0
    for d in range(0, int(round(max_lag / dt)) + 1):
        a, b = r[:len(r) - d], y[d:]
        den = math.sqrt(float(np.dot(a, a)) * float(np.dot(b, b)))
        c = float(np.dot(a, b)) / den if den > 0.0 else -math.inf
        if c > best:
            best, best_d = c, d
    return best_d * dt


def _holds(t: np.ndarray, ref: np.ndarray) -> list[tuple[int, int]]:
    """Return ``(start, end)`` index ranges where ``ref`` is constant for >= HOLD_MIN s."""
    out = []
    start = 0
    n = len(ref)
    for i in range(1, n + 1):
        if i == n or abs(ref[i] - ref[start]) > 1e-9:
            if t[i - 1] - t[start] >= HOLD_MIN - 1e-9:
                out.append((start, i))
            start = i
    return out


def _steps(t: np.ndarray, x: np.ndarray, ref: np.ndarray, step_min: float
           ) -> list[dict[str, float]]:
    """
    Return each step of ``ref``: a hold after a change of at least ``step_min``.

    For each: its size, the time to 63 % (from the last sample of the previous hold, i.e.
    where the reference starts moving, to where x has covered 63 % of the way from its value
    then to the new value), the overshoot beyond the new value (in x's unit, >= 0) and that in
    % of the step.
    """
    holds = _holds(t, ref)
    out = []
    for (p0, p1), (h0, h1) in zip(holds, holds[1:]):
        target, before = float(ref[h0]), float(ref[p1 - 1])
        delta = target - before
        if abs(delta) < step_min:
            continue
        sign = 1.0 if delta > 0 else -1.0
        start = p1 - 1
        x0 = float(x[start])
        seg = slice(start, h1)
        way = (x[seg] - x0) * sign
        need = 0.63 * (target - x0) * sign
        hit = np.nonzero(way >= need)[0] if need > 0 else np.array([0])
        t63 = float(t[start + hit[0]] - t[start]) if len(hit) else math.inf
        over = max(0.0, float(np.max((x[h0:h1] - target) * sign)))
        out.append({'t': float(t[start]), 'step': delta, 't63_s': t63, 'overshoot': over,
                    'overshoot_pct': 100.0 * over / abs(delta)})
    return out


def measure(run: HeldRun, start: float) -> dict[str, Any]:
    """Return the run's figures over ``[start, end]`` (module doc), per channel ``u``, ``w``."""
    g = run.grid
    sel = g[:, 0] >= start - 1e-9
    t = g[sel, 0]
    dt = float(np.median(np.diff(g[:, 0])))
    out: dict[str, Any] = {'window_s': [float(t[0]), float(t[-1])]}
    for ch, (xi, ri) in {'u': (1, 3), 'w': (2, 4)}.items():
        x, ref = g[sel, xi], g[sel, ri]
        steps = _steps(t, x, ref, STEP_MIN[0 if ch == 'u' else 1])
        fin = [s['t63_s'] for s in steps if math.isfinite(s['t63_s'])]
        out[ch] = {
            'rms': float(np.sqrt(np.mean((x - ref) ** 2))),
            'lag_s': _xcorr_lag(ref, x, dt),
            'steps': len(steps),
            't63_s': float(np.median(fin)) if fin else None,
            'unreached': len(steps) - len(fin),
            'overshoot': max((s['overshoot'] for s in steps), default=None),
            'overshoot_pct': max((s['overshoot_pct'] for s in steps), default=None),
        }
    c = run.cmd
    lu, lw = run.limits
    beyond = (np.abs(c[:, 1]) > lu + 1e-12) | (np.abs(c[:, 2]) > lw + 1e-12)
    out['beyond_limits'] = int(np.count_nonzero(beyond))
    out['commands'] = int(len(c))
    out['finite'] = bool(np.all(np.isfinite(g)) and np.all(np.isfinite(c)))
    return out


def _default_cfg() -> SmnacConfig:
    return smnac_config(load_params('smnac_controller'))


def run_case(base: Base, source: str, tau: float = DEFAULT_TAU,
             cfg: SmnacConfig | None = None, runs: Sequence[str] = RUNS,
             quick: bool = False, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """
    Run ``runs`` of ``base`` under ``source`` with shaping ``tau``; return the table's row.

    ``quick``: one measured cycle instead of two. ``overrides``: SMNAC settings changed from
    the package defaults (e.g. ``oscillation_guard``: 0), said in the row.
    """
    cfg = replace(cfg or _default_cfg(), **(overrides or {}))
    on, duration = warmup(source)
    if quick:
        duration = on + 1.0 + (duration - on - 1.0) / 2.0
    start = on + 1.0  # Sw1's blend over
    row: dict[str, Any] = {'case': f'{base.name}/{source}', 'robot': base.name,
                           'source': source, 'tau': tau, 'switch_at_s': on,
                           'duration_s': duration, 'exact': base.exact(),
                           'overrides': dict(overrides or {})}
    todo = list(runs)
    if runs == RUNS and base.robot.theta is not None and not overrides:
        todo.append(BOUND)
    for name in todo:
        run = run_held(base, source, duration, None if name == 'alone' else on, cfg,
                       Shaping(tau), adapt=(name != 'frozen'), oracle=(name == BOUND))
        row[name] = measure(run, start)
        row[name]['guard_backoffs'] = int(sum(run.extra.get('backoffs', (0.0, 0.0))))
    for name in ('smnac', 'frozen', BOUND):
        for ch in ('u', 'w'):
            a = row.get('alone', {}).get(ch, {}).get('rms')
            s = row.get(name, {}).get(ch, {}).get('rms')
            row[f'{name}/alone_{ch}'] = (s / a) if (a and s is not None) else None
    return row


def cases(quick: bool = False, plant: str = 'default') -> list[tuple[Base, str]]:
    """
    Return the ``(robot, source)`` pairs of the table.

    ``plant``: ``default`` (:data:`BASES`), ``mujoco`` (:data:`MUJOCO_BASES`) or ``all``.
    ``quick``: the loaded and nominal robots under teleop and the ramp, the wheelbase under
    teleop.
    """
    if plant not in ('default', 'mujoco', 'all'):
        raise ValueError(f'unknown plant {plant!r}; choose default, mujoco or all')
    bases = {'default': BASES, 'mujoco': MUJOCO_BASES, 'all': {**BASES, **MUJOCO_BASES}}[plant]
    out = [(b, s) for b in bases.values() for s in SOURCES]
    if quick:
        keep = {('loaded', 'teleop'), ('nominal', 'teleop'), ('loaded', 'ramp'),
                ('heavy', 'follower')}
        out = [(b, s) for b, s in out if (b.name, s) in keep]
    return out


def _run_one(args: tuple[Base, str, float, bool, dict[str, Any] | None]) -> dict[str, Any]:
    base, source, tau, quick, overrides = args
    return run_case(base, source, tau, quick=quick, overrides=overrides)


def run_matrix(selected: Sequence[tuple[Base, str]], tau: float = DEFAULT_TAU,
               jobs: int | None = None, quick: bool = False,
               progress: Callable[[dict[str, Any]], None] | None = None,
               overrides: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """Run every pair of ``selected`` over ``jobs`` processes (default: the CPU count)."""
    work = [(b, s, tau, quick, overrides) for b, s in selected]
    return run_in_order(_run_one, work, jobs, progress)


def _tune_one(args: tuple[Base, str, float, bool, dict[str, Any] | None]) -> dict[str, Any]:
    base, source, tau, quick, overrides = args
    return run_case(base, source, tau, runs=('alone', 'smnac'), quick=quick,
                    overrides=overrides)


def tune(pairs: Sequence[tuple[str, str]] = TUNING_PAIRS, grid: Sequence[float] = TAU_GRID,
         jobs: int | None = None, quick: bool = False,
         overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """
    Return the tuning of ``reference_time_constant`` on ``pairs`` over ``grid``.

    Per tau: the on/alone ratios of each pair (worst channel), the worst over the pairs and
    the channels that overshoot a step more than the base alone (+ slack); ``best``: the tau
    with the fewest such channels, then the smallest worst ratio. ``overrides``: SMNAC
    settings changed from the package defaults in every run.
    """
    robots = {**BASES, **MUJOCO_BASES}
    work = [(robots[r], s, tau, quick, overrides) for tau in grid for r, s in pairs]
    rows = run_in_order(_tune_one, work, jobs)
    table: dict[str, Any] = {}
    for tau in grid:
        mine = [r for r in rows if r['tau'] == tau]
        per = {}
        over = []
        for r in mine:
            worst = max(v for v in (r['smnac/alone_u'], r['smnac/alone_w']) if v is not None)
            per[r['case']] = worst
            over += [f'{r["case"]} {ch}' for ch in _overshoot_miss(r, 'smnac')]
        table[f'{tau:g}'] = {'tau': tau, 'pairs': per, 'worst': max(per.values()),
                             'overshoot_misses': over}
    best = min(table.values(), key=lambda v: (len(v['overshoot_misses']), v['worst']))['tau']
    return {'pairs': [list(p) for p in pairs], 'grid': list(grid), 'by_tau': table,
            'best': best, 'overrides': dict(overrides or {})}


def _overshoot_miss(row: dict[str, Any], run: str) -> list[str]:
    """Return the channels where ``run`` overshoots a step more than the base alone (+ slack)."""
    out = []
    for ch in ('u', 'w'):
        a = row['alone'][ch]['overshoot_pct']
        s = row[run][ch]['overshoot_pct']
        if s is not None and a is not None and s > a + OVERSHOOT_SLACK:
            out.append(ch)
    return out


def target_misses(rows: Sequence[dict[str, Any]]) -> dict[str, list[str]]:
    """
    Return the cases that miss each target of issue 21, as lines with their figures.

    ``on<=0.5 alone``: each channel whose base-alone RMS is above :data:`FLOOR`, on a robot
    that differs from the nominal model; ``on<=alone (exact)``: the nominal robot;
    ``overshoot<=alone``: the largest step overshoot, in % of the step, within
    :data:`OVERSHOOT_SLACK` points of the base alone's; ``limits``: no command beyond them.
    """
    out: dict[str, list[str]] = {k: [] for k in ('on<=0.5 alone', 'on<=alone (exact)',
                                                 'overshoot<=alone', 'limits')}
    for r in rows:
        if 'smnac' not in r or 'alone' not in r:
            continue
        key, bound = ('on<=alone (exact)', 1.0) if r['exact'] else ('on<=0.5 alone', 0.5)
        for i, ch in enumerate(('u', 'w')):
            a = r['alone'][ch]['rms']
            ratio = r[f'smnac/alone_{ch}']
            if a > FLOOR[i] and ratio is not None and ratio > bound:
                unit = 'mm/s' if ch == 'u' else 'mrad/s'
                out[key].append(f'{r["case"]} {ch}: {1000 * r["smnac"][ch]["rms"]:.1f} vs '
                                f'{1000 * a:.1f} {unit} ({ratio:.2f}x)')
        for ch in _overshoot_miss(r, 'smnac'):
            out['overshoot<=alone'].append(
                f'{r["case"]} {ch}: {r["smnac"][ch]["overshoot_pct"]:.1f} % vs '
                f'{r["alone"][ch]["overshoot_pct"]:.1f} %')
        for run in RUNS:
            if run in r and r[run]['beyond_limits']:
                out['limits'].append(f'{r["case"]} {run}: {r[run]["beyond_limits"]}')
    return out


def within_reach(rows: Sequence[dict[str, Any]]) -> dict[str, list[str]]:
    """
    Split the ``on<=0.5 alone`` misses by the deadbeat bound (:class:`Deadbeat`).

    ``beyond any layer``: the bound too is above 0.5 x the base alone (no layer on these
    odometry samples within the speed limits would meet the target); ``within reach``: the
    bound meets it and the SMNAC does not; ``no bound``: a robot without theta.
    """
    out: dict[str, list[str]] = {'beyond any layer': [], 'within reach': [], 'no bound': []}
    for r in rows:
        if 'smnac' not in r or r['exact']:
            continue
        for i, ch in enumerate(('u', 'w')):
            ratio = r[f'smnac/alone_{ch}']
            if r['alone'][ch]['rms'] <= FLOOR[i] or ratio is None or ratio <= 0.5:
                continue
            b = r.get(f'{BOUND}/alone_{ch}')
            key = 'no bound' if b is None else ('beyond any layer' if b > 0.5
                                                else 'within reach')
            extra = '' if b is None else f', bound {b:.2f}x'
            out[key].append(f'{r["case"]} {ch} ({ratio:.2f}x{extra})')
    return out


def _f(v: Any, scale: float = 1000.0, digits: int = 1) -> str:
    if v is None:
        return '-'
    return 'inf' if v == math.inf else f'{scale * v:.{digits}f}'


def _met(r: dict[str, Any]) -> str:
    m = target_misses([r])
    missed = [k for k, v in m.items() if v]
    return 'met' if not missed else 'MISS ' + ', '.join(missed)


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """Return the RMS per run and channel, ratios, lags, overshoots, limits, target (Markdown)."""
    head = ['case', 'u alone', 'u on', 'u frozen', 'on/alone u', 'bound/alone u', 'w alone',
            'w on', 'w frozen', 'on/alone w', 'bound/alone w', 'lag u alone/on (ms)',
            'lag w alone/on (ms)',
            'overshoot u alone/on (%)', 'overshoot w alone/on (%)', 'beyond limits',
            'guard backoffs on/frozen', 'target']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for r in rows:
        cells = [r['case'] + (' (tuning)' if (r['robot'], r['source']) in TUNING_PAIRS
                              else '')]
        for ch in ('u', 'w'):
            cells += [_f(r.get(n, {}).get(ch, {}).get('rms')) for n in RUNS]
            cells.append(_f(r.get(f'smnac/alone_{ch}'), 1.0, 2))
            cells.append(_f(r.get(f'{BOUND}/alone_{ch}'), 1.0, 2))
        for ch in ('u', 'w'):
            cells.append(f'{_f(r["alone"][ch]["lag_s"], 1000, 0)} / '
                         f'{_f(r["smnac"][ch]["lag_s"], 1000, 0)}')
        for ch in ('u', 'w'):
            cells.append(f'{_f(r["alone"][ch]["overshoot_pct"], 1.0)} / '
                         f'{_f(r["smnac"][ch]["overshoot_pct"], 1.0)}')
        cells.append(str(sum(r[n]['beyond_limits'] for n in RUNS if n in r)))
        cells.append(' / '.join(str(r.get(n, {}).get('guard_backoffs', '-'))
                                for n in ('smnac', 'frozen')))
        cells.append(_met(r))
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def format_steps(rows: Sequence[dict[str, Any]]) -> str:
    """Return the steps per case: count, median time to 63 % per run and channel (Markdown)."""
    head = ['case', 'steps u / w', 't63 u alone / on / frozen (ms)',
            't63 w alone / on / frozen (ms)', 'overshoot u frozen (%)', 'overshoot w frozen (%)']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for r in rows:
        if not (r['alone']['u']['steps'] or r['alone']['w']['steps']):
            continue
        cells = [r['case'], f'{r["alone"]["u"]["steps"]} / {r["alone"]["w"]["steps"]}']
        for ch in ('u', 'w'):
            cells.append(' / '.join(_f(r.get(n, {}).get(ch, {}).get('t63_s'), 1000, 0)
                                    for n in RUNS))
        for ch in ('u', 'w'):
            cells.append(_f(r.get('frozen', {}).get(ch, {}).get('overshoot_pct'), 1.0))
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def format_tuning(tuning: dict[str, Any]) -> str:
    """Return the tuning grid: per tau the worst on/alone ratio per pair (Markdown)."""
    pairs = [f'{r}/{s}' for r, s in tuning['pairs']]
    head = ['tau_m (s)'] + pairs + ['worst', 'overshoot beyond alone']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for v in tuning['by_tau'].values():
        cells = [f'{v["tau"]:g}'] + [f'{v["pairs"][p]:.2f}' for p in pairs]
        cells += [f'{v["worst"]:.2f}', ', '.join(v['overshoot_misses']) or 'none']
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def _overrides_text(overrides: dict[str, Any]) -> str:
    return ', '.join(f'{k} {v:g}' for k, v in overrides.items()) or 'none'


def format_report(rows: Sequence[dict[str, Any]], command: str = 'smnac bench velocity',
                  wall: float | None = None, tunings: Sequence[dict[str, Any]] = (),
                  tau: float = DEFAULT_TAU,
                  variant_rows: Sequence[dict[str, Any]] = ()) -> str:
    """
    Return the whole report: how it was made, the table, the misses, the steps, the tuning.

    ``variant_rows``: the same cases with SMNAC settings changed (their ``overrides``), in a
    table of their own; ``tunings``: :func:`tune` results, one table each.
    """
    robots = {**BASES, **MUJOCO_BASES}
    used = [n for n in robots if any(r['robot'] == n for r in rows)]
    lines = [f'# Velocity-source benchmark (`{command}`)', '']
    if wall is not None:
        lines.append(f'{len(rows)} cases in {wall:.0f} s wall.')
    src = {r['source']: (r['switch_at_s'], r['duration_s']) for r in rows}
    lines += [
        '', 'The SMNAC as a dynamic layer under a velocity source (issue 21; smnac_controller '
        '`velocity_source: twist`), offline (smnac_ros.bench.velocity.run_held, no '
        'middleware): the source publishes at its own rate and phase, the odometry comes at '
        '10 Hz, at each odometry sample the newest source reference is held '
        '(core.held_reference.HeldReference) and Sw1 sends it raw (off: the base alone) or the '
        f'SMNAC command tracking its shaped copy (on; tau_m = reference_time_constant = '
        f'{tau:g} s, within the SMNAC max_linear/angular_acceleration as the node does: '
        '0, none, unless a robot note says the SMNAC is told the firmware limits). '
        'Columns: `alone` Sw1 never on; '
        '`on` the SMNAC adapting: Sw1 off for a warm-up of one source cycle while it observes '
        'and learns from the base (learn_while_off), then on; `frozen` the same SMNAC frozen '
        'at its nominal start (adapt false), Sw1 on at the same time; `bound` (robots with a '
        'theta): a one-step deadbeat layer that knows the true theta (bench.velocity.Deadbeat, '
        'the raw reference, within the speed limits, Sw1 on at the same time), what any '
        'dynamic layer on the same 10 Hz odometry could about do. Package defaults '
        '(config/smnac_controller.yaml); the nominal model is the Pioneer 2DX.', '',
        'Measured over [Sw1 on + 1 s blend, end], i.e. two whole cycles of the source: RMS of '
        'u - u_ref (mm/s) and omega - omega_ref (mrad/s, `w`) with u the true '
        'velocity on a 100 Hz grid and u_ref the raw reference of the source in force; the lag is '
        'the delay (0-1 s) maximising the cross-correlation of x with x_ref; the overshoot is '
        'the largest excursion beyond the commanded value on a hold of the raw reference '
        f'(>= {HOLD_MIN:g} s, after a change >= {STEP_MIN[0]:g} m/s or {STEP_MIN[1]:g} '
        'rad/s), in % of the step; "beyond limits" counts the commands of all three runs '
        'beyond max_linear_speed / max_angular_speed.', '',
        'Sources (smnac_ros.bench.velocity_sources): '
        + '; '.join(f'`{s}` Sw1 on at {on:g} s of {d:g} s' for s, (on, d) in src.items())
        + '. `follower`: a regulated pure pursuit (Nav2 RPP-like, 20 Hz, 0.35 m/s, lookahead '
        '0.3-0.6 m, slowed below 0.9 m radius, omega <= 1.2 rad/s) around a 2 m rounded '
        'square with 0.3 m corners, reading the newest odometry; `teleop`: key presses at '
        '10 Hz, piecewise-constant u and omega (a direct reversal 0.3 -> -0.2 m/s, turns in '
        'place at +-1 rad/s, stops), a 27 s cycle; `ramp`: a velocity smoother at 20 Hz, '
        'ramps at 0.5 m/s^2 and 1.5 rad/s^2 between set-points held 4 s, a 28 s cycle.', '',
        'Robots: ' + '; '.join(f'`{n}` {robots[n].robot.note}' for n in used) + '.', '',
        'Target (issue 21): `on` <= 0.5 x `alone` on each channel (whose base-alone RMS is '
        f'above {1000 * FLOOR[0]:g} mm/s, {1000 * FLOOR[1]:g} mrad/s) of every robot that '
        'differs from the nominal model, <= 1 x on the nominal robot, overshoot <= the base '
        f"alone's + {OVERSHOOT_SLACK:g} point, no command beyond the limits. Rows marked "
        '(tuning) are the pairs tau_m was chosen on; the others are held out.', '',
        format_table(rows), '', '## Targets missed', '']
    for key, misses in target_misses(rows).items():
        text = 'none' if not misses else f'{len(misses)}: ' + '; '.join(misses)
        lines.append(f'- `{key}`: {text}')
    lines += ['', 'The `on<=0.5 alone` misses against the deadbeat bound:', '']
    for key, misses in within_reach(rows).items():
        text = 'none' if not misses else f'{len(misses)}: ' + '; '.join(misses)
        lines.append(f'- {key}: {text}')
    lines += ['', '## Steps (holds after a change of the raw reference)', '',
              'Median time to 63 % of each step (from where the reference starts to move), '
              'and the overshoot of the frozen SMNAC.', '', format_steps(rows), '']
    if variant_rows:
        ov = _overrides_text(variant_rows[0]['overrides'])
        lines += [f'## The same with SMNAC settings changed: {ov}', '',
                  'Not the package defaults: what the change described in the README would '
                  'give (the oscillation guard backs off on full-scale command reversals that '
                  'a step of the reference asks for).', '', format_table(variant_rows), '',
                  '### Targets missed with the change', '']
        for key, misses in target_misses(variant_rows).items():
            text = 'none' if not misses else f'{len(misses)}: ' + '; '.join(misses)
            lines.append(f'- `{key}`: {text}')
        lines.append('')
    for tuning in tunings:
        lines += [f'## Tuning of reference_time_constant (tau_m), SMNAC settings changed: '
                  f'{_overrides_text(tuning["overrides"])}', '',
                  'Worst channel ratio on / alone per tuning pair (the SMNAC adapting, as '
                  'above), per tau_m of the grid, and the channels that overshoot a step '
                  'more than the base alone; best: the fewest such channels, then the '
                  f'smallest worst ratio: {tuning["best"]:g} s.', '',
                  format_tuning(tuning), '']
    return '\n'.join(lines)
