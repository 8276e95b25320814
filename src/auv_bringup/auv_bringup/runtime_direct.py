"""The ``direct`` runtime: the nodes' ports wired in one Python loop, with no DDS (docs/design.md §10).

Every rule of the graph is in the ports (``<package>.<node>_port``); what the transport adds is carried here:
each Emit becomes its topic's message (auv_common.wire), is encoded (CDR, the bytes the middleware sends, its
padding zeroed: auv_bringup.cdr),
written to the bag the recorder would write (same schemas, QoS metadata and log times: the latest /clock), and
handed -- deserialized where the wire rounds it (ROUNDED_ON_THE_WIRE) -- to the ports that subscribe to the
topic, which get it in the order it was emitted. A port's answer goes to the back of the queue, so the loop is
the graph's with every message delivered at once; since each port waits for exactly the input a step needs,
the order in which a topic's subscribers are served cannot change a result. The run ends when nothing is left
to deliver: after the guidance's "mission complete" the controller waits for a setpoint that never comes, and
after the simulator's stop (max-time, a collision with ``contact_action: stop``) the other ports still answer
its last state, as the graph's nodes do while the launcher lets the recorder drain -- so that a bag of every
outcome holds what the graph's holds (the controller's answer to the contact step, which the report's hull
clearance is measured on). A stop signal (:meth:`DirectRun.interrupt`) halts the simulator: no step follows the
one under way, which the other ports still answer.

What it does not carry: wall-clock rules (no timeouts can fire: every input comes at once), heartbeats, the
recorder's own status, real-time pacing (refused: --realtime needs a transport).
"""

from __future__ import annotations

import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from auv_bringup.bag_steps import RECORDING_METADATA, StepLedger
from auv_bringup.cdr import decode, encode
from auv_common import interface, qos, wire
from auv_common.port import EXIT_FAILURE, EXIT_OK, Action, Emit, Log, LogThrottle, Status, Stop

# The topics a port reads whose message has float32 fields (LaserScan: its angles, ranges, scan_time): the
# wire rounds them, so the port must read the deserialized message. Every other field a port reads is a
# float64, an integer or a string, which the CDR round trip leaves as they are: those ports read the message
# itself (test_runtimes holds the three runtimes to the same bytes).
ROUNDED_ON_THE_WIRE = frozenset({interface.SONAR})

Handler = Callable[[int, Any, float], list[Action]]


@dataclass
class DirectOutcome:
    """How a direct run ended."""

    code: int                 # the simulator's Stop: EXIT_OK (max-time), EXIT_COLLISION (contact_action stop),
                              # EXIT_FAILURE; EXIT_OK when the run ran out of messages after completion
    text: str                 # the Stop's line
    time_ns: int              # the last /clock emitted
    complete: bool            # the guidance announced the mission complete
    contacts: list[str] = field(default_factory=list)  # the contact lines, in order
    messages: int = 0         # messages emitted
    wall: float = 0.0         # s, the loop's wall time
    interrupted: int | None = None  # the stop signal that ended the run, if one did
    recording: dict[str, str] = field(default_factory=dict)  # the bag's own count of its steps (bag_steps)


def build_ports(settings: dict[str, tuple], solver: Any = None, now: float | None = None) -> dict[str, Any]:
    """{node: its port} from each node's settings (its PARAMETER_GROUPS order), as each node builds it."""
    from auv_control.controller_port import ControllerPort
    from auv_control.controller_port import configure as configure_controller
    from auv_guidance.guidance_port import GuidancePort
    from auv_sim.simulator_port import SimulatorPort
    from auv_sim.simulator_port import configure as configure_simulator
    from auv_sonar.sonar_port import SonarPort

    now = time.monotonic() if now is None else now
    loop, _, _, hull, _ = settings["simulator"]
    return {
        "sonar": SonarPort(*settings["sonar"]),
        "guidance": GuidancePort(*settings["guidance"], now=now, solver=solver),
        "controller": ControllerPort(settings["controller"][0], configure_controller(*settings["controller"])),
        "simulator": SimulatorPort(loop, configure_simulator(*settings["simulator"]), hull, now),
    }


def subscriptions(ports: dict[str, Any]) -> dict[str, list[tuple[str, Handler]]]:
    """topic -> [(node, handler)]: what each node's __init__ subscribes to, with these parameters."""
    guidance, controller = ports["guidance"], ports["controller"]
    subs: dict[str, list[tuple[str, Handler]]] = {
        interface.ODOMETRY: [("sonar", ports["sonar"].on_odometry), ("guidance", guidance.on_odometry),
                             ("controller", controller.on_odometry)],
        interface.SETPOINT: [("controller", controller.on_setpoint)],
        interface.ACTUATORS: [("simulator", ports["simulator"].on_command)],
    }
    if guidance.uses_sonar:
        subs[interface.SONAR] = [("guidance", guidance.on_scan)]
    if controller.needs_attitude_reference:
        subs[interface.ATTITUDE_REFERENCE] = [("controller", controller.on_reference)]
    return subs


class DirectRun:
    """One run of the ports in one loop, recorded to ``bag`` (or not, with ``bag=None``)."""

    def __init__(self, settings: dict[str, tuple], bag: Path | None = None, topics: tuple[str, ...] | None = None,
                 solver: Any = None, log: Callable[[str], None] | None = None,
                 observer: Callable[[Emit, tuple | None], None] | None = None) -> None:
        """``settings``: {node: its settings} (auv_bringup.direct.node_settings); ``topics``: what to record
        (the recorder's ``topics``); ``observer(emit, received)`` sees every message, with (stamp, value) as the
        subscribing ports read it (None for a topic no port reads): auv_bringup.direct's record."""
        self.ports = build_ports(settings, solver)
        self.subs = subscriptions(self.ports)
        self.topics = tuple(topics or interface.RECORDED_TOPICS)
        self.log = log or (lambda line: print(line, file=sys.stderr))
        self.observer = observer
        self.writer = None
        self.stop_signal: int | None = None
        if bag is not None:
            from auv_bringup.bag_writer import BagWriter

            self.writer = BagWriter(bag)
            for topic in self.topics:
                self.writer.add_topic(topic, interface.RECORDED_TOPICS[topic], qos.TOPIC_QOS[topic])
        try:  # start-up, not the loop's first step; the bag is open already, and finished if this is interrupted
            self.ports["simulator"].simulation.warm_up()
            self.ports["guidance"].guidance.warm_up()
        except BaseException:
            if self.writer is not None:
                self.writer.close()
            raise
        self._throttle = LogThrottle()

    def interrupt(self, signum: int) -> None:
        """A stop signal: no step after the one under way (from a signal handler: it only sets a flag)."""
        self.stop_signal = signum

    def run(self) -> DirectOutcome:
        started = time.monotonic()
        ports = self.ports
        queue: deque[tuple[str, Action]] = deque()
        for node in ("sonar", "guidance"):
            queue.extend((node, a) for a in ports[node].initial())
        from auv_sim.simulator_port import GraphCounts

        # the graph is complete by construction: the simulator starts at once
        simulator = ports["simulator"]
        simulator.on_start()
        wired = GraphCounts(simulator.loop.min_odometry_subscribers, simulator.loop.min_clock_subscribers, 1)
        queue.extend(("simulator", a) for a in simulator.on_watchdog(started, wired))
        recorded = set(self.topics) if self.writer is not None else set()
        outcome = DirectOutcome(EXIT_OK, "", 0, False)
        clock_ns = 0
        stopped = False
        ledger = StepLedger(odometry_recorded=interface.ODOMETRY in recorded)  # the bag's count, as the recorder's
        stepped = {interface.CLOCK: ledger.on_clock, interface.ODOMETRY: ledger.on_odometry}
        try:
            while queue:
                if self.stop_signal is not None and outcome.interrupted is None:
                    # no step after this one (as the composed runtime halts its simulator); the other ports still
                    # answer the last state, so that the bag ends with a whole step
                    outcome.interrupted = self.stop_signal
                    simulator.halt()
                node, action = queue.popleft()
                if isinstance(action, Emit):
                    outcome.messages += 1
                    topic = action.topic
                    if topic == interface.CLOCK:
                        clock_ns = action.t_ns
                    if topic == interface.DIAGNOSTICS:
                        self._note_status(action.payload, outcome)
                    handlers = self.subs.get(topic)
                    received = None
                    # a message is built only for the bag or a port, and encoded only for the bag or the
                    # rounding of the wire (a run without a bag encodes little more than the scans)
                    if topic in recorded or handlers:
                        msg = wire.message(action)
                        data = None
                        if topic in recorded:
                            data = encode(msg)
                            self.writer.write(topic, data, clock_ns, clock_ns)
                            if topic in stepped:
                                stepped[topic](action.t_ns)
                        if handlers:
                            if topic in ROUNDED_ON_THE_WIRE:
                                msg = decode(data or encode(msg), type(msg))
                            received = wire.port_input(topic, msg)
                    if self.observer is not None:
                        self.observer(action, received)
                    if handlers:
                        t_ns, value = received
                        now = time.monotonic()
                        for subscriber, handler in handlers:
                            queue.extend((subscriber, a) for a in handler(t_ns, value, now))
                elif isinstance(action, Log):
                    self._log(node, action)
                elif isinstance(action, Stop) and not stopped:  # the simulator's: no step follows; its last
                    stopped = True                                 # state is still answered
                    outcome.code, outcome.text = action.code, action.text
            else:
                if not outcome.complete and not stopped and outcome.interrupted is None:
                    outcome.code = EXIT_FAILURE
                    outcome.text = f"the loop stalled at t = {clock_ns / interface.NANOSECONDS:.2f} s: no port answered"
        finally:
            if self.writer is not None:
                outcome.recording = ledger.summary()
                self.writer.add_metadata(RECORDING_METADATA, outcome.recording)
                self.writer.close()
        outcome.time_ns = clock_ns
        outcome.wall = time.monotonic() - started
        return outcome

    def _note_status(self, status: Status, outcome: DirectOutcome) -> None:
        if status.name == interface.GUIDANCE_STATUS and status.message == interface.MISSION_COMPLETE:
            outcome.complete = True
        elif status.name == interface.CONTACT_STATUS:
            outcome.contacts.append(status.message)

    def _log(self, node: str, action: Log) -> None:
        if action.throttle and not self._throttle.allows((node, action.throttle), time.monotonic()):
            return
        self.log(f"[{node}] {action.level}: {action.text}")
