"""The REMUS 100 hull as a capsule, and contact between it and the obstacles (ground truth).

The hull is a capsule: a cylinder of the vehicle's maximum diameter d with hemispherical ends, whose
overall length is the vehicle's length L, on the body x axis. Prestero (2001, table 4.1 and the
coefficient tables of ch. 4) gives L = 1.33 m, d = 0.191 m, and the centre of buoyancy (the body origin,
base_link_frd) 0.611 m aft of the nose. A capsule encloses the real hull (a Myring profile that tapers
to the nose and the tail cone), so a contact is never missed; it may report one up to a few centimetres
early at the tapered ends -- the honest side to err on for a safety check.

The clearance of the hull to an obstacle is the smallest signed distance from the capsule's axis to the
obstacle's surface, minus d/2: negative is penetration. The axis is sampled every
:data:`AXIS_SAMPLE_SPACING` metres; for the spheres, cylinders and boxes of
:class:`auv_model.world.ObstacleWorld` that under-estimates the penetration by at most
spacing² / (8 r) for an obstacle of radius r (0.03 mm at r = 2 m), so it never misses a contact deeper
than that.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auv_common.fields import spec, validate
from auv_model.world import ObstacleWorld

AXIS_SAMPLE_SPACING = 0.02  # m between the points at which the capsule's axis is checked
EXACT_WITHIN = 5.0          # m: closer than this to an obstacle the clearance is exact, farther a lower bound


@dataclass(frozen=True)
class HullSettings:
    """The capsule that stands for the REMUS 100 hull (Prestero 2001)."""

    length: float = spec(1.33, "L", "m", "overall hull length (the capsule's, ends included)",
                         minimum=0.01, maximum=100.0)
    diameter: float = spec(0.191, "d", "m", "maximum hull diameter (the capsule's)", minimum=0.001, maximum=10.0)
    nose_ahead_of_origin: float = spec(0.611, "", "m", "distance from the centre of buoyancy (the body origin) "
                                       "forward to the nose", minimum=0.0, maximum=100.0)

    def __post_init__(self) -> None:
        validate(self)
        if self.nose_ahead_of_origin > self.length:
            raise ValueError(f"'nose_ahead_of_origin' = {self.nose_ahead_of_origin:g} m is longer than the hull "
                             f"('length' = {self.length:g} m)")
        if self.diameter > self.length:
            raise ValueError(f"'diameter' = {self.diameter:g} m is larger than 'length' = {self.length:g} m")

    @property
    def radius(self) -> float:
        return 0.5 * self.diameter

    @property
    def end_centres(self) -> tuple[float, float]:
        """Body x (m, forward positive) of the bow's and the stern's hemisphere centres."""
        return self.nose_ahead_of_origin - self.radius, self.nose_ahead_of_origin - self.length + self.radius

    def axis_offsets(self) -> np.ndarray:
        """Positions along body x (m, forward positive) of the sampled axis, from the bow's to the stern's
        hemisphere centre."""
        bow, stern = self.end_centres
        count = max(2, math.ceil((bow - stern) / AXIS_SAMPLE_SPACING) + 1)
        return np.linspace(bow, stern, count)


def forward_axis(pitch: float, yaw: float) -> np.ndarray:
    """Body x in world_ned for pitch θ (nose up positive) and yaw ψ (clockwise from north), roll 0."""
    return np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), -math.sin(pitch)])


class HullCapsule:
    """The hull's capsule placed in a world of obstacles: its clearance to each of them at a pose."""

    def __init__(self, world: ObstacleWorld, hull: HullSettings | None = None) -> None:
        self.world = world
        self.hull = hull or HullSettings()
        self._offsets = self.hull.axis_offsets()
        # an obstacle is examined along the whole axis when the body origin is within EXACT_WITHIN of its
        # surface; farther away its clearance is the lower bound "origin's clearance − the axis's reach"
        self._axis_reach = max(abs(self._offsets[0]), abs(self._offsets[-1]))

    def clearances(self, position: np.ndarray, pitch: float, yaw: float,
                   time: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(clearance of the hull to each obstacle (m, negative inside), the deepest hull point per obstacle),
        the obstacles where they are at ``time`` (s; None: t = 0).

        Exact within EXACT_WITHIN of an obstacle; beyond, a lower bound (the body origin's clearance less the
        reach of the axis): cheaper, and never farther than the truth."""
        origin = np.asarray(position, dtype=float)[:3]
        n = len(self.world)
        clearances = self.world.surface_distances(origin[None, :], time)[0] - self.hull.radius if n else np.zeros(0)
        points = np.repeat(origin[None, :], n, axis=0)
        near = np.flatnonzero(clearances < self._axis_reach + EXACT_WITHIN)
        clearances -= self._axis_reach
        if near.size:
            axis = origin[None, :] + self._offsets[:, None] * forward_axis(pitch, yaw)[None, :]
            distances = self.world.surface_distances(axis, time)[:, near] - self.hull.radius
            nearest = np.argmin(distances, axis=0)
            clearances[near] = distances[nearest, np.arange(near.size)]
            points[near] = axis[nearest]
        return clearances, points

    def clearances_along(self, positions: np.ndarray, pitches: np.ndarray, yaws: np.ndarray,
                         chunk: int = 2048, times: np.ndarray | None = None) -> np.ndarray:
        """The hull's clearance to each obstacle (N × len(world), m) at each of N poses (N × 3 positions, N
        pitches, N yaws; moving obstacles where they are at the N ``times``, s): :meth:`clearances` pose by pose,
        the same floating-point operations on whole arrays (the forward axes by ``math``, as there), so the same
        bits. ``chunk`` poses are examined at a time."""
        origins = np.asarray(positions, dtype=float).reshape(-1, 3)
        times = None if times is None else np.asarray(times, dtype=float).reshape(-1)
        clearances = self.world.surface_distances(origins, times) - self.hull.radius
        near = clearances < self._axis_reach + EXACT_WITHIN
        clearances -= self._axis_reach
        rows = np.flatnonzero(near.any(axis=1))
        for start in range(0, rows.size, chunk):
            these = rows[start:start + chunk]
            forward = np.array([forward_axis(float(pitches[i]), float(yaws[i])) for i in these]).reshape(-1, 3)
            axis = origins[these, None, :] + self._offsets[None, :, None] * forward[:, None, :]
            axis_times = None if times is None else np.repeat(times[these], self._offsets.size)
            distances = self.world.surface_distances(axis.reshape(-1, 3), axis_times).reshape(
                these.size, self._offsets.size, -1) - self.hull.radius
            clearances[these] = np.where(near[these], distances.min(axis=1), clearances[these])
        return clearances


def hull_clearance(world: ObstacleWorld, position, pitch: float, yaw: float, hull: HullSettings | None = None,
                   time: float | None = None) -> float:
    """The hull's smallest clearance (m) to any obstacle of ``world`` at one pose (at ``time``, s, for moving
    obstacles); +inf without obstacles."""
    if not len(world):
        return math.inf
    return float(HullCapsule(world, hull).clearances(np.asarray(position, dtype=float), pitch, yaw, time)[0].min())
