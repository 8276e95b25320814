"""The whole graph through the launcher: separate processes, lockstep, MCAP bags (issue 6).

The checks here use a shortened scenario; the paper mission, once per method end to end, is in
test_paper_missions.py (the direct runtime, which test_runtimes holds to the graph's odometry bytes).
"""

from __future__ import annotations

import itertools
import math
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import yaml

from auv_bringup.bag_reader import BagReader
from auv_common import interface

from conftest import (
    PARAMS_FILE,
    next_domain_id,
    node_command,
)
from test_bag import STEP_NS, checked_time_range

SHORT = {
    "name": "short", "surge_speed": 1.0, "acceptance_radius": 5.0, "safe_distance": 2.0, "max_time": 120.0,
    "start": {"position": [0.0, 0.0, 0.0], "pitch": 0.0, "yaw": 0.0},
    "waypoints": [[5, 0, 0], [40, 0, 2], [40, 30, 2]],
    "obstacles": [{"center": [40, 14, 2], "radius": 3}],
    "uncertainty": [{"start": 0, "end": 20, "scale": 1.2}],
}


def launch_command(scenario: Path, method: str, bag: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "auv_bringup.launch", "--scenario", str(scenario), "--params", str(PARAMS_FILE),
            "--method", method, "--bag", str(bag), *extra]


def launch(tmp_path: Path, scenario: Path, method: str, bag: Path, *extra: str, wait: bool = True,
           domain: int | None = None):
    domain = next_domain_id() if domain is None else domain
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    proc = subprocess.Popen(launch_command(scenario, method, bag, *extra), env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    if not wait:
        return proc
    try:
        out, err = proc.communicate(timeout=900)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        raise
    return proc.returncode, out, err


def short_scenario(tmp_path: Path, **changes) -> Path:
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump({**SHORT, **changes}))
    return path


def odometry_track(bag: Path) -> np.ndarray:
    from nav_msgs.msg import Odometry

    from auv_bringup.cdr import decode
    from auv_common.messages import state_from_odometry

    with BagReader(bag) as reader:
        return np.array([state_from_odometry(decode(m.data, Odometry))[:3]
                         for m in reader.messages([interface.ODOMETRY])])


def guidance_status(bag: Path) -> dict:
    from diagnostic_msgs.msg import DiagnosticArray

    from auv_bringup.cdr import decode

    last = {}
    with BagReader(bag) as reader:
        for m in reader.messages([interface.DIAGNOSTICS]):
            for status in decode(m.data, DiagnosticArray).status:
                if status.name == "auv_guidance/guidance":
                    last = {"message": status.message, **{kv.key: kv.value for kv in status.values}}
    return last


def assert_bag_spans_its_mission(bag: Path, end_s: float | None = None) -> None:
    """The bag's time range is its mission's, in simulation time: every message from the first /clock (t = 0)
    to the last, which is the vehicle's last state (its last odometry, within a step: the simulator may be
    stopped between the two) and, for a run that ends at --max-time, ``end_s``; so are the bag's statistics
    and chunk indexes. A bag whose recorder was killed has neither those nor the last odometry it had taken
    (the recorder takes /clock ahead of the rest): its messages are checked against its last /clock."""
    with BagReader(bag) as reader:
        truncated = reader.truncated
        times = [(m.topic, m.log_time_ns) for m in reader.messages()]
    clock = [t for topic, t in times if topic == interface.CLOCK]
    odometry = [t for topic, t in times if topic == interface.ODOMETRY]
    assert clock[0] == 0 and clock == sorted(clock), clock[:3]
    start, end = min(t for _, t in times), max(t for _, t in times)
    assert (start, end) == (0, clock[-1]), (start, end, clock[-1])
    if end_s is not None:
        assert clock[-1] == round(end_s * 1e9), clock[-1]
    if not truncated:
        assert 0 <= clock[-1] - odometry[-1] <= STEP_NS, (clock[-1], odometry[-1])
        assert checked_time_range(bag) == (start, end)


@pytest.fixture(scope="module")
def short_run(tmp_path_factory) -> Path:
    """One shortened MPC+SMC mission through the graph, shared by the tests below."""
    tmp_path = tmp_path_factory.mktemp("short")
    bag = tmp_path / "a.mcap"
    code, out, err = launch(tmp_path, short_scenario(tmp_path), "mpc_smc", bag)
    assert code == 0, err[-3000:]
    assert "mission complete" in out
    return bag


def real_odometry(bag: Path) -> list[tuple[int, bytes]]:
    """(log time, CDR) of every /auv/odom the simulator published (not a fault injector's)."""
    from nav_msgs.msg import Odometry

    from auv_bringup.cdr import decode

    with BagReader(bag) as reader:
        return [(m.log_time_ns, m.data) for m in reader.messages([interface.ODOMETRY])
                if decode(m.data, Odometry).header.frame_id != FaultInjector.INJECTED]


def test_shortened_mission_gives_a_complete_bag_with_every_step_spanning_the_mission(short_run):
    # that a second run is byte for byte the same is checked by the fault-injection run below
    with BagReader(short_run) as reader:
        assert not reader.truncated
        topics = set(reader.channels())
    expected = {interface.CLOCK, interface.ODOMETRY, interface.SONAR, interface.OBSTACLES, interface.PATH,
                interface.SETPOINT, interface.PATH_ERROR, interface.AVOIDANCE, interface.ACTUATORS,
                interface.DIAGNOSTICS, interface.ACTUATORS_COMMANDED}
    assert expected <= topics
    stamps = [t for t, _ in real_odometry(short_run)]  # the first odometry is at t = 0 and every step is there
    assert len(stamps) > 1000 and stamps[0] == 0 and all(b - a == STEP_NS for a, b in itertools.pairwise(stamps))
    assert_bag_spans_its_mission(short_run)


VICTIMS = ["simulator", "sonar", "guidance", "controller", "recorder"]
FAULTS = {"killed": signal.SIGKILL, "stopped": signal.SIGSTOP}


def kill_mid_run(tmp_path: Path, victim: str, how: signal.Signals) -> dict:
    """Start the graph, send ``how`` to the victim mid-run, and return what the launcher and the bag show."""
    # a long last leg: the loop does not wait for the recorder, and the mission must not end before a
    # stopped one is detected
    scenario = short_scenario(tmp_path, waypoints=SHORT["waypoints"] + [[40, 300, 2]], max_time=600)
    bag = tmp_path / "k.mcap"
    proc = launch(tmp_path, scenario, "mpc_smc", bag, "--stall-timeout", "4", wait=False)
    pids: list[str] = []
    try:
        deadline = time.monotonic() + 90
        while not (bag.exists() and bag.stat().st_size > 30_000) and time.monotonic() < deadline:
            time.sleep(0.1)  # mid-run: the recorder flushes its chunks at least once a second
        if bag.exists() and bag.stat().st_size > 30_000:
            pids = subprocess.run(["pgrep", "-f", f"{bag.with_suffix('.d')}/{victim}.yaml"], capture_output=True,
                                  text=True).stdout.split()
        if not pids:  # nothing to hit: end the run rather than wait for its end
            os.killpg(proc.pid, signal.SIGINT)
        hit = time.monotonic()
        for pid in pids:
            os.kill(int(pid), how)
        out, err = proc.communicate(timeout=60)
        detected = time.monotonic() - hit
        time.sleep(0.5)
        left = [pid for pid in pids if _alive(int(pid))]  # a stopped one too: continued, then stopped
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        for pid in pids:
            try:
                os.kill(int(pid), signal.SIGKILL)
            except ProcessLookupError:
                pass
    return {"pids": pids, "code": proc.returncode, "err": err, "detected": detected, "left": left, "bag": bag}


@pytest.fixture(scope="module")
def fault_runs(tmp_path_factory) -> dict[tuple[str, str], dict]:
    """Every victim killed and stopped, two graphs at a time (most of a case is start-up and waiting)."""
    cases = [(victim, fault) for victim in VICTIMS for fault in FAULTS]

    def run(case: tuple[str, str]) -> dict:
        return kill_mid_run(tmp_path_factory.mktemp(f"{case[0]}-{case[1]}"), case[0], FAULTS[case[1]])

    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(zip(cases, pool.map(run, cases), strict=True))


@pytest.mark.parametrize("fault", FAULTS)
@pytest.mark.parametrize("victim", VICTIMS)
def test_a_dead_or_stuck_node_stops_the_launcher_naming_it_and_keeps_a_readable_bag(fault_runs, victim, fault):
    run = fault_runs[(victim, fault)]
    assert run["pids"], "the mission did not start, or the victim was not found"
    assert run["code"] == 1, run["err"]
    assert run["detected"] < 20.0
    assert f"'{victim}'" in run["err"] and len(run["err"].strip().splitlines()) == 1, run["err"]
    assert not run["left"], f"the launcher left {victim} running"
    with BagReader(run["bag"]) as reader:  # complete (a stopped recorder is continued and finishes its file)
        assert reader.truncated == (victim == "recorder" and fault == "killed")  # or up to its last chunk
        assert sum(1 for _ in reader.messages([interface.ODOMETRY])) > 10
    assert_bag_spans_its_mission(run["bag"])  # up to where it ended


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}/stat").exists() and Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"


def test_replaying_odometry_and_sonar_into_a_fresh_guidance_reproduces_the_setpoints(short_run, processes, ros_node):
    from geometry_msgs.msg import TwistStamped
    from rclpy.serialization import deserialize_message

    from auv_common import qos

    with BagReader(short_run) as reader:
        recorded = [deserialize_message(m.data, TwistStamped) for m in reader.messages([interface.SETPOINT])]
    received: list[TwistStamped] = []
    sub = ros_node.node.create_subscription(TwistStamped, interface.SETPOINT, received.append, qos.LOCKSTEP)
    params = short_run.with_suffix(".d") / "guidance.yaml"
    processes.start(node_command("guidance", params_file=params))
    assert ros_node.spin_until(lambda: sub.get_publisher_count() >= 1, 30.0)
    # no /clock: the guidance answers stamps and subscribes to none, and the replay would wait --wait for one
    replay = processes.start(["auv-replay", str(short_run), "--rate", "20", "--topics", interface.ODOMETRY,
                              interface.SONAR, "--no-clock", "--wait", "20"])
    assert ros_node.spin_until(lambda: len(received) >= len(recorded) or replay.poll() is not None, 120.0)
    ros_node.spin_until(lambda: len(received) >= len(recorded), 10.0)
    assert replay.wait(timeout=30) == 0, processes.output(replay)
    assert len(received) == len(recorded) > 500
    for a, b in zip(received, recorded, strict=True):
        assert a.header.stamp == b.header.stamp
        assert (a.twist.angular.y, a.twist.angular.z, a.twist.linear.y, a.twist.linear.z) == \
            (b.twist.angular.y, b.twist.angular.z, b.twist.linear.y, b.twist.linear.z)  # identical, not close


class FaultInjector:
    """A foreign node on the graph's domain that publishes corrupted messages on the loop's input topics.

    Each message is a plausible one with one to three of the values its receiver uses replaced by NaN or
    ±inf (for a scan: a NaN range or a non-finite angle or scan_time, since ±inf ranges are valid), stamped
    at the current simulation time, the next step or the next guidance step, so that it reaches its
    receiver before, with or after the real one. Every injected message has frame_id INJECTED.
    """

    INJECTED = "fault_injector"

    def __init__(self, domain: int, seed: int) -> None:
        from rosgraph_msgs.msg import Clock

        from auv_common import qos

        from conftest import ClientNode

        self.client = ClientNode(domain, "fault_injector")
        self.random = np.random.default_rng(seed)
        self.now_ns: int | None = None
        self.sent: dict[str, int] = {}
        self.publishers: dict = {}
        self.client.node.create_subscription(Clock, interface.CLOCK, self._on_clock, qos.CLOCK)

    def _on_clock(self, msg) -> None:
        self.now_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec

    def _spoil(self, values: list[float], count: int | None = None) -> list[float]:
        values = list(values)
        for i in self.random.choice(len(values), size=count or int(self.random.integers(1, 4)), replace=False):
            values[i] = float(self.random.choice([math.nan, math.inf, -math.inf]))
        return values

    def _message(self, topic: str, t_ns: int):
        from auv_common import messages as m

        r = self.random
        if topic == interface.ODOMETRY:
            state = [r.uniform(0, 40), r.uniform(0, 30), r.uniform(0, 3), 0.0, r.uniform(-3, 3), 1.0, 0.0, 0.0, 0.0,
                     0.0]
            msg = m.odometry_message(state, t_ns)
            p, o, v, w = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear, \
                msg.twist.twist.angular
            fields = [(p, "x"), (p, "y"), (p, "z"), (o, "x"), (o, "y"), (o, "z"), (o, "w"), (v, "x"), (v, "y"),
                      (v, "z"), (w, "y"), (w, "z")]
            for (owner, name), value in zip(fields, self._spoil([getattr(f, n) for f, n in fields]), strict=True):
                setattr(owner, name, value)
        elif topic == interface.SONAR:
            ranges = [float(x) for x in r.uniform(1, 100, 61)]
            fields = [math.radians(3.0), 0.5]
            if r.random() < 0.5:
                ranges = self._spoil(ranges, 1)
                ranges = [math.nan if not math.isfinite(x) else x for x in ranges]
            else:
                fields = self._spoil(fields, 1)
            msg = m.laser_scan_message(ranges, t_ns, fields[0], 0.1, 100.0, 0.5)
            msg.scan_time = fields[1]
        elif topic == interface.SETPOINT:
            msg = m.setpoint_message(*self._spoil([1.0, 0.0, 0.05, 0.0, 0.0]), t_ns)
        elif topic == interface.ATTITUDE_REFERENCE:
            msg = m.attitude_reference_message(*self._spoil([0.0, 0.2, 0.0, 0.0, 0.0, 0.5]), t_ns)
        else:
            msg = m.joint_state_message(*self._spoil([100.0, 0.1, -0.1]), t_ns)
        msg.header.frame_id = self.INJECTED
        return msg

    def run_until(self, proc: subprocess.Popen, topics: list[str], rate_hz: float, timeout: float) -> None:
        """Inject at about ``rate_hz`` (wall) once time runs, until the launcher exits."""
        from auv_common import qos

        types = {interface.ODOMETRY: "nav_msgs.msg.Odometry", interface.SONAR: "sensor_msgs.msg.LaserScan",
                 interface.SETPOINT: "geometry_msgs.msg.TwistStamped",
                 interface.ATTITUDE_REFERENCE: "sensor_msgs.msg.JointState",
                 interface.ACTUATORS: "sensor_msgs.msg.JointState"}
        deadline = time.monotonic() + timeout
        while proc.poll() is None and time.monotonic() < deadline:
            self.client.spin_for(1.0 / rate_hz)
            if self.now_ns is None:
                continue  # not before time starts: a foreign publisher must not stand in for a node at start-up
            if not self.publishers:
                import importlib
                for topic in topics:
                    module, name = types[topic].rsplit(".", 1)
                    cls = getattr(importlib.import_module(module), name)
                    self.publishers[topic] = self.client.node.create_publisher(cls, topic, qos.TOPIC_QOS[topic])
            topic = topics[int(self.random.integers(len(topics)))]
            offset = int(self.random.choice([0, 20_000_000, 100_000_000 - self.now_ns % 100_000_000]))
            self.publishers[topic].publish(self._message(topic, self.now_ns + offset))
            self.sent[topic] = self.sent.get(topic, 0) + 1

    def close(self) -> None:
        self.client.close()


def decoded(bag: Path, topic: str, cls) -> list:
    """Every ``topic`` message of the bag (auv_bringup.cdr's Decoded: rclpy's values, read faster)."""
    from auv_bringup.cdr import decode

    with BagReader(bag) as reader:
        return [decode(m.data, cls) for m in reader.messages([topic])]


def node_counters(bag: Path) -> dict[str, dict[str, str]]:
    """The last /diagnostics values of each node's own status."""
    from diagnostic_msgs.msg import DiagnosticArray

    last: dict[str, dict[str, str]] = {}
    for msg in decoded(bag, interface.DIAGNOSTICS, DiagnosticArray):
        for status in msg.status:
            if not status.name.startswith(interface.HEARTBEAT_PREFIX):
                last[status.name] = {kv.key: kv.value for kv in status.values}
    return last


@pytest.mark.parametrize("method, seed", [("los_pid", 1), ("mpc_smc", 2)])
def test_non_finite_messages_injected_at_random_into_the_live_graph_never_reach_an_actuator_or_the_vehicle(
        tmp_path, request, method, seed):
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState

    from auv_common.messages import actuators_from_joint_state, state_from_odometry
    from auv_model.remus100 import Remus100

    domain = next_domain_id()
    injector = FaultInjector(domain, seed)
    bag = tmp_path / "faults.mcap"
    topics = [interface.ODOMETRY, interface.SONAR, interface.SETPOINT, interface.ACTUATORS]
    if method == "los_pid":
        topics.append(interface.ATTITUDE_REFERENCE)
    # LOS+PID up to the turn (40 s, 2,000 steps); MPC+SMC the whole mission, its avoidance too, to be compared
    # with the clean run
    extra = ("--max-time", "40") if method == "los_pid" else ()
    proc = launch(tmp_path, short_scenario(tmp_path), method, bag, *extra, "--allow-foreign-publishers", wait=False,
                  domain=domain)  # the injector's
    try:
        injector.run_until(proc, topics, rate_hz=40.0, timeout=600.0)
        out, err = proc.communicate(timeout=60)
    finally:
        injector.close()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0 and ("max-time 40 s reached" if extra else "mission complete") in out, err[-3000:]
    assert all(injector.sent.get(topic, 0) >= 20 for topic in topics), injector.sent

    vehicle = Remus100()
    commands = {topic: [m for m in decoded(bag, topic, JointState) if m.header.frame_id != FaultInjector.INJECTED]
                for topic in (interface.ACTUATORS, interface.ACTUATORS_COMMANDED)}
    assert len(commands[interface.ACTUATORS]) > 1000
    for msg in commands[interface.ACTUATORS]:  # every command the controller sent: finite, within the limits
        n_p, stern, rudder = actuators_from_joint_state(msg)  # raises on a non-finite value
        assert abs(n_p) <= vehicle.max_propeller_speed and abs(stern) <= vehicle.fin_limit \
            and abs(rudder) <= vehicle.fin_limit
        assert all(math.isfinite(v) for v in msg.effort)
    for msg in commands[interface.ACTUATORS_COMMANDED]:
        actuators_from_joint_state(msg)
    odometry = [m for m in decoded(bag, interface.ODOMETRY, Odometry) if m.header.frame_id != FaultInjector.INJECTED]
    assert len(odometry) > 1000
    for msg in odometry:  # the simulator's state: never a NaN
        state_from_odometry(msg)
    assert_bag_spans_its_mission(bag, end_s=40.0 if extra else None)  # injected ones are logged when they came

    counters = node_counters(bag)  # the faults reached the nodes and were counted there
    assert int(counters["auv_sim/simulator"]["rejected_commands"]) > 0
    # an injected odometry stamped after the real one is rejected, one stamped with or before it is dropped as out of
    # order before it is read: which of the two depends on how far the injector's /clock lags under load
    controller = counters["auv_control/controller"]
    assert int(controller["rejected_odometry"]) + int(controller["out_of_order_odometry"]) > 0
    assert int(counters["auv_control/controller"]["rejected_setpoints"]) > 0
    assert int(counters["auv_guidance/guidance"]["rejected_scans"]) > 0
    assert int(counters["auv_guidance/guidance"]["rejected_odometry"]) > 0
    if method == "los_pid":
        assert int(counters["auv_control/controller"]["rejected_references"]) > 0
    # no rejected message stood in for a real one: every step was taken by the controller's answer to it,
    # and the run is the clean run, bit for bit
    assert counters["auv_sim/simulator"]["stale_commands"] == "0"
    if method == "mpc_smc":  # a second lockstep run, with faults: byte for byte the first, clean one
        # the states, not their log times: a sample the recorder lost is sent again a heartbeat later and logged
        # when it came (a CI run logged the odometry of 12.50 s at 12.76 s), while the loop went on
        assert [data for _, data in real_odometry(bag)] == \
            [data for _, data in real_odometry(request.getfixturevalue("short_run"))]


def test_in_real_time_a_stopped_guidance_gives_the_safe_command_and_control_resumes_when_it_is_back(tmp_path):
    from sensor_msgs.msg import JointState

    from auv_common.messages import actuators_from_joint_state, ns_from_stamp

    bag = tmp_path / "rt.mcap"
    proc = launch(tmp_path, short_scenario(tmp_path), "mpc_smc", bag, "--realtime", "2", "--max-time", "24",
                  wait=False)
    try:
        deadline = time.monotonic() + 90
        while not (bag.exists() and bag.stat().st_size > 60_000) and time.monotonic() < deadline:
            time.sleep(0.2)
        pids = subprocess.run(["pgrep", "-f", f"{bag.with_suffix('.d')}/guidance.yaml"], capture_output=True,
                              text=True).stdout.split()
        assert pids, "guidance not found"
        for pid in pids:
            os.kill(int(pid), signal.SIGSTOP)
        time.sleep(4.0)  # > setpoint_timeout (2 s wall), < the launcher's stall timeout
        for pid in pids:
            os.kill(int(pid), signal.SIGCONT)
        out, err = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0 and "max-time 24 s reached" in out, err[-3000:]
    assert_bag_spans_its_mission(bag, end_s=24.0)

    commands = [(ns_from_stamp(m.header.stamp) / 1e9, actuators_from_joint_state(m))
                for m in decoded(bag, interface.ACTUATORS, JointState)]
    safe = [t for t, (n_p, stern, rudder) in commands if stern == 0.0 and rudder == 0.0 and n_p > 0.0]
    assert safe and safe[-1] - safe[0] >= 2.0, "no stretch of safe commands while the guidance was stopped"
    after = [c for t, c in commands if t > safe[-1] + 1.0]
    assert after and all(c[1] != 0.0 or c[2] != 0.0 for c in after[:50]), "control did not resume"
    counters = node_counters(bag)["auv_control/controller"]
    assert int(counters["setpoint_timeouts"]) >= 1 and int(counters["safe_commands"]) > 50
