"""The controller's lockstep rules, ROS-free (docs/design.md §10): the port the ``controller`` node drives.

Every odometry gets exactly one command, stamped with the odometry's time and in the order the odometry
came: the law's command before saturation on /auv/actuators_commanded, then the applied one on
/auv/actuators (payload (n_p, δ_s, δ_r, efforts), :func:`~auv_control.controller.actuator_efforts`).

Waiting rule. Odometry stamped on a multiple of ``guidance_period`` is a guidance step: its command waits
for the setpoint of that stamp (and, for the PID, the attitude reference of that stamp). Setpoints and
references are buffered by stamp (:class:`StampedInput`), so they may come before or after their odometry;
the odometry in between is answered at once with the setpoint held from the last guidance step. Odometry
stamped at or before the newest one is out of order: dropped and counted (time only moves forward).

Rejected inputs (a :class:`~auv_common.messages.MessageError` in place of the value) are as if they had not
come: logged with a rate limit, counted, not answered, and they use up no stamp. A guidance message that the
guidance cannot have sent (see :class:`StampedInput`) is refused and counted the same way.

Safe command. A guidance step whose setpoint (or reference) has not come within ``setpoint_timeout``
wall-clock seconds (``now``, checked on every input and on :meth:`ControllerPort.on_watchdog`) is answered
with the safe command -- fins centred, propeller at the trim for the held u_d, or stopped before any
setpoint -- with a warning. Until the guidance is heard again every odometry is then answered at once
with the safe command; after that the law resumes with the newest setpoint. An off-step odometry before
any setpoint, and a law result that is not finite, get the safe command too.

/diagnostics, every ``diagnostics_period`` of simulation time and with the next command after an event
(a rejected or refused input, a safe command, a timeout).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Generic, TypeVar

from auv_common import interface
from auv_common.fields import spec
from auv_common.interface import NANOSECONDS
from auv_common.port import OK, WARN, Action, Emit, Log, Status
from auv_common.settings import ConfigurationError
from auv_control.controller import ControllerSettings, DynamicsController, Setpoint, actuator_efforts
from auv_control.output import ControlOutput
from auv_control.pid import AttitudeReference, PidGains
from auv_control.reference import ReferenceLagSettings
from auv_control.smc import SmcGains
from auv_model.remus100 import Remus100
from auv_model.state import SURGE

T = TypeVar("T")

SETPOINT, REFERENCE = "setpoint", "reference"  # the guidance's two kinds of answer
REJECTED = "rejected"  # the throttle kind of every rejected or refused input's warning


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


class ControllerPort:
    """The controller node's rules over :class:`~auv_control.controller.DynamicsController`; ``now`` is
    wall-clock seconds. Each handler returns the actions to carry out, in order."""

    def __init__(self, inputs: GuidanceInput, controller: DynamicsController) -> None:
        self.inputs, self.controller = inputs, controller
        self.guidance_period_ns = round(inputs.guidance_period * NANOSECONDS)
        self.diagnostics_ns = round(inputs.diagnostics_period * NANOSECONDS)
        self.next_diagnostics_ns = 0

        self.odometry: deque[tuple[int, tuple[float, ...]]] = deque()  # waiting to be answered, in order
        self.last_odometry_ns = -1
        self.answered_ns = -1  # the stamp of the last command sent (the heartbeat's)
        self.waiting_since: float | None = None  # wall time the head of the queue began to wait
        self.setpoints: StampedInput[Setpoint] = StampedInput(self.guidance_period_ns)
        self.references: StampedInput[AttitudeReference] = StampedInput(self.guidance_period_ns)
        self.required = {SETPOINT, REFERENCE} if controller.needs_attitude_reference else {SETPOINT}
        self.stale = False  # a due setpoint timed out and the guidance has not been heard since
        self.heard: set[str] = set()
        self.event = False  # something worth an immediate /diagnostics message happened
        self.counters = {"commands": 0, "rejected_odometry": 0, "rejected_setpoints": 0, "rejected_references": 0,
                         "rejected_results": 0, "unexpected_setpoints": 0,
                         "unexpected_references": 0, "out_of_order_odometry": 0, "setpoint_timeouts": 0,
                         "safe_commands": 0, "saturated_propeller": 0, "saturated_stern_plane": 0,
                         "saturated_rudder": 0}

    @property
    def needs_attitude_reference(self) -> bool:
        """The PID waits for /auv/attitude_reference too; the SMC reads none."""
        return REFERENCE in self.required

    def ready(self) -> list[Action]:
        """The node's start-up line."""
        c = self.controller
        settings = c.settings
        lag_text = f", reference lag {'on' if c.lag is not None else 'off'}" if c.smc is not None else ""
        return [Log("info", f"controller ready: {settings.method.upper()}{lag_text}, period {settings.period:g} s, "
                            f"waits for the setpoint every {self.inputs.guidance_period:g} s")]

    # -- inputs -----------------------------------------------------------------------------------------
    def on_odometry(self, t_ns: int, state: tuple[float, ...] | Exception, now: float) -> list[Action]:
        """Queue the odometry and answer what is ready; out of order (stamp not newer): dropped and counted;
        rejected: counted and logged, as if it had not come."""
        if t_ns <= self.last_odometry_ns:
            self.counters["out_of_order_odometry"] += 1
            return []
        if isinstance(state, Exception):
            return [self.reject("rejected_odometry", f"rejected odometry at t = {t_ns / NANOSECONDS:.2f} s: {state}")]
        self.last_odometry_ns = t_ns
        self.odometry.append((t_ns, state))
        return self.answer_ready(now)

    def on_setpoint(self, t_ns: int, value: tuple[float, ...] | Exception, now: float) -> list[Action]:
        """The guidance's (u_d, q_d, r_d, q_d', r_d') for the step ``t_ns``."""
        setpoint = value if isinstance(value, Exception) else Setpoint(*value)
        return self.take(t_ns, setpoint, self.setpoints, "setpoints", "setpoint", SETPOINT, now)

    def on_reference(self, t_ns: int, value: tuple[float, ...] | Exception, now: float) -> list[Action]:
        """The guidance's (θ_ed, ψ_ed, θ_ed', ψ_ed', θ_F, ψ_F) for the step ``t_ns``; the SMC reads none (the
        node does not subscribe to them), so without the PID one is ignored."""
        if not self.needs_attitude_reference:
            return []
        reference = value if isinstance(value, Exception) else AttitudeReference(*value)
        return self.take(t_ns, reference, self.references, "references", "attitude reference", REFERENCE, now)

    def on_watchdog(self, now: float) -> list[Action]:
        """A wall-clock tick: a guidance step waiting past ``setpoint_timeout`` gets the safe command."""
        if self.waiting_since is not None:
            return self.answer_ready(now)
        return []

    def take(self, t_ns: int, value, store: StampedInput, counted: str, what: str, kind: str,
             now: float) -> list[Action]:
        """Buffer a guidance message by its stamp; a malformed one is rejected, and one the guidance cannot have
        sent (see StampedInput) is refused: neither is an answer. An obsolete one is dropped quietly."""
        if isinstance(value, Exception):
            return [self.reject(f"rejected_{counted}", f"rejected {what} at t = {t_ns / NANOSECONDS:.2f} s: {value}")]
        refused = store.put(t_ns, value, self.last_odometry_ns)
        if refused is not None and not refused.startswith("older"):
            return [self.reject(f"unexpected_{counted}", f"refused {what} at t = {t_ns / NANOSECONDS:.2f} s: "
                                                         f"{refused}")]
        return self.hear(kind, now)

    def reject(self, counter: str, text: str) -> Log:
        self.counters[counter] += 1
        self.event = True
        return Log("warn", text, REJECTED)

    def hear(self, kind: str, now: float) -> list[Action]:
        actions: list[Action] = []
        self.heard.add(kind)
        if self.stale and self.required <= self.heard:
            self.stale = False
            actions.append(Log("info", "the guidance answers again; control resumes"))
        return actions + self.answer_ready(now)

    # -- the step ---------------------------------------------------------------------------------------
    def answered(self, t_ns: int) -> bool:
        """The guidance's messages for the guidance step ``t_ns`` have come."""
        return self.setpoints.stamp == t_ns and (REFERENCE not in self.required or self.references.stamp == t_ns)

    def answer_ready(self, now: float) -> list[Action]:
        """Answer the queued odometry in order, up to the first guidance step still waiting for its setpoint."""
        actions: list[Action] = []
        while self.odometry:
            t_ns, state = self.odometry[0]
            self.setpoints.take_until(t_ns)
            self.references.take_until(t_ns)
            due = t_ns % self.guidance_period_ns == 0
            if due and not self.stale and not self.answered(t_ns):
                if self.waiting_since is None:
                    self.waiting_since = now
                if now - self.waiting_since <= self.inputs.setpoint_timeout:
                    return actions  # wait for the guidance's answer to this odometry
                actions.append(self.time_out(t_ns))
            self.odometry.popleft()
            self.waiting_since = None
            actions += self.answer(t_ns, state)
        return actions

    def time_out(self, t_ns: int) -> Log:
        self.counters["setpoint_timeouts"] += 1
        self.stale, self.event = True, True
        self.heard.clear()
        missing = "setpoint and attitude reference" if REFERENCE in self.required else "setpoint"
        return Log("warn", f"no {missing} for t = {t_ns / NANOSECONDS:.2f} s within setpoint_timeout = "
                           f"{self.inputs.setpoint_timeout:g} s; safe command until the guidance answers again")

    def answer(self, t_ns: int, state: tuple[float, ...]) -> list[Action]:
        actions: list[Action] = []
        held = self.setpoints.value
        reference = self.references.value
        if self.stale or held is None or (reference is None and REFERENCE in self.required):
            out = self.controller.safe(held.surge_speed if held is not None else None)
        else:
            out = self.controller.step(state, held, reference)
            if out.rejected:
                actions.append(self.reject("rejected_results", f"the {self.controller.settings.method.upper()} law "
                                                               f"gave a non-finite result at t = "
                                                               f"{t_ns / NANOSECONDS:.2f} s; safe command"))
        if out.rejected:
            self.counters["safe_commands"] += 1
            self.event = True
        return actions + self.commands(out, t_ns, state[SURGE])

    def heartbeat_values(self) -> tuple[tuple[str, object], ...]:
        """What the node's heartbeat carries (docs/design.md §10): the stamp of the last command."""
        return ((interface.HEARTBEAT_ANSWERED, self.answered_ns),)

    def commands(self, out: ControlOutput, t_ns: int, surge: float) -> list[Action]:
        """The commanded and the applied command of ``out``, then the /diagnostics if one is due."""
        self.answered_ns = t_ns
        vehicle = self.controller.vehicle
        actions: list[Action] = [
            Emit(topic, t_ns, (command.propeller_speed, command.stern_plane, command.rudder,
                               actuator_efforts(vehicle, command, surge)))
            for topic, command in ((interface.ACTUATORS_COMMANDED, out.commanded), (interface.ACTUATORS, out.applied))]
        self.counters["commands"] += 1
        for name, saturated in zip(("propeller", "stern_plane", "rudder"), out.saturated(), strict=True):
            self.counters[f"saturated_{name}"] += int(saturated)
        if self.event or t_ns >= self.next_diagnostics_ns:
            self.event = False
            self.next_diagnostics_ns = (t_ns // self.diagnostics_ns + 1) * self.diagnostics_ns
            actions.append(self.diagnostics(t_ns))
        return actions

    def diagnostics(self, t_ns: int) -> Emit:
        c = self.controller
        degraded = self.stale or any(v for k, v in self.counters.items()
                                     if k.startswith(("rejected", "unexpected", "setpoint_timeouts", "safe",
                                                      "out_of_order")))
        message = "safe command: no setpoint" if self.stale else "controlling"
        values = (
            ("time", t_ns / NANOSECONDS), ("method", c.settings.method), ("reference_lag", c.lag is not None),
            ("starting_up", c.starting_up), ("stale", self.stale),
            # the limits the saturation counts are taken against, and which vehicle the laws model
            ("fin_limit", c.vehicle.fin_limit), ("max_propeller_speed", c.vehicle.max_propeller_speed),
            ("vehicle_digest", c.vehicle.digest()),
        ) + tuple(self.counters.items())
        return Emit(interface.DIAGNOSTICS, t_ns,
                    Status(interface.CONTROLLER_STATUS, message, values, WARN if degraded else OK))
