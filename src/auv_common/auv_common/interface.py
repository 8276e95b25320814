"""The ROS interface contract of docs/design.md §10, in one place: topic names, frame ids, joint names, rates.

Pure Python (no rclpy) so that cores, tools and tests can import it.
"""

from __future__ import annotations

# topics
CLOCK = "/clock"
ODOMETRY = "/auv/odom"
SONAR = "/auv/sonar"
OBSTACLES = "/auv/obstacles"
PATH = "/auv/path"
SETPOINT = "/auv/setpoint"
PATH_ERROR = "/auv/path_error"
AVOIDANCE = "/auv/avoidance"
ACTUATORS = "/auv/actuators"
ACTUATORS_COMMANDED = "/auv/actuators_commanded"  # the same command before saturation (JointState, same layout)
ATTITUDE_REFERENCE = "/auv/attitude_reference"  # LOS references for the PID baseline (JointState)
DIAGNOSTICS = "/diagnostics"
CONTACT = "/auv/contact"  # visualization_msgs/Marker from the simulator when the hull touches an obstacle
CURRENT = "/auv/current"  # geometry_msgs/Vector3Stamped from the simulator: the water's velocity (world_ned)
START = "/auv/start"  # std_msgs/Empty from the launcher (transient local): the graph is wired, time may start
# Liveness (docs/design.md §10): every node publishes, on its wall clock, a DiagnosticArray on its own topic with
# one status named HEARTBEAT_PREFIX + its node name, whatever the loop is doing, carrying how far the node has
# answered the loop (HEARTBEAT_ANSWERED) and the state the launcher follows; a node that is stopped, hung or
# busy in one callback falls silent. Its own topic and writer: the per-step /diagnostics cannot crowd it out.
HEARTBEAT = "/auv/heartbeat"

HEARTBEAT_PREFIX = "heartbeat/"
HEARTBEAT_ANSWERED = "answered_ns"  # the stamp (ns of simulation time) of the last step the node answered; -1: none
# The simulator's /diagnostics status on each contact (values contacts, obstacle, time, penetration).
CONTACT_STATUS = "auv_sim/contact"
# Each node's own /diagnostics status: its state, counters and the values a report needs from the run.
SIMULATOR_STATUS = "auv_sim/simulator"
SONAR_STATUS = "auv_sonar/sonar"
GUIDANCE_STATUS = "auv_guidance/guidance"
CONTROLLER_STATUS = "auv_control/controller"
RECORDER_STATUS = "auv_bringup/recorder"
MISSION_COMPLETE = "mission complete"  # the guidance's status message once the last waypoint is accepted
HEARTBEAT_PERIOD = 0.5  # s (wall)
# the environment variable in which auv-launch gives the processes it starts its own pid: they end with it
LAUNCHER_PID = "AUV_LAUNCHER_PID"
# the environment variable in which auv-launch gives the processes it starts the run's own token, which their
# heartbeats carry (HEARTBEAT_LAUNCH): a node of the same name from another run on the same ROS domain -- another
# launcher's, one started by hand -- is told from the run's own by it (docs/design.md §10, "One graph to a domain")
LAUNCH_ID = "AUV_LAUNCH_ID"
HEARTBEAT_LAUNCH = "launch"

# What the recorder records, topic -> message type ("pkg/msg/Type", the bag's schema name): docs/design.md §10's
# topics plus the LOS references and the unsaturated command, which the report needs.
RECORDED_TOPICS = {
    CLOCK: "rosgraph_msgs/msg/Clock",
    ODOMETRY: "nav_msgs/msg/Odometry",
    SONAR: "sensor_msgs/msg/LaserScan",
    OBSTACLES: "visualization_msgs/msg/MarkerArray",
    PATH: "nav_msgs/msg/Path",
    SETPOINT: "geometry_msgs/msg/TwistStamped",
    PATH_ERROR: "geometry_msgs/msg/PoseStamped",
    AVOIDANCE: "geometry_msgs/msg/PointStamped",
    ACTUATORS: "sensor_msgs/msg/JointState",
    ACTUATORS_COMMANDED: "sensor_msgs/msg/JointState",
    ATTITUDE_REFERENCE: "sensor_msgs/msg/JointState",
    DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    CONTACT: "visualization_msgs/msg/Marker",
    CURRENT: "geometry_msgs/msg/Vector3Stamped",
    HEARTBEAT: "diagnostic_msgs/msg/DiagnosticArray",
}

# frames (REP 103 suffixes: NED world, FRD body)
WORLD_FRAME = "world_ned"
BODY_FRAME = "base_link_frd"
SONAR_FRAME = "sonar_frd"
LEG_FRAME_PREFIX = "leg_"  # the path frame {F} of leg k is "leg_<k>" (k 1-based; docs/design.md §1)


def leg_frame(leg: int) -> str:
    """The frame id of leg ``leg``'s path frame."""
    return f"{LEG_FRAME_PREFIX}{leg}"


def leg_of_frame(frame_id: str) -> int | None:
    """The leg whose path frame ``frame_id`` is; None if it is not a leg's."""
    number = frame_id.removeprefix(LEG_FRAME_PREFIX)
    return int(number) if frame_id.startswith(LEG_FRAME_PREFIX) and number.isdigit() else None

# /auv/actuators joint names and where each value lives in the JointState
PROPELLER = "propeller"      # velocity: n_p, rad/s
STERN_PLANE = "stern_plane"  # position: δ_s, rad
RUDDER = "rudder"            # position: δ_r, rad
ACTUATOR_JOINTS = (PROPELLER, STERN_PLANE, RUDDER)

# /auv/attitude_reference joint names: position = reference angle, velocity = its rate (rad, rad/s)
PITCH_ERROR_REFERENCE = "pitch_error"  # θ_ed, θ_ed'
YAW_ERROR_REFERENCE = "yaw_error"      # ψ_ed, ψ_ed'
PATH_PITCH = "path_pitch"              # θ_F of the active leg
PATH_YAW = "path_yaw"                  # ψ_F of the active leg
ATTITUDE_REFERENCE_JOINTS = (PITCH_ERROR_REFERENCE, YAW_ERROR_REFERENCE, PATH_PITCH, PATH_YAW)

NANOSECONDS = 1_000_000_000
