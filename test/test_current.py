"""The ocean current (docs/design.md §2 "Ocean current"): the plant's relative-velocity hydrodynamics over a
ground-fixed current, and the current's Gauss-Markov deviation (issue 17)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_plant_physics import PSI, STEP_NS, THETA, U, V, W, level

from auv_model.state import Actuators, VehicleState
from auv_sim.current import OceanCurrent
from auv_sim.plant import Plant, derivatives, pack_coefficients
from auv_sim.simulation import Simulation, SimulationSettings

TRIM = 101.6  # rad/s, the propeller speed of 1 m/s in still water (docs/design.md §7)


def run(plant: Plant, seconds: float, command, current, x: np.ndarray | None = None) -> np.ndarray:
    x = VehicleState().as_array() if x is None else x
    for k in range(round(seconds / 0.02)):
        x = plant.advance(x, command(x), k * STEP_NS, STEP_NS, None if current is None else np.array(current))
    return x


def ground_velocity(x: np.ndarray) -> np.ndarray:
    """The velocity over ground in world_ned of the state's body velocity (roll neglected)."""
    return derivatives(x, Actuators(), pack_coefficients(Plant().vehicle))[:3]


def test_a_vehicle_at_rest_in_the_water_drifts_with_it_and_nothing_turns_it():
    """Propeller stopped, fins centred, moving over ground exactly as the water does (heading north, so its body
    velocity is the current's): no relative flow, no force, no moment; it goes where the water goes."""
    current = (0.2, -0.15, 0.0)
    x0 = VehicleState(surge=0.2, sway=-0.15).as_array()
    x = run(Plant(), 100.0, lambda x: Actuators(), current, x0)
    assert x[U:W + 1].tolist() == pytest.approx([0.2, -0.15, 0.0], abs=1e-12)
    assert x[:3].tolist() == pytest.approx([20.0, -15.0, 0.0], abs=1e-9)
    assert x[THETA] == pytest.approx(0.0, abs=1e-12) and x[PSI] == pytest.approx(0.0, abs=1e-12)
    # in still water the same state coasts down (quadratic drag: 0.25 → ~0.09 m/s): the current is what carries it
    coasting = run(Plant(), 100.0, lambda x: Actuators(), None, x0)
    assert math.hypot(coasting[U], coasting[V]) < 0.5 * math.hypot(0.2, 0.15)


def test_a_current_along_the_heading_adds_its_speed_over_ground_and_changes_nothing_through_the_water():
    plant = Plant()
    still = run(plant, 120.0, level(TRIM), None, VehicleState(surge=1.0).as_array())
    with_it = run(plant, 120.0, level(TRIM), (0.3, 0.0, 0.0), VehicleState(surge=1.3).as_array())
    assert with_it[U] == pytest.approx(still[U] + 0.3, abs=1e-6)   # the state's u is over ground
    assert with_it[THETA] == pytest.approx(still[THETA], abs=1e-6)


def test_a_cross_current_sets_the_vehicle_sideways_without_turning_it():
    """Heading north in an east current of 0.3 m/s with the rudder centred: the water carries the vehicle east at
    0.3 m/s; in the water nothing has changed, so nothing yaws it (the current is uniform and irrotational)."""
    x = run(Plant(), 120.0, level(TRIM), (0.0, 0.3, 0.0), VehicleState(surge=1.0, sway=0.3).as_array())
    assert ground_velocity(x)[1] == pytest.approx(0.3, abs=1e-6)
    assert x[V] == pytest.approx(0.3, abs=1e-6) and x[PSI] == pytest.approx(0.0, abs=1e-9)


def test_the_relative_velocity_enters_the_forces_and_the_rotation_of_the_body_velocity_of_the_current():
    """ν' with a current equals the still-water ν' of the relative velocity plus ν_c' = −ω × ν_c, ω = (0, q, r)."""
    packed, applied = pack_coefficients(Plant().vehicle), Actuators(120.0, 0.05, -0.1)
    x = VehicleState(0.0, 0.0, 5.0, 0.1, 0.7, 1.2, 0.05, -0.03, 0.02, -0.04).as_array()
    current = np.array([0.3, -0.2, 0.05])
    theta, psi = x[THETA], x[PSI]
    rotation = np.array([[math.cos(psi) * math.cos(theta), -math.sin(psi), math.cos(psi) * math.sin(theta)],
                         [math.sin(psi) * math.cos(theta), math.cos(psi), math.sin(psi) * math.sin(theta)],
                         [-math.sin(theta), 0.0, math.cos(theta)]])
    body_current = rotation.T @ current
    relative = x.copy()
    relative[U:W + 1] -= body_current
    expected = derivatives(relative, applied, packed)
    q, r = x[8], x[9]
    expected[U:W + 1] -= np.cross([0.0, q, r], body_current)
    expected[:3] = rotation @ x[U:W + 1]                                  # kinematics over ground
    assert derivatives(x, applied, packed, current) == pytest.approx(expected, rel=1e-12, abs=1e-15)


def test_still_water_is_the_plant_without_a_current_bit_for_bit():
    plant, x0 = Plant(), VehicleState(surge=1.0, yaw_rate=0.05).as_array()
    command = Actuators(120.0, 0.1, -0.2)
    assert plant.advance(x0, command, 0, STEP_NS).tobytes() == plant.advance(x0, command, 0, STEP_NS,
                                                                             np.zeros(3)).tobytes()
    settings = SimulationSettings()
    assert Simulation(settings).current.still and not Simulation(
        SimulationSettings(current_velocity=[0.1, 0.0, 0.0])).current.still


def test_the_gauss_markov_deviation_has_its_sigma_and_time_constant_and_its_seed_repeats_it():
    period, time_constant, sigma = 0.02, 5.0, 0.03
    current = OceanCurrent((0.2, -0.15, 0.0), time_constant, sigma, seed=7, period=period)
    assert current.velocity().tolist() == [0.2, -0.15, 0.0]       # it starts at its mean
    samples = []
    for _ in range(200_000):
        current.advance()
        samples.append(current.deviation.copy())
    b = np.array(samples)
    assert b.std(axis=0) == pytest.approx([sigma] * 3, rel=0.1)
    lag = round(time_constant / period)
    correlation = [np.corrcoef(b[:-lag, i], b[lag:, i])[0, 1] for i in range(3)]
    assert correlation == pytest.approx([math.exp(-1.0)] * 3, abs=0.05)
    again = OceanCurrent((0.2, -0.15, 0.0), time_constant, sigma, seed=7, period=period)
    other = OceanCurrent((0.2, -0.15, 0.0), time_constant, sigma, seed=8, period=period)
    for _ in range(3):
        again.advance()
        other.advance()
    assert again.deviation.tolist() == b[2].tolist() and other.deviation.tolist() != b[2].tolist()


@pytest.mark.parametrize("settings, problem", [
    ({"current_velocity": [0.1, 0.2]}, "needs 3 values"),
    ({"current_sigma": 0.05}, "needs a positive time constant"),
    ({"current_time_constant": -1.0}, "current_time_constant"),
])
def test_a_current_the_simulator_cannot_run_is_refused_naming_it(settings, problem):
    with pytest.raises(ValueError, match=problem):
        SimulationSettings(**settings)


def test_a_current_run_records_the_truth_current_and_is_not_judged_as_the_paper_s_scenario(tmp_path):
    """Through the direct runtime (the nodes' ports, the bag the launcher writes): /auv/current holds the water's
    velocity at every step, the report reads it back, and the paper's path in a current is not the paper's scenario;
    still water publishes none."""
    import yaml

    from auv_bringup.direct import run_direct
    from auv_bringup.report_data import load_mission
    from auv_bringup.report_metrics import run_facts
    from auv_bringup.scenario import load_scenario, parse_scenario
    from auv_common import interface

    from conftest import PAPER_SCENARIO, PARAMS_FILE
    from test_graph import decoded

    data = yaml.safe_load(PAPER_SCENARIO.read_text())
    data["current"] = {"velocity": [0.0, 0.3, 0.0]}
    bag = tmp_path / "current.mcap"
    result = run_direct(parse_scenario(data), "los_smc", PARAMS_FILE, max_time=4.0, bag=bag)
    from geometry_msgs.msg import Vector3Stamped

    recorded = decoded(bag, interface.CURRENT, Vector3Stamped)
    assert len(recorded) == round(4.0 / 0.02) + 1 and recorded[0].header.frame_id == interface.WORLD_FRAME
    assert {(m.vector.x, m.vector.y, m.vector.z) for m in recorded} == {(0.0, 0.3, 0.0)}
    mission, _ = load_mission(bag)
    assert mission.current[:, 1].tolist() == [0.3] * len(mission.t)
    assert result.mission_data("current").current[:, 1].tolist() == [0.3] * len(mission.t)
    facts = run_facts(mission, paper=load_scenario(PAPER_SCENARIO))
    assert facts["scenario"] == "other" and "a current of up to 0.3 m/s" in facts["scenario_note"]
    still = tmp_path / "still.mcap"
    run_direct(load_scenario(PAPER_SCENARIO), "los_smc", PARAMS_FILE, max_time=1.0, bag=still)
    assert decoded(still, interface.CURRENT, Vector3Stamped) == [] and not load_mission(still)[0].current.any()


def test_the_current_scenario_of_config_is_valid_and_flows():
    from auv_bringup.scenario import load_scenario

    from conftest import PAPER_SCENARIO

    scenario = load_scenario(PAPER_SCENARIO.parent / "paper_current.yaml")
    assert scenario.current.velocity == (0.0, 0.3, 0.0) and scenario.current.time_constant == 120.0
    assert scenario.waypoints == load_scenario(PAPER_SCENARIO).waypoints


CROSSING = {"name": "cross_current", "surge_speed": 1.0, "acceptance_radius": 5.0, "safe_distance": 2.0,
            "max_time": 300.0, "start": {"position": [0.0, 0.0, 0.0], "pitch": 0.0, "yaw": 0.0},
            "waypoints": [[10, 0, 0], [10, 15, 2], [210, 15, 28]],   # then 200 m north, descending 7.4°
            "current": {"velocity": [0.0, 0.3, 0.0]}}                  # 0.3 m/s east: across the long leg


@pytest.mark.parametrize("method, compensation, bias", [
    ("los_smc", None, 10.0 * 0.3),                  # the paper's LOS: Δψ·v_c/u = 3 m
    ("los_smc", ("los.sideslip_compensation", True), None),
    ("los_smc", ("los.integral", True), None),
    ("mpc_smc", None, 5.3 * 0.3),                   # the paper's MPC: its effective 5.3 m look-ahead (§11)
    ("mpc_smc", ("mpc.offset_free", True), None),
])
def test_a_cross_current_biases_the_papers_laws_and_the_compensated_laws_remove_it(method, compensation, bias):
    """Issue 17: the steady-state error of the long leg (mean |y_e|, |z_e| over its last 10 s, settled) in a
    0.3 m/s cross current. The paper's laws settle where their look-ahead angle matches the crab angle,
    y_e ≈ Δ·v_c/u; aiming the velocity over ground (sideslip compensation), integrating the error (integral LOS) or
    planning from the drift-cancelling equilibrium (offset-free MPC) brings it below 0.1 m."""
    from auv_bringup.direct import run_direct
    from auv_bringup.report_fidelity import leg_steady_states
    from auv_bringup.scenario import parse_scenario

    from conftest import PARAMS_FILE

    overrides = [("guidance", *compensation)] if compensation else []
    result = run_direct(parse_scenario(CROSSING), method, PARAMS_FILE, overrides, stop_on_contact=False)
    assert result.completed
    (long_leg,) = [leg for leg in leg_steady_states(result.mission_data("crossing")) if leg.leg == 2]
    if bias is not None:
        assert long_leg.mean_cross_track == pytest.approx(bias, rel=0.1)
    else:
        assert long_leg.settled and long_leg.mean_abs_cross_track < 0.1 and long_leg.mean_abs_vertical < 0.1


def test_the_offset_free_mpc_plans_from_the_equilibrium_that_cancels_the_drift():
    """On the path, crabbing at ψ* = −b_y/(u k_y): the shifted state is at rest (ψ_e − ψ* = 0, θ_e − θ* = 0), so
    the MPC asks for nothing; the paper's model sees a heading error and turns the nose back onto the leg."""
    from auv_guidance.mpc import ModelPredictiveGuidance, MpcSettings

    surge, b_y, b_z = 1.0, 0.3, -0.02
    # the model's equilibrium: θ* inside the ±15° band (k_z = 1), ψ* outside it (k_y = cos θ sin ψ/ψ)
    theta_star = b_z / surge
    psi_star = -math.asin(b_y / (surge * math.cos(theta_star)))
    x = np.array([0.0, 0.0, theta_star, psi_star, 0.0, 0.0])
    free = ModelPredictiveGuidance(MpcSettings(offset_free=True))
    shifted = free.offset_free_state(x, surge, (b_y, b_z))
    assert shifted[2] == pytest.approx(0.0, abs=1e-12) and shifted[3] == pytest.approx(0.0, abs=1e-12)
    assert np.abs(free.solve(x, surge, theta_star, 0.0, (b_y, b_z)).first_move).max() < 0.02
    paper = ModelPredictiveGuidance(MpcSettings()).solve(x, surge, theta_star, 0.0, (b_y, b_z))
    assert paper.first_move[1] > 0.05  # r_d > 0: back to the leg's heading, and off the path with the water
