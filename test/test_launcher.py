"""auv-launch as a new user meets it (issue 12): every documented switch starts and does what it says, a
node of one's own joins the lockstep (--external), the README's commands run without AMENT_PREFIX_PATH and
without the venv activated, and what goes wrong before the start is one line.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import yaml

from auv_bringup.bag_reader import BagReader
from auv_common import interface

from conftest import (
    PAPER_SCENARIO,
    PARAMS_FILE,
    REPO,
    launch_in_process,
    launch_with_external,
    next_domain_id,
    node_executable,
)
from test_graph import assert_bag_spans_its_mission

# An obstacle dead ahead of the start, 22 m off: the first scan (t = 0) latches the avoidance, so that
# y_ed says within a few simulated seconds whether the sonar is used and with which margin.
AHEAD = {
    "name": "ahead", "surge_speed": 1.0, "acceptance_radius": 5.0, "safe_distance": 2.0, "max_time": 60.0,
    "start": {"position": [0.0, 0.0, 2.0], "pitch": 0.0, "yaw": 0.0},
    "waypoints": [[0, 0, 2], [60, 0, 2], [60, 40, 2]],
    "obstacles": [{"center": [25, 0.5, 2], "radius": 3}],
    "uncertainty": [],
}
MAX_TIME = 3.0  # s (simulated) per run
STEP_NS, GUIDANCE_PERIOD_NS = 20_000_000, 100_000_000

# Which run covers which switch -- every parameter that config/params.yaml or the README documents as a
# boolean or a choice, and auv-launch's own flags. Each run is --max-time 3 on AHEAD; the switches batched
# into one run do not interfere there (the start-up rule holds q_d = r_d = 0 until u >= 0.8 u_d, so every
# run goes straight over those 3 s, whatever its laws):
#   los_smc   --method los_smc, controller.reference_lag=true (not what --method gives LOS),
#             controller.smc.conditional_integration=false (the paper's (35) as written). The baseline of the
#             effects below: sonar on, no resolution margin. Also: values as rcl reads them (1e1, a mixed list)
#             reach the nodes as checked.
#   mpc_smc   --method mpc_smc, guidance.mpc.stability_constraint=false, guidance.avoidance.resolution_margin=true,
#             controller.reference_lag=false, guidance.mpc.offset_free=true; the SMC's conditional integration at
#             its default (on).
#   los_pid   --method los_pid, guidance.use_sonar=false, simulator.wait_for_start=false,
#             guidance.los.integral=true, guidance.los.sideslip_compensation=true (what they do: test_current.py,
#             test_path_los.py; here that they start and run through the graph); run as the README
#             writes it, .venv/bin/auv-launch from the repository root, without AMENT_PREFIX_PATH and without
#             the venv on PATH. Also: its bag decodes with two independent readers.
#   external  --external guidance: a foreign guidance node written below joins the lockstep.
#   absent    --external sonar, and nobody comes.
# Elsewhere: every switch at its default (test_graph.py's short_run, MPC+SMC as params.yaml has it),
# --realtime (test_graph.py's real-time run), guidance.method and controller.method (what --method sets; the
# one pairing that cannot run, the PID after the MPC, is refused before the start: below).
# los_smc and mpc_smc run the paper's avoidance (config/sets/paper_rule.yaml: its rule and a level fan, the two
# choices it sets): the resolution margin is its rule's, and the pair compares their first penalty
PAPER_RULE = ("--set-file", "config/sets/paper_rule.yaml")
RUNS = {
    "los_smc": (*PAPER_RULE, "--method", "los_smc", "--set", "controller.reference_lag=true",
                "--set", "controller.smc.conditional_integration=false",
                # read as rcl reads them (each equal to its default, so the baseline stays the baseline)
                "--set", "guidance.mpc.stability_penalty=1e1", "--set", "controller.smc.lambda1_decay=[1, 1, 1.0]",
                "--set", "simulator.integration_step=1e-2"),
    "mpc_smc": (*PAPER_RULE, "--method", "mpc_smc", "--set", "guidance.mpc.stability_constraint=false",
                "--set", "guidance.avoidance.resolution_margin=true", "--set", "controller.reference_lag=false",
                "--set", "guidance.mpc.offset_free=true"),
    "los_pid": ("--method", "los_pid", "--set", "guidance.use_sonar=false", "--set", "simulator.wait_for_start=false",
                "--set", "guidance.los.integral=true", "--set", "guidance.los.sideslip_compensation=true"),
}

# Someone else's guidance: rclpy and standard messages only, none of this project's packages. It answers
# each odometry on the guidance period with a setpoint stamped with that odometry's time, on the lockstep
# QoS, and leaves the end of the run to --max-time.
FOREIGN_GUIDANCE = '''
import sys

import rclpy
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

LOCKSTEP = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
PERIOD_NS = 100_000_000  # the guidance period T

rclpy.init(args=sys.argv)  # --ros-args --params-file <bag>.d/guidance.yaml: read or not, as it likes
node = rclpy.create_node("guidance")
setpoints = node.create_publisher(TwistStamped, "/auv/setpoint", LOCKSTEP)


def on_odometry(odometry):
    stamp = odometry.header.stamp
    if (stamp.sec * 1_000_000_000 + stamp.nanosec) % PERIOD_NS:
        return
    setpoint = TwistStamped()
    setpoint.header.stamp = stamp
    setpoint.header.frame_id = "base_link_frd"
    setpoint.twist.linear.x = 1.0  # u_d; q_d = r_d = 0 and their rates 0: straight on
    setpoints.publish(setpoint)


node.create_subscription(Odometry, "/auv/odom", on_odometry, LOCKSTEP)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
'''


def without_ament(env: dict) -> dict:
    """The environment of a new user after `make setup`: no AMENT_PREFIX_PATH, the venv not activated."""
    env = {key: value for key, value in env.items() if key != "AMENT_PREFIX_PATH"}
    venv_bin = str(Path(sys.prefix) / "bin")
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep) if p != venv_bin)
    return env


def _communicate(proc: subprocess.Popen, timeout: float) -> tuple[str, str]:
    try:
        return proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        raise


def switch_run(tmp_path: Path, name: str) -> dict:
    scenario = tmp_path / "ahead.yaml"
    scenario.write_text(yaml.safe_dump(AHEAD))
    bag = tmp_path / f"{name}.mcap"
    env = dict(os.environ, ROS_DOMAIN_ID=str(next_domain_id()))
    command = [sys.executable, "-m", "auv_bringup.launch"]
    if name == "los_pid":  # the README's command, as a new user types it
        env, command = without_ament(env), [str(Path(sys.prefix) / "bin" / "auv-launch")]
    proc = subprocess.Popen(command + ["--scenario", str(scenario), "--params", str(PARAMS_FILE.relative_to(REPO)),
                                       "--bag", str(bag), "--max-time", f"{MAX_TIME:g}", *RUNS[name]],
                            cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    out, err = _communicate(proc, 300)
    return {"code": proc.returncode, "out": out, "err": err, "bag": bag}


def external_run(tmp_path: Path, node: str = "guidance", timeout: float = 120.0) -> dict:
    """auv-launch --external NODE; for the guidance, the foreign one started with the params file it names
    (for any other node nobody comes)."""
    scenario = tmp_path / "ahead.yaml"
    scenario.write_text(yaml.safe_dump(AHEAD))
    script = tmp_path / "foreign_guidance.py"
    script.write_text(FOREIGN_GUIDANCE)
    bag = tmp_path / "external.mcap"
    env = dict(os.environ, ROS_DOMAIN_ID=str(next_domain_id()))
    run = launch_with_external([sys.executable, "-m", "auv_bringup.launch", "--scenario", str(scenario),
                                "--bag", str(bag), "--max-time", f"{MAX_TIME:g}", "--external", node,
                                "--external-timeout", f"{timeout:g}"], env,
                               [sys.executable, str(script)] if node == "guidance" else None,
                               tmp_path / "foreign.log", 300)
    return {**run, "bag": bag, "foreign_code": run["external_code"], "foreign_log": run["external_log"]}


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, dict]:
    """All the runs at once, each on its own ROS domain: most of a short run is start-up, which overlaps."""
    where = {name: tmp_path_factory.mktemp(name) for name in [*RUNS, "external", "absent"]}  # not in threads
    jobs = {name: (lambda name=name: switch_run(where[name], name)) for name in RUNS}
    jobs["external"] = lambda: external_run(where["external"])
    jobs["absent"] = lambda: external_run(where["absent"], "sonar", timeout=2.0)
    with ThreadPoolExecutor(max_workers=len(jobs)) as pool:
        futures = {name: pool.submit(job) for name, job in jobs.items()}
        return {name: future.result() for name, future in futures.items()}


def decoded(bag: Path, topic: str) -> list:
    from rclpy.serialization import deserialize_message

    from auv_bringup.message_types import message_class

    with BagReader(bag) as reader:
        return [deserialize_message(m.data, message_class(interface.RECORDED_TOPICS[topic]))
                for m in reader.messages([topic])]


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def last_status(bag: Path, name: str) -> dict[str, str]:
    values: dict[str, str] = {}
    for msg in decoded(bag, interface.DIAGNOSTICS):
        for status in msg.status:
            if status.name == name:
                values = {kv.key: kv.value for kv in status.values}
    return values


def logs(bag: Path) -> dict[str, str]:
    return {path.stem: path.read_text() for path in sorted((bag.with_suffix(".d") / "logs").glob("*.log"))}


@pytest.mark.parametrize("name", [*RUNS, "external"])
def test_every_switch_starts_and_runs_every_step_and_the_node_logs_hold_no_traceback(runs, name):
    run = runs[name]
    assert run["code"] == 0, run["err"][-3000:]
    assert f"max-time {MAX_TIME:g} s reached" in run["out"] and run["err"] == "", (run["out"], run["err"])
    stamps = [stamp_ns(m) for m in decoded(run["bag"], interface.ODOMETRY)]
    assert stamps == list(range(0, round(MAX_TIME * 1e9) + 1, STEP_NS))  # from t = 0, every step, once
    assert_bag_spans_its_mission(run["bag"], end_s=MAX_TIME)
    for node, text in logs(run["bag"]).items():  # a clean stop, also at the SIGINT that ends the run
        assert "Traceback" not in text and "KeyboardInterrupt" not in text, (node, text[-2000:])


def test_use_sonar_false_steps_without_scans_and_never_avoids(runs):
    with_sonar = [m.point.y for m in decoded(runs["los_smc"]["bag"], interface.AVOIDANCE)]
    without = decoded(runs["los_pid"]["bag"], interface.AVOIDANCE)
    assert with_sonar[0] < -1.0  # the obstacle ahead latches the avoidance at the first scan
    assert len(without) == round(MAX_TIME * 1e9) // GUIDANCE_PERIOD_NS + 1  # every guidance step was taken
    assert all(m.point.y == 0.0 for m in without)  # the same obstacle, never seen by the guidance
    assert decoded(runs["los_pid"]["bag"], interface.SONAR)  # though the sonar scanned as ever
    assert "sonar off" in logs(runs["los_pid"]["bag"])["guidance"]


def test_resolution_margin_adds_half_the_beam_spacing_at_the_hit_range(runs):
    plain = decoded(runs["los_smc"]["bag"], interface.AVOIDANCE)[0].point.y
    margin = decoded(runs["mpc_smc"]["bag"], interface.AVOIDANCE)[0].point.y
    scan = decoded(runs["mpc_smc"]["bag"], interface.SONAR)[0]  # the scan at t = 0, the same in both runs
    hits = [r for r in scan.ranges if math.isfinite(r)]
    low, high = (0.5 * r * scan.angle_increment for r in (min(hits), max(hits)))
    assert low - 0.01 <= abs(margin) - abs(plain) <= high + 0.01, (plain, margin, low, high)


def test_stability_constraint_false_is_never_evaluated(runs):
    status = last_status(runs["mpc_smc"]["bag"], "auv_guidance/guidance")
    assert status["method"] == "mpc" and status["qp_failures"] == "0"
    # with the constraint on, every MPC step counts as inactive, exact or capped
    assert [status[f"stability_{kind}_steps"] for kind in ("inactive", "exact", "capped")] == ["0", "0", "0"]


def test_conditional_integration_holds_the_saturated_surge_integral(runs):
    """The propeller saturates from rest; (35) as written (the switch off) winds the surge integral up, the
    default holds it."""
    def commanded_propeller(name: str) -> list[float]:
        return [m.velocity[0] for m in decoded(runs[name]["bag"], interface.ACTUATORS_COMMANDED)]

    wound_up, held = commanded_propeller("los_smc"), commanded_propeller("mpc_smc")
    assert wound_up[0] == held[0]  # the same first command: the surge channels start alike
    assert wound_up[-1] > wound_up[len(wound_up) // 2] > held[len(held) // 2] > held[-1]


def test_values_read_as_rcl_reads_them_pass_the_check_and_reach_the_nodes_as_checked(runs):
    """1e1 is a float to rcl (not a string, as YAML 1.1 would have it); [1, 1, 1.0] is written as floats."""
    work = runs["los_smc"]["bag"].with_suffix(".d")
    written = {node: yaml.safe_load((work / f"{node}.yaml").read_text())[node]["ros__parameters"]
               for node in ("guidance", "controller", "simulator")}
    assert written["guidance"]["mpc"]["stability_penalty"] == 10.0
    assert written["controller"]["smc"]["lambda1_decay"] == [1.0, 1.0, 1.0]
    assert all(isinstance(v, float) for v in written["controller"]["smc"]["lambda1_decay"])
    assert written["simulator"]["integration_step"] == 0.01


def test_the_bag_decodes_with_two_independent_readers(runs):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    bag = runs["los_pid"]["bag"]
    counts: dict[str, int] = {}
    with open(bag, "rb") as f:
        for _, channel, _, _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    steps = round(MAX_TIME * 1e9) // STEP_NS + 1
    assert counts[interface.ODOMETRY] == steps and counts[interface.ACTUATORS] == steps, counts
    assert counts[interface.ATTITUDE_REFERENCE] == round(MAX_TIME * 1e9) // GUIDANCE_PERIOD_NS + 1, counts
    with AnyReader([bag]) as reader:
        n = 0
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            n += 1
    assert n == sum(counts.values()), (n, counts)


def test_reference_lag_follows_the_switch_not_the_method(runs):
    assert "SMC, reference lag on" in logs(runs["los_smc"]["bag"])["controller"]  # LOS, set on
    assert "SMC, reference lag off" in logs(runs["mpc_smc"]["bag"])["controller"]  # MPC, set off


def test_a_foreign_guidance_joins_the_lockstep_through_external(runs):
    run = runs["external"]
    params_file = run["bag"].with_suffix(".d") / "guidance.yaml"
    assert str(params_file) in run["announcement"], run["announcement"]  # one line saying where it is
    assert yaml.safe_load(params_file.read_text())["guidance"]["ros__parameters"]["waypoints"]
    assert "(external guidance)" in run["out"]
    assert "guidance" not in logs(run["bag"])  # not started by the launcher
    setpoints = decoded(run["bag"], interface.SETPOINT)
    assert [stamp_ns(m) for m in setpoints] == list(range(0, round(MAX_TIME * 1e9) + 1, GUIDANCE_PERIOD_NS))
    assert all(m.header.frame_id == "base_link_frd" and m.twist.linear.x == 1.0 and m.twist.angular.z == 0.0
               for m in setpoints)
    assert not decoded(run["bag"], interface.PATH_ERROR)  # only ours publishes path errors
    surge = [m.twist.twist.linear.x for m in decoded(run["bag"], interface.ODOMETRY)]
    assert surge[-1] > 0.2  # the controller followed u_d = 1 (before any setpoint it holds the propeller)
    assert run["foreign_code"] == 0, run["foreign_log"]


def test_an_external_node_gives_the_simulator_as_long_to_start_as_the_launcher_waits_for_it(runs):
    """startup_timeout raised from the checked value: --external-timeout (120 s) + the wiring's 60 s."""
    written = yaml.safe_load((runs["external"]["bag"].with_suffix(".d") / "simulator.yaml").read_text())
    assert written["simulator"]["ros__parameters"]["startup_timeout"] == 180.0


def test_an_external_node_that_never_joins_fails_the_start_in_one_line_naming_it(runs):
    run = runs["absent"]
    assert "--external sonar" in run["announcement"]
    lines = run["err"].strip().splitlines()
    assert run["code"] == 1 and len(lines) == 1, run["err"]
    assert "sonar (external) did not join within 2 s" in lines[0] and "--external-timeout" in lines[0]
    assert (run["bag"].with_suffix(".d") / "sonar.yaml").is_file()  # still there, to start it with


# -- the README's commands without AMENT_PREFIX_PATH, and errors before the start ---------------------------

def test_a_node_executable_runs_without_ament_prefix_path(tmp_path, domain_id):
    """The recorder reads every .msg definition from the ament index: its own prefix must be found."""
    bag = tmp_path / "r.mcap"
    env = dict(without_ament(os.environ), ROS_DOMAIN_ID=str(domain_id), PYTHONUNBUFFERED="1")
    log = tmp_path / "recorder.log"
    with open(log, "w") as out:
        proc = subprocess.Popen([node_executable("recorder"), "--ros-args",  # found here, with the index
                                 "-p", f"output:={bag}"], env=env, stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while "recording" not in log.read_text() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert proc.poll() is None, log.read_text()  # it did not refuse to start
        os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(timeout=30) == 0, log.read_text()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    with BagReader(bag) as reader:
        assert reader.channels()[interface.ODOMETRY][0] == "nav_msgs/msg/Odometry"


def launch_before_start(tmp_path: Path, *options: str, env: dict | None = None) -> subprocess.CompletedProcess:
    """In this process: every case here is refused before the start (see conftest.launch_in_process)."""
    return launch_in_process("--scenario", str(PAPER_SCENARIO), "--params", str(PARAMS_FILE), "--max-time", "0.1",
                             *options, env={"ROS_DOMAIN_ID": str(next_domain_id()), **(env or {})})


def one_line(result: subprocess.CompletedProcess) -> str:
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    return lines[0]


@pytest.mark.parametrize("case", ["the bag is a directory", "the bag's directory is a file"])
def test_a_bag_that_cannot_be_written_is_one_line_and_leaves_nothing(tmp_path, case):
    (tmp_path / "taken.mcap").mkdir()
    (tmp_path / "file").write_text("")
    bag = tmp_path / ("taken.mcap" if case == "the bag is a directory" else "file/run.mcap")
    line = one_line(launch_before_start(tmp_path, "--bag", str(bag)))
    assert line.startswith(f"auv-launch: --bag {bag}: cannot ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "taken.mcap"]  # no <bag>.d/


def test_a_start_that_fails_before_any_node_runs_leaves_no_bag_directory(tmp_path):
    """An install whose ament index names the packages but holds no executables."""
    prefix = tmp_path / "prefix"
    index = prefix / "share" / "ament_index" / "resource_index" / "packages"
    index.mkdir(parents=True)
    for package in ("auv_common", "auv_sim", "auv_sonar", "auv_guidance", "auv_control", "auv_bringup"):
        (index / package).write_text("")
    bag = tmp_path / "out" / "run.mcap"
    line = one_line(launch_before_start(tmp_path, "--bag", str(bag), env={"AMENT_PREFIX_PATH": str(prefix)}))
    assert "no executable 'recorder'" in line
    assert not bag.with_suffix(".d").exists() and not bag.exists()


@pytest.mark.parametrize("value", ["soon", -1.0, 4000.0])
def test_an_external_run_checks_the_startup_timeout_of_the_params_file_as_any_run_does(tmp_path, value):
    """The launcher reads the simulator's checked startup_timeout, with no default of its own: a bad value in
    the params file is refused in one line, not read as a number (a traceback) nor hidden by the raise for
    the external node."""
    data = yaml.safe_load(PARAMS_FILE.read_text())
    data["simulator"]["ros__parameters"]["startup_timeout"] = value
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump(data, sort_keys=False))
    line = one_line(launch_before_start(tmp_path, "--params", str(params), "--bag", str(tmp_path / "x.mcap"),
                                        "--external", "guidance", "--external-timeout", "1"))
    assert line.startswith("auv-launch: params.yaml: node 'simulator': ") and "'startup_timeout'" in line, line
    assert not (tmp_path / "x.d").exists()


def test_the_pid_after_the_mpc_is_refused_before_the_start(tmp_path):
    line = one_line(launch_before_start(tmp_path, "--bag", str(tmp_path / "x.mcap"), "--set", "controller.method=pid"))
    assert line.startswith("auv-launch: --set controller.method=pid + --method mpc_smc: ") and "'los'" in line, line
    assert not (tmp_path / "x.d").exists()


def test_a_bag_that_lacks_part_of_the_run_is_named_in_one_line(tmp_path):
    """auv-launch checks the bag after the run: finished, one /clock and one odometry per step from 0 to the end."""
    from types import SimpleNamespace

    from auv_bringup.bag_writer import BagWriter
    from auv_bringup.launch import read_bag_after_run

    def bag_lacks_part(path, end_ns, plan):
        return read_bag_after_run(path, end_ns, plan).lacking
    from auv_common import qos

    step = 20_000_000
    plan = SimpleNamespace(params={"simulator": {"step_period": 0.02},
                                   "recorder": {"topics": list(interface.RECORDED_TOPICS)}})

    def bag(name, clock_steps, odometry_steps, close=True):
        path = tmp_path / name
        writer = BagWriter(path)
        for topic in (interface.CLOCK, interface.ODOMETRY):
            writer.add_topic(topic, interface.RECORDED_TOPICS[topic], qos.TOPIC_QOS[topic])
        for k in range(max(clock_steps, odometry_steps)):
            for topic, steps in ((interface.CLOCK, clock_steps), (interface.ODOMETRY, odometry_steps)):
                if k < steps:
                    writer.write(topic, b"\x00\x01\x00\x00" + bytes(8), k * step)
        if close:
            writer.close()
        else:
            writer.flush_chunk()
        return path

    assert bag_lacks_part(bag("whole.mcap", 992, 992), 991 * step, plan) is None
    line = bag_lacks_part(bag("tail.mcap", 992, 751), 991 * step, plan)
    assert line == ("the bag lacks part of the run: /auv/odom has 751 of its 992 messages (t = 0 to 19.82 s, one "
                    "per 0.02 s step), the last at t = 15.00 s")
    # the end known from the bag's own /clock when the launcher's was earlier; a bag that stops short of the
    # launcher's end lacks it whatever it holds
    assert "/auv/odom has 751 of its 992" in bag_lacks_part(tmp_path / "tail.mcap", 0, plan)
    assert "/clock has 992 of its 1001" in bag_lacks_part(tmp_path / "whole.mcap", 1000 * step, plan)
    # a topic the recorder was told not to record is not looked for
    plan.params["recorder"]["topics"] = [interface.CLOCK]
    assert bag_lacks_part(tmp_path / "tail.mcap", 991 * step, plan) is None
    assert "truncated" in bag_lacks_part(bag("cut.mcap", 10, 10, close=False), 9 * step, plan)
    (tmp_path / "junk.mcap").write_bytes(b"junk")
    assert "not an MCAP file" in bag_lacks_part(tmp_path / "junk.mcap", 0, plan)


def test_the_contacts_a_bag_holds_are_read_back_in_order(tmp_path):
    """auv-launch counts the contacts of the bag when its monitor missed a contact status (the bag has them all)."""
    from types import SimpleNamespace

    from rclpy.serialization import serialize_message
    from visualization_msgs.msg import Marker

    from auv_bringup.bag_writer import BagWriter
    from auv_bringup.launch import read_bag_after_run

    plan = SimpleNamespace(params={"simulator": {"step_period": 0.02},
                                   "recorder": {"topics": [interface.CONTACT]}})

    def bag_contacts(path):
        return read_bag_after_run(path, 0, plan).contacts
    from auv_common import qos

    path = tmp_path / "contacts.mcap"
    lines = ["collision with obstacle 2 at t = 3.00 s, penetration 0.001 m",
             "collision with obstacle 1 at t = 9.50 s, penetration 0.004 m"]
    with BagWriter(path) as writer:
        topic = interface.CONTACT
        writer.add_topic(topic, interface.RECORDED_TOPICS[topic], qos.TOPIC_QOS[topic])
        for t_s, line in zip((3.0, 9.5), lines, strict=True):
            writer.write(interface.CONTACT, serialize_message(Marker(text=line)), round(t_s * 1e9))
    assert bag_contacts(path) == lines
    (tmp_path / "junk.mcap").write_bytes(b"junk")
    assert bag_contacts(tmp_path / "junk.mcap") == []


def test_the_drift_compensations_reach_the_guidance_and_the_run_goes_through(runs):
    written = yaml.safe_load((runs["los_pid"]["bag"].with_suffix(".d") / "guidance.yaml").read_text())
    los = written["guidance"]["ros__parameters"]["los"]
    assert los["integral"] is True and los["sideslip_compensation"] is True
    assert runs["los_pid"]["code"] == 0
    written = yaml.safe_load((runs["mpc_smc"]["bag"].with_suffix(".d") / "guidance.yaml").read_text())
    assert written["guidance"]["ros__parameters"]["mpc"]["offset_free"] is True and runs["mpc_smc"]["code"] == 0
