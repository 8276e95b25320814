"""The paper mission in one process (plant, sonar, guidance, dynamics controller), no DDS.

Used by the guidance benchmark for a realistic state sequence, and as a quick check that the cores
close the loop. The node graph runs the same cores over topics (issue 6).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import yaml

from auv_control.pid import AttitudeReference, PidController
from auv_control.reference import ReferenceLag
from auv_control.smc import SlidingModeController
from auv_guidance.guidance import Guidance, GuidanceSettings
from auv_sim.plant import NANOSECONDS
from auv_sim.simulation import Simulation, SimulationSettings
from auv_sonar.sonar import ScanSchedule, Sonar
from auv_sonar.world import ObstacleWorld, Sphere

SCENARIO = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "paper.yaml"


def run_mission(method: str = "mpc_smc", max_time: float | None = None, reference_lag: bool = True) -> dict:
    scenario = yaml.safe_load(SCENARIO.read_text())
    windows = scenario["uncertainty"]
    sim = Simulation(SimulationSettings(
        initial_position=[float(v) for v in scenario["start"]["position"]],
        uncertainty_start=[float(w["start"]) for w in windows], uncertainty_end=[float(w["end"]) for w in windows],
        uncertainty_scale=[float(w["scale"]) for w in windows]))
    world = ObstacleWorld(spheres=tuple(Sphere(tuple(float(v) for v in o["center"]), float(o["radius"]))
                                        for o in scenario["obstacles"]))
    law, controller_kind = method.split("_")
    guidance = Guidance(GuidanceSettings(method=law, surge_speed=float(scenario["surge_speed"]),
                                         acceptance_radius=float(scenario["acceptance_radius"]),
                                         waypoints=[float(v) for p in scenario["waypoints"] for v in p]))
    sonar, schedule = Sonar(), ScanSchedule(500_000_000)
    controller = SlidingModeController() if controller_kind == "smc" else PidController()
    lag = ReferenceLag() if (reference_lag and law == "mpc" and controller_kind == "smc") else None
    max_time = max_time or float(scenario["max_time"])
    setpoint, rates, reference = (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), None
    step_times, rudder, clearance = [], [], math.inf
    out = None
    while sim.time_ns < max_time * NANOSECONDS:
        t_ns, x = sim.time_ns, sim.state
        if t_ns % 100_000_000 == 0:
            scan = None
            if schedule.due(t_ns):
                scan = (sonar.scan(world, x[0], x[1], x[2], x[4]), sonar.relative_angles)
            started = time.perf_counter()
            out = guidance.step(x, scan)
            step_times.append(time.perf_counter() - started)
            if out.complete:
                break
            setpoint = (out.surge_speed, out.pitch_rate, out.yaw_rate)
            rates = (0.0, out.pitch_rate_rate, out.yaw_rate_rate)
            los = out.los
            reference = AttitudeReference(los.pitch_reference, los.yaw_reference, los.pitch_reference_rate,
                                          los.yaw_reference_rate, out.path_pitch, out.path_yaw)
        if controller_kind == "smc":
            if lag is not None:
                lagged = lag.step(setpoint[1], setpoint[2])
                command = controller.step(x, (setpoint[0], lagged.pitch_rate, lagged.yaw_rate),
                                          (0.0, lagged.pitch_acceleration, lagged.yaw_acceleration))
            else:
                command = controller.step(x, setpoint, rates)
        else:
            command = controller.step(x, setpoint[0], reference)
        rudder.append(command.commanded.rudder)
        sim.step(command.applied)
        clearance = min(clearance, world.distance_to_surface(sim.state[:3]))
    rudder_deg = np.degrees(np.array(rudder))
    return {
        "method": method, "completed": bool(out is not None and out.complete), "time": sim.time_ns / NANOSECONDS,
        "step_times": np.array(step_times), "min_clearance": clearance,
        "rudder_mse_deg2": float(np.mean(np.clip(rudder_deg, -25, 25) ** 2)),
        "rudder_saturation_rate": float(np.mean(np.abs(rudder_deg) > 25.0)),
        "qp_counts": guidance.mpc.counts if guidance.mpc else None, "fallbacks": guidance.fallbacks,
    }


if __name__ == "__main__":
    for name in ("los_pid", "los_smc", "mpc_smc"):
        result = run_mission(name)
        print({k: v for k, v in result.items() if k != "step_times"})
