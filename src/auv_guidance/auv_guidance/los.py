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


@dataclass(frozen=True)
class LosGains:
    """Look-ahead distances and backstepping gains (docs/design.md §8)."""

    pitch_lookahead: float = spec(10.0, "Δθ", "m", "vertical look-ahead distance", minimum=1e-3, maximum=1e4)
    yaw_lookahead: float = spec(10.0, "Δψ", "m", "lateral look-ahead distance", minimum=1e-3, maximum=1e4)
    pitch_gain: float = spec(0.2, "k_q", "1/s", "pitch backstepping gain", minimum=0.0, maximum=100.0)
    yaw_gain: float = spec(0.2, "k_r", "1/s", "yaw backstepping gain", minimum=0.0, maximum=100.0)

    def __post_init__(self) -> None:
        validate(self)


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
            pitch_rate: float, yaw_rate: float) -> LosCommand:
    """Eqs. (11) and (14) for ȳ_e = y_e − y_ed, z̄_e = z_e − z_ed.

    ``pitch`` is θ, ``path_pitch`` θ_F; the surge, sway and heave speeds (u, v, w) and the pitch and yaw
    rates (q, r) are measured. The second derivatives assume constant u, v, w over the step.
    """
    d_theta, d_psi = gains.pitch_lookahead, gains.yaw_lookahead
    y_bar, z_bar = errors.cross_track - cross_offset, errors.vertical - vertical_offset
    th_e, ps_e = errors.pitch, errors.yaw
    s_th, c_th, s_ps, c_ps = math.sin(th_e), math.cos(th_e), math.sin(ps_e), math.cos(ps_e)
    c_f = math.cos(path_pitch)
    cos_pitch = math.cos(pitch)
    th_e_rate, ps_e_rate = pitch_rate, yaw_rate * c_f / cos_pitch        # eq. (7)

    # error model (9) and its time derivative (u, v, w held)
    y_rate = surge * s_ps * c_th + sway * c_ps + heave * s_ps * s_th
    z_rate = -surge * s_th + heave * c_th
    y_acc = (surge * (c_ps * ps_e_rate * c_th - s_ps * s_th * th_e_rate) - sway * s_ps * ps_e_rate
             + heave * (c_ps * ps_e_rate * s_th + s_ps * c_th * th_e_rate))
    z_acc = -(surge * c_th + heave * s_th) * th_e_rate

    # θ_ed = atan(z̄/Δθ) and ψ_ed = −atan(ȳ/Δψ) with their first and second derivatives
    dz = d_theta * d_theta + z_bar * z_bar
    dy = d_psi * d_psi + y_bar * y_bar
    th_ed = math.atan(z_bar / d_theta)
    th_ed_rate = d_theta * z_rate / dz
    th_ed_acc = d_theta * z_acc / dz - 2.0 * d_theta * z_bar * z_rate * z_rate / (dz * dz)
    ps_ed = -math.atan(y_bar / d_psi)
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
