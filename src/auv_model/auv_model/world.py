"""Obstacles of the sonar's world: spheres (the paper's), vertical cylinders and axis-aligned boxes.

All in world_ned (ξ north, η east, ζ down), metres. The sonar fan is horizontal, so every obstacle is
seen through its slice at the vehicle's depth: a sphere as a circle of radius √(r² − (ζ − ζ_c)²), a
cylinder as its circle while ζ lies within its depth range, a box as its rectangle likewise.

An obstacle may move at a constant velocity (m/s, world_ned; docs/design.md §5): its position is then the
one given, at t = 0, plus velocity · t. Every query takes the time (s) it is asked for; a world with no
moving obstacle answers with exactly the arithmetic of a still one, whatever the time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from auv_common.fields import spec, validate


def _finite(name: str, values: Sequence[float]) -> None:
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name} has a non-finite value: {list(values)}")


STILL = (0.0, 0.0, 0.0)


def _velocity(name: str, velocity: Sequence[float]) -> None:
    _finite(f"{name} velocity", velocity)
    if len(velocity) != 3:
        raise ValueError(f"a {name} velocity needs 3 values (ξ, η, ζ), got {list(velocity)}")


@dataclass(frozen=True)
class Sphere:
    """Centre (ξ, η, ζ) at t = 0, radius r (m) and velocity (m/s)."""

    center: tuple[float, float, float]
    radius: float
    velocity: tuple[float, float, float] = STILL

    def __post_init__(self) -> None:
        _finite("sphere centre", self.center)
        _velocity("sphere", self.velocity)
        if len(self.center) != 3 or not self.radius > 0.0:
            raise ValueError(f"a sphere needs a 3-D centre and a positive radius, got {self}")


@dataclass(frozen=True)
class VerticalCylinder:
    """Axis through (ξ, η), radius r, spanning depths ζ_top ≤ ζ ≤ ζ_bottom (m), at t = 0; velocity (m/s)."""

    center: tuple[float, float]
    radius: float
    top: float = -math.inf
    bottom: float = math.inf
    velocity: tuple[float, float, float] = STILL

    def __post_init__(self) -> None:
        _finite("cylinder centre", self.center)
        _velocity("cylinder", self.velocity)
        if len(self.center) != 2 or not self.radius > 0.0 or not self.top < self.bottom:
            raise ValueError(f"a cylinder needs a 2-D axis, a positive radius and top < bottom, got {self}")


@dataclass(frozen=True)
class Box:
    """Axis-aligned box between corners ``lower`` and ``upper`` (ξ, η, ζ), m, at t = 0; velocity (m/s)."""

    lower: tuple[float, float, float]
    upper: tuple[float, float, float]
    velocity: tuple[float, float, float] = STILL

    def __post_init__(self) -> None:
        _finite("box corner", list(self.lower) + list(self.upper))
        _velocity("box", self.velocity)
        if (len(self.lower) != 3 or len(self.upper) != 3
                or not all(a < b for a, b in zip(self.lower, self.upper, strict=True))):
            raise ValueError(f"a box needs lower < upper in every axis, got {self}")


Obstacle = Sphere | VerticalCylinder | Box


@dataclass(frozen=True)
class ObstacleWorld:
    """The obstacles, also held as arrays for vectorised ray casting, kind by kind.

    Each obstacle has a number, 1-based: its place in the scenario file (``numbers``, one per sphere, then per
    cylinder, then per box; empty: they are numbered in that order). Every answer per obstacle -- the velocities,
    the outlines that /auv/obstacles draws, the surface distances that the contact check and the report's
    clearances read -- is in the order of the numbers, so that "obstacle 3" is the file's third wherever it is
    said; only :meth:`arrays`, the casting kernels' input, is kind by kind."""

    spheres: tuple[Sphere, ...] = ()
    cylinders: tuple[VerticalCylinder, ...] = ()
    boxes: tuple[Box, ...] = ()
    numbers: tuple[int, ...] = ()
    _arrays: dict = field(init=False, repr=False, compare=False)
    _moving: bool = field(init=False, repr=False, compare=False)
    _by_number: np.ndarray | None = field(init=False, repr=False, compare=False)

    @classmethod
    def of(cls, obstacles: Sequence[Obstacle]) -> ObstacleWorld:
        """The world of ``obstacles`` in the order of their numbers (a scenario file's)."""
        kinds = (Sphere, VerticalCylinder, Box)
        kind = [kinds.index(type(o)) for o in obstacles]
        by_kind = sorted(range(len(obstacles)), key=lambda i: kind[i])  # stable: each kind in the file's order
        numbers = tuple(i + 1 for i in by_kind)
        return cls(*(tuple(obstacles[i] for i in by_kind if kind[i] == k) for k in range(3)),
                   numbers=() if numbers == tuple(range(1, len(obstacles) + 1)) else numbers)

    def __post_init__(self) -> None:
        if self.numbers and sorted(self.numbers) != list(range(1, len(self) + 1)):
            raise ValueError(f"the obstacles' numbers must be 1 to {len(self)}, each once (one per sphere, then per "
                             f"cylinder, then per box), got {list(self.numbers)}")
        # column k of an answer by kind is obstacle numbers[k]: by number, the columns argsort(numbers)
        object.__setattr__(self, "_by_number", np.argsort(self.numbers) if self.numbers else None)
        arrays = {
            "sphere_centers": np.array([s.center for s in self.spheres], dtype=float).reshape(-1, 3),
            "sphere_radii": np.array([s.radius for s in self.spheres], dtype=float),
            "cylinder_centers": np.array([c.center for c in self.cylinders], dtype=float).reshape(-1, 2),
            "cylinder_radii": np.array([c.radius for c in self.cylinders], dtype=float),
            "cylinder_top": np.array([c.top for c in self.cylinders], dtype=float),
            "cylinder_bottom": np.array([c.bottom for c in self.cylinders], dtype=float),
            "box_lower": np.array([b.lower for b in self.boxes], dtype=float).reshape(-1, 3),
            "box_upper": np.array([b.upper for b in self.boxes], dtype=float).reshape(-1, 3),
            "velocities": np.array([o.velocity for o in (*self.spheres, *self.cylinders, *self.boxes)],
                                   dtype=float).reshape(-1, 3),
        }
        object.__setattr__(self, "_arrays", arrays)
        # asked at every contact check and every scan: computed once
        object.__setattr__(self, "_moving", bool(np.any(arrays["velocities"] != 0.0)))

    def __len__(self) -> int:
        return len(self.spheres) + len(self.cylinders) + len(self.boxes)

    def _numbered(self, by_kind: np.ndarray | list, axis: int = 0):
        """An answer per obstacle, kind by kind, put in the order of the numbers (along ``axis``)."""
        if self._by_number is None:
            return by_kind
        if isinstance(by_kind, list):
            return [by_kind[k] for k in self._by_number]
        return np.take(by_kind, self._by_number, axis=axis)

    def obstacles(self) -> tuple[Obstacle, ...]:
        """Every obstacle, in the order of their numbers."""
        return tuple(self._numbered([*self.spheres, *self.cylinders, *self.boxes]))

    @property
    def moving(self) -> bool:
        """Whether any obstacle has a velocity."""
        return self._moving

    @property
    def velocities(self) -> np.ndarray:
        """Each obstacle's velocity (len(self) × 3, m/s), in the order of their numbers."""
        return np.array(self._numbered(self._arrays["velocities"]))

    def outlines(self) -> list[tuple[str, tuple[float, float, float], tuple[float, float, float]]]:
        """(kind, centre, size) of each obstacle in the order of their numbers, as /auv/obstacles draws them and
        auv-report reads them back: "sphere" (size: its diameter thrice), "cylinder" (2r, 2r, height; centred
        at mid-depth, an unbounded one drawn 2 km tall), "cube" (its extents)."""
        result = [("sphere", tuple(s.center), (2.0 * s.radius,) * 3) for s in self.spheres]
        for c in self.cylinders:
            top, bottom = max(c.top, -1e3), min(c.bottom, 1e3)
            result.append(("cylinder", (*c.center, 0.5 * (top + bottom)), (2.0 * c.radius, 2.0 * c.radius,
                                                                           bottom - top)))
        for b in self.boxes:
            result.append(("cube", tuple((lo + up) / 2 for lo, up in zip(b.lower, b.upper, strict=True)),
                           tuple(up - lo for lo, up in zip(b.lower, b.upper, strict=True))))
        return self._numbered(result)

    def digest(self) -> str:
        """A short digest of the obstacles (shapes, places at t = 0, sizes, velocities, in their order): two nodes
        that hold the same world report the same digest, as the vehicle model's (docs/design.md §12)."""
        import hashlib

        a = self._arrays
        text = ";".join(f"{name}:{np.asarray(a[name], dtype=float).round(9).tolist()}" for name in sorted(a))
        if self.numbers:  # numbered otherwise than kind by kind (a world numbered so digests as it always did)
            text += f";numbers:{list(self.numbers)}"
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def at(self, time: float) -> ObstacleWorld:
        """The world as it stands at ``time`` (s): every obstacle moved by velocity · time, the velocities kept;
        the world itself when nothing moves."""
        if not self.moving:
            return self

        def moved(position: Sequence[float], velocity: Sequence[float]) -> tuple[float, ...]:
            return tuple(float(p + v * time) for p, v in zip(position, velocity, strict=False))

        return ObstacleWorld(
            tuple(Sphere(moved(s.center, s.velocity), s.radius, s.velocity) for s in self.spheres),
            tuple(VerticalCylinder(moved(c.center, c.velocity[:2]), c.radius, c.top + c.velocity[2] * time,
                                   c.bottom + c.velocity[2] * time, c.velocity) for c in self.cylinders),
            tuple(Box(moved(b.lower, b.velocity), moved(b.upper, b.velocity), b.velocity) for b in self.boxes),
            self.numbers)

    def arrays(self) -> dict[str, np.ndarray]:
        """The obstacles' arrays (read-only views): sphere_centers, sphere_radii, cylinder_centers, cylinder_radii,
        cylinder_top, cylinder_bottom, box_lower, box_upper, velocities -- at t = 0 (see :meth:`at`), kind by kind
        (spheres, cylinders, boxes), not by number."""
        views = {}
        for name, array in self._arrays.items():
            view = array.view()
            view.flags.writeable = False
            views[name] = view
        return views

    def circles_at_depth(self, depth: float) -> tuple[np.ndarray, np.ndarray]:
        """Centres (n × 2) and radii of every sphere and cylinder slice at ``depth`` (at t = 0: see :meth:`at`)."""
        a = self._arrays
        dz = depth - a["sphere_centers"][:, 2]
        squared = a["sphere_radii"] ** 2 - dz * dz
        cut = squared > 0.0
        in_span = (a["cylinder_top"] <= depth) & (depth <= a["cylinder_bottom"])
        centers = np.concatenate([a["sphere_centers"][cut, :2], a["cylinder_centers"][in_span]])
        radii = np.concatenate([np.sqrt(squared[cut]), a["cylinder_radii"][in_span]])
        return centers, radii

    def rectangles_at_depth(self, depth: float) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper (ξ, η) corners of every box whose depth range contains ``depth``."""
        a = self._arrays
        cut = (a["box_lower"][:, 2] <= depth) & (depth <= a["box_upper"][:, 2])
        return a["box_lower"][cut, :2], a["box_upper"][cut, :2]

    def surface_distances(self, points: np.ndarray | Sequence[Sequence[float]],
                          times: float | np.ndarray | None = None) -> np.ndarray:
        """Signed distance (m) from each point (n × 3) to each obstacle's surface (n × len(self); negative
        inside), the obstacles in the order of their numbers.

        ``times`` (s, one for all points or one per point) places moving obstacles; None or a still world: t = 0.
        A moving world is measured in each point's frame moving with each obstacle: the point moved back by
        velocity · t against the obstacles at t = 0, which is the same distance."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        if times is not None and self.moving:
            t = np.broadcast_to(np.asarray(times, dtype=float), (len(p),))
            relative = p[:, None, :] - t[:, None, None] * self._arrays["velocities"][None, :, :]
            columns = [self._still_distances(relative[:, j, :])[:, j] for j in range(len(self))]
            return self._numbered(np.column_stack(columns), axis=1) if columns else np.zeros((len(p), 0))
        return self._numbered(self._still_distances(p), axis=1)

    def _still_distances(self, p: np.ndarray) -> np.ndarray:
        a = self._arrays
        columns = [np.linalg.norm(p[:, None, :] - a["sphere_centers"][None, :, :], axis=2) - a["sphere_radii"]]
        if len(self.cylinders):
            radial = np.linalg.norm(p[:, None, :2] - a["cylinder_centers"][None, :, :], axis=2) - a["cylinder_radii"]
            vertical = np.maximum(a["cylinder_top"] - p[:, None, 2], p[:, None, 2] - a["cylinder_bottom"])
            columns.append(_box_like_distance(radial, vertical))
        if len(self.boxes):
            outside = np.maximum(a["box_lower"][None, :, :] - p[:, None, :], p[:, None, :] - a["box_upper"][None, :, :])
            inside = np.minimum(np.max(outside, axis=2), 0.0)
            columns.append(np.linalg.norm(np.maximum(outside, 0.0), axis=2) + inside)
        return np.concatenate(columns, axis=1)

    def distance_to_surface(self, point: Sequence[float], time: float | None = None) -> float:
        """Smallest distance from ``point`` to any obstacle surface (negative inside one) at ``time`` (s; None:
        t = 0); +inf if empty."""
        distances = self.surface_distances([point], time)
        return float(distances.min()) if distances.size else math.inf


def _box_like_distance(radial: np.ndarray, vertical: np.ndarray) -> np.ndarray:
    """Signed distance to a solid made of a radial and a vertical extent (a finite cylinder)."""
    outside = np.hypot(np.maximum(radial, 0.0), np.maximum(vertical, 0.0))
    return outside + np.minimum(np.maximum(radial, vertical), 0.0)


@dataclass(frozen=True)
class WorldParameters:
    """The obstacles as flat ROS 2 parameter arrays (a params file cannot hold a list of records)."""

    sphere_centers: list[float] = spec([], "", "m", "ξ, η, ζ of each sphere, concatenated")
    sphere_radii: list[float] = spec([], "r", "m", "radius of each sphere", minimum=0.0)
    cylinder_centers: list[float] = spec([], "", "m", "ξ, η of each vertical cylinder's axis, concatenated")
    cylinder_radii: list[float] = spec([], "", "m", "radius of each cylinder", minimum=0.0)
    cylinder_tops: list[float] = spec([], "", "m", "depth of each cylinder's top")
    cylinder_bottoms: list[float] = spec([], "", "m", "depth of each cylinder's bottom")
    box_lower_corners: list[float] = spec([], "", "m", "ξ, η, ζ of each box's lower corner, concatenated")
    box_upper_corners: list[float] = spec([], "", "m", "ξ, η, ζ of each box's upper corner, concatenated")
    sphere_velocities: list[float] = spec([], "", "m/s", "velocity (ξ, η, ζ) of each sphere, concatenated; "
                                          "empty: all still (the centres are the positions at t = 0)")
    cylinder_velocities: list[float] = spec([], "", "m/s", "velocity (ξ, η, ζ) of each cylinder, concatenated; "
                                            "empty: all still")
    box_velocities: list[float] = spec([], "", "m/s", "velocity (ξ, η, ζ) of each box, concatenated; empty: all "
                                       "still")
    obstacle_numbers: list[int] = spec([], "", "", "the number (1-based: the scenario file's order) of each sphere, "
                                       "then each cylinder, then each box; empty: numbered in that order")

    def __post_init__(self) -> None:
        validate(self)

    def world(self) -> ObstacleWorld:
        """The ObstacleWorld these arrays describe; ValueError naming the parameter if they do not fit."""
        def groups(name: str, width: int, count: int) -> list[tuple[float, ...]]:
            values = getattr(self, name)
            if len(values) != width * count:
                raise ValueError(f"'{name}' needs {width} values per obstacle ({width * count}), got {len(values)}")
            return [tuple(values[i:i + width]) for i in range(0, len(values), width)]

        def velocities(name: str, count: int) -> list[tuple[float, ...]]:
            return groups(name, 3, count) if getattr(self, name) else [STILL] * count

        spheres = tuple(Sphere(c, r, v) for c, r, v in zip(
            groups("sphere_centers", 3, len(self.sphere_radii)), self.sphere_radii,
            velocities("sphere_velocities", len(self.sphere_radii)), strict=True))
        n = len(self.cylinder_radii)
        for name in ("cylinder_tops", "cylinder_bottoms"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"'{name}' needs one value per cylinder ({n}), got {len(getattr(self, name))}")
        cylinders = tuple(VerticalCylinder(c, r, top, bottom, v) for c, r, top, bottom, v in zip(
            groups("cylinder_centers", 2, n), self.cylinder_radii, self.cylinder_tops, self.cylinder_bottoms,
            velocities("cylinder_velocities", n), strict=True))
        lowers = groups("box_lower_corners", 3, len(self.box_lower_corners) // 3)
        boxes = tuple(Box(lo, up, v) for lo, up, v in zip(lowers, groups("box_upper_corners", 3, len(lowers)),
                                                          velocities("box_velocities", len(lowers)), strict=True))
        try:
            return ObstacleWorld(spheres, cylinders, boxes, tuple(self.obstacle_numbers))
        except ValueError as exc:
            raise ValueError(f"'obstacle_numbers': {exc}") from None

    @classmethod
    def from_world(cls, world: ObstacleWorld) -> WorldParameters:
        return cls(
            sphere_centers=[float(v) for s in world.spheres for v in s.center],
            sphere_radii=[float(s.radius) for s in world.spheres],
            cylinder_centers=[float(v) for c in world.cylinders for v in c.center],
            cylinder_radii=[float(c.radius) for c in world.cylinders],
            cylinder_tops=[float(c.top) for c in world.cylinders],
            cylinder_bottoms=[float(c.bottom) for c in world.cylinders],
            box_lower_corners=[float(v) for b in world.boxes for v in b.lower],
            box_upper_corners=[float(v) for b in world.boxes for v in b.upper],
            **{name: [float(v) for o in group for v in o.velocity] if any(any(o.velocity) for o in group) else []
               for name, group in (("sphere_velocities", world.spheres), ("cylinder_velocities", world.cylinders),
                                   ("box_velocities", world.boxes))},
            obstacle_numbers=list(world.numbers),
        )
