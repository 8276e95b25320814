"""The ``viewer`` node: serves the running graph to Foxglove over its WebSocket protocol (docs/design.md §16).

    ros2 run auv_bringup viewer --ros-args -p port:=8765      (or: auv-launch ... --view [PORT])

It subscribes, ``raw=True``, to every topic the recorder records but /clock and hands the messages to
:class:`~auv_bringup.viewer_view.MissionView`, which relays them and draws the frame tree and the scene, on a
foxglove-sdk server (``foxglove.sdk.v1``). It is no part of the loop: once time has started nobody waits
for it (the launcher waits for it to be wired before the start), it waits for nobody, and it reads the
loop's topics best effort, so that it never asks a writer to send a sample again; the path and the
obstacles it reads as they are published, reliable and transient local, to have them whenever it joins. A
port already in use is one line and exit 2.

It does not take a callback per message: in lockstep the graph runs many times faster than real time, and
a Python callback for each of its thousands of messages a second would take CPU from the loop's processes
on a small machine. The subscriptions belong to a second node, ``viewer_taps``, that no executor spins; a
wall-clock timer of the ``viewer`` node takes what they hold ``publish_rate`` times a second. A loop topic's
reader keeps only its latest sample (depth 1: the middleware drops the rest, before Python sees them); a
status, a contact, the path and the obstacles are kept, up to :data:`KEEP`, and all handed on (the view
throttles the statuses by name). At the end it logs what it served and the CPU time it took.
"""

from __future__ import annotations

import resource
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from auv_bringup.message_types import message_class
from auv_bringup.viewer_settings import EVERY_ONE, LATCHED, RELAYED_TOPICS, ViewerSettings, view_url
from auv_common.node_main import main_for
from auv_common.parameters import ConfigurationError, declare_dataclasses

PARAMETER_GROUPS = ((ViewerSettings, ""),)
KEEP = 200  # samples kept between two takes of a topic whose every message is handed on (EVERY_ONE)
# the loop's topics: the latest only; a sample not taken is a frame dropped
LATEST = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                    durability=DurabilityPolicy.VOLATILE)
EVERY = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=KEEP, reliability=ReliabilityPolicy.BEST_EFFORT,
                   durability=DurabilityPolicy.VOLATILE)


def _untaken(_message: bytes) -> None:  # never called: viewer_taps is not spun, its queues are taken by poll()
    raise AssertionError("viewer_taps is not spun")


def subscription_qos(topic: str) -> QoSProfile:
    if topic in LATCHED:
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=KEEP, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return EVERY if topic in EVERY_ONE else LATEST


def configure(settings: ViewerSettings) -> ViewerSettings:
    """Nothing to build before the server: the settings checked themselves (ConfigurationError is the caller's)."""
    return settings


class ViewerNode(Node):
    """rclpy wrapper around :class:`~auv_bringup.viewer_view.MissionView` and its foxglove-sdk server."""

    def __init__(self) -> None:
        super().__init__("viewer")
        (self.settings,) = declare_dataclasses(self, *PARAMETER_GROUPS)
        from auv_bringup.viewer_view import live_view  # foxglove: here, not where auv-launch reads the parameters

        try:
            self.view, self.server = live_view(self.settings, "auv-pathfollow")
        except ConnectionError as exc:
            raise ConfigurationError(f"parameter 'port': {exc}") from None
        self.taps = Node("viewer_taps", context=self.context, start_parameter_services=False)
        # not /clock: the odometry's stamps are the view's time, and a reader costs the middleware a delivery
        # of every sample, taken or not (in lockstep, thousands a second)
        self.readers = [(topic, self.taps.create_subscription(message_class(type_name), topic, _untaken,
                                                              subscription_qos(topic), raw=True))
                        for topic, type_name in RELAYED_TOPICS.items()]
        self.started_wall = time.monotonic()
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0 / self.settings.publish_rate, self.poll, clock=wall)
        self.get_logger().info(f"serving the live view on {view_url(self.settings.host, self.server.port)} "
                               f"(Foxglove: Open connection, Foxglove WebSocket; layout docs/foxglove/)")

    def poll(self) -> None:
        """Takes what every subscription holds, oldest first, and lets the view send what is due."""
        now = time.monotonic()
        on_message = self.view.on_message
        for topic, sub in self.readers:
            with sub.handle:
                while (taken := sub.handle.take_message(sub.msg_type, True)) is not None:
                    on_message(topic, taken[0], now)
        self.view.flush(now)

    def destroy_node(self) -> None:
        self.server.stop()
        usage = resource.getrusage(resource.RUSAGE_SELF)
        served = sum(self.view.sent.values())
        rejected = "".join(f"; {count} on {topic} not drawn (malformed or non-finite)"
                           for topic, count in sorted(self.view.rejected.items()))
        self.get_logger().info(f"served {served} messages of the graph in {time.monotonic() - self.started_wall:.1f} s "
                               f"wall, CPU {usage.ru_utime + usage.ru_stime:.2f} s{rejected}")
        self.taps.destroy_node()
        super().destroy_node()


def main() -> None:
    main_for("viewer", ViewerNode)


if __name__ == "__main__":
    main()
