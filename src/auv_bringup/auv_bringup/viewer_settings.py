"""The live view's settings and the topics it reads: what the launcher, auv-replay and the viewer node need
without the view itself (docs/design.md §16). Light to import: no foxglove, no message classes, so that checking
the ``viewer`` section of a params file, or parsing ``--view``, costs a launch nothing."""

from __future__ import annotations

import argparse
import socket
from dataclasses import dataclass

from auv_common import interface
from auv_common.fields import spec, validate

TF_TOPIC = "/tf"
SCENE_TOPIC = "/viewer/scene"
FIN_LIMIT_TOPIC = "/viewer/fin_limit"
# every topic the recorder records but /clock (the view's time, not a picture) and the heartbeats (the
# launcher's, not a viewer's)
RELAYED_TOPICS = {topic: type_name for topic, type_name in interface.RECORDED_TOPICS.items()
                  if topic not in (interface.CLOCK, interface.HEARTBEAT)}
# sent as they come: rare, and each one counts (a contact, the path, a moving obstacle's place); /diagnostics is
# throttled per status name (:meth:`MissionView._status_key`)
UNTHROTTLED = frozenset({interface.PATH, interface.OBSTACLES, interface.CONTACT})
EVERY_ONE = frozenset(UNTHROTTLED | {interface.DIAGNOSTICS})  # the topics of which a reader must keep every sample
LATCHED = (interface.PATH, interface.OBSTACLES)


@dataclass(frozen=True)
class ViewerSettings:
    """The viewer node's parameters: where it serves, and how much it sends."""

    host: str = spec("127.0.0.1", "", "", "address the Foxglove WebSocket server listens on (0.0.0.0: every "
                     "interface)")
    port: int = spec(8765, "", "", "TCP port of the Foxglove WebSocket server (Foxglove's default)", minimum=1,
                     maximum=65535)
    publish_rate: float = spec(30.0, "", "Hz", "most messages a channel sends per wall-clock second; the rest are "
                               "dropped (the view never slows the loop)", minimum=1.0, maximum=1000.0)
    trail_spacing: float = spec(0.5, "", "m", "distance between the points of the vehicle's trail",
                                minimum=0.01, maximum=100.0)
    trail_length: int = spec(20000, "", "", "points of the trail kept (the oldest go first)", minimum=2,
                             maximum=1_000_000)

    def __post_init__(self) -> None:
        validate(self)
        if not self.host.strip():
            raise ValueError("'host' is empty")


def view_url(host: str, port: int) -> str:
    """Where a client connects: on every interface (0.0.0.0, ::), by this machine's name."""
    if host in ("0.0.0.0", "::"):
        host = socket.gethostname()
    return f"ws://[{host}]:{port}" if ":" in host else f"ws://{host}:{port}"


def port_argument(text: str) -> int:
    """``--view PORT``'s type (argparse): a TCP port number."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{port} is not a port number (1-65535)")
    return port
