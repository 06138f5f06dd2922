"""``smnac sim`` as a user runs it: JSON keys, the human summary, one-line errors."""

import json
import subprocess
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.no_ros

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


def _json(*args):
    """Return the JSON of a run without its wall time (the one value that varies)."""
    proc = _run(*args, '--json')
    assert proc.returncode == 0, proc.stderr
    m = json.loads(proc.stdout)
    assert m.pop('wall_time_s') >= 0.0
    return m


#: what the SMNAC learns: the RBF weights of f^ and the input gains of g^ (the state file's keys)
LEARNED = ('theta_f', 'theta_g')


def test_train_on_ellipse_then_start_from_it(tmp_path):
    state = tmp_path / 'ellipse.json'
    assert _run('--trajectory', 'ellipse', '--duration', '20', '--save-state',
                str(state)).returncode == 0
    trained = json.loads(state.read_text())
    assert trained['format'].startswith('smnac_ros/')
    # frozen, a run started from the file ends with the file's learned values: it was loaded
    again, fresh = tmp_path / 'again.json', tmp_path / 'fresh.json'
    loaded = _json('--initial-state', str(state), '--no-adapt', '--duration', '5',
                   '--save-state', str(again))
    saved = json.loads(again.read_text())
    for key in LEARNED:
        assert saved[key] == trained[key], key
    # ... which a run without it does not (frozen at the untrained network), and the learned
    # f^ changes the commands
    plain = _json('--no-adapt', '--duration', '5', '--save-state', str(fresh))
    untrained = json.loads(fresh.read_text())
    assert untrained['theta_f'] != trained['theta_f']
    assert loaded['control_effort'] != plain['control_effort']


def test_no_adapt_freezes_what_the_smnac_learns(tmp_path):
    frozen, adapting = tmp_path / 'frozen.json', tmp_path / 'adapting.json'
    _json('--no-adapt', '--duration', '10', '--save-state', str(frozen))
    _json('--duration', '10', '--save-state', str(adapting))
    frozen, adapting = (json.loads(p.read_text()) for p in (frozen, adapting))
    # the network starts at zero weights and g^ at the nominal 1/theta1, 1/theta2
    assert np.all(np.array(frozen['theta_f']) == 0.0)
    assert frozen['theta_g'] == pytest.approx([1 / 0.3037, 1 / 0.2768], rel=1e-12)
    assert np.any(np.array(adapting['theta_f']) != 0.0)
    assert adapting['theta_g'] != frozen['theta_g']


def test_velocity_noise_is_in_the_odometry_velocities():
    common = ('--duration', '10', '--seed', '3')
    for controller in ('kinematic', 'smnac'):
        quiet = _json('--controller', controller, *common)
        noisy = _json('--controller', controller, *common, '--velocity-noise', '0.01,0.02')
        if controller == 'kinematic':
            # the kinematic law reads the pose only: the noise does not reach its commands
            assert noisy == quiet
        else:
            # the SMNAC reads the measured velocities: its commands get noisy (0.08 -> 0.54)
            assert noisy['chattering'] > 3.0 * quiet['chattering']
    # the noise is drawn from --seed: the same seed gives the same run, another one not
    assert _json('--controller', 'smnac', *common, '--velocity-noise', '0.01,0.02') == noisy
    other = _json('--controller', 'smnac', '--duration', '10', '--seed', '4',
                  '--velocity-noise', '0.01,0.02')
    assert other['chattering'] != noisy['chattering']


def test_nominal_theta_is_what_the_controller_believes():
    from smnac_ros.core.model import PIONEER_3DX
    common = ('--robot-theta', 'pioneer3dx', '--no-adapt', '--duration', '20',
              '--switch-at', '5')
    wrong = _json(*common)
    right = _json(*common, '--nominal-theta', 'pioneer3dx')
    assert wrong['nominal_theta'] == [0.3037, 0.2768, -0.0004018, 0.9835, 0.003818, 1.0725]
    assert right['nominal_theta'] == list(PIONEER_3DX.as_tuple())
    # frozen, the model-based SMNAC tracks the 3DX better believing the 3DX (16 against 71 um)
    assert right['steady_rms_error_m'] < 0.5 * wrong['steady_rms_error_m']
    six = _json(*common, '--nominal-theta', ','.join(str(v) for v in PIONEER_3DX.as_tuple()))
    assert six == right


def test_load_change_time_loads_the_robot_from_that_time_on():
    common = ('--duration', '10', '--switch-at', '5')
    none = _json(*common)
    loaded = _json(*common, '--load-change-time', '5', '--load-factor', '3')
    unit = _json(*common, '--load-change-time', '5', '--load-factor', '1')
    # before the payload the runs are the same, after it the robot is heavier
    assert loaded['rms_error_before_switch_m'] == none['rms_error_before_switch_m']
    assert loaded['rms_error_after_switch_m'] > 1.1 * none['rms_error_after_switch_m']
    # a payload of factor 1 changes nothing: the factor is what loads the robot
    assert unit == none


def test_profile_pioneer2dx_real_is_the_real_robots_odometry_and_link():
    common = ('--duration', '40', '--switch-at', '20')
    ideal = _json(*common)
    real = _json(*common, '--profile', 'pioneer2dx_real')
    assert (ideal['profile'], real['profile']) == ('ideal', 'pioneer2dx_real')
    # the quantised odometry makes the SMNAC's commands rougher, and the tracking worse
    assert real['chattering'] > 1.5 * ideal['chattering']
    assert real['steady_rms_error_m'] > ideal['steady_rms_error_m']
    assert _json(*common, '--profile', 'ideal') == ideal
    # at 0.04 s the 30 ms delay fits in a period: the run goes
    assert _json(*common, '--profile', 'pioneer2dx_real', '--control-period', '0.04')['finite']


@pytest.mark.parametrize('args, message', [
    (['--controller', 'pid'], "invalid choice: 'pid'"),
    (['--robot-theta', '1,2,3,4,5'], 'six numbers'),
    (['--trajectory-file', '/nonexistent/path.csv'], 'no such trajectory file'),
    (['--initial-state', '/nonexistent/state.json'], 'no such learned-state file'),
    (['--duration', '-1'], 'must be a positive number'),
    (['--switch-at', '500', '--duration', '10'], 'is not inside the run'),
    (['--params-file', '/nonexistent.yaml'], 'no such parameter file'),
    (['--profile', 'pioneer2dx_real', '--control-period', '0.03'],
     '--profile pioneer2dx_real has a 30 ms command delay: use a --control-period above'),
    (['--profile', 'real'], "invalid choice: 'real'"),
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
