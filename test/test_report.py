"""auv-report (issue 7):
the metrics of docs/design.md §11 on a synthetic bag worked out by hand, the figures, the claims,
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
import yaml
from mcap.reader import make_reader
from mcap.writer import Writer
from rclpy.serialization import serialize_message
from visualization_msgs.msg import Marker

from auv_bringup.bag_qos import qos_to_yaml
from auv_bringup.bag_writer import BagWriter
from auv_bringup.report_claims import evaluate_claims, method_bags
from auv_bringup.report_data import MissionData, load_mission, missing_steps
from auv_bringup.report_markdown import figure_caption, figure_captions, report_markdown
from auv_bringup.report_metrics import FACTS, metrics, run_facts
from auv_bringup.report_settings import DEFAULT_RATE_BOUNDS
from auv_bringup.report_verdicts import SCENARIO_TOLERANCE, scenario_mismatch
from auv_bringup.report_windows import tracking_mask
from auv_bringup.scenario import load_scenario, load_yaml
from auv_common import interface, qos
from auv_common.messages import (
    avoidance_message,
    diagnostics_message,
    joint_state_message,
    obstacle_markers,
    odometry_message,
    path_error_message,
    path_message,
    setpoint_message,
    stamp_from_ns,
)
from auv_model.hull import HullSettings
from auv_model.world import ObstacleWorld, Sphere

from conftest import PAPER_SCENARIO, PARAMS_FILE, REPO
from test_bag import random_cuts

STEP_NS = 20_000_000           # 0.02 s
STEPS = 4000                   # 80 s
GUIDANCE_EVERY = 5             # T = 0.1 s
DIAGNOSTICS_EVERY = 50         # 1 s, the controller's and the simulator's diagnostics_period
FIN_LIMIT = math.radians(25.0)  # the default δ_max, the paper's
RATE_BOUNDS = (0.15, 0.2)      # the MPC's default bounds on q_d, r_d (rad/s)
HULL = HullSettings()          # the default hull capsule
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


def contact_marker(t: float, obstacle: int, position, penetration: float) -> Marker:
    """/auv/contact as the simulator publishes it (the contract of issue 12)."""
    marker = Marker(ns="contact", id=obstacle, type=Marker.SPHERE, action=Marker.ADD,
                    text=f"collision with obstacle {obstacle} at t = {t:.2f} s, penetration {penetration:.2f} m")
    marker.header.stamp = stamp_from_ns(round(t * 1e9))
    marker.header.frame_id = interface.WORLD_FRAME
    marker.pose.position.x, marker.pose.position.y, marker.pose.position.z = position
    return marker


_SYNTHETIC_BAGS: dict[str, bytes] = {}  # the bytes of each synthetic bag written, by its arguments


def write_synthetic_bag(path: Path, complete: bool = True, corrupted: bool = False, **options) -> None:
    """:func:`synthetic_bag` into ``path``: written once per set of arguments in this process (about 1.5 s
    each: 4000 steps of messages built and serialized), then copied."""
    key = repr((complete, corrupted, sorted(options.items())))
    if key not in _SYNTHETIC_BAGS:
        scratch = path.with_name(path.name + ".first")
        synthetic_bag(scratch, complete, corrupted, **options)
        _SYNTHETIC_BAGS[key] = scratch.read_bytes()
        scratch.unlink()
    path.write_bytes(_SYNTHETIC_BAGS[key])


def synthetic_bag(path: Path, complete: bool = True, corrupted: bool = False, *,
                        waypoints=WAYPOINTS, obstacles=(OBSTACLE, FAR_OBSTACLE), safe_distance: float | None = None,
                        contacts=None, contact_statuses=(), steps: int = STEPS, switch_time: float = 25.0,
                        drop_commands=(), fin_limit: float | None = FIN_LIMIT,
                        hull: HullSettings | None = HULL, rate_bounds: tuple | None = RATE_BOUNDS,
                        digests=("c0ffee", "c0ffee"), recording: dict | None = None) -> None:
    """``corrupted``: every 97th step also carries non-finite odometry, commands, setpoints, path errors and
    avoidance offsets with the same stamps, as a foreign publisher on the graph would leave them in a bag.

    ``safe_distance``: reported by the guidance on /diagnostics (None: not, as before issue 12);
    ``contacts``: None (no /auv/contact topic, as before issue 12) or the (t, obstacle, position, penetration)
    of each contact marker; ``contact_statuses``: the simulator's auv_sim/contact statuses, the same tuples;
    ``steps``, ``switch_time``: the mission's length (0.02 s steps) and when leg 2 begins (s);
    ``drop_commands``: steps whose commands the bag lacks (a recorder that fell behind);
    ``fin_limit``, ``hull``, ``rate_bounds``: what the controller, the simulator and the guidance report on
    /diagnostics (None: not reported, as by the nodes before they did; the applied angles are saturated at
    ``fin_limit`` or the default), with ``digests``, the controller's and the simulator's vehicle digest;
    ``recording``: the bag's own count of its steps (auv_bringup.bag_steps; None: none, as before issue 27)."""
    topics = {interface.ODOMETRY: qos.LOCKSTEP, interface.ACTUATORS: qos.LOCKSTEP,
              interface.ACTUATORS_COMMANDED: qos.LOCKSTEP, interface.PATH_ERROR: qos.LOCKSTEP,
              interface.AVOIDANCE: qos.LOCKSTEP, interface.SETPOINT: qos.LOCKSTEP, interface.PATH: qos.LATCHED,
              interface.OBSTACLES: qos.LATCHED, interface.DIAGNOSTICS: qos.DIAGNOSTICS}
    if contacts is not None:
        topics[interface.CONTACT] = qos.TOPIC_QOS[interface.CONTACT]
    with BagWriter(path) as bag:
        for topic, profile in topics.items():
            bag.add_topic(topic, interface.RECORDED_TOPICS[topic], profile)

        def put(topic: str, message, t_ns: int) -> None:
            bag.write(topic, serialize_message(message), t_ns)

        put(interface.PATH, path_message(waypoints, 0), 0)
        put(interface.OBSTACLES, obstacle_markers(ObstacleWorld(tuple(obstacles))), 0)
        events = sorted([(round(c[0] * 1e9), "marker", c) for c in contacts or ()]
                        + [(round(c[0] * 1e9), "status", c) for c in contact_statuses])
        limit = FIN_LIMIT if fin_limit is None else fin_limit
        for k in range(steps):
            t_ns, t = k * STEP_NS, k * 0.02
            if k % DIAGNOSTICS_EVERY == 0 and fin_limit is not None:  # before the odometry: in any readable cut
                put(interface.DIAGNOSTICS, diagnostics_message(t_ns, interface.CONTROLLER_STATUS, "controlling", [
                    ("fin_limit", fin_limit), ("max_propeller_speed", 157.08), ("vehicle_digest", digests[0])]), t_ns)
            if k % DIAGNOSTICS_EVERY == 0 and hull is not None:
                put(interface.DIAGNOSTICS, diagnostics_message(t_ns, interface.SIMULATOR_STATUS, "running", [
                    ("fin_limit", limit), ("vehicle_digest", digests[1]), ("hull_length", hull.length),
                    ("hull_diameter", hull.diameter), ("hull_nose_ahead_of_origin", hull.nose_ahead_of_origin)]),
                    t_ns)
            put(interface.ODOMETRY, odometry_message([t - 40.0, 0.0, 5.0, 0.0, 0.0, 1.0, 0, 0, 0, 0], t_ns), t_ns)
            while events and events[0][0] <= t_ns:
                _, kind, (when, obstacle, position, penetration) = events.pop(0)
                if kind == "marker":
                    put(interface.CONTACT, contact_marker(when, obstacle, position, penetration), t_ns)
                else:
                    put(interface.DIAGNOSTICS, diagnostics_message(t_ns, "auv_sim/contact", "contact", [
                        ("contacts", 1), ("obstacle", obstacle), ("time", when), ("penetration", penetration)]),
                        t_ns)
            if k % GUIDANCE_EVERY == 0:
                leg = 1 if t < switch_time else 2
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
                    ("stability_capped_steps", 3), ("stability_constraint_max", 0.25), ("qp_failures", 0)]
                    + ([("safe_distance", safe_distance)] if safe_distance is not None else [])
                    + ([("max_pitch_rate", rate_bounds[0]), ("max_yaw_rate", rate_bounds[1])] if rate_bounds else [])),
                    t_ns)
            # 30° commanded for the first 10 % of the steps (saturated to 25°), 10° after; stern plane −20°
            rudder = math.radians(30.0 if k < STEPS // 10 else 10.0)
            stern = math.radians(-20.0)
            if k not in drop_commands:
                put(interface.ACTUATORS_COMMANDED, joint_state_message(1000.0, stern, rudder, t_ns), t_ns)
                put(interface.ACTUATORS, joint_state_message(150.0, max(stern, -limit), min(rudder, limit), t_ns), t_ns)
            if corrupted and k % 97 == 0:
                nan = math.nan
                put(interface.ODOMETRY, odometry_message([nan, 0.0, 5.0, 0.0, 0.0, 1.0, 0, 0, 0, 0], t_ns), t_ns)
                put(interface.ACTUATORS, joint_state_message(math.inf, stern, rudder, t_ns), t_ns)
                put(interface.ACTUATORS_COMMANDED, joint_state_message(1000.0, nan, rudder, t_ns), t_ns)
                put(interface.SETPOINT, setpoint_message(nan, 0.0, 0.0, 0.0, 0.0, t_ns), t_ns)
                put(interface.PATH_ERROR, path_error_message(0.0, nan, 0.0, 0.0, 0.0, t_ns, "leg_1"), t_ns)
                put(interface.AVOIDANCE, avoidance_message(-math.inf, 0.0, t_ns, "leg_1"), t_ns)
        if recording is not None:
            bag.add_metadata("auv_pathfollow.recording", recording)
        if complete:
            end_ns = steps * STEP_NS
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
    """auv-report's ``main(argv)`` from the repository's root, as `make run` runs it (its default
    --paper-scenario is there), in this process: its exit code, stdout and stderr. The command's own process
    (its imports, the Agg backend chosen before pyplot) is test_the_report_imports_neither_…'s; here the
    interpreter and matplotlib start once for the file instead of once per report (about 2 s each)."""
    import contextlib
    import io

    from auv_bringup.report import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.chdir(REPO), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as exc:  # argparse's own refusals
            code = exc.code
    return subprocess.CompletedProcess(["auv-report", *args], code, out.getvalue(), err.getvalue())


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
    # the first five; the further six (test_report_fidelity) have no metrics here
    assert [c.verdict for c in claims] == ["reproduced"] * 5 + ["not evaluated"] * 6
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
    # not the paper's scenario: no claim of the paper is judged on them, the general verdicts instead
    assert "## The paper's claims" not in report and "## General verdicts" in report
    assert all(r["scenario"] == "other" and "3 waypoints, the paper's 10" in r["scenario_note"]
               for r in results.values())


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
    assert "old" not in text and "#### General verdicts" in text and "![fig5](docs/report/fig5.png)" in text
    assert text.index("#### General verdicts") < text.index("#### Metrics (docs/design.md §11)") < text.index("![fig3]")
    plain = tmp_path / "plain.md"
    plain.write_text("no markers\n")
    for readme_args in (["--publish", str(tmp_path / "p2"), "--readme", str(plain)],   # refused before any work
                        ["--publish", str(tmp_path / "p2"), "--readme", str(tmp_path / "missing.md")],
                        ["--readme", str(readme)]):                                    # and not ignored
        done = run_report(str(bag), "--out", str(tmp_path / "out2"), *readme_args)
        assert done.returncode == 2 and len(done.stderr.splitlines()) == 1, done.stderr
        assert not (tmp_path / "out2").exists() and not (tmp_path / "p2").exists()
    assert "no <!-- report:start -->" in run_report(str(bag), "--out", str(tmp_path / "out2"), "--publish",
                                                    str(tmp_path / "p2"), "--readme", str(plain)).stderr
    done = run_report(str(bag), "--out", str(tmp_path / "out3"), "--publish", str(tmp_path / "p3"), "--no-figures")
    assert done.returncode == 2 and done.stderr == "auv-report: --publish needs the figures: leave out --no-figures\n"
    assert not (tmp_path / "out3").exists()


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
    done = run_report(*(str(paths[cut]) for cut in readable), "--out", str(out), "--no-figures")
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == len(readable), lines
    for cut, line in zip(readable, lines, strict=True):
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
    for cut, line in zip(unreadable, lines, strict=True):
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


# --------------------------------------------------------------------------------------------------------------
# the report judges the run it has (issue 12): the paper's claims on the paper's scenario only, general verdicts,
# collisions, every obstacle close up, a run without a tracking window

PAPER = load_scenario(PAPER_SCENARIO)
PAPER_OBSTACLES = tuple(Sphere(o.center, o.radius) for o in PAPER.obstacles)
ON_TRACK = Sphere((0.0, 0.5, 5.0), 2.0)   # the vehicle's centre passes 0.5 m from its centre at t = 40 s
GRAZE = Sphere((0.0, 2.05, 5.0), 2.0)     # … and 2.05 m from this one's: 0.05 m outside, the hull inside
THIRD_OBSTACLE = Sphere((20.0, -8.0, 5.0), 1.5)


def write_paper_bag(path: Path, **overrides) -> None:
    """The synthetic mission on the paper's scenario: its waypoints, obstacles and safe distance (the vehicle's
    track is the synthetic one; recognising the scenario does not look at it)."""
    write_synthetic_bag(path, **{"waypoints": PAPER.waypoints, "obstacles": PAPER_OBSTACLES,
                                 "safe_distance": PAPER.safe_distance, "contacts": [], **overrides})


def recorded(obstacles) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Spheres as the report reads them from /auv/obstacles: (shape, centre, size), size = the diameter."""
    return [("sphere", np.array(o.center, dtype=float), np.full(3, 2 * o.radius)) for o in obstacles]


def results_of(*missions: MissionData) -> dict[str, dict]:
    return {m.name: {**metrics(m, FIN_LIMIT), **run_facts(m, PAPER)} for m in missions}


def test_the_paper_scenario_is_recognised_by_its_waypoints_obstacles_and_safe_distance():
    waypoints = np.array(PAPER.waypoints, dtype=float)
    obstacles = recorded(PAPER_OBSTACLES)
    assert scenario_mismatch(waypoints, obstacles, 2.0, PAPER) is None
    assert scenario_mismatch(waypoints + 0.5 * SCENARIO_TOLERANCE, obstacles, 2.0, PAPER) is None
    moved = waypoints.copy()
    moved[2, 1] += 0.5
    assert "waypoint 3 is 0.5 m from the paper's" in scenario_mismatch(moved, obstacles, 2.0, PAPER)
    assert "9 waypoints, the paper's 10" in scenario_mismatch(waypoints[:-1], obstacles, 2.0, PAPER)
    wider = recorded((PAPER_OBSTACLES[0], Sphere(PAPER_OBSTACLES[1].center, 5.5)))
    assert "obstacle 2 is not the paper's" in scenario_mismatch(waypoints, wider, 2.0, PAPER)
    shifted = recorded((Sphere((72.0, 0.01, 28.0), 5.0), PAPER_OBSTACLES[1]))
    assert "obstacle 1 is not the paper's" in scenario_mismatch(waypoints, shifted, 2.0, PAPER)
    cylinder = [("cylinder", obstacles[0][1], obstacles[0][2]), obstacles[1]]
    assert "obstacle 1 is not the paper's" in scenario_mismatch(waypoints, cylinder, 2.0, PAPER)
    more = obstacles + recorded((THIRD_OBSTACLE,))
    assert "3 obstacles, the paper's 2" in scenario_mismatch(waypoints, more, 2.0, PAPER)
    assert "safe distance 3.0 m, the paper's 2.0 m" in scenario_mismatch(waypoints, obstacles, 3.0, PAPER)
    assert "not recorded" in scenario_mismatch(waypoints, obstacles, None, PAPER)


def test_a_bag_of_another_scenario_gets_general_verdicts_and_is_not_judged_by_the_papers_claims(tmp_path):
    paper, other = tmp_path / "paper-mpc_smc.mcap", tmp_path / "other-los_pid.mcap"
    write_paper_bag(paper)
    write_synthetic_bag(other, safe_distance=3.0, contacts=[])
    out = tmp_path / "report"
    done = run_report(str(paper), str(other), "--out", str(out), "--no-figures")
    assert done.returncode == 0, done.stderr
    results = json.loads((out / "metrics.json").read_text())
    assert results["paper-mpc_smc"]["scenario"] == "paper" and results["paper-mpc_smc"]["scenario_note"] is None
    assert results["other-los_pid"]["scenario"] == "other"
    assert "3 waypoints, the paper's 10" in results["other-los_pid"]["scenario_note"]
    report = (out / "report.md").read_text()
    claims = report[report.index("## The paper's claims"):report.index("## General verdicts")]
    # the LOS+PID bag is of another scenario: the rudder claim lacks both LOS bags, not only LOS+SMC
    assert "no los_pid / los_smc bag" in claims and "other-los_pid" not in claims.split("Judged on")[0]
    assert "Judged on `paper-mpc_smc` only" in claims
    verdicts = report[report.index("## General verdicts"):].split("\n## ")[0]
    assert "`other-los_pid`: 3 waypoints, the paper's 10" in verdicts and "paper-mpc_smc" not in verdicts
    # every run's legs follow, the other scenario's with the paper's
    legs = report[report.index("## Steady state per leg"):].split("\n## ")[0]
    assert "| other-los_pid |" in legs and "| paper-mpc_smc |" in legs
    row = next(line for line in verdicts.splitlines() if line.startswith("| `other-los_pid` |"))
    cells = [cell.strip() for cell in row.strip("|").split(" | ")]
    assert cells[1:] == ["the paper's Steps 3–5", "**yes**, at t = 80.0 s", "no collision (no contact recorded)",
                         "clearance 4.0 m ≥ safe distance 3.0 m", "**saturates**: 10 % of the steps"]
    # the paper run gets its collision and clearance line instead
    safety = report[report.index("## Collision and clearance"):report.index("## Metrics")]
    assert "- `paper-mpc_smc`: no collision (no contact recorded); clearance" in safety
    assert "other-los_pid" not in safety


def test_a_clearance_below_the_safe_distance_is_a_verdict(tmp_path):
    path = tmp_path / "close-mpc_smc.mcap"
    write_synthetic_bag(path, safe_distance=5.0, contacts=[])
    results = results_of(load_mission(path)[0])
    r = results["close-mpc_smc"]
    assert r["clearance_below_safe_distance"] is True and r["collision"] is False
    assert (r["min_clearance_time_s"], r["min_clearance_obstacle"]) == (pytest.approx(40.0), 1)
    row = next(line for line in report_markdown(results, [], []).splitlines() if line.startswith("| `close-mpc_smc`"))
    assert "**clearance 4.0 m < safe distance 5.0 m**" in row and "**yes**" in row


def test_the_clearance_verdict_says_when_the_hull_went_inside_though_the_centre_stayed_out():
    """A new user's obstacle just after a turn (2026-12-22): the hull touched, but the centre of buoyancy's clearance,
    0.483 m, read as if the vehicle had passed beside it."""
    from auv_bringup.report_verdicts import clearance_verdict

    touched = {"min_obstacle_clearance_m": 0.4833, "safe_distance_m": 2.0, "min_hull_clearance_m": -0.01558}
    assert clearance_verdict(touched) == ("**clearance 0.483 m < safe distance 2.0 m** (of the centre of buoyancy: "
                                          "the hull went 0.0156 m inside)")
    passed = dict(touched, min_hull_clearance_m=0.388)
    assert clearance_verdict(passed) == "**clearance 0.483 m < safe distance 2.0 m**"
    assert clearance_verdict(dict(touched, safe_distance_m=None)).endswith("the hull went 0.0156 m inside)")


@pytest.mark.parametrize("recording", ["marker", "status only"])
def test_a_contact_is_a_collision_verdict_at_the_top_of_the_report_and_in_metrics_json(tmp_path, recording):
    contact = (40.0, 2, (0.0, 0.1, 5.0), 0.02)
    path = tmp_path / "paper-mpc_smc.mcap"
    if recording == "marker":  # and the simulator's status, whose penetration is not rounded to cm
        write_paper_bag(path, contacts=[contact], contact_statuses=[contact[:3] + (0.0213,)])
    else:  # the /auv/contact topic not recorded: the simulator's auv_sim/contact status tells all the same
        write_paper_bag(path, contacts=None, contact_statuses=[contact])
    out, readme = tmp_path / "report", tmp_path / "README.md"
    readme.write_text("<!-- report:start -->\n<!-- report:end -->\n")
    done = run_report(str(path), "--out", str(out), "--publish", str(tmp_path / "docs"), "--readme", str(readme))
    assert done.returncode == 0, done.stderr  # the report is written: a collided run is reported, not refused
    assert "COLLISION in paper-mpc_smc" in done.stderr
    r = json.loads((out / "metrics.json").read_text())["paper-mpc_smc"]
    assert r["collision"] is True and r["contacts"] == 1
    assert (r["first_contact_obstacle"], r["first_contact_time_s"]) == (2, pytest.approx(40.0))
    assert r["first_contact_penetration_m"] == pytest.approx(0.0213 if recording == "marker" else 0.02)
    assert r["min_obstacle_clearance_m"] > 0.0  # the centre of buoyancy stayed outside: the contact alone tells
    lines = (out / "report.md").read_text().splitlines()
    assert lines[0] == "# auv-pathfollow report" and lines[1] == ""
    assert lines[2].startswith("> **COLLISION** in `paper-mpc_smc`: 1 contact, the first with obstacle 2 at "
                               "t = 40.00 s, penetration 0.02")
    assert any(line.startswith("- `paper-mpc_smc`: **collision**: 1 contact") for line in lines)
    block = readme.read_text()
    assert block.index("> **COLLISION** in `paper-mpc_smc`") < block.index("#### Collision and clearance") \
        < block.index("#### The paper's claims")


def test_a_centre_of_buoyancy_inside_an_obstacle_is_a_collision_without_any_contact_message(tmp_path):
    path = tmp_path / "through-mpc_smc.mcap"
    write_synthetic_bag(path, obstacles=(ON_TRACK,), safe_distance=2.0, contacts=[])
    mission, _ = load_mission(path)
    assert mission.contacts == []  # the topic is recorded, and holds nothing
    results = results_of(mission)
    r = results["through-mpc_smc"]
    assert r["min_obstacle_clearance_m"] == pytest.approx(-1.5)
    assert r["collision"] is True and r["contacts"] == 0 and r["first_contact_obstacle"] is None
    lines = report_markdown(results, [], []).splitlines()
    assert lines[2] == ("> **COLLISION** in `through-mpc_smc`: the centre of buoyancy 1.5 m inside obstacle 1 at "
                        "t = 40.00 s; no contact recorded.")
    assert set(FACTS) <= set(r) and not any(f"`{key}`" in "\n".join(lines) for key in FACTS)


def test_every_obstacle_gets_a_close_up_with_the_path_every_track_and_the_safe_distance(tmp_path):
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    from auv_bringup.report_figures import path_figure

    obstacles = (OBSTACLE, FAR_OBSTACLE, THIRD_OBSTACLE)
    missions = []
    for name in ("three-los_pid", "three-mpc_smc"):
        write_synthetic_bag(tmp_path / f"{name}.mcap", obstacles=obstacles, safe_distance=2.0, contacts=[])
        missions.append(load_mission(tmp_path / f"{name}.mcap")[0])
    fig = path_figure(missions)
    try:
        closeups = [ax for ax in fig.axes if ax.get_title().startswith("obstacle")]
        assert [ax.get_title() for ax in closeups] == ["obstacle 1", "obstacle 2", "obstacle 3"]
        for ax, obstacle in zip(closeups, obstacles, strict=True):
            north, east, _ = obstacle.center
            assert np.mean(ax.get_xlim()) == pytest.approx(east) and np.mean(ax.get_ylim()) == pytest.approx(north)
            labels = [line.get_label() for line in ax.get_lines()]
            assert {"three-los_pid", "three-mpc_smc", "waypoints"} <= set(labels)
            rings = [p for p in ax.patches if isinstance(p, Circle) and p.get_linestyle() == "--"]
            assert [(p.center, p.radius) for p in rings] == [((east, north), pytest.approx(obstacle.radius + 2.0))]
    finally:
        plt.close(fig)
    assert "all 3 obstacles close up" in figure_caption("fig3", 3)
    assert figure_caption("fig3", 2) == ("Fig. 3: the path in 3-D, its horizontal projection, both obstacles close "
                                         "up, its vertical projection")


def test_a_run_entirely_inside_the_exclusion_windows_says_so_instead_of_a_dash(tmp_path, mission):
    path = tmp_path / "short-mpc_smc.mcap"  # 30 s, leg 2 from 15 s: every sample within 20 s of the start or it
    write_synthetic_bag(path, steps=1500, switch_time=15.0, safe_distance=2.0, contacts=[])
    short, _ = load_mission(path)
    results = results_of(short, mission)
    assert results["short-mpc_smc"]["tracked_fraction"] == 0.0 and results["short-mpc_smc"]["no_tracking_window"]
    assert results["synthetic-mpc_smc"]["no_tracking_window"] is False
    rows = {line.split(" | ")[0][3:-1]: line for line in report_markdown(results, [], []).splitlines()
            if line.startswith("| `")}
    for key in ("cross_track_rms_m", "vertical_rms_m", "max_cross_track_m", "max_vertical_m"):
        assert rows[key].startswith(f"| `{key}` | no tracking window | ") and "—" not in rows[key], rows[key]
    assert rows["tracked_fraction"] == ("| `tracked_fraction` | 0: no tracking window (every sample within 20 s of the "
                                        "start, a leg switch or a release, or avoiding) | 0.225 |")


def test_the_safe_distance_is_read_from_the_bag_else_from_the_launchers_params_file(tmp_path):
    from auv_bringup.launch_config import node_parameters

    old, new = tmp_path / "old-mpc_smc.mcap", tmp_path / "new-mpc_smc.mcap"
    write_synthetic_bag(old)
    write_synthetic_bag(new, safe_distance=2.0)
    assert load_mission(old)[0].safe_distance is None and load_mission(new)[0].safe_distance == 2.0
    # the guidance's params file as auv-launch writes it beside the bag, with another safe distance
    scenario = load_scenario(PAPER_SCENARIO)
    params = node_parameters(scenario, load_yaml(PARAMS_FILE.read_text()), {}, "mpc_smc", old, 0.0, 600.0,
                             [("guidance", "avoidance.safe_distance", 3.5)])
    for bag in (old, new):
        bag.with_suffix(".d").mkdir()
        (bag.with_suffix(".d") / "guidance.yaml").write_text(
            yaml.safe_dump({"guidance": {"ros__parameters": params["guidance"]}}, sort_keys=False))
    assert load_mission(old)[0].safe_distance == 3.5
    assert load_mission(new)[0].safe_distance == 2.0  # what the bag says comes first


def test_the_published_paper_report_is_what_the_report_makes_of_its_metrics():
    """docs/report/report.md renders from docs/report/metrics.json: on the paper's scenario the report is the
    paper's comparison, whatever lines of collision and clearance it has gained."""
    results = json.loads((REPO / "docs" / "report" / "metrics.json").read_text())
    for r in results.values():  # a report published before the facts were in metrics.json: the paper's, no contact
        for key in FACTS:
            r.setdefault(key, {"scenario": "paper", "safe_distance_m": PAPER.safe_distance, "collision": False,
                               "contacts": 0}.get(key))
    published = (REPO / "docs" / "report" / "report.md").read_text()
    # the paper's runs: its two obstacles, the default fin limit
    names = ("fig3", "fig4", "fig5", "fig6")
    captions = {name: figure_caption(name, len(PAPER.obstacles), [FIN_LIMIT]) for name in names}
    made = report_markdown(results, evaluate_claims(results), captions) + "\n"

    def without_safety(text: str) -> str:
        if "## Collision and clearance" not in text:
            return text
        return text[:text.index("## Collision and clearance")] + text[text.index("## Metrics"):]

    assert without_safety(made) == without_safety(published)
    safety = made[made.index("## Collision and clearance"):made.index("## Metrics")]
    assert [line.split("`")[1] for line in safety.splitlines() if line.startswith("- ")] == list(results)


def test_the_hull_inside_an_obstacle_is_a_collision_while_the_centre_of_buoyancy_is_still_outside(tmp_path):
    # the track passes 0.05 m from the obstacle's surface: outside for the centre, inside for the hull
    # (the capsule's radius is 0.0955 m); a bag without contact detection must not pass as safe
    path = tmp_path / "graze-mpc_smc.mcap"
    write_synthetic_bag(path, obstacles=(GRAZE,), safe_distance=2.0, contacts=[])
    mission, _ = load_mission(path)
    r = results_of(mission)["graze-mpc_smc"]
    # by hand: at t = 40 s (step 2000, x = 0 exactly) the centre is 2.05 − 2 = 0.05 m from the surface, the
    # hull's side 0.05 − 0.0955 m; the hull's axis is sampled every AXIS_SAMPLE_SPACING, so a sample lies
    # within 0.01 m of abeam: sqrt(2.05² + 0.01²) − 2.05 < 3e-5 m of under-estimated penetration
    assert r["min_obstacle_clearance_m"] == pytest.approx(0.05, abs=1e-9)
    assert r["min_hull_clearance_m"] == pytest.approx(0.05 - 0.0955, abs=1e-4)
    assert r["collision"] is True and r["min_hull_clearance_obstacle"] == 1
    banner = report_markdown(results_of(mission), [], []).splitlines()[2]
    assert "the hull" in banner and "inside obstacle 1" in banner


def test_steps_missing_from_a_bag_are_counted_never_silently_averaged_over():
    step = 20_000_000
    full = [k * step for k in range(100)]
    assert missing_steps(full) == 0
    assert missing_steps(full[:40] + full[43:70] + full[71:]) == 4
    assert missing_steps(full[:2]) == 0


def test_a_bag_with_holes_in_its_command_stream_gets_a_notice(tmp_path):
    path = tmp_path / "holes-mpc_smc.mcap"
    write_synthetic_bag(path, safe_distance=2.0, drop_commands=range(500, 510))
    _, notice = load_mission(path)
    assert notice is not None and "10 controller step(s) missing" in notice


def test_the_recorders_own_count_of_missing_steps_is_in_the_reports_notice(tmp_path):
    """A bag says itself what it lacks (its metadata, written by the recorder): the report repeats it; a bag whose
    count is whole adds nothing to the notice."""
    counted = {"step_ns": "20000000", "first_ns": "0", "last_ns": "59980000000", "steps": "3000",
               "missing_clock": "3", "missing_odometry": "2", "missing_steps": "4"}
    for missing, expected in ((counted, "the recorder counts 3000 steps, 4 missing (no /clock: 3, no odometry: 2)"),
                              ({**counted, "missing_clock": "0", "missing_odometry": "0", "missing_steps": "0"},
                               None)):
        path = tmp_path / f"counted-{missing['missing_steps']}.mcap"
        write_synthetic_bag(path, safe_distance=2.0, recording=missing)
        _, notice = load_mission(path)
        assert (notice is None) if expected is None else (expected in notice), notice


# --------------------------------------------------------------------------------------------------------------
# the report judges a run by the settings it used: its fin limit, its hull, its MPC bounds (from the nodes'
# /diagnostics, else the launcher's params files beside the bag, else the default and one warning line); the
# controller's vehicle against the simulator's

NARROW_LIMIT = math.radians(15.0)  # the stern plane's −20° is beyond it on every step, the rudder's 30° too
THIN_HULL = HullSettings(diameter=0.05)  # GRAZE's 0.05 m leaves it 0.025 m of clearance, the default's -0.0455 m


def write_params(bag: Path, node: str, parameters: dict) -> None:
    """``<bag>.d/<node>.yaml`` as auv-launch writes it (only ``parameters`` in it)."""
    bag.with_suffix(".d").mkdir(exist_ok=True)
    (bag.with_suffix(".d") / f"{node}.yaml").write_text(yaml.safe_dump({node: {"ros__parameters": parameters}}))


def limit_lines(ax) -> list[float]:
    """The y of the black horizontal lines (the limits) of a figure's axes, sorted."""
    return sorted(line.get_ydata()[0] for line in ax.get_lines() if line.get_color() == "k")


def test_saturation_and_fig5_take_the_fin_limit_the_run_recorded(tmp_path):
    recorded, beside = tmp_path / "recorded-mpc_smc.mcap", tmp_path / "beside-los_pid.mcap"
    write_synthetic_bag(recorded, fin_limit=NARROW_LIMIT)  # in the controller's /diagnostics
    write_synthetic_bag(beside, fin_limit=None)            # not: in the controller's params file beside the bag
    write_params(beside, "controller", {"vehicle": {"fin_limit": NARROW_LIMIT}})
    out = tmp_path / "report"
    done = run_report(str(recorded), str(beside), "--out", str(out))
    assert done.returncode == 0 and done.stderr == "", done.stderr
    results = json.loads((out / "metrics.json").read_text())
    for r in results.values():  # against 25°: 0.1 and 0.0
        assert r["rudder_saturation_rate"] == pytest.approx(0.1) and r["sternplane_saturation_rate"] == 1.0
    assert "### Fig. 5: propeller speed, stern-plane and rudder angles (±15° limits dashed)" in \
        (out / "report.md").read_text()


def test_fig5_draws_the_limit_of_each_run_and_its_caption_names_them():
    import matplotlib.pyplot as plt

    from auv_bringup.report_figures import actuator_figure

    t = np.arange(3) * 0.02
    runs = [MissionData(f"run-{k}", t, np.zeros((3, 3)), np.zeros((3, 2)), np.zeros((3, 5)), np.zeros((3, 3)),
                        np.zeros((3, 3)), np.zeros((3, 5)), np.zeros(3), np.zeros((3, 3)), np.ones(3, dtype=int),
                        fin_limit=limit) for k, limit in enumerate((NARROW_LIMIT, math.radians(13.6), NARROW_LIMIT))]
    fig = actuator_figure(runs)
    try:
        assert limit_lines(fig.axes[1]) == limit_lines(fig.axes[2]) == pytest.approx([-15.0, -13.6, 13.6, 15.0])
        assert {"±15° limit", "±13.6° limit"} <= set(fig.axes[2].get_legend_handles_labels()[1])
    finally:
        plt.close(fig)
    assert "(±15°, ±13.6° limits dashed)" in figure_captions(runs)["fig5"]


@pytest.mark.parametrize("source", ["diagnostics", "params file"])
def test_the_hull_clearance_is_that_of_the_hull_the_run_recorded(tmp_path, source):
    path = tmp_path / "thin-mpc_smc.mcap"
    write_synthetic_bag(path, obstacles=(GRAZE,), safe_distance=2.0, contacts=[],
                        hull=THIN_HULL if source == "diagnostics" else None)
    if source == "params file":
        write_params(path, "simulator", {"hull": {"length": 1.33, "diameter": 0.05, "nose_ahead_of_origin": 0.611}})
    mission, _ = load_mission(path)
    assert mission.hull == THIN_HULL and mission.warnings == ()
    r = results_of(mission)["thin-mpc_smc"]
    assert r["min_hull_clearance_m"] == pytest.approx(0.05 - 0.025, abs=1e-4) and r["collision"] is False


@pytest.mark.parametrize("source, expected", [("diagnostics", (0.3, 0.4)), ("params file", (0.3, 0.4)),
                                              ("the LOS law's zeros", None), ("a LOS params file", None)])
def test_fig6_draws_the_mpc_bounds_the_run_recorded(tmp_path, source, expected):
    import matplotlib.pyplot as plt

    from auv_bringup.report_figures import velocity_figure

    path = tmp_path / "bounds-mpc_smc.mcap"
    write_synthetic_bag(path, rate_bounds={"diagnostics": (0.3, 0.4), "the LOS law's zeros": (0.0, 0.0)}.get(source))
    if source == "params file":
        write_params(path, "guidance", {"method": "mpc", "mpc": {"max_pitch_rate": 0.3, "max_yaw_rate": 0.4}})
    if source == "a LOS params file":  # the MPC's section is there, unused
        write_params(path, "guidance", {"method": "los", "mpc": {"max_pitch_rate": 0.3, "max_yaw_rate": 0.4}})
    mission, _ = load_mission(path)
    assert mission.rate_bounds == expected and mission.warnings == ()
    fig = velocity_figure([mission])
    try:
        q, r = (next(ax for ax in fig.axes if ax.get_ylabel() == label) for label in ("q (rad/s)", "r (rad/s)"))
        assert limit_lines(q) == ([-0.3, 0.3] if expected else [])
        assert limit_lines(r) == ([-0.4, 0.4] if expected else [])
    finally:
        plt.close(fig)


def test_a_run_that_records_none_of_them_gets_the_defaults_and_says_so_in_one_line(tmp_path):
    path = tmp_path / "old-mpc_smc.mcap"
    write_synthetic_bag(path, fin_limit=None, hull=None, rate_bounds=None)
    mission, _ = load_mission(path)
    assert (mission.fin_limit, mission.hull, mission.rate_bounds) == (FIN_LIMIT, HULL, DEFAULT_RATE_BOUNDS)
    out = tmp_path / "report"
    done = run_report(str(path), "--out", str(out), "--no-figures")
    assert done.returncode == 0, done.stderr
    # --no-figures: the metrics and the report, no figure and no figure section
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "report.md"]
    assert "## Figures" not in (out / "report.md").read_text() and "fig3" not in done.stdout
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"auv-report: warning: {path}: records no fin limit, hull or "
                                                   "MPC rate bounds"), lines
    assert "default fin limit ±25°, hull 1.33 m × 0.191 m" in lines[0] and "±0.15 rad/s on q_d" in lines[0]
    assert_metrics(json.loads((out / "metrics.json").read_text())["old-mpc_smc"])
    assert lines[0].removeprefix("auv-report: ") in (out / "report.md").read_text()


def test_a_controller_vehicle_other_than_the_simulators_is_one_warning_line(tmp_path):
    path, same = tmp_path / "other-mpc_smc.mcap", tmp_path / "same-mpc_smc.mcap"
    write_synthetic_bag(path, digests=("0123456789ab", "ba9876543210"))
    write_synthetic_bag(same)
    assert load_mission(same)[0].vehicle_digests == {"controller": "c0ffee", "simulator": "c0ffee"}
    out = tmp_path / "report"
    done = run_report(str(path), str(same), "--out", str(out), "--no-figures")
    assert done.returncode == 0, done.stderr  # a warning: a nominal model other than the plant may be deliberate
    lines = done.stderr.strip().splitlines()
    assert lines == [f"auv-report: warning: {path}: the controller's vehicle (digest 0123456789ab) is not the "
                     "simulator's (ba9876543210): the controllers' nominal model was not the plant"]
    assert lines[0].removeprefix("auv-report: ") in (out / "report.md").read_text()


def test_the_reports_default_mpc_bounds_are_the_mpcs():
    from auv_guidance.mpc import MpcSettings

    assert DEFAULT_RATE_BOUNDS == (MpcSettings().max_pitch_rate, MpcSettings().max_yaw_rate)


def test_the_report_imports_neither_the_simulator_nor_the_guidance_nor_numba_and_only_its_figures_plot(bag,
                                                                                                      tmp_path):
    """In a fresh interpreter: the report's modules import no matplotlib (the figures' pyplot only when they
    plot), and a whole report, figures included, loads neither auv_sim, auv_guidance nor numba."""
    script = f"""
import importlib, sys
for name in ("report", "report_data", "report_settings", "report_metrics", "report_verdicts", "report_claims",
             "report_markdown"):
    importlib.import_module("auv_bringup." + name)
assert "matplotlib" not in sys.modules, "matplotlib imported"
importlib.import_module("auv_bringup.report_figures")
assert "matplotlib.pyplot" not in sys.modules, "pyplot imported by report_figures"
from auv_bringup.report import main
assert main([{str(bag)!r}, "--out", {str(tmp_path / "out")!r}]) == 0
loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("auv_sim", "auv_guidance", "numba"))
assert not loaded, loaded
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=REPO)
    assert done.returncode == 0, done.stderr[-3000:]


def test_fig3_draws_each_obstacle_in_its_own_shape_in_both_projections():
    """A new user's zigzag (issue 28) showed a 3 × 3 m box drawn as a 1.5 m circle inside its rounded safe-distance
    outline, and a cylinder from 5 to 40 m deep as a circle at 22.5 m in the vertical projection."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    from auv_bringup.report_figures import _draw_obstacles

    obstacles = [("sphere", np.array([10.0, 0.0, 20.0]), np.array([4.0, 4.0, 4.0])),
                 ("cylinder", np.array([30.0, 5.0, 22.5]), np.array([4.0, 4.0, 35.0])),
                 ("cube", np.array([50.0, -5.0, 20.0]), np.array([3.0, 6.0, 8.0]))]
    figure, (above, side) = plt.subplots(1, 2)
    _draw_obstacles(above, obstacles, horizontal=True)
    _draw_obstacles(side, obstacles, horizontal=False)
    assert [type(p) for p in above.patches] == [Circle, Circle, Rectangle]
    assert [type(p) for p in side.patches] == [Circle, Rectangle, Rectangle]
    box = above.patches[2]   # η across (6 m wide, from −8), ξ up (3 m, from 48.5)
    assert (box.get_x(), box.get_y(), box.get_width(), box.get_height()) == (-8.0, 48.5, 6.0, 3.0)
    cylinder = side.patches[1]  # ξ across, ζ up: from 5 m to 40 m deep
    assert (cylinder.get_y(), cylinder.get_height()) == (5.0, 35.0)
    plt.close(figure)
