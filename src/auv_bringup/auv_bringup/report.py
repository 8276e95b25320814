"""``auv-report BAG [BAG ...] --out DIR``: the metrics of SPEC §11, the figures of the paper's Figs. 3-6, a report.

Three layers, as everywhere in the project (STYLE §1):

- :func:`load_mission` reads one bag (the ``mcap`` library through :class:`~auv_bringup.bag.BagReader`, no ROS
  graph) into a :class:`MissionData` of numpy arrays on the dynamics controller's 0.02 s grid;
- :func:`metrics`, :func:`run_facts` and :func:`evaluate_claims` are pure functions of those arrays (testable
  without bags); :mod:`auv_bringup.report_verdicts` says whether a run is of the paper's scenario and words the
  verdicts every run gets (collision, clearance against its safe distance, completion, rudder saturation);
- :func:`main` writes ``DIR/metrics.json``, ``DIR/fig3.png`` ... ``DIR/fig6.png`` and ``DIR/report.md``.

The paper's claims are judged only on bags of the paper's scenario (its waypoints, obstacles and safe distance,
config/scenarios/paper.yaml); a bag of another scenario gets the general verdicts instead. A run collided when
the simulator announced a contact (/auv/contact) or when the centre of buoyancy went inside an obstacle.

Alignment is by header stamp (simulation time), never by log time. The guidance answers every 0.1 s; its
outputs (path errors, penalty, setpoint, leg) are held (zero-order) onto the controller's grid, which is what
the controller itself sees.

Reference: X. Yao et al., *Path Following Based on Waypoints and Real-Time Obstacle Avoidance Control of an
Autonomous Underwater Vehicle*, Sensors 20(3), 795, 2020, section 4 (Figs. 3-6, the rudder-MSE table).
"""

from __future__ import annotations

import argparse
import os
import json
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np

from auv_bringup import report_verdicts as verdicts
from auv_bringup.bag_errors import BagError
from auv_bringup.bag_reader import BagReader
from auv_common import interface
from auv_common.ament import ensure_own_prefix
from auv_common.interface import NANOSECONDS

# --------------------------------------------------------------------------------------------------------------
# constants of the metrics (SPEC §11)

SETTLING_TIME = 20.0          # s, excluded at the start, after each leg switch and after each release (SPEC §11)
CONVERGED_ERROR = 1.0         # m, |y_e| and |z_e| over the last CONVERGENCE_WINDOW of a leg for "converged"
CONVERGENCE_WINDOW = 2.0      # s
METHODS = ("los_pid", "los_smc", "mpc_smc")


def _fin_limit() -> float:
    """δ_max (rad), the stern-plane and rudder limit: the vehicle dataclass's default, the one source of it."""
    from auv_model.remus100 import Remus100

    return float(Remus100().fin_limit)


def _rate_bounds() -> tuple[float, float]:
    """The MPC's bounds on q_d and r_d (rad/s), from its settings dataclass."""
    from auv_guidance.mpc import MpcSettings

    settings = MpcSettings()
    return float(settings.max_pitch_rate), float(settings.max_yaw_rate)


# --------------------------------------------------------------------------------------------------------------
# the data of one mission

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
    obstacles: list[tuple[str, np.ndarray, np.ndarray]] = field(default_factory=list)  # (shape, centre, size)
    completion_time: float | None = None  # s, when the last waypoint was accepted; None if it never was
    step_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))              # wall time of guidance steps
    stability_time: np.ndarray = field(default_factory=lambda: np.zeros(0))       # s
    stability_value: np.ndarray = field(default_factory=lambda: np.zeros(0))      # stability-constraint value
    guidance_counters: dict[str, float] = field(default_factory=dict)  # the last guidance status's totals
    truncated: bool = False
    contacts: list[Contact] | None = None  # None: the bag records no contacts (made before the simulator told)
    safe_distance: float | None = None     # m, y_es of the guidance; None if neither the bag nor its params say

    @property
    def completed(self) -> bool:
        return self.completion_time is not None

    @property
    def end_time(self) -> float:
        """The mission's end: completion, else the last sample."""
        if self.completion_time is not None:
            return float(self.completion_time)
        return float(self.t[-1]) if self.t.size else 0.0


# --------------------------------------------------------------------------------------------------------------
# reading a bag

_NEEDED_TYPES = {topic: interface.RECORDED_TOPICS[topic] for topic in (
    interface.ODOMETRY, interface.OBSTACLES, interface.PATH, interface.SETPOINT, interface.PATH_ERROR,
    interface.AVOIDANCE, interface.ACTUATORS, interface.ACTUATORS_COMMANDED, interface.DIAGNOSTICS,
    interface.CONTACT)}
_LEG_FRAME = re.compile(r"leg_(\d+)")
_PENETRATION = re.compile(r"penetration\s+([-+]?[0-9.]+(?:[eE][-+]?[0-9]+)?)\s*m")


def _missing_steps(stamps_ns: Sequence[int]) -> int:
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


def _number(text: str) -> float:
    if text in ("True", "False"):
        return float(text == "True")
    try:
        return float(text)
    except ValueError:
        return math.nan


class _NotFinite(ValueError):
    """A recorded message holding a non-finite value (skipped and counted like one that does not decode)."""


def _finite(values: tuple[float, ...]) -> tuple[float, ...]:
    if not all(math.isfinite(v) for v in values):
        raise _NotFinite(f"non-finite value in {values}")
    return values


class _Decoder:
    """Deserializes CDR with the generated message classes; counts what it could not use."""

    def __init__(self) -> None:
        from rclpy.serialization import deserialize_message

        from auv_bringup.message_types import message_class

        self._deserialize = deserialize_message
        self._classes = {type_name: message_class(type_name) for type_name in set(_NEEDED_TYPES.values())}
        self.failures = 0

    def __call__(self, type_name: str, data: bytes):
        try:
            return self._deserialize(data, self._classes[type_name])
        except Exception:  # a message the middleware cannot decode is skipped and counted, not fatal
            self.failures += 1
            return None


def load_mission(path: str | Path, name: str | None = None) -> tuple[MissionData, str | None]:
    """The mission recorded in a bag, and a one-line notice if its writer did not finish it or messages were
    unusable (not decodable, or holding a non-finite value -- a foreign publisher's -- which is skipped).

    BagError (one line, naming the file) if it is not MCAP, cannot be read, or is not an auv-pathfollow bag.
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
            if topic in _NEEDED_TYPES and type_name != _NEEDED_TYPES[topic]:
                raise BagError(f"{path}: not an auv-pathfollow bag ({topic} is {type_name or 'untyped'}, "
                               f"not {_NEEDED_TYPES[topic]})")
        decode = _Decoder()
        odometry, applied, commanded, errors, offsets, setpoints = [], [], [], [], [], []
        legs: list[tuple[int, Sequence[float]]] = []
        waypoints = np.zeros((0, 3))
        obstacles: list[tuple[str, np.ndarray, np.ndarray]] = []
        completion_ns: int | None = None
        steps, stability, counters = [], [], {}
        contacts: list[Contact] = []
        contact_statuses: dict[tuple[float, int], float | None] = {}  # (time, obstacle) -> penetration
        safe_distance: float | None = None
        topics = [topic for topic in _NEEDED_TYPES if topic in channels]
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
                    obstacles = _obstacles_from_markers(msg)
                elif topic == interface.CONTACT:
                    if msg.action == 0:  # ADD
                        contacts.append(_contact_from_marker(msg))
                elif topic == interface.DIAGNOSTICS:
                    for status in msg.status:
                        values = {kv.key: kv.value for kv in status.values}
                        if status.name == interface.CONTACT_STATUS:
                            when, obstacle, penetration = (_number(values.get(item, "nan"))
                                                           for item in ("time", "obstacle", "penetration"))
                            if math.isfinite(when):
                                contact = (round(when, 6), int(obstacle) if math.isfinite(obstacle) else 0)
                                contact_statuses[contact] = penetration if math.isfinite(penetration) else None
                        if status.name != interface.GUIDANCE_STATUS:
                            continue
                        t_ns = ns_from_stamp(msg.header.stamp)
                        if math.isfinite(_number(values.get("safe_distance", "nan"))):
                            safe_distance = _number(values["safe_distance"])
                        if "step_ms" in values:
                            steps.append(_number(values["step_ms"]))
                        if "stability_value" in values:
                            stability.append((t_ns, (_number(values["stability_value"]),)))
                        counters = {key: _number(values[key]) for key in values}
                        if (status.message == interface.MISSION_COMPLETE or values.get("complete") == "True") \
                                and completion_ns is None:
                            completion_ns = t_ns
            except (MessageError, _NotFinite):
                decode.failures += 1
        truncated = reader.truncated
        contacts_recorded = interface.CONTACT in channels or bool(contact_statuses)
        skipped = (f"{path}: {decode.failures} message(s) skipped (not decodable or not finite)"
                   if decode.failures else None)
        notice = "; ".join(text for text in (reader.problem if truncated else None, skipped) if text) or None
    missing = _missing_steps([t for t, _ in commanded] or [t for t, _ in odometry])
    if missing:  # never silently: metrics over a grid with holes are not the mission's
        text = f"{path}: {missing} controller step(s) missing between the first and the last (the recorder fell behind)"
        notice = f"{notice}; {text}" if notice else text

    if not odometry:
        raise BagError(f"{path}: no usable {interface.ODOMETRY} message" + (" in what is readable" if truncated else ""))
    odom_t, odom = _series(odometry, 10)
    applied_t, applied_v = _series(applied, 3)
    commanded_t, commanded_v = _series(commanded, 3)
    # the controller's grid: its steps (the stamps of its commands), else the plant's
    grid = commanded_t if commanded_t.size else applied_t if applied_t.size else odom_t
    error_t, error_v = _series(errors, 5)
    leg_t, leg_v = _series(legs, 1)
    offset_t, offset_v = _series(offsets, 1)
    setpoint_t, setpoint_v = _series(setpoints, 3)
    stability_t, stability_v = _series(stability, 1)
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
        completion_time=None if completion_ns is None else completion_ns / NANOSECONDS,
        step_ms=np.array(steps, dtype=float),
        stability_time=stability_t,
        stability_value=stability_v[:, 0],
        guidance_counters=counters,
        truncated=truncated,
        contacts=_merge_contacts(contacts, contact_statuses) if contacts_recorded else None,
        safe_distance=safe_distance if safe_distance is not None else _launch_safe_distance(path),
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


def _launch_safe_distance(bag: Path) -> float | None:
    """avoidance.safe_distance of the guidance's params file that auv-launch wrote beside the bag
    (<bag>.d/guidance.yaml), for bags made before the guidance reported it on /diagnostics."""
    from auv_bringup.scenario import load_yaml

    try:
        params = load_yaml((bag.with_suffix(".d") / "guidance.yaml").read_text(encoding="utf-8"))
        section = params["guidance"]["ros__parameters"]
        value = section["avoidance"]["safe_distance"] if "avoidance" in section else \
            section["avoidance.safe_distance"]
    except Exception:  # no file, broken YAML, another layout: as if there were none
        return None
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) \
        and math.isfinite(value) else None


def _obstacles_from_markers(msg) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(shape, centre, scale) of each obstacle marker: "sphere" (scale.x = diameter), "cylinder", "cube"."""
    shapes = {2: "sphere", 3: "cylinder", 1: "cube"}  # visualization_msgs/Marker SPHERE, CYLINDER, CUBE
    result = []
    for marker in msg.markers:
        if marker.type in shapes and marker.action == 0:
            p, s = marker.pose.position, marker.scale
            result.append((shapes[marker.type], np.array([p.x, p.y, p.z]), np.array([s.x, s.y, s.z])))
    return result


# --------------------------------------------------------------------------------------------------------------
# the metrics (pure)

def obstacle_world(obstacles: Iterable[tuple[str, np.ndarray, np.ndarray]]):
    """The sonar's ObstacleWorld of the recorded markers (spheres, vertical cylinders, boxes)."""
    from auv_model.world import Box, ObstacleWorld, Sphere, VerticalCylinder

    spheres, cylinders, boxes = [], [], []
    for shape, centre, size in obstacles:
        if shape == "sphere":
            spheres.append(Sphere(tuple(map(float, centre)), 0.5 * float(size[0])))
        elif shape == "cylinder":
            cylinders.append(VerticalCylinder((float(centre[0]), float(centre[1])), 0.5 * float(size[0]),
                                              float(centre[2] - size[2] / 2), float(centre[2] + size[2] / 2)))
        else:
            boxes.append(Box(tuple(map(float, centre - size / 2)), tuple(map(float, centre + size / 2))))
    return ObstacleWorld(tuple(spheres), tuple(cylinders), tuple(boxes))


def clearance(position: np.ndarray, obstacles: Sequence[tuple[str, np.ndarray, np.ndarray]]) -> np.ndarray:
    """Distance (m) from each position (N × 3) to the nearest obstacle surface; negative inside; +inf if none."""
    out = np.full(len(position), math.inf)
    if not obstacles:
        return out
    world = obstacle_world(obstacles)
    finite = np.all(np.isfinite(position), axis=1)
    out[finite] = [world.distance_to_surface(p) for p in position[finite]]
    return out


def hull_clearance(position: np.ndarray, attitude: np.ndarray,
                   obstacles: Sequence[tuple[str, np.ndarray, np.ndarray]]) -> np.ndarray:
    """Clearance (m) of the REMUS 100 hull capsule (auv_model.hull) at each pose (N × 3 positions, N × 2 θ, ψ)
    to the nearest obstacle; negative inside; +inf if none. The simulator's contact check uses the same
    capsule."""
    from auv_model.hull import HullCapsule

    out = np.full(len(position), math.inf)
    if not obstacles:
        return out
    capsule = HullCapsule(obstacle_world(obstacles))
    finite = np.all(np.isfinite(position), axis=1) & np.all(np.isfinite(attitude), axis=1)
    for i in np.flatnonzero(finite):
        out[i] = capsule.clearances(position[i], float(attitude[i, 0]), float(attitude[i, 1]))[0].min()
    return out


def _after(t: np.ndarray, events: np.ndarray, span: float) -> np.ndarray:
    """Samples within ``span`` seconds after any of the event times (event ≤ t < event + span)."""
    mask = np.zeros(t.size, dtype=bool)
    for event in events:
        mask |= (t >= event) & (t < event + span)
    return mask


def leg_switch_times(data: MissionData) -> np.ndarray:
    """Times at which the active leg changed (s)."""
    valid = data.leg >= 0
    change = np.zeros(data.t.size, dtype=bool)
    change[1:] = valid[1:] & valid[:-1] & (data.leg[1:] != data.leg[:-1])
    return data.t[change]


def release_times(data: MissionData) -> np.ndarray:
    """Times at which an avoidance ended (y_ed became zero again) (s)."""
    avoiding = np.nan_to_num(data.cross_offset) != 0.0
    release = np.zeros(data.t.size, dtype=bool)
    release[1:] = avoiding[:-1] & ~avoiding[1:]
    return data.t[release]


def in_mission(data: MissionData) -> np.ndarray:
    return data.t <= data.end_time + 1e-9


def tracking_windows(data: MissionData, settling_time: float = SETTLING_TIME) -> np.ndarray:
    """The samples the exclusion windows of SPEC §11 leave: in the mission, after the first ``settling_time``,
    not within ``settling_time`` after a leg switch or a release, not avoiding."""
    t = data.t
    mask = in_mission(data) & (t >= settling_time)
    mask &= ~_after(t, leg_switch_times(data), settling_time)
    mask &= ~_after(t, release_times(data), settling_time)
    mask &= np.nan_to_num(data.cross_offset) == 0.0
    return mask


def tracking_mask(data: MissionData, settling_time: float = SETTLING_TIME) -> np.ndarray:
    """The samples on which tracking is measured (SPEC §11): those of :func:`tracking_windows` with finite errors."""
    return tracking_windows(data, settling_time) & np.all(np.isfinite(data.path_error[:, 1:3]), axis=1)


def avoidance_episodes(data: MissionData) -> list[tuple[float, float, float, int]]:
    """(start, end, signed peak y_ed, index of the nearest obstacle or -1) of each run of y_ed ≠ 0."""
    offset = np.nan_to_num(data.cross_offset)
    avoiding = (offset != 0.0) & in_mission(data)
    episodes = []
    index = 0
    while index < avoiding.size:
        if not avoiding[index]:
            index += 1
            continue
        stop = index
        while stop < avoiding.size and avoiding[stop]:
            stop += 1
        window = slice(index, stop)
        peak = float(offset[window][np.argmax(np.abs(offset[window]))])
        nearest = -1
        if data.obstacles:
            centres = np.array([centre for _, centre, _ in data.obstacles])
            positions = data.position[window]
            distances = np.linalg.norm(positions[:, None, :2] - centres[None, :, :2], axis=2)
            distances = np.where(np.isfinite(distances), distances, math.inf)
            nearest = int(np.unravel_index(np.argmin(distances), distances.shape)[1])
        episodes.append((float(data.t[index]), float(data.t[stop - 1]), peak, nearest))
        index = stop
    return episodes


def leg_convergence(data: MissionData, window: float = CONVERGENCE_WINDOW,
                    tolerance: float = CONVERGED_ERROR) -> dict[int, float]:
    """{leg: largest |y_e| or |z_e| over the last ``window`` s of that leg} for every leg that ended (a switch
    followed it or the mission completed), leaving out avoidance."""
    result = {}
    inside = in_mission(data)
    usable = inside & (np.nan_to_num(data.cross_offset) == 0.0) & np.all(np.isfinite(data.path_error[:, 1:3]),
                                                                            axis=1)
    visited = [leg for leg in dict.fromkeys(data.leg[inside].tolist()) if leg >= 0]
    for position, leg in enumerate(visited):
        ended = position < len(visited) - 1 or data.completed
        on_leg = usable & (data.leg == leg)
        if not ended or not on_leg.any():
            continue
        last = data.t[on_leg].max()
        final = on_leg & (data.t >= last - window)
        result[leg] = float(np.max(np.abs(data.path_error[final, 1:3])))
    return result


def _rms(values: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(values ** 2))) if values.size else None


def _max_abs(values: np.ndarray) -> float | None:
    return float(np.max(np.abs(values))) if values.size else None


def _mean_square_deg(values: np.ndarray) -> float | None:
    values = values[np.isfinite(values)]
    return float(np.mean(np.degrees(values) ** 2)) if values.size else None


def _saturation_rate(values: np.ndarray, limit: float) -> float | None:
    values = values[np.isfinite(values)]
    return float(np.mean(np.abs(values) > limit)) if values.size else None


def metrics(data: MissionData, fin_limit: float | None = None, settling_time: float = SETTLING_TIME) -> dict:
    """SPEC §11's metrics of one mission (and a few more), None where the bag holds nothing to compute one from."""
    limit = _fin_limit() if fin_limit is None else fin_limit
    inside = in_mission(data)
    tracked = tracking_mask(data, settling_time)
    cross, vertical = data.path_error[tracked, 1], data.path_error[tracked, 2]
    distances = clearance(data.position[inside], data.obstacles)
    hull = hull_clearance(data.position[inside], data.attitude[inside], data.obstacles)
    episodes = avoidance_episodes(data)
    offsets = np.nan_to_num(data.cross_offset[inside])
    finals = leg_convergence(data)
    counters = data.guidance_counters

    def counter(key: str, kind: type = int):
        value = counters.get(key)
        return kind(value) if value is not None and math.isfinite(value) else None

    result = {
        "rudder_mse_deg2": _mean_square_deg(data.actuators[inside, 2]),
        "sternplane_mse_deg2": _mean_square_deg(data.actuators[inside, 1]),
        "rudder_saturation_rate": _saturation_rate(data.commanded[inside, 2], limit),
        "sternplane_saturation_rate": _saturation_rate(data.commanded[inside, 1], limit),
        "cross_track_rms_m": _rms(cross),
        "vertical_rms_m": _rms(vertical),
        "max_cross_track_m": _max_abs(cross),
        "min_obstacle_clearance_m": float(distances.min()) if distances.size and np.isfinite(distances).any()
        else None,
        "min_hull_clearance_m": float(hull.min()) if hull.size and np.isfinite(hull).any() else None,
        "mission_time_s": data.end_time,
        "completed": data.completed,
        "guidance_step_ms_median": float(np.median(data.step_ms)) if data.step_ms.size else None,
        "guidance_step_ms_p99": float(np.percentile(data.step_ms, 99)) if data.step_ms.size else None,
        "stability_inactive_steps": counter("stability_inactive_steps"),
        "stability_exact_steps": counter("stability_exact_steps"),
        "stability_capped_steps": counter("stability_capped_steps"),
        "stability_constraint_max": counter("stability_constraint_max", float),
        "qp_failures": counter("qp_failures"),
        # beyond SPEC §11
        "max_vertical_m": _max_abs(vertical),
        "tracked_fraction": float(tracked.sum() / inside.sum()) if inside.any() else None,
        "max_cross_offset_m": float(offsets.max()) if offsets.size else None,
        "min_cross_offset_m": float(offsets.min()) if offsets.size else None,
        "avoidance_episodes": len(episodes),
        "legs_ended": len(finals),
        "legs_converged": sum(1 for value in finals.values() if value <= CONVERGED_ERROR),
        "max_final_leg_error_m": max(finals.values()) if finals else None,
        "truncated": data.truncated,
    }
    for index in range(len(data.obstacles)):
        peaks = [peak for _, _, peak, nearest in episodes if nearest == index]
        result[f"obstacle_{index + 1}_penalty_m"] = max(peaks, key=abs) if peaks else None
    return result


# the facts every run is judged by beside its metrics (in metrics.json, not in the metrics table)
FACTS = ("scenario", "scenario_note", "safe_distance_m", "collision", "contacts", "first_contact_obstacle",
         "first_contact_time_s", "first_contact_penetration_m", "min_clearance_time_s", "min_clearance_obstacle",
         "min_hull_clearance_obstacle",
         "clearance_below_safe_distance", "no_tracking_window")


def run_facts(data: MissionData, paper=None, paper_note: str | None = None,
              settling_time: float = SETTLING_TIME) -> dict:
    """:data:`FACTS` of one mission: whether it is of the paper's scenario (``paper``, a
    :class:`~auv_bringup.scenario.Scenario`, or None with ``paper_note`` saying why there is none), its safe
    distance, collision (a contact announced by the simulator, or the hull capsule or the centre of buoyancy
    inside an obstacle -- a bag from a simulator that did not detect contacts must not pass as safe), where and when the clearance
    was least, and whether the exclusion windows leave any sample to measure tracking on."""
    if paper is None:
        mismatch = paper_note or "no paper scenario to compare with"
    else:
        mismatch = verdicts.scenario_mismatch(data.waypoints, data.obstacles, data.safe_distance, paper)
    inside = in_mission(data)
    distances = clearance(data.position[inside], data.obstacles)
    least = least_time = least_obstacle = None
    if distances.size and np.isfinite(distances).any():
        index = int(np.argmin(np.where(np.isfinite(distances), distances, math.inf)))
        least, least_time = float(distances[index]), float(data.t[inside][index])
        point = data.position[inside][index]
        least_obstacle = 1 + int(np.argmin([clearance(point[None, :], [one])[0] for one in data.obstacles]))
    hull = hull_clearance(data.position[inside], data.attitude[inside], data.obstacles)
    hull_least, hull_obstacle = (float(hull.min()), None) if hull.size else (math.inf, None)
    if hull.size and hull_least < 0.0:
        index = int(np.argmin(hull))
        point, (pitch, yaw) = data.position[inside][index], data.attitude[inside][index]
        hull_obstacle = 1 + int(np.argmin([hull_clearance(point[None, :], np.array([[pitch, yaw]]), [one])[0]
                                           for one in data.obstacles]))
    contacts = data.contacts
    first = contacts[0] if contacts else None
    safe = data.safe_distance
    return {
        "scenario": "paper" if mismatch is None else "other",
        "scenario_note": mismatch,
        "safe_distance_m": safe,
        "collision": bool(contacts) or (least is not None and least < 0.0) or hull_least < 0.0,
        "min_hull_clearance_obstacle": hull_obstacle,
        "contacts": None if contacts is None else len(contacts),
        "first_contact_obstacle": first.obstacle if first else None,
        "first_contact_time_s": first.time if first else None,
        "first_contact_penetration_m": first.penetration if first else None,
        "min_clearance_time_s": least_time,
        "min_clearance_obstacle": least_obstacle,
        "clearance_below_safe_distance": None if least is None or safe is None else least < safe,
        "no_tracking_window": bool(inside.any() and not tracking_windows(data, settling_time).any()),
    }


# --------------------------------------------------------------------------------------------------------------
# the paper's claims (SPEC §11)

RUDDER_MSE_CUT = 0.40          # the paper: MPC+SMC cuts the rudder MSE by about 40 % against both LOS methods
RUDDER_MSE_CUT_TOLERANCE = 0.15  # "about": 25 %-55 % reproduces it; a cut outside that only partly
OBSTACLE_PENALTIES = (5.0, -1.0)  # m, the paper's y_ed at obstacles 1 and 2
OBSTACLE_PENALTY_TOLERANCE = (1.5, 1.0)  # m; the sign must match too
GUIDANCE_BUDGET_MS = 10.0


@dataclass(frozen=True)
class Claim:
    claim: str
    paper: str
    ours: str
    verdict: str  # "reproduced", "partly", "not reproduced", "not evaluated"


def method_bags(names: Sequence[str]) -> dict[str, str]:
    """{method: bag name} from the stems: one ending in the method's name is preferred, else the first containing it."""
    result = {}
    for method in METHODS:
        candidates = [name for name in names if method in name]
        ending = [name for name in candidates if name.endswith(method)]
        if ending or candidates:
            result[method] = (ending or candidates)[0]
    return result


def _fmt(value, digits: int = 3, unit: str = "") -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return f"{value}{unit}"
    return f"{value:.{digits}g}{unit}"


def evaluate_claims(results: dict[str, dict]) -> list[Claim]:
    """Each claim of the paper beside what our bags show; methods come from the bag names (:func:`method_bags`)."""
    bags = method_bags(list(results))
    claims = []

    def missing(*methods: str) -> str:
        absent = [m for m in methods if m not in bags]
        return "no " + " / ".join(absent) + " bag" if absent else ""

    # 1. rudder MSE
    text = "MPC+SMC cuts the rudder MSE against both LOS methods"
    paper = "about −40 % against LOS+PID and LOS+SMC"
    if missing("mpc_smc", "los_pid", "los_smc") or any(results[bags[m]]["rudder_mse_deg2"] in (None, 0.0)
                                                       for m in METHODS if m in bags):
        details = "; ".join(f"{m}: {_fmt(results[bags[m]]['rudder_mse_deg2'])} deg²" for m in METHODS if m in bags)
        claims.append(Claim(text, paper, (missing("mpc_smc", "los_pid", "los_smc") or "an MSE is missing")
                            + (f" ({details})" if details else ""), "not evaluated"))
    else:
        mpc = results[bags["mpc_smc"]]["rudder_mse_deg2"]
        cuts = {m: 1.0 - mpc / results[bags[m]]["rudder_mse_deg2"] for m in ("los_pid", "los_smc")}
        ours = ", ".join(f"{-100 * cut:+.0f} % vs {m}" for m, cut in cuts.items())
        if all(abs(cut - RUDDER_MSE_CUT) <= RUDDER_MSE_CUT_TOLERANCE for cut in cuts.values()):
            verdict = "reproduced"
        elif all(cut > 0 for cut in cuts.values()):
            verdict = "partly"
            larger = all(cut > RUDDER_MSE_CUT + RUDDER_MSE_CUT_TOLERANCE for cut in cuts.values())
            ours += " (the direction holds; the cut is " + ("larger" if larger else "different") + " than the paper's)"
        else:
            verdict = "not reproduced"
        claims.append(Claim(text, paper, ours, verdict))

    # 2. rudder saturation
    text = "MPC+SMC never saturates the rudder; LOS+PID and LOS+SMC do (at leg switches)"
    paper = "0 for MPC+SMC, > 0 for both LOS methods"
    rates = {m: results[bags[m]]["rudder_saturation_rate"] for m in METHODS if m in bags}
    ours = ", ".join(f"{m}: {_fmt(rate)}" for m, rate in rates.items())
    if missing(*METHODS) or any(rate is None for rate in rates.values()):
        claims.append(Claim(text, paper, (missing(*METHODS) or "a rate is missing") + (f" ({ours})" if ours else ""),
                            "not evaluated"))
    else:
        mpc_ok = rates["mpc_smc"] == 0.0
        los_ok = [rates[m] > 0.0 for m in ("los_pid", "los_smc")]
        verdict = "reproduced" if mpc_ok and all(los_ok) else "partly" if mpc_ok or any(los_ok) else "not reproduced"
        claims.append(Claim(text, paper, ours, verdict))

    # 3. obstacle penalties (the avoidance is the same for every method: all bags that met both obstacles)
    text = "obstacle penalty y_ed: ≈ +5 m at obstacle 1, ≈ −1 m at obstacle 2"
    paper = "+5 m, −1 m"
    seen = {name: (r.get("obstacle_1_penalty_m"), r.get("obstacle_2_penalty_m")) for name, r in results.items()
            if r.get("obstacle_1_penalty_m") is not None and r.get("obstacle_2_penalty_m") is not None}
    if not seen:
        claims.append(Claim(text, paper, "no bag met both obstacles", "not evaluated"))
    else:
        ours = "; ".join(f"{name}: {p1:+.2f} m, {p2:+.2f} m" for name, (p1, p2) in seen.items())

        def close(value: float, claim: float, tolerance: float) -> bool:
            return math.copysign(1.0, value) == math.copysign(1.0, claim) and abs(value - claim) <= tolerance

        verdicts = [(close(p1, OBSTACLE_PENALTIES[0], OBSTACLE_PENALTY_TOLERANCE[0]),
                     close(p2, OBSTACLE_PENALTIES[1], OBSTACLE_PENALTY_TOLERANCE[1])) for p1, p2 in seen.values()]
        signs = all(p1 > 0 > p2 for p1, p2 in seen.values())
        verdict = "reproduced" if all(a and b for a, b in verdicts) else "partly" if signs or any(
            a or b for a, b in verdicts) else "not reproduced"
        claims.append(Claim(text, paper, ours, verdict))

    # 4. convergence on every leg
    text = f"all errors converge on every leg (|y_e|, |z_e| ≤ {CONVERGED_ERROR:g} m over a leg's last " \
           f"{CONVERGENCE_WINDOW:g} s)"
    paper = "every leg"
    done = {name: r for name, r in results.items() if r.get("completed")}
    if not done:
        claims.append(Claim(text, paper, "no bag completed the mission", "not evaluated"))
    else:
        ours = "; ".join(f"{name}: {r['legs_converged']}/{r['legs_ended']} legs (worst "
                         f"{_fmt(r['max_final_leg_error_m'])} m)" for name, r in done.items())
        complete = [r["legs_ended"] > 0 and r["legs_converged"] == r["legs_ended"] for r in done.values()]
        verdict = "reproduced" if all(complete) else "partly" if any(complete) else "not reproduced"
        claims.append(Claim(text, paper, ours, verdict))

    # 5. guidance time
    text = f"MPC guidance takes < {GUIDANCE_BUDGET_MS:g} ms per step"
    paper = f"< {GUIDANCE_BUDGET_MS:g} ms"
    if "mpc_smc" not in bags or results[bags["mpc_smc"]]["guidance_step_ms_median"] is None:
        claims.append(Claim(text, paper, missing("mpc_smc") or "no guidance step times", "not evaluated"))
    else:
        r = results[bags["mpc_smc"]]
        median, p99 = r["guidance_step_ms_median"], r["guidance_step_ms_p99"]
        verdict = "reproduced" if p99 < GUIDANCE_BUDGET_MS else "partly" if median < GUIDANCE_BUDGET_MS \
            else "not reproduced"
        claims.append(Claim(text, paper, f"median {median:.2f} ms, p99 {p99:.2f} ms", verdict))
    return claims


# --------------------------------------------------------------------------------------------------------------
# the report

FIGURES = {
    "fig3": "Fig. 3: the path in 3-D, its horizontal projection, {closeups}, its vertical projection",
    "fig4": "Fig. 4: lateral error y_e and penalty y_ed, vertical error z_e, pitch and yaw errors",
    "fig5": "Fig. 5: propeller speed, stern-plane and rudder angles (±25° limits dashed)",
    "fig6": "Fig. 6: surge, sway, heave; pitch and yaw rates against their setpoints and the MPC bounds; "
            "the stability-constraint value",
}
# the metrics measured on the tracking windows (tracking_mask), and the share of the mission those cover
TRACKING_METRICS = ("cross_track_rms_m", "vertical_rms_m", "max_cross_track_m", "max_vertical_m")
TRACKED_FRACTION = "tracked_fraction"


def figure_caption(name: str, obstacles: int = 2) -> str:
    """The caption of a figure; Fig. 3 names its close-ups, one per obstacle."""
    closeups = {0: "no obstacle to close up on", 1: "the obstacle close up", 2: "both obstacles close up"}
    return FIGURES.get(name, name).replace("{closeups}", closeups.get(obstacles, f"all {obstacles} obstacles close up"))


def _metric_cell(r: dict, key: str) -> str:
    if r.get("no_tracking_window"):
        if key in TRACKING_METRICS:
            return "no tracking window"
        if key == TRACKED_FRACTION:
            return f"{_fmt(r.get(key), 4)}: {verdicts.tracking_note(SETTLING_TIME)}"
    return _fmt(r.get(key), 4)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def report_markdown(results: dict[str, dict], claims: Sequence[Claim], figures: Mapping[str, str] | Iterable[str],
                    notices: Sequence[str] = ()) -> str:
    """report.md: any collision first, the collision and clearance of each paper-scenario run, the metrics side by
    side, the paper's claims beside ours (judged on the paper-scenario runs only), the general verdicts of the
    runs of other scenarios, the figures (``figures``: name -> caption, or names)."""
    names = list(results)
    paper = [n for n in names if results[n].get("scenario") == "paper"]
    other = [n for n in names if n not in paper]
    keys = [key for key in dict.fromkeys(key for r in results.values() for key in r) if key not in FACTS]
    lines = ["# auv-pathfollow report", ""]
    banners = [b for b in (verdicts.collision_banner(n, results[n]) for n in names) if b]
    for banner in banners:  # each its own quote: one after another, they would run into one paragraph
        lines += [f"> {banner}", ""]
    lines += ["Metrics of SPEC §11 over each recorded mission at the controller's 0.02 s rate; tracking errors "
              f"exclude the first {SETTLING_TIME:g} s, the {SETTLING_TIME:g} s after each leg switch, avoidance "
              f"(y_ed ≠ 0) and the {SETTLING_TIME:g} s after each release.", ""]
    if notices:
        lines += [f"> {notice}" for notice in notices] + [""]
    if paper:
        lines += ["## Collision and clearance", ""] + [verdicts.safety_line(n, results[n]) for n in paper] + [""]
    lines += ["## Metrics", "", "| metric | " + " | ".join(names) + " |",
              "|---|" + "---:|" * len(names)]
    for key in keys:
        lines.append(f"| `{key}` | " + " | ".join(_cell(_metric_cell(results[n], key)) for n in names) + " |")
    if paper:
        lines += ["", "## The paper's claims", "", "| claim | paper | ours | verdict |", "|---|---|---|---|"]
        for c in claims:
            cells = (_cell(cell) for cell in (c.claim, c.paper, c.ours))
            lines.append("| " + " | ".join(cells) + f" | **{c.verdict}** |")
        if other:
            lines += ["", "Judged on " + ", ".join(f"`{n}`" for n in paper) + " only: the other runs are not of "
                      "the paper's scenario (see the general verdicts)."]
    if other:
        lines += ["", "## General verdicts", "",
                  "Not of the paper's scenario (its waypoints, obstacles and safe distance), so the paper's claims "
                  "are not judged on these runs:", ""]
        lines += [f"- `{n}`: {results[n].get('scenario_note') or 'not recognised'}" for n in other]
        columns = verdicts.GENERAL_COLUMNS
        lines += ["", "| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
        for n in other:
            lines.append("| " + " | ".join(_cell(cell) for cell in verdicts.general_verdicts(n, results[n])) + " |")
    lines += ["", "## Figures", ""]
    captions = figures if isinstance(figures, Mapping) else {name: figure_caption(name) for name in figures}
    for name, caption in captions.items():
        lines += [f"### {caption}", "", f"![{name}]({name}.png)", ""]
    return "\n".join(lines)


def _json_ready(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_report(missions: Sequence[MissionData], out: Path, notices: Sequence[str] = (), paper=None,
                 paper_note: str | None = None) -> dict[str, dict]:
    """Writes metrics.json, the figures and report.md under ``out``; returns the metrics and facts of each run.

    ``paper``: the paper's :class:`~auv_bringup.scenario.Scenario`; only the bags of that scenario are judged
    against the paper's claims (None: none is, ``paper_note`` says why)."""
    from auv_bringup.report_figures import write_figures

    out.mkdir(parents=True, exist_ok=True)
    limit = _fin_limit()
    results = {m.name: {k: _json_ready(v) for k, v in {**metrics(m, limit), **run_facts(m, paper, paper_note)}.items()}
               for m in missions}
    (out / "metrics.json").write_text(json.dumps(results, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    figures = write_figures(missions, out, limit, _rate_bounds())
    claims = evaluate_claims({name: r for name, r in results.items() if r["scenario"] == "paper"})
    (out / "report.md").write_text(report_markdown(results, claims, figures, notices) + "\n", encoding="utf-8")
    return results


def _unique_names(paths: Sequence[Path]) -> list[str]:
    names, seen = [], {}
    for path in paths:
        stem = path.stem
        seen[stem] = seen.get(stem, 0) + 1
        names.append(stem if seen[stem] == 1 else f"{stem}-{seen[stem]}")
    return names


def main(argv: Sequence[str] | None = None) -> int:
    ensure_own_prefix()
    parser = argparse.ArgumentParser(prog="auv-report", description="Metrics (SPEC §11), figures (the paper's "
                                     "Figs. 3-6) and a report comparing recorded missions.")
    parser.add_argument("bags", nargs="+", type=Path, metavar="BAG", help="MCAP bags recorded by auv-launch")
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="where to write the report")
    parser.add_argument("--publish", type=Path, metavar="DIR",
                        help="also copy the report and its figures here (docs/report: committed with the README)")
    parser.add_argument("--readme", type=Path, metavar="FILE",
                        help="replace the block between the report markers of this markdown file with the "
                             "claims and the figures of the published copy")
    parser.add_argument("--paper-scenario", type=Path, metavar="FILE",
                        help="the paper's scenario: only bags of it (its waypoints, obstacles and safe distance) "
                             f"are judged against the paper's claims (default: {PAPER_SCENARIO}, if it is there)")
    args = parser.parse_args(argv)
    from auv_bringup.scenario import ScenarioError, load_scenario

    paper, paper_note = None, None
    try:
        paper = load_scenario(args.paper_scenario or PAPER_SCENARIO)
    except ScenarioError as exc:
        if args.paper_scenario is not None:
            print(f"auv-report: {exc}", file=sys.stderr)
            return 2
        paper_note = (f"the paper's scenario is not here to compare with ({PAPER_SCENARIO} is looked for where "
                      f"auv-report runs, {Path.cwd()}; --paper-scenario FILE names it)")
    missions, notices, errors = [], [], []
    for path, name in zip(args.bags, _unique_names(args.bags)):
        try:
            mission, notice = load_mission(path, name)
        except BagError as exc:
            errors.append(str(exc))
            continue
        except Exception as exc:  # never a traceback for a bad file: one line naming it
            errors.append(f"{path}: unreadable ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})")
            continue
        if notice:
            print(f"auv-report: {notice}; using what is readable", file=sys.stderr)
            notices.append(notice)
        missions.append(mission)
    if errors:
        for error in errors:
            print(f"auv-report: {error}", file=sys.stderr)
        return 2
    try:
        results = write_report(missions, args.out, notices, paper, paper_note)
    except OSError as exc:
        print(f"auv-report: {args.out}: cannot write ({exc.strerror or exc})", file=sys.stderr)
        return 2
    for name, r in results.items():  # the report is written all the same: exit 0 (the launcher owns the run's)
        banner = verdicts.collision_banner(name, r)
        if banner:
            print("auv-report: " + banner.replace("**", "").replace("`", ""), file=sys.stderr)
    print(f"auv-report: {len(missions)} bag(s) -> {args.out}/metrics.json, report.md, fig3-fig6.png")
    if args.publish:
        try:
            publish(args.out, args.publish, args.readme)
        except (OSError, ValueError) as exc:
            print(f"auv-report: cannot publish: {exc}", file=sys.stderr)
            return 2
    return 0


README_START, README_END = "<!-- report:start -->", "<!-- report:end -->"
PAPER_SCENARIO = Path("config/scenarios/paper.yaml")  # as auv-launch's --params: relative to where it runs


def publish(out: Path, target: Path, readme: Path | None) -> None:
    """Copy report.md, metrics.json and the figures to ``target``; refresh the README's report block."""
    import shutil

    target.mkdir(parents=True, exist_ok=True)
    for name in ("report.md", "metrics.json", "fig3.png", "fig4.png", "fig5.png", "fig6.png"):
        shutil.copyfile(out / name, target / name)
    if readme is None:
        return
    text = readme.read_text(encoding="utf-8")
    if README_START not in text or README_END not in text:
        raise ValueError(f"{readme} has no {README_START} … {README_END} block")
    report = (out / "report.md").read_text(encoding="utf-8")
    head, *parts = re.split(r"^## ", report, flags=re.M)
    sections = {part.split("\n", 1)[0]: "#### " + part.strip() for part in parts}
    sections = {title: text.replace("#### The paper's claims", "#### The paper's claims, our runs", 1)
                .replace("#### Metrics", "#### Metrics (SPEC §11)", 1) for title, text in sections.items()}
    banners = "\n\n".join(line for line in head.splitlines() if line.startswith("> **COLLISION**"))
    relative = os.path.relpath(target, readme.parent)
    figures = "\n\n".join(f"![{name}]({relative}/{name}.png)" for name in ("fig3", "fig4", "fig5", "fig6"))
    # the verdicts first, then the metrics, then the figures
    chosen = [text for title, text in sections.items() if title not in ("Metrics", "Figures")]
    chosen += [sections[title] for title in ("Metrics",) if title in sections]
    body = "\n\n".join(([banners] if banners else []) + chosen + [figures])
    block = (f"{README_START}\n_Written by `make run` (auv-report); the full report is "
             f"[{relative}/report.md]({relative}/report.md)._\n\n{body}\n{README_END}")
    head, rest = text.split(README_START, 1)
    readme.write_text(head + block + rest.split(README_END, 1)[1], encoding="utf-8")


if __name__ == "__main__":
    sys.exit(main())
