"""The sonar's rules through its port, without a process or rclpy (auv_sonar.sonar_port)."""

from __future__ import annotations

import math

from auv_common import interface
from auv_common.messages import MessageError
from auv_common.port import WARN, emitted
from auv_model.world import WorldParameters
from auv_sonar.sonar import SonarSettings
from auv_sonar.sonar_port import SonarPort

STEP_NS = 20_000_000
AHEAD = WorldParameters(sphere_centers=[20.0, 0.0, 0.0], sphere_radii=[3.0])  # 17 m ahead of the bow


def state(north: float = 0.0) -> tuple[float, ...]:
    return (north, 0.0, 0.0, 0.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0)


def test_the_obstacles_go_out_once_at_the_start_for_viewers():
    port = SonarPort(SonarSettings(), AHEAD)
    (obstacles,) = port.initial()
    assert obstacles.topic == interface.OBSTACLES and len(obstacles.payload) == 1


def test_a_scan_is_cast_from_the_odometrys_pose_and_stamped_with_it_only_when_one_is_due():
    settings = SonarSettings()
    port = SonarPort(settings, AHEAD)
    period_steps = round(settings.scan_period * 1e9) // STEP_NS
    scans = []
    for k in range(2 * period_steps + 1):
        scans += emitted(port.on_odometry(k * STEP_NS, state(0.03 * k), 0.0), interface.SONAR)
    assert [s.t_ns for s in scans] == [0, period_steps * STEP_NS, 2 * period_steps * STEP_NS]
    ranges = scans[0].payload[0]
    assert len(ranges) == settings.beams
    centre = ranges[settings.beams // 2]
    assert math.isclose(centre, 17.0, abs_tol=0.05)  # the bow beam meets the sphere's surface
    assert math.isclose(scans[1].payload[0][settings.beams // 2], 17.0 - 0.03 * period_steps, abs_tol=0.05)


def test_a_rejected_odometry_is_counted_on_diagnostics_and_casts_no_scan():
    port = SonarPort(SonarSettings(), AHEAD)
    actions = port.on_odometry(0, MessageError("odometry holds a non-finite value"), 0.0)
    assert emitted(actions, interface.SONAR) == []
    (status,) = [e.payload for e in emitted(actions, interface.DIAGNOSTICS)]
    assert status.level == WARN and dict(status.values)["rejected_odometry"] == 1
    # the scan due at t = 0 is still cast by the next valid odometry of that period
    assert emitted(port.on_odometry(STEP_NS, state(), 0.0), interface.SONAR)[0].t_ns == STEP_NS
