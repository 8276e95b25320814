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
                 "guidance": ["waypoints:=[0.0, 0.0, 5.0, 100.0, 0.0, 5.0]"]}.get(executable, [])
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
