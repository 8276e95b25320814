"""ROS 2 parameters from spec'd dataclasses (see :mod:`auv_common.fields`).

Each dataclass field becomes one read-only parameter with a descriptor (description with the paper's
symbol and unit, range). Values from the params file are checked here, before the core sees them, so
that a bad file ends the node with one line naming the parameter. An integer given for a float
parameter is accepted as that float (``2`` for ``2.0``); anything else of the wrong type is an error.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from typing import Any, Iterable, Mapping

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from auv_common.fields import FieldSpec, field_specs

# Parameters that rclpy itself declares or reads on every node.
_RCLPY_PARAMETERS = ("use_sim_time", "start_type_description_service")


class ConfigurationError(ValueError):
    """A parameter or configuration value that the node cannot run with; ``parameters`` names the
    parameters it is about, where that is known (a supervisor uses them to say where the value came from)."""

    def __init__(self, message: str, parameters: Iterable[str] = ()) -> None:
        super().__init__(message)
        self.parameters = tuple(parameters)


def _descriptor(name: str, spec: FieldSpec, kind: type) -> ParameterDescriptor:
    text = f"{spec.description} [{spec.symbol}, {spec.unit}]" if spec.symbol else spec.description
    descriptor = ParameterDescriptor(name=name, description=text, read_only=True)
    if kind is float and math.isfinite(spec.minimum) and math.isfinite(spec.maximum):
        descriptor.floating_point_range = [FloatingPointRange(from_value=spec.minimum, to_value=spec.maximum)]
    elif kind is int and math.isfinite(spec.minimum) and math.isfinite(spec.maximum):
        descriptor.integer_range = [IntegerRange(from_value=int(spec.minimum), to_value=int(spec.maximum), step=1)]
    if not descriptor.floating_point_range and not descriptor.integer_range and kind in (float, int):
        bounds = []
        if math.isfinite(spec.minimum):
            bounds.append(f"≥ {spec.minimum}")
        if math.isfinite(spec.maximum):
            bounds.append(f"≤ {spec.maximum}")
        descriptor.additional_constraints = " and ".join(bounds)
    return descriptor


def _field_kind(cls: type, f: dataclasses.Field) -> tuple[type, type | None]:
    """(scalar type, element type for lists) of a dataclass field from its annotation."""
    hint = typing.get_type_hints(cls)[f.name]
    origin = typing.get_origin(hint)
    if origin in (list, tuple):
        return list, typing.get_args(hint)[0]
    return hint, None


def _coerce(name: str, value: Any, kind: type, element: type | None) -> Any:
    def scalar(item: Any, target: type) -> Any:
        if target is float and isinstance(item, int) and not isinstance(item, bool):
            return float(item)
        if target is bool and not isinstance(item, bool) or target is not bool and isinstance(item, bool):
            raise ConfigurationError(f"parameter '{name}' must be of type {target.__name__}, got {item!r}", (name,))
        if not isinstance(item, target):
            raise ConfigurationError(f"parameter '{name}' must be of type {target.__name__}, got {item!r}", (name,))
        return item

    if kind is list:
        if value is None:  # an empty YAML list has no type
            return []
        if not isinstance(value, (list, tuple)) and not hasattr(value, "tolist"):
            raise ConfigurationError(f"parameter '{name}' must be a list of {element.__name__}, got {value!r}",
                                     (name,))
        return [scalar(item, element) for item in (value.tolist() if hasattr(value, "tolist") else value)]
    return scalar(value, kind)


_PARAMETER_TYPES = {float: Parameter.Type.DOUBLE, int: Parameter.Type.INTEGER, bool: Parameter.Type.BOOL,
                    str: Parameter.Type.STRING}
_ARRAY_TYPES = {float: Parameter.Type.DOUBLE_ARRAY, int: Parameter.Type.INTEGER_ARRAY,
                str: Parameter.Type.STRING_ARRAY, bool: Parameter.Type.BOOL_ARRAY}


def declare_dataclasses(node: Node, *groups: tuple[type, str]) -> list[Any]:
    """Declare the parameters of every (dataclass, name prefix) group, then build the instances.

    Every field becomes one read-only parameter; the defaults are the dataclass defaults and the params
    file overrides them. The order of the checks is the one that gives the clearest message: a wrong
    type, a non-finite number or a value out of range names its parameter at once; then any parameter
    in the file that no group declares (a typo) is reported before the values are checked against each
    other. Raises ConfigurationError. :func:`settings_from_values` makes the same checks without a node.
    """
    overrides = {name: p.value for name, p in node._parameter_overrides.items()}  # the params file's values
    declared = []
    for cls, prefix in groups:
        values = _field_values(cls, prefix, overrides)
        for f, spec in field_specs(cls):
            name = prefix + f.name
            kind, element = _field_kind(cls, f)
            value = values[f.name]
            if kind is list:
                parameter_type = _ARRAY_TYPES[element]
                initial = Parameter(name, parameter_type, list(value)).value if value else parameter_type
                node.declare_parameter(name, initial, _descriptor(name, spec, element), ignore_override=True)
            else:
                node.declare_parameter(name, value, _descriptor(name, spec, kind), ignore_override=True)
        declared.append((cls, prefix, values))
    reject_unknown_parameters(node)
    return _build(declared)


def settings_from_values(node_name: str, values: Mapping[str, Any], *groups: tuple[type, str]) -> list[Any]:
    """:func:`declare_dataclasses` without a node: the same checks in the same order on plain values.

    ``values`` maps parameter names (``mpc.prediction_horizon``, as :func:`flatten_parameters` gives them)
    to what a params file holds; a supervisor checks a node's parameters with it before starting the node.
    """
    declared = [(cls, prefix, _field_values(cls, prefix, values)) for cls, prefix in groups]
    names = {prefix + f.name for cls, prefix in groups for f, _ in field_specs(cls)}
    _reject_unknown(node_name, (name for name in values if name not in names))
    if not isinstance(values.get("use_sim_time", False), bool):  # rclpy would raise on it, not say it
        raise ConfigurationError(f"parameter 'use_sim_time' must be of type bool, got {values['use_sim_time']!r}",
                                 ("use_sim_time",))
    return _build(declared)


def parameter_values(*groups: tuple[Any, str]) -> dict[str, Any]:
    """The parameters of built (instance, name prefix) groups as a params file holds them: lists as lists,
    every float a float -- what a supervisor writes after checking, so that rcl reads exactly that."""
    values: dict[str, Any] = {}
    for instance, prefix in groups:
        for f, _ in field_specs(type(instance)):
            value = getattr(instance, f.name)
            values[prefix + f.name] = list(value) if isinstance(value, (list, tuple)) else value
    return values


def flatten_parameters(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """{'mpc': {'prediction_horizon': 8}} -> {'mpc.prediction_horizon': 8}, as rcl reads a params file."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        if isinstance(value, Mapping):
            flat.update(flatten_parameters(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def _field_values(cls: type, prefix: str, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Field name -> value (the override, else the default) of ``cls``, each of the right type and in range."""
    values: dict[str, Any] = {}
    for f, spec in field_specs(cls):
        name = prefix + f.name
        kind, element = _field_kind(cls, f)
        value = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        if name in overrides:
            value = _coerce(name, overrides[name], kind, element)
        try:
            spec.check(name, value)
        except ValueError as exc:
            raise ConfigurationError(f"parameter {exc}", (name,)) from None
        values[f.name] = tuple(value) if typing.get_origin(typing.get_type_hints(cls)[f.name]) is tuple else value
    return values


def _build(declared: list[tuple[type, str, dict[str, Any]]]) -> list[Any]:
    instances = []
    for cls, prefix, values in declared:
        try:
            instances.append(cls(**values))
        except ValueError as exc:  # a check across fields: say which group's parameters it is about
            raise ConfigurationError(f"{exc} (parameters '{prefix}*')" if prefix else str(exc),
                                     [prefix + f.name for f, _ in field_specs(cls)]) from None
    return instances


def _reject_unknown(node_name: str, names: Iterable[str]) -> None:
    unknown = sorted(name for name in names
                     if name not in _RCLPY_PARAMETERS and not name.startswith("qos_overrides."))
    if unknown:
        raise ConfigurationError(f"unknown parameter{'s' if len(unknown) > 1 else ''} "
                                 f"{', '.join(repr(name) for name in unknown)} for node '{node_name}'", unknown)


def reject_unknown_parameters(node: Node) -> None:
    """ConfigurationError naming every parameter in the params file that the node did not declare."""
    _reject_unknown(node.get_name(), (name for name in node._parameter_overrides if not node.has_parameter(name)))
