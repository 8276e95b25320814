"""The guidance as a real process: lockstep answers stamped with the odometry's time (docs/design.md §10)."""

from __future__ import annotations

import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped, TwistStamped
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import JointState, LaserScan

from auv_common import interface, qos
from auv_common.messages import laser_scan_message, ns_from_stamp, odometry_message
from auv_guidance.guidance import Guidance, GuidanceSettings

from conftest import node_command, node_statuses

STEP_NS = 20_000_000
WAYPOINTS = "waypoints:=[0.0, 0.0, 5.0, 100.0, 0.0, 5.0, 100.0, 100.0, 5.0]"


def guidance_command(*overrides: str) -> list[str]:
    return node_command("guidance", WAYPOINTS, *overrides)


class Peer:
    def __init__(self, ros_node) -> None:
        self.ros = ros_node
        node = ros_node.node
        self.setpoints: list[TwistStamped] = []
        self.errors: list[PoseStamped] = []
        self.avoidance: list[PointStamped] = []
        self.references: list[JointState] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.paths: list[Path] = []
        self.setpoint_sub = node.create_subscription(TwistStamped, interface.SETPOINT, self.setpoints.append,
                                                     qos.LOCKSTEP)
        node.create_subscription(PoseStamped, interface.PATH_ERROR, self.errors.append, qos.LOCKSTEP)
        node.create_subscription(PointStamped, interface.AVOIDANCE, self.avoidance.append, qos.LOCKSTEP)
        node.create_subscription(JointState, interface.ATTITUDE_REFERENCE, self.references.append, qos.LOCKSTEP)
        self.diagnostics_sub = node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS,
                                                        node_statuses(self.diagnostics), qos.DIAGNOSTICS)
        node.create_subscription(Path, interface.PATH, self.paths.append, qos.LATCHED)
        self.odom = node.create_publisher(Odometry, interface.ODOMETRY, qos.LOCKSTEP)
        self.scan = node.create_publisher(LaserScan, interface.SONAR, qos.LOCKSTEP)

    def wait_matched(self, scans: bool = True) -> None:
        """Both directions matched before anything is sent: a reliable writer only serves matched readers."""
        assert self.ros.spin_until(lambda: self.odom.get_subscription_count() >= 1
                                   and (not scans or self.scan.get_subscription_count() >= 1)
                                   and self.setpoint_sub.get_publisher_count() >= 1
                                   and self.diagnostics_sub.get_publisher_count() >= 1, 20.0)
        self.ros.spin_for(0.2)

    def send_scan(self, t_ns: int, ranges) -> None:
        self.scan.publish(laser_scan_message(ranges, t_ns, math.radians(3.0), 0.1, 100.0, 0.5))


def state_at(k: int) -> list[float]:
    """A vehicle 3 m right of the first leg, heading north at 1 m/s."""
    return [5.0 + 0.02 * k, 3.0, 5.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]


@pytest.mark.parametrize("method", ["mpc", "los"])
def test_guidance_answers_each_due_odometry_with_a_setpoint_stamped_the_same_time(processes, ros_node, method):
    proc = processes.start(guidance_command(f"method:={method}"))
    peer = Peer(ros_node)
    peer.wait_matched()
    clear = [math.inf] * 61
    for k in range(0, 51):  # 1 s of 0.02 s odometry; scans due at 0 and 0.5 s
        t_ns = k * STEP_NS
        peer.odom.publish(odometry_message(state_at(k), t_ns))
        if k % 25 == 0:
            if k == 25:  # the step at 0.5 s waits for its scan
                assert ros_node.spin_until(lambda: len(peer.setpoints) >= 5, 20.0)
                ros_node.spin_for(0.1)
                assert len(peer.setpoints) == 5, "stepped before the due scan arrived"
            peer.send_scan(t_ns, clear)
        ros_node.spin_for(0.004)
    assert ros_node.spin_until(lambda: len(peer.setpoints) >= 11, 20.0), (
        f"{[ns_from_stamp(m.header.stamp) // STEP_NS for m in peer.setpoints]} steps answered, "
        f"guidance {'running' if proc.poll() is None else f'exited {proc.returncode}'}:\n{processes.output(proc)}")
    ros_node.spin_for(0.2)
    stamps = [ns_from_stamp(m.header.stamp) for m in peer.setpoints]
    assert stamps == [k * 5 * STEP_NS for k in range(11)]  # every fifth odometry, T = 0.1 s

    reference = Guidance(GuidanceSettings(method=method, waypoints=[0, 0, 5, 100, 0, 5, 100, 100, 5]))
    for k, msg in zip(range(0, 51, 5), peer.setpoints, strict=True):
        out = reference.step(state_at(k), ([math.inf] * 61, [0.0] * 61) if k % 25 == 0 else None)
        assert msg.twist.linear.x == 1.0
        assert msg.twist.angular.y == pytest.approx(out.pitch_rate, abs=1e-12)
        assert msg.twist.angular.z == pytest.approx(out.yaw_rate, abs=1e-12)
        assert (msg.twist.linear.y, msg.twist.linear.z) == pytest.approx((out.pitch_rate_rate, out.yaw_rate_rate),
                                                                         abs=1e-12)
    assert peer.setpoints[0].twist.angular.z < 0.0  # right of the path: turn to port
    assert [m.pose.position.y for m in peer.errors[:1]] == pytest.approx([3.0])
    assert peer.errors[0].header.frame_id == "leg_1"
    assert len(peer.avoidance) == 11
    assert (len(peer.references) == 11) == (method == "los")
    assert peer.paths and len(peer.paths[0].poses) == 3
    keys = {kv.key: kv.value for kv in peer.diagnostics[-1].status[0].values}
    assert keys["leg"] == "1" and keys["method"] == method and "step_ms" in keys
    assert proc.poll() is None


def test_guidance_inside_the_last_acceptance_sphere_announces_mission_complete_and_sends_no_setpoint(
        processes, ros_node):
    processes.start(guidance_command("use_sonar:=false"))
    peer = Peer(ros_node)
    peer.wait_matched(scans=False)
    near_end = [100.0, 95.0, 5.0, 0.0, math.pi / 2, 1.0, 0.0, 0.0, 0.0, 0.0]  # inside the last sphere
    for k in range(0, 11, 5):
        peer.odom.publish(odometry_message(near_end, k * STEP_NS))
        ros_node.spin_for(0.05)
    assert ros_node.spin_until(lambda: any(d.status[0].message == "mission complete" for d in peer.diagnostics), 10.0)
    assert peer.setpoints == []


def test_guidance_reports_its_safe_distance_on_diagnostics(processes, ros_node):
    """auv-report judges clearance by the safe distance the run had: the bag must hold it (issue 12)."""
    processes.start(guidance_command("use_sonar:=false", "avoidance.safe_distance:=3.5"))
    peer = Peer(ros_node)
    peer.wait_matched(scans=False)
    peer.odom.publish(odometry_message(state_at(0), 0))
    assert ros_node.spin_until(lambda: peer.diagnostics, 10.0)
    assert {kv.key: kv.value for kv in peer.diagnostics[-1].status[0].values}["safe_distance"] == "3.5"


def test_guidance_rejects_too_few_waypoints(processes, tmp_path):
    proc = processes.start(node_command("guidance", "waypoints:=[1.0, 2.0, 3.0]"))
    assert proc.wait(timeout=30) == 2
    assert "waypoints" in processes.output(proc)


def test_non_finite_odometry_and_scans_are_rejected_and_the_step_waits_for_valid_ones(processes, ros_node):
    proc = processes.start(guidance_command("method:=mpc"))
    peer = Peer(ros_node)
    peer.wait_matched()
    nan, clear = math.nan, [math.inf] * 61
    bad_scans = [laser_scan_message([nan] + clear[1:], 0, math.radians(3.0), 0.1, 100.0, 0.5),
                 laser_scan_message(clear, 0, math.nan, 0.1, 100.0, 0.5),   # angle_increment
                 laser_scan_message(clear, 0, math.radians(3.0), 0.1, 100.0, math.nan),  # scan_time
                 laser_scan_message(clear, 0, math.radians(3.0), 0.1, 100.0, math.inf),
                 laser_scan_message(clear, 0, math.radians(3.0), 0.1, 100.0, 1e30)]  # would stop the waits
    peer.odom.publish(odometry_message([nan] + state_at(0)[1:], 0))
    peer.odom.publish(odometry_message(state_at(0)[:5] + [math.inf] + state_at(0)[6:], 0))
    for scan in bad_scans:
        peer.scan.publish(scan)
    ros_node.spin_for(0.5)
    assert peer.setpoints == [] and proc.poll() is None  # nothing valid yet: no step, no crash
    peer.odom.publish(odometry_message(state_at(0), 0))
    ros_node.spin_for(0.3)
    assert peer.setpoints == [], "stepped on a rejected scan"
    peer.send_scan(0, clear)
    assert ros_node.spin_until(lambda: len(peer.setpoints) == 1, 10.0)
    expected = Guidance(GuidanceSettings(method="mpc", waypoints=[0, 0, 5, 100, 0, 5, 100, 100, 5])).step(
        state_at(0), (clear, [0.0] * 61))
    assert peer.setpoints[0].twist.angular.z == pytest.approx(expected.yaw_rate, abs=1e-12)
    assert ros_node.spin_until(lambda: any(
        {kv.key: kv.value for kv in d.status[0].values}.get("rejected_scans") == "5" for d in peer.diagnostics), 5.0)
    keys = {kv.key: kv.value for kv in peer.diagnostics[-1].status[0].values}
    assert (keys["rejected_odometry"], keys["rejected_scans"]) == ("2", "5")
    assert proc.poll() is None


def test_steps_that_come_while_one_waits_for_its_scan_queue_in_order_and_a_full_queue_skips_the_oldest(
        processes, ros_node):
    """Never in lockstep; a replay faster than real time sends odometry ahead of its scans: every step is
    answered in order once the scan comes, and beyond MAX_PENDING_STEPS the oldest is dropped and counted."""
    from auv_guidance.guidance_node import MAX_PENDING_STEPS

    processes.start(guidance_command("method:=los"))
    peer = Peer(ros_node)
    peer.wait_matched()
    steps = [5 * k for k in range(MAX_PENDING_STEPS + 1)]  # t = 0, 0.1, … 0.5 s: the first waits for scan 0
    for k in steps:
        peer.odom.publish(odometry_message(state_at(k), k * STEP_NS))
    ros_node.spin_for(0.5)
    assert peer.setpoints == []
    peer.send_scan(0, [math.inf] * 61)  # answers every queued step up to t = 0.5 s, which waits for scan 0.5
    assert ros_node.spin_until(lambda: len(peer.setpoints) == MAX_PENDING_STEPS - 1, 10.0)
    peer.send_scan(steps[-1] * STEP_NS, [math.inf] * 61)  # the scan of t = 0.5 s
    assert ros_node.spin_until(lambda: len(peer.setpoints) == MAX_PENDING_STEPS, 10.0)
    assert [ns_from_stamp(m.header.stamp) for m in peer.setpoints] == [k * STEP_NS for k in steps[1:]]
    assert ros_node.spin_until(lambda: any(ns_from_stamp(d.header.stamp) == steps[-1] * STEP_NS
                                           for d in peer.diagnostics), 5.0)
    status = [d for d in peer.diagnostics if ns_from_stamp(d.header.stamp) == steps[-1] * STEP_NS][-1].status[0]
    assert {kv.key: kv.value for kv in status.values}["skipped_steps"] == "1"
