"""``offered_qos_profiles``, a bag Channel's QoS as rosbag2 writes it, in both directions (docs/design.md §13).

:func:`qos_to_yaml` writes the YAML that rosbag2_storage writes for bag metadata version 8 (Jazzy): integer
enums and ``{sec, nsec}`` durations; :func:`qos_from_yaml` reads it back (and the named enums of later versions).

Reference: ros2/rosbag2 (Jazzy): ``rosbag2_storage/src/qos.cpp``.
"""

from __future__ import annotations

import yaml
from rclpy.duration import Duration, Infinite
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

from auv_bringup.bag_errors import BagError
from auv_common.interface import NANOSECONDS

# The duration values that Foxy-era middlewares reported for "infinite"; rosbag2 reads them as infinite.
_LEGACY_INFINITE = {(0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF)}
_POLICIES = (("history", HistoryPolicy), ("reliability", ReliabilityPolicy), ("durability", DurabilityPolicy),
             ("liveliness", LivelinessPolicy))
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")


def _duration_to_yaml(duration: Duration) -> dict[str, int]:
    sec, nsec = divmod(duration.nanoseconds, NANOSECONDS)
    return {"sec": sec, "nsec": nsec}


def qos_to_yaml(profile: QoSProfile) -> str:
    """``offered_qos_profiles`` for one publisher: a one-entry YAML list, as rosbag2 (metadata version 8) writes.

    Enums are the rmw integers, durations ``{sec, nsec}`` (infinite = 9223372036 s 854775807 ns, as rmw
    reports it; 0 = the middleware's default).
    """
    entry = {
        "history": int(profile.history),
        "depth": int(profile.depth),
        "reliability": int(profile.reliability),
        "durability": int(profile.durability),
        "deadline": _duration_to_yaml(profile.deadline),
        "lifespan": _duration_to_yaml(profile.lifespan),
        "liveliness": int(profile.liveliness),
        "liveliness_lease_duration": _duration_to_yaml(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }
    # yaml-cpp's Dump, which rosbag2 uses, writes block style in insertion order and no final newline
    return yaml.safe_dump([entry], sort_keys=False, default_flow_style=False).rstrip("\n")


def _policy_from_yaml(key: str, enum: type, value: object):
    try:
        if isinstance(value, bool):
            raise ValueError
        if isinstance(value, int):
            return enum(value)
        return enum[str(value).upper()]  # metadata version 9 (after Jazzy) writes names: "keep_last"
    except (KeyError, ValueError):
        raise BagError(f"offered_qos_profiles: {key} {value!r} is not a {enum.__name__}") from None


def _duration_from_yaml(key: str, value: object) -> Duration:
    try:
        sec, nsec = int(value["sec"]), int(value["nsec"])  # type: ignore[index]
    except (KeyError, TypeError, ValueError):
        raise BagError(f"offered_qos_profiles: {key} {value!r} is not {{sec, nsec}}") from None
    total = sec * NANOSECONDS + nsec
    if (sec, nsec) in _LEGACY_INFINITE or total >= Infinite.nanoseconds:
        return Infinite
    if total < 0:
        raise BagError(f"offered_qos_profiles: {key} {value!r} is negative")
    return Duration(nanoseconds=total)


def qos_from_yaml(text: str) -> QoSProfile:
    """The first profile of an ``offered_qos_profiles`` YAML text (integer or named enums); BagError if malformed."""
    try:
        entries = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        problem = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise BagError(f"offered_qos_profiles is not YAML: {problem}") from None
    if isinstance(entries, dict):
        entries = [entries]
    if not isinstance(entries, list) or not entries or not isinstance(entries[0], dict):
        raise BagError("offered_qos_profiles holds no profile (expected a list of mappings)")
    entry = entries[0]
    missing = [key for key, _ in _POLICIES if key not in entry]
    missing += [key for key in ("depth",) + _DURATIONS if key not in entry]
    if missing:
        raise BagError(f"offered_qos_profiles lacks {', '.join(missing)}")
    kwargs = {key: _policy_from_yaml(key, enum, entry[key]) for key, enum in _POLICIES}
    kwargs.update({key: _duration_from_yaml(key, entry[key]) for key in _DURATIONS})
    try:
        depth = int(entry["depth"])
    except (TypeError, ValueError):
        raise BagError(f"offered_qos_profiles: depth {entry['depth']!r} is not an integer") from None
    avoid_conventions = bool(entry.get("avoid_ros_namespace_conventions", False))
    return QoSProfile(depth=depth, avoid_ros_namespace_conventions=avoid_conventions, **kwargs)
