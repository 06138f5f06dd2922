"""``smnac bench tracking --plant``: the rows of robots that are not Eq. 2."""

import pytest

from smnac_ros.bench import scenarios as sc
from smnac_ros.bench import tracking

pytestmark = pytest.mark.no_ros


def test_the_plant_rows_are_beside_the_model_rows():
    model = tracking.cases(quick=True)
    wheel = tracking.cases(quick=True, plant='wheelbase')
    assert {c.robot.name for c in wheel} == set(sc.PLANT_ROBOTS)
    assert not {c.robot.name for c in model} & set(sc.PLANT_ROBOTS)
    n = len(sc.PLANT_ROBOTS) * len(sc.PATHS) * len(sc.PERIODS)
    assert len(tracking.cases(plant='wheelbase')) == n
    mj = tracking.cases(quick=True, plant='mujoco')
    assert {c.robot.name for c in mj} == set(sc.MUJOCO_ROBOTS)
    assert [c.key for c in tracking.cases(quick=True, plant='all')] == [
        c.key for c in model + wheel + mj]
    with pytest.raises(ValueError, match='unknown plant'):
        tracking.cases(plant='gazebo')


def test_a_wheelbase_row_has_its_kinematic_and_frozen_twins_and_no_oracle():
    robot = sc.PLANT_ROBOTS['wheelbase-pickup']
    case = sc.Case(robot, sc.PATHS['figure8x4'], 0.1)
    scn = tracking._scenario(case, tracking.SmnacConfig())
    assert scn.plant == 'wheelbase' and scn.accel_limits == sc.PIONEER_ACCEL
    assert scn.payload_schedule == [(0.3 * 40.0, 10.0)]
    row = tracking.run_case(case, controllers=('kinematic', 'frozen', 'oracle', 'twin'))
    assert row['kinematic']['steady_rms_error_m'] > 0.0
    assert row['frozen']['steady_rms_error_m'] > 0.0
    assert 'oracle' not in row and 'twin' not in row
    table = tracking.format_table([row])
    assert 'wheelbase-pickup/figure8x4/0.1' in table
    # the firmware ramp in front of Eq. 2 keeps its theta: it has an oracle
    ramped = sc.Case(sc.PLANT_ROBOTS['ramped2dx'], sc.PATHS['figure8x4'], 0.1)
    assert tracking._scenario(ramped, tracking.SmnacConfig()).plant == 'model'
    assert not sc.PLANT_ROBOTS['ramped2dx'].ends_nominal(sc.PIONEER_2DX)


def test_a_mujoco_row_is_told_what_its_name_says_and_measured_on_the_odometry():
    told = sc.MUJOCO_ROBOTS['mj-p-pickup+limits']
    case = sc.Case(told, sc.PATHS['figure8'], 0.1)
    scn = tracking._scenario(case, tracking.SmnacConfig())
    assert scn.plant == 'mujoco' and scn.error_frame == 'odometry'
    assert scn.plant_options == {'kp': 0.08, 'ki': 0.0}
    assert scn.payload_schedule == [(0.3 * 160.0, 10.0)]
    assert (scn.smnac.max_linear_acceleration, scn.smnac.max_angular_acceleration) == \
        sc.PIONEER_ACCEL
    assert scn.smnac.velocity_noise == (0.0045, 0.008)
    untold = tracking._scenario(sc.Case(sc.MUJOCO_ROBOTS['mj-p-pickup'], sc.PATHS['figure8'],
                                        0.1), tracking.SmnacConfig())
    assert untold.smnac.max_linear_acceleration == 0.0


def test_the_error_frame_is_the_pose_the_metrics_measure():
    from smnac_ros.core.loop import Scenario, simulate
    from smnac_ros.core.trajectory import figure8
    base = {'controller': 'kinematic', 'duration': 8.0, 'trajectory': figure8(), 'plant': 'mujoco'}
    truth = simulate(Scenario(**base))
    odo = simulate(Scenario(**base, error_frame='odometry'))
    # the same run: the dead reckoning drifts from the truth, so the errors differ
    assert truth.cmd.tolist() == odo.cmd.tolist()
    assert truth.metrics['rms_error_m'] != odo.metrics['rms_error_m']
    with pytest.raises(Exception, match='unknown error frame'):
        simulate(Scenario(**base, error_frame='map'))
