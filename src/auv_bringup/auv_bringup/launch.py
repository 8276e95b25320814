"""``auv-launch``: the whole graph as separate processes, in lockstep, recorded to MCAP (SPEC §10, §12).

    auv-launch --scenario FILE [--params FILE] [--method los_pid|los_smc|mpc_smc] [--bag OUT.mcap]
               [--realtime RATE] [--max-time S] [--on-contact stop|continue] [--set NODE.PARAMETER=VALUE ...]
               [--external NODE ... [--external-timeout S]] [--stall-timeout S]

It validates the scenario and the params file first (one line naming the key, exit 2), writes one
params file per node (config/params.yaml plus the scenario), starts the five nodes through their installed
executables on the current ROS_DOMAIN_ID, waits until every endpoint of the graph is discovered (which
endpoints follows the parameters: auv_bringup.graph), then lets the simulator, which owns time, start
(/auv/start). It shows progress on a terminal, stops every process when the mission completes or max-time
is reached and prints a one-line summary (exit 0).

``--external NODE``: NODE is the user's. Its params file is written and named in one line, and the launcher
waits (``--external-timeout``) for a node of that name to join and offer what the loop needs of it
(graph.loop_endpoints) instead of starting it; it is never stopped by the launcher.

Supervision: a node that exits, or whose heartbeat (interface.HEARTBEAT_PREFIX) has been silent for
``--stall-timeout`` wall seconds -- stopped (SIGSTOP), hung, or stuck in a callback, the recorder included,
which the loop does not wait for -- or a loop that has made no progress for as long, makes the launcher
stop the rest, keep the bag, name the node and exit 1; Ctrl-C does the same with exit 130. A stopped
process is continued before it is told to stop, so that the recorder can still finish its file. An
external node is judged by the loop's progress, its presence in the graph and, if it sends one, its
heartbeat.
"""

from __future__ import annotations

import argparse
import copy
import importlib
import math
import os
import shutil
import signal
import struct
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import yaml

from auv_bringup import graph
from auv_bringup.graph import NODE_NAMES, NODES
from auv_bringup.scenario import Scenario, ScenarioError, load_scenario, load_yaml
from auv_common import interface
from auv_common.settings import flatten_parameters
from auv_common.ament import ensure_own_prefix, executable_path
from auv_common.interface import HEARTBEAT_PERIOD, NANOSECONDS

EXIT_OK, EXIT_FAILURE, EXIT_USAGE, EXIT_COLLISION, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
METHODS = {"los_pid": ("los", "pid"), "los_smc": ("los", "smc"), "mpc_smc": ("mpc", "smc")}

HEARTBEAT_LATE = 4 * HEARTBEAT_PERIOD  # s (wall): a heartbeat this old names the node when the loop stalls
STARTUP_WAIT = 60.0        # s (wall): for the nodes the launcher starts to be discovered
WIRING_TIMEOUT = 60.0      # s (wall): then for every endpoint of the graph (graph.expected_endpoints)
EXTERNAL_WAIT = 120.0      # s (wall): default --external-timeout, for a node the user starts by hand
STARTUP_TIMEOUT_MAX = 3600.0  # s: the simulator's largest startup_timeout
PRESENCE_PERIOD = 0.5      # s (wall): how often the graph is looked at for an external node


def _node_module(node: str) -> str:
    """The module of a node (PARAMETER_GROUPS, configure()): <package>.<executable>_node."""
    package, executable = next((p, e) for n, p, e in NODES if n == node)
    return f"{package}.{executable}_node"


class LaunchError(Exception):
    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code = code


# -- configuration -----------------------------------------------------------------------------------------
def _set(tree: dict, dotted: str, value: Any) -> None:
    """tree[a][b][c] = value for 'a.b.c', creating the levels; ValueError if a level is a value."""
    *parents, leaf = dotted.split(".")
    for depth, key in enumerate(parents):
        tree = tree.setdefault(key, {})
        if not isinstance(tree, dict):
            raise ValueError(f"'{'.'.join(parents[:depth + 1])}' is a parameter, not a group of parameters")
    tree[leaf] = value


def _get(tree: dict, dotted: str) -> Any:
    """tree[a][b] for 'a.b' (KeyError if absent)."""
    for key in dotted.split("."):
        tree = tree[key]
    return tree


def _floats(values) -> list[float]:
    return [float(v) for v in values]


def _merged(base: dict, top: dict) -> dict:
    """``base`` with ``top`` laid over it, group by group (as rcl reads two params files: the later wins)."""
    for key, value in top.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            _merged(base[key], value)
        else:
            base[key] = value
    return base


def node_parameters(scenario: Scenario, base: dict, vehicle: dict, method: str, bag: Path, realtime: float,
                    max_time: float, overrides: list[tuple[str, str, Any]], external_wait: float = 0.0
                    ) -> dict[str, dict]:
    """{node: ros__parameters} from the params file, the vehicle file (``vehicle``: its /** parameters, for the
    simulator and the controller), the scenario and the command line.

    ``external_wait``: how long the launcher waits for an external node to join (0: none is external);
    the simulator then waits as long for its first step.
    """
    law, controller = METHODS[method]
    params = {}
    for node, _, _ in NODES:
        section = base.get(node, {})
        params[node] = copy.deepcopy(section.get("ros__parameters", {})) if isinstance(section, dict) else {}
    for node in ("simulator", "controller"):  # the vehicle file first, a node's own vehicle.* on top of it
        params[node] = _merged(copy.deepcopy(vehicle), params[node])
    sim = params["simulator"]
    sim.update({
        "initial_position": _floats(scenario.start_position), "initial_pitch": scenario.start_pitch,
        "initial_yaw": scenario.start_yaw,
        "uncertainty_start": _floats(w.start for w in scenario.uncertainty),
        "uncertainty_end": _floats(w.end for w in scenario.uncertainty),
        "uncertainty_scale": _floats(w.scale for w in scenario.uncertainty),
        "realtime_rate": float(realtime), "max_time": float(max_time), "wait_for_start": True,
    })
    obstacles = {"sphere_centers": _floats(v for o in scenario.obstacles for v in o.center),
                 "sphere_radii": _floats(o.radius for o in scenario.obstacles)}
    params["sonar"].update(obstacles)
    sim.update(obstacles)  # the ground truth of the simulator's contact check: the same obstacles
    guidance = params["guidance"]
    guidance.update({"method": law, "surge_speed": scenario.surge_speed,
                     "acceptance_radius": scenario.acceptance_radius,
                     "waypoints": _floats(v for p in scenario.waypoints for v in p)})
    _set(guidance, "avoidance.safe_distance", scenario.safe_distance)
    ctrl = params["controller"]
    ctrl["method"] = controller
    ctrl["reference_lag"] = law == "mpc"  # the MPC's modelled inner-loop lag (SPEC §6); off for LOS
    if not realtime:
        # In lockstep a slow step is not a fault: nobody may fall back to a substitute answer (that would
        # break determinism); a dead or stuck node is the launcher's to detect.
        sim["command_timeout"] = 120.0
        ctrl["setpoint_timeout"] = 120.0
        guidance["scan_timeout"] = 120.0
    if external_wait:  # the rest of the graph is up long before a node the user starts by hand
        sim["startup_timeout"] = min(STARTUP_TIMEOUT_MAX, max(float(sim.get("startup_timeout", 0.0)),
                                                              external_wait + WIRING_TIMEOUT))
    params["recorder"]["output"] = str(bag)
    for node, name, value in overrides:
        if node not in params:
            raise LaunchError(EXIT_USAGE, f"--set {node}.{name}: no node '{node}' (nodes: {', '.join(NODE_NAMES)})")
        try:
            _set(params[node], name, value)
        except ValueError as exc:
            raise LaunchError(EXIT_USAGE, f"--set {node}.{name}: {exc}") from None
    return params


def _unflatten(flat: dict[str, Any]) -> dict[str, Any]:
    tree: dict[str, Any] = {}
    for name, value in flat.items():
        _set(tree, name, value)
    return tree


@dataclass(frozen=True)
class Sources:
    """Where each node parameter came from, to name it in an error: the params file, the scenario, a flag."""

    params_file: Path
    scenario_file: Path
    base: dict             # the params file as read
    overrides: list        # (node, name, value, the --set text)
    max_time_flag: bool    # --max-time was given
    method: str = ""       # --method, which sets both laws and the reference lag
    vehicle_file: Path | None = None  # --vehicle, the simulator's and the controller's vehicle.*

    def of(self, node: str, name: str, value: Any) -> str:
        for n, key, _, text in reversed(self.overrides):
            if (n, key) == (node, name):
                return text if text.startswith("--on-contact") else f"--set {text}"
        own = flatten_parameters(self.base.get(node, {}).get("ros__parameters", {}))
        if name.startswith("vehicle.") and name not in own and self.vehicle_file is not None:
            return self.vehicle_file.name
        if node == "simulator" and name == "realtime_rate" and value:
            return "--realtime"
        if node == "simulator" and name == "max_time" and self.max_time_flag:
            return "--max-time"
        if (node, name) in (("guidance", "method"), ("controller", "method"), ("controller", "reference_lag")):
            return f"--method {self.method}"
        if name in own and own[name] == value:
            return self.params_file.name
        return self.params_file.name if name not in _SCENARIO_KEYS.get(node, ()) else self.scenario_file.name


_RCLPY_OWN = ("use_sim_time",)  # rclpy's own parameters: never what a node's settings refuse
# the parameters node_parameters() takes from the scenario
_SCENARIO_KEYS = {"simulator": ("initial_position", "initial_pitch", "initial_yaw", "uncertainty_start",
                                "uncertainty_end", "uncertainty_scale", "max_time", "sphere_centers",
                                "sphere_radii"),
                  "sonar": ("sphere_centers", "sphere_radii"),
                  "guidance": ("surge_speed", "acceptance_radius", "waypoints", "avoidance.safe_distance")}


def check_node_parameters(params: dict[str, dict], sources: Sources) -> dict[str, dict]:
    """Every node's parameters checked as the node checks them -- its PARAMETER_GROUPS (types, ranges,
    unknown names, the checks across fields), then its configure() -- before anything starts.

    Returns the parameters as the nodes' params files must hold them (every float a float, lists as
    lists), so that rcl reads what was checked. LaunchError (one line: where the value came from, the node,
    the parameter) for the first node that would refuse its parameters; the plant is checked first, as the
    controller's nominal model is a copy of its.
    """
    from auv_common.settings import ConfigurationError, flatten_parameters, parameter_values, settings_from_values

    checked = {}
    for node in ("simulator", "sonar", "guidance", "controller", "recorder"):
        module = importlib.import_module(_node_module(node))
        values = flatten_parameters(params[node])
        try:
            settings = settings_from_values(node, values, *module.PARAMETER_GROUPS)
            module.configure(*settings)
        except ConfigurationError as exc:
            names = exc.parameters or [name for name in values if not name.startswith(_RCLPY_OWN)]
            found = list(dict.fromkeys(sources.of(node, name, values.get(name)) for name in names))
            raise LaunchError(EXIT_USAGE, f"{' + '.join(found) or sources.params_file.name}: node '{node}': "
                                          f"{exc}") from None
        flat = parameter_values(*zip(settings, (prefix for _, prefix in module.PARAMETER_GROUPS)))
        flat.update({name: value for name, value in values.items() if name not in flat})  # use_sim_time, qos_*
        checked[node] = _unflatten(flat)
    return checked


def check_graph(params: dict[str, dict], sources: Sources, external: Iterable[str]) -> None:
    """The checks across nodes, which no node can make on its own: one line (LaunchError) on the first."""
    if params["simulator"].get("use_sim_time"):
        raise LaunchError(EXIT_USAGE, f"{sources.of('simulator', 'use_sim_time', True)}: simulator.use_sim_time must "
                                      f"be false: the simulator is the source of {interface.CLOCK}")
    # values two nodes must agree on: the launcher copies neither, it says which differ
    guidance, controller_params = params["guidance"], params["controller"]
    pairs = [("period", "guidance_period")]
    if guidance["method"] == "mpc" and controller_params.get("reference_lag"):
        pairs += [("mpc.pitch_lag", "lag.pitch_time_constant"), ("mpc.yaw_lag", "lag.yaw_time_constant")]
    for guidance_name, controller_name in pairs:
        g, c = _get(guidance, guidance_name), _get(controller_params, controller_name)
        if g != c:
            found = " + ".join(dict.fromkeys((sources.of("guidance", guidance_name, g),
                                              sources.of("controller", controller_name, c))))
            raise LaunchError(EXIT_USAGE, f"{found}: guidance.{guidance_name} = {g!r} but controller.{controller_name}"
                                          f" = {c!r}: the two must be equal (set both)")
    law, controller = params["guidance"]["method"], params["controller"]["method"]
    if controller == "pid" and law != "los" and "guidance" not in external:
        found = " + ".join(dict.fromkeys(sources.of(node, "method", value)
                                         for node, value in (("controller", controller), ("guidance", law))))
        raise LaunchError(EXIT_USAGE, f"{found}: controller.method 'pid' needs guidance.method 'los': the PID "
                                      f"follows the LOS law's {interface.ATTITUDE_REFERENCE}, which the "
                                      f"'{law}' law does not publish")


def wire_simulator(params: dict[str, dict], expected: dict[str, tuple[int, int]], user_set: Iterable[str]) -> None:
    """The simulator takes its first step once /auv/odom and /clock have as many subscribers as the wired
    graph has (``expected``), unless the user set them (``user_set``: the simulator's --set names)."""
    for name, topic in (("min_odometry_subscribers", interface.ODOMETRY), ("min_clock_subscribers", interface.CLOCK)):
        if name not in user_set:
            params["simulator"][name] = expected.get(topic, (0, 0))[1]


def _parse_override(text: str) -> tuple[str, str, Any]:
    key, sep, value = text.partition("=")
    node, dot, name = key.partition(".")
    if not sep or not dot or not name:
        raise LaunchError(EXIT_USAGE, f"--set {text!r}: expected NODE.PARAMETER=VALUE")
    try:
        return node, name, load_yaml(value)
    except yaml.YAMLError:
        raise LaunchError(EXIT_USAGE, f"--set {text!r}: the value is not YAML") from None


def _load_params(path: Path) -> dict:
    try:
        data = load_yaml(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise LaunchError(EXIT_USAGE, f"{path}: cannot read: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        raise LaunchError(EXIT_USAGE, f"{path.name}{where}: not valid YAML") from None
    if not isinstance(data, dict):
        raise LaunchError(EXIT_USAGE, f"{path.name}: not a ROS 2 params file (a mapping of node sections)")
    unknown = [key for key in data if key not in NODE_NAMES]
    if unknown:
        raise LaunchError(EXIT_USAGE, f"{path.name}: {unknown[0]}: unknown node section (nodes: {', '.join(NODE_NAMES)})")
    for node, section in data.items():  # NODE: {ros__parameters: {...}}, nothing else (rcl would ignore it)
        if not isinstance(section, dict) or set(section) != {"ros__parameters"}:
            found = (", ".join(repr(k) for k in section) or "an empty section") if isinstance(section, dict) \
                else repr(section)
            raise LaunchError(EXIT_USAGE, f"{path.name}: {node}: expected exactly 'ros__parameters:' (a mapping of "
                                          f"parameters), found {found}")
        if section["ros__parameters"] is None:
            section["ros__parameters"] = {}
        if not isinstance(section["ros__parameters"], dict):
            raise LaunchError(EXIT_USAGE, f"{path.name}: {node}.ros__parameters: expected a mapping of parameters, "
                                          f"found {section['ros__parameters']!r}")
    return data


VEHICLE_SECTION = "/**"  # the vehicle file's one section: every node that loads the file reads it


DEFAULT_PARAMS = Path("config/params.yaml")             # --params
DEFAULT_VEHICLE = Path("config/vehicle/remus100.yaml")  # --vehicle


def _load_vehicle(path: Path) -> dict:
    """The /** parameters of the vehicle file (a ROS 2 params file with that one section)."""
    try:
        data = load_yaml(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise LaunchError(EXIT_USAGE, f"--vehicle {path}: cannot read: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        raise LaunchError(EXIT_USAGE, f"{path.name}{where}: not valid YAML") from None
    section = data.get(VEHICLE_SECTION) if isinstance(data, dict) else None
    if not isinstance(data, dict) or set(data) != {VEHICLE_SECTION} or not isinstance(section, dict) \
            or set(section) != {"ros__parameters"} or not isinstance(section["ros__parameters"], dict):
        raise LaunchError(EXIT_USAGE, f"{path.name}: expected one section '{VEHICLE_SECTION}:' holding "
                                      f"'ros__parameters:' (a mapping of the vehicle's parameters)")
    return section["ros__parameters"]


# -- processes --------------------------------------------------------------------------------------------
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


# -- the monitor: this process's view of the graph --------------------------------------------------------
def _stamp(data: bytes) -> int:
    """Header.stamp (or Clock.clock) in ns from a CDR payload: int32 sec, uint32 nanosec after 4 bytes."""
    sec, nanosec = struct.unpack_from("<iI", data, 4) if data[1] == 1 else struct.unpack_from(">iI", data, 4)
    return sec * NANOSECONDS + nanosec


@dataclass
class Progress:
    stamps: dict = field(default_factory=dict)        # topic -> last stamp (ns)
    progress_wall: float = field(default_factory=time.monotonic)
    time_s: float = 0.0
    leg: str = "?"
    legs: str = "?"
    to_go: float = math.nan
    complete: bool = False
    messages: int = 0
    first_odometry_wall: float | None = None
    heard: dict = field(default_factory=dict)         # node name -> wall time of its last heartbeat
    contacts: list = field(default_factory=list)      # the simulator's contact lines, in order


class Monitor:
    """An rclpy node in the launcher: progress, completion and which node stopped answering."""

    def __init__(self, answer_topics: Iterable[str] = ()) -> None:
        """``answer_topics``: loop topics to follow the stamps of, for the nodes that publish none of our
        diagnostics (external ones; graph.ANSWER_TOPICS)."""
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor

        from auv_bringup.message_types import message_class
        from auv_common import interface, qos

        self.interface = interface
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=rclpy.SignalHandlerOptions.NO)
        self.node = rclpy.create_node("auv_launch_monitor", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.progress = Progress()
        self._start_pub = None
        # one lockstep topic only (each subscription costs every node a delivery per step); which node
        # answered which step comes from the diagnostics the sonar and the guidance publish per step
        self.node.create_subscription(Odometry, interface.ODOMETRY, self._stamper(interface.ODOMETRY), qos.LOCKSTEP,
                                      raw=True)
        self.node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS, self._on_diagnostics, qos.DIAGNOSTICS)
        for topic in answer_topics:
            self.node.create_subscription(message_class(interface.RECORDED_TOPICS[topic]), topic,
                                          self._stamper(topic), qos.TOPIC_QOS[topic], raw=True)

    def _stamper(self, topic: str):
        def on_message(data: bytes) -> None:
            t = _stamp(data)
            p = self.progress
            # progress is time moving forward: a stamp seen before (or a foreign publisher's) is not progress
            if topic == self.interface.ODOMETRY and t > p.stamps.get(topic, -1):
                p.progress_wall = time.monotonic()
                p.time_s = t / NANOSECONDS
                if p.first_odometry_wall is None:
                    p.first_odometry_wall = p.progress_wall
                p.stamps[topic] = t
            elif topic != self.interface.ODOMETRY:
                p.stamps[topic] = max(t, p.stamps.get(topic, -1))
            p.messages += 1
        return on_message

    def _on_diagnostics(self, msg) -> None:
        stamp = msg.header.stamp.sec * NANOSECONDS + msg.header.stamp.nanosec
        for status in msg.status:
            if status.name.startswith(self.interface.HEARTBEAT_PREFIX):
                self.progress.heard[status.name[len(self.interface.HEARTBEAT_PREFIX):]] = time.monotonic()
                continue
            self.progress.stamps[status.name] = max(stamp, self.progress.stamps.get(status.name, -1))
            if status.name == interface.CONTACT_STATUS and status.message not in self.progress.contacts:
                self.progress.contacts.append(status.message)
            if status.name == interface.GUIDANCE_STATUS:
                values = {kv.key: kv.value for kv in status.values}
                self.progress.leg, self.progress.legs = values.get("leg", "?"), values.get("legs", "?")
                try:
                    self.progress.to_go = float(values.get("distance_to_go", "nan"))
                except ValueError:
                    pass
                if status.message == interface.MISSION_COMPLETE:
                    self.progress.complete = True

    def start_time(self) -> None:
        """Tell the simulator that the graph is wired (transient local: it gets it whenever it matches)."""
        from std_msgs.msg import Empty

        from auv_common import qos

        if self._start_pub is None:
            self._start_pub = self.node.create_publisher(Empty, self.interface.START, qos.LATCHED)
        self._start_pub.publish(Empty())

    def nodes_seen(self) -> set[str]:
        return set(self.node.get_node_names())

    def spin(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=max(0.0, min(0.05, deadline - time.monotonic())))

    def silent_node(self, names: Iterable[str], since_wall: float, timeout: float) -> tuple[str, float] | None:
        """The node whose heartbeat is the oldest, and for how long it has been silent, if longer than ``timeout``.

        A node not heard at all counts from ``since_wall``.
        """
        now = time.monotonic()
        silence = {name: now - self.progress.heard.get(name, since_wall) for name in names}
        name = max(silence, key=silence.__getitem__)
        return (name, silence[name]) if silence[name] > timeout else None

    def stalled_node(self, guidance_period_ns: int, scan_period_ns: int, answers: dict[str, str]) -> str:
        """The node whose answer for the current step is missing (its heartbeat says it is alive).

        ``answers``: node -> the key of ``progress.stamps`` that says how far it has answered (its
        diagnostics status, or the topic it answers on); no "sonar" when the guidance does not wait for
        scans, "controller" only when its commands are followed (an external simulator or controller).
        """
        s = self.progress.stamps
        t = s.get(self.interface.ODOMETRY, -1)
        due = t - t % guidance_period_ns  # the latest guidance step
        if "sonar" in answers and due % scan_period_ns == 0 and s.get(answers["sonar"], -1) < due:
            return "sonar"
        if s.get(answers["guidance"], -1) < due:
            return "guidance"
        if "controller" in answers and s.get(answers["controller"], -1) >= t:
            return "simulator"  # the command for the latest odometry is out: the next odometry is missing
        return "controller"  # the simulator waits for the controller's answer on every step

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


# -- the run ------------------------------------------------------------------------------------------------
def _arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="auv-launch", description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", required=True, type=Path, help="scenario YAML (config/scenarios/paper.yaml)")
    parser.add_argument("--params", type=Path, default=DEFAULT_PARAMS, help="ROS 2 params file")
    parser.add_argument("--vehicle", type=Path, default=DEFAULT_VEHICLE, metavar="FILE",
                        help="the vehicle's params file (a /** section), for the simulator and the controller")
    parser.add_argument("--method", choices=sorted(METHODS), default="mpc_smc")
    parser.add_argument("--bag", type=Path, help="output MCAP (default runs/<scenario>-<method>.mcap)")
    parser.add_argument("--realtime", type=float, metavar="RATE", help="pace the loop at RATE × real time")
    parser.add_argument("--max-time", type=float, metavar="S", help="stop at this simulation time (s)")
    parser.add_argument("--set", action="append", default=[], metavar="NODE.PARAMETER=VALUE",
                        help="override one node parameter (repeatable)")
    parser.add_argument("--on-contact", choices=("stop", "continue"), default="stop",
                        help="when the hull touches an obstacle: stop the run (exit 3), or go on and count the "
                             "contacts (exit 3 at the end all the same: a collision is a failed mission)")
    parser.add_argument("--stall-timeout", type=float, default=15.0, metavar="S",
                        help="wall seconds without a node's heartbeat, or without simulation time moving, "
                             "before the run fails naming the stuck node")
    parser.add_argument("--external", action="append", default=[], choices=NODE_NAMES, metavar="NODE",
                        help="do not start NODE: the user starts their own, named NODE, with the params file "
                             "the launcher writes to <bag>.d/NODE.yaml (repeatable)")
    parser.add_argument("--external-timeout", type=float, default=EXTERNAL_WAIT, metavar="S",
                        help=f"wall seconds to wait for an external node to join (default {EXTERNAL_WAIT:g})")
    return parser.parse_args(argv)


@dataclass(frozen=True)
class Plan:
    """A run as decided before anything is written or started."""

    scenario: Scenario
    method: str
    params: dict[str, dict]                # node -> its checked ros__parameters, as its params file holds them
    bag: Path
    max_time: float
    external: frozenset[str]               # nodes the user starts (--external)
    expected: dict[str, tuple[int, int]]   # the wired graph: graph.expected_endpoints


def plan_run(args: argparse.Namespace) -> Plan:
    """Every check of the command line, the scenario and the parameters; LaunchError or ScenarioError (one
    line, exit 2) on the first that fails."""
    scenario = load_scenario(args.scenario)
    base = _load_params(args.params)
    vehicle = _load_vehicle(args.vehicle)
    if args.realtime is not None and not (math.isfinite(args.realtime) and args.realtime > 0):
        raise LaunchError(EXIT_USAGE, f"--realtime {args.realtime}: must be a positive rate")
    if args.max_time is not None and not (math.isfinite(args.max_time) and args.max_time > 0):
        raise LaunchError(EXIT_USAGE, f"--max-time {args.max_time}: must be a positive time")
    if not (math.isfinite(args.stall_timeout) and args.stall_timeout > HEARTBEAT_LATE):
        raise LaunchError(EXIT_USAGE, f"--stall-timeout {args.stall_timeout}: must be longer than {HEARTBEAT_LATE:g} s "
                                      f"(a heartbeat comes every {HEARTBEAT_PERIOD:g} s)")
    longest = STARTUP_TIMEOUT_MAX - WIRING_TIMEOUT
    if not (math.isfinite(args.external_timeout) and 0 < args.external_timeout <= longest):
        raise LaunchError(EXIT_USAGE, f"--external-timeout {args.external_timeout}: must be a time in (0, {longest:g}] s")
    external = frozenset(args.external)
    max_time = args.max_time or scenario.max_time
    bag = args.bag or Path("runs") / f"{scenario.name}-{args.method}.mcap"
    overrides = [("simulator", "contact_action", args.on_contact)] + [_parse_override(text) for text in args.set]
    texts = [f"--on-contact {args.on_contact}"] + list(args.set)
    params = node_parameters(scenario, base, vehicle, args.method, bag.resolve(), args.realtime or 0.0, max_time, overrides,
                             external_wait=args.external_timeout if external else 0.0)
    sources = Sources(args.params, args.scenario, base, [(*o, text) for o, text in zip(overrides, texts)],
                      args.max_time is not None, args.method, args.vehicle)
    params = check_node_parameters(params, sources)
    check_graph(params, sources, external)
    expected = graph.expected_endpoints(params, external)
    wire_simulator(params, expected, {name for node, name, _ in overrides if node == "simulator"})
    return Plan(scenario, args.method, params, bag, max_time, external, expected)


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


def node_processes(plan: Plan, work: Path) -> dict[str, NodeProcess]:
    """One params file per node in ``work`` -- an external node's too, to start it with -- and the processes
    of the nodes the launcher starts, in the order of graph.NODES."""
    processes = {}
    for name, package, executable in NODES:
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


def answer_keys(plan: Plan) -> dict[str, str]:
    """node -> where the monitor reads how far it has answered the loop (see Monitor.stalled_node): its
    diagnostics status, or for an external node, which need not publish ours, the topic it answers on."""
    keys = {"guidance": interface.GUIDANCE_STATUS}
    if plan.params["guidance"].get("use_sonar", True):
        keys["sonar"] = interface.SONAR_STATUS
    for node in list(keys):
        if node in plan.external:
            keys[node] = graph.ANSWER_TOPICS[node]
    if plan.external & {"controller", "simulator"}:
        keys["controller"] = graph.ANSWER_TOPICS["controller"]
    return keys


def run(argv: list[str] | None = None) -> int:
    args = _arguments(argv)
    ensure_own_prefix()  # the nodes are found in, and inherit, the ament index of this tool's own prefix
    plan = plan_run(args)  # nothing is written or started before this
    bag, work = plan.bag, plan.bag.with_suffix(".d")
    created = prepare_output(bag)
    try:
        processes = node_processes(plan, work)
    except LaunchError:
        if created:
            shutil.rmtree(work, ignore_errors=True)
        raise
    if bag.exists():
        bag.unlink()
    for name in sorted(plan.external):
        print(f"auv-launch: --external {name}: start your node, named '{name}', with --ros-args --params-file "
              f"{(work / f'{name}.yaml').resolve()} (waiting up to {args.external_timeout:g} s)", flush=True)
    env = dict(os.environ)
    answers = answer_keys(plan)
    tty = sys.stderr.isatty()
    started_wall = time.monotonic()
    monitor = Monitor(answer_topics=[key for key in answers.values() if key.startswith("/")])
    interrupted = False
    outcome = collision = None
    try:
        # all at once; time starts when every endpoint of the loop is discovered (/auv/start), so that no
        # first message is lost to a reader its writer has not matched yet
        for process in processes.values():
            process.start(env)
        _wait_for_nodes(monitor, processes, set(processes), STARTUP_WAIT,
                        f"not discovered within {STARTUP_WAIT:g} s")
        if plan.external:
            _wait_for_nodes(monitor, processes, set(plan.external), args.external_timeout,
                            f"(external) did not join within {args.external_timeout:g} s (--external-timeout); "
                            f"start each as a node of that name with its params file in {work}")
        _wait_for_endpoints(monitor, processes, plan.expected, WIRING_TIMEOUT)
        monitor.spin(0.2)  # discovery seen here is a few packets ahead of matching elsewhere
        monitor.start_time()
        outcome, collision = supervise(plan, monitor, processes, answers, args.stall_timeout, started_wall, tty)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if tty:
            sys.stderr.write("\n")
        _stop_all(processes)
        monitor.close()
    wall = time.monotonic() - started_wall
    if interrupted:
        raise LaunchError(EXIT_INTERRUPTED, f"interrupted at t = {monitor.progress.time_s:.2f} s; bag kept: {bag}")
    p = monitor.progress
    label = f"{plan.scenario.name} {plan.method}" + (f" (external {', '.join(sorted(plan.external))})"
                                                     if plan.external else "")
    if collision is not None:  # a failed mission: one line, the bag kept
        raise LaunchError(EXIT_COLLISION, f"{label}: {collision}; bag kept: {bag}")
    startup = (p.first_odometry_wall or time.monotonic()) - started_wall
    loop_wall = max(1e-9, p.progress_wall - (p.first_odometry_wall or p.progress_wall))
    contacts = (f"; {len(p.contacts)} contact{'s' if len(p.contacts) > 1 else ''}, the first: {p.contacts[0]}"
                if p.contacts else "")
    print(f"auv-launch: {label}: {outcome} at t = {p.time_s:.2f} s{contacts}; {wall:.1f} s wall "
          f"(graph start-up {startup:.1f} s, loop {p.time_s / loop_wall:.1f}× real time); bag {bag}")
    return EXIT_COLLISION if p.contacts else EXIT_OK


def supervise(plan: Plan, monitor: Monitor, processes: dict[str, NodeProcess], answers: dict[str, str],
              stall_timeout: float, started_wall: float, tty: bool) -> tuple[str | None, str | None]:
    """Watch the running graph until the mission completes, max-time is reached or the hull touches an
    obstacle: (outcome, None) or (None, the collision line). LaunchError (exit 1) naming the node that died,
    fell silent or stopped answering.

    Liveness: a node the launcher started is judged by its process and its heartbeat. An external node has
    no process here and need not beat: it is judged by its heartbeat once it has sent one, by its presence
    in the graph, and -- like every node -- by the loop's progress (simulation time moving forward).
    """
    started_time_wall = time.monotonic()
    guidance_period_ns = round(plan.params["guidance"]["period"] * NANOSECONDS)
    scan_period_ns = round(plan.params["sonar"]["scan_period"] * NANOSECONDS)
    simulator = processes.get("simulator")
    last_draw = last_presence = 0.0
    while True:
        monitor.spin(0.05)
        p = monitor.progress
        if p.complete:
            return interface.MISSION_COMPLETE, None
        sim_code = simulator.exit_code() if simulator is not None else None
        if sim_code == 0 or (simulator is None and p.time_s >= plan.max_time):
            return f"max-time {plan.max_time:g} s reached", None
        if sim_code == EXIT_COLLISION:
            line = simulator.last_line()
            return None, (line[line.find("collision with"):] if "collision with" in line else
                          p.contacts[0] if p.contacts else "collision with an obstacle")
        for name, proc in processes.items():
            code = proc.exit_code()
            if code is not None and not (name == "simulator" and code in (0, EXIT_COLLISION)):
                reason = proc.last_line()
                # the simulator gives up (exit 1) when its command does not come: name who is stuck
                gave_up = name == "simulator" and code == 1 and "no actuator command" in reason
                if gave_up:
                    stuck = monitor.stalled_node(guidance_period_ns, scan_period_ns, answers)
                    raise LaunchError(EXIT_FAILURE, f"node '{stuck}' stopped answering at t = {p.time_s:.2f} s "
                                                    f"(the simulator gave up: {reason})")
                raise LaunchError(EXIT_FAILURE, f"node '{name}' died (exit code {code}) at t = {p.time_s:.2f} s"
                                                + (f": {reason}" if reason else ""))
        if plan.external and time.monotonic() - last_presence > PRESENCE_PERIOD:
            last_presence = time.monotonic()
            gone = sorted(plan.external - monitor.nodes_seen())
            if gone:
                raise LaunchError(EXIT_FAILURE, f"external node '{gone[0]}' left the graph at t = {p.time_s:.2f} s")
        watched = list(processes) + [name for name in sorted(plan.external) if name in p.heard]
        silent = monitor.silent_node(watched, started_time_wall, stall_timeout)
        if silent:  # stopped, hung or stuck in a callback: no heartbeat, whether or not the loop goes on
            raise LaunchError(EXIT_FAILURE, f"node '{silent[0]}' stopped answering at t = {p.time_s:.2f} s "
                                            f"(no heartbeat for {silent[1]:.1f} s)")
        if (p.first_odometry_wall is not None or plan.external) and \
                time.monotonic() - max(p.progress_wall, started_time_wall) > stall_timeout:
            # alive but not answering: the oldest heartbeat, if it is late, else the missing answer
            late = monitor.silent_node(watched, started_time_wall, HEARTBEAT_LATE)
            stuck = late[0] if late else monitor.stalled_node(guidance_period_ns, scan_period_ns, answers)
            raise LaunchError(EXIT_FAILURE, f"node '{stuck}' stopped answering at t = {p.time_s:.2f} s "
                                            f"(no progress for {stall_timeout:g} s)")
        if tty and time.monotonic() - last_draw > 0.25:
            last_draw = time.monotonic()
            wall = time.monotonic() - started_wall
            sys.stderr.write(f"\r  t = {p.time_s:7.1f} s   leg {p.leg}/{p.legs}   to go {p.to_go:6.1f} m   "
                             f"wall {wall:6.1f} s ")
            sys.stderr.flush()


def _ended_during_start(processes: dict[str, NodeProcess]) -> bool:
    """LaunchError naming the first node that has exited during the start (exit 2 if it refused its
    parameters); True if the simulator has already ended the run itself -- at max-time or a contact -- which
    it can when it does not wait for /auv/start (simulator.wait_for_start false)."""
    for name, proc in processes.items():
        code = proc.exit_code()
        if code is not None and not (name == "simulator" and code in (EXIT_OK, EXIT_COLLISION)):
            reason = proc.last_line()
            raise LaunchError(EXIT_FAILURE if code != 2 else EXIT_USAGE,
                              f"node '{name}' exited at start-up (exit code {code})" + (f": {reason}" if reason else ""))
    return "simulator" in processes and processes["simulator"].exit_code() is not None


def _wait_for_endpoints(monitor: Monitor, processes: dict, expected: dict[str, tuple[int, int]],
                        timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while True:
        missing = [f"{topic} ({p}/{s_})" for topic, (p, s_) in expected.items()
                   if monitor.node.count_publishers(topic) < p or monitor.node.count_subscribers(topic) < s_]
        if not missing or _ended_during_start(processes):
            return
        if time.monotonic() > deadline:
            raise LaunchError(EXIT_FAILURE, f"the graph is not wired after {timeout:g} s: {', '.join(missing)} "
                                            f"(topic (publishers/subscribers) expected)")
        monitor.spin(0.05)


def _wait_for_nodes(monitor: Monitor, processes: dict, names: set[str], timeout: float, failure: str) -> None:
    """Until every node of ``names`` is in the graph; LaunchError "node(s) … ``failure``" after ``timeout``."""
    deadline = time.monotonic() + timeout
    while True:
        missing = names - monitor.nodes_seen()
        if not missing or _ended_during_start(processes):
            return
        if time.monotonic() > deadline:
            raise LaunchError(EXIT_FAILURE, f"node(s) {', '.join(sorted(missing))} {failure}")
        monitor.spin(0.1)


def _stop_all(processes: dict[str, NodeProcess]) -> None:
    """The loop first (simulator), then the other nodes, the recorder last so that it drains and closes.
    An external node is the user's: it is left running."""
    order = [name for name in ("simulator", "sonar", "guidance", "controller") if name in processes]
    for name in order:
        processes[name].interrupt()
    for name in order:
        processes[name].stop(timeout=5.0)
    if "recorder" in processes:
        time.sleep(0.2)
        processes["recorder"].stop(timeout=10.0)


def main(argv: list[str] | None = None) -> None:
    try:
        code = run(argv)
    except (ScenarioError, LaunchError) as exc:
        print(f"auv-launch: {exc}", file=sys.stderr)
        code = getattr(exc, "code", EXIT_USAGE)
    sys.exit(code)


if __name__ == "__main__":
    main()
