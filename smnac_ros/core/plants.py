"""
The robots the offline loop and ``pioneer_sim`` can simulate, by name.

:data:`PLANTS`: ``model`` is :class:`~smnac_ros.core.model.PioneerModel` (Eqs. 1-2 with the
scenario's theta, the package's own model: every result before plants existed), ``wheelbase``
is :class:`~smnac_ros.core.wheelbase.WheelBase` (a differential-drive chassis on PI
wheel-velocity loops with torque limits: a robot that is not Eq. 2). :func:`make_plant`
builds the one a :class:`~smnac_ros.core.loop.Scenario` names; :func:`plant_theta` is the
theta a plant announces (None: it has none), :func:`plant_payload` the payload it carries
(None: it has no mass), :func:`plant_setpoint` the setpoint of a firmware ramp inside it
(None: it has none); :func:`check_plant_fields` says which scenario fields a plant cannot take,
:func:`check_plant_disturbance` which disturbance.
"""

from __future__ import annotations

from typing import Any, Union

from smnac_ros.core.errors import ConfigError
from smnac_ros.core.model import Disturbance, PioneerModel, Theta
from smnac_ros.core.wheelbase import WheelBase
from smnac_ros.plants.mujoco_base import check_disturbance, MujocoBase

__all__ = ['Plant', 'PLANTS', 'check_plant_disturbance', 'check_plant_fields', 'make_plant',
           'plant_payload', 'plant_setpoint', 'plant_theta']

#: a simulated robot: what the loop, the drive and the simulator step (MujocoBase's module
#: imports without mujoco; only building one needs it)
Plant = Union[PioneerModel, WheelBase, MujocoBase]

#: plant names and what they are
PLANTS: dict[str, str] = {
    'model': 'PioneerModel: Eqs. 1-2 with the robot theta (the own model of the package)',
    'wheelbase': 'WheelBase: chassis, PI wheel-velocity loops, torque limits, payload '
                 '(not Eq. 2)',
    'mujoco': 'MujocoBase: a differential drive in the MuJoCo physics engine, wheel PI loops, '
              'torque and firmware acceleration limits, payload (not Eq. 2; pip install mujoco)',
}
#: the plants with a mass (a payload) and no theta
_MASSIVE = ('wheelbase', 'mujoco')


def check_plant_fields(plant: str, *, theta_changes: bool = False,
                       payload_changes: bool = False, options: bool = False) -> None:
    """
    Raise ConfigError for an unknown plant or what it cannot take.

    ``theta_changes``: a theta schedule or a load change (only ``model`` has a theta);
    ``payload_changes``: a payload schedule (only ``wheelbase`` has a mass); ``options``:
    plant options (only ``wheelbase`` has parameters beyond the scenario's).
    """
    if plant not in PLANTS:
        raise ConfigError(f'unknown plant {plant!r}; choose one of {", ".join(PLANTS)}')
    if plant in _MASSIVE and theta_changes:
        raise ConfigError(f'the {plant} plant has no theta (it is not Eq. 2): use '
                          'payload_schedule to change its mass, not theta_schedule or '
                          'load_change_time')
    if plant == 'model' and payload_changes:
        raise ConfigError('the model plant has no mass, only theta: a payload_schedule needs '
                          "plant 'wheelbase' or 'mujoco' (for the model use theta_schedule or "
                          'load_change_time)')
    if plant == 'model' and options:
        raise ConfigError("plant_options are the wheelbase's or mujoco's parameters: plant "
                          "'model' takes none (its robot is robot_theta)")


def make_plant(scn: Any) -> Plant:
    """
    Return the robot of scenario ``scn`` (its ``plant``), at rest at its initial pose.

    ``model``: exactly the :class:`PioneerModel` the loop always built; ``wheelbase``: a
    :class:`WheelBase` with the scenario's ``a``, speed limits, disturbance and seed and its
    ``plant_options`` (the WheelBase's own fields: mass, torque limit, gains ...); ``mujoco``:
    a :class:`~smnac_ros.plants.mujoco_base.MujocoBase` alike, its ``plant_options`` the
    fields of ``MujocoBaseParams`` (mujoco imported only then).

    Raises
    ------
    ConfigError
        an unknown plant, or a plant option it does not have or with an invalid value.

    """
    name = getattr(scn, 'plant', 'model')
    options = dict(getattr(scn, 'plant_options', None) or {})
    check_plant_fields(name, options=bool(options))
    if name == 'model':
        plant: Plant = PioneerModel(
            theta=scn.robot_theta, a=scn.a, max_linear_speed=scn.max_linear_speed,
            max_angular_speed=scn.max_angular_speed, disturbance=scn.disturbance,
            load_change_time=scn.load_change_time, loaded_theta=scn.loaded_theta,
            seed=scn.seed)
    elif name == 'mujoco':
        from smnac_ros.plants.mujoco_base import MujocoBase, MujocoBaseParams
        known = set(MujocoBaseParams.__dataclass_fields__)
        unknown = sorted(set(options) - known)
        if unknown:
            raise ConfigError(f'unknown mujoco option(s) {unknown}; choose from '
                              f'{", ".join(sorted(known))}')
        try:
            params = MujocoBaseParams(**options)
        except TypeError as err:
            raise ConfigError(f'mujoco options: {err}') from None
        plant = MujocoBase(params, a=scn.a, max_linear_speed=scn.max_linear_speed,
                           max_angular_speed=scn.max_angular_speed,
                           disturbance=scn.disturbance, seed=scn.seed)
    else:
        fixed = {'a', 'max_linear_speed', 'max_angular_speed', 'disturbance', 'seed', 'state'}
        known = set(WheelBase.__dataclass_fields__) - fixed
        unknown = sorted(set(options) - known)
        if unknown:
            raise ConfigError(f'unknown wheelbase option(s) {unknown}; choose from '
                              f'{", ".join(sorted(known))}')
        try:
            plant = WheelBase(a=scn.a, max_linear_speed=scn.max_linear_speed,
                              max_angular_speed=scn.max_angular_speed,
                              disturbance=scn.disturbance, seed=scn.seed, **options)
        except TypeError as err:
            raise ConfigError(f'wheelbase options: {err}') from None
    plant.reset(*scn.initial_pose)
    return plant


def plant_theta(plant: Plant) -> Theta | None:
    """Return the theta ``plant`` is in force with (None: a plant without theta)."""
    if isinstance(plant, PioneerModel):
        return plant.active_theta
    return None


def plant_payload(plant: Plant) -> float | None:
    """Return the payload (kg) ``plant`` carries now (None: a plant without a mass, the model)."""
    if isinstance(plant, WheelBase):
        return plant.payload_in_force
    if isinstance(plant, MujocoBase):
        return plant.payload
    return None


def plant_setpoint(plant: Plant) -> tuple[float, float] | None:
    """Return the ``(u, omega)`` setpoint of the firmware ramp inside ``plant`` (None: none)."""
    if isinstance(plant, MujocoBase):
        return plant.setpoint
    return None


def check_plant_disturbance(plant: Plant, disturbance: Disturbance) -> None:
    """Raise ConfigError if ``plant`` cannot take ``disturbance`` (mujoco: no slip delta_r)."""
    if isinstance(plant, MujocoBase):
        check_disturbance(disturbance)
