"""Clearance is a property, not an anecdote (issues 12, 28): missions with the cores in one process
(auv_bringup.direct, the launcher's parameters: the predictive avoidance and a fan fixed to the hull) keep the hull
at least half the safe distance from every obstacle, for every method, with and without sonar dropouts, across MPC
horizons: 4-20 on the new user's square and on random two-leg missions with two obstacles a leg, the second
leg's from 5 m after the turn.

The clearance is the hull capsule's (auv_model.hull), not the body origin's. What the paper's rule could not keep
(MPC horizons of 4 and 5 steps, an obstacle 12 m after a turn) was named here as strict expected failures; they
pass with the predictive rule and are ordinary tests now.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from auv_bringup.direct import run_direct
from auv_bringup.scenario import load_scenario, parse_scenario

from conftest import CONFIG, PARAMS_FILE, paper_rule

SQUARE = CONFIG / "scenarios" / "square20.yaml"
SAFE_DISTANCE = 2.0
REQUIRED = SAFE_DISTANCE / 2
DEPTH = 20.0
EXAMPLES = 10  # missions the property test draws (3-8 s each on this 2-core machine)


def two_leg_mission(heading: float, turn: float, first_length: float, second_length: float,
                    radii: tuple[float, float, float, float], first_at: tuple[float, float],
                    second_after: tuple[float, float], offsets: tuple[float, float, float, float]):
    """Start 10 m before leg 1, leg 1, a turn of ``turn`` degrees, leg 2; two obstacles on leg 1 at ``first_at``
    fractions of its length and two on leg 2 ``second_after`` metres after the turn, each off the line by its
    ``offsets`` metres (positive: right of it), of ``radii``."""
    d1 = np.array([math.cos(heading), math.sin(heading)])
    psi2 = heading + math.radians(turn)
    d2 = np.array([math.cos(psi2), math.sin(psi2)])
    n1, n2 = np.array([-d1[1], d1[0]]), np.array([-d2[1], d2[0]])
    w1 = 10.0 * d1
    w2 = w1 + first_length * d1
    w3 = w2 + second_length * d2
    centres = [w1 + first_at[0] * first_length * d1 + offsets[0] * n1,
               w1 + first_at[1] * first_length * d1 + offsets[1] * n1,
               w2 + second_after[0] * d2 + offsets[2] * n2, w2 + second_after[1] * d2 + offsets[3] * n2]
    return parse_scenario({
        "name": "two_legs", "surge_speed": 1.0, "acceptance_radius": 8.0, "safe_distance": SAFE_DISTANCE,
        "max_time": 1.6 * (first_length + second_length + 10.0) + 60.0,
        "start": {"position": [0.0, 0.0, DEPTH], "pitch": 0.0, "yaw": heading},
        "waypoints": [[float(w[0]), float(w[1]), DEPTH] for w in (w1, w2, w3)],
        "obstacles": [{"center": [float(c[0]), float(c[1]), DEPTH], "radius": r} for c, r in zip(centres, radii,
                                                                                                strict=True)]})


# two obstacles a leg: on leg 1 in its first and its second half, on leg 2 from 5 m after the turn, the second
# 15-30 m after the first; each up to 2 m off the line
missions = st.builds(
    two_leg_mission,
    heading=st.floats(-math.pi, math.pi),
    turn=st.floats(45.0, 135.0) | st.floats(-135.0, -45.0),
    first_length=st.floats(70.0, 90.0), second_length=st.floats(70.0, 90.0),
    radii=st.tuples(*[st.floats(1.5, 4.0)] * 4),
    first_at=st.tuples(st.floats(0.2, 0.45), st.floats(0.6, 0.85)),
    second_after=st.floats(5.0, 45.0).flatmap(lambda a: st.tuples(st.just(a), st.floats(a + 15.0, a + 30.0))),
    offsets=st.tuples(*[st.floats(-2.0, 2.0)] * 4))
# the guidance and controller a mission runs with: method, MPC horizon, sonar dropouts
variants = st.tuples(st.sampled_from(["los_pid", "los_smc", "mpc_smc"]), st.integers(4, 20),
                     st.sampled_from([0.0, 0.3]))


def overrides(method: str, horizon: int, dropout: float) -> list[tuple[str, str, object]]:
    chosen = [("sonar", "dropout_probability", dropout), ("sonar", "seed", 3)]
    if method == "mpc_smc":
        chosen.append(("guidance", "mpc.prediction_horizon", horizon))
    return chosen


@settings(max_examples=EXAMPLES)
@given(mission=missions, variant=variants)
def test_every_method_keeps_half_the_safe_distance_on_random_two_leg_missions(mission, variant):
    method, horizon, dropout = variant
    result = run_direct(mission, method, PARAMS_FILE, overrides(method, horizon, dropout), stop_on_contact=False)
    assert result.completed and result.infeasible is None, result.infeasible
    assert result.min_hull_clearance >= REQUIRED, (
        f"{method} (horizon {horizon}, dropouts {dropout}): hull clearance {result.min_hull_clearance:.2f} m "
        f"< {REQUIRED} m on {mission}")


SQUARE_RUNS = {"los_pid": [], "los_smc": [], "mpc_smc": [],
               "mpc_smc horizon 20": [("guidance", "mpc.prediction_horizon", 20)],
               "mpc_smc horizon 4": [("guidance", "mpc.prediction_horizon", 4)],
               # dropouts at each method's default horizon (CI time, 2026-12-21): the property test above draws
               # horizons up to 20 with dropouts; horizon 4 with dropouts is no longer run
               "los_pid dropouts": [("sonar", "dropout_probability", 0.3)],
               "los_smc dropouts": [("sonar", "dropout_probability", 0.3)],
               "mpc_smc dropouts": [("sonar", "dropout_probability", 0.3)]}


@pytest.mark.parametrize("run", sorted(SQUARE_RUNS))
def test_the_new_users_square_is_passed_with_the_safe_distance(run):
    result = run_direct(load_scenario(SQUARE), run.split()[0], PARAMS_FILE, SQUARE_RUNS[run], stop_on_contact=False)
    assert result.completed and not result.contacts
    assert result.min_hull_clearance >= 0.9 * SAFE_DISTANCE


def test_with_the_papers_rule_each_obstacle_of_the_square_is_latched_once():
    """The paper's rule latches each obstacle and holds it until it is passed: none skipped for being released
    once (issue 12's defect: a turn hid an obstacle for a scan, it was released and driven through)."""
    result = run_direct(load_scenario(SQUARE), "mpc_smc", PARAMS_FILE,
                        paper_rule() + [("guidance", "mpc.prediction_horizon", 20)], stop_on_contact=False)
    assert result.completed and not result.contacts and result.min_hull_clearance >= REQUIRED
    assert result.latches >= 3


# MPC horizons of 4 and 5 steps (0.4-0.5 s). The paper's cost (24)/(29) has no terminal term: over so short a
# horizon the lateral error barely moves, and the MPC barely tracks (its 90th-percentile tracking error 11-15 m at 4
# steps against 3.5-6 m at 8). With the paper's rule, which moves the path and leaves the law to get there, these two
# missions hit an obstacle (2026-12-15: 4 of 24 random missions hit one at 4 steps, 1 at 5; a strict expected failure
# until issue 28). The predictive rule predicts the track such an MPC flies -- through its fitted closed loop, which a
# short horizon makes slower than the model assumes -- and re-plans it every scan: both pass.
SHORT_HORIZON_CASES = {
    4: dict(heading=2.1047516589452835, turn=-98.68986242710986, first_length=51.288547120826344,
            second_length=79.20963185318642, first_radius=4.385886816258754, second_radius=5.161052657674885,
            first_at=0.7731018143886359, second_after=32.849872100815844, first_off=0.3763088951834903,
            second_off=0.9629579612545329),
    5: dict(heading=0.38949200797517536, turn=125.89720969231793, first_length=68.7945402539815,
            second_length=56.354727743339176, first_radius=5.163588457337928, second_radius=2.625594954318164,
            first_at=0.5019968976747098, second_after=30.55023622504398, first_off=-0.3204797374410584,
            second_off=-0.46542429813084296),
}


def one_a_leg(first_radius: float, second_radius: float, first_at: float, second_after: float, first_off: float,
              second_off: float, **path):
    """Issue 12's two-leg mission: one obstacle a leg (the property test's cases before issue 28)."""
    scenario = two_leg_mission(radii=(first_radius, first_radius, second_radius, second_radius),
                               first_at=(first_at, first_at), second_after=(second_after, second_after),
                               offsets=(first_off, first_off, second_off, second_off), **path)
    return dataclasses.replace(scenario, obstacles=scenario.obstacles[::2])


@pytest.mark.parametrize("horizon", sorted(SHORT_HORIZON_CASES))
def test_a_four_or_five_step_mpc_horizon_keeps_the_clearance(horizon):
    result = run_direct(one_a_leg(**SHORT_HORIZON_CASES[horizon]), "mpc_smc", PARAMS_FILE,
                        [("guidance", "mpc.prediction_horizon", horizon)], stop_on_contact=False)
    assert result.completed and result.min_hull_clearance >= REQUIRED


@pytest.mark.parametrize("horizon", sorted(SHORT_HORIZON_CASES))
def test_with_the_papers_rule_a_four_or_five_step_horizon_does_not_keep_it(horizon):
    """The class reproduced: the same missions with the paper's rule (config/sets/paper_rule.yaml)."""
    result = run_direct(one_a_leg(**SHORT_HORIZON_CASES[horizon]), "mpc_smc", PARAMS_FILE,
                        paper_rule() + [("guidance", "mpc.prediction_horizon", horizon)], stop_on_contact=False)
    assert result.min_hull_clearance < REQUIRED


# An obstacle 12 m after a turn of about 34° (found on 2026-12-20, outside the property test's range then): a sphere
# of r = 2 m beside the leg. With the paper's rule LOS+SMC kept 0.09-0.78 m and LOS+PID 0.72 m (0.5 m off); strict
# expected failures until issue 28. The property test's second leg now starts its obstacles 5 m after the turn.
def obstacle_after_a_turn(off: float):
    return parse_scenario({
        "name": "after_the_turn", "surge_speed": 1.0, "acceptance_radius": 3.0, "safe_distance": SAFE_DISTANCE,
        "max_time": 90.0, "start": {"position": [0.0, 0.0, 0.0], "pitch": 0.0, "yaw": 0.0},
        "waypoints": [[6, 0, 0], [12, 4, 1], [32, 4, 1]], "obstacles": [{"center": [24, 4 + off, 1], "radius": 2}]})


@pytest.mark.parametrize("method, off", [("los_pid", 0.5), ("los_smc", 0.5), ("los_smc", 2.0), ("mpc_smc", 2.0)])
def test_an_obstacle_just_after_a_turn_is_passed_with_half_the_safe_distance(method, off):
    result = run_direct(obstacle_after_a_turn(off), method, PARAMS_FILE, stop_on_contact=False)
    assert result.completed and result.min_hull_clearance >= REQUIRED
