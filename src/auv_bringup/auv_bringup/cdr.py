"""The bag's messages to and from CDR in Python, several times faster than rclpy's (docs/design.md §13).

rclpy's ``serialize_message`` and ``deserialize_message`` convert through the C message structs and back
into the generated Python classes: ~40-70 µs for one Odometry here, which made them the largest cost of
writing a direct run's bag and of reading any bag (auv-report, the tests). This module does the same work
from the rosidl type description every generated class carries (``get_fields_and_field_types``,
``SLOT_TYPES``), along the classic little-endian CDR layout that ROS 2 records (encapsulation 0x0001): each
primitive aligned to its size counted from the byte after the 4-byte header, a string as a uint32 count (its
NUL included) then its UTF-8 bytes and NUL, a sequence as a uint32 count then its elements, a run of equal
primitives aligned once (an empty one not at all). Consecutive primitive fields, across nested messages, are
read or written by one precompiled ``struct`` per alignment of the run's start (the layout of a run depends
only on where it starts modulo 8).

* :func:`encode` gives the bytes the middleware writes, padding zeroed: test_cdr holds it to
  ``serialize_message`` with its padding zeroed (test/padding_oracle.py, an independent walk of the layout), and
  test_runtimes to the bytes the graph's recorder wrote.
* :func:`decode` gives a :class:`Decoded` message, whose attributes are the message class's fields (a nested
  message is another Decoded; a primitive array or sequence, a tuple; byte fields, ``bytes`` of length one),
  with the values ``deserialize_message`` gives. CDR it does not read (another encapsulation: big-endian,
  XCDR2) goes to ``deserialize_message``; CDR cut short or with a count longer than the data is ValueError.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

from rosidl_parser.definition import AbstractNestedType, AbstractString, Array, BasicType, NamespacedType

ENCAPSULATION = 4                      # the header's bytes; alignment counts from the byte after it
CDR_LE = b"\x00\x01\x00\x00"           # the header of classic little-endian CDR, as the middleware writes it
_FORMATS = {"boolean": "?", "octet": "B", "char": "B", "uint8": "B", "int8": "b", "int16": "h", "uint16": "H",
            "int32": "i", "uint32": "I", "float": "f", "int64": "q", "uint64": "Q", "double": "d"}
_U32 = struct.Struct("<I")


class Decoded(SimpleNamespace):
    """A decoded message: its fields as attributes (the generated class's names), nothing else."""


def _message_class(kind: NamespacedType) -> type:
    import importlib

    return getattr(importlib.import_module(".".join(kind.namespaces)), kind.name)


# --- the plan of a class: its leaves in CDR order -------------------------------------------------------------
# ("prim", path, typename, count)      count 0: one value; n: a fixed array of n
# ("string", path)                     a string
# ("prim_seq", path, typename)         a sequence of primitives
# ("string_seq", path, length or None) a sequence (None) or an array (length) of strings
# ("msg_seq", path, cls, length|None)  a sequence or an array of messages

def _leaves(cls: type, prefix: tuple[str, ...] = ()) -> list[tuple]:
    out: list[tuple] = []
    for name, kind in zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES, strict=True):
        path = (*prefix, name)
        if isinstance(kind, BasicType):
            out.append(("prim", path, _typename(kind), 0))
        elif isinstance(kind, AbstractString):
            out.append(("string", path))
        elif isinstance(kind, NamespacedType):
            out.extend(_leaves(_message_class(kind), path))
        elif isinstance(kind, AbstractNestedType):
            element, length = kind.value_type, kind.size if isinstance(kind, Array) else None
            if isinstance(element, BasicType):
                out.append(("prim", path, _typename(element), length) if length is not None
                           else ("prim_seq", path, _typename(element)))
            elif isinstance(element, AbstractString):
                out.append(("string_seq", path, length))
            elif isinstance(element, NamespacedType):
                out.append(("msg_seq", path, _message_class(element), length))
            else:
                raise TypeError(f"{cls.__name__}.{name}: CDR layout of {kind!r} is not known")
        else:
            raise TypeError(f"{cls.__name__}.{name}: CDR layout of {kind!r} is not known")
    return out


def _typename(kind: BasicType) -> str:
    if kind.typename not in _FORMATS:
        raise TypeError(f"CDR layout of {kind.typename} is not known")
    return kind.typename


def _size(typename: str) -> int:
    return struct.calcsize("<" + _FORMATS[typename])


class _Run:
    """Consecutive primitive leaves, read or written with one struct per start alignment (pos % 8)."""

    def __init__(self, leaves: list[tuple]) -> None:
        self.leaves = leaves
        self._structs: dict[int, tuple[struct.Struct, int]] = {}

    def at(self, pos: int) -> tuple[struct.Struct, int]:
        """(the struct for a run starting at ``pos``, from there: its padding included), its size."""
        key = pos % 8
        if key not in self._structs:
            fmt, p = "<", key
            for _, _, typename, count in self.leaves:
                size = _size(typename)
                pad = -p % size
                fmt += "x" * pad + _FORMATS[typename] * max(count, 1)
                p += pad + size * max(count, 1)
            self._structs[key] = (struct.Struct(fmt), p - key)
        return self._structs[key]


def _program(cls: type) -> list[tuple]:
    """The leaves with consecutive primitives (fixed arrays too) merged into runs."""
    program: list[tuple] = []
    for leaf in _leaves(cls):
        if leaf[0] == "prim":
            if program and isinstance(program[-1], _Run):
                program[-1].leaves.append(leaf)
            else:
                program.append(_Run([leaf]))
        else:
            program.append(leaf)
    return program


# --- decoding ------------------------------------------------------------------------------------------------
# Each class gets two generated functions: ``read(buf, pos)`` gives its leaf values in order (a fixed array or
# a sequence as one tuple, a sequence of messages as a tuple of Decoded) and the end position, straight-line
# code with one struct per run; ``build(v)`` is one expression that nests them into Decoded objects.

def _read_source(cls: type) -> tuple[str, dict[str, Any]]:
    names: dict[str, Any] = {"U32": _U32.unpack_from, "cut": _cut, "struct": struct}
    lines = ["def read(buf, pos):", "    end = len(buf)", "    v = []"]
    for k, step in enumerate(_program(cls)):
        if isinstance(step, _Run):
            names[f"run{k}"] = step.at
            lines += [f"    packer, size = run{k}(pos - {ENCAPSULATION})", "    t = packer.unpack_from(buf, pos)",
                      "    pos += size"]
            counts = [leaf[3] for leaf in step.leaves]
            if not any(counts):
                lines.append("    v += t")
            else:
                i, parts = 0, []
                for count in counts:
                    parts.append(f"t[{i}:{i + count}]" if count else f"t[{i}]")
                    i += count or 1
                lines.append(f"    v += ({', '.join(parts)},)")
            continue
        kind = step[0]
        count_lines = ["    pos += -pos % 4", "    (n,) = U32(buf, pos)", "    pos += 4"]
        if kind == "string":
            lines += count_lines + ["    if n > end - pos: cut(n)", "    v.append(str(buf[pos:pos + n - 1], 'utf-8'))",
                                    "    pos += n"]
        elif kind == "prim_seq":
            size, code = _size(step[2]), _FORMATS[step[2]]
            lines += count_lines + [f"    if n * {size} > end - pos: cut(n)", "    if n:",
                                    f"        pos += -(pos - {ENCAPSULATION}) % {size}",
                                    f"        if n * {size} > end - pos: cut(n)",
                                    f"        v.append(struct.unpack_from('<%d{code}' % n, buf, pos))",
                                    f"        pos += n * {size}", "    else:", "        v.append(())"]
        else:
            length = step[-1]
            lines += count_lines + ["    if n > end - pos: cut(n)"] if length is None else [f"    n = {length}"]
            if kind == "string_seq":
                lines += ["    items = []", "    for _ in range(n):", "        pos += -pos % 4",
                          "        (m,) = U32(buf, pos)", "        pos += 4", "        if m > end - pos: cut(m)",
                          "        items.append(str(buf[pos:pos + m - 1], 'utf-8'))", "        pos += m",
                          "    v.append(tuple(items))"]
            else:
                names[f"read{k}"], names[f"build{k}"] = _reader(step[2]), _build(step[2])
                lines += ["    items = []", "    for _ in range(n):", f"        w, pos = read{k}(buf, pos)",
                          f"        items.append(build{k}(w))", "    v.append(tuple(items))"]
    lines.append("    return v, pos")
    return "\n".join(lines), names


def _cut(count: int) -> None:
    raise ValueError(f"CDR count {count} is longer than the data left")


def _build_expression(cls: type, index: list[int]) -> str:
    fields = []
    for name, kind in zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES, strict=True):
        if isinstance(kind, NamespacedType):
            fields.append(f"{name}={_build_expression(_message_class(kind), index)}")
            continue
        value = f"v[{index[0]}]"
        index[0] += 1
        if isinstance(kind, BasicType) and kind.typename == "octet":
            value = f"bytes(({value},))"
        elif isinstance(kind, BasicType) and kind.typename == "char":
            value = f"chr({value})"
        fields.append(f"{name}={value}")
    return f"D({', '.join(fields)})"


_READERS: dict[type, Callable] = {}
_BUILDERS: dict[type, Callable] = {}


def _reader(cls: type) -> Callable:
    if cls not in _READERS:
        source, names = _read_source(cls)
        exec(compile(source, f"<cdr read {cls.__name__}>", "exec"), names)  # noqa: S102 -- generated above
        _READERS[cls] = names["read"]
    return _READERS[cls]


def _build(cls: type) -> Callable:
    if cls not in _BUILDERS:
        _BUILDERS[cls] = eval(compile(f"lambda v: {_build_expression(cls, [0])}", f"<cdr build {cls.__name__}>",
                                      "eval"), {"D": Decoded})  # noqa: S307 -- generated above
    return _BUILDERS[cls]


def decode(data: bytes, cls: type) -> Any:
    """The message of class ``cls`` in ``data`` (CDR as recorded): a :class:`Decoded`, or, for an encapsulation
    other than classic little-endian CDR, what ``deserialize_message`` makes of it. ValueError if cut short."""
    if data[:2] != CDR_LE[:2]:
        from rclpy.serialization import deserialize_message

        return deserialize_message(data, cls)
    try:
        values, _ = _reader(cls)(data, ENCAPSULATION)
    except struct.error as exc:
        raise ValueError(f"CDR cut short: {exc}") from None
    return _build(cls)(values)


# --- encoding ------------------------------------------------------------------------------------------------

class _Encoder:
    def __init__(self, cls: type) -> None:
        self.program = []
        for step in _program(cls):
            if isinstance(step, _Run):
                getters = [(_getter(leaf[1]), leaf[3], leaf[2]) for leaf in step.leaves]
                self.program.append((step, getters))
            else:
                self.program.append((step, _getter(step[1])))

    def write(self, msg: Any, out: bytearray, sized: int) -> int:
        """Append ``msg`` to ``out``; ``sized``: where Fast-CDR's size calculation has got to (it aligns the data
        of an empty sequence, which its writer does not: the buffer it sends is longer than the CDR written, by
        the zeros :func:`encode` appends). Returns where that calculation ends."""
        for step, get in self.program:
            if isinstance(step, _Run):
                flat: list = []
                for getter, count, typename in get:
                    value = getter(msg)
                    if count:
                        value = value.tolist() if hasattr(value, "tolist") else value
                        flat.extend(_as_ints(value) if typename in ("octet", "char") else value)
                    elif typename == "octet":
                        flat.append(value[0] if isinstance(value, bytes) else value)
                    elif typename == "char":
                        flat.append(ord(value) if isinstance(value, str) else value)
                    else:
                        flat.append(value)
                packer, _ = step.at(len(out) - ENCAPSULATION)
                out += packer.pack(*flat)
                sized += step.at(sized - ENCAPSULATION)[1]
                continue
            kind, value = step[0], get(msg)
            if kind == "string":
                sized = _string_size(sized, _write_string(out, value))
            elif kind == "string_seq":
                if step[2] is None:
                    _write_count(out, len(value))
                    sized = _aligned(sized, 4) + 4
                for text in value:
                    sized = _string_size(sized, _write_string(out, text))
            elif kind == "msg_seq":
                if step[3] is None:
                    _write_count(out, len(value))
                    sized = _aligned(sized, 4) + 4
                inner = encoder_of(step[2])
                for item in value:
                    sized = inner.write(item, out, sized)
            else:  # prim_seq
                _write_count(out, len(value))
                size = _size(step[2])
                if len(value):
                    out += bytes(-(len(out) - ENCAPSULATION) % size)
                    items = _as_ints(value) if step[2] in ("octet", "char") else value
                    out += struct.pack(f"<{len(value)}{_FORMATS[step[2]]}", *items)
                sized = _aligned(_aligned(sized, 4) + 4, size) + size * len(value)
        return sized


def _aligned(pos: int, size: int) -> int:
    return pos + -(pos - ENCAPSULATION) % size


def _string_size(sized: int, encoded: int) -> int:
    return _aligned(sized, 4) + 4 + encoded


def _as_ints(value: Any) -> list[int]:
    return list(value) if isinstance(value, (bytes, bytearray)) else [
        v[0] if isinstance(v, bytes) else ord(v) if isinstance(v, str) else v for v in value]


def _getter(path: tuple[str, ...]) -> Callable[[Any], Any]:
    from operator import attrgetter

    return attrgetter(".".join(path))


def _write_count(out: bytearray, count: int) -> None:
    out += bytes(-(len(out) - ENCAPSULATION) % 4)
    out += _U32.pack(count)


def _write_string(out: bytearray, text: str) -> int:
    """Append ``text``; returns its size after the count (its bytes and NUL)."""
    data = text.encode("utf-8")
    _write_count(out, len(data) + 1)
    out += data
    out += b"\x00"
    return len(data) + 1


_ENCODERS: dict[type, _Encoder] = {}


def encoder_of(cls: type) -> _Encoder:
    if cls not in _ENCODERS:
        _ENCODERS[cls] = _Encoder(cls)
    return _ENCODERS[cls]


def encode(msg: Any, cls: type | None = None) -> bytes:
    """``msg`` (a generated message, or anything with its fields, then with ``cls``) as classic
    little-endian CDR with its header, padding zeroed: the bytes the middleware records. Those end where
    Fast-CDR's size calculation ends, rounded up to 4 bytes (the serialized payload rmw_fastrtps sends; rclpy's
    ``serialize_message`` does not round), with zeros after the last field."""
    out = bytearray(CDR_LE)
    sized = encoder_of(cls or type(msg)).write(msg, out, ENCAPSULATION)
    end = max(sized, len(out))
    out += bytes(end + -end % 4 - len(out))
    return bytes(out)
