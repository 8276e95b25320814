"""The MPC kinematic controller (SPEC §4.2): condensed QP, box, stability constraint, fallback."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from auv_guidance.guidance import Guidance, GuidanceSettings
from auv_guidance.los import los_law
from auv_guidance.mpc import DaqpSolver, ModelPredictiveGuidance, MpcSettings, QpSolversSolver, error_model
from auv_guidance.path import path_errors

T = 0.1
STATE_SCALE = np.array([3.0, 1.0, 0.1, 0.3, 0.05, 0.1])


def test_theta_and_free_response_match_the_textbook_condensing():
    mpc = ModelPredictiveGuidance()
    x = np.array([1.0, 0.5, 0.02, -0.1, 0.0, 0.01])
    a, b = error_model(mpc.settings, T, x, 1.0, 0.02, 0.05)
    c = mpc.condense(a, b, x)
    powers = [np.linalg.matrix_power(a, i) for i in range(9)]
    theta = np.zeros((48, 6))
    for i in range(1, 9):
        for j in range(1, 4):
            if i >= j:
                theta[(i - 1) * 6:i * 6, (j - 1) * 2:j * 2] = powers[i - j] @ b
    assert np.allclose(c.theta, theta, atol=1e-15)
    assert np.allclose(c.free_response.ravel(), np.vstack(powers[1:]) @ x, atol=1e-15)


def test_error_model_uses_the_limits_inside_the_singular_band():
    s = MpcSettings()
    a, _ = error_model(s, T, np.array([0, 0, 0.1, 0.2, 0, 0]), 1.2, 0.1, 0.0)
    assert a[0, 3] == pytest.approx(T * 1.2 * math.cos(0.1))   # |ψ_e| ≤ π/12: k_y = cos θ_e
    assert a[1, 2] == pytest.approx(-T * 1.2)                  # |θ_e| ≤ π/12: k_z = 1
    a, _ = error_model(s, T, np.array([0, 0, 0.5, 0.6, 0, 0]), 1.0, 0.5, 0.2)
    assert a[0, 3] == pytest.approx(T * math.cos(0.5) * math.sin(0.6) / 0.6)
    assert a[1, 2] == pytest.approx(-T * math.sin(0.5) / 0.5)
    assert a[3, 5] == pytest.approx(T * math.cos(0.2) / math.cos(0.5))
    assert a[4, 4] == pytest.approx(1 - T / s.pitch_lag) and a[5, 5] == pytest.approx(1 - T / s.yaw_lag)


def test_with_the_constraints_inactive_the_solution_is_minus_e_inverse_f():
    s = MpcSettings(max_pitch_rate=10.0, max_yaw_rate=10.0, stability_constraint=False)
    mpc = ModelPredictiveGuidance(s, T)
    for x in np.random.default_rng(3).normal(0.0, STATE_SCALE * 0.2, size=(20, 6)):
        a, b = error_model(s, T, x, 1.0, x[2], 0.0)
        c = mpc.condense(a, b, x)
        e, f = mpc.cost(c)
        result = mpc.solve(x, 1.0, x[2], 0.0)
        assert np.allclose(np.concatenate([result.first_move, result.next_move]),
                           (-np.linalg.solve(e, f))[:4], atol=1e-9)


def test_daqp_agrees_with_osqp_through_qpsolvers():
    s = MpcSettings(stability_constraint=False)
    fast, reference = ModelPredictiveGuidance(s, T), ModelPredictiveGuidance(
        s, T, QpSolversSolver("osqp", eps_abs=1e-10, eps_rel=1e-10, max_iter=100000, polishing=False, verbose=False))
    for x in np.random.default_rng(4).normal(0.0, STATE_SCALE, size=(30, 6)):
        assert np.allclose(fast.solve(x, 1.0, x[2], 0.0).first_move, reference.solve(x, 1.0, x[2], 0.0).first_move,
                           atol=1e-6)


@settings(max_examples=2000)
@given(st.lists(st.floats(-20, 20), min_size=6, max_size=6), st.floats(0.0, 2.0), st.floats(-0.5, 0.5),
       st.lists(st.floats(-0.3, 0.3), min_size=6, max_size=6))
def test_the_box_is_never_violated(x, surge, path_pitch, previous):
    mpc = ModelPredictiveGuidance(None, T)
    mpc.previous = np.array(previous)
    x = np.array(x)
    x[2] = np.clip(x[2], -1.2, 1.2)
    result = mpc.solve(x, surge, x[2], path_pitch)
    bound = mpc.settings.input_bound + 1e-12
    assert result.solved
    assert np.all(np.abs(result.first_move) <= bound) and np.all(np.abs(result.next_move) <= bound)
    if result.stability_status == "inactive":
        assert result.stability_value <= 0.0


def stability_cases(status: str, count: int):
    """(mpc with its previous solution, state) pairs whose step ends with ``status``."""
    rng = np.random.default_rng(11)
    found = []
    for _ in range(20000):
        mpc = ModelPredictiveGuidance(None, T)
        mpc.previous = rng.uniform(-0.15, 0.15, 6) * np.tile([1.0, 4 / 3], 3)
        x = rng.normal(0.0, STATE_SCALE, 6)
        previous = mpc.previous.copy()
        if mpc.solve(x, 1.0, x[2], 0.0).stability_status == status:
            probe = ModelPredictiveGuidance(None, T)
            probe.previous = previous
            found.append((probe, x))
            if len(found) == count:
                break
    assert len(found) == count, f"only {len(found)} '{status}' steps found"
    return found


def test_exact_steps_meet_the_constraint_with_equality_and_match_an_independent_solve():
    for mpc, x in stability_cases("exact", 5):
        a, b = error_model(mpc.settings, T, x, 1.0, x[2], 0.0)
        c = mpc.condense(a, b, x)
        e, f = mpc.cost(c)
        m_matrix, m_vector, constant = mpc.stability_terms(c, x)
        result = mpc.solve(x, 1.0, x[2], 0.0)
        assert -1e-9 <= result.stability_value <= 0.0
        assert 0.0 < result.multiplier <= mpc.settings.stability_penalty

        def g(u):
            return u[4:] @ m_matrix @ u[4:] + 2 * m_vector @ u[4:] + constant

        bound = np.tile(mpc.settings.input_bound, 3)
        independent = minimize(lambda u: u @ e @ u + 2 * f @ u, np.zeros(6), jac=lambda u: 2 * e @ u + 2 * f,
                               method="SLSQP", bounds=list(zip(-bound, bound)),
                               constraints=[{"type": "ineq", "fun": lambda u: -g(u),
                                             "jac": lambda u: -np.concatenate([np.zeros(4),
                                                                               2 * m_matrix @ u[4:] + 2 * m_vector])}],
                               options={"ftol": 1e-14, "maxiter": 500})
        assert independent.success
        assert np.allclose(result.first_move, independent.x[:2], atol=1e-5)


def test_capped_steps_keep_the_penalty_solution_and_report_positive_g():
    for mpc, x in stability_cases("capped", 3):
        result = mpc.solve(x, 1.0, x[2], 0.0)
        assert result.stability_value > 0.0 and result.multiplier == mpc.settings.stability_penalty
        assert mpc.counts.capped == 1


class FailingSolver:
    def solve(self, hessian, linear, lower, upper):
        return None


def test_a_failed_qp_falls_back_to_the_clipped_los_law_and_is_counted():
    settings_ = GuidanceSettings(method="mpc", waypoints=[0.0, 0.0, 0.0, 100.0, 0.0, 0.0])
    guidance = Guidance(settings_, mpc=ModelPredictiveGuidance(None, T, FailingSolver()))
    state = [10.0, 30.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]  # 30 m right of the path
    out = guidance.step(state)
    errors = path_errors(guidance.path.leg, state[:3], 0.0, 0.0)
    los = los_law(guidance.los_gains, errors, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    assert out.qp_status == "fallback" and guidance.fallbacks == 1 and guidance.mpc.failures == 1
    assert out.yaw_rate == pytest.approx(max(-0.2, los.yaw_rate))
    assert out.yaw_rate == -0.2  # the LOS demand exceeds the box


class RaisingSolver:
    def solve(self, hessian, linear, lower, upper):
        raise ValueError("matrix is not positive definite")


class NonFiniteSolver:
    def solve(self, hessian, linear, lower, upper):
        return np.full(len(linear), np.nan)


@pytest.mark.parametrize("solver", [RaisingSolver(), NonFiniteSolver()], ids=["raises", "non-finite"])
def test_a_solver_that_raises_or_returns_nan_is_a_failed_qp_not_a_crash(solver):
    mpc = ModelPredictiveGuidance(None, T, solver)
    result = mpc.solve(np.array([0.0, 5.0, 0.0, 0.0, 0.1, 0.0]), 1.0, 0.0, 0.0)
    assert not result.solved and mpc.failures == 1 and np.all(np.isfinite(result.first_move))


def test_daqp_reports_an_infeasible_box_and_an_overflowed_prediction_never_reaches_it():
    assert DaqpSolver().solve(np.eye(2), np.zeros(2), np.array([1.0, 1.0]), np.array([0.0, 0.0])) is None
    mpc = ModelPredictiveGuidance(None, T)
    result = mpc.solve(np.array([1e308, 1e308, 0.0, 0.0, 1e308, 0.0]), 1.0, 0.0, 0.0)  # E, F overflow to inf
    assert not result.solved and mpc.failures == 1 and np.all(np.isfinite(result.first_move))


def test_forced_failures_are_injected_at_the_requested_rate():
    mpc = ModelPredictiveGuidance(MpcSettings(forced_failure_rate=0.1, forced_failure_seed=5), T)
    outcomes = [mpc.solve(x, 1.0, 0.0, 0.0).solved for x in np.random.default_rng(0).normal(0, 0.1, (1000, 6))]
    assert 60 <= outcomes.count(False) <= 160


def test_settings_reject_a_control_horizon_longer_than_the_prediction():
    with pytest.raises(ValueError, match="control_horizon"):
        MpcSettings(prediction_horizon=3, control_horizon=5)


@pytest.mark.parametrize("settings_, name", [
    ({"prediction_horizon": 0}, "prediction_horizon"), ({"prediction_horizon": -3}, "prediction_horizon"),
    ({"control_horizon": 0}, "control_horizon"), ({"prediction_horizon": 2}, "control_horizon"),
    # the box is −u_max ≤ u ≤ u_max: a non-positive bound is u_min > u_max (or an empty box)
    ({"max_pitch_rate": -0.15}, "max_pitch_rate"), ({"max_yaw_rate": 0.0}, "max_yaw_rate"),
], ids=["Np = 0", "Np < 0", "Nc = 0", "Nc > Np (Np = 2, Nc = 3)", "u_max,1 < 0", "u_max,2 = 0"])
def test_settings_reject_non_positive_horizons_and_bounds_naming_the_field(settings_, name):
    with pytest.raises(ValueError, match=f"'{name}'"):
        MpcSettings(**settings_)
