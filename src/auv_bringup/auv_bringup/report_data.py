"""One recorded mission as auv-report reads it: :func:`load_mission` reads a bag (the ``mcap`` library through
:class:`~auv_bringup.bag_reader.BagReader`, no ROS graph) into a :class:`MissionData` of numpy arrays on the
dynamics controller's 0.02 s grid, with the settings the run used (:mod:`auv_bringup.report_settings`).

Alignment is by header stamp (simulation time), never by log time. The guidance answers every 0.1 s; its
outputs (path errors, penalty, setpoint, leg) are held (zero-order) onto the controller's grid, which is what
the controller itself sees.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from auv_bringup.bag_errors import BagError
from auv_bringup.bag_reader import BagReader
from auv_bringup.bag_steps import describe, recording_summary
from auv_bringup.report_settings import StatusValues, number, run_settings
from auv_common import interface
from auv_common.interface import NANOSECONDS
from auv_model.hull import HullSettings
from auv_model.remus100 import Remus100

Obstacle = tuple[str, np.ndarray, np.ndarray]  # (shape, centre, size) as recorded: a sphere's size is its diameter


@dataclass(frozen=True)
class Contact:
    """The first step of one contact between the hull and an obstacle, as the simulator announced it."""

    time: float                # s, simulation time
    obstacle: int              # the obstacle's number, 1-based in the scenario's order
    position: np.ndarray       # (3,) the hull point deepest inside the obstacle (world_ned); NaN if unknown
    penetration: float | None  # m, how deep; None if not recorded


@dataclass
class MissionData:
    """One recorded mission as arrays on the controller's grid ``t`` (s, simulation time; N samples).

    Guidance outputs are held from their last update; before the first one they are NaN (leg = -1).
    """

    name: str
    t: np.ndarray                       # (N,) s
    position: np.ndarray                # (N, 3) ξ, η, ζ (m, world_ned)
    attitude: np.ndarray                # (N, 2) θ, ψ (rad)
    velocity: np.ndarray                # (N, 5) u, v, w (m/s), q, r (rad/s)
    actuators: np.ndarray               # (N, 3) applied n_p (rad/s), δ_s, δ_r (rad)
    commanded: np.ndarray               # (N, 3) the same before saturation
    path_error: np.ndarray              # (N, 5) x_e, y_e, z_e (m), θ_e, ψ_e (rad)
    cross_offset: np.ndarray            # (N,) y_ed (m), the obstacle penalty
    setpoint: np.ndarray                # (N, 3) u_d (m/s), q_d, r_d (rad/s)
    leg: np.ndarray                     # (N,) int, index k of the active leg ("leg_<k>"), -1 before the first
    waypoints: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))       # (K, 3)
    obstacles: list[Obstacle] = field(default_factory=list)
    completion_time: float | None = None  # s, when the last waypoint was accepted; None if it never was
    step_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))              # wall time of guidance steps
    stability_time: np.ndarray = field(default_factory=lambda: np.zeros(0))       # s
    stability_value: np.ndarray = field(default_factory=lambda: np.zeros(0))      # stability-constraint value
    guidance_counters: dict[str, float] = field(default_factory=dict)  # the last guidance status's totals
    truncated: bool = False
    contacts: list[Contact] | None = None  # None: the bag records no contacts (made before the simulator told)
    safe_distance: float | None = None     # m, y_es of the guidance; None if neither the bag nor its params say
    # what the run used (report_settings); load_mission always sets them, and warns of a default it assumed
    fin_limit: float = field(default_factory=lambda: Remus100().fin_limit)  # rad, δ_max of the controller
    hull: HullSettings = field(default_factory=HullSettings)  # the capsule of the simulator's contact check
    rate_bounds: tuple[float, float] | None = None  # rad/s, the MPC's bounds on q_d, r_d; None: none (LOS)
    vehicle_digests: dict[str, str] = field(default_factory=dict)  # {"controller" | "simulator": digest}
    avoidance_rule: str = "paper"          # the guidance's avoidance.rule (a bag from before issue 28: the paper's)
    infeasible: str | None = None          # why the guidance ended the mission, its avoidance infeasible (exit 5)
    current: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (N, 3) m/s, world_ned; none: still water
    # (len(obstacles), 3) m/s, world_ned, each obstacle's velocity (``obstacles`` then hold the positions at t = 0),
    # from the first and last of the markers the sonar stamps with each scan; empty: all still
    obstacle_velocities: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    warnings: tuple[str, ...] = ()         # one line each: a setting not recorded, digests that differ

    @property
    def completed(self) -> bool:
        return self.completion_time is not None

    @property
    def end_time(self) -> float:
        """The mission's end: completion, else the last sample."""
        if self.completion_time is not None:
            return float(self.completion_time)
        return float(self.t[-1]) if self.t.size else 0.0


def in_mission(data: MissionData) -> np.ndarray:
    """The samples up to the mission's end."""
    return data.t <= data.end_time + 1e-9


def same_obstacle(a: Obstacle, b: Obstacle) -> bool:
    return a[0] == b[0] and np.allclose(a[1], b[1], atol=1e-6) and np.allclose(a[2], b[2], atol=1e-6)


def distinct_obstacles(missions: Sequence[MissionData]) -> list[Obstacle]:
    """Every obstacle of every bag, each once, in the order of the first bag that has it (one scenario: its)."""
    result: list[Obstacle] = []
    for m in missions:
        result += [o for o in m.obstacles if not any(same_obstacle(o, seen) for seen in result)]
    return result


def distinct_fin_limits(missions: Sequence[MissionData]) -> list[float]:
    """The fin limits of the bags, each once (one, unless the runs differ)."""
    return list(dict.fromkeys(m.fin_limit for m in missions))


# --------------------------------------------------------------------------------------------------------------
# reading a bag

NEEDED_TYPES = {topic: interface.RECORDED_TOPICS[topic] for topic in (
    interface.ODOMETRY, interface.OBSTACLES, interface.PATH, interface.SETPOINT, interface.PATH_ERROR,
    interface.AVOIDANCE, interface.ACTUATORS, interface.ACTUATORS_COMMANDED, interface.DIAGNOSTICS,
    interface.CONTACT, interface.CURRENT)}
_LEG_FRAME = re.compile(r"leg_(\d+)")
_PENETRATION = re.compile(r"penetration\s+([-+]?[0-9.]+(?:[eE][-+]?[0-9]+)?)\s*m")


def missing_steps(stamps_ns: Sequence[int]) -> int:
    """Steps absent from a stream that should hold one every step (the smallest gap is the step)."""
    stamps = np.unique(np.asarray(stamps_ns, dtype=np.int64))
    if stamps.size < 3:
        return 0
    gaps = np.diff(stamps)
    step = int(gaps.min())
    return int(np.sum(np.round(gaps / step).astype(np.int64) - 1)) if step > 0 else 0


def _hold(source_t: np.ndarray, values: np.ndarray, grid: np.ndarray, fill: float = math.nan) -> np.ndarray:
    """Zero-order hold of samples (source_t sorted) onto ``grid``: the latest sample at or before each time."""
    values = np.asarray(values, dtype=float)
    shape = (grid.size,) + values.shape[1:]
    if source_t.size == 0:
        return np.full(shape, fill)
    index = np.searchsorted(source_t, grid, side="right") - 1
    out = values[np.clip(index, 0, None)].copy()
    out[index < 0] = fill
    return out


def _series(samples: list[tuple[int, Sequence[float]]], width: int) -> tuple[np.ndarray, np.ndarray]:
    """(t in s, values) sorted by stamp; a repeated stamp keeps its last sample."""
    if not samples:
        return np.zeros(0), np.zeros((0, width))
    by_stamp = dict(samples)
    stamps = np.array(sorted(by_stamp), dtype=np.int64)
    return stamps / NANOSECONDS, np.array([by_stamp[s] for s in stamps], dtype=float).reshape(-1, width)


class _NotFinite(ValueError):
    """A recorded message holding a non-finite value (skipped and counted like one that does not decode)."""


def _finite(values: tuple[float, ...]) -> tuple[float, ...]:
    if not all(math.isfinite(v) for v in values):
        raise _NotFinite(f"non-finite value in {values}")
    return values


class _Decoder:
    """Decodes CDR (auv_bringup.cdr: the values rclpy's deserialize_message gives, faster); counts what it could
    not use."""

    def __init__(self) -> None:
        from auv_bringup.cdr import decode
        from auv_bringup.message_types import message_class

        self._decode = decode
        self._classes = {type_name: message_class(type_name) for type_name in set(NEEDED_TYPES.values())}
        self.failures = 0

    def __call__(self, type_name: str, data: bytes):
        try:
            return self._decode(data, self._classes[type_name])
        except Exception:  # a message the middleware cannot decode is skipped and counted, not fatal
            self.failures += 1
            return None


def load_mission(path: str | Path, name: str | None = None) -> tuple[MissionData, str | None]:
    """The mission recorded in a bag, and a one-line notice if its writer did not finish it or messages were
    unusable (not decodable, or holding a non-finite value -- a foreign publisher's -- which is skipped).

    BagError (one line, naming the file) if it is not MCAP, cannot be read, or is not an auv-pathfollow bag.
    The settings the run used, and the warnings about them, are in the MissionData (report_settings).
    """
    from auv_common.geometry import pitch_yaw_from_quaternion
    from auv_common.messages import MessageError, actuators_from_joint_state, ns_from_stamp, state_from_odometry

    path = Path(path)
    with BagReader(path) as reader:
        if reader.profile and reader.profile != "ros2":
            raise BagError(f"{path}: not an auv-pathfollow bag (MCAP profile {reader.profile!r}, not 'ros2')")
        channels = reader.channels()
        if interface.ODOMETRY not in channels and not reader.truncated:
            raise BagError(f"{path}: not an auv-pathfollow bag (no {interface.ODOMETRY} topic)")
        for topic, (type_name, _) in channels.items():
            if topic in NEEDED_TYPES and type_name != NEEDED_TYPES[topic]:
                raise BagError(f"{path}: not an auv-pathfollow bag ({topic} is {type_name or 'untyped'}, "
                               f"not {NEEDED_TYPES[topic]})")
        decode = _Decoder()
        odometry, applied, commanded, errors, offsets, setpoints, currents = [], [], [], [], [], [], []
        legs: list[tuple[int, Sequence[float]]] = []
        waypoints = np.zeros((0, 3))
        snapshots: list[tuple[int, list[Obstacle]]] = []   # /auv/obstacles: (stamp, the obstacles then)
        completion_ns: int | None = None
        steps, stability, counters = [], [], {}
        contacts: list[Contact] = []
        contact_statuses: dict[tuple[float, int], float | None] = {}  # (time, obstacle) -> penetration
        infeasible = None  # the guidance's line, if its avoidance ended the mission (docs/avoidance.md)
        statuses = StatusValues()
        topics = [topic for topic in NEEDED_TYPES if topic in channels]
        for topic, type_name, data, _, _ in reader.messages(topics):
            msg = decode(type_name, data)
            if msg is None:
                continue
            try:
                if topic == interface.ODOMETRY:
                    odometry.append((ns_from_stamp(msg.header.stamp), state_from_odometry(msg)))
                elif topic in (interface.ACTUATORS, interface.ACTUATORS_COMMANDED):
                    target = applied if topic == interface.ACTUATORS else commanded
                    target.append((ns_from_stamp(msg.header.stamp), actuators_from_joint_state(msg)))
                elif topic == interface.PATH_ERROR:
                    t_ns = ns_from_stamp(msg.header.stamp)
                    p, o = msg.pose.position, msg.pose.orientation
                    pitch, yaw = pitch_yaw_from_quaternion(o.x, o.y, o.z, o.w)
                    errors.append((t_ns, _finite((p.x, p.y, p.z, pitch, yaw))))
                    match = _LEG_FRAME.fullmatch(msg.header.frame_id)
                    legs.append((t_ns, (float(match.group(1)) if match else math.nan,)))
                elif topic == interface.AVOIDANCE:
                    offsets.append((ns_from_stamp(msg.header.stamp), _finite((msg.point.y,))))
                elif topic == interface.SETPOINT:
                    tw = msg.twist
                    setpoints.append((ns_from_stamp(msg.header.stamp),
                                      _finite((tw.linear.x, tw.angular.y, tw.angular.z))))
                elif topic == interface.PATH:
                    waypoints = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                                          for p in msg.poses], dtype=float).reshape(-1, 3)
                elif topic == interface.OBSTACLES:
                    snapshots.append((_markers_stamp(msg), _obstacles_from_markers(msg)))
                elif topic == interface.CURRENT:
                    v = msg.vector
                    currents.append((ns_from_stamp(msg.header.stamp), _finite((v.x, v.y, v.z))))
                elif topic == interface.CONTACT:
                    if msg.action == 0:  # ADD
                        contacts.append(_contact_from_marker(msg))
                elif topic == interface.DIAGNOSTICS:
                    for status in msg.status:
                        values = {kv.key: kv.value for kv in status.values}
                        statuses.add(status.name, values)
                        if status.name == interface.CONTACT_STATUS:
                            when, obstacle, penetration = (number(values.get(item, "nan"))
                                                           for item in ("time", "obstacle", "penetration"))
                            if math.isfinite(when):
                                contact = (round(when, 6), int(obstacle) if math.isfinite(obstacle) else 0)
                                contact_statuses[contact] = penetration if math.isfinite(penetration) else None
                        if status.name != interface.GUIDANCE_STATUS:
                            continue
                        t_ns = ns_from_stamp(msg.header.stamp)
                        if "step_ms" in values:
                            steps.append(number(values["step_ms"]))
                        if "stability_value" in values:
                            stability.append((t_ns, (number(values["stability_value"]),)))
                        if values.get("avoidance_infeasible") == "True":  # the guidance ended the mission
                            infeasible = status.message
                            continue
                        counters = {key: number(values[key]) for key in values}
                        if (status.message == interface.MISSION_COMPLETE or values.get("complete") == "True") \
                                and completion_ns is None:
                            completion_ns = t_ns
            except (MessageError, _NotFinite):
                decode.failures += 1
        truncated = reader.truncated
        recording = recording_summary(reader.metadata)  # the recorder's own count of the steps it wrote
        contacts_recorded = interface.CONTACT in channels or bool(contact_statuses)
        skipped = (f"{path}: {decode.failures} message(s) skipped (not decodable or not finite)"
                   if decode.failures else None)
        notice = "; ".join(text for text in (reader.problem if truncated else None, skipped) if text) or None
    missing = missing_steps([t for t, _ in commanded] or [t for t, _ in odometry])
    if missing:  # never silently: metrics over a grid with holes are not the mission's
        text = (f"{path}: {missing} controller step(s) missing between the first and the last (the recorder fell "
                "behind)")
        notice = f"{notice}; {text}" if notice else text
    if recording is not None and recording["missing_steps"]:
        text = f"{path}: the recorder counts {describe(recording)} in its bag"
        notice = f"{notice}; {text}" if notice else text

    if not odometry:
        raise BagError(f"{path}: no usable {interface.ODOMETRY} message"
                       + (" in what is readable" if truncated else ""))
    odom_t, odom = _series(odometry, 10)
    applied_t, applied_v = _series(applied, 3)
    commanded_t, commanded_v = _series(commanded, 3)
    # the controller's grid: its steps (the stamps of its commands), else the plant's
    grid = commanded_t if commanded_t.size else applied_t if applied_t.size else odom_t
    error_t, error_v = _series(errors, 5)
    leg_t, leg_v = _series(legs, 1)
    offset_t, offset_v = _series(offsets, 1)
    setpoint_t, setpoint_v = _series(setpoints, 3)
    obstacles, obstacle_velocities = _moving_obstacles(snapshots)
    stability_t, stability_v = _series(stability, 1)
    current_t, current_v = _series(currents, 3)
    held_leg = _hold(leg_t, leg_v[:, 0], grid, fill=-1.0)
    data = MissionData(
        name=name or path.stem,
        t=grid.copy(),
        position=_hold(odom_t, odom[:, 0:3], grid),
        attitude=_hold(odom_t, odom[:, 3:5], grid),
        velocity=_hold(odom_t, odom[:, 5:10], grid),
        actuators=_hold(applied_t, applied_v, grid),
        commanded=_hold(commanded_t, commanded_v, grid),
        path_error=_hold(error_t, error_v, grid),
        cross_offset=_hold(offset_t, offset_v[:, 0], grid),
        setpoint=_hold(setpoint_t, setpoint_v, grid),
        leg=np.where(np.isfinite(held_leg), held_leg, -1).astype(int),
        waypoints=waypoints,
        obstacles=obstacles,
        obstacle_velocities=obstacle_velocities,
        completion_time=None if completion_ns is None else completion_ns / NANOSECONDS,
        step_ms=np.array(steps, dtype=float),
        stability_time=stability_t,
        stability_value=stability_v[:, 0],
        guidance_counters=counters,
        truncated=truncated,
        contacts=_merge_contacts(contacts, contact_statuses) if contacts_recorded else None,
        current=_hold(current_t, current_v, grid, fill=0.0),  # no /auv/current message: still water
        infeasible=infeasible,
        **run_settings(path, statuses),
    )
    return data, notice


def _contact_from_marker(msg) -> Contact:
    """A /auv/contact marker (ns "contact", id = obstacle number, pose = deepest hull point, text with the
    penetration) as a Contact."""
    from auv_common.messages import ns_from_stamp

    p = msg.pose.position
    match = _PENETRATION.search(msg.text or "")
    return Contact(ns_from_stamp(msg.header.stamp) / NANOSECONDS, int(msg.id), np.array([p.x, p.y, p.z]),
                   float(match.group(1)) if match else None)


def _merge_contacts(markers: list[Contact], statuses: dict[tuple[float, int], float | None]) -> list[Contact]:
    """The contacts of the markers, with the penetration of the simulator's status for the same contact (its
    full value; the marker's text rounds it to cm), else the text's; the statuses alone (no position) if the
    bag has no markers (the topic was not recorded). By time."""
    contacts = []
    for contact in markers:
        penetration = statuses.get((round(contact.time, 6), contact.obstacle))
        if penetration is None:
            penetration = contact.penetration
        contacts.append(Contact(contact.time, contact.obstacle, contact.position, penetration))
    if not contacts:
        nowhere = np.full(3, math.nan)
        contacts = [Contact(time, obstacle, nowhere, penetration)
                    for (time, obstacle), penetration in statuses.items()]
    return sorted(contacts, key=lambda c: c.time)


def _markers_stamp(msg) -> int:
    """The stamp of a marker array (its first marker's, ns; 0 for none)."""
    if not msg.markers:
        return 0
    stamp = msg.markers[0].header.stamp
    return stamp.sec * NANOSECONDS + stamp.nanosec


def _moving_obstacles(snapshots: Sequence[tuple[int, list[Obstacle]]]) -> tuple[list[Obstacle], np.ndarray]:
    """(the obstacles at t = 0, their velocities or an empty array) from the /auv/obstacles messages: still
    obstacles go out once; moving ones with every scan, stamped with it, so the first and the last give the
    constant velocity exactly (up to rounding)."""
    if not snapshots:
        return [], np.zeros((0, 3))
    (t0, first), (t1, last) = snapshots[0], snapshots[-1]
    if t1 == t0 or len(last) != len(first) or not first:
        return last, np.zeros((0, 3))
    start, end = (np.array([centre for _, centre, _ in o]) for o in (first, last))
    velocities = (end - start) / ((t1 - t0) / NANOSECONDS)
    if not np.any(velocities):
        return last, np.zeros((0, 3))
    at_zero = start - velocities * (t0 / NANOSECONDS)
    return [(shape, centre, size) for (shape, _, size), centre in zip(first, at_zero, strict=True)], velocities


def _obstacles_from_markers(msg) -> list[Obstacle]:
    """(shape, centre, scale) of each obstacle marker: "sphere" (scale.x = diameter), "cylinder", "cube"."""
    shapes = {2: "sphere", 3: "cylinder", 1: "cube"}  # visualization_msgs/Marker SPHERE, CYLINDER, CUBE
    result = []
    for marker in msg.markers:
        if marker.type in shapes and marker.action == 0:
            p, s = marker.pose.position, marker.scale
            result.append((shapes[marker.type], np.array([p.x, p.y, p.z]), np.array([s.x, s.y, s.z])))
    return result
