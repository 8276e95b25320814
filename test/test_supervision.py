"""Liveness (issue 8): every node's heartbeat keeps its wall-clock period whatever the loop does, and stops
while the process is stopped -- which is how the launcher tells a stuck node from one waiting for input.
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray

from auv_common import interface, qos
from conftest import node_command

NODES = [("auv_sim", "simulator"), ("auv_sonar", "sonar"), ("auv_guidance", "guidance"),
         ("auv_control", "controller"), ("auv_bringup", "recorder")]


@pytest.mark.parametrize("package, executable", NODES)
def test_a_waiting_node_beats_at_its_period_falls_silent_when_stopped_and_beats_again_when_continued(
        processes, ros_node, tmp_path: Path, package: str, executable: str):
    heard: list[float] = []

    def on_diagnostics(msg: DiagnosticArray) -> None:
        heard.extend(time.monotonic() for status in msg.status
                     if status.name == interface.HEARTBEAT_PREFIX + executable and status.message == "alive")

    ros_node.node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS, on_diagnostics, qos.DIAGNOSTICS)
    overrides = {"recorder": [f"output:={tmp_path / 'bag.mcap'}"],
                 "guidance": ["waypoints:=[0.0, 0.0, 5.0, 100.0, 0.0, 5.0]"],
                 "simulator": ["startup_timeout:=600.0"]}.get(executable, [])  # it waits for peers meanwhile
    proc = processes.start(node_command(package, executable, *overrides))
    assert ros_node.spin_until(lambda: len(heard) >= 2, 30.0), processes.output(proc)

    window = 2.0  # nothing to answer: the node waits for its inputs, and beats all the same
    before = len(heard)
    ros_node.spin_for(window)
    assert abs((len(heard) - before) - window / interface.HEARTBEAT_PERIOD) <= 1.5

    os.killpg(proc.pid, signal.SIGSTOP)
    ros_node.spin_for(0.3)  # what was already on its way
    before = len(heard)
    ros_node.spin_for(window)
    assert len(heard) == before, "a stopped process must not beat"

    os.killpg(proc.pid, signal.SIGCONT)
    assert ros_node.spin_until(lambda: len(heard) > before, 5.0)
    assert proc.poll() is None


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
