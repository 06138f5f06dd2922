"""
``smnac demo --source teleop`` from the command line (ROS domain 143), short.

The demo runs pioneer_sim and smnac_controller (``velocity_source`` twist) as processes in
real time and is itself the teleop-like source; run for 14 s with Sw1 on at 7 s, it must print
the velocity error of the base alone and with the SMNAC, and write summary.json (the same
numbers) and the velocity figure.
"""

import json
import math
import subprocess
import sys

import pytest

from smnac_ros.cli import main as smnac_main
from smnac_ros.graph import graph_env

pytestmark = pytest.mark.timeout(150)

SMNAC = [sys.executable, '-m', 'smnac_ros.cli']
DOMAIN = 143


def test_the_teleop_demo_prints_and_writes_the_velocity_error_before_and_after(tmp_path):
    out = tmp_path / 'demo'
    proc = subprocess.run([*SMNAC, 'demo', '--source', 'teleop', '--duration', '14',
                           '--switch-at', '7', '--domain-id', str(DOMAIN), '--output', str(out)],
                          env=graph_env(DOMAIN), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    text = proc.stdout
    print(text)
    assert 'smnac demo --source teleop: ROS domain 143' in text
    assert 'Sw1 on at t = 7.' in text and 'SMNAC in the loop' in text
    s = json.loads((out / 'summary.json').read_text())
    line = next(x for x in text.splitlines() if 'velocity error RMS' in x)
    assert (f'base alone {s["base_alone_rms_u_error_m_s"]:.4f} m/s, '
            f'{s["base_alone_rms_omega_error_rad_s"]:.4f} rad/s') in line
    assert (f'with the SMNAC {s["smnac_rms_u_error_m_s"]:.4f} m/s, '
            f'{s["smnac_rms_omega_error_rad_s"]:.4f} rad/s') in line
    assert f'{s["ratio_u"]:.2f}x, {s["ratio_omega"]:.2f}x' in line
    # the windows: the base alone before the switch, the SMNAC after it and its blend
    assert s['base_alone_window_s'] == [0.0, pytest.approx(s['switch_time_s'], abs=1e-3)]
    assert s['smnac_window_s'][0] >= s['switch_time_s'] + 1.0 - 1e-3  # rounded to 1 ms
    assert s['smnac_window_s'][1] == 14.0
    for key in ('base_alone_rms_u_error_m_s', 'base_alone_rms_omega_error_rad_s',
                'smnac_rms_u_error_m_s', 'smnac_rms_omega_error_rad_s'):
        assert math.isfinite(s[key]) and 0.0 < s[key] < 1.0, key
    # about 10 Hz odometry and one command per sample; the source's three rates
    assert 120 <= s['odometry_samples'] <= 150 and s['commands'] >= 120
    assert 100 <= s['references_sent'] <= 200
    assert s['commands_within_limits'] is True and 'every one within the speed limits' in text
    assert s['stale_input_stops'] == 0 and s['rejected_velocity_references'] == 0
    fig = out / 'report' / 'velocity_tracking.png'
    assert s['report_figures'] == [str(fig)] and fig.stat().st_size > 20_000
    assert (out / 'logs' / 'smnac_controller.log').is_file()


@pytest.mark.parametrize('args,expected', [
    (['--profile', 'pioneer2dx_real'], '--source teleop takes no --trajectory-bag or --profile'),
    (['--switch-at', '60'], '--switch-at must be in [0, --duration)'),
    (['--domain-id', '300'], '--domain-id must be in 0..232'),
    (['--load-factor', '0'], '--load-factor must be > 0'),
])
def test_a_bad_teleop_demo_option_is_a_one_line_error(args, expected, capsys, tmp_path):
    code = smnac_main(['demo', '--source', 'teleop', '--output', str(tmp_path / 'x'), *args])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0], err
    assert not (tmp_path / 'x').exists()
