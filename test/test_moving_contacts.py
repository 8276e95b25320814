"""Moving contacts (issue 17; docs/avoidance.md "Moving contacts"): the avoidance estimates a contact's motion
from the sonar's scans alone and passes it where it will be; the missions hold the clearance against it.

Hand cases scan a real sonar (auv_sonar.sonar) from a vehicle heading north at u_d = 1 m/s along a leg from the
origin, so that a hit's cross-track offset y_ec is its east coordinate.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from auv_bringup.bag_reader import BagReader
from auv_bringup.direct import run_direct
from auv_bringup.report_data import in_mission, load_mission
from auv_bringup.report_metrics import metrics, mission_clearances
from auv_bringup.scenario import parse_scenario
from auv_common import interface
from auv_guidance.avoidance import AvoidanceSettings, ObstacleAvoidance, fit_circle
from auv_model.world import Box, ObstacleWorld, Sphere
from auv_sonar.sonar import Sonar, SonarSettings

from conftest import PARAMS_FILE
from test_runtimes import launch_runtime, odometry

SONAR = Sonar()
ANGLES = SONAR.relative_angles
SPEED = 1.0       # m/s, the vehicle's along the leg
PERIOD = 0.5      # s, the sonar's scan period


def approach(world: ObstacleWorld, seconds: float, avoidance: ObstacleAvoidance | None = None,
             timed: bool = True, start: float = 0.0, sonar: Sonar = SONAR) -> tuple[ObstacleAvoidance, list[float]]:
    """Scans every PERIOD from a vehicle on the path heading north at SPEED from ξ = ``start``; the penalties."""
    avoidance = avoidance or ObstacleAvoidance()
    penalties = []
    for k in range(int(seconds / PERIOD) + 1):
        t = k * PERIOD
        north = start + SPEED * t
        ranges = sonar.scan(world.at(t), north, 0.0, 0.0, 0.0)
        penalties.append(avoidance.update(ranges, ANGLES, north, 0.0, 0.0, 0, 0.0, 0.0, 0.0,
                                          t if timed else None, SPEED))
    return avoidance, penalties


def test_a_circle_is_fitted_to_the_hits_of_a_sphere_and_not_to_a_wall():
    hits = []
    ranges = SONAR.scan(ObstacleWorld(spheres=(Sphere((15.0, 4.0, 2.0), 3.0),)), 0.0, 0.0, 0.0, 0.0)
    for rho, angle in zip(ranges, ANGLES, strict=True):
        if np.isfinite(rho):
            hits.append((rho * math.cos(angle), rho * math.sin(angle)))
    north, east, radius = fit_circle(np.array(hits))
    # the fan cuts the sphere 2 m above its centre: a circle of √5 m about (15, 4)
    assert (north, east, radius) == pytest.approx((15.0, 4.0, math.sqrt(5.0)), abs=1e-9)
    assert fit_circle(np.array([(20.0, e) for e in np.linspace(-3.0, 3.0, 7)])) is None   # a flat face
    assert fit_circle(np.array(hits[:2])) is None                                         # two beams
    two_spheres = np.array(hits + [(h[0] + 10.0, h[1]) for h in hits])
    assert fit_circle(two_spheres) is None


def test_a_still_obstacle_is_fitted_still_and_judged_exactly_as_without_motion_tracking():
    world = ObstacleWorld(spheres=(Sphere((40.0, 2.5, 0.0), 3.0),))
    timed, with_time = approach(world, 30.0)
    untimed, without_time = approach(world, 30.0, timed=False)
    assert with_time == without_time and min(with_time) < 0.0        # passed on its left, the same bits
    track = timed._tracks[0]
    assert not track.moving and np.hypot(*track.velocity) < 1e-9


def test_a_crossing_contact_is_followed_from_the_scans_and_passed_behind():
    # 45 m ahead, 22 m west of the path (clear of the band), crossing east at 0.5 m/s: on the path at t = 44 s,
    # when the vehicle gets there. A still obstacle there would need no penalty.
    crossing = ObstacleWorld(spheres=(Sphere((45.0, -22.0, 0.0), 3.0, (0.0, 0.5, 0.0)),))
    avoidance, penalties = approach(crossing, 10.0)
    track = avoidance._tracks[0]
    assert track.moving and track.velocity == pytest.approx((0.0, 0.5), abs=1e-6)
    assert track.circle[3] == pytest.approx(3.0, abs=1e-6)
    # at t = 10 s it is 32 m ahead: abreast from t ≈ 42 s to 49 s, it spans y_ec ∈ [−4, 7.5] meanwhile; its
    # left side is the nearer, so the vehicle passes left of it, behind it: y_ed = −4 − y_es
    assert avoidance.latched and penalties[-1] == pytest.approx(-6.0, abs=1e-6)
    _, blind = approach(crossing, 10.0, timed=False)
    assert max(map(abs, blind)) == 0.0                   # taken as still, it is clear of the path: no penalty
    still = ObstacleWorld(spheres=(Sphere((45.0, -22.0, 0.0), 3.0),))
    assert approach(still, 10.0)[1][-1] == 0.0


def test_a_contact_moving_away_faster_than_the_vehicle_is_judged_where_it_is():
    # 15 m ahead, 5 m right of the path (3 m beyond y_es), running away at 1.5 m/s and drifting towards the path
    # at 0.1 m/s: the vehicle never reaches it, so it is judged where it is (swept over the 60 s horizon it
    # would stand on the path)
    ahead = ObstacleWorld(spheres=(Sphere((15.0, 8.0, 0.0), 3.0, (1.5, -0.1, 0.0)),))
    avoidance, penalties = approach(ahead, 6.0)
    assert avoidance._tracks[0].moving and max(map(abs, penalties)) == 0.0


def test_a_moving_contact_out_of_the_fan_is_carried_on_at_its_velocity():
    world = ObstacleWorld(spheres=(Sphere((45.0, -22.0, 0.0), 3.0, (0.0, 0.5, 0.0)),))
    avoidance, _ = approach(world, 10.0)
    track = avoidance._tracks[0]
    np.testing.assert_allclose(track.now(10.0).mean(axis=0), (45.0, -17.0), atol=1e-6)   # the circle's centre
    np.testing.assert_allclose(track.now(20.0).mean(axis=0), (45.0, -12.0), atol=1e-6)


def test_a_few_degrees_of_a_large_circle_are_no_sighting():
    # a box's face that the hull's range noise bends: 4.4 m of a 32 m circle (8°) fits within the residual, and
    # would be remembered as a disc of 32 m; 40° of the same circle is a sighting
    def arc(degrees: float) -> np.ndarray:
        bearings = np.radians(np.linspace(180.0 - degrees / 2.0, 180.0 + degrees / 2.0, 9))
        return np.column_stack((60.0 + 32.0 * np.cos(bearings), 32.0 * np.sin(bearings)))

    assert fit_circle(arc(8.0)) is None
    assert fit_circle(arc(40.0)) == pytest.approx((60.0, 0.0, 32.0), abs=1e-6)


def _arc_track(radii: list[float], speed: float, judged: list[bool] | None = None):
    """A track sighted every PERIOD: the near 60° of a circle about (40 − speed·t, 0), of the radius of each scan;
    ``judged`` gets whether it was taken for moving after each."""
    from auv_guidance.avoidance import _Track

    track, settings = _Track(0), AvoidanceSettings()
    judged = [] if judged is None else judged
    bearings = np.radians(np.linspace(150.0, 210.0, 7))          # the side that faces a vehicle to the south
    for k, radius in enumerate(radii):
        t = k * PERIOD
        hits = np.column_stack((40.0 - speed * t + radius * np.cos(bearings), radius * np.sin(bearings)))
        track.add(hits, np.zeros(len(hits)), t)
        track.observe(t, hits, np.zeros(len(hits)), settings)
        judged.append(track.moving)
    return track


def test_a_slice_that_shrinks_is_no_motion_and_a_steady_one_moving_as_much_is():
    # the fan fixed to a pitching hull cuts a still sphere ever nearer its rim: the slice shrinks (9 → 6.8 m in
    # 4.5 s, as a 9.3 m sphere's did in hard sample 29) and its centre slides towards the vehicle at 0.2 m/s -- the
    # same centres as a contact coming down the leg at 0.2 m/s, which a steady slice of 9 m is judged to be
    judged: list[bool] = []
    _arc_track(list(np.linspace(9.0, 6.8, 10)), 0.2, judged)
    assert not any(judged)
    steady = _arc_track([9.0] * 10, 0.2)
    assert steady.moving and steady.velocity == pytest.approx((-0.2, 0.0), abs=1e-6)
    # a judgement made on a steady slice stands while the slice changes: the contact is still carried on
    changing = _arc_track([9.0] * 10 + list(np.linspace(9.0, 7.2, 10)), 0.2)
    assert changing.moving and changing.velocity == pytest.approx((-0.2, 0.0), abs=1e-6)


def test_a_moving_circle_keeps_the_hits_of_the_scan_beside_its_last_fitted_circle():
    # the first scan after a motion was judged whose hits fit no circle (two beams): the memory is the circle
    # fitted a scan earlier, carried on, and the two hits where the sonar saw them
    track = _arc_track([9.0] * 10, 0.2)
    t = 10 * PERIOD
    hits = np.array([(40.0 - 0.2 * t - 9.0, 0.0), (40.0 - 0.2 * t - 8.9, 1.0)])
    track.add(hits, np.zeros(2), t)
    track.observe(t, hits, np.zeros(2), AvoidanceSettings())
    assert track.moving and track.seen_at == pytest.approx(t - PERIOD)
    now = track.now(t)
    assert all(np.min(np.hypot(*(now - hit).T)) < 1e-12 for hit in hits)   # where the sonar sees them
    assert len(track.points) >= 36


def test_the_motion_settings_are_range_checked():
    with pytest.raises(ValueError, match="moving_speed"):
        AvoidanceSettings(moving_speed=0.0)
    with pytest.raises(ValueError, match="motion_window"):
        AvoidanceSettings(motion_window=0.1)


# ---- missions: the sonar only, every method, clearance against the moving surfaces ---------------------

def _crossing(speed: float, direction: int, late: float = 0.0, along: float = 0.0, meet: float = 60.0) -> dict:
    """One leg north at 10 m depth; a contact crossing it at ``speed`` (``direction`` +1: towards east) that
    stands on it at ξ = ``meet`` when the vehicle gets there (about t = meet + 5 s), ``late`` seconds later;
    ``along``: its speed along the leg (negative: head-on). The leg ends 22 m beyond: the mission is done 12 m
    past the contact (the acceptance radius is 10 m)."""
    arrival = meet + 5.0 + late
    end = meet + 22.0
    return {"name": "crossing", "surge_speed": 1.0, "acceptance_radius": 10.0, "safe_distance": 2.0,
            "max_time": 150.0, "start": {"position": [0.0, 0.0, 10.0], "pitch": 0.0, "yaw": 0.0},
            "waypoints": [[20, 0, 10], [end, 0, 10]],
            "obstacles": [{"center": [meet - along * arrival, -direction * speed * arrival, 10.0], "radius": 3.0,
                           "velocity": [along, direction * speed, 0.0]}]}


CASES = [("west to east at 0.5 m/s", _crossing(0.5, 1)), ("east to west at 0.5 m/s, 6 s late", _crossing(0.5, -1, 6.0)),
         ("head-on at 0.3 m/s", _crossing(0.0, 1, along=-0.3))]


@pytest.mark.parametrize("method", ["los_pid", "los_smc", "mpc_smc"])
@pytest.mark.parametrize("case, scenario", CASES, ids=[c for c, _ in CASES])
def test_a_contact_crossing_or_coming_down_the_path_is_avoided_with_the_safe_distance_less_half_a_metre(
        method, case, scenario):
    result = run_direct(parse_scenario(scenario), method, Path(PARAMS_FILE), stop_on_contact=False)
    data = result.mission_data(method)
    _, hull = mission_clearances(data, in_mission(data))
    assert result.completed and not result.collided and result.latches >= 1
    assert hull.min() >= scenario["safe_distance"] - 0.5, f"{case}: {hull.min():.2f} m"
    # the report measures against the moving surface as the simulator does: both find the same least clearance
    assert metrics(data)["min_hull_clearance_m"] == pytest.approx(result.min_hull_clearance, abs=1e-9)


def test_through_the_dds_graph_a_crossing_contact_is_recorded_moving_and_reported_as_the_direct_run_reports_it(
        tmp_path):
    """The processes runtime (DDS, one process per node) against the direct one: the same odometry bytes, the
    obstacle's markers stamped with every scan where it stood, and the same report of the moving contact."""
    scenario = tmp_path / "crossing.yaml"
    scenario.write_text(yaml.safe_dump(_crossing(0.5, 1, meet=35.0)))
    bags = {runtime: tmp_path / f"{runtime}.mcap" for runtime in ("processes", "direct")}
    for runtime, bag in bags.items():
        result = launch_runtime(scenario, "los_smc", runtime, bag)
        assert result.returncode == 0, (runtime, result.stderr[-3000:])
    graph, direct = odometry(bags["processes"]), odometry(bags["direct"])
    assert len(direct) - 5 <= len(graph) <= len(direct) and graph == direct[:len(graph)]
    with BagReader(bags["processes"]) as reader:
        stamps = [log_time for _, _, _, log_time, _ in reader.messages([interface.OBSTACLES])]
    assert len(stamps) > 80  # once at the start, then with each of the ~100 scans
    reports = {runtime: metrics(load_mission(bag)[0]) for runtime, bag in bags.items()}
    assert reports["processes"]["obstacle_1_speed_m_s"] == pytest.approx(0.5, abs=1e-9)
    assert reports["processes"]["obstacle_1_clearance_m"] >= 1.5
    for name, value in reports["direct"].items():
        if not name.startswith("guidance_step_ms"):
            assert reports["processes"][name] == value, name


def test_with_range_noise_a_still_obstacle_is_rarely_and_briefly_taken_for_a_moving_one():
    """Noise moves the centres fitted to a small arc by decimetres, and a speed fitted from them passed for motion:
    in a campaign (2026-12-21) two still obstacles were carried off as moving contacts, and one was hit. A
    sighting whose radius disagrees with the recent ones is dropped, and a speed within 3 standard errors of its
    own fit is no motion. Over 45 approaches to a still sphere (σ 2-5 cm, r 2-3 m, 70 s each) the first build
    took it for moving in 17, for up to 12 scans; now in at most 7, for at most 3 scans in a row."""
    flagged, longest = 0, 0
    for noise in (0.02, 0.03, 0.05):
        for seed in range(5):
            for radius, east in ((2.0, 2.0), (2.5, 3.0), (3.0, -2.0)):
                sonar, avoidance = Sonar(SonarSettings(range_noise=noise, seed=seed)), ObstacleAvoidance()
                world, run, worst = ObstacleWorld(spheres=(Sphere((80.0, east, 0.0), radius),)), 0, 0
                for k in range(141):
                    t = k * PERIOD
                    avoidance.update(sonar.scan(world, SPEED * t, 0.0, 0.0, 0.0), ANGLES, SPEED * t, 0.0, 0.0, 0,
                                     0.0, 0.0, 0.0, t, SPEED)
                    run = run + 1 if any(track.moving for track in avoidance._tracks) else 0
                    worst = max(worst, run)
                flagged += worst > 0
                longest = max(longest, worst)
    assert flagged <= 7 and longest <= 3, (flagged, longest)


@pytest.mark.parametrize("noise", [0.0, 0.02])
def test_a_box_coming_down_the_leg_is_followed_by_registering_its_faces_and_a_still_one_stays_still(noise):
    """A box is no circle: its motion comes from registering the faces it shows scan to scan (point to line, against
    a scan a second older). Coming head-on at 0.3 m/s it is followed within 0.05 m/s; still, it is never taken for
    moving -- over 6 noise seeds and a dropout rate of 10 %. (Along its one visible face a box's motion is not
    observed: docs/avoidance.md, the aperture problem.)"""
    for seed in range(6):
        for velocity in ((-0.3, 0.0, 0.0), (0.0, 0.0, 0.0)):
            sonar = Sonar(SonarSettings(range_noise=noise, dropout_probability=0.1 if noise else 0.0, seed=seed))
            world = ObstacleWorld(boxes=(Box((25.0, -12.0, -5.0), (30.0, -7.0, 5.0), velocity),))
            avoidance, _ = approach(world, 12.0, sonar=sonar)
            (track,) = avoidance._tracks
            assert track.moving == (velocity[0] != 0.0), (seed, velocity, track.velocity)
            if track.moving:
                np.testing.assert_allclose(track.velocity, velocity[:2], atol=0.05)
