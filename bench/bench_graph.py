"""The paper mission through the DDS graph in lockstep (issue 6 goal: ≥ 100× real time on 2 cores).

Runs `auv-launch` for each method and prints its summary line: the wall time, the graph's start-up time
(launch to the first odometry) and the loop's real-time factor.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    methods = sys.argv[1:] or ["los_pid", "los_smc", "mpc_smc"]
    env = dict(os.environ, ROS_DOMAIN_ID=os.environ.get("ROS_DOMAIN_ID", "93"),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    with tempfile.TemporaryDirectory() as tmp:
        for method in methods:
            result = subprocess.run([sys.executable, "-m", "auv_bringup.launch", "--scenario",
                                     str(ROOT / "config" / "scenarios" / "paper.yaml"), "--params",
                                     str(ROOT / "config" / "params.yaml"), "--method", method, "--bag",
                                     str(Path(tmp) / f"{method}.mcap")], env=env, capture_output=True, text=True)
            print(result.stdout.strip() or result.stderr.strip())


if __name__ == "__main__":
    main()
