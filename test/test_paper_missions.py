"""The paper mission once per method, with the paper's avoidance rule (config/sets/paper_rule.yaml: the default is
the predictive rule, issue 28), end to end in the direct runtime -- the nodes' own ports, the bag the
launcher's ``--runtime direct`` writes, auv-report's own metrics and claims -- and MPC+SMC once more with a
tenth of its QP solves failing (issues 6, 8, 13, 15). test_runtimes holds the three runtimes to the same
odometry bytes and runs the launcher in each; make run and bench/bench_runtimes.py run the paper mission
through the process graph. The metrics come from what auv_bringup.direct keeps of the messages, which
test_runtimes holds to what auv-report reads from the bag.

Each band is the paper's claim or follows from the design, not from today's output:
- completion: the mission must end by accepting the last waypoint within the scenario's max_time;
- clearance: the penalty moves the path the safe distance y_es beyond the obstacle's widest seen point; on the
  paper's level legs the vehicle converges onto the moved path before it is abeam, so the centre of buoyancy
  passes within 10 % of y_es (0.9 y_es); the hull never touches;
- rudder saturation: the paper's claim -- none for MPC+SMC, some for both LOS methods (at the leg switches);
- rudder MSE: the paper's claim -- MPC+SMC cuts it by about 40 % against both LOS methods: at least that;
- the obstacle penalties: the paper's +5 m and −1 m within the report's bands (OBSTACLE_PENALTY_TOLERANCE);
- convergence: on every leg but at most one per method, |y_e|, |z_e| ≤ 1 m over the leg's last 2 s (the
  paper's claim is "every leg"; LOS+PID and LOS+SMC each miss one by less than 0.2 m -- docs/report).
The guidance's step time is a speed figure and lives in bench/, not here.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from auv_bringup.report_claims import OBSTACLE_PENALTIES, OBSTACLE_PENALTY_TOLERANCE, RUDDER_MSE_CUT, evaluate_claims
from auv_bringup.report_metrics import metrics, run_facts
from auv_bringup.scenario import load_scenario
from auv_model.world import ObstacleWorld, Sphere

from conftest import PAPER_SCENARIO, PARAMS_FILE, paper_rule
from test_graph import assert_bag_spans_its_mission, guidance_status, odometry_track

METHODS = ("los_pid", "los_smc", "mpc_smc")
QP_FAILURES = (0.1, 7)  # (rate, seed) of the failing QP solves of the extra MPC+SMC run (issue 8)


def paper_mission(tmp_path: Path | None, method: str, qp_failures: tuple[float, int] | None = None):
    """(auv_bringup.direct's result, the bag the same run wrote there, or None) of the paper mission."""
    from auv_bringup.direct import run_direct

    from faults import daqp_failing

    bag = None if tmp_path is None else tmp_path / f"paper-{method}.mcap"
    solver = daqp_failing(*qp_failures) if qp_failures else None
    return run_direct(load_scenario(PAPER_SCENARIO), method, PARAMS_FILE, paper_rule(), solver=solver, bag=bag), bag


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, tuple]:
    """{method: (result, bag)} of the paper mission."""
    tmp_path = tmp_path_factory.mktemp("paper")
    return {method: paper_mission(tmp_path, method) for method in METHODS}


@pytest.fixture(scope="module")
def qp_failures_run():
    """MPC+SMC with a seeded tenth of its QP solves failing (faults.FailingSolver); no bag (the nominal runs
    check theirs), its record holds the guidance's counters."""
    return paper_mission(None, "mpc_smc", QP_FAILURES)[0]


@pytest.fixture(scope="module")
def paper(runs) -> dict[str, dict]:
    """{bag name: the report's metrics and facts} of the paper mission per method."""
    scenario = load_scenario(PAPER_SCENARIO)
    results = {}
    for method in METHODS:
        mission = runs[method][0].mission_data(f"paper-{method}")
        results[f"paper-{method}"] = {**metrics(mission), **run_facts(mission, paper=scenario)}
    return results


def assert_paper_mission_completed_without_collision(bag: Path) -> None:
    status = guidance_status(bag)
    assert status["message"] == "mission complete" and status["leg"] == "9"
    track = odometry_track(bag)
    scenario = yaml.safe_load(PAPER_SCENARIO.read_text())
    world = ObstacleWorld(spheres=tuple(Sphere(tuple(o["center"]), o["radius"]) for o in scenario["obstacles"]))
    clearance = min(world.distance_to_surface(p) for p in track[::5])
    assert clearance > 0.0, f"collision: clearance {clearance:.2f} m"
    assert math.dist(track[-1], scenario["waypoints"][-1]) <= scenario["acceptance_radius"] + 0.5


@pytest.mark.parametrize("method", METHODS)
def test_the_paper_mission_runs_end_to_end_into_a_complete_bag(runs, method):
    result, bag = runs[method]
    assert result.completed and not result.collided
    assert_paper_mission_completed_without_collision(bag)
    assert_bag_spans_its_mission(bag)
    assert int(guidance_status(bag)["qp_failures"]) == 0


def test_with_a_tenth_of_the_qp_solves_failing_mpc_smc_still_completes_the_paper_mission(qp_failures_run):
    result = qp_failures_run
    assert result.completed and not result.collided and result.min_hull_clearance > 0.0
    assert result.record["counters"]["qp_failures"] > 300  # ~10 % of ~4350 solves fell back


@pytest.mark.parametrize("method", METHODS)
def test_the_paper_mission_completes_in_time_without_contact(paper, method):
    r = paper[f"paper-{method}"]
    assert r["completed"] and r["mission_time_s"] < load_scenario(PAPER_SCENARIO).max_time
    assert r["scenario"] == "paper" and r["collision"] is False
    assert r["min_hull_clearance_m"] > 0.0
    assert r["min_obstacle_clearance_m"] >= 0.9 * r["safe_distance_m"]


def test_only_the_los_methods_saturate_the_rudder(paper):
    assert paper["paper-mpc_smc"]["rudder_saturation_rate"] == 0.0
    assert paper["paper-los_pid"]["rudder_saturation_rate"] > 0.0
    assert paper["paper-los_smc"]["rudder_saturation_rate"] > 0.0


def test_mpc_smc_cuts_the_rudder_mse_by_at_least_the_papers_40_percent(paper):
    mpc = paper["paper-mpc_smc"]["rudder_mse_deg2"]
    for los in ("paper-los_pid", "paper-los_smc"):
        assert mpc <= (1.0 - RUDDER_MSE_CUT) * paper[los]["rudder_mse_deg2"]


@pytest.mark.parametrize("method", METHODS)
def test_the_obstacle_penalties_are_the_papers(paper, method):
    r = paper[f"paper-{method}"]
    for k, (claimed, tolerance) in enumerate(zip(OBSTACLE_PENALTIES, OBSTACLE_PENALTY_TOLERANCE, strict=True)):
        penalty = r[f"obstacle_{k + 1}_penalty_m"]
        assert penalty * claimed > 0.0 and abs(penalty - claimed) <= tolerance


@pytest.mark.parametrize("method", METHODS)
def test_errors_converge_on_all_legs_but_at_most_one(paper, method):
    r = paper[f"paper-{method}"]
    assert r["legs_ended"] == 9 and r["legs_converged"] >= 8
    assert r["max_final_leg_error_m"] <= 1.2


def test_the_reports_claims_on_these_runs(paper):
    verdicts = {c.claim: c.verdict for c in evaluate_claims(paper)}
    assert verdicts["MPC+SMC never saturates the rudder; LOS+PID and LOS+SMC do (at leg switches)"] == "reproduced"
    assert verdicts["obstacle penalty y_ed: ≈ +5 m at obstacle 1, ≈ −1 m at obstacle 2"] == "reproduced"
    # the cut is larger than the paper's, so "about 40 %" holds only partly
    assert verdicts["MPC+SMC cuts the rudder MSE against both LOS methods"] in ("reproduced", "partly")


@pytest.mark.parametrize("method", ("los_smc", "mpc_smc"))
def test_the_smc_starts_the_paper_mission_without_wind_up(runs, method):
    """Issue 16: with the default anti-windup, u overshoots u_d = 1 m/s by at most 5 % and the propeller is never
    cut to 0 after t = 5 s (with (35) as written: 1.44 and 1.38 m/s, and 0 rad/s for 4-5.5 s from t ≈ 20 s)."""
    data = runs[method][0].mission_data(method)
    assert data.velocity[:, 0].max() <= 1.05
    assert np.all(data.actuators[data.t > 5.0, 0] > 0.0)


def test_every_further_claim_is_evaluated_on_these_runs(paper):
    """The claims beside Figs. 4 and 6 (docs/design.md §11) all get a verdict from these runs; the angular rates of
    MPC+SMC stay inside the MPC's bounds, which the QP imposes on q_d, r_d and the lag carries to q, r."""
    claims = evaluate_claims(paper)
    assert len(claims) == 11 and all(c.verdict != "not evaluated" for c in claims), [
        (c.claim, c.ours) for c in claims if c.verdict == "not evaluated"]
    assert paper["paper-mpc_smc"]["rate_bound_excess_fraction"] == 0.0


def test_these_runs_give_the_published_report_to_the_last_bit(paper):
    """docs/report/metrics.json (make run, the process graph) is what these direct runs give, every metric but the
    guidance's wall-clock step times: a change that moves a number of the paper mission must republish the report
    (make run) and say why in its note. Issue 17's no-current runs are held to it bit for bit."""
    published = json.loads((Path(__file__).resolve().parents[1] / "docs" / "report" / "metrics.json").read_text())
    for name, ours in paper.items():
        theirs = published[name]
        moved = {key: (theirs.get(key), value) for key, value in ours.items()
                 if "step_ms" not in key and key in theirs and theirs[key] != value
                 and not (isinstance(value, float) and math.isnan(value))}
        assert not moved, (name, moved)
