"""The ``sonar`` node: the paper's forward-looking sonar, event-driven on /auv/odom (docs/design.md §5, §10).

The rules are :class:`~auv_sonar.sonar_port.SonarPort`'s: a scan from the odometry's pose whenever one is
due at its stamp, published on /auv/sonar with that stamp; the ground-truth obstacles once on
/auv/obstacles (transient local) for viewers. This node converts messages and drives the port.
"""

from __future__ import annotations

import time

from nav_msgs.msg import Odometry

from auv_common import interface, qos, wire
from auv_common.node_main import PortNode, main_for
from auv_common.parameters import declare_dataclasses
from auv_sonar.sonar_port import PARAMETER_GROUPS, SonarPort, configure  # noqa: F401 (the node's interface)


class SonarNode(PortNode):
    """rclpy wrapper around :class:`~auv_sonar.sonar_port.SonarPort`."""

    def __init__(self) -> None:
        super().__init__("sonar")
        settings, world = declare_dataclasses(self, *PARAMETER_GROUPS)
        self.port = SonarPort(settings, world)
        for topic, profile in ((interface.SONAR, qos.LOCKSTEP), (interface.OBSTACLES, qos.LATCHED),
                               (interface.DIAGNOSTICS, qos.DIAGNOSTICS)):
            self.port_publisher(topic, profile)
        self.create_subscription(Odometry, interface.ODOMETRY, self.on_odometry, qos.LOCKSTEP)
        self.carry_out(self.port.initial())
        self.get_logger().info(f"sonar ready: {settings.beams} beams over {settings.field_of_view:.3f} rad, "
                               f"{settings.range_max:g} m, every {settings.scan_period:g} s; "
                               f"{len(self.port.world)} obstacle(s)")

    def on_odometry(self, msg: Odometry) -> None:
        t_ns, state = wire.port_input(interface.ODOMETRY, msg)
        self.carry_out(self.port.on_odometry(t_ns, state, time.monotonic()))


def main() -> None:
    main_for("sonar", SonarNode)


if __name__ == "__main__":
    main()
