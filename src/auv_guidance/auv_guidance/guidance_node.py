"""The ``guidance`` node: waypoints, LOS or MPC kinematic law, real-time obstacle penalty (docs/design.md §3–§5).

Event-driven on /auv/odom: every odometry whose stamp falls on the guidance period T (0.1 s, every
fifth 0.02 s step) is a guidance step. When a sonar scan is due at that step (the sonar scans at 0, 0.5,
1.0 s …; the period is read from the scans' ``scan_time``), the step waits for the scan, so lockstep
runs are deterministic; steps that come while one waits queue behind it and are answered in order (up to
MAX_PENDING_STEPS of them: a replay faster than real time sends odometry ahead of its scans). Each step
publishes /auv/setpoint stamped with the odometry's time, plus /auv/path_error, /auv/avoidance,
/diagnostics and, for the LOS law, /auv/attitude_reference (the PID baseline's input). When the last
waypoint is accepted it announces "mission complete" on /diagnostics and stops commanding.

The rules -- the period, the waits for scans and their queue, rejected inputs, the scan timeout, what a
step emits -- are :class:`~auv_guidance.guidance_port.GuidancePort`'s; this node converts messages and
drives it.
"""

from __future__ import annotations

import time

from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import LaserScan

from auv_common import interface, qos, wire
from auv_common.node_main import PortNode, main_for
from auv_common.parameters import declare_dataclasses
from auv_guidance.guidance import Guidance
from auv_guidance.guidance_port import (  # noqa: F401 (re-exported: the node's interface)
    MAX_PENDING_STEPS,
    PARAMETER_GROUPS,
    GuidancePort,
    SonarInput,
    configure,
)
from auv_guidance.mpc import BoxQpSolver

WATCHDOG_PERIOD = 0.1  # s (wall): how often the scan timeout is checked


class GuidanceNode(PortNode):
    """rclpy wrapper around :class:`~auv_guidance.guidance_port.GuidancePort`."""

    def __init__(self, solver: BoxQpSolver | None = None) -> None:
        super().__init__("guidance")
        parameters = declare_dataclasses(self, *PARAMETER_GROUPS)
        inputs, settings = parameters[:2]
        self.port = GuidancePort(*parameters, now=time.monotonic(), solver=solver)
        self.port.guidance.warm_up()

        self.port_publisher(interface.SETPOINT, qos.LOCKSTEP)
        self.port_publisher(interface.PATH_ERROR, qos.LOCKSTEP)
        self.port_publisher(interface.AVOIDANCE, qos.LOCKSTEP)
        self.port_publisher(interface.ATTITUDE_REFERENCE, qos.LOCKSTEP)
        self.port_publisher(interface.DIAGNOSTICS, qos.DIAGNOSTICS)
        self.port_publisher(interface.PATH, qos.LATCHED)
        self.create_subscription(Odometry, interface.ODOMETRY, self.on_odometry, qos.LOCKSTEP)
        if self.port.uses_sonar:
            self.create_subscription(LaserScan, interface.SONAR, self.on_scan, qos.LOCKSTEP)
        self.create_timer(WATCHDOG_PERIOD, self.on_watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.carry_out(self.port.initial())
        self.get_logger().info(f"guidance ready: {settings.method.upper()}, {len(self.guidance.path.legs)} legs, "
                               f"T = {settings.period:g} s, sonar {'on' if inputs.use_sonar else 'off'}")

    @property
    def guidance(self) -> Guidance:
        return self.port.guidance

    def on_odometry(self, msg: Odometry) -> None:
        t_ns, state = wire.port_input(interface.ODOMETRY, msg)
        self.carry_out(self.port.on_odometry(t_ns, state, time.monotonic()))

    def on_scan(self, msg: LaserScan) -> None:
        t_ns, scan = wire.port_input(interface.SONAR, msg)
        self.carry_out(self.port.on_scan(t_ns, scan, time.monotonic()))

    def on_watchdog(self) -> None:
        self.carry_out(self.port.on_watchdog(time.monotonic()))


def main() -> None:
    main_for("guidance", GuidanceNode)


if __name__ == "__main__":
    main()
