"""Obstacle penalty y_ed from the sonar's ranges (Yao et al. 2020, section 3.1.3; docs/avoidance.md).

Steps 1–2 place every return in the world and in the active leg's frame; Steps 3–5 choose the side to
pass on and the lateral penalty y_ed that the guidance subtracts from the cross-track error
(ȳ_e = y_e − y_ed). The paper holds y_ed "until every ρ is zero", which never releases in its own
scenario (obstacle 2 stays in view while the vehicle passes obstacle 1), and recomputing Steps 3–5 from
every scan flips the side as the visible arc of an obstacle shifts. This module replaces that hold with
a remembered, latched obstacle that is released only on evidence that it has been passed:

- each scan splits into runs of contiguous returning beams, split again where adjacent hit points lie
  more than ``run_split_distance`` + ρ·Δψ_b apart; each run is (part of) one obstacle;
- the obstacles are remembered in world_ned as the hit points seen so far (one per ``MEMORY_CELL``-sized
  cell): a run whose hits lie within ``association_gate`` of an obstacle's remembered points is that
  obstacle (a run that reaches two of them merges them); an obstacle out of the fan (a turn, a dropout, a
  missed scan) is still remembered, and is forgotten only when all of it is farther than
  ``memory_radius`` from the vehicle;
- an obstacle conflicts if one of its points lies ahead of the vehicle along the active leg inside the
  band [min(0, y_ed) − y_es, max(0, y_ed) + y_es]; the nearest conflicting obstacle governs;
- on the first conflict Steps 3–5 (on the obstacle's points not yet passed) choose the side, which is then
  latched, and y_ed is recomputed from the obstacle's points at every scan, never shrinking in magnitude;
- the latch is released only when the obstacle is passed: every point of it lies at least
  ``passing_margin`` behind the vehicle along the leg. Not on its absence from a scan, and not when the
  points still ahead look clear of the path: the vehicle returns to the path across the corridor between
  y_ed and 0, which the obstacle's flank beside it still occupies. Nothing is blacklisted: a released
  obstacle that is found ahead again (after a turn, say) conflicts and latches again;
- a leg switch drops the latch (its side belongs to the old leg's frame) but not the memory: the
  obstacles are judged at once in the new leg's frame.

A contact may move (docs/avoidance.md, "Moving contacts"). Its motion is estimated from the sonar alone: each
scan's hits of an obstacle are fitted with a circle (Kåsa's algebraic fit; a horizontal slice of a sphere or
a cylinder), and the centres of the last ``motion_window`` seconds with a straight line by least squares. An
obstacle whose fitted speed is at least ``moving_speed`` is moving: it is remembered as the whole circle last
fitted to its hits (a scan sees only its near side), carried on at that velocity (not as a smear of cells),
and it is judged where it will be while the
vehicle, at u_d along the leg, is abreast of it -- its points shifted across the leg by the contact's
crossing velocity over the times from reaching its near side to leaving its far side (``passing_margin``
beyond), at most ``motion_horizon`` ahead. Still obstacles, fitted at a speed below ``moving_speed`` or within
3 standard errors of the fit (MOTION_SIGNIFICANCE), are judged exactly as before. An obstacle whose hits fit no
circle (a box) gets its velocity from the scans themselves: each scan's hits registered on the faces that a scan
a second earlier drew (point to line), the shifts of the motion window averaged; a moving one is remembered as
the hits of its last ``motion_window`` seconds, each carried on at the velocity from when it was seen.

The sonar is a horizontal fan, so the vertical penalty z_ed is always 0; it is kept so that the
interfaces carry both penalties, as the paper's error model (ȳ_e, z̄_e) does.

Sign conventions (docs/design.md): ψ positive clockwise from north, y_ec and y_ed positive to the right of
the path; y_ed > 0 passes the obstacle on its right side (vehicle to the right of the path), y_ed < 0 on
the left.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from auv_common.fields import spec, validate
from auv_common.geometry import fan_directions

# A hit counts as ahead only beyond this along-track distance (m): the ±90° beams point abeam, where
# cos(±π/2) ≈ 6e-17 would otherwise put their hits ahead of or behind the vehicle by rounding alone.
_ABEAM_TOLERANCE = 1e-9
# A −inf beam (closer than the sonar's minimum range) is a hit this close along its beam (m): ahead of
# the vehicle when the beam points forward, beside it on the abeam beams -- the limit ρ → 0⁺.
_CONTACT_RANGE = 1e-3
MEMORY_CELL = 0.1  # m: an obstacle remembers one hit point (the latest) per cell of this size
# A circle fitted to a scan's hits of one obstacle counts as a sighting of its centre only when the hits lie
# within this RMS of it (m), on at least FIT_POINTS beams, and its radius is below FIT_RADIUS (m): a run that
# spans two obstacles, or the flat face of a box, fits no circle.
FIT_RESIDUAL = 0.05
FIT_POINTS = 3
FIT_RADIUS = 50.0
# ... and only when its hits go FIT_ARC (rad) round its centre: a box's face fits a circle of tens of metres within
# FIT_RESIDUAL, its hits a few degrees of it (in the logged sightings of 24 hard missions, 448 of 1166 fits to boxes
# spanned less than 20°, against 64 of 6100 to spheres and 31 of 4054 to cylinders), and a moving box taken for such
# a circle was remembered as a disc of 32 m radius (hard sample 4)
FIT_ARC = math.radians(20.0)
MOTION_SIGHTINGS = 4       # sightings before a velocity is fitted, spanning at least half the motion window
MOTION_SIGNIFICANCE = 3.0  # a fitted speed is a motion only if it is this many standard errors of the fit
RADIUS_AGREEMENT = 0.1     # a sighting's fitted radius within this fraction of the recent ones' median
# A window of sightings judges a motion only when its radii span at most this fraction of their median (a steady
# slice): the fan's slice of a sphere that grows or shrinks (the vehicle's depth or pitch changing) moves the
# slice's centre as well -- by metres with the fan fixed to a pitching hull -- and that would pass for motion.
# A window that is not steady leaves the judgement as the last steady one made it.
SLICE_STEADY = 0.1
# a sighting's centre within SIGHTING_GATE + SIGHTING_SPEED × Δt of where the last one and the fitted velocity put
# it (m, m/s): a small arc's fit at the fan's edge can jump metres in a scan, which would pass for a fast contact
SIGHTING_GATE = 0.3
SIGHTING_SPEED = 2.0
# An obstacle that fits no circle (a box) is followed by registering each scan's hits on the faces an earlier scan
# of it drew (point to line: the hits are lines on its faces whatever part of them the beams strike): its shift
# over REGISTRATION_LAG or more (s), from at least REGISTRATION_POINTS hits that fall on the earlier scan's
# faces (segments between its adjacent hits no longer than REGISTRATION_SEGMENT, m), gives a velocity sample;
# the scans of the last REGISTRATION_MEMORY s are kept for it. A face seen alone gives its normal component only
# (the damping keeps the other at 0).
REGISTRATION_LAG = 1.0
REGISTRATION_MEMORY = 2.0
REGISTRATION_POINTS = 4
REGISTRATION_SEGMENT = 4.0
REGISTRATION_DAMPING = 0.01
FACE_ANGLE = math.radians(10.0)  # adjacent segments of a scan in line within this are one face
SWEEP_SAMPLES = 9          # times at which a moving contact's crossing is sampled while the vehicle is abreast
CIRCLE_POINTS = 36         # points on the fitted circle that stand for a moving contact
MIN_CLOSING_SPEED = 0.05   # m/s: a contact that the vehicle closes on more slowly is judged where it is now

RULES = ("predictive", "paper")  # avoidance.rule: auv_guidance.predictive_avoidance, or this module's latch

RIGHT = 1   # pass with the vehicle to the right of the obstacle: y_ed = max y_ec + y_es
LEFT = -1   # pass with the vehicle to the left of the obstacle:  y_ed = min y_ec − y_es


@dataclass(frozen=True)
class AvoidanceSettings:
    """Safe distance and the parameters of the obstacle segmentation, memory and latch (docs/avoidance.md)."""

    safe_distance: float = spec(2.0, "y_es", "m", "safe distance kept between the vehicle and an obstacle",
                                minimum=0.0, maximum=100.0)
    run_split_distance: float = spec(3.0, "", "m", "adjacent hits farther apart than this plus ρ·Δψ_b belong to "
                                     "different obstacles", minimum=0.0, maximum=100.0)
    association_gate: float = spec(8.0, "", "m", "a run of hits this close to an obstacle's remembered points is "
                                   "that obstacle", minimum=0.0, maximum=100.0)
    passing_margin: float = spec(1.0, "", "m", "an obstacle is passed (and released) once all of it lies this far "
                                 "behind the vehicle along the leg (the stern is 0.72 m aft of the origin)",
                                 minimum=0.0, maximum=100.0)
    memory_radius: float = spec(150.0, "", "m", "an obstacle all of whose points are farther than this from the "
                                "vehicle is forgotten", minimum=1.0, maximum=1e5)
    resolution_margin: bool = spec(False, "", "", "add half the beam spacing at the hit range, ρ·Δψ_b/2, to the "
                                   "offsets")
    moving_speed: float = spec(0.1, "", "m/s", "an obstacle whose speed fitted from the scans is at least this is "
                               "a moving contact, judged where it will be when the vehicle is abreast of it",
                               minimum=0.01, maximum=100.0)
    motion_window: float = spec(4.0, "", "s", "the scans of the last this many seconds give a contact's velocity",
                                minimum=0.5, maximum=600.0)
    motion_horizon: float = spec(60.0, "", "s", "a moving contact is predicted at most this far ahead",
                                 minimum=0.0, maximum=3600.0)
    rule: str = spec("predictive", "", "", "how the penalty is chosen: 'predictive' (from the vehicle's predicted "
                     "track, docs/avoidance.md) or 'paper' (the paper's Steps 3-5, held until the obstacle is passed)")
    clearance_margin: float = spec(0.4, "", "m", "predictive rule: predicted clearance asked beyond the safe "
                                    "distance (the prediction's error, the hull's half-width)", minimum=0.0,
                                    maximum=100.0)
    track_horizon: float = spec(50.0, "", "s", "predictive rule: how far ahead the track is predicted",
                                     minimum=1.0, maximum=600.0)
    track_step: float = spec(0.25, "", "s", "predictive rule: time step of the prediction", minimum=0.01,
                                  maximum=5.0)
    slow_factor: float = spec(0.6, "", "", "predictive rule: the speed tried, as a fraction of u_d, when no penalty "
                              "keeps the clearance at full speed", minimum=0.1, maximum=1.0)
    infeasible_clearance: float = spec(0.2, "", "m", "predictive rule: a predicted clearance below this with every "
                                       "candidate is an infeasible avoidance, reported", minimum=0.0, maximum=100.0)
    mpc_response: list[float] = spec([-0.0167, -0.1205, 0.43], "", "", "predictive rule: the MPC's closed loop as "
                                     "r_d = k_y ȳ_e + k_ψ ψ_e + k_r r at 1 m/s (k_y scales with u_d), fitted to runs "
                                     "of the MPC as tuned (docs/avoidance.md): [k_y (rad/s/m), k_ψ (1/s), k_r]")

    def __post_init__(self) -> None:
        validate(self)
        if self.rule not in RULES:
            raise ValueError(f"'rule' = {self.rule!r} is not one of {', '.join(RULES)}")
        if len(self.mpc_response) != 3:
            raise ValueError(f"'mpc_response' needs 3 values [k_y, k_ψ, k_r], got {len(self.mpc_response)}")


def _steps_3_to_5(offsets: np.ndarray, safe_distance: float) -> tuple[float, int]:
    """(y_ed, side) of Steps 3–5 for one obstacle's cross-track offsets y_ec; side 0 when y_ed = 0."""
    if offsets.size == 0:
        return 0.0, 0
    low, high = float(offsets.min()), float(offsets.max())
    # ">=" where the paper has ">": at equality both give y_ed = 0, and 0 should not latch a side
    if low > 0.0:                                   # Step 3: right of the path
        return (0.0, 0) if low >= safe_distance else (low - safe_distance, LEFT)
    if high < 0.0:                                  # Step 4: left of the path
        return (0.0, 0) if -high >= safe_distance else (high + safe_distance, RIGHT)
    # Step 5, on the path; an obstacle that only touches the path (an offset of exactly 0) is on it too,
    # since Steps 3 and 4 ask for strict signs.
    if abs(low) < abs(high):
        return low - safe_distance, LEFT
    return high + safe_distance, RIGHT


def choose_offset(offsets: Sequence[float] | np.ndarray, safe_distance: float) -> float:
    """The paper's Steps 3–5: the lateral penalty y_ed (m) for one obstacle's cross-track offsets y_ec.

    All y_ec > 0 (right of the path): y_ed = 0 if min y_ec > y_es, else min y_ec − y_es (pass left).
    All y_ec < 0 (left of the path): y_ed = 0 if min |y_ec| > y_es, else max y_ec + y_es (pass right).
    Mixed signs (on the path): min y_ec − y_es (left) if |min y_ec| < |max y_ec|, else max y_ec + y_es
    (right); a tie passes right. No offsets at all give 0.
    """
    return _steps_3_to_5(np.asarray(offsets, dtype=float), safe_distance)[0]


def split_runs(ranges: np.ndarray, points: np.ndarray, beam_spacing: float,
               run_split_distance: float) -> list[np.ndarray]:
    """Beam indices of each obstacle in one scan.

    ``ranges`` are ρ_c in beam order with a non-finite value for no return; ``points`` are the hit points
    (ξ_c, η_c), one row per beam (rows without a return are ignored). A run of contiguous returning beams
    is split where adjacent hit points are more than ``run_split_distance`` + ρ·Δψ_b apart, ρ the larger
    of their ranges: that much is the spacing of neighbouring beams on one surface at that range.
    """
    returning = np.flatnonzero(np.isfinite(ranges))
    if returning.size == 0:
        return []
    rho = ranges[returning]
    step = np.diff(points[returning], axis=0)
    jump = np.hypot(step[:, 0], step[:, 1]) > run_split_distance + np.maximum(rho[:-1], rho[1:]) * abs(beam_spacing)
    breaks = np.flatnonzero((np.diff(returning) > 1) | jump) + 1
    return np.split(returning, breaks)


def fit_circle(points: np.ndarray) -> tuple[float, float, float] | None:
    """(ξ_c, η_c, r) of the circle through ``points`` (n × 2) by Kåsa's algebraic least squares, or None when
    the points fit no circle (fewer than FIT_POINTS, collinear, RMS residual above FIT_RESIDUAL, r ≥
    FIT_RADIUS, less than FIT_ARC of it)."""
    points = points[np.all(np.isfinite(points), axis=1)]
    if len(points) < FIT_POINTS:
        return None
    mean = points.mean(axis=0)
    x, y = (points - mean).T                       # centred: better conditioned
    design = np.column_stack((x, y, np.ones_like(x)))
    (d, e, f), *_ = np.linalg.lstsq(design, -(x * x + y * y), rcond=None)
    squared = (d * d + e * e) / 4.0 - f
    if not np.isfinite(squared) or squared <= 0.0:
        return None
    cx, cy, radius = -d / 2.0, -e / 2.0, math.sqrt(squared)
    residual = math.sqrt(float(np.mean((np.hypot(x - cx, y - cy) - radius) ** 2)))
    if radius >= FIT_RADIUS or residual > FIT_RESIDUAL or arc_around(points - mean, cx, cy) < FIT_ARC:
        return None
    return float(cx + mean[0]), float(cy + mean[1]), radius


def arc_around(points: np.ndarray, north: float, east: float) -> float:
    """The angle (rad) round (ξ, η) of the smallest arc that holds every point's bearing from it."""
    bearings = np.sort(np.arctan2(points[:, 1] - east, points[:, 0] - north))
    gaps = np.diff(np.append(bearings, bearings[0] + 2.0 * math.pi))
    return float(2.0 * math.pi - gaps.max())


class _Track:
    """One remembered obstacle: its hit points in world_ned, one per MEMORY_CELL cell, each point's resolution
    margin (ρ·Δψ_b/2 at the range it was seen from, or 0) and when it was seen; and what gives its velocity: the
    sightings of its centre (a circle's), or the shifts of its scans registered on each other (any other shape).
    A moving circle keeps only its latest fitted circle (as seen at ``seen_at``), any other moving shape the hits
    of its last motion window, each carried on at ``velocity`` from when it was seen."""

    def __init__(self, number: int) -> None:
        self.number = number
        self._cells: dict[tuple[int, int], tuple[float, float, float, float]] = {}
        self.points = np.zeros((0, 2))
        self.margins = np.zeros(0)
        self.times = np.zeros(0)                                  # s, when each point was seen
        self.sightings: list[tuple[float, float, float, float]] = []  # (t, ξ_c, η_c, r)
        self.shifts: list[tuple[float, float, float]] = []       # (t, ξ̇, η̇): registered velocity samples
        self._scans: list[tuple[float, np.ndarray]] = []          # (t, hits in beam order) for the registration
        self.circle: tuple[float, float, float, float] | None = None  # (t, ξ_c, η_c, r), the latest fitted
        self.velocity = np.zeros(2)                               # (ξ̇, η̇) m/s, fitted
        self.moving = False
        self.seen_at = 0.0                                        # s, when ``points`` stood there (moving only)
        self.first_range = math.inf                               # m, its range when first seen

    def add(self, points: np.ndarray, margins: np.ndarray, time: float | None = None) -> None:
        seen = 0.0 if time is None else time
        for (north, east), margin in zip(points, margins, strict=True):
            self._cells[(math.floor(north / MEMORY_CELL), math.floor(east / MEMORY_CELL))] = (north, east, margin,
                                                                                             seen)
        self._refresh()

    def observe(self, time: float, points: np.ndarray, margins: np.ndarray, settings: AvoidanceSettings) -> None:
        """This scan's hits of the obstacle at ``time`` (s), already added: a sighting of its centre if they fit a
        circle, the velocity refitted over the motion window (from a steady slice: SLICE_STEADY), and, if it moves, its
        memory replaced by the whole of its latest fitted circle (a scan sees only the near side of it) and this
        scan's hits."""
        circle = fit_circle(points)
        self.sightings = [s for s in self.sightings if s[0] >= time - settings.motion_window]
        self.shifts = [s for s in self.shifts if s[0] >= time - settings.motion_window]
        shift = self._register(time, points)
        if shift is not None:
            self.shifts.append((time, *shift))
        if circle is not None:
            median = float(np.median([s[3] for s in self.sightings])) if self.sightings else circle[2]
            # a sighting whose radius disagrees with the recent ones is a poor fit (range noise on a small arc
            # moves its centre by decimetres): it would pass for motion
            if abs(circle[2] - median) <= RADIUS_AGREEMENT * median and self._in_gate(time, circle):
                self.sightings.append((time, circle[0], circle[1], circle[2]))
                self.circle = (time, *circle)
        span = self.sightings[-1][0] - self.sightings[0][0] if self.sightings else 0.0
        if len(self.sightings) >= MOTION_SIGHTINGS and span >= settings.motion_window / 2.0:
            t, north, east, radii = np.array(self.sightings).T
            if radii.max() - radii.min() > SLICE_STEADY * float(np.median(radii)):
                self._carry_circle(time, points, margins)  # a changing slice: the judgement stands as it was
                return
            centred = t - t.mean()
            spread = centred @ centred
            self.velocity = np.array([centred @ (north - north.mean()), centred @ (east - east.mean())]) / spread
            # the speed's standard error from the line fit's residuals (both axes, n − 2 degrees of freedom each):
            # with range noise the centres of a still obstacle's small arcs jitter by decimetres, and a fitted
            # speed that its own scatter explains is no motion
            residuals = np.concatenate((north - north.mean() - self.velocity[0] * centred,
                                        east - east.mean() - self.velocity[1] * centred))
            error = math.sqrt(float(residuals @ residuals) / (2 * (len(t) - 2)) / spread)
            speed = float(np.hypot(*self.velocity))
            self.moving = bool(speed >= settings.moving_speed and speed >= MOTION_SIGNIFICANCE * error)
        elif len(self.sightings) < MOTION_SIGHTINGS:
            self._registered_motion(settings)
            if self.moving:
                # remembered as its recent faces, each hit carried on from when it was seen (not its trail)
                recent = self.times >= time - settings.motion_window
                self._cells = {key: value for key, value, keep in zip(self._cells, self._cells.values(), recent,
                                                                      strict=True) if keep}
                self._refresh()
                return
        self._carry_circle(time, points, margins)

    def _carry_circle(self, time: float, points: np.ndarray, margins: np.ndarray) -> None:
        """A moving circle's memory: the whole of its latest fitted circle, of the largest radius of the window's
        fits (never a smaller obstacle than it has been seen to be), and this scan's hits, each carried on from when
        it was seen (the circle may be a scan or more old: what the sonar sees now is never dropped)."""
        if not (self.moving and self.circle is not None):
            return
        seen_at, north, east, radius = self.circle
        radius = max((s[3] for s in self.sightings), default=radius)
        around = np.linspace(0.0, 2.0 * math.pi, CIRCLE_POINTS, endpoint=False)
        self._cells = {}
        self.add(np.column_stack((north + radius * np.cos(around), east + radius * np.sin(around))),
                 np.full(CIRCLE_POINTS, float(margins.max()) if margins.size else 0.0), seen_at)
        if seen_at != time and len(points):
            self.add(points, margins, time)
        self.seen_at = seen_at

    def _register(self, time: float, points: np.ndarray) -> tuple[float, float] | None:
        """The velocity (ξ̇, η̇) that registers this scan's hits on the faces of the latest scan at least
        REGISTRATION_LAG older (two Gauss-Newton steps of point-to-line ICP), or None: no such scan, too few hits on
        its faces, a shift beyond SIGHTING_SPEED. The scan is kept for the next ones."""
        points = points[np.all(np.isfinite(points), axis=1)]
        earlier = [scan for scan in self._scans if time - scan[0] >= REGISTRATION_LAG]
        self._scans = [scan for scan in self._scans if time - scan[0] <= REGISTRATION_MEMORY] + [(time, points)]
        if not earlier or len(points) < REGISTRATION_POINTS:
            return None
        seen, reference = earlier[-1]
        elapsed = time - seen
        start, step = reference[:-1], np.diff(reference, axis=0)
        length = np.hypot(step[:, 0], step[:, 1])
        face = (length > 1e-6) & (length <= REGISTRATION_SEGMENT)
        # a face is three hits in a line or more: a segment in line with a neighbour (a chord across a corner is
        # in line with neither, and would bias the shift)
        heading = np.arctan2(step[:, 1], step[:, 0])
        turn = np.abs((np.diff(heading) + math.pi) % (2.0 * math.pi) - math.pi) <= FACE_ANGLE
        in_line = np.zeros(len(step), dtype=bool)
        in_line[:-1] |= turn & face[1:]
        in_line[1:] |= turn & face[:-1]
        face &= in_line
        if not np.any(face):
            return None
        start, step, length = start[face], step[face], length[face]
        tangent = step / length[:, None]
        normal = np.column_stack((-tangent[:, 1], tangent[:, 0]))
        reach = SIGHTING_GATE + SIGHTING_SPEED * elapsed
        shift = np.zeros(2)
        for _ in range(2):
            moved = points - shift
            relative = moved[:, None, :] - start[None, :, :]
            along = np.einsum("ijk,jk->ij", relative, tangent) / length[None, :]
            foot = np.clip(along, 0.0, 1.0)
            gap = relative - foot[:, :, None] * step[None, :, :]
            nearest = np.argmin(np.einsum("ijk,ijk->ij", gap, gap), axis=1)
            rows = np.arange(len(points))
            residual = np.einsum("ij,ij->i", relative[rows, nearest], normal[nearest])
            on_face = (along[rows, nearest] > 0.0) & (along[rows, nearest] < 1.0) & (np.abs(residual) <= reach)
            if np.count_nonzero(on_face) < REGISTRATION_POINTS:
                return None
            normals, residuals = normal[nearest[on_face]], residual[on_face]
            hessian = normals.T @ normals + REGISTRATION_DAMPING * len(residuals) * np.eye(2)
            shift = shift + np.linalg.solve(hessian, normals.T @ residuals)
        velocity = shift / elapsed
        if float(np.hypot(*velocity)) > SIGHTING_SPEED:
            return None
        return float(velocity[0]), float(velocity[1])

    def _registered_motion(self, settings: AvoidanceSettings) -> None:
        """The velocity of an obstacle that fits no circle: the mean of the window's registered samples, a motion
        when at least ``moving_speed`` and MOTION_SIGNIFICANCE standard errors of the mean."""
        if len(self.shifts) < MOTION_SIGHTINGS or self.shifts[-1][0] - self.shifts[0][0] < settings.motion_window / 2:
            return
        samples = np.array([shift[1:] for shift in self.shifts])
        self.velocity = samples.mean(axis=0)
        scatter = samples - self.velocity
        error = math.sqrt(float(np.sum(scatter * scatter)) / (2 * (len(samples) - 1)) / len(samples))
        speed = float(np.hypot(*self.velocity))
        self.moving = bool(speed >= settings.moving_speed and speed >= MOTION_SIGNIFICANCE * error)

    def _in_gate(self, time: float, circle: tuple[float, float, float]) -> bool:
        """Whether a fitted centre lies where the window's last sighting and the fitted velocity put it (SIGHTING_GATE
        + SIGHTING_SPEED × Δt); any centre does when the window holds no sighting."""
        if not self.sightings:
            return True
        seen, north, east, _ = self.sightings[-1]
        elapsed = time - seen
        expected = np.array([north, east]) + self.velocity * elapsed
        return math.hypot(circle[0] - expected[0], circle[1] - expected[1]) <= SIGHTING_GATE + SIGHTING_SPEED * elapsed

    def now(self, time: float | None) -> np.ndarray:
        """The remembered points where they are at ``time`` (s): moved on by the velocity, from when each was seen,
        if the obstacle moves."""
        if not self.moving or time is None:
            return self.points
        return self.points + self.velocity * (time - self.times)[:, None]

    def absorb(self, other: _Track) -> None:
        self._cells.update(other._cells)
        self._refresh()

    def _refresh(self) -> None:
        values = np.array(list(self._cells.values()), dtype=float).reshape(-1, 4)
        self.points, self.margins, self.times = values[:, :2], values[:, 2], values[:, 3]

    def distance_to(self, points: np.ndarray, time: float | None = None) -> float:
        """Smallest distance between ``points`` (n × 2) and the remembered ones where they are at ``time`` (m)."""
        if not len(self.points) or not len(points):
            return math.inf
        step = points[:, None, :] - self.now(time)[None, :, :]
        return float(np.sqrt(np.min(np.einsum("ijk,ijk->ij", step, step))))


@dataclass(frozen=True)
class _Frame:
    """The vehicle and the active leg: where a remembered point lies relative to both."""

    north: float
    east: float
    leg_start: np.ndarray     # (ξ_k, η_k)
    tangent: np.ndarray       # (cos ψ_F, sin ψ_F)
    normal: np.ndarray        # (−sin ψ_F, cos ψ_F): y positive to the right of the path
    time: float | None = None  # s, the scan's (None: no moving contacts are followed)
    speed: float = 0.0         # m/s, the vehicle's along the leg (u_d)

    def along(self, points: np.ndarray) -> np.ndarray:
        """x_ec − x_e of each point: ahead of the vehicle along the leg when positive."""
        return (points - (self.north, self.east)) @ self.tangent

    def cross(self, points: np.ndarray) -> np.ndarray:
        """y_ec of each point (Step 2)."""
        return (points - self.leg_start) @ self.normal

    def range_to(self, points: np.ndarray) -> np.ndarray:
        return np.hypot(points[:, 0] - self.north, points[:, 1] - self.east)


class ObstacleAvoidance:
    """The lateral penalty y_ed from successive sonar scans, with a remembered, latched obstacle.

    Call :meth:`update` with every scan (or with ``ranges=None`` to judge the remembered obstacles
    without a new scan, as at a leg switch); it returns y_ed, which holds until the next update.
    """

    # A run of hits that touches a moving contact's track and another is the nearer's, neither merged (the predictive
    # rule: a still obstacle merged into a moving contact would be carried off with it in its predicted track). The
    # paper's rule merges them, the safe mistake of step 2: kept apart, three missions of its default campaign with
    # two moving contacts collided that its merge passes at 1.83-2.30 m (2026-12-24, paired).
    KEEP_CONTACTS_APART = False

    def __init__(self, settings: AvoidanceSettings | None = None) -> None:
        self.settings = settings or AvoidanceSettings()
        self._leg_index: int | None = None
        self._latches = 0
        self._releases = 0
        self._numbers = 0
        self._tracks: list[_Track] = []
        self._drop_latch()

    def _drop_latch(self) -> None:
        self._penalty = 0.0                          # y_ed (m)
        self._side = 0
        self._latched: _Track | None = None

    def reset(self) -> None:
        """Forget the latch, every remembered obstacle and the leg (the counters are kept)."""
        self._drop_latch()
        self._tracks = []
        self._leg_index = None

    @property
    def cross_offset(self) -> float:
        """y_ed (m): positive passes with the vehicle to the right of the path."""
        return self._penalty

    @property
    def vertical_offset(self) -> float:
        """z_ed (m): always 0, the sonar fan being horizontal."""
        return 0.0

    @property
    def latched(self) -> bool:
        """Whether an obstacle is being avoided."""
        return self._latched is not None

    @property
    def side(self) -> int:
        """+1 passing right (y_ed > 0), −1 passing left, 0 when not latched."""
        return self._side

    @property
    def latches(self) -> int:
        """Obstacles latched since construction."""
        return self._latches

    @property
    def releases(self) -> int:
        """Latches released because the obstacle was passed (not those dropped at a leg switch)."""
        return self._releases

    @property
    def remembered(self) -> int:
        """Obstacles remembered now."""
        return len(self._tracks)

    @property
    def obstacle_centroid(self) -> tuple[float, float] | None:
        """(ξ, η) mean of the latched obstacle's remembered points (m), None when not latched."""
        if self._latched is None:
            return None
        north, east = self._latched.points.mean(axis=0)
        return float(north), float(east)

    def update(self, ranges: Sequence[float] | np.ndarray | None, beam_angles: Sequence[float] | np.ndarray,
               north: float, east: float, yaw: float, leg_index: int,
               leg_start_north: float, leg_start_east: float, path_yaw: float,
               time: float | None = None, speed: float = 0.0, pitch: float | None = None) -> float:
        """Process one scan (None: none) and return the lateral penalty y_ed (m).

        ``ranges`` ρ_c (m): +inf no return, −inf a hit closer than the sonar's minimum range (taken as a
        hit just ahead along its beam), NaN no return. ``beam_angles`` (rad) relative to the heading, evenly
        spaced. (``north``, ``east``) = (ξ, η) and ``yaw`` = ψ of the vehicle; the active leg ``leg_index``
        starts at (ξ_k, η_k) = (``leg_start_north``, ``leg_start_east``) with horizontal direction ψ_F =
        ``path_yaw``. A change of ``leg_index`` drops the latch (not the remembered obstacles) first.
        ``time`` (s) of the scan and the vehicle's ``speed`` along the leg (m/s, u_d) let moving contacts be
        followed; without a time every obstacle is taken as still. ``pitch`` (rad): the scan's fan is fixed to the
        hull and was pitched so (None: a level fan, in the horizontal plane).
        """
        if leg_index != self._leg_index:
            self._drop_latch()
            self._leg_index = leg_index
        if ranges is not None:
            self._remember(ranges, beam_angles, north, east, yaw, time, pitch)
        frame = _Frame(north, east, np.array([leg_start_north, leg_start_east]),
                       np.array([math.cos(path_yaw), math.sin(path_yaw)]),
                       np.array([-math.sin(path_yaw), math.cos(path_yaw)]), time, speed)
        self._forget(frame)
        # The band uses the penalty in force when the update began: on a release that is the corridor the
        # vehicle still has to cross on its way back to the path.
        in_force = self._penalty
        if self._latched is not None:
            self._follow(frame)
        if self._latched is None:
            self._latch_nearest_conflict(frame, in_force)
        return self._penalty

    # -- memory -------------------------------------------------------------------------------------------
    def _remember(self, ranges: Sequence[float] | np.ndarray, beam_angles: Sequence[float] | np.ndarray,
                  north: float, east: float, yaw: float, time: float | None, pitch: float | None = None) -> None:
        """Step 1 for every beam; each run joins the remembered obstacle it touches, or becomes a new one. A pitched
        fan's hit lies ρ along its beam, its horizontal place ρ times the beam's horizontal part."""
        rho = np.array(ranges, dtype=float)
        angles = np.asarray(beam_angles, dtype=float)
        if rho.shape != angles.shape or rho.ndim != 1:
            raise ValueError(f"{rho.size} ranges for {angles.size} beam angles")
        rho[np.isneginf(rho)] = _CONTACT_RANGE
        rho[~np.isfinite(rho)] = np.nan             # no return: NaN carries through the arithmetic silently
        spacing = abs(float(angles[1] - angles[0])) if angles.size > 1 else 0.0     # Δψ_b
        if pitch:
            horizontal = fan_directions(yaw, pitch, angles)[:, :2]
            points = np.column_stack((north + rho * horizontal[:, 0], east + rho * horizontal[:, 1]))
        else:
            headings = yaw + angles                                                  # ψ_c
            points = np.column_stack((north + rho * np.cos(headings), east + rho * np.sin(headings)))  # Step 1
        margins = 0.5 * rho * spacing if self.settings.resolution_margin else np.zeros_like(rho)
        gate = self.settings.association_gate
        seen: dict[_Track, list[np.ndarray]] = {}    # this scan's beams of each obstacle
        for run in split_runs(rho, points, spacing, self.settings.run_split_distance):
            touched = [t for t in self._tracks if t.distance_to(points[run], time) <= gate]
            if self.KEEP_CONTACTS_APART and len(touched) > 1 and any(t.moving for t in touched):
                # two contacts passing near each other are not one: the run is the nearer's, and neither is merged
                touched = [min(touched, key=lambda t: t.distance_to(points[run], time))]
            if not touched:
                self._numbers += 1
                touched = [_Track(self._numbers)]
                touched[0].first_range = float(np.nanmin(rho[run]))  # how far away it was first seen
                self._tracks.append(touched[0])
            keep = touched[0]
            for other in touched[1:]:        # the run joins two remembered obstacles: they are one
                keep.absorb(other)
                self._tracks.remove(other)
                seen.setdefault(keep, []).extend(seen.pop(other, []))
                if self._latched is other:
                    self._latched = keep
            keep.add(points[run], margins[run], time)
            seen.setdefault(keep, []).append(run)
        if time is not None:
            for track, runs in seen.items():
                beams = np.concatenate(runs)
                track.observe(time, points[beams], margins[beams], self.settings)

    def _forget(self, frame: _Frame) -> None:
        radius = self.settings.memory_radius
        self._tracks = [t for t in self._tracks
                        if t is self._latched or frame.range_to(t.now(frame.time)).min() <= radius]

    def _judged(self, track: _Track, frame: _Frame) -> tuple[np.ndarray, np.ndarray]:
        """(points, margins) the track is judged by: its remembered points if it is still; if it moves, its
        points now, shifted across the leg by its crossing velocity over the times at which the vehicle will be
        abreast of it (from reaching its nearest point to passing its farthest by ``passing_margin``)."""
        now = track.now(frame.time)
        if not track.moving or frame.time is None:
            return now, track.margins
        closing = frame.speed - float(track.velocity @ frame.tangent)
        if closing < MIN_CLOSING_SPEED:
            return now, track.margins
        along = frame.along(now)
        first = max(float(along.min()), 0.0) / closing
        last = min((float(along.max()) + self.settings.passing_margin) / closing, self.settings.motion_horizon)
        if last <= first:
            return now, track.margins
        crossing = float(track.velocity @ frame.normal) * np.linspace(first, last, SWEEP_SAMPLES)
        swept = now[None, :, :] + crossing[:, None, None] * frame.normal[None, None, :]
        return swept.reshape(-1, 2), np.tile(track.margins, SWEEP_SAMPLES)

    # -- the latch ----------------------------------------------------------------------------------------
    def _not_passed(self, track: _Track, frame: _Frame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(low y_ec, high y_ec, along) of the track's points not yet passed."""
        points, margins = self._judged(track, frame)
        along = frame.along(points)
        keep = along > -self.settings.passing_margin
        cross = frame.cross(points[keep])
        return cross - margins[keep], cross + margins[keep], along[keep]

    def _follow(self, frame: _Frame) -> None:
        """Widen y_ed from the latched obstacle's points, or release it once it is passed."""
        low, high, _ = self._not_passed(self._latched, frame)
        y_es = self.settings.safe_distance
        if low.size:
            if self._side == RIGHT:
                self._penalty = max(self._penalty, float(high.max()) + y_es)
            else:
                self._penalty = min(self._penalty, float(low.min()) - y_es)
            return
        self._releases += 1
        self._drop_latch()

    def _latch_nearest_conflict(self, frame: _Frame, in_force: float) -> None:
        y_es = self.settings.safe_distance
        band_low, band_high = min(0.0, in_force) - y_es, max(0.0, in_force) + y_es
        candidates = []
        for track in self._tracks:
            low, high, along = self._not_passed(track, frame)
            ahead = along > _ABEAM_TOLERANCE
            conflict = ahead & (high >= band_low) & (low <= band_high)
            if np.any(conflict):
                candidates.append((float(frame.range_to(track.now(frame.time)).min()), track.number, track, low,
                                   high))
        # the nearest that Steps 3–5 find in the way governs; one they see clear of the path itself (on the
        # band's edge, or in the band just widened by a released penalty) does not hide a farther one
        for _, _, track, low, high in sorted(candidates, key=lambda c: c[:2]):
            penalty, side = _steps_3_to_5(np.concatenate((low, high)), y_es)
            if side != 0:
                self._penalty, self._side, self._latched = penalty, side, track
                self._latches += 1
                return
