"""Model terms of the REMUS 100 that more than one package needs (docs/design.md §2, §6).

- :func:`mass_matrix`: M of the 5-DOF plant, rigid body plus added mass (the plant inverts it once).
- :func:`surge_pitch_yaw_model`: the nominal model (32) of v_a = [u, q, r] that the sliding-mode law inverts,

      v_a' = C_a v_a + G_a + D_a τ̄_a + b_a,   τ_a = [n_p|n_p|, δ_s, δ_r]
      C_a v_a = [ (d11 u − m33 w q + m22 v r)/m11,  (M_uw u w + d55 q)/m55,  (N_uv u v + d66 r)/m66 ]
      G_a = [0, −z_g W sin θ / m55, 0],   D_a = diag(k_p/m11, M_uuδs u²/m55, N_uuδr u²/m66)

  with Prestero's combined coefficients M_uw, N_uv where the paper writes the Munk terms (m33 − m11),
  (m11 − m22), and d11 = X_u|u| |u|, d55 = M_uq u + M_q|q| |q|, d66 = N_ur u + N_r|r| |r|.
"""

from __future__ import annotations

import math

import numpy as np

from auv_model.remus100 import Remus100
from auv_model.state import HEAVE, PITCH, PITCH_RATE, SURGE, SWAY, YAW_RATE


def mass_matrix(p: Remus100) -> np.ndarray:
    """M of docs/design.md §2 for ν = [u, v, w, q, r]: rigid body plus added mass, with the off-diagonal couplings."""
    mzg = p.mass * p.cg_below_cb
    return np.array([
        [p.m11, 0.0, 0.0, mzg, 0.0],
        [0.0, p.m22, 0.0, 0.0, -p.added_mass_sway_yaw],
        [0.0, 0.0, p.m33, -p.added_mass_heave_pitch, 0.0],
        [mzg, 0.0, -p.added_mass_pitch_heave, p.m55, 0.0],
        [0.0, -p.added_mass_yaw_sway, 0.0, 0.0, p.m66],
    ])


def surge_pitch_yaw_model(p: Remus100, x: np.ndarray, min_surge: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(C_a v_a, G_a, diagonal of D_a) of (32) at the state x.

    ``min_surge``: D_a's fin entries use max(u², min_surge²), so that they stay invertible at rest, where the
    fins have no authority (the controllers' start-up rule, docs/design.md §6).
    """
    theta = x[PITCH]
    u, v, w, q, r = x[SURGE], x[SWAY], x[HEAVE], x[PITCH_RATE], x[YAW_RATE]
    d11 = p.surge_drag * abs(u)
    d55 = p.pitch_damping * u + p.pitch_crossflow * abs(q)
    d66 = p.yaw_damping * u + p.yaw_crossflow * abs(r)
    c_v = np.array([
        (d11 * u - p.m33 * w * q + p.m22 * v * r) / p.m11,
        (p.pitch_from_surge_heave * u * w + d55 * q) / p.m55,
        (p.yaw_from_surge_sway * u * v + d66 * r) / p.m66,
    ])
    g = np.array([0.0, -p.cg_below_cb * p.weight * math.sin(theta) / p.m55, 0.0])
    uu = max(u * u, min_surge * min_surge)
    d = np.array([p.propeller_thrust / p.m11, p.sternplane_pitch * uu / p.m55, p.rudder_yaw * uu / p.m66])
    return c_v, g, d
