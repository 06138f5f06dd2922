"""``smnac sim --accel-limits``, ``--plant wheelbase``, ``--payload``: the options and errors."""

import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.no_ros

CMD = [sys.executable, '-m', 'smnac_ros.cli', 'sim']


def _run(*args):
    return subprocess.run([*CMD, *args], capture_output=True, text=True, timeout=120)


def _json(*args):
    proc = _run('--controller', 'kinematic', '--duration', '30', *args, '--json')
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_the_options_choose_the_robot_and_say_so():
    plain = _json()
    ramped = _json('--accel-limits', '0.3,1.745')
    wheel = _json('--plant', 'wheelbase', '--payload', '10', '--payload-change-time', '12')
    assert 'accel_limits' not in plain and 'plant' not in plain
    assert ramped['accel_limits'] == [0.3, 1.745]
    assert ramped['steady_rms_error_m'] != plain['steady_rms_error_m']
    assert wheel['plant'] == 'wheelbase' and wheel['payload_schedule'] == [[12.0, 10.0]]
    assert wheel['robot_theta'] is None
    assert wheel['steady_rms_error_m'] != plain['steady_rms_error_m']


@pytest.mark.parametrize('args,message', [
    (['--accel-limits', '0.3'], 'needs two positive numbers A,ALPHA'),
    (['--accel-limits', '0,1'], 'needs two positive numbers A,ALPHA'),
    (['--plant', 'wheelbase', '--robot-theta', 'pioneer3dx'], 'has no theta'),
    (['--plant', 'wheelbase', '--load-change-time', '5'], 'has no theta'),
    (['--payload', '5'], 'need --plant wheelbase'),
    (['--plant', 'wheelbase', '--payload-change-time', '5'], 'needs --payload KG'),
])
def test_what_does_not_fit_is_one_line_and_exit_2(args, message):
    proc = _run('--duration', '5', *args)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr.strip().splitlines()[-1]
