"""auv_bringup.cdr against rclpy: the values deserialize_message reads, the bytes the middleware writes.

Random messages of every recorded type (and of the Marker and the DiagnosticStatus inside them), with strings
of every length modulo 8, unicode, and empty, one-element and long sequences, are held to rclpy three ways:
decode(serialize_message(m)) has m's values; encode(m) has serialize_message(m)'s length and its bytes
everywhere but in the padding, which is zero (test/padding_oracle.py, an independent walk of the layout, where
it applies); deserialize_message(encode(m)) is m. test_runtimes holds encode to the bytes a graph recorded.
"""

from __future__ import annotations

import array
import math
import random

import numpy as np
import pytest
from padding_oracle import zero_padding
from rclpy.serialization import deserialize_message, serialize_message
from rosidl_parser.definition import AbstractNestedType, AbstractString, Array, BasicType, NamespacedType

from auv_bringup import cdr
from auv_bringup.message_types import message_class
from auv_common import interface

TYPES = sorted(set(interface.RECORDED_TOPICS.values()) | {"visualization_msgs/msg/Marker",
                                                         "diagnostic_msgs/msg/DiagnosticStatus"})
TEXTS = ["", "a", "ab", "abc", "base_link_frd", "ψ-θ", "world_ned", "x" * 7, "y" * 8, "leg_12"]
_INTS = {"int8": (-128, 127), "uint8": (0, 255), "int16": (-2**15, 2**15 - 1), "uint16": (0, 2**16 - 1),
         "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1), "int64": (-2**63, 2**63 - 1),
         "uint64": (0, 2**64 - 1)}


def _module_class(kind: NamespacedType) -> type:
    import importlib

    return getattr(importlib.import_module(".".join(kind.namespaces)), kind.name)


def _value(kind, rng: random.Random):
    if isinstance(kind, BasicType):
        name = kind.typename
        if name in ("double", "float"):
            value = rng.choice([0.0, -1.5, 1e-300, 3.0e38, rng.uniform(-1e3, 1e3)])
            return float(np.float32(value)) if name == "float" else value
        if name == "boolean":
            return rng.random() < 0.5
        if name == "octet":
            return bytes((rng.randrange(256),))
        if name == "char":
            return rng.randrange(256)  # rclpy's char is an int here
        low, high = _INTS[name]
        return rng.randint(low, high)
    if isinstance(kind, AbstractString):
        return rng.choice(TEXTS)
    if isinstance(kind, NamespacedType):
        return random_message(_module_class(kind), rng)
    if isinstance(kind, AbstractNestedType):
        count = kind.size if isinstance(kind, Array) else rng.choice([0, 0, 1, 2, 3, 7])
        return [_value(kind.value_type, rng) for _ in range(count)]
    raise TypeError(kind)


def random_message(cls: type, rng: random.Random):
    msg = cls()
    for name, kind in zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES, strict=True):
        setattr(msg, name, _value(kind, rng))
    return msg


def assert_same_values(decoded, msg, path: str = "msg") -> None:
    """Every field of the rclpy message ``msg`` equals the Decoded's (arrays and sequences as lists)."""
    if hasattr(msg, "get_fields_and_field_types"):
        assert isinstance(decoded, cdr.Decoded), path
        assert set(vars(decoded)) == set(msg.get_fields_and_field_types()), path
        for name in msg.get_fields_and_field_types():
            assert_same_values(getattr(decoded, name), getattr(msg, name), f"{path}.{name}")
    elif isinstance(msg, (list, tuple, np.ndarray, array.array)):
        assert len(decoded) == len(msg), path
        for i, (a, b) in enumerate(zip(decoded, msg, strict=True)):
            assert_same_values(a, b, f"{path}[{i}]")
    else:
        msg = msg.item() if isinstance(msg, np.generic) else msg  # an element of a fixed array (numpy)
        assert type(decoded) is type(msg) or {type(decoded), type(msg)} <= {int, float}, (path, decoded, msg)
        assert decoded == msg or (math.isnan(decoded) and math.isnan(msg)), (path, decoded, msg)


def messages(type_name: str, count: int = 40):
    rng = random.Random(f"{type_name}")
    return [random_message(message_class(type_name), rng) for _ in range(count)]


@pytest.mark.parametrize("type_name", TYPES)
def test_decode_reads_the_values_deserialize_message_reads(type_name):
    for msg in messages(type_name):
        data = serialize_message(msg)
        assert_same_values(cdr.decode(data, type(msg)), deserialize_message(data, type(msg)))


@pytest.mark.parametrize("type_name", TYPES)
def test_encode_writes_the_middlewares_bytes_with_the_padding_zeroed(type_name):
    oracle_checked = 0
    for msg in messages(type_name):
        written, reference = cdr.encode(msg), serialize_message(msg)
        assert len(written) == len(reference) + -len(reference) % 4  # the payload the middleware sends
        # every byte is the reference's but padding, which is zero (the reference leaves its buffer's bytes)
        assert all(a == b for a, b in zip(written, reference, strict=False) if a != 0)
        reference += bytes(len(written) - len(reference))
        assert_same_values(cdr.decode(written, type(msg)), msg)
        assert cdr.encode(deserialize_message(written, type(msg))) == written
        try:
            zeroed = zero_padding(serialize_message(msg), msg)
        except ValueError:  # the oracle's walk stops short of an empty sequence's aligned size: not its case
            continue
        assert written == zeroed + bytes(len(written) - len(zeroed))
        oracle_checked += 1
    assert oracle_checked >= 5, "the padding oracle checked too few messages"


@pytest.mark.parametrize("type_name", ["nav_msgs/msg/Odometry", "diagnostic_msgs/msg/DiagnosticArray",
                                       "sensor_msgs/msg/JointState"])
def test_cdr_cut_short_or_with_a_count_beyond_its_data_is_a_value_error(type_name):
    msg = next(m for m in messages(type_name) if len(cdr.encode(m)) > 40)
    data = cdr.encode(msg)
    content = len(data) - 8  # the end may be padding to a size; the first len - 8 bytes hold fields
    for cut in range(4, content, 3):
        with pytest.raises(ValueError):
            cdr.decode(data[:cut], type(msg))
    with pytest.raises(ValueError, match="longer than the data"):  # the header's frame_id count, 2³² − 1
        cdr.decode(data[:12] + b"\xff\xff\xff\xff" + data[16:], type(msg))


def test_another_encapsulation_is_left_to_rclpy():
    from rosgraph_msgs.msg import Clock

    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = 7, 9
    big_endian = b"\x00\x00\x00\x00" + (7).to_bytes(4, "big") + (9).to_bytes(4, "big")
    decoded = cdr.decode(big_endian, Clock)
    assert isinstance(decoded, Clock) and (decoded.clock.sec, decoded.clock.nanosec) == (7, 9)
