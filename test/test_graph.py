"""The whole graph through the launcher: separate processes, lockstep, MCAP bags (issue 6).

The paper mission runs once per method end to end; the other checks use a shortened scenario.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from auv_bringup.bag import BagReader
from auv_common import interface
from auv_sonar.world import ObstacleWorld, Sphere
from conftest import PAPER_SCENARIO, PARAMS_FILE, next_domain_id

SHORT = {
    "name": "short", "surge_speed": 1.0, "acceptance_radius": 5.0, "safe_distance": 2.0, "max_time": 120.0,
    "start": {"position": [0.0, 0.0, 0.0], "pitch": 0.0, "yaw": 0.0},
    "waypoints": [[5, 0, 0], [40, 0, 2], [40, 30, 2]],
    "obstacles": [{"center": [40, 14, 2], "radius": 3}],
    "uncertainty": [{"start": 0, "end": 20, "scale": 1.2}],
}


def launch(tmp_path: Path, scenario: Path, method: str, bag: Path, *extra: str, wait: bool = True):
    env = dict(os.environ, ROS_DOMAIN_ID=str(next_domain_id()), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    command = [sys.executable, "-m", "auv_bringup.launch", "--scenario", str(scenario), "--params",
               str(PARAMS_FILE), "--method", method, "--bag", str(bag), *extra]
    proc = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    if not wait:
        return proc
    try:
        out, err = proc.communicate(timeout=900)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        raise
    return proc.returncode, out, err


def short_scenario(tmp_path: Path) -> Path:
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(SHORT))
    return path


def odometry_track(bag: Path) -> np.ndarray:
    from auv_common.messages import state_from_odometry
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message

    with BagReader(bag) as reader:
        return np.array([state_from_odometry(deserialize_message(m.data, Odometry))[:3]
                         for m in reader.messages([interface.ODOMETRY])])


def guidance_status(bag: Path) -> dict:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    last = {}
    with BagReader(bag) as reader:
        for m in reader.messages([interface.DIAGNOSTICS]):
            for status in deserialize_message(m.data, DiagnosticArray).status:
                if status.name == "auv_guidance/guidance":
                    last = {"message": status.message, **{kv.key: kv.value for kv in status.values}}
    return last


@pytest.mark.slow
@pytest.mark.parametrize("method", ["los_pid", "los_smc", "mpc_smc"])
def test_paper_mission_completes_through_the_process_graph_without_collision(tmp_path, method):
    bag = tmp_path / f"paper-{method}.mcap"
    code, out, err = launch(tmp_path, PAPER_SCENARIO, method, bag)
    assert code == 0, err[-3000:]
    assert "mission complete" in out and method in out
    status = guidance_status(bag)
    assert status["message"] == "mission complete" and status["leg"] == "9"
    track = odometry_track(bag)
    scenario = yaml.safe_load(PAPER_SCENARIO.read_text())
    world = ObstacleWorld(spheres=tuple(Sphere(tuple(o["center"]), o["radius"]) for o in scenario["obstacles"]))
    clearance = min(world.distance_to_surface(p) for p in track[::5])
    assert clearance > 0.0, f"collision: clearance {clearance:.2f} m"
    assert math.dist(track[-1], scenario["waypoints"][-1]) <= scenario["acceptance_radius"] + 0.5


@pytest.fixture(scope="module")
def short_run(tmp_path_factory) -> Path:
    """One shortened MPC+SMC mission through the graph, shared by the tests below."""
    tmp_path = tmp_path_factory.mktemp("short")
    bag = tmp_path / "a.mcap"
    code, out, err = launch(tmp_path, short_scenario(tmp_path), "mpc_smc", bag)
    assert code == 0, err[-3000:]
    assert "mission complete" in out
    return bag


def test_shortened_mission_twice_gives_byte_identical_odometry_and_a_complete_bag(tmp_path, short_run):
    bags = [short_run, tmp_path / "b.mcap"]
    code, out, err = launch(tmp_path, short_scenario(tmp_path), "mpc_smc", bags[1])
    assert code == 0, err[-3000:]
    assert "mission complete" in out
    payloads = []
    for bag in bags:
        with BagReader(bag) as reader:
            assert not reader.truncated
            payloads.append([(m.log_time_ns, m.data) for m in reader.messages([interface.ODOMETRY])])
            topics = set(reader.channels())
    assert len(payloads[0]) > 1000 and payloads[0] == payloads[1]
    expected = {interface.CLOCK, interface.ODOMETRY, interface.SONAR, interface.OBSTACLES, interface.PATH,
                interface.SETPOINT, interface.PATH_ERROR, interface.AVOIDANCE, interface.ACTUATORS,
                interface.DIAGNOSTICS, interface.ACTUATORS_COMMANDED}
    assert expected <= topics
    # the first odometry is at t = 0 and every step is there
    stamps = [t for t, _ in payloads[0]]
    assert stamps[0] == 0 and all(b - a == 20_000_000 for a, b in zip(stamps, stamps[1:]))


def test_bag_decodes_with_two_independent_readers(tmp_path):
    scenario = short_scenario(tmp_path)
    bag = tmp_path / "c.mcap"
    code, _, err = launch(tmp_path, scenario, "los_pid", bag, "--max-time", "20")
    assert code == 0, err[-3000:]
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    counts: dict[str, int] = {}
    with open(bag, "rb") as f:
        for _, channel, _, decoded in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert counts[interface.ODOMETRY] >= 1000 and counts[interface.ATTITUDE_REFERENCE] >= 190, counts
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        n = 0
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            n += 1
    assert n == sum(counts.values()), (n, counts)


@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGSTOP], ids=["killed", "stopped"])
@pytest.mark.parametrize("victim", ["simulator", "sonar", "guidance", "controller", "recorder"])
def test_a_dead_or_stuck_node_stops_the_launcher_naming_it_and_keeps_a_readable_bag(tmp_path, victim, how):
    scenario = short_scenario(tmp_path)
    bag = tmp_path / "k.mcap"
    proc = launch(tmp_path, scenario, "mpc_smc", bag, "--stall-timeout", "4", wait=False)
    deadline = time.monotonic() + 90
    while not (bag.exists() and bag.stat().st_size > 60_000) and time.monotonic() < deadline:
        time.sleep(0.2)  # mid-run: the recorder flushes its chunks at least once a second
    assert bag.exists() and bag.stat().st_size > 60_000, "the mission did not start"
    pids = subprocess.run(["pgrep", "-f", f"{bag.with_suffix('.d')}/{victim}.yaml"], capture_output=True,
                          text=True).stdout.split()
    assert pids, "victim not found"
    killed = time.monotonic()
    for pid in pids:
        os.kill(int(pid), how)
    try:
        out, err = proc.communicate(timeout=60)
    finally:
        for pid in pids:  # a stopped process must be able to take the launcher's SIGINT, then be gone
            try:
                os.kill(int(pid), signal.SIGKILL)
            except ProcessLookupError:
                pass
    assert proc.returncode == 1
    assert time.monotonic() - killed < 20.0
    assert f"'{victim}'" in err and len(err.strip().splitlines()) == 1, err
    with BagReader(bag) as reader:  # complete, or (recorder killed) readable up to its last chunk
        assert sum(1 for _ in reader.messages([interface.ODOMETRY])) > 10


def test_replaying_odometry_and_sonar_into_a_fresh_guidance_reproduces_the_setpoints(short_run, processes, ros_node):
    from geometry_msgs.msg import TwistStamped
    from rclpy.serialization import deserialize_message

    from auv_common import qos
    from auv_common.ament import executable_path

    with BagReader(short_run) as reader:
        recorded = [deserialize_message(m.data, TwistStamped) for m in reader.messages([interface.SETPOINT])]
    received: list[TwistStamped] = []
    sub = ros_node.node.create_subscription(TwistStamped, interface.SETPOINT, received.append, qos.LOCKSTEP)
    params = short_run.with_suffix(".d") / "guidance.yaml"
    processes.start([executable_path("auv_guidance", "guidance"), "--ros-args", "--params-file", str(params)])
    assert ros_node.spin_until(lambda: sub.get_publisher_count() >= 1, 30.0)
    replay = processes.start(["auv-replay", str(short_run), "--rate", "20", "--topics", interface.ODOMETRY,
                              interface.SONAR, "--wait", "20"])
    assert ros_node.spin_until(lambda: len(received) >= len(recorded) or replay.poll() is not None, 120.0)
    ros_node.spin_until(lambda: len(received) >= len(recorded), 10.0)
    assert replay.wait(timeout=30) == 0, processes.output(replay)
    assert len(received) == len(recorded) > 500
    for a, b in zip(received, recorded):
        assert a.header.stamp == b.header.stamp
        assert (a.twist.angular.y, a.twist.angular.z, a.twist.linear.y, a.twist.linear.z) == \
            (b.twist.angular.y, b.twist.angular.z, b.twist.linear.y, b.twist.linear.z)  # identical, not close


@pytest.mark.slow
def test_paper_mission_completes_with_a_tenth_of_the_qp_solves_failing(tmp_path):
    bag = tmp_path / "paper-faults.mcap"
    code, out, err = launch(tmp_path, PAPER_SCENARIO, "mpc_smc", bag, "--set", "guidance.mpc.forced_failure_rate=0.1",
                            "--set", "guidance.mpc.forced_failure_seed=7")
    assert code == 0, err[-3000:]
    status = guidance_status(bag)
    assert status["message"] == "mission complete"
    assert int(status["qp_failures"]) > 300  # ~10 % of ~4350 guidance steps fell back to the clipped LOS law
    scenario = yaml.safe_load(PAPER_SCENARIO.read_text())
    world = ObstacleWorld(spheres=tuple(Sphere(tuple(o["center"]), o["radius"]) for o in scenario["obstacles"]))
    assert min(world.distance_to_surface(p) for p in odometry_track(bag)[::5]) > 0.0
