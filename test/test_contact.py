"""A collision is a failed mission: the hull capsule against the obstacles, in the core and through the
launcher (issue 12).

Hand cases use a vehicle at the origin heading north; REMUS 100's capsule is 1.33 m long, 0.191 m in
diameter, the nose 0.611 m ahead of the body origin, so the bow's surface is at x = +0.611 m and the
stern's at x = −0.719 m on the axis.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from auv_bringup.bag_reader import BagReader
from auv_bringup.direct import run_direct
from auv_bringup.scenario import parse_scenario
from auv_common import interface
from auv_model.hull import HullCapsule, HullSettings, forward_axis, hull_clearance
from auv_model.state import Actuators
from auv_model.world import Box, ObstacleWorld, Sphere, VerticalCylinder
from auv_sim.contact import ContactMonitor
from auv_sim.simulation import Simulation, SimulationSettings

from conftest import PAPER_RULE_SET, PARAMS_FILE, paper_rule
from test_graph import assert_bag_spans_its_mission, launch, node_counters

HULL = HullSettings()
BOW, STERN, RADIUS = 0.611, -(1.33 - 0.611), 0.191 / 2


def state(north=0.0, east=0.0, down=0.0, pitch=0.0, yaw=0.0) -> np.ndarray:
    return np.array([north, east, down, pitch, yaw, 0.0, 0.0, 0.0, 0.0, 0.0])


def axis_points(x: np.ndarray) -> np.ndarray:
    """The sampled points of the capsule's axis (world_ned) for the state [ξ, η, ζ, θ, ψ, ...]."""
    return x[:3] + HULL.axis_offsets()[:, None] * forward_axis(x[3], x[4])


# ---- the capsule ----------------------------------------------------------------------------------------

def test_the_capsule_spans_the_hull_from_nose_to_tail():
    offsets = HULL.axis_offsets()
    assert offsets[0] + HULL.radius == pytest.approx(BOW)
    assert offsets[-1] - HULL.radius == pytest.approx(STERN)
    assert np.all(np.diff(offsets) < 0) and np.max(-np.diff(offsets)) <= 0.02 + 1e-12


@pytest.mark.parametrize("pitch, yaw, expected", [
    (0.0, 0.0, (1.0, 0.0, 0.0)), (0.0, math.pi / 2, (0.0, 1.0, 0.0)),
    (math.pi / 6, 0.0, (math.cos(math.pi / 6), 0.0, -0.5)),      # nose up: the bow is shallower (z down)
])
def test_the_body_axis_in_world_ned(pitch, yaw, expected):
    assert forward_axis(pitch, yaw) == pytest.approx(expected)


def test_clearance_to_a_sphere_ahead_abeam_and_astern_is_measured_from_the_hull_surface():
    sphere = ObstacleWorld(spheres=(Sphere((5.0, 0.0, 0.0), 2.0),))
    assert hull_clearance(sphere, (0.0, 0.0, 0.0), 0.0, 0.0) == pytest.approx(5.0 - 2.0 - BOW)
    assert hull_clearance(sphere, (10.0, 0.0, 0.0), 0.0, 0.0) == pytest.approx(10.0 - 2.0 - 5.0 + STERN)
    assert hull_clearance(sphere, (5.0, 3.0, 0.0), 0.0, 0.0) == pytest.approx(3.0 - 2.0 - RADIUS, abs=1e-4)
    # the same sphere abeam of a vehicle heading east: the bow points at it
    assert hull_clearance(sphere, (5.0, -3.0, 0.0), 0.0, math.pi / 2) == pytest.approx(3.0 - 2.0 - BOW)


def test_a_pitched_hull_reaches_an_obstacle_above_that_a_level_one_does_not():
    above = ObstacleWorld(spheres=(Sphere((0.55, 0.0, -1.6), 1.2),))       # a sphere over the bow
    level = hull_clearance(above, (0.0, 0.0, 0.0), 0.0, 0.0)
    nose_up = hull_clearance(above, (0.0, 0.0, 0.0), math.radians(40.0), 0.0)
    assert level > 0.0 > nose_up


def test_cylinders_and_boxes_are_checked_too():
    cylinder = ObstacleWorld(cylinders=(VerticalCylinder((0.0, 1.0), 0.5, top=-5.0, bottom=5.0),))
    assert hull_clearance(cylinder, (0.0, 0.0, 0.0), 0.0, 0.0) == pytest.approx(0.5 - RADIUS, abs=1e-4)
    box = ObstacleWorld(boxes=(Box((-3.0, -1.0, 0.05), (3.0, 1.0, 1.0)),))   # its top 5 cm under the axis
    assert hull_clearance(box, (0.0, 0.0, 0.0), 0.0, 0.0) == pytest.approx(0.05 - RADIUS)


def test_contacts_are_counted_once_each_with_the_obstacle_number_and_the_deepest_point():
    world = ObstacleWorld(spheres=(Sphere((0.0, 10.0, 0.0), 1.0), Sphere((3.0, 0.0, 0.0), 1.0)))
    monitor = ContactMonitor(world)
    assert monitor.check(state(), 0) == []
    began = monitor.check(state(north=1.5), 20_000_000)          # bow at 2.111: 0.111 m inside sphere 2
    assert [c.obstacle for c in began] == [2]
    # head-on, the deepest axis sample is the first one, the bow hemisphere's centre itself (BOW − d/2 ahead):
    # no sampling error, so to rounding
    assert began[0].penetration == pytest.approx(1.5 + BOW - 2.0, abs=1e-12)
    assert began[0].point == pytest.approx((1.5 + BOW - RADIUS, 0.0, 0.0), abs=1e-12)
    assert began[0].describe() == "collision with obstacle 2 at t = 0.02 s, penetration 0.111 m"
    assert monitor.check(state(north=1.6), 40_000_000) == []     # still inside: the same contact
    assert monitor.deepest[2] == pytest.approx(1.6 + BOW - 2.0, abs=1e-12)
    assert monitor.check(state(north=-2.0), 60_000_000) == []    # out again
    assert [c.obstacle for c in monitor.check(state(north=1.5), 80_000_000)] == [2]   # a second contact
    assert len(monitor.contacts) == 2 and monitor.clearance < 0.0


def test_the_simulation_checks_every_state_it_integrates():
    world = ObstacleWorld(spheres=(Sphere((5.0, 0.0, 0.0), 2.0),))
    sim = Simulation(SimulationSettings(), world=world)
    assert sim.new_contacts == []
    steps = 0
    while not sim.new_contacts and steps < 2000:
        before = sim.state.copy()
        sim.step(Actuators(120.0, 0.0, 0.0))
        steps += 1
    contact = sim.new_contacts[0]
    assert contact.obstacle == 1 and contact.time_ns == sim.time_ns
    # found at the step it began: the hull was outside one step before, and a distance to a surface moves no
    # more than the point it is measured from, so the penetration is at most how far an axis point moved in
    # that step (about 0.011 m at the 0.55 m/s reached here)
    advance = float(np.max(np.linalg.norm(axis_points(sim.state) - axis_points(before), axis=1)))
    assert 0.0 < contact.penetration <= advance
    assert sim.state[0] + BOW == pytest.approx(3.0, abs=advance)  # head-on: the nose on the surface, x = 3
    assert Simulation(SimulationSettings()).contacts.clearance == math.inf     # no obstacles, no contact


def test_the_clearances_along_a_track_are_those_of_each_pose_bit_for_bit():
    # the report's clearances over a whole run (whole arrays) against the simulator's, pose by pose: every
    # kind of obstacle, poses inside, near (the exact axis walk) and far (the lower bound), across chunks
    world = ObstacleWorld((Sphere((5.0, 0.0, 2.0), 2.0), Sphere((0.0, 6.0, 1.0), 1.0)),
                          (VerticalCylinder((-4.0, -3.0), 1.5, 0.0, 6.0),), (Box((2.0, -6.0, 0.0), (4.0, -4.0, 3.0)),))
    capsule = HullCapsule(world)
    rng = np.random.default_rng(3)
    positions = rng.uniform(-12.0, 12.0, (700, 3))
    pitches, yaws = rng.uniform(-1.0, 1.0, 700), rng.uniform(-math.pi, math.pi, 700)
    along = capsule.clearances_along(positions, pitches, yaws, chunk=64)
    each = np.array([capsule.clearances(p, float(a), float(b))[0] for p, a, b in zip(positions, pitches, yaws,
                                                                                      strict=True)])
    assert along.shape == (700, 4) and (along < 0.0).any() and (along > 5.0).any()
    assert np.array_equal(along, each)


def test_hull_settings_are_checked():
    with pytest.raises(ValueError, match="nose_ahead_of_origin"):
        HullSettings(length=1.0, nose_ahead_of_origin=1.5)


# ---- a mission that hits an obstacle -------------------------------------------------------------------

PAPER_RULE = ("--set-file", str(PAPER_RULE_SET))

# An obstacle 14 m ahead of a vehicle that starts from rest: with the paper's avoidance (config/sets/paper_rule.yaml)
# LOS+PID turns away too late. (The default, predictive rule turns away in time: test_clearance.)
WALL = {"name": "wall", "surge_speed": 1.0, "acceptance_radius": 5.0, "safe_distance": 2.0, "max_time": 40.0,
        "start": {"position": [0.0, 0.0, 5.0], "pitch": 0.0, "yaw": 0.0},
        "waypoints": [[2, 0, 5], [60, 0, 5]], "obstacles": [{"center": [14, 0, 5], "radius": 4}]}


def test_in_one_process_the_los_pid_mission_into_the_wall_ends_at_its_first_contact():
    result = run_direct(parse_scenario(WALL), "los_pid", PARAMS_FILE, paper_rule())
    assert result.collided and not result.completed
    assert result.contacts[0].obstacle == 1 and result.end_time == pytest.approx(result.contacts[0].time_ns / 1e9)
    on = run_direct(parse_scenario(WALL), "los_pid", PARAMS_FILE, paper_rule(), stop_on_contact=False)
    assert on.end_time > result.end_time and on.min_hull_clearance < result.min_hull_clearance


def contact_messages(bag):
    from rclpy.serialization import deserialize_message
    from visualization_msgs.msg import Marker

    with BagReader(bag) as reader:
        return [deserialize_message(m.data, Marker) for m in reader.messages([interface.CONTACT])]


# processes and direct: the composed runtime hosts the same nodes under the same launcher monitor as processes, and
# test_runtimes holds that its colliding run is the processes' one, byte for byte, with the same line and exit 3
@pytest.mark.slow
@pytest.mark.parametrize("runtime", ["processes", "direct"])
def test_through_the_launcher_a_collision_ends_the_run_with_exit_3_one_line_and_a_bag(tmp_path, runtime):
    scenario = tmp_path / "wall.yaml"
    scenario.write_text(yaml.safe_dump(WALL))
    bag = tmp_path / "wall.mcap"
    code, out, err = launch(tmp_path, scenario, "los_pid", bag, "--runtime", runtime, *PAPER_RULE)
    assert code == 3, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "collision with obstacle 1 at t = " in lines[0] and "penetration" in lines[0], err
    markers = contact_messages(bag)
    assert len(markers) == 1 and markers[0].id == 1 and markers[0].ns == "contact"
    assert markers[0].header.frame_id == interface.WORLD_FRAME
    assert markers[0].text in lines[0]
    # where it touched: the hull's axis point deepest inside, R + d/2 − penetration from the sphere's centre
    # (the penetration as the simulator's auv_sim/contact status gives it, at repr precision)
    p = markers[0].pose.position
    penetration = float(node_counters(bag)[interface.CONTACT_STATUS]["penetration"])
    assert math.dist((p.x, p.y, p.z), (14.0, 0.0, 5.0)) == pytest.approx(4.0 + RADIUS - penetration, abs=1e-9)
    assert_bag_spans_its_mission(bag)  # it ends at the contact

    # a study goes on through the contact and counts it; the run still ends with exit 3
    bag = tmp_path / "wall-continue.mcap"
    code, out, err = launch(tmp_path, scenario, "los_pid", bag, "--on-contact", "continue", "--max-time", "30",
                            "--runtime", runtime, *PAPER_RULE)
    assert code == 3, err
    assert "max-time 30 s reached" in out and "contact" in out and "collision with obstacle 1" in out
    assert len(contact_messages(bag)) >= 1
    assert_bag_spans_its_mission(bag, end_s=30.0)
