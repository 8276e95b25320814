"""Liveness (issues 8, 27): every node's heartbeat keeps its wall-clock period whatever the loop does, and stops
while the process is stopped -- which is how the launcher tells a stuck node from one waiting for input; the
launcher's monitor hears the heartbeats however busy another subscription is, and counts a node that answers
lockstep steps as alive.
"""

from __future__ import annotations

import os
import signal
import struct
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray

from auv_bringup.graph import NODE_NAMES
from auv_common import interface, qos

from conftest import node_command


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
            deadline = time.monotonic() + 0.5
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
