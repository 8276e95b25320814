"""The executable tier: start one node, spin it, exit with a meaningful code (as the ros2/examples nodes do).

Every node gets a heartbeat here (interface.HEARTBEAT): a status on its own topic, on a steady wall-clock timer,
carrying how far the node has answered the loop (its port's ``heartbeat_values()``), so that a supervisor can
tell a node that is stopped or hung from one that is waiting for its input, and follow the run from these
alone (docs/design.md §10, "Supervision").

A node started by auv-launch (the environment names the launcher's pid, interface.LAUNCHER_PID) ends with it: it
asks the kernel for SIGTERM when its parent dies (Linux's parent-death signal), and every heartbeat checks that
its parent is still the launcher -- so that no node goes on flying a mission and writing a bag after a
launcher killed with SIGKILL.

Exit codes: 0 on a clean stop (finished, SIGINT/SIGTERM), 1 on a run-time failure the node detected
(for example a lockstep peer that stopped answering), 2 on a configuration error, 3 when the simulator's
vehicle hit an obstacle (a failed mission, not a fault of the software). Errors are one line.

The executor is rclpy's EventsExecutor (rclpy.experimental; docs/design.md §10) unless the node's main
asks for another: measured here it costs less than half the CPU per message of the SingleThreadedExecutor.
Three facts about the EventsExecutor of these wheels (rclpy 7.1.6) shape this module: every spin has a
finite timeout (an unbounded one can hang in a busy loop once its queue is empty and the next event comes
from another thread); a callback that takes the MessageInfo (``def cb(msg, info)``) makes its spin fail
with "SystemError: null argument to internal routine" -- so the recorder, which needs the reception
timestamps, keeps the SingleThreadedExecutor in its own process (in the composed one it needs none);
and a node ends by completing the exit future
(:func:`end_node`) rather than by raising from a callback, which the EventsExecutor reports as a fatal
callback error with a traceback.
"""

from __future__ import annotations

import ctypes
import itertools
import os
import signal
import sys
import time
from collections.abc import Callable, Iterable

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from auv_common import interface, qos, wire
from auv_common.ament import ensure_own_prefix
from auv_common.messages import heartbeat_message
from auv_common.parameters import ConfigurationError
from auv_common.port import (
    EXIT_COLLISION,
    EXIT_CONFIGURATION,
    EXIT_FAILURE,
    EXIT_OK,
    Action,
    Emit,
    Log,
    LogThrottle,
    NodeExit,
    Stop,
)

__all__ = ["EXIT_COLLISION", "EXIT_CONFIGURATION", "EXIT_FAILURE", "EXIT_OK", "NodeExit", "PortNode", "end_node",
           "StopSignals", "main_for", "make_executor", "run_node", "spin_until_exit", "start_heartbeat",
           "unreadable_params_file"]

SPIN_TIMEOUT = 0.1  # s (wall): the longest single spin; the EventsExecutor must never spin without a timeout
_PR_SET_PDEATHSIG = 1  # prctl(2)


def make_executor(context=None) -> Executor:
    from rclpy.experimental import EventsExecutor

    return EventsExecutor(context=context)


def end_node(node: Node, code: int, text: str) -> None:
    """From a callback: end the node's spin with ``code`` and the one line ``text``. A node spun by
    :func:`run_node` completes its exit future (the first end wins); one spun elsewhere (a test's own
    executor) gets the NodeExit raised."""
    future: Future | None = getattr(node, "exit_future", None)
    if future is None:
        raise NodeExit(code, text)
    if not future.done():
        node.ended = NodeExit(code, text)  # who ended a spin of several nodes (the composed runtime)
        future.set_result(node.ended)


class StopSignals:
    """SIGINT and SIGTERM as a request to stop, honoured between callbacks, never inside one.

    rclpy's own handlers shut the context down wherever the main thread is: a callback running then (the
    simulator stepping, the guidance solving its QP) failed its publish with a traceback in the node's log,
    whenever a launcher stopped a running loop (an interrupted run, a node that failed). These only note the
    signal; :func:`spin_until_exit` ends the spin at its next turn (SPIN_TIMEOUT at most). A second signal
    while the executor spins raises KeyboardInterrupt at once (a callback stuck: the node is stopping anyway);
    outside the spin -- the node's own shutdown, its last log line -- it is only noted, so that it cannot land
    between two statements of the shutdown as a traceback (a CI run: the launcher's SIGTERM then its
    PDEATHSIG's, the second one between ``finally`` and the shutdown's own guard).
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        self.spinning = False

    def install(self) -> StopSignals:
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, self._on_signal)
        return self

    def _on_signal(self, signum: int, _frame: object) -> None:
        if self.signum is not None:
            if self.spinning:
                raise KeyboardInterrupt
            return
        self.signum = signum


def spin_until_exit(executor: Executor, nodes: Iterable[Node], stop: StopSignals | None = None) -> NodeExit | None:
    """Spin until a node ends (:func:`end_node`): its NodeExit; a stop signal (``stop``) ends the spin with a
    NodeExit of code 0; None when the context is shut down."""
    done = Future()
    for node in nodes:
        node.exit_future = done
    while not done.done():
        if not executor.context.ok():
            return None
        if stop is not None and stop.signum is not None:
            return NodeExit(EXIT_OK, f"stopped by {signal.Signals(stop.signum).name}")
        if stop is not None:
            stop.spinning = True
        try:
            executor.spin_until_future_complete(done, timeout_sec=SPIN_TIMEOUT)
        finally:
            if stop is not None:
                stop.spinning = False
    return done.result()

class PortNode(Node):
    """An rclpy node that drives a port (auv_common.port): it carries out the port's actions in order.

    Publishers are made with :meth:`port_publisher`, one per topic; an Emit becomes its topic's message
    (auv_common.wire), a Log a line of the node's logger, a Stop the end of the node (:meth:`stop`)."""

    def port_publisher(self, topic: str, profile):
        publisher = self.create_publisher(wire.MESSAGE_TYPES[topic], topic, profile)
        self.__dict__.setdefault("_port_publishers", {})[topic] = publisher
        return publisher

    def carry_out(self, actions: Iterable[Action]) -> None:
        publishers = self._port_publishers
        for action in actions:
            if isinstance(action, Emit):
                publishers[action.topic].publish(wire.message(action))
            elif isinstance(action, Log):
                self._log(action)
            else:
                self.stop(action)

    def stop(self, action: Stop) -> None:
        self.beat_final()
        end_node(self, action.code, action.text)

    def beat_final(self) -> None:
        """One heartbeat now, with the state the node ends in (what the launcher reads of the run's end)."""
        beat = getattr(self, "beat", None)
        if beat is not None:
            beat()

    def heartbeat_values(self) -> tuple[tuple[str, object], ...]:
        """What the heartbeat carries: the port's ``heartbeat_values()``."""
        port = getattr(self, "port", None)
        return port.heartbeat_values() if port is not None else ()

    def _log(self, action: Log) -> None:
        if action.throttle and not self.__dict__.setdefault("_throttle", LogThrottle()).allows(action.throttle,
                                                                                                 time.monotonic()):
            return
        # one call site per severity: rclpy refuses a call site whose severity changes between calls
        logger = self.get_logger()
        if action.level == "info":
            logger.info(action.text)
        elif action.level == "warn":
            logger.warn(action.text)
        else:
            logger.error(action.text)


def unreadable_params_file(args: list[str]) -> str | None:
    """A one-line reason if a ``--params-file`` argument is missing or not YAML (rcl's own error is noisy)."""
    for flag, path in itertools.pairwise(args):
        if flag != "--params-file":
            continue
        try:
            with open(path, encoding="utf-8") as stream:
                yaml.safe_load(stream)
        except OSError as exc:
            return f"cannot read params file {path}: {exc.strerror}"
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f" line {mark.line + 1}" if mark is not None else ""
            return f"params file {path}{where} is not valid YAML: {getattr(exc, 'problem', None) or exc}"
    return None


def launcher_pid() -> int | None:
    """The pid of the auv-launch that started this process (interface.LAUNCHER_PID), None if none did."""
    value = os.environ.get(interface.LAUNCHER_PID, "")
    return int(value) if value.isdigit() else None


def end_with_launcher() -> None:
    """Started by auv-launch: ask for SIGTERM (a graceful stop: the recorder finishes its bag) when the parent
    process dies, on Linux; a launcher already gone by now ends this process at once. Elsewhere the heartbeat's
    check (:func:`start_heartbeat`) alone applies."""
    parent = launcher_pid()
    if parent is None:
        return
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the heartbeat watches the parent
        pass
    if os.getppid() != parent:  # it died before the request was in place
        os.kill(os.getpid(), signal.SIGTERM)


def start_heartbeat(node: Node) -> Callable[[], None]:
    """Publish the node's heartbeat every HEARTBEAT_PERIOD wall seconds on interface.HEARTBEAT, with the node's
    ``heartbeat_values()`` (how far it has answered the loop, and the state the launcher follows); returns the
    function that beats once more at once (a node that ends beats its final state).

    Under auv-launch, a beat that finds the launcher gone ends the node (docs/design.md §10)."""
    publisher = node.create_publisher(DiagnosticArray, interface.HEARTBEAT, qos.HEARTBEAT)
    name = node.get_name()
    values = getattr(node, "heartbeat_values", tuple)
    parent = launcher_pid()
    launch = os.environ.get(interface.LAUNCH_ID)
    own = ((interface.HEARTBEAT_LAUNCH, launch),) if launch else ()  # the run that started it, if one did

    def beat() -> None:
        publisher.publish(heartbeat_message(name, node.get_clock().now().nanoseconds, (*values(), *own)))

    def beat_and_watch() -> None:
        if parent is not None and os.getppid() != parent:
            end_node(node, EXIT_FAILURE, f"auv-launch (pid {parent}) has gone: stopping")
            return
        beat()

    node.heartbeat_publisher = publisher
    node.create_timer(interface.HEARTBEAT_PERIOD, beat_and_watch, clock=Clock(clock_type=ClockType.STEADY_TIME))
    return beat


def run_node(name: str, factory: Callable[[], Node], args: list[str] | None = None,
             executor_factory: Callable[[], Executor] = make_executor) -> int:
    """rclpy.init, build the node, spin until it exits or the process is told to stop, shut down."""
    args = sys.argv if args is None else args
    ensure_own_prefix()  # run from a venv without AMENT_PREFIX_PATH (the recorder reads .msg files from the index)
    problem = unreadable_params_file(args)
    if problem:
        print(f"{name}: {problem}", file=sys.stderr)
        return EXIT_CONFIGURATION
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # rclpy raises RCLError for an unreadable params file or bad --ros-args
        reason = str(exc).split(", at /")[0].replace("failed to initialize rcl: ", "")
        print(f"{name}: cannot start: {reason}", file=sys.stderr)
        return EXIT_CONFIGURATION
    stop = StopSignals().install()  # (a factory may put its own in place: the recorder drains first)
    end_with_launcher()
    node = None
    try:
        node = factory()
        node.beat = start_heartbeat(node)
        executor = executor_factory()
        executor.add_node(node)
        ended = spin_until_exit(executor, [node], stop)
        if ended is None:
            return EXIT_OK
        raise ended
    except ConfigurationError as exc:
        print(f"{name}: configuration error: {exc}", file=sys.stderr)
        return EXIT_CONFIGURATION
    except NodeExit as exc:
        if exc.code == EXIT_OK:
            node.get_logger().info(str(exc))
        else:
            node.get_logger().error(str(exc))
        return exc.code
    except (KeyboardInterrupt, ExternalShutdownException):
        return EXIT_OK
    except Exception as exc:
        # SIGINT's handler shuts the context down; if that lands while the executor is inside rcl's wait, rcl
        # raises "the given context is not valid" instead of ExternalShutdownException: a clean stop all the
        # same (seen once in a fresh clone's suite, in the guidance's log). A second stop signal's
        # KeyboardInterrupt (StopSignals) raised while rclpy's C++ is calling back into Python reaches here as
        # pybind11's "RuntimeError: Unable to convert call argument '0' to Python object" (a guidance log of a
        # SIGKILLed launcher's graph, its PDEATHSIG's SIGTERM and another, on a loaded machine): a stop all the
        # same. Anything else is a real failure.
        if not rclpy.ok() or (stop.signum is not None and isinstance(exc, RuntimeError)):
            return EXIT_OK
        raise
    finally:
        _shut_down(node)


def _shut_down(node: Node | None) -> None:
    """destroy_node, then rclpy's shutdown. A second SIGINT meanwhile (an impatient user's, or a
    supervisor's) ends that step, not with a KeyboardInterrupt traceback: the node is stopping anyway."""
    steps = ([node.destroy_node] if node is not None else []) + [rclpy.try_shutdown]
    for step in steps:
        try:
            step()
        except KeyboardInterrupt:
            pass


def main_for(name: str, factory: Callable[[], Node], executor_factory: Callable[[], Executor] = make_executor) -> None:
    """``sys.exit(run_node(...))`` for a node module's ``main()``."""
    sys.exit(run_node(name, factory, executor_factory=executor_factory))
