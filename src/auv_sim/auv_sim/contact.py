"""Contact between the hull and the obstacles, step by step: the simulator's ground-truth safety check.

The hull is the capsule of :mod:`auv_model.hull`; a contact begins at the step the capsule enters an obstacle
it was not touching at the step before. Moving obstacles are where they stand at the step's time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auv_common.interface import NANOSECONDS
from auv_model.hull import HullCapsule, HullSettings
from auv_model.state import PITCH, POSITION, YAW
from auv_model.world import ObstacleWorld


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
        self.capsule = HullCapsule(world, hull)
        self.touching: set[int] = set()
        self.contacts: list[Contact] = []
        self.deepest: dict[int, float] = {}
        self.clearance = math.inf

    def check(self, state: np.ndarray, time_ns: int) -> list[Contact]:
        """The contacts that begin at this step, for the state [ξ, η, ζ, θ, ψ, ...]."""
        if not len(self.world):
            return []
        clearances, points = self.capsule.clearances(state[POSITION], float(state[PITCH]), float(state[YAW]),
                                                     time_ns / NANOSECONDS)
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
