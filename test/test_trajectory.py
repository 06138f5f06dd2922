"""Reference trajectories: Eq. 57, time scale, CSV loading and its errors."""

import math

import pytest

from smnac_ros.core.errors import ConfigError, TrajectoryFileError
from smnac_ros.core.trajectory import circle, ellipse, figure8, load_csv, make_trajectory

pytestmark = pytest.mark.no_ros


def test_figure8_is_eq57():
    f = figure8()
    s = f.sample(10.0)
    assert s.x == pytest.approx(1.5 * math.sin(0.025 * math.pi * 10.0), abs=1e-15)
    assert s.y == pytest.approx(0.4 * math.sin(0.05 * math.pi * 10.0), abs=1e-15)
    assert s.vx == pytest.approx(1.5 * 0.025 * math.pi * math.cos(0.025 * math.pi * 10.0))
    assert s.ay == pytest.approx(-0.4 * (0.05 * math.pi) ** 2 * math.sin(0.05 * math.pi * 10))
    assert f.sample(0.0)[:2] == (0.0, 0.0)
    # period 80 s
    assert f.sample(80.0).x == pytest.approx(0.0, abs=1e-12)


def test_time_scale_runs_faster():
    f1, f4 = figure8(), figure8(time_scale=4.0)
    assert f4.sample(5.0).x == pytest.approx(f1.sample(20.0).x)
    assert f4.sample(5.0).vx == pytest.approx(4.0 * f1.sample(20.0).vx)
    with pytest.raises(ConfigError, match='time_scale'):
        figure8(time_scale=0.0)


def test_ellipse_and_circle_start_at_origin():
    for traj in (ellipse(), circle()):
        s = traj.sample(0.0)
        assert (s.x, s.y) == pytest.approx((0.0, 0.0), abs=1e-12)
        assert s.vx > 0.0
    c = circle(radius=1.0, period=60.0)
    s = c.sample(15.0)
    assert (s.x, s.y) == pytest.approx((1.0, 1.0), abs=1e-12)


def test_csv_positions_only_interpolates_and_derives_velocity(tmp_path):
    p = tmp_path / 'line.csv'
    p.write_text('t,x,y\n0,0,0\n1,0.5,0\n2,1.0,0.2\n')
    traj = load_csv(p)
    s = traj.sample(0.5)
    assert (s.x, s.y) == pytest.approx((0.25, 0.0))
    assert traj.sample(1.0).vx == pytest.approx(0.5)   # central difference
    assert traj.sample(1.5).y == pytest.approx(0.1)
    end = traj.sample(5.0)
    assert (end.x, end.y, end.vx, end.vy) == (1.0, 0.2, 0.0, 0.0)
    assert traj.duration == 2.0


def test_csv_with_velocities_and_time_scale(tmp_path):
    p = tmp_path / 'v.csv'
    p.write_text('# comment\nt,x,y,vx,vy\n0,0,0,1,0\n2,2,0,1,0\n')
    traj = load_csv(p, time_scale=2.0)
    s = traj.sample(0.5)  # scaled time 1.0
    assert s.x == pytest.approx(1.0)
    assert s.vx == pytest.approx(2.0)
    assert make_trajectory('file', 2.0, p).sample(0.5).x == pytest.approx(1.0)


@pytest.mark.parametrize('text, message', [
    ('', 'empty trajectory file'),
    ('a,b,c\n1,2,3\n', 'header must name columns t,x,y'),
    ('t,x,y\n0,0,0\n1,oops,0\n', 'line 3 holds a value that is not a number'),
    ('t,x,y\n0,0,0\n0,1,0\n', 'times must increase strictly'),
    ('t,x,y\n0,0,0\n', 'at least two rows'),
    ('t,x,y,vx\n0,0,0,1\n1,1,0,1\n', 'both vx and vy'),
    ('t,x,y\n0,0,0\n1,1\n', 'line 3 has 2 fields'),
    ('t,x,y\n0,0,0\n1,nan,0\n', 'non-finite'),
])
def test_csv_errors_name_file_and_line(tmp_path, text, message):
    p = tmp_path / 'bad.csv'
    p.write_text(text)
    with pytest.raises(TrajectoryFileError, match=message) as info:
        load_csv(p)
    assert str(p) in str(info.value)


def test_missing_file_and_unknown_name(tmp_path):
    with pytest.raises(TrajectoryFileError, match='no such trajectory file'):
        load_csv(tmp_path / 'nope.csv')
    with pytest.raises(ConfigError, match='unknown trajectory'):
        make_trajectory('square')
    with pytest.raises(ConfigError, match='needs a trajectory_file'):
        make_trajectory('file')
