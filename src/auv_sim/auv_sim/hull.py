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
:class:`auv_sonar.world.ObstacleWorld` that under-estimates the penetration by at most
spacing² / (8 r) for an obstacle of radius r (0.03 mm at r = 2 m), so it never misses a contact deeper
than that.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auv_common.fields import spec, validate
from auv_sonar.world import ObstacleWorld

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

    def axis_offsets(self) -> np.ndarray:
        """Positions along body x (m, forward positive) of the sampled axis, from the bow's to the stern's
        hemisphere centre."""
        bow = self.nose_ahead_of_origin - self.radius
        stern = self.nose_ahead_of_origin - self.length + self.radius
        count = max(2, math.ceil((bow - stern) / AXIS_SAMPLE_SPACING) + 1)
        return np.linspace(bow, stern, count)


def forward_axis(pitch: float, yaw: float) -> np.ndarray:
    """Body x in world_ned for pitch θ (nose up positive) and yaw ψ (clockwise from north), roll 0."""
    return np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), -math.sin(pitch)])


@dataclass(frozen=True)
class Contact:
    """The hull touching or inside one obstacle at one step."""

    obstacle: int                        # the obstacle's number, 1-based, in the world's order
    time_ns: int                         # simulation time of the step
    penetration: float                   # m, how deep the hull is inside the obstacle (> 0)
    point: tuple[float, float, float]    # the hull point deepest inside (world_ned, m)

    def describe(self) -> str:
        return (f"collision with obstacle {self.obstacle} at t = {self.time_ns / 1e9:.2f} s, "
                f"penetration {self.penetration:.3f} m")  # found at the step it begins: mm, not cm


class ContactMonitor:
    """Checks the hull against every obstacle at every step; counts contacts (a contact begins when the
    hull enters an obstacle it was not touching at the step before).

    ``check`` returns the contacts that began at this step; ``deepest`` holds, per obstacle, the deepest
    penetration seen, and ``clearance`` the hull's smallest clearance to any obstacle so far.
    """

    def __init__(self, world: ObstacleWorld, hull: HullSettings | None = None) -> None:
        self.world = world
        self.hull = hull or HullSettings()
        self._offsets = self.hull.axis_offsets()
        # an obstacle is examined along the whole axis when the body origin is within EXACT_WITHIN of its
        # surface; farther away its clearance is the lower bound "origin's clearance − the axis's reach"
        self._axis_reach = max(abs(self._offsets[0]), abs(self._offsets[-1]))
        self.touching: set[int] = set()
        self.contacts: list[Contact] = []
        self.deepest: dict[int, float] = {}
        self.clearance = math.inf

    def hull_clearances(self, position: np.ndarray, pitch: float, yaw: float) -> tuple[np.ndarray, np.ndarray]:
        """(clearance of the hull to each obstacle (m, negative inside), the deepest hull point per obstacle).

        Exact within EXACT_WITHIN of an obstacle; beyond, a lower bound (the body origin's clearance less the
        reach of the axis): cheaper, and never farther than the truth."""
        origin = np.asarray(position, dtype=float)[:3]
        n = len(self.world)
        clearances = self.world.surface_distances(origin[None, :])[0] - self.hull.radius if n else np.zeros(0)
        points = np.repeat(origin[None, :], n, axis=0)
        near = np.flatnonzero(clearances < self._axis_reach + EXACT_WITHIN)
        clearances -= self._axis_reach
        if near.size:
            axis = origin[None, :] + self._offsets[:, None] * forward_axis(pitch, yaw)[None, :]
            distances = self.world.surface_distances(axis)[:, near] - self.hull.radius
            nearest = np.argmin(distances, axis=0)
            clearances[near] = distances[nearest, np.arange(near.size)]
            points[near] = axis[nearest]
        return clearances, points

    def check(self, state: np.ndarray, time_ns: int) -> list[Contact]:
        """The contacts that begin at this step, for the state [ξ, η, ζ, θ, ψ, ...]."""
        if not len(self.world):
            return []
        clearances, points = self.hull_clearances(state[:3], float(state[3]), float(state[4]))
        self.clearance = min(self.clearance, float(clearances.min()))
        began = []
        inside = set()
        for index in np.flatnonzero(clearances < 0.0):
            number = int(index) + 1
            depth = -float(clearances[index])
            inside.add(number)
            self.deepest[number] = max(self.deepest.get(number, 0.0), depth)
            if number not in self.touching:
                began.append(Contact(number, time_ns, depth, tuple(float(v) for v in points[index])))
        self.touching = inside
        self.contacts.extend(began)
        return began


def hull_clearance(world: ObstacleWorld, position, pitch: float, yaw: float, hull: HullSettings | None = None) -> float:
    """The hull's smallest clearance (m) to any obstacle of ``world`` at one pose; +inf without obstacles."""
    if not len(world):
        return math.inf
    return float(ContactMonitor(world, hull).hull_clearances(np.asarray(position, dtype=float), pitch, yaw)[0].min())

