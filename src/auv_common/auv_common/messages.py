"""Conversions between the standard messages of docs/design.md §10 and plain numbers, defined once.

Odometry <-> (position, pitch, yaw, body velocities), JointState <-> actuator values, stamps <-> integer
nanoseconds, and the DiagnosticArray that every node publishes.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry, Path
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, LaserScan
from visualization_msgs.msg import Marker, MarkerArray

from auv_common.geometry import pitch_yaw_from_quaternion, quaternion_from_pitch_yaw
from auv_common.interface import (
    ACTUATOR_JOINTS,
    ATTITUDE_REFERENCE_JOINTS,
    BODY_FRAME,
    HEARTBEAT_PREFIX,
    NANOSECONDS,
    PROPELLER,
    RUDDER,
    SONAR_FRAME,
    STERN_PLANE,
    WORLD_FRAME,
)


class MessageError(ValueError):
    """A message that cannot be used: non-finite values, missing fields, wrong names."""


def stamp_from_ns(t_ns: int) -> Time:
    return Time(sec=t_ns // NANOSECONDS, nanosec=t_ns % NANOSECONDS)


def ns_from_stamp(stamp: Time) -> int:
    return stamp.sec * NANOSECONDS + stamp.nanosec


def clock_message(t_ns: int) -> Clock:
    return Clock(clock=stamp_from_ns(t_ns))


def odometry_message(x: Sequence[float], t_ns: int) -> Odometry:
    """Odometry from the plant state [ξ, η, ζ, θ, ψ, u, v, w, q, r]: pose in world_ned, twist in base_link_frd."""
    msg = Odometry()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.header.frame_id = WORLD_FRAME
    msg.child_frame_id = BODY_FRAME
    north, east, down, pitch, yaw, surge, sway, heave, pitch_rate, yaw_rate = (float(v) for v in x)
    position = msg.pose.pose.position
    position.x, position.y, position.z = north, east, down
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = quaternion_from_pitch_yaw(pitch, yaw)
    linear, angular = msg.twist.twist.linear, msg.twist.twist.angular
    linear.x, linear.y, linear.z = surge, sway, heave
    angular.x, angular.y, angular.z = 0.0, pitch_rate, yaw_rate
    return msg


def state_from_odometry(msg: Odometry) -> tuple[float, ...]:
    """[ξ, η, ζ, θ, ψ, u, v, w, q, r] from Odometry; MessageError if any value is not finite."""
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    raw = (p.x, p.y, p.z, o.x, o.y, o.z, o.w, lin.x, lin.y, lin.z, ang.y, ang.z)
    if not all(math.isfinite(value) for value in raw):
        raise MessageError("odometry holds a non-finite value")
    norm = math.sqrt(o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w)
    if norm < 1e-6:
        raise MessageError("odometry orientation is not a rotation (zero quaternion)")
    pitch, yaw = pitch_yaw_from_quaternion(o.x / norm, o.y / norm, o.z / norm, o.w / norm)
    return (p.x, p.y, p.z, pitch, yaw, lin.x, lin.y, lin.z, ang.y, ang.z)


def joint_state_message(
    propeller_speed: float, stern_plane: float, rudder: float, t_ns: int, effort: Sequence[float] = (0.0, 0.0, 0.0)
) -> JointState:
    """/auv/actuators: velocity[0] = n_p (rad/s), position[1] = δ_s, position[2] = δ_r (rad).

    ``effort`` is filled (thrust N, fin moments N·m) rather than left empty: an empty trailing float64
    sequence carries Fast-CDR padding that some bag readers reject (docs/design.md §13).
    """
    msg = JointState()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.name = list(ACTUATOR_JOINTS)
    msg.position = [0.0, float(stern_plane), float(rudder)]
    msg.velocity = [float(propeller_speed), 0.0, 0.0]
    msg.effort = [float(value) for value in effort]
    return msg


def actuators_from_joint_state(msg: JointState) -> tuple[float, float, float]:
    """(n_p, δ_s, δ_r) from /auv/actuators, looked up by joint name; MessageError when malformed."""
    try:
        index = {name: i for i, name in enumerate(msg.name)}
        values = (msg.velocity[index[PROPELLER]], msg.position[index[STERN_PLANE]], msg.position[index[RUDDER]])
    except (KeyError, IndexError) as exc:
        raise MessageError(f"actuator command lacks {exc} (needs joints {', '.join(ACTUATOR_JOINTS)})") from None
    if not all(math.isfinite(value) for value in values):
        raise MessageError(f"actuator command holds a non-finite value {values}")
    return values


def diagnostics_message(
    t_ns: int, name: str, message: str, values: Iterable[tuple[str, object]], level: bytes = DiagnosticStatus.OK
) -> DiagnosticArray:
    """A DiagnosticArray with one status, its values as strings (floats with repr precision)."""
    status = DiagnosticStatus(level=level, name=name, message=message, hardware_id="auv")
    status.values = [KeyValue(key=key, value=repr(value) if isinstance(value, float) else str(value))
                     for key, value in values]
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = stamp_from_ns(t_ns)
    return msg


def heartbeat_message(node_name: str, t_ns: int, values: Iterable[tuple[str, object]] = ()) -> DiagnosticArray:
    """The liveness status of node ``node_name`` on interface.HEARTBEAT, stamped with its wall clock; ``values``:
    how far it has answered the loop and the state the launcher follows (the node's port says which)."""
    return diagnostics_message(t_ns, HEARTBEAT_PREFIX + node_name, "alive", values)


def laser_scan_message(ranges: Sequence[float], t_ns: int, angle_increment: float, range_min: float,
                       range_max: float, scan_period: float, frame: str = SONAR_FRAME) -> LaserScan:
    """/auv/sonar: the fan symmetric about the bow in ``frame`` -- sonar_frd (the body levelled) for a level fan,
    base_link_frd for one fixed to the hull, which pitches with it -- +inf for no return (REP 117).

    ``intensities`` carries 1.0 for a return and 0.0 for none, so that the message has no empty
    trailing sequence.
    """
    msg = LaserScan()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.header.frame_id = frame
    half = 0.5 * angle_increment * (len(ranges) - 1)
    msg.angle_min, msg.angle_max, msg.angle_increment = -half, half, angle_increment
    msg.time_increment = 0.0
    msg.scan_time = scan_period
    msg.range_min, msg.range_max = range_min, range_max
    msg.ranges = [float(r) for r in ranges]
    msg.intensities = [1.0 if math.isfinite(r) else 0.0 for r in msg.ranges]
    return msg


MIN_SCAN_TIME, MAX_SCAN_TIME = 1e-3, 60.0  # s: the scan periods a sonar scan may announce


def ranges_from_laser_scan(msg: LaserScan) -> tuple[list[float], float, float, float, bool]:
    """(ranges, angle_min, angle_increment, scan_time, pitched): ``pitched`` when the fan is the body's
    (frame base_link_frd: it pitches with the hull), not the body levelled. MessageError for a NaN range (±inf are
    valid, REP 117),
    non-finite angles or a scan_time outside [MIN_SCAN_TIME, MAX_SCAN_TIME] (the guidance schedules its
    waits for scans by it: an absurd period would make it stop waiting, or wait on every step)."""
    if any(math.isnan(r) for r in msg.ranges):
        raise MessageError("sonar scan holds a NaN range")
    if not (math.isfinite(msg.angle_min) and math.isfinite(msg.angle_increment)):
        raise MessageError(f"sonar scan angles are not finite ({msg.angle_min}, {msg.angle_increment})")
    if not (MIN_SCAN_TIME <= msg.scan_time <= MAX_SCAN_TIME):  # also NaN
        raise MessageError(f"sonar scan_time {msg.scan_time} is not a period in "
                           f"[{MIN_SCAN_TIME:g}, {MAX_SCAN_TIME:g}] s")
    return list(msg.ranges), msg.angle_min, msg.angle_increment, msg.scan_time, msg.header.frame_id == BODY_FRAME


def setpoint_message(surge: float, pitch_rate: float, yaw_rate: float, pitch_rate_rate: float,
                     yaw_rate_rate: float, t_ns: int) -> TwistStamped:
    """/auv/setpoint: linear.x = u_d, angular.y = q_d, angular.z = r_d (docs/design.md §10).

    linear.y and linear.z carry the setpoint's rate of change q_d', r_d' (rad/s²), the v_d' of the SMC:
    from the MPC plan, (u_{k+1|k} − u_{k|k}) / T, or the analytic derivative of the LOS law (14).
    """
    msg = TwistStamped()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.header.frame_id = BODY_FRAME
    msg.twist.linear.x, msg.twist.linear.y, msg.twist.linear.z = float(surge), float(pitch_rate_rate), \
        float(yaw_rate_rate)
    msg.twist.angular.y, msg.twist.angular.z = float(pitch_rate), float(yaw_rate)
    return msg


def setpoint_from_message(msg: TwistStamped) -> tuple[float, float, float, float, float]:
    """(u_d, q_d, r_d, q_d', r_d'); MessageError if any is not finite."""
    t = msg.twist
    values = (t.linear.x, t.angular.y, t.angular.z, t.linear.y, t.linear.z)
    if not all(math.isfinite(v) for v in values):
        raise MessageError(f"setpoint holds a non-finite value {values}")
    return values


def path_error_message(along: float, cross: float, vertical: float, pitch: float, yaw: float, t_ns: int,
                       frame_id: str) -> PoseStamped:
    """/auv/path_error: (x_e, y_e, z_e) and the orientation from (θ_e, ψ_e) in the active leg's frame."""
    msg = PoseStamped()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = float(along), float(cross), float(vertical)
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = quaternion_from_pitch_yaw(float(pitch), float(yaw))
    return msg


def avoidance_message(cross_offset: float, vertical_offset: float, t_ns: int, frame_id: str) -> PointStamped:
    """/auv/avoidance: the obstacle penalty (0, y_ed, z_ed) in the active leg's frame."""
    msg = PointStamped()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.header.frame_id = frame_id
    msg.point.y, msg.point.z = float(cross_offset), float(vertical_offset)
    return msg


def attitude_reference_message(pitch_reference: float, yaw_reference: float, pitch_reference_rate: float,
                               yaw_reference_rate: float, path_pitch: float, path_yaw: float,
                               t_ns: int) -> JointState:
    """/auv/attitude_reference (LOS + PID): joints [pitch_error, yaw_error, path_pitch, path_yaw].

    position = [θ_ed, ψ_ed, θ_F, ψ_F] (rad), velocity = [θ_ed', ψ_ed', 0, 0] (rad/s); effort is zeros
    (filled, see joint_state_message).
    """
    msg = JointState()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.name = list(ATTITUDE_REFERENCE_JOINTS)
    msg.position = [float(pitch_reference), float(yaw_reference), float(path_pitch), float(path_yaw)]
    msg.velocity = [float(pitch_reference_rate), float(yaw_reference_rate), 0.0, 0.0]
    msg.effort = [0.0, 0.0, 0.0, 0.0]
    return msg


def attitude_reference_from_message(msg: JointState) -> tuple[float, float, float, float, float, float]:
    """(θ_ed, ψ_ed, θ_ed', ψ_ed', θ_F, ψ_F); MessageError when malformed or non-finite."""
    try:
        index = {name: i for i, name in enumerate(msg.name)}
        pitch_i, yaw_i = index[ATTITUDE_REFERENCE_JOINTS[0]], index[ATTITUDE_REFERENCE_JOINTS[1]]
        values = (msg.position[pitch_i], msg.position[yaw_i], msg.velocity[pitch_i], msg.velocity[yaw_i],
                  msg.position[index[ATTITUDE_REFERENCE_JOINTS[2]]], msg.position[index[ATTITUDE_REFERENCE_JOINTS[3]]])
    except (KeyError, IndexError) as exc:
        raise MessageError(f"attitude reference lacks {exc}") from None
    if not all(math.isfinite(v) for v in values):
        raise MessageError(f"attitude reference holds a non-finite value {values}")
    return values


def path_message(waypoints: Sequence[Sequence[float]], t_ns: int) -> Path:
    """/auv/path: the waypoints as poses in world_ned."""
    msg = Path()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.header.frame_id = WORLD_FRAME
    for north, east, down in waypoints:
        pose = PoseStamped()
        pose.header = msg.header
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = float(north), float(east), float(down)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


def current_message(velocity: Sequence[float], t_ns: int) -> Vector3Stamped:
    """/auv/current: the water's velocity over ground (m/s) in world_ned at ``t_ns``, the truth the simulator
    integrates with (docs/design.md §2, §10)."""
    msg = Vector3Stamped()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.header.frame_id = WORLD_FRAME
    msg.vector.x, msg.vector.y, msg.vector.z = (float(v) for v in velocity)
    return msg


def contact_marker(obstacle: int, point: Sequence[float], hull_diameter: float, text: str, t_ns: int) -> Marker:
    """/auv/contact: a red sphere of the hull's diameter at the hull point deepest inside obstacle
    ``obstacle`` (its 1-based number, the marker's id), in world_ned, stamped with the step, ``text`` the
    one-line description."""
    m = Marker(type=Marker.SPHERE, action=Marker.ADD, id=int(obstacle), ns="contact", text=text)
    m.header.stamp = stamp_from_ns(t_ns)
    m.header.frame_id = WORLD_FRAME
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in point)
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = float(hull_diameter)
    m.color.r, m.color.g, m.color.b, m.color.a = 1.0, 0.0, 0.0, 1.0
    return m


def obstacle_markers(world, t_ns: int = 0) -> MarkerArray:
    """/auv/obstacles: an auv_model.world.ObstacleWorld's spheres, cylinders and boxes as markers in world_ned
    (a viewer in ENU needs docs/design.md §10's rotation), stamped ``t_ns``: where the obstacles stand then. In
    the order of the obstacles' numbers, each marker's id its obstacle's number (the scenario file's order, as
    the contact marker's)."""
    markers = []

    def marker(shape: int, position, scale) -> Marker:
        m = Marker(type=shape, action=Marker.ADD, id=len(markers) + 1, ns="obstacles")
        m.header.frame_id = WORLD_FRAME
        m.header.stamp = stamp_from_ns(t_ns)
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in position)
        m.pose.orientation.w = 1.0
        m.scale.x, m.scale.y, m.scale.z = (float(v) for v in scale)
        m.color.r, m.color.g, m.color.b, m.color.a = 0.9, 0.3, 0.1, 0.8
        markers.append(m)
        return m

    shapes = {"sphere": Marker.SPHERE, "cylinder": Marker.CYLINDER, "cube": Marker.CUBE}
    for kind, centre, size in world.outlines():
        marker(shapes[kind], centre, size)
    return MarkerArray(markers=markers)
