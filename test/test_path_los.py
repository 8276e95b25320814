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
    """θ_ed', ψ_ed' and q_d', r_d' against a finite difference of a kinematic motion (u, v, w held)."""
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

    h = 1e-4
    now, ahead, behind = at(0.0), at(h), at(-h)
    assert now.yaw_reference_rate == pytest.approx((ahead.yaw_reference - behind.yaw_reference) / (2 * h), rel=1e-4)
    assert now.pitch_reference_rate == pytest.approx((ahead.pitch_reference - behind.pitch_reference) / (2 * h),
                                                     rel=1e-4)
    assert now.yaw_rate_rate == pytest.approx((ahead.yaw_rate - behind.yaw_rate) / (2 * h), rel=1e-3, abs=1e-7)
    assert now.pitch_rate_rate == pytest.approx((ahead.pitch_rate - behind.pitch_rate) / (2 * h), rel=1e-3,
                                                abs=1e-7)
