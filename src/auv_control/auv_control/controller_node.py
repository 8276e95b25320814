"""The ``controller`` node: the dynamics controller, SMC (docs/design.md §6) or the PID baseline (docs/design.md §7).

Event-driven on /auv/odom, in lockstep with the simulator: every odometry gets exactly one command on
/auv/actuators (JointState: velocity[0] = n_p, position[1] = δ_s, position[2] = δ_r; effort = thrust
k_p n_p|n_p| in N and the fin moments M_uuδs u²δ_s, N_uuδr u²δ_r in N·m), stamped with the odometry's
time, in the order the odometry came. The same command before saturation goes out on
/auv/actuators_commanded (same layout), so that saturation rates (docs/design.md §11) can be computed from a bag.

Waiting rule. Odometry stamped on a multiple of ``guidance_period`` (0.1 s) is a guidance step: the
guidance answers it, and the command waits for the /auv/setpoint stamped with that same time (and, for
the PID, the /auv/attitude_reference of that time), so that lockstep runs are deterministic. Setpoints
and references are buffered by stamp, so they may arrive before or after their odometry; the odometry
in between is answered at once with the setpoint held from the last guidance step.

Rejected inputs. A message holding a non-finite value -- odometry, setpoint or reference -- is rejected
(logged with a rate limit, counted on /diagnostics) and is as if it had not come: it is not answered, it
does not use up its stamp and it is not the guidance's answer to a step, so a corrupted or foreign message
can never stand in for the real one (the simulator never sends a non-finite state; a guidance that only
sends non-finite setpoints is a guidance that does not answer, which ``setpoint_timeout`` covers).

Safe command. If a due setpoint (or reference) has not come within ``setpoint_timeout`` wall-clock
seconds, that odometry is answered with the safe command — fins centred, propeller at the trim speed
for the held u_d, or stopped (n_p = 0) if no valid setpoint has come yet — and a warning on
/diagnostics. The node then keeps going: until the guidance is heard again it answers every odometry
at once with the safe command (no more waiting, so a real-time run survives a slow or finished
guidance), after which the laws resume with the newest setpoint. An off-step odometry before any
setpoint and a law result that is not finite get the safe command too; the laws' states never see a
rejected value.

Reference lag (``reference_lag``, SMC only, default true): (q_d, r_d) pass through the MPC's inner-loop
lag (15) before the SMC — docs/design.md §6's ``mpc_reference_lag``. The node cannot tell which law the guidance
runs, so the launcher sets it false for LOS+SMC; its time constants ``lag.*`` must be the MPC's T1, T2.
The SMC's gains are ``smc.*`` (``smc.conditional_integration`` adds anti-windup to (35)), the PID's
``pid.*``, the nominal vehicle ``vehicle.*`` (the simulator's defaults; never the uncertain plant).

/diagnostics, every ``diagnostics_period`` of simulation time and on events (a rejected input, a safe
command, a timeout): method, starting_up (docs/design.md §6 start-up rule), the counters of rejected inputs, safe
commands and timeouts, and how often each actuator saturated.

These rules are :class:`~auv_control.controller_port.ControllerPort`'s; this node converts messages
(:mod:`auv_common.wire`) and drives it, with the wall clock for ``setpoint_timeout``.
"""

from __future__ import annotations

import time

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import JointState

from auv_common import interface, qos, wire
from auv_common.node_main import PortNode, main_for
from auv_common.parameters import declare_dataclasses
from auv_control.controller_port import (  # noqa: F401 (GuidanceInput ... configure: the node's interface)
    PARAMETER_GROUPS,
    ControllerPort,
    GuidanceInput,
    StampedInput,
    configure,
)

WATCHDOG_PERIOD = 0.05  # s (wall): how often a guidance step waiting for its setpoint checks setpoint_timeout


class ControllerNode(PortNode):
    """rclpy wrapper around :class:`~auv_control.controller_port.ControllerPort`."""

    def __init__(self) -> None:
        super().__init__("controller")
        parameters = declare_dataclasses(self, *PARAMETER_GROUPS)
        self.port = port = ControllerPort(parameters[0], configure(*parameters))

        self.command_pub = self.port_publisher(interface.ACTUATORS, qos.LOCKSTEP)
        self.commanded_pub = self.port_publisher(interface.ACTUATORS_COMMANDED, qos.LOCKSTEP)
        self.diag_pub = self.port_publisher(interface.DIAGNOSTICS, qos.DIAGNOSTICS)
        self.create_subscription(Odometry, interface.ODOMETRY, self.on_odometry, qos.LOCKSTEP)
        self.create_subscription(TwistStamped, interface.SETPOINT, self.on_setpoint, qos.LOCKSTEP)
        if port.needs_attitude_reference:
            self.create_subscription(JointState, interface.ATTITUDE_REFERENCE, self.on_reference, qos.LOCKSTEP)
        self.create_timer(WATCHDOG_PERIOD, lambda: self.carry_out(self.port.on_watchdog(time.monotonic())),
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.carry_out(port.ready())

    def on_odometry(self, msg: Odometry) -> None:
        self.carry_out(self.port.on_odometry(*wire.port_input(interface.ODOMETRY, msg), time.monotonic()))

    def on_setpoint(self, msg: TwistStamped) -> None:
        self.carry_out(self.port.on_setpoint(*wire.port_input(interface.SETPOINT, msg), time.monotonic()))

    def on_reference(self, msg: JointState) -> None:
        self.carry_out(self.port.on_reference(*wire.port_input(interface.ATTITUDE_REFERENCE, msg),
                                              time.monotonic()))


def main() -> None:
    main_for("controller", ControllerNode)


if __name__ == "__main__":
    main()
