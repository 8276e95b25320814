"""The guidance's lockstep rules through its port, in process, without ROS (docs/design.md §10, issue 15).

The settings are the launcher's (config/params.yaml + a small scenario, as auv_bringup.direct.node_settings
builds them); ``now`` (wall-clock seconds) is driven by the tests. A step's emitted values are held against a
fresh guidance core stepped with the state and the scan the rule says the step must take.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest

from auv_bringup.direct import node_settings
from auv_bringup.scenario import parse_scenario
from auv_common import interface
from auv_common.interface import NANOSECONDS
from auv_common.port import OK, WARN, Emit, Log, Status, emitted
from auv_guidance.guidance import Guidance
from auv_guidance.guidance_port import MAX_PENDING_STEPS, GuidancePort, configure

from conftest import PARAMS_FILE, paper_rule
from faults import daqp_failing

WAYPOINTS = [[0.0, 0.0, 5.0], [100.0, 0.0, 5.0], [100.0, 100.0, 5.0]]
MISSION = {"name": "port", "surge_speed": 1.0, "acceptance_radius": 10.0, "safe_distance": 2.0, "max_time": 10.0,
           "start": {"position": [5.0, 3.0, 5.0], "pitch": 0.0, "yaw": 0.0}, "waypoints": WAYPOINTS,
           "obstacles": []}
METHODS = {"mpc": "mpc_smc", "los": "los_smc"}


class RejectedInput(ValueError):
    """Stands for auv_common.messages.MessageError, which wire.port_input hands in for a rejected message."""


@functools.cache
def settings(method: str) -> dict[str, list]:
    """The launcher's settings, with the paper's avoidance: the port's rules are the subject here, and its penalty
    is a pure function of the scan taken (the predictive rule's depends on the time too, and two obstacles ahead
    may ask for one penalty)."""
    return node_settings(parse_scenario(MISSION), METHODS[method], PARAMS_FILE, paper_rule())


def make_port(method: str = "mpc", **inputs) -> GuidancePort:
    sonar_input, *core_settings = settings(method)["guidance"]
    return GuidancePort(dataclasses.replace(sonar_input, **inputs), *core_settings, now=0.0)


def reference(method: str = "mpc") -> Guidance:
    """A fresh core on the same settings: what the port must give when it steps with the right inputs."""
    return configure(*settings(method)["guidance"])


STEP_NS = round(settings("mpc")["simulator"][1].step_period * NANOSECONDS)  # one odometry, 0.02 s
PERIOD_NS = round(settings("mpc")["guidance"][1].period * NANOSECONDS)      # one guidance step, 0.1 s
SCAN_PERIOD = settings("mpc")["sonar"][0].scan_period                     # 0.5 s
BEAMS = settings("mpc")["sonar"][0].beams
INCREMENT = settings("mpc")["sonar"][0].field_of_view / (BEAMS - 1)
ANGLES = [-0.5 * INCREMENT * (BEAMS - 1) + i * INCREMENT for i in range(BEAMS)]
CLEAR = [math.inf] * BEAMS
# two obstacles ahead in the band of the first leg, at different bearings: each gives its own penalty y_ed
OBSTACLE_A = [15.0 if 28 <= i <= 32 else math.inf for i in range(BEAMS)]
OBSTACLE_B = [15.0 if 25 <= i <= 29 else math.inf for i in range(BEAMS)]


def step_ns(j: int) -> int:
    """The stamp of guidance step j (every fifth odometry)."""
    return j * PERIOD_NS


def state_at(t_ns: int) -> list[float]:
    """A vehicle 3 m right of the first leg, heading north at 1 m/s."""
    return [5.0 + t_ns / NANOSECONDS, 3.0, 5.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]


def scan_value(ranges, scan_time: float = SCAN_PERIOD, pitched: bool = False) -> tuple:
    """(ranges, angle_min, angle_increment, scan_time, pitched), as wire.port_input gives a LaserScan (pitched: in
    base_link_frd, a fan fixed to the hull)."""
    return list(ranges), ANGLES[0], INCREMENT, scan_time, pitched


def odometry(port: GuidancePort, t_ns: int, now: float = 0.0) -> list:
    return port.on_odometry(t_ns, state_at(t_ns), now)


def scan(port: GuidancePort, t_ns: int, ranges=CLEAR, now: float = 0.0, **kw) -> list:
    return port.on_scan(t_ns, scan_value(ranges, **kw), now)


def stamps(actions, topic: str = interface.SETPOINT) -> list[int]:
    return [a.t_ns for a in emitted(actions, topic)]


def setpoint_of(out) -> tuple:
    return out.surge_speed, out.pitch_rate, out.yaw_rate, out.pitch_rate_rate, out.yaw_rate_rate


def status(actions) -> Status:
    (diagnostics,) = emitted(actions, interface.DIAGNOSTICS)
    return diagnostics.payload


def values(actions) -> dict:
    return dict(status(actions).values)


# -- the path -----------------------------------------------------------------------------------------
def test_the_path_is_published_first_with_the_waypoints_stamped_zero():
    (action,) = make_port().initial()
    assert isinstance(action, Emit) and (action.topic, action.t_ns) == (interface.PATH, 0)
    assert np.array_equal(action.payload, WAYPOINTS)


# -- the guidance period ------------------------------------------------------------------------------
def test_odometry_off_the_guidance_period_is_ignored_even_when_rejected():
    port = make_port(use_sonar=False)
    for k in range(1, 5):
        assert odometry(port, k * STEP_NS) == []
    assert port.on_odometry(STEP_NS, RejectedInput("odometry holds a non-finite value"), 0.0) == []
    assert not port.pending and port.counters["rejected_odometry"] == 0
    assert stamps(odometry(port, 5 * STEP_NS)) == [5 * STEP_NS]


def test_without_the_sonar_every_step_goes_at_once_and_scans_are_ignored():
    port = make_port(use_sonar=False)
    assert scan(port, 0, OBSTACLE_A) == []
    assert port.on_scan(0, RejectedInput("sonar scan holds a NaN range"), 0.0) == []  # the node reads none
    assert not port.scans and port.counters["rejected_scans"] == 0
    actions = odometry(port, 0)
    assert stamps(actions) == [0]
    assert emitted(actions, interface.SETPOINT)[0].payload == setpoint_of(reference().step(state_at(0), None, 0.0))


# -- waiting for the due scan -------------------------------------------------------------------------
def test_a_step_due_a_scan_waits_for_it_and_steps_when_it_comes():
    port = make_port()
    assert odometry(port, 0) == []
    assert len(port.pending) == 1
    actions = scan(port, 0, OBSTACLE_A)
    out = reference().step(state_at(0), (OBSTACLE_A, ANGLES), 0.0)
    assert out.cross_offset != 0.0  # the scan matters to the step
    assert stamps(actions) == [0] and not port.pending
    assert emitted(actions, interface.SETPOINT)[0].payload == setpoint_of(out)
    assert emitted(actions, interface.AVOIDANCE)[0].payload == (out.cross_offset, out.vertical_offset, "leg_1")


def test_a_scan_that_comes_before_its_step_is_taken_when_the_odometry_comes():
    port = make_port()
    assert scan(port, 0, OBSTACLE_A) == []
    actions = odometry(port, 0)
    assert stamps(actions) == [0]
    assert emitted(actions, interface.SETPOINT)[0].payload == setpoint_of(
        reference().step(state_at(0), (OBSTACLE_A, ANGLES), 0.0))


def test_a_scan_stamped_before_next_scan_ns_does_not_answer_a_due_step():
    port = make_port()
    odometry(port, 0)
    scan(port, 0)
    for j in range(1, 5):
        odometry(port, step_ns(j))
    assert port.next_scan_ns == step_ns(5)
    assert odometry(port, step_ns(5)) == []
    assert scan(port, step_ns(5) - STEP_NS, OBSTACLE_A) == []  # 0.48 s: older than the scan due at 0.5 s
    assert stamps(scan(port, step_ns(5))) == [step_ns(5)]


def test_steps_not_due_a_scan_go_at_once():
    port = make_port()
    odometry(port, 0)
    scan(port, 0)
    for j in range(1, 5):
        assert stamps(odometry(port, step_ns(j))) == [step_ns(j)]
    assert odometry(port, step_ns(5)) == []  # the next scan is due at 0.5 s


def test_the_step_takes_the_newest_scan_stamped_between_next_scan_ns_and_its_own_stamp():
    """The odometry of 0.5 s never came: the step of 0.6 s is due the scan and takes that of 0.6 s, not the
    older one of 0.5 s nor the later one of 0.7 s."""
    port = make_port()
    odometry(port, 0)
    scan(port, 0)
    history = [(0, (CLEAR, ANGLES))]
    for j in range(1, 5):
        odometry(port, step_ns(j))
        history.append((step_ns(j), None))
    for t_ns, ranges in ((step_ns(5), CLEAR), (step_ns(6), OBSTACLE_A), (step_ns(7), OBSTACLE_B)):
        assert scan(port, t_ns, ranges) == []  # no step waits
    actions = odometry(port, step_ns(6))
    chosen = emitted(actions, interface.AVOIDANCE)[0].payload[0]

    def offset_with(ranges) -> float:
        core = reference()
        for t_ns, taken in history:
            core.step(state_at(t_ns), taken, t_ns / NANOSECONDS)
        return core.step(state_at(step_ns(6)), (ranges, ANGLES), step_ns(6) / NANOSECONDS).cross_offset

    offsets = {name: offset_with(ranges) for name, ranges in (("0.5", CLEAR), ("0.6", OBSTACLE_A),
                                                               ("0.7", OBSTACLE_B))}
    assert len(set(offsets.values())) == 3, offsets  # the three scans give three penalties
    assert chosen == offsets["0.6"]
    assert port.next_scan_ns == 2 * round(SCAN_PERIOD * NANOSECONDS)  # the scan period that follows 0.6 s


def test_the_scan_period_is_read_from_the_scans_float32_scan_time():
    """scan_time is a float32 (0.3 → 0.30000001): the next scan is due at 0.3 s, not 1.2e-8 s later."""
    port = make_port()
    odometry(port, 0)
    scan(port, 0, scan_time=float(np.float32(0.3)))
    assert port.next_scan_ns == 3 * PERIOD_NS
    assert stamps(odometry(port, step_ns(1))) == [step_ns(1)]
    assert stamps(odometry(port, step_ns(2))) == [step_ns(2)]
    assert odometry(port, step_ns(3)) == []


# -- the queue ----------------------------------------------------------------------------------------
def test_steps_queued_behind_a_wait_are_answered_in_stamp_order_once_the_scan_comes():
    port, core = make_port(), reference()
    for j in range(3):
        assert odometry(port, step_ns(j)) == []
    actions = scan(port, 0, OBSTACLE_A)
    assert stamps(actions) == [step_ns(0), step_ns(1), step_ns(2)]
    expected = [setpoint_of(core.step(state_at(0), (OBSTACLE_A, ANGLES), 0.0))]
    expected += [setpoint_of(core.step(state_at(step_ns(j)), None, step_ns(j) / NANOSECONDS)) for j in (1, 2)]
    assert [a.payload for a in emitted(actions, interface.SETPOINT)] == expected
    assert stamps(actions, interface.DIAGNOSTICS) == [step_ns(0), step_ns(1), step_ns(2)]


def test_beyond_max_pending_steps_the_oldest_is_skipped_and_counted():
    port = make_port(method="los")
    timeout = port.inputs.scan_timeout
    for j in range(MAX_PENDING_STEPS):
        assert odometry(port, step_ns(j), now=0.0) == []
    actions = odometry(port, step_ns(MAX_PENDING_STEPS), now=0.5 * timeout)
    assert actions == [Log("warn", f"skipped the guidance step of t = 0.00 s: {MAX_PENDING_STEPS} steps waited for "
                                   "their scan", "skipped_steps")]
    assert [t for t, _ in port.pending] == [step_ns(j) for j in range(1, MAX_PENDING_STEPS + 1)]
    assert port.on_watchdog(1.2 * timeout) == []  # the new head waits from the skip on
    # the scan of 0 s answers the steps up to 0.4 s; that of 0.5 s waits for its own scan
    actions = scan(port, 0)
    assert stamps(actions) == [step_ns(j) for j in range(1, MAX_PENDING_STEPS)]
    actions = scan(port, step_ns(MAX_PENDING_STEPS))
    assert stamps(actions) == [step_ns(MAX_PENDING_STEPS)]
    assert values(actions)["skipped_steps"] == 1 and status(actions).level == WARN


# -- rejected inputs ----------------------------------------------------------------------------------
def test_a_rejected_odometry_is_as_if_it_had_not_come_and_is_counted():
    port = make_port()
    actions = port.on_odometry(0, RejectedInput("odometry holds a non-finite value"), 0.0)
    assert actions == [Log("warn", "ignored odometry at t = 0.00 s: odometry holds a non-finite value",
                           "rejected_odometry")]
    assert not port.pending
    assert scan(port, 0) == []  # no step was waiting for it
    actions = odometry(port, 0)
    assert stamps(actions) == [0]
    assert values(actions)["rejected_odometry"] == 1 and status(actions).level == WARN


def test_a_rejected_scan_is_as_if_it_had_not_come_and_the_step_goes_on_waiting():
    port = make_port()
    odometry(port, 0)
    actions = port.on_scan(0, RejectedInput("sonar scan holds a NaN range"), 0.0)
    assert actions == [Log("warn", "ignored sonar scan at t = 0.00 s: sonar scan holds a NaN range",
                           "rejected_scans")]
    assert len(port.pending) == 1 and not port.scans
    actions = scan(port, 0, OBSTACLE_A)
    assert emitted(actions, interface.SETPOINT)[0].payload == setpoint_of(
        reference().step(state_at(0), (OBSTACLE_A, ANGLES), 0.0))
    assert values(actions)["rejected_scans"] == 1 and status(actions).level == WARN


# -- the scan timeout ---------------------------------------------------------------------------------
def test_after_scan_timeout_of_wall_time_the_head_steps_without_its_scan_and_the_timeout_is_counted():
    port = make_port()
    timeout = port.inputs.scan_timeout
    odometry(port, 0, now=100.0)
    odometry(port, step_ns(1), now=100.5)
    assert port.on_watchdog(100.0 + timeout) == []  # not yet: strictly longer than scan_timeout
    actions = port.on_watchdog(100.0 + timeout + 0.01)
    assert actions[0] == Log("error", f"no sonar scan for t = 0.00 s within scan_timeout = {timeout:g} s; "
                                      "stepping without it")
    assert stamps(actions) == [0]  # the head only: the step of 0.1 s is still due the scan of 0 s
    assert emitted(actions, interface.SETPOINT)[0].payload == setpoint_of(reference().step(state_at(0), None, 0.0))
    assert values(actions)["scan_timeouts"] == 1 and status(actions).level == WARN
    # the next head waits from the forced step on, and its scan still answers it
    assert port.on_watchdog(100.0 + 2 * timeout) == []
    assert stamps(scan(port, 0, now=100.0 + 2 * timeout)) == [step_ns(1)]
    assert port.counters["scan_timeouts"] == 1


def test_no_timeout_while_nothing_waits():
    port = make_port()
    assert port.on_watchdog(1e6) == []
    odometry(port, 0, now=0.0)
    scan(port, 0, now=0.0)
    assert port.on_watchdog(1e6) == [] and port.counters["scan_timeouts"] == 0


# -- what a step emits --------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["mpc", "los"])
def test_a_step_emits_setpoint_path_error_avoidance_and_diagnostics_and_los_the_attitude_reference(method):
    port = make_port(method, use_sonar=False)
    actions = odometry(port, 0)
    out = reference(method).step(state_at(0), None, 0.0)
    topics = [a.topic for a in actions]
    expected = [interface.SETPOINT, interface.PATH_ERROR, interface.AVOIDANCE]
    expected += [interface.ATTITUDE_REFERENCE] if method == "los" else []
    assert topics == expected + [interface.DIAGNOSTICS]
    assert all(a.t_ns == 0 for a in actions)
    e = out.errors
    assert emitted(actions, interface.PATH_ERROR)[0].payload == (e.along_track, e.cross_track, e.vertical, e.pitch,
                                                                 e.yaw, "leg_1")
    assert emitted(actions, interface.PATH_ERROR)[0].payload[1] == pytest.approx(3.0)
    if method == "los":
        los = out.los
        assert emitted(actions, interface.ATTITUDE_REFERENCE)[0].payload == (
            los.pitch_reference, los.yaw_reference, los.pitch_reference_rate, los.yaw_reference_rate,
            out.path_pitch, out.path_yaw)


def test_diagnostics_report_the_step_the_counters_and_the_distance_to_go():
    port = make_port(use_sonar=False)
    actions = odometry(port, 0)
    diagnostics = status(actions)
    assert (diagnostics.name, diagnostics.message, diagnostics.level) == (interface.GUIDANCE_STATUS, "guiding", OK)
    keys = values(actions)
    assert list(keys) == [
        "time", "leg", "legs", "complete", "step_ms", "method", "qp_status", "stability_value", "multiplier",
        "qp_solves", "stability_inactive_steps", "stability_exact_steps", "stability_capped_steps",
        "stability_constraint_max", "qp_failures", "cross_offset", "avoidance_latched", "obstacles_remembered",
        "safe_distance", "max_pitch_rate", "max_yaw_rate", "distance_to_go", "avoidance_rule", "speed_factor",
        "predicted_clearance", "avoidance_infeasible_scans", "rejected_odometry", "rejected_scans",
        "scan_timeouts", "skipped_steps"]
    mpc = settings("mpc")["guidance"][3]
    assert (keys["time"], keys["leg"], keys["legs"], keys["complete"], keys["method"]) == (0.0, 1, 2, False, "mpc")
    assert (keys["safe_distance"], keys["max_pitch_rate"], keys["max_yaw_rate"]) == (
        MISSION["safe_distance"], mpc.max_pitch_rate, mpc.max_yaw_rate)
    # straight from (5, 3) to the first 100 m leg's end, then the 100 m leg after it
    assert keys["distance_to_go"] == pytest.approx(math.hypot(95.0, 3.0) + 100.0)
    assert (keys["avoidance_rule"], keys["speed_factor"]) == ("paper", 1.0)
    assert keys["step_ms"] > 0.0 and keys["qp_solves"] >= 1
    assert [keys[k] for k in port.counters] == [0, 0, 0, 0]


def test_the_solver_handed_to_the_port_is_the_mpcs_and_its_failures_degrade_the_status():
    """A QP solver that fails every solve (faults.daqp_failing): the
    step falls back to the clipped LOS law, counted as qp_failures, and the status is WARN."""
    sonar_input, *core_settings = settings("mpc")["guidance"]
    port = GuidancePort(dataclasses.replace(sonar_input, use_sonar=False), *core_settings, now=0.0,
                        solver=daqp_failing(1.0, 0))
    keys = values(actions := odometry(port, 0))
    assert (keys["qp_failures"], keys["qp_status"], status(actions).level) == (1, "fallback", WARN)
    assert values(odometry(make_port(use_sonar=False), 0))["qp_failures"] == 0


def test_the_los_law_reports_no_rate_bounds():
    keys = values(odometry(make_port("los", use_sonar=False), 0))
    assert (keys["method"], keys["qp_status"], keys["max_pitch_rate"], keys["max_yaw_rate"]) == ("los", "los", 0.0,
                                                                                                 0.0)


# -- mission complete ---------------------------------------------------------------------------------
NEAR_END = [100.0, 95.0, 5.0, 0.0, math.pi / 2, 1.0, 0.0, 0.0, 0.0, 0.0]  # inside the last sphere of acceptance


def test_mission_complete_is_logged_and_announced_on_diagnostics_and_no_setpoint_follows():
    port = make_port(use_sonar=False)
    actions = port.on_odometry(0, NEAR_END, 0.0)
    assert actions[0] == Log("info", f"{interface.MISSION_COMPLETE} at t = 0.00 s")
    assert [a.topic for a in emitted(actions)] == [interface.DIAGNOSTICS]
    diagnostics = status(actions)
    assert diagnostics.message == interface.MISSION_COMPLETE == "mission complete"
    assert (dict(diagnostics.values)["complete"], dict(diagnostics.values)["distance_to_go"]) == (True, 0.0)
    for j in range(1, 4):
        assert port.on_odometry(step_ns(j), NEAR_END, 0.0) == []
        assert odometry(port, step_ns(j)) == []


def test_mission_complete_drops_the_steps_queued_behind_it():
    port = make_port()
    port.on_odometry(0, NEAR_END, 0.0)
    port.on_odometry(step_ns(1), NEAR_END, 0.0)
    actions = scan(port, 0)
    assert stamps(actions, interface.DIAGNOSTICS) == [0] and not emitted(actions, interface.SETPOINT)
    assert not port.pending and port.on_watchdog(1e6) == []
