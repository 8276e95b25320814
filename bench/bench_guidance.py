"""Wall time of one guidance step (path errors + obstacle penalty + law + QP build + solve + stability
constraint) over the realistic state sequence of the paper mission (issue 4 goal for MPC: median ≤ 0.1 ms,
p99 ≤ 0.5 ms). The mission runs in one process (bench/mission_loop.py): plant, sonar, guidance, SMC.
"""

from __future__ import annotations

import numpy as np

from mission_loop import run_mission


def main() -> None:
    for method in ("los_smc", "mpc_smc"):
        result = run_mission(method)
        times = result["step_times"] * 1e3
        extra = ""
        if result["qp_counts"] is not None:
            c = result["qp_counts"]
            extra = f"; stability constraint inactive/exact/capped {c.inactive}/{c.exact}/{c.capped}"
        print(f"guidance step, {method.split('_')[0].upper()}: median {np.median(times):.3f} ms, "
              f"p99 {np.percentile(times, 99):.3f} ms, max {times.max():.3f} ms over {len(times)} steps "
              f"(mission {'completed' if result['completed'] else 'NOT completed'} in {result['time']:.1f} s{extra})")


if __name__ == "__main__":
    main()
