"""A busy machine (issue 27): with both cores saturated by busy processes (one per core) and three graphs, a
healthy graph runs to its end -- a launcher short of CPU once stopped it as dead, its monitor deaf to every
heartbeat (beside four busy processes and two other graphs, the launcher before this issue stopped 2 of 6 runs of
this mission as dead, at t = 92 s and 106 s, 2026-12-24) -- and in the
same conditions a killed node and a stopped (SIGSTOP) node are named within the bounds the README states: a
node that exits at once, one that is alive by neither its heartbeat nor the loop's progress after
``--stall-timeout`` seconds and within one more heartbeat period; the launcher then stops the rest (at most
:data:`STOP_BOUND`)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from test_stopping import graph_processes

from auv_common import interface

from conftest import CONFIG, next_domain_id
from test_graph import launch_command

STALL_TIMEOUT = 3.0  # s: --stall-timeout for these runs (the default is 15 s)
BUSY_PER_CORE = 1    # busy processes per core: with the three graphs, both cores saturated (the other test
                     # worker's tests too: more per core slowed the whole suite by a minute)
STOP_BOUND = 8.0     # s (wall): the stop after a failure: SIGCONT, SIGINT and 5 s to each node, the recorder's drain


SQUARE = CONFIG / "scenarios" / "square20.yaml"
HEALTHY_TIME = 120.0  # s: the healthy run's --max-time (a partial run: exit 0), past those two false stops


def start(bag: Path, *extra: str) -> subprocess.Popen:
    env = dict(os.environ, ROS_DOMAIN_ID=str(next_domain_id()), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.Popen(launch_command(SQUARE, "mpc_smc", bag, "--stall-timeout", str(STALL_TIMEOUT), *extra),
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def node_pid(launcher: int, node: str) -> int:
    """The pid of the node the launcher started (its executable runs ``python -m <package>.<node>_node``)."""
    from auv_bringup.graph import node_module

    for pid in graph_processes(launcher):
        try:
            command = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace").split("\0")
        except OSError:
            continue
        if node_module(node) in command:
            return pid
    raise AssertionError(f"no {node} process of launcher {launcher}")


def underway(bag: Path) -> bool:
    return bag.exists() and bag.stat().st_size > 300_000  # the recorder flushes once a second


def test_on_a_saturated_machine_a_healthy_graph_completes_and_a_failed_node_is_named_in_time(tmp_path):
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"], start_new_session=True)
            for _ in range(BUSY_PER_CORE * (os.cpu_count() or 2))]
    runs = {}
    try:
        runs = {"healthy": start(tmp_path / "healthy.mcap", "--max-time", str(HEALTHY_TIME)),
                "killed": start(tmp_path / "killed.mcap"), "stopped": start(tmp_path / "stopped.mcap")}
        faults = {"killed": ("sonar", signal.SIGKILL), "stopped": ("guidance", signal.SIGSTOP)}
        struck: dict[str, float] = {}
        deadline = time.monotonic() + 240.0
        while len(struck) < len(faults):
            for name, (node, signum) in faults.items():
                if name not in struck and underway(tmp_path / f"{name}.mcap"):
                    os.kill(node_pid(runs[name].pid, node), signum)
                    struck[name] = time.monotonic()
                assert runs[name].poll() is None, (name, runs[name].communicate()[1][-2000:])
            assert time.monotonic() < deadline, "the faulted missions did not get under way"
            time.sleep(0.05)
        exited: dict[str, float] = {}  # when each launcher ended (it writes a few lines only: no pipe fills up)
        while len(exited) < len(runs):
            exited |= {name: time.monotonic() for name, proc in runs.items() if name not in exited and proc.poll()
                       is not None}
            assert time.monotonic() < deadline + 240.0, f"{set(runs) - set(exited)} did not end"
            time.sleep(0.02)
        results = {name: (*proc.communicate(), exited[name]) for name, proc in runs.items()}
    finally:
        for proc in busy:
            os.killpg(proc.pid, signal.SIGKILL)
        for proc in runs.values():
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
            for pid in graph_processes(proc.pid):
                os.kill(pid, signal.SIGCONT)
                os.kill(pid, signal.SIGKILL)

    out, err, _ = results["healthy"]
    assert runs["healthy"].returncode == 0 and f"max-time {HEALTHY_TIME:g} s reached" in out, err[-3000:]

    out, err, ended = results["killed"]
    assert runs["killed"].returncode == 1, err[-3000:]
    assert re.search(r"node 'sonar' died \(exit code -9\) at t = ", err), err[-3000:]
    assert ended - struck["killed"] < 1.0 + STOP_BOUND, ended - struck["killed"]

    out, err, ended = results["stopped"]
    assert runs["stopped"].returncode == 1, err[-3000:]
    found = re.search(r"node 'guidance' stopped answering at t = [0-9.]+ s \(no heartbeat for ([0-9.]+) s\)", err)
    assert found, err[-3000:]
    assert STALL_TIMEOUT <= float(found[1]) <= STALL_TIMEOUT + interface.HEARTBEAT_PERIOD + 0.5, found[0]
    assert ended - struck["stopped"] < STALL_TIMEOUT + 1.0 + STOP_BOUND, ended - struck["stopped"]
