"""The graph auv-launch wires: which node publishes and subscribes which topic, given its parameters.

ROS-free. The launcher lets time start (/auv/start) only once every endpoint counted here is discovered,
so the count must follow the parameters: a guidance with ``use_sonar: false`` has no /auv/sonar
subscription, a recorder records only its ``topics``, only the PID subscribes /auv/attitude_reference.
Each entry mirrors what the node's ``__init__`` creates.

An *external* node (``auv-launch --external NODE``: the user's own, started by hand) is held to less: only
the endpoints the rest of the loop waits for (:func:`loop_endpoints`), since a foreign node need not
publish our diagnostics, path errors or avoidance.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from auv_common import interface as i

# (node name, package, executable) in the order the launcher starts them; the simulator owns time
NODES = (("recorder", "auv_bringup", "recorder"), ("sonar", "auv_sonar", "sonar"),
         ("guidance", "auv_guidance", "guidance"), ("controller", "auv_control", "controller"),
         ("simulator", "auv_sim", "simulator"))
NODE_NAMES = tuple(name for name, _, _ in NODES)
# started only on request (auv-launch --view): no part of the loop, which neither waits for it nor counts it
# among the nodes it needs; its params file section is checked like the others'
VIEWER = ("viewer", "auv_bringup", "viewer")
OPTIONAL_NODES = (VIEWER,)
ALL_NODES = NODES + OPTIONAL_NODES
ALL_NODE_NAMES = tuple(name for name, _, _ in ALL_NODES)


def package_executable(node: str) -> tuple[str, str]:
    """(package, executable) of ``node``, as ``ros2 run`` and auv_common.ament.executable_path name it."""
    for name, package, executable in ALL_NODES:
        if name == node:
            return package, executable
    raise KeyError(node)


def node_module(node: str) -> str:
    """The module of a node (PARAMETER_GROUPS, configure()): <package>.<executable>_node."""
    package, executable = package_executable(node)
    return f"{package}.{executable}_node"


@dataclass(frozen=True)
class Endpoints:
    publishes: frozenset[str] = frozenset()
    subscribes: frozenset[str] = frozenset()


# the viewer (auv_bringup.viewer_node): every recorded topic but /clock and the heartbeats, and its heartbeat
VIEWER_ENDPOINTS = Endpoints(frozenset({i.HEARTBEAT}), frozenset(i.RECORDED_TOPICS) - {i.CLOCK, i.HEARTBEAT})
# the topic on which each node in the loop answers a step: how the launcher follows a node that sends none of
# our heartbeats (an external one)
ANSWER_TOPICS = {"sonar": i.SONAR, "guidance": i.SETPOINT, "controller": i.ACTUATORS}


def monitor_endpoints(params: Mapping[str, Mapping], external: Iterable[str] = ()) -> Endpoints:
    """What the launcher's own monitor (auv_bringup.launch_monitor.Monitor) subscribes to: the heartbeats, which
    tell it everything of the nodes it started (docs/design.md §10, "Supervision"); for a node of the user's,
    which need not send them, what it answers on (:func:`monitor_answer_topics`), and /diagnostics for an
    external guidance's "mission complete" and an external node's heartbeat by the old contract."""
    external = set(external)
    if not external:
        return Endpoints(subscribes=frozenset({i.HEARTBEAT}))
    return Endpoints(subscribes=frozenset({i.HEARTBEAT, i.DIAGNOSTICS, *monitor_answer_topics(params, external)}))


def monitor_answer_topics(params: Mapping[str, Mapping], external: Iterable[str]) -> list[str]:
    """The loop topics the monitor follows the stamps of, for the external nodes: each one's answer (a guidance
    step's setpoint, a scan the guidance waits for, a command), and /clock for an external simulator; the
    controller's commands also when the simulator is external (how far the loop got)."""
    external = set(external)
    topics = [ANSWER_TOPICS[node] for node in ("sonar", "guidance") if node in external
              and (node != "sonar" or _use_sonar(params))]
    if external & {"controller", "simulator"}:
        topics.append(ANSWER_TOPICS["controller"])
    if "simulator" in external:
        topics.append(i.CLOCK)
    return topics


def _pid(params: Mapping[str, Mapping]) -> bool:
    return params["controller"]["method"] == "pid"


def _use_sonar(params: Mapping[str, Mapping]) -> bool:
    return bool(params["guidance"]["use_sonar"])


def node_endpoints(node: str, params: Mapping[str, Mapping]) -> Endpoints:
    """What ``node`` creates with ``params`` ({node: its checked ros__parameters, nested as in a params file:
    every declared parameter present}), with rclpy's /clock subscription when the node is on ``use_sim_time``
    (rclpy's own parameter, which no node declares: absent, it is rclpy's false)."""
    own = _own_endpoints(node, params)
    if node != "recorder" and params[node].get("use_sim_time"):
        return Endpoints(own.publishes, own.subscribes | {i.CLOCK})
    return own


def _own_endpoints(node: str, params: Mapping[str, Mapping]) -> Endpoints:
    if node == "recorder":  # /clock is its time base, subscribed whether or not it is recorded
        return Endpoints(frozenset({i.DIAGNOSTICS, i.HEARTBEAT}),
                         frozenset({i.CLOCK, *params["recorder"]["topics"]}))
    if node == "sonar":
        return Endpoints(frozenset({i.SONAR, i.OBSTACLES, i.DIAGNOSTICS, i.HEARTBEAT}), frozenset({i.ODOMETRY}))
    if node == "guidance":
        return Endpoints(frozenset({i.SETPOINT, i.PATH_ERROR, i.AVOIDANCE, i.ATTITUDE_REFERENCE, i.DIAGNOSTICS,
                                    i.PATH, i.HEARTBEAT}),
                         frozenset({i.ODOMETRY} | ({i.SONAR} if _use_sonar(params) else set())))
    if node == "controller":
        return Endpoints(frozenset({i.ACTUATORS, i.ACTUATORS_COMMANDED, i.DIAGNOSTICS, i.HEARTBEAT}),
                         frozenset({i.ODOMETRY, i.SETPOINT} | ({i.ATTITUDE_REFERENCE} if _pid(params) else set())))
    if node == "simulator":
        return Endpoints(frozenset({i.CLOCK, i.ODOMETRY, i.DIAGNOSTICS, i.CONTACT, i.CURRENT, i.HEARTBEAT}),
                         frozenset({i.ACTUATORS}))
    raise KeyError(node)


def loop_endpoints(node: str, params: Mapping[str, Mapping]) -> Endpoints:
    """What the rest of the lockstep loop waits for from ``node``: all that an external node must offer.

    Its inputs from the loop, and the outputs another node waits for at every step: the sonar's scan (when
    the guidance uses it), the guidance's setpoint (and for the PID the attitude reference), the
    controller's command, the simulator's clock and odometry. A recorder is waited for by nobody.
    """
    if node == "recorder":
        return Endpoints()
    if node == "sonar":
        return Endpoints(frozenset({i.SONAR} if _use_sonar(params) else set()), frozenset({i.ODOMETRY}))
    if node == "guidance":
        return Endpoints(frozenset({i.SETPOINT} | ({i.ATTITUDE_REFERENCE} if _pid(params) else set())),
                         frozenset({i.ODOMETRY}))
    if node == "controller":
        return Endpoints(frozenset({i.ACTUATORS}), frozenset({i.ODOMETRY, i.SETPOINT}))
    if node == "simulator":
        return Endpoints(frozenset({i.CLOCK, i.ODOMETRY}), frozenset({i.ACTUATORS}))
    raise KeyError(node)


MONITOR_NODE = "auv_launch_monitor"  # the launcher's own node (auv_bringup.launch_monitor.Monitor)


def own_publishers(params: Mapping[str, Mapping], external: Iterable[str] = (),
                   view: bool = False) -> dict[str, frozenset[str]]:
    """topic -> the names of this graph's nodes that publish on it, for every topic of the graph: the launcher's
    monitor (/auv/start) and, with ``view``, the viewer among them. An external node is the user's and may
    publish anything of its own: it is among the names of every topic. Any other publisher on one of these
    topics -- another graph's, a bag played into the domain -- or a second one of an own node's name is not this
    graph's (docs/design.md §10, "One graph to a domain")."""
    external = set(external)
    names: dict[str, set[str]] = {i.START: {MONITOR_NODE}}
    for node in NODE_NAMES:
        endpoints = loop_endpoints(node, params) if node in external else node_endpoints(node, params)
        for topic in endpoints.publishes | endpoints.subscribes:
            names.setdefault(topic, set())
        for topic in endpoints.publishes:
            names[topic].add(node)
    if view:
        for topic in VIEWER_ENDPOINTS.publishes:
            names.setdefault(topic, set()).add(VIEWER[0])
    return {topic: frozenset(own | external) for topic, own in sorted(names.items())}


def expected_endpoints(params: Mapping[str, Mapping], external: Iterable[str] = (),
                       view: bool = False) -> dict[str, tuple[int, int]]:
    """topic -> (publishers, subscribers) of the wired graph, the launcher's monitor included, and the viewer
    with ``view``: time starts once it is wired too, so that it shows the mission from its first step."""
    external = set(external)
    counts: dict[str, list[int]] = {}
    every = [node_endpoints(n, params) if n not in external else loop_endpoints(n, params) for n in NODE_NAMES]
    for endpoints in every + [monitor_endpoints(params, external)] + ([VIEWER_ENDPOINTS] if view else []):
        for topic in endpoints.publishes:
            counts.setdefault(topic, [0, 0])[0] += 1
        for topic in endpoints.subscribes:
            counts.setdefault(topic, [0, 0])[1] += 1
    return {topic: (p, s) for topic, (p, s) in sorted(counts.items())}

