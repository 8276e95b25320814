"""Parameter fields for the ROS-free cores.

A core's parameters are a frozen dataclass; each field carries its paper symbol, unit, description and
admissible range in its metadata. The nodes turn that metadata into ROS 2 parameter descriptors
(:mod:`auv_common.parameters`), so the range is written once, beside the default it constrains.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

INF = math.inf


@dataclass(frozen=True)
class FieldSpec:
    """What a parameter means: the paper's symbol, its unit, one line of description and its range."""

    symbol: str
    unit: str
    description: str
    minimum: float = -INF
    maximum: float = INF
    hydrodynamic: bool = False

    def check(self, name: str, value: Any) -> None:
        """Raise ValueError naming ``name`` if ``value`` is not a finite number inside the range."""
        values = value if isinstance(value, (list, tuple)) else [value]
        for item in values:
            if isinstance(item, bool) or not isinstance(item, (int, float)):
                continue
            if not math.isfinite(item):
                raise ValueError(f"'{name}' = {item} is not a finite number")
            if not self.minimum <= item <= self.maximum:
                raise ValueError(f"'{name}' = {item} is outside [{self.minimum}, {self.maximum}]")


def spec(
    default: Any,
    symbol: str,
    unit: str,
    description: str,
    *,
    minimum: float = -INF,
    maximum: float = INF,
    hydrodynamic: bool = False,
) -> Any:
    """A dataclass field with a :class:`FieldSpec` in its metadata."""
    meta = {"spec": FieldSpec(symbol, unit, description, minimum, maximum, hydrodynamic)}
    if isinstance(default, (list, dict)):
        return dataclasses.field(default_factory=lambda: type(default)(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def field_specs(cls_or_obj: Any) -> Iterator[tuple[dataclasses.Field, FieldSpec]]:
    """The dataclass fields of ``cls_or_obj`` that carry a :class:`FieldSpec`, in declaration order."""
    for f in dataclasses.fields(cls_or_obj):
        if "spec" in f.metadata:
            yield f, f.metadata["spec"]


def validate(obj: Any, prefix: str = "") -> None:
    """Check every field of a spec'd dataclass instance against its range (ValueError names the field)."""
    for f, field_spec in field_specs(obj):
        field_spec.check(prefix + f.name, getattr(obj, f.name))
