"""auv-report (issue 7): the metrics of SPEC §11 on a synthetic bag worked out by hand, the figures, the claims,
and bad input (truncated, foreign, non-MCAP and missing files) through the command line.

The synthetic mission runs 80 s at the controller's 0.02 s (k = 0 … 3999, t = 0.02 k), the guidance every fifth
step, and is built so that every window of the tracking metrics is visible:

    t (s)      0 ─── 20 ──── 25 ─────────── 45 ── 47 ── 49 ─────────── 69 ────────── 80
    leg        1 ──────────── 2 ──────────────────────────────────────────────────────
    y_ed       0 ──────────────────────────────── 5 ─── 0 ─────────────────────────────
    counted    no   (first 20 s) yes  no (switch+20)  yes  no (avoid) no (release+20) yes
    y_e        50            0.5    50               2     50          50            −3
"""

from __future__ import annotations

import json
import math
import random
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from rclpy.serialization import serialize_message

from auv_bringup.bag import BagWriter, qos_to_yaml
from auv_bringup.report import (MissionData, evaluate_claims, load_mission, method_bags, metrics,
                                tracking_mask)
from auv_common import interface, qos
from auv_common.messages import (avoidance_message, diagnostics_message, joint_state_message, odometry_message,
                                 path_error_message, path_message, setpoint_message)
from auv_sonar.sonar_node import obstacle_markers
from auv_sonar.world import ObstacleWorld, Sphere
from test_bag import random_cuts

STEP_NS = 20_000_000           # 0.02 s
STEPS = 4000                   # 80 s
GUIDANCE_EVERY = 5             # T = 0.1 s
FIN_LIMIT = math.radians(25.0)
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
OBSTACLE = Sphere((0.0, 6.0, 5.0), 2.0)       # the vehicle passes 4 m from its surface at t = 40 s
FAR_OBSTACLE = Sphere((100.0, -50.0, 5.0), 3.0)
WAYPOINTS = [(-40.0, 0.0, 5.0), (-15.0, 0.0, 5.0), (40.0, 0.0, 5.0)]


def cross_track(t: float) -> float:
    if 20.0 <= t < 25.0:
        return 0.5
    if 45.0 <= t < 47.0:
        return 2.0
    if t >= 69.0:
        return -3.0
    return 50.0  # only where the metrics must not look


def write_synthetic_bag(path: Path, complete: bool = True, corrupted: bool = False) -> None:
    """``corrupted``: every 97th step also carries non-finite odometry, commands, setpoints, path errors and
    avoidance offsets with the same stamps, as a foreign publisher on the graph would leave them in a bag."""
    topics = {interface.ODOMETRY: qos.LOCKSTEP, interface.ACTUATORS: qos.LOCKSTEP,
              interface.ACTUATORS_COMMANDED: qos.LOCKSTEP, interface.PATH_ERROR: qos.LOCKSTEP,
              interface.AVOIDANCE: qos.LOCKSTEP, interface.SETPOINT: qos.LOCKSTEP, interface.PATH: qos.LATCHED,
              interface.OBSTACLES: qos.LATCHED, interface.DIAGNOSTICS: qos.DIAGNOSTICS}
    with BagWriter(path) as bag:
        for topic, profile in topics.items():
            bag.add_topic(topic, interface.RECORDED_TOPICS[topic], profile)

        def put(topic: str, message, t_ns: int) -> None:
            bag.write(topic, serialize_message(message), t_ns)

        put(interface.PATH, path_message(WAYPOINTS, 0), 0)
        put(interface.OBSTACLES, obstacle_markers(ObstacleWorld((OBSTACLE, FAR_OBSTACLE))), 0)
        for k in range(STEPS):
            t_ns, t = k * STEP_NS, k * 0.02
            put(interface.ODOMETRY, odometry_message([t - 40.0, 0.0, 5.0, 0.0, 0.0, 1.0, 0, 0, 0, 0], t_ns), t_ns)
            if k % GUIDANCE_EVERY == 0:
                leg = 1 if t < 25.0 else 2
                frame = f"leg_{leg}"
                vertical = 0.5 if cross_track(t) != 50.0 else -50.0
                put(interface.PATH_ERROR, path_error_message(0.0, cross_track(t), vertical, 0.0, 0.0, t_ns, frame),
                    t_ns)
                put(interface.AVOIDANCE, avoidance_message(5.0 if 47.0 <= t < 49.0 else 0.0, 0.0, t_ns, frame), t_ns)
                put(interface.SETPOINT, setpoint_message(1.0, 0.0, 0.0, 0.0, 0.0, t_ns), t_ns)
                step_ms = 1.0 if (k // GUIDANCE_EVERY) % 2 == 0 else 3.0
                put(interface.DIAGNOSTICS, diagnostics_message(t_ns, "auv_guidance/guidance", "guiding", [
                    ("leg", leg), ("complete", False), ("step_ms", step_ms), ("stability_value", -1.0),
                    ("stability_inactive_steps", k // GUIDANCE_EVERY), ("stability_exact_steps", 2),
                    ("stability_capped_steps", 3), ("stability_constraint_max", 0.25), ("qp_failures", 0)]), t_ns)
            # 30° commanded for the first 10 % of the steps (saturated to 25°), 10° after; stern plane −20°
            rudder = math.radians(30.0 if k < STEPS // 10 else 10.0)
            stern = math.radians(-20.0)
            put(interface.ACTUATORS_COMMANDED, joint_state_message(1000.0, stern, rudder, t_ns), t_ns)
            put(interface.ACTUATORS, joint_state_message(150.0, stern, min(rudder, FIN_LIMIT), t_ns), t_ns)
            if corrupted and k % 97 == 0:
                nan = math.nan
                put(interface.ODOMETRY, odometry_message([nan, 0.0, 5.0, 0.0, 0.0, 1.0, 0, 0, 0, 0], t_ns), t_ns)
                put(interface.ACTUATORS, joint_state_message(math.inf, stern, rudder, t_ns), t_ns)
                put(interface.ACTUATORS_COMMANDED, joint_state_message(1000.0, nan, rudder, t_ns), t_ns)
                put(interface.SETPOINT, setpoint_message(nan, 0.0, 0.0, 0.0, 0.0, t_ns), t_ns)
                put(interface.PATH_ERROR, path_error_message(0.0, nan, 0.0, 0.0, 0.0, t_ns, "leg_1"), t_ns)
                put(interface.AVOIDANCE, avoidance_message(-math.inf, 0.0, t_ns, "leg_1"), t_ns)
        if complete:
            end_ns = STEPS * STEP_NS
            put(interface.DIAGNOSTICS, diagnostics_message(end_ns, "auv_guidance/guidance", "mission complete", [
                ("leg", 2), ("complete", True), ("step_ms", 2.0), ("stability_value", 0.0),
                ("stability_inactive_steps", 7), ("stability_exact_steps", 2), ("stability_capped_steps", 3),
                ("stability_constraint_max", 0.25), ("qp_failures", 1)]), end_ns)


@pytest.fixture(scope="module")
def bag_dir(tmp_path_factory) -> Path:
    directory = tmp_path_factory.mktemp("report")
    write_synthetic_bag(directory / "synthetic-mpc_smc.mcap")
    return directory


@pytest.fixture(scope="module")
def bag(bag_dir) -> Path:
    return bag_dir / "synthetic-mpc_smc.mcap"


@pytest.fixture(scope="module")
def mission(bag) -> MissionData:
    data, notice = load_mission(bag)
    assert notice is None
    return data


def run_report(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "auv_bringup.report", *args], capture_output=True, text=True,
                          timeout=120)


# --------------------------------------------------------------------------------------------------------------
# the metrics, by hand

EXPECTED = {
    # (400 · 25² + 3600 · 10²) / 4000 of the applied angle
    "rudder_mse_deg2": 152.5,
    "sternplane_mse_deg2": 400.0,
    # 400 of 4000 commanded angles beyond 25°, none of the stern plane's
    "rudder_saturation_rate": 0.1,
    "sternplane_saturation_rate": 0.0,
    # 250 samples at 0.5 m, 100 at 2 m, 550 at −3 m
    "cross_track_rms_m": math.sqrt((250 * 0.25 + 100 * 4.0 + 550 * 9.0) / 900),
    "vertical_rms_m": 0.5,
    "max_cross_track_m": 3.0,
    # |(0, 0, 5) − (0, 6, 5)| − 2 at t = 40 s
    "min_obstacle_clearance_m": 4.0,
    "mission_time_s": 80.0,
    "completed": True,
    "guidance_step_ms_median": 2.0,
    "guidance_step_ms_p99": 3.0,
    "stability_inactive_steps": 7,
    "stability_exact_steps": 2,
    "stability_capped_steps": 3,
    "stability_constraint_max": 0.25,
    "qp_failures": 1,
    "obstacle_1_penalty_m": 5.0,
    "obstacle_2_penalty_m": None,
    "max_cross_offset_m": 5.0,
    "min_cross_offset_m": 0.0,
    "legs_ended": 2,
    "legs_converged": 1,  # leg 1 ends at 0.5 m, leg 2 at 3 m
    "max_final_leg_error_m": 3.0,
}
SPEC_METRICS = ("rudder_mse_deg2", "sternplane_mse_deg2", "rudder_saturation_rate", "sternplane_saturation_rate",
                "cross_track_rms_m", "vertical_rms_m", "max_cross_track_m", "min_obstacle_clearance_m",
                "mission_time_s", "completed", "guidance_step_ms_median", "guidance_step_ms_p99",
                "stability_inactive_steps", "stability_exact_steps", "stability_capped_steps",
                "stability_constraint_max", "qp_failures")


def assert_metrics(result: dict) -> None:
    assert set(SPEC_METRICS) <= set(result)
    for key, expected in EXPECTED.items():
        if expected is None or isinstance(expected, bool):
            assert result[key] is expected, key
        else:
            assert result[key] == pytest.approx(expected, abs=1e-9), key


def test_mission_is_on_the_controller_grid(mission):
    assert mission.t.size == STEPS and np.allclose(np.diff(mission.t), 0.02)
    assert mission.completed and mission.completion_time == pytest.approx(80.0)
    assert len(mission.obstacles) == 2 and mission.waypoints.shape == (3, 3)
    # the guidance's outputs are held between its 0.1 s updates
    assert mission.path_error[1001:1005, 1].tolist() == [0.5] * 4


def test_metrics_of_the_synthetic_mission_match_the_hand_worked_values(mission):
    assert_metrics(metrics(mission, FIN_LIMIT))


def test_tracking_excludes_start_switch_avoidance_and_release_windows(mission):
    mask = tracking_mask(mission)
    counted = np.flatnonzero(mask) * 0.02
    assert mask.sum() == 250 + 100 + 550
    assert counted.min() == pytest.approx(20.0)
    assert not mask[(mission.t >= 25.0) & (mission.t < 45.0)].any()   # leg switch at 25 s
    assert not mask[(mission.t >= 47.0) & (mission.t < 69.0)].any()   # avoiding, then released at 49 s
    assert mask[(mission.t >= 69.0)].all()


def test_saturation_is_read_before_saturation():
    t = np.arange(10) * 0.02
    commanded = np.zeros((10, 3))
    commanded[:3, 2] = math.radians(26.0)        # beyond the limit: counted
    commanded[3, 2] = -math.radians(25.0) + 1e-6  # inside it: not counted
    nan = np.full((10, 5), math.nan)
    data = MissionData("d", t, np.zeros((10, 3)), np.zeros((10, 2)), np.zeros((10, 5)),
                       np.clip(commanded, -FIN_LIMIT, FIN_LIMIT), commanded, nan, np.zeros(10), np.zeros((10, 3)),
                       np.full(10, -1))
    result = metrics(data, FIN_LIMIT)
    assert result["rudder_saturation_rate"] == pytest.approx(0.3)
    assert result["cross_track_rms_m"] is None and result["completed"] is False
    assert result["mission_time_s"] == pytest.approx(0.18)


# --------------------------------------------------------------------------------------------------------------
# the claims

def claim_results(**overrides) -> dict[str, dict]:
    base = {"rudder_mse_deg2": 10.0, "rudder_saturation_rate": 0.0, "obstacle_1_penalty_m": 5.2,
            "obstacle_2_penalty_m": -0.8, "completed": True, "legs_ended": 9, "legs_converged": 9,
            "max_final_leg_error_m": 0.3, "guidance_step_ms_median": 2.0, "guidance_step_ms_p99": 8.0}
    results = {"paper-mpc_smc": dict(base), "paper-los_pid": dict(base, rudder_mse_deg2=16.0,
                                                                    rudder_saturation_rate=0.02),
               "paper-los_smc": dict(base, rudder_mse_deg2=17.0, rudder_saturation_rate=0.01)}
    for name, values in overrides.items():
        results[name].update(values)
    return results


def test_claims_reproduced_when_the_numbers_agree_with_the_paper():
    claims = evaluate_claims(claim_results())
    assert [c.verdict for c in claims] == ["reproduced"] * 5
    assert "−38 % vs los_pid" in claims[0].ours.replace("-", "−")


def test_claims_not_reproduced_and_not_evaluated():
    results = claim_results(**{"paper-mpc_smc": {"rudder_mse_deg2": 20.0, "rudder_saturation_rate": 0.1,
                                                 "guidance_step_ms_median": 12.0, "guidance_step_ms_p99": 20.0}})
    verdicts = [c.verdict for c in evaluate_claims(results)]
    assert verdicts[0] == "not reproduced" and verdicts[4] == "not reproduced"
    del results["paper-los_smc"]
    claims = evaluate_claims(results)
    assert claims[0].verdict == claims[1].verdict == "not evaluated" and "los_smc" in claims[0].ours


def test_methods_are_found_from_the_bag_stems():
    assert method_bags(["paper-mpc_smc_plain", "paper-mpc_smc", "run-los_pid"]) == {
        "mpc_smc": "paper-mpc_smc", "los_pid": "run-los_pid"}


# --------------------------------------------------------------------------------------------------------------
# the command line

def test_cli_writes_metrics_figures_and_report(bag, bag_dir, tmp_path):
    other = bag_dir / "synthetic-los_pid.mcap"
    shutil.copyfile(bag, other)
    out = tmp_path / "report"
    done = run_report(str(bag), str(other), "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    results = json.loads((out / "metrics.json").read_text())
    assert list(results) == ["synthetic-mpc_smc", "synthetic-los_pid"]
    for result in results.values():
        assert_metrics(result)
    for name in ("fig3", "fig4", "fig5", "fig6"):
        png = (out / f"{name}.png").read_bytes()
        assert png.startswith(PNG_SIGNATURE) and len(png) > 10_000, name
    report = (out / "report.md").read_text()
    assert "| `rudder_mse_deg2` | 152.5 | 152.5 |" in report
    for name in ("fig3", "fig4", "fig5", "fig6"):
        assert f"![{name}]({name}.png)" in report
    assert "not evaluated" in report  # no los_smc bag


def test_truncated_bag_uses_what_is_readable(bag, tmp_path):
    cut = tmp_path / "cut-mpc_smc.mcap"
    data = bag.read_bytes()
    cut.write_bytes(data[:len(data) // 2])
    out = tmp_path / "report"
    done = run_report(str(cut), "--out", str(out))
    assert done.returncode == 0, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "truncated" in lines[0] and str(cut) in lines[0]
    result = json.loads((out / "metrics.json").read_text())["cut-mpc_smc"]
    assert result["completed"] is False and result["truncated"] is True
    assert 0.0 < result["mission_time_s"] < 80.0
    assert (out / "fig3.png").read_bytes().startswith(PNG_SIGNATURE)


def one_line_error(done: subprocess.CompletedProcess, path: Path) -> str:
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0]
    return lines[0]


def test_foreign_mcap_is_refused_in_one_line(tmp_path):
    foreign = tmp_path / "foreign.mcap"
    with open(foreign, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="", library="someone else")
        schema = writer.register_schema("Point", "jsonschema", b"{}")
        channel = writer.register_channel("/points", "json", schema)
        writer.add_message(channel, 0, b'{"x": 1}', 0)
        writer.finish()
    line = one_line_error(run_report(str(foreign), "--out", str(tmp_path / "out")), foreign)
    assert "not an auv-pathfollow bag" in line
    assert not (tmp_path / "out" / "metrics.json").exists()


def test_non_mcap_and_missing_files_are_refused_in_one_line(tmp_path):
    text = tmp_path / "notes.mcap"
    text.write_text("not a bag\n")
    assert "not an MCAP file" in one_line_error(run_report(str(text), "--out", str(tmp_path / "out")), text)
    missing = tmp_path / "missing.mcap"
    assert "cannot read" in one_line_error(run_report(str(missing), "--out", str(tmp_path / "out")), missing)


def test_publish_copies_the_report_and_refreshes_the_readme_block(bag, tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("# title\n\nbefore\n<!-- report:start -->\nold\n<!-- report:end -->\nafter\n")
    done = run_report(str(bag), "--out", str(tmp_path / "out"), "--publish", str(tmp_path / "docs" / "report"),
                      "--readme", str(readme))
    assert done.returncode == 0, done.stderr
    for name in ("report.md", "metrics.json", "fig3.png", "fig4.png", "fig5.png", "fig6.png"):
        assert (tmp_path / "docs" / "report" / name).stat().st_size > 0
    text = readme.read_text()
    assert text.startswith("# title\n\nbefore\n<!-- report:start -->") and text.endswith("<!-- report:end -->\nafter\n")
    assert "old" not in text and "#### The paper's claims" in text and "![fig5](docs/report/fig5.png)" in text
    plain = tmp_path / "plain.md"
    plain.write_text("no markers\n")
    done = run_report(str(bag), "--out", str(tmp_path / "out2"), "--publish", str(tmp_path / "p2"),
                      "--readme", str(plain))
    assert done.returncode == 2 and "no <!-- report:start -->" in done.stderr


def test_bags_cut_at_random_offsets_are_reported_from_what_is_readable_in_one_line_each(bag, tmp_path):
    data = bag.read_bytes()
    with open(bag, "rb") as stream:
        summary = make_reader(stream).get_summary()
    odometry = next(c.id for c in summary.channels.values() if c.topic == interface.ODOMETRY)
    # the first chunk that holds an odometry message: a cut before its end leaves nothing to report
    first = min(ci.chunk_start_offset + ci.chunk_length for ci in summary.chunk_indexes
                if odometry in ci.message_index_offsets)
    all_chunks = max(ci.chunk_start_offset + ci.chunk_length for ci in summary.chunk_indexes)
    # few enough bags for one auv-report run (the figures hold every mission): the cut just before and just
    # at that end, and seeded random cuts in the header, among the chunks and in the summary
    cuts = sorted(set(random_cuts(data, summary, seed=11, header=2, chunks=6, index=2)) | {first - 1, first})
    paths = {}
    for cut in cuts:
        paths[cut] = tmp_path / f"cut-{cut:07d}.mcap"
        paths[cut].write_bytes(data[:cut])
    readable = [cut for cut in cuts if cut >= first]
    unreadable = [cut for cut in cuts if cut < first]
    assert len(readable) >= 6 and len(unreadable) >= 3

    # one run for the bags with something in them: one line per bag, then the report of what was read
    out = tmp_path / "report"
    done = run_report(*(str(paths[cut]) for cut in readable), "--out", str(out))
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == len(readable), lines
    for cut, line in zip(readable, lines):
        assert str(paths[cut]) in line and "truncated" in line and "using what is readable" in line, line
    results = json.loads((out / "metrics.json").read_text())
    assert list(results) == [paths[cut].stem for cut in readable]
    times = [results[paths[cut].stem]["mission_time_s"] for cut in readable]
    assert all(results[name]["truncated"] is True for name in results)
    assert times == sorted(times) and times[0] < 80.0
    for cut in readable:
        if cut >= all_chunks:  # only indexes and summary lost: every message, the mission complete
            assert results[paths[cut].stem]["completed"] is True, cut
            assert_metrics(results[paths[cut].stem])

    # the bags cut before any odometry: one line each, exit 2, no report
    done = run_report(*(str(paths[cut]) for cut in unreadable), "--out", str(tmp_path / "none"))
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == len(unreadable), lines
    for cut, line in zip(unreadable, lines):
        assert str(paths[cut]) in line and "in what is readable" in line, line
    assert not (tmp_path / "none" / "metrics.json").exists()


def unknown_type_bag(path: Path, topic: str) -> None:
    """A ros2-profile MCAP whose one channel, ``topic``, is of a message type that is not installed."""
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema("foo_msgs/msg/Bar", "ros2msg", b"float64 x\n")
        channel = writer.register_channel(topic, "cdr", schema, {"offered_qos_profiles": qos_to_yaml(qos.LOCKSTEP)})
        for k in range(5):
            writer.add_message(channel, k * STEP_NS, b"\x00\x01\x00\x00" + bytes(8), k * STEP_NS)
        writer.finish()


@pytest.mark.parametrize("topic, expected", [("/bar", "no /auv/odom topic"),
                                             (interface.ODOMETRY, "/auv/odom is foo_msgs/msg/Bar")],
                         ids=["an unknown topic only", "odometry of an unknown type"])
def test_a_bag_of_unknown_message_types_is_refused_in_one_line(tmp_path, topic, expected):
    path = tmp_path / "unknown.mcap"
    unknown_type_bag(path, topic)
    line = one_line_error(run_report(str(path), "--out", str(tmp_path / "out")), path)
    assert "not an auv-pathfollow bag" in line and expected in line
    assert not (tmp_path / "out" / "metrics.json").exists()


@pytest.mark.parametrize("content", [b"", random.Random(2).randbytes(3000), b"\x89MCAP0\r\nXXXXXXXXXXXXXXXXXX"],
                         ids=["empty", "random bytes", "magic then garbage"])
def test_other_files_that_are_not_mcap_are_refused_in_one_line(tmp_path, content):
    path = tmp_path / "not-a-bag.mcap"
    path.write_bytes(content)
    assert "not an MCAP file" in one_line_error(run_report(str(path), "--out", str(tmp_path / "out")), path)


def test_non_finite_messages_in_a_bag_are_skipped_and_said_so_and_the_metrics_do_not_change(tmp_path, bag):
    corrupted = tmp_path / "synthetic-mpc_smc.mcap"
    write_synthetic_bag(corrupted, corrupted=True)
    clean, _ = load_mission(bag)
    data, notice = load_mission(corrupted)
    assert notice is not None and "skipped" in notice and f"{6 * (STEPS // 97 + 1)} message(s)" in notice
    expected, got = metrics(clean), metrics(data)
    assert got.keys() == expected.keys()
    for key, value in expected.items():
        if isinstance(value, float) and math.isnan(value):
            assert math.isnan(got[key]), key
        else:
            assert got[key] == value, key
