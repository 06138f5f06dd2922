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
    assert [c.key for c in tracking.cases(quick=True, plant='all')] == [
        c.key for c in model + wheel]
    n = len(sc.PLANT_ROBOTS) * len(sc.PATHS) * len(sc.PERIODS)
    assert len(tracking.cases(plant='wheelbase')) == n
    with pytest.raises(ValueError, match='unknown plant'):
        tracking.cases(plant='mujoco')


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
