"""What the live view costs a lockstep run (issue 19: "no more than a few percent of its real-time factor").

The paper mission, MPC+SMC, cut to BENCH_MAX_TIME simulated seconds (default 120), through auv-launch in
lockstep, alternately without the view and with ``--view`` and a Foxglove client subscribed to every channel
(test/foxglove_client.py, the protocol tests' client), BENCH_PAIRS times (default 5), side by side, so that the
shared machine's load falls on both alike. Prints each run's loop real-time factor (the launcher's summary:
simulated time over the wall time of the loop, start-up excluded), the medians and their ratio, and what the
client received.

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


def run(bag: Path, max_time: str, view: bool) -> tuple[float, int, str]:
    """(the loop's real-time factor, messages the client received, the viewer's own account)."""
    port = free_port()
    command = [sys.executable, "-m", "auv_bringup.launch", "--scenario", str(ROOT / "config" / "scenarios" /
               "paper.yaml"), "--params", str(ROOT / "config" / "params.yaml"), "--method", "mpc_smc", "--bag",
               str(bag), "--max-time", max_time] + (["--view", str(port)] if view else [])
    env = dict(os.environ, ROS_DOMAIN_ID=os.environ.get("ROS_DOMAIN_ID", "94"),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    launcher = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    received: list[int] = []
    client = None
    if view:
        wait_until_serving(port, 60.0)
        client = threading.Thread(target=lambda: received.append(len(collect(f"ws://127.0.0.1:{port}",
                                                                             600.0).messages)))
        client.start()
    out, err = launcher.communicate()
    if client is not None:
        client.join()
    match = LOOP.search(out)
    if launcher.returncode != 0 or not match:
        sys.exit(f"run failed ({launcher.returncode}): {err.strip()[-500:] or out.strip()}")
    account = ""
    if view:
        found = CPU.search((bag.with_suffix(".d") / "logs" / "viewer.log").read_text(errors="replace"))
        account = f"; the viewer: CPU {found.group(3)} s in {found.group(2)} s" if found else ""
    return float(match.group(1)), received[0] if received else 0, account


def main() -> None:
    pairs = int(os.environ.get("BENCH_PAIRS", "5"))
    max_time = os.environ.get("BENCH_MAX_TIME", "120")
    print(f"bench_viewer {datetime.date.today()}: paper mission, mpc_smc, lockstep, {max_time} s simulated, "
          f"{pairs} pairs side by side")
    without, with_view = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(pairs):
            plain, _, _ = run(Path(tmp) / f"plain-{k}.mcap", max_time, view=False)
            viewed, messages, account = run(Path(tmp) / f"view-{k}.mcap", max_time, view=True)
            without.append(plain)
            with_view.append(viewed)
            print(f"  pair {k + 1}: without the view {plain:.1f}× real time, with --view and a client "
                  f"{viewed:.1f}× ({messages} messages to the client{account})")
    a, b = statistics.median(without), statistics.median(with_view)
    print(f"median: without {a:.1f}×, with the view {b:.1f}×: the view keeps {b / a:.1%} of the real-time factor")


if __name__ == "__main__":
    main()
