"""Path-frame errors (5)–(9), leg switching and the LOS law (11), (14) against hand calculations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv_guidance.los import LosGains, los_law
from auv_guidance.path import Leg, PathErrors, WaypointPath, error_rates, path_errors

PAPER_WAYPOINTS = [[10, 0, 0], [10, 30, 4], [-50, 30, 12], [-50, -30, 20], [10, -30, 28],
                   [40, -30, 28], [100, 30, 28], [130, 30, 28], [130, -30, 28], [100, -30, 28]]


def test_frame_angles_of_a_sloped_leg():
    leg = Leg.between(1, (10, 0, 0), (10, 30, 4))  # east and 4 m deeper over 30 m
    assert leg.path_yaw == pytest.approx(math.pi / 2)
    assert leg.path_pitch == pytest.approx(math.atan2(-4.0, 30.0))  # diving: θ_F < 0
    assert leg.length == pytest.approx(math.hypot(30.0, 4.0))
    assert np.allclose(leg.rotation @ leg.rotation.T, np.eye(3))


def test_vehicle_right_of_a_level_leg_has_positive_cross_track_error():
    leg = Leg.between(1, (0, 0, 5), (100, 0, 5))  # due north
    e = path_errors(leg, (30.0, 4.0, 5.0), 0.0, 0.0)  # 4 m east = right of a northbound path
    assert (e.along_track, e.cross_track, e.vertical) == pytest.approx((30.0, 4.0, 0.0))
    below = path_errors(leg, (30.0, 0.0, 8.0), 0.0, 0.0)
    assert below.vertical == pytest.approx(3.0)  # below the path: z_e > 0


def test_errors_on_a_sloped_leg_by_hand():
    leg = Leg.between(1, (0, 0, 0), (30, 0, -40))  # north and climbing: θ_F = atan2(40, 30)
    theta_f = math.atan2(40.0, 30.0)
    # a point 5 m along the leg, then 2 m along the path-frame z axis (below the path) and 3 m right
    along = np.array([30.0, 0.0, -40.0]) / 50.0
    z_axis = np.array([math.sin(theta_f), 0.0, math.cos(theta_f)])
    p = 5.0 * along + 2.0 * z_axis + np.array([0.0, 3.0, 0.0])
    e = path_errors(leg, p, theta_f + 0.1, 0.2)
    assert (e.along_track, e.cross_track, e.vertical) == pytest.approx((5.0, 3.0, 2.0))
    assert e.pitch == pytest.approx(0.1)
    assert e.yaw == pytest.approx(math.cos(theta_f) * 0.2)  # ψ_e = cos θ_F · (ψ − ψ_F), eq. (6)


@pytest.mark.parametrize("start, end", [((12.0, -7.0, 3.0), (-20.0, 31.0, 9.0)),     # south-east, descending
                                        ((-5.0, 40.0, 30.0), (25.0, 10.0, 22.0))])   # north-west, climbing
def test_errors_on_an_oblique_leg_against_the_leg_axes_built_by_geometry(start, end):
    """(8) against the path frame built from the leg itself, not from ψ_F, θ_F: x_F along p_k → p_{k+1},
    y_F horizontal and to the right of it (north-east-down: right of (d_n, d_e) is (−d_e, d_n)), z_F = x_F × y_F
    (below the path); (6) with ψ_F = atan2(d_e, d_n)."""
    p, q = np.array(start), np.array(end)
    leg = Leg.between(1, start, end)
    x_axis = (q - p) / np.linalg.norm(q - p)
    y_axis = np.array([-(q - p)[1], (q - p)[0], 0.0]) / math.hypot((q - p)[0], (q - p)[1])
    z_axis = np.cross(x_axis, y_axis)
    integers = Leg.between(1, (0, 0, 0), (10, 5, 2))                 # YAML gives integers
    assert integers.start.dtype == float and integers.end.dtype == float
    assert leg.length == pytest.approx(np.linalg.norm(q - p), rel=1e-12)
    assert leg.rotation == pytest.approx(np.array([x_axis, y_axis, z_axis]), abs=1e-12)
    for position in ((3.0, 4.0, 5.0), (-30.0, 12.0, 40.0), tuple(q + 2.0 * y_axis - 1.5 * z_axis)):
        d = np.array(position) - p
        e = path_errors(leg, position, 0.2, 2.0)
        assert (e.along_track, e.cross_track, e.vertical) == pytest.approx((d @ x_axis, d @ y_axis, d @ z_axis),
                                                                          abs=1e-9)
        psi_f = math.atan2((q - p)[1], (q - p)[0])
        theta_f = math.atan2(-(q - p)[2], math.hypot((q - p)[0], (q - p)[1]))
        assert e.pitch == pytest.approx(0.2 - theta_f, abs=1e-12)
        assert e.yaw == pytest.approx(math.cos(theta_f) * math.remainder(2.0 - psi_f, 2 * math.pi), abs=1e-12)


def test_yaw_error_wraps_across_north():
    leg = Leg.between(1, (0, 0, 0), (-10, -0.001, 0))  # heading almost due south, ψ_F ≈ −π
    e = path_errors(leg, (0, 0, 0), 0.0, math.pi - 0.05)
    assert abs(e.yaw) < 0.06


def test_error_rates_follow_the_error_model_9():
    e = PathErrors(0.0, 1.0, 0.5, 0.1, -0.2)
    cross, vertical = error_rates(e, 1.0, 0.05, -0.02)
    assert cross == pytest.approx(math.sin(-0.2) * math.cos(0.1) + 0.05 * math.cos(-0.2)
                                  - 0.02 * math.sin(-0.2) * math.sin(0.1))
    assert vertical == pytest.approx(-math.sin(0.1) - 0.02 * math.cos(0.1))


def test_leg_switches_in_the_acceptance_sphere_and_after_passing_the_end():
    path = WaypointPath(PAPER_WAYPOINTS, 10.0)
    assert path.leg.index == 1
    assert not path.update((10.0, 15.0, 2.0))
    assert path.update((10.0, 21.0, 3.0))  # 9.05 m from waypoint 2
    assert path.leg.index == 2
    # pushed 15 m off the path, it still advances once its along-track distance passes the leg
    assert path.update((-51.0, 45.0, 12.0))
    assert path.leg.index == 3


def test_the_acceptance_sphere_and_the_along_track_end_include_their_boundaries():
    """A leg away from the origin: on the sphere (distance = R_k) the waypoint is reached, and so it is when
    the along-track distance equals the leg's length; just short of either, it is not (exact in floats)."""
    path = WaypointPath([[5, 7, 3], [25, 7, 3], [25, 47, 3]], 8.0)
    assert path.waypoints.dtype == float and path.waypoints.tolist()[1] == [25.0, 7.0, 3.0]
    assert path.complete is False
    assert path.update((16.5, 7.0, 3.0)) is False               # 8.5 m short of waypoint 2
    assert path.update((17.0, 7.0, 3.0)) is True and path.leg.index == 2   # exactly on the sphere
    path = WaypointPath([[5, 7, 3], [25, 7, 3], [25, 47, 3]], 8.0)
    assert path.update((24.5, 16.0, 3.0)) is False              # 9.01 m from it, 19.5 m along
    assert path.update((25.0, 16.0, 3.0)) is True               # 9 m from it, exactly 20 m along
    path = WaypointPath([[5, 7, 3], [25, 7, 3]], 8.0)
    assert path.update((25.0, 7.0 + 9.0, 3.0)) is False and path.complete   # the last: no switch, complete


def test_an_oblique_climbing_leg_ends_where_its_along_track_distance_passes_its_length():
    """Leg p_1 = (5, 7, 3) → p_2 = (21, 19, −12): 25 m long, x_F = (0.64, 0.48, −0.6). Held 9 m to the right
    of the end (outside the 8 m sphere), the leg ends once x_e passes 25 m, not before."""
    start, end = np.array([5.0, 7.0, 3.0]), np.array([21.0, 19.0, -12.0])
    x_axis = (end - start) / 25.0
    right = np.array([-0.6, 0.8, 0.0])
    for along, switches in ((24.5, False), (25.5, True)):
        path = WaypointPath([start, end, end + 30.0 * right], 8.0)
        assert path.update(start + along * x_axis + 9.0 * right) is switches, along


def test_mission_completes_when_the_last_waypoint_is_accepted():
    path = WaypointPath([[0, 0, 0], [50, 0, 0], [50, 50, 0]], 5.0)
    path.update((46.0, 0.0, 0.0))
    assert path.leg.index == 2 and not path.complete
    path.update((50.0, 46.0, 0.0))
    assert path.complete


def test_bad_paths_are_rejected():
    with pytest.raises(ValueError, match="zero length"):
        WaypointPath([[0, 0, 0], [0, 0, 0], [1, 1, 1]], 1.0)
    with pytest.raises(ValueError, match="two"):
        WaypointPath([[0, 0, 0]], 1.0)
    with pytest.raises(ValueError, match="non-finite"):
        WaypointPath([[0, 0, 0], [math.nan, 1, 1]], 1.0)
    with pytest.raises(ValueError, match="3-D waypoints"):
        WaypointPath([[0, 0], [10, 0], [10, 10]], 1.0)
    with pytest.raises(ValueError, match="acceptance radius"):
        WaypointPath([[0, 0, 0], [10, 0, 0]], 0.0)
    assert WaypointPath([[0, 0, 0], [0.5, 0, 0]], 1.0).leg.length == 0.5   # short legs are legal


def test_los_law_by_hand_on_a_level_leg():
    gains = LosGains()
    e = PathErrors(0.0, 3.0, -1.0, 0.05, 0.1)  # 3 m right, 1 m above, nose 0.05 up, 0.1 right
    cmd = los_law(gains, e, 0.0, 0.0, 0.05, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    psi_ed = -math.atan(3.0 / 10.0)
    theta_ed = math.atan(-1.0 / 10.0)
    y_rate = math.sin(0.1) * math.cos(0.05)
    z_rate = -math.sin(0.05)
    psi_ed_rate = -10.0 * y_rate / (100.0 + 9.0)
    theta_ed_rate = 10.0 * z_rate / (100.0 + 1.0)
    assert cmd.yaw_reference == pytest.approx(psi_ed)
    assert cmd.pitch_reference == pytest.approx(theta_ed)
    assert cmd.pitch_rate == pytest.approx(theta_ed_rate + 0.2 * (theta_ed - 0.05))
    assert cmd.yaw_rate == pytest.approx(math.cos(0.05) * (psi_ed_rate + 0.2 * (psi_ed - 0.1)))


def test_right_of_the_path_turns_left_and_below_the_path_pitches_up():
    cmd = los_law(LosGains(), PathErrors(0.0, 5.0, 4.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    assert cmd.yaw_rate < 0.0    # r < 0: to port, back towards the path
    assert cmd.pitch_rate > 0.0  # q > 0: nose up, back up to the path


def test_penalty_shifts_the_line_followed():
    on_path = PathErrors(0.0, 0.0, 0.0, 0.0, 0.0)
    cmd = los_law(LosGains(), on_path, 5.6, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    assert cmd.yaw_rate > 0.0  # y_ed = +5.6 (pass right): steer right of the path


def test_los_rates_are_the_time_derivatives_along_the_motion():
    """θ_ed', ψ_ed' and q_d', r_d' against a finite difference of a kinematic motion (u, v, w, q, r held):
    on a level leg the error model (9) is exact, so the reference is Fossen's kinematics (1) and the path
    errors (6), (8)."""
    gains = LosGains()
    leg = Leg.between(1, (0, 0, 0), (100, 0, 0))
    u, v, w, q, r = 1.0, 0.03, 0.02, 0.01, -0.02

    def at(t: float):
        # kinematics (1): θ' = q, ψ' = r / cos θ; midpoint rule, exact enough for a small t
        th_m = 0.05 + q * t / 2
        ps_m = 0.2 + r * t / (2 * math.cos(th_m))
        theta, psi = 0.05 + q * t, 0.2 + r * t / math.cos(th_m)
        pos = np.array([2.0, 3.0, 1.0]) + t * np.array([
            u * math.cos(ps_m) * math.cos(th_m) - v * math.sin(ps_m) + w * math.cos(ps_m) * math.sin(th_m),
            u * math.sin(ps_m) * math.cos(th_m) + v * math.cos(ps_m) + w * math.sin(ps_m) * math.sin(th_m),
            -u * math.sin(th_m) + w * math.cos(th_m)])
        return los_law(gains, path_errors(leg, pos, theta, psi), 0.0, 0.0, theta, 0.0, u, v, w, q, r)

    assert_rates_are_central_differences(at)


def test_los_rates_on_a_climbing_leg_with_penalties_follow_the_error_model():
    """The same on a climbing leg (θ_F = 0.3), with both penalties set, a large pitch error and heave, so
    that every cos θ_F, heave and z̄_e term of (11), (14) and of their rates is weighed. Off a level leg
    the paper's error model (9) with ψ_e' = r cos θ_F / cos θ (7) is an approximation of the kinematics
    (ψ_e = cos θ_F · (ψ − ψ_F) is one), and the law differentiates along the model: so the reference
    integrates (7), (9) themselves, written out here (midpoint rule)."""
    gains = LosGains()
    theta_f = 0.3
    u, v, w, q, r = 1.2, -0.08, 0.15, 0.04, 0.06
    y0, z0, th0, ps0 = 3.0, -4.0, -0.4, 0.5          # y_e, z_e, θ_e, ψ_e

    def at(t: float):
        th_m = th0 + q * t / 2
        ps_m = ps0 + r * math.cos(theta_f) / math.cos(th_m + theta_f) * t / 2
        y = y0 + t * (u * math.sin(ps_m) * math.cos(th_m) + v * math.cos(ps_m) + w * math.sin(ps_m) * math.sin(th_m))
        z = z0 + t * (-u * math.sin(th_m) + w * math.cos(th_m))
        th_e = th0 + q * t
        ps_e = ps0 + t * r * math.cos(theta_f) / math.cos(th_m + theta_f)
        errors = PathErrors(along_track=0.0, cross_track=y, vertical=z, pitch=th_e, yaw=ps_e)
        return los_law(gains, errors, 2.5, -1.5, th_e + theta_f, theta_f, u, v, w, q, r)

    assert_rates_are_central_differences(at)


def assert_rates_are_central_differences(at, h: float = 1e-4) -> None:
    now, ahead, behind = at(0.0), at(h), at(-h)
    for value, rate, rel in (("yaw_reference", "yaw_reference_rate", 1e-4),
                             ("pitch_reference", "pitch_reference_rate", 1e-4),
                             ("yaw_rate", "yaw_rate_rate", 1e-3), ("pitch_rate", "pitch_rate_rate", 1e-3)):
        difference = (getattr(ahead, value) - getattr(behind, value)) / (2 * h)
        assert getattr(now, rate) == pytest.approx(difference, rel=rel, abs=1e-7), rate


def test_los_law_by_hand_on_a_climbing_leg_with_both_penalties():
    """(11), (14) worked by hand where θ_F ≠ 0 and z_ed ≠ 0: z̄_e = z_e − z_ed, ȳ_e = y_e − y_ed and
    r_d = (cos θ / cos θ_F)(ψ_ed' + k_r ψ̃_e); the vehicle holds still (u = v = w = 0), so ψ_ed' = θ_ed' = 0."""
    gains = LosGains()   # Δθ = Δψ = 10 m, k_q = k_r = 0.2
    errors = PathErrors(along_track=5.0, cross_track=4.0, vertical=3.0, pitch=0.1, yaw=-0.2)
    theta, theta_f = 0.3, 0.5
    c = los_law(gains, errors, 1.0, -2.0, theta, theta_f, 0.0, 0.0, 0.0, 0.0, 0.0)
    theta_ed, psi_ed = math.atan((3.0 + 2.0) / 10.0), -math.atan((4.0 - 1.0) / 10.0)
    assert (c.pitch_reference, c.yaw_reference) == pytest.approx((theta_ed, psi_ed), abs=1e-12)
    assert c.pitch_rate == pytest.approx(0.2 * (theta_ed - 0.1), abs=1e-12)
    assert c.yaw_rate == pytest.approx(math.cos(0.3) / math.cos(0.5) * 0.2 * (psi_ed + 0.2), abs=1e-12)


# --- the drift-cancelling options of the LOS law (issue 17; docs/design.md §4.1) --------------------------------

def test_with_sideslip_compensation_a_crabbing_vehicle_on_the_path_is_at_its_equilibrium():
    """On the path (ȳ_e = z̄_e = 0), crabbing into a cross current: the heading is off the leg by the measured crab
    angle, ψ_e = −atan(v/u), and the pitch by the angle of attack, θ_e = atan(w/u). The compensated law asks for no
    correction there (q_d = r_d = 0); the paper's law steers the nose back onto the leg, and the water sets the
    vehicle off it again."""
    surge, sway, heave = 1.0, 0.3, -0.02
    crab, attack = math.atan2(sway, surge), math.atan2(heave, surge)
    errors = PathErrors(0.0, 0.0, 0.0, attack, -crab)
    compensated = los_law(LosGains(sideslip_compensation=True), errors, 0.0, 0.0, attack, 0.0, surge, sway, heave,
                          0.0, 0.0)
    assert compensated.yaw_reference == pytest.approx(-crab) and compensated.pitch_reference == pytest.approx(attack)
    # the path errors barely move either: ẏ_e = ż_e = 0 up to the coupling of the two planes (w sin ψ_e sin θ_e and
    # cos θ_e in ẏ_e of (9), which atan(v/u) leaves out): q_d and r_d are 0 to within 1e-5 rad/s
    assert compensated.yaw_rate == pytest.approx(0.0, abs=1e-5) and compensated.pitch_rate == pytest.approx(0.0,
                                                                                                          abs=1e-5)
    paper = los_law(LosGains(), errors, 0.0, 0.0, attack, 0.0, surge, sway, heave, 0.0, 0.0)
    assert paper.yaw_rate > 0.01  # turns the nose (crabbed to port) back to the leg's heading, to starboard


def test_the_offset_rates_enter_the_references_rates_and_zero_rates_are_the_paper_law_bit_for_bit():
    gains, e = LosGains(), PathErrors(0.0, 3.0, -1.0, 0.05, 0.1)
    measured = (0.05, 0.0, 1.0, 0.02, -0.01, 0.01, 0.02)
    plain = los_law(gains, e, 0.5, 0.2, *measured)
    assert los_law(gains, e, 0.5, 0.2, *measured, cross_offset_rate=0.0, vertical_offset_rate=0.0) == plain
    moving = los_law(gains, e, 0.5, 0.2, *measured, cross_offset_rate=0.1, vertical_offset_rate=-0.05)
    # ψ_ed = −atan(ȳ/Δψ): ψ_ed' = −Δψ (ẏ_e − y_ed')/(Δψ² + ȳ²), so a rising offset raises ψ_ed'
    assert moving.yaw_reference_rate - plain.yaw_reference_rate == pytest.approx(10.0 * 0.1 / (100.0 + 2.5 ** 2))
    assert moving.pitch_reference_rate - plain.pitch_reference_rate == pytest.approx(10.0 * 0.05 / (100.0 + 1.2 ** 2))


def test_the_integral_los_rates_are_borhaugs():
    from auv_guidance.los import LosIntegrals

    gains = LosGains(integral=True, cross_integral_gain=0.5, vertical_integral_gain=0.25)
    integrals = LosIntegrals(cross=2.0, vertical=-4.0)
    cross_rate, vertical_rate = integrals.rates(gains, 3.0, -1.0)
    assert cross_rate == pytest.approx(10.0 * 3.0 / (100.0 + (3.0 + 0.5 * 2.0) ** 2))
    assert vertical_rate == pytest.approx(10.0 * -1.0 / (100.0 + (-1.0 - 0.25 * 4.0) ** 2))
    assert abs(integrals.rates(gains, 50.0, 0.0)[0]) < 50.0 / 10.0  # bounded by |ȳ|/Δψ, and smaller far off


def test_the_integral_los_shifts_the_line_by_its_integral_and_restarts_at_every_leg():
    from auv_guidance.guidance import Guidance, GuidanceSettings

    settings = GuidanceSettings(method="los", waypoints=[0.0, 0.0, 0.0, 100.0, 0.0, 0.0, 100.0, 100.0, 0.0])
    guidance = Guidance(settings, LosGains(integral=True, integral_rate_band=0.0))  # Børhaug's, integrating always
    state = [20.0, 2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]  # 2 m right of leg 1
    first = guidance.step(state)
    assert guidance.integrals.cross == pytest.approx(0.1 * 10.0 * 2.0 / (100.0 + 4.0))  # one period of y_int'
    assert first.los == los_law(LosGains(), first.errors, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0,
                                cross_offset_rate=-0.5 * 10.0 * 2.0 / 104.0)  # y_int = 0 still: no shift yet
    for _ in range(50):
        guidance.step(state)
    shifted = guidance.step(state)
    assert shifted.los.yaw_reference < first.los.yaw_reference  # the integral adds to the correction
    guidance.step([95.0, 0.0, 0.0, 0.0, 1.5, 1.0, 0.0, 0.0, 0.0, 0.0])   # within R_k of waypoint 2: leg 2
    # 5 m right of leg 2 (it runs east; the vehicle is south of it): y_int starts again from 0
    assert guidance.path.leg.index == 2 and guidance.integrals.cross == pytest.approx(0.1 * 10.0 * 5.0 / 125.0)
    guidance.cross_offset = 3.0  # avoiding (y_ed ≠ 0): the lateral integral holds, the vertical one goes on
    held = guidance.integrals.cross
    guidance.step([95.0, 0.0, 1.0, 0.0, 1.5, 1.0, 0.0, 0.0, 0.0, 0.0])
    assert guidance.integrals.cross == held and guidance.integrals.vertical != 0.0
    assert Guidance(GuidanceSettings(method="mpc", waypoints=settings.waypoints), LosGains(integral=True)).integrals \
        is None  # the MPC has its own way (its fallback LOS stays the paper's)


def test_with_a_rate_band_the_integral_los_learns_a_steady_offset_only():
    from auv_guidance.guidance import Guidance, GuidanceSettings

    settings = GuidanceSettings(method="los", waypoints=[0.0, 0.0, 0.0, 100.0, 0.0, 0.0, 100.0, 100.0, 0.0])
    guidance = Guidance(settings, LosGains(integral=True, integral_rate_band=0.1))
    guidance.step([20.0, 2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    assert guidance.integrals.cross == 0.0        # the first step: no rate of the error known yet
    guidance.step([20.1, 2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    assert guidance.integrals.cross == pytest.approx(0.1 * 10.0 * 2.0 / 104.0)   # steady 2 m: learnt
    learnt = guidance.integrals.cross
    guidance.step([20.2, 1.98, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])          # 0.2 m/s towards the leg
    assert guidance.integrals.cross == learnt                                     # a transient: held
    guidance.step([20.3, 1.975, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])         # 0.05 m/s: steady enough
    assert guidance.integrals.cross > learnt
