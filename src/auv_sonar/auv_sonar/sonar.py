"""Ray casting of the forward-looking sonar's beam fan (docs/design.md §5).

Beam c = 1 … s points at α_c = (c − (s + 1)/2) Δψ_b from the bow, Δψ_b = field_of_view / (s − 1), in the plane
of the vehicle's bow and starboard axes: mounted on the hull (``mount: body``, the default), the fan pitches with
the vehicle, and on a dive it looks down the path; levelled (``mount: level``, the paper's example), it lies in
the horizontal plane at the vehicle's depth whatever the pitch. A level fan, or a body-mounted one at zero
pitch, is cast in that plane against each obstacle's slice (the arithmetic of every scan so far); a pitched one in
three dimensions. Each beam returns the range to its first hit, +inf for no return within ``range_max`` (REP 117;
the paper's ρ_c = 0) and −inf for a hit closer than ``range_min`` (the vehicle touching or inside an obstacle).
Optional, off by default and seeded: Gaussian range noise and beam dropouts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auv_common.fields import spec, validate
from auv_common.geometry import fan_directions
from auv_model.world import ObstacleWorld

# A beam that grazes a circle within this fraction of the squared distance still counts as a hit.
_GRAZING = 1e-9
MOUNTS = ("body", "level")


def _sphere_hits_3d(origin: np.ndarray, directions: np.ndarray, centers: np.ndarray, radii: np.ndarray
                    ) -> np.ndarray:
    """Nearest hit (beams × spheres) of unit rays on spheres in three dimensions: inf for none, −inf from inside."""
    offset = origin[None, :] - centers                                       # (n, 3)
    b = directions @ offset.T                                                # (beams, n): d · (o − c)
    c = np.einsum("ij,ij->i", offset, offset) - radii * radii                # (n,)
    discriminant = b * b - c[None, :]
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(discriminant)
    out = np.where((discriminant >= 0.0) & (t >= 0.0), t, np.inf)
    return np.where((c <= 0.0)[None, :], -np.inf, out)


def _cylinder_hits_3d(origin: np.ndarray, directions: np.ndarray, centers: np.ndarray, radii: np.ndarray,
                      tops: np.ndarray, bottoms: np.ndarray) -> np.ndarray:
    """Nearest hit (beams × cylinders) of unit rays on vertical cylinders of finite depth (their sides and their
    flat ends): inf for none, −inf from inside."""
    dx, dy, dz = directions[:, 0:1], directions[:, 1:2], directions[:, 2:3]
    ox, oy = origin[0] - centers[None, :, 0], origin[1] - centers[None, :, 1]
    a = dx * dx + dy * dy
    b = dx * ox + dy * oy
    c = ox * ox + oy * oy - radii[None, :] ** 2
    discriminant = b * b - a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        t_side = (-b - np.sqrt(discriminant)) / a
        z_side = origin[2] + t_side * dz
        side = (discriminant >= 0.0) & (a > 0.0) & (t_side >= 0.0) & (z_side >= tops) & (z_side <= bottoms)
        best = np.where(side, t_side, np.inf)
        for cap in (tops, bottoms):
            t_cap = (cap[None, :] - origin[2]) / dz
            px, py = ox + t_cap * dx, oy + t_cap * dy
            on = np.isfinite(t_cap) & (t_cap >= 0.0) & (px * px + py * py <= radii[None, :] ** 2)
            best = np.minimum(best, np.where(on, t_cap, np.inf))
    inside = (c[0] <= 0.0) & (tops <= origin[2]) & (origin[2] <= bottoms)
    return np.where(inside[None, :], -np.inf, best)


def _box_hits_3d(origin: np.ndarray, directions: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """The slab test in three dimensions (beams × boxes): the nearest non-negative hit, inf for none, −inf inside."""
    return _rectangle_hits(origin, directions, lower, upper)


@dataclass(frozen=True)
class SonarSettings:
    """The paper's sonar: 61 beams over 180°, 100 m, a scan every 0.5 s."""

    beams: int = spec(61, "s", "", "number of beams", minimum=2, maximum=10000)
    field_of_view: float = spec(math.pi, "", "rad", "angle between the outermost beams", minimum=1e-3,
                                maximum=2 * math.pi)
    range_min: float = spec(0.1, "", "m", "closest measurable range; closer hits read −inf", minimum=1e-6,
                            maximum=1e3)
    range_max: float = spec(100.0, "", "m", "maximum range; no return reads +inf", minimum=1e-3, maximum=1e5)
    scan_period: float = spec(0.5, "", "s", "time between scans", minimum=1e-3, maximum=3600.0)
    range_noise: float = spec(0.0, "σ", "m", "standard deviation of Gaussian range noise (0: off)", minimum=0.0,
                              maximum=100.0)
    dropout_probability: float = spec(0.0, "", "", "probability that a returning beam reads no return",
                                      minimum=0.0, maximum=1.0)
    seed: int = spec(0, "", "", "seed of the noise and dropout generator", minimum=0, maximum=2**31 - 1)
    mount: str = spec("body", "", "", "'body': the fan is fixed to the hull and pitches with it (a forward-looking "
                      "sonar in the nose); 'level': it stays in the horizontal plane at the vehicle's depth")

    def __post_init__(self) -> None:
        validate(self)
        if self.range_min >= self.range_max:
            raise ValueError(f"'range_min' = {self.range_min} must be below 'range_max' = {self.range_max}")
        if self.mount not in MOUNTS:
            raise ValueError(f"'mount' = {self.mount!r} is not one of {', '.join(MOUNTS)}")

    @property
    def beam_spacing(self) -> float:
        """Δψ_b (rad)."""
        return self.field_of_view / (self.beams - 1)

    def beam_angles(self) -> np.ndarray:
        """Beam directions relative to the heading, from −fov/2 (port) to +fov/2 (starboard)."""
        return (np.arange(self.beams) - (self.beams - 1) / 2.0) * self.beam_spacing


def _circle_hits(origin: np.ndarray, yaw: float, relative_angles: np.ndarray, spacing: float,
                 centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Nearest hit distance of every beam over all circles: ≥ 0, +inf for none, −inf on every beam from
    inside or on one (touching, as for a box).

    Only the beams inside each circle's angular silhouette (bearing ± asin(r/d), one beam of margin) are
    cast against it, so the cost grows with the beam-circle pairs that can hit, not beams × circles.
    """
    beams = len(relative_angles)
    offset = centers - origin                                   # (n, 2)
    distance = np.hypot(offset[:, 0], offset[:, 1])
    if np.any(distance <= radii):
        return np.full(beams, -np.inf)
    bearing = np.arctan2(offset[:, 1], offset[:, 0]) - yaw
    bearing = (bearing + np.pi) % (2.0 * np.pi) - np.pi
    half = np.arcsin(np.minimum(radii / np.maximum(distance, 1e-12), 1.0))
    first_angle = relative_angles[0]
    circle_ids, beam_ids = [], []
    for shift in (-2.0 * np.pi, 0.0, 2.0 * np.pi):              # silhouettes that straddle ±π
        low = np.ceil((bearing + shift - half - first_angle) / spacing).astype(np.int64) - 1
        high = np.floor((bearing + shift + half - first_angle) / spacing).astype(np.int64) + 1
        low, high = np.maximum(low, 0), np.minimum(high, beams - 1)
        count = np.maximum(high - low + 1, 0)
        if not count.any():
            continue
        ids = np.repeat(np.arange(len(radii)), count)
        starts = np.repeat(low - np.concatenate(([0], np.cumsum(count)[:-1])), count)
        circle_ids.append(ids)
        beam_ids.append(starts + np.arange(count.sum()))
    ranges = np.full(beams, np.inf)
    if not circle_ids:
        return ranges
    circle, beam = np.concatenate(circle_ids), np.concatenate(beam_ids)
    angle = yaw + relative_angles[beam]
    b = -(np.cos(angle) * offset[circle, 0] + np.sin(angle) * offset[circle, 1])   # d · (o − c)
    c = distance[circle] ** 2 - radii[circle] ** 2
    discriminant = b * b - c
    # a beam that grazes a circle (tangent, up to rounding) still returns its tangent point
    discriminant[(discriminant < 0.0) & (discriminant > -_GRAZING * distance[circle] ** 2)] = 0.0
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(discriminant)                          # NaN where the beam misses
    hit = t >= 0.0
    np.minimum.at(ranges, beam[hit], t[hit])
    return ranges


def _rectangle_hits(origin: np.ndarray, directions: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Slab test: nearest non-negative hit of every beam on every axis-aligned rectangle; inf for none."""
    safe = np.where(np.abs(directions) < 1e-15, 1e-15, directions)
    inverse = 1.0 / safe                                                 # (beams, 2)
    t1 = (lower[None, :, :] - origin) * inverse[:, None, :]              # (beams, n, 2)
    t2 = (upper[None, :, :] - origin) * inverse[:, None, :]
    t_near = np.minimum(t1, t2).max(axis=2)
    t_far = np.maximum(t1, t2).min(axis=2)
    inside = np.all((lower <= origin) & (origin <= upper), axis=1)
    hit = (t_far >= np.maximum(t_near, 0.0))
    out = np.where(hit & (t_near >= 0.0), t_near, np.inf)
    return np.where(inside[None, :], -np.inf, out)


class Sonar:
    """The beam fan and its optional noise; ``scan`` is a pure function of pose and world but for noise."""

    def __init__(self, settings: SonarSettings | None = None) -> None:
        self.settings = settings or SonarSettings()
        self.relative_angles = self.settings.beam_angles()
        self._rng = np.random.default_rng(self.settings.seed)

    def pitched(self, pitch: float) -> bool:
        """Whether a scan at ``pitch`` is cast in three dimensions (a body-mounted fan, pitched)."""
        return self.settings.mount == "body" and pitch != 0.0

    def scan(self, world: ObstacleWorld, north: float, east: float, depth: float, yaw: float,
             pitch: float = 0.0) -> np.ndarray:
        """Ranges of the fan from (ξ, η) at depth ζ with heading ψ and pitch θ: first hit, +inf none, −inf too
        close."""
        s = self.settings
        if self.pitched(pitch):
            return self._finish(self._cast_3d(world, np.array([north, east, depth]), yaw, pitch))
        angles = yaw + self.relative_angles
        directions = np.column_stack((np.cos(angles), np.sin(angles)))
        origin = np.array([north, east])
        ranges = np.full(s.beams, np.inf)
        centers, radii = world.circles_at_depth(depth)
        near = np.hypot(centers[:, 0] - north, centers[:, 1] - east) - radii <= s.range_max
        if np.any(near):
            ranges = np.minimum(ranges, _circle_hits(origin, yaw, self.relative_angles, s.beam_spacing,
                                                     centers[near], radii[near]))
        lower, upper = world.rectangles_at_depth(depth)
        if lower.size:
            ranges = np.minimum(ranges, _rectangle_hits(origin, directions, lower, upper).min(axis=1))
        return self._finish(ranges)

    def _finish(self, ranges: np.ndarray) -> np.ndarray:
        s = self.settings
        ranges[(ranges >= 0.0) & (ranges < s.range_min)] = -np.inf
        ranges[ranges > s.range_max] = np.inf
        if s.range_noise > 0.0 or s.dropout_probability > 0.0:
            ranges = self._corrupt(ranges)
        return ranges

    def _cast_3d(self, world: ObstacleWorld, origin: np.ndarray, yaw: float, pitch: float) -> np.ndarray:
        """The pitched fan against every obstacle in three dimensions (those within range_max of the vehicle)."""
        directions = fan_directions(yaw, pitch, self.relative_angles)
        ranges = np.full(len(directions), np.inf)
        reach = self.settings.range_max
        a = world.arrays()
        centers, radii = a["sphere_centers"], a["sphere_radii"]
        near = np.linalg.norm(centers - origin, axis=1) - radii <= reach
        if np.any(near):
            ranges = np.minimum(ranges, _sphere_hits_3d(origin, directions, centers[near], radii[near]).min(axis=1))
        centers, radii = a["cylinder_centers"], a["cylinder_radii"]
        near = np.hypot(centers[:, 0] - origin[0], centers[:, 1] - origin[1]) - radii <= reach
        if np.any(near):
            ranges = np.minimum(ranges, _cylinder_hits_3d(origin, directions, centers[near], radii[near],
                                                          a["cylinder_top"][near], a["cylinder_bottom"][near]
                                                          ).min(axis=1))
        if len(a["box_lower"]):
            ranges = np.minimum(ranges, _box_hits_3d(origin, directions, a["box_lower"], a["box_upper"]).min(axis=1))
        return ranges

    def _corrupt(self, ranges: np.ndarray) -> np.ndarray:
        s = self.settings
        returning = np.isfinite(ranges)
        noisy = ranges + self._rng.normal(0.0, s.range_noise, ranges.shape) if s.range_noise > 0.0 else ranges
        noisy = np.where(returning, np.clip(noisy, s.range_min, s.range_max), ranges)
        if s.dropout_probability > 0.0:
            dropped = returning & (self._rng.random(ranges.shape) < s.dropout_probability)
            noisy = np.where(dropped, np.inf, noisy)
        return noisy


class ScanSchedule:
    """When a scan is due, from the odometry stamps alone (sim-time timers skip periods on /clock jumps).

    A scan is due at the first stamp at or after the next multiple of the scan period, and is stamped
    with that odometry's time; in lockstep at 0.02 s steps that is exactly the 0.5 s grid.
    """

    def __init__(self, period_ns: int) -> None:
        self.period_ns = period_ns
        self.next_due_ns = 0

    def due(self, t_ns: int) -> bool:
        if t_ns < self.next_due_ns:
            return False
        self.next_due_ns = (t_ns // self.period_ns + 1) * self.period_ns
        return True
