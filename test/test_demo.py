"""
``smnac demo`` and ``smnac switch`` from the command line (ROS domains 80..82 and 100).

One full default demo (two laps of the figure eight, 160 s of sim time; the nominal 2DX picks
up a payload after Sw1) compared with ``smnac sim`` for the same scenario, adapting and frozen;
Ctrl-C stops every process; bad options are one line; a short demo recording sqlite3 under
the pioneer2dx_real odometry profile.
"""

import json
import math
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from smnac_ros.bag.reader import bag_info, read_messages
from smnac_ros.cli import main as smnac_main
from smnac_ros.graph import (
    DEFAULT_CONTROL_PERIOD,
    DEFAULT_DURATION,
    DEFAULT_LOAD_CHANGE_TIME,
    DEFAULT_LOAD_FACTOR,
    DEFAULT_ROBOT,
    DEFAULT_SWITCH_AT,
    DEFAULT_TIME_SCALE,
    DEFAULT_TRAJECTORY,
    graph_env,
)
from smnac_ros.nodes.pioneer_sim import parameter_table

pytestmark = pytest.mark.timeout(240)

SMNAC = [sys.executable, '-m', 'smnac_ros.cli']
#: what pioneer_sim accepts as its control_period: what --control-period must accept
PERIOD_RANGE = next(p.limits for p in parameter_table('ideal') if p.name == 'control_period')
#: ``smnac sim`` for the demo's default scenario
SIM_ARGS = ['sim', '--controller', 'smnac', '--trajectory', DEFAULT_TRAJECTORY,
            '--robot-theta', DEFAULT_ROBOT, '--switch-at', f'{DEFAULT_SWITCH_AT!r}',
            '--duration', f'{DEFAULT_DURATION!r}', '--control-period',
            f'{DEFAULT_CONTROL_PERIOD!r}', '--time-scale', f'{DEFAULT_TIME_SCALE!r}',
            '--load-change-time', f'{DEFAULT_LOAD_CHANGE_TIME!r}', '--load-factor',
            f'{DEFAULT_LOAD_FACTOR!r}', '--json']


def _children(pid):
    """Return the pids of the processes whose parent is ``pid`` (Linux /proc)."""
    out = []
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / 'stat').read_text()
            except OSError:
                continue
            if int(stat.rsplit(')', 1)[1].split()[1]) == pid:
                out.append(int(entry.name))
    return out


def _alive(pid):
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return False
    return stat.rsplit(')', 1)[1].split()[0] != 'Z'


def test_demo_with_defaults_runs_two_laps_fast_and_agrees_with_smnac_sim(tmp_path, capsys):
    out = tmp_path / 'demo'
    t0 = time.monotonic()
    proc = subprocess.run([*SMNAC, 'demo', '--domain-id', '80', '--output', str(out)],
                          env=graph_env(80), capture_output=True, text=True, timeout=200)
    wall = time.monotonic() - t0
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert f't =   10.0 s of {DEFAULT_DURATION:g} s' in proc.stdout
    assert f'Sw1 on at t = {DEFAULT_SWITCH_AT!r} s' in proc.stdout
    assert f'payload picked up at {DEFAULT_LOAD_CHANGE_TIME:g} s' in proc.stdout
    assert 'adapting' in proc.stdout and 'frozen' in proc.stdout
    demo = json.loads((out / 'summary.json').read_text())
    n = int(round(DEFAULT_DURATION / DEFAULT_CONTROL_PERIOD)) + 1
    assert demo['samples'] == demo['expected_samples'] == n
    assert demo['switch_time_s'] == demo['requested_switch_time_s'] == DEFAULT_SWITCH_AT
    assert demo['load_change_time_s'] == DEFAULT_LOAD_CHANGE_TIME
    assert demo['load_factor'] == DEFAULT_LOAD_FACTOR

    assert smnac_main(SIM_ARGS) == 0
    sim = json.loads(capsys.readouterr().out)
    assert smnac_main([*SIM_ARGS, '--no-adapt']) == 0
    frozen = json.loads(capsys.readouterr().out)
    with capsys.disabled():
        print(f'\nsmnac demo (defaults): {wall:.1f} s wall in all, {demo["wall_time_s"]} s for '
              f'{DEFAULT_DURATION:g} s of sim time ({demo["speedup"]}x real time); RMS error '
              f'before Sw1 {1000 * demo["rms_error_before_switch_m"]:.3f} mm (sim '
              f'{1000 * sim["rms_error_before_switch_m"]:.3f}), after '
              f'{1000 * demo["rms_error_after_switch_m"]:.4f} mm (sim '
              f'{1000 * sim["rms_error_after_switch_m"]:.4f}, frozen '
              f'{1000 * demo["frozen_rms_error_after_switch_m"]:.4f}); steady '
              f'{1000 * demo["steady_rms_error_m"]:.4f} mm (frozen '
              f'{1000 * demo["frozen_steady_rms_error_m"]:.4f})')
    assert wall < 100.0 and demo['speedup'] > 3.0
    # the frozen numbers are the core's on the same scenario: smnac sim --no-adapt exactly
    assert demo['frozen_rms_error_after_switch_m'] == pytest.approx(
        frozen['rms_error_after_switch_m'], rel=1e-12)
    assert demo['frozen_steady_rms_error_m'] == pytest.approx(
        frozen['steady_rms_error_m'], rel=1e-12)
    assert demo['frozen_finite'] is True
    # before the switch the graph is the offline loop to rounding; after it within 1 %
    # (the SMNAC's dead zone can turn rounding-level input differences into another step)
    assert demo['rms_error_before_switch_m'] == pytest.approx(
        sim['rms_error_before_switch_m'], rel=1e-9)
    for key in ('rms_error_after_switch_m', 'steady_rms_error_m', 'rms_error_m', 'max_error_m',
                'iae_m_s', 'control_effort', 'command_step_at_switch'):
        assert demo[key] == pytest.approx(sim[key], rel=1e-2, abs=1e-6), key
    assert sorted(p.name for p in (out / 'logs').iterdir()) == [
        'bag_recorder.log', 'kinematic_controller.log', 'pioneer_sim.log',
        'reference_publisher.log', 'smnac_controller.log']
    # recorded by default, and reported (test_demo_bag.py checks both in detail)
    assert (out / 'bag' / 'metadata.yaml').is_file()
    assert (out / 'report' / 'summary.json').is_file()
    assert 'learning.png' in demo['report_figures']
    # the payload change is in the bag: the report sees the true theta change once, at the
    # step that reached the payload time (the time pioneer_sim puts in the message)
    changes = demo['report_true_theta_change_times_s']
    assert len(changes) == 1
    assert DEFAULT_LOAD_CHANGE_TIME <= changes[0] <= (
        DEFAULT_LOAD_CHANGE_TIME + DEFAULT_CONTROL_PERIOD + 1e-9)
    assert len(demo['report_windowed_rms_after_switch_m']) == math.ceil(
        (DEFAULT_DURATION - DEFAULT_SWITCH_AT) / 10.0 - 1e-9)


def test_ctrl_c_stops_the_demo_and_every_process_it_started(tmp_path):
    proc = subprocess.Popen([*SMNAC, 'demo', '--domain-id', '81', '--output', str(tmp_path)],
                            env=graph_env(81), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        line = ''
        deadline = time.monotonic() + 60.0
        while 't =   10.0' not in line and time.monotonic() < deadline:
            line = proc.stdout.readline()
            assert line or proc.poll() is None, proc.stderr.read()
        children = _children(proc.pid)
        assert len(children) == 5  # the four nodes and bag_recorder
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=40)
        err = proc.stderr.read()
        assert rc == 130 and 'interrupted' in err, err
        assert not [pid for pid in children if _alive(pid)]
        # the recorder closed the bag of the run so far
        assert (tmp_path / 'bag' / 'metadata.yaml').is_file(), err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.parametrize('args,expected', [
    (['--duration', '-5'], '--duration must be > 0 s'),
    (['--switch-at', '200'], '--switch-at must be in [0, --duration)'),
    (['--robot-theta', '1,2,3'], '--robot-theta needs six numbers'),
    (['--domain-id', '300'], '--domain-id must be in 0..101'),
    (['--control-period', '5'],
     f'--control-period must be in [{PERIOD_RANGE[0]:g}, {PERIOD_RANGE[1]:g}] s'),
    (['--control-period', f'{PERIOD_RANGE[0] / 2:g}'], '--control-period must be in'),
    (['--storage', 'zip'], "invalid choice: 'zip'"),
    (['--load-factor', '0'], '--load-factor must be > 0'),
    (['--load-change-time', '90', '--no-load-change'], 'not allowed with argument'),
    (['--duration', 'long'], "not a number: 'long'"),
])
def test_a_bad_demo_option_is_a_one_line_error(args, expected, capsys, tmp_path):
    try:
        code = smnac_main(['demo', '--output', str(tmp_path / 'x'), *args])
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0], err
    assert not (tmp_path / 'x').exists()


def test_demo_records_sqlite3_under_the_pioneer2dx_real_profile(tmp_path):
    """The shortest demo with both options: a sqlite3 bag, quantised odometry, the report."""
    out = tmp_path / 'demo'
    proc = subprocess.run([*SMNAC, 'demo', '--domain-id', '100', '--output', str(out),
                           '--duration', '3', '--switch-at', '1', '--no-load-change',
                           '--storage', 'sqlite3', '--profile', 'pioneer2dx_real'],
                          env=graph_env(100), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert '(sqlite3)' in proc.stdout
    assert 'adaptation off, under the odometry profile pioneer2dx_real' in proc.stdout
    demo = json.loads((out / 'summary.json').read_text())
    assert demo['profile'] == 'pioneer2dx_real'
    assert 'under the odometry profile pioneer2dx_real' in demo['frozen_scenario']
    assert demo['samples'] == demo['expected_samples'] == 31
    assert demo['switch_time_s'] == 1.0
    info = bag_info(out / 'bag')
    assert info.storage == 'sqlite3' and list((out / 'bag').glob('*.db3'))
    # the profile's odometry: whole millimetres, a 1/4096 turn (ideal odometry is neither)
    odom = read_messages(out / 'bag', ['/odom'], plain=False)['/odom']
    x = np.array([m.pose.pose.position.x for _, m in odom])
    assert len(x) >= 30 and np.any(np.abs(x) > 0.01)
    assert np.allclose(x, np.round(x * 1000.0) / 1000.0, atol=1e-12)
    assert (out / 'report' / 'summary.json').is_file()


def test_smnac_switch_without_a_controller_exits_non_zero_in_time():
    t0 = time.monotonic()
    proc = subprocess.run([*SMNAC, 'switch', 'on', '--timeout', '1', '--namespace', 'robot7'],
                          env=graph_env(82), capture_output=True, text=True, timeout=30)
    assert proc.returncode == 1
    assert 'no service /robot7/smnac_controller/sw1 within 1 s' in proc.stderr
    assert time.monotonic() - t0 < 15.0
