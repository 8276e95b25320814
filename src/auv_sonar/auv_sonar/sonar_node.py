"""The ``sonar`` node: the paper's forward-looking sonar, event-driven on /auv/odom (docs/design.md §5, §10).

When a scan is due at an odometry's stamp it casts the beam fan from that pose and publishes
/auv/sonar with the same stamp, so the lockstep loop stays deterministic. The ground-truth obstacles
go out once on /auv/obstacles (transient local) for viewers.
"""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import LaserScan
from visualization_msgs.msg import Marker, MarkerArray

from auv_common import interface, qos
from auv_common.interface import NANOSECONDS
from auv_common.messages import (
    MessageError,
    diagnostics_message,
    laser_scan_message,
    ns_from_stamp,
    state_from_odometry,
)
from auv_common.node_main import main_for
from auv_common.parameters import ConfigurationError, declare_dataclasses
from auv_model.world import ObstacleWorld, WorldParameters
from auv_sonar.sonar import ScanSchedule, Sonar, SonarSettings


def obstacle_markers(world: ObstacleWorld) -> MarkerArray:
    """Spheres, cylinders and boxes as markers in world_ned (a viewer in ENU needs docs/design.md §10's rotation)."""
    markers = []

    def marker(shape: int, position, scale) -> Marker:
        m = Marker(type=shape, action=Marker.ADD, id=len(markers), ns="obstacles")
        m.header.frame_id = interface.WORLD_FRAME
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in position)
        m.pose.orientation.w = 1.0
        m.scale.x, m.scale.y, m.scale.z = (float(v) for v in scale)
        m.color.r, m.color.g, m.color.b, m.color.a = 0.9, 0.3, 0.1, 0.8
        markers.append(m)
        return m

    for s in world.spheres:
        marker(Marker.SPHERE, s.center, [2 * s.radius] * 3)
    for c in world.cylinders:
        top, bottom = max(c.top, -1e3), min(c.bottom, 1e3)  # draw unbounded cylinders 2 km tall
        marker(Marker.CYLINDER, (*c.center, 0.5 * (top + bottom)), (2 * c.radius, 2 * c.radius, bottom - top))
    for b in world.boxes:
        marker(Marker.CUBE, [(lo + up) / 2 for lo, up in zip(b.lower, b.upper, strict=True)],
               [up - lo for lo, up in zip(b.lower, b.upper, strict=True)])
    return MarkerArray(markers=markers)


# the node's parameters: (dataclass, name prefix), declared in this order; configure() builds the node's
# core from them -- auv-launch runs both before it starts the node
PARAMETER_GROUPS = ((SonarSettings, ""), (WorldParameters, ""))


def configure(settings: SonarSettings, world: WorldParameters) -> tuple[Sonar, ObstacleWorld]:
    """The sonar and its world from the node's parameters (no rclpy); ConfigurationError when they do not fit."""
    try:
        return Sonar(settings), world.world()
    except ValueError as exc:
        raise ConfigurationError(str(exc)) from None


class SonarNode(Node):
    """rclpy wrapper around :class:`auv_sonar.sonar.Sonar`."""

    def __init__(self) -> None:
        super().__init__("sonar")
        settings, world = parameters = declare_dataclasses(self, *PARAMETER_GROUPS)
        self.sonar, self.world = configure(*parameters)
        self.schedule = ScanSchedule(round(settings.scan_period * NANOSECONDS))
        self.scan_pub = self.create_publisher(LaserScan, interface.SONAR, qos.LOCKSTEP)
        self.marker_pub = self.create_publisher(MarkerArray, interface.OBSTACLES, qos.LATCHED)
        self.diag_pub = self.create_publisher(DiagnosticArray, interface.DIAGNOSTICS, qos.DIAGNOSTICS)
        self.create_subscription(Odometry, interface.ODOMETRY, self.on_odometry, qos.LOCKSTEP)
        self.marker_pub.publish(obstacle_markers(self.world))
        self.scans = 0
        self.rejected_odometry = 0
        self.scan_time_ms = 0.0
        self.get_logger().info(f"sonar ready: {settings.beams} beams over {settings.field_of_view:.3f} rad, "
                               f"{settings.range_max:g} m, every {settings.scan_period:g} s; "
                               f"{len(self.world)} obstacle(s)")

    def on_odometry(self, msg: Odometry) -> None:
        t_ns = ns_from_stamp(msg.header.stamp)
        try:
            north, east, depth, _, yaw, *_ = state_from_odometry(msg)
        except MessageError as exc:
            self.rejected_odometry += 1
            self.get_logger().warn(f"ignored odometry at t = {t_ns / NANOSECONDS:.2f} s: {exc}",
                                   throttle_duration_sec=1.0)
            self.publish_diagnostics(t_ns)
            return
        if not self.schedule.due(t_ns):
            return
        started = time.perf_counter()
        ranges = self.sonar.scan(self.world, north, east, depth, yaw)
        s = self.sonar.settings
        self.scan_pub.publish(laser_scan_message(ranges, t_ns, s.beam_spacing, s.range_min, s.range_max,
                                                 s.scan_period))
        self.scan_time_ms = (time.perf_counter() - started) * 1e3
        self.scans += 1
        self.publish_diagnostics(t_ns)

    def publish_diagnostics(self, t_ns: int) -> None:
        level = DiagnosticStatus.WARN if self.rejected_odometry else DiagnosticStatus.OK
        self.diag_pub.publish(diagnostics_message(t_ns, interface.SONAR_STATUS, "scanning", [
            ("scans", self.scans),
            ("rejected_odometry", self.rejected_odometry),
            ("obstacles", len(self.world)),
            ("scan_time_ms", self.scan_time_ms),
        ], level))


def main() -> None:
    main_for("sonar", SonarNode)


if __name__ == "__main__":
    main()
