"""
Node parameters: one :class:`Param` table per node.

Each table is declared with descriptors and updated at runtime through the same core checks.

- :func:`declare_params` declares every row with a ``ParameterDescriptor`` (description,
  range, read-only); a bad start value is a ConfigError naming the parameter and what is
  allowed. Every number has a range: a scalar's is the descriptor's (ROS enforces it), an
  array's applies to each element (or one range per element), checked here at start and on
  every update, since ROS has no ranges for arrays (:func:`check_elements`).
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
    'check_elements',
    'element_limits',
    'validate_updates',
    'PLAUSIBILITY_PARAMS',
    'plausibility_limits',
    'THETA_LIMITS',
]

#: the range of each of theta1..theta6 (Eq. 2) of a ``theta`` parameter: theta1, theta2,
#: theta4, theta6 > 0 (a mass, an inertia, two dampings), theta3 and theta5 of either sign
THETA_LIMITS = ((1e-6, 1e3), (1e-6, 1e3), (-1e3, 1e3), (1e-6, 1e3), (-1e3, 1e3), (1e-6, 1e3))


class Param(NamedTuple):
    """
    One row of a node's parameter table.

    ``default`` is the value, or a ``rclpy.parameter.Parameter.Type`` for a parameter of that
    type without a default (its value is None unless given). ``limits`` is ``(low, high)``
    (inclusive) of a scalar number or of each element of an array of numbers, or, for an
    array of a fixed length, a tuple of one ``(low, high)`` per element; ``read_only``
    parameters can only be given at start (``--ros-args -p`` or ``--params-file``);
    ``constraints`` is shown to a user as the descriptor's ``additional_constraints``;
    ``setting``: the SmnacConfig field's Setting, whose check (and its reason) an array's
    elements go through.
    """

    name: str
    default: Any
    description: str
    limits: tuple[float, float] | tuple[tuple[float, float], ...] | None = None
    read_only: bool = False
    constraints: str = ''
    setting: Setting | None = None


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
    return Param(meta.name, default, meta.description, meta.limits,
                 read_only=meta.read_only, constraints=meta.allowed(),
                 setting=None if scalar else meta)


def setting_params(config: SmnacConfig) -> list[Param]:
    """Return the rows of every SmnacConfig field, in field order, starting at ``config``."""
    return [setting_param(meta, getattr(config, name)) for name, meta in settings().items()]


def _is_array(p: Param) -> bool:
    """Return whether ``p`` is an array of numbers (a list default or an array type)."""
    if isinstance(p.default, Parameter.Type):
        return p.default in (Parameter.Type.DOUBLE_ARRAY, Parameter.Type.INTEGER_ARRAY)
    return isinstance(p.default, (list, tuple)) and bool(p.default) and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in p.default)


def element_limits(p: Param, count: int) -> list[tuple[float, float]] | None:
    """Return the range of each of ``count`` elements of the array ``p`` (None: no range)."""
    if p.limits is None:
        return None
    if isinstance(p.limits[0], (tuple, list)):
        return [tuple(lim) for lim in p.limits]  # type: ignore[misc]
    return [p.limits] * count  # type: ignore[list-item]


#: how a message counts the elements of an array
_COUNT = {2: 'two', 3: 'three', 5: 'five', 6: 'six'}


def _range_words(lo: float, hi: float) -> str:
    return f'>= {lo:g} and <= {hi:g}'


def check_elements(p: Param, value: Any) -> None:
    """
    Check each element of the array ``value`` of the parameter ``p`` against its range.

    The SmnacConfig fields go through their Setting's check (the same reason as offline). An
    array of a fixed length given with another length is left to the node's own check, which
    names what the elements are.

    Raises
    ------
    ConfigError
        naming the parameter, the element, its value and the range.

    """
    if p.setting is not None:
        p.setting.check(p.name, value)
        return
    items = list(value)
    limits = element_limits(p, len(items))
    if limits is None:
        return
    if len(limits) != len(items):
        return  # the node's own parser says how many it needs (parse_theta, ...)
    uniform = all(lim == limits[0] for lim in limits)
    count = _COUNT.get(len(items), str(len(items)))
    for i, (v, (lo, hi)) in enumerate(zip(items, limits)):
        if not (isinstance(v, (int, float)) and not isinstance(v, bool) and lo <= v <= hi):
            where = f'each of its {count} numbers' if uniform else f'element {i + 1} of {count}'
            raise ConfigError(f'{p.name} ({where}) must be {_range_words(lo, hi)}, got '
                              f'{v!r} in {items}')


def _allowed(p: Param) -> str:
    """Return the descriptor's ``additional_constraints``: the constraints and an array's range."""
    if p.setting is not None or not _is_array(p) or p.limits is None:
        return p.constraints
    if isinstance(p.limits[0], (tuple, list)):
        words = 'elements in ' + ', '.join(f'[{lo:g}, {hi:g}]' for lo, hi in p.limits)
    else:
        words = f'each {_range_words(*p.limits)}'  # type: ignore[misc]
    return '; '.join(t for t in (p.constraints, words) if t)


def _descriptor(p: Param) -> ParameterDescriptor:
    desc = ParameterDescriptor(name=p.name, description=p.description, read_only=p.read_only,
                               additional_constraints=_allowed(p))
    if p.limits is not None and not _is_array(p):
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
            if p.limits is not None and not _is_array(p):
                allowed += f' in [{p.limits[0]}, {p.limits[1]}]'
            raise ConfigError(f'parameter {p.name} ({p.description}): {exc}; expected '
                              f'{allowed}') from None
    arrays = {p.name: p for p in table if _is_array(p) and p.limits is not None}
    for name, p in arrays.items():
        if values[name] is not None:
            try:
                check_elements(p, values[name])
            except ConfigError as exc:
                raise ConfigError(f'parameter {name} ({p.description}): {exc}') from None
    if arrays:
        node.add_on_set_parameters_callback(lambda params: _check_arrays(node, arrays, params))
    return values


def _check_arrays(node: Node, arrays: dict[str, Param],
                  params: list[Parameter]) -> SetParametersResult:
    """Refuse an update that puts an element of an array outside its range (the reason)."""
    for q in params:
        p = arrays.get(q.name)
        if p is None or q.value is None:
            continue
        try:
            check_elements(p, q.value)
        except ConfigError as exc:
            node.get_logger().warning(f'refused parameter update of {q.name}: {exc}')
            return SetParametersResult(successful=False, reason=str(exc))
        except TypeError as exc:
            return SetParametersResult(successful=False, reason=f'invalid value: {exc}')
    return SetParametersResult(successful=True)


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
          (1e-3, 1e3), constraints='two numbers'),
    Param('plausible_acceleration', list(Limits().acceleration), 'largest plausible '
          'acceleration (m/s^2, rad/s^2) between two consecutive odometry messages',
          (1e-3, 1e6), constraints='two numbers'),
    Param('plausible_velocity_step', list(Limits().step), 'change of the odometry velocities '
          'allowed between two messages on top of that acceleration (noise, quantisation; '
          'm/s, rad/s)', (1e-6, 1e3), constraints='two numbers'),
    Param('plausible_position', Limits().position, 'largest plausible |x|, |y| of a pose or '
          'a reference point in the odom frame (m)', (1e-3, 1e12)),
]


def plausibility_limits(values: dict[str, Any]) -> Limits:
    """Return the :class:`Limits` of the ``plausible_*`` parameter values (ConfigError)."""
    return Limits(speed=values['plausible_speed'],
                  acceleration=values['plausible_acceleration'],
                  step=values['plausible_velocity_step'],
                  position=values['plausible_position'])
