"""Simulated seconds per wall second of the pure REMUS 100 plant (issue 2 goal: ≥ 1000×).

A 600 s manoeuvre at 0.02 s commands (RK4 at 0.01 s): a fin doublet and a turn at cruise speed, the way
the simulator node calls the plant (one `Plant.advance` per command). The first call compiles or loads
the numba kernel; that start-up is reported apart. The same manoeuvre through the simulator core
(`Simulation.step`, which also checks the hull against the obstacles every step) shows what the contact
check costs, without obstacles and with the paper's two, side by side in one run.
"""

from __future__ import annotations

import math
import statistics
import time

from auv_model.state import Actuators, VehicleState
from auv_model.world import ObstacleWorld, Sphere
from auv_sim.plant import Plant
from auv_sim.simulation import Simulation, SimulationSettings

STEP_NS = 20_000_000
DURATION = 600.0


def manoeuvre(t: float) -> Actuators:
    rudder = math.radians(10.0) * math.sin(2 * math.pi * t / 60.0)
    planes = math.radians(5.0) * math.sin(2 * math.pi * t / 40.0)
    return Actuators(101.6 if t < 300 else 140.0, planes, rudder)


def run_once(plant: Plant) -> float:
    commands = [manoeuvre(k * 0.02) for k in range(round(DURATION / 0.02))]
    x = VehicleState(surge=1.0).as_array()
    start = time.perf_counter()
    for k, command in enumerate(commands):
        x = plant.advance(x, command, k * STEP_NS, STEP_NS)
    return time.perf_counter() - start


def run_simulation(world: ObstacleWorld) -> float:
    """Wall time of the manoeuvre through Simulation.step (plant + contact check), obstacles far off the track."""
    commands = [manoeuvre(k * 0.02) for k in range(round(DURATION / 0.02))]
    sim = Simulation(SimulationSettings(), world=world)
    sim.warm_up()
    start = time.perf_counter()
    for command in commands:
        sim.step(command)
    return time.perf_counter() - start


def main() -> None:
    started = time.perf_counter()
    plant = Plant()
    plant.advance(VehicleState().as_array(), Actuators(), 0, STEP_NS)
    warm_up = time.perf_counter() - started
    walls = [run_once(plant) for _ in range(5)]
    wall = statistics.median(walls)
    print(f"plant: {DURATION:.0f} s manoeuvre in {wall * 1e3:.1f} ms (median of 5) = "
          f"{DURATION / wall:,.0f}× real time; {wall / (DURATION / 0.02) * 1e6:.2f} µs per 0.02 s step; "
          f"kernel start-up {warm_up:.2f} s")
    paper = ObstacleWorld(spheres=(Sphere((72.0, 0.0, 28.0), 5.0), Sphere((136.0, 0.0, 28.0), 5.0)))
    steps = DURATION / 0.02
    bare = statistics.median(run_simulation(ObstacleWorld()) for _ in range(3))
    checked = statistics.median(run_simulation(paper) for _ in range(3))
    print(f"simulator core: {bare / steps * 1e6:.1f} µs per step without obstacles, {checked / steps * 1e6:.1f} µs "
          f"with the paper's two (the hull's contact check: +{(checked - bare) / steps * 1e6:.1f} µs per step)")


if __name__ == "__main__":
    main()
