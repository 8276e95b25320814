"""The tests' oracle for auv_bringup.cdr.encode: rclpy's ``serialize_message`` with its alignment padding zeroed.

The middleware (Fast DDS) writes a message's alignment padding as zeros; rclpy's ``serialize_message`` leaves
it as whatever its buffer held. Both are valid CDR of the same values. :func:`zero_padding` walks the
message's fields (the rosidl type description every generated class carries) along the classic little-endian
CDR layout -- each primitive aligned to its size, strings and sequences led by a 4-byte count -- and zeroes the
bytes between fields: a second, independent reading of the layout that auv_bringup.cdr encodes by (this walk
was the direct runtime's until cdr replaced it; it matched 34,363 messages the middleware recorded).
"""

from __future__ import annotations

from typing import Any

from rosidl_parser.definition import AbstractSequence, AbstractString, Array, BasicType, NamespacedType

ENCAPSULATION = 4  # the CDR header; alignment counts from the byte after it
_SIZES = {"boolean": 1, "octet": 1, "char": 1, "uint8": 1, "int8": 1, "int16": 2, "uint16": 2,
          "int32": 4, "uint32": 4, "float": 4, "int64": 8, "uint64": 8, "double": 8, "long double": 16}


def zero_padding(cdr: bytes, msg: Any) -> bytes:
    """``cdr`` (the serialization of ``msg``) with every alignment padding byte set to zero."""
    pads = _padding(msg, len(cdr))
    if not pads:
        return cdr
    data = bytearray(cdr)
    for offset in pads:
        data[offset] = 0
    return bytes(data)


# The padding depends only on the lengths of a message's strings and sequences: for a class with none
# inside a sequence of messages, those lengths key a cache of the padding (the walk is done once per shape).
_SHAPES: dict[type, tuple[tuple[tuple[str, ...], bool], ...] | None] = {}
_PADDING: dict[tuple, tuple[int, ...]] = {}


def _padding(msg: Any, size: int) -> tuple[int, ...]:
    cls = type(msg)
    if cls not in _SHAPES:
        _SHAPES[cls] = _variable_parts(cls, ())
    parts = _SHAPES[cls]
    key = None
    if parts is not None:
        key = (cls, size, *(_shape(_get(msg, path), strings) for path, strings in parts))
        cached = _PADDING.get(key)
        if cached is not None:
            return cached
    pads: list[int] = []
    end = _message(msg, 0, pads)
    if ENCAPSULATION + end != size:
        raise ValueError(f"{cls.__name__}: the CDR walk ends at {end + ENCAPSULATION}, not {size}")
    result = tuple(ENCAPSULATION + offset for offset in pads)
    if key is not None:
        _PADDING[key] = result
    return result


def _shape(value: Any, strings: bool) -> int | tuple[int, ...]:
    return tuple(len(text) for text in value) if strings else len(value)


def _get(msg: Any, path: tuple[str, ...]) -> Any:
    for name in path:
        msg = getattr(msg, name)
    return msg


def _variable_parts(cls: type, prefix: tuple[str, ...]) -> tuple[tuple[tuple[str, ...], bool], ...] | None:
    """(attribute path, whether it is a sequence of strings) of every string and sequence in ``cls``; None if
    a sequence or an array holds messages."""
    parts: list[tuple[tuple[str, ...], bool]] = []
    for name, kind in _layout(cls):
        path = (*prefix, name)
        if isinstance(kind, AbstractString):
            parts.append((path, False))
        elif isinstance(kind, AbstractSequence):
            if isinstance(kind.value_type, AbstractString):
                parts.append((path, True))
            elif isinstance(kind.value_type, BasicType):
                parts.append((path, False))
            else:
                return None
        elif isinstance(kind, Array) and not isinstance(kind.value_type, BasicType):
            return None
        elif isinstance(kind, NamespacedType):
            inner = _variable_parts(_message_class(kind), path)
            if inner is None:
                return None
            parts.extend(inner)
    return tuple(parts)


def _message_class(kind: NamespacedType) -> type:
    import importlib

    return getattr(importlib.import_module(".".join(kind.namespaces)), kind.name)


def _align(pos: int, size: int, pads: list[int]) -> int:
    aligned = -(-pos // size) * size
    pads.extend(range(pos, aligned))
    return aligned


_LAYOUTS: dict[type, tuple[tuple[str, Any], ...]] = {}


def _layout(cls: type) -> tuple[tuple[str, Any], ...]:
    """(field name, rosidl type) of a message class, in CDR order."""
    if cls not in _LAYOUTS:
        _LAYOUTS[cls] = tuple(zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES, strict=True))
    return _LAYOUTS[cls]


def _message(msg: Any, pos: int, pads: list[int]) -> int:
    for name, kind in _layout(type(msg)):
        pos = _field(kind, getattr(msg, name), pos, pads)
    return pos


def _field(kind: Any, value: Any, pos: int, pads: list[int]) -> int:
    if isinstance(kind, BasicType):
        size = _SIZES[kind.typename]
        return _align(pos, size, pads) + size
    if isinstance(kind, AbstractString):
        return _align(pos, 4, pads) + 4 + len(value.encode("utf-8")) + 1
    if isinstance(kind, NamespacedType):
        return _message(value, pos, pads)
    if isinstance(kind, AbstractSequence):
        pos = _align(pos, 4, pads) + 4
    elif not isinstance(kind, Array):
        raise TypeError(f"CDR layout of {kind!r} is not known")
    element = kind.value_type
    if isinstance(element, BasicType):  # a run of equal primitives: aligned once, no padding between them
        size = _SIZES[element.typename]
        return _align(pos, size, pads) + size * len(value) if len(value) else pos
    for item in value:
        pos = _field(element, item, pos, pads)
    return pos
