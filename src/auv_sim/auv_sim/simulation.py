"""One simulated vehicle advanced command by command (the ROS-free half of the simulator node).

docs/design.md §10 lockstep: the state at t_k is published, the actuator command for t_k arrives, the plant
integrates to t_{k+1} = t_k + step_period holding that command. Every state, the initial one included,
is checked for contact between the hull and the obstacles (:mod:`auv_sim.contact`, ground truth): the
contacts that began at the latest step are in ``new_contacts``, all of them in ``contacts.contacts``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auv_common.fields import spec, validate
from auv_common.interface import NANOSECONDS
from auv_model.hull import HullSettings
from auv_model.remus100 import Remus100
from auv_model.state import Actuators, VehicleState
from auv_model.world import ObstacleWorld
from auv_sim.contact import Contact, ContactMonitor
from auv_sim.current import OceanCurrent
from auv_sim.plant import Plant
from auv_sim.uncertainty import UncertaintySchedule


@dataclass(frozen=True)
class SimulationSettings:
    """Time steps, initial state, uncertainty windows and ocean current of one run (docs/design.md §2, §8, §10)."""

    step_period: float = spec(0.02, "", "s", "command period: the dynamics controller's rate, one lockstep step",
                              minimum=1e-4, maximum=10.0)
    integration_step: float = spec(0.01, "h", "s", "fixed RK4 step; divides step_period", minimum=1e-5, maximum=1.0)
    initial_position: list[float] = spec([0.0, 0.0, 0.0], "ξ, η, ζ", "m", "start position in world_ned")
    initial_pitch: float = spec(0.0, "θ", "rad", "start pitch", minimum=-1.4, maximum=1.4)
    initial_yaw: float = spec(0.0, "ψ", "rad", "start yaw", minimum=-2 * math.pi, maximum=2 * math.pi)
    uncertainty_start: list[float] = spec([], "", "s", "start of each uncertainty window", minimum=0.0)
    uncertainty_end: list[float] = spec([], "", "s", "end of each uncertainty window", minimum=0.0)
    uncertainty_scale: list[float] = spec([], "1 + ε", "", "hydrodynamic coefficient scale in each window",
                                          minimum=0.01, maximum=100.0)
    current_velocity: list[float] = spec([0.0, 0.0, 0.0], "v_c", "m/s", "mean ocean current over ground in "
                                         "world_ned (ξ, η, ζ); the hydrodynamics act on the velocity relative to it",
                                         minimum=-5.0, maximum=5.0)
    current_time_constant: float = spec(0.0, "T_c", "s", "time constant of the current's first-order Gauss-Markov "
                                        "deviation per axis (0: a constant current)", minimum=0.0, maximum=1e6)
    current_sigma: float = spec(0.0, "σ_c", "m/s", "stationary standard deviation of that deviation (0: none)",
                                minimum=0.0, maximum=5.0)
    current_seed: int = spec(0, "", "", "seed of the current's Gauss-Markov generator", minimum=0,
                             maximum=2 ** 31 - 1)

    def __post_init__(self) -> None:
        validate(self)
        if len(self.initial_position) != 3:
            raise ValueError(f"'initial_position' needs 3 values, got {len(self.initial_position)}")
        step_ns, h_ns = round(self.step_period * NANOSECONDS), round(self.integration_step * NANOSECONDS)
        if step_ns % h_ns:
            raise ValueError(f"'integration_step' = {self.integration_step} does not divide "
                             f"'step_period' = {self.step_period}")
        self.schedule()  # raises on mismatched or overlapping windows
        if len(self.current_velocity) != 3:
            raise ValueError(f"'current_velocity' needs 3 values, got {len(self.current_velocity)}")
        self.current()  # raises on a Gauss-Markov deviation without a time constant

    def schedule(self) -> UncertaintySchedule:
        return UncertaintySchedule.from_lists(self.uncertainty_start, self.uncertainty_end, self.uncertainty_scale)

    def current(self) -> OceanCurrent:
        return OceanCurrent(self.current_velocity, self.current_time_constant, self.current_sigma,
                            self.current_seed, self.step_period)

    def initial_state(self) -> VehicleState:
        north, east, down = self.initial_position
        return VehicleState(north, east, down, self.initial_pitch, self.initial_yaw)


class DivergedError(RuntimeError):
    """The integrated state is no longer finite (the vehicle model has left its valid range)."""


class Simulation:
    """The plant, the current step t_k = k · step_period and the command held since the last valid one."""

    def __init__(self, settings: SimulationSettings, vehicle: Remus100 | None = None,
                 world: ObstacleWorld | None = None, hull: HullSettings | None = None) -> None:
        self.settings = settings
        self.plant = Plant(vehicle, settings.schedule(), settings.integration_step)
        self.step_ns = round(settings.step_period * NANOSECONDS)
        self.step_index = 0
        self.state: np.ndarray = settings.initial_state().as_array()
        self.held_command = Actuators()  # at rest: propeller stopped, fins centred
        self.rejected_commands = 0
        self.current = settings.current()  # the water's velocity at t_k, held over each step
        self.contacts = ContactMonitor(world or ObstacleWorld(), hull)
        self.new_contacts: list[Contact] = self.contacts.check(self.state, 0)

    def warm_up(self) -> None:
        """Load (or compile) the plant's kernel now, not in the first step: a node does so before it says it is
        ready; auv-launch's parameter check, which builds a Simulation only to validate, need not (~0.8 s)."""
        self.plant.advance(self.state, self.held_command, 0, self.plant.integration_step_ns)

    @property
    def time_ns(self) -> int:
        return self.step_index * self.step_ns

    @property
    def applied(self) -> Actuators:
        """The actuator values the plant is integrating with (the held command, saturated)."""
        return self.held_command.saturated(self.plant.vehicle)

    def step(self, command: Actuators | None) -> np.ndarray:
        """Integrate t_k → t_{k+1} with ``command``; a missing or non-finite one holds the last valid command."""
        if command is not None:
            if command.is_finite():
                self.held_command = command
            else:
                self.rejected_commands += 1
        water = None if self.current.still else self.current.velocity()
        state = self.plant.advance(self.state, self.held_command, self.time_ns, self.step_ns, water)
        if not np.all(np.isfinite(state)):
            raise DivergedError(f"vehicle state is no longer finite after t = {self.time_ns / NANOSECONDS:.2f} s")
        self.state = state
        self.step_index += 1
        self.current.advance()
        self.new_contacts = self.contacts.check(state, self.time_ns)
        return state
