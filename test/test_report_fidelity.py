"""The metrics and verdicts of the paper's further claims (auv_bringup.report_fidelity, report_claims_further;
docs/design.md §11), on a mission built by hand so that every value is worked out here, and on claim inputs
chosen to land in each verdict band."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv_bringup.report_claims import evaluate_claims
from auv_bringup.report_claims_further import SETTLED_SPREAD, SMALL_VELOCITY, ZERO_ERROR, further_claims
from auv_bringup.report_data import MissionData
from auv_bringup.report_fidelity import fidelity_metrics, leg_steady_states, switch_captures

DT = 0.02
STEPS = 5000  # 0 … 99.98 s; the mission completes at 99.98 s


def ramp(t: np.ndarray, start: float, end: float, a: float, b: float) -> np.ndarray:
    """a → b linearly over [start, end)."""
    return a + (b - a) * (t - start) / (end - start)


@pytest.fixture(scope="module")
def mission() -> MissionData:
    """Leg 1 until 40 s (y_e = 0.3 m, z_e = 0), then leg 2, inclined: y_e 10 → 0 m by 50 s, on to −2 m at 52 s,
    back to +0.4 m at 56 s and held; z_e −1 → −0.15 m by 50 s and held; u = 1.02 m/s over [20, 30) s, else u_d;
    v = 0.05 m/s at one sample (45 s); w = −0.015 m/s on leg 2; r = 0.25 rad/s over [41, 42) s."""
    t = np.arange(STEPS) * DT
    path_error = np.zeros((STEPS, 5))
    leg = np.where(t < 40.0, 1, 2)
    y = np.full(STEPS, 0.3)
    y = np.where(t >= 40.0, ramp(t, 40.0, 50.0, 10.0, 0.0), y)
    y = np.where(t >= 50.0, ramp(t, 50.0, 52.0, 0.0, -2.0), y)
    y = np.where(t >= 52.0, ramp(t, 52.0, 56.0, -2.0, 0.4), y)
    y = np.where(t >= 56.0, 0.4, y)
    z = np.where(t >= 40.0, np.where(t < 50.0, ramp(t, 40.0, 50.0, -1.0, -0.15), -0.15), 0.0)
    path_error[:, 1], path_error[:, 2] = y, z
    velocity = np.zeros((STEPS, 5))
    velocity[:, 0] = np.where((t >= 20.0) & (t < 30.0), 1.02, 1.0)
    velocity[np.argmin(np.abs(t - 45.0)), 1] = 0.05
    velocity[:, 2] = np.where(t >= 40.0, -0.015, 0.0)
    velocity[:, 4] = np.where((t >= 41.0 - 1e-9) & (t < 42.0 - 1e-9), 0.25, 0.0)
    setpoint = np.zeros((STEPS, 3))
    setpoint[:, 0] = 1.0
    zeros3 = np.zeros((STEPS, 3))
    return MissionData("hand", t, zeros3, np.zeros((STEPS, 2)), velocity, zeros3, zeros3, path_error,
                       np.zeros(STEPS), setpoint, leg, waypoints=np.array([[0, 0, 0], [40, 0, 0], [140, 0, 10.0]]),
                       completion_time=float(t[-1]), rate_bounds=(0.15, 0.2))


def test_a_switch_is_measured_by_its_overshoot_capture_time_and_rms(mission):
    (capture,) = switch_captures(mission)
    assert capture.time == pytest.approx(40.0) and capture.leg == 2 and not capture.avoiding
    assert capture.initial_cross_track == pytest.approx(10.0) and capture.initial_vertical == pytest.approx(-1.0)
    assert capture.cross_overshoot == pytest.approx(2.0)           # down to −2 m beyond the new leg
    assert capture.vertical_overshoot == 0.0                       # z_e never went past 0
    # |y_e| last ≥ 0.5 m at y_e = −0.5 m, 1.5 m into the 0.6 m/s climb from −2 m at 52 s
    assert capture.capture_time == pytest.approx(54.5 - 40.0, abs=DT + 1e-9)
    # ∫y_e² over [40, 60) by pieces: 10²·10/3 + 2²·2/3 + 4(2² − 0.8 + 0.4²)/3 + 0.4²·4, over 20 s
    assert capture.cross_track_rms == pytest.approx(math.sqrt((1000 / 3 + 8 / 3 + 4 * 3.36 / 3 + 0.64) / 20),
                                                    rel=2e-3)


def test_a_switch_during_avoidance_is_cut_there_and_one_avoiding_from_the_start_is_not_measured(mission):
    avoiding = MissionData(**{**mission.__dict__, "cross_offset": np.where(mission.t >= 51.0, 3.0, 0.0)})
    (cut,) = switch_captures(avoiding)
    assert cut.avoiding and cut.cross_overshoot == pytest.approx(1.0, abs=0.03)  # y_e = −1 m when it began (51 s)
    assert cut.capture_time is None                                 # outside 0.5 m when the avoidance began
    from_the_start = MissionData(**{**mission.__dict__, "cross_offset": np.where(mission.t >= 39.0, 3.0, 0.0)})
    (none,) = switch_captures(from_the_start)
    assert none.avoiding and none.cross_track_rms is None and none.capture_time is None
    assert fidelity_metrics(from_the_start)["switch_cross_overshoot_max_m"] is None


def test_each_leg_s_last_ten_seconds_give_its_steady_state(mission):
    first, second = leg_steady_states(mission)
    assert (first.leg, second.leg) == (1, 2)
    assert first.mean_cross_track == pytest.approx(0.3) and first.path_slope == pytest.approx(0.0)
    assert second.mean_cross_track == pytest.approx(0.4) and second.mean_vertical == pytest.approx(-0.15)
    assert second.mean_heave == pytest.approx(-0.015) and second.sway_heave_spread == pytest.approx(0.0)
    assert second.path_slope == pytest.approx(math.atan2(10.0, 100.0))
    assert first.settled and second.settled  # both last 10 s in the tracking windows, errors below 0.5 m
    doubled = mission.path_error * np.where(mission.t >= 40.0, 2.0, 1.0)[:, None]      # leg 2 ends at 0.8 m
    unsettled = MissionData(**{**mission.__dict__, "path_error": doubled})
    assert [leg.settled for leg in leg_steady_states(unsettled)] == [True, False]


def test_the_further_metrics_of_the_hand_made_mission(mission):
    m = fidelity_metrics(mission)
    assert m["switch_cross_overshoot_max_m"] == pytest.approx(2.0)
    cruising = mission.t >= 20.0
    assert m["depth_error_rms_m"] == pytest.approx(np.sqrt(np.mean(mission.path_error[cruising, 2] ** 2)))
    # z_e's rate between the guidance's steps: a z_e that changes at every sample (by 1e-6 m/s where it is
    # otherwise constant) has 0.085 m/s over the 10 s of the ramp, ~0 elsewhere; the jump at the switch is no rate
    moving = mission.path_error.copy()
    moving[:, 2] += 1e-6 * mission.t
    rate = fidelity_metrics(MissionData(**{**mission.__dict__, "path_error": moving}))["depth_error_rate_rms_mps"]
    assert rate == pytest.approx(0.085 * math.sqrt(10.0 / 80.0), rel=2e-3)
    assert m["depth_error_rate_rms_mps"] == pytest.approx(0.085, rel=1e-6)  # held flat: only the ramp's steps
    assert m["surge_error_rms_mps"] == pytest.approx(0.02 * math.sqrt(10.0 / 80.0), rel=2e-3)
    assert m["max_sway_mps"] == pytest.approx(0.05) and m["max_heave_mps"] == pytest.approx(0.015)
    assert m["rate_bound_excess_fraction"] == pytest.approx(50 / 4000)   # r = 0.25 > 0.2 for 1 s of 80
    assert m["settled_legs"] == 2
    assert m["steady_cross_track_max_m"] == pytest.approx(0.4) and m["steady_vertical_max_m"] == pytest.approx(0.15)
    assert m["steady_vertical_level_max_m"] == pytest.approx(0.0)   # leg 1 is level, z_e = 0 on it
    assert fidelity_metrics(MissionData(**{**mission.__dict__, "rate_bounds": None}))[
        "rate_bound_excess_fraction"] is None                          # a LOS run has no bounds to exceed


def further(**overrides) -> dict[str, dict]:
    """Metrics of three runs that reproduce every further claim; ``overrides``: {bag: {metric: value}}."""
    base = {"switch_cross_track_rms_m": 3.0, "switch_cross_overshoot_max_m": 0.0, "switch_capture_time_max_s": 20.0,
            "depth_error_rms_m": 0.2, "depth_error_rate_rms_mps": 0.02, "surge_error_rms_mps": 0.001,
            "max_sway_mps": 0.05, "max_heave_mps": 0.03, "sway_heave_spread_max_mps": 0.002,
            "rate_bound_excess_fraction": 0.0, "pitch_rate_tracking_rms": 0.001, "yaw_rate_tracking_rms": 0.01,
            "settled_legs": 3, "steady_cross_track_max_m": 0.01, "steady_vertical_max_m": 0.02}
    results = {"paper-mpc_smc": dict(base),
               "paper-los_pid": dict(base, switch_cross_track_rms_m=4.0, switch_capture_time_max_s=30.0,
                                     depth_error_rms_m=0.3, depth_error_rate_rms_mps=0.03, surge_error_rms_mps=0.04),
               "paper-los_smc": dict(base, switch_cross_track_rms_m=3.5, switch_cross_overshoot_max_m=0.1,
                                     depth_error_rms_m=0.35, depth_error_rate_rms_mps=0.03)}
    for name, values in overrides.items():
        results[name].update(values)
    return results


def verdicts(results: dict[str, dict]) -> list[str]:
    return [c.verdict for c in further_claims(results)]


def test_the_further_claims_are_reproduced_when_the_numbers_say_so():
    assert verdicts(further()) == ["reproduced"] * 6


@pytest.mark.parametrize("bag, values, index, verdict", [
    # the MPC overshoots beyond the new leg where LOS does not, but its RMS is lower: partly (today's finding)
    ("paper-mpc_smc", {"switch_cross_overshoot_max_m": 1.9}, 0, "partly"),
    ("paper-mpc_smc", {"switch_cross_track_rms_m": 5.0, "switch_cross_overshoot_max_m": 1.9,
                       "switch_capture_time_max_s": None}, 0, "not reproduced"),   # never captured: the worst
    ("paper-mpc_smc", {"depth_error_rate_rms_mps": 0.05}, 1, "partly"),
    ("paper-mpc_smc", {"surge_error_rms_mps": 0.05}, 2, "partly"),          # only LOS+SMC steadier than PID
    ("paper-los_smc", {"max_sway_mps": SMALL_VELOCITY + 0.01}, 3, "partly"),
    ("paper-los_pid", {"sway_heave_spread_max_mps": SETTLED_SPREAD * 2}, 3, "partly"),
    ("paper-mpc_smc", {"rate_bound_excess_fraction": 0.005}, 4, "partly"),
    ("paper-mpc_smc", {"rate_bound_excess_fraction": 0.05}, 4, "not reproduced"),
    ("paper-mpc_smc", {"rate_bound_excess_fraction": None}, 4, "not evaluated"),
    ("paper-los_smc", {"steady_vertical_max_m": ZERO_ERROR * 4}, 5, "partly"),
])
def test_each_further_claim_has_its_bands(bag, values, index, verdict):
    assert verdicts(further(**{bag: values}))[index] == verdict


def test_a_depth_bias_on_every_run_is_not_reproduced_and_the_report_says_why():
    results = further(**{name: {"steady_cross_track_max_m": 0.09, "steady_vertical_max_m": 0.2}
                         for name in ("paper-mpc_smc", "paper-los_pid", "paper-los_smc")})
    claim = further_claims(results)[5]
    assert claim.verdict == "not reproduced" and "Δθ·w/u" in claim.ours


def test_further_claims_without_their_metrics_or_bags_are_not_evaluated():
    old = {name: {"rudder_mse_deg2": 1.0} for name in ("paper-mpc_smc", "paper-los_pid", "paper-los_smc")}
    assert verdicts(old) == ["not evaluated"] * 6     # a metrics.json from before issue 16
    results = further()
    del results["paper-los_pid"]
    assert verdicts(results)[:4] == ["not evaluated"] * 4
    from test_report import claim_results

    both = {name: {**r, **further()[name]} for name, r in claim_results().items()}
    assert [c.verdict for c in evaluate_claims(both)] == ["reproduced"] * 11  # the paper's first five, then these six
