"""The simulator's lockstep rules, ROS-free (docs/design.md §10): the port the ``simulator`` node drives.

Lockstep (default): once started, publish /clock and /auv/odom at t_k, wait for the actuator command
stamped t_k, integrate to t_{k+1}, repeat. Real time (``realtime_rate`` > 0): a pace tick integrates with the
latest valid command. A rejected command (non-finite, malformed) is as if it had not come: it is counted and
logged, the last valid one stays held, and in lockstep the step goes on waiting; a command stamped for
another step is stale (counted) and does not take the step, nor reset ``command_timeout``, which counts from
the last command that took one. The start waits for the launcher's /auv/start (``wait_for_start``) and for
the graph's endpoints to be matched; ``startup_timeout`` and ``command_timeout`` end the run (exit 1).

Contact: every state is checked against the obstacles with the hull capsule (:mod:`auv_model.hull`); a
contact is emitted on /auv/contact and /diagnostics, and with ``contact_action: stop`` ends the run (exit 3).
"""

from __future__ import annotations

from dataclasses import dataclass

from auv_common import interface
from auv_common.fields import spec
from auv_common.interface import NANOSECONDS
from auv_common.port import ERROR, EXIT_COLLISION, EXIT_FAILURE, EXIT_OK, OK, WARN, Action, Emit, Log, Status, Stop
from auv_common.settings import ConfigurationError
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


def configure(loop: LoopSettings, settings: SimulationSettings, world: WorldParameters, hull: HullSettings,
              vehicle: Remus100) -> Simulation:
    """The simulation from the node's parameters (no rclpy); ConfigurationError when they do not fit."""
    try:
        return Simulation(settings, vehicle, world.world(), hull)
    except ValueError as exc:
        raise ConfigurationError(str(exc)) from None


@dataclass(frozen=True)
class GraphCounts:
    """What the transport reports of the graph before the start: matched endpoints (the direct runtime has
    no transport, and its graph is complete by construction)."""

    odometry_subscribers: int
    clock_subscribers: int
    command_publishers: int


class SimulatorPort:
    """The simulator node's rules over :class:`~auv_sim.simulation.Simulation`; ``now`` is wall-clock seconds."""

    def __init__(self, loop: LoopSettings, simulation: Simulation, hull: HullSettings, now: float) -> None:
        self.loop, self.simulation, self.hull = loop, simulation, hull
        step_period = simulation.settings.step_period
        self.max_steps = round(loop.max_time / step_period) if loop.max_time else None
        self.diagnostics_every = max(1, round(loop.diagnostics_period / step_period))
        self.realtime = loop.realtime_rate > 0.0
        self.started = False
        self.finished = False  # a Stop was returned: the run is over, no input moves it any more
        self.start_received = not loop.wait_for_start
        self.stale_commands = 0
        self.last_command_wall = now
        self.created_wall = now
        self.started_wall = self.stepped_wall = None  # wall time (monotonic) of the first and the latest step

    # -- inputs -----------------------------------------------------------------------------------------
    def on_start(self) -> None:
        """The launcher's /auv/start: the graph is wired."""
        self.start_received = True

    def on_command(self, t_ns: int, command: tuple[float, float, float] | Exception, now: float) -> list[Action]:
        if self.finished:
            return []
        if isinstance(command, Exception):
            self.simulation.rejected_commands += 1
            return [Log("warn", f"rejected actuator command: {command}; holding the last valid one", "rejected")]
        if self.realtime:  # the latest valid command is held until the next tick
            self.last_command_wall = now
            self.simulation.held_command = Actuators(*command)
            return []
        if not self.started or t_ns != self.simulation.time_ns:
            self.stale_commands += 1  # not the answer to this step: it does not take it, nor stop the timeout
            return []
        self.last_command_wall = self.stepped_wall = now
        return self.advance(Actuators(*command))

    def on_pace(self, now: float | None = None) -> list[Action]:
        """A real-time tick: integrate one step with the held command."""
        if self.finished:
            return []
        self.stepped_wall = now
        return self.advance(None)

    def on_watchdog(self, now: float, graph: GraphCounts) -> list[Action]:
        """Before the start: start once the graph is matched (or give up after ``startup_timeout``); after it:
        end the run when no command came within ``command_timeout``."""
        if self.finished:
            return []
        if not self.started:
            return self._finishing(self.try_start(now, graph))
        if now - self.last_command_wall > self.loop.command_timeout:
            t = self.simulation.time_ns / NANOSECONDS
            text = (f"no actuator command on {interface.ACTUATORS} for t = {t:.2f} s within "
                    f"command_timeout = {self.loop.command_timeout:g} s; stopping")
            return self._finishing([Stop(EXIT_FAILURE, text)])
        return []

    def halt(self) -> None:
        """No further step: the run is being stopped from outside (a stop signal to a process of every node)."""
        self.finished = True

    def _finishing(self, actions: list[Action]) -> list[Action]:
        self.finished = any(isinstance(a, Stop) for a in actions)
        return actions

    def try_start(self, now: float, graph: GraphCounts) -> list[Action]:
        loop = self.loop
        conditions = (
            (f"{interface.START} from the launcher", self.start_received),
            (f"{loop.min_odometry_subscribers} {interface.ODOMETRY} subscriber(s) (have {graph.odometry_subscribers})",
             graph.odometry_subscribers >= loop.min_odometry_subscribers),
            (f"{loop.min_clock_subscribers} {interface.CLOCK} subscriber(s)",
             graph.clock_subscribers >= loop.min_clock_subscribers),
            (f"an {interface.ACTUATORS} publisher", graph.command_publishers >= 1))
        if all(ok for _, ok in conditions):
            self.started = True
            self.last_command_wall = self.started_wall = self.stepped_wall = now
            return self.state_actions()
        if now - self.created_wall > loop.startup_timeout:
            missing = [what for what, ok in conditions if not ok]
            return [Stop(EXIT_FAILURE, f"not started within startup_timeout = {loop.startup_timeout:g} s: "
                                       f"no {', no '.join(missing)}")]
        return []

    # -- the step ---------------------------------------------------------------------------------------
    def advance(self, command: Actuators | None) -> list[Action]:
        try:
            self.simulation.step(command)
        except DivergedError as exc:
            return self._finishing([Stop(EXIT_FAILURE, str(exc))])
        actions = self._finishing(self.state_actions())
        if self.max_steps is not None and self.simulation.step_index >= self.max_steps and not self.finished:
            actions = self._finishing([*actions, Stop(EXIT_OK, f"reached max_time = {self.loop.max_time:g} s")])
        return actions

    def state_actions(self) -> list[Action]:
        """/clock and /auv/odom of the state just reached, the periodic /diagnostics, and its contacts."""
        sim = self.simulation
        t_ns = sim.time_ns
        actions: list[Action] = [Emit(interface.CLOCK, t_ns), Emit(interface.ODOMETRY, t_ns, sim.state.copy())]
        if not sim.current.still:  # the truth current held over the coming step (none in still water)
            actions.append(Emit(interface.CURRENT, t_ns, sim.current.velocity()))
        if sim.step_index % self.diagnostics_every == 0:
            actions.append(self.diagnostics())
        contacts: list[Contact] = sim.new_contacts
        for contact in contacts:
            actions.append(Emit(interface.CONTACT, t_ns, (contact.obstacle, contact.point, self.hull.diameter,
                                                          contact.describe())))
            actions.append(self.contact_diagnostics(contact))
            if self.loop.contact_action == "continue":
                actions.append(Log("error", f"{contact.describe()} (contact {len(sim.contacts.contacts)}; "
                                            f"contact_action = continue)"))
        if contacts and self.loop.contact_action == "stop":
            actions.append(Stop(EXIT_COLLISION, contacts[0].describe()))
        return actions

    def heartbeat_values(self) -> tuple[tuple[str, object], ...]:
        """What the node's heartbeat carries (docs/design.md §10): the time of the last step published (-1 before
        the start) and the wall times (monotonic, s) of the first and the latest, and the contacts so far with the
        first one's line."""
        sim = self.simulation
        contacts = sim.contacts.contacts
        walls = tuple((key, wall) for key, wall in (("started_wall", self.started_wall),
                                                     ("stepped_wall", self.stepped_wall)) if wall is not None)
        return ((interface.HEARTBEAT_ANSWERED, sim.time_ns if self.started else -1), *walls,
                ("contacts", len(contacts)), ("contact", contacts[0].describe() if contacts else ""))

    def contact_diagnostics(self, contact: Contact) -> Emit:
        sim = self.simulation
        return Emit(interface.DIAGNOSTICS, sim.time_ns, Status(interface.CONTACT_STATUS, contact.describe(), (
            ("contacts", len(sim.contacts.contacts)), ("obstacle", contact.obstacle),
            ("time", sim.time_ns / NANOSECONDS), ("penetration", contact.penetration)), ERROR))

    def diagnostics(self) -> Emit:
        sim = self.simulation
        applied = sim.applied
        monitor = sim.contacts
        level = ERROR if monitor.contacts else WARN if sim.rejected_commands else OK
        hull = monitor.capsule.hull
        return Emit(interface.DIAGNOSTICS, sim.time_ns, Status(interface.SIMULATOR_STATUS, "running", (
            ("time", sim.time_ns / NANOSECONDS),
            ("step", sim.step_index),
            ("uncertainty_scale", sim.plant.uncertainty.scale_at_ns(sim.time_ns)),
            ("fin_limit", sim.plant.vehicle.fin_limit),
            ("vehicle_digest", sim.plant.vehicle.digest()),
            ("hull_length", hull.length),
            ("hull_diameter", hull.diameter),
            ("hull_nose_ahead_of_origin", hull.nose_ahead_of_origin),
            ("rejected_commands", sim.rejected_commands),
            ("stale_commands", self.stale_commands),
            ("applied_propeller_speed", applied.propeller_speed),
            ("applied_stern_plane", applied.stern_plane),
            ("applied_rudder", applied.rudder),
            ("contacts", len(monitor.contacts)),
            ("hull_clearance", monitor.clearance),
        ), level))
