"""A short mission per method, the cores in one process (auv_bringup.direct, the launcher's parameters), with
its outcome asserted (issue 13, item 2): about a second each, so that every law's defect that changes where
the vehicle goes fails here within seconds (and mutation testing runs it for every mutant of the cores).

The mission: a level start at 10 m, a descending leg (10 → 16 m over 50 m: the depth channel and the path
pitch), a 90° turn to the right, an obstacle of radius 3 m on the leg 50 m after the turn, a 90° turn to the
left; the plant's coefficients 20 % high for the first 40 s and 20 % low from 60 s to 100 s (the paper's
uncertainty windows, shortened).

The bands follow from the design or the paper, not from today's output:
- completion: the mission ends by accepting the last waypoint, within 1.6× the path length at 1 m/s
  (the max_time rule of test_clearance's missions) -- and without contact;
- clearance: the obstacle is centred on the leg, so its silhouette spans ±r; the predictive rule (the default,
  docs/avoidance.md) asks for a predicted track y_es + clearance_margin from it, and its prediction is within a
  few decimetres over the pass: the hull passes at 0.9 y_es at least;
- the penalty: the smallest candidate (1 m apart) whose track keeps that: at least r + y_es, at most that plus
  the margin and the candidates' spacing, with a metre for the convergence (|y_ed| in [5, 8.4] m);
- convergence: every leg ends with |y_e|, |z_e| ≤ 1 m over its last 2 s (the report's band, the paper's claim);
- the actuators: the paper's claims -- MPC+SMC never saturates the rudder, both LOS laws do at the turns,
  and MPC+SMC's rudder MSE is at most 60 % of either LOS law's (the paper's ~40 % cut, as a floor).
"""

from __future__ import annotations

import functools

import pytest

from auv_bringup.direct import run_direct
from auv_bringup.report_metrics import metrics, run_facts
from auv_bringup.scenario import parse_scenario
from auv_guidance.avoidance import AvoidanceSettings

from conftest import PARAMS_FILE

METHODS = ("los_pid", "los_smc", "mpc_smc")
SAFE_DISTANCE = 2.0
RADIUS = 3.0
PATH_LENGTH = 10.0 + 50.4 + 90.0 + 40.0   # start → waypoint 1 → … → waypoint 4, m

SCENARIO = parse_scenario({
    "name": "short", "surge_speed": 1.0, "acceptance_radius": 8.0, "safe_distance": SAFE_DISTANCE,
    "max_time": 1.6 * PATH_LENGTH,
    "start": {"position": [0.0, 0.0, 10.0], "pitch": 0.0, "yaw": 0.0},
    "waypoints": [[10, 0, 10], [60, 0, 16], [60, 90, 16], [20, 90, 16]],
    "obstacles": [{"center": [60, 50, 16], "radius": RADIUS}],
    "uncertainty": [{"start": 0, "end": 40, "scale": 1.2}, {"start": 60, "end": 100, "scale": 0.8}],
})


@functools.cache
def mission(method: str) -> dict:
    """The report's metrics and facts of the short mission with ``method`` (run once per method)."""
    data = run_direct(SCENARIO, method, PARAMS_FILE).mission_data(f"short-{method}")
    return {**metrics(data), **run_facts(data)}


@pytest.mark.parametrize("method", METHODS)
def test_the_short_mission_completes_in_time_without_contact(method):
    r = mission(method)
    assert r["completed"] and r["mission_time_s"] < SCENARIO.max_time
    assert r["collision"] is False and r["contacts"] == 0
    assert r["legs_ended"] == 3


@pytest.mark.parametrize("method", METHODS)
def test_the_obstacle_after_the_turn_is_passed_at_the_safe_distance(method):
    r = mission(method)
    margin = AvoidanceSettings().clearance_margin
    assert RADIUS + SAFE_DISTANCE <= abs(r["obstacle_1_penalty_m"]) <= RADIUS + SAFE_DISTANCE + margin + 2.0
    assert r["min_obstacle_clearance_m"] >= 0.9 * SAFE_DISTANCE
    assert r["min_hull_clearance_m"] >= 0.9 * SAFE_DISTANCE


@pytest.mark.parametrize("method", METHODS)
def test_every_leg_converges_in_cross_track_and_depth(method):
    r = mission(method)
    assert r["legs_converged"] == 3 and r["max_final_leg_error_m"] <= 1.0


def test_only_the_los_laws_saturate_the_rudder_and_mpc_cuts_its_mse():
    mpc = mission("mpc_smc")
    assert mpc["rudder_saturation_rate"] == 0.0
    for los in ("los_pid", "los_smc"):
        assert mission(los)["rudder_saturation_rate"] > 0.0
        assert mpc["rudder_mse_deg2"] <= 0.6 * mission(los)["rudder_mse_deg2"]
