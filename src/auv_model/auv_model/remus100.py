"""REMUS 100 coefficients (docs/design.md §2, §9).

References:
- T. Prestero, *Verification of a six-degree of freedom simulation model for the REMUS autonomous
  underwater vehicle*, MS thesis, MIT/WHOI, 2001 (coefficients; the damping set of his simulator
  listing, which reproduces his turning trials).
- X. Yao et al., *Path Following Based on Waypoints and Real-Time Obstacle Avoidance Control of an
  Autonomous Underwater Vehicle*, Sensors 20(3), 795, 2020 (fin limit ±25°, W = B).

SI units, angles in rad, propeller speed in rad/s. ``Y_ur``, ``Z_uq``, ``M_uw`` and ``N_uv`` are
Prestero's *combined* coefficients (Munk moment, body and fin lift together), see docs/design.md §2.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass

from auv_common.fields import field_specs, spec

NEG = {"maximum": 0.0}
POS = {"minimum": 0.0}


@dataclass(frozen=True)
class Remus100:
    """REMUS 100 rigid-body, hydrostatic, hydrodynamic and actuator coefficients."""

    # rigid body and hydrostatics (never scaled by the model uncertainty)
    mass: float = spec(30.48, "m", "kg", "vehicle mass", minimum=1e-3)
    weight: float = spec(299.0, "W", "N", "weight, equal to buoyancy B", minimum=0.0)
    cg_below_cb: float = spec(0.0196, "z_g", "m", "centre of gravity below centre of buoyancy", **POS)
    inertia_pitch: float = spec(3.45, "I_y", "kg m^2", "pitch moment of inertia", minimum=1e-6)
    inertia_yaw: float = spec(3.45, "I_z", "kg m^2", "yaw moment of inertia", minimum=1e-6)
    # added mass
    added_mass_surge: float = spec(-0.93, "X_u̇", "kg", "surge added mass", **NEG, hydrodynamic=True)
    added_mass_sway: float = spec(-35.5, "Y_v̇", "kg", "sway added mass", **NEG, hydrodynamic=True)
    added_mass_heave: float = spec(-35.5, "Z_ẇ", "kg", "heave added mass", **NEG, hydrodynamic=True)
    added_mass_sway_yaw: float = spec(1.93, "Y_ṙ", "kg m", "sway force from yaw acceleration", hydrodynamic=True)
    added_mass_yaw_sway: float = spec(1.93, "N_v̇", "kg m", "yaw moment from sway acceleration", hydrodynamic=True)
    added_mass_heave_pitch: float = spec(-1.93, "Z_q̇", "kg m", "heave force from pitch acceleration", hydrodynamic=True)
    added_mass_pitch_heave: float = spec(-1.93, "M_ẇ", "kg m", "pitch moment from heave acceleration",
                                         hydrodynamic=True)
    added_inertia_pitch: float = spec(-4.88, "M_q̇", "kg m^2", "pitch added inertia", **NEG, hydrodynamic=True)
    added_inertia_yaw: float = spec(-4.88, "N_ṙ", "kg m^2", "yaw added inertia", **NEG, hydrodynamic=True)
    # quadratic (cross-flow) damping
    surge_drag: float = spec(-1.62, "X_u|u|", "kg/m", "axial drag", **NEG, hydrodynamic=True)
    surge_from_pitch_rate: float = spec(-1.93, "X_qq", "kg m", "surge force from q²", hydrodynamic=True)
    surge_from_yaw_rate: float = spec(-1.93, "X_rr", "kg m", "surge force from r²", hydrodynamic=True)
    sway_crossflow: float = spec(-1310.0, "Y_v|v|", "kg/m", "sway cross-flow drag", **NEG, hydrodynamic=True)
    heave_crossflow: float = spec(-131.0, "Z_w|w|", "kg/m", "heave cross-flow drag", **NEG, hydrodynamic=True)
    pitch_crossflow: float = spec(-188.0, "M_q|q|", "kg m^2", "pitch rotational drag", **NEG, hydrodynamic=True)
    yaw_crossflow: float = spec(-94.0, "N_r|r|", "kg m^2", "yaw rotational drag", **NEG, hydrodynamic=True)
    sway_from_yaw_rate: float = spec(0.632, "Y_r|r|", "kg", "sway force from r|r|", hydrodynamic=True)
    heave_from_pitch_rate: float = spec(-0.632, "Z_q|q|", "kg", "heave force from q|q|", hydrodynamic=True)
    pitch_from_heave: float = spec(3.18, "M_w|w|", "kg", "pitch moment from w|w|", hydrodynamic=True)
    yaw_from_sway: float = spec(-3.18, "N_v|v|", "kg", "yaw moment from v|v|", hydrodynamic=True)
    # body lift and combined (Munk + body + fin) coefficients
    sway_lift: float = spec(-28.6, "Y_uv", "kg/m", "body and fin lift in sway", hydrodynamic=True)
    heave_lift: float = spec(-28.6, "Z_uw", "kg/m", "body and fin lift in heave", hydrodynamic=True)
    sway_from_surge_yaw: float = spec(5.22, "Y_ur", "kg", "combined u·r sway coefficient", hydrodynamic=True)
    heave_from_surge_pitch: float = spec(-5.22, "Z_uq", "kg", "combined u·q heave coefficient", hydrodynamic=True)
    pitch_from_surge_heave: float = spec(24.0, "M_uw", "kg", "combined u·w pitch coefficient", hydrodynamic=True)
    yaw_from_surge_sway: float = spec(-24.0, "N_uv", "kg", "combined u·v yaw coefficient", hydrodynamic=True)
    pitch_damping: float = spec(-2.0, "M_uq", "kg m", "pitch damping from u·q", hydrodynamic=True)
    yaw_damping: float = spec(-2.0, "N_ur", "kg m", "yaw damping from u·r", hydrodynamic=True)
    # fins and propeller
    rudder_sway: float = spec(9.64, "Y_uuδr", "kg/(m rad)", "sway force per u²δ_r", hydrodynamic=True)
    rudder_yaw: float = spec(-6.15, "N_uuδr", "kg/rad", "yaw moment per u²δ_r", hydrodynamic=True)
    sternplane_heave: float = spec(-9.64, "Z_uuδs", "kg/(m rad)", "heave force per u²δ_s", hydrodynamic=True)
    sternplane_pitch: float = spec(-6.15, "M_uuδs", "kg/rad", "pitch moment per u²δ_s", hydrodynamic=True)
    propeller_thrust: float = spec(1.5698e-4, "k_p", "N s²", "thrust per n_p|n_p| (n_p in rad/s)",
                                   **POS, hydrodynamic=True)
    # actuator limits
    max_propeller_speed: float = spec(157.08, "n_max", "rad/s", "propeller speed limit (1500 rpm)", minimum=0.0)
    fin_limit: float = spec(math.radians(25.0), "δ_max", "rad",
                            "stern-plane and rudder limit (paper ±25°; Prestero's hardware ±13.6° = 0.2374)",
                            minimum=0.0, maximum=math.pi / 2)

    # derived quantities, eq. (4) and docs/design.md §2
    @property
    def m11(self) -> float:
        """m − X_u̇."""
        return self.mass - self.added_mass_surge

    @property
    def m22(self) -> float:
        """m − Y_v̇."""
        return self.mass - self.added_mass_sway

    @property
    def m33(self) -> float:
        """m − Z_ẇ."""
        return self.mass - self.added_mass_heave

    @property
    def m55(self) -> float:
        """I_y − M_q̇."""
        return self.inertia_pitch - self.added_inertia_pitch

    @property
    def m66(self) -> float:
        """I_z − N_ṙ."""
        return self.inertia_yaw - self.added_inertia_yaw

    def trim_propeller_speed(self, surge_speed: float) -> float:
        """Propeller speed n_0 (rad/s) that holds ``surge_speed`` straight ahead: k_p n² = −X_u|u| u²."""
        return surge_speed * math.sqrt(-self.surge_drag / self.propeller_thrust)

    def digest(self) -> str:
        """A short fingerprint of every coefficient (12 hex digits): equal for two nodes holding the same vehicle.

        The simulator and the controller report it in their diagnostics, so that a bag shows whether the
        controllers' nominal model was the plant's."""
        text = ",".join(f"{f.name}={getattr(self, f.name)!r}" for f in dataclasses.fields(self))
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def scaled(self, factor: float) -> Remus100:
        """The same vehicle with every hydrodynamic coefficient multiplied by ``factor`` (docs/design.md §2, b).

        Added masses, damping, lift, fin and propeller coefficients scale; m, I, z_g and W do not.
        """
        if factor == 1.0:
            return self
        changes = {f.name: getattr(self, f.name) * factor for f, s in field_specs(self) if s.hydrodynamic}
        return dataclasses.replace(self, **changes)
