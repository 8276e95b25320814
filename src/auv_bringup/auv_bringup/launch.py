"""``auv-launch``: the whole graph as separate processes, in lockstep, recorded to MCAP (docs/design.md §10, §12).

    auv-launch --scenario FILE [--params FILE] [--vehicle FILE] [--method los_pid|los_smc|mpc_smc] [--bag OUT.mcap]
               [--realtime RATE] [--max-time S] [--on-contact stop|continue] [--set NODE.PARAMETER=VALUE ...]
               [--external NODE ... [--external-timeout S]] [--stall-timeout S]
               [--runtime processes|composed|direct]

It validates the scenario and the params file first (one line naming the key, exit 2), writes one
params file per node (config/params.yaml plus the scenario), starts the five nodes through their installed
executables on the current ROS_DOMAIN_ID, waits until every endpoint of the graph is discovered (which
endpoints follows the parameters: auv_bringup.graph), then lets the simulator, which owns time, start
(/auv/start). It shows progress on a terminal, stops every process when the mission completes or max-time
is reached and prints a one-line summary (exit 0). It then checks the bag: finished, with one /clock and one
odometry per step from 0 to the run's end; a bag that lacks part of the run is one line and exit 1.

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

``--runtime`` (docs/design.md §10): ``processes`` (the default) as above; ``composed`` starts one
``composed`` process holding every node, supervised as the five; ``direct`` runs the nodes' ports in this
process without DDS (auv_bringup.runtime_direct) and writes the same bag.

This module is the command line only: the parameters and their checks are auv_bringup.launch_config, the
node processes auv_bringup.launch_processes, the supervision auv_bringup.launch_monitor.
"""

from __future__ import annotations

import argparse
import shutil
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from auv_bringup import graph
from auv_bringup.bag_errors import BagError
from auv_bringup.bag_reader import BagReader
from auv_bringup.bag_steps import RECORDING_METADATA, describe, recording_summary
from auv_bringup.graph import NODE_NAMES
from auv_bringup.launch_config import (
    COMPLETION_GRACE,
    DEFAULT_PARAMS,
    DEFAULT_VEHICLE,
    EXTERNAL_WAIT,
    METHODS,
    STARTUP_WAIT,
    WIRING_TIMEOUT,
    plan_run,
)
from auv_bringup.launch_errors import (
    EXIT_COLLISION,
    EXIT_FAILURE,
    EXIT_INFEASIBLE,
    EXIT_OK,
    EXIT_USAGE,
    LaunchError,
)
from auv_bringup.launch_monitor import (
    INFEASIBLE,
    Monitor,
    answer_keys,
    answer_periods,
    look_before_start,
    refuse_another_graph,
    supervise,
    wait_for_endpoints,
    wait_for_heartbeats,
    wait_for_nodes,
)
from auv_bringup.launch_processes import (
    check_view_port,
    composed_processes,
    node_environment,
    node_processes,
    prepare_output,
    stop_all,
)
from auv_bringup.launch_signals import Interrupted, Interrupts, exit_code
from auv_bringup.scenario import ScenarioError
from auv_bringup.viewer_settings import port_argument, view_url
from auv_common import interface
from auv_common.ament import ensure_own_prefix
from auv_common.interface import NANOSECONDS

RUNTIMES = ("processes", "composed", "direct")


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
    parser.add_argument("--set-file", action="append", default=[], type=Path, metavar="FILE",
                        help="a named parameter set, a YAML mapping of NODE.PARAMETER: VALUE (config/sets/); "
                             "applied before --set (repeatable)")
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
    parser.add_argument("--view", type=port_argument, nargs="?", const=0, metavar="PORT",
                        help="serve the running graph to Foxglove on PORT (default: the viewer's port in the params "
                             "file, 8765): the viewer node, docs/design.md §16 (not with --runtime direct)")
    parser.add_argument("--allow-foreign-publishers", action="store_true",
                        help="let a publisher that is not the graph's run on its topics (a fault injector, a "
                             "teleoperation) without stopping the run; a node of another run is refused all the same")
    parser.add_argument("--runtime", choices=RUNTIMES, default="processes",
                        help="processes: one process per node over DDS (the default); composed: every node in one "
                             "process on one executor, over DDS; direct: the nodes' ports in one Python loop without "
                             "DDS, the same bag (docs/design.md §10)")
    return parser.parse_args(argv)


def run(argv: list[str] | None = None, interrupts: Interrupts | None = None) -> int:
    """One run of the command line; ``interrupts``: the stop signals' handlers (main() installs them first)."""
    args = _arguments(argv)
    interrupts = interrupts or Interrupts()
    ensure_own_prefix()  # the nodes are found in, and inherit, the ament index of this tool's own prefix
    if args.view is not None and args.runtime == "direct":
        raise LaunchError(EXIT_USAGE, "--view needs the graph's transport: use --runtime processes or composed")
    plan = plan_run(args)  # nothing is written or started before this
    if args.runtime == "direct":
        return run_direct(plan, args, interrupts)
    if plan.view:
        check_view_port(plan.params["viewer"])
    bag, work = plan.bag, plan.bag.with_suffix(".d")
    if args.runtime == "composed" and plan.external:
        raise LaunchError(EXIT_USAGE, "--external needs a node of its own: use --runtime processes")
    created = prepare_output(bag)
    try:
        processes = (composed_processes if args.runtime == "composed" else node_processes)(plan, work)
    except LaunchError:
        if created:
            shutil.rmtree(work, ignore_errors=True)
        raise
    if bag.exists():
        bag.unlink()
    for name in sorted(plan.external):
        print(f"auv-launch: --external {name}: start your node, named '{name}', with --ros-args --params-file "
              f"{(work / f'{name}.yaml').resolve()} (waiting up to {args.external_timeout:g} s)", flush=True)
    env = node_environment(work)
    if plan.view:
        viewer = plan.params["viewer"]
        print(f"auv-launch: live view on {view_url(viewer['host'], viewer['port'])} (Foxglove: Open connection, "
              f"Foxglove WebSocket; the layout: docs/foxglove/auv-pathfollow.json)", flush=True)
    answers = answer_keys(plan)
    tty = sys.stderr.isatty()
    started_wall = time.monotonic()
    monitor = Monitor(answer_topics=graph.monitor_answer_topics(plan.params, plan.external),
                      external=bool(plan.external), answer_periods=answer_periods(plan),
                      launch_id=env[interface.LAUNCH_ID], own_nodes=processes,
                      own_publishers=None if args.allow_foreign_publishers else
                      graph.own_publishers(plan.params, plan.external, bool(plan.view)))
    interrupted: Interrupted | None = None
    outcome = collision = None
    try:
        # all at once; time starts when every endpoint of the loop is discovered (/auv/start), so that no
        # first message is lost to a reader its writer has not matched yet
        look_before_start(monitor, plan.external)  # a graph already on the domain: refused before a node joins it
        for process in processes.values():
            process.start(env)
        wait_for_nodes(monitor, processes, set(processes), STARTUP_WAIT,
                       f"not discovered within {STARTUP_WAIT:g} s")
        if plan.external:
            wait_for_nodes(monitor, processes, set(plan.external), args.external_timeout,
                           f"(external) did not join within {args.external_timeout:g} s (--external-timeout); "
                           f"start each as a node of that name with its params file in {work}")
        wait_for_endpoints(monitor, processes, plan.expected, WIRING_TIMEOUT)
        # and the nodes are this run's: another run's of the same names would have passed the waits above
        wait_for_heartbeats(monitor, processes, STARTUP_WAIT)
        monitor.spin(0.2)  # discovery seen here is a few packets ahead of matching elsewhere
        refuse_another_graph(monitor)
        monitor.start_time()
        outcome, collision = supervise(plan, monitor, processes, answers, args.stall_timeout, started_wall, tty)
        # the answers to the last step reach the recorder before their nodes stop: at "mission complete" the
        # simulator is idle, at max-time and on a collision it has waited for its own messages, not for them
        monitor.spin(COMPLETION_GRACE)
    except Interrupted as exc:
        interrupted = exc
    finally:
        interrupts.stopping()  # a further signal now waits: the stop below is bounded
        if tty:
            sys.stderr.write("\n")
        stop_all(processes)
        monitor.close()
    wall = time.monotonic() - started_wall
    p = monitor.progress
    label = _label(plan)
    check = read_bag_after_run(bag, round(p.time_s * NANOSECONDS), plan)
    if interrupted is not None:  # its time: the last step recorded (the monitor hears of it twice a second)
        at = max(p.time_s, check.end_ns / NANOSECONDS)
        kept = f"bag kept: {bag}" + (f", but {check.lacking}" if check.lacking else f" ({describe(check.steps)})"
                                     if check.steps else "")
        raise LaunchError(exit_code(interrupted.signum), f"{label}: interrupted by {interrupted.name} at "
                                                         f"t = {at:.2f} s; every node stopped; {kept}")
    if check.lacking:
        what = collision or (outcome if outcome == interface.MISSION_COMPLETE else plan.max_time_outcome()[1])
        raise LaunchError(EXIT_FAILURE, f"{label}: {what}, but {check.lacking}; bag kept: {bag}")
    if len(check.contacts) > len(p.contacts):
        p.contacts = check.contacts
    if collision is not None:  # a failed mission: one line, the bag kept
        code = EXIT_INFEASIBLE if outcome == INFEASIBLE else EXIT_COLLISION
        raise LaunchError(code, f"{label}: {collision}; bag kept: {bag}")
    startup = (p.first_step_wall or time.monotonic()) - started_wall
    loop_wall = max(1e-9, p.progress_wall - (p.first_step_wall or p.progress_wall))
    malformed = "".join(f"; {count} malformed message{'s' if count > 1 else ''} on {topic} ignored"
                        for topic, count in sorted(p.malformed.items()))
    code, what = (EXIT_OK, outcome) if outcome == interface.MISSION_COMPLETE else plan.max_time_outcome()
    _print_summary(label, what, p.time_s, p.contacts, wall, startup, loop_wall, bag, malformed, check.steps)
    return EXIT_COLLISION if p.contacts else code


@dataclass
class BagCheck:
    """What auv-launch reads of a run's bag once the run is over."""

    lacking: str | None = None              # what it lacks, in words (bag_lacks_part), or None
    contacts: list[str] = field(default_factory=list)  # its contact lines, in order
    steps: dict[str, int] | None = None     # its own count of its steps (auv_bringup.bag_steps), if it has one
    end_ns: int = 0                         # its last /clock


def read_bag_after_run(bag: Path, end_ns: int, plan) -> BagCheck:
    """The bag of a run that ended at ``end_ns``, read once: what it lacks (:func:`bag_lacks_part`; a bag that
    cannot be read lacks everything), the contact lines it holds (every one, on a reliable, deep topic: they
    count should the monitor have missed a status of one), and the recorder's own count of the steps."""
    try:
        with BagReader(bag) as reader:
            check = BagCheck(bag_lacks_part(reader, end_ns, plan),
                             bag_contacts(reader) if interface.CONTACT in plan.params["recorder"]["topics"] else [],
                             recording_summary(reader.metadata),
                             reader.topic_counts().get(interface.CLOCK, (0, 0))[1])
    except BagError as exc:
        return BagCheck(str(exc))
    if check.lacking and check.steps is not None and check.steps["missing_steps"]:
        check.lacking += f" (the recorder counts {describe(check.steps)})"
    return check


def bag_lacks_part(reader: BagReader, end_ns: int, plan) -> str | None:
    """What the bag of a run that ended at simulation time ``end_ns`` (or later, if the bag says so) lacks, in
    words, or None: it must be finished, and hold one /clock and one odometry per step from 0 to the end (those
    it records). A recorder that fell behind and was stopped, or lost the last messages with their writer,
    would otherwise leave a bag that every tool reads as the whole run."""
    if reader.truncated:
        return reader.problem
    counts = reader.topic_counts()
    step_ns = round(plan.params["simulator"]["step_period"] * NANOSECONDS)
    recorded = plan.params["recorder"]["topics"]
    every_step = [topic for topic in (interface.CLOCK, interface.ODOMETRY) if topic in recorded]
    end_ns = max([end_ns] + [counts[topic][1] for topic in every_step if topic in counts])
    expected = round(end_ns / step_ns) + 1
    for topic in every_step:
        count, last = counts.get(topic, (0, 0))
        if count < expected:
            return (f"the bag lacks part of the run: {topic} has {count} of its {expected} messages "
                    f"(t = 0 to {end_ns / NANOSECONDS:.2f} s, one per {step_ns / NANOSECONDS:g} s step), the last "
                    f"at t = {last / NANOSECONDS:.2f} s")
    return None


def bag_contacts(reader: BagReader) -> list[str]:
    """The contact lines of the /auv/contact markers of a bag, in order (each marker's text is its line)."""
    from visualization_msgs.msg import Marker

    from auv_bringup.cdr import decode

    return [decode(m.data, Marker).text for m in reader.messages([interface.CONTACT])]


def _print_summary(label: str, outcome: str, t_s: float, contacts: list[str], wall: float, startup: float,
                   loop_wall: float, bag: Path, extra: str = "", steps: dict[str, int] | None = None) -> None:
    """The run's one summary line, the same in every runtime; ``steps``: the bag's own count of its steps."""
    counted = (f"; {len(contacts)} contact{'s' if len(contacts) > 1 else ''}, the first: {contacts[0]}"
               if contacts else "")
    recorded = f" ({describe(steps)})" if steps else ""
    print(f"auv-launch: {label}: {outcome} at t = {t_s:.2f} s{counted}; {wall:.1f} s wall "
          f"(graph start-up {startup:.1f} s, loop {t_s / max(loop_wall, 1e-9):.1f}× real time){extra}; "
          f"bag {bag}{recorded}")


def _label(plan) -> str:
    return f"{plan.scenario.name} {plan.method}" + (f" (external {', '.join(sorted(plan.external))})"
                                                    if plan.external else "")


def run_direct(plan, args: argparse.Namespace, interrupts: Interrupts) -> int:
    """--runtime direct: the ports in one loop (auv_bringup.runtime_direct), the same bag, summary line and exit
    codes as the graph's."""
    from auv_bringup.direct import settings_of
    from auv_bringup.runtime_direct import DirectRun

    for flag, given in (("--realtime", args.realtime is not None), ("--external", bool(plan.external))):
        if given:
            raise LaunchError(EXIT_USAGE, f"{flag} needs a transport: use --runtime processes")
    started_wall = time.monotonic()
    prepare_output(plan.bag)
    label = _label(plan)
    try:  # the bag is open before the kernels warm up: interrupted then, it is finished with no message
        run = DirectRun(settings_of(plan.params), plan.bag, tuple(plan.params["recorder"]["topics"]),
                        log=lambda line: print(line, file=sys.stderr, flush=True))
    except Interrupted as exc:
        raise LaunchError(exit_code(exc.signum), f"{label}: interrupted by {exc.name} before the first step; "
                                                 f"bag kept: {plan.bag}") from None
    startup = time.monotonic() - started_wall
    with interrupts.deferred(run.interrupt):  # the loop stops at its next message, never inside a record
        outcome = run.run()
    interrupts.stopping()
    wall = time.monotonic() - started_wall
    t_s = outcome.time_ns / NANOSECONDS
    if outcome.interrupted is not None:
        name = signal.Signals(outcome.interrupted).name
        raise LaunchError(exit_code(outcome.interrupted), f"{label}: interrupted by {name} at t = {t_s:.2f} s; "
                                                          f"bag kept: {plan.bag}")
    if outcome.code in (EXIT_COLLISION, EXIT_INFEASIBLE):  # stopped at the first contact; or the guidance stopped
        raise LaunchError(outcome.code, f"{label}: {outcome.text}; bag kept: {plan.bag}")
    if outcome.code != EXIT_OK:
        raise LaunchError(outcome.code, f"{label}: simulator: {outcome.text}; bag kept: {plan.bag}")
    code, what = (EXIT_OK, interface.MISSION_COMPLETE) if outcome.complete else plan.max_time_outcome()
    _print_summary(label, what, t_s, outcome.contacts, wall, startup, outcome.wall, plan.bag, "",
                   recording_summary({RECORDING_METADATA: outcome.recording}))
    return EXIT_COLLISION if outcome.contacts else code


def main(argv: list[str] | None = None) -> None:
    interrupts = Interrupts()
    if threading.current_thread() is threading.main_thread():  # (a test may call main() from another thread)
        interrupts.install()
    try:
        code = run(argv, interrupts)
    except (ScenarioError, LaunchError) as exc:
        print(f"auv-launch: {exc}", file=sys.stderr)
        code = getattr(exc, "code", EXIT_USAGE)
    except Interrupted as exc:  # before any node started: nothing to stop, no bag begun
        print(f"auv-launch: interrupted by {exc.name} before the start", file=sys.stderr)
        code = exit_code(exc.signum)
    finally:
        interrupts.restore()
    sys.exit(code)


if __name__ == "__main__":
    main()
