"""One node graph, three runtimes, identical results (issue 15): ``auv-launch --runtime
processes|composed|direct`` run the same ports, so on a short mission (two legs, an avoidance, completion)
they give the same /auv/odom bytes, message for message, and the same metrics apart from wall-clock figures. A
runtime that reordered a step, dropped a message or changed a conversion would change the vehicle's states
from that step on."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest
import yaml
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message

from auv_bringup.bag_reader import BagReader
from auv_common import interface
from auv_common.messages import ns_from_stamp

from conftest import PARAMS_FILE, next_domain_id
from test_bag import STEP_NS
from test_graph import launch_command

METHODS = ("los_pid", "los_smc", "mpc_smc")
RUNTIMES = ("processes", "composed", "direct")
# 30-36 s: two legs, a turn, a scan-driven avoidance of the sphere beside the second leg (released before the
# end), and completion
MISSION = {
    "name": "runtimes", "surge_speed": 1.0, "acceptance_radius": 3.0, "safe_distance": 2.0, "max_time": 90.0,
    "start": {"position": [0.0, 0.0, 0.0], "pitch": 0.0, "yaw": 0.0},
    "waypoints": [[6, 0, 0], [12, 4, 1], [32, 4, 1]],
    "obstacles": [{"center": [24, 5.5, 1], "radius": 2}],
    "uncertainty": [{"start": 0, "end": 15, "scale": 1.2}],
}


# A collided mission with every shape a scenario takes (issue 27): without the sonar the vehicle flies into the box
# beside its second leg; the cylinder and the sphere are passed. The collision ends each run at its contact step.
COLLIDING = {
    **{key: MISSION[key] for key in ("surge_speed", "acceptance_radius", "safe_distance", "max_time", "start")},
    "name": "colliding", "start": {"position": [0.0, 0.0, 1.0], "pitch": 0.0, "yaw": 0.0},
    "waypoints": [[6, 0, 1], [12, 4, 1], [40, 4, 1]],
    "obstacles": [{"shape": "box", "center": [26, 4.5, 1], "size": [2, 3, 4]},
                  {"shape": "cylinder", "center": [20, -4], "radius": 1.5, "top": 0, "bottom": 10},
                  {"center": [34, 9, 1], "radius": 1.5}],
}
COLLIDING_METHOD = "los_smc"
BLIND = ("--set", "guidance.use_sonar=false")


def mission_file(tmp_path: Path, mission: dict = MISSION) -> Path:
    path = tmp_path / f"{mission['name']}.yaml"
    path.write_text(yaml.safe_dump(mission))
    return path


def launch_runtime(scenario: Path, method: str, runtime: str, bag: Path, *extra: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_DOMAIN_ID=str(next_domain_id()), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.run(launch_command(scenario, method, bag, "--runtime", runtime, *extra), env=env,
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[tuple[str, str], tuple[subprocess.CompletedProcess, Path]]:
    """The mission once per (method, runtime), and the colliding one per runtime ("colliding", runtime), one at a
    time (the other test worker has the other core)."""
    tmp_path = tmp_path_factory.mktemp("runtimes")
    scenario, colliding = mission_file(tmp_path), mission_file(tmp_path, COLLIDING)
    cases = [(method, runtime) for method in METHODS for runtime in RUNTIMES]

    def run(case: tuple[str, str]):
        bag = tmp_path / f"{case[0]}-{case[1]}.mcap"
        if case[0] == "colliding":
            return launch_runtime(colliding, COLLIDING_METHOD, case[1], bag, *BLIND), bag
        return launch_runtime(scenario, *case, bag), bag

    return {case: run(case) for case in cases + [("colliding", runtime) for runtime in RUNTIMES]}


def odometry(bag: Path) -> list[bytes]:
    """The CDR of every /auv/odom in the bag, in order. (Not their log times: the recorder logs a message at the
    latest /clock it had received, and under load an odometry can overtake its own /clock on the way.)"""
    with BagReader(bag) as reader:
        assert not reader.truncated
        return [bytes(m.data) for m in reader.messages([interface.ODOMETRY])]


@pytest.mark.parametrize("method", METHODS)
def test_every_runtime_completes_the_mission_and_says_so_in_the_same_summary_line(runs, method):
    for runtime in RUNTIMES:
        result, bag = runs[method, runtime]
        assert result.returncode == 0, (runtime, result.stderr[-3000:])
        summary = result.stdout.strip().splitlines()[-1]
        assert summary.startswith(f"auv-launch: runtimes {method}: mission complete at t = "), (runtime, summary)
        assert "graph start-up" in summary and "× real time" in summary and str(bag) in summary, summary


def test_a_collision_ends_every_runtime_at_its_contact_step_with_exit_3_and_the_same_line(runs):
    lines = set()
    for runtime in RUNTIMES:
        result, bag = runs["colliding", runtime]
        assert result.returncode == 3, (runtime, result.stderr[-3000:])
        line = result.stderr.strip().splitlines()[-1]
        assert line.startswith("auv-launch: colliding los_smc: collision with obstacle 1 at t = "), line  # the box
        lines.add(line.removesuffix(f"; bag kept: {bag}"))
    assert len(lines) == 1, lines


@pytest.mark.parametrize("method", [*METHODS, "colliding"])
def test_the_three_runtimes_give_the_same_odometry_bytes_message_for_message(runs, method):
    """The direct loop delivers every message at once, and the graph runs to the same last step: each graph
    run's odometry is the direct run's, from t = 0 through the step that completed the mission (or collided),
    byte for byte, not a step more or less."""
    direct = odometry(runs[method, "direct"][1])
    stamps = [ns_from_stamp(deserialize_message(data, Odometry).header.stamp) for data in direct]
    assert len(direct) > 1000 and stamps == [k * STEP_NS for k in range(len(direct))]
    for runtime in ("processes", "composed"):
        graph = odometry(runs[method, runtime][1])
        assert len(graph) == len(direct), (runtime, len(graph), len(direct))
        first_difference = next((k for k, (a, b) in enumerate(zip(graph, direct, strict=False)) if a != b), None)
        assert first_difference is None, (runtime, "first different odometry at t =",
                                          first_difference * STEP_NS / 1e9 if first_difference is not None else 0)


@pytest.mark.parametrize("method", [*METHODS, "colliding"])
def test_every_runtime_records_the_same_messages_of_every_simulation_stamped_topic(runs, method):
    """Not only the odometry: every topic the loop stamps in simulation time holds as many messages in each
    runtime's bag -- the answers to the last step included (before, the direct runtime's bag of a collision
    lacked the controller's answer to the contact step, and its hull clearance read positive)."""
    from auv_bringup.recorder_node import SIMULATION_STAMPED

    counts = {}
    for runtime in RUNTIMES:
        with BagReader(runs[method, runtime][1]) as reader:
            counts[runtime] = {topic: n for topic, (n, _) in reader.topic_counts().items()
                               if topic in SIMULATION_STAMPED}
    assert counts["processes"] == counts["direct"] == counts["composed"], counts


@pytest.mark.parametrize("method", [*METHODS, "colliding"])
def test_the_three_runtimes_give_the_same_metrics_apart_from_wall_clock_figures(runs, method):
    from auv_bringup.report_data import load_mission
    from auv_bringup.report_metrics import metrics

    results = {runtime: metrics(load_mission(runs[method, runtime][1])[0]) for runtime in RUNTIMES}
    for runtime in ("processes", "composed"):
        assert set(results[runtime]) == set(results["direct"])
        for name, value in results["direct"].items():
            if not name.startswith("guidance_step_ms"):  # wall time
                assert results[runtime][name] == value, (runtime, name)
    if method == "colliding":  # the hull went inside the box, and the report says so in every runtime
        assert results["direct"]["min_hull_clearance_m"] < 0.0, results["direct"]["min_hull_clearance_m"]
        clearances = [results["direct"][f"obstacle_{k}_clearance_m"] for k in (1, 2, 3)]
        assert clearances[0] < min(clearances[1:]), clearances  # obstacle 1: the box, the file's first


def test_the_direct_runtime_refuses_what_needs_a_transport_in_one_line(tmp_path):
    scenario = mission_file(tmp_path)
    for extra, flag in ((("--realtime", "2"), "--realtime"), (("--external", "guidance"), "--external")):
        result = subprocess.run([*launch_command(scenario, "los_pid", tmp_path / "x.mcap", "--runtime", "direct"),
                                 *extra], capture_output=True, text=True, timeout=120)
        assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
        assert flag in result.stderr and "--runtime processes" in result.stderr


@pytest.mark.parametrize("method", METHODS)
def test_run_directs_record_gives_the_metrics_the_bag_gives(runs, method):
    """auv_bringup.direct keeps from the messages what auv-report reads from the bag (test_paper_missions judges
    the paper's claims by it): the same metrics, to the rounding of the path errors' angles (the bag carries
    them as a quaternion)."""
    from auv_bringup.direct import run_direct
    from auv_bringup.report_data import load_mission
    from auv_bringup.report_metrics import metrics
    from auv_bringup.scenario import load_scenario

    recorded = metrics(load_mission(runs[method, "direct"][1])[0])
    scenario = load_scenario(runs[method, "direct"][1].parent / "runtimes.yaml")
    kept = metrics(run_direct(scenario, method, PARAMS_FILE).mission_data("kept"))
    assert set(kept) == set(recorded)
    for name, value in recorded.items():
        if name.startswith("guidance_step_ms"):  # wall time
            continue
        if isinstance(value, float):
            assert kept[name] == pytest.approx(value, rel=1e-6, abs=1e-6), name
        else:
            assert kept[name] == value, name


def test_every_message_the_graph_recorded_is_decoded_as_rclpy_reads_it_and_encoded_as_the_middleware_wrote_it(runs):
    """auv_bringup.cdr, which the direct runtime writes with and auv-report reads with, on real middleware CDR:
    the graph's MPC+SMC bag, every topic: the same values as rclpy's; the middleware's bytes exactly but for
    /diagnostics and the heartbeats, whose padding can carry a buffer's old bytes, and where every other byte is
    the same."""
    from padding_oracle import zero_padding
    from test_cdr import assert_same_values

    from auv_bringup import cdr
    from auv_bringup.message_types import message_class

    exact: dict[str, int] = {}
    count: dict[str, int] = {}
    with BagReader(runs["mpc_smc", "processes"][1]) as reader:
        for topic, type_name, data, _, _ in reader.messages():
            data = bytes(data) + bytes(-len(data) % 4)  # the recorder's own status: serialized, not sent
            cls = message_class(type_name)
            reference = deserialize_message(data, cls)
            assert_same_values(cdr.decode(data, cls), reference, topic)
            written = cdr.encode(reference)
            assert len(written) == len(data), topic
            assert all(a == b for a, b in zip(written, data, strict=True) if a != 0), topic
            zeroed = zero_padding(serialize_message(reference), reference)
            assert written == zeroed + bytes(len(written) - len(zeroed)), topic
            exact[topic] = exact.get(topic, 0) + (written == data)
            count[topic] = count.get(topic, 0) + 1
    assert count[interface.ODOMETRY] > 1000 and count[interface.SONAR] > 50, count
    statuses = (interface.DIAGNOSTICS, interface.HEARTBEAT)  # DiagnosticArrays both
    assert {topic: n for topic, n in exact.items() if topic not in statuses} \
        == {topic: n for topic, n in count.items() if topic not in statuses}
