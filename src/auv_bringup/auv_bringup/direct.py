"""A mission in one process, no DDS, for property tests and quick studies: the direct runtime
(auv_bringup.runtime_direct) on the parameters ``auv-launch`` would give the graph.

The parameters come exactly as ``auv-launch`` builds them (config/params.yaml + the scenario + ``--set``
overrides, checked by each node's own PARAMETER_GROUPS and ``configure()``), and the run goes through the
nodes' own ports, message for message as the graph runs them (test_runtimes holds the runtimes to the same
odometry bytes), so there is one wiring of the cores. :func:`run_direct` also keeps, from the messages, what
auv-report reads from a bag (:meth:`DirectResult.mission_data`), without writing one unless asked.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from auv_bringup.scenario import Scenario
from auv_common.interface import NANOSECONDS
from auv_common.port import EXIT_INFEASIBLE
from auv_model.state import PITCH, POSITION, SURGE, YAW


class MissionTimeout(TimeoutError):
    """A direct run that went past its wall-clock limit."""


@dataclass
class DirectResult:
    """What one mission gave."""

    completed: bool                       # the guidance accepted the last waypoint
    end_time: float                       # s, simulation time when the run ended
    contacts: list                        # auv_sim.contact.Contact, in order
    min_hull_clearance: float             # m, the hull capsule's smallest clearance to any obstacle
    latches: int                          # avoidance episodes begun
    record: dict = field(repr=False, default_factory=dict)  # what mission_data() needs, on the controller's grid
    infeasible: str | None = None         # the guidance's line if its avoidance ended the mission (exit 5)

    @property
    def collided(self) -> bool:
        return bool(self.contacts)

    def mission_data(self, name: str):
        """The run as auv-report's :class:`~auv_bringup.report_data.MissionData`, as a bag of the same run would
        give it (the controller's 0.02 s grid, guidance outputs held from their last update, the settings the
        cores used), so that the report's own metrics and claims judge it."""
        from auv_bringup.report_data import Contact, MissionData

        r = self.record
        return MissionData(
            name=name, t=r["t"], position=r["state"][:, POSITION], attitude=r["state"][:, PITCH:YAW + 1],
            velocity=r["state"][:, SURGE:], actuators=r["applied"], commanded=r["commanded"],
            path_error=r["path_error"], cross_offset=r["cross_offset"], setpoint=r["setpoint"], leg=r["leg"],
            waypoints=r["waypoints"], obstacles=r["obstacles"], obstacle_velocities=r["obstacle_velocities"],
            completion_time=self.end_time if self.completed else None, step_ms=r["step_ms"],
            stability_time=r["stability_time"], stability_value=r["stability_value"],
            guidance_counters=r["counters"], truncated=False,
            contacts=[Contact(c.time_ns / NANOSECONDS, c.obstacle, np.array(c.point), c.penetration)
                      for c in self.contacts],
            safe_distance=r["safe_distance"], fin_limit=r["fin_limit"], hull=r["hull"], rate_bounds=r["rate_bounds"],
            vehicle_digests=r["vehicle_digests"], current=r["current"], avoidance_rule=r["avoidance_rule"],
            infeasible=self.infeasible)


def node_settings(scenario: Scenario, method: str, params: dict | Path | None = None,
                  overrides: Sequence[tuple[str, str, Any]] = (), max_time: float | None = None,
                  vehicle: Path | None = None) -> dict[str, list]:
    """{node: its settings, in its PARAMETER_GROUPS order}, as auv-launch builds them (``vehicle``: its --vehicle
    file; None: auv-launch's default, relative to the working directory as there)."""
    from auv_bringup.launch_config import DEFAULT_PARAMS, DEFAULT_VEHICLE, load_params, load_vehicle, node_parameters

    if params is None or isinstance(params, (str, Path)):
        params = load_params(Path(params or DEFAULT_PARAMS))
    vehicle = load_vehicle(vehicle or DEFAULT_VEHICLE)  # as auv-launch's --vehicle
    tree = node_parameters(scenario, params, vehicle, method, Path("direct.mcap"), 0.0, max_time or scenario.max_time,
                           list(overrides))
    return settings_of(tree)


def settings_of(tree: dict[str, dict]) -> dict[str, tuple]:
    """{node: its settings, in its PARAMETER_GROUPS order} from {node: its ros__parameters} (auv-launch's plan);
    the recorder has no port and is left out. Each node's configure() checks them when its port is built
    (runtime_direct.build_ports), as the node's own start does."""
    import importlib

    from auv_bringup.graph import NODES, node_module
    from auv_common.settings import flatten_parameters, settings_from_values

    settings = {}
    for node, _, _ in NODES:
        if node == "recorder":
            continue
        module = importlib.import_module(node_module(node))
        settings[node] = settings_from_values(node, flatten_parameters(tree[node]), *module.PARAMETER_GROUPS)
    return settings


def run_direct(scenario: Scenario, method: str = "mpc_smc", params: dict | Path | None = None,
               overrides: Sequence[tuple[str, str, Any]] = (), max_time: float | None = None,
               stop_on_contact: bool | None = None, solver: Any = None, bag: Path | None = None,
               wall_limit: float | None = None, vehicle: Path | None = None,
               log: Callable[[str], None] | None = None) -> DirectResult:
    """One mission of ``scenario`` with ``method`` (los_pid, los_smc, mpc_smc), through the nodes' ports in the
    direct runtime (auv_bringup.runtime_direct: the graph's rules and messages, no DDS).

    ``overrides`` are (node, parameter, value) as ``--set node.parameter=value`` gives them.
    ``stop_on_contact`` (default: the simulator's ``contact_action``) ends the run at the first contact.
    ``solver``: the MPC's QP solver (an auv_guidance.mpc.BoxQpSolver; default DAQP), as the guidance node takes.
    ``bag``: also write the run's bag there, as ``auv-launch --runtime direct`` does.
    ``wall_limit`` (s): MissionTimeout if the run takes longer (a campaign's time limit per mission).
    ``vehicle``: the vehicle file, as auv-launch's --vehicle (None: its default).
    ``log``: where the nodes' log lines go (None: stderr, as the nodes print them).
    """
    from auv_bringup.runtime_direct import DirectRun

    overrides = list(overrides)
    if stop_on_contact is not None:
        overrides.append(("simulator", "contact_action", "stop" if stop_on_contact else "continue"))
    settings = node_settings(scenario, method, params, overrides, max_time, vehicle)
    collector = _Collector(None if wall_limit is None else time.monotonic() + wall_limit)
    run = DirectRun(settings, bag, solver=solver, log=log, observer=collector)
    outcome = run.run()
    sim = run.ports["simulator"].simulation
    guidance = run.ports["guidance"].guidance
    controller = run.ports["controller"].controller
    counts = guidance.mpc.counts if guidance.mpc is not None else None
    counters = {"qp_failures": float(guidance.fallbacks),
                "stability_inactive_steps": float(counts.inactive if counts else 0),
                "stability_exact_steps": float(counts.exact if counts else 0),
                "stability_capped_steps": float(counts.capped if counts else 0),
                "stability_constraint_max": float(counts.maximum) if counts and math.isfinite(counts.maximum) else 0.0}
    record = collector.record()
    world = scenario.world()
    record.update({
        "waypoints": np.array(scenario.waypoints, dtype=float).reshape(-1, 3),
        "obstacles": [(kind, np.array(centre, dtype=float), np.array(size, dtype=float))
                      for kind, centre, size in world.outlines()],
        "obstacle_velocities": world.velocities if world.moving else np.zeros((0, 3)),
        "counters": counters, "safe_distance": settings["guidance"][4].safe_distance,
        "avoidance_rule": settings["guidance"][4].rule,
        "fin_limit": controller.vehicle.fin_limit, "hull": sim.contacts.capsule.hull,
        "rate_bounds": (guidance.mpc.settings.max_pitch_rate, guidance.mpc.settings.max_yaw_rate)
        if guidance.mpc is not None else None,
        "vehicle_digests": {"controller": controller.vehicle.digest(), "simulator": sim.plant.vehicle.digest()},
    })
    return DirectResult(
        completed=outcome.complete, end_time=sim.time_ns / NANOSECONDS, contacts=list(sim.contacts.contacts),
        min_hull_clearance=sim.contacts.clearance, latches=guidance.avoidance.latches, record=record,
        infeasible=outcome.text if outcome.code == EXIT_INFEASIBLE else None)


class _Collector:
    """What mission_data() needs, from the ports' messages as a bag would hold them: one row per command (the
    controller's grid), with the state the controller read and the guidance's outputs held from its last step."""

    def __init__(self, deadline: float | None = None) -> None:
        self.deadline = deadline  # time.monotonic() beyond which the run is abandoned (None: never)
        self.calls = 0
        self.t: list[float] = []
        self.states: list[np.ndarray] = []
        self.applied: list[tuple] = []
        self.commanded: list[tuple] = []
        self.held: list[tuple] = []
        self.step_ms: list[float] = []
        self.stability: list[tuple[float, float]] = []
        self.state: tuple[int, np.ndarray] | None = None
        self.errors = np.full(5, np.nan)
        self.cross_offset = math.nan
        self.setpoint = np.full(3, np.nan)
        self.leg = -1
        self.last_commanded: tuple = (math.nan,) * 3
        self.water = np.zeros(3)  # the last /auv/current (none: still water)
        self.currents: list[np.ndarray] = []

    def __call__(self, emit, received) -> None:
        from auv_common import interface as i

        self.calls += 1
        if self.deadline is not None and self.calls % 1024 == 0 and time.monotonic() > self.deadline:
            raise MissionTimeout(f"the mission ran past its wall-clock limit at t = {emit.t_ns / NANOSECONDS:.1f} s")
        topic, payload = emit.topic, emit.payload
        if topic == i.ODOMETRY:
            self.state = (emit.t_ns, np.array(received[1], dtype=float))
        elif topic == i.PATH_ERROR:
            self.errors = np.array(payload[:5], dtype=float)
            self.leg = i.leg_of_frame(payload[5])
        elif topic == i.AVOIDANCE:
            self.cross_offset = float(payload[0])
        elif topic == i.SETPOINT:
            self.setpoint = np.array(payload[:3], dtype=float)
        elif topic == i.ACTUATORS_COMMANDED:
            self.last_commanded = tuple(payload[:3])
        elif topic == i.CURRENT:
            self.water = np.array(payload, dtype=float)
        elif topic == i.ACTUATORS and self.state is not None and self.state[0] == emit.t_ns:
            self.t.append(emit.t_ns / NANOSECONDS)
            self.states.append(self.state[1])
            self.applied.append(tuple(payload[:3]))
            self.commanded.append(self.last_commanded)
            self.held.append((self.errors, self.cross_offset, self.setpoint, self.leg))
            self.currents.append(self.water)
        elif topic == i.DIAGNOSTICS and payload.name == i.GUIDANCE_STATUS:
            values = dict(payload.values)
            if payload.message != i.MISSION_COMPLETE and "step_ms" in values:  # (not the infeasible's last status)
                self.step_ms.append(float(values["step_ms"]))
                self.stability.append((emit.t_ns / NANOSECONDS, float(values["stability_value"])))

    def record(self) -> dict:
        stability = np.array(self.stability, dtype=float).reshape(-1, 2)
        return {
            "t": np.array(self.t), "state": np.array(self.states).reshape(-1, 10),
            "applied": np.array(self.applied, dtype=float).reshape(-1, 3),
            "commanded": np.array(self.commanded, dtype=float).reshape(-1, 3),
            "path_error": np.array([h[0] for h in self.held]).reshape(-1, 5),
            "cross_offset": np.array([h[1] for h in self.held]),
            "setpoint": np.array([h[2] for h in self.held]).reshape(-1, 3),
            "leg": np.array([h[3] for h in self.held], dtype=int),
            "current": np.array(self.currents, dtype=float).reshape(-1, 3),
            "step_ms": np.array(self.step_ms), "stability_time": stability[:, 0],
            "stability_value": stability[:, 1],
        }
