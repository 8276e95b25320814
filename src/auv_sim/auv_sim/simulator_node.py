"""The ``simulator`` node: owns simulation time and steps the REMUS 100 plant (docs/design.md §10).

Lockstep (default): publish /clock and /auv/odom at t_k, wait for the /auv/actuators command stamped
t_k, integrate to t_{k+1}, repeat. Real-time mode (``realtime_rate`` > 0): the same loop paced by a wall
clock at ``realtime_rate`` × real time, integrating with the latest command. Either way a command that
does not come within ``command_timeout`` wall-clock seconds ends the node with exit code 1 and one
error line, and a non-finite command is rejected (logged, counted) with the last valid one held.

Contact: every state is checked against the obstacles (the same ``sphere_centers`` … parameters as the
sonar's, ground truth) with the hull capsule ``hull.*`` (:mod:`auv_model.hull`). A contact is published on
/auv/contact (a Marker, kept for late joiners) and /diagnostics (status ``auv_sim/contact``). With
``contact_action: stop`` (the default) the node then ends with exit code 3 (:data:`EXIT_COLLISION`) and
the one line "collision with obstacle k at t = … s, penetration … m"; with ``continue`` the run goes on
and the contacts are counted.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty
from visualization_msgs.msg import Marker

from auv_common import interface, qos
from auv_common.fields import spec
from auv_common.interface import NANOSECONDS
from auv_common.messages import (
    MessageError,
    actuators_from_joint_state,
    clock_message,
    contact_marker,
    diagnostics_message,
    ns_from_stamp,
    odometry_message,
)
from auv_common.node_main import EXIT_COLLISION, EXIT_FAILURE, EXIT_OK, NodeExit, main_for
from auv_common.parameters import ConfigurationError, declare_dataclasses
from auv_model.hull import HullSettings
from auv_model.remus100 import Remus100
from auv_model.state import Actuators
from auv_model.world import WorldParameters
from auv_sim.contact import Contact
from auv_sim.simulation import DivergedError, Simulation, SimulationSettings

CONTACT_ACTIONS = ("stop", "continue")


@dataclass(frozen=True)
class LoopSettings:
    """How the node paces the simulation and when it gives up."""

    realtime_rate: float = spec(0.0, "", "×", "0: lockstep; > 0: paced at this multiple of real time",
                                minimum=0.0, maximum=1000.0)
    command_timeout: float = spec(10.0, "", "s (wall)", "longest wait for an actuator command before failing",
                                  minimum=0.01, maximum=3600.0)
    startup_timeout: float = spec(30.0, "", "s (wall)", "longest wait for the graph before the first step",
                                  minimum=0.01, maximum=3600.0)
    min_odometry_subscribers: int = spec(1, "", "", "subscribers /auv/odom must have before the first step",
                                         minimum=0, maximum=100)
    min_clock_subscribers: int = spec(0, "", "", "subscribers /clock must have before the first step (the "
                                      "launcher counts the nodes on sim time and the recorder)", minimum=0, maximum=100)
    wait_for_start: bool = spec(False, "", "", "also wait for the launcher's /auv/start (it sends it once every "
                                "node's endpoints are discovered, so that no first message is lost)")
    max_time: float = spec(0.0, "", "s", "stop (exit 0) at this simulation time; 0: run until stopped",
                           minimum=0.0, maximum=1e6)
    diagnostics_period: float = spec(1.0, "", "s", "simulation time between /diagnostics messages",
                                     minimum=0.01, maximum=3600.0)
    contact_action: str = spec("stop", "", "", "when the hull touches an obstacle: 'stop' (exit code 3, a failed "
                               "mission) or 'continue' (count the contacts and go on)")

    def __post_init__(self) -> None:
        if self.contact_action not in CONTACT_ACTIONS:
            raise ValueError(f"'contact_action' = {self.contact_action!r} is not one of {', '.join(CONTACT_ACTIONS)}")


# the node's parameters: (dataclass, name prefix), declared in this order; configure() builds the node's
# core from them -- auv-launch runs both before it starts the node
PARAMETER_GROUPS = ((LoopSettings, ""), (SimulationSettings, ""), (WorldParameters, ""), (HullSettings, "hull."),
                    (Remus100, "vehicle."))
FINAL_ACK_TIMEOUT = 2.0  # s (wall): at max_time, how long the last messages may take to be acknowledged


def configure(loop: LoopSettings, settings: SimulationSettings, world: WorldParameters, hull: HullSettings,
              vehicle: Remus100) -> Simulation:
    """The simulation from the node's parameters (no rclpy); ConfigurationError when they do not fit."""
    try:
        return Simulation(settings, vehicle, world.world(), hull)
    except ValueError as exc:
        raise ConfigurationError(str(exc)) from None


class SimulatorNode(Node):
    """rclpy wrapper around :class:`auv_sim.simulation.Simulation`."""

    def __init__(self) -> None:
        super().__init__("simulator")
        self.loop, settings, _, self.hull, _ = parameters = declare_dataclasses(self, *PARAMETER_GROUPS)
        self.simulation = configure(*parameters)
        self.max_steps = round(self.loop.max_time / settings.step_period) if self.loop.max_time else None
        self.diagnostics_every = max(1, round(self.loop.diagnostics_period / settings.step_period))

        self.clock_pub = self.create_publisher(ClockMsg, interface.CLOCK, qos.CLOCK)
        self.odom_pub = self.create_publisher(Odometry, interface.ODOMETRY, qos.LOCKSTEP)
        self.diag_pub = self.create_publisher(DiagnosticArray, interface.DIAGNOSTICS, qos.DIAGNOSTICS)
        self.contact_pub = self.create_publisher(Marker, interface.CONTACT, qos.TOPIC_QOS[interface.CONTACT])
        self.command_sub = self.create_subscription(JointState, interface.ACTUATORS, self.on_command, qos.LOCKSTEP)

        self.started = False
        self.start_received = not self.loop.wait_for_start
        if self.loop.wait_for_start:
            self.create_subscription(Empty, interface.START, self.on_start, qos.LATCHED)
        self.stale_commands = 0
        self.last_command_wall = time.monotonic()
        self.created_wall = time.monotonic()
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.05, self.on_watchdog, clock=wall)
        self.pace_timer = None
        if self.loop.realtime_rate > 0.0:
            self.pace_timer = self.create_timer(settings.step_period / self.loop.realtime_rate, self.on_pace,
                                                clock=wall, autostart=False)
        mode = f"real time × {self.loop.realtime_rate:g}" if self.pace_timer else "lockstep"
        self.get_logger().info(f"REMUS 100 simulator ready ({mode}, step {settings.step_period:g} s)")

    # -- the loop ---------------------------------------------------------------------------------------
    def publish_state(self) -> None:
        t_ns = self.simulation.time_ns
        self.clock_pub.publish(clock_message(t_ns))
        self.odom_pub.publish(odometry_message(self.simulation.state, t_ns))
        if self.simulation.step_index % self.diagnostics_every == 0:
            self.publish_diagnostics()
        self.publish_contacts()

    def advance(self, command: Actuators | None) -> None:
        try:
            self.simulation.step(command)
        except DivergedError as exc:
            raise NodeExit(EXIT_FAILURE, str(exc)) from None
        if self.max_steps is not None and self.simulation.step_index >= self.max_steps:
            self.publish_state()
            self.finish(EXIT_OK, f"reached max_time = {self.loop.max_time:g} s")
        self.publish_state()

    def finish(self, code: int, text: str) -> None:
        """End the node once the last messages are acknowledged: they must not be lost with the process."""
        for publisher in (self.clock_pub, self.odom_pub, self.diag_pub, self.contact_pub):
            publisher.wait_for_all_acked(Duration(seconds=FINAL_ACK_TIMEOUT))
        raise NodeExit(code, text)

    def publish_contacts(self) -> None:
        """The contacts that began at the state just published; stop on the first unless told to go on."""
        contacts: list[Contact] = self.simulation.new_contacts
        for contact in contacts:
            self.contact_pub.publish(contact_marker(contact.obstacle, contact.point, self.hull.diameter,
                                                    contact.describe(), contact.time_ns))
            self.publish_diagnostics(contact)
            if self.loop.contact_action == "continue":
                self.get_logger().error(f"{contact.describe()} (contact {len(self.simulation.contacts.contacts)}; "
                                        f"contact_action = continue)")
        if contacts and self.loop.contact_action == "stop":
            self.finish(EXIT_COLLISION, contacts[0].describe())

    def on_command(self, msg: JointState) -> None:
        """A rejected command is as if it had not come: in real time the last valid one stays held, in
        lockstep the step waits for a valid command with its stamp (a corrupted or foreign message cannot
        take the controller's place, and command_timeout counts from the last command that took a step)."""
        try:
            command = Actuators(*actuators_from_joint_state(msg))
        except MessageError as exc:
            self.simulation.rejected_commands += 1
            self.get_logger().warn(f"rejected actuator command: {exc}; holding the last valid one",
                                   throttle_duration_sec=1.0)
            return
        if self.pace_timer is not None:  # real time: the latest valid command is held until the next tick
            self.last_command_wall = time.monotonic()
            self.simulation.held_command = command
            return
        if not self.started or ns_from_stamp(msg.header.stamp) != self.simulation.time_ns:
            self.stale_commands += 1  # not the answer to this step: it does not take it, nor stop the timeout
            return
        self.last_command_wall = time.monotonic()
        self.advance(command)

    def on_start(self, _msg: Empty) -> None:
        self.start_received = True

    def on_pace(self) -> None:
        self.advance(None)

    def on_watchdog(self) -> None:
        now = time.monotonic()
        if not self.started:
            # matched endpoints, not just discovered ones: a reliable writer that has matched its readers
            # delivers every message, so the first odometry cannot be lost
            if (self.start_received
                    and self.odom_pub.get_subscription_count() >= self.loop.min_odometry_subscribers
                    and self.clock_pub.get_subscription_count() >= self.loop.min_clock_subscribers
                    and self.command_sub.get_publisher_count() >= 1):
                self.started = True
                self.last_command_wall = now
                self.publish_state()
                if self.pace_timer is not None:
                    self.pace_timer.reset()
            elif now - self.created_wall > self.loop.startup_timeout:
                missing = [what for what, ok in (
                    (f"{interface.START} from the launcher", self.start_received),
                    (f"{self.loop.min_odometry_subscribers} {interface.ODOMETRY} subscriber(s) "
                     f"(have {self.odom_pub.get_subscription_count()})",
                     self.odom_pub.get_subscription_count() >= self.loop.min_odometry_subscribers),
                    (f"{self.loop.min_clock_subscribers} {interface.CLOCK} subscriber(s)",
                     self.clock_pub.get_subscription_count() >= self.loop.min_clock_subscribers),
                    (f"an {interface.ACTUATORS} publisher", self.command_sub.get_publisher_count() >= 1)) if not ok]
                raise NodeExit(EXIT_FAILURE, f"not started within startup_timeout = {self.loop.startup_timeout:g} s: "
                                             f"no {', no '.join(missing)}")
            return
        if now - self.last_command_wall > self.loop.command_timeout:
            t = self.simulation.time_ns / NANOSECONDS
            raise NodeExit(EXIT_FAILURE, f"no actuator command on {interface.ACTUATORS} for t = {t:.2f} s within "
                                         f"command_timeout = {self.loop.command_timeout:g} s; stopping")

    def publish_diagnostics(self, contact: Contact | None = None) -> None:
        sim = self.simulation
        t = sim.time_ns / NANOSECONDS
        applied = sim.applied
        monitor = sim.contacts
        if contact is not None:
            self.diag_pub.publish(diagnostics_message(sim.time_ns, interface.CONTACT_STATUS, contact.describe(), [
                ("contacts", len(monitor.contacts)), ("obstacle", contact.obstacle), ("time", t),
                ("penetration", contact.penetration)], DiagnosticStatus.ERROR))
            return
        level = DiagnosticStatus.WARN if sim.rejected_commands else DiagnosticStatus.OK
        level = DiagnosticStatus.ERROR if monitor.contacts else level
        self.diag_pub.publish(diagnostics_message(sim.time_ns, interface.SIMULATOR_STATUS, "running", [
            ("time", t),
            ("step", sim.step_index),
            ("uncertainty_scale", sim.plant.uncertainty.scale_at_ns(sim.time_ns)),
            ("fin_limit", sim.plant.vehicle.fin_limit),
            ("vehicle_digest", sim.plant.vehicle.digest()),
            ("hull_length", sim.contacts.capsule.hull.length),
            ("hull_diameter", sim.contacts.capsule.hull.diameter),
            ("hull_nose_ahead_of_origin", sim.contacts.capsule.hull.nose_ahead_of_origin),
            ("rejected_commands", sim.rejected_commands),
            ("stale_commands", self.stale_commands),
            ("applied_propeller_speed", applied.propeller_speed),
            ("applied_stern_plane", applied.stern_plane),
            ("applied_rudder", applied.rudder),
            ("contacts", len(monitor.contacts)),
            ("hull_clearance", monitor.clearance),
        ], level))


def main() -> None:
    main_for("simulator", SimulatorNode)


if __name__ == "__main__":
    main()
