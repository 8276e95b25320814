"""One node graph, three runtimes, identical results (issue 15): ``auv-launch --runtime processes|composed|direct``
run the same ports, so on the shortened mission they give the same /auv/odom bytes, message for message, and
the same metrics apart from wall-clock figures. A runtime that reordered a step, dropped a message or changed
a conversion would change the vehicle's states from that step on.
"""

from __future__ import annotations

import os
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from auv_bringup.bag_reader import BagReader
from auv_common import interface

from conftest import next_domain_id
from test_graph import launch_command, short_scenario

METHODS = ("los_pid", "los_smc", "mpc_smc")
RUNTIMES = ("processes", "composed", "direct")


def launch_runtime(scenario: Path, method: str, runtime: str, bag: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_DOMAIN_ID=str(next_domain_id()), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.run(launch_command(scenario, method, bag, "--runtime", runtime), env=env, capture_output=True,
                          text=True, timeout=600)


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[tuple[str, str], tuple[subprocess.CompletedProcess, Path]]:
    """The shortened mission once per (method, runtime); two at a time (the machine has two cores)."""
    tmp_path = tmp_path_factory.mktemp("runtimes")
    scenario = short_scenario(tmp_path)
    cases = [(method, runtime) for method in METHODS for runtime in RUNTIMES]

    def run(case: tuple[str, str]):
        bag = tmp_path / f"{case[0]}-{case[1]}.mcap"
        return launch_runtime(scenario, *case, bag), bag

    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(zip(cases, pool.map(run, cases), strict=True))


def odometry(bag: Path) -> list[tuple[int, bytes]]:
    with BagReader(bag) as reader:
        assert not reader.truncated
        return [(m.log_time_ns, bytes(m.data)) for m in reader.messages([interface.ODOMETRY])]


@pytest.mark.parametrize("method", METHODS)
def test_every_runtime_completes_the_mission_and_says_so_in_the_same_summary_line(runs, method):
    for runtime in RUNTIMES:
        result, bag = runs[method, runtime]
        assert result.returncode == 0, (runtime, result.stderr[-3000:])
        summary = result.stdout.strip().splitlines()[-1]
        assert summary.startswith(f"auv-launch: short {method}: mission complete at t = "), (runtime, summary)
        assert "graph start-up" in summary and "× real time" in summary and str(bag) in summary, summary


@pytest.mark.parametrize("method", METHODS)
def test_the_three_runtimes_give_the_same_odometry_bytes_message_for_message(runs, method):
    """The direct loop delivers every message at once; the graph's runs may stop a step or two later (the
    launcher stops them when it reads "mission complete"): each graph run's odometry is the direct run's, from
    t = 0 through the step that completed the mission, byte for byte."""
    direct = odometry(runs[method, "direct"][1])
    assert len(direct) > 1000 and direct[0][0] == 0
    for runtime in ("processes", "composed"):
        graph = odometry(runs[method, runtime][1])
        assert len(graph) >= len(direct) - 5, (runtime, len(graph), len(direct))
        first_difference = next((k for k, (a, b) in enumerate(zip(graph, direct, strict=False)) if a != b), None)
        assert first_difference is None, (runtime, first_difference, graph[first_difference][0])
        assert len(graph) <= len(direct), (runtime, "the graph went on past the direct run's end")


@pytest.mark.parametrize("method", METHODS)
def test_the_three_runtimes_give_the_same_metrics_apart_from_wall_clock_figures(runs, method):
    from auv_bringup.report_data import load_mission
    from auv_bringup.report_metrics import metrics

    results = {runtime: metrics(load_mission(runs[method, runtime][1])[0]) for runtime in RUNTIMES}
    for runtime in ("processes", "composed"):
        assert set(results[runtime]) == set(results["direct"])
        for name, value in results["direct"].items():
            if not name.startswith("guidance_step_ms"):  # wall time
                assert results[runtime][name] == value, (runtime, name)


def test_the_direct_runtime_refuses_what_needs_a_transport_in_one_line(tmp_path):
    scenario = short_scenario(tmp_path)
    for extra, flag in ((("--realtime", "2"), "--realtime"), (("--external", "guidance"), "--external")):
        result = subprocess.run([*launch_command(scenario, "los_pid", tmp_path / "x.mcap", "--runtime", "direct"),
                                 *extra], capture_output=True, text=True, timeout=120)
        assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
        assert flag in result.stderr and "--runtime processes" in result.stderr
