"""auv-launch's configuration: from the params file, the vehicle file, the scenario and the command line to
every node's checked parameters and the wired graph they make (:func:`plan_run`), before anything starts.

Every refusal is one line (LaunchError or ScenarioError, exit 2) naming where the value came from
(:class:`Sources`): the params file, the vehicle file, the scenario or a flag.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import importlib
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from auv_bringup import graph
from auv_bringup.config_files import default_config
from auv_bringup.graph import ALL_NODE_NAMES, ALL_NODES
from auv_bringup.launch_errors import EXIT_NOT_COMPLETED, EXIT_OK, EXIT_USAGE, LaunchError
from auv_bringup.scenario import Scenario, load_scenario, load_yaml
from auv_common import interface
from auv_common.interface import HEARTBEAT_PERIOD
from auv_common.settings import ConfigurationError, flatten_parameters, parameter_values, settings_from_values
from auv_model.world import WorldParameters

METHODS = {"los_pid": ("los", "pid"), "los_smc": ("los", "smc"), "mpc_smc": ("mpc", "smc")}


DEFAULT_PARAMS = default_config("params.yaml")             # --params
DEFAULT_VEHICLE = default_config("vehicle/remus100.yaml")  # --vehicle
VEHICLE_SECTION = "/**"  # the vehicle file's one section: every node that loads the file reads it

# The launcher's own timeouts, not node parameters (the nodes' values are read from their checked parameters)
HEARTBEAT_LATE = 4 * HEARTBEAT_PERIOD  # s (wall): a heartbeat this old names the node when the loop stalls
STARTUP_WAIT = 60.0        # s (wall): for the nodes the launcher starts to be discovered
WIRING_TIMEOUT = 60.0      # s (wall): then for every endpoint of the graph (graph.expected_endpoints)
EXTERNAL_WAIT = 120.0      # s (wall): default --external-timeout, for a node the user starts by hand
STARTUP_TIMEOUT_MAX = 3600.0  # s: the simulator's largest startup_timeout (the maximum it declares)
LOCKSTEP_TIMEOUT = 120.0   # s (wall): the nodes' wall-clock timeouts in lockstep (see node_parameters)
# s (wall): the graph left running after "mission complete" before it is stopped. The simulator is idle then
# (the controller waits for a setpoint that never comes), but a last sample the recorder lost is sent again only
# on its writer's next heartbeat (0.1 s, auv_bringup.dds_profile): stopped at once, the simulator took it with it
# (a CI bag lacked its last /clock). At max-time and on a collision the simulator waits for the acknowledgements.
COMPLETION_GRACE = 0.5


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


def _unflatten(flat: dict[str, Any]) -> dict[str, Any]:
    tree: dict[str, Any] = {}
    for name, value in flat.items():
        _set(tree, name, value)
    return tree


def node_parameters(scenario: Scenario, base: dict, vehicle: dict, method: str, bag: Path, realtime: float,
                    max_time: float, overrides: list[tuple[str, str, Any]]) -> dict[str, dict]:
    """{node: ros__parameters} from the params file, the vehicle file (``vehicle``: its /** parameters, for the
    simulator and the controller), the scenario and the command line; not yet checked (check_node_parameters)."""
    law, controller = METHODS[method]
    params = {}
    for node, _, _ in ALL_NODES:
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
        "current_velocity": _floats(scenario.current.velocity),
        "current_time_constant": float(scenario.current.time_constant),
        "current_sigma": float(scenario.current.sigma), "current_seed": int(scenario.current.seed),
        "realtime_rate": float(realtime), "max_time": float(max_time), "wait_for_start": True,
    })
    # one world, from the scenario, for the sonar's casts and the simulator's contact check (a kind's velocities
    # are listed only when one of it moves, so that a still scenario gives the nodes what it always gave them)
    obstacles = dataclasses.asdict(WorldParameters.from_world(scenario.world()))
    params["sonar"].update(obstacles)
    sim.update(copy.deepcopy(obstacles))
    guidance = params["guidance"]
    guidance.update({"method": law, "surge_speed": scenario.surge_speed,
                     "acceptance_radius": scenario.acceptance_radius,
                     "waypoints": _floats(v for p in scenario.waypoints for v in p)})
    _set(guidance, "avoidance.safe_distance", scenario.safe_distance)
    ctrl = params["controller"]
    ctrl["method"] = controller
    ctrl["reference_lag"] = law == "mpc"  # the MPC's modelled inner-loop lag (docs/design.md §6); off for LOS
    if not realtime:
        # In lockstep a slow step is not a fault: nobody may fall back to a substitute answer (that would
        # break determinism); a dead or stuck node is the launcher's to detect.
        sim["command_timeout"] = LOCKSTEP_TIMEOUT
        ctrl["setpoint_timeout"] = LOCKSTEP_TIMEOUT
        guidance["scan_timeout"] = LOCKSTEP_TIMEOUT
    params["recorder"]["output"] = str(bag)
    for node, name, value in overrides:
        if node not in params:
            raise LaunchError(EXIT_USAGE, f"--set {node}.{name}: no node '{node}' (nodes: {', '.join(ALL_NODE_NAMES)})")
        try:
            _set(params[node], name, value)
        except ValueError as exc:
            raise LaunchError(EXIT_USAGE, f"--set {node}.{name}: {exc}") from None
    return params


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
                return text if text.startswith(("--on-contact", "--view")) else f"--set {text}"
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
_WORLD_KEYS = tuple(f.name for f in dataclasses.fields(WorldParameters))
_SCENARIO_KEYS = {"simulator": ("initial_position", "initial_pitch", "initial_yaw", "uncertainty_start",
                                "uncertainty_end", "uncertainty_scale", "max_time", "current_velocity",
                                "current_time_constant", "current_sigma", "current_seed", *_WORLD_KEYS),
                  "sonar": _WORLD_KEYS,
                  "guidance": ("surge_speed", "acceptance_radius", "waypoints", "avoidance.safe_distance")}


def check_node_parameters(params: dict[str, dict], sources: Sources) -> dict[str, dict]:
    """Every node's parameters checked as the node checks them -- its PARAMETER_GROUPS (types, ranges,
    unknown names, the checks across fields), then its configure() -- before anything starts.

    Returns the parameters as the nodes' params files must hold them (every float a float, lists as
    lists), so that rcl reads what was checked: complete, every declared parameter present, so that the
    launcher reads the nodes' values and repeats none of their defaults. LaunchError (one line: where the
    value came from, the node, the parameter) for the first node that would refuse its parameters; the
    plant is checked first, as the controller's nominal model is a copy of its.
    """
    checked = {}
    for node in ("simulator", "sonar", "guidance", "controller", "recorder", "viewer"):
        module = importlib.import_module(graph.node_module(node))
        values = flatten_parameters(params[node])
        try:
            settings = settings_from_values(node, values, *module.PARAMETER_GROUPS)
            module.configure(*settings)
        except ConfigurationError as exc:
            names = exc.parameters or [name for name in values if not name.startswith(_RCLPY_OWN)]
            found = list(dict.fromkeys(sources.of(node, name, values.get(name)) for name in names))
            raise LaunchError(EXIT_USAGE, f"{' + '.join(found) or sources.params_file.name}: node '{node}': "
                                          f"{exc}") from None
        flat = parameter_values(*zip(settings, (prefix for _, prefix in module.PARAMETER_GROUPS), strict=True))
        flat.update({name: value for name, value in values.items() if name not in flat})  # use_sim_time, qos_*
        checked[node] = _unflatten(flat)
    return checked


def check_graph(params: dict[str, dict], sources: Sources, external: Iterable[str]) -> None:
    """The checks across nodes, which no node can make on its own: one line (LaunchError) on the first."""
    if params["simulator"].get("use_sim_time"):  # rclpy's own parameter: absent, it is rclpy's false
        raise LaunchError(EXIT_USAGE, f"{sources.of('simulator', 'use_sim_time', True)}: simulator.use_sim_time must "
                                      f"be false: the simulator is the source of {interface.CLOCK}")
    if not {"sonar", "simulator"} & set(external):
        _check_one_world(params, sources)
    # values two nodes must agree on: the launcher copies neither, it says which differ
    guidance, controller_params = params["guidance"], params["controller"]
    pairs = [("period", "guidance_period")]
    if guidance["method"] == "mpc" and controller_params["reference_lag"]:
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


def _describe(world) -> str:
    counts = [(len(world.spheres), "sphere"), (len(world.cylinders), "cylinder"), (len(world.boxes), "box")]
    return ", ".join(f"{n} {kind}{'es' if kind == 'box' and n > 1 else 's' if n > 1 else ''}"
                     for n, kind in counts if n) or "no obstacle"


def _check_one_world(params: dict[str, dict], sources: Sources) -> None:
    """The sonar sees and the simulator checks contact against one world: the scenario's. A world given to one
    of them only (a --set, a params file's section) would have the vehicle hit an obstacle it never saw, or
    avoid one it cannot hit, and the tools disagree (auv-launch "mission complete", auv-report COLLISION):
    refused, naming what differs and where it came from. Compared by the worlds' digests, as the vehicle's."""
    worlds = {}
    for node in ("sonar", "simulator"):
        values = {key: params[node].get(key, []) for key in _WORLD_KEYS}
        worlds[node] = WorldParameters(**values).world()
    if worlds["sonar"].digest() == worlds["simulator"].digest():
        return
    differing = [key for key in _WORLD_KEYS if params["sonar"].get(key) != params["simulator"].get(key)]
    found = " + ".join(dict.fromkeys(sources.of(node, key, params[node].get(key))
                                     for key in differing for node in ("sonar", "simulator")))
    sonar, simulator = worlds["sonar"], worlds["simulator"]
    raise LaunchError(EXIT_USAGE, f"{found}: the sonar's obstacles ({_describe(sonar)}, digest {sonar.digest()}) "
                                  f"are not the simulator's ({_describe(simulator)}, digest {simulator.digest()}; "
                                  f"{', '.join(differing)} differ): the vehicle would meet obstacles it cannot see "
                                  f"or avoid ones it cannot hit. Give every obstacle in the scenario (obstacles:), "
                                  f"from which both nodes take it")


def wire_simulator(params: dict[str, dict], expected: dict[str, tuple[int, int]], user_set: Iterable[str],
                   external_wait: float = 0.0) -> None:
    """The simulator takes its first step once /auv/odom and /clock have as many subscribers as the wired
    graph has (``expected``), unless the user set them (``user_set``: the simulator's --set names).

    ``external_wait``: how long the launcher waits for an external node to join (0: none is external); the
    rest of the graph is up long before a node the user starts by hand, so the simulator then waits as long
    for its first step (its checked startup_timeout raised to that, unless the user set it).
    """
    sim = params["simulator"]
    for name, topic in (("min_odometry_subscribers", interface.ODOMETRY), ("min_clock_subscribers", interface.CLOCK)):
        if name not in user_set:
            sim[name] = expected.get(topic, (0, 0))[1]
    if external_wait and "startup_timeout" not in user_set:
        sim["startup_timeout"] = min(STARTUP_TIMEOUT_MAX, max(sim["startup_timeout"], external_wait + WIRING_TIMEOUT))


def parse_override(text: str) -> tuple[str, str, Any]:
    """``--set NODE.PARAMETER=VALUE`` as (node, parameter, the value read as YAML)."""
    key, sep, value = text.partition("=")
    node, dot, name = key.partition(".")
    if not sep or not dot or not name:
        raise LaunchError(EXIT_USAGE, f"--set {text!r}: expected NODE.PARAMETER=VALUE")
    try:
        return node, name, load_yaml(value)
    except yaml.YAMLError:
        raise LaunchError(EXIT_USAGE, f"--set {text!r}: the value is not YAML") from None


def load_parameter_set(path: Path) -> list[tuple[str, str, Any, str]]:
    """``--set-file FILE``: a named parameter set (config/sets/), a mapping of ``NODE.PARAMETER: VALUE``; each entry
    as ``--set NODE.PARAMETER=VALUE`` would give it, with the text that names it in an error."""
    data = _read_yaml(path, f"--set-file {path}")
    if not isinstance(data, dict) or not data:
        raise LaunchError(EXIT_USAGE, f"{path.name}: a parameter set is a mapping of NODE.PARAMETER: VALUE")
    entries = []
    for key, value in data.items():
        node, dot, name = str(key).partition(".")
        if not dot or not name:
            raise LaunchError(EXIT_USAGE, f"{path.name}: {key!r}: expected NODE.PARAMETER")
        entries.append((node, name, value, f"{path.name}: {key}"))
    return entries


def _read_yaml(path: Path, label: str) -> Any:
    """The YAML document in ``path``; LaunchError (exit 2): ``label`` cannot be read, or the line that is not YAML."""
    try:
        return load_yaml(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise LaunchError(EXIT_USAGE, f"{label}: cannot read: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        raise LaunchError(EXIT_USAGE, f"{path.name}{where}: not valid YAML") from None


def load_params(path: Path) -> dict:
    """The params file: one ``NODE: {ros__parameters: {...}}`` section per node of the graph, nothing else."""
    data = _read_yaml(path, str(path))
    if not isinstance(data, dict):
        raise LaunchError(EXIT_USAGE, f"{path.name}: not a ROS 2 params file (a mapping of node sections)")
    unknown = [key for key in data if key not in ALL_NODE_NAMES]
    if unknown:
        raise LaunchError(EXIT_USAGE, f"{path.name}: {unknown[0]}: unknown node section "
                                      f"(nodes: {', '.join(ALL_NODE_NAMES)})")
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


def load_vehicle(path: Path) -> dict:
    """The /** parameters of the vehicle file (a ROS 2 params file with that one section)."""
    data = _read_yaml(path, f"--vehicle {path}")
    section = data.get(VEHICLE_SECTION) if isinstance(data, dict) else None
    if not isinstance(data, dict) or set(data) != {VEHICLE_SECTION} or not isinstance(section, dict) \
            or set(section) != {"ros__parameters"} or not isinstance(section["ros__parameters"], dict):
        raise LaunchError(EXIT_USAGE, f"{path.name}: expected one section '{VEHICLE_SECTION}:' holding "
                                      f"'ros__parameters:' (a mapping of the vehicle's parameters)")
    return section["ros__parameters"]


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
    view: bool = False                     # --view: the viewer node too (docs/design.md §16)
    partial: bool = False                  # --max-time shorter than the scenario's: a partial run asked for

    def max_time_outcome(self) -> tuple[int, str]:
        """The exit code and the words of a run that reached its max-time (launch_errors): a partial run the
        user asked for (0), or a mission not completed in its time (4)."""
        if self.partial:
            return EXIT_OK, (f"max-time {self.max_time:g} s reached (--max-time, shorter than the scenario's "
                             f"{self.scenario.max_time:g} s: a partial run)")
        return EXIT_NOT_COMPLETED, f"max-time {self.max_time:g} s reached before the last waypoint: not completed"


def _check_files_exist(args: argparse.Namespace) -> None:
    """One line for every input file that is not there, before any is read: run from another directory, the
    cwd-relative defaults of --params and --vehicle are both missing, and a user should not learn it one file at
    a time."""
    flags = (("--scenario", args.scenario), ("--params", args.params), ("--vehicle", args.vehicle),
             *(("--set-file", path) for path in args.set_file))
    missing = [f"{flag} {path}" for flag, path in flags if not Path(path).exists()]
    if missing:
        defaults = [flag for flag, path in flags[1:3] if Path(path) == {"--params": DEFAULT_PARAMS,
                                                                      "--vehicle": DEFAULT_VEHICLE}[flag]
                    and not Path(path).exists()]
        hint = (f" (the default{'s' if len(defaults) > 1 else ''} of {' and '.join(defaults)}: neither in the "
                f"working directory {Path.cwd()} nor installed with auv_bringup (make setup installs them): run "
                f"from the repository root or give {' and '.join(defaults)})" if defaults else "")
        raise LaunchError(EXIT_USAGE, f"{', '.join(missing)}: cannot read: no such file{hint}")


def plan_run(args: argparse.Namespace) -> Plan:
    """Every check of the command line, the scenario and the parameters; LaunchError or ScenarioError (one
    line, exit 2) on the first that fails."""
    _check_files_exist(args)
    scenario = load_scenario(args.scenario)
    base = load_params(args.params)
    vehicle = load_vehicle(args.vehicle)
    if args.realtime is not None and not (math.isfinite(args.realtime) and args.realtime > 0):
        raise LaunchError(EXIT_USAGE, f"--realtime {args.realtime}: must be a positive rate")
    if args.max_time is not None and not (math.isfinite(args.max_time) and args.max_time > 0):
        raise LaunchError(EXIT_USAGE, f"--max-time {args.max_time}: must be a positive time")
    if not (math.isfinite(args.stall_timeout) and args.stall_timeout > HEARTBEAT_LATE):
        raise LaunchError(EXIT_USAGE, f"--stall-timeout {args.stall_timeout}: must be longer than "
                                      f"{HEARTBEAT_LATE:g} s (a heartbeat comes every {HEARTBEAT_PERIOD:g} s)")
    longest = STARTUP_TIMEOUT_MAX - WIRING_TIMEOUT
    if not (math.isfinite(args.external_timeout) and 0 < args.external_timeout <= longest):
        raise LaunchError(EXIT_USAGE, f"--external-timeout {args.external_timeout}: must be a time in "
                                      f"(0, {longest:g}] s")
    external = frozenset(args.external)
    max_time = args.max_time or scenario.max_time
    bag = args.bag or Path("runs") / f"{scenario.name}-{args.method}.mcap"
    # a parameter set first, so that a --set beside it wins
    named = [entry for path in args.set_file for entry in load_parameter_set(path)]
    overrides = ([("simulator", "contact_action", args.on_contact)] + [entry[:3] for entry in named]
                 + [parse_override(text) for text in args.set])
    texts = [f"--on-contact {args.on_contact}"] + [entry[3] for entry in named] + list(args.set)
    if args.view:  # --view PORT, after every --set: the port named on the command line is the one served
        overrides.append(("viewer", "port", args.view))
        texts.append(f"--view {args.view}")
    params = node_parameters(scenario, base, vehicle, args.method, bag.resolve(), args.realtime or 0.0, max_time,
                             overrides)
    sources = Sources(args.params, args.scenario, base, [(*o, text) for o, text in zip(overrides, texts, strict=True)],
                      args.max_time is not None, args.method, args.vehicle)
    params = check_node_parameters(params, sources)
    check_graph(params, sources, external)
    view = args.view is not None
    expected = graph.expected_endpoints(params, external, view)
    wire_simulator(params, expected, {name for node, name, _ in overrides if node == "simulator"},
                   external_wait=args.external_timeout if external else 0.0)
    partial = args.max_time is not None and args.max_time < scenario.max_time
    return Plan(scenario, args.method, params, bag, max_time, external, expected, view, partial)
