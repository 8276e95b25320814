"""Shared test fixtures: isolated ROS domains, node processes that are always cleaned up, a test node.

Every topic-level test runs its processes on a ROS_DOMAIN_ID of its own with discovery limited to this
host (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST), and the suite fails if any process is left behind.
"""

from __future__ import annotations

import itertools
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from hypothesis import settings as hypothesis_settings

from auv_bringup import dds_profile

REPO = Path(__file__).resolve().parents[1]
TEST_DIR = REPO / "test"
CONFIG = REPO / "config"
PARAMS_FILE = CONFIG / "params.yaml"
VEHICLE_FILE = CONFIG / "vehicle" / "remus100.yaml"  # the simulator's and the controller's second params file
PAPER_SCENARIO = CONFIG / "scenarios" / "paper.yaml"
PAPER_RULE_SET = CONFIG / "sets" / "paper_rule.yaml"  # the paper's avoidance and a level sonar (issue 28)


def paper_rule() -> list[tuple[str, str, object]]:
    """The overrides of config/sets/paper_rule.yaml, (node, parameter, value) as --set-file applies them."""
    from auv_bringup.launch_config import load_parameter_set

    return [entry[:3] for entry in load_parameter_set(PAPER_RULE_SET)]

# The ament index of the venv (docs/design.md §13) and localhost-only discovery, for this process and its children.
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["PATH"] = f"{Path(sys.prefix) / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}"



def pytest_configure(config: pytest.Config) -> None:
    """This process's DDS participants (the tests' own nodes, the launcher's monitor run in-process) with the
    profile auv-launch gives its nodes: Fast DDS reads it when the process makes its first participant, so one
    is made here. Its 0.5 s announcements let a node started by a test discover a long-lived test node at once:
    with the default 3 s, one auv-replay in three began to play before it had matched the test's subscriber."""
    import rclpy

    with dds_profile.for_this_process():
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=101)
        rclpy.create_node("profile_loader", context=context).destroy_node()
        rclpy.try_shutdown(context=context)


# Property tests explore the same examples on every run, so that CI is reproducible.
hypothesis_settings.register_profile("auv", derandomize=True, deadline=None)
hypothesis_settings.load_profile("auv")

def launch_with_external(launcher: list[str], env: dict[str, str], external: list[str] | None, log: Path,
                         timeout: float, cwd: Path = REPO) -> dict:
    """Run auv-launch (``launcher``, with --external NODE) and, once it names the params file of the node it
    waits for, start that node: ``external`` + ``--ros-args --params-file <that file>`` (None: nobody comes).
    The external node is stopped (SIGINT, as a user's Ctrl-C) once the launcher has ended."""
    proc = subprocess.Popen(launcher, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    node = None
    try:
        announcement = proc.stdout.readline()  # printed before the launcher waits for the node
        found = re.search(r"--params-file (\S+)", announcement)
        if found and external is not None:
            with open(log, "w") as out:
                node = subprocess.Popen([*external, "--ros-args", "--params-file", found[1]], env=env, stdout=out,
                                        stderr=subprocess.STDOUT, start_new_session=True)
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        if node is not None:  # an external node is its starter's to stop
            os.killpg(node.pid, signal.SIGINT)
            try:
                node.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(node.pid, signal.SIGKILL)
                node.wait()
    return {"code": proc.returncode, "announcement": announcement, "out": out, "err": err,
            "external_code": None if node is None else node.returncode,
            "external_log": log.read_text() if node is not None else ""}


_domains = itertools.count()
_spawned: list[subprocess.Popen] = []


def next_domain_id() -> int:
    """A domain id for one test (1-100): each pytest-xdist worker has its own 50 (gw0: 1-50, gw1: 51-100), which
    it goes through in turn; the start is spread by process id so that concurrent suites rarely collide."""
    worker = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw") or 0) % 2
    return 1 + 50 * worker + (os.getpid() * 13 + next(_domains)) % 50


def node_executable(node: str) -> str:
    """The installed executable of ``node`` (graph.NODES: its package and executable), as `ros2 run` finds it."""
    from auv_bringup.graph import package_executable
    from auv_common.ament import executable_path

    return executable_path(*package_executable(node))


def node_command(node: str, *overrides: str, params_file: Path = PARAMS_FILE) -> list[str]:
    """The node as `ros2 run PACKAGE EXECUTABLE --ros-args --params-file … -p NAME:=VALUE …` would start it."""
    command = [node_executable(node), "--ros-args", "--params-file", str(params_file)]
    for override in overrides:
        command += ["-p", override]
    return command


@pytest.fixture
def domain_id() -> int:
    return next_domain_id()


class NodeProcesses:
    """Starts node executables on one domain; stops (SIGINT, then SIGKILL) whatever is left at teardown."""

    def __init__(self, domain: int, log_dir: Path) -> None:
        self.domain = domain
        self.log_dir = log_dir
        self.env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1")
        # the short DDS heartbeat auv-launch gives its nodes (auv_bringup/dds_profile.py): a node that waits for
        # the acknowledgement of its last messages (the simulator at max_time) ends ~3 s sooner
        dds_profile.apply(self.env, log_dir)
        self.started: list[subprocess.Popen] = []

    def start(self, command: list[str], name: str | None = None) -> subprocess.Popen:
        name = name or Path(command[0]).name
        out = open(self.log_dir / f"{name}-{len(self.started)}.log", "w+")
        proc = subprocess.Popen(command, env=self.env, stdout=out, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True)
        proc.log = out  # type: ignore[attr-defined]
        self.started.append(proc)
        _spawned.append(proc)
        return proc

    @staticmethod
    def output(proc: subprocess.Popen) -> str:
        proc.log.flush()  # type: ignore[attr-defined]
        proc.log.seek(0)  # type: ignore[attr-defined]
        return proc.log.read()  # type: ignore[attr-defined]

    def stop_all(self) -> None:
        for proc in self.started:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGCONT)  # a test may have stopped it
                os.killpg(proc.pid, signal.SIGINT)
        deadline = time.monotonic() + 5.0
        for proc in self.started:
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
            proc.log.close()  # type: ignore[attr-defined]


def node_statuses(into: list) -> Callable:
    """A /diagnostics callback that keeps the nodes' own statuses in ``into``, not their heartbeats."""
    from auv_common.interface import HEARTBEAT_PREFIX

    def on_diagnostics(msg) -> None:
        if not all(status.name.startswith(HEARTBEAT_PREFIX) for status in msg.status):
            into.append(msg)
    return on_diagnostics


def params_file_error(processes: NodeProcesses, tmp_path: Path, node: str, content: str) -> str:
    """Start the node on a params file holding ``content``; it must exit 2 with exactly one line: that line."""
    bad = tmp_path / "bad.yaml"
    bad.write_text(content)
    proc = processes.start([node_executable(node), "--ros-args", "--params-file", str(bad)])
    assert proc.wait(timeout=30) == 2
    lines = [line for line in processes.output(proc).splitlines() if line.strip()]
    assert len(lines) == 1, lines
    assert "Traceback" not in lines[0]
    return lines[0]


@pytest.fixture
def processes(domain_id: int, tmp_path: Path) -> Iterator[NodeProcesses]:
    manager = NodeProcesses(domain_id, tmp_path)
    yield manager
    manager.stop_all()


class ClientNode:
    """An rclpy node in the test process, on the test's domain, with its own context and executor."""

    def __init__(self, domain: int, name: str = "test_client") -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.01)
        return True

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def ros_node(domain_id: int) -> Iterator[ClientNode]:
    client = ClientNode(domain_id)
    yield client
    client.close()


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    """No test may leave a node process behind."""
    leftover = [proc for proc in _spawned if proc.poll() is None]
    for proc in leftover:
        os.killpg(proc.pid, signal.SIGKILL)
    if leftover:
        print(f"\nERROR: {len(leftover)} node process(es) were left running: "
              f"{[proc.args for proc in leftover]}", file=sys.stderr)
        session.exitstatus = 1


def launch_in_process(*argv: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """auv-launch's ``main(argv)`` in this process: its exit code, stdout and stderr, with ``env`` added to the
    environment meanwhile. For input the launcher must refuse before anything starts: the node modules its
    checks import are imported once for the whole suite, not once per case (about 1 s each). A traceback is an
    error of the test. Give a short --max-time: should a check be missing, the run would start, here."""
    import contextlib
    import io
    from unittest import mock

    from auv_bringup.launch import main

    out, err = io.StringIO(), io.StringIO()
    with mock.patch.dict(os.environ, env or {}), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main(list(argv))
            code = 0
        except SystemExit as exc:
            code = exc.code
    return subprocess.CompletedProcess(["auv-launch", *argv], code, out.getvalue(), err.getvalue())
