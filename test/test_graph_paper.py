"""The paper mission through the process graph, once per method end to end (issue 6): it completes without
collision, its bag spans the mission, and the cores wired in one process (auv_bringup.direct) give the same
metrics. The runs start together (module fixture), each on its own ROS domain.
"""

from __future__ import annotations

import math
import os
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import yaml

from auv_bringup.report_data import load_mission
from auv_model.world import ObstacleWorld, Sphere

from conftest import PAPER_SCENARIO, TEST_DIR, direct_paper_mission, launch_with_external, next_domain_id
from test_graph import assert_bag_spans_its_mission, guidance_status, launch, launch_command, odometry_track

# The paper mission once per method. MPC+SMC runs with 10 % of its QP solves failing at random (issue 8):
# its guidance is the project's own node started by the test (--external guidance, test/failing_guidance.py),
# its MPC handed a solver that fails a seeded tenth of the solves. The nominal MPC+SMC mission is the main
# job's (make run), and one paper mission fewer keeps CI inside its budget.
PAPER_METHODS = ("los_pid", "los_smc", "mpc_smc")
QP_FAILURES = {"mpc_smc": (0.1, 7)}  # method -> (rate, seed) of the failing QP solves


def launch_with_failing_guidance(tmp_path: Path, scenario: Path, method: str, bag: Path,
                                 qp_failures: tuple[float, int]) -> tuple[int, str, str]:
    """auv-launch --external guidance, and the guidance started with the params file the launcher names."""
    domain = next_domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    run = launch_with_external(launch_command(scenario, method, bag, "--external", "guidance"), env,
                               [sys.executable, str(TEST_DIR / "failing_guidance.py"), *map(str, qp_failures)],
                               tmp_path / f"{bag.stem}-guidance.log", 900)
    return run["code"], run["announcement"] + run["out"], run["err"]


@pytest.fixture(scope="module")
def paper_runs(tmp_path_factory) -> dict[str, tuple[int, str, str, Path]]:
    """The paper missions at once: a lockstep graph keeps about 1.6 of the 2 cores busy, so together they
    take less wall time than one after the other; each runs on its own ROS domain."""
    tmp_path = tmp_path_factory.mktemp("paper")

    def run(method: str) -> tuple[int, str, str, Path]:
        bag = tmp_path / f"paper-{method}.mcap"
        if method in QP_FAILURES:
            return (*launch_with_failing_guidance(tmp_path, PAPER_SCENARIO, method, bag, QP_FAILURES[method]), bag)
        return (*launch(tmp_path, PAPER_SCENARIO, method, bag), bag)

    with ThreadPoolExecutor(max_workers=len(PAPER_METHODS)) as pool:
        return dict(zip(PAPER_METHODS, pool.map(run, PAPER_METHODS), strict=True))


@pytest.mark.slow
@pytest.mark.parametrize("method", ["los_pid", "los_smc", "mpc_smc"])
def test_the_cores_in_one_process_give_the_graphs_metrics(paper_runs, method):
    """auv_bringup.direct wires the cores as the graph does: the same paper mission (the MPC's seeded QP
    failures included) gives auv-report's metrics to rounding -- the nodes read θ, ψ back from the odometry's
    quaternion, the direct loop does not -- and the same counts and times exactly."""
    from auv_bringup.report_metrics import metrics

    code, _, err, bag = paper_runs[method]
    assert code == 0, err[-3000:]
    graph = metrics(load_mission(bag)[0])
    direct = metrics(direct_paper_mission(method, qp_failures=QP_FAILURES.get(method)).mission_data("d"))
    assert set(direct) == set(graph)
    for name, value in graph.items():
        if isinstance(value, float) and not name.startswith("guidance_step_ms"):  # wall time differs
            assert direct[name] == pytest.approx(value, rel=1e-6, abs=1e-6), name
        elif not name.startswith("guidance_step_ms"):
            assert direct[name] == value, name


def assert_paper_mission_completed_without_collision(bag: Path) -> None:
    status = guidance_status(bag)
    assert status["message"] == "mission complete" and status["leg"] == "9"
    track = odometry_track(bag)
    scenario = yaml.safe_load(PAPER_SCENARIO.read_text())
    world = ObstacleWorld(spheres=tuple(Sphere(tuple(o["center"]), o["radius"]) for o in scenario["obstacles"]))
    clearance = min(world.distance_to_surface(p) for p in track[::5])
    assert clearance > 0.0, f"collision: clearance {clearance:.2f} m"
    assert math.dist(track[-1], scenario["waypoints"][-1]) <= scenario["acceptance_radius"] + 0.5


@pytest.mark.slow
@pytest.mark.parametrize("method", ["los_pid", "los_smc", "mpc_smc"])
def test_paper_mission_completes_through_the_process_graph_without_collision(paper_runs, method):
    code, out, err, bag = paper_runs[method]
    assert code == 0, err[-3000:]
    assert "mission complete" in out and method in out and ("(external guidance)" in out) == (method in QP_FAILURES)
    assert_paper_mission_completed_without_collision(bag)
    assert_bag_spans_its_mission(bag)
    failures = int(guidance_status(bag)["qp_failures"])
    if method in QP_FAILURES:  # it completes with a tenth of the QP solves failing: ~10 % of ~4350 fell back
        assert failures > 300
    else:
        assert failures == 0


