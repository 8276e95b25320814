"""RK4 against a high-accuracy reference, the uncertainty schedule, and the coefficient scaling."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from auv_common.fields import field_specs
from auv_model.remus100 import Remus100
from auv_model.state import Actuators, VehicleState
from auv_sim.plant import NO_CURRENT, Plant, derivatives, rk4_advance
from auv_sim.uncertainty import UncertaintySchedule, UncertaintyWindow

TRIM = 101.586


def doublet(t: float) -> Actuators:
    """A stern-plane and rudder doublet at cruise: +8° for 5 s, −8° for 5 s, then centred."""
    fin = math.radians(8.0) if 5.0 <= t < 10.0 else -math.radians(8.0) if 10.0 <= t < 15.0 else 0.0
    return Actuators(TRIM, 0.5 * fin, fin)


def test_rk4_matches_a_high_accuracy_reference_over_a_fin_doublet():
    plant = Plant()
    x0 = VehicleState(surge=1.0).as_array()
    x = x0
    for k in range(3000):  # 60 s of 0.02 s commands
        x = plant.advance(x, doublet(k * 0.02), k * 20_000_000, 20_000_000)

    packed = plant.coefficients(1.0)
    reference = x0
    for start, end in [(0.0, 5.0), (5.0, 10.0), (10.0, 15.0), (15.0, 60.0)]:  # inputs piecewise constant
        command = doublet(start)
        solution = solve_ivp(lambda t, y: derivatives(y, command, packed), (start, end), reference,
                             method="DOP853", rtol=1e-10, atol=1e-12)
        assert solution.success
        reference = solution.y[:, -1]
    assert np.linalg.norm(x[:3] - reference[:3]) < 1e-3
    assert abs(math.degrees(x[4] - reference[4])) < 0.01
    assert abs(x[4]) > 0.05  # the manoeuvre really turned the vehicle


def test_uncertainty_scale_switches_exactly_at_the_window_edges():
    schedule = UncertaintySchedule((UncertaintyWindow(0.0, 150.0, 1.2), UncertaintyWindow(250.0, 430.0, 0.8)))
    assert schedule.scale_at(0.0) == 1.2
    assert schedule.scale_at(149.99) == 1.2
    assert schedule.scale_at(150.0) == 1.0
    assert schedule.scale_at(249.99) == 1.0
    assert schedule.scale_at(250.0) == 0.8
    assert schedule.scale_at(429.99) == 0.8
    assert schedule.scale_at(430.0) == 1.0


def test_plant_integrates_with_the_scaled_model_up_to_the_edge_and_nominal_after():
    plant = Plant(uncertainty=UncertaintySchedule((UncertaintyWindow(0.0, 0.05, 1.2),)))
    x0 = VehicleState(surge=1.0, yaw_rate=0.1).as_array()
    command = Actuators(120.0, 0.1, -0.2)
    one_call = plant.advance(x0, command, 0, 100_000_000)
    by_hand = rk4_advance(x0, 120.0, 0.1, -0.2, plant.coefficients(1.2), NO_CURRENT, 0.01, 5)
    by_hand = rk4_advance(by_hand, 120.0, 0.1, -0.2, plant.coefficients(1.0), NO_CURRENT, 0.01, 5)
    assert np.array_equal(one_call, by_hand)
    nominal_only = rk4_advance(x0, 120.0, 0.1, -0.2, plant.coefficients(1.0), NO_CURRENT, 0.01, 10)
    assert not np.array_equal(one_call, nominal_only)


def test_an_edge_between_integration_steps_applies_from_the_next_step():
    schedule = UncertaintySchedule((UncertaintyWindow(0.0, 0.015, 1.2),))
    assert schedule.steps_until_change(0, 10_000_000) == 2  # steps start at 0 and 0.01 s, both before it
    plant = Plant(uncertainty=schedule)
    x0 = VehicleState(surge=1.0).as_array()
    command = Actuators(120.0, 0.1, -0.2)
    by_hand = rk4_advance(x0, 120.0, 0.1, -0.2, plant.coefficients(1.2), NO_CURRENT, 0.01, 2)
    by_hand = rk4_advance(by_hand, 120.0, 0.1, -0.2, plant.coefficients(1.0), NO_CURRENT, 0.01, 2)
    assert np.array_equal(plant.advance(x0, command, 0, 40_000_000), by_hand)


def test_an_advance_from_mid_mission_across_two_window_edges_equals_one_step_at_a_time():
    """One advance from t = 0.07 s over 0.12 s crosses the edges at 0.10, 0.13 and 0.16 s: it must equal 12
    single RK4 steps, each with the scale of the window its start lies in (the schedule's rule)."""
    schedule = UncertaintySchedule((UncertaintyWindow(0.10, 0.13, 1.2), UncertaintyWindow(0.13, 0.16, 0.8)))
    plant = Plant(uncertainty=schedule)
    x0 = VehicleState(surge=1.0, yaw_rate=0.1, pitch_rate=-0.05).as_array()
    by_hand = x0
    for k in range(12):
        scale = schedule.scale_at(0.07 + 0.01 * k)
        by_hand = rk4_advance(by_hand, 120.0, 0.1, -0.2, plant.coefficients(scale), NO_CURRENT, 0.01, 1)
    assert [schedule.scale_at(0.07 + 0.01 * k) for k in (0, 3, 6, 9)] == [1.0, 1.2, 0.8, 1.0]
    one_call = plant.advance(x0, Actuators(120.0, 0.1, -0.2), 70_000_000, 120_000_000)
    assert np.allclose(one_call, by_hand, rtol=0.0, atol=1e-15)


def test_the_integration_step_must_be_positive_and_may_be_a_nanosecond():
    for step in (0.0, -0.01):
        with pytest.raises(ValueError, match="integration_step"):
            Plant(integration_step=step)
    assert Plant(integration_step=1e-9).integration_step_ns == 1


def test_overlapping_or_malformed_windows_are_rejected():
    with pytest.raises(ValueError, match="overlap"):
        UncertaintySchedule((UncertaintyWindow(0.0, 10.0, 1.2), UncertaintyWindow(5.0, 20.0, 0.8)))
    with pytest.raises(ValueError):
        UncertaintyWindow(10.0, 5.0, 1.2)
    with pytest.raises(ValueError):
        UncertaintyWindow(0.0, 5.0, float("nan"))
    with pytest.raises(ValueError, match="same length"):
        UncertaintySchedule.from_lists([0.0], [1.0, 2.0], [1.2])


def test_scaling_touches_hydrodynamic_coefficients_only():
    nominal = Remus100()
    scaled = nominal.scaled(1.2)
    for f, spec in field_specs(nominal):
        expected = getattr(nominal, f.name) * (1.2 if spec.hydrodynamic else 1.0)
        assert getattr(scaled, f.name) == pytest.approx(expected), f.name
    assert scaled.mass == nominal.mass and scaled.weight == nominal.weight
    assert scaled.m22 == pytest.approx(nominal.mass - 1.2 * nominal.added_mass_sway)
    assert dataclasses.replace(nominal) == nominal.scaled(1.0)


def test_combined_coefficients_fold_the_munk_terms_as_spec_says():
    """docs/design.md §2: Y_urf = 6.15, Z_uqf = −6.15 and the derived masses of §9."""
    p = Remus100()
    assert p.sway_from_surge_yaw - p.added_mass_surge == pytest.approx(6.15)
    assert p.heave_from_surge_pitch + p.added_mass_surge == pytest.approx(-6.15)
    assert (p.m11, p.m22, p.m33, p.m55, p.m66) == pytest.approx((31.41, 65.98, 65.98, 8.33, 8.33))
