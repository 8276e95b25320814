"""LOS guidance with backstepping (docs/design.md §4.1, paper eqs. (11), (14)).

θ_ed = atan(z̄_e / Δθ), ψ_ed = −atan(ȳ_e / Δψ); q_d = θ_ed' + k_q θ̃_e,
r_d = (cos θ / cos θ_F)(ψ_ed' + k_r ψ̃_e), with θ̃_e = θ_ed − θ_e, ψ̃_e = ψ_ed − ψ_e. The rates θ_ed', ψ_ed'
are analytic along the error model (9) with the measured u, v, w; so are the rates of q_d and r_d that
the dynamics controller takes as v_d' (a finite difference of successive setpoints would act as
derivative feedback on the measured q, r and make the fins oscillate, docs/design.md §6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from auv_common.fields import spec, validate
from auv_guidance.path import PathErrors

# The drift compensations (issue 17) hold no more than this angle, and none below this surge speed, where the
# velocity's direction says nothing about a current (from rest, a current sweeps the vehicle sideways at ~70°)
DRIFT_ANGLE_LIMIT = 0.5   # rad
DRIFT_MIN_SURGE = 0.3     # m/s


@dataclass(frozen=True)
class LosGains:
    """Look-ahead distances and backstepping gains (docs/design.md §8)."""

    pitch_lookahead: float = spec(10.0, "Δθ", "m", "vertical look-ahead distance", minimum=1e-3, maximum=1e4)
    yaw_lookahead: float = spec(10.0, "Δψ", "m", "lateral look-ahead distance", minimum=1e-3, maximum=1e4)
    pitch_gain: float = spec(0.2, "k_q", "1/s", "pitch backstepping gain", minimum=0.0, maximum=100.0)
    yaw_gain: float = spec(0.2, "k_r", "1/s", "yaw backstepping gain", minimum=0.0, maximum=100.0)
    integral: bool = spec(False, "", "", "integral LOS (Børhaug et al. 2008) in both planes, to cancel a current's "
                          "or a trim's steady drift (false: the paper's (11))")
    sideslip_compensation: bool = spec(False, "", "", "aim the velocity over ground, not the nose: subtract the "
                                       "measured crab angle atan(v/u) from ψ_ed and add the angle of attack atan(w/u) "
                                       "to θ_ed, each within ±0.5 rad and none below u = 0.3 m/s (false: the "
                                       "paper's (11))")
    cross_integral_gain: float = spec(0.5, "κ_y", "m/s", "integral LOS gain of the lateral plane (Børhaug et al. "
                                      "2008 need it below u_d less the current's speed)", minimum=0.0, maximum=10.0)
    vertical_integral_gain: float = spec(0.5, "κ_z", "m/s", "integral LOS gain of the vertical plane", minimum=0.0,
                                         maximum=10.0)
    integral_rate_band: float = spec(0.1, "", "m/s", "the integral LOS integrates a plane's error only while the "
                                     "error changes slower than this: a steady offset, not the transient of a leg "
                                     "switch (0: always)", minimum=0.0, maximum=100.0)

    def __post_init__(self) -> None:
        validate(self)


@dataclass
class LosIntegrals:
    """The integral LOS states y_int, z_int (s) of the active leg (Børhaug, Pavlov & Pettersen 2008), applied as

        ψ_ed = −atan((ȳ_e + κ_y y_int)/Δψ),   y_int' = Δψ ȳ_e / (Δψ² + (ȳ_e + κ_y y_int)²)
        θ_ed =  atan((z̄_e + κ_z z_int)/Δθ),   z_int' = Δθ z̄_e / (Δθ² + (z̄_e + κ_z z_int)²)

    The rate is at most |ȳ_e|/Δψ and shrinks as the corrected error ȳ_e + κ_y y_int grows, which limits wind-up
    at a leg switch. docs/design.md §4.1 "Integral LOS".
    """

    cross: float = 0.0     # y_int
    vertical: float = 0.0  # z_int
    previous: tuple[float, float] | None = None  # (ȳ_e, z̄_e) at the step before, for integral_rate_band

    def rates(self, gains: LosGains, cross_error: float, vertical_error: float) -> tuple[float, float]:
        """(y_int', z_int') at the corrected errors ȳ_e = ``cross_error``, z̄_e = ``vertical_error``."""
        d_psi, d_theta = gains.yaw_lookahead, gains.pitch_lookahead
        shifted_y = cross_error + gains.cross_integral_gain * self.cross
        shifted_z = vertical_error + gains.vertical_integral_gain * self.vertical
        return (d_psi * cross_error / (d_psi * d_psi + shifted_y * shifted_y),
                d_theta * vertical_error / (d_theta * d_theta + shifted_z * shifted_z))


@dataclass(frozen=True)
class LosCommand:
    """Desired rates (q_d, r_d), their rates, and the attitude references the PID baseline tracks."""

    pitch_rate: float          # q_d
    yaw_rate: float            # r_d
    pitch_rate_rate: float     # q_d'
    yaw_rate_rate: float       # r_d'
    pitch_reference: float     # θ_ed
    yaw_reference: float       # ψ_ed
    pitch_reference_rate: float  # θ_ed'
    yaw_reference_rate: float    # ψ_ed'


def los_law(gains: LosGains, errors: PathErrors, cross_offset: float, vertical_offset: float,
            pitch: float, path_pitch: float, surge: float, sway: float, heave: float,
            pitch_rate: float, yaw_rate: float, cross_offset_rate: float = 0.0,
            vertical_offset_rate: float = 0.0) -> LosCommand:
    """Eqs. (11) and (14) for ȳ_e = y_e − y_ed, z̄_e = z_e − z_ed.

    ``pitch`` is θ, ``path_pitch`` θ_F; the surge, sway and heave speeds (u, v, w) and the pitch and yaw
    rates (q, r) are measured. The second derivatives assume constant u, v, w over the step.
    ``cross_offset_rate``, ``vertical_offset_rate``: the rates of y_ed, z_ed (0: held, as the penalty is; the
    integral LOS passes −κ y_int', −κ z_int' here, their own rates neglected in the second derivatives).
    """
    d_theta, d_psi = gains.pitch_lookahead, gains.yaw_lookahead
    y_bar, z_bar = errors.cross_track - cross_offset, errors.vertical - vertical_offset
    th_e, ps_e = errors.pitch, errors.yaw
    s_th, c_th, s_ps, c_ps = math.sin(th_e), math.cos(th_e), math.sin(ps_e), math.cos(ps_e)
    c_f = math.cos(path_pitch)
    cos_pitch = math.cos(pitch)
    th_e_rate, ps_e_rate = pitch_rate, yaw_rate * c_f / cos_pitch        # eq. (7)

    # error model (9) and its time derivative (u, v, w held)
    y_rate = surge * s_ps * c_th + sway * c_ps + heave * s_ps * s_th - cross_offset_rate
    z_rate = -surge * s_th + heave * c_th - vertical_offset_rate
    y_acc = (surge * (c_ps * ps_e_rate * c_th - s_ps * s_th * th_e_rate) - sway * s_ps * ps_e_rate
             + heave * (c_ps * ps_e_rate * s_th + s_ps * c_th * th_e_rate))
    z_acc = -(surge * c_th + heave * s_th) * th_e_rate

    # θ_ed = atan(z̄/Δθ) and ψ_ed = −atan(ȳ/Δψ) with their first and second derivatives
    dz = d_theta * d_theta + z_bar * z_bar
    dy = d_psi * d_psi + y_bar * y_bar
    th_ed = math.atan(z_bar / d_theta)
    crab = attack = 0.0
    if gains.sideslip_compensation and surge >= DRIFT_MIN_SURGE:  # the course over ground follows the LOS angle
        crab = max(-DRIFT_ANGLE_LIMIT, min(DRIFT_ANGLE_LIMIT, math.atan(sway / surge)))
        attack = max(-DRIFT_ANGLE_LIMIT, min(DRIFT_ANGLE_LIMIT, math.atan(heave / surge)))
        th_ed += attack
    th_ed_rate = d_theta * z_rate / dz
    th_ed_acc = d_theta * z_acc / dz - 2.0 * d_theta * z_bar * z_rate * z_rate / (dz * dz)
    ps_ed = -math.atan(y_bar / d_psi) - crab
    ps_ed_rate = -d_psi * y_rate / dy
    ps_ed_acc = -d_psi * y_acc / dy + 2.0 * d_psi * y_bar * y_rate * y_rate / (dy * dy)

    # backstepping (14)
    k_q, k_r = gains.pitch_gain, gains.yaw_gain
    q_d = th_ed_rate + k_q * (th_ed - th_e)
    q_d_rate = th_ed_acc + k_q * (th_ed_rate - th_e_rate)
    inner = ps_ed_rate + k_r * (ps_ed - ps_e)
    inner_rate = ps_ed_acc + k_r * (ps_ed_rate - ps_e_rate)
    r_d = cos_pitch / c_f * inner
    r_d_rate = (-math.sin(pitch) * pitch_rate * inner + cos_pitch * inner_rate) / c_f
    return LosCommand(q_d, r_d, q_d_rate, r_d_rate, th_ed, ps_ed, th_ed_rate, ps_ed_rate)
