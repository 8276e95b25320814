"""The obstacle penalty y_ed: the paper's Steps 3–5 and the remembered, latched obstacle of docs/avoidance.md.

Hand cases use a north-pointing leg from the origin (ψ_F = 0), so that a hit's cross-track offset y_ec is
its east coordinate, and "walls": hits on a line across the path D metres ahead of the vehicle, beam
31 + j reading D / cos(3j°) at the offset D tan(3j°). The paper's cases scan its own obstacles with the
real sonar core along legs 6 → 7 and 8 → 9 of config/scenarios/paper.yaml.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
import yaml

from auv_guidance.avoidance import (
    _ABEAM_TOLERANCE,
    LEFT,
    RIGHT,
    AvoidanceSettings,
    ObstacleAvoidance,
    choose_offset,
    split_runs,
)
from auv_model.world import ObstacleWorld, Sphere
from auv_sonar.sonar import Sonar

from conftest import PAPER_SCENARIO

SCENARIO = yaml.safe_load(PAPER_SCENARIO.read_text())
Y_ES = float(SCENARIO["safe_distance"])
WAYPOINTS = np.array(SCENARIO["waypoints"], dtype=float)       # p_1 … p_10 of the paper
PAPER_WORLD = ObstacleWorld(spheres=tuple(Sphere(tuple(map(float, o["center"])), float(o["radius"]))
                                          for o in SCENARIO["obstacles"]))
SONAR = Sonar()
ANGLES = SONAR.relative_angles
CENTRE = 30                                   # the beam straight ahead
SPACING = ANGLES[1] - ANGLES[0]               # Δψ_b = 3°
NO_RETURN = np.full(len(ANGLES), np.inf)


def wall(distance: float, beams: range) -> np.ndarray:
    """Ranges of hits on a line across a north-pointing path, ``distance`` ahead, on beams 31 + j."""
    ranges = NO_RETURN.copy()
    for j in beams:
        ranges[CENTRE + j] = distance / math.cos(j * SPACING)
    return ranges


def offset(distance: float, j: int) -> float:
    """y_ec of the wall hit on beam 31 + j, for a vehicle on the path."""
    return distance * math.tan(j * SPACING)


def scan_north(avoidance: ObstacleAvoidance, ranges: np.ndarray, north: float = 0.0, east: float = 0.0,
               leg: int = 0) -> float:
    """One update for a vehicle heading north at (ξ, η) on the leg from the origin towards north."""
    return avoidance.update(ranges, ANGLES, north, east, 0.0, leg, 0.0, 0.0, 0.0)


# ---- Steps 3–5 ---------------------------------------------------------------------------------------

def test_obstacle_right_of_path_beyond_safe_distance_needs_no_penalty():
    assert choose_offset([2.5, 4.0, 6.0], 2.0) == 0.0


def test_obstacle_right_of_path_within_safe_distance_passes_left():
    assert choose_offset([1.0, 3.0, 6.0], 2.0) == pytest.approx(1.0 - 2.0)


def test_obstacle_left_of_path_beyond_safe_distance_needs_no_penalty():
    assert choose_offset([-7.0, -2.5], 2.0) == 0.0


def test_obstacle_left_of_path_within_safe_distance_passes_right():
    assert choose_offset([-4.0, -0.5], 2.0) == pytest.approx(-0.5 + 2.0)


def test_obstacle_on_path_reaching_farther_left_passes_right():
    # the paper's obstacle 1 seen from leg 6 -> 7: y_ec spans -6.4 ... +3.6
    assert choose_offset([-6.4, -1.4, 3.6], 2.0) == pytest.approx(3.6 + 2.0)


def test_obstacle_on_path_reaching_farther_right_passes_left():
    assert choose_offset([-1.5, 0.5, 4.0], 2.0) == pytest.approx(-1.5 - 2.0)


def test_obstacle_centred_on_path_passes_right_on_a_tie():
    assert choose_offset([-3.0, 3.0], 2.0) == pytest.approx(5.0)


def test_obstacle_touching_the_path_counts_as_on_it():
    assert choose_offset([0.0, 2.0], 2.0) == pytest.approx(-2.0)   # |0| < |2|: left
    assert choose_offset([-2.0, 0.0], 2.0) == pytest.approx(2.0)   # right


def test_obstacle_right_of_path_within_a_metre_but_beyond_a_small_safe_distance_needs_no_penalty():
    """Step 3 (Yao et al. 2020, §3.1.3): all y_ec > 0 with min y_ec > y_es give y_ed = 0, whatever y_es."""
    assert choose_offset([0.8, 3.0], 0.5) == 0.0


def test_obstacle_on_path_reaching_less_than_a_metre_right_still_passes_left():
    """Step 5: mixed signs with |min y_ec| = 0.2 < |max y_ec| = 0.5 give y_ed = min y_ec − y_es = −2.2."""
    assert choose_offset([-0.2, 0.5], 2.0) == pytest.approx(-0.2 - 2.0)


@pytest.mark.parametrize("first_beams, later_beams, side", [
    (range(0, 3), range(-3, 0), LEFT),      # y_ec = 0 … 2.10, then -3.09 … -1.03 come into view
    (range(-2, 1), range(1, 4), RIGHT),     # y_ec = -2.10 … 0, then 1.03 … 3.09
])
def test_with_no_safe_distance_an_obstacle_touching_the_path_is_on_it_and_its_side_latches(
        first_beams, later_beams, side):
    """Steps 3 and 4 (Yao et al. 2020) ask for strict signs, so an obstacle touching the path (y_ec = 0) falls
    to Step 5, which always picks a side: with y_es = 0 it asks y_ed = 0 on that side, and docs/avoidance.md
    rule 5 latches the side, so the points seen later widen y_ed on it (afresh, Step 5 would pick the other)."""
    avoidance = ObstacleAvoidance(AvoidanceSettings(safe_distance=0.0))
    assert scan_north(avoidance, wall(20.0, first_beams)) == 0.0
    assert avoidance.latched and avoidance.side == side
    y_ed = scan_north(avoidance, wall(19.5, later_beams), north=0.5)
    everything = [offset(20.0, j) for j in first_beams] + [offset(19.5, j) for j in later_beams]
    assert np.sign(choose_offset(everything, 0.0)) == -side
    extreme = min(everything) if side == LEFT else max(everything)
    assert y_ed == pytest.approx(extreme) and avoidance.side == side


def test_no_offsets_give_no_penalty():
    assert choose_offset([], 2.0) == 0.0


# ---- segmentation ------------------------------------------------------------------------------------

def test_scan_splits_into_runs_at_missing_beams_and_at_jumps_between_hits():
    ranges = np.array([5.0, 5.0, 5.0, np.inf, 5.0, 5.0, 20.0, 20.0, 20.0, np.nan, 20.0])
    points = np.array([[0, 0], [1, 0], [2, 0], [np.nan, np.nan], [4, 0], [5, 0],
                       [5, 10],             # 10 m from its neighbour > 3 + 20 · 0.05 = 4: a new obstacle
                       [5, 13.9],           # 3.9 m < 4: the same obstacle
                       [5, 17.9], [np.nan, np.nan], [5, 18.9]], dtype=float)
    runs = split_runs(ranges, points, 0.05, 3.0)
    assert [run.tolist() for run in runs] == [[0, 1, 2], [4, 5], [6, 7, 8], [10]]
    assert split_runs(np.full(4, np.inf), np.full((4, 2), np.nan), 0.05, 3.0) == []


def test_hits_exactly_the_split_distance_apart_stay_one_run():
    """split_runs' rule: a run is split where adjacent hits are *more* than run_split_distance + ρ·Δψ_b apart;
    here 3 + 4 · 0.25 = 4 m exactly."""
    ranges = np.array([4.0, 4.0])
    assert len(split_runs(ranges, np.array([[0.0, 0.0], [0.0, 4.0]]), 0.25, 3.0)) == 1
    assert len(split_runs(ranges, np.array([[0.0, 0.0], [0.0, 4.01]]), 0.25, 3.0)) == 2


def test_split_distance_of_each_pair_uses_the_larger_of_its_two_ranges():
    """split_runs' rule: ρ is the larger range of the two adjacent hits. Hits 2 and 3 (ranges 30 and 20) lie
    9 m apart, within 3 + 30 · 0.25 = 10.5 m, though beyond 3 + 20 · 0.25 = 8 m."""
    ranges = np.array([10.0, 30.0, 20.0])
    points = np.array([[0.0, 0.0], [0.0, 1.0], [0.0, 10.0]])
    assert [run.tolist() for run in split_runs(ranges, points, 0.25, 3.0)] == [[0, 1, 2]]


def test_settings_are_range_checked_and_default_to_the_scenario_safe_distance():
    assert AvoidanceSettings().safe_distance == Y_ES
    with pytest.raises(ValueError, match="safe_distance"):
        AvoidanceSettings(safe_distance=-1.0)
    with pytest.raises(ValueError, match="association_gate"):
        AvoidanceSettings(association_gate=math.nan)


def test_ranges_and_beam_angles_must_match():
    with pytest.raises(ValueError, match="61 ranges for 3 beam angles"):
        ObstacleAvoidance().update(NO_RETURN, ANGLES[:3], 0.0, 0.0, 0.0, 0, 0.0, 0.0, 0.0)


# ---- conflict ----------------------------------------------------------------------------------------

def test_empty_scan_gives_no_penalty_and_no_vertical_offset_ever():
    avoidance = ObstacleAvoidance()
    assert scan_north(avoidance, NO_RETURN) == 0.0
    assert not avoidance.latched and avoidance.side == 0 and avoidance.latches == 0
    assert avoidance.vertical_offset == 0.0


def test_no_conflict_when_the_obstacle_is_clear_of_the_band():
    avoidance = ObstacleAvoidance()
    right = wall(20.0, range(3, 6))                      # y_ec = 3.17, 4.29, 5.43 > y_es
    left = wall(20.0, range(-5, -2))
    assert offset(20.0, 3) > Y_ES
    assert scan_north(avoidance, right) == 0.0
    assert scan_north(avoidance, left) == 0.0
    assert scan_north(avoidance, np.minimum(left, right)) == 0.0   # a gap on the path between two
    assert not avoidance.latched and avoidance.latches == 0


def test_abeam_hits_inside_the_band_are_not_ahead_and_do_not_conflict():
    ranges = NO_RETURN.copy()
    ranges[[0, -1]] = 1.5                                # the ±90° beams: y_ec = ∓1.5, x_ec = x_e
    avoidance = ObstacleAvoidance()
    assert scan_north(avoidance, ranges) == 0.0
    assert not avoidance.latched


@pytest.mark.parametrize("east, side", [(Y_ES, 1), (-Y_ES, -1)])
def test_obstacle_exactly_the_safe_distance_beside_the_path_latches_nothing(east, side):
    """Steps 3 and 4 (Yao et al. 2020): min |y_ec| = y_es asks y_ed = y_es − y_es = 0, no penalty; a side
    is latched only with y_ed ≠ 0 (ObstacleAvoidance.side: +1 with y_ed > 0, −1 with y_ed < 0)."""
    ahead = NO_RETURN.copy()
    ahead[CENTRE] = 20.0                                     # y_ec = η = ±y_es exactly, on the band's edge
    avoidance = ObstacleAvoidance()
    assert scan_north(avoidance, ahead, east=east) == 0.0
    assert not avoidance.latched and avoidance.side == 0 and avoidance.latches == 0


@pytest.mark.parametrize("east, flank", [(Y_ES, 0), (-Y_ES, -1)])
def test_an_obstacle_ahead_on_the_edge_of_the_band_conflicts(east, flank):
    """docs/avoidance.md rule 3: the band [min(0, y_ed) − y_es, max(0, y_ed) + y_es] is closed, so a point
    ahead at y_ec = ±y_es conflicts; rule 4 then works Steps 3–5 on every point not yet passed, here also the
    obstacle's flank beside the vehicle at y_ec = ±0.5: Step 3 gives 0.5 − y_es, Step 4 −0.5 + y_es."""
    ranges = NO_RETURN.copy()
    ranges[CENTRE] = 5.0                                     # ahead, at y_ec = ±y_es
    ranges[flank] = Y_ES - 0.5                               # the abeam beam towards the path: y_ec = ±0.5
    avoidance = ObstacleAvoidance()
    y_ed = scan_north(avoidance, ranges, east=east)
    assert avoidance.remembered == 1 and avoidance.latched
    assert y_ed == pytest.approx(0.5 - Y_ES if east > 0 else -0.5 + Y_ES)


def test_an_obstacle_clear_of_the_band_does_not_hide_a_farther_conflicting_one():
    """docs/avoidance.md rule 3: only obstacles with a point ahead inside [−y_es, y_es] conflict, and the
    nearest conflicting one governs; one 2.5 m right of the path, nearer, does not conflict, so the one on
    the path 30 m ahead (y_ec = −1.57, 0: Step 5 passes right with 0 + y_es) governs."""
    near = wall(2.5 / math.tan(3 * SPACING), range(3, 4))    # y_ec = 2.5, 15.8 m ahead
    far = wall(30.0, range(-1, 1))
    avoidance = ObstacleAvoidance()
    assert scan_north(avoidance, np.minimum(near, far)) == pytest.approx(Y_ES)
    assert avoidance.remembered == 2 and avoidance.side == 1


def test_a_nearer_obstacle_on_the_bands_edge_does_not_hide_one_on_the_path():
    """docs/avoidance.md rule 3: a hit exactly y_es = 2 m right of the path, 10 m ahead, is inside the band
    (it conflicts) but Step 3 sees it clear of the path (no penalty); the obstacle on the path 30 m ahead
    still governs: y_ed = y_es (Step 5: a single point on the path passes right with 0 + y_es)."""
    avoidance = ObstacleAvoidance()
    # the vehicle at (0, 2) heading north along the path from (0, 0): one beam hits (30, 0) on the path,
    # one straight ahead hits (10, 2), 2 m right of it
    ranges, angles = [math.hypot(30.0, 2.0), 10.0], [math.atan2(-2.0, 30.0), 0.0]
    y_ed = avoidance.update(ranges, angles, 0.0, 2.0, 0.0, 0, 0.0, 0.0, 0.0)
    alone = ObstacleAvoidance().update(ranges[:1], angles[:1], 0.0, 2.0, 0.0, 0, 0.0, 0.0, 0.0)
    assert alone == pytest.approx(Y_ES) and y_ed == alone


def test_on_release_from_a_right_pass_the_band_still_reaches_y_es_left_of_the_path():
    """docs/avoidance.md rule 3: the band is [min(0, y_ed) − y_es, max(0, y_ed) + y_es], with y_ed = 3.05
    in force at the release still reaching −y_es on the left; an obstacle ahead at y_ec = −1.5 then
    conflicts and Step 4 passes it on the right with −1.5 + y_es."""
    avoidance = ObstacleAvoidance()
    y_ed = scan_north(avoidance, wall(20.0, range(-2, 2)))   # y_ec = -2.10 … 1.05: Step 5 passes right
    assert y_ed == pytest.approx(offset(20.0, 1) + Y_ES) and y_ed > 1.0
    distance = (y_ed + 1.5) / math.tan(3 * SPACING)          # beam 31 - 3 from (22, y_ed) reaches y_ec = -1.5
    assert scan_north(avoidance, wall(distance, range(-3, -2)), north=22.0, east=y_ed) == pytest.approx(-1.5 + Y_ES)
    assert avoidance.releases == 1 and avoidance.latches == 2 and avoidance.side == 1


@pytest.mark.parametrize("first_beams, second_beams, in_force", [
    (range(-2, 2), range(2, 4), 1),      # passing right (y_ed = 3.05); then y_ec = 4.20, 6.34
    (range(-1, 3), range(-4, -2), -1),   # passing left (y_ed = -3.05); then y_ec = -6.34, -4.20
])
def test_after_a_release_an_obstacle_in_the_widened_band_but_clear_of_the_path_latches_nothing(
        first_beams, second_beams, in_force):
    """docs/avoidance.md rule 3: on a release the band still spans the y_ed in force (to ±5.05 m), so the
    second obstacle conflicts; but Steps 3 and 4 (Yao et al. 2020) see it more than y_es beside the path and
    ask y_ed = 0: nothing to hold, no side latched (ObstacleAvoidance.side is 0 when not latched)."""
    avoidance = ObstacleAvoidance()
    y_ed = scan_north(avoidance, np.minimum(wall(20.0, first_beams), wall(40.0, second_beams)))
    assert np.sign(y_ed) == in_force and avoidance.remembered == 2
    assert scan_north(avoidance, NO_RETURN, north=22.0) == 0.0
    assert not avoidance.latched and avoidance.side == 0
    assert avoidance.latches == 1 and avoidance.releases == 1


def test_a_hit_exactly_at_the_abeam_tolerance_is_not_ahead():
    """The module's rule for abeam hits: a hit is ahead only *beyond* _ABEAM_TOLERANCE along the leg."""
    ahead = NO_RETURN.copy()
    ahead[CENTRE] = _ABEAM_TOLERANCE                         # on the path, x_ec − x_e = the tolerance exactly
    avoidance = ObstacleAvoidance()
    assert scan_north(avoidance, ahead) == 0.0 and not avoidance.latched
    ahead[CENTRE] = 2.0 * _ABEAM_TOLERANCE
    assert scan_north(ObstacleAvoidance(), ahead) == pytest.approx(Y_ES)   # Step 5 on y_ec = 0: right


def test_first_conflict_latches_the_side_of_steps_3_to_5():
    avoidance = ObstacleAvoidance()
    y_ed = scan_north(avoidance, wall(20.0, range(-1, 3)))   # y_ec = -1.05, 0, 1.05, 2.10: mixed
    assert y_ed == pytest.approx(offset(20.0, -1) - Y_ES)    # |min| < |max|: pass left
    assert avoidance.latched and avoidance.side == -1 and avoidance.latches == 1
    assert avoidance.cross_offset == y_ed
    assert avoidance.obstacle_centroid == pytest.approx((20.0, np.mean([offset(20.0, j) for j in range(-1, 3)])))


def test_latched_side_holds_when_the_visible_arc_shifts_to_the_other_side():
    avoidance = ObstacleAvoidance()
    scan_north(avoidance, wall(20.0, range(-1, 3)))
    shifted = wall(19.5, range(-3, 1))                       # y_ec = -3.09 … 0: afresh this passes right
    assert choose_offset([offset(19.5, j) for j in range(-3, 1)], Y_ES) > 0.0
    y_ed = scan_north(avoidance, shifted, north=0.5)
    assert avoidance.side == -1
    assert y_ed == pytest.approx(offset(19.5, -3) - Y_ES)    # recomputed from the latched side


def test_latched_penalty_never_shrinks():
    avoidance = ObstacleAvoidance()
    first = scan_north(avoidance, wall(20.0, range(-1, 3)))
    narrower = wall(19.5, range(0, 3))                       # min y_ec = 0 would ask for only -y_es
    assert scan_north(avoidance, narrower, north=0.5) == first
    assert avoidance.latched


# ---- memory and release -----------------------------------------------------------------------------

def test_release_only_once_every_point_of_the_obstacle_is_behind_by_the_passing_margin():
    avoidance = ObstacleAvoidance()
    margin = avoidance.settings.passing_margin
    y_ed = scan_north(avoidance, wall(20.0, range(-1, 3)))
    abeam = NO_RETURN.copy()
    abeam[-1] = 1.0                                          # the same obstacle, now only beside the vehicle
    assert scan_north(avoidance, abeam, north=20.0) == y_ed  # beside it: not passed
    assert scan_north(avoidance, NO_RETURN, north=20.0 + margin - 0.01) == y_ed
    assert avoidance.latched and avoidance.releases == 0
    assert scan_north(avoidance, NO_RETURN, north=20.0 + margin + 0.01) == 0.0
    assert not avoidance.latched and avoidance.side == 0 and avoidance.releases == 1


def test_an_obstacle_missing_from_scans_stays_latched_with_its_penalty():
    # a missed scan or every beam on it dropped: absence is no evidence that it has been passed
    avoidance = ObstacleAvoidance()
    y_ed = scan_north(avoidance, wall(20.0, range(-1, 3)))
    for north in (0.5, 1.0, 1.5, 2.0):
        assert scan_north(avoidance, NO_RETURN, north=north) == y_ed
    assert avoidance.latched and avoidance.releases == 0 and avoidance.remembered == 1


def test_dropped_beams_split_the_obstacle_into_runs_that_are_still_one_obstacle():
    avoidance = ObstacleAvoidance()
    y_ed = scan_north(avoidance, wall(20.0, range(-1, 3)))
    holes = wall(19.5, range(-3, 4))
    holes[[CENTRE - 2, CENTRE, CENTRE + 2]] = np.inf         # dropouts: four runs of one beam each
    assert scan_north(avoidance, holes, north=0.5) == pytest.approx(offset(19.5, -3) - Y_ES)   # widened
    assert scan_north(avoidance, holes, north=0.5) <= y_ed
    assert avoidance.remembered == 1 and avoidance.latches == 1 and avoidance.side == -1


def test_an_obstacle_out_of_the_fan_during_a_turn_stays_latched():
    # latched heading north; the vehicle then yaws 120° to the east, the obstacle behind its fan
    avoidance = ObstacleAvoidance()
    y_ed = scan_north(avoidance, wall(20.0, range(-1, 3)))
    turned = avoidance.update(NO_RETURN, ANGLES, 1.0, 0.0, math.radians(120.0), 0, 0.0, 0.0, 0.0)
    assert turned == y_ed and avoidance.latched


def test_a_passed_obstacle_found_ahead_again_latches_again():
    # nothing is blacklisted: back in front of a released obstacle (a loop in the track), it is avoided
    avoidance = ObstacleAvoidance()
    y_ed = scan_north(avoidance, wall(20.0, range(-1, 3)))
    scan_north(avoidance, NO_RETURN, north=25.0)
    assert not avoidance.latched and avoidance.releases == 1
    assert scan_north(avoidance, NO_RETURN, north=0.0) == pytest.approx(y_ed)   # from memory alone
    assert avoidance.latched and avoidance.latches == 2


def test_leg_switch_drops_the_latch_and_judges_the_remembered_obstacle_on_the_new_leg():
    avoidance = ObstacleAvoidance()
    scan_north(avoidance, wall(20.0, range(-1, 3)), leg=3)   # the wall: ξ = 20, η from -1.05 to 2.10
    assert avoidance.latched and avoidance.side == -1
    # leg 4 runs east along ξ = 19 from (19, -30): the wall lies 1 m to its left (y_ec = -1), ahead
    y_ed = avoidance.update(None, ANGLES, 19.0, -10.0, math.pi / 2, 4, 19.0, -30.0, math.pi / 2)
    assert y_ed == pytest.approx(-1.0 + Y_ES)                # Step 4 on the new leg: pass right
    assert avoidance.latched and avoidance.latches == 2 and avoidance.releases == 0
    # leg 5 runs east along ξ = 10: the wall is 10 m to its right, clear
    assert avoidance.update(None, ANGLES, 10.0, -10.0, math.pi / 2, 5, 10.0, -30.0, math.pi / 2) == 0.0
    assert not avoidance.latched and avoidance.releases == 0  # a dropped latch is not a release
    assert avoidance.remembered == 1


def test_obstacles_far_away_are_forgotten():
    avoidance = ObstacleAvoidance(AvoidanceSettings(memory_radius=50.0))
    scan_north(avoidance, wall(20.0, range(3, 6)))           # clear of the band: remembered, not latched
    assert avoidance.remembered == 1 and not avoidance.latched
    scan_north(avoidance, NO_RETURN, north=-29.5)           # 49.6 m from its nearest point (20, 3.17)
    assert avoidance.remembered == 1
    scan_north(avoidance, NO_RETURN, north=-30.2)
    assert avoidance.remembered == 0


def test_a_run_that_reaches_two_remembered_obstacles_merges_them():
    avoidance = ObstacleAvoidance(AvoidanceSettings(association_gate=1.0))
    scan_north(avoidance, wall(20.0, range(3, 4)) + 0.0)     # y_ec = 3.17
    scan_north(avoidance, wall(20.0, range(6, 7)))           # y_ec = 6.50: 3.3 m away, a second obstacle
    assert avoidance.remembered == 2
    scan_north(avoidance, wall(20.0, range(3, 7)))           # the hits between join them
    assert avoidance.remembered == 1


def test_nearest_of_two_conflicting_obstacles_governs_and_the_other_latches_when_it_is_passed():
    near = wall(20.0, range(1, 3))             # y_ec = 1.05, 2.10: right of the path, pass left
    far = wall(40.0, range(-1, 1))             # y_ec = -2.10, 0: on the path, pass right
    avoidance = ObstacleAvoidance()
    assert scan_north(avoidance, np.minimum(near, far)) == pytest.approx(offset(20.0, 1) - Y_ES)
    assert avoidance.side == -1
    # past the near one: released, and in the same update the far one (remembered) latches
    assert scan_north(avoidance, NO_RETURN, north=22.0) == pytest.approx(0.0 + Y_ES)
    assert avoidance.side == 1 and avoidance.releases == 1 and avoidance.latches == 2


def test_release_when_every_point_is_exactly_the_passing_margin_behind():
    """AvoidanceSettings.passing_margin: the obstacle is passed (and released) once all of it lies this far
    behind the vehicle along the leg; here its one point, at ξ = 20, is 1 m behind a vehicle at ξ = 21."""
    ahead = NO_RETURN.copy()
    ahead[CENTRE] = 20.0
    avoidance = ObstacleAvoidance()
    scan_north(avoidance, ahead)
    assert avoidance.latched
    assert scan_north(avoidance, NO_RETURN, north=20.0 + avoidance.settings.passing_margin) == 0.0
    assert not avoidance.latched and avoidance.releases == 1


def test_every_passed_obstacle_counts_one_release():
    """docs/avoidance.md rule 6: each obstacle is released when passed; ObstacleAvoidance.releases counts
    the latches released that way, here two obstacles passed one after the other."""
    near = wall(20.0, range(1, 3))
    far = wall(40.0, range(-1, 1))
    avoidance = ObstacleAvoidance()
    scan_north(avoidance, np.minimum(near, far))
    scan_north(avoidance, NO_RETURN, north=22.0)             # past the near one: the far one latches
    assert avoidance.releases == 1 and avoidance.latched
    assert scan_north(avoidance, NO_RETURN, north=42.0) == 0.0
    assert avoidance.releases == 2 and avoidance.latches == 2 and not avoidance.latched


def test_hits_in_different_memory_cells_along_the_leg_are_all_remembered():
    """docs/avoidance.md rule 2 (one point per 0.1 m cell) and rule 6: hits at ξ = 25 and ξ = 20 are both
    remembered, so the obstacle is not passed until the vehicle is past ξ = 25 + passing_margin."""
    avoidance = ObstacleAvoidance()
    for distance in (25.0, 20.0):                            # the far end seen first, then the near end
        ahead = NO_RETURN.copy()
        ahead[CENTRE] = distance
        scan_north(avoidance, ahead)
    assert avoidance.remembered == 1
    assert scan_north(avoidance, NO_RETURN, north=21.5) == pytest.approx(Y_ES) and avoidance.latched
    assert scan_north(avoidance, NO_RETURN, north=26.5) == 0.0 and not avoidance.latched


def test_a_run_exactly_the_association_gate_away_is_the_same_obstacle():
    """docs/avoidance.md rule 2: a run whose hits lie *within* association_gate of an obstacle's remembered
    points is that obstacle; hits at ξ = 20 and ξ = 21 (gate 1 m) are one obstacle, at 21.01 two."""
    for distance, obstacles in ((21.0, 1), (21.01, 2)):
        avoidance = ObstacleAvoidance(AvoidanceSettings(association_gate=1.0))
        for hit in (20.0, distance):
            ahead = NO_RETURN.copy()
            ahead[CENTRE] = hit
            scan_north(avoidance, ahead, east=5.0)           # 5 m right of the path: clear, not latched
        assert avoidance.remembered == obstacles


def test_obstacle_exactly_the_memory_radius_away_is_kept():
    """docs/avoidance.md rule 2: an obstacle is forgotten only when all of it is *farther* than
    memory_radius; from a vehicle 5 m right of the path, its hit (20, 5) is 50 m from (−30, 5)."""
    avoidance = ObstacleAvoidance(AvoidanceSettings(memory_radius=50.0))
    ahead = NO_RETURN.copy()
    ahead[CENTRE] = 20.0
    scan_north(avoidance, ahead, east=5.0)                   # y_ec = 5: clear of the band
    assert avoidance.remembered == 1 and not avoidance.latched
    scan_north(avoidance, NO_RETURN, north=-30.0, east=5.0)
    assert avoidance.remembered == 1
    scan_north(avoidance, NO_RETURN, north=-30.01, east=5.0)
    assert avoidance.remembered == 0


def test_a_latched_obstacle_merged_into_an_earlier_one_stays_latched_as_the_merged_obstacle():
    """docs/avoidance.md rules 2 and 5: a run reaching two remembered obstacles makes them one; the latch
    (right, y_ed = 0 + y_es for y_ec = −1.05, 0) carries over to the merged obstacle and, keeping its side,
    widens to its farthest right point: y_ed = 5.43 + y_es. The merge is no new latch."""
    avoidance = ObstacleAvoidance(AvoidanceSettings(association_gate=1.0))
    assert scan_north(avoidance, wall(20.0, range(3, 6))) == 0.0          # y_ec = 3.17 … 5.43: clear
    assert scan_north(avoidance, wall(20.0, range(-1, 1))) == pytest.approx(Y_ES)
    assert avoidance.remembered == 2 and avoidance.side == 1
    y_ed = scan_north(avoidance, wall(20.0, range(-1, 6)))                 # the hits between join them
    assert avoidance.remembered == 1
    assert y_ed == pytest.approx(offset(20.0, 5) + Y_ES)
    assert avoidance.side == 1 and avoidance.latches == 1


def test_reset_forgets_the_latch_the_obstacles_and_the_leg_but_keeps_the_counters():
    """ObstacleAvoidance.reset: forget the latch, every remembered obstacle and the leg (the counters are
    kept); with nothing remembered, an empty scan at the same place then gives no penalty."""
    avoidance = ObstacleAvoidance()
    scan_north(avoidance, wall(20.0, range(-1, 3)))
    avoidance.reset()
    assert not avoidance.latched and avoidance.side == 0 and avoidance.cross_offset == 0.0
    assert avoidance.remembered == 0 and avoidance.latches == 1 and avoidance.obstacle_centroid is None
    assert scan_north(avoidance, NO_RETURN) == 0.0 and not avoidance.latched


def test_equally_near_obstacles_the_one_seen_first_governs():
    """docs/avoidance.md rule 3 (the nearest conflicting obstacle governs) leaves a tie open; the module
    breaks it by the order in which the obstacles were first seen (runs in beam order, from the left), so the
    left of two mirror-image hits governs: Step 4 passes it on the right with y_ec + y_es."""
    angles = np.array([-0.075, 0.0, 0.075])                  # a three-beam sonar, the middle beam clear
    avoidance = ObstacleAvoidance(AvoidanceSettings(association_gate=1.0))
    y_ed = avoidance.update([20.0, np.inf, 20.0], angles, 0.0, 0.0, 0.0, 0, 0.0, 0.0, 0.0)
    assert avoidance.remembered == 2
    assert y_ed == pytest.approx(-20.0 * math.sin(0.075) + Y_ES) and avoidance.side == 1


# ---- -inf and the resolution margin ------------------------------------------------------------------

def test_negative_infinity_beams_are_hits_at_zero_range():
    # a vehicle 1 m right of the path touching something ahead: the hits are at the vehicle, y_ec = 1
    touching = NO_RETURN.copy()
    touching[CENTRE - 1:CENTRE + 2] = -np.inf
    avoidance = ObstacleAvoidance()
    assert scan_north(avoidance, touching, east=1.0) == pytest.approx(1.0 - Y_ES, abs=1e-3)   # Step 3, pass left
    assert avoidance.latched
    # on the abeam beams a zero-range hit is beside the vehicle, not ahead of it
    beside = NO_RETURN.copy()
    beside[[0, -1]] = -np.inf
    assert scan_north(ObstacleAvoidance(), beside, east=1.0) == 0.0
    # a -inf beam between two close returns keeps them one obstacle
    ranges, points = np.array([0.5, 0.0, 0.5]), np.array([[0.5, -0.03], [0.0, 0.0], [0.5, 0.03]])
    assert len(split_runs(ranges, points, SPACING, 3.0)) == 1


def test_resolution_margin_widens_the_extreme_offsets_by_half_the_beam_spacing_at_range():
    # a vehicle 1 m left of the path (η = -1) sees a hit straight ahead at 20 m: y_ec = -1, Step 4
    ahead = NO_RETURN.copy()
    ahead[CENTRE] = 20.0
    half = 20.0 * SPACING / 2.0                              # ρ·Δψ_b/2 = π/6 m
    assert scan_north(ObstacleAvoidance(), ahead, east=-1.0) == pytest.approx(-1.0 + Y_ES)
    widened = ObstacleAvoidance(AvoidanceSettings(resolution_margin=True))
    assert scan_north(widened, ahead, east=-1.0) == pytest.approx(-1.0 + half + Y_ES)


def test_resolution_margin_narrows_the_near_side_of_an_obstacle_right_of_the_path():
    """AvoidanceSettings.resolution_margin widens the offsets by ρ·Δψ_b/2 both ways; a hit 20 m straight
    ahead of a vehicle 1 m right of the path has min y_ec = 1 − π/6, and Step 3 gives min y_ec − y_es."""
    ahead = NO_RETURN.copy()
    ahead[CENTRE] = 20.0
    widened = ObstacleAvoidance(AvoidanceSettings(resolution_margin=True))
    assert scan_north(widened, ahead, east=1.0) == pytest.approx(1.0 - 20.0 * SPACING / 2.0 - Y_ES)


def test_resolution_margin_of_one_and_two_beam_sonars():
    """ρ·Δψ_b/2 (AvoidanceSettings.resolution_margin) with Δψ_b the spacing of the beams given: none for a
    single beam, 0.05 rad for two; a hit 20 m ahead of a vehicle 1 m left of the path, Step 4: max y_ec + y_es."""
    widened = AvoidanceSettings(resolution_margin=True)
    one = ObstacleAvoidance(widened).update([20.0], [0.0], 0.0, -1.0, 0.0, 0, 0.0, 0.0, 0.0)
    assert one == pytest.approx(-1.0 + Y_ES)
    two = ObstacleAvoidance(widened).update([20.0, np.inf], [0.0, 0.05], 0.0, -1.0, 0.0, 0, 0.0, 0.0, 0.0)
    assert two == pytest.approx(-1.0 + 20.0 * 0.05 / 2.0 + Y_ES)


def test_single_precision_scan_arrays_are_worked_in_double_precision():
    """Step 1 (ξ_c = ξ + ρ cos ψ_c, η_c = η + ρ sin ψ_c) and the margin ρ·Δψ_b/2, worked in double precision
    on the float32 values a LaserScan carries; beam 31 + 1 at 19.7 m from the origin, Step 3: min y_ec − y_es."""
    angles = ANGLES.astype(np.float32)
    ranges = NO_RETURN.astype(np.float32)
    ranges[CENTRE + 1] = 19.7
    rho, beam = float(ranges[CENTRE + 1]), float(angles[CENTRE + 1])
    spacing = float(angles[1]) - float(angles[0])            # Δψ_b, the beams being evenly spaced
    expected = rho * math.sin(beam) - rho * spacing / 2.0 - Y_ES
    avoidance = ObstacleAvoidance(AvoidanceSettings(resolution_margin=True))
    assert avoidance.update(ranges, angles, 0.0, 0.0, 0.0, 0, 0.0, 0.0, 0.0) == pytest.approx(expected, abs=1e-12)


# ---- the paper's obstacles ---------------------------------------------------------------------------

@dataclass
class Scan:
    along: float                  # the vehicle's x_e on the leg (m)
    penalty: float                # y_ed after this scan (m)
    side: int
    clearance: float              # from the vehicle to the nearest obstacle surface when it scanned (m)
    fresh: float                  # Steps 3–5 from this scan's hits on ``obstacle`` alone (m)


def paper_pass(first: int, obstacle: int) -> tuple[ObstacleAvoidance, list[Scan]]:
    """Leg ``first`` → ``first`` + 1 (the paper's numbering) at 1 m/s, a scan every 0.5 s.

    The vehicle heads along the leg and holds the cross-track error y_e = y_ed of the previous scan, an
    ideal follower of the penalty: it starts on the path and passes the obstacle as the guidance asks.
    """
    start, end = WAYPOINTS[first - 1], WAYPOINTS[first]
    psi_f = math.atan2(end[1] - start[1], end[0] - start[0])
    along = np.array([math.cos(psi_f), math.sin(psi_f)])
    normal = np.array([-math.sin(psi_f), math.cos(psi_f)])
    depth = start[2]
    centre, radius = PAPER_WORLD.spheres[obstacle].center, PAPER_WORLD.spheres[obstacle].radius
    avoidance = ObstacleAvoidance(AvoidanceSettings(safe_distance=Y_ES))
    scans = []
    for x_e in np.arange(0.0, np.linalg.norm(end[:2] - start[:2]), 0.5):
        north, east = start[:2] + x_e * along + avoidance.cross_offset * normal
        ranges = SONAR.scan(PAPER_WORLD, north, east, depth, psi_f)
        hits = np.isfinite(ranges)
        angles = psi_f + ANGLES[hits]
        points = np.column_stack((north + ranges[hits] * np.cos(angles), east + ranges[hits] * np.sin(angles)))
        on_obstacle = points[np.hypot(points[:, 0] - centre[0], points[:, 1] - centre[1]) < radius + 1e-6]
        offsets = (on_obstacle - start[:2]) @ normal                              # Step 2
        clearance = PAPER_WORLD.distance_to_surface((north, east, depth))
        penalty = avoidance.update(ranges, ANGLES, north, east, psi_f, first, start[0], start[1], psi_f)
        scans.append(Scan(x_e, penalty, avoidance.side, clearance, choose_offset(offsets, Y_ES)))
    return avoidance, scans


def centre_along(first: int, obstacle: int) -> float:
    """x_e of the obstacle's centre on leg ``first`` → ``first`` + 1."""
    start, end = WAYPOINTS[first - 1, :2], WAYPOINTS[first, :2]
    centre = np.array(PAPER_WORLD.spheres[obstacle].center[:2])
    return float((centre - start) @ (end - start) / np.linalg.norm(end - start))


def first_release(scans: list[Scan]) -> int:
    """Index of the first scan without a latch after the first one with a latch."""
    latched = next(i for i, s in enumerate(scans) if s.side != 0)
    return next(i for i in range(latched, len(scans)) if scans[i].side == 0)


@pytest.fixture(scope="module")
def obstacle_1_pass() -> tuple[ObstacleAvoidance, list[Scan]]:
    return paper_pass(6, 0)


def test_paper_obstacle_1_from_leg_6_to_7_is_passed_on_the_right_at_about_5_6_m(obstacle_1_pass):
    avoidance, scans = obstacle_1_pass
    latched = [s for s in scans if s.side != 0]
    assert scans[0].side == 1                                   # 44 m away, at the first scan
    assert all(s.side == 1 for s in latched)
    penalties = [s.penalty for s in latched]
    assert penalties == sorted(penalties)                       # never shrinking
    assert max(penalties) == pytest.approx(3.6 + Y_ES, abs=0.6)
    assert min(s.clearance for s in latched) == pytest.approx(Y_ES, abs=0.1)   # on a level leg: about y_es


def test_paper_obstacle_1_latch_holds_the_side_that_a_fresh_choice_would_flip(obstacle_1_pass):
    # passing right, the vehicle sees more of the obstacle's right flank, until Steps 3–5 afresh say left
    _, scans = obstacle_1_pass
    flipped = [s for s in scans if s.side == 1 and s.fresh < 0.0]
    assert flipped and all(s.penalty > 5.0 for s in flipped)


def test_paper_obstacle_1_is_released_once_behind_and_stays_released(obstacle_1_pass):
    avoidance, scans = obstacle_1_pass
    released = first_release(scans)
    x_c, margin = centre_along(6, 0), avoidance.settings.passing_margin
    # passed: the vehicle is beyond the obstacle's rear (its last point, seen abeam) by the margin
    radius = PAPER_WORLD.spheres[0].radius
    assert x_c + radius * 0.8 + margin < scans[released].along <= x_c + radius + margin + 0.5
    assert all(s.penalty == 0.0 for s in scans[released:])     # obstacle 2 is seen but far off the leg
    assert avoidance.latches == avoidance.releases == 1


def test_paper_obstacle_2_from_leg_8_to_9_is_passed_on_the_left_at_about_minus_1_m():
    avoidance, scans = paper_pass(8, 1)
    latched = [s for s in scans if s.side != 0]
    assert latched and all(s.side == -1 for s in latched)
    assert min(s.penalty for s in latched) == pytest.approx(1.0 - Y_ES, abs=0.1)   # min y_ec = 131 - 130
    released = first_release(scans)
    assert scans[released].along > centre_along(8, 1)
    assert avoidance.latches == avoidance.releases == 1


def test_the_measured_backstop_measures_a_return_from_the_hull_not_from_its_centre():
    """The predictive rule's measured backstop (docs/avoidance.md) ends a mission when the scan's nearest return
    would be within infeasible_clearance of the hull at the next scan. Its distance is from the REMUS 100's
    capsule (auv_model.hull: the nose 0.611 m ahead of the origin, the tail 0.719 m aft, 0.191 m thick): a first
    build measured from the centre and ended missions whose hull was still 1.2-1.4 m clear."""
    from auv_guidance.predictive_avoidance import hull_gap

    ahead, abeam, astern = 0.0, math.pi / 2, math.pi
    assert hull_gap([1.0], [ahead]) == pytest.approx(1.0 - 0.611)
    assert hull_gap([0.5], [abeam]) == pytest.approx(0.5 - 0.0955)
    assert hull_gap([1.0], [astern]) == pytest.approx(1.0 - 0.719)
    assert hull_gap([math.inf, 3.0, -math.inf], [0.0, 0.1, 0.2]) == 0.0      # closer than the minimum range: a touch
    assert hull_gap([math.inf, math.inf], [0.0, 0.1]) == math.inf            # no return
