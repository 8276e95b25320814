"""Wall time of one 61-beam scan against 2, 100 and 1000 spheres (issue 3 goal: ≤ 1 ms median for 1000)."""

from __future__ import annotations

import statistics
import time

import numpy as np

from auv_model.world import ObstacleWorld, Sphere
from auv_sonar.sonar import Sonar

REPEATS = 2000


def world_of(count: int, rng: np.random.Generator, half_width: float) -> ObstacleWorld:
    if count == 2 and half_width == 0.0:  # the paper's obstacles
        return ObstacleWorld(spheres=(Sphere((72.0, 0.0, 28.0), 5.0), Sphere((136.0, 0.0, 28.0), 5.0)))
    if half_width == 0.0:  # all within range: an annulus 20-95 m around the origin
        distance, bearing = rng.uniform(20.0, 95.0, count), rng.uniform(-np.pi, np.pi, count)
        centres = np.column_stack((distance * np.cos(bearing), distance * np.sin(bearing),
                                   rng.uniform(24.0, 32.0, count)))
    else:
        centres = rng.uniform([-half_width, -half_width, 20.0], [half_width, half_width, 36.0], size=(count, 3))
    radii = rng.uniform(1.0, 6.0, size=count)
    return ObstacleWorld(spheres=tuple(Sphere(tuple(c), float(r)) for c, r in zip(centres, radii, strict=True)))


def main() -> None:
    rng = np.random.default_rng(1)
    sonar = Sonar()
    # spheres scattered over a 300 m square (beyond range ones are culled), then all packed within range
    for count, half_width in ((2, 0.0), (100, 150.0), (1000, 150.0), (1000, 0.0)):
        world = world_of(count, rng, half_width)
        spread = 100.0 if half_width else 2.0
        poses = rng.uniform([-spread, -spread, 26.0, -np.pi], [spread, spread, 30.0, np.pi], size=(REPEATS, 4))
        times = []
        for north, east, depth, yaw in poses:
            start = time.perf_counter()
            sonar.scan(world, north, east, depth, yaw)
            times.append(time.perf_counter() - start)
        times.sort()
        where = ("paper" if count == 2 else f"in a {2 * half_width:.0f} m square" if half_width
                 else "all within range")
        print(f"sonar scan, {count:4d} spheres {where}: median {statistics.median(times) * 1e3:.3f} ms, "
              f"p99 {times[int(0.99 * len(times))] * 1e3:.3f} ms")


if __name__ == "__main__":
    main()
