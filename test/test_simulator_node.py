"""The simulator as a real process on an isolated domain (docs/design.md §10 lockstep)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.qos import HistoryPolicy, QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from auv_common import interface, qos
from auv_common.messages import joint_state_message, ns_from_stamp, state_from_odometry
from auv_model.state import Actuators
from auv_sim.simulation import Simulation, SimulationSettings

from conftest import node_command, node_statuses, params_file_error

STEP_NS = 20_000_000


def simulator_command(*overrides: str) -> list[str]:
    return node_command("simulator", *overrides)


class LockstepPeer:
    """The test's side of the loop: receives /clock and /auv/odom, sends /auv/actuators."""

    def __init__(self, ros_node) -> None:
        self.ros = ros_node
        self.odometry: list[Odometry] = []
        self.clock: list[int] = []
        node = ros_node.node
        # a deep queue, as the recorder's: in real time the simulator does not wait, and a test process that
        # falls behind by more than the writer's 100 messages must not lose any
        deep = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=qos.LOCKSTEP.reliability,
                          durability=qos.LOCKSTEP.durability)
        node.create_subscription(Odometry, interface.ODOMETRY, self.odometry.append, deep)
        self.diagnostics: list[DiagnosticArray] = []
        node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS, node_statuses(self.diagnostics),
                                 qos.DIAGNOSTICS)
        node.create_subscription(Clock, interface.CLOCK, lambda m: self.clock.append(ns_from_stamp(m.clock)),
                                 qos.CLOCK)
        self.publisher = node.create_publisher(JointState, interface.ACTUATORS, qos.LOCKSTEP)

    def wait_for(self, count: int, timeout: float = 20.0) -> None:
        assert self.ros.spin_until(lambda: len(self.odometry) >= count, timeout), \
            f"got {len(self.odometry)} odometry messages, expected {count}"

    def send(self, command: Actuators, t_ns: int) -> None:
        # a reliable writer delivers only to readers it has matched: wait for the simulator's subscription
        assert self.ros.spin_until(lambda: self.publisher.get_subscription_count() >= 1, 10.0)
        self.publisher.publish(joint_state_message(command.propeller_speed, command.stern_plane,
                                                   command.rudder, t_ns))


def commands(n: int) -> list[Actuators]:
    """A varied command sequence: propeller ramp, stern-plane and rudder sinusoids."""
    return [Actuators(60.0 + k, 0.2 * math.sin(0.3 * k), 0.3 * math.cos(0.2 * k)) for k in range(n)]


def test_simulator_steps_once_per_command_and_matches_the_pure_model(processes, ros_node):
    sim = processes.start(simulator_command("initial_position:=[1.0, 2.0, 3.0]", "initial_yaw:=0.5"))
    peer = LockstepPeer(ros_node)
    peer.wait_for(1)
    sequence = commands(60)
    for k, command in enumerate(sequence):
        assert ns_from_stamp(peer.odometry[k].header.stamp) == k * STEP_NS
        if k == 20:  # a non-finite command is rejected and does not take the step: time waits for a valid one
            peer.send(Actuators(float("nan"), 0.0, math.inf), k * STEP_NS)
            ros_node.spin_for(0.5)
            assert len(peer.odometry) == k + 1
        peer.send(command, k * STEP_NS)
        peer.wait_for(k + 2)
    peer.send(sequence[-1], 3 * STEP_NS)  # stale stamp: must not advance time
    ros_node.spin_for(0.5)
    assert len(peer.odometry) == len(sequence) + 1  # one step per command, nothing more
    assert sim.poll() is None
    counters = [{kv.key: kv.value for kv in d.status[0].values} for d in peer.diagnostics]
    assert counters and counters[-1]["rejected_commands"] == "1" and counters[-1]["stale_commands"] == "0"

    model = Simulation(SimulationSettings(initial_position=[1.0, 2.0, 3.0], initial_yaw=0.5))
    expected = [model.state]
    for command in sequence:
        expected.append(model.step(command))
    for msg, x in zip(peer.odometry, expected, strict=True):
        p = msg.pose.pose.position
        assert (p.x, p.y, p.z) == (x[0], x[1], x[2])  # bit for bit: the same kernel, CDR keeps float64
        assert np.allclose(state_from_odometry(msg), x, rtol=0.0, atol=1e-12)
        assert msg.header.frame_id == interface.WORLD_FRAME and msg.child_frame_id == interface.BODY_FRAME
    assert peer.clock[:len(sequence) + 1] == [k * STEP_NS for k in range(len(sequence) + 1)]


def test_simulator_exits_nonzero_when_no_command_arrives(processes, ros_node):
    sim = processes.start(simulator_command("command_timeout:=1.0"))
    peer = LockstepPeer(ros_node)
    peer.wait_for(1)
    started = time.monotonic()
    assert ros_node.spin_until(lambda: sim.poll() is not None, 10.0), "simulator kept waiting"
    assert sim.returncode == 1
    assert time.monotonic() - started < 5.0
    output = processes.output(sim)
    assert "no actuator command" in output and "command_timeout" in output


def test_simulator_that_cannot_start_says_what_it_lacked(processes):
    # nobody subscribes to its odometry or publishes a command, and it waits for a /auv/start never sent
    sim = processes.start(simulator_command("startup_timeout:=1.0", "wait_for_start:=true",
                                            "min_odometry_subscribers:=2"))
    assert sim.wait(timeout=20.0) == 1
    output = processes.output(sim)
    assert "not started within startup_timeout = 1 s" in output
    assert "/auv/start from the launcher" in output and "2 /auv/odom subscriber(s) (have 0)" in output
    assert "/auv/actuators publisher" in output and "/clock subscriber" not in output   # 0 needed, 0 missing


@pytest.mark.parametrize("content, named", [
    ("simulator:\n  ros__parameters:\n    vehicle:\n      mass: -3.0\n", "vehicle.mass"),
    ("simulator:\n  ros__parameters:\n    step_perod: 0.02\n", "step_perod"),
    ("simulator:\n  ros__parameters:\n    command_timeout: soon\n", "command_timeout"),
    ("simulator:\n  ros__parameters:\n    integration_step: 0.015\n", "integration_step"),
    ("simulator:\n  ros__parameters:\n    uncertainty_start: [0.0]\n", "uncertainty"),
    ("simulator:\n  ros__parameters:\n    initial_position: [1.0, 2.0\n", "params file"),
])
def test_simulator_rejects_an_invalid_params_file_naming_the_problem(processes, tmp_path, content, named):
    assert named in params_file_error(processes, tmp_path, "simulator", content)


def test_realtime_mode_paces_the_loop_and_holds_the_latest_command(processes, ros_node):
    processes.start(simulator_command("realtime_rate:=10.0"))
    peer = LockstepPeer(ros_node)
    peer.wait_for(1)
    peer.send(Actuators(140.0, 0.0, 0.0), 0)  # one command, any stamp: it is held until the next one
    started = time.monotonic()
    ros_node.spin_for(2.0)
    elapsed = time.monotonic() - started
    stamps = [ns_from_stamp(m.header.stamp) for m in peer.odometry]
    assert stamps == [k * STEP_NS for k in range(len(stamps))]  # every step published, in order
    simulated = stamps[-1] / 1e9
    assert 0.5 * 10.0 * elapsed < simulated <= 10.0 * elapsed + 0.5  # paced near 10× real time, never faster
    assert state_from_odometry(peer.odometry[-1])[5] > 0.3  # the held propeller command drives it forward
