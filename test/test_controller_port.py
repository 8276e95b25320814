"""The controller's lockstep rules through its port, without a process (docs/design.md §6, §7, §10): one command
per odometry, the waiting rule on guidance steps, rejected and refused inputs, out-of-order odometry, the
setpoint timeout and the safe command, and the /diagnostics.

The port is built from config/params.yaml and config/vehicle/remus100.yaml as auv-launch builds the node; the
wall clock ``now`` is the test's own. The expected commands come from a second core of the same settings,
stepped with the setpoint the rule says is held.
"""

from __future__ import annotations

import dataclasses
import math

import pytest
import yaml
from test_controller_node import reference_at, setpoint_at  # a different value at every guidance step

from auv_common import interface
from auv_common.interface import NANOSECONDS
from auv_common.messages import MessageError
from auv_common.port import OK, WARN, Log, Status, emitted
from auv_common.settings import ConfigurationError, flatten_parameters, settings_from_values
from auv_control.controller import Setpoint
from auv_control.controller_port import PARAMETER_GROUPS, ControllerPort, configure
from auv_control.pid import AttitudeReference
from auv_model.remus100 import Remus100
from auv_model.state import Actuators

from conftest import PARAMS_FILE, VEHICLE_FILE

CONTROLLER_PARAMETERS = yaml.safe_load(PARAMS_FILE.read_text())["controller"]["ros__parameters"]
VEHICLE_PARAMETERS = yaml.safe_load(VEHICLE_FILE.read_text())["/**"]["ros__parameters"]


def controller_settings(**overrides) -> list:
    """The controller's settings in PARAMETER_GROUPS order, from the config files and ``overrides``."""
    values = flatten_parameters(CONTROLLER_PARAMETERS) | flatten_parameters(VEHICLE_PARAMETERS) | overrides
    return settings_from_values("controller", values, *PARAMETER_GROUPS)


DEFAULTS = controller_settings()
INPUTS, SETTINGS = DEFAULTS[0], DEFAULTS[1]
STEP_NS = round(SETTINGS.period * NANOSECONDS)  # one lockstep step, 0.02 s
GUIDANCE_STEPS = round(INPUTS.guidance_period / SETTINGS.period)  # the guidance answers every fifth odometry
TIMEOUT = INPUTS.setpoint_timeout  # s (wall)
DIAGNOSTICS_STEPS = round(INPUTS.diagnostics_period / SETTINGS.period)
NOMINAL = Remus100(**{k.removeprefix("vehicle."): v for k, v in flatten_parameters(VEHICLE_PARAMETERS).items()})
STOPPED = Actuators(0.0, 0.0, 0.0)
TRIM = NOMINAL.trim_propeller_speed(1.0)  # rad/s, n_0 for u_d = 1 m/s


def state_at(k: int) -> tuple[float, ...]:
    """Accelerating through 0.8 u_d (the start-up rule of docs/design.md §6 ends at k = 10), pitching and turning."""
    return (0.02 * k, 0.5, 5.0, 0.02 * math.sin(0.3 * k), 0.1 + 0.01 * k, 0.7 + 0.01 * k,
            0.01 * math.cos(0.2 * k), -0.005, 0.003 * math.sin(0.5 * k), 0.01 * math.cos(0.4 * k))



class Lockstep:
    """The simulator's and the guidance's side of the port, on a wall clock the test moves."""

    def __init__(self, **overrides) -> None:
        settings = controller_settings(**overrides)
        self.port = ControllerPort(settings[0], configure(*settings))
        self.twin = configure(*settings)  # the same law, stepped by the test as the rules say
        self.now = 0.0

    def odometry(self, k: int, state=None) -> list:
        return self.port.on_odometry(k * STEP_NS, state_at(k) if state is None else state, self.now)

    def setpoint(self, k: int, setpoint: Setpoint | Exception | None = None) -> list:
        value = setpoint_at(k) if setpoint is None else setpoint
        value = value if isinstance(value, Exception) else dataclasses.astuple(value)
        return self.port.on_setpoint(k * STEP_NS, value, self.now)

    def reference(self, k: int, reference: AttitudeReference | Exception | None = None) -> list:
        value = reference_at(k) if reference is None else reference
        value = value if isinstance(value, Exception) else dataclasses.astuple(value)
        return self.port.on_reference(k * STEP_NS, value, self.now)

    def watchdog(self) -> list:
        return self.port.on_watchdog(self.now)

    def run(self, steps: range) -> list:
        """The guidance's setpoint (and reference) before each guidance step's odometry, as a fast guidance."""
        actions = []
        for k in steps:
            if k % GUIDANCE_STEPS == 0:
                actions += self.setpoint(k)
                if self.port.needs_attitude_reference:
                    actions += self.reference(k)
            actions += self.odometry(k)
        return actions

    def law(self, k: int, held: int, state=None):
        """What the law gives for odometry ``k`` with the setpoint (and reference) of step ``held``."""
        reference = reference_at(held) if self.twin.needs_attitude_reference else None
        return self.twin.step(state_at(k) if state is None else state, setpoint_at(held), reference)


def commands(actions: list, topic: str = interface.ACTUATORS) -> list[tuple[int, Actuators]]:
    return [(e.t_ns, Actuators(*e.payload[:3])) for e in emitted(actions, topic)]


def stamps(actions: list) -> list[int]:
    """The odometry steps answered on /auv/actuators, in order."""
    return [t_ns // STEP_NS for t_ns, _ in commands(actions)]


def applied(actions: list) -> list[Actuators]:
    return [command for _, command in commands(actions)]


def commanded(actions: list) -> list[Actuators]:
    """/auv/actuators_commanded: the law's command before saturation."""
    return [command for _, command in commands(actions, interface.ACTUATORS_COMMANDED)]


def statuses(actions: list) -> list[tuple[int, Status]]:
    return [(e.t_ns, e.payload) for e in emitted(actions, interface.DIAGNOSTICS)]


def status_values(actions: list) -> tuple[Status, dict[str, object]]:
    """The last /diagnostics status of ``actions`` and its values by key."""
    _, status = statuses(actions)[-1]
    return status, dict(status.values)


def logs(actions: list, level: str | None = None) -> list[Log]:
    return [a for a in actions if isinstance(a, Log) and (level is None or a.level == level)]


# --- one command per odometry, the waiting rule ------------------------------------------------------------------

def test_each_odometry_gets_the_commanded_then_the_applied_command_stamped_with_its_time():
    """Payload (n_p, δ_s, δ_r, efforts): thrust k_p n_p|n_p|, fin moments M_uuδs u²δ_s, N_uuδr u²δ_r."""
    loop = Lockstep()
    actions = loop.setpoint(0) + loop.odometry(0)
    first, second = emitted(actions)[:2]
    assert (first.topic, second.topic) == (interface.ACTUATORS_COMMANDED, interface.ACTUATORS)
    assert first.t_ns == second.t_ns == 0
    out = loop.law(0, 0)
    surge = state_at(0)[5]
    for emit, command in ((first, out.commanded), (second, out.applied)):
        n, stern_plane, rudder, efforts = emit.payload
        assert Actuators(n, stern_plane, rudder) == command
        assert efforts == pytest.approx((NOMINAL.propeller_thrust * n * abs(n),
                                         NOMINAL.sternplane_pitch * surge * surge * stern_plane,
                                         NOMINAL.rudder_yaw * surge * surge * rudder), rel=1e-12, abs=1e-15)


def test_off_step_odometry_is_answered_at_once_with_the_setpoint_held_from_the_last_guidance_step():
    loop = Lockstep()
    answered = []
    for k in range(2 * GUIDANCE_STEPS):
        actions = loop.run(range(k, k + 1))
        assert stamps(actions) == [k]  # at once, one command each
        answered += applied(actions)
    assert answered == [loop.law(k, k - k % GUIDANCE_STEPS).applied for k in range(2 * GUIDANCE_STEPS)]
    assert setpoint_at(0) != setpoint_at(GUIDANCE_STEPS)


def test_a_guidance_step_waits_for_the_setpoint_of_its_stamp_and_is_answered_when_it_comes():
    loop = Lockstep()
    loop.run(range(GUIDANCE_STEPS))
    assert loop.odometry(GUIDANCE_STEPS) == []  # t = 0.1 s: no command before its setpoint
    assert loop.watchdog() == []
    actions = loop.setpoint(GUIDANCE_STEPS)
    assert stamps(actions) == [GUIDANCE_STEPS]
    for k in range(GUIDANCE_STEPS):
        loop.law(k, 0)
    assert applied(actions) == [loop.law(GUIDANCE_STEPS, GUIDANCE_STEPS).applied]


def test_a_setpoint_before_its_odometry_is_buffered_and_not_held_before_its_step():
    """The setpoint of t = 0.1 s comes with the odometry of t = 0.02 s: the odometry up to 0.08 s keeps the
    setpoint of t = 0, and that of 0.1 s is answered at once with its own."""
    loop = Lockstep()
    actions = loop.setpoint(0) + loop.odometry(0) + loop.odometry(1)
    assert loop.setpoint(GUIDANCE_STEPS) == []  # buffered; nothing new to answer
    for k in range(2, GUIDANCE_STEPS + 1):
        actions += loop.odometry(k)
    assert stamps(actions) == list(range(GUIDANCE_STEPS + 1))
    assert applied(actions) == [loop.law(k, k - k % GUIDANCE_STEPS).applied for k in range(GUIDANCE_STEPS + 1)]


def test_odometry_behind_a_waiting_guidance_step_queues_and_is_answered_in_order():
    loop = Lockstep()
    loop.run(range(GUIDANCE_STEPS))
    for k in range(GUIDANCE_STEPS, GUIDANCE_STEPS + 3):
        assert loop.odometry(k) == []
    actions = loop.setpoint(GUIDANCE_STEPS)
    assert stamps(actions) == [GUIDANCE_STEPS, GUIDANCE_STEPS + 1, GUIDANCE_STEPS + 2]
    for k in range(GUIDANCE_STEPS):
        loop.law(k, 0)
    assert applied(actions) == [loop.law(k, GUIDANCE_STEPS).applied for k in range(GUIDANCE_STEPS, GUIDANCE_STEPS + 3)]


def test_the_pid_also_waits_for_the_attitude_reference_of_the_step():
    loop = Lockstep(method="pid")
    assert loop.setpoint(0) + loop.odometry(0) == []  # the setpoint alone does not answer a PID step
    actions = loop.reference(0)
    assert stamps(actions) == [0] and applied(actions) == [loop.law(0, 0).applied]
    actions = loop.run(range(1, GUIDANCE_STEPS))
    assert stamps(actions) == list(range(1, GUIDANCE_STEPS))
    assert loop.reference(GUIDANCE_STEPS) + loop.odometry(GUIDANCE_STEPS) == []  # reference first, now the setpoint
    actions += loop.setpoint(GUIDANCE_STEPS)
    assert stamps(actions)[-1] == GUIDANCE_STEPS
    expected = [loop.law(k, k - k % GUIDANCE_STEPS).applied for k in range(1, GUIDANCE_STEPS + 1)]
    assert applied(actions) == expected
    assert reference_at(0) != reference_at(GUIDANCE_STEPS)


def test_the_smc_reads_no_attitude_reference():
    loop = Lockstep()
    assert not loop.port.needs_attitude_reference
    assert loop.reference(0) == [] and loop.reference(3, MessageError("x")) == []
    actions = loop.setpoint(0) + loop.odometry(0)  # answered on the setpoint alone
    _, values = status_values(actions)
    assert stamps(actions) == [0] and values["rejected_references"] == values["unexpected_references"] == 0


# --- rejected, refused and out-of-order inputs -------------------------------------------------------------------

def test_a_rejected_setpoint_is_as_if_it_had_not_come():
    """Not the answer to its step (which still waits), counted, logged with a rate limit; the real one answers."""
    loop = Lockstep()
    loop.run(range(GUIDANCE_STEPS))
    actions = loop.setpoint(GUIDANCE_STEPS, MessageError("setpoint holds a non-finite value (1.0, nan)"))
    actions += loop.odometry(GUIDANCE_STEPS)
    assert stamps(actions) == []
    (warning,) = logs(actions)
    assert warning == Log("warn", "rejected setpoint at t = 0.10 s: setpoint holds a non-finite value (1.0, nan)",
                          "rejected")
    actions = loop.setpoint(GUIDANCE_STEPS)  # its stamp is not used up
    assert stamps(actions) == [GUIDANCE_STEPS] and not logs(actions)
    status, values = status_values(actions)  # an event: /diagnostics with this command
    assert status.level == WARN and values["rejected_setpoints"] == 1 and values["unexpected_setpoints"] == 0


def test_rejected_odometry_is_not_answered_and_leaves_its_stamp_open():
    loop = Lockstep()
    loop.run(range(1))
    actions = loop.odometry(1, MessageError("odometry holds a non-finite value"))
    assert stamps(actions) == [] and logs(actions) == [
        Log("warn", "rejected odometry at t = 0.02 s: odometry holds a non-finite value", "rejected")]
    actions = loop.odometry(1)
    assert stamps(actions) == [1]
    loop.law(0, 0)
    assert applied(actions) == [loop.law(1, 0).applied]
    _, values = status_values(actions)
    assert values["rejected_odometry"] == 1 and values["out_of_order_odometry"] == 0


def test_a_rejected_attitude_reference_is_as_if_it_had_not_come():
    loop = Lockstep(method="pid")
    actions = loop.setpoint(0) + loop.reference(0, MessageError("attitude reference lacks 'path_yaw'")) \
        + loop.odometry(0)
    assert stamps(actions) == [] and logs(actions)[0].text.startswith("rejected attitude reference at t = 0.00 s")
    actions = loop.reference(0)
    assert stamps(actions) == [0] and status_values(actions)[1]["rejected_references"] == 1


@pytest.mark.parametrize("step, reason", [
    (3, "not stamped on a guidance step"),
    (2 * GUIDANCE_STEPS, "stamped ahead of any odometry the guidance can have answered"),
])
def test_a_setpoint_the_guidance_cannot_have_sent_is_refused_and_never_taken(step, reason):
    """Between guidance steps, or further ahead than one guidance period of the newest odometry: counted, logged,
    not buffered, and the step it claims still waits for the real setpoint."""
    loop = Lockstep()
    loop.run(range(1))
    foreign = Setpoint(1.0, 0.0, -0.2)
    actions = loop.setpoint(step, foreign)
    assert logs(actions) == [Log("warn", f"refused setpoint at t = {step * STEP_NS / NANOSECONDS:.2f} s: {reason}",
                                 "rejected")]
    answered = loop.run(range(1, 2 * GUIDANCE_STEPS))
    assert stamps(answered) == list(range(1, 2 * GUIDANCE_STEPS))
    assert loop.odometry(2 * GUIDANCE_STEPS) == []  # t = 0.2 s still waits: the foreign one was not kept
    answered += loop.setpoint(2 * GUIDANCE_STEPS)
    loop.law(0, 0)
    assert applied(answered) == [loop.law(k, k - k % GUIDANCE_STEPS).applied for k in range(1, 2 * GUIDANCE_STEPS + 1)]
    _, values = status_values(actions + answered)
    assert values["unexpected_setpoints"] == 1 and values["rejected_setpoints"] == 0


def test_a_second_setpoint_for_a_buffered_step_is_refused_and_the_first_is_the_answer():
    loop = Lockstep()
    loop.run(range(GUIDANCE_STEPS))
    assert loop.setpoint(GUIDANCE_STEPS) == []
    actions = loop.setpoint(GUIDANCE_STEPS, Setpoint(1.0, 0.0, -0.2))
    assert logs(actions) == [Log("warn", "refused setpoint at t = 0.10 s: a second message for a step already "
                                         "answered", "rejected")]
    actions = loop.odometry(GUIDANCE_STEPS)
    for k in range(GUIDANCE_STEPS):
        loop.law(k, 0)
    assert applied(actions) == [loop.law(GUIDANCE_STEPS, GUIDANCE_STEPS).applied]
    assert status_values(actions)[1]["unexpected_setpoints"] == 1


def test_a_refused_attitude_reference_is_counted_apart_from_the_setpoints():
    loop = Lockstep(method="pid")
    actions = loop.run(range(1)) + loop.reference(3)
    assert logs(actions)[0].text == "refused attitude reference at t = 0.06 s: not stamped on a guidance step"
    actions += loop.run(range(1, 2))
    _, values = status_values(actions)
    assert values["unexpected_references"] == 1 and values["unexpected_setpoints"] == 0


def test_an_obsolete_setpoint_is_dropped_quietly():
    """Stamped at or before the one held: a late duplicate of an answer already used, neither counted nor logged."""
    loop = Lockstep()
    loop.run(range(GUIDANCE_STEPS + 1))
    assert loop.setpoint(0) == [] and loop.setpoint(GUIDANCE_STEPS, Setpoint(1.0, 0.0, -0.2)) == []
    assert loop.setpoint(GUIDANCE_STEPS) == []  # again: not "a second message" for a buffered step
    actions = loop.odometry(GUIDANCE_STEPS + 1)
    for k in range(GUIDANCE_STEPS + 1):
        loop.law(k, k - k % GUIDANCE_STEPS)
    assert applied(actions) == [loop.law(GUIDANCE_STEPS + 1, GUIDANCE_STEPS).applied]
    assert loop.port.counters["unexpected_setpoints"] == loop.port.counters["rejected_setpoints"] == 0


def test_time_only_moves_forward_out_of_order_odometry_is_dropped_and_counted():
    """Odometry stamped at or before the newest one is not answered (no second command for a stamp)."""
    loop = Lockstep()
    loop.run(range(3))
    assert loop.odometry(2) == [] and loop.odometry(1) == []
    assert loop.odometry(0, MessageError("odometry holds a non-finite value")) == []  # out of order first
    actions = loop.run(range(3, DIAGNOSTICS_STEPS + 1))
    assert stamps(actions) == list(range(3, DIAGNOSTICS_STEPS + 1))
    status, values = status_values(actions)  # not an event: the periodic /diagnostics shows it
    assert status.level == WARN and values["out_of_order_odometry"] == 3 and values["rejected_odometry"] == 0


# --- the setpoint timeout and the safe command -------------------------------------------------------------------

def test_a_step_without_its_setpoint_within_setpoint_timeout_gets_the_stopped_safe_command():
    """No setpoint has ever come: fins centred, propeller stopped, a warning and an event /diagnostics."""
    loop = Lockstep()
    assert loop.odometry(0) == []
    loop.now = TIMEOUT / 2
    assert loop.setpoint(3) != [] and loop.watchdog() == []  # a refused setpoint does not restart the wait
    loop.now = TIMEOUT
    assert loop.watchdog() == []  # setpoint_timeout itself is still within it
    loop.now = TIMEOUT + 0.01
    actions = loop.watchdog()
    assert applied(actions) == commanded(actions) == [STOPPED]
    assert Log("warn", f"no setpoint for t = 0.00 s within setpoint_timeout = {TIMEOUT:g} s; safe command until "
                       "the guidance answers again") in actions
    status, values = status_values(actions)
    assert (status.level, status.message) == (WARN, "safe command: no setpoint")
    assert values["stale"] is True and values["setpoint_timeouts"] == 1 and values["safe_commands"] == 1


def test_the_safe_command_after_a_timeout_holds_the_trim_for_the_held_surge_setpoint():
    loop = Lockstep()
    loop.run(range(GUIDANCE_STEPS))
    loop.now = 10.0
    assert loop.odometry(GUIDANCE_STEPS) == []
    loop.now = 10.0 + TIMEOUT + 0.01
    actions = loop.watchdog()
    assert applied(actions) == [Actuators(TRIM, 0.0, 0.0)] and setpoint_at(0).surge_speed == 1.0


def test_while_the_guidance_is_stale_odometry_is_answered_at_once_with_the_safe_command():
    """Guidance steps included: no more waiting, so a real-time run survives a slow or finished guidance."""
    loop = Lockstep()
    loop.run(range(GUIDANCE_STEPS))
    loop.odometry(GUIDANCE_STEPS)
    loop.now = TIMEOUT + 1.0
    actions = loop.watchdog()
    for k in range(GUIDANCE_STEPS + 1, 3 * GUIDANCE_STEPS + 1):
        actions += loop.odometry(k)
    assert stamps(actions) == list(range(GUIDANCE_STEPS, 3 * GUIDANCE_STEPS + 1))
    assert applied(actions) == [Actuators(TRIM, 0.0, 0.0)] * (2 * GUIDANCE_STEPS + 1)
    assert loop.port.counters["setpoint_timeouts"] == 1
    assert loop.port.counters["safe_commands"] == 2 * GUIDANCE_STEPS + 1
    assert all(values["stale"] for _, values in (status_values([e]) for e in emitted(actions, interface.DIAGNOSTICS)))


def test_control_resumes_with_the_newest_setpoint_when_the_guidance_is_heard_again():
    loop = Lockstep()
    loop.odometry(0)
    loop.now = TIMEOUT + 0.01
    loop.watchdog()
    actions = loop.odometry(1)
    assert applied(actions) == [STOPPED]
    actions = loop.setpoint(GUIDANCE_STEPS)  # the guidance is back, with the answer to t = 0.1 s
    assert logs(actions) == [Log("info", "the guidance answers again; control resumes")]
    actions = loop.run(range(2, 2 * GUIDANCE_STEPS))
    assert stamps(actions) == list(range(2, 2 * GUIDANCE_STEPS))
    assert applied(actions)[:GUIDANCE_STEPS - 2] == [STOPPED] * (GUIDANCE_STEPS - 2)  # no setpoint held yet
    assert applied(actions)[GUIDANCE_STEPS - 2:] == [loop.law(k, GUIDANCE_STEPS).applied
                                                     for k in range(GUIDANCE_STEPS, 2 * GUIDANCE_STEPS)]
    status, values = status_values(loop.run(range(2 * GUIDANCE_STEPS, DIAGNOSTICS_STEPS + 1)))
    assert (status.message, values["stale"]) == ("controlling", False)
    assert values["safe_commands"] == GUIDANCE_STEPS and values["setpoint_timeouts"] == 1


def test_the_wait_counts_from_when_the_step_began_to_wait():
    """Odometry queued behind a waiting guidance step (a real-time simulator goes on) does not restart the wait."""
    loop = Lockstep()
    loop.run(range(GUIDANCE_STEPS))
    assert loop.odometry(GUIDANCE_STEPS) == []
    loop.now = 0.9 * TIMEOUT
    assert loop.odometry(GUIDANCE_STEPS + 1) == []
    loop.now = TIMEOUT + 0.01
    actions = loop.watchdog()
    assert stamps(actions) == [GUIDANCE_STEPS, GUIDANCE_STEPS + 1]
    assert applied(actions) == [Actuators(TRIM, 0.0, 0.0)] * 2


def test_a_missed_step_after_resuming_times_out_again():
    loop = Lockstep()
    loop.odometry(0)
    loop.now = TIMEOUT + 0.01
    loop.watchdog()
    loop.setpoint(GUIDANCE_STEPS)
    loop.run(range(1, 2 * GUIDANCE_STEPS))
    assert loop.odometry(2 * GUIDANCE_STEPS) == []  # waits again: the guidance was heard
    loop.now = 2 * TIMEOUT + 0.03
    actions = loop.watchdog()
    assert applied(actions) == [Actuators(TRIM, 0.0, 0.0)]
    assert status_values(actions)[1]["setpoint_timeouts"] == 2


def test_the_pid_resumes_only_once_both_the_setpoint_and_the_reference_are_heard():
    loop = Lockstep(method="pid")
    loop.odometry(0)
    loop.now = TIMEOUT + 0.01
    actions = loop.watchdog()
    assert any(log.text.startswith("no setpoint and attitude reference for t = 0.00 s") for log in logs(actions))
    assert loop.setpoint(GUIDANCE_STEPS) == []  # the guidance is heard only in part: still stale
    assert applied(loop.run(range(1, 2))) == [STOPPED]
    actions = loop.reference(GUIDANCE_STEPS)
    assert logs(actions) == [Log("info", "the guidance answers again; control resumes")]
    actions = loop.odometry(2) + loop.odometry(3) + loop.odometry(4) + loop.odometry(GUIDANCE_STEPS)
    assert applied(actions) == [STOPPED] * 3 + [loop.law(GUIDANCE_STEPS, GUIDANCE_STEPS).applied]


def test_the_pid_waits_for_its_reference_again_after_a_timeout():
    """What the guidance sent before the timeout does not count: both kinds must be heard after it."""
    loop = Lockstep(method="pid")
    loop.run(range(GUIDANCE_STEPS))  # setpoint and reference of t = 0 heard
    loop.odometry(GUIDANCE_STEPS)
    loop.now = TIMEOUT + 0.01
    loop.watchdog()
    assert loop.setpoint(2 * GUIDANCE_STEPS) == []  # the setpoint alone: still stale
    assert applied(loop.run(range(GUIDANCE_STEPS + 1, GUIDANCE_STEPS + 2))) == [Actuators(TRIM, 0.0, 0.0)]
    assert logs(loop.reference(2 * GUIDANCE_STEPS)) == [Log("info", "the guidance answers again; control resumes")]


def test_a_pid_odometry_with_a_setpoint_but_no_reference_held_gets_the_safe_command():
    loop = Lockstep(method="pid")
    loop.setpoint(0)
    actions = loop.odometry(1)  # off-step: answered at once, but the PID has nothing to steer on
    assert applied(actions) == [Actuators(TRIM, 0.0, 0.0)] and loop.port.counters["safe_commands"] == 1


def test_an_off_step_odometry_before_any_setpoint_gets_the_stopped_safe_command():
    loop = Lockstep()
    actions = loop.odometry(1)  # not a guidance step: answered at once, with nothing held
    assert applied(actions) == [STOPPED]
    status, values = status_values(actions)
    assert status.level == WARN and values["safe_commands"] == 1 and values["setpoint_timeouts"] == 0
    assert values["stale"] is False and status.message == "controlling"


def test_a_law_result_that_is_not_finite_gets_the_safe_command():
    """u = 1e155 m/s is a finite odometry, but the SMC's products overflow: the trim for u_d, fins centred."""
    loop = Lockstep()
    runaway = state_at(0)[:5] + (1e155,) + state_at(0)[6:]
    actions = loop.setpoint(0) + loop.odometry(0, runaway)
    assert applied(actions) == commanded(actions) == [Actuators(TRIM, 0.0, 0.0)]
    assert logs(actions) == [Log("warn", "the SMC law gave a non-finite result at t = 0.00 s; safe command",
                                 "rejected")]
    status, values = status_values(actions)
    assert status.level == WARN and values["rejected_results"] == 1 and values["safe_commands"] == 1
    assert loop.law(0, 0, runaway).rejected
    actions = loop.odometry(1)  # a failed step does not stop the law: the next odometry is its own again
    assert applied(actions) == [loop.law(1, 0).applied] and not loop.port.stale


def test_the_watchdog_does_nothing_while_no_step_waits():
    loop = Lockstep()
    loop.run(range(3))
    loop.now = 100.0
    assert loop.watchdog() == []
    assert stamps(loop.run(range(3, GUIDANCE_STEPS + 1))) == list(range(3, GUIDANCE_STEPS + 1))


# --- /diagnostics --------------------------------------------------------------------------------------------------

def test_diagnostics_come_every_diagnostics_period_of_simulation_time_with_the_command():
    loop = Lockstep()
    actions = loop.run(range(2 * DIAGNOSTICS_STEPS + 1))
    assert [t_ns for t_ns, _ in statuses(actions)] == [0, DIAGNOSTICS_STEPS * STEP_NS, 2 * DIAGNOSTICS_STEPS * STEP_NS]
    assert [e.topic for e in actions[:3]] == [interface.ACTUATORS_COMMANDED, interface.ACTUATORS,
                                              interface.DIAGNOSTICS]  # after the command it reports on
    status, values = status_values(actions)
    assert (status.name, status.level, status.message) == (interface.CONTROLLER_STATUS, OK, "controlling")
    assert values["time"] == 2 * INPUTS.diagnostics_period and values["commands"] == 2 * DIAGNOSTICS_STEPS + 1
    assert (values["method"], values["reference_lag"], values["starting_up"]) == ("smc", SETTINGS.reference_lag,
                                                                                   False)
    assert values["fin_limit"] == NOMINAL.fin_limit and values["vehicle_digest"] == NOMINAL.digest()
    assert values["max_propeller_speed"] == NOMINAL.max_propeller_speed


def test_an_event_brings_the_diagnostics_forward_to_the_next_command_only():
    loop = Lockstep()
    loop.run(range(3))
    loop.setpoint(4)  # refused: an event
    actions = loop.odometry(3) + loop.odometry(4)
    assert [t_ns // STEP_NS for t_ns, _ in statuses(actions)] == [3]


def test_saturation_is_counted_per_actuator():
    """r_d = 5 rad/s asks more than the rudder gives: commanded past the limit, applied at it, counted."""
    loop = Lockstep(reference_lag=False)
    cruise = (0.0, 0.0, 5.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    turn = Setpoint(1.0, 0.0, 5.0)
    actions = []
    for k in range(DIAGNOSTICS_STEPS + 1):
        if k % GUIDANCE_STEPS == 0:
            actions += loop.setpoint(k, turn)
        actions += loop.odometry(k, cruise)
    assert all(c.rudder < -NOMINAL.fin_limit for c in commanded(actions))
    assert all(a.rudder == -NOMINAL.fin_limit for a in applied(actions))
    expected = [loop.twin.step(cruise, turn).saturated() for _ in range(DIAGNOSTICS_STEPS + 1)]
    _, values = status_values(actions)
    assert (values["saturated_propeller"], values["saturated_stern_plane"], values["saturated_rudder"]) == tuple(
        sum(column) for column in zip(*expected, strict=True))
    assert values["saturated_rudder"] == DIAGNOSTICS_STEPS + 1


# --- the node's start-up line and configuration --------------------------------------------------------------------

@pytest.mark.parametrize("overrides, text", [
    ({}, "controller ready: SMC, reference lag on, period 0.02 s, waits for the setpoint every 0.1 s"),
    ({"reference_lag": False}, "controller ready: SMC, reference lag off, period 0.02 s, waits for the setpoint "
                               "every 0.1 s"),
    ({"method": "pid"}, "controller ready: PID, period 0.02 s, waits for the setpoint every 0.1 s"),
])
def test_the_ready_line_names_the_law(overrides, text):
    assert Lockstep(**overrides).port.ready() == [Log("info", text)]


def test_configure_refuses_a_guidance_period_that_is_not_a_multiple_of_the_period():
    with pytest.raises(ConfigurationError, match="'guidance_period' = 0.03 s is not a multiple of 'period'"):
        configure(*controller_settings(guidance_period=0.03))
