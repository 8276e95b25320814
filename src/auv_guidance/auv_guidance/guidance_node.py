"""The ``guidance`` node: waypoints, LOS or MPC kinematic law, real-time obstacle penalty (docs/design.md §3–§5).

Event-driven on /auv/odom: every odometry whose stamp falls on the guidance period T (0.1 s, every
fifth 0.02 s step) is a guidance step. When a sonar scan is due at that step (the sonar scans at 0, 0.5,
1.0 s …; the period is read from the scans' ``scan_time``), the step waits for the scan, so lockstep
runs are deterministic; steps that come while one waits queue behind it and are answered in order (up to
MAX_PENDING_STEPS of them: a replay faster than real time sends odometry ahead of its scans). Each step
publishes /auv/setpoint stamped with the odometry's time, plus /auv/path_error, /auv/avoidance,
/diagnostics and, for the LOS law, /auv/attitude_reference (the PID baseline's input). When the last
waypoint is accepted it announces "mission complete" on /diagnostics and stops commanding.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, PoseStamped, TwistStamped
from nav_msgs.msg import Odometry, Path
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState, LaserScan

from auv_common import interface, qos
from auv_common.fields import spec
from auv_common.interface import NANOSECONDS
from auv_common.messages import (
    MessageError,
    attitude_reference_message,
    avoidance_message,
    diagnostics_message,
    ns_from_stamp,
    path_error_message,
    path_message,
    ranges_from_laser_scan,
    setpoint_message,
    state_from_odometry,
)
from auv_common.node_main import main_for
from auv_common.parameters import ConfigurationError, declare_dataclasses
from auv_guidance.avoidance import AvoidanceSettings
from auv_guidance.guidance import Guidance, GuidanceOutput, GuidanceSettings
from auv_guidance.los import LosGains
from auv_guidance.mpc import BoxQpSolver, MpcSettings


@dataclass(frozen=True)
class SonarInput:
    """How the node uses the sonar."""

    use_sonar: bool = spec(True, "", "", "wait for and use /auv/sonar scans (false: no obstacle avoidance)")
    scan_timeout: float = spec(5.0, "", "s (wall)", "longest wait for a due scan before stepping without it",
                               minimum=0.01, maximum=3600.0)


MAX_PENDING_STEPS = 5  # guidance steps that may wait for their scans at once; beyond, the oldest is skipped

# the node's parameters: (dataclass, name prefix), declared in this order; configure() builds the node's
# core from them -- auv-launch runs both before it starts the node
PARAMETER_GROUPS = ((SonarInput, ""), (GuidanceSettings, ""), (LosGains, "los."), (MpcSettings, "mpc."),
                    (AvoidanceSettings, "avoidance."))


def configure(inputs: SonarInput, settings: GuidanceSettings, los: LosGains, mpc: MpcSettings,
              avoidance: AvoidanceSettings, solver: BoxQpSolver | None = None) -> Guidance:
    """The guidance core from the node's parameters (no rclpy); ConfigurationError when they do not fit.
    ``solver``: the MPC's QP solver, DAQP unless a test hands in another."""
    try:
        return Guidance(settings, los, mpc, avoidance, solver=solver)
    except ValueError as exc:
        raise ConfigurationError(str(exc)) from None


class GuidanceNode(Node):
    """rclpy wrapper around :class:`auv_guidance.guidance.Guidance`."""

    def __init__(self, solver: BoxQpSolver | None = None) -> None:
        super().__init__("guidance")
        parameters = declare_dataclasses(self, *PARAMETER_GROUPS)
        self.inputs, settings = parameters[:2]
        self.guidance = guidance = configure(*parameters, solver=solver)
        self.period_ns = round(settings.period * NANOSECONDS)
        self.next_scan_ns = 0 if self.inputs.use_sonar else None
        # guidance steps waiting for their scan, in stamp order (one at most in lockstep), and the newest scans
        self.pending: deque[tuple[int, tuple[float, ...]]] = deque()
        self.pending_since = 0.0  # wall time the head of the queue began to wait
        self.scans: deque[tuple[int, list[float], list[float]]] = deque(maxlen=MAX_PENDING_STEPS)
        # skipped_steps: guidance steps dropped from a full queue (never in lockstep, where the simulator waits for
        # the command; a replay or a real-time run whose scans fall MAX_PENDING_STEPS steps behind)
        self.counters = {"rejected_odometry": 0, "rejected_scans": 0, "scan_timeouts": 0, "skipped_steps": 0}
        self.step_ms = 0.0

        self.setpoint_pub = self.create_publisher(TwistStamped, interface.SETPOINT, qos.LOCKSTEP)
        self.error_pub = self.create_publisher(PoseStamped, interface.PATH_ERROR, qos.LOCKSTEP)
        self.avoidance_pub = self.create_publisher(PointStamped, interface.AVOIDANCE, qos.LOCKSTEP)
        self.reference_pub = self.create_publisher(JointState, interface.ATTITUDE_REFERENCE, qos.LOCKSTEP)
        self.diag_pub = self.create_publisher(DiagnosticArray, interface.DIAGNOSTICS, qos.DIAGNOSTICS)
        self.path_pub = self.create_publisher(Path, interface.PATH, qos.LATCHED)
        self.create_subscription(Odometry, interface.ODOMETRY, self.on_odometry, qos.LOCKSTEP)
        if self.inputs.use_sonar:
            self.create_subscription(LaserScan, interface.SONAR, self.on_scan, qos.LOCKSTEP)
        self.create_timer(0.1, self.on_watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.path_pub.publish(path_message(guidance.path.waypoints, 0))
        self.get_logger().info(f"guidance ready: {settings.method.upper()}, {len(guidance.path.legs)} legs, "
                               f"T = {settings.period:g} s, sonar {'on' if self.inputs.use_sonar else 'off'}")

    # -- inputs -----------------------------------------------------------------------------------------
    def on_odometry(self, msg: Odometry) -> None:
        t_ns = ns_from_stamp(msg.header.stamp)
        if t_ns % self.period_ns or self.guidance.path.complete:
            return
        try:
            state = state_from_odometry(msg)
        except MessageError as exc:
            self.counters["rejected_odometry"] += 1
            self.get_logger().warn(f"ignored odometry at t = {t_ns / NANOSECONDS:.2f} s: {exc}",
                                   throttle_duration_sec=1.0)
            return
        if len(self.pending) >= MAX_PENDING_STEPS:
            skipped, _ = self.pending.popleft()
            self.pending_since = time.monotonic()
            self.counters["skipped_steps"] += 1
            self.get_logger().warn(f"skipped the guidance step of t = {skipped / NANOSECONDS:.2f} s: "
                                   f"{MAX_PENDING_STEPS} steps waited for their scan", throttle_duration_sec=1.0)
        if not self.pending:
            self.pending_since = time.monotonic()
        self.pending.append((t_ns, state))
        self.try_step()

    def on_scan(self, msg: LaserScan) -> None:
        t_ns = ns_from_stamp(msg.header.stamp)
        try:
            ranges, angle_min, increment, scan_time = ranges_from_laser_scan(msg)
        except MessageError as exc:
            self.counters["rejected_scans"] += 1
            self.get_logger().warn(f"ignored sonar scan at t = {t_ns / NANOSECONDS:.2f} s: {exc}",
                                   throttle_duration_sec=1.0)
            return
        angles = [angle_min + i * increment for i in range(len(ranges))]
        self.scans.append((t_ns, ranges, angles))
        self.scan_period_ns = max(1, round(scan_time * 1e6)) * 1000  # scan_time is float32
        self.try_step()

    def on_watchdog(self) -> None:
        if self.pending and time.monotonic() - self.pending_since > self.inputs.scan_timeout:
            self.counters["scan_timeouts"] += 1
            self.get_logger().error(f"no sonar scan for t = {self.pending[0] / NANOSECONDS:.2f} s within "
                                    f"scan_timeout = {self.inputs.scan_timeout:g} s; stepping without it")
            self.try_step(force=True)

    # -- the step ---------------------------------------------------------------------------------------
    def try_step(self, force: bool = False) -> None:
        """Step the pending odometry in stamp order, each once it has the scan it is due (or none is due).

        A step is due a scan when its stamp reaches ``next_scan_ns``; it takes the newest scan stamped in
        [next_scan_ns, its stamp]. ``force`` (the scan timeout) steps the head of the queue without one."""
        while self.pending:
            t_ns, state = self.pending[0]
            scan = None
            if self.next_scan_ns is not None and t_ns >= self.next_scan_ns:
                fresh = [entry for entry in self.scans if self.next_scan_ns <= entry[0] <= t_ns]
                if not fresh and not force:
                    return  # wait for the scan that is due at this step
                if fresh:
                    scan_t, ranges, angles = fresh[-1]
                    scan = (ranges, angles)
                    self.next_scan_ns = (scan_t // self.scan_period_ns + 1) * self.scan_period_ns
            self.pending.popleft()
            self.pending_since, force = time.monotonic(), False
            started = time.perf_counter()
            out = self.guidance.step(state, scan)
            self.step_ms = (time.perf_counter() - started) * 1e3
            self.publish(out, t_ns)
            if out.complete:
                self.pending.clear()

    def publish(self, out: GuidanceOutput, t_ns: int) -> None:
        if out.complete:
            self.get_logger().info(f"{interface.MISSION_COMPLETE} at t = {t_ns / NANOSECONDS:.2f} s")
            self.publish_diagnostics(out, t_ns)
            return
        self.setpoint_pub.publish(setpoint_message(out.surge_speed, out.pitch_rate, out.yaw_rate,
                                                   out.pitch_rate_rate, out.yaw_rate_rate, t_ns))
        frame = f"leg_{out.leg}"
        e = out.errors
        self.error_pub.publish(path_error_message(e.along_track, e.cross_track, e.vertical, e.pitch, e.yaw, t_ns,
                                                  frame))
        self.avoidance_pub.publish(avoidance_message(out.cross_offset, out.vertical_offset, t_ns, frame))
        if self.guidance.settings.method == "los":
            los = out.los
            self.reference_pub.publish(attitude_reference_message(
                los.pitch_reference, los.yaw_reference, los.pitch_reference_rate, los.yaw_reference_rate,
                out.path_pitch, out.path_yaw, t_ns))
        self.publish_diagnostics(out, t_ns)

    def publish_diagnostics(self, out: GuidanceOutput, t_ns: int) -> None:
        g = self.guidance
        counts = g.mpc.counts if g.mpc is not None else None
        degraded = any(self.counters.values()) or g.fallbacks
        level = DiagnosticStatus.WARN if degraded else DiagnosticStatus.OK
        values = [
            ("time", t_ns / NANOSECONDS), ("leg", out.leg), ("legs", len(g.path.legs)),
            ("complete", out.complete), ("step_ms", self.step_ms), ("method", g.settings.method),
            ("qp_status", out.qp_status), ("stability_value", out.stability_value),
            ("multiplier", out.multiplier), ("qp_solves", out.qp_solves),
            ("stability_inactive_steps", counts.inactive if counts else 0),
            ("stability_exact_steps", counts.exact if counts else 0),
            ("stability_capped_steps", counts.capped if counts else 0),
            ("stability_constraint_max", counts.maximum if counts and math.isfinite(counts.maximum) else 0.0),
            ("qp_failures", g.fallbacks), ("cross_offset", out.cross_offset),
            ("avoidance_latched", g.avoidance.latched), ("obstacles_remembered", g.avoidance.remembered),
            ("safe_distance", g.avoidance.settings.safe_distance),  # y_es: what auv-report judges clearance by
            # the MPC's bounds on q_d, r_d (what auv-report draws); 0 for the LOS law, which has none
            ("max_pitch_rate", g.mpc.settings.max_pitch_rate if g.mpc is not None else 0.0),
            ("max_yaw_rate", g.mpc.settings.max_yaw_rate if g.mpc is not None else 0.0),
            ("distance_to_go", float(_distance_to_go(g, out))),
        ] + list(self.counters.items())
        message = interface.MISSION_COMPLETE if out.complete else "guiding"
        self.diag_pub.publish(diagnostics_message(t_ns, interface.GUIDANCE_STATUS, message, values, level))


def _distance_to_go(guidance: Guidance, out: GuidanceOutput) -> float:
    """Along the remaining legs, from the vehicle's along-track position on the active one."""
    path = guidance.path
    if out.complete:
        return 0.0
    remaining = sum(leg.length for leg in path.legs[path.active + 1:])
    return max(0.0, path.leg.length - out.errors.along_track) + remaining


def main() -> None:
    main_for("guidance", GuidanceNode)


if __name__ == "__main__":
    main()
