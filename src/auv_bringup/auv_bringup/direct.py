"""A mission with the four cores in one process, no DDS: the same parameters and the same lockstep order
as the node graph, for property tests and quick studies.

The parameters come exactly as ``auv-launch`` builds them (config/params.yaml + the scenario + ``--set``
overrides, checked by each node's own PARAMETER_GROUPS and ``configure()``), so a run here uses the
values a graph run would. One step t_k, as the graph's lockstep orders it:

1. the sonar scans when a scan is due at t_k (the first step at or after each multiple of scan_period);
2. on a guidance step (t_k a multiple of the guidance period) the guidance steps with that scan, unless
   the mission is complete;
3. the controller answers with the setpoint held since the latest guidance step (and, for the PID, the
   LOS attitude reference);
4. the simulator integrates to t_{k+1} with the applied (saturated) command and checks the hull for
   contact.

What this loop does not reproduce of the graph: the odometry's round trip through a quaternion (the
nodes read θ, ψ back from the message; here the cores see the state itself), so the two agree to
rounding, not to the bit.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from auv_bringup.scenario import Scenario
from auv_common.interface import NANOSECONDS
from auv_model.state import DOWN, EAST, NORTH, PITCH, POSITION, SURGE, YAW


@dataclass
class DirectResult:
    """What one mission gave."""

    completed: bool                       # the guidance accepted the last waypoint
    end_time: float                       # s, simulation time when the run ended
    contacts: list                        # auv_sim.contact.Contact, in order
    min_hull_clearance: float             # m, the hull capsule's smallest clearance to any obstacle
    latches: int                          # avoidance episodes begun
    record: dict = field(repr=False, default_factory=dict)  # what mission_data() needs, on the controller's grid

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
            waypoints=r["waypoints"], obstacles=r["obstacles"],
            completion_time=self.end_time if self.completed else None, step_ms=r["step_ms"],
            stability_time=r["stability_time"], stability_value=r["stability_value"],
            guidance_counters=r["counters"], truncated=False,
            contacts=[Contact(c.time_ns / NANOSECONDS, c.obstacle, np.array(c.point), c.penetration)
                      for c in self.contacts],
            safe_distance=r["safe_distance"], fin_limit=r["fin_limit"], hull=r["hull"], rate_bounds=r["rate_bounds"],
            vehicle_digests=r["vehicle_digests"])


def node_settings(scenario: Scenario, method: str, params: dict | Path | None = None,
                  overrides: Sequence[tuple[str, str, Any]] = (), max_time: float | None = None) -> dict[str, list]:
    """{node: its settings, in its PARAMETER_GROUPS order}, checked as auv-launch checks them."""
    from auv_bringup.launch_config import DEFAULT_PARAMS, DEFAULT_VEHICLE, load_params, load_vehicle, node_parameters

    if params is None or isinstance(params, (str, Path)):
        params = load_params(Path(params or DEFAULT_PARAMS))
    vehicle = load_vehicle(DEFAULT_VEHICLE)  # as auv-launch's --vehicle default
    tree = node_parameters(scenario, params, vehicle, method, Path("direct.mcap"), 0.0, max_time or scenario.max_time,
                           list(overrides))
    return settings_of(tree)


def settings_of(tree: dict[str, dict]) -> dict[str, tuple]:
    """{node: its settings, in its PARAMETER_GROUPS order} from {node: its ros__parameters} (auv-launch's plan),
    checked by each node's configure(); the recorder has no port and is left out."""
    import importlib

    from auv_bringup.graph import NODES, node_module
    from auv_common.settings import flatten_parameters, settings_from_values

    settings = {}
    for node, _, _ in NODES:
        if node == "recorder":
            continue
        module = importlib.import_module(node_module(node))
        settings[node] = settings_from_values(node, flatten_parameters(tree[node]), *module.PARAMETER_GROUPS)
        module.configure(*settings[node])  # the same cross-checks as the node's
    return settings


def run_direct(scenario: Scenario, method: str = "mpc_smc", params: dict | Path | None = None,
               overrides: Sequence[tuple[str, str, Any]] = (), max_time: float | None = None,
               stop_on_contact: bool | None = None, solver: Any = None) -> DirectResult:
    """One mission of ``scenario`` with ``method`` (los_pid, los_smc, mpc_smc).

    ``overrides`` are (node, parameter, value) as ``--set node.parameter=value`` gives them.
    ``stop_on_contact`` (default: the simulator's ``contact_action``) ends the run at the first contact.
    ``solver``: the MPC's QP solver (an auv_guidance.mpc.BoxQpSolver; default DAQP), as the guidance node takes.
    """
    from auv_control.controller import Setpoint
    from auv_control.controller_node import configure as configure_controller
    from auv_control.pid import AttitudeReference
    from auv_guidance.guidance_node import configure as configure_guidance
    from auv_sim.simulator_node import configure as configure_simulator
    from auv_sonar.sonar import ScanSchedule
    from auv_sonar.sonar_node import configure as configure_sonar

    s = node_settings(scenario, method, params, overrides, max_time)
    loop = s["simulator"][0]
    sim = configure_simulator(*s["simulator"])
    sonar, world = configure_sonar(*s["sonar"])
    schedule = ScanSchedule(round(s["sonar"][0].scan_period * NANOSECONDS))
    sonar_input = s["guidance"][0]
    guidance = configure_guidance(*s["guidance"], solver=solver)
    controller = configure_controller(*s["controller"])
    guidance_period_ns = round(s["guidance"][1].period * NANOSECONDS)
    stop = loop.contact_action == "stop" if stop_on_contact is None else stop_on_contact
    end_ns = round((max_time or loop.max_time or scenario.max_time) * NANOSECONDS)

    setpoint: Setpoint | None = None
    reference: AttitudeReference | None = None
    grid, states, applied, commanded, held = [], [], [], [], []
    step_ms, stability = [], []
    guidance_held = (np.full(5, np.nan), math.nan, np.full(3, np.nan), -1)  # path errors, y_ed, setpoint, leg
    complete = False
    while sim.time_ns < end_ns and not (stop and sim.contacts.contacts):
        t_ns, x = sim.time_ns, sim.state
        scan = None
        if sonar_input.use_sonar and schedule.due(t_ns):
            scan = (sonar.scan(world, x[NORTH], x[EAST], x[DOWN], x[YAW]), sonar.relative_angles)
        if t_ns % guidance_period_ns == 0:
            started = time.perf_counter()
            out = guidance.step(x, scan)
            step_ms.append((time.perf_counter() - started) * 1e3)
            if out.complete:
                complete = True
                break
            setpoint = Setpoint(out.surge_speed, out.pitch_rate, out.yaw_rate, out.pitch_rate_rate, out.yaw_rate_rate)
            los = out.los
            reference = AttitudeReference(los.pitch_reference, los.yaw_reference, los.pitch_reference_rate,
                                          los.yaw_reference_rate, out.path_pitch, out.path_yaw)
            e = out.errors
            guidance_held = (np.array([e.along_track, e.cross_track, e.vertical, e.pitch, e.yaw]), out.cross_offset,
                             np.array([out.surge_speed, out.pitch_rate, out.yaw_rate]), out.leg)
            stability.append((t_ns / NANOSECONDS, out.stability_value))
        command = controller.step(x, setpoint, reference if controller.needs_attitude_reference else None)
        grid.append(t_ns / NANOSECONDS)
        states.append(x.copy())
        applied.append(_actuator_values(command.applied))
        commanded.append(_actuator_values(command.commanded))
        held.append(guidance_held)
        sim.step(command.applied)
    counts = guidance.mpc.counts if guidance.mpc is not None else None
    counters = {"qp_failures": float(guidance.fallbacks),
                "stability_inactive_steps": float(counts.inactive if counts else 0),
                "stability_exact_steps": float(counts.exact if counts else 0),
                "stability_capped_steps": float(counts.capped if counts else 0),
                "stability_constraint_max": float(counts.maximum) if counts and math.isfinite(counts.maximum) else 0.0}
    stability_array = np.array(stability, dtype=float).reshape(-1, 2)
    record = {
        "t": np.array(grid), "state": np.array(states).reshape(-1, 10), "applied": np.array(applied).reshape(-1, 3),
        "commanded": np.array(commanded).reshape(-1, 3),
        "path_error": np.array([h[0] for h in held]).reshape(-1, 5), "cross_offset": np.array([h[1] for h in held]),
        "setpoint": np.array([h[2] for h in held]).reshape(-1, 3), "leg": np.array([h[3] for h in held], dtype=int),
        "waypoints": np.array(scenario.waypoints, dtype=float).reshape(-1, 3),
        "obstacles": [("sphere", np.array(o.center, dtype=float), np.full(3, 2.0 * o.radius))
                      for o in scenario.obstacles],
        "step_ms": np.array(step_ms), "stability_time": stability_array[:, 0],
        "stability_value": stability_array[:, 1], "counters": counters,
        "safe_distance": s["guidance"][4].safe_distance, "fin_limit": controller.vehicle.fin_limit,
        "hull": sim.contacts.capsule.hull,
        "rate_bounds": (guidance.mpc.settings.max_pitch_rate, guidance.mpc.settings.max_yaw_rate)
        if guidance.mpc is not None else None,
        "vehicle_digests": {"controller": controller.vehicle.digest(), "simulator": sim.plant.vehicle.digest()},
    }
    return DirectResult(
        completed=complete, end_time=sim.time_ns / NANOSECONDS, contacts=list(sim.contacts.contacts),
        min_hull_clearance=sim.contacts.clearance, latches=guidance.avoidance.latches, record=record)


def _actuator_values(command) -> tuple[float, float, float]:
    return command.propeller_speed, command.stern_plane, command.rudder
