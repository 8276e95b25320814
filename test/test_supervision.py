"""Liveness (issue 8): every node's heartbeat keeps its wall-clock period whatever the loop does, and stops
while the process is stopped -- which is how the launcher tells a stuck node from one waiting for input.
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray

from auv_common import interface, qos
from conftest import node_command

NODES = [("auv_sim", "simulator"), ("auv_sonar", "sonar"), ("auv_guidance", "guidance"),
         ("auv_control", "controller"), ("auv_bringup", "recorder")]


def test_a_waiting_node_beats_at_its_period_falls_silent_when_stopped_and_beats_again_when_continued(
        processes, ros_node, tmp_path: Path):
    """All five nodes at once, each on its own (nothing to answer: each only waits for its inputs)."""
    heard: dict[str, list[float]] = {executable: [] for _, executable in NODES}

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            name = status.name.removeprefix(interface.HEARTBEAT_PREFIX)
            if status.name.startswith(interface.HEARTBEAT_PREFIX) and name in heard and status.message == "alive":
                heard[name].append(time.monotonic())

    ros_node.node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS, on_diagnostics, qos.DIAGNOSTICS)
    overrides = {"recorder": [f"output:={tmp_path / 'bag.mcap'}"],
                 "guidance": ["waypoints:=[0.0, 0.0, 5.0, 100.0, 0.0, 5.0]"],
                 "simulator": ["startup_timeout:=600.0", "wait_for_start:=true"]}  # so that time never starts
    procs = {executable: processes.start(node_command(package, executable, *overrides.get(executable, [])))
             for package, executable in NODES}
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


def test_the_launchers_progress_is_time_moving_forward_not_any_odometry(domain_id, monkeypatch):
    """A foreign or repeated odometry stamp is not progress (so it cannot hide a stalled loop)."""
    from rclpy.serialization import serialize_message

    from auv_bringup.launch import Monitor
    from auv_common.messages import odometry_message

    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    monitor = Monitor()
    try:
        on_odometry = monitor._stamper(interface.ODOMETRY)
        state = [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        on_odometry(serialize_message(odometry_message(state, 40_000_000)))
        moved = monitor.progress.progress_wall
        time.sleep(0.01)
        for t_ns in (20_000_000, 40_000_000, 0):  # older or the same: the loop has not moved
            on_odometry(serialize_message(odometry_message(state, t_ns)))
        assert monitor.progress.progress_wall == moved and monitor.progress.time_s == 0.04
        on_odometry(serialize_message(odometry_message(state, 60_000_000)))
        assert monitor.progress.progress_wall > moved and monitor.progress.time_s == 0.06
    finally:
        monitor.close()
