"""auv-launch's supervision: its own view of the graph (:class:`Monitor`, an rclpy node), the waits for the
graph to come up, and :func:`supervise`, which watches a run until it ends or a node stops answering
(docs/design.md §10, "Supervision").

The monitor reads the nodes' heartbeats (interface.HEARTBEAT), on a topic and a writer of their own, two a
second per node: each says the node is alive and how far it has answered the loop, the simulator's its time and
its contacts, the guidance's whether the mission is complete. So the launcher takes no message per step: it
cannot fall behind the loop however fast the loop runs or however little CPU the launcher gets. (It used to
follow /clock and every /diagnostics status; under load it fell behind, and its executor, handed a new timeout
on every spin, served only the first ready subscription, /clock, so that it heard no heartbeat at all for
15 s and stopped a healthy graph as dead.) A node the user starts (``--external``) need not send our
heartbeats: it is followed on the topic it answers on, and an external guidance's "mission complete" on
/diagnostics.

A node is alive while its heartbeat comes or, in lockstep, while the loop moves past a step it must answer
(a node that answers steps is alive, whatever became of its heartbeats). A node that exits is named at once;
one that is alive by neither sign for ``--stall-timeout`` wall seconds (stopped, hung, stuck in a callback), or
a loop that has made no progress for as long, ends the run with one line naming the node (LaunchError, exit 1).
"""

from __future__ import annotations

import math
import os
import struct
import sys
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

from auv_bringup import graph
from auv_bringup.launch_config import HEARTBEAT_LATE, Plan
from auv_bringup.launch_errors import (
    EXIT_COLLISION,
    EXIT_FAILURE,
    EXIT_INFEASIBLE,
    EXIT_OK,
    EXIT_USAGE,
    LaunchError,
)
from auv_bringup.launch_processes import NodeProcess
from auv_common import interface
from auv_common.interface import NANOSECONDS

MAX_TIME_REACHED = "max-time reached"  # supervise()'s outcome when the simulator ends the run at its max_time
INFEASIBLE = "avoidance infeasible"  # supervise()'s outcome when the guidance ends the run: it cannot avoid
PRESENCE_PERIOD = 0.5  # s (wall): how often the graph is looked at for an external node
# s (wall): how long the launcher looks at its domain before it starts a node -- a heartbeat period, and the
# discovery of a graph already there (on this host: tens of milliseconds)
PRE_START_LOOK = interface.HEARTBEAT_PERIOD + 0.2
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"  # rmw's name of an endpoint whose node is not discovered yet
SPIN_STEP = 0.05  # s (wall): every spin_once waits at most this long, always the same (see Monitor.spin)

# the CDR encapsulation header's representation identifier -> byte order: plain CDR, big or little endian
_CDR_BYTE_ORDER = {b"\x00\x00": ">", b"\x00\x01": "<"}
_ENCAPSULATION = 4  # bytes of the encapsulation header (identifier, options) before the message
_STAMP_BYTES = _ENCAPSULATION + 8  # then the stamp: int32 sec, uint32 nanosec


def cdr_stamp(data: bytes) -> int | None:
    """Header.stamp (or Clock.clock) in ns from a CDR payload: int32 sec, uint32 nanosec after 4 bytes.

    None for a payload that is not a stamped message in plain CDR -- shorter than the stamp, another
    encapsulation, or a nanosec of a second or more -- as a foreign or broken publisher may send.
    """
    order = _CDR_BYTE_ORDER.get(bytes(data[:2]))
    if order is None or len(data) < _STAMP_BYTES:
        return None
    sec, nanosec = struct.unpack_from(f"{order}iI", data, _ENCAPSULATION)
    return sec * NANOSECONDS + nanosec if nanosec < NANOSECONDS else None


@dataclass
class Progress:
    # key -> the last stamp (ns) it has answered: a node's name (from its heartbeat), a loop topic an external node
    # answers on, interface.CLOCK the simulation time
    stamps: dict = field(default_factory=dict)
    progress_wall: float = field(default_factory=time.monotonic)  # wall time simulation time last moved forward
    time_s: float = 0.0
    leg: str = "?"
    legs: str = "?"
    to_go: float = math.nan
    complete: bool = False
    messages: int = 0
    first_step_wall: float | None = None              # wall time of the first step
    heard: dict = field(default_factory=dict)         # node name -> wall time of its last heartbeat
    answering: dict = field(default_factory=dict)     # node name -> wall time the loop last moved past its step
    contacts: list = field(default_factory=list)      # the simulator's contact lines, in order
    malformed: dict = field(default_factory=dict)     # topic -> messages ignored as no stamped CDR (cdr_stamp)


def _number(values: dict, key: str, default: float) -> float:
    try:
        value = float(values.get(key, default))
    except ValueError:
        return default
    return value if math.isfinite(value) else default


def _wall(values: dict, key: str, now: float) -> float:
    """A node's monotonic wall time from its heartbeat, if it is one it can have (not ahead of ``now``, nor an hour
    behind), else ``now``."""
    wall = _number(values, key, math.nan)
    return wall if now - 3600.0 < wall <= now else now


class Monitor:
    """An rclpy node in the launcher: progress, completion and which node stopped answering."""

    def __init__(self, answer_topics: Iterable[str] = (), external: bool = False,
                 answer_periods: dict[str, int] | None = None, launch_id: str | None = None,
                 own_nodes: Iterable[str] = (), own_publishers: Mapping[str, frozenset[str]] | None = None) -> None:
        """``answer_topics``: loop topics to follow the stamps of, for the nodes that send none of our heartbeats
        (external ones: graph.monitor_answer_topics), /clock among them for an external simulator; ``external``:
        also read /diagnostics (an external guidance's "mission complete", an external node's heartbeat);
        ``answer_periods``: in lockstep, node -> the period (ns) of the steps it answers, so that the loop moving
        past such a step counts as the node's answer (None: real time, where the loop does not wait).

        ``launch_id`` (interface.LAUNCH_ID), ``own_nodes`` (the nodes the launcher started) and ``own_publishers``
        (graph.own_publishers): how another graph on the domain is told from this one (:attr:`foreign`) -- a
        heartbeat of one of ``own_nodes``' names that does not carry ``launch_id``, or a publisher on one of the
        graph's topics that is not among its names there, or a second of one name (:meth:`look_for_another_graph`).
        """
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor

        from auv_bringup.message_types import message_class
        from auv_common import qos

        self.interface = interface
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=rclpy.SignalHandlerOptions.NO)
        self.node = rclpy.create_node(graph.MONITOR_NODE, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.progress = Progress()
        self.answer_periods = dict(answer_periods or {})
        self.launch_id = launch_id
        self.own_nodes = frozenset(own_nodes)
        self.own_publishers = dict(own_publishers or {})
        self.foreign: str | None = None  # the first sign of another graph on the domain, in words
        self._start_pub = None
        self.node.create_subscription(DiagnosticArray, interface.HEARTBEAT, self._on_heartbeats, qos.HEARTBEAT)
        if external:
            self.node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS, self._on_diagnostics,
                                          qos.DIAGNOSTICS)
        for topic in answer_topics:
            self.node.create_subscription(message_class(interface.RECORDED_TOPICS[topic]), topic,
                                          self._stamper(topic), qos.TOPIC_QOS[topic], raw=True)

    # -- what the monitor reads -------------------------------------------------------------------------------
    def _advance(self, t_ns: int, wall: float) -> None:
        """Simulation time has reached ``t_ns`` (if that is forward): progress, and every node whose step the loop
        moved past has answered it."""
        p = self.progress
        last = p.stamps.get(interface.CLOCK, -1)
        if t_ns <= last:  # progress is time moving forward: a stamp seen before is not progress
            return
        p.stamps[interface.CLOCK] = t_ns
        p.progress_wall, p.time_s = wall, t_ns / NANOSECONDS
        if p.first_step_wall is None:
            p.first_step_wall = wall
        if last >= 0:
            for node, period in self.answer_periods.items():
                if -(-last // period) * period < t_ns:  # a multiple of its period in [last, t_ns)
                    p.answering[node] = wall

    def _stamper(self, topic: str):
        def on_message(data: bytes) -> None:
            t = cdr_stamp(data)
            p = self.progress
            if t is None:  # counted and ignored: a callback that raised would only print a traceback
                p.malformed[topic] = p.malformed.get(topic, 0) + 1
                return
            if topic == self.interface.CLOCK:  # an external simulator's (ours says its time in its heartbeat)
                self._advance(t, time.monotonic())
            else:
                p.stamps[topic] = max(t, p.stamps.get(topic, -1))
            p.messages += 1
        return on_message

    def _on_heartbeats(self, msg) -> None:
        for status in msg.status:
            if status.name.startswith(self.interface.HEARTBEAT_PREFIX):
                self._on_heartbeat(status.name[len(self.interface.HEARTBEAT_PREFIX):],
                                   {kv.key: kv.value for kv in status.values})

    def _on_heartbeat(self, node: str, values: dict) -> None:
        if node in self.own_nodes and values.get(interface.HEARTBEAT_LAUNCH) != self.launch_id:
            # a node of one of our names that this run did not start: another launcher's, or one run by hand
            if self.foreign is None:
                whose = ("another auv-launch run's" if values.get(interface.HEARTBEAT_LAUNCH) else
                         "started by hand or by another tool")
                self.foreign = f"a node '{node}' that this run did not start is on it ({whose})"
            return
        now = time.monotonic()
        p = self.progress
        p.heard[node] = now
        answered = int(_number(values, interface.HEARTBEAT_ANSWERED, -1))
        p.stamps[node] = max(answered, p.stamps.get(node, -1))
        if node == "simulator":
            if answered >= 0:
                # its own wall times of the steps (time.monotonic is the machine's, the same in every process),
                # which the 0.5 s between heartbeats would blur; a value it cannot be is not taken
                self._advance(answered, _wall(values, "stepped_wall", now))
                if p.first_step_wall is not None:
                    p.first_step_wall = min(p.first_step_wall, _wall(values, "started_wall", now))
            if values.get("contact") and values["contact"] not in p.contacts:
                p.contacts.append(values["contact"])
        elif node == "guidance":
            p.leg, p.legs = values.get("leg", p.leg), values.get("legs", p.legs)
            p.to_go = _number(values, "distance_to_go", p.to_go)
            if values.get("complete") == "True":
                p.complete = True

    def _on_diagnostics(self, msg) -> None:
        """/diagnostics, read only with an external node: an external guidance's "mission complete" and progress,
        an external node's heartbeat status (the contract of the README's --external)."""
        stamp = msg.header.stamp.sec * NANOSECONDS + msg.header.stamp.nanosec
        for status in msg.status:
            if status.name.startswith(self.interface.HEARTBEAT_PREFIX):
                self.progress.heard[status.name[len(self.interface.HEARTBEAT_PREFIX):]] = time.monotonic()
            elif status.name == interface.GUIDANCE_STATUS:
                values = {kv.key: kv.value for kv in status.values}
                self.progress.leg, self.progress.legs = values.get("leg", "?"), values.get("legs", "?")
                self.progress.to_go = _number(values, "distance_to_go", self.progress.to_go)
                self.progress.stamps[interface.GUIDANCE_STATUS] = max(
                    stamp, self.progress.stamps.get(interface.GUIDANCE_STATUS, -1))
                if status.message == interface.MISSION_COMPLETE:
                    self.progress.complete = True

    def start_time(self) -> None:
        """Tell the simulator that the graph is wired (transient local: it gets it whenever it matches)."""
        from std_msgs.msg import Empty

        from auv_common import qos

        if self._start_pub is None:
            self._start_pub = self.node.create_publisher(Empty, self.interface.START, qos.LATCHED)
        self._start_pub.publish(Empty())

    def look_for_another_graph(self, external: Iterable[str] | None = None) -> str | None:
        """:attr:`foreign`, after a look at every publisher on the graph's topics: one whose node is not among the
        graph's names for that topic (another graph's, a bag played into the domain), or the second of one name
        there (another graph's node of one of ours), is named. Every other node may listen: a reader changes
        nothing (``ros2 topic echo``, a Foxglove bridge). Given the ``external`` nodes, the look is the one before
        the launcher has started a node: then every publisher but theirs is another graph's."""
        if self.foreign is None:
            for topic, names in self.own_publishers.items():
                seen: set[str] = set()
                for info in self.node.get_publishers_info_by_topic(topic):
                    name = info.node_name
                    if name == UNKNOWN_NODE:  # its node's name not discovered yet (it may be ours): looked at again
                        continue
                    if external is not None and name not in external:
                        self.foreign = f"a node '{name}' publishes {topic}, before this run has started any"
                        break
                    if name not in names or name in seen:
                        self.foreign = f"{'a second' if name in names else 'a'} node '{name}' publishes {topic}"
                        break
                    seen.add(name)
                if self.foreign is not None:
                    break
        return self.foreign

    def nodes_seen(self) -> set[str]:
        return set(self.node.get_node_names())

    def spin(self, seconds: float) -> None:
        """Serve what comes for ``seconds``. Every spin_once gets the same timeout: rclpy's executor starts a new
        wait, and serves only the first ready entity of it, whenever its arguments change -- handed the time left,
        it never reached the second of two busy subscriptions."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=SPIN_STEP)

    def silent_node(self, names: Iterable[str], since_wall: float, timeout: float) -> tuple[str, float] | None:
        """The node with the oldest sign of life -- its heartbeat, or the loop moving past a step it answers --
        and for how long it has shown none, if longer than ``timeout``. A node not heard at all counts from
        ``since_wall``."""
        now = time.monotonic()
        p = self.progress
        silence = {name: now - max(p.heard.get(name, since_wall), p.answering.get(name, since_wall))
                   for name in names}
        name = max(silence, key=silence.__getitem__)
        return (name, silence[name]) if silence[name] > timeout else None

    def stalled_node(self, guidance_period_ns: int, scan_period_ns: int, answers: dict[str, str]) -> str:
        """The node whose answer for the current step is missing (it is alive by its heartbeat).

        ``answers``: node -> the key of ``progress.stamps`` that says how far it has answered (its name, from its
        heartbeat, or for an external node the topic it answers on); no "sonar" when the guidance does not wait
        for scans.
        """
        s = self.progress.stamps
        t = s.get(self.interface.CLOCK, -1)
        due = t - t % guidance_period_ns  # the latest guidance step
        if "sonar" in answers and due % scan_period_ns == 0 and s.get(answers["sonar"], -1) < due:
            return "sonar"
        if s.get(answers["guidance"], -1) < due:
            return "guidance"
        if s.get(answers["controller"], -1) >= t:
            return "simulator"  # the command for the latest odometry is out: the next odometry is missing
        return "controller"  # the simulator waits for the controller's answer on every step

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def answer_keys(plan: Plan) -> dict[str, str]:
    """node -> where the monitor reads how far it has answered the loop (see Monitor.stalled_node): its name (its
    heartbeat's stamp), or for an external node, which need not send ours, the topic it answers on (for an
    external guidance its setpoints, also its "mission complete" status on /diagnostics)."""
    keys = {"guidance": "guidance", "controller": "controller"}
    if plan.params["guidance"]["use_sonar"]:
        keys["sonar"] = "sonar"
    for node in list(keys):
        if node in plan.external:
            keys[node] = graph.ANSWER_TOPICS[node]
    if "simulator" in plan.external:
        keys["controller"] = graph.ANSWER_TOPICS["controller"]
    return keys


def answer_periods(plan: Plan) -> dict[str, int]:
    """node -> the period (ns) of the lockstep steps it answers, which the loop cannot pass unanswered: every
    step for the simulator and the controller, the guidance's period, the scan period when the guidance waits
    for scans; none in real time (the loop runs on without its answers)."""
    if plan.params["simulator"]["realtime_rate"]:
        return {}
    step = round(plan.params["simulator"]["step_period"] * NANOSECONDS)
    periods = {"simulator": step, "controller": step,
               "guidance": round(plan.params["guidance"]["period"] * NANOSECONDS)}
    if plan.params["guidance"]["use_sonar"]:
        periods["sonar"] = round(plan.params["sonar"]["scan_period"] * NANOSECONDS)
    return periods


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
            return MAX_TIME_REACHED, None
        if sim_code == EXIT_COLLISION:
            line = simulator.last_line()
            return None, (line[line.find("collision with"):] if "collision with" in line else
                          p.contacts[0] if p.contacts else "collision with an obstacle")
        guidance = processes.get("guidance")
        if guidance is not None and guidance.exit_code() == EXIT_INFEASIBLE:  # its avoidance said it cannot
            line = guidance.last_line()
            return INFEASIBLE, (line[line.find("avoidance infeasible"):] if "avoidance infeasible" in line else
                                "avoidance infeasible")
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
        if time.monotonic() - last_presence > PRESENCE_PERIOD:
            last_presence = time.monotonic()
            refuse_another_graph(monitor, p.time_s)
            gone = sorted(plan.external - monitor.nodes_seen()) if plan.external else []
            if gone:
                raise LaunchError(EXIT_FAILURE, f"external node '{gone[0]}' left the graph at t = {p.time_s:.2f} s")
        watched = list(processes) + [name for name in sorted(plan.external) if name in p.heard]
        silent = monitor.silent_node(watched, started_time_wall, stall_timeout)
        if silent:  # stopped, hung or stuck in a callback: no heartbeat, whether or not the loop goes on
            raise LaunchError(EXIT_FAILURE, f"node '{silent[0]}' stopped answering at t = {p.time_s:.2f} s "
                                            f"(no heartbeat for {silent[1]:.1f} s)")
        if (p.first_step_wall is not None or plan.external) and \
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
                              f"node '{name}' exited at start-up (exit code {code})"
                              + (f": {reason}" if reason else ""))
    return "simulator" in processes and processes["simulator"].exit_code() is not None


def refuse_another_graph(monitor: Monitor, t_s: float | None = None) -> None:
    """LaunchError naming another graph on the run's ROS domain, once the monitor has seen one
    (:meth:`Monitor.look_for_another_graph`): two graphs on one domain take each other's messages -- a vehicle
    that flies the other run's path, a simulator that seems to stop answering -- so neither run is to be trusted.
    Before the start (``t_s`` None) exit 2: time has not started; during the run exit 1, at its time."""
    what = monitor.look_for_another_graph()
    if what is None:
        return
    domain = os.environ.get("ROS_DOMAIN_ID", "0")
    advice = "give each run a ROS_DOMAIN_ID of its own (export ROS_DOMAIN_ID=N) or stop the other"
    if t_s is None:
        raise LaunchError(EXIT_USAGE, f"ROS_DOMAIN_ID {domain} is not free: {what}; {advice}")
    raise LaunchError(EXIT_FAILURE, f"ROS_DOMAIN_ID {domain} is no longer this run's alone at t = {t_s:.2f} s: {what}; "
                                    f"the run is stopped, for it may have taken the other's messages; {advice}")


def look_before_start(monitor: Monitor, external: Iterable[str], seconds: float = PRE_START_LOOK) -> None:
    """Refuse (exit 2) a domain that holds a graph already, before a node of this run joins it -- and stops that
    graph's run, which would find a second node of its names: for ``seconds``, a heartbeat of one of the run's
    names (none of its nodes is up yet, so none carries its token) or any publisher on its topics but an
    ``external`` node's. A graph discovered later is refused by the waits and the run's own looks."""
    external = frozenset(external)
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        monitor.spin(SPIN_STEP)
        if monitor.look_for_another_graph(external) is not None:
            refuse_another_graph(monitor)


def wait_for_heartbeats(monitor: Monitor, processes: dict, timeout: float) -> None:
    """Until every node the launcher started has sent a heartbeat of this run (Monitor.own_nodes): a node of the
    same name is not enough, for it may be another run's; LaunchError after ``timeout``."""
    _wait_for_names(monitor, processes, lambda: monitor.own_nodes - set(monitor.progress.heard), timeout,
                    f"sent no heartbeat within {timeout:g} s", 0.05)


def wait_for_endpoints(monitor: Monitor, processes: dict, expected: dict[str, tuple[int, int]],
                       timeout: float) -> None:
    """Until every topic has the publishers and subscribers of ``expected``; LaunchError after ``timeout``."""
    deadline = time.monotonic() + timeout
    while True:
        refuse_another_graph(monitor)
        missing = [f"{topic} ({p}/{s_})" for topic, (p, s_) in expected.items()
                   if monitor.node.count_publishers(topic) < p or monitor.node.count_subscribers(topic) < s_]
        if not missing or _ended_during_start(processes):
            return
        if time.monotonic() > deadline:
            raise LaunchError(EXIT_FAILURE, f"the graph is not wired after {timeout:g} s: {', '.join(missing)} "
                                            f"(topic (publishers/subscribers) expected)")
        monitor.spin(0.05)


def wait_for_nodes(monitor: Monitor, processes: dict, names: set[str], timeout: float, failure: str) -> None:
    """Until every node of ``names`` is in the graph; LaunchError "node(s) … ``failure``" after ``timeout``."""
    _wait_for_names(monitor, processes, lambda: names - monitor.nodes_seen(), timeout, failure, 0.1)


def _wait_for_names(monitor: Monitor, processes: dict, missing: Callable[[], set[str]], timeout: float,
                    failure: str, step: float) -> None:
    """Spin ``step`` at a time until ``missing()`` is empty (or a started node has ended); LaunchError "node(s) …
    ``failure``" after ``timeout``, and another graph on the domain refused at every pass."""
    deadline = time.monotonic() + timeout
    while True:
        refuse_another_graph(monitor)
        left = missing()
        if not left or _ended_during_start(processes):
            return
        if time.monotonic() > deadline:
            raise LaunchError(EXIT_FAILURE, f"node(s) {', '.join(sorted(left))} {failure}")
        monitor.spin(step)
