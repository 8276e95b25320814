"""Sonar ray casting against hand-computed geometry and the paper's obstacle 1 (SPEC §5)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from auv_sonar.sonar import ScanSchedule, Sonar, SonarSettings
from auv_sonar.world import Box, ObstacleWorld, Sphere, VerticalCylinder, WorldParameters

CENTRE = 30  # index of the beam straight ahead (beam c = 31 of 61)
SPACING = math.radians(3.0)


def fan(**overrides) -> Sonar:
    return Sonar(SonarSettings(**overrides))


def test_paper_fan_geometry():
    s = SonarSettings()
    angles = s.beam_angles()
    assert len(angles) == 61 and s.beam_spacing == pytest.approx(SPACING)
    assert angles[0] == pytest.approx(-math.pi / 2) and angles[-1] == pytest.approx(math.pi / 2)
    assert angles[CENTRE] == 0.0


def test_beam_straight_at_a_sphere_hits_at_distance_minus_radius():
    world = ObstacleWorld(spheres=(Sphere((40.0, 0.0, 10.0), 5.0),))
    ranges = fan().scan(world, 0.0, 0.0, 10.0, 0.0)
    assert ranges[CENTRE] == pytest.approx(35.0, abs=1e-9)
    # heading east, sphere due east: the same, through the rotation of the fan
    world_east = ObstacleWorld(spheres=(Sphere((0.0, 40.0, 10.0), 5.0),))
    assert fan().scan(world_east, 0.0, 0.0, 10.0, math.pi / 2)[CENTRE] == pytest.approx(35.0, abs=1e-9)


def test_sphere_is_seen_through_its_slice_at_the_vehicle_depth():
    world = ObstacleWorld(spheres=(Sphere((40.0, 0.0, 10.0), 5.0),))
    ranges = fan().scan(world, 0.0, 0.0, 13.0, 0.0)  # 3 m below the centre: a circle of radius 4
    assert ranges[CENTRE] == pytest.approx(36.0, abs=1e-9)
    assert np.all(np.isinf(fan().scan(world, 0.0, 0.0, 15.5, 0.0)))  # below the sphere


def test_tangent_beam_grazes_at_the_tangent_point():
    # beam 31 + 10 points 30° to starboard; a sphere whose surface touches that beam at 50 m
    angle = 10 * SPACING
    touch = np.array([math.cos(angle), math.sin(angle)]) * 50.0
    normal = np.array([-math.sin(angle), math.cos(angle)])  # perpendicular to the beam
    centre = touch - 4.0 * normal
    ranges = fan().scan(ObstacleWorld(spheres=(Sphere((*centre, 0.0), 4.0),)), 0.0, 0.0, 0.0, 0.0)
    assert ranges[CENTRE + 10] == pytest.approx(50.0, abs=1e-6)
    assert np.isinf(ranges[CENTRE + 12])


def test_obstacle_behind_or_beyond_range_gives_no_return():
    behind = ObstacleWorld(spheres=(Sphere((-30.0, 0.0, 0.0), 5.0),))
    assert np.all(np.isposinf(fan().scan(behind, 0.0, 0.0, 0.0, 0.0)))
    far = ObstacleWorld(spheres=(Sphere((110.0, 0.0, 0.0), 5.0),))
    assert np.all(np.isposinf(fan().scan(far, 0.0, 0.0, 0.0, 0.0)))  # first hit at 105 m > range_max
    assert fan(range_max=120.0).scan(far, 0.0, 0.0, 0.0, 0.0)[CENTRE] == pytest.approx(105.0)


def test_first_hit_wins_between_obstacles():
    world = ObstacleWorld(spheres=(Sphere((60.0, 0.0, 0.0), 5.0), Sphere((30.0, 0.0, 0.0), 2.0)))
    assert fan().scan(world, 0.0, 0.0, 0.0, 0.0)[CENTRE] == pytest.approx(28.0)


def test_vertical_cylinder_within_and_outside_its_depth_span():
    world = ObstacleWorld(cylinders=(VerticalCylinder((0.0, 25.0), 3.0, top=5.0, bottom=20.0),))
    ranges = fan().scan(world, 0.0, 0.0, 10.0, 0.0)
    assert ranges[-1] == pytest.approx(22.0)  # the starboard beam (+90°) points east
    assert np.all(np.isinf(fan().scan(world, 0.0, 0.0, 2.0, 0.0)))  # above its top


def test_box_face_and_corner_geometry():
    world = ObstacleWorld(boxes=(Box((20.0, -5.0, 0.0), (30.0, 5.0, 10.0)),))
    ranges = fan().scan(world, 0.0, 0.0, 5.0, 0.0)
    assert ranges[CENTRE] == pytest.approx(20.0)
    beam = CENTRE + 4  # 12° to starboard: hits the near face at ξ = 20, η = 20 tan 12° = 4.25
    assert ranges[beam] == pytest.approx(20.0 / math.cos(4 * SPACING))
    assert np.isinf(ranges[CENTRE + 5])  # 15°: η = 5.36 at the near face and more beyond: a miss
    assert np.isinf(ranges[CENTRE + 10])  # 30°: passes east of the box (20 tan 30° = 11.5 > 5 at ξ = 20)
    assert np.all(np.isinf(fan().scan(world, 0.0, 0.0, 12.0, 0.0)))  # below the box


def test_vehicle_inside_an_obstacle_reads_too_close_on_every_beam():
    world = ObstacleWorld(spheres=(Sphere((1.0, 0.0, 0.0), 5.0),))
    assert np.all(np.isneginf(fan().scan(world, 0.0, 0.0, 0.0, 0.0)))


def test_paper_obstacle_1_from_leg_6_to_7_spans_its_silhouette_in_the_path_frame():
    """SPEC §5 / issue 3: about 40 m before obstacle 1 on leg 6 → 7 its silhouette spans −6.4 … +3.6 m.

    Hand-worked: the vehicle is on the leg (ψ_F = 45°), the centre 40 m ahead and b = −√2 m across, so the
    silhouette is b ± 5 = −6.414 … +3.586 m (the paper's −6.4 … +3.6, and y_ed = 3.586 + y_es ≈ 5.6 m). It
    subtends atan2(b, 40) ± asin(5/40.025) = −2.02° ± 7.18°, so the 3° fan hits it with the five beams at
    −9°, −6°, −3°, 0° and +3°; beam α hits at ρ = 40 cos α + b sin α − √(25 − (40 sin α − b cos α)²) and
    y_ec = ρ sin α. The fan samples the silhouette from inside: its outermost returns are 0.38 m and 1.69 m
    short of the edges, so they are checked against the hand-worked hits, not the edges.
    """
    start, end = np.array([40.0, -30.0]), np.array([100.0, 30.0])
    psi_f = math.atan2(*(end - start)[::-1])
    along = np.array([math.cos(psi_f), math.sin(psi_f)])
    obstacle = np.array([72.0, 0.0])
    centre_along = float((obstacle - start) @ along)
    vehicle = start + (centre_along - 40.0) * along
    world = ObstacleWorld(spheres=(Sphere((72.0, 0.0, 28.0), 5.0), Sphere((136.0, 0.0, 28.0), 5.0)))
    sonar = fan()
    ranges = sonar.scan(world, vehicle[0], vehicle[1], 28.0, psi_f)
    hits = np.isfinite(ranges)
    angles = psi_f + sonar.relative_angles[hits]
    points = vehicle + ranges[hits, None] * np.column_stack((np.cos(angles), np.sin(angles)))
    near_obstacle_1 = np.linalg.norm(points - obstacle, axis=1) < 5.0 + 1e-6
    offsets = -math.sin(psi_f) * (points[near_obstacle_1, 0] - start[0]) \
        + math.cos(psi_f) * (points[near_obstacle_1, 1] - start[1])  # Step 2: y_ec
    across = -math.sqrt(2.0)
    assert (across - 5.0, across + 5.0) == pytest.approx((-6.4, 3.6), abs=0.05)   # the reference is the paper's
    beams = np.radians([-9.0, -6.0, -3.0, 0.0, 3.0])
    rho = 40.0 * np.cos(beams) + across * np.sin(beams) \
        - np.sqrt(25.0 - (40.0 * np.sin(beams) - across * np.cos(beams)) ** 2)
    assert np.flatnonzero(hits)[near_obstacle_1].tolist() == [27, 28, 29, 30, 31]   # beams −9° … +3°
    assert offsets == pytest.approx(rho * np.sin(beams), abs=1e-6)   # −6.0315, −3.7389, −1.8352, 0, +1.9001
    assert np.all((offsets > across - 5.0) & (offsets < across + 5.0))  # inside the silhouette


def test_noise_and_dropouts_are_reproducible_with_a_seed_and_off_by_default():
    world = ObstacleWorld(spheres=(Sphere((40.0, 0.0, 0.0), 20.0),))
    clean = fan().scan(world, 0.0, 0.0, 0.0, 0.0)
    a = fan(range_noise=0.5, dropout_probability=0.2, seed=7)
    b = fan(range_noise=0.5, dropout_probability=0.2, seed=7)
    scans_a = [a.scan(world, 0.0, 0.0, 0.0, 0.0) for _ in range(3)]
    scans_b = [b.scan(world, 0.0, 0.0, 0.0, 0.0) for _ in range(3)]
    for x, y in zip(scans_a, scans_b):
        assert np.array_equal(x, y)
    assert not np.array_equal(scans_a[0], scans_a[1])  # a new draw every scan
    other = fan(range_noise=0.5, dropout_probability=0.2, seed=8).scan(world, 0.0, 0.0, 0.0, 0.0)
    assert not np.array_equal(scans_a[0], other)
    returning = np.isfinite(clean)
    assert np.any(np.isinf(scans_a[0][returning]))  # some beams dropped
    assert np.all(np.isinf(scans_a[0][~returning]))  # noise never creates a return
    kept = returning & np.isfinite(scans_a[0])
    assert 0.0 < np.abs(scans_a[0][kept] - clean[kept]).mean() < 2.0


@settings(max_examples=200, deadline=None)
@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(-math.pi, math.pi), st.floats(0.5, 10.0),
       st.floats(-80, 80), st.floats(-80, 80))
def test_every_return_lies_on_the_sphere_surface(x, y, yaw, radius, cx, cy):
    world = ObstacleWorld(spheres=(Sphere((cx, cy, 0.0), radius),))
    sonar = fan()
    ranges = sonar.scan(world, x, y, 0.0, yaw)
    finite = np.isfinite(ranges)
    angles = yaw + sonar.relative_angles[finite]
    points = np.column_stack((x + ranges[finite] * np.cos(angles), y + ranges[finite] * np.sin(angles)))
    assert np.allclose(np.hypot(points[:, 0] - cx, points[:, 1] - cy), radius, atol=1e-6)
    if math.hypot(x - cx, y - cy) > radius + sonar.settings.range_min:
        assert not np.any(np.isneginf(ranges))  # "too close" only within range_min of the surface


def test_scan_schedule_fires_on_the_period_grid_and_after_jumps():
    schedule = ScanSchedule(500_000_000)
    due = [k for k in range(0, 101) if schedule.due(k * 20_000_000)]
    assert due == [0, 25, 50, 75, 100]
    assert schedule.due(3_130_000_000) and not schedule.due(3_400_000_000) and schedule.due(3_500_000_000)


def test_world_parameters_round_trip_and_name_the_bad_array():
    world = ObstacleWorld(spheres=(Sphere((72.0, 0.0, 28.0), 5.0),),
                          cylinders=(VerticalCylinder((1.0, 2.0), 3.0, 0.0, 9.0),),
                          boxes=(Box((0.0, 0.0, 0.0), (1.0, 2.0, 3.0)),))
    assert WorldParameters.from_world(world).world() == world
    with pytest.raises(ValueError, match="sphere_centers"):
        WorldParameters(sphere_centers=[1.0, 2.0], sphere_radii=[1.0]).world()
    with pytest.raises(ValueError, match="cylinder_tops"):
        WorldParameters(cylinder_centers=[1.0, 2.0], cylinder_radii=[1.0], cylinder_bottoms=[2.0]).world()


def test_distance_to_surface_of_each_shape():
    world = ObstacleWorld(spheres=(Sphere((10.0, 0.0, 0.0), 2.0),))
    assert world.distance_to_surface((0.0, 0.0, 0.0)) == pytest.approx(8.0)
    assert world.distance_to_surface((10.0, 0.0, 1.0)) == pytest.approx(-1.0)
    cylinder = ObstacleWorld(cylinders=(VerticalCylinder((0.0, 0.0), 1.0, 0.0, 10.0),))
    assert cylinder.distance_to_surface((4.0, 0.0, 5.0)) == pytest.approx(3.0)
    assert cylinder.distance_to_surface((0.0, 0.0, 13.0)) == pytest.approx(3.0)
    box = ObstacleWorld(boxes=(Box((0.0, 0.0, 0.0), (2.0, 2.0, 2.0)),))
    assert box.distance_to_surface((5.0, 1.0, 1.0)) == pytest.approx(3.0)
    assert box.distance_to_surface((1.0, 1.0, 1.5)) == pytest.approx(-0.5)
    assert ObstacleWorld().distance_to_surface((0.0, 0.0, 0.0)) == math.inf


def brute_force_ranges(sonar: Sonar, spheres, north, east, depth, yaw) -> np.ndarray:
    """Every beam against every sphere slice, one at a time: the reference for the culled caster."""
    out = []
    for relative in sonar.relative_angles:
        d = np.array([math.cos(yaw + relative), math.sin(yaw + relative)])
        best = math.inf
        for (cx, cy, cz), r in spheres:
            if abs(depth - cz) >= r:
                continue
            slice_r = math.sqrt(r * r - (depth - cz) ** 2)
            m = np.array([north - cx, east - cy])
            b, c = float(d @ m), float(m @ m) - slice_r ** 2
            if b * b - c >= 0.0 and -b - math.sqrt(b * b - c) >= 0.0:
                best = min(best, -b - math.sqrt(b * b - c))
        out.append(best if best <= sonar.settings.range_max else math.inf)
    return np.array(out)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.tuples(st.floats(-120, 120), st.floats(-120, 120), st.floats(20, 36)),
                          st.floats(0.5, 8.0)), min_size=1, max_size=30),
       st.floats(-math.pi, math.pi))
def test_culled_ray_casting_equals_brute_force(spheres, yaw):
    world = ObstacleWorld(spheres=tuple(Sphere(c, r) for c, r in spheres))
    if world.distance_to_surface((0.0, 0.0, 28.0)) < 0.2:
        return  # inside or touching: covered by the too-close test
    sonar = fan()
    assert np.allclose(sonar.scan(world, 0.0, 0.0, 28.0, yaw), brute_force_ranges(sonar, spheres, 0.0, 0.0, 28.0, yaw),
                       rtol=0.0, atol=1e-9)
