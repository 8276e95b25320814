"""The transport ceiling of the three runtimes: what the lockstep message loop alone allows, with trivial cores.

The loop is the graph's (docs/design.md §10), per 0.02 s step k: the simulator publishes /clock and /auv/odom
stamped t_k; the controller answers every odometry with /auv/actuators_commanded then /auv/actuators stamped
t_k; on every 5th step the guidance answers the odometry with /auv/setpoint, /auv/path_error and
/auv/avoidance, and the controller waits for that setpoint before it answers the step; on every 25th step
the sonar publishes a 61-beam scan that the guidance waits for before its answer; the simulator steps on the
/auv/actuators of t_k; a recorder subscribes (raw, as auv_bringup.recorder_node) to every topic. The periods
and the beams come from config/params.yaml, the QoS from auv_common.qos, the messages from
auv_common.messages, so the messages are the graph's. The cores only keep the step and build the messages:
no physics, no scan, no law, no bag; what is measured is the transport, in three layouts:

    processes  each of the five roles in its own process (as auv-launch starts them), EventsExecutor;
               and the same with the SingleThreadedExecutor, the figure the EventsExecutor was chosen by
    composed   the five roles as rclpy Nodes in one process on one EventsExecutor, over DDS
    direct     no DDS: each message serialized, deserialized once per subscribed topic, delivered through
               a deque in one loop (as auv_bringup.runtime_direct carries them)

Wall time runs from the first odometry to the later of the simulator's last step and the recorder's last
message. CPU per step counts every process of the layout over the loop only, from just before the first step
to its stop (each role process reports its own getrusage; start-up excluded). The whole run's CPU, start-up and
teardown included, is resource.getrusage(RUSAGE_CHILDREN) over the reaped role processes plus this process's
own. Not carried: the nodes' /diagnostics (the guidance's on each of its steps) and heartbeats, the latched
path and obstacles.

    python bench/bench_transport.py        # BENCH_STEPS (3000 = 60 s simulated), BENCH_DOMAIN (181: 181-183)
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import queue
import resource
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import deque
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import rclpy
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.task import Future

from auv_common import interface as i
from auv_common import qos
from auv_common.messages import (
    avoidance_message,
    clock_message,
    joint_state_message,
    laser_scan_message,
    ns_from_stamp,
    odometry_message,
    path_error_message,
    setpoint_message,
)
from auv_common.node_main import SPIN_TIMEOUT, make_executor
from auv_common.wire import MESSAGE_TYPES

STEPS = int(os.environ.get("BENCH_STEPS", 3000))
DOMAIN = int(os.environ.get("BENCH_DOMAIN", 181))  # and the next two: one domain per DDS run
PARAMS = Path(__file__).resolve().parents[1] / "config" / "params.yaml"
STARTUP_TIMEOUT = 60.0  # s (wall): launch to every endpoint matched (a loaded 2-core machine takes ~10 s)
STALL_TIMEOUT = 10.0    # s (wall): a loop that makes no progress for this long has stalled
STOP_TIMEOUT = 10.0     # s (wall): stop command to process exit

ROLES = ("simulator", "sonar", "guidance", "controller", "recorder")
OUTPUTS = {"simulator": (i.CLOCK, i.ODOMETRY), "sonar": (i.SONAR,),
           "guidance": (i.SETPOINT, i.PATH_ERROR, i.AVOIDANCE), "controller": (i.ACTUATORS_COMMANDED, i.ACTUATORS),
           "recorder": ()}
TOPICS = tuple(topic for role in ROLES for topic in OUTPUTS[role])
INPUTS = {"simulator": (i.ACTUATORS,), "sonar": (i.ODOMETRY,), "guidance": (i.ODOMETRY, i.SONAR),
          "controller": (i.ODOMETRY, i.SETPOINT), "recorder": TOPICS}
SUBSCRIBERS = {topic: tuple(role for role in ROLES if topic in INPUTS[role]) for topic in TOPICS}

# what the trivial cores put in their messages: a REMUS cruising at 1.5 m/s at 28 m, a scan with a few returns
STATE = (50.0, 0.0, 28.0, 0.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0)  # [ξ, η, ζ, θ, ψ, u, v, w, q, r]
PROPELLER_SPEED = 101.6  # rad/s, n_p at 1.5 m/s
EFFORTS = (3.9, 0.0, 0.0)  # N, N·m: thrust and fin moments, filled as the controller fills them
FRAME = "leg_1"


class BenchError(RuntimeError):
    """A run that cannot be measured; its text is the one line printed."""


@dataclass(frozen=True)
class Schedule:
    """The loop's rates and the scan's shape, from the params file the launcher uses."""

    steps: int
    step_ns: int
    guidance_every: int  # steps per guidance step
    scan_every: int      # steps per sonar scan
    beams: int
    beam_spacing: float  # rad
    range_min: float     # m
    range_max: float     # m
    scan_period: float   # s

    @classmethod
    def load(cls, steps: int) -> Schedule:
        with open(PARAMS, encoding="utf-8") as stream:
            params = yaml.safe_load(stream)
        sim, sonar = params["simulator"]["ros__parameters"], params["sonar"]["ros__parameters"]
        step = sim["step_period"]
        guidance_every = round(params["guidance"]["ros__parameters"]["period"] / step)
        scan_every = round(sonar["scan_period"] / step)
        if scan_every % guidance_every:
            raise BenchError(f"scan period {sonar['scan_period']} s is not a multiple of the guidance period")
        return cls(steps, round(step * i.NANOSECONDS), guidance_every, scan_every, sonar["beams"],
                   sonar["field_of_view"] / (sonar["beams"] - 1), sonar["range_min"], sonar["range_max"],
                   sonar["scan_period"])

    def expected(self) -> dict[str, int]:
        """Messages per topic in a run of ``steps`` steps."""
        guided, scanned = len(range(0, self.steps, self.guidance_every)), len(range(0, self.steps, self.scan_every))
        return {i.CLOCK: self.steps, i.ODOMETRY: self.steps, i.SONAR: scanned, i.SETPOINT: guided,
                i.PATH_ERROR: guided, i.AVOIDANCE: guided, i.ACTUATORS_COMMANDED: self.steps, i.ACTUATORS: self.steps}


# ------------------------------------------------------------------------------------------------------------
# the trivial cores: each keeps its lockstep rule and builds its messages, nothing else


class Simulator:
    finishes = True

    def __init__(self, s: Schedule) -> None:
        self.s, self.step = s, 0
        self.started = self.ended = None

    def start(self) -> list:
        self.started = time.monotonic()
        return self.state(0)

    def state(self, k: int) -> list:
        t_ns = k * self.s.step_ns
        return [(i.CLOCK, clock_message(t_ns)), (i.ODOMETRY, odometry_message(STATE, t_ns))]

    def receive(self, topic: str, t_ns: int) -> list:
        if t_ns != self.step * self.s.step_ns:  # not the command of this step
            return []
        self.step += 1
        if self.step == self.s.steps:
            self.ended = time.monotonic()
            return []
        return self.state(self.step)

    def progress(self) -> int:
        return self.step


class Sonar:
    finishes = False

    def __init__(self, s: Schedule) -> None:
        self.s = s
        middle = s.beams // 2
        self.ranges = [40.0 if abs(b - middle) <= 4 else math.inf for b in range(s.beams)]

    def receive(self, topic: str, t_ns: int) -> list:
        if (t_ns // self.s.step_ns) % self.s.scan_every:
            return []
        s = self.s
        return [(i.SONAR, laser_scan_message(self.ranges, t_ns, s.beam_spacing, s.range_min, s.range_max,
                                             s.scan_period))]


class Guidance:
    """Answers each odometry of a guidance step once it has the scan due at that stamp."""

    finishes = False

    def __init__(self, s: Schedule) -> None:
        self.s, self.pending, self.scans = s, deque(), set()

    def receive(self, topic: str, t_ns: int) -> list:
        if topic == i.SONAR:
            self.scans.add(t_ns)
        elif (t_ns // self.s.step_ns) % self.s.guidance_every == 0:
            self.pending.append(t_ns)
        out = []
        while self.pending:
            t = self.pending[0]
            if (t // self.s.step_ns) % self.s.scan_every == 0 and t not in self.scans:
                break
            self.pending.popleft()
            self.scans.discard(t)
            out += [(i.SETPOINT, setpoint_message(1.5, 0.0, 0.0, 0.0, 0.0, t)),
                    (i.PATH_ERROR, path_error_message(40.0, 0.0, 0.0, 0.0, 0.0, t, FRAME)),
                    (i.AVOIDANCE, avoidance_message(0.0, 0.0, t, FRAME))]
        return out


class Controller:
    """Answers each odometry in stamp order, that of a guidance step once it has the setpoint of that stamp."""

    finishes = False

    def __init__(self, s: Schedule) -> None:
        self.s, self.pending, self.setpoints = s, deque(), set()

    def receive(self, topic: str, t_ns: int) -> list:
        if topic == i.SETPOINT:
            self.setpoints.add(t_ns)
        else:
            self.pending.append(t_ns)
        out = []
        while self.pending:
            t = self.pending[0]
            if (t // self.s.step_ns) % self.s.guidance_every == 0 and t not in self.setpoints:
                break
            self.pending.popleft()
            self.setpoints.discard(t)
            out += [(name, joint_state_message(PROPELLER_SPEED, 0.0, 0.01, t, EFFORTS))
                    for name in (i.ACTUATORS_COMMANDED, i.ACTUATORS)]
        return out


class Recorder:
    finishes = True

    def __init__(self, s: Schedule) -> None:
        self.remaining = sum(s.expected().values())
        self.received = self.cdr_bytes = 0
        self.ended = None

    def record(self, topic: str, size: int) -> None:
        self.received += 1
        self.cdr_bytes += size
        self.remaining -= 1
        if self.remaining == 0:
            self.ended = time.monotonic()

    def progress(self) -> int:
        return self.received


CORES = {"simulator": Simulator, "sonar": Sonar, "guidance": Guidance, "controller": Controller,
         "recorder": Recorder}


def finished(core) -> bool:
    return getattr(core, "ended", None) is not None


def cpu_seconds(who: int = resource.RUSAGE_SELF) -> float:
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime


# ------------------------------------------------------------------------------------------------------------
# over DDS


class RoleNode(Node):
    """One role as an rclpy node: the graph's topics and QoS; ``finished`` completes when its core has."""

    def __init__(self, role: str, core, context: rclpy.Context) -> None:
        super().__init__(f"bench_{role}", context=context)
        self.role, self.core, self.finished = role, core, Future()
        self.out = {topic: self.create_publisher(MESSAGE_TYPES[topic], topic, qos.TOPIC_QOS[topic])
                    for topic in OUTPUTS[role]}
        if role == "recorder":
            from auv_bringup.recorder_node import subscription_qos  # the recorder's queue; a heavy import

            self.ins = [self.create_subscription(MESSAGE_TYPES[topic], topic, partial(self.on_raw, topic),
                                                 subscription_qos(qos.TOPIC_QOS[topic]), raw=True)
                        for topic in INPUTS[role]]
        else:
            self.ins = [self.create_subscription(MESSAGE_TYPES[topic], topic, partial(self.on_message, topic),
                                                 qos.TOPIC_QOS[topic]) for topic in INPUTS[role]]

    def on_message(self, topic: str, msg) -> None:
        self.publish(self.core.receive(topic, ns_from_stamp(msg.header.stamp)))

    def on_raw(self, topic: str, cdr: bytes) -> None:
        self.core.record(topic, len(cdr))
        self._check()

    def publish(self, outputs: list) -> None:
        for topic, msg in outputs:
            self.out[topic].publish(msg)
        self._check()

    def _check(self) -> None:
        if finished(self.core) and not self.finished.done():
            self.finished.set_result(True)

    def unmatched(self) -> list[str]:
        """The endpoints that have not yet matched all their peers of the graph."""
        late = [f"{p.topic_name} ({p.get_subscription_count()}/{len(SUBSCRIBERS[p.topic_name])} readers)"
                for p in self.out.values() if p.get_subscription_count() < len(SUBSCRIBERS[p.topic_name])]
        return late + [f"{s.topic_name} (no writer)" for s in self.ins if s.get_publisher_count() < 1]


def new_executor(kind: str, context: rclpy.Context):
    return make_executor(context) if kind == "events" else SingleThreadedExecutor(context=context)


def spin_until(executor, future: Future, condition, timeout: float) -> bool:
    """Spin (finitely: the EventsExecutor's rule) until ``condition()``; False after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        executor.spin_until_future_complete(future, timeout_sec=SPIN_TIMEOUT)
    return True


def say(*fields) -> None:
    print(*fields, flush=True)


def serve_role(role: str, kind: str, steps: int) -> int:
    """A role process: report ``matched``, its CPU on ``mark``, step on ``go``, report ``finished …``, report its
    CPU and end on ``stop``."""
    s = Schedule.load(steps)
    commands: queue.Queue[str] = queue.Queue()

    def read_commands() -> None:
        for line in sys.stdin:
            commands.put(line.strip())
        commands.put("stop")  # the parent is gone

    threading.Thread(target=read_commands, daemon=True).start()
    context = rclpy.Context()
    rclpy.init(context=context)
    node = executor = None
    try:
        node = RoleNode(role, CORES[role](s), context)
        executor = new_executor(kind, context)
        executor.add_node(node)  # after every entity exists: the EventsExecutor serves none created later
        idle = Future()
        if not spin_until(executor, idle, lambda: not node.unmatched(), STARTUP_TIMEOUT):
            say("unmatched", "; ".join(node.unmatched()))
        else:
            say("matched")
        core, reported, stalled, active = node.core, False, False, False
        last = (-1, time.monotonic())
        while True:
            try:
                command = commands.get_nowait()
            except queue.Empty:
                command = None
            if command == "stop":
                break
            if command == "mark":  # every role at once, just before the first step
                say("marked", cpu_seconds())
            if command == "go":
                active = True
                node.publish(core.start())
            executor.spin_until_future_complete(idle if reported else node.finished, timeout_sec=SPIN_TIMEOUT)
            if node.finished.done() and not reported:
                reported = True
                say("finished", *((core.started, core.ended) if role == "simulator" else
                                  (core.ended, core.received, core.cdr_bytes)))
            elif core.finishes and not reported and not stalled and (active or core.progress() > 0):
                now = time.monotonic()
                if core.progress() != last[0]:
                    last = (core.progress(), now)
                elif now - last[1] > STALL_TIMEOUT:
                    stalled = True
                    say("stalled", core.progress())
        say("cpu", cpu_seconds())
        return 0
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


@dataclass
class Result:
    layout: str
    wall: float        # s, the loop
    loop_cpu: float    # s, every process, the loop only
    total_cpu: float   # s, every process, the whole run with start-up and teardown
    startup: float     # s (wall), launch to every endpoint matched
    messages: int
    cdr_bytes: int


class Children:
    """The five role processes of one run, each in its own session, read line by line."""

    def __init__(self, kind: str, steps: int, domain: int, layout: str) -> None:
        self.layout = layout
        self.lines: queue.Queue[tuple[str, list[str]]] = queue.Queue()
        self.procs: dict[str, subprocess.Popen] = {}
        self.stderr = {}
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        for role in ROLES:
            self.stderr[role] = tempfile.TemporaryFile()
            proc = subprocess.Popen([sys.executable, __file__, "--role", role, "--executor", kind, "--steps",
                                     str(steps)], env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                    stderr=self.stderr[role], text=True, start_new_session=True)
            self.procs[role] = proc
            threading.Thread(target=self._read, args=(role, proc.stdout), daemon=True).start()

    def _read(self, role: str, stream) -> None:
        for line in stream:
            self.lines.put((role, line.split()))
        self.lines.put((role, ["exited"]))

    def send(self, role: str, command: str) -> None:
        try:
            self.procs[role].stdin.write(command + "\n")
            self.procs[role].stdin.flush()
        except (BrokenPipeError, OSError):
            pass  # it has exited; expect() says so

    def expect(self, word: str, roles: tuple[str, ...], timeout: float) -> dict[str, list[float]]:
        """{role: the numbers of its ``word`` line}, from each of ``roles``; BenchError on anything else."""
        deadline, got = time.monotonic() + timeout, {}
        while len(got) < len(roles):
            try:
                role, fields = self.lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                missing = ", ".join(r for r in roles if r not in got)
                raise BenchError(f"{self.layout}: no '{word}' from {missing} within {timeout:g} s") from None
            if fields[0] == word and role in roles:
                got[role] = [float(f) for f in fields[1:]]
            elif fields[0] == "stalled":
                raise BenchError(f"{self.layout}: stalled: the {role} at {fields[1]} "
                                 f"{'steps' if role == 'simulator' else 'messages'}, nothing new for "
                                 f"{STALL_TIMEOUT:g} s")
            elif fields[0] == "unmatched":
                raise BenchError(f"{self.layout}: the {role}'s endpoints did not match within "
                                 f"{STARTUP_TIMEOUT:g} s: {' '.join(fields[1:])}")
            elif fields[0] == "exited" and role not in got:
                code = self.procs[role].wait()
                raise BenchError(f"{self.layout}: the {role} exited ({code}) {self.last_error(role)}".rstrip())
        return got

    def last_error(self, role: str) -> str:
        stream = self.stderr[role]
        stream.seek(0)
        lines = stream.read().decode(errors="replace").strip().splitlines()
        return f": {lines[-1]}" if lines else ""

    def close(self) -> None:
        """Wait a moment for each process to end, then kill its whole session; reap them all."""
        deadline = time.monotonic() + STOP_TIMEOUT
        for proc in self.procs.values():
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        for proc in self.procs.values():
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait()
            for stream in (proc.stdin, proc.stdout):
                try:
                    stream.close()
                except OSError:
                    pass
        for stream in self.stderr.values():
            stream.close()


def run_processes(kind: str, s: Schedule, domain: int, layout: str) -> Result:
    own, children_before, launched = cpu_seconds(), cpu_seconds(resource.RUSAGE_CHILDREN), time.monotonic()
    children = Children(kind, s.steps, domain, layout)
    try:
        children.expect("matched", ROLES, STARTUP_TIMEOUT)
        startup = time.monotonic() - launched
        for role in ROLES:
            children.send(role, "mark")
        marked = children.expect("marked", ROLES, STOP_TIMEOUT)
        own_mark = cpu_seconds()
        children.send("simulator", "go")
        done = children.expect("finished", ("simulator", "recorder"), STALL_TIMEOUT + s.steps * 0.05)
        own_loop = cpu_seconds() - own_mark
        for role in ROLES:
            children.send(role, "stop")
        stopped = children.expect("cpu", ROLES, STOP_TIMEOUT)
    finally:
        for role in ROLES:
            children.send(role, "stop")
        children.close()
    (started, sim_ended), (rec_ended, messages, cdr_bytes) = done["simulator"], done["recorder"]
    loop_cpu = sum(stopped[role][0] - marked[role][0] for role in ROLES) + own_loop
    total_cpu = cpu_seconds(resource.RUSAGE_CHILDREN) - children_before + cpu_seconds() - own
    return Result(layout, max(sim_ended, rec_ended) - started, loop_cpu, total_cpu, startup, int(messages),
                  int(cdr_bytes))


def run_composed(s: Schedule, domain: int) -> Result:
    layout = "composed (EventsExecutor)"
    own, launched = cpu_seconds(), time.monotonic()
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    nodes, executor = {}, None
    try:
        nodes = {role: RoleNode(role, CORES[role](s), context) for role in ROLES}
        executor = make_executor(context)
        for node in nodes.values():
            executor.add_node(node)
        idle = Future()
        if not spin_until(executor, idle, lambda: not any(n.unmatched() for n in nodes.values()), STARTUP_TIMEOUT):
            late = "; ".join(f"{n.role}: {', '.join(n.unmatched())}" for n in nodes.values() if n.unmatched())
            raise BenchError(f"{layout}: endpoints did not match within {STARTUP_TIMEOUT:g} s: {late}")
        startup = time.monotonic() - launched
        mark = cpu_seconds()
        sim, rec = nodes["simulator"], nodes["recorder"]
        sim.publish(sim.core.start())
        last = (-1, time.monotonic())
        while not (sim.finished.done() and rec.finished.done()):
            waiting = sim if not sim.finished.done() else rec
            executor.spin_until_future_complete(waiting.finished, timeout_sec=SPIN_TIMEOUT)
            progress, now = (sim.core.progress(), rec.core.progress()), time.monotonic()
            if progress != last[0]:
                last = (progress, now)
            elif now - last[1] > STALL_TIMEOUT:
                raise BenchError(f"{layout}: stalled at step {progress[0]} of {s.steps}, the recorder at "
                                 f"{progress[1]} messages, nothing new for {STALL_TIMEOUT:g} s")
        loop_cpu = cpu_seconds() - mark
    finally:
        if executor is not None:
            executor.shutdown()
        for node in nodes.values():
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    wall = max(sim.core.ended, rec.core.ended) - sim.core.started
    return Result(layout, wall, loop_cpu, cpu_seconds() - own, startup, rec.core.received, rec.core.cdr_bytes)


def run_direct(s: Schedule) -> Result:
    layout = "direct (no DDS)"
    own = cpu_seconds()
    cores = {role: CORES[role](s) for role in ROLES}
    sim, rec = cores["simulator"], cores["recorder"]
    handlers = {topic: [cores[role] for role in SUBSCRIBERS[topic] if role != "recorder"] for topic in TOPICS}
    mark = cpu_seconds()
    pending = deque(sim.start())
    while pending:
        topic, msg = pending.popleft()
        cdr = serialize_message(msg)
        rec.record(topic, len(cdr))  # the recorder takes the CDR as it is
        if handlers[topic]:
            t_ns = ns_from_stamp(deserialize_message(cdr, MESSAGE_TYPES[topic]).header.stamp)
            for core in handlers[topic]:
                pending.extend(core.receive(topic, t_ns))
    loop_cpu = cpu_seconds() - mark
    if not (finished(sim) and finished(rec)):
        raise BenchError(f"{layout}: the loop stalled at step {sim.step} of {s.steps}: no role answered")
    return Result(layout, max(sim.ended, rec.ended) - sim.started, loop_cpu, cpu_seconds() - own, 0.0,
                  rec.received, rec.cdr_bytes)


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as stream:
            return next(line.split(":", 1)[1].strip() for line in stream if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or platform.machine()


def report(s: Schedule, results: list[Result]) -> None:
    simulated = s.steps * s.step_ns / i.NANOSECONDS
    print(f"transport ceiling, trivial cores: {s.steps} steps of {s.step_ns / 1e6:g} ms ({simulated:g} s simulated) "
          f"per run")
    nproc = len(os.sched_getaffinity(0))
    print(f"{time.strftime('%Y-%m-%d %H:%M %Z')}, {platform.node()}, {cpu_model()}, nproc {nproc}, "
          f"load average {' / '.join(f'{x:.1f}' for x in os.getloadavg())} (1/5/15 min)")
    print(f"{'layout':<38}{'steps/s':>9}{'× real time':>13}{'CPU ms/step':>13}{'start-up s':>12}"
          f"{'whole-run CPU s':>17}")
    for r in results:
        print(f"{r.layout:<38}{s.steps / r.wall:>9,.0f}{simulated / r.wall:>13,.1f}{r.loop_cpu / s.steps * 1e3:>13.3f}"
              f"{r.startup:>12.1f}{r.total_cpu:>17.1f}")
    last = results[-1]
    print(f"per step: {last.messages / s.steps:.2f} messages, {last.cdr_bytes / s.steps:,.0f} bytes of CDR "
          f"(every message reaches the recorder; the loop's readers get odometry ×3, the rest ×1)")
    print("CPU ms/step: every process of the layout from just before the first step to its stop (start-up excluded); "
          "whole-run CPU: getrusage, children and this process, start-up and teardown included")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=STEPS)
    parser.add_argument("--role", choices=ROLES, help=argparse.SUPPRESS)  # a role process of a run
    parser.add_argument("--executor", choices=("events", "single"), default="events", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.role:
        return serve_role(args.role, args.executor, args.steps)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    try:
        s = Schedule.load(args.steps)
        results = [run_processes("events", s, DOMAIN, "processes (EventsExecutor)"),
                   run_processes("single", s, DOMAIN + 1, "processes (SingleThreadedExecutor)"),
                   run_composed(s, DOMAIN + 2),
                   run_direct(s)]
    except BenchError as exc:
        print(f"bench_transport: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # the role processes are gone already (each run's finally)
        print("bench_transport: interrupted", file=sys.stderr)
        return 130
    report(s, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
