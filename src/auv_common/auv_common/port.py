"""What a node's port speaks: the ROS-free half of every node (docs/design.md §10, "ports").

A *port* holds one node's lockstep rules -- which input it waits for, when an input is stale, when it
answers, what a rejected input means -- as a plain Python object. Its handlers take a converted input (a
stamp and a value, or the :class:`~auv_common.messages.MessageError` text of one that was rejected) and the
wall-clock time ``now``, and return what the node must do, in order:

- :class:`Emit`: publish ``payload`` on ``topic`` stamped ``t_ns`` (:mod:`auv_common.wire` turns it into the
  topic's message; the payload of each topic is listed there);
- :class:`Log`: log one line;
- :class:`Stop`: end the node with an exit code once what came before is delivered.

A runtime drives the ports: the rclpy nodes (one per process, or all in one process) over DDS, or
``auv_bringup.direct`` in one Python loop without DDS. Since every rule lives here, the runtimes can only
differ in how the messages travel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

EXIT_OK, EXIT_FAILURE, EXIT_CONFIGURATION, EXIT_COLLISION = 0, 1, 2, 3
EXIT_INFEASIBLE = 5  # the guidance: its avoidance cannot keep the vehicle off an obstacle (a mission, not a fault)

THROTTLE_PERIOD = 1.0  # s (wall): a Log with a throttle kind is shown at most this often per kind

# /diagnostics levels, as diagnostic_msgs/DiagnosticStatus numbers them
OK, WARN, ERROR = 0, 1, 2


class NodeExit(Exception):
    """Raised from a callback to end the node with ``code``; ``message`` is logged as one line."""

    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class Emit:
    """Publish ``payload`` on ``topic``, stamped ``t_ns`` (ns of simulation time)."""

    topic: str
    t_ns: int
    payload: Any = None


@dataclass(frozen=True)
class Status:
    """The payload of a /diagnostics :class:`Emit`: one DiagnosticStatus."""

    name: str
    message: str
    values: tuple[tuple[str, object], ...]
    level: int = OK


@dataclass(frozen=True)
class Log:
    """One log line; with a ``throttle`` kind, at most one line of that kind per THROTTLE_PERIOD is shown."""

    level: str  # "info", "warn" or "error"
    text: str
    throttle: str = ""


@dataclass(frozen=True)
class Stop:
    """End the node with ``code`` (EXIT_*) and the one line ``text``, after delivering what came before."""

    code: int
    text: str


Action = Emit | Log | Stop


class LogThrottle:
    """Which Logs to show: a Log with a ``throttle`` kind at most once per THROTTLE_PERIOD per key (the kind,
    or (node, kind) where several nodes share one throttle)."""

    def __init__(self) -> None:
        self._shown: dict[object, float] = {}

    def allows(self, key: object, now: float) -> bool:
        if now - self._shown.get(key, -math.inf) < THROTTLE_PERIOD:
            return False
        self._shown[key] = now
        return True


def emitted(actions: list[Action], topic: str | None = None) -> list[Emit]:
    """The :class:`Emit` actions (on ``topic``) in order: what a test of a port reads."""
    return [a for a in actions if isinstance(a, Emit) and (topic is None or a.topic == topic)]
