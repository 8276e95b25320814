"""The plant's kinematics and the sonar's near rule against references outside the code (issue 13, item 1).

The physics tests check speeds, rates and angles; these check where the vehicle goes (position, depth,
heading) against Fossen's kinematics worked by hand and against analytic motion, and the sonar's −inf for
a hit closer than range_min against hand-worked ray-sphere geometry.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from auv_model.remus100 import Remus100
from auv_model.state import Actuators, VehicleState
from auv_model.world import ObstacleWorld, Sphere
from auv_sim.plant import Plant, derivatives, pack_coefficients
from auv_sonar.sonar import Sonar, SonarSettings

NORTH, EAST, DOWN, THETA, PSI, U, V, W, Q, R = range(10)
STEP_NS = 20_000_000  # the dynamics controller's 0.02 s
SECOND_NS = 1_000_000_000
FULL_SPEED = 157.08   # 1500 rpm in rad/s


# --- plant kinematics -------------------------------------------------------------------------------


def test_kinematics_match_fossen_5dof_worked_by_hand():
    """Fossen 2011 (Handbook of Marine Craft Hydrodynamics), §2.2: η' = J_Θ(η) ν with φ = p = 0 -- docs/design.md §1,
    kinematics (1) -- worked by hand.

    θ = 30° (nose up), ψ = 60°, u = 2, v = 0.5, w = 0.2 m/s, q = 0.1, r = 0.2 rad/s:
      ξ' = u cψ cθ − v sψ + w cψ sθ = 2·½·(√3/2) − 0.5·(√3/2) + 0.2·½·½ = √3/4 + 0.05 = 0.48301
      η' = u sψ cθ + v cψ + w sψ sθ = 2·(√3/2)² + 0.5·½ + 0.2·(√3/2)·½ = 1.75 + √3/20 = 1.83660
      ζ' = −u sθ + w cθ = −2·½ + 0.2·(√3/2) = −1 + √3/10 = −0.82679
      θ' = q = 0.1,  ψ' = r / cθ = 0.2 / (√3/2) = 0.4/√3 = 0.23094
    Nose up and moving forward, the vehicle climbs: the depth rate is negative.
    """
    x = VehicleState(north=3.0, east=-4.0, down=12.0, pitch=math.radians(30.0), yaw=math.radians(60.0),
                     surge=2.0, sway=0.5, heave=0.2, pitch_rate=0.1, yaw_rate=0.2).as_array()
    xdot = derivatives(x, Actuators(), pack_coefficients(Remus100()))
    assert xdot[:5] == pytest.approx([0.48301, 1.83660, -0.82679, 0.1, 0.23094], abs=1e-5)


def coasting_vehicle() -> Remus100:
    """REMUS with no hydrodynamic force (every hydrodynamic coefficient × 0) and no righting moment (z_g = 0).

    With the propeller off nothing acts on it, so by Newton's first law a state with q = r = 0 keeps its
    body velocity and attitude, and the pose moves along an analytic straight line.
    """
    return dataclasses.replace(Remus100().scaled(0.0), cg_below_cb=0.0)


def test_accelerations_are_prestero_5dof_written_out_term_by_term():
    """M ν' = F at a state where every velocity, the pitch, both fins and the propeller are non-zero.

    Written out here from the coefficients' names, not from the packed vector: Fossen's rigid-body
    equations for x_g = y_g = 0 with p = 0 (m(u' − vr + wq + z_g q') = X, m(v' + ur + z_g qr) = Y,
    m(w' − uq − z_g q²) = Z, I_y q' + m z_g(u' − vr + wq) = M, I_z r' = N) plus Prestero's hydrodynamic
    terms (ch. 4; the combined u·r, u·q, u·w, u·v coefficients with the Munk terms folded in) and the
    added-mass Coriolis terms of surge, −Y_v̇ vr + Z_ẇ wq. M holds the added masses, the m z_g
    couplings of surge and pitch and the sway-yaw, heave-pitch cross terms, all with Prestero's signs.
    """
    p = Remus100()
    theta, u, v, w, q, r = 0.2, 1.3, 0.11, -0.07, 0.05, -0.09
    n, delta_s, delta_r = 120.0, 0.1, -0.15
    mzg = p.mass * p.cg_below_cb
    mass = np.array([
        [p.mass - p.added_mass_surge, 0.0, 0.0, mzg, 0.0],
        [0.0, p.mass - p.added_mass_sway, 0.0, 0.0, -p.added_mass_sway_yaw],
        [0.0, 0.0, p.mass - p.added_mass_heave, -p.added_mass_heave_pitch, 0.0],
        [mzg, 0.0, -p.added_mass_pitch_heave, p.inertia_pitch - p.added_inertia_pitch, 0.0],
        [0.0, -p.added_mass_yaw_sway, 0.0, 0.0, p.inertia_yaw - p.added_inertia_yaw]])
    surge = ((p.mass - p.added_mass_sway) * v * r - (p.mass - p.added_mass_heave) * w * q
             + p.surge_drag * u * abs(u) + p.propeller_thrust * n * abs(n)
             + p.surge_from_pitch_rate * q * q + p.surge_from_yaw_rate * r * r)
    sway = ((p.sway_from_surge_yaw - p.mass) * u * r + p.sway_lift * u * v + p.sway_crossflow * v * abs(v)
            + p.sway_from_yaw_rate * r * abs(r) + p.rudder_sway * u * u * delta_r - mzg * q * r)
    heave = ((p.heave_from_surge_pitch + p.mass) * u * q + p.heave_lift * u * w + p.heave_crossflow * w * abs(w)
             + p.heave_from_pitch_rate * q * abs(q) + p.sternplane_heave * u * u * delta_s + mzg * q * q)
    pitch = (p.pitch_from_surge_heave * u * w + p.pitch_damping * u * q + p.pitch_crossflow * q * abs(q)
             + p.pitch_from_heave * w * abs(w) + p.sternplane_pitch * u * u * delta_s
             - p.cg_below_cb * p.weight * math.sin(theta) + mzg * (v * r - w * q))
    yaw = (p.yaw_from_surge_sway * u * v + p.yaw_damping * u * r + p.yaw_crossflow * r * abs(r)
           + p.yaw_from_sway * v * abs(v) + p.rudder_yaw * u * u * delta_r)
    expected = np.linalg.solve(mass, [surge, sway, heave, pitch, yaw])
    x = VehicleState(pitch=theta, surge=u, sway=v, heave=w, pitch_rate=q, yaw_rate=r).as_array()
    got = derivatives(x, Actuators(n, delta_s, delta_r), pack_coefficients(p))[U:]
    assert got == pytest.approx(expected, rel=1e-12, abs=1e-15)


def test_a_state_built_from_integers_or_any_sequence_is_float():
    assert VehicleState(*range(10)).as_array().dtype == np.float64      # every field an int (YAML)
    assert VehicleState.from_sequence(range(10)) == VehicleState(*map(float, range(10)))
    assert all(type(value) is float for value in dataclasses.astuple(VehicleState.from_sequence(range(10))))
    assert VehicleState().is_finite()
    for field in dataclasses.fields(VehicleState):
        assert not VehicleState(**{field.name: math.nan}).is_finite(), field.name


def test_coasting_straight_run_advances_u_t_along_the_nose_and_climbs_when_pitched_up():
    """Geometry: a body moving at u along its nose (θ = +10° nose up, ψ = 30°) for t = 10 s is displaced by
    u t along the nose: north u t cθ cψ, east u t cθ sψ, and it rises u t sθ (the depth *decreases*).

    u = 1.5 m/s: u t = 15 m; 15 cos10° cos30° = 12.79303, 15 cos10° sin30° = 7.38606, 15 sin10° = 2.60472.
    """
    plant = Plant(coasting_vehicle())
    x0 = VehicleState(north=100.0, east=50.0, down=20.0, pitch=math.radians(10.0), yaw=math.radians(30.0),
                      surge=1.5).as_array()
    x = plant.advance(x0, Actuators(), 0, 10 * SECOND_NS)
    assert x[[U, V, W, Q, R]] == pytest.approx([1.5, 0.0, 0.0, 0.0, 0.0], abs=1e-12)   # nothing acts
    assert x[[THETA, PSI]] == pytest.approx(x0[[THETA, PSI]], abs=1e-12)
    assert x[:3] == pytest.approx([100.0 + 12.79303, 50.0 + 7.38606, 20.0 - 2.60472], abs=1e-5)


def test_coasting_heave_and_sway_move_along_the_body_axes():
    """Geometry: body z (down) at θ = +10° points forward-down: w t moves north w t sθ cψ, east w t sθ sψ and
    down w t cθ; body y (starboard) at ψ = 30° points (−sψ, cψ): v t moves north −v t sψ and east v t cψ.

    ψ = 30°, t = 10 s, w = 0.2 m/s (w t = 2 m), v = 0.3 m/s (v t = 3 m), u = 0:
      north = 2 sin10° cos30° − 3 sin30° = 0.30077 − 1.5 = −1.19923
      east  = 2 sin10° sin30° + 3 cos30° = 0.17365 + 2.59808 = 2.77172
      down  = 2 cos10° = 1.96962
    (With v ≠ 0 and q = r = 0, the rigid-body Coriolis terms m v r and m w q vanish: ν stays constant.)
    """
    plant = Plant(coasting_vehicle())
    x0 = VehicleState(pitch=math.radians(10.0), yaw=math.radians(30.0), sway=0.3, heave=0.2).as_array()
    x = plant.advance(x0, Actuators(), 0, 10 * SECOND_NS)
    assert x[[U, V, W, Q, R]] == pytest.approx([0.0, 0.3, 0.2, 0.0, 0.0], abs=1e-12)
    assert x[:3] == pytest.approx([-1.19923, 2.77172, 1.96962], abs=1e-5)


def run(plant: Plant, seconds: float, command, x: np.ndarray, t_ns: int = 0) -> tuple[np.ndarray, int]:
    """Step ``plant`` for ``seconds`` with ``command(x)`` every 0.02 s; returns the state and the time."""
    for _ in range(round(seconds / 0.02)):
        x = plant.advance(x, command(x), t_ns, STEP_NS)
        t_ns += STEP_NS
    return x, t_ns


@pytest.fixture(scope="module")
def steady_turn() -> list[np.ndarray]:
    """REMUS at full propeller, rudder 10°, held level (δ_s = 2θ + 2q), sampled every 2 s over 20 s after
    it has settled for 40 s."""
    plant = Plant()
    command = lambda x: Actuators(FULL_SPEED, 2.0 * x[THETA] + 2.0 * x[Q], math.radians(10.0))  # noqa: E731
    x, t_ns = run(plant, 40.0, command, VehicleState(surge=1.5).as_array())
    samples = [x]
    for _ in range(10):
        x, t_ns = run(plant, 2.0, command, x, t_ns)
        samples.append(x)
    return samples


def test_steady_turn_track_is_a_circle_of_radius_speed_over_yaw_rate(steady_turn):
    """Geometry of a steady turn: the track is a circle of radius R = U/|r| (U = √(u² + v²), the speed over
    ground of the centre of buoyancy; the sideslip v is small, so R ≈ u/|r|), its centre at R on the side
    of the turn, perpendicular to the course χ = ψ + atan2(v, u); positive rudder turns to port (r < 0).
    """
    x = steady_turn[0]
    speed, r = math.hypot(x[U], x[V]), x[R]
    assert r < -0.1  # a well-developed port turn
    radius = speed / abs(r)
    course = x[PSI] + math.atan2(x[V], x[U])
    starboard = np.array([-math.sin(course), math.cos(course)])
    centre = x[:2] + (speed / r) * starboard                    # r < 0: the centre lies to port
    for sample in steady_turn[1:]:
        assert np.hypot(*(sample[:2] - centre)) == pytest.approx(radius, abs=1e-3)
        assert abs(sample[DOWN]) < 0.05                          # held level: the depth stays


def test_steady_turn_heading_advances_at_the_yaw_rate(steady_turn):
    """Kinematics ψ' = r / cos θ (Fossen 2011, §2.2; θ ≈ 0 here): over 20 s the heading changes by r · 20 s, and
    the course of the track (from successive positions, 2 s apart) turns at the same rate."""
    first, last = steady_turn[0], steady_turn[-1]
    assert last[PSI] - first[PSI] == pytest.approx(first[R] * 20.0, rel=5e-4)
    chords = np.diff(np.array([s[:2] for s in steady_turn]), axis=0)
    bearings = np.unwrap(np.arctan2(chords[:, 1], chords[:, 0]))
    assert np.diff(bearings) == pytest.approx(np.full(len(bearings) - 1, first[R] * 2.0), rel=1e-3)


def test_pitched_up_steady_run_climbs_at_speed_times_sine_of_the_flight_path_angle():
    """Geometry of steady flight: the centre of buoyancy moves at U = √(u² + w²) along the flight path angle
    γ = θ − α, α = atan2(w, u) the angle of attack, so the depth falls at U sin γ when γ > 0.

    REMUS at full propeller with the stern planes holding θ near +10° (δ_s = 2(θ − 10°) + 2q) climbs.
    """
    plant = Plant()
    target = math.radians(10.0)
    command = lambda x: Actuators(FULL_SPEED, 2.0 * (x[THETA] - target) + 2.0 * x[Q], 0.0)  # noqa: E731
    x, t_ns = run(plant, 40.0, command, VehicleState(down=30.0, surge=1.5).as_array())
    later, _ = run(plant, 10.0, command, x, t_ns)
    gamma = x[THETA] - math.atan2(x[W], x[U])
    assert x[THETA] > 0.05 and gamma > 0.05                     # nose up and climbing
    climb = math.hypot(x[U], x[W]) * math.sin(gamma) * 10.0
    assert x[DOWN] - later[DOWN] == pytest.approx(climb, rel=5e-4)
    assert later[NORTH] - x[NORTH] == pytest.approx(math.hypot(x[U], x[W]) * math.cos(gamma) * 10.0, rel=5e-4)


# --- sonar near rule -------------------------------------------------------------------------------


def ray_sphere_range(distance: float, radius: float, angle: float) -> float:
    """Hand-worked first hit of a beam at ``angle`` from the line to the centre of a circle ``distance``
    away: t = D cos α − √(r² − D² sin² α); +inf where the beam misses (D |sin α| > r) or looks away."""
    across = distance * math.sin(angle)
    if abs(across) > radius or math.cos(angle) <= 0.0:
        return math.inf
    return distance * math.cos(angle) - math.sqrt(radius * radius - across * across)


NEAR_WORLD = ObstacleWorld(spheres=(Sphere((5.05, 0.0, 3.0), 5.0),))  # surface 0.05 m ahead of the origin


def test_beams_hitting_closer_than_range_min_read_negative_infinity():
    """REP 117: a detection closer than range_min reads −inf; no return reads +inf.

    The vehicle at the origin, depth 3 m, facing north, 0.05 m outside a sphere of radius 5 (centre 5.05 m
    ahead). By hand, t(α) = 5.05 cos α − √(25 − 5.05² sin² α): t(0°) = 0.05, t(57°) = 0.0929 (< 0.1),
    t(60°) = 0.1015 (> 0.1), t(81°) = 0.4413; the silhouette ends at asin(5/5.05) = 81.93°. So with
    range_min = 0.1 the 39 beams within ±57° read −inf, the 16 at 60° … 81° read t(α), the 6 at 84° … 90°
    read +inf.
    """
    sonar = Sonar(SonarSettings(range_min=0.1))
    ranges = sonar.scan(NEAR_WORLD, 0.0, 0.0, 3.0, 0.0)
    expected = np.array([ray_sphere_range(5.05, 5.0, a) for a in sonar.relative_angles])
    expected[expected < 0.1] = -np.inf
    assert np.count_nonzero(np.isneginf(ranges)) == 39
    assert np.count_nonzero(np.isfinite(ranges)) == 16
    assert np.count_nonzero(np.isposinf(ranges)) == 6
    assert np.all(np.isneginf(ranges[11:50]))                      # beams −57° … +57°
    assert ranges[[10, 50]] == pytest.approx([0.10155, 0.10155], abs=1e-5)   # ±60°
    assert ranges[[3, 57]] == pytest.approx([0.44130, 0.44130], abs=1e-5)    # ±81°
    finite = np.isfinite(expected)
    assert np.array_equal(np.isneginf(ranges), np.isneginf(expected))
    assert np.array_equal(np.isposinf(ranges), np.isposinf(expected))
    assert ranges[finite] == pytest.approx(expected[finite], abs=1e-9)


def test_with_range_min_below_the_distance_the_same_beams_read_finite_ranges():
    """REP 117: only a detection closer than range_min is −inf. With range_min = 0.01 m < 0.05 m every beam
    inside the silhouette (±81°, 55 beams) reads its hand-worked range t(α), the centre beam 0.05 m."""
    sonar = Sonar(SonarSettings(range_min=0.01))
    ranges = sonar.scan(NEAR_WORLD, 0.0, 0.0, 3.0, 0.0)
    expected = np.array([ray_sphere_range(5.05, 5.0, a) for a in sonar.relative_angles])
    assert not np.any(np.isneginf(ranges))
    assert np.count_nonzero(np.isfinite(ranges)) == 55
    assert ranges[30] == pytest.approx(0.05, abs=1e-9)
    assert ranges[31] == pytest.approx(0.050069, abs=1e-6)         # t(3°)
    assert np.array_equal(np.isposinf(ranges), np.isposinf(expected))
    finite = np.isfinite(expected)
    assert ranges[finite] == pytest.approx(expected[finite], abs=1e-9)
