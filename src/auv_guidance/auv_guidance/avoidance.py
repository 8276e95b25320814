"""Obstacle penalty y_ed from the sonar's ranges (Yao et al. 2020, section 3.1.3; SPEC §5).

Steps 1–2 place every return in the active leg's frame; Steps 3–5 choose the side to pass on and the
lateral penalty y_ed that the guidance subtracts from the cross-track error (ȳ_e = y_e − y_ed). The paper
holds y_ed "until every ρ is zero", which never releases in its own scenario (obstacle 2 stays in view
while the vehicle passes obstacle 1), and recomputing Steps 3–5 from every scan flips the side as the
visible arc of an obstacle shifts. SPEC §5 replaces that hold with a conflict-and-latch rule, implemented
here:

- each scan splits into runs of contiguous returning beams, split again where adjacent hit points lie
  more than ``run_split_distance`` + ρ·Δψ_b apart; each run is one obstacle;
- a run conflicts if one of its hits lies ahead of the vehicle (x_ec > x_e) inside the band
  [min(0, y_ed) − y_es, max(0, y_ed) + y_es]; the nearest conflicting run governs;
- on the first conflict Steps 3–5 choose the side, which is then latched; while latched the obstacle is
  followed from scan to scan by its hit centroid (within ``association_gate``) and y_ed is recomputed from
  its hits, never shrinking in magnitude;
- the latch is released (y_ed → 0) once the obstacle has no hit ahead; a released obstacle is not latched
  again on the same leg, and a leg switch clears every latch.

The sonar is a horizontal fan, so the vertical penalty z_ed is always 0; it is kept so that the
interfaces carry both penalties, as the paper's error model (ȳ_e, z̄_e) does.

Sign conventions (SPEC §1, §3): ψ positive clockwise from north, y_ec and y_ed positive to the right of
the path; y_ed > 0 passes the obstacle on its right side (vehicle to the right of the path), y_ed < 0 on
the left.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from auv_common.fields import spec, validate

# A hit counts as ahead only beyond this along-track distance (m): the ±90° beams point abeam, where
# cos(±π/2) ≈ 6e-17 would otherwise put their hits ahead of or behind the vehicle by rounding alone.
_ABEAM_TOLERANCE = 1e-9

RIGHT = 1   # pass with the vehicle to the right of the obstacle: y_ed = max y_ec + y_es
LEFT = -1   # pass with the vehicle to the left of the obstacle:  y_ed = min y_ec − y_es


@dataclass(frozen=True)
class AvoidanceSettings:
    """Safe distance and the parameters of SPEC §5's obstacle segmentation and latch."""

    safe_distance: float = spec(2.0, "y_es", "m", "safe distance kept between the vehicle and an obstacle",
                                minimum=0.0, maximum=100.0)
    run_split_distance: float = spec(3.0, "", "m", "adjacent hits farther apart than this plus ρ·Δψ_b belong to "
                                     "different obstacles", minimum=0.0, maximum=100.0)
    association_gate: float = spec(8.0, "", "m", "largest centroid shift between scans for the same obstacle",
                                   minimum=0.0, maximum=100.0)
    resolution_margin: bool = spec(False, "", "", "add half the beam spacing at the hit range, ρ·Δψ_b/2, to the "
                                   "offsets")

    def __post_init__(self) -> None:
        validate(self)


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
    """Beam indices of each obstacle in one scan (SPEC §5).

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


@dataclass(frozen=True)
class _Obstacle:
    """One run of a scan in the active leg's frame."""

    low: np.ndarray          # y_ec of each hit, minus the resolution margin when it is on (m)
    high: np.ndarray         # y_ec of each hit, plus the resolution margin (m)
    ahead: np.ndarray        # x_ec > x_e for each hit
    centroid: np.ndarray     # mean hit point (ξ, η) (m)
    nearest: float           # smallest ρ_c of the run (m)

    def offsets(self) -> np.ndarray:
        return np.concatenate((self.low, self.high))

    def conflicts(self, band_low: float, band_high: float) -> bool:
        return bool(np.any(self.ahead & (self.high >= band_low) & (self.low <= band_high)))


class ObstacleAvoidance:
    """The lateral penalty y_ed from successive sonar scans, with SPEC §5's latch.

    Call :meth:`update` with every scan; it returns y_ed, which holds until the next scan.
    """

    def __init__(self, settings: AvoidanceSettings | None = None) -> None:
        self.settings = settings or AvoidanceSettings()
        self._leg_index: int | None = None
        self._latches = 0
        self._releases = 0
        self._clear()

    def _clear(self) -> None:
        self._penalty = 0.0                          # y_ed (m)
        self._side = 0
        self._centroid: np.ndarray | None = None     # hit centroid of the latched obstacle
        self._released: list[np.ndarray] = []        # hit centroids of the obstacles released on this leg

    def reset(self) -> None:
        """Forget the latch, the released obstacles and the leg (the counters are kept)."""
        self._clear()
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
        return self._centroid is not None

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
        """Latches released because the obstacle was passed (not those cleared by a leg switch)."""
        return self._releases

    @property
    def obstacle_centroid(self) -> tuple[float, float] | None:
        """(ξ, η) hit centroid of the latched obstacle (m), None when not latched."""
        return None if self._centroid is None else (float(self._centroid[0]), float(self._centroid[1]))

    def update(self, ranges: Sequence[float] | np.ndarray, beam_angles: Sequence[float] | np.ndarray,
               north: float, east: float, yaw: float, leg_index: int,
               leg_start_north: float, leg_start_east: float, path_yaw: float) -> float:
        """Process one scan and return the lateral penalty y_ed (m).

        ``ranges`` ρ_c (m): +inf no return, −inf a hit closer than the sonar's minimum range (taken as a
        hit at range 0), NaN no return. ``beam_angles`` (rad) relative to the heading, evenly spaced.
        (``north``, ``east``) = (ξ, η) and ``yaw`` = ψ of the vehicle; the active leg ``leg_index`` starts
        at (ξ_k, η_k) = (``leg_start_north``, ``leg_start_east``) with horizontal direction ψ_F =
        ``path_yaw``. A change of ``leg_index`` clears the latch and the released obstacles first.
        """
        if leg_index != self._leg_index:
            self._clear()
            self._leg_index = leg_index
        obstacles = self._obstacles(ranges, beam_angles, north, east, yaw,
                                    leg_start_north, leg_start_east, path_yaw)
        # The band uses the penalty in force when the scan arrived: on a release that is the corridor the
        # vehicle still has to cross on its way back to the path.
        in_force = self._penalty
        if self._centroid is not None:
            self._follow(obstacles)
        if self._centroid is None:
            self._latch_nearest_conflict(obstacles, in_force)
        return self._penalty

    def _obstacles(self, ranges: Sequence[float] | np.ndarray, beam_angles: Sequence[float] | np.ndarray,
                   north: float, east: float, yaw: float, leg_start_north: float, leg_start_east: float,
                   path_yaw: float) -> list[_Obstacle]:
        """Steps 1–2 for every beam, grouped into one :class:`_Obstacle` per run."""
        rho = np.array(ranges, dtype=float)
        angles = np.asarray(beam_angles, dtype=float)
        if rho.shape != angles.shape or rho.ndim != 1:
            raise ValueError(f"{rho.size} ranges for {angles.size} beam angles")
        rho[np.isneginf(rho)] = 0.0
        rho[~np.isfinite(rho)] = np.nan             # no return: NaN carries through the arithmetic silently
        spacing = abs(float(angles[1] - angles[0])) if angles.size > 1 else 0.0     # Δψ_b
        headings = yaw + angles                                                      # ψ_c
        points = np.column_stack((north + rho * np.cos(headings), east + rho * np.sin(headings)))  # Step 1
        s, c = np.sin(path_yaw), np.cos(path_yaw)
        offsets = -s * (points[:, 0] - leg_start_north) + c * (points[:, 1] - leg_start_east)     # Step 2: y_ec
        # x_ec − x_e = ρ_c cos(ψ_c − ψ_F), formed directly rather than as a difference of two along-track
        # positions, so that only _ABEAM_TOLERANCE decides for the abeam beams. A hit at range 0 lies
        # ahead when its beam points forward: the limit ρ → 0⁺, which keeps a latch while in contact.
        forward = np.cos(headings - path_yaw)
        ahead = np.where(rho > 0.0, rho * forward, forward) > _ABEAM_TOLERANCE
        margin = 0.5 * rho * spacing if self.settings.resolution_margin else np.zeros_like(rho)
        return [_Obstacle(low=offsets[run] - margin[run], high=offsets[run] + margin[run], ahead=ahead[run],
                          centroid=points[run].mean(axis=0), nearest=float(rho[run].min()))
                for run in split_runs(rho, points, spacing, self.settings.run_split_distance)]

    def _follow(self, obstacles: list[_Obstacle]) -> None:
        """Track the latched obstacle: widen y_ed from its hits, or release it once none lies ahead."""
        gate = self.settings.association_gate
        distances = [float(np.linalg.norm(o.centroid - self._centroid)) for o in obstacles]
        match = int(np.argmin(distances)) if distances else -1
        if match >= 0 and distances[match] <= gate:
            obstacle = obstacles[match]
            self._centroid = obstacle.centroid
            if np.any(obstacle.ahead):
                y_es = self.settings.safe_distance
                if self._side == RIGHT:
                    self._penalty = max(self._penalty, float(obstacle.high.max()) + y_es)
                else:
                    self._penalty = min(self._penalty, float(obstacle.low.min()) - y_es)
                return
        self._released.append(self._centroid)
        self._releases += 1
        self._penalty, self._side, self._centroid = 0.0, 0, None

    def _latch_nearest_conflict(self, obstacles: list[_Obstacle], in_force: float) -> None:
        y_es, gate = self.settings.safe_distance, self.settings.association_gate
        band_low, band_high = min(0.0, in_force) - y_es, max(0.0, in_force) + y_es
        candidates = [o for o in obstacles
                      if o.conflicts(band_low, band_high)
                      and not any(np.linalg.norm(o.centroid - r) <= gate for r in self._released)]
        if not candidates:
            return
        nearest = min(candidates, key=lambda o: o.nearest)
        penalty, side = _steps_3_to_5(nearest.offsets(), y_es)
        if side == 0:
            # Steps 3–5 see the obstacle clear of the path itself (possible when the band was widened by
            # the penalty just released): nothing to hold.
            return
        self._penalty, self._side, self._centroid = penalty, side, nearest.centroid
        self._latches += 1
