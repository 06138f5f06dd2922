"""
Node parameters: one :class:`Param` table per node.

Each table is declared with descriptors and updated at runtime through the same core checks.

- :func:`declare_params` declares every row with a ``ParameterDescriptor`` (description,
  range, read-only); a bad start value is a ConfigError naming the parameter and what is
  allowed.
- :func:`validate_updates`, the pattern every node uses for runtime updates: the candidate
  values are checked by the same core constructors that check the start-up values; a
  refusal names the reason and changes nothing, an accepted update is applied in a post-set
  callback.
- :func:`setting_params`, the rows of the SmnacConfig fields, made from each field's
  :class:`~smnac_ros.core.smnac.config.Setting` (description, range, read-only), not
  written again in a node.
- :data:`PLAUSIBILITY_PARAMS`, the ``plausible_*`` parameters of the nodes that check their
  inputs, and :func:`plausibility_limits` from their values.
"""

from __future__ import annotations

from typing import Any, Callable, Iterable, NamedTuple, Sequence

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from smnac_ros.core.errors import ConfigError, SmnacError
from smnac_ros.core.plausibility import Limits
from smnac_ros.core.smnac.config import Setting, settings, SmnacConfig

__all__ = [
    'Param',
    'declare_params',
    'setting_param',
    'setting_params',
    'current_params',
    'validate_updates',
    'PLAUSIBILITY_PARAMS',
    'plausibility_limits',
]


class Param(NamedTuple):
    """
    One row of a node's parameter table.

    ``default`` is the value, or a ``rclpy.parameter.Parameter.Type`` for a parameter of that
    type without a default (its value is None unless given). ``limits`` is ``(low, high)``
    (inclusive) for a scalar number; ``read_only`` parameters can only be given at start
    (``--ros-args -p`` or ``--params-file``); ``constraints`` is shown to a user as the
    descriptor's ``additional_constraints``.
    """

    name: str
    default: Any
    description: str
    limits: tuple[float, float] | None = None
    read_only: bool = False
    constraints: str = ''


def setting_param(meta: Setting, value: Any) -> Param:
    """
    Return the row of the parameter ``meta.name`` with the start value ``value``.

    Description, read-only and what is allowed (``additional_constraints``) come from
    ``meta``; a scalar number's range becomes the descriptor's range, which ROS enforces.

    Raises
    ------
    ValueError
        a scalar number's range is open at its lower end: ROS ranges are closed.

    """
    scalar = meta.size == 1 and meta.kind in (int, float)
    if scalar and meta.limits is not None and meta.low_open:
        raise ValueError(f'{meta.name}: a ROS parameter range is closed, this one is open '
                         f'({meta.range_text()})')
    default = [float(x) for x in value] if isinstance(value, tuple) else value
    return Param(meta.name, default, meta.description, meta.limits if scalar else None,
                 read_only=meta.read_only, constraints=meta.allowed())


def setting_params(config: SmnacConfig) -> list[Param]:
    """Return the rows of every SmnacConfig field, in field order, starting at ``config``."""
    return [setting_param(meta, getattr(config, name)) for name, meta in settings().items()]


def _descriptor(p: Param) -> ParameterDescriptor:
    desc = ParameterDescriptor(name=p.name, description=p.description, read_only=p.read_only,
                               additional_constraints=p.constraints)
    if p.limits is not None:
        lo, hi = p.limits
        if isinstance(p.default, bool):
            pass
        elif isinstance(p.default, int):
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        elif isinstance(p.default, float):
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                            to_value=float(hi), step=0.0)]
    return desc


#: what a value of each parameter type looks like, for the error of a wrong one
_TYPE_HINTS = {
    Parameter.Type.BOOL: 'true or false',
    Parameter.Type.INTEGER: 'an integer',
    Parameter.Type.DOUBLE: 'a decimal number such as 1.0',
    Parameter.Type.STRING: 'a string',
    Parameter.Type.BOOL_ARRAY: 'a list of true or false',
    Parameter.Type.INTEGER_ARRAY: 'a list of integers such as [1, 2]',
    Parameter.Type.DOUBLE_ARRAY: 'a list of decimal numbers such as [1.0, 2.0]',
    Parameter.Type.STRING_ARRAY: "a list of strings such as ['a', 'b']",
    Parameter.Type.BYTE_ARRAY: 'a list of bytes',
}


def _type_hint(default: Any) -> str:
    if isinstance(default, Parameter.Type):
        kind = default
    elif isinstance(default, (list, tuple)) and not default:
        return 'a list'
    else:
        try:
            kind = Parameter.Type.from_parameter_value(default)
        except TypeError:  # not a parameter value: declare_parameter refuses it anyway
            return type(default).__name__
    return _TYPE_HINTS.get(kind, kind.name.lower())


def declare_params(node: Node, table: Sequence[Param]) -> dict[str, Any]:
    """
    Declare every parameter of ``table`` with its descriptor; return ``{name: value}``.

    Raises
    ------
    ConfigError
        a value given at start has the wrong type or lies outside its range (the message
        names the parameter, the value and what is allowed).

    """
    values = {}
    for p in table:
        try:
            values[p.name] = node.declare_parameter(p.name, p.default, _descriptor(p)).value
        except ParameterException as exc:
            allowed = _type_hint(p.default)
            if p.limits is not None:
                allowed += f' in [{p.limits[0]}, {p.limits[1]}]'
            raise ConfigError(f'parameter {p.name} ({p.description}): {exc}; expected '
                              f'{allowed}') from None
    return values


def current_params(node: Node, names: Iterable[str]) -> dict[str, Any]:
    """Return the current values of the parameters ``names``."""
    return {n: node.get_parameter(n).value for n in names}


def validate_updates(node: Node, names: Iterable[str],
                     check: Callable[[dict[str, Any], set[str]], None],
                     apply: Callable[[dict[str, Any], set[str]], None]) -> None:
    """
    Install the runtime-update pattern for the parameters ``names``.

    ``check(candidate, changed)`` gets every parameter's value as it would be after the update
    and the set of names that change; it raises a :class:`SmnacError` (usually ConfigError)
    to refuse the update, whose message becomes the reason returned to the caller, and then
    nothing changes. ``apply(values, changed)`` runs after an accepted update.
    """
    names = list(names)

    def on_set(params: list[Parameter]) -> SetParametersResult:
        candidate = current_params(node, names)
        changed = set()
        for p in params:
            if p.name in candidate:
                candidate[p.name] = p.value
                changed.add(p.name)
        if not changed:
            return SetParametersResult(successful=True)
        try:
            check(candidate, changed)
        except SmnacError as exc:
            node.get_logger().warning(f'refused parameter update of {", ".join(sorted(changed))}'
                                      f': {exc}')
            return SetParametersResult(successful=False, reason=str(exc))
        except (TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=f'invalid value: {exc}')
        return SetParametersResult(successful=True)

    def on_post_set(params: list[Parameter]) -> None:
        changed = {p.name for p in params if p.name in names}
        if changed:
            apply(current_params(node, names), changed)

    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(on_post_set)


#: the plausibility bounds (:class:`~smnac_ros.core.plausibility.Limits`) as node parameters
PLAUSIBILITY_PARAMS = [
    Param('plausible_speed', list(Limits().speed), 'largest plausible |u| (m/s) and |omega| '
          '(rad/s) of an input (odometry, velocity reference, command); beyond: rejected',
          constraints='two numbers > 0'),
    Param('plausible_acceleration', list(Limits().acceleration), 'largest plausible '
          'acceleration (m/s^2, rad/s^2) between two consecutive odometry messages',
          constraints='two numbers > 0'),
    Param('plausible_velocity_step', list(Limits().step), 'change of the odometry velocities '
          'allowed between two messages on top of that acceleration (noise, quantisation; '
          'm/s, rad/s)', constraints='two numbers > 0'),
    Param('plausible_position', Limits().position, 'largest plausible |x|, |y| of a pose or '
          'a reference point in the odom frame (m)', (1e-3, 1e12)),
]


def plausibility_limits(values: dict[str, Any]) -> Limits:
    """Return the :class:`Limits` of the ``plausible_*`` parameter values (ConfigError)."""
    return Limits(speed=values['plausible_speed'],
                  acceleration=values['plausible_acceleration'],
                  step=values['plausible_velocity_step'],
                  position=values['plausible_position'])
