"""The recorder and auv-replay as real processes (docs/design.md §10, §12, §13):
what a test node publishes is in the bag
in simulation time and readable by two independent readers, a killed recorder leaves a readable bag, and a
replayed bag arrives byte for byte, in order, on its (scaled) timing, with /clock following the bag time."""

from __future__ import annotations

import math
import os
import random
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from mcap.reader import make_reader
from mcap.writer import Writer
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock

from auv_bringup.bag_definitions import message_definition
from auv_bringup.bag_qos import qos_to_yaml
from auv_bringup.bag_reader import BagReader
from auv_bringup.bag_steps import recording_summary
from auv_bringup.bag_writer import BagWriter
from auv_bringup.message_types import message_class, stamp_ns
from auv_bringup.replay import ACK_TIMEOUT
from auv_common import interface, qos
from auv_common.messages import clock_message, joint_state_message, laser_scan_message, ns_from_stamp, odometry_message

from conftest import next_domain_id, node_executable
from test_bag import checked_time_range, complete_messages, random_cuts

STEP_NS = 20_000_000  # the lockstep period
SECOND = interface.NANOSECONDS
TYPES = interface.RECORDED_TOPICS
DEEP = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)  # a test subscriber that drops nothing


def recorder_command(bag: Path, *parameters: str) -> list[str]:
    command = [node_executable("recorder"), "--ros-args", "-p", f"output:={bag}"]
    for parameter in parameters:
        command += ["-p", parameter]
    return command


def state(k: int) -> list[float]:
    return [0.5 * k, -0.25 * k, 2.0, 0.01, 0.1 * math.sin(k), 1.0, 0.0, 0.01, 0.001, -0.002]


def scan(k: int, t_ns: int):
    ranges = [math.inf] * 61
    ranges[30] = 40.0 - 0.1 * k
    return laser_scan_message(ranges, t_ns, math.radians(3.0), 0.5, 100.0, 0.5)


def path_message(stamp_ns_: int) -> PathMsg:
    path = PathMsg()
    path.header.frame_id = interface.WORLD_FRAME
    path.header.stamp.sec, path.header.stamp.nanosec = divmod(stamp_ns_, SECOND)
    for north, east in ((10.0, 0.0), (10.0, 30.0)):
        pose = PoseStamped()
        pose.pose.position.x, pose.pose.position.y = north, east
        path.poses.append(pose)
    return path


def recorder_status(diagnostics: list[DiagnosticArray]) -> list[dict[str, str]]:
    return [{kv.key: kv.value for kv in status.values} for d in diagnostics for status in d.status
            if status.name == "auv_bringup/recorder"]


def by_topic(messages) -> dict[str, list]:
    out: dict[str, list] = {}
    for m in messages:
        out.setdefault(m.topic, []).append(m)
    return out


# ------------------------------------------------------------------------------------------------------------
# the pieces without processes

def test_stamps_are_read_from_the_cdr_of_clock_header_messages_and_marker_arrays():
    from visualization_msgs.msg import Marker, MarkerArray

    assert stamp_ns(serialize_message(clock_message(12 * SECOND + 345)), TYPES[interface.CLOCK]) == 12 * SECOND + 345
    assert stamp_ns(serialize_message(odometry_message(state(1), 7 * SECOND + 1)), TYPES[interface.ODOMETRY]) \
        == 7 * SECOND + 1
    marker = Marker()
    marker.header.stamp.sec, marker.header.stamp.nanosec = 3, 5
    markers = TYPES[interface.OBSTACLES]
    assert stamp_ns(serialize_message(MarkerArray(markers=[marker])), markers) == 3 * SECOND + 5
    assert stamp_ns(serialize_message(MarkerArray()), markers) == 0
    assert stamp_ns(b"\x00\x00\x00\x00\x00\x00\x00\x02\x00\x00\x00\x07", "rosgraph_msgs/msg/Clock") == 2 * SECOND + 7
    assert stamp_ns(b"\x00\x01\x00", "rosgraph_msgs/msg/Clock") == 0 and stamp_ns(b"junk-junk-junk", "x/msg/Y") == 0


def test_reception_clock_gives_the_last_tick_received_at_or_before_a_reception_and_the_first_before_it():
    from auv_bringup.recorder_node import ReceptionClock

    clock = ReceptionClock()
    assert clock.at(100) is None and clock.latest is None  # no simulation time yet
    first = 10 * SECOND
    for received, value in ((100, first), (200, first + STEP_NS), (300, first + 2 * STEP_NS)):
        clock.add(received, value)
    assert [clock.at(r) for r in (99, 100, 150, 200, 299, 1000)] == \
        [first, first, first, first + STEP_NS, first + STEP_NS, first + 2 * STEP_NS]  # received before: the first
    assert clock.at(0) == clock.latest == first + 2 * STEP_NS  # no reception stamp: as of now


def test_a_late_clock_does_not_pull_back_the_log_times_of_the_messages_stamped_after_it():
    """The CI failure of 2026-12-19: the ticks after t = 15.00 s came late (lost and sent again) while the
    odometry came on time; logged by the reception clock alone, the odometry of 15.02 s ... was at 15.00 s."""
    from auv_bringup.recorder_node import SIMULATION_STAMPED, LogTimes

    assert interface.ODOMETRY in SIMULATION_STAMPED and interface.DIAGNOSTICS not in SIMULATION_STAMPED
    times = LogTimes()
    assert times.on_message(interface.PATH, b"path", received_ns=50) == []  # before time starts: held
    start = 15 * SECOND
    assert times.on_clock(100, start, b"c0") == [(interface.PATH, b"path", start), (interface.CLOCK, b"c0", start)]
    assert times.on_message(interface.ODOMETRY, b"o0", 110, start) == [(interface.ODOMETRY, b"o0", start)]
    # the ticks of the next two steps are late; their odometry, stamped with them, is held, not logged at 15.00
    assert times.on_message(interface.ODOMETRY, b"o1", 210, start + STEP_NS) == []
    assert times.on_message(interface.ODOMETRY, b"o2", 310, start + 2 * STEP_NS) == []
    assert times.on_message(interface.DIAGNOSTICS, b"hb", 320, 10**18) == [(interface.DIAGNOSTICS, b"hb", start)]
    assert times.held == 2
    # the repaired ticks release them at their stamps, each after its tick
    assert times.on_clock(400, start + STEP_NS, b"c1") == [(interface.CLOCK, b"c1", start + STEP_NS),
                                                             (interface.ODOMETRY, b"o1", start + STEP_NS)]
    assert times.on_clock(401, start + 2 * STEP_NS, b"c2") == [(interface.CLOCK, b"c2", start + 2 * STEP_NS),
                                                                 (interface.ODOMETRY, b"o2", start + 2 * STEP_NS)]
    # a message received just before its tick (another writer) but handled after it: at its stamp, not a step early
    assert times.on_message(interface.ACTUATORS, b"a2", 399, start + 2 * STEP_NS) == \
        [(interface.ACTUATORS, b"a2", start + 2 * STEP_NS)]
    # one whose tick never comes is written when the file is finished, at the last simulation time
    assert times.on_message(interface.ODOMETRY, b"o9", 500, start + 9 * STEP_NS) == []
    assert times.finish() == [(interface.ODOMETRY, b"o9", start + 2 * STEP_NS)] and times.held == 0
    assert LogTimes().finish() == []
    never = LogTimes()
    never.on_message(interface.PATH, b"path", 1)
    assert never.finish() == [(interface.PATH, b"path", 0)]  # time never started: at 0


def test_unknown_message_types_are_one_line_lookup_errors_naming_the_type():
    assert message_class("nav_msgs/msg/Odometry") is Odometry
    for name in ("no_such_msgs/msg/Thing", "nav_msgs/msg/NoSuch", "Odometry", "os/msg/path"):
        with pytest.raises(LookupError) as error:
            message_class(name)
        assert name in str(error.value) and "\n" not in str(error.value)


# ------------------------------------------------------------------------------------------------------------
# the recorder

def test_recorder_records_what_is_published_in_simulation_time_and_finishes_the_bag_on_sigint(
        processes, ros_node, tmp_path):
    bag = tmp_path / "recorded.mcap"
    node = ros_node.node
    streamed = (interface.CLOCK, interface.ODOMETRY, interface.ACTUATORS, interface.SONAR, interface.PATH)
    pubs = {topic: node.create_publisher(message_class(TYPES[topic]), topic, qos.TOPIC_QOS[topic])
            for topic in streamed}
    path = serialize_message(path_message(1 * SECOND))
    pubs[interface.PATH].publish(path)  # before the recorder exists: transient local brings it late
    diagnostics: list[DiagnosticArray] = []
    statuses = node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS, diagnostics.append, qos.DIAGNOSTICS)
    beats: list[DiagnosticArray] = []
    heard = node.create_subscription(DiagnosticArray, interface.HEARTBEAT, beats.append, qos.HEARTBEAT)
    recorder = processes.start(recorder_command(bag, "use_sim_time:=false"))  # as the launcher starts it

    def matched() -> bool:
        return all(pub.get_subscription_count() >= 1 for pub in pubs.values())

    assert ros_node.spin_until(matched, 20.0), processes.output(recorder)

    # before the first /clock there is no simulation time yet: held back, logged at the first /clock's time
    early = serialize_message(odometry_message(state(-1), 3 * SECOND))
    pubs[interface.ODOMETRY].publish(early)
    assert ros_node.spin_until(lambda: any(s.get(interface.ODOMETRY) == "1" and s.get(interface.PATH) == "1"
                                           for s in recorder_status(diagnostics)), 10.0), processes.output(recorder)
    status = recorder_status(diagnostics)[-1]
    assert status["ready"] == "False" and interface.SETPOINT in status["unmatched"].split()

    sent: dict[str, list[bytes]] = {topic: [] for topic in streamed}
    sent[interface.PATH].append(path)
    sent[interface.ODOMETRY].append(early)

    def publish(topic: str, message) -> None:
        # serialized here: CDR padding bytes are not deterministic, so compare the very bytes that were sent
        data = serialize_message(message)
        pubs[topic].publish(data)
        sent[topic].append(data)

    start = 10 * SECOND
    steps = 60
    for k in range(steps):
        t = start + k * STEP_NS
        publish(interface.CLOCK, clock_message(t))
        ros_node.spin_for(0.004)
        publish(interface.ODOMETRY, odometry_message(state(k), t))
        publish(interface.ACTUATORS, joint_state_message(120.0, 0.01 * k, -0.02, t, effort=(8.5, 0.1 * k, -0.3)))
        if k % 10 == 0:
            publish(interface.SONAR, scan(k, t))
        ros_node.spin_for(0.004)

    # ready once every recorded topic has a publisher
    others = [node.create_publisher(message_class(TYPES[topic]), topic, qos.TOPIC_QOS[topic])
              for topic in TYPES if topic not in streamed and topic not in (interface.DIAGNOSTICS, interface.HEARTBEAT)]
    assert others
    assert ros_node.spin_until(lambda: any(s["ready"] == "True" and s[interface.ODOMETRY] == str(steps + 1)
                                           for s in recorder_status(diagnostics)),
                               10.0), recorder_status(diagnostics)[-1]
    # and a heartbeat of the recorder's after the last /clock (one comes every 0.5 s), which it logs at that time
    seen = len(beats)
    assert ros_node.spin_until(lambda: any(status.name == interface.HEARTBEAT_PREFIX + "recorder"
                                           for msg in beats[seen:] for status in msg.status), 10.0)
    # it says how far it has recorded: the last /clock
    answered = {kv.key: kv.value for kv in beats[-1].status[0].values}[interface.HEARTBEAT_ANSWERED]
    assert int(answered) == start + (steps - 1) * STEP_NS

    os.killpg(recorder.pid, signal.SIGINT)
    assert recorder.wait(timeout=15.0) == 0, processes.output(recorder)

    with BagReader(bag) as reader:
        assert not reader.truncated, reader.problem
        assert reader.channels() == {topic: (TYPES[topic], qos_to_yaml(qos.TOPIC_QOS[topic])) for topic in TYPES}
        got = by_topic(reader.messages())
        # the bag's own count of its steps: every step from the first /clock to the last, none missing (the
        # odometry stamped 3 s, before time started, is no step of the run)
        assert recording_summary(reader.metadata) == {
            "step_ns": STEP_NS, "first_ns": start, "last_ns": start + (steps - 1) * STEP_NS, "steps": steps,
            "missing_clock": 0, "missing_odometry": 0, "missing_steps": 0}
    for topic in streamed:
        assert [m.data for m in got[topic]] == sent[topic], topic  # every message, the bytes of the wire, in order
    assert all(m.log_time_ns == m.publish_time_ns for ms in got.values() for m in ms)
    end = start + (steps - 1) * STEP_NS
    assert [m.log_time_ns for m in got[interface.CLOCK]] == [start + k * STEP_NS for k in range(steps)]
    # what came before the first /clock (stamped 1 s, 3 s, and the recorder's own heartbeats, stamped with its
    # wall clock) is logged at the first /clock's time; what came after the last (the recorder's statuses while
    # the test waited for it to be ready) at the last: the bag spans [first /clock, last /clock], and so do its
    # statistics and chunk indexes
    assert got[interface.PATH][0].log_time_ns == start and got[interface.ODOMETRY][0].log_time_ns == start
    heartbeats = [m.log_time_ns for m in got[interface.HEARTBEAT]]
    assert heartbeats[0] == start and heartbeats[-1] == end, heartbeats
    assert checked_time_range(bag) == (start, end)
    # the others: the simulation time when they arrived, i.e. the /clock published just before them (and
    # stamped with the same time); a step's slack for a middleware that delivers out of order under load
    offsets = [m.log_time_ns - stamp_ns(m.data, TYPES[topic]) for topic in (interface.ODOMETRY, interface.ACTUATORS,
               interface.SONAR) for m in got[topic][1 if topic == interface.ODOMETRY else 0:]]
    assert len(offsets) == 2 * steps + 6 and all(abs(offset) <= STEP_NS for offset in offsets), offsets
    assert offsets.count(0) >= 0.9 * len(offsets), offsets
    assert got[interface.DIAGNOSTICS]  # its own status

    # two independent readers decode every message
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    total = sum(len(ms) for ms in got.values())
    with open(bag, "rb") as f:
        decoded = list(make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert len(decoded) == total
    scans = [value for _, channel, _, value in decoded if channel.topic == interface.SONAR]
    assert len(scans) == 6 and math.isinf(scans[0].ranges[0]) and scans[1].ranges[30] == pytest.approx(39.0)
    odometry = [value for _, channel, _, value in decoded if channel.topic == interface.ODOMETRY]
    assert [o.pose.pose.position.x for o in odometry] == [0.5 * k for k in range(-1, steps)]
    with AnyReader([bag]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == TYPES
        values = [(c.topic, reader.deserialize(raw, c.msgtype)) for c, _, raw in reader.messages()]
    assert len(values) == total
    joints = [v for topic, v in values if topic == interface.ACTUATORS]
    assert list(joints[5].name) == list(interface.ACTUATOR_JOINTS) and joints[5].position[1] == pytest.approx(0.05)
    assert any(math.isinf(r) for topic, v in values if topic == interface.SONAR for r in v.ranges)

    # auv-replay plays the bag's own clock (--topics /clock: every recorded tick, once, in order) and ends when
    # the bag does, 1.18 s of simulation at 2x -- a heartbeat logged at its wall-clock stamp would keep it
    # waiting for decades
    node.destroy_subscription(statuses)  # auv-replay waits for one subscriber per topic: let there be one
    node.destroy_subscription(heard)
    listener = Listener(node, (interface.CLOCK, interface.DIAGNOSTICS))
    proc = replay(processes, ros_node, bag, "--rate", "2", "--topics", interface.CLOCK, interface.DIAGNOSTICS)
    assert proc.returncode == 0, processes.output(proc)
    ticks = [m.log_time_ns for m in got[interface.CLOCK]]
    assert listener.clock == sorted(set(listener.clock)) and set(ticks) <= set(listener.clock), listener.clock
    assert (listener.clock[0], listener.clock[-1]) == (start, end)
    # (decoded: the middleware pads a sample whose CDR length is not a multiple of 4)
    statuses = [deserialize_message(data, DiagnosticArray) for data in listener.data(interface.DIAGNOSTICS)]
    assert statuses == [deserialize_message(m.data, DiagnosticArray) for m in got[interface.DIAGNOSTICS]]
    assert_ends_when_the_bag_ends(proc, listener, (end - start) / SECOND, 2.0)


def test_a_signal_while_the_recorder_starts_is_kept_and_ends_in_a_finished_bag(tmp_path, domain_id, monkeypatch):
    """The recorder logs "recording" before its start-up returns; a SIGINT then (as a supervisor sends it the
    moment it reads that line) is the graceful stop, not rclpy's KeyboardInterrupt and a bag never finished."""
    import rclpy

    from auv_bringup import recorder_node

    class SignalledWhileStarting(recorder_node.RecorderNode):
        def __init__(self) -> None:
            super().__init__()
            os.kill(os.getpid(), signal.SIGINT)  # Python runs the handler before the next line here

    monkeypatch.setattr(recorder_node, "RecorderNode", SignalledWhileStarting)
    handlers = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    bag = tmp_path / "r.mcap"
    rclpy.init(args=["--ros-args", "-p", f"output:={bag}"], domain_id=domain_id)
    try:
        try:
            node = recorder_node._recorder_stopping_on_signals()
        except KeyboardInterrupt:
            pytest.fail("the SIGINT met rclpy's handler: the recorder was never built and its bag never finished")
        assert node.stop_requested_wall is not None  # asked to stop: its timer ends it once drained
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
    with BagReader(bag) as reader:
        assert not reader.truncated and reader.channels()[interface.ODOMETRY][0] == "nav_msgs/msg/Odometry"


def test_a_recorder_killed_with_sigkill_leaves_a_bag_readable_up_to_its_last_complete_chunk_sigterm_finishes_it(
        processes, ros_node, tmp_path):
    node = ros_node.node
    odom = node.create_publisher(Odometry, interface.ODOMETRY, qos.LOCKSTEP)
    clock = node.create_publisher(Clock, interface.CLOCK, qos.CLOCK)
    topics = f"topics:=[{interface.CLOCK}, {interface.ODOMETRY}]"
    killed = processes.start(recorder_command(tmp_path / "killed.mcap", topics), name="recorder-killed")
    terminated = processes.start(recorder_command(tmp_path / "terminated.mcap", topics), name="recorder-terminated")
    # and one alone on a domain of its own, where no /clock ever comes: it records its own heartbeats; and one
    # killed before time starts
    clockless = processes.start(["env", f"ROS_DOMAIN_ID={next_domain_id()}",
                                 *recorder_command(tmp_path / "clockless.mcap")], name="recorder-clockless")
    early = processes.start(["env", f"ROS_DOMAIN_ID={next_domain_id()}",
                             *recorder_command(tmp_path / "early.mcap")], name="recorder-early")
    assert ros_node.spin_until(lambda: odom.get_subscription_count() >= 2 and clock.get_subscription_count() >= 2,
                               20.0), processes.output(killed) + processes.output(terminated)
    # 10 Hz for 2.5 s: ~20 kB, less than one chunk -- only the once-a-second flush puts it on disk
    sent = 25
    for k in range(sent):
        clock.publish(clock_message(k * 5 * STEP_NS))
        odom.publish(odometry_message(state(k), k * 5 * STEP_NS))
        ros_node.spin_for(0.1)
    assert killed.poll() is None and terminated.poll() is None, processes.output(killed)
    os.killpg(killed.pid, signal.SIGKILL)
    os.killpg(terminated.pid, signal.SIGTERM)
    os.killpg(clockless.pid, signal.SIGTERM)
    os.killpg(early.pid, signal.SIGKILL)
    killed.wait(timeout=5.0)
    early.wait(timeout=5.0)
    assert terminated.wait(timeout=10.0) == 0, processes.output(terminated)
    assert clockless.wait(timeout=10.0) == 0, processes.output(clockless)

    def positions(reader: BagReader) -> list[float]:
        return [deserialize_message(m.data, Odometry).pose.pose.position.x
                for m in reader.messages([interface.ODOMETRY])]

    with BagReader(tmp_path / "killed.mcap") as reader:
        assert reader.truncated and "truncated" in reader.problem
        readable = positions(reader)
    assert len(readable) >= 1
    assert readable == [0.5 * k for k in range(len(readable))]  # a prefix: nothing lost in the middle
    with BagReader(tmp_path / "terminated.mcap") as reader:
        assert not reader.truncated, reader.problem
        assert positions(reader) == [0.5 * k for k in range(sent)]
    # what was held for want of a /clock is not lost: written at 0 when the file is finished
    with BagReader(tmp_path / "clockless.mcap") as reader:
        assert not reader.truncated, reader.problem
        held = list(reader.messages())
    assert len(held) >= 3 and {m.topic for m in held} == {interface.DIAGNOSTICS, interface.HEARTBEAT}, held
    assert {m.log_time_ns for m in held} == {0} and checked_time_range(tmp_path / "clockless.mcap") == (0, 0)
    # killed before time started: a bag every tool opens and calls truncated, holding no message (what it held
    # waited for the first /clock in memory)
    with BagReader(tmp_path / "early.mcap") as reader:
        assert reader.truncated and reader.message_count == 0 and "truncated" in reader.problem
    report = subprocess.run([sys.executable, "-m", "auv_bringup.report", str(tmp_path / "early.mcap"), "--out",
                             str(tmp_path / "report")], capture_output=True, text=True, timeout=60)
    assert report.returncode == 2 and len(report.stderr.strip().splitlines()) == 1, report.stderr


# ------------------------------------------------------------------------------------------------------------
# auv-replay

REPLAYED = (interface.CLOCK, interface.ODOMETRY, interface.ACTUATORS, interface.SONAR, interface.PATH)


def write_bag(path: Path, seconds: float = 2.0, **writer_options) -> list[tuple[str, bytes, int]]:
    """A lockstep-shaped bag (the path once, /clock, /auv/odom, /auv/actuators every step, a scan every 0.5 s)
    starting at t = 100 s; returns what was written, (topic, cdr, log time), in written order."""
    written = []
    with BagWriter(path, **writer_options) as writer:
        for topic in REPLAYED:
            writer.add_topic(topic, TYPES[topic], qos.TOPIC_QOS[topic])

        def write(topic: str, message, t: int) -> None:
            data = serialize_message(message)
            writer.write(topic, data, t)
            written.append((topic, data, t))

        start = 100 * SECOND
        write(interface.PATH, path_message(start), start)
        for k in range(round(seconds * SECOND / STEP_NS)):
            t = start + k * STEP_NS
            write(interface.CLOCK, clock_message(t), t)
            write(interface.ODOMETRY, odometry_message(state(k), t), t)
            write(interface.ACTUATORS, joint_state_message(120.0, 0.01 * k, -0.02, t, effort=(8.5, 0.0, -0.3)), t)
            if k % 25 == 0:
                write(interface.SONAR, scan(k, t), t)
    return written


class Listener:
    """Raw subscriptions on the replayed topics: (bytes, wall arrival time in s) per topic, and the /clock values."""

    def __init__(self, node, topics: tuple[str, ...] = REPLAYED) -> None:
        self.received: dict[str, list[tuple[bytes, float]]] = {topic: [] for topic in topics}
        self.clock: list[int] = []
        for topic in topics:
            profile = qos.LATCHED if topic == interface.PATH else DEEP
            node.create_subscription(message_class(TYPES[topic]), topic, self._on(topic), profile, raw=True)

    def _on(self, topic: str):
        def on_message(data: bytes, info: dict) -> None:
            # the middleware's reception stamp: arrival times even when this process spins late
            self.received[topic].append((data, info["received_timestamp"] * 1e-9))
            if topic == interface.CLOCK:
                self.clock.append(ns_from_stamp(deserialize_message(data, Clock).clock))
        return on_message

    def data(self, topic: str) -> list[bytes]:
        return [data for data, _ in self.received[topic]]

    def span(self, topic: str) -> float:
        times = [t for _, t in self.received[topic]]
        return times[-1] - times[0]

    def first_arrival(self) -> float:
        return min(t for values in self.received.values() for _, t in values[:1])


def replay(processes, ros_node, bag: Path, *options: str, timeout: float = 30.0) -> subprocess.Popen:
    """Runs auv-replay to its end, spinning the test node meanwhile; ``ended`` is its exit's wall time (s)."""
    # --wait: on a loaded machine discovery can take longer than the default 2 s
    proc = processes.start(["auv-replay", str(bag), "--wait", "20", *options], name="auv-replay")
    deadline = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < deadline:
        ros_node.spin_for(0.02)
    proc.ended = time.time()  # type: ignore[attr-defined]  # the clock of the reception stamps
    ros_node.spin_for(0.3)
    assert proc.poll() is not None, f"auv-replay still running: {processes.output(proc)}"
    return proc


def assert_ends_when_the_bag_ends(proc: subprocess.Popen, listener: Listener, bag_seconds: float,
                                  rate: float) -> None:
    """auv-replay took about the bag's duration over ``rate`` from its first message to its exit."""
    played = proc.ended - listener.first_arrival()  # type: ignore[attr-defined]
    # the lower bound: it did keep to the timing; the upper: the wait for the acknowledgements (at most
    # ACK_TIMEOUT, mostly a few ms) and rclpy's shutdown -- not a bag that runs on past its last message
    assert 0.8 * bag_seconds / rate < played < bag_seconds / rate + ACK_TIMEOUT + 1.0, played


def test_replay_publishes_the_recorded_bytes_in_order_on_scaled_timing_with_clock_then_loops_until_ctrl_c(
        processes, ros_node, tmp_path):
    bag = tmp_path / "played.mcap"
    written = write_bag(bag, seconds=2.0)
    listener = Listener(ros_node.node)
    proc = replay(processes, ros_node, bag, "--rate", "4")
    assert proc.returncode == 0, processes.output(proc)
    for topic in REPLAYED[1:]:
        assert listener.data(topic) == [data for t, data, _ in written if t == topic], topic
    # 1.98 s of bag time at 4x: about half a second (loose bounds: no tight timing here), and then it ends
    assert 0.3 < listener.span(interface.ODOMETRY) < 1.5, listener.span(interface.ODOMETRY)
    assert_ends_when_the_bag_ends(proc, listener, 1.98, 4.0)
    # /clock is generated from the log times: monotonic, over the bag's span, every message time present
    log_times = sorted({t for _, _, t in written})
    assert listener.clock == sorted(listener.clock)
    assert listener.clock[0] == log_times[0] and listener.clock[-1] == log_times[-1]
    assert set(log_times) <= set(listener.clock)
    assert deserialize_message(listener.data(interface.CLOCK)[0], Clock)  # generated, well-formed

    # --loop plays it again, until Ctrl-C: exit 130
    for values in listener.received.values():
        values.clear()
    steps = sum(1 for t, _, _ in written if t == interface.ODOMETRY)
    looping = processes.start(["auv-replay", str(bag), "--rate", "10", "--loop", "--wait", "20"],
                              name="auv-replay-loop")
    assert ros_node.spin_until(lambda: len(listener.received[interface.ODOMETRY]) > steps + 10, 20.0), \
        processes.output(looping)
    os.killpg(looping.pid, signal.SIGINT)
    assert looping.wait(timeout=10.0) == 130, processes.output(looping)
    odometry = listener.data(interface.ODOMETRY)
    assert odometry[steps:steps + 10] == odometry[:10]  # the second pass repeats the first
    assert "Traceback" not in processes.output(looping)


def test_replay_of_selected_topics_without_clock_at_real_time(processes, ros_node, tmp_path):
    bag = tmp_path / "selected.mcap"
    written = write_bag(bag, seconds=2.0)
    listener = Listener(ros_node.node)
    proc = replay(processes, ros_node, bag, "--topics", interface.ODOMETRY, interface.SONAR, "--no-clock")
    assert proc.returncode == 0, processes.output(proc)
    assert listener.data(interface.ODOMETRY) == [data for t, data, _ in written if t == interface.ODOMETRY]
    assert len(listener.data(interface.SONAR)) == 4
    assert listener.received[interface.CLOCK] == [] and listener.received[interface.ACTUATORS] == []
    assert listener.received[interface.PATH] == []
    assert 1.2 < listener.span(interface.ODOMETRY) < 4.0, listener.span(interface.ODOMETRY)  # 1.98 s at 1x


def run_replay(domain: int, *args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    return subprocess.run(["auv-replay", *args], capture_output=True, text=True, timeout=timeout, env=env)


def assert_one_line_error(result: subprocess.CompletedProcess, *words: str) -> None:
    assert result.returncode == 2, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr + result.stdout
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("auv-replay: ") and all(word in lines[0] for word in words), lines[0]


def test_replay_rejects_bad_input_with_one_line_and_exit_2(tmp_path, domain_id):
    assert_one_line_error(run_replay(domain_id, str(tmp_path / "missing.mcap")), "missing.mcap", "cannot read")
    text = tmp_path / "notes.mcap"
    text.write_text("not a bag\n")
    assert_one_line_error(run_replay(domain_id, str(text)), "notes.mcap", "not an MCAP file")
    assert_one_line_error(run_replay(domain_id, str(text), "--rate", "0"), "--rate")

    bag = tmp_path / "whole.mcap"
    write_bag(bag, seconds=1.0, chunk_size=4096)
    assert_one_line_error(run_replay(domain_id, str(bag), "--topics", "/no/such/topic"), "/no/such/topic")
    data = bag.read_bytes()
    with BagReader(bag) as reader:
        complete = sum(1 for m in reader.messages() if m.topic != interface.CLOCK)  # /clock: generated instead
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:len(data) // 4])  # inside the chunks
    result = run_replay(domain_id, str(cut), "--rate", "100")  # plays what is readable, says so, exit 2
    assert_one_line_error(result, "cut.mcap", "truncated", "playing what is readable")
    played = int(result.stdout.split("played ")[1].split()[0])
    assert 0 < played < complete, result.stdout

    # a message type that is not installed: one line naming it, unless --topics leaves the topic out
    unknown = tmp_path / "unknown.mcap"
    with open(unknown, "wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2", library="test")
        odometry = writer.register_schema("nav_msgs/msg/Odometry", "ros2msg",
                                          message_definition("nav_msgs/msg/Odometry").encode())
        thing = writer.register_schema("no_such_msgs/msg/Thing", "ros2msg", b"float64 x\n")
        offered = {"offered_qos_profiles": qos_to_yaml(qos.LOCKSTEP)}
        odom_channel = writer.register_channel(interface.ODOMETRY, "cdr", odometry, offered)
        thing_channel = writer.register_channel("/thing", "cdr", thing, offered)
        writer.add_message(odom_channel, 0, serialize_message(odometry_message(state(0), 0)), 0)
        writer.add_message(thing_channel, 0, b"\x00\x01\x00\x00" + bytes(8), 0)
        writer.finish()
    assert_one_line_error(run_replay(domain_id, str(unknown)), "no_such_msgs/msg/Thing", "/thing")
    result = run_replay(domain_id, str(unknown), "--topics", interface.ODOMETRY, "--no-clock")
    assert result.returncode == 0 and result.stderr == "", result.stderr


def played_count(result: subprocess.CompletedProcess) -> int:
    if "no messages to play" in result.stdout:
        return 0
    return int(result.stdout.split("played ")[1].split()[0])


def test_replay_of_a_bag_cut_at_random_offsets_plays_its_complete_chunks_and_says_so_in_one_line(tmp_path,
                                                                                                 domain_id):
    bag = tmp_path / "whole.mcap"
    write_bag(bag, seconds=1.0, chunk_size=4096)
    data = bag.read_bytes()
    with open(bag, "rb") as f:
        summary = make_reader(f).get_summary()
    assert len(summary.chunk_indexes) >= 5
    cuts = random_cuts(data, summary, seed=8)

    def replay_cut(cut: int) -> subprocess.CompletedProcess:
        path = tmp_path / f"cut-{cut}.mcap"
        path.write_bytes(data[:cut])
        return run_replay(domain_id, str(path), "--rate", "1000", "--wait", "0")

    with ThreadPoolExecutor(max_workers=2) as pool:  # mostly interpreter start-up: two at a time
        results = list(pool.map(replay_cut, cuts))
    for cut, result in zip(cuts, results, strict=True):
        assert_one_line_error(result, f"cut-{cut}.mcap", "truncated", "playing what is readable")
        # /clock is generated, not replayed: the rest of every chunk that lies wholly before the cut is played
        expected = [m for m in complete_messages(data, summary, cut) if m[0] != interface.CLOCK]
        assert played_count(result) == len(expected), (cut, result.stdout)
    complete = complete_messages(data, summary, len(data))
    assert played_count(result) == sum(1 for m in complete if m[0] != interface.CLOCK)


@pytest.mark.parametrize("content", [b"", random.Random(2).randbytes(3000), b"\x89MCAP0\r\nXXXXXXXXXXXXXXXXXX"],
                         ids=["empty", "random bytes", "magic then garbage"])
def test_replay_refuses_a_file_that_is_not_mcap_in_one_line(tmp_path, domain_id, content):
    path = tmp_path / "not-a-bag.mcap"
    path.write_bytes(content)
    assert_one_line_error(run_replay(domain_id, str(path), "--wait", "0"), "not-a-bag.mcap", "not an MCAP file")
