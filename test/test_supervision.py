"""Liveness (issues 8, 27): every node's heartbeat keeps its wall-clock period whatever the loop does, and stops
while the process is stopped -- which is how the launcher tells a stuck node from one waiting for input; the
launcher's monitor hears the heartbeats however busy another subscription is, and counts a node that answers
lockstep steps as alive.
"""

from __future__ import annotations

import os
import signal
import struct
import sys
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray

from auv_bringup.graph import NODE_NAMES
from auv_common import interface, qos

from conftest import PAPER_SCENARIO, PARAMS_FILE, ClientNode, node_command


def test_a_waiting_node_beats_at_its_period_falls_silent_when_stopped_and_beats_again_when_continued(
        processes, ros_node, tmp_path: Path):
    """All five nodes at once, each on its own (nothing to answer: each only waits for its inputs), then
    stopped by SIGINT or SIGTERM."""
    heard: dict[str, list[float]] = {node: [] for node in NODE_NAMES}

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            name = status.name.removeprefix(interface.HEARTBEAT_PREFIX)
            if status.name.startswith(interface.HEARTBEAT_PREFIX) and name in heard and status.message == "alive":
                heard[name].append(time.monotonic())

    ros_node.node.create_subscription(DiagnosticArray, interface.HEARTBEAT, on_diagnostics, qos.HEARTBEAT)
    overrides = {"recorder": [f"output:={tmp_path / 'bag.mcap'}"],
                 "guidance": ["waypoints:=[0.0, 0.0, 5.0, 100.0, 0.0, 5.0]"],
                 "simulator": ["startup_timeout:=600.0", "wait_for_start:=true"]}  # so that time never starts
    procs = {node: processes.start(node_command(node, *overrides.get(node, []))) for node in NODE_NAMES}
    assert ros_node.spin_until(lambda: all(len(times) >= 2 for times in heard.values()), 60.0), \
        {name: processes.output(proc) for name, proc in procs.items() if len(heard[name]) < 2}

    window = 2.0
    before = {name: len(times) for name, times in heard.items()}
    ros_node.spin_for(window)
    for name, times in heard.items():
        assert abs((len(times) - before[name]) - window / interface.HEARTBEAT_PERIOD) <= 1.5, name

    for proc in procs.values():
        os.killpg(proc.pid, signal.SIGSTOP)
    ros_node.spin_for(0.3)  # what was already on its way
    before = {name: len(times) for name, times in heard.items()}
    ros_node.spin_for(window)
    assert {name: len(times) for name, times in heard.items()} == before, "a stopped process must not beat"

    for proc in procs.values():
        os.killpg(proc.pid, signal.SIGCONT)
    assert ros_node.spin_until(lambda: all(len(heard[name]) > before[name] for name in heard), 10.0)
    assert all(proc.poll() is None for proc in procs.values())

    # idle on its executor (the EventsExecutor but for the recorder: auv_common.node_main), each node still
    # stops at once on SIGINT or SIGTERM, with exit 0
    for k, proc in enumerate(procs.values()):
        os.killpg(proc.pid, signal.SIGINT if k % 2 else signal.SIGTERM)
    codes = {name: proc.wait(timeout=15) for name, proc in procs.items()}
    assert codes == dict.fromkeys(procs, 0), {name: processes.output(procs[name]) for name in procs if codes[name]}


def test_the_launchers_progress_is_the_simulators_clock_moving_forward(domain_id, monkeypatch):
    """A repeated or older /clock is not progress (so it cannot hide a stalled loop), and an odometry -- a
    foreign publisher's, stamped ahead -- is none at all: it would move the run's end as the launcher sees it,
    and its bag check would ask for steps that never were."""
    from rclpy.serialization import serialize_message

    from auv_bringup.launch_monitor import Monitor
    from auv_common.messages import odometry_message

    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    monitor = Monitor()
    try:
        on_clock = monitor._stamper(interface.CLOCK)
        on_clock(clock_payload(40_000_000))
        moved = monitor.progress.progress_wall
        time.sleep(0.01)
        for t_ns in (20_000_000, 40_000_000, 0):  # older or the same: the loop has not moved
            on_clock(clock_payload(t_ns))
        state = [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        monitor._stamper(interface.ODOMETRY)(serialize_message(odometry_message(state, 140_000_000)))
        assert monitor.progress.progress_wall == moved and monitor.progress.time_s == 0.04
        on_clock(clock_payload(60_000_000))
        assert monitor.progress.progress_wall > moved and monitor.progress.time_s == 0.06
    finally:
        monitor.close()


def clock_payload(t_ns: int) -> bytes:
    """The CDR bytes of a /clock of ``t_ns``, as the raw subscription of the launcher gets them."""
    from rclpy.serialization import serialize_message

    from auv_common.messages import clock_message

    return serialize_message(clock_message(t_ns))


def odometry_payload(t_ns: int) -> bytes:
    """The CDR bytes of an odometry stamped ``t_ns``, as the raw subscription of the launcher gets them."""
    from rclpy.serialization import serialize_message

    from auv_common.messages import odometry_message

    return serialize_message(odometry_message([0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0], t_ns))


def test_the_launcher_reads_a_stamp_only_from_a_payload_that_holds_one():
    """launch_monitor.cdr_stamp: None for what a foreign or broken publisher may send, never an exception."""
    from auv_bringup.launch_monitor import cdr_stamp

    good = odometry_payload(1_234_567_890)
    assert cdr_stamp(good) == 1_234_567_890
    assert cdr_stamp(good[:12]) == 1_234_567_890  # the stamp is all it reads
    assert cdr_stamp(b"\x00\x00\x00\x00" + struct.pack(">iI", 3, 5)) == 3_000_000_005  # big-endian CDR
    malformed = {"empty": b"", "one byte": b"\x00", "the encapsulation header only": good[:4],
                 "a stamp cut short": good[:11], "another encapsulation (XCDR2)": b"\x00\x07" + good[2:],
                 "no encapsulation": b"\x01\x01" + good[2:],
                 "a nanosec of a second": good[:4] + struct.pack("<iI", 1, 1_000_000_000) + good[12:]}
    assert {case: cdr_stamp(data) for case, data in malformed.items()} == dict.fromkeys(malformed)


def test_a_malformed_clock_is_counted_and_ignored_by_the_launchers_monitor(domain_id, monkeypatch, ros_node):
    """Called directly and through the executor, from a publisher on the graph: no exception in the callback
    (it would end the launcher with a traceback), no progress, a count; a good /clock after it counts."""
    from rosgraph_msgs.msg import Clock

    from auv_bringup.launch_monitor import Monitor

    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    monitor = Monitor(answer_topics=[interface.CLOCK])  # /clock is followed for an external simulator
    try:
        on_clock = monitor._stamper(interface.CLOCK)
        for data in (b"", b"\x00\x01\x00\x00", b"\x00\x07" + bytes(60)):
            on_clock(data)
        p = monitor.progress
        assert p.malformed == {interface.CLOCK: 3} and not p.stamps and p.first_step_wall is None
        publisher = ros_node.node.create_publisher(Clock, interface.CLOCK, qos.CLOCK)
        assert ros_node.spin_until(lambda: publisher.get_subscription_count() >= 1, 30.0)
        publisher.publish(b"\x00\x01\x00\x00\x01\x02\x03\x04")  # raw: CDR, but shorter than a stamp
        deadline = time.monotonic() + 10.0
        while p.malformed[interface.CLOCK] < 4 and time.monotonic() < deadline:
            monitor.spin(0.05)
        assert p.malformed == {interface.CLOCK: 4} and p.time_s == 0.0
        publisher.publish(clock_payload(20_000_000))
        deadline = time.monotonic() + 10.0
        while p.time_s == 0.0 and time.monotonic() < deadline:
            monitor.spin(0.05)
        assert p.time_s == 0.02 and p.malformed == {interface.CLOCK: 4}
    finally:
        monitor.close()


def test_the_monitor_serves_every_subscription_while_others_are_never_empty(domain_id, monkeypatch, ros_node):
    """Issue 27's false "no heartbeat": a launcher short of CPU fell behind the 500 /clock ticks a second it then
    followed, and its executor -- handed a new timeout on every spin_once -- started a new wait each time and
    served only the first ready subscription, /clock, so that it took no heartbeat for 15 s while the graph ran.
    Here two topics the monitor follows (an external sonar's scans, an external guidance's setpoints) are flooded
    far beyond what their callbacks, slowed on purpose, can take: each is served, and every heartbeat comes
    through within a second."""
    from geometry_msgs.msg import TwistStamped
    from sensor_msgs.msg import LaserScan

    from auv_bringup.launch_monitor import Monitor
    from auv_common.messages import heartbeat_message

    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    monitor = Monitor(answer_topics=[interface.SONAR, interface.SETPOINT])
    try:
        served = {interface.SONAR: 0, interface.SETPOINT: 0}

        def slowed(topic: str):
            stamper = monitor._stamper(topic)

            def on_message(data: bytes) -> None:  # a launcher with a sliver of a core
                time.sleep(0.002)
                served[topic] += 1
                stamper(data)
            return on_message

        for subscription in list(monitor.node.subscriptions):
            if subscription.topic_name in served:
                subscription.callback = slowed(subscription.topic_name)
        floods = {topic: ros_node.node.create_publisher(kind, topic, qos.LOCKSTEP)
                  for topic, kind in ((interface.SONAR, LaserScan), (interface.SETPOINT, TwistStamped))}
        beats = ros_node.node.create_publisher(DiagnosticArray, interface.HEARTBEAT, qos.HEARTBEAT)
        assert ros_node.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in (*floods.values(), beats)),
                                   30.0)
        for publisher in floods.values():
            message = publisher.msg_type()
            for k in range(1500):  # 3 s of the slowed callback each: far more than the 2 s below take
                message.header.stamp.nanosec = k * 100_000
                publisher.publish(message)
        heard = []
        for k in range(4):
            beats.publish(heartbeat_message("guidance", time.time_ns(), ((interface.HEARTBEAT_ANSWERED, k),)))
            deadline = time.monotonic() + 1.0  # "within a second"
            while monitor.progress.stamps.get("guidance") != k and time.monotonic() < deadline:
                monitor.spin(0.05)
            heard.append(monitor.progress.stamps.get("guidance"))
        assert heard == list(range(4)), heard
        for _ in range(10):  # as supervise() spins it
            monitor.spin(0.05)
        assert all(count > 50 for count in served.values()), served  # both floods, not the first one alone
    finally:
        monitor.close()


def test_a_node_whose_step_the_loop_moves_past_is_alive_whatever_became_of_its_heartbeat(domain_id, monkeypatch):
    """In lockstep the simulator steps only on the controller's command, and past a guidance step only with its
    setpoint, past a scan step only with the scan: the simulator's time moving past such a step is the node's
    answer, a sign of life as good as its heartbeat. A recorder (no part of the loop) gets no such credit."""
    from auv_bringup.launch_monitor import Monitor

    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    step, period, scan = 20_000_000, 100_000_000, 500_000_000
    monitor = Monitor(answer_periods={"simulator": step, "controller": step, "guidance": period, "sonar": scan})
    try:
        since = time.monotonic() - 100.0  # every node silent since then
        names = ["simulator", "controller", "guidance", "sonar", "recorder"]
        monitor._on_heartbeat("simulator", {interface.HEARTBEAT_ANSWERED: str(420_000_000)})
        monitor._advance(440_000_000, time.monotonic())  # 0.42 -> 0.44 s: a step, no guidance step in between
        silent = {name for name in names if monitor.silent_node([name], since, 10.0)}
        assert silent == {"guidance", "sonar", "recorder"}
        monitor._advance(520_000_000, time.monotonic())  # past the guidance steps 0.5 s and the scan at 0.5 s
        assert monitor.silent_node(names[:4], since, 10.0) is None
        assert monitor.silent_node(["recorder"], since, 10.0)[0] == "recorder"
        monitor._advance(500_000_000, time.monotonic() + 50.0)  # time going back is no progress and no answer
        assert monitor.progress.time_s == 0.52
    finally:
        monitor.close()


# -- one graph to a domain (docs/design.md §10) -------------------------------------------------------------------

def paper_params(tmp_path: Path) -> dict:
    """The checked parameters of the paper's run, as auv-launch plans it (nothing is written)."""
    from auv_bringup.launch import _arguments
    from auv_bringup.launch_config import plan_run

    return plan_run(_arguments(["--scenario", str(PAPER_SCENARIO), "--params", str(PARAMS_FILE), "--bag",
                                str(tmp_path / "run.mcap")])).params


def test_each_topic_of_the_graph_names_its_own_publishers_and_an_external_node_may_publish_on_any(tmp_path):
    from auv_bringup.graph import MONITOR_NODE, expected_endpoints, node_endpoints, own_publishers

    params = paper_params(tmp_path)
    own = own_publishers(params)
    assert set(own) == set(expected_endpoints(params)) | {interface.START}  # every topic of the graph
    for topic, names in own.items():
        publishing = {node for node in NODE_NAMES if topic in node_endpoints(node, params).publishes}
        assert names == publishing | ({MONITOR_NODE} if topic == interface.START else set()), topic
    assert own[interface.ODOMETRY] == {"simulator"} and own[interface.SETPOINT] == {"guidance"}
    external = own_publishers(params, ["guidance"], view=True)
    assert all("guidance" in names for names in external.values())  # the user's node: anything of its own
    assert "viewer" in external[interface.HEARTBEAT] and "viewer" not in own[interface.HEARTBEAT]


def test_a_node_of_one_of_the_runs_names_without_the_runs_token_or_a_foreign_publisher_is_another_graph(
        domain_id, monkeypatch, ros_node, tmp_path):
    """The monitor's two signs of another graph: a heartbeat of one of the names it started that does not carry
    the run's token (another launcher's node, one run by hand), and a publisher on the graph's topics that is
    not the graph's there, or a second one of a name. The run's own heartbeat is progress; a reader is
    nobody's business."""
    from nav_msgs.msg import Odometry

    from auv_bringup.graph import own_publishers
    from auv_bringup.launch_monitor import Monitor

    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    own = own_publishers(paper_params(tmp_path))

    def monitor() -> Monitor:
        return Monitor(launch_id="1-ours", own_nodes=NODE_NAMES, own_publishers=own)

    ours = monitor()
    try:
        ours._on_heartbeat("simulator", {interface.HEARTBEAT_LAUNCH: "1-ours", interface.HEARTBEAT_ANSWERED: "20"})
        assert ours.foreign is None and "simulator" in ours.progress.heard
        ours._on_heartbeat("guidance", {interface.HEARTBEAT_LAUNCH: "2-theirs", "complete": "True"})
        assert ours.foreign == "a node 'guidance' that this run did not start is on it (another auv-launch run's)"
        assert "guidance" not in ours.progress.heard and not ours.progress.complete  # nothing of it is taken
    finally:
        ours.close()
    by_hand = monitor()
    try:
        by_hand._on_heartbeat("sonar", {interface.HEARTBEAT_ANSWERED: "0"})
        assert by_hand.foreign == "a node 'sonar' that this run did not start is on it (started by hand or by " \
                                  "another tool)"
    finally:
        by_hand.close()

    watching = monitor()
    try:
        ros_node.node.create_subscription(Odometry, interface.ODOMETRY, lambda msg: None, 10)  # a reader
        ros_node.spin_for(1.0)
        watching.spin(0.5)
        assert watching.look_for_another_graph() is None
        ros_node.node.create_publisher(Odometry, interface.ODOMETRY, 10)
        assert ros_node.spin_until(lambda: (watching.spin(0.05), watching.look_for_another_graph())[1], 30.0)
        assert watching.foreign == f"a node 'test_client' publishes {interface.ODOMETRY}"
    finally:
        watching.close()


def test_before_the_launcher_starts_a_node_any_publisher_on_its_topics_but_an_external_nodes_is_another_graph(
        domain_id, monkeypatch, tmp_path):
    """launch_monitor.look_before_start: none of the run's nodes is up, so a 'simulator' publishing odometry is
    another graph's (refused, exit 2, before a node of this run could join that graph and stop it) -- unless the
    user named it --external."""
    from nav_msgs.msg import Odometry

    from auv_bringup.graph import own_publishers
    from auv_bringup.launch_errors import EXIT_USAGE, LaunchError
    from auv_bringup.launch_monitor import Monitor, look_before_start

    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    own = own_publishers(paper_params(tmp_path), ["simulator"])
    other = ClientNode(domain_id, "simulator")
    other.node.create_publisher(Odometry, interface.ODOMETRY, 10)
    try:
        external = Monitor(launch_id="1-ours", own_nodes=set(NODE_NAMES) - {"simulator"}, own_publishers=own)
        try:
            look_before_start(external, ["simulator"], 2.0)  # the user's simulator, already up: let be
        finally:
            external.close()
        monitor = Monitor(launch_id="1-ours", own_nodes=NODE_NAMES, own_publishers=own)
        try:
            with pytest.raises(LaunchError) as refused:
                look_before_start(monitor, [], 30.0)
            assert refused.value.code == EXIT_USAGE
            assert f"is not free: a node 'simulator' publishes {interface.ODOMETRY}, before this run has started " \
                   "any; give each run a ROS_DOMAIN_ID of its own" in str(refused.value)
        finally:
            monitor.close()
    finally:
        other.close()


def test_a_second_graph_on_the_domain_is_refused_and_a_publisher_joining_a_run_stops_it(processes, ros_node,
                                                                                           tmp_path: Path):
    """Two graphs on one ROS domain take each other's messages: a mission that flies the other run's path, a
    simulator that seems to stop answering. A launcher started beside a running one refuses before time starts
    (exit 2, one line naming a node of the other), as a rule before it starts a node (launch_monitor.
    look_before_start); a publisher that joins a running graph's topics stops it (exit 1, one line naming it and
    the topic), and its bag stays readable up to then. Whichever sees the other first, neither run passes for a
    clean one."""
    from nav_msgs.msg import Odometry

    from auv_bringup.bag_reader import BagReader

    launch = [sys.executable, "-m", "auv_bringup.launch", "--scenario", str(PAPER_SCENARIO), "--params",
              str(PARAMS_FILE)]
    first = processes.start([*launch, "--method", "los_smc", "--bag", str(tmp_path / "first.mcap"), "--realtime",
                             "1", "--max-time", "600"], name="first")
    answered: list[int] = []

    def on_heartbeats(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == interface.HEARTBEAT_PREFIX + "simulator":
                answered.append(int(next((kv.value for kv in status.values
                                          if kv.key == interface.HEARTBEAT_ANSWERED), "-1")))

    ros_node.node.create_subscription(DiagnosticArray, interface.HEARTBEAT, on_heartbeats, qos.HEARTBEAT)
    assert ros_node.spin_until(lambda: bool(answered) and answered[-1] > 0, 120.0), processes.output(first)

    second = processes.start([*launch, "--method", "los_pid", "--bag", str(tmp_path / "second.mcap"),
                              "--max-time", "30"], name="second")
    while second.poll() is None and ros_node.spin_until(lambda: second.poll() is not None, 0.5) is False:
        pass
    lines = processes.output(second).strip().splitlines()
    assert second.returncode == 2 and len(lines) == 1, lines
    assert lines[0].startswith("auv-launch: ROS_DOMAIN_ID ") and " is not free: a node '" in lines[0] and (
        "that this run did not start is on it (another auv-launch run's)" in lines[0]
        or "before this run has started any" in lines[0]), lines[0]  # its heartbeat or its publisher, seen first

    if first.poll() is None:  # the second's nodes came and went unseen: a publisher of one's own joins instead
        publisher = ros_node.node.create_publisher(Odometry, interface.ODOMETRY, 10)
        assert ros_node.spin_until(lambda: (publisher.publish(Odometry()), first.poll() is not None)[1], 60.0), \
            processes.output(first)
    last = processes.output(first).strip().splitlines()[-1]
    assert first.returncode == 1, processes.output(first)
    assert " is no longer this run's alone at t = " in last and "publishes /auv/" in last or \
        "that this run did not start is on it" in last, last
    with BagReader(tmp_path / "first.mcap") as reader:
        assert sum(1 for _ in reader.messages([interface.ODOMETRY])) > 0
