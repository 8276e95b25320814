"""Sliding-mode control of v_a = [u, q, r] with input-saturation compensation (docs/design.md §6, eq. (31)–(36)).

The nominal model (32), v_a' = C_a v_a + G_a + D_a τ̄_a + b_a (:func:`auv_model.terms.surge_pitch_yaw_model`);
the auxiliary system (34) driven by the saturation deficit Δτ_a = τ̄_a − τ_a (33),

    λ1' = −c1 λ1 + λ2,   λ2' = −c2 λ2 + D_a Δτ_a

the sliding variables (35) and the control law (36),

    z1 = ∫(v_d − v_a) dt + λ1,   z1' = v_d − v_a + λ1',   z2 = c3 z1 + z1',   z3 = c4 z1 + z2
    τ_a = D_a⁻¹ ( (c3 + c4) z1' + v_d' − C_a v_a − G_a − c1 λ1' − c2 λ2 + (1/(2γ²) + ½ + c5) z3 )

with τ_a = [n_p|n_p|, δ_s, δ_r], so n_p = sign(τ_a,1) √|τ_a,1|. Substituting (36) into (32) gives
z3' = −(1/(2γ²) + ½ + c5) z3 − b_a: the model error b_a is the only thing that moves z3.

Option ``conditional_integration`` (on by default, our departure from (35); false: the paper's law as
written): a channel's ∫(v_d − v_a) holds while that channel's actuator is saturated and integrating would
push it further out. As written, the auxiliary system only hides the wound-up integral in λ1 while the
actuator saturates and releases it afterwards: from rest the propeller saturates for ~8 s, u overshoots by
~45 % and the propeller is then cut to 0 for seconds; with the option the overshoot is ~1 %
(test_control_core).

References: X. Yao et al., Sensors 20(3), 795, 2020, section 3.2; T. Prestero, MIT MS thesis, 2001.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from auv_common.fields import spec, validate
from auv_control.output import STARTUP_MIN_SURGE, ControlOutput, StartupGate, safe_command
from auv_model.remus100 import Remus100
from auv_model.state import PITCH_RATE, SURGE, YAW_RATE, Actuators, StateLike, state_vector
from auv_model.terms import surge_pitch_yaw_model

PITCH, YAW = 1, 2  # channels of v_a = [u, q, r] that the start-up rule holds


@dataclass(frozen=True)
class SmcGains:
    """Gains of (34)–(36), docs/design.md §8: one entry per channel of v_a = [u, q, r]
    (the paper's diagonal matrices)."""

    lambda1_decay: list[float] = spec([1.0, 1.0, 1.0], "c1", "1/s", "decay rate of λ1 in the auxiliary system (34)",
                                      minimum=1e-6, maximum=1e3)
    lambda2_decay: list[float] = spec([1.0, 1.0, 1.0], "c2", "1/s", "decay rate of λ2 in the auxiliary system (34)",
                                      minimum=1e-6, maximum=1e3)
    z2_gain: list[float] = spec([0.1, 0.1, 0.1], "c3", "1/s", "sliding variable z2 = c3 z1 + z1' (35)",
                                minimum=1e-6, maximum=1e3)
    z3_gain: list[float] = spec([0.5, 0.5, 0.5], "c4", "1/s", "sliding variable z3 = c4 z1 + z2 (35)",
                                minimum=1e-6, maximum=1e3)
    reaching_gain: list[float] = spec([1.0, 1.0, 1.0], "c5", "1/s", "feedback of z3 in the control law (36)",
                                      minimum=1e-6, maximum=1e3)
    attenuation: float = spec(0.2, "γ", "", "disturbance attenuation level; (36) adds (1/(2γ²) + ½) z3",
                              minimum=1e-3, maximum=1e3)
    conditional_integration: bool = spec(True, "", "", "anti-windup: hold a channel's ∫(v_d − v_a) while its "
                                         "actuator saturates that way (false: (35) as written)")

    def __post_init__(self) -> None:
        validate(self)
        for name in ("lambda1_decay", "lambda2_decay", "z2_gain", "z3_gain", "reaching_gain"):
            if len(getattr(self, name)) != 3:
                raise ValueError(f"'{name}' needs 3 values (u, q, r), got {len(getattr(self, name))}")

    def reaching_rate(self) -> np.ndarray:
        """1/(2γ²) + ½ + c5, the rate at which (36) drives z3 to zero (14 s⁻¹ with the paper's gains)."""
        return 1.0 / (2.0 * self.attenuation ** 2) + 0.5 + np.asarray(self.reaching_gain, dtype=float)


def _relative_expm1(x: float) -> float:
    """(eˣ − 1)/x, continuous at x = 0."""
    return math.expm1(x) / x if x != 0.0 else 1.0


class SlidingModeController:
    """SMC of [u, q, r] with the auxiliary system (34), stepped once per controller period.

    Its own states — the integral ∫(v_d − v_a) dt and λ1, λ2 — advance over ``period`` with the error
    and the saturation deficit held (zero-order hold), the auxiliary system discretised exactly.
    """

    def __init__(self, gains: SmcGains | None = None, vehicle: Remus100 | None = None, *, period: float) -> None:
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"period = {period} must be a positive number of seconds")
        self.gains = gains or SmcGains()
        self.vehicle = vehicle or Remus100()  # the nominal model: never the uncertain plant
        self.period = period
        c1, c2 = np.asarray(self.gains.lambda1_decay, float), np.asarray(self.gains.lambda2_decay, float)
        c34 = np.asarray(self.gains.z2_gain, float) + np.asarray(self.gains.z3_gain, float)
        # Exact zero-order-hold discretisation of (34), per channel:
        #   λ2⁺ = a2 λ2 + b2 f,   λ1⁺ = a1 λ1 + φ λ2 + ψ f,   f = D_a Δτ_a held over the period.
        h = period
        a1, a2 = np.exp(-c1 * h), np.exp(-c2 * h)
        b2 = -np.expm1(-c2 * h) / c2
        phi = a1 * h * np.array([_relative_expm1((a - b) * h) for a, b in zip(c1, c2, strict=True)])
        psi = (-np.expm1(-c1 * h) / c1 - phi) / c2
        # kept as Python floats, per channel (u, q, r), for the law
        self._c1, self._c2, self._c34 = c1.tolist(), c2.tolist(), c34.tolist()
        self._reaching = np.asarray(self.gains.reaching_rate(), dtype=float).tolist()
        self._a1, self._a2, self._b2 = a1.tolist(), a2.tolist(), b2.tolist()
        self._phi, self._psi = phi.tolist(), psi.tolist()
        self._last_surge_setpoint = 0.0  # for the safe command's trim when u_d itself is not finite
        self.reset()

    def reset(self) -> None:
        """Back to rest: integral and auxiliary states zero, start-up rule armed."""
        self.integral = np.zeros(3)   # ∫(v_d − v_a) dt
        self.lambda1 = np.zeros(3)    # λ1 of (34)
        self.lambda2 = np.zeros(3)    # λ2 of (34)
        self.gate = StartupGate()

    # -- the nominal model (32) --------------------------------------------------------------------
    def model_terms(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(C_a v_a, G_a, D_a diagonal) of (32) at the state x, D_a kept invertible at rest (docs/design.md §6)."""
        return surge_pitch_yaw_model(self.vehicle, x, STARTUP_MIN_SURGE)

    # -- one controller period --------------------------------------------------------------------
    def step(self, state: StateLike, setpoint: Sequence[float], setpoint_rate: Sequence[float]) -> ControlOutput:
        """τ_a by (36) for the measured ``state``, v_d = ``setpoint`` = [u_d, q_d, r_d] and
        v_d' = ``setpoint_rate`` — supplied by the guidance, never a difference of successive setpoints
        (q_d depends on the measured q, so that difference would act as derivative feedback, docs/design.md §6).
        """
        x = state_vector(state)
        v_d = np.asarray(setpoint, dtype=np.float64).reshape(3)
        v_d_rate = np.asarray(setpoint_rate, dtype=np.float64).reshape(3)
        if math.isfinite(v_d[0]):
            self._last_surge_setpoint = float(v_d[0])
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v_d)) and np.all(np.isfinite(v_d_rate))):
            return self._rejected()
        try:
            with np.errstate(all="ignore"):
                return self._law(x, v_d, v_d_rate)
        except (ArithmeticError, ValueError):  # math.sin of an overflowing angle and the like
            return self._rejected()

    def _law(self, x: np.ndarray, v_d: np.ndarray, v_d_rate: np.ndarray) -> ControlOutput:
        # Per channel (u, q, r) in Python floats: the same IEEE operations, in the same order, as on numpy
        # 3-vectors (so the same bits), without numpy's per-call overhead on three elements (~1 ms of a direct
        # run's ~7 ms per step under cProfile).
        cruising = self.gate.update(float(x[SURGE]), float(v_d[0]))
        setpoint = [float(v_d[0]), 0.0, 0.0] if not cruising else [float(value) for value in v_d]
        setpoint_rate = [0.0, 0.0, 0.0] if not cruising else [float(value) for value in v_d_rate]
        # hold q_d = r_d = 0 and v_d' = 0 until the fins have authority (docs/design.md §6 start-up)
        v_a = (float(x[SURGE]), float(x[PITCH_RATE]), float(x[YAW_RATE]))
        c_v, g, d = (array.tolist() for array in self.model_terms(x))
        c1, c2, c34, reaching = self._c1, self._c2, self._c34, self._reaching
        integral0, lambda1_0, lambda2_0 = self.integral.tolist(), self.lambda1.tolist(), self.lambda2.tolist()

        error, lambda1_rate, tau = [0.0] * 3, [0.0] * 3, [0.0] * 3
        for i in range(3):
            error[i] = setpoint[i] - v_a[i]
            rate = -c1[i] * lambda1_0[i] + lambda2_0[i]
            lambda1_rate[i] = 0.0 if (not cruising and i >= PITCH) else rate  # frozen states do not move
            z1 = integral0[i] + lambda1_0[i]
            z1_rate = error[i] + lambda1_rate[i]
            z3 = c34[i] * z1 + z1_rate                       # c4 z1 + c3 z1 + z1'
            tau[i] = (c34[i] * z1_rate + setpoint_rate[i] - c_v[i] - g[i] - c1[i] * lambda1_rate[i]
                      - c2[i] * lambda2_0[i] + reaching[i] * z3) / d[i]   # (36)

        commanded = Actuators(float(np.sign(tau[0]) * math.sqrt(abs(tau[0]))), tau[1], tau[2])
        applied = commanded.saturated(self.vehicle)
        tau_applied = (applied.propeller_speed * abs(applied.propeller_speed), applied.stern_plane, applied.rudder)
        beyond = (commanded.propeller_speed - applied.propeller_speed, commanded.stern_plane - applied.stern_plane,
                  commanded.rudder - applied.rudder)

        integral, lambda1, lambda2 = [0.0] * 3, [0.0] * 3, [0.0] * 3
        for i in range(3):
            forcing = d[i] * (tau_applied[i] - tau[i])      # D_a Δτ_a of (34)
            integral[i] = integral0[i] + self.period * error[i]
            if self.gains.conditional_integration:
                # ∂τ_i/∂∫_i = (1/(2γ²) + ½ + c5)(c3 + c4)/d_i: the step moves τ_i the way of sign(d_i)·e_i. Hold
                # ∫_i while its actuator is beyond a limit and the step would push it further out; it unwinds as
                # soon as the error turns (standard conditional integration). Compared on the actuator values,
                # not on τ: τ − τ̄ carries rounding for an unsaturated propeller
                push = float(np.sign(d[i])) * error[i]
                if (beyond[i] > 0.0 and push > 0.0) or (beyond[i] < 0.0 and push < 0.0):
                    integral[i] = integral0[i]
            lambda2[i] = self._a2[i] * lambda2_0[i] + self._b2[i] * forcing
            lambda1[i] = self._a1[i] * lambda1_0[i] + self._phi[i] * lambda2_0[i] + self._psi[i] * forcing
            if not cruising and i >= PITCH:  # freeze the pitch and yaw integrators (SMC's ∫ and λ) during start-up
                integral[i], lambda1[i], lambda2[i] = integral0[i], lambda1_0[i], lambda2_0[i]

        if not (commanded.is_finite() and all(map(math.isfinite, integral)) and all(map(math.isfinite, lambda1))
                and all(map(math.isfinite, lambda2))):
            return self._rejected()
        self.integral, self.lambda1, self.lambda2 = np.array(integral), np.array(lambda1), np.array(lambda2)
        return ControlOutput(commanded, applied, rejected=False, starting_up=not cruising)

    def _rejected(self) -> ControlOutput:
        """The safe command; the controller's states stay as they were (a bad sample must not enter ∫ or λ)."""
        safe = safe_command(self.vehicle, self._last_surge_setpoint)
        return ControlOutput(safe, safe, rejected=True, starting_up=not self.gate.open)
