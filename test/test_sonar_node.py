"""The sonar as a real process: scans on the 0.5 s grid of the odometry stamps (docs/design.md §5, §10)."""

from __future__ import annotations

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from sensor_msgs.msg import LaserScan
from visualization_msgs.msg import MarkerArray

from auv_common import interface, qos
from auv_common.messages import ns_from_stamp, odometry_message
from auv_model.world import ObstacleWorld, Sphere
from auv_sonar.sonar import Sonar

from conftest import node_command, node_statuses

STEP_NS = 20_000_000
PAPER_OBSTACLES = ["sphere_centers:=[72.0, 0.0, 28.0, 136.0, 0.0, 28.0]", "sphere_radii:=[5.0, 5.0]"]


def test_sonar_answers_odometry_with_scans_on_the_grid_and_ignores_bad_odometry(processes, ros_node):
    sonar = processes.start(node_command("sonar", *PAPER_OBSTACLES))
    node = ros_node.node
    scans: list[LaserScan] = []
    diagnostics: list[DiagnosticArray] = []
    node.create_subscription(LaserScan, interface.SONAR, scans.append, qos.LOCKSTEP)
    node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS, node_statuses(diagnostics), qos.DIAGNOSTICS)
    odom = node.create_publisher(Odometry, interface.ODOMETRY, qos.LOCKSTEP)
    assert ros_node.spin_until(lambda: odom.get_subscription_count() >= 1, 20.0), processes.output(sonar)

    # a vehicle running north-east along leg 6 -> 7 towards obstacle 1, at 1 m/s, for 2.02 s
    poses = []
    for k in range(102):
        along = 3.8 + 0.02 * k
        x = [40.0 + along * math.sqrt(0.5), -30.0 + along * math.sqrt(0.5), 28.0, 0.0, math.pi / 4,
             1.0, 0.0, 0.0, 0.0, 0.0]
        poses.append(x)
        msg = odometry_message(x, k * STEP_NS)
        if k == 50:  # due for a scan, but holds NaN: ignored, counted; the next odometry scans instead
            msg.pose.pose.position.x = float("nan")
        odom.publish(msg)
        ros_node.spin_for(0.003)
    assert ros_node.spin_until(lambda: len(scans) >= 5, 10.0), f"{len(scans)} scans"
    ros_node.spin_for(0.3)

    stamps = [ns_from_stamp(s.header.stamp) for s in scans]
    assert stamps == [0, 25 * STEP_NS, 51 * STEP_NS, 75 * STEP_NS, 100 * STEP_NS]
    expected_sonar = Sonar()
    world = ObstacleWorld(spheres=(Sphere((72.0, 0.0, 28.0), 5.0), Sphere((136.0, 0.0, 28.0), 5.0)))
    for scan, t_ns in zip(scans, stamps, strict=True):
        assert scan.header.frame_id == interface.BODY_FRAME  # the fan is fixed to the hull (sonar.mount: body)
        assert len(scan.ranges) == 61
        # LaserScan carries float32
        assert scan.angle_min == np.float32(-math.pi / 2) and scan.angle_max == np.float32(math.pi / 2)
        assert scan.angle_increment == np.float32(math.radians(3.0))
        # params.yaml's range_min, which is the default (test_config.py), as float32
        assert scan.range_max == 100.0 and scan.range_min == np.float32(expected_sonar.settings.range_min)
        x = poses[t_ns // STEP_NS]
        expected = expected_sonar.scan(world, x[0], x[1], x[2], x[4]).astype(np.float32)
        assert np.array_equal(np.array(scan.ranges, dtype=np.float32), expected)
    assert np.isfinite(scans[0].ranges).sum() > 5  # obstacle 1 is in view

    assert ros_node.spin_until(lambda: any(
        kv.key == "rejected_odometry" and kv.value == "1" for d in diagnostics for kv in d.status[0].values), 5.0)
    assert sonar.poll() is None

    # a late joiner still gets the ground-truth obstacles (transient local)
    markers: list[MarkerArray] = []
    node.create_subscription(MarkerArray, interface.OBSTACLES, markers.append, qos.LATCHED)
    assert ros_node.spin_until(lambda: markers, 10.0)
    spheres = markers[0].markers
    assert [(m.pose.position.x, m.scale.x) for m in spheres] == [(72.0, 10.0), (136.0, 10.0)]
    assert all(m.header.frame_id == interface.WORLD_FRAME for m in spheres)
