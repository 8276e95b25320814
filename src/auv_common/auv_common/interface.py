"""The ROS interface contract of SPEC §10, in one place: topic names, frame ids, joint names, rates.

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
DIAGNOSTICS = "/diagnostics"

# frames (REP 103 suffixes: NED world, FRD body)
WORLD_FRAME = "world_ned"
BODY_FRAME = "base_link_frd"
SONAR_FRAME = "sonar_frd"

# /auv/actuators joint names and where each value lives in the JointState
PROPELLER = "propeller"      # velocity: n_p, rad/s
STERN_PLANE = "stern_plane"  # position: δ_s, rad
RUDDER = "rudder"            # position: δ_r, rad
ACTUATOR_JOINTS = (PROPELLER, STERN_PLANE, RUDDER)

NANOSECONDS = 1_000_000_000
