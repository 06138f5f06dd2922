"""
``smnac bench tracking``: every controller on every robot, path and control period.

For each :class:`~smnac_ros.bench.scenarios.Case` the offline loop runs: kinematic only,
nominal inverse dynamics and the oracle (inverse dynamics with the robot's true theta), each at
the best feedback gain K of :data:`~smnac_ros.bench.scenarios.ORACLE_K`, the adaptive-dynamics
peer (Martins et al. 2008) at its best (gamma^-1, K) of the stated grid, the SMNAC adapting, the
same SMNAC frozen (adaptation off from the start) and its informed twin (told the true theta,
frozen). "Best" is the smallest steady RMS. Nothing here asserts: it prints figures.

``profile`` (default ``ideal``) is the odometry and command link of every run
(:data:`~smnac_ros.core.drive.PROFILES`): ``pioneer2dx_real`` quantises the odometry and delays
the commands by 30 ms, and keeps only the cases whose control period is above that delay.

``plant`` (default ``model``) chooses the robots: ``model`` the matrix above (Eq. 2 robots),
``wheelbase`` the robots that are not Eq. 2 (:data:`~smnac_ros.bench.scenarios.PLANT_ROBOTS`:
the firmware ramp, the wheel-level plant, its payload pickup), ``all`` both. A robot with no
true theta has no oracle and no twin (``-``).

:func:`run_repeats` (``--seeds``) runs the SMNAC, frozen and kinematic-only again at other
seeds of the robot's odometry noise (the table's runs are seed :data:`SEED`): an adaptation
that runs away in one run of three shows there, as the worst ratio of each case.
"""

from __future__ import annotations

from dataclasses import replace
import itertools
import math
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from smnac_ros.bench.pool import run_in_order
from smnac_ros.bench.scenarios import (ADAPTIVE_GAMMA, ADAPTIVE_K, Case, HELD_OUT_PATHS,
                                       HELD_OUT_ROBOTS, MUJOCO_ROBOTS, ORACLE_K, PATHS,
                                       PERIODS, PLANT_ROBOTS, ROBOTS, told_over)
from smnac_ros.core.config import load_params, smnac_config
from smnac_ros.core.drive import PROFILES
from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.metrics import rms
from smnac_ros.core.model import PIONEER_2DX
from smnac_ros.core.smnac import SmnacConfig

__all__ = ['BENCH_PLANTS', 'CONTROLLERS', 'REPEATED', 'SEED', 'run_case', 'cases',
           'settle_time', 'run_matrix', 'run_repeats', 'format_table', 'format_repeats']

#: columns of the table, in order
CONTROLLERS = ('kinematic', 'nominal-id', 'adaptive', 'smnac', 'frozen', 'oracle', 'twin')
#: what ``plant`` of :func:`cases` selects
BENCH_PLANTS = ('model', 'wheelbase', 'mujoco', 'all')
#: the seed of the odometry noise of the table's runs
SEED = 1
#: the controllers :func:`run_repeats` runs at each seed (the tuned peers stay at SEED)
REPEATED = ('kinematic', 'smnac', 'frozen')


def settle_time(t: np.ndarray, err: np.ndarray, switch_at: float, steady: float,
                window: float = 2.0) -> float | None:
    """
    Seconds from Sw1 to the end of the last ``window`` whose RMS exceeds the steady level.

    The steady level is ``1.5 steady + 0.2 mm``; windows tile the run from Sw1. None when
    the run has no window after Sw1.
    """
    level = 1.5 * steady + 2e-4
    last = None
    start = switch_at
    end = float(t[-1])
    while start + window <= end + 1e-9:
        sel = (t >= start - 1e-9) & (t <= start + window + 1e-9)
        if np.count_nonzero(sel) >= 2 and rms(t[sel], err[sel]) > level:
            last = start + window
        start += window
    return 0.0 if last is None else last - switch_at


def _scenario(case: Case, cfg: SmnacConfig, profile: str = 'ideal', **kw: Any) -> Scenario:
    r = case.robot
    load: dict[str, Any] = {}
    if r.load_change_fraction is not None:
        load = {'load_change_time': r.load_change_fraction * case.duration,
                'loaded_theta': r.theta.loaded(r.load_factor)}  # type: ignore[union-attr]
    if r.plant != 'model':
        load['plant'] = r.plant
    if r.payload_change is not None:
        load['payload_schedule'] = [(r.payload_change[0] * case.duration, r.payload_change[1])]
    if r.accel_limits is not None:
        load['accel_limits'] = r.accel_limits
    if r.plant_options:
        load['plant_options'] = dict(r.plant_options)
    # the SMNAC is told the odometry noise of the robot, as a user sets velocity_noise from
    # the odometry's spec, and what the robot's row says it is told, over the link of the
    # profile (scenarios.told_over); nothing else
    cfg = replace(cfg, velocity_noise=r.noise, **told_over(dict(r.told), profile))
    base = dict(trajectory=case.path.make(), robot_theta=r.theta or PIONEER_2DX,
                nominal_theta=PIONEER_2DX,
                duration=case.duration, control_period=case.period, switch_at=case.switch_at,
                disturbance=case.disturbance(), smnac=cfg, seed=SEED, profile=profile,
                error_frame=r.error_frame, **load)
    base.update(kw)
    return Scenario(**base)


def _metrics(case: Case, scn: Scenario) -> dict[str, Any]:
    res = simulate(scn)
    m = res.metrics
    if not res.finite:
        return {'steady_rms_error_m': math.inf, 'iae_m_s': math.inf, 'max_error_m': math.inf,
                'control_effort': math.inf, 'chattering': math.inf, 'settle_s': None}
    steady = m['steady_rms_error_m']
    return {'steady_rms_error_m': steady, 'iae_m_s': m['iae_m_s'],
            'max_error_m': m['max_error_m'], 'control_effort': m['control_effort'],
            'chattering': m['chattering'],
            'rms_after_switch_m': m['rms_error_after_switch_m'],
            'settle_s': settle_time(res.t, res.error, case.switch_at, steady)}


def _best(case: Case, scns: Iterable[tuple[dict[str, Any], Scenario]]) -> dict[str, Any]:
    best = None
    for label, scn in scns:
        m = _metrics(case, scn)
        m['gains'] = label
        if best is None or m['steady_rms_error_m'] < best['steady_rms_error_m']:
            best = m
    assert best is not None
    return best


def run_case(case: Case, cfg: SmnacConfig | None = None,
             controllers: Sequence[str] = CONTROLLERS, profile: str = 'ideal',
             seed: int = SEED) -> dict[str, Any]:
    """
    Run every controller of ``controllers`` on ``case``; return its row of the table.

    ``profile``: the odometry and command link of each run; a row of another profile than
    ``ideal`` says which (``profile``). ``seed``: of the robot's odometry noise.
    """
    cfg = cfg or smnac_config(load_params('smnac_controller'))
    true = case.robot.true_theta()
    row: dict[str, Any] = {'case': case.key, 'robot': case.robot.name, 'path': case.path.name,
                           'period_s': case.period}
    if profile != 'ideal':
        row['profile'] = profile

    def scenario(**kw: Any) -> Scenario:
        return _scenario(case, cfg, profile=profile, seed=seed, **kw)

    for name in controllers:
        if name == 'kinematic':
            row[name] = _metrics(case, scenario(controller='kinematic'))
        elif name in ('oracle', 'twin') and true is None:
            continue        # a plant without theta: nobody knows its truth
        elif name in ('nominal-id', 'oracle'):
            theta = PIONEER_2DX if name == 'nominal-id' else true
            row[name] = _best(case, (({'K': k}, scenario(
                controller='inverse-dynamics', nominal_theta=theta,
                controller_options={'K': (k, k)})) for k in ORACLE_K))
        elif name == 'adaptive':
            row[name] = _best(case, (({'gamma_inv': g, 'K': k}, scenario(
                controller='adaptive-dynamics',
                controller_options={'K': (k, k), 'gamma_inv': g}))
                for g, k in itertools.product(ADAPTIVE_GAMMA, ADAPTIVE_K)))
        elif name == 'smnac':
            row[name] = _metrics(case, scenario())
        elif name == 'frozen':
            row[name] = _metrics(case, scenario(adapt=False))
        elif name == 'twin':
            row[name] = _metrics(case, scenario(adapt=False, nominal_theta=true))
        else:
            raise ValueError(f'unknown controller {name!r}')
    s = row.get('smnac', {}).get('steady_rms_error_m')
    for peer in ('frozen', 'adaptive', 'oracle', 'twin', 'kinematic'):
        p = row.get(peer, {}).get('steady_rms_error_m')
        row[f'smnac/{peer}'] = (s / p) if (s is not None and p) else None
    return row


def cases(held_out: bool = False, quick: bool = False, profile: str = 'ideal',
          plant: str = 'model') -> list[Case]:
    """
    Return the benchmark matrix (or the held-out one); ``quick``: a subset (half a minute).

    ``profile``: only the control periods above its command delay (``pioneer2dx_real``: 0.1 s).
    ``plant`` (:data:`BENCH_PLANTS`): ``model`` the Eq. 2 robots, ``wheelbase`` the robots that
    are not Eq. 2 (:data:`~smnac_ros.bench.scenarios.PLANT_ROBOTS`, on the same paths), ``all``
    the model's rows then the others.
    """
    if profile not in PROFILES:
        raise ValueError(f'unknown profile {profile!r}; choose one of {", ".join(PROFILES)}')
    if plant not in BENCH_PLANTS:
        raise ValueError(f'unknown plant {plant!r}; choose one of {", ".join(BENCH_PLANTS)}')
    if plant == 'all':
        return (cases(held_out, quick, profile, 'model')
                + cases(held_out, quick, profile, 'wheelbase')
                + cases(held_out, quick, profile, 'mujoco'))
    delay = PROFILES[profile]['transport_delay']
    if plant == 'mujoco':
        paths = HELD_OUT_PATHS if held_out else PATHS
        names = ('random', 'figure8x2') if held_out else ('figure8', 'figure8x4', 'circle')
        # 10 Hz (a Pioneer's odometry) on every path, 20 Hz on the first; the fast paths
        # not with the payload, which the base's torque cannot carry at that pace (kinematic
        # control alone is 0.2-0.6 m off there)
        out = [Case(r, paths[p], T) for r in MUJOCO_ROBOTS.values() for p in names
               for T in (0.1, 0.05) if T > delay and (T == 0.1 or p == names[0])
               and not (r.payload_change and p in ('figure8x4', 'figure8x2'))]
        if quick:
            out = [c for c in out if c.period == 0.1 and c.path.name == 'figure8']
        return out
    if plant == 'wheelbase':
        paths = HELD_OUT_PATHS if held_out else PATHS
        out = [Case(r, p, T) for r in PLANT_ROBOTS.values() for p in paths.values()
               for T in PERIODS if T > delay]
        if quick:
            keep = {(r, p, 0.1) for r in PLANT_ROBOTS for p in ('figure8', 'figure8x4',
                                                                'random')}
            keep |= {('wheelbase-pickup', 'figure8', 0.02)}
            out = [c for c in out if (c.robot.name, c.path.name, c.period) in keep]
        return out
    robots = HELD_OUT_ROBOTS if held_out else ROBOTS
    paths = HELD_OUT_PATHS if held_out else PATHS
    out = [Case(r, p, T) for r in robots.values() for p in paths.values() for T in PERIODS
           if T > delay]
    if quick:
        # every robot on the fast figure eight and the tight turns at 0.1 s, plus the slow
        # figure eight, the noisy robot and one 50 Hz case
        keep = {(r, p, 0.1) for r in (*ROBOTS, *HELD_OUT_ROBOTS) for p in ('figure8x4', 'tight',
                                                                           'random')}
        keep |= {('loaded2dx', 'figure8', 0.1), ('noisy', 'figure8', 0.1),
                 ('loaded2dx', 'figure8x4', 0.02), ('2dx', 'figure8', 0.1)}
        out = [c for c in out if (c.robot.name, c.path.name, c.period) in keep]
    return out


def _run_one(args: tuple[Case, SmnacConfig | None, Sequence[str], str]) -> dict[str, Any]:
    return run_case(*args)


def run_matrix(selected: Sequence[Case], cfg: SmnacConfig | None = None,
               controllers: Sequence[str] = CONTROLLERS, jobs: int | None = None,
               progress: Callable[[dict[str, Any]], None] | None = None,
               profile: str = 'ideal') -> list[dict[str, Any]]:
    """Run ``selected`` cases over ``jobs`` processes (default: the CPU count), in order."""
    work = [(c, cfg, tuple(controllers), profile) for c in selected]
    return run_in_order(_run_one, work, jobs, progress)


def _run_seed(args: tuple[Case, int, SmnacConfig | None, str]) -> dict[str, Any]:
    case, seed, cfg, profile = args
    row = run_case(case, cfg, REPEATED, profile, seed=seed)
    return {'case': case.key, 'seed': seed,
            **{n: row[n]['steady_rms_error_m'] for n in REPEATED}}


def run_repeats(selected: Sequence[Case], seeds: Sequence[int], cfg: SmnacConfig | None = None,
                jobs: int | None = None,
                progress: Callable[[dict[str, Any]], None] | None = None,
                profile: str = 'ideal') -> list[dict[str, Any]]:
    """
    Run :data:`REPEATED` on each case at each of ``seeds``; return one row per case.

    A row: ``case``, ``seeds`` and, per controller, its steady RMS (m) at each seed, in the
    order of ``seeds``; ``progress`` is called once per case and seed.
    """
    if not seeds:
        raise ValueError('run_repeats needs at least one seed')
    work = [(c, int(seed), cfg, profile) for c in selected for seed in seeds]
    runs = run_in_order(_run_seed, work, jobs, progress)
    rows = []
    for i, c in enumerate(selected):
        mine = runs[i * len(seeds):(i + 1) * len(seeds)]
        rows.append({'case': c.key, 'seeds': [int(x) for x in seeds],
                     **{n: [r[n] for r in mine] for n in REPEATED}})
    return rows


def _worst(num: Sequence[float], den: Sequence[float]) -> float | None:
    """Return the largest ratio num / den over the seeds; None where every num is below FLOOR."""
    ratios = [a / b if b > 0 else math.inf for a, b in zip(num, den) if a >= FLOOR]
    return max(ratios) if ratios else None


def format_repeats(rows: Sequence[dict[str, Any]]) -> str:
    """Return the repeats as a Markdown table: each figure per seed, the worst ratios."""
    seeds = rows[0]['seeds'] if rows else []
    head = ['case'] + [f'{n} (mm, seeds {"/".join(map(str, seeds))})' for n in REPEATED] + [
        'worst S/frozen', 'worst S/kinematic']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for r in rows:
        cells = [r['case']] + ['/'.join(_mm(v) for v in r[n]) for n in REPEATED]
        cells += [_x(_worst(r['smnac'], r['frozen'])), _x(_worst(r['smnac'], r['kinematic']))]
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def _mm(v: Any) -> str:
    if v is None:
        return '-'
    return 'inf' if v == math.inf else f'{1000.0 * v:.3f}'


def _x(v: Any, digits: int = 2) -> str:
    return '-' if v is None else f'{v:.{digits}f}'


#: steady RMS below this (m) counts as met for every ratio target: a few hundredths of a
#: millimetre, far below a real Pioneer's odometry resolution (1 mm), where ratios say nothing
FLOOR = 5e-5

#: robots whose nominal model is wrong and heavier than believed (the "near the limit" targets)
LOADED = ('loaded2dx', 'heavy', 'pickup', 'noisy', 'drop', 'soft3dx', 'noisy-heavy', 'drop3dx',
          'wheelbase-pickup')


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """Steady RMS (mm) per controller and the SMNAC's ratios, one line per case (Markdown)."""
    head = ['case'] + [f'{c}' for c in CONTROLLERS] + [
        'S/frozen', 'S/adaptive', 'S/oracle', 'S/twin']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for r in rows:
        cells = [r['case']] + [_mm(r.get(c, {}).get('steady_rms_error_m')) for c in CONTROLLERS]
        cells += [_x(r.get(f'smnac/{p}')) for p in ('frozen', 'adaptive', 'oracle', 'twin')]
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def format_details(rows: Sequence[dict[str, Any]]) -> str:
    """Every metric of every controller, one line per case and controller (Markdown)."""
    head = ['case', 'controller', 'gains', 'steady RMS (mm)', 'IAE (mm s)', 'max (mm)',
            'effort', 'chattering', 'settle after Sw1 (s)']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for r in rows:
        for c in CONTROLLERS:
            m = r.get(c)
            if not m:
                continue
            gains = ', '.join(f'{k} {v:g}' for k, v in (m.get('gains') or {}).items())
            lines.append('| ' + ' | '.join([
                r['case'], c, gains or '-', _mm(m['steady_rms_error_m']), _mm(m['iae_m_s']),
                _mm(m['max_error_m']), _x(m['control_effort'], 4), _x(m['chattering'], 4),
                _x(m['settle_s'], 1)]) + ' |')
    return '\n'.join(lines)


def target_misses(rows: Sequence[dict[str, Any]]) -> dict[str, list[str]]:
    """
    Return the cases that miss each target of issue 7, as lines with the case's figures.

    - ``adapt<=frozen``: every robot that differs from the nominal model at the end;
    - ``adapt<=1.25 frozen``: where the nominal model is exact at the end (the nominal 2DX, a
      robot that dropped its payload): the cost of learning with nothing to learn;
    - ``<=2 oracle``, ``<=adaptive`` (required) and ``<=oracle``, ``<=0.5 adaptive``,
      ``<=1.2 twin`` (targets): the loaded and heavy robots;
    - ``<=0.5 kinematic``: the robots that are not Eq. 2 (issue 19: compensation must pay).

    A steady RMS below :data:`FLOOR` meets every ratio target.
    """
    out: dict[str, list[str]] = {k: [] for k in (
        'adapt<=frozen', 'adapt<=1.25 frozen', '<=2 oracle', '<=adaptive', '<=oracle',
        '<=0.5 adaptive', '<=1.2 twin', '<=0.5 kinematic')}

    def miss(key: str, r: dict[str, Any], ratio: str, bound: float) -> None:
        v = r.get(f'smnac/{ratio}')
        if v is not None and v > bound and r['smnac']['steady_rms_error_m'] > FLOOR:
            s = r['smnac']['steady_rms_error_m']
            p = r[ratio]['steady_rms_error_m']
            out[key].append(f'{r["case"]}: {_mm(s)} mm vs {ratio} {_mm(p)} mm ({v:.2f}x)')

    from smnac_ros.bench import scenarios as sc
    robots = {**sc.ROBOTS, **sc.HELD_OUT_ROBOTS, **sc.PLANT_ROBOTS, **sc.MUJOCO_ROBOTS}
    for r in rows:
        if 'smnac' not in r:
            continue
        if robots[r['robot']].ends_nominal(PIONEER_2DX):
            miss('adapt<=1.25 frozen', r, 'frozen', 1.25)
        else:
            miss('adapt<=frozen', r, 'frozen', 1.0)
        if r['robot'] in LOADED:
            miss('<=2 oracle', r, 'oracle', 2.0)
            miss('<=adaptive', r, 'adaptive', 1.0)
            miss('<=oracle', r, 'oracle', 1.0)
            miss('<=0.5 adaptive', r, 'adaptive', 0.5)
            miss('<=1.2 twin', r, 'twin', 1.2)
        if r['robot'] in sc.PLANT_ROBOTS or r['robot'] in sc.MUJOCO_ROBOTS:
            miss('<=0.5 kinematic', r, 'kinematic', 0.5)
    return out


def _profile_note(rows: Sequence[dict[str, Any]]) -> str:
    """Say which odometry profile the rows ran under (nothing for ``ideal``)."""
    names = sorted({r.get('profile', 'ideal') for r in rows})
    if names == ['ideal'] or not names:
        return ''
    return (f' Odometry and command link: profile {", ".join(names)} (core.drive.PROFILES: '
            'pioneer2dx_real quantises the odometry to 1 mm, 1/4096 of a turn and 1 mm/s, and '
            'delays every command by 30 ms). A row whose SMNAC is told the acceleration limits '
            'is told that delay too (`transport_delay`), as `smnac identify --delay` writes '
            'both.')


def format_report(rows: Sequence[dict[str, Any]], command: str = 'smnac bench tracking',
                  wall: float | None = None,
                  repeats: Sequence[dict[str, Any]] | None = None) -> str:
    """
    Return the whole report: how it was made, the table, the target misses, the details.

    With ``repeats`` (:func:`run_repeats`), their table after the target misses.
    """
    from smnac_ros.bench import scenarios as sc
    robots = {**sc.ROBOTS, **sc.HELD_OUT_ROBOTS, **sc.PLANT_ROBOTS, **sc.MUJOCO_ROBOTS}
    paths = {**sc.PATHS, **sc.HELD_OUT_PATHS}

    def order(names: Any, known: dict[str, Any]) -> list[str]:
        return sorted(names, key=lambda n: (list(known).index(n) if n in known else len(known),
                                            n))

    used_r = [n for n in order({r['robot'] for r in rows}, robots) if n in robots]
    used_p = [n for n in order({r['path'] for r in rows}, paths) if n in paths]
    lines = [f'# Tracking benchmark (`{command}`)', '']
    if wall is not None:
        lines.append(f'{len(rows)} cases in {wall:.0f} s wall.')
    lines += [
        '', 'Steady RMS of the distance error |h_ref - h| over the final half of each run, in '
        f'mm. Sw1 goes on at {100 * sc.SWITCH_FRACTION:.0f} % of the run; before it the '
        'kinematic controller drives alone. The SMNAC, frozen and twin columns use the '
        'package defaults (config/smnac_controller.yaml) and believe the nominal Pioneer 2DX '
        '(the twin: the true theta, frozen). Peers at their best (smallest steady RMS): '
        f'nominal inverse dynamics and the oracle over K in {list(sc.ORACLE_K)}, adaptive '
        f'dynamics over gamma^-1 in {list(sc.ADAPTIVE_GAMMA)} x K in {list(sc.ADAPTIVE_K)}. '
        'The oracle and the twin know the theta in force at the end of the run.'
        + _profile_note(rows), '',
        'Robots: ' + '; '.join(f'`{n}` {robots[n].note}' for n in used_r) + '.', '',
        'Paths: ' + '; '.join(f'`{n}` {paths[n].note} ({paths[n].duration:g} s)'
                              for n in used_p) + '.', '',
        format_table(rows), '', '## Targets missed', '']
    for key, misses in target_misses(rows).items():
        text = 'none' if not misses else f'{len(misses)}: ' + '; '.join(misses)
        lines.append(f'- `{key}`: {text}')
    lines += ['', f'A steady RMS below {1000 * FLOOR:g} mm meets every ratio target (the ratios '
              'of micrometre errors say nothing).', '']
    if repeats:
        lines += ['## Repeats', '', f'{", ".join(REPEATED)} again at other seeds of the odometry '
                  f'noise (the table above: seed {SEED}); the worst ratio of each case over '
                  'them (-: every run of the SMNAC below the floor).', '',
                  format_repeats(repeats), '']
    lines += ['## Every metric', '',
              format_details(rows), '']
    return '\n'.join(lines)
