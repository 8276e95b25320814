"""What the live view draws, from plain numbers: the frame tree and the 3-D scene (docs/design.md §16).

ROS-free: the geometry is the project's frames (§1) -- ``world_ned`` (NED), ``base_link_frd`` (FRD),
``sonar_frd`` (as the body), ``leg_<k>`` (the path frame {F} of leg k, origin p_k) -- put under one ENU
root, ``world``, for viewers that assume ENU (Foxglove, RViz). The messages are Foxglove's own schemas
(``foxglove.FrameTransforms``, ``foxglove.SceneUpdate``); there is no tf2_msgs wheel here. The sonar's fan
is horizontal (§5): ``sonar_frd`` is the body frame levelled, its pitch taken out.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from foxglove.messages import (
    Color,
    CylinderPrimitive,
    FrameTransform,
    FrameTransforms,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)

from auv_common import interface
from auv_common.geometry import pitch_yaw_from_quaternion, quaternion_from_pitch_yaw
from auv_guidance.path import Leg
from auv_model.hull import HullSettings

ENU_ROOT = "world"            # the viewers' ENU root frame
HALF_SQRT2 = math.sqrt(0.5)
IDENTITY = (0.0, 0.0, 0.0, 1.0)

PATH_COLOR = Color(r=0.6, g=0.6, b=0.6, a=1.0)
ACTIVE_LEG_COLOR = Color(r=0.1, g=0.8, b=0.2, a=1.0)
TRAIL_COLOR = Color(r=0.0, g=0.75, b=1.0, a=1.0)
HULL_COLOR = Color(r=1.0, g=0.8, b=0.0, a=1.0)
RETURN_COLOR = Color(r=1.0, g=0.2, b=0.2, a=1.0)
FAN_COLOR = Color(r=0.3, g=0.5, b=1.0, a=0.35)
OFFSET_COLOR = Color(r=1.0, g=0.5, b=0.0, a=1.0)


@dataclass(frozen=True)
class Transform:
    """``child`` in ``parent``: a point p in the child frame is R p + translation in the parent's."""

    parent: str
    child: str
    translation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation: tuple[float, float, float, float] = IDENTITY  # (x, y, z, w)


# world (ENU) -> world_ned: x_enu = y_ned, y_enu = x_ned, z_enu = −z_ned, i.e. a half turn about the axis
# (1, 1, 0)/√2 (roll π then yaw π/2, docs/design.md §10 "Viewers in ENU")
ENU_TO_NED = Transform(ENU_ROOT, interface.WORLD_FRAME, rotation=(HALF_SQRT2, HALF_SQRT2, 0.0, 0.0))


def body_transform(position: Sequence[float], orientation: Sequence[float]) -> Transform:
    """world_ned -> base_link_frd from the odometry's pose (position in NED, quaternion (x, y, z, w))."""
    return Transform(interface.WORLD_FRAME, interface.BODY_FRAME, tuple(map(float, position)),
                     tuple(map(float, orientation)))


def sonar_transform(body_rotation: Sequence[float]) -> Transform:
    """base_link_frd -> sonar_frd: the body levelled, R_y(−θ) (the scan is cast in the horizontal plane
    through the vehicle, docs/design.md §5), so that the fan and its returns are drawn where they were cast."""
    pitch, _ = pitch_yaw_from_quaternion(*body_rotation)
    return Transform(interface.BODY_FRAME, interface.SONAR_FRAME, rotation=quaternion_from_pitch_yaw(-pitch, 0.0))


def leg_transform(index: int, start: Sequence[float], end: Sequence[float]) -> Transform:
    """world_ned -> leg_<index>: origin p_k, x along the leg, y to its right, z down (docs/design.md §3):
    the rotation R_IFᵀ = R_z(ψ_F) R_y(θ_F) of the guidance's own leg (auv_guidance.path.Leg, eq. (5))."""
    leg = Leg.between(index, start, end)
    return Transform(interface.WORLD_FRAME, interface.leg_frame(index), tuple(map(float, start)),
                     quaternion_from_pitch_yaw(leg.path_pitch, leg.path_yaw))


def leg_transforms(waypoints: Sequence[Sequence[float]]) -> list[Transform]:
    """One frame per leg: leg k runs from waypoint k to waypoint k + 1 (1-based, as the guidance names it)."""
    return [leg_transform(k + 1, a, b) for k, (a, b) in enumerate(zip(waypoints[:-1], waypoints[1:], strict=True))]


def timestamp(t_ns: int) -> Timestamp:
    sec, nsec = divmod(t_ns, interface.NANOSECONDS)
    return Timestamp(sec=sec, nsec=nsec)


def frame_transforms(transforms: Sequence[Transform], t_ns: int) -> FrameTransforms:
    stamp = timestamp(t_ns)
    return FrameTransforms(transforms=[
        FrameTransform(timestamp=stamp, parent_frame_id=t.parent, child_frame_id=t.child,
                       translation=_vector(t.translation),
                       rotation=Quaternion(x=t.rotation[0], y=t.rotation[1], z=t.rotation[2], w=t.rotation[3]))
        for t in transforms])


class Trail:
    """The vehicle's track: a point whenever it has moved ``spacing`` from the last kept one. It is drawn in
    chunks of :attr:`CHUNK` points (entities ``trail/<n>``, n counted from the mission's first point), so that
    a new point re-sends one chunk, not the whole track; beyond ``length`` points the oldest chunk goes."""

    CHUNK = 250

    def __init__(self, spacing: float, length: int) -> None:
        self.spacing, self.length = spacing, length
        self.points: list[tuple[float, float, float]] = []
        self.first = 0  # the mission-wide index of points[0] (a multiple of CHUNK)

    def add(self, point: Sequence[float]) -> tuple[set[int], list[int]]:
        """Keeps ``point`` if it is far enough from the last one: (the chunks it changed, the chunks dropped)."""
        p = (float(point[0]), float(point[1]), float(point[2]))
        if self.points and math.dist(p, self.points[-1]) < self.spacing:
            return set(), []
        self.points.append(p)
        index = self.first + len(self.points) - 1
        changed = {index // self.CHUNK}
        if index % self.CHUNK == 0 and index > 0:
            changed.add(index // self.CHUNK - 1)  # the chunk before ends at this point, to join them
        dropped = []
        while len(self.points) > self.length + self.CHUNK:
            del self.points[:self.CHUNK]
            dropped.append(self.first // self.CHUNK)
            self.first += self.CHUNK
        return changed - set(dropped), dropped

    def chunks(self) -> range:
        return range(self.first // self.CHUNK, (self.first + len(self.points) - 1) // self.CHUNK + 1) \
            if self.points else range(0)

    def chunk(self, n: int) -> list[tuple[float, float, float]]:
        """Chunk n's points, and the next chunk's first one (the line goes on without a gap); none for a
        chunk dropped or not begun."""
        start = n * self.CHUNK - self.first
        return self.points[start:start + self.CHUNK + 1] if 0 <= start < len(self.points) else []


def _point(p: Sequence[float]) -> Point3:
    return Point3(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def _vector(p: Sequence[float]) -> Vector3:
    return Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def _line(points: Sequence[Sequence[float]], color: Color, thickness: float,
          kind: LinePrimitiveLineType = LinePrimitiveLineType.LineStrip) -> LinePrimitive:
    return LinePrimitive(type=kind, thickness=thickness, scale_invariant=True, points=[_point(p) for p in points],
                         color=color)


def path_entities(waypoints: Sequence[Sequence[float]], active_leg: int | None, t_ns: int) -> list[SceneEntity]:
    """The waypoint path (grey, a small sphere at each waypoint) and the active leg (green), in world_ned."""
    stamp = timestamp(t_ns)
    spheres = [SpherePrimitive(pose=Pose(position=_vector(p), orientation=Quaternion(w=1.0)),
                               size=Vector3(x=0.6, y=0.6, z=0.6), color=PATH_COLOR) for p in waypoints]
    entities = [SceneEntity(timestamp=stamp, frame_id=interface.WORLD_FRAME, id="path",
                            lines=[_line(waypoints, PATH_COLOR, 2.0)], spheres=spheres)]
    legs = len(waypoints) - 1
    if active_leg is not None and 1 <= active_leg <= legs:
        leg = [waypoints[active_leg - 1], waypoints[active_leg]]
        entities.append(SceneEntity(timestamp=stamp, frame_id=interface.WORLD_FRAME, id="active_leg",
                                    lines=[_line(leg, ACTIVE_LEG_COLOR, 5.0)]))
    return entities


def trail_entities(trail: Trail, chunks: Iterable[int], t_ns: int) -> list[SceneEntity]:
    out = []
    for n in chunks:
        points = trail.chunk(n)
        out.append(SceneEntity(timestamp=timestamp(t_ns), frame_id=interface.WORLD_FRAME, id=f"trail/{n}",
                               lines=[_line(points, TRAIL_COLOR, 2.0)] if len(points) > 1 else []))
    return out


def hull_entity(hull: HullSettings, t_ns: int) -> SceneEntity:
    """The hull as the contact check sees it (a capsule, docs/design.md §2), frame-locked to base_link_frd:
    a cylinder along body x between the hemispheres' centres, and the two hemispheres."""
    bow, stern = hull.end_centres
    along_x = Quaternion(x=0.0, y=HALF_SQRT2, z=0.0, w=HALF_SQRT2)  # the cylinder's axis (its z) onto body x
    body = CylinderPrimitive(pose=Pose(position=Vector3(x=0.5 * (bow + stern), y=0.0, z=0.0), orientation=along_x),
                             size=Vector3(x=hull.diameter, y=hull.diameter, z=bow - stern), bottom_scale=1.0,
                             top_scale=1.0, color=HULL_COLOR)
    ends = [SpherePrimitive(pose=Pose(position=Vector3(x=x, y=0.0, z=0.0), orientation=Quaternion(w=1.0)),
                            size=Vector3(x=hull.diameter, y=hull.diameter, z=hull.diameter), color=HULL_COLOR)
            for x in (bow, stern)]
    return SceneEntity(timestamp=timestamp(t_ns), frame_id=interface.BODY_FRAME, id="hull", frame_locked=True,
                       cylinders=[body], spheres=ends)


def fan_entity(ranges: Sequence[float], angle_min: float, angle_increment: float, range_max: float,
               t_ns: int, frame: str = interface.SONAR_FRAME) -> SceneEntity:
    """The sonar's fan in its scan's frame (sonar_frd, the body levelled, for a level fan; base_link_frd for one
    fixed to the hull): its outline at the maximum range, faint, and a red ray to each return (a beam at +inf saw
    nothing; one at −inf, something closer than its minimum range: no ray either)."""
    angles = [angle_min + k * angle_increment for k in range(len(ranges))]
    outline = [(0.0, 0.0, 0.0)] + [(range_max * math.cos(a), range_max * math.sin(a), 0.0) for a in angles] \
        + [(0.0, 0.0, 0.0)]
    rays: list[tuple[float, float, float]] = []
    for a, r in zip(angles, ranges, strict=True):
        if math.isfinite(r):
            rays += [(0.0, 0.0, 0.0), (r * math.cos(a), r * math.sin(a), 0.0)]
    lines = [_line(outline, FAN_COLOR, 1.0)]
    if rays:
        lines.append(_line(rays, RETURN_COLOR, 2.0, LinePrimitiveLineType.LineList))
    return SceneEntity(timestamp=timestamp(t_ns), frame_id=frame, id="sonar_fan", lines=lines)


def avoidance_entity(leg: int, leg_length: float, along_track: float, cross_offset: float, vertical_offset: float,
                     t_ns: int) -> SceneEntity:
    """The obstacle penalty in leg_<leg>'s frame: the shifted target line (y_ed, z_ed) over the leg, and a
    bar from the leg to it abreast of the vehicle (x_e). Empty while the penalty is zero."""
    lines = []
    if cross_offset or vertical_offset:
        x = min(max(along_track, 0.0), leg_length)
        lines = [_line([(0.0, cross_offset, vertical_offset), (leg_length, cross_offset, vertical_offset)],
                       OFFSET_COLOR, 2.0),
                 _line([(x, 0.0, 0.0), (x, cross_offset, vertical_offset)], OFFSET_COLOR, 4.0)]
    return SceneEntity(timestamp=timestamp(t_ns), frame_id=interface.leg_frame(leg), id="avoidance", lines=lines)


def scene_update(entities: Sequence[SceneEntity], deleted: Sequence[str] = (), t_ns: int = 0) -> SceneUpdate:
    deletions = [SceneEntityDeletion(timestamp=timestamp(t_ns), type=SceneEntityDeletionType.MatchingId, id=i)
                 for i in deleted]
    return SceneUpdate(deletions=deletions, entities=list(entities))
