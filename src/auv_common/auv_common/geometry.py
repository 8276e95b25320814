"""Small geometric helpers shared by the cores (roll is neglected throughout, docs/design.md §1)."""

from __future__ import annotations

import math

import numpy as np


def wrap_angle(angle: float) -> float:
    """The angle in [−π, π)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def quaternion_from_pitch_yaw(pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the ZYX rotation with roll 0, pitch θ and yaw ψ (body FRD to world NED)."""
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (-sp * sy, sp * cy, cp * sy, cp * cy)


def pitch_yaw_from_quaternion(x: float, y: float, z: float, w: float) -> tuple[float, float]:
    """(θ, ψ) of a ZYX rotation, assuming it has no roll."""
    sin_pitch = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
    pitch = math.asin(sin_pitch)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return pitch, yaw


def fan_directions(yaw: float, pitch: float, relative_angles: np.ndarray) -> np.ndarray:
    """Unit vectors (beams × 3, world_ned) of a sonar fan in the plane of a vehicle's bow and starboard axes, at
    ``yaw`` ψ and ``pitch`` θ (roll 0), each beam α from the bow: cos α x_b + sin α y_b with
    x_b = (cos θ cos ψ, cos θ sin ψ, −sin θ), y_b = (−sin ψ, cos ψ, 0) (docs/design.md §5, a body-mounted fan)."""
    cos_a, sin_a = np.cos(relative_angles), np.sin(relative_angles)
    cos_t, sin_t, cos_p, sin_p = math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    return np.column_stack((cos_a * cos_t * cos_p - sin_a * sin_p, cos_a * cos_t * sin_p + sin_a * cos_p,
                            -cos_a * sin_t))
