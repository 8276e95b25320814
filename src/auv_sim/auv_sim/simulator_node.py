"""The ``simulator`` node: owns simulation time and steps the REMUS 100 plant (docs/design.md §10).

The rules -- lockstep or real time, the start, rejected and stale commands, the timeouts, contact -- are
:class:`~auv_sim.simulator_port.SimulatorPort`'s; this node converts messages and drives it. Exit codes:
0 at ``max_time``, 1 when a command or the graph does not come in time, 3 on a collision with
``contact_action: stop``; the last messages are acknowledged before the node ends.
"""

from __future__ import annotations

import time

from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty

from auv_common import interface, qos, wire
from auv_common.node_main import EXIT_COLLISION, EXIT_OK, PortNode, end_node, main_for
from auv_common.parameters import declare_dataclasses
from auv_common.port import Stop
from auv_sim.simulator_port import (  # noqa: F401 (PARAMETER_GROUPS, configure: the node's interface)
    CONTACT_ACTIONS,
    PARAMETER_GROUPS,
    GraphCounts,
    LoopSettings,
    SimulatorPort,
    configure,
)

# s (wall): at the end, how long the last messages may take to be acknowledged by every reader, all publishers
# together. A reliable reader acknowledges in answer to its writer's heartbeat, which Fast DDS sends every 3 s
# by default (auv-launch gives its nodes 0.1 s: auv_bringup.dds_profile); a reader that lost
# a message gets it again only then. With 2 s, a recorder behind the graph could lose the end of a run.
FINAL_ACK_TIMEOUT = 10.0


class SimulatorNode(PortNode):
    """rclpy wrapper around :class:`~auv_sim.simulator_port.SimulatorPort`."""

    def __init__(self) -> None:
        super().__init__("simulator")
        loop, settings, _, hull, _ = parameters = declare_dataclasses(self, *PARAMETER_GROUPS)
        self.port = SimulatorPort(loop, configure(*parameters), hull, time.monotonic())
        self.port.simulation.warm_up()

        self.clock_pub = self.port_publisher(interface.CLOCK, qos.CLOCK)
        self.odom_pub = self.port_publisher(interface.ODOMETRY, qos.LOCKSTEP)
        self.diag_pub = self.port_publisher(interface.DIAGNOSTICS, qos.DIAGNOSTICS)
        self.contact_pub = self.port_publisher(interface.CONTACT, qos.TOPIC_QOS[interface.CONTACT])
        self.current_pub = self.port_publisher(interface.CURRENT, qos.TOPIC_QOS[interface.CURRENT])
        self.command_sub = self.create_subscription(JointState, interface.ACTUATORS, self.on_command, qos.LOCKSTEP)
        if loop.wait_for_start:
            self.create_subscription(Empty, interface.START, lambda _: self.port.on_start(), qos.LATCHED)
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.05, self.on_watchdog, clock=wall)
        self.pace_timer = None
        if self.port.realtime:
            self.pace_timer = self.create_timer(settings.step_period / loop.realtime_rate,
                                                lambda: self.carry_out(self.port.on_pace(time.monotonic())), clock=wall,
                                                autostart=False)
        mode = f"real time × {loop.realtime_rate:g}" if self.pace_timer else "lockstep"
        self.get_logger().info(f"REMUS 100 simulator ready ({mode}, step {settings.step_period:g} s)")

    @property
    def simulation(self):
        return self.port.simulation

    def on_command(self, msg: JointState) -> None:
        t_ns, command = wire.port_input(interface.ACTUATORS, msg)
        self.carry_out(self.port.on_command(t_ns, command, time.monotonic()))

    def on_watchdog(self) -> None:
        was_started = self.port.started
        # matched endpoints, not just discovered ones: a reliable writer that has matched its readers
        # delivers every message, so the first odometry cannot be lost
        graph = GraphCounts(self.odom_pub.get_subscription_count(), self.clock_pub.get_subscription_count(),
                            self.command_sub.get_publisher_count())
        self.carry_out(self.port.on_watchdog(time.monotonic(), graph))
        if self.port.started and not was_started and self.pace_timer is not None:
            self.pace_timer.reset()

    def stop(self, action: Stop) -> None:
        """End the node; at max-time or on a collision once the last messages are acknowledged (the run's last
        state and its contact must not be lost with the process). A failure ends it at once."""
        self.beat_final()  # the last step and the contacts, for the launcher
        if action.code in (EXIT_OK, EXIT_COLLISION):
            deadline = time.monotonic() + FINAL_ACK_TIMEOUT
            final = (self.clock_pub, self.odom_pub, self.diag_pub, self.contact_pub,
                     getattr(self, "heartbeat_publisher", self.diag_pub))
            unacknowledged = [publisher.topic_name for publisher in final
                              if not publisher.wait_for_all_acked(
                                  Duration(seconds=max(0.0, deadline - time.monotonic())))]
            if unacknowledged:
                self.get_logger().warning(
                    f"the last messages on {', '.join(unacknowledged)} were not acknowledged by every reader "
                    f"within {FINAL_ACK_TIMEOUT:g} s: a recording may lack the end of the run")
        end_node(self, action.code, action.text)


def main() -> None:
    main_for("simulator", SimulatorNode)


if __name__ == "__main__":
    main()
