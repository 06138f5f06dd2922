"""The benchmarks: tracking logic by hand (settling, targets, scenarios), `smnac bench` output."""

import json
import math
import re

import numpy as np
import pytest

from smnac_ros.bench import scenarios as sc
from smnac_ros.bench import tracking

pytestmark = pytest.mark.no_ros


def test_settle_time_by_hand():
    # 10 mm until t = 5 s, then 0.1 mm: the steady level is 1.5 x 0.1 + 0.2 = 0.35 mm, the
    # last 2 s window above it is [4, 6], so the error settled 6 s after Sw1 (t = 0)
    t = np.round(np.arange(0.0, 20.0 + 1e-9, 0.1), 9)
    err = np.where(t < 5.0, 0.01, 1e-4)
    assert tracking.settle_time(t, err, 0.0, 1e-4) == pytest.approx(6.0)
    # already settled at the switch
    assert tracking.settle_time(t, np.full_like(t, 1e-4), 0.0, 1e-4) == 0.0


def _row(robot, smnac, **peers):
    row = {'case': f'{robot}/figure8/0.1', 'robot': robot, 'path': 'figure8', 'period_s': 0.1,
           'smnac': {'steady_rms_error_m': smnac}}
    for name, value in peers.items():
        row[name] = {'steady_rms_error_m': value}
        row[f'smnac/{name}'] = smnac / value
    return row


def test_target_misses_by_hand():
    rows = [
        _row('loaded2dx', 3e-3, oracle=1e-3, frozen=4e-3, adaptive=5e-3, twin=2e-3),
        _row('heavy', 4e-5, oracle=1e-6, frozen=1e-4, adaptive=1e-3, twin=1e-6),  # floor
        _row('2dx', 1.3e-3, oracle=2e-3, frozen=1e-3, adaptive=2e-3, twin=1e-3),
        _row('3dx', 2e-3, oracle=3e-3, frozen=1e-3, adaptive=3e-3, twin=2e-3),
    ]
    misses = tracking.target_misses(rows)
    assert [m.split(':')[0] for m in misses['<=2 oracle']] == ['loaded2dx/figure8/0.1']
    assert '3.00x' in misses['<=2 oracle'][0]
    assert misses['<=adaptive'] == []
    assert [m.split(':')[0] for m in misses['<=1.2 twin']] == ['loaded2dx/figure8/0.1']
    # the nominal 2DX may cost 1.25x frozen (1.3x here), a mismatched robot nothing (3dx: 2x)
    assert [m.split(':')[0] for m in misses['adapt<=1.25 frozen']] == ['2dx/figure8/0.1']
    assert [m.split(':')[0] for m in misses['adapt<=frozen']] == ['3dx/figure8/0.1']
    # 0.04 mm is below the floor: no ratio target counts it
    assert not any(m.startswith('heavy') for ms in misses.values() for m in ms)


def test_a_robot_that_drops_its_payload_ends_nominal():
    assert sc.ROBOTS['drop'].ends_nominal(sc.PIONEER_2DX)
    assert sc.ROBOTS['2dx'].ends_nominal(sc.PIONEER_2DX)
    assert not sc.ROBOTS['pickup'].ends_nominal(sc.PIONEER_2DX)


def test_held_out_scenarios_are_apart_and_the_quick_set_covers_every_robot():
    assert not set(sc.HELD_OUT_ROBOTS) & set(sc.ROBOTS)
    assert not set(sc.HELD_OUT_PATHS) & set(sc.PATHS)
    assert all(r in sc.ROBOTS and p in sc.PATHS for r, p in sc.TUNING)
    quick = tracking.cases(quick=True)
    assert {c.robot.name for c in quick} == set(sc.ROBOTS)
    assert len(tracking.cases()) == len(sc.ROBOTS) * len(sc.PATHS) * len(sc.PERIODS)


def test_tight_turns_path():
    # a rounded square of 2 m sides at 0.3 m/s: bounded, constant speed, closed after a lap
    traj = sc.tight_turns()
    speed = np.hypot(traj.vx, traj.vy)
    assert speed == pytest.approx(0.3, abs=1e-9)
    assert traj.x.min() >= -0.25 - 1e-9 and traj.x.max() <= 1.75 + 1e-9
    assert traj.y.min() >= -1e-9 and traj.y.max() <= 2.0 + 1e-9
    lap = (4 * (2.0 - 0.5) + 2 * np.pi * 0.25) / 0.3
    end = traj.sample(lap)
    assert (end.x, end.y) == pytest.approx((0.0, 0.0), abs=0.01)


def test_one_case_runs_every_controller_and_reports():
    short = sc.Path_('short', sc.PATHS['figure8x4'].make, 12.0)
    row = tracking.run_case(sc.Case(sc.ROBOTS['loaded2dx'], short, 0.1))
    assert set(tracking.CONTROLLERS) <= set(row)
    for name in tracking.CONTROLLERS:
        assert np.isfinite(row[name]['steady_rms_error_m'])
    assert set(row['oracle']['gains']) == {'K'} and row['oracle']['gains']['K'] in sc.ORACLE_K
    assert row['smnac/oracle'] == pytest.approx(
        row['smnac']['steady_rms_error_m'] / row['oracle']['steady_rms_error_m'])
    text = tracking.format_report([row], command='test')
    assert '| loaded2dx/short/0.1 |' in text and '## Targets missed' in text


def test_repeats_run_the_table_seed_and_others():
    # the noisy robot: its odometry noise differs with the seed; the table's seed is the run
    # of run_case, figure for figure
    short = sc.Path_('short', sc.PATHS['figure8x4'].make, 12.0)
    case = sc.Case(sc.ROBOTS['noisy'], short, 0.1)
    row = tracking.run_case(case, controllers=tracking.REPEATED)
    [rep] = tracking.run_repeats([case], (tracking.SEED, 7), jobs=1)
    assert rep['case'] == case.key and rep['seeds'] == [tracking.SEED, 7]
    for name in tracking.REPEATED:
        assert rep[name][0] == row[name]['steady_rms_error_m']
    assert rep['smnac'][1] != rep['smnac'][0] and rep['frozen'][1] != rep['frozen'][0]
    assert rep['kinematic'][1] == rep['kinematic'][0]  # it reads no velocity
    text = tracking.format_repeats([rep])
    worst = max(a / b for a, b in zip(rep['smnac'], rep['frozen']))
    assert f'| {case.key} | ' in text and f' | {worst:.2f} | ' in text
    assert '/'.join(f'{1000 * v:.3f}' for v in rep['smnac']) in text
    # every run of the SMNAC below the floor: no ratio to show
    tiny = {**rep, 'smnac': [1e-6, 2e-6]}
    assert tracking.format_repeats([tiny]).endswith(' | - | - |')
    with pytest.raises(ValueError, match='at least one seed'):
        tracking.run_repeats([case], ())
    report = tracking.format_report([row], repeats=[rep])
    assert report.index('## Targets missed') < report.index('## Repeats') < report.index(
        '## Every metric')


# --- `smnac bench` (cost, the default and fastest benchmark), through the command line -----

def _cost_names():
    from smnac_ros.core.loop import CONTROLLERS
    return [f'{name}.update' for name in CONTROLLERS] + [
        'kinematic_controller.compute', 'pioneer_model.step(0.1 s)']


def test_smnac_bench_json_figures(capsys):
    # the default benchmark is cost; one JSON object whose ratios are the costs' quotients
    from smnac_ros.cli import main
    assert main(['bench', '--json']) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {'step_cost_us', 'ratios', 'wall_time_s'}
    costs = out['step_cost_us']
    assert list(costs) == _cost_names()
    assert all(math.isfinite(us) and us > 0.0 for us in costs.values())
    assert out['ratios'] == {
        'smnac/kinematic.update': costs['smnac.update'] / costs['kinematic.update'],
        'smnac/kinematic_controller.compute':
            costs['smnac.update'] / costs['kinematic_controller.compute'],
    }
    assert out['wall_time_s'] > 0.0


def test_smnac_bench_table(capsys):
    # the table: a heading, one row per name in the JSON's order, the ratio line, the wall time
    from smnac_ros.cli import main
    assert main(['bench', 'cost']) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == 'Per-call cost (microseconds, median of 5 x 2000 calls, this machine):'
    rows = [re.fullmatch(r'  (\S.*?) +(\d+\.\d) us', ln) for ln in lines[1:7]]
    assert all(rows), lines[1:7]
    assert [m.group(1) for m in rows] == _cost_names()
    us = {m.group(1): float(m.group(2)) for m in rows}
    assert lines[7] == ''
    ratio = re.fullmatch(r'SMNAC update / kinematic-only update: (\d+\.\d)x; '
                         r'/ the kinematic law: (\d+)x', lines[8])
    assert ratio, lines[8]
    # the printed ratio is the printed costs' quotient, to their rounding (0.05 us each)
    kin, smnac = us['kinematic.update'], us['smnac.update']
    slack = 0.05 * (1.0 / kin + smnac / kin ** 2) + 0.05
    assert float(ratio.group(1)) == pytest.approx(smnac / kin, abs=slack)
    assert re.fullmatch(r'\(\d+\.\d s wall\)', lines[9]) and len(lines) == 10


@pytest.mark.parametrize('argv', [
    ['bench', 'nothing'], ['bench', 'soak', '--hours', '0'], ['bench', 'soak', '--seed', '-1'],
    ['bench', 'compute', '--domain-id', '100'], ['bench', 'tracking', '--jobs', '0'],
    ['bench', 'tracking', '--seeds', '1,x'], ['bench', 'tracking', '--seeds', '1,1'],
    ['bench', 'tracking', '--seeds', '-2'],
])
def test_smnac_bench_usage_errors(argv, capsys):
    from smnac_ros.cli import main
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith('smnac bench: error: ') and err.count('\n') == 1, err
