"""Small geometric helpers shared by the cores (roll is neglected throughout, docs/design.md §1)."""

from __future__ import annotations

import math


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
