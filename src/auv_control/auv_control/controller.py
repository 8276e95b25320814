"""One dynamics-controller period: the SMC (docs/design.md §6) or the PID baseline (docs/design.md §7),
wired as the node runs them.

This is the ROS-free half of the controller node. It chooses the law, feeds it the held guidance
setpoint, and — for the SMC with ``reference_lag`` — passes (q_d, r_d) through the MPC's inner-loop lag
(15) first (docs/design.md §6 ``mpc_reference_lag``): v_d = the lagged (q_d, r_d), v_d' = the lag's derivative, in
place of the guidance's own q_d', r_d'. The surge channel is never lagged, and u_d' = 0 (the setpoint
message carries no surge rate).

While the SMC's start-up rule holds (u < 0.8 u_d from rest, :class:`auv_control.smc.StartupGate`) the
SMC ignores q_d, r_d; the lag is kept at rest then (reset to zero every period), so that when the fins
take over the lag starts from zero like the vehicle's own q, r instead of releasing a reference it
charged while nobody followed it.

It also converts a command into the ``effort`` that /auv/actuators carries (thrust, fin moments).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from auv_common.fields import spec, validate
from auv_control.output import ControlOutput, safe_command
from auv_control.pid import AttitudeReference, PidController, PidGains
from auv_control.reference import ReferenceLag, ReferenceLagSettings
from auv_control.smc import SlidingModeController, SmcGains
from auv_model.remus100 import Remus100
from auv_model.state import Actuators, StateLike, state_vector

METHODS = ("smc", "pid")


@dataclass(frozen=True)
class ControllerSettings:
    """Which law runs, and how often."""

    method: str = spec("smc", "", "", "dynamics controller: 'smc' (sliding mode, docs/design.md §6) or 'pid' "
                       "(baseline, §7)")
    period: float = spec(0.02, "", "s", "controller period: one command per odometry (the simulator's "
                         "step_period)", minimum=1e-3, maximum=1.0)
    reference_lag: bool = spec(True, "", "", "SMC only: q_d, r_d through the MPC's lag (15) first (docs/design.md §6 "
                               "mpc_reference_lag); false for LOS+SMC")

    def __post_init__(self) -> None:
        validate(self)
        if self.method not in METHODS:
            raise ValueError(f"'method' = {self.method!r} is not one of {', '.join(METHODS)}")


@dataclass(frozen=True)
class Setpoint:
    """What the guidance hands the dynamics controller on /auv/setpoint (v_d and the fin channels' v_d')."""

    surge_speed: float = 0.0      # u_d, m/s
    pitch_rate: float = 0.0       # q_d, rad/s
    yaw_rate: float = 0.0         # r_d, rad/s
    pitch_rate_rate: float = 0.0  # q_d', rad/s²
    yaw_rate_rate: float = 0.0    # r_d', rad/s²


def actuator_efforts(vehicle: Remus100, command: Actuators, surge: float) -> tuple[float, float, float]:
    """(thrust k_p n_p|n_p| in N, stern-plane moment M_uuδs u² δ_s and rudder moment N_uuδr u² δ_r in N·m)."""
    uu = surge * surge if math.isfinite(surge) else 0.0
    n = command.propeller_speed
    return (vehicle.propeller_thrust * n * abs(n), vehicle.sternplane_pitch * uu * command.stern_plane,
            vehicle.rudder_yaw * uu * command.rudder)


class DynamicsController:
    """The SMC (optionally behind the reference lag) or the PID, stepped once per ``settings.period``."""

    def __init__(self, settings: ControllerSettings | None = None, smc_gains: SmcGains | None = None,
                 pid_gains: PidGains | None = None, lag_settings: ReferenceLagSettings | None = None,
                 vehicle: Remus100 | None = None) -> None:
        self.settings = settings or ControllerSettings()
        self.vehicle = vehicle or Remus100()  # nominal: the controllers never see the plant's uncertainty
        period = self.settings.period
        self.smc = self.pid = self.lag = None
        if self.settings.method == "smc":
            self.smc = SlidingModeController(smc_gains, self.vehicle, period=period)
            if self.settings.reference_lag:
                self.lag = ReferenceLag(lag_settings, period=period)
        else:
            self.pid = PidController(pid_gains, self.vehicle, period=period)

    @property
    def needs_attitude_reference(self) -> bool:
        """The PID steers on the LOS attitude references (/auv/attitude_reference); the SMC does not."""
        return self.pid is not None

    @property
    def starting_up(self) -> bool:
        """The start-up rule of docs/design.md §6 still holds (u has not yet reached 0.8 u_d)."""
        law = self.smc if self.smc is not None else self.pid
        return not law.gate.open

    def step(self, state: StateLike, setpoint: Setpoint, reference: AttitudeReference | None = None
             ) -> ControlOutput:
        """The command for the measured ``state`` and the held ``setpoint`` (and, for the PID, ``reference``)."""
        if self.pid is not None:
            if reference is None:
                raise ValueError("the PID needs the LOS attitude reference")
            return self.pid.step(state, setpoint.surge_speed, reference)
        if self.lag is None:
            return self.smc.step(state, (setpoint.surge_speed, setpoint.pitch_rate, setpoint.yaw_rate),
                                 (0.0, setpoint.pitch_rate_rate, setpoint.yaw_rate_rate))
        x = state_vector(state)
        if not all(math.isfinite(value) for value in x):
            # rejected by the SMC below; the lag must not advance on a step that commands nothing
            return self.smc.step(x, (setpoint.surge_speed, 0.0, 0.0), (0.0, 0.0, 0.0))
        if not self.smc.gate.open:
            self.lag.reset()
        lagged = self.lag.step(setpoint.pitch_rate, setpoint.yaw_rate)
        out = self.smc.step(x, (setpoint.surge_speed, lagged.pitch_rate, lagged.yaw_rate),
                            (0.0, lagged.pitch_acceleration, lagged.yaw_acceleration))
        if out.starting_up:
            self.lag.reset()  # the SMC held q_d = r_d = 0 this period: the lag stays at rest with it
        return out

    def safe(self, surge_setpoint: float | None) -> ControlOutput:
        """Fins centred, propeller at the trim for ``surge_setpoint`` (stopped if None); the laws' states
        do not move."""
        command = safe_command(self.vehicle, 0.0 if surge_setpoint is None else surge_setpoint)
        return ControlOutput(command, command, rejected=True, starting_up=self.starting_up)
