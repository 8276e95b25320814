"""``composed``: every node of the graph, the recorder too, as its own rclpy Node in one process on one
executor, still over DDS (docs/design.md §10, the ``composed`` runtime of ``auv-launch --runtime``).

    composed --ros-args --params-file <bag>.d/recorder.yaml --params-file <bag>.d/sonar.yaml ...

Each params file's section names its node, so each node reads its own parameters as it would in its own
process; the nodes are the classes their own executables start, so a foreign node on the same domain
(``ros2 node list``, ``ros2 topic echo``) sees the same five nodes and topics. Only the transport is
shared: DDS between nodes in one process, on one EventsExecutor. Its callbacks cannot take the MessageInfo
(auv_common.node_main), so the recorder logs each message at the latest /clock taken before it: exact here,
where every publisher is in this process and the executor takes the messages in the order they were published.

The process ends with the first node that ends -- the simulator at max-time (0) or on a collision (3), a
node that fails (1) -- after the recorder has drained and finished its bag; that node's line is its last
log line, and a failure is also printed as ``composed: node 'NAME' ended: …``. SIGINT and SIGTERM halt the
simulator at the step it is on (the other nodes answer it) and ask the recorder for its graceful stop, which
then ends the process with 0; a second signal ends it at once.
"""

from __future__ import annotations

import importlib
import signal
import sys

import rclpy
from rclpy.signals import SignalHandlerOptions

from auv_bringup.graph import NODE_NAMES, node_module
from auv_common.ament import ensure_own_prefix
from auv_common.node_main import (
    EXIT_CONFIGURATION,
    EXIT_OK,
    NodeExit,
    end_with_launcher,
    make_executor,
    spin_until_exit,
    start_heartbeat,
    unreadable_params_file,
)
from auv_common.parameters import ConfigurationError


def node_class(name: str) -> type:
    """The rclpy Node class that node ``name``'s own executable starts (``<Name>Node`` in its module)."""
    return getattr(importlib.import_module(node_module(name)), f"{name.capitalize()}Node")


def run(args: list[str]) -> int:
    problem = unreadable_params_file(args)
    if problem:
        print(f"composed: {problem}", file=sys.stderr)
        return EXIT_CONFIGURATION
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # an unreadable params file or bad --ros-args
        print(f"composed: cannot start: {str(exc).split(', at /')[0]}", file=sys.stderr)
        return EXIT_CONFIGURATION
    nodes: dict[str, object] = {}
    signals: list[int] = []

    def on_signal(signum: int, _frame: object) -> None:
        signals.append(signum)
        if "simulator" in nodes:  # the loop stops at the step it is on (the others answer it), as the launcher
            nodes["simulator"].port.halt()  # stops the simulator first; then the recorder drains
        if "recorder" in nodes:
            nodes["recorder"].request_stop()  # a second request stops it at once

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, on_signal)
    try:
        for name in NODE_NAMES:
            try:
                nodes[name] = node_class(name)(in_order=True) if name == "recorder" else node_class(name)()
            except ConfigurationError as exc:
                print(f"composed: {name}: configuration error: {exc}", file=sys.stderr)
                return EXIT_CONFIGURATION
            nodes[name].beat = start_heartbeat(nodes[name])
        if signals:
            nodes["simulator"].port.halt()
            nodes["recorder"].request_stop()
        executor = make_executor()
        for node in nodes.values():
            executor.add_node(node)
        first = spin_until_exit(executor, nodes.values())
        ender = next((name for name, node in nodes.items() if getattr(node, "ended", None) is first), None)
        if first is not None:
            _log_end(nodes[ender], first)
        if ender != "recorder" and rclpy.ok():
            # the recorder drains and finishes its bag; the loop's nodes stay on the executor meanwhile, as the
            # processes do until they are stopped: the EventsExecutor still delivers the events it has queued
            # for a node it no longer spins, and a node destroyed under them would fail in its callback (the
            # controller answering the simulator's last odometry). Their own ends are ignored from here on.
            nodes["recorder"].request_stop()
            last = spin_until_exit(executor, [nodes["recorder"]])
            if last is not None:
                _log_end(nodes["recorder"], last)
        code = EXIT_OK if first is None else first.code
        if code != EXIT_OK and ender != "simulator":
            print(f"composed: node '{ender}' ended: {first}", file=sys.stderr)
        return code
    finally:
        for node in reversed(list(nodes.values())):
            try:
                node.destroy_node()
            except Exception as exc:  # one node's failing teardown must not keep the others' (the bag's) from theirs
                print(f"composed: destroying a node failed: {exc}", file=sys.stderr)
        rclpy.try_shutdown()


def _log_end(node, ended: NodeExit) -> None:
    (node.get_logger().info if ended.code == EXIT_OK else node.get_logger().error)(str(ended))


def main() -> None:
    ensure_own_prefix()
    end_with_launcher()
    sys.exit(run(sys.argv))


if __name__ == "__main__":
    main()
