"""The PID baseline of LOS+PID (docs/design.md §7, eq. (37)).

    n_p = n_0 − k_pp (u − u_d) − k_ip ∫(u − u_d) dt − k_dp u'
    δ_s = σ_s [ k_ps (θ_e − θ_ed) + k_is ∫(θ_e − θ_ed) dt + k_ds (θ_e' − θ_ed') ]
    δ_r = σ_r [ k_pr (ψ_e − ψ_ed) + k_ir ∫(ψ_e − ψ_ed) dt + k_dr (ψ_e' − ψ_ed') ]

with the path-frame attitude errors (6), (7) computed here from the measured state every period,

    θ_e = θ − θ_F,   ψ_e = cos θ_F · wrap(ψ − ψ_F),   θ_e' = q,   ψ_e' = r cos θ_F / cos θ,

n_0 = the trim propeller speed for u_d (≈ 101.6 rad/s at 1 m/s; the gains act on n_p in rad/s) and u' a
backward difference of the measured u. The fin-loop signs σ_s = −sign(M_uuδs), σ_r = −sign(N_uuδr)
follow from the fin coefficients: a positive pitch (heading) error must produce a nose-down (port) moment,
M_uuδs u² δ_s < 0 (N_uuδr u² δ_r < 0). With Prestero's negative coefficients σ = +1 and (37) reads as
the paper writes it.

References: X. Yao et al., Sensors 20(3), 795, 2020, eq. (37) and Table 2; T. Prestero, MIT MS thesis, 2001.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from auv_common.fields import spec, validate
from auv_common.geometry import wrap_angle
from auv_control.output import ControlOutput, StartupGate, safe_command
from auv_model.remus100 import Remus100
from auv_model.state import PITCH, PITCH_RATE, SURGE, YAW, YAW_RATE, Actuators, StateLike, state_vector

_GAIN = {"minimum": 0.0, "maximum": 1e4}


@dataclass(frozen=True)
class PidGains:
    """Gains of (37), docs/design.md §8 (the paper's Table 2); propeller gains act on n_p in rad/s."""

    propeller_proportional: float = spec(20.0, "k_pp", "rad/s per m/s", "surge speed error gain", **_GAIN)
    propeller_integral: float = spec(3.0, "k_ip", "rad/s per m", "integral of the surge speed error", **_GAIN)
    propeller_derivative: float = spec(8.0, "k_dp", "rad/s per m/s²", "surge acceleration gain", **_GAIN)
    stern_plane_proportional: float = spec(2.0, "k_ps", "rad/rad", "pitch error gain", **_GAIN)
    stern_plane_integral: float = spec(0.1, "k_is", "1/s", "integral of the pitch error", **_GAIN)
    stern_plane_derivative: float = spec(2.0, "k_ds", "s", "pitch error rate gain", **_GAIN)
    rudder_proportional: float = spec(2.0, "k_pr", "rad/rad", "heading error gain", **_GAIN)
    rudder_integral: float = spec(0.1, "k_ir", "1/s", "integral of the heading error", **_GAIN)
    rudder_derivative: float = spec(2.0, "k_dr", "s", "heading error rate gain", **_GAIN)

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class AttitudeReference:
    """What LOS (11) hands the PID: the desired path-frame attitude errors, their rates and the leg's frame.

    θ_ed, ψ_ed are the LOS angles, θ_ed', ψ_ed' their analytic rates (the fields of the same names in
    :class:`auv_guidance.los.LosCommand`), θ_F, ψ_F the path angles (5).
    """

    pitch_reference: float = 0.0       # θ_ed, rad
    yaw_reference: float = 0.0         # ψ_ed, rad
    pitch_reference_rate: float = 0.0  # θ_ed', rad/s
    yaw_reference_rate: float = 0.0    # ψ_ed', rad/s
    path_pitch: float = 0.0            # θ_F, rad
    path_yaw: float = 0.0              # ψ_F, rad

    def is_finite(self) -> bool:
        # the fields by name, as Actuators.is_finite: dataclasses.astuple deep-copies, and this runs every step
        return (math.isfinite(self.pitch_reference) and math.isfinite(self.yaw_reference)
                and math.isfinite(self.pitch_reference_rate) and math.isfinite(self.yaw_reference_rate)
                and math.isfinite(self.path_pitch) and math.isfinite(self.path_yaw))


def _fin_sign(coefficient: float, name: str) -> float:
    """σ = −sign(coefficient): the fin angle sign that gives a negative (nose-down, nose-to-port) moment."""
    if not (math.isfinite(coefficient) and coefficient != 0.0):
        raise ValueError(f"'{name}' = {coefficient}: the fin loop needs a non-zero finite fin coefficient")
    return -math.copysign(1.0, coefficient)


class PidController:
    """(37) at the dynamics controller's period, with conditional-integration anti-windup."""

    def __init__(self, gains: PidGains | None = None, vehicle: Remus100 | None = None, *, period: float) -> None:
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"period = {period} must be a positive number of seconds")
        self.gains = gains or PidGains()
        self.vehicle = vehicle or Remus100()
        self.period = period
        self.stern_plane_sign = _fin_sign(self.vehicle.sternplane_pitch, "sternplane_pitch")  # σ_s
        self.rudder_sign = _fin_sign(self.vehicle.rudder_yaw, "rudder_yaw")                  # σ_r
        self._last_surge_setpoint = 0.0
        self.reset()

    def reset(self) -> None:
        """Back to rest: integrators zero, no previous u for the backward difference, start-up armed."""
        self.speed_integral = 0.0  # ∫(u − u_d) dt
        self.pitch_integral = 0.0  # ∫(θ_e − θ_ed) dt
        self.yaw_integral = 0.0    # ∫(ψ_e − ψ_ed) dt
        self._previous_surge: float | None = None
        self.gate = StartupGate()

    def step(self, state: StateLike, surge_setpoint: float, reference: AttitudeReference) -> ControlOutput:
        """(37) for the measured ``state``, u_d = ``surge_setpoint`` and the LOS ``reference``."""
        x = state_vector(state)
        if math.isfinite(surge_setpoint):
            self._last_surge_setpoint = float(surge_setpoint)
        if not (all(math.isfinite(value) for value in x) and math.isfinite(surge_setpoint)
                and reference.is_finite()):
            return self._rejected()
        try:
            return self._law([float(value) for value in x], float(surge_setpoint), reference)
        except (ArithmeticError, ValueError):  # an overflow or a zero cos θ: never an exception, never a NaN
            return self._rejected()

    def _law(self, x: list[float], u_d: float, ref: AttitudeReference) -> ControlOutput:
        g, h = self.gains, self.period
        theta, psi, u, q, r = x[PITCH], x[YAW], x[SURGE], x[PITCH_RATE], x[YAW_RATE]
        cruising = self.gate.update(u, u_d)

        # path-frame errors (6), (7), from the measured state at this period's rate
        cos_path_pitch = math.cos(ref.path_pitch)
        pitch_error = (theta - ref.path_pitch) - ref.pitch_reference
        yaw_error = cos_path_pitch * wrap_angle(psi - ref.path_yaw) - ref.yaw_reference
        pitch_error_rate = q - ref.pitch_reference_rate
        yaw_error_rate = r * cos_path_pitch / math.cos(theta) - ref.yaw_reference_rate

        speed_error = u - u_d
        acceleration = 0.0 if self._previous_surge is None else (u - self._previous_surge) / h  # backward u'
        trim = self.vehicle.trim_propeller_speed(u_d)  # n_0
        propeller = (trim - g.propeller_proportional * speed_error - g.propeller_integral * self.speed_integral
                     - g.propeller_derivative * acceleration)
        stern_plane = self.stern_plane_sign * (g.stern_plane_proportional * pitch_error
                                               + g.stern_plane_integral * self.pitch_integral
                                               + g.stern_plane_derivative * pitch_error_rate)
        rudder = self.rudder_sign * (g.rudder_proportional * yaw_error + g.rudder_integral * self.yaw_integral
                                     + g.rudder_derivative * yaw_error_rate)
        commanded = Actuators(propeller, stern_plane, rudder)
        applied = commanded.saturated(self.vehicle)
        if not commanded.is_finite():
            return self._rejected()

        # anti-windup by conditional integration: an integrator holds while its output is saturated and
        # integrating would push it further out (so that it still unwinds as soon as the error turns)
        fin = self.vehicle.fin_limit
        speed_integral = self._integrate(self.speed_integral, speed_error, -g.propeller_integral,
                                         propeller, 0.0, self.vehicle.max_propeller_speed)
        pitch_integral, yaw_integral = self.pitch_integral, self.yaw_integral
        if cruising:  # the start-up rule (docs/design.md §6): fin integrators held until u ≥ 0.8 u_d
            pitch_integral = self._integrate(pitch_integral, pitch_error, self.stern_plane_sign
                                             * g.stern_plane_integral, stern_plane, -fin, fin)
            yaw_integral = self._integrate(yaw_integral, yaw_error, self.rudder_sign * g.rudder_integral,
                                           rudder, -fin, fin)
        if not all(math.isfinite(value) for value in (speed_integral, pitch_integral, yaw_integral)):
            return self._rejected()
        self.speed_integral, self.pitch_integral, self.yaw_integral = speed_integral, pitch_integral, yaw_integral
        self._previous_surge = u
        return ControlOutput(commanded, applied, rejected=False, starting_up=not cruising)

    def _integrate(self, integral: float, error: float, output_gain: float, output: float,
                   lower: float, upper: float) -> float:
        """integral + h·error, unless ``output`` is beyond a limit and the step would move it further out."""
        push = output_gain * error  # sign of the change this step makes to the output
        if (output > upper and push > 0.0) or (output < lower and push < 0.0):
            return integral
        return integral + self.period * error

    def _rejected(self) -> ControlOutput:
        """The safe command; integrators and the previous u stay as they were."""
        safe = safe_command(self.vehicle, self._last_surge_setpoint)
        return ControlOutput(safe, safe, rejected=True, starting_up=not self.gate.open)
