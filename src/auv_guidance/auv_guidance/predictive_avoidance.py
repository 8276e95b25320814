"""The predictive avoidance rule (docs/avoidance.md, "The predictive rule"): the lateral penalty y_ed and the
speed u_d chosen from the vehicle's predicted track, so that the clearance is kept where the vehicle will be,
not where the path is.

The paper's Steps 3–5 (auv_guidance.avoidance, rule ``paper``) move the path by the obstacle's offset plus the
safe distance and leave it to the law to get there; after a turn, between two obstacles in a row, on the way
back from one, the vehicle is not where the moved path is, and passes closer than the safe distance, or through.
This rule keeps the same memory of the sonar's returns (remembered, moving contacts estimated; from the sonar
alone) and, at every scan, predicts the vehicle's track (auv_guidance.track_prediction: the guided vehicle's
closed loop, the legs to come and their switches, the water's drift) for candidate penalties, each the same on
every leg ahead, and for a lower speed; it takes the smallest penalty whose predicted track keeps
``safe_distance`` + ``clearance_margin`` from every remembered obstacle, staying on the side it chose while
that side stays clear. When no candidate keeps the clearance at full speed it slows down; when none keeps the
vehicle off the obstacles even so, the mission is infeasible as it stands: the rule says so (``infeasible``,
with the predicted clearance) and keeps the best it has, never a silent pass through an obstacle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auv_guidance.avoidance import CIRCLE_POINTS, AvoidanceSettings, ObstacleAvoidance, _Frame, arc_around
from auv_guidance.track_prediction import predict_clearances
from auv_model.hull import HullSettings

LAWS = ("los", "linear")

# the candidate penalties (m), each the same on every leg ahead; the previous one is always a candidate too
CANDIDATE_OFFSETS = np.array([0.0] + [sign * value for value in (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0,
                                                                   12.0, 14.0, 17.0, 20.0, 25.0)
                                      for sign in (1.0, -1.0)])
PLANNING_CELL = 0.4  # m: the remembered points are thinned to one per cell of this size for the prediction
NOW_TOLERANCE = 0.05  # m: a candidate passing closer than the vehicle is now by less than this keeps what it has
CROSSING_SPEED = 0.05  # m/s: a moving contact crosses the leg at this speed across it or more
AHEAD_PENALTY = 10.0   # m: a pass ahead of a crossing contact is taken only if it needs this much less penalty
SLOW_OVER_DRIFT = 2.0  # the lower speed is at least this many times the water's speed over ground
HYSTERESIS = 0.3      # m: a smaller penalty than the one held is taken when it keeps this much more than asked
# m: with a contact crossing, the side opposite the one held is taken (while the held side has a feasible candidate)
# only when it keeps this much more than asked -- about the prediction's error 5 s ahead (0.96-1.6 m at the 90th
# percentile, hard campaign): a pass behind that only just clears otherwise alternates with the pass ahead scan by
# scan (y_ed +10, -4, +10, -4 m in 2 s, hull 0.17 m: hard campaign sample 30, LOS+PID)
SIDE_MARGIN = 1.0
# m: a new penalty is chosen to keep this much more than asked, where one does, and held while it keeps what is asked
# (about the prediction's error 2 s ahead, 0.46-0.76 m at the 90th percentile, hard campaign)
CHOICE_BUFFER = 0.5
AROUND = np.linspace(0.0, 2.0 * math.pi, CIRCLE_POINTS, endpoint=False)  # the points on a fitted circle
# a still track stands for its whole fitted circle only when its remembered points lie on it: this share of them
# within CIRCLE_AGREEMENT (m) of the circle (a box's corner can fit a small circle for a scan; its faces do not)
CIRCLE_SHARE = 0.9
CIRCLE_AGREEMENT = 0.25
# ... and only when they go this far round its centre: a flat face fits a large circle as well as a sphere's near side
# does (a 6 m face of a box, a circle of r = 39.6 m through it within 0.11 m, in the hard campaign: the rule planned
# against a phantom disc across the path), but it spans a few degrees of it; a sphere seen from outside spans
# 2 acos(r / d), 141° from three radii away
CIRCLE_ARC = math.radians(60.0)


@dataclass(frozen=True)
class ResponseModel:
    """How the guided vehicle turns, for the prediction (auv_guidance.track_prediction): the method's law and the
    closed loop's lags. ``law`` 'los': r_d from the LOS law (11), (14) with look-ahead Δ = ``lookahead`` and gain
    k = ``gain``; 'linear': r_d = k_y ȳ_e + k_ψ ψ_e + k_r r (``linear_gains``), the MPC's closed loop as a linear
    feedback fitted to its runs (docs/avoidance.md says how)."""

    law: str = "los"
    lookahead: float = 10.0            # Δψ, m
    gain: float = 0.2                  # k_r, 1/s
    linear_gains: tuple[float, float, float] = (-0.0167, -0.1205, 0.43)
    max_turn_rate: float = 0.2         # r_max at 1 m/s, rad/s (scaled with the speed: a turning radius of ~5 m)
    rate_lag: float = 0.7              # T_r, s: r following r_d
    speed_lag: float = 3.0             # T_u, s: u following u_d

    def array(self) -> np.ndarray:
        law = 0.0 if self.law == "los" else 1.0
        return np.array([self.lookahead, self.gain, self.max_turn_rate, self.rate_lag, self.speed_lag, law,
                         *self.linear_gains], dtype=float)


@dataclass(frozen=True)
class PlanContext:
    """What the rule needs of the guidance at a scan: the path ahead, the vehicle, the water."""

    legs: np.ndarray                   # (K × 7) start ξ, η, end ξ, η, ψ_F, horizontal length, cos θ_F of each leg
    leg_row: int                       # the active leg's row in ``legs``
    acceptance_radius: float           # R_k, m
    yaw: float                         # ψ, rad
    surge: float                       # u, m/s (over ground)
    yaw_rate: float                    # r, rad/s
    surge_speed: float                 # u_d, m/s, the mission's
    drift: tuple[float, float]         # the water's velocity over ground (ξ, η), m/s, as estimated
    model: ResponseModel


@dataclass(frozen=True)
class Plan:
    """The choice of one scan, and why."""

    cross_offset: float      # y_ed, m
    speed_factor: float      # u_d as a fraction of the mission's
    clearance: float         # m, the chosen candidate's predicted least clearance (inf: nothing near)
    feasible: bool           # it keeps safe_distance + clearance_margin
    infeasible: bool         # no candidate keeps even infeasible_clearance
    nearest: tuple[float, float] = (math.inf, math.inf)  # m: the nearest obstacle's range now, and when first seen
    later_offset: float | None = None  # y_ed planned for the legs after the active one (None: the same)


def _whole_circle(track, frame: _Frame) -> tuple[float, float, float] | None:
    """(ξ_c, η_c, r) of the circle a still track stands for, of the largest radius fitted, or None: when it has
    none, when its remembered points do not lie on it (CIRCLE_SHARE within CIRCLE_AGREEMENT: not a sphere's or a
    cylinder's slice), or when the vehicle is inside it (nothing it could be)."""
    if track.circle is None or not len(track.points):
        return None
    _, north, east, radius = track.circle
    radius = max((sighting[3] for sighting in track.sightings), default=radius)
    off = np.abs(np.hypot(track.points[:, 0] - north, track.points[:, 1] - east) - radius)
    if np.mean(off <= CIRCLE_AGREEMENT) < CIRCLE_SHARE or math.hypot(frame.north - north, frame.east - east) <= radius:
        return None
    if arc_around(track.points, north, east) < CIRCLE_ARC:
        return None
    return north, east, radius


INFEASIBLE_SCANS = 3  # consecutive infeasible plans (1.5 s of scans) before the avoidance is declared infeasible
# No end for a vehicle held back by the obstacles without a contact: an end after 120 s without 10 m of progress
# (2026-12-24) ended 5 hard missions, all MPC+SMC in a head current, and 4 of them complete without it (hull 1.62-2.34
# m, after holds of 153-377 s); the fifth meets the measured backstop 290 s later, after a hold of 362 s. No time
# tells them apart, and a mission that completes is not infeasible: the scenario's max_time ends a hold (exit 4).
_HULL = HullSettings()  # the REMUS 100's capsule (auv_model.hull): the measured backstop's hull
# the measured backstop's fastest closing, m/s beyond the vehicle's own speed (a contact's and the water's): a nearer
# return than the scan before by more than that is another obstacle come into view, not a closing one
CLOSING_BEYOND_SPEED = 1.0


class PredictiveAvoidance(ObstacleAvoidance):
    """The paper's memory of the sonar's returns, with the penalty and the speed chosen from the predicted track."""

    KEEP_CONTACTS_APART = True

    def __init__(self, settings: AvoidanceSettings | None = None) -> None:
        super().__init__(settings)
        self.speed_factor = 1.0
        self.plan: Plan | None = None
        self.infeasible_scans = 0     # scans at which no candidate kept the vehicle off the obstacles
        self.slowed_scans = 0
        self._infeasible_run = 0      # of them, in a row
        self.infeasible: str | None = None  # why the avoidance cannot keep the vehicle off an obstacle, once it cannot
        self.hull_gap = math.inf      # m: the latest scan's nearest return from the hull (the measured backstop)
        self._scan_time: float | None = None

    def update(self, ranges, beam_angles, north: float, east: float, yaw: float, leg_index: int,
               leg_start_north: float, leg_start_east: float, path_yaw: float, time: float | None = None,
               speed: float = 0.0, pitch: float | None = None, context: PlanContext | None = None) -> float:
        if leg_index != self._leg_index:
            self._leg_index = leg_index
            if self._later is not None:  # the turn the plan was for: its penalty after the switch is the one held
                self._penalty, self._chosen, self._later = self._later, self._later, None
                self._side = int(np.sign(self._penalty))
        if ranges is not None:
            self._remember(ranges, beam_angles, north, east, yaw, time, pitch)
            previous_gap, self.hull_gap = self.hull_gap, hull_gap(ranges, beam_angles)
            elapsed = time - self._scan_time if time is not None and self._scan_time is not None else 0.5
            self._scan_time = time
        else:
            previous_gap, elapsed = self.hull_gap, 0.0
        frame = _Frame(north, east, np.array([leg_start_north, leg_start_east]),
                       np.array([math.cos(path_yaw), math.sin(path_yaw)]),
                       np.array([-math.sin(path_yaw), math.cos(path_yaw)]), time, speed)
        self._forget(frame)
        if context is None:
            raise ValueError("the predictive rule needs the plan context (the path, the vehicle, the water)")
        self.plan = self._choose(frame, context)
        latched = self.plan.cross_offset != 0.0
        if latched and self._penalty == 0.0:
            self._latches += 1
        elif not latched and self._penalty != 0.0:
            self._releases += 1
        self._penalty = self.plan.cross_offset
        self._side = int(np.sign(self._penalty))
        self.speed_factor = self.plan.speed_factor
        self.infeasible_scans += self.plan.infeasible
        self.slowed_scans += self.plan.speed_factor < 1.0
        self._infeasible_run = self._infeasible_run + 1 if self.plan.infeasible else 0
        at = f" at t = {time:.2f} s" if time is not None else ""
        closing = previous_gap - self.hull_gap if math.isfinite(previous_gap) else 0.0
        fastest = (max(speed, context.surge) + CLOSING_BEYOND_SPEED) * elapsed
        if (self.infeasible is None and ranges is not None and 0.0 < closing <= fastest
                and self.hull_gap < self.settings.safe_distance
                and self.hull_gap - closing < self.settings.infeasible_clearance):
            # the prediction is a model (the method's response, the water's drift): where the scan says the hull
            # will be within infeasible_clearance of a return at the next scan, closing as it did since the last,
            # that is the truth, and the mission ends before the contact
            self.infeasible = (f"avoidance infeasible{at}: the sonar's nearest return is {self.hull_gap:.2f} m from "
                               f"the hull, closing {closing:.2f} m a scan, where the predicted track kept "
                               f"{self.plan.clearance:.2f} m (the method's turn, the water's drift: the prediction "
                               f"did not hold)")
        # no track predicted to keep off an obstacle for INFEASIBLE_SCANS, with the hull within half the safe distance
        # of one by the sonar: a prediction's pessimism alone (a drift, a contact's misjudged speed) does not end a
        # mission that the scans say is still clear; it is counted (infeasible_scans) and the best track is flown
        if (self._infeasible_run >= INFEASIBLE_SCANS and self.infeasible is None
                and self.hull_gap < 0.5 * self.settings.safe_distance):
            now, first = self.plan.nearest
            self.infeasible = (f"avoidance infeasible{at}: no track of the vehicle keeps off the obstacle {now:.1f} m "
                               f"away (the best predicted clearance {self.plan.clearance:.2f} m, at "
                               f"{self.plan.speed_factor:.2g} u_d): {self._why(first, context)}")
        return self._penalty

    @property
    def latched(self) -> bool:
        return self._penalty != 0.0

    def _obstacle_points(self, frame: _Frame, reach: float) -> tuple[np.ndarray, np.ndarray]:
        """Every remembered point within ``reach`` of the vehicle where it is now, thinned to PLANNING_CELL, and
        its velocity (a moving contact's, else 0). A still obstacle whose hits fit a circle (a sphere's or a
        cylinder's slice: _Track.observe) stands for that whole circle too, of the largest radius fitted: a scan
        sees only its near side, and its far side is where the vehicle passes once beside it."""
        points, velocities = [], []
        for track in self._tracks:
            now = track.now(frame.time)
            circle = None if track.moving else _whole_circle(track, frame)
            if circle is not None:
                north, east, radius = circle
                now = np.concatenate((now, np.column_stack((north + radius * np.cos(AROUND),
                                                            east + radius * np.sin(AROUND)))))
            near = frame.range_to(now) <= reach
            if not np.any(near):
                continue
            chosen = now[near]
            cells = np.unique(np.floor(chosen / PLANNING_CELL).astype(np.int64), axis=0, return_index=True)[1]
            chosen = chosen[np.sort(cells)]
            points.append(chosen)
            velocity = track.velocity if track.moving and frame.time is not None else np.zeros(2)
            velocities.append(np.broadcast_to(velocity, chosen.shape))
        if not points:
            return np.zeros((0, 2)), np.zeros((0, 2))
        return np.ascontiguousarray(np.concatenate(points)), np.ascontiguousarray(np.concatenate(velocities))

    def _choose(self, frame: _Frame, context: PlanContext) -> Plan:
        p = self.settings
        u_d = context.surge_speed
        reach = u_d * p.track_horizon + 20.0
        points, velocities = self._obstacle_points(frame, reach)
        if not len(points):
            return Plan(0.0, 1.0, math.inf, True, False)
        # what a candidate must keep: the safe distance and the margin -- or, where the vehicle is closer than
        # that already (a release, a late sighting), no less than it has now
        now = float(np.min(np.hypot(points[:, 0] - frame.north, points[:, 1] - frame.east)))
        required = max(p.infeasible_clearance,
                       min(self.settings.safe_distance + p.clearance_margin, now - NOW_TOLERANCE))
        state = np.array([frame.north, frame.east, context.yaw, context.surge, context.yaw_rate])
        drift = np.array(context.drift, dtype=float)
        steps = int(round(p.track_horizon / p.track_step))
        model = context.model.array()

        def clearances(offsets: np.ndarray, factor: float, later: np.ndarray | None = None,
                       floor: float = 0.0) -> np.ndarray:
            speeds = np.full(len(offsets), u_d * factor)
            return predict_clearances(state, drift, context.legs, context.leg_row, context.acceptance_radius,
                                      offsets, offsets if later is None else later, speeds, model, points,
                                      velocities, p.track_step, steps, floor)[:, 0]

        # first the penalty in force and the smaller ones on its side, down to none (the way back): while the held
        # one keeps the clearance at full speed it stays, or gives way to a smaller one that keeps HYSTERESIS more
        # (no chatter between neighbours), and the rest need not be predicted
        held = self._penalty
        ahead = self._crossing_side(frame, reach)
        back = CANDIDATE_OFFSETS[(np.sign(CANDIDATE_OFFSETS) == np.sign(held)) & (np.abs(CANDIDATE_OFFSETS)
                                                                                  < abs(held))]
        offsets = np.unique(np.concatenate(([0.0, held], back)))
        clearance = clearances(offsets, 1.0)
        held_at = int(np.flatnonzero(offsets == held)[0])
        later = self._later
        if later is not None:
            # a plan for the turn ahead is held while it keeps the clearance at full speed, unless one penalty for
            # every leg, no larger than its own on the active leg, keeps HYSTERESIS more
            kept = float(clearances(np.array([held]), 1.0, np.array([later]))[0])
            if self.speed_factor == 1.0 and kept >= required and (ahead == 0 or np.sign(held) != ahead):
                simpler = (np.abs(offsets) <= abs(held)) & (clearance >= required + HYSTERESIS)
                if not np.any(simpler):
                    return Plan(held, 1.0, kept, True, False, later_offset=later)
                choice = int(np.flatnonzero(simpler)[np.argmin(np.abs(offsets[simpler]))])
                self._chosen, self._later = float(offsets[choice]), None
                return Plan(self._chosen, 1.0, float(clearance[choice]), True, False)
        elif self.speed_factor == 1.0 and clearance[held_at] >= required and (ahead == 0 or np.sign(held) != ahead):
            smaller = (np.abs(offsets) < abs(held)) & (clearance >= required + HYSTERESIS)
            choice = held_at if not np.any(smaller) else int(np.flatnonzero(smaller)[np.argmin(
                np.abs(offsets[smaller]))])
            self._chosen = float(offsets[choice])
            return Plan(self._chosen, 1.0, float(clearance[choice]), True, False)
        slow = self._slow_factor(u_d, drift)
        offsets = np.unique(np.append(CANDIDATE_OFFSETS, held))
        for factor in dict.fromkeys((1.0, slow)):
            clearance = clearances(offsets, factor)
            feasible = clearance >= required
            if np.any(feasible):
                self._later = None
                return Plan(self._preferred(offsets, feasible, ahead, clearance - required), factor,
                            float(clearance[np.flatnonzero(offsets == self._chosen)[0]]), True, False)
            turning = self._for_the_turn(offsets, clearances, factor, required, ahead, context)
            if turning is not None:
                return turning
        # none keeps the clearance even slowly: the candidate that keeps the most, slowly, on the side chosen
        self._later = None
        best = int(np.argmax(clearance - 0.5 * (np.sign(offsets) != self._side) * (self._side != 0)))
        self._chosen = float(offsets[best])
        return Plan(self._chosen, slow, float(clearance[best]), False,
                    bool(clearance.max() < p.infeasible_clearance), self._nearest(frame))

    def _for_the_turn(self, offsets: np.ndarray, clearances, factor: float, required: float, ahead: int,
                      context: PlanContext) -> Plan | None:
        """Where no penalty for every leg keeps the clearance: one penalty on the active leg and another on the legs
        after it (what stands on either side of a turn may need the vehicle on opposite sides of the two legs), the
        pair of the least |y_ed| + |y_ed after| that keeps it, on the side already chosen where one does, with
        CHOICE_BUFFER more where one does, behind a crossing contact unless passing ahead takes AHEAD_PENALTY
        less; None where none keeps it or no leg follows the active one."""
        if context.leg_row >= len(context.legs) - 1:
            return None
        first, after = (grid.ravel() for grid in np.meshgrid(offsets, CANDIDATE_OFFSETS, indexing="ij"))
        first, after = first[first != after], after[first != after]
        clearance = clearances(first, factor, after, required)  # one that comes within it is not predicted on
        feasible = clearance >= required
        if not np.any(feasible):
            return None
        if self._side != 0 and np.any(feasible & (np.sign(first) == self._side)):
            feasible &= (np.sign(first) == self._side) | (first == 0.0)
        buffered = feasible & (clearance >= required + CHOICE_BUFFER)
        pool = np.flatnonzero(buffered if np.any(buffered) else feasible)
        cost = np.abs(first) + np.abs(after) + AHEAD_PENALTY * (ahead != 0) * (np.sign(first) == ahead)
        best = int(pool[np.argmin(cost[pool] + 1e-6 * np.abs(first[pool] - self._penalty))])
        self._chosen, self._later = float(first[best]), float(after[best])
        return Plan(self._chosen, factor, float(clearance[best]), True, False, later_offset=self._later)

    def _slow_factor(self, surge_speed: float, drift: np.ndarray) -> float:
        """The lower speed tried, as a share of u_d: ``slow_factor``, but never below SLOW_OVER_DRIFT times the
        water's speed (slowing in a current gives the current the vehicle: it steers less and drifts more)."""
        water = float(np.hypot(*drift))
        return max(self.settings.slow_factor, min(1.0, SLOW_OVER_DRIFT * water / max(surge_speed, 1e-9)))

    def _crossing_side(self, frame: _Frame, reach: float) -> int:
        """The side (+1 right, −1 left of the active leg) that the moving contacts within ``reach`` move towards
        across it, each weighted by its crossing speed over its range (0: none crosses): passing on that side
        crosses a contact's front, a pass that a speed misjudged by a little turns into a collision."""
        weight = 0.0
        for track in self._tracks:
            if not track.moving or frame.time is None:
                continue
            across = float(track.velocity @ frame.normal)
            distance = float(frame.range_to(track.now(frame.time)).min())
            if abs(across) >= CROSSING_SPEED and distance <= reach:
                weight += across / max(distance, 1.0)
        return int(np.sign(weight))

    def _preferred(self, offsets: np.ndarray, feasible: np.ndarray, ahead: int, spare: np.ndarray) -> float:
        """Of the feasible candidates: the smallest penalty, on the side already chosen while one there is feasible
        (no flip across the obstacle's front); with a contact crossing (``ahead``: the side it moves towards),
        behind it, unless passing ahead takes AHEAD_PENALTY less of a penalty -- and, once on a side, the other
        only where it keeps SIDE_MARGIN more than asked (``spare``: each candidate's predicted clearance beyond
        the required one), so that a pass behind that the prediction only just clears does not pull the vehicle
        across the contact's front and back scan after scan. A new choice keeps CHOICE_BUFFER more than asked
        where a candidate on the side chosen does: the one that only just keeps it fails at the next scan's
        prediction, and the next just-kept one the scan after (y_ed -2, -3, -5, ... -25 m in 10 s: hard campaign
        sample 151)."""
        if ahead != 0:
            pool = feasible.copy()
            same_side = feasible & (np.sign(offsets) == self._side)
            if self._side != 0 and np.any(same_side):
                pool &= (np.sign(offsets) == self._side) | (spare >= SIDE_MARGIN)
            cost = np.abs(offsets) + AHEAD_PENALTY * (np.sign(offsets) == ahead)
        else:
            side = self._side
            same_side = feasible & ((np.sign(offsets) == side) | (offsets == 0.0)) if side != 0 else feasible
            pool = same_side if np.any(same_side) else feasible
            cost = np.abs(offsets)
        cost = cost + 1e-6 * np.abs(offsets - self._penalty)
        candidates = np.flatnonzero(pool)
        best = candidates[np.argmin(cost[candidates])]
        # on the side chosen, the smallest penalty that keeps the buffer too, if one does
        buffered = pool & (spare >= CHOICE_BUFFER) & (np.sign(offsets) == np.sign(offsets[best]))
        if np.any(buffered):
            candidates = np.flatnonzero(buffered)
            best = candidates[np.argmin(cost[candidates])]
        self._chosen = float(offsets[best])
        return self._chosen

    def _why(self, first: float, context: PlanContext) -> str:
        """The physical reason an avoidance is infeasible, as far as the rule can tell: seen too late for the turn
        (first seen within two turning radii and the safe distance), the water (a drift of a third of u_d or more),
        a moving contact near, or else no passable gap among the obstacles remembered."""
        radius = 1.0 / context.model.max_turn_rate  # m: u / (r_max u), the turning radius at any speed
        drift = math.hypot(*context.drift)
        needed = 2.0 * radius + self.settings.safe_distance
        if first < needed:
            return (f"seen too late, first {first:.1f} m away, within the {needed:.0f} m that a turn of radius "
                    f"{radius:.0f} m and the safe distance need")
        if drift >= context.surge_speed / 3.0:
            return (f"the water's drift of {drift:.2f} m/s ({drift / context.surge_speed:.0%} of u_d) carries the "
                    f"vehicle onto it; first seen {first:.1f} m away")
        if any(track.moving for track in self._tracks):
            return f"a moving contact near; first seen {first:.1f} m away"
        return f"no passable gap among the obstacles remembered; first seen {first:.1f} m away"

    def _nearest(self, frame: _Frame) -> tuple[float, float]:
        """The nearest remembered obstacle's range now and its range when first seen (m)."""
        ranges = [(float(frame.range_to(t.now(frame.time)).min()), t.first_range) for t in self._tracks
                  if len(t.points)]
        return min(ranges) if ranges else (math.inf, math.inf)

    _chosen: float = 0.0
    _later: float | None = None  # the penalty planned for the legs after the active one, where it differs


def hull_gap(ranges, beam_angles) -> float:
    """The least distance (m) from the hull -- the REMUS 100's capsule on the body x axis, the body origin 0.611 m
    aft of its nose -- to the scan's returns, each at its range along its beam in the fan's plane (a −inf beam,
    closer than the sonar's minimum range, is a touch: 0); inf without a return."""
    rho = np.asarray(ranges, dtype=float)
    angles = np.asarray(beam_angles, dtype=float)
    if np.any(rho == -np.inf):
        return 0.0
    hit = np.isfinite(rho)
    if not np.any(hit):
        return math.inf
    radius = 0.5 * _HULL.diameter
    fore, aft = _HULL.nose_ahead_of_origin - radius, -(_HULL.length - _HULL.nose_ahead_of_origin - radius)
    x, y = rho[hit] * np.cos(angles[hit]), rho[hit] * np.sin(angles[hit])
    return float(max(0.0, np.min(np.hypot(x - np.clip(x, aft, fore), y)) - radius))
