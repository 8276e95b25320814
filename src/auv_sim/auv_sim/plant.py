"""The 5-DOF REMUS 100 plant: Prestero's model with roll neglected (docs/design.md §1, §2).

State x = [ξ, η, ζ, θ, ψ, u, v, w, q, r] of :mod:`auv_model.state` (NED position, pitch, yaw; FRD body
velocities), the actuator inputs held constant over a command period (zero-order hold), fixed-step RK4 at 0.01 s.

The right-hand side and the RK4 loop are compiled with numba when it is installed (a 600 s run takes
tens of milliseconds instead of about 1.5 s); the same source runs interpreted without it.
"""

from __future__ import annotations

import math

import numpy as np

from auv_common.interface import NANOSECONDS
from auv_common.jit import njit
from auv_model.remus100 import Remus100
from auv_model.state import (
    DOWN,
    EAST,
    HEAVE,
    NORTH,
    PITCH,
    PITCH_RATE,
    STATE_SIZE,
    SURGE,
    SWAY,
    YAW,
    YAW_RATE,
    Actuators,
)
from auv_model.terms import mass_matrix
from auv_sim.uncertainty import UncertaintySchedule

# Layout of the packed coefficient vector that the compiled right-hand side reads.
(_M22, _M33, _X_UU, _K_P, _X_QQ, _X_RR,
 _Y_UR, _Y_UV, _Y_VV, _Y_RR, _Y_DR, _MZG,
 _Z_UQ, _Z_UW, _Z_WW, _Z_QQ, _Z_DS,
 _M_UW, _M_UQ, _M_QQ, _M_WW, _M_DS, _ZGW,
 _N_UV, _N_UR, _N_RR, _N_VV, _N_DR, _MINV) = range(29)
PACKED_SIZE = _MINV + 25


def pack_coefficients(p: Remus100) -> np.ndarray:
    """The plant's coefficients as one float vector, M⁻¹ appended row by row.

    The combined coefficients fold the Munk terms in (docs/design.md §2): the sway u·r term −m11 + Y_urf is
    Y_ur − m, the heave u·q term m11 + Z_uqf is Z_uq + m, the pitch u·w term (m33 − m11) + M_uwl is
    M_uw and the yaw u·v term (m11 − m22) + N_uvl is N_uv.
    """
    c = np.zeros(PACKED_SIZE)
    c[_M22], c[_M33] = p.m22, p.m33
    c[_X_UU], c[_K_P] = p.surge_drag, p.propeller_thrust
    c[_X_QQ], c[_X_RR] = p.surge_from_pitch_rate, p.surge_from_yaw_rate
    c[_Y_UR], c[_Y_UV], c[_Y_VV] = p.sway_from_surge_yaw - p.mass, p.sway_lift, p.sway_crossflow
    c[_Y_RR], c[_Y_DR], c[_MZG] = p.sway_from_yaw_rate, p.rudder_sway, p.mass * p.cg_below_cb
    c[_Z_UQ], c[_Z_UW], c[_Z_WW] = p.heave_from_surge_pitch + p.mass, p.heave_lift, p.heave_crossflow
    c[_Z_QQ], c[_Z_DS] = p.heave_from_pitch_rate, p.sternplane_heave
    c[_M_UW], c[_M_UQ], c[_M_QQ] = p.pitch_from_surge_heave, p.pitch_damping, p.pitch_crossflow
    c[_M_WW], c[_M_DS], c[_ZGW] = p.pitch_from_heave, p.sternplane_pitch, p.cg_below_cb * p.weight
    c[_N_UV], c[_N_UR], c[_N_RR] = p.yaw_from_surge_sway, p.yaw_damping, p.yaw_crossflow
    c[_N_VV], c[_N_DR] = p.yaw_from_sway, p.rudder_yaw
    c[_MINV:] = np.linalg.inv(mass_matrix(p)).ravel()
    return c


@njit(cache=True)
def derivatives_into(x, n_p, delta_s, delta_r, c, current, out):  # pragma: no cover - compiled
    """x' = f(x, n_p, δ_s, δ_r): kinematics (1) and M ν' = F (docs/design.md §2), written into ``out``.

    The inputs are the *applied* (saturated) actuator values. ``current``: the water's velocity over ground in
    world_ned (m/s, 3), held over the call. The state's ν is the velocity over ground; the forces act on the
    velocity relative to the water, ν_r = ν − ν_c with ν_c = Rᵀ v_c (Fossen 2011, §10.3: for an irrotational
    current constant in world_ned, M ν_r' + C(ν_r) ν_r + D(ν_r) ν_r + g = τ), and ν' = ν_r' + ν_c' with
    ν_c' = −ω × ν_c, ω = (0, q, r) (roll neglected). Without a current the arithmetic is that of ν alone, bit for
    bit.
    """
    theta, psi = x[PITCH], x[YAW]
    u, v, w, q, r = x[SURGE], x[SWAY], x[HEAVE], x[PITCH_RATE], x[YAW_RATE]
    cth, sth, cps, sps = math.cos(theta), math.sin(theta), math.cos(psi), math.sin(psi)
    flowing = current[0] != 0.0 or current[1] != 0.0 or current[2] != 0.0
    u_c = v_c = w_c = 0.0
    if flowing:  # ν_c = Rᵀ v_c, R = R_z(ψ) R_y(θ)
        u_c = cps * cth * current[0] + sps * cth * current[1] - sth * current[2]
        v_c = -sps * current[0] + cps * current[1]
        w_c = cps * sth * current[0] + sps * sth * current[1] + cth * current[2]
        u, v, w = u - u_c, v - v_c, w - w_c  # the hydrodynamics see the relative velocity
    uu = u * u
    mzg = c[_MZG]
    fx = (c[_M22] * v * r - c[_M33] * w * q + c[_X_UU] * u * abs(u) + c[_K_P] * n_p * abs(n_p)
          + c[_X_QQ] * q * q + c[_X_RR] * r * r)
    fy = (c[_Y_UR] * u * r + c[_Y_UV] * u * v + c[_Y_VV] * v * abs(v) + c[_Y_RR] * r * abs(r)
          + c[_Y_DR] * uu * delta_r - mzg * q * r)
    fz = (c[_Z_UQ] * u * q + c[_Z_UW] * u * w + c[_Z_WW] * w * abs(w) + c[_Z_QQ] * q * abs(q)
          + c[_Z_DS] * uu * delta_s + mzg * q * q)
    fm = (c[_M_UW] * u * w + c[_M_UQ] * u * q + c[_M_QQ] * q * abs(q) + c[_M_WW] * w * abs(w)
          + c[_M_DS] * uu * delta_s - c[_ZGW] * sth + mzg * (v * r - w * q))
    fn = (c[_N_UV] * u * v + c[_N_UR] * u * r + c[_N_RR] * r * abs(r) + c[_N_VV] * v * abs(v)
          + c[_N_DR] * uu * delta_r)
    u, v, w = x[SURGE], x[SWAY], x[HEAVE]  # the kinematics move the vehicle over ground
    out[NORTH] = u * cps * cth - v * sps + w * cps * sth
    out[EAST] = u * sps * cth + v * cps + w * sps * sth
    out[DOWN] = -u * sth + w * cth
    out[PITCH] = q
    out[YAW] = r / cth
    for i in range(5):
        k = _MINV + 5 * i
        out[SURGE + i] = c[k] * fx + c[k + 1] * fy + c[k + 2] * fz + c[k + 3] * fm + c[k + 4] * fn
    if flowing:  # ν' = ν_r' + ν_c', ν_c' = −ω × ν_c
        out[SURGE] += r * v_c - q * w_c
        out[SWAY] -= r * u_c
        out[HEAVE] += q * u_c


@njit(cache=True)
def rk4_advance(x, n_p, delta_s, delta_r, c, current, h, steps):  # pragma: no cover - compiled
    """``steps`` classical Runge-Kutta steps of length ``h`` with the inputs and the current held; returns a new
    state."""
    k1 = np.empty(STATE_SIZE)
    k2 = np.empty(STATE_SIZE)
    k3 = np.empty(STATE_SIZE)
    k4 = np.empty(STATE_SIZE)
    y = np.empty(STATE_SIZE)
    x = x.copy()
    half, sixth = 0.5 * h, h / 6.0
    for _ in range(steps):
        derivatives_into(x, n_p, delta_s, delta_r, c, current, k1)
        for i in range(STATE_SIZE):
            y[i] = x[i] + half * k1[i]
        derivatives_into(y, n_p, delta_s, delta_r, c, current, k2)
        for i in range(STATE_SIZE):
            y[i] = x[i] + half * k2[i]
        derivatives_into(y, n_p, delta_s, delta_r, c, current, k3)
        for i in range(STATE_SIZE):
            y[i] = x[i] + h * k3[i]
        derivatives_into(y, n_p, delta_s, delta_r, c, current, k4)
        for i in range(STATE_SIZE):
            x[i] += sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return x


NO_CURRENT = np.zeros(3)  # still water, for the kernels' callers (writable: numba compiles a read-only array apart)


def derivatives(x: np.ndarray, applied: Actuators, packed: np.ndarray, current: np.ndarray | None = None) -> np.ndarray:
    """x' for a state, applied actuators and a current (m/s, world_ned; None: still water), for analysis and tests;
    the integrator calls the kernel."""
    out = np.empty(STATE_SIZE)
    derivatives_into(np.asarray(x, dtype=np.float64), applied.propeller_speed, applied.stern_plane,
                     applied.rudder, packed, _current_array(current), out)
    return out


def _current_array(current) -> np.ndarray:
    return np.zeros(3) if current is None else np.ascontiguousarray(current, dtype=np.float64).reshape(3)


class Plant:
    """REMUS 100 plant: actuator saturation, uncertainty schedule, RK4 with zero-order-hold inputs.

    Time is an integer count of nanoseconds so that window edges and step boundaries are exact.
    """

    def __init__(
        self,
        vehicle: Remus100 | None = None,
        uncertainty: UncertaintySchedule | None = None,
        integration_step: float = 0.01,
    ) -> None:
        self.vehicle = vehicle or Remus100()
        self.uncertainty = uncertainty or UncertaintySchedule()
        self.integration_step_ns = round(integration_step * NANOSECONDS)
        if self.integration_step_ns <= 0:
            raise ValueError(f"integration_step = {integration_step} must be positive")
        self._packed: dict[float, np.ndarray] = {}

    def coefficients(self, scale: float) -> np.ndarray:
        """Packed coefficients of the plant with hydrodynamic coefficients × ``scale`` (cached)."""
        if scale not in self._packed:
            self._packed[scale] = pack_coefficients(self.vehicle.scaled(scale))
        return self._packed[scale]

    def advance(self, x: np.ndarray, command: Actuators, t_ns: int, duration_ns: int,
                current: np.ndarray | None = None) -> np.ndarray:
        """Integrate from ``t_ns`` over ``duration_ns`` holding ``command`` (saturated here) and ``current`` (the
        water's velocity over ground, m/s in world_ned; None: still water).

        The uncertainty scale is piecewise constant and read at the start of every RK4 step, so a window
        edge that falls on the integration grid switches the coefficients exactly there.
        """
        h_ns = self.integration_step_ns
        if duration_ns % h_ns:
            raise ValueError(f"duration {duration_ns} ns is not a multiple of the integration step {h_ns} ns")
        applied = command.saturated(self.vehicle)
        water = _current_array(current)
        h = h_ns / NANOSECONDS
        remaining, t = duration_ns // h_ns, t_ns
        while remaining:
            scale = self.uncertainty.scale_at_ns(t)
            run = min(remaining, self.uncertainty.steps_until_change(t, h_ns))
            x = rk4_advance(x, applied.propeller_speed, applied.stern_plane, applied.rudder,
                            self.coefficients(scale), water, h, run)
            remaining -= run
            t += run * h_ns
        return x
