"""auv-launch's node processes: the output directory, one params file per node, starting and stopping them.

Each node the launcher starts is its installed executable (graph.NODES: package and executable, as
``ros2 run`` finds it) on its own params file in ``<bag>.d/``, logging to ``<bag>.d/logs/<node>.log``, in a
process group of its own so that a signal reaches all of it.
"""

from __future__ import annotations

import os
import secrets
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from auv_bringup import dds_profile
from auv_bringup.graph import NODES, VIEWER
from auv_bringup.launch_config import Plan
from auv_bringup.launch_errors import EXIT_USAGE, LaunchError
from auv_common import interface
from auv_common.ament import executable_path


@dataclass
class NodeProcess:
    name: str
    command: list[str]
    log_path: Path
    process: subprocess.Popen | None = None
    log: Any = None
    interrupted: bool = False

    def start(self, env: dict) -> None:
        self.log = open(self.log_path, "w")
        self.process = subprocess.Popen(self.command, env=env, stdout=self.log, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL, start_new_session=True)

    def exit_code(self) -> int | None:
        return None if self.process is None else self.process.poll()

    def last_line(self) -> str:
        try:
            lines = [line.strip() for line in self.log_path.read_text(errors="replace").splitlines() if line.strip()]
        except OSError:
            return ""
        errors = [line for line in lines if "[ERROR]" in line or "error" in line.lower()]
        return (errors or lines or [""])[-1]

    def interrupt(self) -> None:
        """SIGINT to the process group, continued first: a stopped process cannot take it."""
        if self.process is not None and self.process.poll() is None:
            self.interrupted = True
            try:
                os.killpg(self.process.pid, signal.SIGCONT)
                os.killpg(self.process.pid, signal.SIGINT)
            except ProcessLookupError:
                pass

    def stop(self, timeout: float) -> None:
        """Interrupt (once: a second SIGINT would land in the node's own shutdown), wait, then SIGKILL."""
        if self.process is None:
            return
        if self.process.poll() is None:
            if not self.interrupted:
                self.interrupt()
            try:
                self.process.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()
        if self.log is not None:
            self.log.close()
            self.log = None


def prepare_output(bag: Path) -> bool:
    """The bag's directory and ``<bag>.d/logs/``, and a bag that can be written, before any node starts.

    One line (LaunchError, exit 2) naming the path if not. Returns whether ``<bag>.d`` was created here:
    a start that fails before any node runs removes it again, as there is nothing in it to look at.
    """
    work = bag.with_suffix(".d")
    created = not work.exists()
    what = "create the directory"
    try:
        bag.parent.mkdir(parents=True, exist_ok=True)
        what = "write"
        _probe_writable(bag)
        what = "create the directory"
        (work / "logs").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LaunchError(EXIT_USAGE, f"--bag {bag}: cannot {what} {exc.filename or bag}: "
                                      f"{exc.strerror or exc}") from None
    return created


def _probe_writable(path: Path) -> None:
    """OSError unless ``path`` can be created or replaced (by the recorder); leaves it as it was."""
    existed = path.exists()
    with open(path, "ab"):
        pass
    if not existed:
        path.unlink()


def node_environment(work: Path) -> dict[str, str]:
    """The environment of the nodes: the launcher's, with ``work``/fastdds.xml (auv_bringup.dds_profile) as the
    Fast DDS profile file unless the user has one, the launcher's pid (interface.LAUNCHER_PID), with which every
    node it starts ends (auv_common.node_main.end_with_launcher), and the run's own token (interface.LAUNCH_ID),
    which their heartbeats carry: how the launcher's monitor tells its nodes from another run's of the same
    names on the same domain."""
    own = {interface.LAUNCHER_PID: str(os.getpid()), interface.LAUNCH_ID: f"{os.getpid()}-{secrets.token_hex(6)}"}
    try:
        return dds_profile.environment(work) | own  # they end with it, and say whose they are
    except OSError as exc:
        raise LaunchError(EXIT_USAGE, f"cannot write {work / dds_profile.FILE_NAME}: {exc.strerror}") from None


def check_view_port(viewer: dict[str, Any]) -> None:
    """LaunchError (one line, exit 2) unless the viewer's host and port can be listened on: before anything
    starts, rather than a viewer that dies among the started nodes."""
    import socket

    host, port = viewer["host"], viewer["port"]
    try:
        family = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0][0]
        with socket.create_server((host, port), family=family):
            pass
    except socket.gaierror as exc:
        raise LaunchError(EXIT_USAGE, f"--view: cannot serve the view on {host}:{port}: {exc.strerror} "
                                      f"(viewer.host)") from None
    except OSError as exc:
        reason = os.strerror(exc.errno) if exc.errno else str(exc)
        raise LaunchError(EXIT_USAGE, f"--view: cannot serve the view on {host}:{port}: {reason} "
                                      f"(another viewer? choose a port: --view PORT)") from None


def node_processes(plan: Plan, work: Path) -> dict[str, NodeProcess]:
    """One params file per node in ``work`` -- an external node's too, to start it with -- and the processes
    of the nodes the launcher starts, in the order of graph.NODES, and with --view the viewer last."""
    processes = {}
    for name, package, executable in NODES + ((VIEWER,) if plan.view else ()):
        params_file = work / f"{name}.yaml"
        try:
            params_file.write_text(yaml.safe_dump({name: {"ros__parameters": plan.params[name]}}, sort_keys=False))
        except OSError as exc:
            raise LaunchError(EXIT_USAGE, f"--bag {plan.bag}: cannot write {params_file}: {exc.strerror}") from None
        if name in plan.external:
            continue
        try:
            path = executable_path(package, executable)
        except FileNotFoundError as exc:
            raise LaunchError(EXIT_USAGE, str(exc)) from None
        processes[name] = NodeProcess(name, [path, "--ros-args", "--params-file", str(params_file)],
                                      work / "logs" / f"{name}.log")
    return processes


class NodeInProcess:
    """One node of the ``composed`` process, as the supervision sees a node: the process is started and
    signalled once whichever node asks, and its end is the end of the node that ended it -- named in its
    log ("composed: node 'NAME' ended"), else the simulator's (max-time, a collision, a timeout, a crash)."""

    def __init__(self, name: str, shared: NodeProcess) -> None:
        self.name, self.shared = name, shared

    @property
    def log_path(self) -> Path:
        return self.shared.log_path

    def start(self, env: dict) -> None:
        if self.shared.process is None:
            self.shared.start(env)

    def ender(self) -> str:
        marker = "composed: node '"
        line = next((line for line in reversed(self.shared.log_path.read_text(errors="replace").splitlines())
                     if marker in line), "")
        return line.split(marker, 1)[1].split("'", 1)[0] if line else "simulator"

    def exit_code(self) -> int | None:
        code = self.shared.exit_code()
        return code if code is not None and self.ender() == self.name else None

    def last_line(self) -> str:
        return self.shared.last_line()

    def interrupt(self) -> None:
        if not self.shared.interrupted:  # once: a second SIGINT would cut the recorder's drain short
            self.shared.interrupt()

    def stop(self, timeout: float) -> None:
        # the process holds the recorder too: it is given the recorder's time to drain and finish the bag (a
        # composed process still draining under load was SIGKILLed after 5 s, its bag left unfinished)
        self.shared.stop(max(timeout, RECORDER_STOP_TIMEOUT))


def composed_processes(plan: Plan, work: Path) -> dict[str, NodeInProcess]:
    """--runtime composed: the params files as node_processes writes them, and one ``composed`` process for
    every node, seen as one entry per node (the simulator first: a crash is reported as its end)."""
    separate = node_processes(plan, work)  # the params files (and the executables' presence)
    try:
        path = executable_path("auv_bringup", "composed")
    except FileNotFoundError as exc:
        raise LaunchError(EXIT_USAGE, str(exc)) from None
    command = [path, "--ros-args"]
    for name, _, _ in NODES:
        command += ["--params-file", str(work / f"{name}.yaml")]
    shared = NodeProcess("composed", command, work / "logs" / "composed.log")
    order = ["simulator"] + [name for name, _, _ in NODES if name != "simulator"]
    return {name: NodeInProcess(name, shared) for name in order} | {
        name: process for name, process in separate.items() if name == VIEWER[0]}  # --view: in its own process


RECORDER_STOP_TIMEOUT = 15.0  # s (wall): more than the recorder's own drain limit (recorder_node.DRAIN_LIMIT)


def stop_all(processes: dict[str, NodeProcess]) -> None:
    """The loop first (simulator), then the other nodes, the recorder last so that it drains and closes.
    An external node is the user's: it is left running."""
    order = [name for name in ("simulator", "sonar", "guidance", "controller", VIEWER[0]) if name in processes]
    for name in order:  # the viewer (--view) with the loop: it is no part of it, and nothing waits for it
        processes[name].interrupt()
    for name in order:
        processes[name].stop(timeout=5.0)
    if "recorder" in processes:
        time.sleep(0.2)
        processes["recorder"].stop(timeout=RECORDER_STOP_TIMEOUT)
