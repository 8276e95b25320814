"""The ``controller`` node: the dynamics controller, SMC (docs/design.md §6) or the PID baseline (docs/design.md §7).

Event-driven on /auv/odom, in lockstep with the simulator: every odometry gets exactly one command on
/auv/actuators (JointState: velocity[0] = n_p, position[1] = δ_s, position[2] = δ_r; effort = thrust
k_p n_p|n_p| in N and the fin moments M_uuδs u²δ_s, N_uuδr u²δ_r in N·m), stamped with the odometry's
time, in the order the odometry came. The same command before saturation goes out on
/auv/actuators_commanded (same layout), so that saturation rates (docs/design.md §11) can be computed from a bag.

Waiting rule. Odometry stamped on a multiple of ``guidance_period`` (0.1 s) is a guidance step: the
guidance answers it, and the command waits for the /auv/setpoint stamped with that same time (and, for
the PID, the /auv/attitude_reference of that time), so that lockstep runs are deterministic. Setpoints
and references are buffered by stamp, so they may arrive before or after their odometry; the odometry
in between is answered at once with the setpoint held from the last guidance step.

Rejected inputs. A message holding a non-finite value -- odometry, setpoint or reference -- is rejected
(logged with a rate limit, counted on /diagnostics) and is as if it had not come: it is not answered, it
does not use up its stamp and it is not the guidance's answer to a step, so a corrupted or foreign message
can never stand in for the real one (the simulator never sends a non-finite state; a guidance that only
sends non-finite setpoints is a guidance that does not answer, which ``setpoint_timeout`` covers).

Safe command. If a due setpoint (or reference) has not come within ``setpoint_timeout`` wall-clock
seconds, that odometry is answered with the safe command — fins centred, propeller at the trim speed
for the held u_d, or stopped (n_p = 0) if no valid setpoint has come yet — and a warning on
/diagnostics. The node then keeps going: until the guidance is heard again it answers every odometry
at once with the safe command (no more waiting, so a real-time run survives a slow or finished
guidance), after which the laws resume with the newest setpoint. An off-step odometry before any
setpoint and a law result that is not finite get the safe command too; the laws' states never see a
rejected value.

Reference lag (``reference_lag``, SMC only, default true): (q_d, r_d) pass through the MPC's inner-loop
lag (15) before the SMC — docs/design.md §6's ``mpc_reference_lag``. The node cannot tell which law the guidance
runs, so the launcher sets it false for LOS+SMC; its time constants ``lag.*`` must be the MPC's T1, T2.
The SMC's gains are ``smc.*`` (``smc.conditional_integration`` adds anti-windup to (35)), the PID's
``pid.*``, the nominal vehicle ``vehicle.*`` (the simulator's defaults; never the uncertain plant).

/diagnostics, every ``diagnostics_period`` of simulation time and on events (a rejected input, a safe
command, a timeout): method, starting_up (docs/design.md §6 start-up rule), the counters of rejected inputs, safe
commands and timeouts, and how often each actuator saturated.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass
from typing import Generic, TypeVar

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState

from auv_common import interface, qos
from auv_common.fields import spec
from auv_common.interface import NANOSECONDS
from auv_common.messages import (
    MessageError,
    attitude_reference_from_message,
    diagnostics_message,
    joint_state_message,
    ns_from_stamp,
    setpoint_from_message,
    state_from_odometry,
)
from auv_common.node_main import main_for
from auv_common.parameters import ConfigurationError, declare_dataclasses
from auv_control.controller import ControllerSettings, DynamicsController, Setpoint, actuator_efforts
from auv_control.output import ControlOutput
from auv_control.pid import AttitudeReference, PidGains
from auv_control.reference import ReferenceLagSettings
from auv_control.smc import SmcGains
from auv_model.remus100 import Remus100

_SURGE = 5  # index of u in the state [ξ, η, ζ, θ, ψ, u, v, w, q, r]

T = TypeVar("T")


@dataclass(frozen=True)
class GuidanceInput:
    """When the node waits for the guidance, and how long."""

    guidance_period: float = spec(0.1, "T", "s", "guidance period: odometry stamped on a multiple of it waits for "
                                  "the setpoint of that stamp", minimum=1e-3, maximum=10.0)
    setpoint_timeout: float = spec(2.0, "", "s (wall)", "longest wait for a due setpoint before the safe command",
                                   minimum=0.01, maximum=3600.0)
    diagnostics_period: float = spec(1.0, "", "s", "simulation time between /diagnostics messages",
                                     minimum=0.01, maximum=3600.0)


class StampedInput(Generic[T]):
    """Messages buffered by stamp and taken in stamp order as the odometry reaches them.

    ``value`` is the newest one taken (held between guidance steps), ``stamp`` its stamp. Only valid
    values are put: a rejected message is not an answer. Only the guidance's answers can be put: a stamp on
    the guidance grid, newer than what is held and at most one guidance period ahead of the newest odometry
    (the simulator steps only once this node has answered, so the guidance can never be further ahead).
    Anything else is refused, so that the buffer stays bounded and a foreign message stamped in the future
    can never be taken later as the guidance's answer; a second message for a stamp already buffered is
    refused too (the first one is the answer).
    """

    def __init__(self, guidance_period_ns: int) -> None:
        self.guidance_period_ns = guidance_period_ns
        self.pending: dict[int, T] = {}
        self.value: T | None = None
        self.stamp = -1

    def put(self, t_ns: int, value: T, newest_odometry_ns: int) -> str | None:
        """Buffer ``value`` for ``t_ns``; None, or why it was refused."""
        if t_ns <= self.stamp:
            return "older than the one held"  # obsolete
        if t_ns % self.guidance_period_ns:
            return "not stamped on a guidance step"
        if t_ns > max(newest_odometry_ns, 0) + self.guidance_period_ns:
            return "stamped ahead of any odometry the guidance can have answered"
        if t_ns in self.pending:
            return "a second message for a step already answered"
        self.pending[t_ns] = value
        return None

    def take_until(self, t_ns: int) -> None:
        for stamp in sorted(s for s in self.pending if s <= t_ns):
            value = self.pending.pop(stamp)
            if stamp > self.stamp:
                self.stamp, self.value = stamp, value


# the node's parameters: (dataclass, name prefix), declared in this order; configure() builds the node's
# core from them -- auv-launch runs both before it starts the node
PARAMETER_GROUPS = ((GuidanceInput, ""), (ControllerSettings, ""), (SmcGains, "smc."), (PidGains, "pid."),
                    (ReferenceLagSettings, "lag."), (Remus100, "vehicle."))


def configure(inputs: GuidanceInput, settings: ControllerSettings, smc: SmcGains, pid: PidGains,
              lag: ReferenceLagSettings, vehicle: Remus100) -> DynamicsController:
    """The controller core from the node's parameters (no rclpy); ConfigurationError when they do not fit."""
    if round(inputs.guidance_period * NANOSECONDS) % round(settings.period * NANOSECONDS):
        raise ConfigurationError(f"'guidance_period' = {inputs.guidance_period:g} s is not a multiple of "
                                 f"'period' = {settings.period:g} s", ("guidance_period", "period"))
    try:
        return DynamicsController(settings, smc, pid, lag, vehicle)
    except ValueError as exc:
        raise ConfigurationError(str(exc)) from None


class ControllerNode(Node):
    """rclpy wrapper around :class:`auv_control.controller.DynamicsController`."""

    def __init__(self) -> None:
        super().__init__("controller")
        parameters = declare_dataclasses(self, *PARAMETER_GROUPS)
        self.inputs, settings = parameters[:2]
        self.controller = controller = configure(*parameters)
        self.period_ns = round(settings.period * NANOSECONDS)
        self.guidance_period_ns = round(self.inputs.guidance_period * NANOSECONDS)
        self.diagnostics_ns = round(self.inputs.diagnostics_period * NANOSECONDS)
        self.next_diagnostics_ns = 0

        self.odometry: deque[tuple[int, tuple[float, ...]]] = deque()  # waiting to be answered, in order
        self.last_odometry_ns = -1
        self.waiting_since: float | None = None  # wall time the head of the queue began to wait
        self.setpoints: StampedInput[Setpoint] = StampedInput(self.guidance_period_ns)
        self.references: StampedInput[AttitudeReference] = StampedInput(self.guidance_period_ns)
        self.required = {"setpoint", "reference"} if controller.needs_attitude_reference else {"setpoint"}
        self.stale = False  # a due setpoint timed out and the guidance has not been heard since
        self.heard: set[str] = set()
        self.event = False  # something worth an immediate /diagnostics message happened
        self.counters = {"commands": 0, "rejected_odometry": 0, "rejected_setpoints": 0, "rejected_references": 0,
                         "rejected_results": 0, "unexpected_setpoints": 0,
                         "unexpected_references": 0, "out_of_order_odometry": 0, "setpoint_timeouts": 0,
                         "safe_commands": 0, "saturated_propeller": 0, "saturated_stern_plane": 0,
                         "saturated_rudder": 0}

        self.command_pub = self.create_publisher(JointState, interface.ACTUATORS, qos.LOCKSTEP)
        self.commanded_pub = self.create_publisher(JointState, interface.ACTUATORS_COMMANDED, qos.LOCKSTEP)
        self.diag_pub = self.create_publisher(DiagnosticArray, interface.DIAGNOSTICS, qos.DIAGNOSTICS)
        self.create_subscription(Odometry, interface.ODOMETRY, self.on_odometry, qos.LOCKSTEP)
        self.create_subscription(TwistStamped, interface.SETPOINT, self.on_setpoint, qos.LOCKSTEP)
        if controller.needs_attitude_reference:
            self.create_subscription(JointState, interface.ATTITUDE_REFERENCE, self.on_reference, qos.LOCKSTEP)
        self.create_timer(0.05, self.on_watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))
        lag_text = (f", reference lag {'on' if controller.lag is not None else 'off'}"
                    if controller.smc is not None else "")
        self.get_logger().info(f"controller ready: {settings.method.upper()}{lag_text}, period {settings.period:g} s, "
                               f"waits for the setpoint every {self.inputs.guidance_period:g} s")

    # -- inputs -----------------------------------------------------------------------------------------
    def on_odometry(self, msg: Odometry) -> None:
        t_ns = ns_from_stamp(msg.header.stamp)
        if t_ns <= self.last_odometry_ns:
            self.counters["out_of_order_odometry"] += 1
            return
        try:
            state = state_from_odometry(msg)
        except MessageError as exc:
            self.reject("rejected_odometry", f"rejected odometry at t = {t_ns / NANOSECONDS:.2f} s: {exc}")
            return
        self.last_odometry_ns = t_ns
        self.odometry.append((t_ns, state))
        self.answer_ready()

    def on_setpoint(self, msg: TwistStamped) -> None:
        self.take(msg, lambda m: Setpoint(*setpoint_from_message(m)), self.setpoints, "setpoints", "setpoint",
                  "setpoint")

    def on_reference(self, msg: JointState) -> None:
        self.take(msg, lambda m: AttitudeReference(*attitude_reference_from_message(m)), self.references,
                  "references", "attitude reference", "reference")

    def take(self, msg, convert, store, counted: str, what: str, kind: str) -> None:
        """Buffer a guidance message by its stamp; a malformed one is rejected, and one the guidance cannot have
        sent (see StampedInput) is refused: neither is an answer. An obsolete one is dropped quietly."""
        t_ns = ns_from_stamp(msg.header.stamp)
        try:
            value = convert(msg)
        except MessageError as exc:
            self.reject(f"rejected_{counted}", f"rejected {what} at t = {t_ns / NANOSECONDS:.2f} s: {exc}")
            return
        refused = store.put(t_ns, value, self.last_odometry_ns)
        if refused is not None and not refused.startswith("older"):
            self.reject(f"unexpected_{counted}", f"refused {what} at t = {t_ns / NANOSECONDS:.2f} s: {refused}")
            return
        self.hear(kind)

    def reject(self, counter: str, text: str) -> None:
        self.counters[counter] += 1
        self.event = True
        self.get_logger().warn(text, throttle_duration_sec=1.0)

    def hear(self, kind: str) -> None:
        self.heard.add(kind)
        if self.stale and self.required <= self.heard:
            self.stale = False
            self.get_logger().info("the guidance answers again; control resumes")
        self.answer_ready()

    def on_watchdog(self) -> None:
        if self.waiting_since is not None:
            self.answer_ready()

    # -- the step ---------------------------------------------------------------------------------------
    def answered(self, t_ns: int) -> bool:
        """The guidance's messages for the guidance step ``t_ns`` have come (valid or not)."""
        return self.setpoints.stamp == t_ns and ("reference" not in self.required or self.references.stamp == t_ns)

    def answer_ready(self) -> None:
        """Answer the queued odometry in order, up to the first guidance step still waiting for its setpoint."""
        while self.odometry:
            t_ns, state = self.odometry[0]
            self.setpoints.take_until(t_ns)
            self.references.take_until(t_ns)
            due = t_ns % self.guidance_period_ns == 0
            if due and not self.stale and not self.answered(t_ns):
                now = time.monotonic()
                if self.waiting_since is None:
                    self.waiting_since = now
                if now - self.waiting_since <= self.inputs.setpoint_timeout:
                    return  # wait for the guidance's answer to this odometry
                self.time_out(t_ns)
            self.odometry.popleft()
            self.waiting_since = None
            self.answer(t_ns, state)

    def time_out(self, t_ns: int) -> None:
        self.counters["setpoint_timeouts"] += 1
        self.stale, self.event = True, True
        self.heard.clear()
        missing = "setpoint and attitude reference" if "reference" in self.required else "setpoint"
        self.get_logger().warn(f"no {missing} for t = {t_ns / NANOSECONDS:.2f} s within setpoint_timeout = "
                               f"{self.inputs.setpoint_timeout:g} s; safe command until the guidance answers again")

    def answer(self, t_ns: int, state: tuple[float, ...]) -> None:
        held = self.setpoints.value
        reference = self.references.value
        if self.stale or held is None or (reference is None and "reference" in self.required):
            out = self.controller.safe(held.surge_speed if held is not None else None)
        else:
            out = self.controller.step(state, held, reference)
            if out.rejected:
                self.reject("rejected_results", f"the {self.controller.settings.method.upper()} law gave a "
                                                f"non-finite result at t = {t_ns / NANOSECONDS:.2f} s; safe command")
        if out.rejected:
            self.counters["safe_commands"] += 1
            self.event = True
        self.publish(out, t_ns, state[_SURGE])

    def publish(self, out: ControlOutput, t_ns: int, surge: float) -> None:
        vehicle = self.controller.vehicle
        for publisher, command in ((self.commanded_pub, out.commanded), (self.command_pub, out.applied)):
            publisher.publish(joint_state_message(command.propeller_speed, command.stern_plane, command.rudder,
                                                  t_ns, actuator_efforts(vehicle, command, surge)))
        self.counters["commands"] += 1
        for name, saturated in zip(("propeller", "stern_plane", "rudder"), out.saturated(), strict=True):
            self.counters[f"saturated_{name}"] += int(saturated)
        if self.event or t_ns >= self.next_diagnostics_ns:
            self.event = False
            self.next_diagnostics_ns = (t_ns // self.diagnostics_ns + 1) * self.diagnostics_ns
            self.publish_diagnostics(t_ns)

    def publish_diagnostics(self, t_ns: int) -> None:
        c = self.controller
        degraded = self.stale or any(v for k, v in self.counters.items()
                                     if k.startswith(("rejected", "unexpected", "setpoint_timeouts", "safe",
                                                      "out_of_order")))
        level = DiagnosticStatus.WARN if degraded else DiagnosticStatus.OK
        message = "safe command: no setpoint" if self.stale else "controlling"
        values = [
            ("time", t_ns / NANOSECONDS), ("method", c.settings.method), ("reference_lag", c.lag is not None),
            ("starting_up", c.starting_up), ("stale", self.stale),
            # the limits the saturation counts are taken against, and which vehicle the laws model
            ("fin_limit", c.vehicle.fin_limit), ("max_propeller_speed", c.vehicle.max_propeller_speed),
            ("vehicle_digest", c.vehicle.digest()),
        ] + list(self.counters.items())
        self.diag_pub.publish(diagnostics_message(t_ns, interface.CONTROLLER_STATUS, message, values, level))


def main() -> None:
    main_for("controller", ControllerNode)


if __name__ == "__main__":
    main()
