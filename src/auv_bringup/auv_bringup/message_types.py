"""Message types by name and stamps read straight from CDR, for the recorder and the replayer (no rclpy).

A bag names its types "pkg/msg/Type" (the schema name); :func:`message_class` imports the generated Python
class from that name, which is all that a ``raw=True`` subscription or a publisher of serialized bytes needs.
:func:`stamp_ns` reads a message's time without deserializing it: every message of docs/design.md §10 but Clock begins
with a std_msgs/Header, whose stamp -- like Clock's ``clock`` -- is the int32 sec and uint32 nanosec right after
the 4-byte CDR encapsulation header (OMG DDS-XTypes §7.4.3: 2 bytes of representation id, 0x0001 for
little-endian CDR, then 2 bytes of options).
"""

from __future__ import annotations

import importlib
import re
import struct

from auv_common.interface import NANOSECONDS

_ENCAPSULATION = 4
_CDR_BE, _CDR_LE = b"\x00\x00", b"\x00\x01"
_TIME = {_CDR_LE: struct.Struct("<iI"), _CDR_BE: struct.Struct(">iI")}  # builtin_interfaces/Time
_COUNT = {_CDR_LE: struct.Struct("<I"), _CDR_BE: struct.Struct(">I")}  # a sequence's length
# Types whose stamp is not their first field: a MarkerArray begins with its markers' count, then the
# first marker's header.
_FIRST_ELEMENT_STAMP = frozenset({"visualization_msgs/msg/MarkerArray"})


def stamp_ns(cdr: bytes, type_name: str) -> int:
    """The stamp a CDR message begins with (Clock.clock, header.stamp), in ns; 0 if it has none or is not CDR."""
    kind = bytes(cdr[:2])
    if kind not in _TIME:
        return 0
    offset = _ENCAPSULATION
    if type_name in _FIRST_ELEMENT_STAMP:
        if len(cdr) < offset + 4 or _COUNT[kind].unpack_from(cdr, offset)[0] == 0:
            return 0
        offset += 4
    if len(cdr) < offset + 8:
        return 0
    sec, nanosec = _TIME[kind].unpack_from(cdr, offset)
    return max(0, sec * NANOSECONDS + nanosec)


_TYPE_NAME = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)/msg/([A-Za-z_][A-Za-z0-9_]*)")


def message_class(type_name: str) -> type:
    """The generated Python class of "pkg/msg/Type"; LookupError, one line naming the type, if there is none."""
    match = _TYPE_NAME.fullmatch(type_name)
    if not match:
        raise LookupError(f"unknown message type {type_name!r} (not a pkg/msg/Type name)")
    package, name = match.groups()
    try:
        cls = getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError):
        raise LookupError(f"unknown message type {type_name} (no {package}.msg.{name} is installed)") from None
    if not hasattr(type(cls), "__import_type_support__"):  # rosidl's generated metaclass
        raise LookupError(f"unknown message type {type_name} ({package}.msg.{name} is not a ROS message class)")
    return cls
