"""``smnac sim`` as a user runs it: JSON keys, the human summary, one-line errors."""

import json
import subprocess
import sys

import pytest

CMD = [sys.executable, '-m', 'smnac_ros.cli', 'sim']


def _run(*args):
    return subprocess.run([*CMD, *args], capture_output=True, text=True, timeout=120)


def test_json_has_the_contract_keys():
    proc = _run('--controller', 'smnac', '--trajectory', 'figure8', '--duration', '40',
                '--switch-at', '20', '--json')
    assert proc.returncode == 0, proc.stderr
    m = json.loads(proc.stdout)
    for key in ('rms_error_m', 'steady_rms_error_m', 'max_error_m', 'iae_m_s',
                'rms_error_after_switch_m', 'control_effort', 'finite'):
        assert key in m
    assert m['finite'] is True
    assert m['rms_error_after_switch_m'] < m['rms_error_before_switch_m']


def test_human_summary():
    proc = _run('--controller', 'kinematic', '--duration', '20')
    assert proc.returncode == 0, proc.stderr
    assert 'distance error' in proc.stdout and 'RMS' in proc.stdout


def test_train_on_ellipse_then_start_from_it(tmp_path):
    state = tmp_path / 'ellipse.json'
    assert _run('--trajectory', 'ellipse', '--duration', '20', '--save-state',
                str(state)).returncode == 0
    assert json.loads(state.read_text())['format'].startswith('smnac_ros/')
    proc = _run('--initial-state', str(state), '--duration', '20', '--json')
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize('args, message', [
    (['--controller', 'pid'], "invalid choice: 'pid'"),
    (['--robot-theta', '1,2,3,4,5'], 'six numbers'),
    (['--trajectory-file', '/nonexistent/path.csv'], 'no such trajectory file'),
    (['--initial-state', '/nonexistent/state.json'], 'no such learned-state file'),
    (['--duration', '-1'], 'must be a positive number'),
    (['--switch-at', '500', '--duration', '10'], 'is not inside the run'),
    (['--params-file', '/nonexistent.yaml'], 'no such parameter file'),
])
def test_bad_input_is_one_line_and_exit_2(args, message):
    proc = _run(*args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr
    assert 'Traceback' not in proc.stderr


def test_output_writes_a_bag_and_its_report(tmp_path):
    out = tmp_path / 'run'
    proc = _run('--duration', '30', '--switch-at', '10', '--output', str(out), '--json')
    assert proc.returncode == 0, proc.stderr
    m = json.loads(proc.stdout)
    summary = json.loads((out / 'report' / 'summary.json').read_text())
    assert summary['rms_error_after_switch_m'] == pytest.approx(m['rms_error_after_switch_m'])
    assert (out / 'bag' / 'metadata.yaml').is_file()
    assert (out / 'report' / 'fig7_error.png').is_file()
    again = _run('--duration', '30', '--output', str(out))
    assert again.returncode == 2 and 'exists' in again.stderr
