"""Waypoint path, leg switching and the path-frame error model (docs/design.md §3, paper eqs. (5)–(9)).

The path is the polyline through waypoints p_1 … p_N (world_ned). The active leg L_k runs from p_k to
p_{k+1}; the vehicle always starts on L_1. The leg switches when the vehicle enters the sphere of
acceptance (radius R_k) around p_{k+1}, or when its along-track distance passes the leg's length, so
that a vehicle pushed off the path by an obstacle still advances. The mission ends when the last
waypoint is accepted.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from auv_common.geometry import wrap_angle


@dataclass(frozen=True)
class Leg:
    """One straight leg p_k → p_{k+1} and its path frame {F}."""

    index: int               # k, 1-based as in the paper (leg 1 runs from waypoint 1 to waypoint 2)
    start: np.ndarray        # p_k (ξ, η, ζ)
    end: np.ndarray          # p_{k+1}
    path_yaw: float          # ψ_F, eq. (5)
    path_pitch: float        # θ_F, eq. (5); positive when the leg climbs
    rotation: np.ndarray     # R_IF, eq. (8): world_ned -> path frame
    length: float

    @property
    def rotation_rows(self) -> tuple[tuple[float, float, float], ...]:
        return self._rows

    @property
    def cos_path_pitch(self) -> float:
        return self._cos_pitch

    def __post_init__(self) -> None:
        # the hot path reads these as plain floats
        object.__setattr__(self, "_rows", tuple(tuple(float(v) for v in row) for row in self.rotation))
        object.__setattr__(self, "_cos_pitch", math.cos(self.path_pitch))
        object.__setattr__(self, "start_point", tuple(float(v) for v in self.start))
        object.__setattr__(self, "end_point", tuple(float(v) for v in self.end))

    @classmethod
    def between(cls, index: int, start: Sequence[float], end: Sequence[float]) -> Leg:
        p, q = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
        d_north, d_east, d_down = q - p
        length = float(np.linalg.norm(q - p))
        if length <= 0.0:
            raise ValueError(f"leg {index} has zero length (waypoints {index} and {index + 1} coincide)")
        psi_f = math.atan2(d_east, d_north)
        theta_f = math.atan2(-d_down, math.hypot(d_north, d_east))
        cp, sp, ct, st = math.cos(psi_f), math.sin(psi_f), math.cos(theta_f), math.sin(theta_f)
        rotation = np.array([[cp * ct, sp * ct, -st],
                             [-sp, cp, 0.0],
                             [cp * st, sp * st, ct]])
        return cls(index, p, q, psi_f, theta_f, rotation, length)


@dataclass(frozen=True)
class PathErrors:
    """The vehicle in the active leg's frame: P_e = (x_e, y_e, z_e), eq. (8), and (θ_e, ψ_e), eq. (6).

    y_e (cross-track) is positive to the right of the path, z_e (vertical) positive below it.
    """

    along_track: float       # x_e
    cross_track: float       # y_e
    vertical: float          # z_e
    pitch: float             # θ_e = θ − θ_F
    yaw: float               # ψ_e = cos θ_F · wrap(ψ − ψ_F)


def path_errors(leg: Leg, position: Sequence[float], pitch: float, yaw: float) -> PathErrors:
    """Eqs. (6) and (8). Plain float arithmetic: it runs every guidance step."""
    start = leg.start_point
    d = (float(position[0]) - start[0], float(position[1]) - start[1], float(position[2]) - start[2])
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = leg.rotation_rows
    return PathErrors(r00 * d[0] + r01 * d[1] + r02 * d[2], r10 * d[0] + r11 * d[1] + r12 * d[2],
                      r20 * d[0] + r21 * d[1] + r22 * d[2], pitch - leg.path_pitch,
                      leg.cos_path_pitch * wrap_angle(yaw - leg.path_yaw))


def error_rates(errors: PathErrors, surge: float, sway: float, heave: float) -> tuple[float, float]:
    """(y_e', z_e') of the error model (9) with the measured body velocities u, v, w."""
    s_psi, c_psi = math.sin(errors.yaw), math.cos(errors.yaw)
    s_theta, c_theta = math.sin(errors.pitch), math.cos(errors.pitch)
    cross_rate = surge * s_psi * c_theta + sway * c_psi + heave * s_psi * s_theta
    vertical_rate = -surge * s_theta + heave * c_theta
    return cross_rate, vertical_rate


class WaypointPath:
    """The legs of a waypoint list and the active-leg bookkeeping."""

    def __init__(self, waypoints: Sequence[Sequence[float]], acceptance_radius: float) -> None:
        points = np.asarray(waypoints, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2:
            raise ValueError(f"a path needs at least two 3-D waypoints, got shape {points.shape}")
        if not np.all(np.isfinite(points)):
            raise ValueError("a waypoint holds a non-finite coordinate")
        if not acceptance_radius > 0.0:
            raise ValueError(f"acceptance radius R_k = {acceptance_radius} must be positive")
        self.waypoints = points
        self.acceptance_radius = acceptance_radius
        self.legs = [Leg.between(k + 1, points[k], points[k + 1]) for k in range(len(points) - 1)]
        self.active = 0              # index into self.legs
        self.complete = False

    @property
    def leg(self) -> Leg:
        return self.legs[self.active]

    def update(self, position: Sequence[float]) -> bool:
        """Advance past every waypoint the vehicle has reached; True if the leg changed.

        A waypoint p_{k+1} is reached inside its acceptance sphere, or once the along-track distance
        x_e passes the leg's length. Accepting the last waypoint completes the mission.
        """
        north, east, down = (float(v) for v in position)
        switched = False
        while not self.complete:
            leg = self.leg
            end, start, (r00, r01, r02) = leg.end_point, leg.start_point, leg.rotation_rows[0]
            inside = math.dist((north, east, down), end) <= self.acceptance_radius
            passed = r00 * (north - start[0]) + r01 * (east - start[1]) + r02 * (down - start[2]) >= leg.length
            if not (inside or passed):
                break
            if self.active == len(self.legs) - 1:
                self.complete = True
            else:
                self.active += 1
                switched = True
        return switched
