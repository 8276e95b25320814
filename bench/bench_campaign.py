"""Campaign throughput (issue 18): missions per second on a LocalCluster of 1 and of 2 worker processes, the
same campaign back to back in one run (the machine is shared: the ratio is the figure, with its date).

    python bench/bench_campaign.py            # BENCH_SAMPLES (8) samples of config/campaigns/default.yaml

The campaign's own rerun of the worst samples with a bag is left out (keep_worst=0), and so is the cluster's
start-up: the clock runs from the first task submitted to the last row back.
"""

from __future__ import annotations

import datetime
import os
import platform
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from auv_bringup.campaign import run_campaign
from auv_bringup.campaign_config import load_campaign

REPO = Path(__file__).resolve().parents[1]
SAMPLES = int(os.environ.get("BENCH_SAMPLES", 8))


def main() -> None:
    import logging

    from distributed import Client, LocalCluster

    campaign = replace(load_campaign(REPO / "config" / "campaigns" / "default.yaml"), samples=SAMPLES)
    missions = SAMPLES * len(campaign.methods)
    rates = {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as out, \
                LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                             silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
            client.run(lambda: __import__("auv_bringup.direct"))  # imports done before the clock starts
            started = time.monotonic()
            rows = run_campaign(campaign, Path(out), REPO / "config" / "params.yaml", client=client, keep_worst=0)
            wall = time.monotonic() - started
        failed = sum(r["status"] != "ok" for r in rows)
        rates[workers] = missions / wall
        print(f"{workers} worker(s): {missions} missions in {wall:.1f} s = {rates[workers]:.3f} missions/s "
              f"({failed} failed)")
    print(f"2 workers / 1 worker: {rates[2] / rates[1]:.2f}× ({datetime.date.today()}, {os.cpu_count()} cores, "
          f"{platform.processor() or platform.machine()})")


if __name__ == "__main__":
    main()
