"""The controller as a real process: one command per odometry, in lockstep with the guidance
(docs/design.md §6, §7, §10)."""

from __future__ import annotations

import math
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from auv_common import interface, qos
from auv_common.messages import (
    attitude_reference_message,
    ns_from_stamp,
    odometry_message,
    setpoint_message,
    state_from_odometry,
)
from auv_control.controller import ControllerSettings, Setpoint
from auv_control.pid import AttitudeReference, PidController
from auv_control.reference import ReferenceLag
from auv_control.smc import SlidingModeController
from auv_model.remus100 import Remus100
from auv_model.state import Actuators

from conftest import node_command, node_statuses, params_file_error

STEP_NS = 20_000_000       # the controller's period, one lockstep step
PERIOD = ControllerSettings().period  # s, the dynamics controller's period (config/params.yaml)
GUIDANCE_STEPS = 5         # the guidance answers every fifth odometry (T = 0.1 s)
NOMINAL = Remus100()
FIN = NOMINAL.fin_limit
TRIM = NOMINAL.trim_propeller_speed(1.0)


def controller_command(*overrides: str) -> list[str]:
    return node_command("controller", *overrides)


class Peer:
    """The test's side: the simulator's odometry and the guidance's setpoints out, commands in."""

    def __init__(self, ros_node) -> None:
        self.ros = ros_node
        node = ros_node.node
        self.applied: list[JointState] = []
        self.commanded: list[JointState] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.applied_sub = node.create_subscription(JointState, interface.ACTUATORS, self.applied.append,
                                                    qos.LOCKSTEP)
        self.commanded_sub = node.create_subscription(JointState, interface.ACTUATORS_COMMANDED,
                                                      self.commanded.append, qos.LOCKSTEP)
        self.diagnostics_sub = node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS,
                                                        node_statuses(self.diagnostics), qos.DIAGNOSTICS)
        self.odom = node.create_publisher(Odometry, interface.ODOMETRY, qos.LOCKSTEP)
        self.setpoint = node.create_publisher(TwistStamped, interface.SETPOINT, qos.LOCKSTEP)
        self.reference = node.create_publisher(JointState, interface.ATTITUDE_REFERENCE, qos.LOCKSTEP)

    def wait_matched(self, references: bool = False) -> None:
        """Both directions matched before anything is sent: a reliable writer only serves matched readers."""
        assert self.ros.spin_until(lambda: self.odom.get_subscription_count() >= 1
                                   and self.setpoint.get_subscription_count() >= 1
                                   and (not references or self.reference.get_subscription_count() >= 1)
                                   and self.applied_sub.get_publisher_count() >= 1
                                   and self.commanded_sub.get_publisher_count() >= 1
                                   and self.diagnostics_sub.get_publisher_count() >= 1, 20.0)
        self.ros.spin_for(0.1)

    def send_odometry(self, k: int, x: list[float] | None = None) -> None:
        self.odom.publish(odometry_message(state_at(k) if x is None else x, k * STEP_NS))

    def send_setpoint(self, k: int, s: Setpoint) -> None:
        self.setpoint.publish(setpoint_message(s.surge_speed, s.pitch_rate, s.yaw_rate, s.pitch_rate_rate,
                                               s.yaw_rate_rate, k * STEP_NS))

    def send_reference(self, k: int, a: AttitudeReference) -> None:
        self.reference.publish(attitude_reference_message(a.pitch_reference, a.yaw_reference,
                                                          a.pitch_reference_rate, a.yaw_reference_rate,
                                                          a.path_pitch, a.path_yaw, k * STEP_NS))

    def wait_commands(self, count: int, timeout: float = 10.0) -> None:
        assert self.ros.spin_until(lambda: len(self.applied) >= count and len(self.commanded) >= count, timeout), \
            f"got {len(self.applied)} commands, expected {count}"

    def no_new_command(self, count: int, seconds: float = 0.3) -> None:
        self.ros.spin_for(seconds)
        assert len(self.applied) == count, "answered a guidance step before its setpoint came"

    def status_at(self, k: int) -> tuple[DiagnosticStatus, dict[str, str]]:
        """The /diagnostics published with the command for odometry k (published after it)."""
        assert self.ros.spin_until(lambda: any(ns_from_stamp(d.header.stamp) == k * STEP_NS
                                               for d in self.diagnostics), 5.0), f"no /diagnostics at step {k}"
        status = [d for d in self.diagnostics if ns_from_stamp(d.header.stamp) == k * STEP_NS][-1].status[0]
        return status, {kv.key: kv.value for kv in status.values}


def state_at(k: int) -> list[float]:
    """Accelerating through 0.8 u_d (the docs/design.md §6 start-up rule ends at k = 10),
    pitching and turning a little."""
    return [0.02 * k, 0.5, 5.0, 0.02 * math.sin(0.3 * k), 0.1 + 0.01 * k, 0.7 + 0.01 * k,
            0.01 * math.cos(0.2 * k), -0.005, 0.003 * math.sin(0.5 * k), 0.01 * math.cos(0.4 * k)]


def setpoint_at(k: int) -> Setpoint:
    j = k // GUIDANCE_STEPS
    return Setpoint(1.0, 0.01 * (-1) ** j, 0.05 + 0.01 * j, 0.001 * j, -0.002)


def reference_at(k: int) -> AttitudeReference:
    j = k // GUIDANCE_STEPS
    return AttitudeReference(0.02 * j, -0.05, 0.001, -0.002 * j, 0.1, 0.3)


def received_state(k: int) -> tuple[float, ...]:
    """The state as the node decodes it (pose through the quaternion of the message)."""
    return state_from_odometry(odometry_message(state_at(k), k * STEP_NS))


def values(msg: JointState) -> Actuators:
    assert list(msg.name) == ["propeller", "stern_plane", "rudder"]
    return Actuators(msg.velocity[0], msg.position[1], msg.position[2])


def efforts(command: Actuators, surge: float) -> list[float]:
    return [NOMINAL.propeller_thrust * command.propeller_speed * abs(command.propeller_speed),
            NOMINAL.sternplane_pitch * surge * surge * command.stern_plane,
            NOMINAL.rudder_yaw * surge * surge * command.rudder]


def within_limits(command: Actuators) -> bool:
    return (command.is_finite() and 0.0 <= command.propeller_speed <= NOMINAL.max_propeller_speed
            and abs(command.stern_plane) <= FIN and abs(command.rudder) <= FIN)


class SmcReference:
    """SlidingModeController (behind ReferenceLag when lagged) wired as docs/design.md §6 describes, for comparison."""

    def __init__(self, lagged: bool) -> None:
        self.smc = SlidingModeController(period=PERIOD)
        self.lag = ReferenceLag(period=PERIOD) if lagged else None

    def step(self, x, s: Setpoint):
        if self.lag is None:
            return self.smc.step(x, (s.surge_speed, s.pitch_rate, s.yaw_rate), (0.0, s.pitch_rate_rate,
                                                                                  s.yaw_rate_rate))
        if not self.smc.gate.open:  # the lag rests while the start-up rule holds q_d = r_d = 0
            self.lag.reset()
        lagged = self.lag.step(s.pitch_rate, s.yaw_rate)
        out = self.smc.step(x, (s.surge_speed, lagged.pitch_rate, lagged.yaw_rate),
                            (0.0, lagged.pitch_acceleration, lagged.yaw_acceleration))
        if out.starting_up:
            self.lag.reset()
        return out


@pytest.mark.parametrize("lagged", [False, True], ids=["plain", "reference_lag"])
def test_smc_answers_every_odometry_once_and_waits_for_the_setpoint_on_guidance_steps(processes, ros_node, lagged):
    proc = processes.start(controller_command(f"reference_lag:={'true' if lagged else 'false'}"))
    peer = Peer(ros_node)
    peer.wait_matched()
    steps = 30
    for k in range(steps):
        guidance_step = k % GUIDANCE_STEPS == 0
        setpoint_first = guidance_step and (k // GUIDANCE_STEPS) % 2 == 0  # buffered both ways
        if setpoint_first:
            peer.send_setpoint(k, setpoint_at(k))
        peer.send_odometry(k)
        if guidance_step and not setpoint_first:
            peer.no_new_command(k, 0.3 if k == GUIDANCE_STEPS else 0.02)  # t = 0.1 s waits for its setpoint
            peer.send_setpoint(k, setpoint_at(k))
        peer.wait_commands(k + 1)
    ros_node.spin_for(0.2)
    assert len(peer.applied) == len(peer.commanded) == steps  # one command per odometry, nothing more
    assert [ns_from_stamp(m.header.stamp) for m in peer.applied] == [k * STEP_NS for k in range(steps)]
    assert [ns_from_stamp(m.header.stamp) for m in peer.commanded] == [k * STEP_NS for k in range(steps)]

    reference = SmcReference(lagged)
    for k, (applied, commanded) in enumerate(zip(peer.applied, peer.commanded, strict=True)):
        x = received_state(k)
        out = reference.step(x, setpoint_at(k - k % GUIDANCE_STEPS))  # held between guidance steps
        assert values(commanded) == out.commanded, k  # bit for bit: the same core, CDR keeps float64
        assert values(applied) == out.applied, k
        assert list(applied.effort) == pytest.approx(efforts(out.applied, x[5]), rel=1e-12, abs=1e-15)
        assert list(commanded.effort) == pytest.approx(efforts(out.commanded, x[5]), rel=1e-12, abs=1e-15)
    assert any(values(m).rudder != 0.0 for m in peer.applied[10:])  # past start-up the fins act

    status, keys = peer.status_at(0)  # no event since: the next periodic one is due at t = 1 s
    assert status.level == DiagnosticStatus.OK
    assert keys["method"] == "smc" and keys["reference_lag"] == str(lagged) and keys["starting_up"] == "True"
    assert proc.poll() is None


def test_pid_waits_for_the_attitude_reference_and_steers_on_it(processes, ros_node):
    processes.start(controller_command("method:=pid"))
    peer = Peer(ros_node)
    peer.wait_matched(references=True)
    steps = 15
    for k in range(steps):
        if k % GUIDANCE_STEPS == 0:
            peer.send_setpoint(k, setpoint_at(k))
            peer.send_odometry(k)
            peer.no_new_command(k, 0.3 if k == 0 else 0.02)  # the setpoint alone does not answer a PID step
            peer.send_reference(k, reference_at(k))
        else:
            peer.send_odometry(k)
        peer.wait_commands(k + 1)
    ros_node.spin_for(0.1)
    assert len(peer.applied) == steps

    pid = PidController(period=PERIOD)
    for k, (applied, commanded) in enumerate(zip(peer.applied, peer.commanded, strict=True)):
        held = k - k % GUIDANCE_STEPS
        out = pid.step(received_state(k), setpoint_at(held).surge_speed, reference_at(held))
        assert values(commanded) == out.commanded and values(applied) == out.applied, k
    blind = PidController(period=PERIOD)  # the same odometry and setpoints without the references steer differently
    without = [blind.step(received_state(k), 1.0, AttitudeReference()).applied for k in range(steps)]
    assert [values(m) for m in peer.applied] != without
    _, keys = peer.status_at(0)
    assert keys["method"] == "pid" and keys["rejected_references"] == "0"


def test_non_finite_inputs_never_reach_an_actuator_and_saturation_is_reported(processes, ros_node):
    processes.start(controller_command("reference_lag:=false"))
    peer = Peer(ros_node)
    peer.wait_matched()
    nan = math.nan
    cruise = [0.0, 0.0, 5.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
    peer.send_setpoint(0, Setpoint(1.0, 0.0, 0.02))
    peer.send_odometry(0, cruise)
    peer.wait_commands(1)
    peer.send_odometry(1, [nan] + cruise[1:])  # rejected: not answered, its stamp stays open
    ros_node.spin_for(0.3)
    assert len(peer.applied) == 1
    peer.send_odometry(1, cruise)  # the valid odometry of that step is answered, by the law
    peer.wait_commands(2)
    for k in range(2, 5):
        peer.send_odometry(k, cruise)
        peer.wait_commands(k + 1)
    peer.send_setpoint(5, Setpoint(1.0, nan, 5.0))  # rejected: not the guidance's answer to t = 0.1 s
    peer.send_odometry(5, cruise)
    ros_node.spin_for(0.3)
    assert len(peer.applied) == 5, "a rejected setpoint answered the step"
    peer.send_setpoint(5, Setpoint(1.0, 0.0, 0.02))  # the real answer
    peer.wait_commands(6)
    peer.send_setpoint(10, Setpoint(1.0, 0.0, 5.0))  # far beyond what the rudder can give
    peer.send_odometry(10, cruise)
    peer.wait_commands(7)
    peer.send_odometry(50, cruise)  # t = 1 s: the periodic /diagnostics
    peer.send_setpoint(50, Setpoint(1.0, 0.0, 5.0))
    peer.wait_commands(8)
    ros_node.spin_for(0.2)

    applied = [values(m) for m in peer.applied]
    commanded = [values(m) for m in peer.commanded]
    assert all(within_limits(a) for a in applied)
    assert all(c.is_finite() for c in commanded) and all(math.isfinite(v) for m in peer.applied for v in m.effort)
    assert [ns_from_stamp(m.header.stamp) for m in peer.applied] == [k * STEP_NS for k in (0, 1, 2, 3, 4, 5, 10, 50)]
    smc = SlidingModeController(period=PERIOD)
    expected = [smc.step(cruise, (1.0, 0.0, 0.02), (0.0, 0.0, 0.0)) for _ in range(6)]  # odometry 0-5
    assert applied[:6] == [out.applied for out in expected]
    # r_d = 5 rad/s: the commanded rudder goes past the limit, the applied one is clipped to it
    for k in (6, 7):
        assert commanded[k].rudder < -FIN and applied[k].rudder == -FIN
    status, keys = peer.status_at(50)
    assert status.level == DiagnosticStatus.WARN
    assert (keys["rejected_odometry"], keys["rejected_setpoints"], keys["safe_commands"]) == ("1", "1", "0")
    assert keys["saturated_rudder"] == "2" and keys["commands"] == "8" and keys["setpoint_timeouts"] == "0"


def test_a_setpoint_the_guidance_cannot_have_sent_is_refused_counted_and_never_taken_as_an_answer(
        processes, ros_node):
    """Stamped two guidance steps ahead of the newest odometry, or between guidance steps: not buffered (the
    buffer stays bounded), counted, and the step it claims to answer still waits for the real setpoint."""
    processes.start(controller_command("reference_lag:=false"))
    peer = Peer(ros_node)
    peer.wait_matched()
    cruise = [0.0, 0.0, 5.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
    peer.send_setpoint(0, Setpoint(1.0, 0.0, 0.02))
    peer.send_odometry(0, cruise)
    peer.wait_commands(1)
    foreign = Setpoint(1.0, 0.0, -0.2)
    peer.send_setpoint(2 * GUIDANCE_STEPS, foreign)  # t = 0.2 s while the newest odometry is t = 0
    peer.send_setpoint(3, foreign)                    # t = 0.06 s: no guidance step
    for k in range(1, 2 * GUIDANCE_STEPS):
        peer.send_odometry(k, cruise)
        if k == GUIDANCE_STEPS:
            peer.no_new_command(k)  # the real answer to t = 0.1 s is still to come
            peer.send_setpoint(k, Setpoint(1.0, 0.0, 0.02))
        peer.wait_commands(k + 1)
    peer.send_odometry(2 * GUIDANCE_STEPS, cruise)
    peer.no_new_command(2 * GUIDANCE_STEPS)  # the foreign setpoint of t = 0.2 s was not kept
    peer.send_setpoint(2 * GUIDANCE_STEPS, Setpoint(1.0, 0.0, 0.02))
    peer.wait_commands(2 * GUIDANCE_STEPS + 1)
    smc = SlidingModeController(period=PERIOD)
    assert [values(m) for m in peer.applied] == [smc.step(cruise, (1.0, 0.0, 0.02), (0.0, 0.0, 0.0)).applied
                                                 for _ in range(2 * GUIDANCE_STEPS + 1)]
    peer.send_odometry(50, cruise)  # t = 1 s: the periodic /diagnostics
    peer.send_setpoint(50, Setpoint(1.0, 0.0, 0.02))
    status, keys = peer.status_at(50)
    assert status.level == DiagnosticStatus.WARN and keys["unexpected_setpoints"] == "2"
    assert keys["rejected_setpoints"] == "0" and keys["setpoint_timeouts"] == "0"


def test_a_late_setpoint_gives_the_safe_command_and_the_loop_keeps_going(processes, ros_node):
    processes.start(controller_command("setpoint_timeout:=0.5", "reference_lag:=false"))
    peer = Peer(ros_node)
    peer.wait_matched()
    cruise = [0.0, 0.0, 5.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.01]
    started = time.monotonic()
    peer.send_odometry(0, cruise)  # no setpoint at all: stopped after setpoint_timeout
    peer.wait_commands(1, 5.0)
    assert 0.45 < time.monotonic() - started < 2.0
    assert values(peer.applied[0]) == values(peer.commanded[0]) == Actuators(0.0, 0.0, 0.0)
    status, keys = peer.status_at(0)
    assert status.level == DiagnosticStatus.WARN and keys["stale"] == "True" and keys["setpoint_timeouts"] == "1"
    started = time.monotonic()
    peer.send_odometry(1, cruise)  # still no guidance: answered at once, safe again
    peer.wait_commands(2)
    assert time.monotonic() - started < 0.4 and values(peer.applied[1]) == Actuators(0.0, 0.0, 0.0)

    peer.send_setpoint(5, Setpoint(1.0, 0.0, 0.05))  # the guidance is back (buffered for t = 0.1 s)
    for k in range(2, 10):
        peer.send_odometry(k, cruise)
        peer.wait_commands(k + 1)
    assert [values(m) for m in peer.applied[2:5]] == [Actuators(0.0, 0.0, 0.0)] * 3  # no setpoint held yet
    smc = SlidingModeController(period=PERIOD)
    assert [values(m) for m in peer.applied[5:10]] == [smc.step(cruise, (1.0, 0.0, 0.05), (0.0, 0.0, 0.0)).applied
                                                       for _ in range(5)]
    started = time.monotonic()
    peer.send_odometry(10, cruise)  # the guidance misses t = 0.2 s: fins centred, propeller at trim for u_d
    peer.no_new_command(10, 0.3)
    peer.wait_commands(11, 5.0)
    assert 0.45 < time.monotonic() - started < 2.0
    assert values(peer.applied[10]) == Actuators(TRIM, 0.0, 0.0)
    _, keys = peer.status_at(10)
    assert keys["setpoint_timeouts"] == "2" and keys["safe_commands"] == "6"


@pytest.mark.parametrize("content, named", [
    ("controller:\n  ros__parameters:\n    smc:\n      attenuation: 0.0\n", "smc.attenuation"),
    ("controller:\n  ros__parameters:\n    smc:\n      z3_gain: [0.5, 0.5]\n", "z3_gain"),
    ("controller:\n  ros__parameters:\n    method: mpc\n", "method"),
    ("controller:\n  ros__parameters:\n    reference_lag: 1\n", "reference_lag"),
    ("controller:\n  ros__parameters:\n    lag:\n      pitch_time_constnat: 1.0\n",
     "'lag.pitch_time_constnat' (did you mean 'lag.pitch_time_constant'?)"),
    ("controller:\n  ros__parameters:\n    guidance_period: 0.03\n", "guidance_period"),
    ("controller:\n  ros__parameters:\n    vehicle:\n      fin_limit: 2.0\n", "vehicle.fin_limit"),
])
def test_controller_rejects_an_invalid_params_file_naming_the_key(processes, tmp_path, content, named):
    assert named in params_file_error(processes, tmp_path, "controller", content)
