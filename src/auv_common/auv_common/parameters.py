"""ROS 2 parameters from spec'd dataclasses (see :mod:`auv_common.fields`).

Each dataclass field becomes one read-only parameter with a descriptor (description with the paper's
symbol and unit, range). Values from the params file are checked (:mod:`auv_common.settings`) before the
core sees them, so that a bad file ends the node with one line naming the parameter.
"""

from __future__ import annotations

import math
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from auv_common.fields import FieldSpec, field_specs
from auv_common.settings import ConfigurationError, build_settings, field_kind, field_values, reject_unknown

__all__ = ["ConfigurationError", "declare_dataclasses", "reject_unknown_parameters"]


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
    other. Raises ConfigurationError. :func:`auv_common.settings.settings_from_values` makes the same checks
    without a node.
    """
    overrides = {name: p.value for name, p in params_file_values(node).items()}
    declared = []
    for cls, prefix in groups:
        values = field_values(cls, prefix, overrides)
        for f, spec in field_specs(cls):
            name = prefix + f.name
            kind, element = field_kind(cls, f)
            value = values[f.name]
            if kind is list:
                parameter_type = _ARRAY_TYPES[element]
                initial = Parameter(name, parameter_type, list(value)).value if value else parameter_type
                node.declare_parameter(name, initial, _descriptor(name, spec, element), ignore_override=True)
            else:
                node.declare_parameter(name, value, _descriptor(name, spec, kind), ignore_override=True)
        declared.append((cls, prefix, values))
    reject_unknown_parameters(node)
    return build_settings(declared)


def params_file_values(node: Node) -> dict[str, Parameter]:
    """The parameters the params files (and -p overrides) give this node, declared or not.

    rclpy (Jazzy, 7.1) has no public accessor for them: ``Node._parameter_overrides`` is where rcl's parsed
    values are kept. The public route, ``automatically_declare_parameters_from_overrides=True``, declares
    every one at construction and fails on an empty list -- ``uncertainty_start: []`` parses as
    PARAMETER_NOT_SET ("Cannot declare a statically typed parameter with default value of type
    PARAMETER_NOT_SET") -- so it cannot read our params files. test_config pins both facts: when the public
    route starts to work, that test fails and this function should switch to it.
    """
    return node._parameter_overrides


def reject_unknown_parameters(node: Node) -> None:
    """ConfigurationError naming every parameter in the params file that the node did not declare."""
    reject_unknown(node.get_name(), (name for name in params_file_values(node) if not node.has_parameter(name)),
                   node.get_parameters_by_prefix(""))  # every declared parameter, for "did you mean"?
