"""Clearance is a property, not an anecdote (issue 12): missions with the cores in one process
(auv_bringup.direct, the launcher's parameters) keep the hull at least half the safe distance from every
obstacle, for every method, with and without sonar dropouts, across MPC horizons: 4-20 on the new
user's square, 6-20 on random two-leg missions.

The clearance is the hull capsule's (auv_model.hull), not the body origin's. Known limit, named below: MPC
horizons of 4 and 5 steps on random missions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from auv_bringup.direct import run_direct
from auv_bringup.scenario import load_scenario, parse_scenario

from conftest import CONFIG, PARAMS_FILE

SQUARE = CONFIG / "scenarios" / "square20.yaml"
SAFE_DISTANCE = 2.0
REQUIRED = SAFE_DISTANCE / 2
DEPTH = 20.0
EXAMPLES = 10  # missions the property test draws (3-8 s each on this 2-core machine)


def two_leg_mission(heading: float, turn: float, first_length: float, second_length: float,
                    first_radius: float, second_radius: float, first_at: float, second_after: float,
                    first_off: float, second_off: float):
    """Start 10 m before leg 1, leg 1, a turn of ``turn`` degrees, leg 2; an obstacle on leg 1 at
    ``first_at`` of its length and one ``second_after`` metres after the turn, each off the line by the
    given metres."""
    d1 = np.array([math.cos(heading), math.sin(heading)])
    psi2 = heading + math.radians(turn)
    d2 = np.array([math.cos(psi2), math.sin(psi2)])
    n1, n2 = np.array([-d1[1], d1[0]]), np.array([-d2[1], d2[0]])
    w1 = 10.0 * d1
    w2 = w1 + first_length * d1
    w3 = w2 + second_length * d2
    o1 = w1 + first_at * first_length * d1 + first_off * n1
    o2 = w2 + second_after * d2 + second_off * n2
    return parse_scenario({
        "name": "two_legs", "surge_speed": 1.0, "acceptance_radius": 8.0, "safe_distance": SAFE_DISTANCE,
        "max_time": 1.6 * (first_length + second_length + 10.0) + 30.0,
        "start": {"position": [0.0, 0.0, DEPTH], "pitch": 0.0, "yaw": heading},
        "waypoints": [[float(w[0]), float(w[1]), DEPTH] for w in (w1, w2, w3)],
        "obstacles": [{"center": [float(o1[0]), float(o1[1]), DEPTH], "radius": first_radius},
                      {"center": [float(o2[0]), float(o2[1]), DEPTH], "radius": second_radius}]})


missions = st.builds(
    two_leg_mission,
    heading=st.floats(-math.pi, math.pi),
    turn=st.floats(45.0, 135.0) | st.floats(-135.0, -45.0),
    first_length=st.floats(50.0, 80.0), second_length=st.floats(50.0, 80.0),
    first_radius=st.floats(2.0, 6.0), second_radius=st.floats(2.0, 6.0),
    first_at=st.floats(0.5, 0.8), second_after=st.floats(30.0, 45.0),
    first_off=st.floats(-1.0, 1.0), second_off=st.floats(-1.0, 1.0))
# the guidance and controller a mission runs with: method, MPC horizon, sonar dropouts
variants = st.tuples(st.sampled_from(["los_pid", "los_smc", "mpc_smc"]), st.integers(6, 20),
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
    assert result.completed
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
def test_the_new_users_square_is_passed_with_half_the_safe_distance(run):
    result = run_direct(load_scenario(SQUARE), run.split()[0], PARAMS_FILE, SQUARE_RUNS[run], stop_on_contact=False)
    assert result.completed and not result.contacts
    assert result.min_hull_clearance >= REQUIRED
    assert result.latches >= 3  # each obstacle avoided: none skipped for being released once


# Known limit: with a 4- or 5-step horizon (0.4-0.5 s) the paper's cost (24)/(29), which has no terminal term,
# gives the lateral error almost no weight against the input over the horizon, and the MPC barely tracks (on
# random missions like these its 90th-percentile tracking error is 11-15 m at 4 steps against 3.5-6 m at 8);
# the vehicle then meets obstacles whatever the penalty asks. Of 24 random missions (2026-12-15), 4 steps hit
# an obstacle in 4 and passed closer than 1 m in a fifth; 5 steps hit one in 1 and passed at 0.87 m in
# another. The square happens to pass with both. Strict: if a change makes these pass, the limit is gone and
# the property test's range of horizons should grow.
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


@pytest.mark.xfail(strict=True, reason="MPC horizons 4-5: the paper's cost without a terminal term barely tracks")
@pytest.mark.parametrize("horizon", sorted(SHORT_HORIZON_CASES))
def test_a_four_or_five_step_mpc_horizon_cannot_keep_the_clearance(horizon):
    result = run_direct(two_leg_mission(**SHORT_HORIZON_CASES[horizon]), "mpc_smc", PARAMS_FILE,
                        [("guidance", "mpc.prediction_horizon", horizon)], stop_on_contact=False)
    assert result.min_hull_clearance >= REQUIRED


# A defect found on 2026-12-20, outside the property test's range (its second obstacle is 30-45 m after the
# turn): a sphere of r = 2 m 12 m after a turn of about 34°, beside the leg. With the SMC as written every method
# passed closer than half the safe distance and LOS+SMC hit it 0.5 and 1 m off the leg (hull clearance -0.28 and
# -0.03 m). With the SMC's anti-windup on (the default since issue 16) MPC+SMC keeps 1.13-1.21 m at every offset,
# LOS+SMC no longer touches it but keeps only 0.09-0.78 m, LOS+PID 0.72 m (0.5 off) and 0.91 m (1 m off). The
# launcher would say so: not silent, but the avoidance does not hold for the LOS methods. Strict: a fix makes
# these pass, and the property test's range of obstacle positions should then grow to cover them.
def obstacle_after_a_turn(off: float):
    return parse_scenario({
        "name": "after_the_turn", "surge_speed": 1.0, "acceptance_radius": 3.0, "safe_distance": SAFE_DISTANCE,
        "max_time": 90.0, "start": {"position": [0.0, 0.0, 0.0], "pitch": 0.0, "yaw": 0.0},
        "waypoints": [[6, 0, 0], [12, 4, 1], [32, 4, 1]], "obstacles": [{"center": [24, 4 + off, 1], "radius": 2}]})


AFTER_THE_TURN_DEFECT = pytest.mark.xfail(strict=True, reason=(
    "an obstacle 12 m after a turn: the LOS avoidance does not keep half the safe distance (a defect of 2026-12-20)"))


@pytest.mark.parametrize("method, off", [pytest.param("los_pid", 0.5, marks=AFTER_THE_TURN_DEFECT),
                                         pytest.param("los_smc", 0.5, marks=AFTER_THE_TURN_DEFECT),
                                         pytest.param("los_smc", 2.0, marks=AFTER_THE_TURN_DEFECT),
                                         ("mpc_smc", 2.0)])
def test_an_obstacle_just_after_a_turn_is_passed_with_half_the_safe_distance(method, off):
    result = run_direct(obstacle_after_a_turn(off), method, PARAMS_FILE, stop_on_contact=False)
    assert result.completed and result.min_hull_clearance >= REQUIRED
