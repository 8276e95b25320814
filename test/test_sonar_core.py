"""Sonar ray casting against hand-computed geometry and the paper's obstacle 1 (docs/design.md §5)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from auv_model.world import Box, ObstacleWorld, Sphere, VerticalCylinder, WorldParameters
from auv_sonar.sonar import _GRAZING, ScanSchedule, Sonar, SonarSettings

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
    """docs/design.md §5 / issue 3: about 40 m before obstacle 1 on leg 6 → 7 its silhouette spans −6.4 … +3.6 m.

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
    for x, y in zip(scans_a, scans_b, strict=True):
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


def cylinder_world(*circles) -> ObstacleWorld:
    """Full-height vertical cylinders: circles ((ξ, η), r) at every depth."""
    return ObstacleWorld(cylinders=tuple(VerticalCylinder(c, r) for c, r in circles))


def test_range_min_must_be_below_range_max():
    """SonarSettings docstring contract: 'range_min' must be below 'range_max'; equal is rejected."""
    with pytest.raises(ValueError, match="must be below"):
        SonarSettings(range_min=5.0, range_max=5.0)
    assert SonarSettings(range_min=4.999, range_max=5.0).range_max == 5.0


def test_hits_at_exactly_range_min_and_range_max_are_valid_returns():
    """REP 117 / sensor_msgs/LaserScan: only values < range_min or > range_max are out of range.

    Hand-worked, beam straight ahead (ξ axis) from the origin: a circle at ξ = 5 of radius 4.5 is hit at
    5 − 4.5 = 0.5 m; one at ξ = 105 of radius 5 at 105 − 5 = 100 m (all exact in binary).
    """
    close = fan(range_min=0.5).scan(cylinder_world(((5.0, 0.0), 4.5)), 0.0, 0.0, 0.0, 0.0)
    assert close[CENTRE] == 0.5
    far = fan(range_max=100.0).scan(cylinder_world(((105.0, 0.0), 5.0)), 0.0, 0.0, 0.0, 0.0)
    assert far[CENTRE] == 100.0


def test_vehicle_touching_a_circle_reads_too_close_on_the_beam_into_it():
    """Module docstring: −inf for a hit closer than range_min (the vehicle touching an obstacle).

    Geometry: the vehicle at the origin on the surface of the circle centred (5, 0), r = 5; the beam
    straight ahead enters the circle at range 0 (b = −5, c = 0, t = 5 − 5 = 0) — REP 117: −inf, not 0.
    """
    ranges = fan().scan(cylinder_world(((5.0, 0.0), 5.0)), 0.0, 0.0, 0.0, 0.0)
    assert np.isneginf(ranges[CENTRE])


@pytest.mark.parametrize("yaw", [3.0, -3.0, 7.0, -9.5])
def test_a_scan_turns_with_the_vehicle_whatever_its_heading(yaw):
    """Geometry: rotating the vehicle and the world together changes nothing a beam sees. An obstacle
    0.18 rad to starboard of the heading, 20 m away, reads the same at a heading near ±π or beyond ±2π (where
    the bearing of the obstacle minus ψ leaves (−π, π] and must wrap) as at heading 0."""
    def scan(heading: float) -> np.ndarray:
        direction = heading + 0.18
        world = ObstacleWorld(cylinders=(VerticalCylinder((20.0 * math.cos(direction), 20.0 * math.sin(direction)),
                                                          2.0),))
        return fan().scan(world, 0.0, 0.0, 0.0, heading)
    reference = scan(0.0)
    assert np.isfinite(reference).sum() >= 3
    assert scan(yaw) == pytest.approx(reference, abs=1e-9)


def test_obstacle_ahead_of_a_vehicle_away_from_the_origin():
    """Geometry: vehicle at (ξ, η) = (0, 60) heading north, circle centre (40, 60), r = 5: hit at 35 m."""
    ranges = fan().scan(cylinder_world(((40.0, 60.0), 5.0)), 0.0, 60.0, 0.0, 0.0)
    assert ranges[CENTRE] == pytest.approx(35.0)
    # heading east from (−20, 30) toward the circle centred (−20, 70): the same 35 m on the bow beam
    ranges = fan().scan(cylinder_world(((-20.0, 70.0), 5.0)), -20.0, 30.0, 0.0, math.pi / 2)
    assert ranges[CENTRE] == pytest.approx(35.0)


def test_small_obstacle_close_by_is_seen_across_its_whole_silhouette():
    """Geometry: a circle r = 0.3 centred 0.5 m ahead subtends ±asin(0.6) = ±36.87°, so the 3° fan hits it
    with the beams at −36° … +36°, beam α at ρ = 0.5 cos α − √(0.09 − 0.25 sin² α); beams at ±39° miss."""
    ranges = fan().scan(cylinder_world(((0.5, 0.0), 0.3)), 0.0, 0.0, 0.0, 0.0)
    alpha = np.radians(np.arange(-36.0, 37.0, 3.0))
    expected = 0.5 * np.cos(alpha) - np.sqrt(0.09 - 0.25 * np.sin(alpha) ** 2)
    assert ranges[CENTRE - 12:CENTRE + 13] == pytest.approx(expected, abs=1e-9)
    assert ranges[CENTRE + 10] == pytest.approx(0.43301 - 0.16583, abs=1e-5)   # +30°, worked by hand
    assert np.isposinf(ranges[CENTRE - 13]) and np.isposinf(ranges[CENTRE + 13])


def test_two_beam_fan_sees_along_each_beam():
    """SonarSettings: beams span −fov/2 … +fov/2, so two beams over 180° point to port and starboard.
    Geometry: heading north, a circle r = 5 centred 20 m east is hit by the starboard beam at 15 m, and
    one centred 30 m west by the port beam at 25 m."""
    two = fan(beams=2, field_of_view=math.pi)
    ranges = two.scan(cylinder_world(((0.0, 20.0), 5.0), ((0.0, -30.0), 5.0)), 0.0, 0.0, 0.0, 0.0)
    assert ranges == pytest.approx([25.0, 15.0])


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_full_circle_fan_sees_an_obstacle_astern_on_both_outermost_beams(side):
    """SonarSettings: a 360° fan's outermost beams, at −180° and +180°, both point astern.

    Geometry: heading north, a circle r = 3 centred (−20, ±1) lies across the line astern (η = 0), which
    meets it at ξ = −20 + √(9 − 1), so both beams read 20 − 2√2 m — the silhouette straddles ±180°,
    whichever side of the stern the centre lies.
    """
    full = fan(field_of_view=2.0 * math.pi)
    ranges = full.scan(cylinder_world(((-20.0, side), 3.0)), 0.0, 0.0, 0.0, 0.0)
    assert (ranges[0], ranges[-1]) == pytest.approx((20.0 - 2.0 * math.sqrt(2.0),) * 2)


def test_tangent_beams_at_both_edges_of_a_silhouette_return_the_tangent_point():
    """Module comment: a beam that grazes a circle (tangent, up to rounding) still returns its tangent point.

    Geometry: a circle at distance d and bearing j·Δψ_b with r = d sin(k Δψ_b) subtends exactly ±k beams,
    so beams j ± k are tangent to it at range d cos(k Δψ_b) — for every heading and both edges.
    """
    sonar = fan()
    for yaw in (0.0, 0.3, -1.1, 2.0):
        for j in range(-15, 16):
            for k, d in ((5, 20.0), (10, 10.0), (3, 47.0)):
                bearing = yaw + j * SPACING
                world = cylinder_world(((d * math.cos(bearing), d * math.sin(bearing)), d * math.sin(k * SPACING)))
                ranges = sonar.scan(world, 0.0, 0.0, 0.0, yaw)
                for beam in (CENTRE + j - k, CENTRE + j + k):
                    if 0 <= beam < len(ranges):
                        assert ranges[beam] == pytest.approx(d * math.cos(k * SPACING), rel=1e-6), (yaw, j, k, beam)


def grazing_world(fraction: float, ahead: float = 50.0, radius: float = 4.0) -> ObstacleWorld:
    """A circle beside the ξ axis whose discriminant for the beam along it is −fraction · _GRAZING · d².

    For the beam along ξ and a centre (a, y): b = −a, c = a² + y² − r², so b² − c = r² − y²; y² is chosen so
    that r² − y² = −fraction · _GRAZING · (a² + y²).
    """
    g = fraction * _GRAZING
    y = math.sqrt((radius ** 2 + g * ahead ** 2) / (1.0 - g))
    return cylinder_world(((ahead, y), radius))


def test_beam_grazing_a_circle_within_the_tolerance_returns_the_tangent_point():
    """Module constant _GRAZING: a beam that grazes a circle within this fraction of the squared distance
    still counts as a hit. Geometry: the beam along ξ passes the centre (50, y) at its foot ξ = 50, so the
    grazing return is at 50 m."""
    ranges = fan().scan(grazing_world(0.5), 0.0, 0.0, 0.0, 0.0)
    assert ranges[CENTRE] == pytest.approx(50.0, abs=1e-9)


def test_beam_passing_a_circle_beyond_the_tolerance_misses():
    """Module constant _GRAZING (the tolerance is a fraction of d², no more) and geometry: a beam whose
    discriminant is −2 _GRAZING d² passes clear of the circle and reads no return (REP 117: +inf)."""
    ranges = fan().scan(grazing_world(2.0), 0.0, 0.0, 0.0, 0.0)
    assert np.isposinf(ranges[CENTRE])


def test_scan_raises_no_floating_point_warnings():
    """REP 117: a beam without a return reads +inf — a normal result, not a floating-point error.
    The scan below has beams missing a circle and a beam exactly parallel to a box's faces."""
    world = ObstacleWorld(spheres=(Sphere((40.0, 3.0, 0.0), 2.0),),
                          boxes=(Box((20.0, -30.0, -1.0), (25.0, -20.0, 1.0)),))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(all="warn"):
            ranges = fan().scan(world, 0.0, 0.0, 0.0, 0.0)
    assert np.isfinite(ranges[CENTRE + 1]) and np.isposinf(ranges[CENTRE + 10])


def test_box_seen_from_a_vehicle_away_from_the_origin():
    """Geometry: vehicle at (10, 3) heading north, box ξ ∈ [30, 40], η ∈ [0, 8]. Beam α meets the near
    face ξ = 30 at η = 3 + 20 tan α: inside [0, 8] for α = 0° and +12° (η = 7.25), at 20 / cos α; at +15°
    (η = 8.36) and −9° (η = −0.17) it passes outside the face and beside the box."""
    world = ObstacleWorld(boxes=(Box((30.0, 0.0, -1.0), (40.0, 8.0, 1.0)),))
    ranges = fan().scan(world, 10.0, 3.0, 0.0, 0.0)
    assert ranges[CENTRE] == pytest.approx(20.0)
    assert ranges[CENTRE + 4] == pytest.approx(20.0 / math.cos(4 * SPACING))
    assert ranges[CENTRE - 2] == pytest.approx(20.0 / math.cos(2 * SPACING))
    assert np.isposinf(ranges[CENTRE + 5]) and np.isposinf(ranges[CENTRE - 3])


def test_box_to_starboard_is_seen_by_the_starboard_beam():
    """SonarSettings.beam_angles: the last beam is +fov/2, to starboard; heading north in NED that is east.
    Geometry: a box η ∈ [20, 30] abreast of the vehicle is 20 m away on the starboard beam only."""
    world = ObstacleWorld(boxes=(Box((-5.0, 20.0, -1.0), (5.0, 30.0, 1.0)),))
    ranges = fan().scan(world, 0.0, 0.0, 0.0, 0.0)
    assert ranges[-1] == pytest.approx(20.0)
    assert np.isposinf(ranges[0])


def test_box_close_ahead_is_hit_at_its_near_face():
    """Geometry: a box ξ ∈ [0.5, 0.8] spanning the bow beam is hit at its near face, 0.5 m (≥ range_min)."""
    world = ObstacleWorld(boxes=(Box((0.5, -0.2, -1.0), (0.8, 0.2, 1.0)),))
    assert fan().scan(world, 0.0, 0.0, 0.0, 0.0)[CENTRE] == pytest.approx(0.5)


@pytest.mark.parametrize("position", [(15.0, 0.0), (10.0, 0.0), (15.0, 5.0), (20.0, -5.0)])
def test_vehicle_inside_or_touching_a_box_reads_too_close_on_every_beam(position):
    """Module docstring: −inf for a hit closer than range_min (the vehicle touching or inside an obstacle).
    Geometry: the box ξ ∈ [10, 20], η ∈ [−5, 5] is closed, so a vehicle inside it or on any of its faces
    is within range 0 of it on every beam, whichever way it heads (here away from the face it touches)."""
    world = ObstacleWorld(boxes=(Box((10.0, -5.0, -1.0), (20.0, 5.0, 1.0)),))
    for yaw in (0.0, math.pi, math.pi / 2, -math.pi / 2):
        assert np.all(np.isneginf(fan().scan(world, *position, 0.0, yaw)))


def test_vehicle_touching_a_circle_reads_too_close_on_every_beam_as_for_a_box():
    """Module docstring: −inf when the vehicle touches or is inside an obstacle, on every beam and whichever
    way it heads, the same rule for a circle (a cylinder or a sphere's section) as for a box: on the surface
    of the cylinder centred 5 m north with radius 5, facing away from it, every beam reads −inf."""
    world = ObstacleWorld(cylinders=(VerticalCylinder((5.0, 0.0), 5.0),))
    for yaw in (0.0, math.pi, math.pi / 2):
        assert np.all(np.isneginf(fan().scan(world, 0.0, 0.0, 0.0, yaw)))
    assert not np.any(np.isneginf(fan().scan(world, -0.5, 0.0, 0.0, math.pi)))   # half a metre off: no


@pytest.mark.parametrize("corner", [(4.0, 3.0), (12.0, 5.0)])
def test_beam_through_a_box_corner_touches_it_there(corner):
    """Geometry: the beam toward the corner (ξ, η) of the box ξ ∈ [ξ, ξ + 10], η ∈ [η − 10, η] meets the box
    only at that corner (before it ξ is smaller, after it η is larger), at √(ξ² + η²) = 5 or 13 m. The box
    is closed, as in the slab test's docstring ("nearest non-negative hit"): a touch is a hit, as a tangent
    beam is on a circle."""
    x, y = corner
    world = ObstacleWorld(boxes=(Box((x, y - 10.0, -1.0), (x + 10.0, y, 1.0)),))
    ranges = fan().scan(world, 0.0, 0.0, 0.0, math.atan2(y, x))
    assert ranges[CENTRE] == pytest.approx(math.hypot(x, y))


def test_beam_a_femtoradian_off_the_axis_drifts_into_a_box():
    """Geometry: heading ψ = −1e−15 rad, the bow beam's direction is (1, −1e−15) (exact in binary); it
    crosses η = −5e−15 at 5 m, inside the box's span ξ ∈ [3, 20], so it enters the box η ∈ [−10, −5e−15]
    through that face at 5 m."""
    world = ObstacleWorld(boxes=(Box((3.0, -10.0, -1.0), (20.0, -5e-15, 1.0)),))
    assert fan().scan(world, 0.0, 0.0, 0.0, -1e-15)[CENTRE] == pytest.approx(5.0)


def test_range_noise_is_zero_mean_gaussian_of_the_given_sigma_on_every_beam():
    """SonarSettings: range_noise is the standard deviation of Gaussian range noise, drawn per beam.

    Against the clean scan of the same world, one noisy scan's errors over its 465 returning beams have
    mean 0 and standard deviation σ (bounds at > 5 standard errors; the seed makes the draw fixed).
    """
    world = cylinder_world(((60.0, 0.0), 40.0))
    clean = fan(beams=1001).scan(world, 0.0, 0.0, 0.0, 0.0)
    returning = np.isfinite(clean)
    sigma = 0.5
    noisy = fan(beams=1001, range_noise=sigma, seed=3).scan(world, 0.0, 0.0, 0.0, 0.0)
    assert np.array_equal(np.isfinite(noisy), returning)   # noise alone neither makes nor drops a return
    errors = noisy[returning] - clean[returning]
    n = errors.size
    assert n > 400
    assert abs(errors.mean()) < 5.0 * sigma / math.sqrt(n)
    assert errors.std() == pytest.approx(sigma, rel=5.0 / math.sqrt(2.0 * n))


def test_dropouts_alone_drop_returns_at_their_probability_and_leave_the_rest_exact():
    """SonarSettings: dropout_probability is the probability that a returning beam reads no return
    (REP 117: +inf); with range_noise = 0 the kept beams are the clean ranges."""
    world = cylinder_world(((60.0, 0.0), 40.0))
    clean = fan(beams=1001).scan(world, 0.0, 0.0, 0.0, 0.0)
    returning = np.isfinite(clean)
    p = 0.3
    scan = fan(beams=1001, dropout_probability=p, seed=5).scan(world, 0.0, 0.0, 0.0, 0.0)
    dropped = returning & np.isposinf(scan)
    n = int(returning.sum())
    assert abs(dropped.sum() / n - p) < 5.0 * math.sqrt(p * (1.0 - p) / n)
    kept = returning & ~dropped
    assert np.array_equal(scan[kept], clean[kept])
    assert np.all(np.isposinf(scan[~returning]))


def test_noisy_returns_stay_between_range_min_and_range_max():
    """REP 117 / sensor_msgs/LaserScan: a finite range lies in [range_min, range_max]; noise alone keeps a
    return a return (only dropouts remove one), so it may push a range to the bounds but not past them.
    Geometry: circles hit at 0.3 m (beside range_min = 0.1) and at 99.5 m (beside range_max = 100)."""
    world = cylinder_world(((0.8, 0.0), 0.5), ((0.0, 104.5), 5.0))
    sonar = fan(range_noise=1.0, seed=11)
    clean = fan().scan(world, 0.0, 0.0, 0.0, 0.0)
    assert clean[CENTRE] == pytest.approx(0.3) and clean[-1] == pytest.approx(99.5)
    for _ in range(20):   # σ = 1 m would take the 0.3 m return below 0.1 m, the 99.5 m one past 100 m, often
        ranges = sonar.scan(world, 0.0, 0.0, 0.0, 0.0)
        assert np.array_equal(np.isfinite(ranges), np.isfinite(clean))
        finite = ranges[np.isfinite(ranges)]
        assert np.all((finite >= 0.1) & (finite <= 100.0))


def test_a_moving_world_stands_where_its_velocity_has_carried_it_and_a_still_one_is_itself():
    world = ObstacleWorld(spheres=(Sphere((40.0, -10.0, 5.0), 2.0, (0.0, 0.5, 0.0)),),
                          cylinders=(VerticalCylinder((0.0, 25.0), 3.0, 0.0, 9.0, (1.0, 0.0, 0.5)),),
                          boxes=(Box((0.0, 0.0, 0.0), (1.0, 2.0, 3.0), (-1.0, 0.0, 0.0)),))
    later = world.at(20.0)
    assert later.spheres[0].center == (40.0, 0.0, 5.0)
    assert later.cylinders[0].center == (20.0, 25.0)
    assert (later.cylinders[0].top, later.cylinders[0].bottom) == (10.0, 19.0)
    assert later.boxes[0].lower == (-20.0, 0.0, 0.0) and later.boxes[0].upper == (-19.0, 2.0, 3.0)
    assert later.velocities.tolist() == world.velocities.tolist()
    # distances at a time are those of the world moved there, point by point in time
    points = np.array([[40.0, 0.0, 5.0], [20.0, 25.0, 15.0], [-19.5, 1.0, 1.5]])
    np.testing.assert_allclose(world.surface_distances(points, 20.0), later.surface_distances(points), atol=1e-12)
    per_point = world.surface_distances(points, np.array([0.0, 20.0, 10.0]))
    np.testing.assert_allclose(per_point[1], later.surface_distances(points[1:2])[0], atol=1e-12)
    np.testing.assert_allclose(per_point[2], world.at(10.0).surface_distances(points[2:3])[0], atol=1e-12)
    assert world.distance_to_surface((40.0, 0.0, 5.0), 20.0) == pytest.approx(-2.0)
    # the sonar casts against the world where it stands: the sphere crosses the fan's centre beam at t = 20 s
    ahead = fan().scan(later, 0.0, 0.0, 5.0, 0.0)
    assert ahead[30] == pytest.approx(38.0)
    assert math.isinf(fan().scan(world, 0.0, 0.0, 5.0, 0.0)[30])
    still = ObstacleWorld(spheres=(Sphere((40.0, 0.0, 0.0), 5.0),))
    assert not still.moving and still.at(123.0) is still
    np.testing.assert_array_equal(still.surface_distances(points, 50.0), still.surface_distances(points))


def test_moving_obstacles_round_trip_through_the_node_parameters():
    world = ObstacleWorld(spheres=(Sphere((72.0, -40.0, 28.0), 5.0, (0.0, 0.5, 0.0)), Sphere((1.0, 2.0, 3.0), 1.0)))
    parameters = WorldParameters.from_world(world)
    assert parameters.sphere_velocities == [0.0, 0.5, 0.0, 0.0, 0.0, 0.0]
    assert parameters.world() == world and parameters.world().velocities.tolist() == world.velocities.tolist()
    assert WorldParameters.from_world(ObstacleWorld(spheres=(Sphere((1.0, 2.0, 3.0), 1.0),))).sphere_velocities == []
    with pytest.raises(ValueError, match="'sphere_velocities' needs 3 values per obstacle"):
        WorldParameters(sphere_centers=[1.0, 2.0, 3.0], sphere_radii=[1.0], sphere_velocities=[0.5]).world()
