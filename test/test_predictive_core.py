"""The predictive rule's pieces called directly (docs/avoidance.md, "The predictive rule"): the water's drift as
the prediction carries it and as the guidance estimates it, and the side kept with a contact crossing."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from auv_guidance.guidance import DriftEstimate
from auv_guidance.predictive_avoidance import CHOICE_BUFFER, SIDE_MARGIN, PredictiveAvoidance, ResponseModel
from auv_guidance.track_prediction import predict_clearances

from conftest import CONFIG, PARAMS_FILE

PERIOD = 0.1  # s, the guidance period


def straight_leg(length: float = 400.0) -> np.ndarray:
    """One leg due north from the origin, level."""
    return np.array([[0.0, 0.0, length, 0.0, 0.0, length, 1.0]])


def predicted(drift, offsets=(0.0,), surge=1.0, seconds=20.0, state=None) -> np.ndarray:
    """(least distance, when, progress) of each offset, the vehicle on the leg heading north at ``surge``, one
    point far to the east (nothing near)."""
    state = np.array([0.0, 0.0, 0.0, surge, 0.0]) if state is None else state
    offsets = np.asarray(offsets, dtype=float)
    return predict_clearances(state, np.asarray(drift, dtype=float), straight_leg(), 0, 8.0, offsets, offsets,
                              np.full(len(offsets), surge), ResponseModel().array(), np.array([[0.0, 1000.0]]),
                              np.zeros((1, 2)), 0.25, round(seconds / 0.25), 0.0)


def test_a_current_along_the_heading_adds_nothing_to_the_predicted_progress():
    # the controllers hold the surge over ground (the odometry's): a tail or head current is already in u
    still, tail, head = (predicted(drift)[0, 2] for drift in ((0.0, 0.0), (0.4, 0.0), (-0.4, 0.0)))
    assert tail == pytest.approx(still, abs=1e-9) and head == pytest.approx(still, abs=1e-9)
    assert still == pytest.approx(20.0, rel=0.01)


def test_a_current_across_the_heading_carries_the_predicted_vehicle_and_the_law_stems_it():
    # a cross current of 0.3 m/s to the east: the LOS law turns into it and holds the vehicle near the leg,
    # downstream of it (the crab of (11) without sideslip compensation), where with no law it would drift 6 m
    state = np.array([0.0, 0.0, 0.0, 1.0, 0.0])
    drift = np.array([0.0, 0.3])
    legs, model = straight_leg(), ResponseModel().array()
    east_point = np.array([[20.0, 3.0]])
    near = predict_clearances(state, drift, legs, 0, 8.0, np.zeros(1), np.zeros(1), np.ones(1), model, east_point,
                              np.zeros((1, 2)), 0.25, 80, 0.0)[0, 0]
    assert near < 3.0  # carried towards the point east of the leg
    calm = predict_clearances(state, np.zeros(2), legs, 0, 8.0, np.zeros(1), np.zeros(1), np.ones(1), model,
                              east_point,
                              np.zeros((1, 2)), 0.25, 80, 0.0)[0, 0]
    assert calm == pytest.approx(3.0, abs=0.05)


def observe(estimate: DriftEstimate, current, yaw: float, seconds: float) -> None:
    across = np.array([-math.sin(yaw), math.cos(yaw)])
    for _ in range(round(seconds / PERIOD)):
        estimate.update(yaw, float(np.asarray(current) @ across), 0.0)


def test_the_drift_estimate_has_the_whole_current_soon_after_a_turn():
    current = np.array([0.46, -0.16])  # mostly along the first heading (hard campaign sample 30)
    estimate = DriftEstimate(PERIOD)
    observe(estimate, current, 0.0, 40.0)  # heading north: only the east component is observed
    assert estimate.velocity[1] == pytest.approx(-0.16, abs=0.01)
    assert estimate.velocity[0] == pytest.approx(0.0, abs=1e-9)  # the unobserved component stays still water
    observe(estimate, current, math.radians(70.0), 5.0)  # five seconds on a new heading
    assert np.allclose(estimate.velocity, current, atol=0.03)


def test_the_drift_estimate_ignores_the_sway_of_a_turn():
    estimate = DriftEstimate(PERIOD)
    for _ in range(100):
        estimate.update(0.0, 0.5, DriftEstimate.TURN_RATE * 2.0)
    assert estimate.velocity == (0.0, 0.0)


@pytest.mark.parametrize(("spare_behind", "kept"), [(SIDE_MARGIN - 0.1, 10.0), (SIDE_MARGIN + 0.1, -4.0)])
def test_with_a_contact_crossing_the_side_held_gives_way_only_to_a_pass_that_clears_by_the_margin(spare_behind,
                                                                                                kept):
    rule = PredictiveAvoidance()
    rule._penalty, rule._side = 10.0, 1  # passing ahead of a contact that crosses to the right
    offsets = np.array([-4.0, 0.0, 10.0])
    feasible = np.array([True, False, True])
    spare = np.array([spare_behind, -1.0, 0.2])
    assert rule._preferred(offsets, feasible, ahead=1, spare=spare) == kept


def test_with_a_contact_crossing_and_no_side_held_the_pass_behind_is_preferred():
    rule = PredictiveAvoidance()
    offsets = np.array([-4.0, 0.0, 10.0])
    assert rule._preferred(offsets, np.array([True, False, True]), ahead=1, spare=np.array([0.1, -1.0, 3.0])) == -4.0


def test_a_new_penalty_keeps_the_buffer_on_its_side_where_one_does():
    rule = PredictiveAvoidance()
    offsets = np.array([-8.0, -5.0, -3.0, 0.0, 3.0])
    feasible = np.array([True, True, True, False, True])
    # -3 m only just keeps what is asked; -5 m keeps the buffer: -5, never the other side's +3 (0.1 spare)
    spare = np.array([2.0, CHOICE_BUFFER + 0.05, 0.05, -1.0, 0.1])
    rule._penalty, rule._side = -2.0, -1
    assert rule._preferred(offsets, feasible, ahead=0, spare=spare) == -5.0
    # where no candidate of the side keeps the buffer, the smallest that keeps what is asked
    assert rule._preferred(offsets, feasible, ahead=0, spare=np.array([0.2, 0.1, 0.05, -1.0, 3.0])) == -3.0


def held_back(creep: float, seconds: float, start: tuple[float, float] = (0.0, 0.0), heading: float = 0.0,
              sphere: tuple[float, float] = (30.0, 12.0)) -> list[tuple[float, str | None]]:
    """Scans every 0.5 s of a vehicle creeping at ``creep`` m/s (u_d = 1 m/s) from (ξ, η) = ``start`` on
    ``heading`` (rad; 0: north, along the leg from (0, 0) to (400, 0)), a sphere of 3 m at ``sphere`` (by default
    12 m east of the leg: in view, clear of it): (time, the avoidance's infeasible reason) of each."""
    from auv_guidance.predictive_avoidance import PlanContext
    from auv_model.world import ObstacleWorld, Sphere
    from auv_sonar.sonar import Sonar

    sonar = Sonar()
    world = ObstacleWorld(spheres=(Sphere((*sphere, 0.0), 3.0),))
    avoidance, out = PredictiveAvoidance(), []
    for k in range(round(seconds / 0.5) + 1):
        t = 0.5 * k
        north, east = start[0] + creep * t * math.cos(heading), start[1] + creep * t * math.sin(heading)
        context = PlanContext(straight_leg(), 0, 8.0, heading, creep, 0.0, 1.0, (0.0, 0.0), ResponseModel())
        avoidance.update(sonar.scan(world, north, east, 0.0, heading), sonar.relative_angles, north, east, heading,
                         0, 0.0, 0.0, 0.0, t, 1.0, context=context)
        out.append((t, avoidance.infeasible))
    return out


def test_a_vehicle_held_back_near_obstacles_is_never_said_infeasible_for_its_time_alone():
    """A hold is not an infeasible passage: an end after 120 s without 10 m of progress ended 5 hard missions, and 4
    of them complete without it (docs/avoidance.md); the scenario's max_time ends a hold that never does (exit 4)."""
    assert all(reason is None for _, reason in held_back(0.01, 600.0))
    assert all(reason is None for _, reason in held_back(0.0, 600.0, start=(0.0, -30.0), heading=0.5 * math.pi,
                                                         sphere=(8.0, -18.0)))


def north_then_east(turn_at: float = 60.0) -> np.ndarray:
    """A leg due north from the origin to ξ = ``turn_at``, then one due east from there, level (the legs array)."""
    return np.array([[0.0, 0.0, turn_at, 0.0, 0.0, turn_at, 1.0],
                     [turn_at, 0.0, turn_at, 200.0, 0.5 * math.pi, 200.0, 1.0]])


def test_after_the_switch_the_prediction_flies_the_later_penalty_and_a_floor_ends_a_track_early():
    """``later`` is y_ed on the legs after the active one; a candidate that comes within ``floor`` of a point is
    not predicted further (its least distance below the floor), and the others are exactly as without one."""
    legs, model = north_then_east(), ResponseModel().array()
    state = np.array([10.0, 0.0, 0.0, 1.0, 0.0])
    point = np.array([[54.0, 60.0]])  # 6 m right (south) of the second leg, 60 m along it
    offsets, later = np.zeros(3), np.array([0.0, 6.0, -6.0])

    def least(floor: float = 0.0) -> np.ndarray:
        return predict_clearances(state, np.zeros(2), legs, 0, 8.0, offsets, later, np.ones(3), model, point,
                                  np.zeros((1, 2)), 0.25, 480, floor)[:, 0]

    exact = least()
    assert exact[1] < 0.5 < 5.5 < exact[0] < 6.5 < 11.5 < exact[2]  # onto the point, beside it, 12 m off
    floored = least(3.0)
    assert floored[1] < 3.0 and floored[1] >= exact[1] and floored[[0, 2]].tolist() == exact[[0, 2]].tolist()
    # on the first leg alone the later penalty is not flown
    first = predict_clearances(state, np.zeros(2), legs, 0, 8.0, np.zeros(2), np.array([0.0, 6.0]), np.ones(2),
                               model, np.array([[40.0, 3.0]]), np.zeros((1, 2)), 0.25, 80, 0.0)[:, 0]
    assert first[0] == first[1]


def test_where_no_penalty_for_every_leg_clears_a_turn_one_per_side_of_it_does_and_is_held_after_the_switch():
    """Walls either side of a gap on the first leg (y_ed 2-6 m passes it) and a box across the second leg, past
    the turn (y_ed -4 to 12 m runs into it): no penalty the same on both legs keeps the clearance, and the rule
    plans one for the gap and another, to the left, for after the turn, and flies that one after the switch."""
    from auv_guidance.predictive_avoidance import PlanContext
    from auv_model.world import Box, ObstacleWorld
    from auv_sonar.sonar import Sonar

    sonar = Sonar()
    world = ObstacleWorld(boxes=(Box((35.0, -40.0, -5.0), (45.0, -0.5, 5.0)), Box((35.0, 9.0, -5.0), (45.0, 25.0, 5.0)),
                                 Box((48.0, 45.0, -5.0), (64.0, 60.0, 5.0))))
    from auv_guidance.avoidance import AvoidanceSettings

    avoidance = PredictiveAvoidance(AvoidanceSettings(track_horizon=100.0))  # to the box, 90 m of flight ahead
    for k in range(4):
        t, north = 0.5 * k, 5.0 + 0.5 * k
        context = PlanContext(north_then_east(), 0, 8.0, 0.0, 1.0, 0.0, 1.0, (0.0, 0.0), ResponseModel())
        avoidance.update(sonar.scan(world, north, 4.0, 0.0, 0.0), sonar.relative_angles, north, 4.0, 0.0, 0, 0.0,
                         0.0, 0.0, t, 1.0, context=context)
    plan = avoidance.plan
    assert plan.feasible and plan.later_offset is not None, plan
    assert 2.0 <= plan.cross_offset <= 6.0 and plan.later_offset <= -4.0, plan  # north of the box
    avoidance.update(None, sonar.relative_angles, 62.0, 10.0, 0.5 * math.pi, 1, 60.0, 0.0, 0.5 * math.pi, 40.0, 1.0,
                     context=PlanContext(north_then_east(), 1, 8.0, 0.5 * math.pi, 1.0, 0.0, 1.0, (0.0, 0.0),
                                         ResponseModel()))
    # on the second leg the side planned for it is the side held (north of the box), not the gap's
    assert avoidance.plan.later_offset is None and avoidance.plan.cross_offset <= -4.0, avoidance.plan


def test_the_guidances_warm_up_loads_the_one_prediction_kernel_every_plan_then_calls():
    """Guidance.warm_up (the node's, before it says it is ready; make setup's, into numba's cache) loads the track
    prediction with the argument types the rule passes: a mission past an obstacle then compiles nothing more.
    In a fresh interpreter, so that no earlier test has loaded the kernel."""
    probe = """
from auv_bringup.direct import run_direct
from auv_bringup.scenario import load_scenario
from auv_guidance import track_prediction
loaded = []
warm_up = track_prediction.warm_up
track_prediction.warm_up = lambda: (warm_up(), loaded.append(len(track_prediction.predict_clearances.signatures)))
result = run_direct(load_scenario(sys.argv[1]), "los_smc", sys.argv[2], [], log=lambda line: None)
print(loaded, len(track_prediction.predict_clearances.signatures), result.completed, result.latches)
"""
    out = subprocess.run([sys.executable, "-c", "import sys" + probe, str(CONFIG / "scenarios" / "hard" /
                          "after_turn.yaml"), str(PARAMS_FILE)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    loaded, signatures, completed, latches = out.stdout.split()
    assert (loaded, signatures, completed) == ("[1]", "1", "True") and int(latches) >= 1, out.stdout


def sphere_seen_from_depths(depths) -> tuple[PredictiveAvoidance, object]:
    """A 3 m sphere at (30, 6) m, 10 m deep, scanned every 0.5 s by a vehicle heading north at 1 m/s on the leg
    from (0, 0) at each of ``depths`` in turn (the level fan sees the sphere's slice at the vehicle's depth): the
    rule, and the frame at the last scan."""
    from auv_guidance.avoidance import _Frame
    from auv_guidance.predictive_avoidance import PlanContext
    from auv_model.world import ObstacleWorld, Sphere
    from auv_sonar.sonar import Sonar

    sonar = Sonar()
    world = ObstacleWorld(spheres=(Sphere((30.0, 6.0, 10.0), 3.0),))
    rule = PredictiveAvoidance()
    for k, depth in enumerate(depths):
        t = 0.5 * k
        context = PlanContext(straight_leg(), 0, 8.0, 0.0, 1.0, 0.0, 1.0, (0.0, 0.0), ResponseModel())
        rule.update(sonar.scan(world, t, 0.0, depth, 0.0), sonar.relative_angles, t, 0.0, 0.0, 0, 0.0, 0.0, 0.0,
                    t, 1.0, context=context)
    frame = _Frame(t, 0.0, np.zeros(2), np.array([1.0, 0.0]), np.array([0.0, 1.0]), t, 1.0)
    return rule, frame


def test_a_still_sphere_seen_on_its_near_side_stands_for_its_whole_circle():
    from auv_guidance.predictive_avoidance import _whole_circle

    rule, frame = sphere_seen_from_depths(np.full(21, 10.0))  # level, at the sphere's equator
    (track,) = rule._tracks
    assert not track.moving
    circle = _whole_circle(track, frame)
    assert circle is not None
    assert circle == pytest.approx((30.0, 6.0, 3.0), abs=0.15)
    assert track.points[:, 0].max() < 31.0  # no scan saw more than its near side
    points, _ = rule._obstacle_points(frame, 100.0)
    assert points[:, 0].max() == pytest.approx(33.0, abs=0.15)  # its far side, which no scan has seen
    assert points[:, 1].max() == pytest.approx(9.0, abs=0.15)   # and the side the vehicle would pass on


def test_a_box_corner_or_a_face_does_not_stand_for_a_circle():
    from auv_guidance.avoidance import _Frame, _Track
    from auv_guidance.predictive_avoidance import _whole_circle

    frame = _Frame(0.0, 0.0, np.zeros(2), np.array([1.0, 0.0]), np.array([0.0, 1.0]), 0.0, 1.0)
    corner = _Track(0)  # a box's corner at (30, 0): its faces run on outside a small circle fitted at the corner
    faces = np.concatenate((np.column_stack((np.full(40, 30.0), np.linspace(0.0, 4.0, 40))),
                            np.column_stack((np.linspace(30.0, 34.0, 40), np.zeros(40)))))
    corner.add(faces, np.zeros(len(faces)))
    corner.circle = (0.0, 31.0, 1.0, 1.2)
    corner.sightings = [corner.circle]
    assert _whole_circle(corner, frame) is None
    face = _Track(1)  # a 6 m flat face fits a large circle within centimetres, but goes a few degrees round it
    line = np.column_stack((np.full(60, 30.0), np.linspace(-3.0, 3.0, 60)))
    face.add(line, np.zeros(len(line)))
    face.circle = (0.0, 69.6, 0.0, 39.6)
    face.sightings = [face.circle]
    assert _whole_circle(face, frame) is None
    inside = _Track(2)  # and nothing the vehicle is inside of, though its points lie on it all round
    around = np.linspace(0.0, 2.0 * math.pi, 200, endpoint=False)
    inside.add(np.column_stack((0.5 + 40.0 * np.cos(around), 40.0 * np.sin(around))), np.zeros(200))
    inside.circle = (0.0, 0.5, 0.0, 40.0)
    inside.sightings = [inside.circle]
    assert _whole_circle(inside, frame) is None
