"""The paper mission with MPC+SMC in the three runtimes, back to back in one run (issue 15).

    python bench/bench_runtimes.py            # BENCH_METHOD (mpc_smc), BENCH_DOMAIN (191)

Each runtime runs the mission through ``auv-launch --runtime R`` (processes, composed, direct), recorded;
the table gives what the launcher's summary line says (graph start-up, loop × real time, whole wall time)
and whether the run's /auv/odom equals the direct run's byte for byte, message for message: the full-mission
half of the equivalence that test_runtimes checks on the shortened mission. Beside it, bench_transport.py
gives each runtime's ceiling with trivial cores (what the transport alone allows).
"""

from __future__ import annotations

import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from auv_bringup.bag_reader import BagReader
from auv_common import interface

REPO = Path(__file__).resolve().parents[1]
METHOD = os.environ.get("BENCH_METHOD", "mpc_smc")
DOMAIN = int(os.environ.get("BENCH_DOMAIN", 191))
RUNTIMES = ("processes", "composed", "direct")
SUMMARY = re.compile(r"at t = (?P<t>[\d.]+) s.*; (?P<wall>[\d.]+) s wall \(graph start-up (?P<startup>[\d.]+) s, "
                     r"loop (?P<rtf>[\d.]+)× real time\)")


def odometry(bag: Path) -> list[bytes]:
    with BagReader(bag) as reader:
        return [bytes(m.data) for m in reader.messages([interface.ODOMETRY])]


def launch(runtime: str, bag: Path) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    command = [sys.executable, "-m", "auv_bringup.launch", "--scenario", str(REPO / "config/scenarios/paper.yaml"),
               "--params", str(REPO / "config/params.yaml"), "--method", METHOD, "--bag", str(bag),
               "--runtime", runtime]
    result = subprocess.run(command, env=env, capture_output=True, text=True, timeout=1800)
    line = (result.stdout.strip().splitlines() or [""])[-1]
    found = SUMMARY.search(line)
    if result.returncode != 0 or found is None:
        raise SystemExit(f"bench_runtimes: {runtime} failed (exit {result.returncode}): "
                         f"{(result.stderr.strip().splitlines() or [line])[-1]}")
    return {key: float(value) for key, value in found.groupdict().items()}


def main() -> int:
    print(f"paper mission, {METHOD}, three runtimes back to back; {time.strftime('%Y-%m-%d %H:%M %Z')}, "
          f"{platform.machine()}, nproc {os.cpu_count()}, load {' / '.join(f'{v:.1f}' for v in os.getloadavg())}")
    with tempfile.TemporaryDirectory() as tmp:
        results, tracks = {}, {}
        for runtime in RUNTIMES:
            bag = Path(tmp) / f"{runtime}.mcap"
            results[runtime] = launch(runtime, bag)
            tracks[runtime] = odometry(bag)
    direct = tracks["direct"]
    print(f"{'runtime':<10} {'× real time':>12} {'start-up s':>11} {'wall s':>8} {'odometry':>10}  "
          "same bytes as direct")
    for runtime in RUNTIMES:
        r, track = results[runtime], tracks[runtime]
        same = all(a == b for a, b in zip(track, direct, strict=False)) and abs(len(track) - len(direct)) <= 5
        print(f"{runtime:<10} {r['rtf']:>12.1f} {r['startup']:>11.1f} {r['wall']:>8.1f} {len(track):>10}  "
              f"{'yes' if same else 'NO'}")
    return 0 if all(all(a == b for a, b in zip(tracks[r], direct, strict=False)) for r in RUNTIMES) else 1


if __name__ == "__main__":
    sys.exit(main())
