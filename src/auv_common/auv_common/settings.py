"""Node settings from plain parameter values, without ROS: the checks a node makes on its parameters.

A node's parameters are groups of spec'd dataclasses (see :mod:`auv_common.fields`), each under a name
prefix (``mpc.``). :mod:`auv_common.parameters` declares them on an rclpy node; the functions here make
the same checks, in the same order, on the values of a params file, so that a supervisor (auv-launch) can
refuse a bad file before it starts anything. An integer given for a float parameter is accepted as that
float (``2`` for ``2.0``); anything else of the wrong type is an error.
"""

from __future__ import annotations

import dataclasses
import difflib
import typing
from collections.abc import Iterable, Mapping
from typing import Any

from auv_common.fields import field_specs

# Parameters that rclpy itself declares or reads on every node.
RCLPY_PARAMETERS = ("use_sim_time", "start_type_description_service")


class ConfigurationError(ValueError):
    """A parameter or configuration value that the node cannot run with; ``parameters`` names the
    parameters it is about, where that is known (a supervisor uses them to say where the value came from)."""

    def __init__(self, message: str, parameters: Iterable[str] = ()) -> None:
        super().__init__(message)
        self.parameters = tuple(parameters)


def field_kind(cls: type, f: dataclasses.Field) -> tuple[type, type | None]:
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


def settings_from_values(node_name: str, values: Mapping[str, Any], *groups: tuple[type, str]) -> list[Any]:
    """:func:`auv_common.parameters.declare_dataclasses` without a node:
    the same checks in the same order on plain values.

    ``values`` maps parameter names (``mpc.prediction_horizon``, as :func:`flatten_parameters` gives them)
    to what a params file holds; a supervisor checks a node's parameters with it before starting the node.
    """
    declared = [(cls, prefix, field_values(cls, prefix, values)) for cls, prefix in groups]
    names = {prefix + f.name for cls, prefix in groups for f, _ in field_specs(cls)}
    reject_unknown(node_name, (name for name in values if name not in names), names)
    if not isinstance(values.get("use_sim_time", False), bool):  # rclpy would raise on it, not say it
        raise ConfigurationError(f"parameter 'use_sim_time' must be of type bool, got {values['use_sim_time']!r}",
                                 ("use_sim_time",))
    return build_settings(declared)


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


def field_values(cls: type, prefix: str, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Field name -> value (the override, else the default) of ``cls``, each of the right type and in range."""
    values: dict[str, Any] = {}
    for f, spec in field_specs(cls):
        name = prefix + f.name
        kind, element = field_kind(cls, f)
        value = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        if name in overrides:
            value = _coerce(name, overrides[name], kind, element)
        try:
            spec.check(name, value)
        except ValueError as exc:
            raise ConfigurationError(f"parameter {exc}", (name,)) from None
        values[f.name] = tuple(value) if typing.get_origin(typing.get_type_hints(cls)[f.name]) is tuple else value
    return values


def build_settings(declared: list[tuple[type, str, dict[str, Any]]]) -> list[Any]:
    instances = []
    for cls, prefix, values in declared:
        try:
            instances.append(cls(**values))
        except ValueError as exc:  # a check across fields: say which group's parameters it is about
            raise ConfigurationError(f"{exc} (parameters '{prefix}*')" if prefix else str(exc),
                                     [prefix + f.name for f, _ in field_specs(cls)]) from None
    return instances


def reject_unknown(node_name: str, names: Iterable[str], known: Iterable[str] = ()) -> None:
    """ConfigurationError naming every unknown parameter of ``names``, each with the ``known`` one it was
    probably meant to be (:func:`suggestion`)."""
    unknown = sorted(name for name in names
                     if name not in RCLPY_PARAMETERS and not name.startswith("qos_overrides."))
    if unknown:
        known = sorted(set(known))
        described = []
        for name in unknown:
            meant = suggestion(name, known)
            described.append(f"{name!r} (did you mean {' or '.join(repr(m) for m in meant)}?)" if meant else repr(name))
        raise ConfigurationError(f"unknown parameter{'s' if len(unknown) > 1 else ''} {', '.join(described)} "
                                 f"for node '{node_name}'", unknown)


def suggestion(name: str, known: Iterable[str]) -> list[str]:
    """The known parameters ``name`` was probably meant to be: those with the same last component under
    another group ('prediction_horizon' -> 'mpc.prediction_horizon', 'mpc.safe_distance' ->
    'avoidance.safe_distance'), else the closest spelling ('mpc.prediction_horzion')."""
    known = list(known)
    leaf = name.rsplit(".", 1)[-1]
    same_leaf = [k for k in known if k.rsplit(".", 1)[-1] == leaf and k != name]
    return same_leaf or difflib.get_close_matches(name, known, n=1, cutoff=0.8)
