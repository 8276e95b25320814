"""Wall time of one guidance step (path errors + obstacle penalty + law + QP build + solve + stability
constraint) over the realistic state sequence of the paper mission (issue 4 goal for MPC: median ≤ 0.1 ms,
p99 ≤ 0.5 ms). The mission runs with the cores in one process (auv_bringup.direct, wired as the graph is):
plant, sonar, guidance, controller. Run from the repository root (it reads config/).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from auv_bringup.direct import run_direct
from auv_bringup.scenario import load_scenario

CONFIG = Path(__file__).resolve().parents[1] / "config"


def main() -> None:
    scenario = load_scenario(CONFIG / "scenarios" / "paper.yaml")
    for method in ("los_smc", "mpc_smc"):
        started = time.perf_counter()
        result = run_direct(scenario, method, CONFIG / "params.yaml")
        wall = time.perf_counter() - started
        times = result.record["step_ms"]
        counters = result.record["counters"]
        extra = ""
        if method == "mpc_smc":
            extra = (f"; stability constraint inactive/exact/capped {counters['stability_inactive_steps']:.0f}/"
                     f"{counters['stability_exact_steps']:.0f}/{counters['stability_capped_steps']:.0f}")
        print(f"guidance step, {method.split('_')[0].upper()}: median {np.median(times):.3f} ms, "
              f"p99 {np.percentile(times, 99):.3f} ms, max {times.max():.3f} ms over {len(times)} steps "
              f"(mission {'completed' if result.completed else 'NOT completed'} in {result.end_time:.1f} s, "
              f"{wall:.1f} s wall for the whole mission in one process{extra})")


if __name__ == "__main__":
    main()
