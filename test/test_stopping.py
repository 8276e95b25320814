"""Stopping a run from outside (issue 27): SIGTERM, SIGINT in the foreground (Ctrl-C: the launcher's process
group) and in the background of a non-interactive script (where a shell starts the job with SIGINT ignored),
and SIGKILL, each sent to the launcher mid-mission, in every runtime. Each must leave no process of the graph
behind and a bag that reads from the start: finished and without a gap when the launcher could stop the graph
itself, readable up to the interruption when it was killed. The launcher's line names the signal and the
simulation time, and its exit code is 128 + the signal's number."""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from auv_bringup.bag_reader import BagReader
from auv_bringup.bag_steps import recording_summary
from auv_common import interface

from conftest import PAPER_SCENARIO, next_domain_id
from test_graph import launch_command

MODES = ("SIGTERM", "SIGINT", "SIGINT in the background", "SIGKILL")
STOPPED_WITHIN = 30.0  # s (wall): the launcher's own stop is bounded by the recorder's drain and the nodes' 5 s


def graph_processes(launcher: int) -> list[int]:
    """The processes a launcher started (every one carries its pid in interface.LAUNCHER_PID), still running."""
    needle = f"{interface.LAUNCHER_PID}={launcher}".encode()
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == launcher:
            continue
        try:
            if needle in Path(f"/proc/{entry}/environ").read_bytes().split(b"\0"):
                found.append(int(entry))
        except OSError:  # gone meanwhile, or a zombie
            continue
    return found


class Run:
    """One auv-launch of the paper mission, in the foreground of its own session or in the background of a
    non-interactive bash script."""

    def __init__(self, tmp_path: Path, runtime: str, mode: str) -> None:
        self.mode, self.runtime = mode, runtime
        name = mode.replace(" ", "_")
        self.bag = tmp_path / f"{runtime}-{name}.mcap"
        command = launch_command(PAPER_SCENARIO, "mpc_smc", self.bag, "--runtime", runtime)
        env = dict(os.environ, ROS_DOMAIN_ID=str(next_domain_id()), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        self.pid_file = tmp_path / f"{runtime}-{name}.pid"
        if mode.endswith("in the background"):
            script = f"{shlex.join(command)} </dev/null & echo $! > {shlex.quote(str(self.pid_file))}; wait $!"
            command = ["bash", "-c", script]
        self.proc = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     start_new_session=True)

    @property
    def launcher(self) -> int:
        if self.mode.endswith("in the background"):
            deadline = time.monotonic() + 10.0
            while not self.pid_file.exists() or not self.pid_file.read_text().strip():
                assert time.monotonic() < deadline, "the script did not start the launcher"
                time.sleep(0.05)
            return int(self.pid_file.read_text())
        return self.proc.pid

    def underway(self) -> bool:
        """The mission is flying: the bag holds some seconds of it (the recorder flushes once a second)."""
        return self.bag.exists() and self.bag.stat().st_size > 300_000

    def signal(self) -> None:
        launcher = self.launcher
        self.nodes = graph_processes(launcher)
        if self.mode == "SIGINT":  # Ctrl-C: the terminal signals the foreground process group
            os.killpg(launcher, signal.SIGINT)
        else:
            os.kill(launcher, getattr(signal, self.mode.split()[0]))

    def stop(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        for pid in graph_processes(self.launcher):
            os.kill(pid, signal.SIGKILL)


@pytest.mark.parametrize("runtime", ["processes", "composed", "direct"])
def test_a_signalled_launcher_stops_its_graph_and_keeps_a_readable_bag(tmp_path, runtime):
    runs = [Run(tmp_path, runtime, mode) for mode in MODES]
    try:
        deadline = time.monotonic() + 120.0
        for run in runs:
            while not run.underway():
                assert run.proc.poll() is None, (run.mode, run.proc.communicate()[1][-2000:])
                assert time.monotonic() < deadline, (run.mode, "the mission did not get under way")
                time.sleep(0.05)
            run.signal()
        for run in runs:
            out, err = run.proc.communicate(timeout=STOPPED_WITHIN)
            signum = getattr(signal, run.mode.split()[0])
            killed = signum == signal.SIGKILL
            # the launcher's exit code: 128 + N, as a shell gives it (the bash script passes it on); SIGKILL is
            # the kernel's
            assert run.proc.returncode == (-signal.SIGKILL if killed and run.proc.pid == run.launcher else
                                           128 + signum), (run.mode, run.proc.returncode, err[-2000:])
            if not killed:
                lines = err.strip().splitlines()
                assert lines[-1].startswith("auv-launch: paper mpc_smc: interrupted by "
                                            f"{signal.Signals(signum).name} at t = "), (run.mode, err[-2000:])
                assert "Traceback" not in err, (run.mode, err[-3000:])
            # no node outlives its launcher, even a killed one (they end with it: the parent-death signal)
            ended = time.monotonic() + STOPPED_WITHIN
            while (left := graph_processes(run.launcher)) and time.monotonic() < ended:
                time.sleep(0.1)
            assert not left, (run.mode, left)
            if runtime != "direct":
                assert run.nodes, (run.mode, "no process of the graph was seen running")
            with BagReader(run.bag) as reader:
                # the graph's recorder finishes the bag whatever ended its launcher; the direct runtime's writer
                # is the launcher itself: killed, its bag is readable up to its last complete chunk
                assert reader.truncated == (killed and runtime == "direct"), (run.mode, reader.problem)
                counts = reader.topic_counts()
                steps = recording_summary(reader.metadata)
            assert counts[interface.ODOMETRY][0] > 500, (run.mode, counts)
            if not reader.truncated:
                assert steps is not None and steps["first_ns"] == 0 and steps["missing_steps"] == 0, (run.mode, steps)
            if runtime != "direct":  # every node's log ends without a traceback
                for log in (run.bag.with_suffix(".d") / "logs").glob("*.log"):
                    assert "Traceback" not in log.read_text(), (run.mode, log.name, log.read_text()[-3000:])
    finally:
        for run in runs:
            run.stop()


def test_a_second_signal_interrupts_a_spinning_node_and_is_only_noted_during_its_shutdown():
    """The CI run that found it: SIGTERM, then a second signal landing between ``finally`` and the shutdown's
    guard gave a KeyboardInterrupt traceback in the guidance's log. A second signal raises only while the
    executor spins (a stuck callback); once the spin has ended it is noted and the shutdown goes on."""
    from auv_common.node_main import StopSignals

    stop = StopSignals()
    stop._on_signal(signal.SIGTERM, None)
    assert stop.signum == signal.SIGTERM
    stop._on_signal(signal.SIGINT, None)  # outside the spin: no raise, the first signal is what stopped it
    assert stop.signum == signal.SIGTERM
    stop.spinning = True
    with pytest.raises(KeyboardInterrupt):
        stop._on_signal(signal.SIGINT, None)


STOPPED_MID_SPIN = """
import os, signal, sys
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from auv_common.node_main import run_node

class Mangled(SingleThreadedExecutor):
    # a stop signal noted, then the second one's KeyboardInterrupt as pybind11 passes it on from inside rclpy's wait
    def spin_until_future_complete(self, future, timeout_sec=None):
        if sys.argv[1] == "stopping":
            os.kill(os.getpid(), signal.SIGTERM)
        raise RuntimeError("Unable to convert call argument '0' to Python object")

sys.exit(run_node("mangled", lambda: Node("mangled"), args=["mangled"], executor_factory=Mangled))
"""


@pytest.mark.parametrize("stopping", [True, False])
def test_a_second_signal_mangled_by_pybind11_inside_the_spin_is_a_stop_and_not_a_traceback(stopping):
    """Seen once on a loaded machine (three test workers), in the guidance's log of a SIGKILLed launcher's graph:
    the second signal's KeyboardInterrupt, raised while rclpy's C++ called back into Python, came out of the spin
    as pybind11's RuntimeError and the node ended with a traceback. During a stop it is a stop (exit 0, nothing
    on stderr); the same error without a stop signal is a real failure and still says so."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(next_domain_id()), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    result = subprocess.run([sys.executable, "-c", STOPPED_MID_SPIN, "stopping" if stopping else "failing"],
                            env=env, capture_output=True, text=True, timeout=60)
    if stopping:
        assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr[-2000:]
    else:
        assert result.returncode != 0 and "Unable to convert call argument" in result.stderr, result.stderr[-2000:]
