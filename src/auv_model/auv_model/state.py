"""The vehicle's state and inputs, laid out once for the plant, the controllers and the messages.

State x = [ξ, η, ζ, θ, ψ, u, v, w, q, r]: the NED position in world_ned, pitch θ (positive nose up) and yaw ψ
(positive clockwise from north), then the FRD body velocities; roll is neglected (docs/design.md §1, §2).
Index the array with the names below, never with numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import astuple, dataclass

import numpy as np

from auv_model.remus100 import Remus100

NORTH, EAST, DOWN, PITCH, YAW, SURGE, SWAY, HEAVE, PITCH_RATE, YAW_RATE = range(10)
STATE_SIZE = 10
POSITION = slice(NORTH, DOWN + 1)  # [ξ, η, ζ]


@dataclass(frozen=True)
class VehicleState:
    """Pose η = [ξ, η, ζ, θ, ψ] in NED and velocity ν = [u, v, w, q, r] in the FRD body frame."""

    north: float = 0.0       # ξ, m
    east: float = 0.0        # η, m
    down: float = 0.0        # ζ, m (depth)
    pitch: float = 0.0       # θ, rad, positive nose up
    yaw: float = 0.0         # ψ, rad, positive clockwise from north
    surge: float = 0.0       # u, m/s
    sway: float = 0.0        # v, m/s
    heave: float = 0.0       # w, m/s
    pitch_rate: float = 0.0  # q, rad/s
    yaw_rate: float = 0.0    # r, rad/s

    def as_array(self) -> np.ndarray:
        return np.array(astuple(self), dtype=np.float64)

    @classmethod
    def from_sequence(cls, x: Sequence[float]) -> VehicleState:
        return cls(*(float(value) for value in x))

    def is_finite(self) -> bool:
        return all(math.isfinite(value) for value in astuple(self))


StateLike = VehicleState | Sequence[float] | np.ndarray


def state_vector(state: StateLike) -> np.ndarray:
    """The state x as a float array (ValueError if it has the wrong size)."""
    x = state.as_array() if isinstance(state, VehicleState) else np.asarray(state, dtype=np.float64)
    if x.shape != (STATE_SIZE,):
        raise ValueError(f"the vehicle state needs {STATE_SIZE} values, got shape {x.shape}")
    return x


@dataclass(frozen=True)
class Actuators:
    """Propeller speed n_p (rad/s), stern-plane angle δ_s and rudder angle δ_r (rad)."""

    propeller_speed: float = 0.0
    stern_plane: float = 0.0
    rudder: float = 0.0

    def is_finite(self) -> bool:
        # the fields by name: dataclasses.astuple deep-copies, and this runs twice per step
        return math.isfinite(self.propeller_speed) and math.isfinite(self.stern_plane) and math.isfinite(self.rudder)

    def saturated(self, vehicle: Remus100) -> Actuators:
        """Clip to the actuator limits: 0 ≤ n_p ≤ n_max, |δ_s|, |δ_r| ≤ δ_max."""
        fin = vehicle.fin_limit
        return Actuators(
            min(max(self.propeller_speed, 0.0), vehicle.max_propeller_speed),
            min(max(self.stern_plane, -fin), fin),
            min(max(self.rudder, -fin), fin),
        )
