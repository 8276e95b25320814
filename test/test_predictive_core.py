"""The predictive rule's pieces called directly (docs/avoidance.md, "The predictive rule"): the water's drift as
the prediction carries it and as the guidance estimates it, and the side kept with a contact crossing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv_guidance.guidance import DriftEstimate
from auv_guidance.predictive_avoidance import CHOICE_BUFFER, SIDE_MARGIN, PredictiveAvoidance, ResponseModel
from auv_guidance.track_prediction import predict_clearances

PERIOD = 0.1  # s, the guidance period


def straight_leg(length: float = 400.0) -> np.ndarray:
    """One leg due north from the origin, level."""
    return np.array([[0.0, 0.0, length, 0.0, 0.0, length, 1.0]])


def predicted(drift, offsets=(0.0,), surge=1.0, seconds=20.0, state=None) -> np.ndarray:
    """(least distance, when, progress) of each offset, the vehicle on the leg heading north at ``surge``, one
    point far to the east (nothing near)."""
    state = np.array([0.0, 0.0, 0.0, surge, 0.0]) if state is None else state
    offsets = np.asarray(offsets, dtype=float)
    return predict_clearances(state, np.asarray(drift, dtype=float), straight_leg(), 0, 8.0, offsets,
                              np.full(len(offsets), surge), ResponseModel().array(), np.array([[0.0, 1000.0]]),
                              np.zeros((1, 2)), 0.25, round(seconds / 0.25))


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
    near = predict_clearances(state, drift, legs, 0, 8.0, np.zeros(1), np.ones(1), model, east_point,
                              np.zeros((1, 2)), 0.25, 80)[0, 0]
    assert near < 3.0  # carried towards the point east of the leg
    calm = predict_clearances(state, np.zeros(2), legs, 0, 8.0, np.zeros(1), np.ones(1), model, east_point,
                              np.zeros((1, 2)), 0.25, 80)[0, 0]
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
