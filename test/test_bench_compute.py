"""
The logic of ``smnac bench compute`` (smnac_ros.bench.compute); no claim on speed.

The statistics and the target checks on hand-made data, the report's formatting, the CLI
wiring, and one short end-to-end run of the latency harness (domain 95): both chains at
100 Hz for 2 s each (200 odometry messages), which must come back with finite figures.
"""

import math
import subprocess
import sys

import pytest

from smnac_ros.bench import compute
from smnac_ros.bench.relay import relay_process
from smnac_ros.cli import build_parser
from smnac_ros.core.smnac import Smnac
from smnac_ros.graph import graph_env

DOMAIN = 95
MS = 1_000_000

pytestmark = pytest.mark.timeout(120)


def test_latency_stats_by_hand():
    # four odometry messages 1 ms apart; commands after 1, 2 and 3 ms, the last one never;
    # a command of a stamp that was not sent in the run (a warm-up's) is ignored
    sent = {10: 0, 11: 1 * MS, 12: 2 * MS, 13: 3 * MS}
    received = {10: 1 * MS, 11: 3 * MS, 12: 5 * MS, 9: 100 * MS}
    s = compute.latency_stats(sent, received, 1000.0)
    assert (s['sent'], s['answered'], s['lost']) == (4, 3, 1)
    assert s['lost_percent'] == pytest.approx(25.0)
    assert s['median_ms'] == pytest.approx(2.0)
    assert s['max_ms'] == pytest.approx(3.0)
    assert s['mean_ms'] == pytest.approx(2.0)
    assert 2.0 < s['p90_ms'] <= s['p99_ms'] <= 3.0
    assert s['achieved_hz'] == pytest.approx(1000.0)   # 3 intervals in 3 ms
    assert s['target_hz'] == 1000.0


def test_latency_stats_without_any_command():
    s = compute.latency_stats({1: 0, 2: 10 * MS}, {}, 100.0)
    assert s['lost_percent'] == 100.0 and s['answered'] == 0
    assert s['median_ms'] is None and s['p99_ms'] is None and s['max_ms'] is None
    assert s['achieved_hz'] == pytest.approx(100.0)
    empty = compute.latency_stats({}, {})
    assert empty['sent'] == 0 and empty['lost_percent'] is None and empty['achieved_hz'] is None


def _rate(hz, median, p99, lost):
    return {'target_hz': hz, 'seconds': 1.0, 'sent': 100, 'answered': 100 - lost,
            'lost': lost, 'lost_percent': float(lost), 'median_ms': median, 'p90_ms': median,
            'p99_ms': p99, 'max_ms': p99, 'mean_ms': median, 'achieved_hz': hz * 0.9,
            'cpu_percent': {'driver': 40.0, 'a': 30.0, 'b': 20.0}}


def _result():
    return {
        'config': {'warmup': 1.0, 'grace': 1.0},
        'machine': {'nproc': 2, 'python': '3.11', 'rclpy': '7.1', 'rmw': 'rmw_fastrtps_cpp',
                    'numpy': '2', 'commit': 'abc123'},
        'load_before': [0.1, 0.2, 0.3], 'load_after': [0.2, 0.2, 0.3],
        'costs': {'us': {'smnac.update': 150.0, 'kinematic_controller.compute': 0.5},
                  'smnac_us': 150.0, 'kinematic_us': 0.5, 'ratio': 300.0,
                  'smnac_share_of_1ms_percent': 15.0},
        'offline': [{'controller': 'kinematic', 'sim_s': 60.0, 'period_s': 0.01,
                     'steps': 6001, 'wall_s': 0.1, 'rtf': 600.0, 'us_per_step': 16.0,
                     'finite': True}],
        'chains': {
            'project': {'chain': 'project',
                        'rates': [_rate(100.0, 2.4, 5.0, 0), _rate(1000.0, 3.0, 40.0, 5)],
                        'round_trips': {'round_trips': 500, 'missed': 0, 'wall_s': 1.0,
                                        'per_s': 500.0, 'median_ms': 2.0}},
            'bare': {'chain': 'bare',
                     'rates': [_rate(100.0, 2.0, 4.0, 0), _rate(1000.0, 1.5, 4.0, 0)],
                     'round_trips': {'round_trips': 800, 'missed': 0, 'wall_s': 1.0,
                                     'per_s': 800.0, 'median_ms': 1.2}}},
        'lockstep': {'sim_s': 20.0, 'period_s': 0.1, 'steps': 200, 'wall_s': 1.0,
                     'steps_per_s': 200.0, 'speedup': 20.0, 'samples': 201,
                     'total_wall_s': 5.0},
        'wall_time_s': 30.0,
    }


def test_comparison_and_targets_by_hand():
    cmp_ = compute.compare(_result())
    by_rate = {r['rate_hz']: r for r in cmp_['rates']}
    assert by_rate[100.0]['median_ratio'] == pytest.approx(1.2)
    assert by_rate[1000.0]['median_ratio'] == pytest.approx(2.0)
    assert by_rate[1000.0]['p99_ratio'] == pytest.approx(10.0)
    met = {t['target']: t['met'] for t in cmp_['targets']}
    assert met == {'1 kHz: median <= 1.5x the bare chain': False,
                   '1 kHz: < 1 % of odometry without a command': False,
                   '100 Hz: median <= 1.25x the bare chain': True}
    assert cmp_['lockstep_vs_bare_round_trips'] == pytest.approx(0.25)
    # a project chain under another executor is compared too, but the targets are the default's
    other = _result()
    other['chains']['project SMNAC_EXECUTOR=x'] = {
        'chain': 'project', 'rates': [_rate(100.0, 20.0, 50.0, 0), _rate(1000.0, 1.5, 4.0, 0)]}
    cmp_ = compute.compare(other)
    assert [r['chain'] for r in cmp_['rates']].count('project SMNAC_EXECUTOR=x') == 2
    assert {t['target']: t['met'] for t in cmp_['targets']} == met
    # the bare relays in the EventsExecutor are a second yardstick; the targets stay on bare
    events = _result()
    events['chains']['bare_events'] = {
        'chain': 'bare_events', 'rates': [_rate(100.0, 1.0, 2.0, 0), _rate(1000.0, 1.0, 2.0, 0)]}
    cmp_ = compute.compare(events)
    second = {r['rate_hz']: r for r in cmp_['rates'] if r['against'] == 'bare_events'}
    assert second[100.0]['median_ratio'] == pytest.approx(2.4)
    assert second[1000.0]['p99_ratio'] == pytest.approx(20.0)
    assert {t['target']: t['met'] for t in cmp_['targets']} == met
    # a chain that failed gives no ratio and no verdict
    failed = _result()
    failed['chains']['bare'] = {'chain': 'bare', 'error': 'relay_smnac exited with code 1'}
    cmp_ = compute.compare(failed)
    assert cmp_['rates'] == [] and all(t['met'] is None for t in cmp_['targets'])


def test_report_formatting():
    result = _result()
    result['comparison'] = compute.compare(result)
    text = compute.format_report(result, command='smnac bench compute --quick')
    assert text.startswith('# `smnac bench compute`')
    assert '`smnac bench compute --quick`' in text
    for heading in ('## Update costs', '## Offline real-time factor',
                    '## Latency odom -> cmd_vel', '## Lockstep step rate against round trips'):
        assert heading in text
    assert '**300.0x**' in text
    assert '| project | 1000 Hz | 1 | 100 | 900 | 3 | 3 | 40 | 40 | 5.00 % | 40 / 30 / 20 |' \
        in text
    assert '| project | bare | 1000 Hz | 2.00x | 10.00x | 5.00 % / 0.00 % |' in text
    assert '| 100 Hz: median <= 1.25x the bare chain | 1.20x | yes |' in text
    assert '| 1 kHz: < 1 % of odometry without a command | 5.00 % | **no** |' in text
    assert 'did not publish at the full rate' in text    # 900 of 1000 Hz
    assert '**0.25**' in text
    assert 'before the run: 0.10, 0.20, 0.30' in text
    # a failed section is named, the rest still formats
    result['chains']['bare'] = {'chain': 'bare', 'error': 'timed out'}
    result['lockstep'] = {'error': 'pioneer_sim exited with code 1'}
    result['comparison'] = compute.compare(result)
    text = compute.format_report(result)
    assert '- bare: failed: timed out' in text
    assert 'failed | - | pioneer_sim exited with code 1' in text


def test_cli_wiring():
    args = build_parser().parse_args(['bench', 'compute', '--quick', '--output', 'x.md',
                                      '--json', '--domain-id', '93', '--executor', 'e'])
    assert (args.what, args.quick, args.output, args.json, args.domain_id, args.executor) == (
        'compute', True, 'x.md', True, 93, ['e'])
    for other in ('cost', 'tracking', 'soak'):
        assert build_parser().parse_args(['bench', other]).what == other
    with pytest.raises(SystemExit):
        build_parser().parse_args(['bench', 'compute', '--domain-id', '100'])


def test_relay_process_and_quick_config():
    argv = relay_process('r', 'odom', 'velocity_reference', 'odometry').argv()
    assert argv[1:3] == ['-m', 'smnac_ros.bench.relay']
    assert argv[argv.index('--input-type') + 1] == 'odometry'
    assert argv[argv.index('--executor') + 1] == 'spin'
    events = relay_process('r', 'odom', 'velocity_reference', 'odometry', 'events').argv()
    assert events[events.index('--executor') + 1] == 'events'
    with pytest.raises(ValueError):
        relay_process('r', 'a', 'b', 'twist')
    with pytest.raises(ValueError, match='executor'):
        relay_process('r', 'a', 'b', 'odometry', 'multi_threaded')
    quick = compute.ComputeConfig.quick(domain_id=DOMAIN)
    assert quick.domain_id == DOMAIN and quick.lockstep_duration < compute.ComputeConfig(
    ).lockstep_duration
    runs = compute._chain_runs(compute.ComputeConfig(executors=('a', 'b')))
    assert [(label, chain, env) for label, chain, env in runs] == [
        ('project', 'project', {}),
        ('project SMNAC_EXECUTOR=a', 'project', {'SMNAC_EXECUTOR': 'a'}),
        ('project SMNAC_EXECUTOR=b', 'project', {'SMNAC_EXECUTOR': 'b'}),
        ('composed', 'composed', {}),
        ('bare', 'bare', {}),
        ('bare_events', 'bare_events', {})]
    assert [r[0] for r in compute._chain_runs(quick)] == [
        'project', 'composed', 'bare', 'bare_events']


def test_offline_sections_are_finite():
    costs = compute.update_costs(20)
    assert costs['ratio'] > 0.0 and math.isfinite(costs['ratio'])
    rows = compute.offline_rtf(duration=1.0, period=0.01, controllers=('kinematic', 'smnac'))
    # the SMNAC on the Python backend is timed too, right after the default (auto) one
    assert [r['controller'] for r in rows] == ['kinematic', 'smnac',
                                               'smnac (Python laws, backend=python)']
    assert all(r['steps'] == 101 and r['finite'] and r['rtf'] > 0.0 for r in rows)
    auto = Smnac().backend
    assert [r['smnac_core'] for r in rows] == [None, auto, 'python']


@pytest.mark.parametrize('chain', ['bare', 'bare_events', 'project', 'composed'])
def test_latency_harness_end_to_end(chain):
    """One second at 100 Hz through a chain; the figures are there and finite."""
    res = compute.measure_chain(chain, [(100.0, 1.0)], DOMAIN, warmup=0.3, grace=0.3,
                                round_trip_seconds=0.3)
    (row,) = res['rates']
    assert 25 <= row['sent'] <= 101   # 100 on schedule; fewer only on a starved machine
    assert row['answered'] > 0
    for key in ('median_ms', 'p90_ms', 'p99_ms', 'max_ms', 'achieved_hz', 'lost_percent'):
        assert row[key] is not None and math.isfinite(row[key]), key
    assert 0.0 < row['median_ms'] <= row['p99_ms'] <= row['max_ms']
    assert set(row['cpu_percent']) >= {'driver'}
    rt = res['round_trips']
    assert rt['round_trips'] > 0 and math.isfinite(rt['per_s'])


def test_the_composed_controllers_refuse_a_bad_parameter_with_one_line():
    """Either node's bad start value ends the one process with exit 2 and one line."""
    for arg, expected in (('kx:=-1.0', 'kx'), ('switch_blend_time:=-1.0', 'switch_blend_time')):
        proc = subprocess.run([sys.executable, '-m', 'smnac_ros.nodes.controllers',
                               '--ros-args', '-p', arg], env=graph_env(DOMAIN + 3),
                              capture_output=True, text=True, timeout=30)
        assert proc.returncode == 2, proc.stderr
        line = proc.stderr.strip().splitlines()[-1]
        assert line.startswith('controllers: error: ') and expected in line, proc.stderr
