"""What the two dynamics controllers (SMC and PID) share: the result of a step, the start-up rule and the safe
command (docs/design.md §6, §7)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from auv_model.remus100 import Remus100
from auv_model.state import Actuators

STARTUP_SPEED_FRACTION = 0.8  # start-up ends when u ≥ 0.8 u_d (docs/design.md §6 "Start-up")
STARTUP_MIN_SURGE = 0.3  # m/s, D_a uses max(u², 0.3²): at rest the fins have no authority (docs/design.md §6)


@dataclass(frozen=True)
class ControlOutput:
    """One step of a dynamics controller.

    ``commanded`` is the law's output before saturation (τ_a of (33) for the SMC, (37) for the PID);
    ``applied`` is what the actuators may receive, always finite and inside the limits. ``rejected``:
    an input or the result was not finite, and ``applied`` is the safe command (fins centred,
    propeller at trim). ``starting_up``: the start-up rule of docs/design.md §6 held this step.
    """

    commanded: Actuators
    applied: Actuators
    rejected: bool = False
    starting_up: bool = False

    def saturated(self) -> tuple[bool, bool, bool]:
        """(propeller, stern plane, rudder): did saturation change the command (docs/design.md §11 saturation rate)."""
        return (self.commanded.propeller_speed != self.applied.propeller_speed,
                self.commanded.stern_plane != self.applied.stern_plane,
                self.commanded.rudder != self.applied.rudder)


class StartupGate:
    """docs/design.md §6 start-up rule: closed from rest until u ≥ 0.8 u_d is first reached, then open for good.

    Latched, because a turn that slows the vehicle below 0.8 u_d mid-mission must not zero q_d, r_d.
    """

    def __init__(self) -> None:
        self.open = False

    def update(self, surge: float, surge_setpoint: float) -> bool:
        if not self.open and surge >= STARTUP_SPEED_FRACTION * surge_setpoint:
            self.open = True
        return self.open


def safe_command(vehicle: Remus100, surge_setpoint: float) -> Actuators:
    """Fins centred and the propeller at the trim speed n_0 for ``surge_setpoint``, inside the limits."""
    trim = vehicle.trim_propeller_speed(surge_setpoint) if math.isfinite(surge_setpoint) else 0.0
    return Actuators(trim, 0.0, 0.0).saturated(vehicle)  # a trim that overflows (±inf) clips to its limit
