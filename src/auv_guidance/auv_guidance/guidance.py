"""One guidance step: leg bookkeeping, path-frame errors, obstacle penalty, then the LOS or MPC law.

This is the ROS-free half of the guidance node. The output is the setpoint of the dynamics controller
(u_d, q_d, r_d) with its rate of change (v_d'), the path-frame errors, the penalty (y_ed, z_ed), and
what the diagnostics and the PID baseline need.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from auv_common.fields import spec, validate
from auv_guidance import track_prediction
from auv_guidance.avoidance import AvoidanceSettings, ObstacleAvoidance
from auv_guidance.los import LosCommand, LosGains, LosIntegrals, los_law
from auv_guidance.mpc import BoxQpSolver, ModelPredictiveGuidance, MpcSettings
from auv_guidance.path import PathErrors, WaypointPath, path_errors
from auv_guidance.predictive_avoidance import PlanContext, PredictiveAvoidance, ResponseModel
from auv_guidance.track_prediction import distance_to_go

METHODS = ("los", "mpc")
# The yaw loop's lag that the prediction models (auv_guidance.track_prediction), fitted to runs of the new user's
# square (2026-12-24, docs/avoidance.md): r follows the LOS law's r_d with 0.7 s (the predicted track within
# 0.11 m RMS of the run's over 20 s windows); the MPC's, whose closed loop is avoidance.mpc_response, with its
# reference lag T2 (0.35 m RMS).
LOS_RESPONSE_LAG = 0.7   # s


@dataclass(frozen=True)
class GuidanceSettings:
    """The mission the guidance follows (the launcher fills these from the scenario)."""

    method: str = spec("mpc", "", "", "kinematic law: 'los' (LOS + backstepping) or 'mpc'")
    period: float = spec(0.1, "T", "s", "guidance period, also the MPC sample time", minimum=1e-3, maximum=10.0)
    surge_speed: float = spec(1.0, "u_d", "m/s", "desired surge speed", minimum=0.01, maximum=10.0)
    acceptance_radius: float = spec(10.0, "R_k", "m", "radius of the sphere of acceptance", minimum=0.01,
                                    maximum=1e4)
    waypoints: list[float] = spec([], "p_k", "m", "ξ, η, ζ of each waypoint, concatenated (world_ned)")

    def __post_init__(self) -> None:
        validate(self)
        if self.method not in METHODS:
            raise ValueError(f"'method' = {self.method!r} is not one of {', '.join(METHODS)}")
        if len(self.waypoints) % 3 or len(self.waypoints) < 6:
            raise ValueError(f"'waypoints' needs at least two waypoints of 3 values each, got "
                             f"{len(self.waypoints)} values")

    def waypoint_array(self) -> np.ndarray:
        return np.asarray(self.waypoints, dtype=float).reshape(-1, 3)


@dataclass(frozen=True)
class GuidanceOutput:
    surge_speed: float            # u_d
    pitch_rate: float             # q_d
    yaw_rate: float               # r_d
    pitch_rate_rate: float        # q_d' (v_d' for the SMC: from the MPC plan or analytic for LOS)
    yaw_rate_rate: float          # r_d'
    errors: PathErrors
    cross_offset: float           # y_ed
    vertical_offset: float        # z_ed
    leg: int                      # k (leg k runs from waypoint k to waypoint k + 1)
    leg_switched: bool
    complete: bool
    path_pitch: float             # θ_F
    path_yaw: float               # ψ_F
    los: LosCommand               # LOS attitude references (the PID baseline's input)
    qp_status: str                # "los" for the LOS law; MPC: inactive | exact | capped | off | fallback
    stability_value: float        # g of (28)
    multiplier: float             # λ
    qp_solves: int


class Guidance:
    """The kinematic controller of the paper for one vehicle and one waypoint mission."""

    def __init__(self, settings: GuidanceSettings, los_gains: LosGains | None = None,
                 mpc_settings: MpcSettings | None = None, avoidance: AvoidanceSettings | None = None,
                 mpc: ModelPredictiveGuidance | None = None, solver: BoxQpSolver | None = None) -> None:
        """``solver``: the MPC's QP solver (default DAQP); any :class:`~auv_guidance.mpc.BoxQpSolver` will do,
        e.g. one that fails on purpose, to test the fallback."""
        self.settings = settings
        self.path = WaypointPath(settings.waypoint_array(), settings.acceptance_radius)
        self.los_gains = los_gains or LosGains()
        avoidance = avoidance or AvoidanceSettings()
        self.predictive = avoidance.rule == "predictive"
        self.avoidance = PredictiveAvoidance(avoidance) if self.predictive else ObstacleAvoidance(avoidance)
        self.mpc = ((mpc or ModelPredictiveGuidance(mpc_settings, settings.period, solver))
                    if settings.method == "mpc" else None)
        self.response = response_model(settings, self.los_gains, self.mpc, avoidance)
        self.legs = leg_array(self.path)
        self.position: tuple[float, float] | None = None  # (ξ, η) of the last step
        self.drift = DriftEstimate(settings.period)
        self.cross_offset = 0.0
        self.fallbacks = 0
        # the integral LOS of the LOS law (LosGains.integral), reset at every leg switch (docs/design.md §4.1)
        self.integrals = LosIntegrals() if self.los_gains.integral and self.mpc is None else None

    def _integral_los(self, errors: PathErrors, vertical_offset: float, switched: bool, *measured: float
                      ) -> LosCommand:
        """The LOS law with the integral LOS's shift κ y_int of the offsets, its integrals advanced by one period
        (Euler, as Fossen's MSS ILOSpsi) after the law has used them."""
        gains, integrals = self.los_gains, self.integrals
        if switched:
            integrals.cross = integrals.vertical = 0.0
        cross_error, vertical_error = errors.cross_track - self.cross_offset, errors.vertical - vertical_offset
        cross_rate, vertical_rate = integrals.rates(gains, cross_error, vertical_error)
        if self.cross_offset != 0.0:  # avoiding: the moved path is no drift to learn, and y_int must not wind up
            cross_rate = 0.0
        band = gains.integral_rate_band
        previous, integrals.previous = integrals.previous, (cross_error, vertical_error)
        if band > 0.0:  # a leg switch's transient is no drift to learn either: only a steady offset is
            if switched or previous is None:
                cross_rate = vertical_rate = 0.0
            else:
                period = self.settings.period
                if abs(cross_error - previous[0]) > band * period:
                    cross_rate = 0.0
                if abs(vertical_error - previous[1]) > band * period:
                    vertical_rate = 0.0
        los = los_law(gains, errors, self.cross_offset - gains.cross_integral_gain * integrals.cross,
                      vertical_offset - gains.vertical_integral_gain * integrals.vertical, *measured,
                      cross_offset_rate=-gains.cross_integral_gain * cross_rate,
                      vertical_offset_rate=-gains.vertical_integral_gain * vertical_rate)
        integrals.cross += self.settings.period * cross_rate
        integrals.vertical += self.settings.period * vertical_rate
        return los

    def distance_to_go(self) -> float:
        """The horizontal distance still to fly from the last step's position, m (track_prediction.distance_to_go,
        the launcher's progress); 0 once the mission is complete."""
        if self.path.complete:
            return 0.0
        if self.position is None:
            return math.nan
        return distance_to_go(self.legs, self.path.active, *self.position)

    def warm_up(self) -> None:
        """Load the compiled kernels now rather than in the first steps: the MPC's, and the predictive rule's
        track prediction (nothing to load for LOS with the paper's rule)."""
        if self.mpc is not None:
            self.mpc.warm_up()
        if self.predictive:
            track_prediction.warm_up()

    def step(self, state: Sequence[float], scan: tuple[Sequence[float], Sequence[float]] | None = None,
             time: float | None = None) -> GuidanceOutput:
        """The setpoint for the measured state [ξ, η, ζ, θ, ψ, u, v, w, q, r] at ``time`` (s).

        ``scan`` = (ranges, beam angles relative to the heading[, pitched]) when a sonar scan was taken at this
        state (pitched: the fan is fixed to the hull, and its beams are pitched with the vehicle); the penalty
        y_ed is updated from it (after any leg switch, and at a switch without a scan too) and held between
        updates. Without a ``time`` the avoidance takes every contact as still.
        """
        north, east, down, pitch, yaw, surge, sway, heave, q, r = (float(v) for v in state)
        switched = self.path.update((north, east, down))
        self.position = (north, east)
        if self.predictive:
            self.drift.update(yaw, sway, r)
        if (scan is not None or switched) and not self.path.complete:
            # at a leg switch the latch goes (its side belongs to the old leg) and the remembered obstacles
            # are judged at once against the new leg, scan or not
            leg = self.path.leg
            extra = {}
            if self.predictive:
                extra["context"] = PlanContext(self.legs, self.path.active, self.settings.acceptance_radius, yaw,
                                               surge, r, self.settings.surge_speed, self.drift.velocity,
                                               self.response)
            if scan is not None and len(scan) > 2 and scan[2]:  # a fan fixed to the hull: pitched as it is
                extra["pitch"] = pitch
            self.cross_offset = self.avoidance.update(scan[0] if scan else None, scan[1] if scan else (),
                                                      north, east, yaw, leg.index, leg.start[0], leg.start[1],
                                                      leg.path_yaw, time, self.settings.surge_speed, **extra)
        leg = self.path.leg
        errors = path_errors(leg, (north, east, down), pitch, yaw)
        vertical_offset = self.avoidance.vertical_offset
        if self.integrals is None:
            los = los_law(self.los_gains, errors, self.cross_offset, vertical_offset, pitch, leg.path_pitch,
                          surge, sway, heave, q, r)
        else:
            los = self._integral_los(errors, vertical_offset, switched, pitch, leg.path_pitch, surge, sway, heave,
                                     q, r)
        surge_speed = self.settings.surge_speed * (self.avoidance.speed_factor if self.predictive else 1.0)
        common = dict(surge_speed=surge_speed, errors=errors, cross_offset=self.cross_offset,
                      vertical_offset=vertical_offset, leg=leg.index, leg_switched=switched,
                      complete=self.path.complete, path_pitch=leg.path_pitch, path_yaw=leg.path_yaw, los=los)
        if self.mpc is None:
            return GuidanceOutput(pitch_rate=los.pitch_rate, yaw_rate=los.yaw_rate,
                                  pitch_rate_rate=los.pitch_rate_rate, yaw_rate_rate=los.yaw_rate_rate,
                                  qp_status="los", stability_value=math.nan, multiplier=0.0, qp_solves=0, **common)
        x = np.array([errors.cross_track - self.cross_offset, errors.vertical - vertical_offset,
                      errors.pitch, errors.yaw, q, r])
        # the drift of (10) that the MPC's model leaves out, measured (the odometry's twist is over ground): only the
        # offset-free model uses it
        drift = ((sway * math.cos(errors.yaw) + heave * math.sin(errors.yaw) * math.sin(errors.pitch),
                  heave * math.cos(errors.pitch)) if self.mpc.settings.offset_free else (0.0, 0.0))
        result = self.mpc.solve(x, surge, pitch, leg.path_pitch, drift)
        if result.solved:
            first, rates = result.first_move, (result.next_move - result.first_move) / self.settings.period
        else:  # never an exception: the LOS law clipped to the box, counted
            self.fallbacks += 1
            first = self.mpc.clip(np.array([los.pitch_rate, los.yaw_rate]))
            rates = np.array([los.pitch_rate_rate, los.yaw_rate_rate])
        return GuidanceOutput(pitch_rate=float(first[0]), yaw_rate=float(first[1]),
                              pitch_rate_rate=float(rates[0]), yaw_rate_rate=float(rates[1]),
                              qp_status=result.stability_status, stability_value=result.stability_value,
                              multiplier=result.multiplier, qp_solves=result.solves, **common)


def response_model(settings: GuidanceSettings, los: LosGains, mpc: ModelPredictiveGuidance | None,
                   avoidance: AvoidanceSettings) -> ResponseModel:
    """How the vehicle guided by this method turns, for the predictive rule's prediction: the LOS law itself, or
    the MPC's closed loop as its fitted linear feedback (``avoidance.mpc_response``, k_y scaled with u_d as the
    model's A[0, 3] = T u is), through its reference lag T2."""
    if mpc is None:
        return ResponseModel("los", los.yaw_lookahead, los.yaw_gain, rate_lag=LOS_RESPONSE_LAG)
    k_y, k_psi, k_r = avoidance.mpc_response
    return ResponseModel("linear", linear_gains=(k_y * settings.surge_speed, k_psi, k_r),
                         max_turn_rate=mpc.settings.max_yaw_rate, rate_lag=mpc.settings.yaw_lag)


def leg_array(path: WaypointPath) -> np.ndarray:
    """The legs as auv_guidance.track_prediction takes them: start ξ, η, end ξ, η, ψ_F, horizontal length,
    cos θ_F."""
    rows = []
    for leg in path.legs:
        start, end = leg.start_point, leg.end_point
        rows.append((start[0], start[1], end[0], end[1], leg.path_yaw,
                     math.hypot(end[0] - start[0], end[1] - start[1]), math.cos(leg.path_pitch)))
    return np.array(rows, dtype=float)


class DriftEstimate:
    """The water's velocity over ground in the horizontal plane (ξ, η), from the measured sway over ground: the
    vehicle moves through the water along its heading, so the sway the odometry measures (over ground) outside a
    turn (|r| < TURN_RATE) is the current's component across the heading, n · v_c = v with n = (−sin ψ, cos ψ).
    On one heading only that component is observed; after a turn the new heading observes another, and the two
    give the whole vector. So the estimate is the least-squares solution of every such observation, each weighted
    by its period and forgotten over MEMORY seconds, (Σ n nᵀ + P I) v_c = Σ v n, with a prior of still water worth
    PRIOR seconds (the unobserved component stays 0 until a heading observes it). A gradient step per observation
    (the LMS of a 10 s time constant this replaced) learnt the component along the old heading only while the
    vehicle held the new one straight: in the hard campaign's 0.49 m/s current it was still 0.14 m/s, 90 s into
    the mission, two legs on (sample 30)."""

    MEMORY = 60.0        # s: an observation's weight falls by e in this time (a current changes slowly)
    PRIOR = 0.2          # s: the weight of still water (a bias of PRIOR / (MEMORY + PRIOR), 0.3 %, on a held heading)
    TURN_RATE = 0.03     # rad/s: in a turn the hull's own sway is not the water's

    def __init__(self, period: float) -> None:
        self.period = period
        self.forget = math.exp(-period / self.MEMORY)
        self.information = np.zeros((2, 2))  # Σ w n nᵀ
        self.observed = np.zeros(2)          # Σ w v n
        self.estimate = np.zeros(2)

    @property
    def velocity(self) -> tuple[float, float]:
        return float(self.estimate[0]), float(self.estimate[1])

    def update(self, yaw: float, sway: float, yaw_rate: float) -> None:
        if abs(yaw_rate) >= self.TURN_RATE or not math.isfinite(sway):
            return
        across = np.array([-math.sin(yaw), math.cos(yaw)])
        self.information = self.forget * self.information + self.period * np.outer(across, across)
        self.observed = self.forget * self.observed + self.period * sway * across
        self.estimate = np.linalg.solve(self.information + self.PRIOR * np.eye(2), self.observed)
