"""Message definitions and type hashes, as rosbag2 writes them into a bag (docs/design.md §13).

A bag's Schema for a message type is named ``pkg/msg/Type`` (:func:`full_type_name`) and holds, encoded
``ros2msg``, :func:`message_definition`: the text rosbag2_cpp's ``LocalMessageDefinitionSource`` builds from
``share/<pkg>/msg/*.msg``. A Channel's ``topic_type_hash`` is the type's RIHS01 hash (:func:`type_hash`).

Reference: ros2/rosbag2 (Jazzy): ``rosbag2_cpp/message_definitions/local_message_definition_source.cpp``.
"""

from __future__ import annotations

import json
import re
from functools import cache
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

from auv_bringup.bag_errors import BagError

# As rosbag2_cpp: the first token of each line is a field type ("foo_msgs/Bar" in "foo_msgs/Bar[] bar"). Lines
# that start with '#' do not match, nor do bounded strings ("string<=8 s"), which are primitive anyway.
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+", re.ASCII)
# rosbag2's list, plus wstring (which rosbag2 would look up as a message and fail on).
PRIMITIVE_TYPES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
                             "int32", "uint32", "int64", "uint64", "string", "wstring"})
_MAX_DEPTH = 50  # rosbag2's ROSBAG2_CPP_LOCAL_MESSAGE_DEFINITION_SOURCE_MAX_RECURSION_DEPTH
_DELIMITER = "=" * 80


def _split_type_name(type_name: str) -> tuple[str, str]:
    """("pkg", "Type") from "pkg/msg/Type" or "pkg/Type"."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg" and all(parts):
        return parts[0], parts[2]
    if len(parts) == 2 and all(parts):
        return parts[0], parts[1]
    raise BagError(f"{type_name!r} is not a message type name (expected pkg/msg/Type)")


def full_type_name(type_name: str) -> str:
    """"pkg/msg/Type", the schema name rosbag2 writes, from "pkg/msg/Type" or "pkg/Type"."""
    package, name = _split_type_name(type_name)
    return f"{package}/msg/{name}"


@cache
def _msg_text(package: str, name: str) -> str:
    try:
        path = Path(get_package_share_directory(package)) / "msg" / f"{name}.msg"
    except (PackageNotFoundError, ValueError, OSError):  # OSError: AMENT_PREFIX_PATH unset
        raise BagError(f"no definition of {package}/msg/{name}: package {package!r} is not in the ament index "
                       f"(is AMENT_PREFIX_PATH set?)") from None
    try:
        return path.read_bytes().decode("utf-8")  # as read by rosbag2: bytes, no newline translation
    except OSError:
        raise BagError(f"no definition of {package}/msg/{name}: {path} does not exist") from None


def _dependencies(text: str, package: str) -> list[str]:
    """The message types a .msg text refers to, as "pkg/Type", sorted (rosbag2 keeps them in a std::set)."""
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        type_name = match.group(1)
        if type_name in PRIMITIVE_TYPES:
            continue
        if "/" not in type_name:
            type_name = "std_msgs/Header" if type_name == "Header" else f"{package}/{type_name}"
        dep_package, dep_name = _split_type_name(type_name)
        found.add(f"{dep_package}/{dep_name}")
    return sorted(found)


@cache
def message_definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of a type ("nav_msgs/msg/Odometry"), byte for byte as rosbag2 writes it.

    The root .msg text, then, depth first in sorted order, each dependency not yet written as
    ``"\\n" + "=" * 80 + "\\nMSG: pkg/Type\\n" + its .msg text`` followed by its own new dependencies.
    """
    package, name = _split_type_name(type_name)
    seen: set[str] = set()

    def append(dep_package: str, dep_name: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f"definition of {type_name} nests deeper than {_MAX_DEPTH} levels")
        text = _msg_text(dep_package, dep_name)
        parts = [text]
        for dependency in _dependencies(text, dep_package):
            if dependency not in seen:
                seen.add(dependency)
                parts.append(f"\n{_DELIMITER}\nMSG: {dependency}\n")
                parts.append(append(*dependency.split("/"), depth - 1))
        return "".join(parts)

    return append(package, name, _MAX_DEPTH)


@cache
def type_hash(type_name: str) -> str:
    """The RIHS01 hash of a type, which Jazzy's rosbag2 stores as ``topic_type_hash``; "" if none is installed.

    Read from the type description that rosidl installs beside the .msg (``share/<pkg>/msg/<Type>.json``).
    """
    package, name = _split_type_name(type_name)
    try:
        path = Path(get_package_share_directory(package)) / "msg" / f"{name}.json"
        hashes = json.loads(path.read_text(encoding="utf-8")).get("type_hashes", [])
        return next(str(entry["hash_string"]) for entry in hashes if entry.get("type_name") == f"{package}/msg/{name}")
    except (PackageNotFoundError, ValueError, OSError, AttributeError, KeyError, TypeError, StopIteration):
        return ""
