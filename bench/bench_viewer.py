"""What the live view costs a lockstep run (issue 19: "no more than a few percent of its real-time factor").

The paper mission, MPC+SMC, cut to BENCH_MAX_TIME simulated seconds (default 120), through auv-launch in
lockstep, in turn without the view, with ``--view`` and nobody watching, and with ``--view`` and a Foxglove
client subscribed to every channel (test/foxglove_client.py, the protocol tests' client, in this process: on
the same two cores, as a browser on the same machine would be), BENCH_ROUNDS rounds (default 6), side by side,
each round in another order, so that the shared machine's load falls on all alike. Prints each run's loop
real-time factor (the launcher's summary: simulated time over the wall time of the loop, start-up excluded),
the medians and their ratios, and what the client received.

    python bench/bench_viewer.py
"""

from __future__ import annotations

import datetime
import os
import re
import statistics
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test"))
from foxglove_client import collect, free_port, wait_until_serving  # noqa: E402  (the tests' client)

LOOP = re.compile(r"loop ([0-9.]+)× real time")


CPU = re.compile(r"served (\d+) messages of the graph in ([0-9.]+) s wall, CPU ([0-9.]+) s")


def run(bag: Path, max_time: str, view: bool, client: bool = True) -> tuple[float, int, str]:
    """(the loop's real-time factor, messages the client received, the viewer's own account)."""
    port = free_port()
    command = [sys.executable, "-m", "auv_bringup.launch", "--scenario", str(ROOT / "config" / "scenarios" /
               "paper.yaml"), "--params", str(ROOT / "config" / "params.yaml"), "--method", "mpc_smc", "--bag",
               str(bag), "--max-time", max_time] + (["--view", str(port)] if view else [])
    env = dict(os.environ, ROS_DOMAIN_ID=os.environ.get("ROS_DOMAIN_ID", "94"),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    launcher = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    received: list[int] = []
    watcher = None
    if view and client:
        wait_until_serving(port, 60.0)
        watcher = threading.Thread(target=lambda: received.append(len(collect(f"ws://127.0.0.1:{port}",
                                                                             600.0).messages)))
        watcher.start()
    out, err = launcher.communicate()
    if watcher is not None:
        watcher.join()
    match = LOOP.search(out)
    if launcher.returncode != 0 or not match:
        sys.exit(f"run failed ({launcher.returncode}): {err.strip()[-500:] or out.strip()}")
    account = ""
    if view:
        found = CPU.search((bag.with_suffix(".d") / "logs" / "viewer.log").read_text(errors="replace"))
        account = f"; the viewer: CPU {found.group(3)} s in {found.group(2)} s" if found else ""
    return float(match.group(1)), received[0] if received else 0, account


def main() -> None:
    rounds = int(os.environ.get("BENCH_ROUNDS", "6"))
    max_time = os.environ.get("BENCH_MAX_TIME", "120")
    print(f"bench_viewer {datetime.date.today()}: paper mission, mpc_smc, lockstep, {max_time} s simulated, "
          f"{rounds} rounds side by side")
    without, unwatched, watched = [], [], []
    variants = [("plain", False, False), ("alone", True, False), ("view", True, True)]
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(rounds):
            results = {}
            # each round in another order: the shared machine's load drifts, and a fixed order would put the
            # drift on one variant
            for name, view, client in variants[k % 3:] + variants[:k % 3]:
                results[name] = run(Path(tmp) / f"{name}-{k}.mcap", max_time, view=view, client=client)
            (plain, _, _), (alone, _, alone_account), (viewed, messages, account) = (
                results["plain"], results["alone"], results["view"])
            without.append(plain)
            unwatched.append(alone)
            watched.append(viewed)
            print(f"  round {k + 1}: without the view {plain:.1f}× real time; with --view, nobody watching "
                  f"{alone:.1f}×{alone_account}; with --view and a client {viewed:.1f}× ({messages} messages to "
                  f"the client{account})")
    a, b, c = statistics.median(without), statistics.median(unwatched), statistics.median(watched)
    print(f"median: without {a:.1f}×; with the view {b:.1f}× ({b / a:.1%}) unwatched, {c:.1f}× ({c / a:.1%}) with "
          "a client subscribed to every channel (in this process, on the same two cores)")


if __name__ == "__main__":
    main()
