"""The guidance's lockstep rules, ROS-free (docs/design.md §10): the port the ``guidance`` node drives.

:meth:`GuidancePort.initial` publishes the path (/auv/path, the waypoints, stamped 0). Every odometry whose
stamp falls on the guidance period T is a guidance step; others are ignored. A step is due a sonar scan when
its stamp reaches ``next_scan_ns`` (0 at first, then the multiple of the scan period -- read from the scans'
``scan_time`` -- that follows the scan last used); it waits for that scan and takes the newest one stamped in
[next_scan_ns, its stamp]. Steps that come while one waits queue behind it and are answered in stamp order;
beyond MAX_PENDING_STEPS the oldest is dropped and counted (``skipped_steps``). A rejected odometry or scan
is as if it had not come: it is counted and logged, and a step goes on waiting. When the head of the queue
has waited ``scan_timeout`` wall seconds it steps without its scan (``scan_timeouts``, an error line).

Each step emits /auv/setpoint stamped with the odometry's time, /auv/path_error, /auv/avoidance, for the LOS
law /auv/attitude_reference, and /diagnostics. Once the last waypoint is accepted it logs "mission complete",
emits it on /diagnostics and commands no more: later odometry is ignored.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

from auv_common import interface
from auv_common.fields import spec
from auv_common.interface import NANOSECONDS
from auv_common.port import ERROR, EXIT_INFEASIBLE, OK, WARN, Action, Emit, Log, Status, Stop
from auv_common.settings import ConfigurationError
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


# (ranges, angle_min, angle_increment, scan_time, pitched: the fan is the body's and pitches with it)
Scan = tuple[Sequence[float], float, float, float, bool]


class GuidancePort:
    """The guidance node's rules over :class:`~auv_guidance.guidance.Guidance`; ``now`` is wall-clock seconds."""

    def __init__(self, inputs: SonarInput, settings: GuidanceSettings, los: LosGains, mpc: MpcSettings,
                 avoidance: AvoidanceSettings, now: float, solver: BoxQpSolver | None = None) -> None:
        """The node's parameters in PARAMETER_GROUPS order (the core from :func:`configure`, ``solver`` its
        QP solver); ``now``: the wall-clock time the port is built."""
        self.inputs = inputs
        self.guidance = configure(inputs, settings, los, mpc, avoidance, solver=solver)
        self.uses_sonar = inputs.use_sonar  # the node subscribes to /auv/sonar only then
        self.period_ns = round(settings.period * NANOSECONDS)
        self.next_scan_ns: int | None = 0 if inputs.use_sonar else None
        self.scan_period_ns: int | None = None  # from the scans' scan_time, once one came
        # guidance steps waiting for their scan, in stamp order (one at most in lockstep), and the newest scans
        self.pending: deque[tuple[int, Sequence[float]]] = deque()
        self.pending_since = now  # wall time the head of the queue began to wait
        self.scans: deque[tuple[int, list[float], list[float], bool]] = deque(maxlen=MAX_PENDING_STEPS)
        # skipped_steps: guidance steps dropped from a full queue (never in lockstep, where the simulator waits for
        # the command; a replay or a real-time run whose scans fall MAX_PENDING_STEPS steps behind)
        self.counters = {"rejected_odometry": 0, "rejected_scans": 0, "scan_timeouts": 0, "skipped_steps": 0}
        self.step_ms = 0.0
        self.finished = False  # the avoidance was declared infeasible: the node answers no more
        self.answered_ns = -1  # the stamp of the last step (the heartbeat's)
        self.last_output: GuidanceOutput | None = None

    def initial(self) -> list[Action]:
        """What the node publishes once it is built: the path (latched), stamped 0."""
        return [Emit(interface.PATH, 0, self.guidance.path.waypoints)]

    # -- inputs -----------------------------------------------------------------------------------------
    def on_odometry(self, t_ns: int, state: Sequence[float] | Exception, now: float) -> list[Action]:
        """An odometry stamped ``t_ns``: a guidance step when it falls on the period (and the mission goes on)."""
        if t_ns % self.period_ns or self.guidance.path.complete or self.finished:
            return []
        if isinstance(state, Exception):
            self.counters["rejected_odometry"] += 1
            return [Log("warn", f"ignored odometry at t = {t_ns / NANOSECONDS:.2f} s: {state}", "rejected_odometry")]
        actions: list[Action] = []
        if len(self.pending) >= MAX_PENDING_STEPS:
            skipped, _ = self.pending.popleft()
            self.pending_since = now
            self.counters["skipped_steps"] += 1
            actions.append(Log("warn", f"skipped the guidance step of t = {skipped / NANOSECONDS:.2f} s: "
                                       f"{MAX_PENDING_STEPS} steps waited for their scan", "skipped_steps"))
        if not self.pending:
            self.pending_since = now
        self.pending.append((t_ns, state))
        return actions + self.try_step(now)

    def on_scan(self, t_ns: int, scan: Scan | Exception, now: float) -> list[Action]:
        """A sonar scan stamped ``t_ns`` (as :func:`auv_common.wire.port_input` gives it); without
        ``use_sonar`` the node reads no scans, and one handed in is ignored."""
        if not self.uses_sonar:
            return []
        if isinstance(scan, Exception):
            self.counters["rejected_scans"] += 1
            return [Log("warn", f"ignored sonar scan at t = {t_ns / NANOSECONDS:.2f} s: {scan}", "rejected_scans")]
        ranges, angle_min, increment, scan_time, pitched = scan
        angles = [angle_min + i * increment for i in range(len(ranges))]
        self.scans.append((t_ns, ranges, angles, pitched))
        self.scan_period_ns = max(1, round(scan_time * 1e6)) * 1000  # scan_time is float32
        return self.try_step(now)

    def on_watchdog(self, now: float) -> list[Action]:
        """Step the head of the queue without its scan once it has waited ``scan_timeout`` (wall)."""
        if not self.pending or now - self.pending_since <= self.inputs.scan_timeout:
            return []
        self.counters["scan_timeouts"] += 1
        t = self.pending[0][0] / NANOSECONDS
        return [Log("error", f"no sonar scan for t = {t:.2f} s within scan_timeout = {self.inputs.scan_timeout:g} s; "
                             f"stepping without it")] + self.try_step(now, force=True)

    # -- the step ---------------------------------------------------------------------------------------
    def try_step(self, now: float, force: bool = False) -> list[Action]:
        """Step the pending odometry in stamp order, each once it has the scan it is due (or none is due).

        A step is due a scan when its stamp reaches ``next_scan_ns``; it takes the newest scan stamped in
        [next_scan_ns, its stamp]. ``force`` (the scan timeout) steps the head of the queue without one."""
        actions: list[Action] = []
        while self.pending:
            t_ns, state = self.pending[0]
            scan = None
            if self.next_scan_ns is not None and t_ns >= self.next_scan_ns:
                fresh = [entry for entry in self.scans if self.next_scan_ns <= entry[0] <= t_ns]
                if not fresh and not force:
                    break  # wait for the scan that is due at this step
                if fresh:
                    scan_t, ranges, angles, pitched = fresh[-1]
                    scan = (ranges, angles, pitched)
                    self.next_scan_ns = (scan_t // self.scan_period_ns + 1) * self.scan_period_ns
            self.pending.popleft()
            self.pending_since, force = now, False
            started = time.perf_counter()
            out = self.guidance.step(state, scan, t_ns / NANOSECONDS)
            self.step_ms = (time.perf_counter() - started) * 1e3
            self.answered_ns, self.last_output = t_ns, out
            actions += self.step_actions(out, t_ns)
            if out.complete:
                self.pending.clear()
            reason = getattr(self.guidance.avoidance, "infeasible", None)
            if reason is not None and not self.finished:
                # the mission cannot go on safely as it stands: said in one line and ended (exit 5), never a silent
                # pass through an obstacle; this step's setpoint is out, no other follows
                self.finished = True
                self.pending.clear()
                actions += [Emit(interface.DIAGNOSTICS, t_ns, Status(interface.GUIDANCE_STATUS, reason, (
                    ("time", t_ns / NANOSECONDS), ("avoidance_infeasible", True)), ERROR)),
                            Stop(EXIT_INFEASIBLE, reason)]
                break
        return actions

    def heartbeat_values(self) -> tuple[tuple[str, object], ...]:
        """What the node's heartbeat carries (docs/design.md §10): the stamp of the last step, whether it completed
        the mission, and the progress the launcher shows (leg, legs, distance to go)."""
        out, path = self.last_output, self.guidance.path
        return ((interface.HEARTBEAT_ANSWERED, self.answered_ns), ("complete", path.complete),
                ("leg", out.leg if out is not None else 1), ("legs", len(path.legs)),
                ("distance_to_go", self.guidance.distance_to_go()))

    def step_actions(self, out: GuidanceOutput, t_ns: int) -> list[Action]:
        """What one step emits, stamped with its odometry's time."""
        if out.complete:
            return [Log("info", f"{interface.MISSION_COMPLETE} at t = {t_ns / NANOSECONDS:.2f} s"),
                    self.diagnostics(out, t_ns)]
        frame = interface.leg_frame(out.leg)
        e = out.errors
        actions: list[Action] = [
            Emit(interface.SETPOINT, t_ns, (out.surge_speed, out.pitch_rate, out.yaw_rate, out.pitch_rate_rate,
                                            out.yaw_rate_rate)),
            Emit(interface.PATH_ERROR, t_ns, (e.along_track, e.cross_track, e.vertical, e.pitch, e.yaw, frame)),
            Emit(interface.AVOIDANCE, t_ns, (out.cross_offset, out.vertical_offset, frame))]
        if self.guidance.settings.method == "los":
            los = out.los
            actions.append(Emit(interface.ATTITUDE_REFERENCE, t_ns, (
                los.pitch_reference, los.yaw_reference, los.pitch_reference_rate, los.yaw_reference_rate,
                out.path_pitch, out.path_yaw)))
        actions.append(self.diagnostics(out, t_ns))
        return actions

    def diagnostics(self, out: GuidanceOutput, t_ns: int) -> Emit:
        g = self.guidance
        counts = g.mpc.counts if g.mpc is not None else None
        degraded = any(self.counters.values()) or g.fallbacks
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
            ("distance_to_go", g.distance_to_go()),
            # which avoidance rule chose y_ed (auv-report judges the paper's claims only on its own), and the
            # predictive rule's speed, predicted clearance and infeasible scans (0 and inf for the paper's)
            ("avoidance_rule", g.avoidance.settings.rule),
            ("speed_factor", out.surge_speed / g.settings.surge_speed),
            ("predicted_clearance", g.avoidance.plan.clearance if getattr(g.avoidance, "plan", None) else math.inf),
            ("avoidance_infeasible_scans", getattr(g.avoidance, "infeasible_scans", 0)),
        ] + list(self.counters.items())
        message = interface.MISSION_COMPLETE if out.complete else "guiding"
        return Emit(interface.DIAGNOSTICS, t_ns, Status(interface.GUIDANCE_STATUS, message, tuple(values),
                                                        WARN if degraded else OK))

