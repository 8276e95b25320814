"""The ``viewer`` node: serves the running graph to Foxglove over its WebSocket protocol (docs/design.md §16).

    ros2 run auv_bringup viewer --ros-args -p port:=8765      (or: auv-launch ... --view [PORT])

It subscribes, ``raw=True``, to every topic the recorder records and hands each message to
:class:`~auv_bringup.viewer_view.MissionView`, which relays it and draws the frame tree and the scene, on a
foxglove-sdk server (``foxglove.sdk.v1``). It is no part of the loop: nobody waits for it, it waits for
nobody, and it reads the loop's topics best effort, so that it never asks a writer to send a sample again;
the path and the obstacles it reads as they are published, reliable and transient local, to have them
whenever it joins. A port already in use is one line and exit 2.
"""

from __future__ import annotations

import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from auv_bringup.message_types import message_class
from auv_bringup.viewer_view import LATCHED, RELAYED_TOPICS, MissionView, ViewerSettings, serve, view_url
from auv_common import interface, qos
from auv_common.node_main import main_for
from auv_common.parameters import ConfigurationError, declare_dataclasses

PARAMETER_GROUPS = ((ViewerSettings, ""),)
# the loop's topics: what comes, when it comes; a sample lost is a frame dropped
VIEW = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                  durability=DurabilityPolicy.VOLATILE)


def configure(settings: ViewerSettings) -> ViewerSettings:
    """Nothing to build before the server: the settings checked themselves (ConfigurationError is the caller's)."""
    return settings


class ViewerNode(Node):
    """rclpy wrapper around :class:`~auv_bringup.viewer_view.MissionView` and its foxglove-sdk server."""

    def __init__(self) -> None:
        super().__init__("viewer")
        (self.settings,) = declare_dataclasses(self, *PARAMETER_GROUPS)
        try:
            context, self.server = serve(self.settings, "auv-pathfollow")
        except ConnectionError as exc:
            raise ConfigurationError(f"parameter 'port': {exc}") from None
        self.view = MissionView(self.settings, context, broadcast_time=self.server.broadcast_time)
        topics = {interface.CLOCK: interface.RECORDED_TOPICS[interface.CLOCK], **RELAYED_TOPICS}
        for topic, type_name in topics.items():
            self.create_subscription(message_class(type_name), topic, self._relay(topic),
                                     qos.LATCHED if topic in LATCHED else VIEW, raw=True)
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0 / self.settings.publish_rate, lambda: self.view.flush(time.monotonic()), clock=wall)
        self.get_logger().info(f"serving the live view on {view_url(self.settings.host, self.server.port)} "
                               f"(Foxglove: Open connection, Foxglove WebSocket; layout docs/foxglove/)")

    def _relay(self, topic: str):
        on_message = self.view.on_message
        monotonic = time.monotonic

        def relay(cdr: bytes) -> None:
            on_message(topic, cdr, monotonic())

        return relay

    def destroy_node(self) -> None:
        self.server.stop()
        super().destroy_node()


def main() -> None:
    main_for("viewer", ViewerNode)


if __name__ == "__main__":
    main()
