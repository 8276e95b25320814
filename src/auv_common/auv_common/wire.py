"""Port actions to messages and messages to port inputs: the one table every runtime uses (docs/design.md §10).

:func:`message` turns an :class:`~auv_common.port.Emit` into the topic's ROS message, and :func:`port_input`
turns a received message into what the subscribing port's handler takes: ``(t_ns, value)``, the value
being a :class:`~auv_common.messages.MessageError` when the message is rejected. The payload of each
topic's Emit:

========================  ==================================================================
topic                     payload
========================  ==================================================================
/clock                    None
/auv/odom                 the state [ξ, η, ζ, θ, ψ, u, v, w, q, r]
/diagnostics              :class:`~auv_common.port.Status`
/auv/contact              (obstacle number, point, hull diameter, text)
/auv/actuators(_commanded)  (n_p, δ_s, δ_r, efforts)
/auv/sonar                (ranges, angle_increment, range_min, range_max, scan_period)
/auv/obstacles            the auv_model.world.ObstacleWorld (a viewer's, read by no port)
/auv/path                 the waypoints
/auv/setpoint             (u_d, q_d, r_d, q_d', r_d')
/auv/path_error           (x_e, y_e, z_e, θ_e, ψ_e, frame id)
/auv/avoidance            (y_ed, z_ed, frame id)
/auv/attitude_reference   (θ_ed, ψ_ed, θ_ed', ψ_ed', θ_F, ψ_F)
========================  ==================================================================
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, PoseStamped, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry, Path
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, LaserScan
from std_msgs.msg import Empty
from visualization_msgs.msg import Marker, MarkerArray

from auv_common import interface as i
from auv_common import messages as m
from auv_common.port import Emit, Status

MESSAGE_TYPES: dict[str, type] = {
    i.CLOCK: Clock, i.ODOMETRY: Odometry, i.DIAGNOSTICS: DiagnosticArray, i.CONTACT: Marker,
    i.ACTUATORS: JointState, i.ACTUATORS_COMMANDED: JointState, i.SONAR: LaserScan, i.OBSTACLES: MarkerArray,
    i.PATH: Path, i.SETPOINT: TwistStamped, i.PATH_ERROR: PoseStamped, i.AVOIDANCE: PointStamped,
    i.ATTITUDE_REFERENCE: JointState, i.START: Empty, i.CURRENT: Vector3Stamped,
}

_LEVELS = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR)


def _diagnostics(t_ns: int, status: Status) -> DiagnosticArray:
    return m.diagnostics_message(t_ns, status.name, status.message, status.values, _LEVELS[status.level])


def _actuators(t_ns: int, p: tuple) -> JointState:
    propeller_speed, stern_plane, rudder, efforts = p
    return m.joint_state_message(propeller_speed, stern_plane, rudder, t_ns, efforts)


def _sonar(t_ns: int, p: tuple) -> LaserScan:
    ranges, angle_increment, range_min, range_max, scan_period, frame = p
    return m.laser_scan_message(ranges, t_ns, angle_increment, range_min, range_max, scan_period, frame)


def _path_error(t_ns: int, p: tuple) -> PoseStamped:
    along, cross, vertical, pitch, yaw, frame = p
    return m.path_error_message(along, cross, vertical, pitch, yaw, t_ns, frame)


def _attitude_reference(t_ns: int, p: tuple) -> JointState:
    pitch_ref, yaw_ref, pitch_ref_rate, yaw_ref_rate, path_pitch, path_yaw = p
    return m.attitude_reference_message(pitch_ref, yaw_ref, pitch_ref_rate, yaw_ref_rate, path_pitch, path_yaw,
                                        t_ns)


_ENCODERS: dict[str, Callable[[int, Any], Any]] = {
    i.CLOCK: lambda t_ns, _: m.clock_message(t_ns),
    i.ODOMETRY: lambda t_ns, state: m.odometry_message(state, t_ns),
    i.DIAGNOSTICS: _diagnostics,
    i.CONTACT: lambda t_ns, p: m.contact_marker(p[0], p[1], p[2], p[3], t_ns),
    i.ACTUATORS: _actuators,
    i.ACTUATORS_COMMANDED: _actuators,
    i.SONAR: _sonar,
    i.OBSTACLES: lambda t_ns, world: m.obstacle_markers(world, t_ns),
    i.PATH: lambda t_ns, waypoints: m.path_message(waypoints, t_ns),
    i.SETPOINT: lambda t_ns, p: m.setpoint_message(*p, t_ns),
    i.PATH_ERROR: _path_error,
    i.AVOIDANCE: lambda t_ns, p: m.avoidance_message(p[0], p[1], t_ns, p[2]),
    i.ATTITUDE_REFERENCE: _attitude_reference,
    i.CURRENT: lambda t_ns, velocity: m.current_message(velocity, t_ns),
}


def message(emit: Emit) -> Any:
    """The ROS message an Emit stands for."""
    return _ENCODERS[emit.topic](emit.t_ns, emit.payload)


def _decoded(convert: Callable[[Any], Any]) -> Callable[[Any], tuple[int, Any]]:
    def decode(msg: Any) -> tuple[int, Any]:
        t_ns = m.ns_from_stamp(msg.header.stamp)
        try:
            return t_ns, convert(msg)
        except m.MessageError as exc:
            return t_ns, exc
    return decode


_DECODERS: dict[str, Callable[[Any], tuple[int, Any]]] = {
    i.ODOMETRY: _decoded(m.state_from_odometry),
    i.ACTUATORS: _decoded(m.actuators_from_joint_state),
    i.SONAR: _decoded(m.ranges_from_laser_scan),
    i.SETPOINT: _decoded(m.setpoint_from_message),
    i.ATTITUDE_REFERENCE: _decoded(m.attitude_reference_from_message),
}


def port_input(topic: str, msg: Any) -> tuple[int, Any]:
    """(stamp in ns, the converted value or the MessageError that rejects it) of a message a port reads."""
    return _DECODERS[topic](msg)
