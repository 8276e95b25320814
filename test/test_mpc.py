"""The MPC kinematic controller (docs/design.md §4.2): condensed QP, box, stability constraint, fallback."""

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

from faults import FailingSolver
from test_references_mpc_smc import EXACT_CASES, spec_model  # (18) by hand; steps that end "exact"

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
                               method="SLSQP", bounds=list(zip(-bound, bound, strict=True)),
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


def test_a_failed_qp_falls_back_to_the_clipped_los_law_and_is_counted():
    settings_ = GuidanceSettings(method="mpc", waypoints=[0.0, 0.0, 0.0, 100.0, 0.0, 0.0])
    guidance = Guidance(settings_, mpc=ModelPredictiveGuidance(None, T, FailingSolver(DaqpSolver(), 1.0, 0)))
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


def test_a_failing_solver_is_counted_and_the_fallback_stays_inside_the_box():
    """A solver that fails (returns None) a tenth of the time: each failure is counted, and the move used
    instead is finite and inside the bounds (the fallback of docs/design.md §4.2)."""
    solver = FailingSolver(DaqpSolver(), 0.1, 5)
    mpc = ModelPredictiveGuidance(None, T, solver)
    results = [mpc.solve(x, 1.0, 0.0, 0.0) for x in np.random.default_rng(0).normal(0, 0.1, (300, 6))]
    assert solver.failed > 10 and mpc.failures == solver.failed == sum(not r.solved for r in results)
    bound = mpc.settings.input_bound
    assert all(np.all(np.abs(r.first_move) <= bound) and np.all(np.isfinite(r.first_move)) for r in results)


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


# --- the error model (18) at other lags and on the band's edge ----------------------------------------------

@pytest.mark.parametrize("t, t1, t2", [(0.1, 2.0, 0.5), (0.5, 3.0, 4.0), (0.2, 0.25, 1.5)])
def test_error_model_18_with_distinct_lags_and_sample_time(t, t1, t2):
    """Source: docs/design.md §4.2 (15), (18):
    the lag entries are 1 − T/T1, 1 − T/T2 and T/T1, T/T2 — with T1 ≠ T2 ≠ 1 s
    and T ≠ 0.1 s so that T/T1 and T·T1 (or the two channels) cannot coincide."""
    s = MpcSettings(pitch_lag=t1, yaw_lag=t2)
    x = np.array([0.4, -0.3, 0.5, 0.6, 0.02, -0.01])
    a, b = error_model(s, t, x, 1.3, 0.45, 0.1)
    a_ref, b_ref = spec_model(s, x, 1.3, 0.45, 0.1, t)
    np.testing.assert_allclose(a, a_ref, rtol=1e-14, atol=0.0)
    np.testing.assert_allclose(b, b_ref, rtol=1e-14, atol=0.0)


def test_error_model_uses_the_limits_on_the_edge_of_the_singular_band():
    """Source: docs/design.md §4.2, the paper's rule "k_y = cos θ_e when |ψ_e| ≤ π/12, k_z = 1 when |θ_e| ≤ π/12": the
    band is closed, so at exactly ±π/12 the limits apply (the quotients there differ by ~1 %)."""
    edge = math.pi / 12
    for sign in (1.0, -1.0):
        a, _ = error_model(MpcSettings(), T, np.array([0, 0, sign * edge, sign * edge, 0, 0]), 1.0, 0.0, 0.0)
        assert a[0, 3] == pytest.approx(T * math.cos(edge), rel=1e-14)      # k_y = cos θ_e
        assert a[1, 2] == pytest.approx(-T, rel=1e-14)                      # k_z = 1
        assert abs(a[0, 3] - T * math.cos(edge) * math.sin(edge) / edge) > 1e-4 * T


def test_default_sample_time_is_the_guidance_period():
    """Source: docs/design.md §8 and MpcSettings' docstring: the sample time T is the guidance period
    (GuidanceSettings.period, 0.1 s), so a controller built without one predicts with that period."""
    mpc = ModelPredictiveGuidance()
    assert mpc.sample_time == GuidanceSettings(waypoints=[0.0, 0.0, 0.0, 100.0, 0.0, 0.0]).period


# --- settings ---------------------------------------------------------------------------------------------

def test_settings_accept_a_control_horizon_equal_to_the_prediction():
    """Source: docs/design.md §4.2 (21): Nc ≤ Np (Θ's last block column is A^(Np−Nc) B; Nc = Np makes it B), so Nc = Np
    is a valid controller whose box solution is the unconstrained −E⁻¹F when the bounds are wide."""
    s = MpcSettings(prediction_horizon=3, control_horizon=3, max_pitch_rate=10.0, max_yaw_rate=10.0,
                    stability_constraint=False)
    mpc = ModelPredictiveGuidance(s, T)
    x = np.array([1.0, 0.5, 0.02, -0.1, 0.0, 0.01])
    a, b = error_model(s, T, x, 1.0, 0.02, 0.0)
    e, f = mpc.cost(mpc.condense(a, b, x))
    assert mpc.solve(x, 1.0, 0.02, 0.0).solved
    assert np.allclose(mpc.previous, -np.linalg.solve(e, f), atol=1e-9) and len(mpc.previous) == 6


@pytest.mark.parametrize("weights", [{"state_weights": [2.0] * 5}, {"input_weights": [2.0, 2.0, 2.0]}],
                         ids=["5 state weights", "3 input weights"])
def test_settings_reject_a_wrong_number_of_weights_in_either_list(weights):
    """Source: docs/design.md §4.2: Q is 6×6 (x has six states) and R 2×2 (two inputs);
    either list wrong is an error."""
    with pytest.raises(ValueError, match="'state_weights' needs 6 values and 'input_weights' 2"):
        MpcSettings(**weights)


# --- the solvers ------------------------------------------------------------------------------------------

class CountingDaqp:
    """daqp's module with Model() counted: how often DaqpSolver sets a workspace up."""

    def __init__(self, daqp) -> None:
        self.daqp, self.models = daqp, 0

    def Model(self):  # noqa: N802 -- daqp's name
        self.models += 1
        return self.daqp.Model()


def box_qp_by_enumeration(h, f, lower, upper):
    """min ½ uᵀ H u + fᵀ u on a 2-D box, by KKT: the unconstrained minimiser if inside, else the best of the
    four edges' 1-D minimisers (each clipped) — exact for a convex 2-D QP."""
    candidates = [np.linalg.solve(h, -f)]
    for i in range(2):
        for fixed in (lower[i], upper[i]):
            j = 1 - i
            u = np.empty(2)
            u[i] = fixed
            u[j] = np.clip(-(f[j] + h[j, i] * fixed) / h[j, j], lower[j], upper[j])
            candidates.append(u)
    inside = [u for u in candidates if np.all(u >= lower - 1e-15) and np.all(u <= upper + 1e-15)]
    return min(inside, key=lambda u: 0.5 * u @ h @ u + f @ u)


def test_daqp_sets_up_once_per_box_and_honours_a_new_box():
    """Source: DaqpSolver's docstring (docs/design.md §14): the workspace is set up once and only updated while the box
    (the same lower/upper arrays) stays; a new box — either bound — is a new set-up, and every answer is the
    box QP's minimiser (KKT by enumeration of the 2-D box's edges)."""
    solver = DaqpSolver()
    solver._daqp = counter = CountingDaqp(solver._daqp)
    h, f = np.array([[4.0, 1.0], [1.0, 2.0]]), np.array([-3.0, 0.5])
    wide_lower, wide_upper = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    for k in range(3):                                   # same arrays: one set-up, then updates
        fk = f * (1 + k)
        assert np.allclose(solver.solve(h, fk, wide_lower, wide_upper),
                           box_qp_by_enumeration(h, fk, wide_lower, wide_upper), atol=1e-12)
    assert counter.models == 1
    tight_upper = np.array([0.2, 1.0])                   # a new upper bound only
    assert np.allclose(solver.solve(h, f, wide_lower, tight_upper), [0.2, -0.35], atol=1e-12)
    assert counter.models == 2
    tight_lower = np.array([-1.0, 0.1])                  # then a new lower bound only, the same upper
    assert np.allclose(solver.solve(h, f, tight_lower, tight_upper),
                       box_qp_by_enumeration(h, f, tight_lower, tight_upper), atol=1e-12)
    assert counter.models == 3
    assert np.allclose(solver.solve(h, 2 * f, tight_lower, tight_upper),
                       box_qp_by_enumeration(h, 2 * f, tight_lower, tight_upper), atol=1e-12)
    assert counter.models == 3


def test_daqp_recovers_after_a_failed_set_up():
    """Source: DaqpSolver: a set-up that fails (an empty box, lower > upper) reports failure (None) and leaves
    no half-built workspace, so the next call — even with the box used before it — solves normally."""
    solver = DaqpSolver()
    h, f = np.array([[4.0, 1.0], [1.0, 2.0]]), np.array([-3.0, 0.5])
    lower, upper = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    expected = box_qp_by_enumeration(h, f, lower, upper)
    assert np.allclose(solver.solve(h, f, lower, upper), expected, atol=1e-12)
    assert solver.solve(h, f, np.array([1.0, 1.0]), np.array([0.0, 0.0])) is None
    assert np.allclose(solver.solve(h, f, lower, upper), expected, atol=1e-12)


def test_qpsolvers_default_is_osqp_and_solves_the_box_qp():
    """Source: QpSolversSolver's docstring: OSQP by default (qpsolvers' name "osqp"); with tight tolerances its
    answer is the box QP's minimiser (KKT by enumeration of the edges)."""
    solver = QpSolversSolver(eps_abs=1e-10, eps_rel=1e-10, max_iter=100000, polishing=True, verbose=False)
    assert solver.solver == "osqp"
    h, f = np.array([[4.0, 1.0], [1.0, 2.0]]), np.array([-3.0, 0.5])
    lower, upper = np.array([-1.0, -1.0]), np.array([0.2, 1.0])
    assert np.allclose(solver.solve(h, f, lower, upper), box_qp_by_enumeration(h, f, lower, upper), atol=1e-8)


def test_qpsolvers_reports_an_unsolved_qp_as_none():
    """Source: BoxQpSolver's protocol ("None when the solver fails"): OSQP stopped after one iteration
    (qpsolvers returns no solution then) is a failure, reported as None, not an array."""
    solver = QpSolversSolver("osqp", max_iter=1, polishing=False, verbose=False)
    with pytest.warns(UserWarning):
        x = solver.solve(np.array([[4.0, 1.0], [1.0, 2.0]]), np.array([-3.0, 0.5]), -np.ones(2), np.ones(2))
    assert x is None


# --- MpcResult and StabilityCounts as documented ----------------------------------------------------------

class RecordingSolver:
    """DAQP, keeping every (H, f) handed over and the answer."""

    def __init__(self) -> None:
        self.inner, self.calls = DaqpSolver(), []

    def solve(self, hessian, linear, lower, upper):
        u = self.inner.solve(hessian, linear, lower, upper)
        self.calls.append((np.array(hessian), np.array(linear), None if u is None else np.array(u)))
        return u




def stability_problem(mpc, x, surge, path_pitch):
    """E, F and g of (28) for the controller's next step (before solve() replaces its previous plan)."""
    a, b = error_model(mpc.settings, mpc.sample_time, x, surge, x[2] + path_pitch, path_pitch)
    c = mpc.condense(a, b, x)
    e, f = mpc.cost(c)
    m_matrix, m_vector, constant = mpc.stability_terms(c, x)

    def g(u):
        v = u[-2:]
        return float(v @ m_matrix @ v + 2.0 * m_vector @ v + constant)
    return e, f, m_matrix, m_vector, g


def test_solves_count_the_box_qps_handed_to_the_solver_for_every_status():
    """Source: MpcResult.solves, "box QPs solved this step": it equals the number of solver calls — 1 when the
    constraint is off or inactive, 2 when capped (the box QP and λ = ρ), more when exact — and the status and
    multiplier follow the documented meaning ("λ of the ellipse (0 when inactive)"; capped keeps λ = ρ)."""
    rng = np.random.default_rng(11)
    seen = set()
    cases = [(rng.normal(0.0, STATE_SCALE, 6), rng.uniform(-0.15, 0.15, 6) * np.tile([1.0, 4 / 3], 3), 1.0, 0.0)
             for _ in range(30)] + [(np.array(x), np.array(p), u, pf) for x, p, u, pf in EXACT_CASES]
    for x, previous, surge, path_pitch in cases:
        for constraint in (True, False):
            recorder = RecordingSolver()
            mpc = ModelPredictiveGuidance(MpcSettings(stability_constraint=constraint), T, recorder)
            mpc.previous = previous.copy()
            result = mpc.solve(x, surge, x[2] + path_pitch, path_pitch)
            status = result.stability_status
            seen.add(status)
            assert result.solved and result.solves == len(recorder.calls)
            expected = {"off": 1, "inactive": 1, "capped": 2}
            if status in expected:
                assert result.solves == expected[status]
            else:
                assert status == "exact" and result.solves > 2
            assert result.multiplier == {"off": 0.0, "inactive": 0.0, "capped": 10.0}.get(status, result.multiplier)
            assert (status == "off") == (not constraint) and (status == "off") == math.isnan(result.stability_value)
    assert seen == {"off", "inactive", "capped", "exact"}


def test_stability_counts_tally_the_steps_by_status_and_keep_the_largest_g():
    """Source: StabilityCounts' docstring and fields ("how the stability constraint (28) went, step by step";
    maximum = largest g seen): over a run of steps on one controller the counts equal the tally of the
    returned statuses and maximum the largest reported g
    (docs/design.md §4.2: "count inactive / exact / capped steps")."""
    rng = np.random.default_rng(12)
    mpc = ModelPredictiveGuidance(None, T)
    cases = [(rng.normal(0.0, STATE_SCALE, 6), rng.uniform(-0.15, 0.15, 6) * np.tile([1.0, 4 / 3], 3), 1.0, 0.0)
             for _ in range(30)] + [(np.array(x), np.array(p), u, pf) for x, p, u, pf in EXACT_CASES]
    statuses, values = [], []
    for x, previous, surge, path_pitch in cases:
        mpc.previous = previous.copy()
        result = mpc.solve(x, surge, x[2] + path_pitch, path_pitch)
        statuses.append(result.stability_status)
        values.append(result.stability_value)
        if len(values) == 1:
            assert mpc.counts.maximum == values[0]
    assert min(statuses.count(s) for s in ("inactive", "exact", "capped")) >= 2
    counts = mpc.counts
    assert (counts.inactive, counts.exact, counts.capped) == (
        statuses.count("inactive"), statuses.count("exact"), statuses.count("capped"))
    assert counts.maximum == max(values)


def test_zero_error_with_no_previous_plan_is_inactive_with_g_zero():
    """Source: docs/design.md §4.2 (28), g ≤ 0 is the constraint: at x_k = 0 with U_{k−1} = 0 the box solution is U = 0
    (F = 0) and g(0) = 0 − 0 + 0 − 0 = 0 exactly, which meets g ≤ 0: inactive, one box QP, λ = 0."""
    mpc = ModelPredictiveGuidance(None, T)
    result = mpc.solve(np.zeros(6), 1.0, 0.0, 0.0)
    assert result.stability_status == "inactive" and result.stability_value == 0.0
    assert result.multiplier == 0.0 and result.solves == 1 and mpc.counts.inactive == 1


def test_constraint_off_reports_status_off_no_multiplier_and_one_solve():
    """Source: MpcResult's comments: stability_value is nan when the constraint is off, the status "off"; no
    ellipse is imposed, so λ = 0 (as the guidance reports for the LOS law), and one box QP is solved."""
    mpc = ModelPredictiveGuidance(MpcSettings(stability_constraint=False), T)
    result = mpc.solve(np.array([1.0, 0.5, 0.02, -0.1, 0.0, 0.01]), 1.0, 0.02, 0.0)
    assert result.stability_status == "off" and math.isnan(result.stability_value)
    assert result.multiplier == 0.0 and result.solves == 1 and result.solved


def test_a_single_move_horizon_returns_two_vectors_for_both_moves():
    """Source: MpcResult: first_move and next_move are [q_d, r_d] pairs; with Nc = 1 the plan has one move, which
    is held (next − first = 0, the guidance's rate feed-forward (next − first)/T is zero, not a shape error)."""
    s = MpcSettings(control_horizon=1)
    mpc = ModelPredictiveGuidance(s, T)
    result = mpc.solve(np.array([1.0, 0.5, 0.02, -0.1, 0.0, 0.01]), 1.0, 0.02, 0.0)
    assert result.first_move.shape == (2,) and result.next_move.shape == (2,)
    assert np.array_equal(result.next_move, result.first_move)
    guidance = Guidance(GuidanceSettings(method="mpc", waypoints=[0.0, 0.0, 0.0, 100.0, 0.0, 0.0]), mpc_settings=s)
    out = guidance.step([10.0, 3.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    assert out.pitch_rate_rate == 0.0 and out.yaw_rate_rate == 0.0


class FailOnCall:
    """DAQP that fails on the given call numbers (1-based), to fail a chosen stage of the step."""

    def __init__(self, *fail) -> None:
        self.inner, self.fail, self.calls = DaqpSolver(), set(fail), 0

    def solve(self, hessian, linear, lower, upper):
        self.calls += 1
        return None if self.calls in self.fail else self.inner.solve(hessian, linear, lower, upper)


def test_a_failed_step_is_the_documented_fallback_and_every_failure_is_counted():
    """Source: MpcResult's comments and docs/design.md §4.2
    ("a QP that fails ... falls back ..., counted"): a failed step
    is status "fallback", solved = False, zero moves (the caller applies the clipped LOS law), g = nan, λ = 0,
    solves = the box QPs tried (here the first, then the λ = ρ one); failures counts each failed step."""
    mpc = ModelPredictiveGuidance(None, T, FailingSolver(DaqpSolver(), 1.0, 0))
    for k in range(1, 4):
        result = mpc.solve(np.array([0.0, 5.0, 0.0, 0.0, 0.1, 0.0]), 1.0, 0.0, 0.0)
        assert mpc.failures == k
        assert result.stability_status == "fallback" and not result.solved and result.solves == 1
        assert np.array_equal(result.first_move, np.zeros(2)) and np.array_equal(result.next_move, np.zeros(2))
        assert math.isnan(result.stability_value) and result.multiplier == 0.0
    # a step that needs λ = ρ (its box solution has g > 0), with that second QP failing
    x, previous, surge, path_pitch = (np.array(v) if isinstance(v, list) else v for v in EXACT_CASES[0])
    solver = FailOnCall(2)
    mpc = ModelPredictiveGuidance(None, T, solver)
    mpc.previous = previous.copy()
    result = mpc.solve(x, surge, x[2] + path_pitch, path_pitch)
    assert result.stability_status == "fallback" and result.solves == 2 == solver.calls and mpc.failures == 1
    assert result.solved is False  # MpcResult.solved is a bool, as its annotation says


def test_a_solve_failing_inside_the_multiplier_search_keeps_the_feasible_end_of_the_bracket():
    """Source: solve()'s comment at the search ("keep the feasible end of the bracket"): when a QP of the
    λ search fails, the step ends with the last feasible solution, U(ρ) if none was found yet -- accepted as
    "exact" at λ = ρ, g ≤ 0, not a fallback and not counted as a failure."""
    x, previous, surge, path_pitch = (np.array(v) if isinstance(v, list) else v for v in EXACT_CASES[0])
    solver = FailOnCall(3)  # the box QP, U(ρ), then the first point of the search fails
    mpc = ModelPredictiveGuidance(None, T, solver)
    mpc.previous = previous.copy()
    result = mpc.solve(x, surge, x[2] + path_pitch, path_pitch)
    assert result.stability_status == "exact" and result.solved is True and result.solves == 3 == solver.calls
    assert result.multiplier == mpc.settings.stability_penalty and result.stability_value <= 0.0
    assert mpc.failures == 0 and mpc.counts.exact == 1


def test_an_overflowed_prediction_is_never_handed_to_the_solver():
    """Source: ModelPredictiveGuidance._solve_box's comment: an overflowed prediction (E or F not finite) is a
    failed QP without a solver call. A huge error state overflows F = Θᵀ Q̄ Ψ x_k while E (independent of x_k)
    stays finite."""
    recorder = RecordingSolver()
    mpc = ModelPredictiveGuidance(None, T, recorder)
    x = np.array([1.7e308, 1.7e308, 0.0, 0.0, 1.7e308, 1.7e308])
    e, f, *_ = stability_problem(mpc, x, 1.0, 0.0)
    assert np.all(np.isfinite(e)) and not np.all(np.isfinite(f))
    result = mpc.solve(x, 1.0, 0.0, 0.0)
    assert not result.solved and recorder.calls == []


def test_clip_bounds_the_los_fallback_on_both_sides():
    """Source: clip()'s docstring, the box (22)–(23): −u_max ≤ u ≤ u_max, u_max = [0.15, 0.2] rad/s."""
    mpc = ModelPredictiveGuidance(None, T)
    assert np.array_equal(mpc.clip(np.array([1.0, -1.0])), [0.15, -0.2])
    assert np.array_equal(mpc.clip(np.array([-1.0, 1.0])), [-0.15, 0.2])
    assert np.array_equal(mpc.clip(np.array([0.1, -0.1])), [0.1, -0.1])


# --- the multiplier search: Illinois regula falsi on g(λ) ------------------------------------------------------

def illinois_search(phi, rho, g_zero, g_rho):
    """The bracketed secant search of the module docstring and solve()'s comment, written out from the
    textbook Illinois method (Dowell & Jarratt 1971): g(λ) = phi(λ) decreases, g(0) > 0 ≥ g(ρ); regula falsi
    on [low, high]; when the same end is replaced twice running, the value kept at the other end is halved;
    a point outside (low, high) is replaced by the midpoint. Stops when g(high) > −1e-10 (g = 0 met), the
    bracket is narrower than 1e-14·max(1, ρ), or after 60 points. Returns the points tried, λ and g(λ) kept."""
    low, g_low, high, g_high = 0.0, g_zero, rho, g_rho
    tried, replaced = [], None
    while len(tried) < 60 and g_high <= -1e-10 and high - low >= 1e-14 * max(1.0, rho):
        lam = high - g_high * (high - low) / (g_high - g_low)
        if not low < lam < high:
            lam = 0.5 * (low + high)
        tried.append(lam)
        g_lam = phi(lam)
        if g_lam <= 0.0:                   # feasible: the new upper end
            if replaced == "high":
                g_low *= 0.5
            high, g_high, replaced = lam, g_lam, "high"
        else:
            if replaced == "low":
                g_high *= 0.5
            low, g_low, replaced = lam, g_lam, "low"
    return tried, high, phi(high) if tried else g_rho


def test_exact_multiplier_search_is_the_illinois_method_on_the_box_qp():
    """Source: docs/design.md §4.2/§14 and the module docstring: the QP at multiplier λ is E + λ·blkdiag(0, …, M),
    F + λ·[0, …, m] (J + λ g, KKT of the ellipse), and λ is found by the Illinois search on g(U(λ)). Every QP the
    controller hands over must have that form, the λ's must be those of illinois_search() driven by an
    independent solve of the same QPs, and the result keeps the last feasible λ with g(λ) within 1e-10 of 0."""
    for x, previous, surge, path_pitch in EXACT_CASES:
        x, previous = np.array(x), np.array(previous)
        recorder = RecordingSolver()
        mpc = ModelPredictiveGuidance(None, T, recorder)
        mpc.previous = previous.copy()
        e, f, m_matrix, m_vector, g = stability_problem(mpc, x, surge, path_pitch)
        rho, lower, upper = mpc.settings.stability_penalty, mpc._lower, mpc._upper
        reference = DaqpSolver()

        def box_solution(lam):
            h, q = e.copy(), f.copy()
            h[4:, 4:] += lam * m_matrix
            q[4:] += lam * m_vector
            return reference.solve(h, q, lower, upper)

        tried, lam_kept, g_kept = illinois_search(lambda lam: g(box_solution(lam)), rho, g(box_solution(0.0)),
                                                  g(box_solution(rho)))
        result = mpc.solve(x, surge, x[2] + path_pitch, path_pitch)
        multipliers = []
        for h, q, _ in recorder.calls:
            lam = float(np.sum((h - e)[4:, 4:] * m_matrix) / np.sum(m_matrix * m_matrix))
            expected_h, expected_q = e.copy(), f.copy()
            expected_h[4:, 4:] += lam * m_matrix
            expected_q[4:] += lam * m_vector
            np.testing.assert_allclose(h, expected_h, rtol=0, atol=1e-12)
            np.testing.assert_allclose(q, expected_q, rtol=0, atol=1e-12)
            multipliers.append(lam)
        assert result.stability_status == "exact" and result.solves == len(recorder.calls) == 2 + len(tried)
        np.testing.assert_allclose(multipliers, [0.0, rho, *tried], rtol=1e-9, atol=1e-12)
        assert result.multiplier == pytest.approx(lam_kept, rel=1e-12)
        assert result.stability_value == pytest.approx(g_kept, abs=1e-15) and -1e-10 < g_kept <= 0.0
        assert np.allclose(mpc.previous, box_solution(lam_kept), atol=1e-12)


class ScriptedSolver:
    """A stand-in solver for the search alone. With Q = 0 the QP at multiplier λ has H = R̄ + λ·blkdiag(0, R), so
    λ is read off H; the answer is U = [0, …, 0, move(λ)], which sets g(U) = moveᵀ R move − u_{k−1}ᵀ R u_{k−1}."""

    def __init__(self, move, r) -> None:
        self.move, self.r, self.multipliers = move, r, []

    def solve(self, hessian, linear, lower, upper):
        lam = hessian[-1, -1] / self.r - 1.0
        self.multipliers.append(lam)
        u = np.zeros(len(linear))
        u[-2:] = self.move(lam)
        return u


def scripted_step(move, rho, first_move=(0.1, 0.0), input_weight=2.0):
    """One step of a Q = 0 controller (g depends on the last move only) with ScriptedSolver(move)."""
    s = MpcSettings(state_weights=[0.0] * 6, input_weights=[input_weight, input_weight], stability_penalty=rho,
                    max_pitch_rate=10.0, max_yaw_rate=10.0)
    solver = ScriptedSolver(move, input_weight)
    mpc = ModelPredictiveGuidance(s, T, solver)
    mpc.previous = np.array([*first_move, 0.0, 0.0, 0.0, 0.0])
    *_, g = stability_problem(mpc, np.zeros(6), 1.0, 0.0)
    result = mpc.solve(np.zeros(6), 1.0, 0.0, 0.0)
    return result, solver.multipliers, lambda lam: g(np.r_[0.0, 0.0, 0.0, 0.0, move(lam)])


def jump(at, before, after):
    """move(λ): ``before`` below λ = at, ``after`` from it on (g(λ) with a jump: a bracket that only narrows)."""
    return lambda lam: np.array(before if lam < at else after)


def extreme_jump(at, g_before, g_after_magnitude, r=1e6):
    """(move, u_{k−1|k−1}, r) for a jump of g from ≈ g_before to −g_after_magnitude at λ = at (Q = 0, R = r·I):
    u_{k−1|k−1} = (p, 0) with r p² = g_after_magnitude, the last move 0 after the jump."""
    p = math.sqrt(g_after_magnitude / r)
    before = (math.sqrt((g_before + p * (r * p)) / r), 0.0)
    return jump(at, before, (0.0, 0.0)), (p, 0.0), r


SMALL = ((0.1, 0.0), 2.0)     # u_{k−1|k−1} = (0.1, 0), R = 2 I: g = 2 |u_l|² − 0.02


@pytest.mark.parametrize("rho, move, first, r", [
    (10.0, jump(3.3, (0.15, 0.0), (0.05, 0.0)), *SMALL),     # g jumps from +0.025 to −0.015: the bracket narrows
    (10.0, jump(7.0, (3.0, 0.0), (0.0, 0.0)), *SMALL),       # +18 to −0.02: the 60-point cap is reached
    (1.0, jump(0.37, (0.15, 0.0), (0.05, 0.0)), *SMALL),     # ρ < 2: the width test with max(1, ρ) = 1
    (1.0, jump(0.61, (0.2, 0.0), (0.0, 0.0)), *SMALL),
    (1.5, jump(0.9, (0.12, 0.0), (0.08, 0.0)), *SMALL),
    (40.0, jump(0.02, (0.15, 0.0), (0.05, 0.0)), *SMALL),
    (1e-14, jump(5e-15, (0.15, 0.0), (0.05, 0.0)), *SMALL),  # a bracket [0, ρ] exactly as wide as the width test
    # g(low) ≪ |g(high)| or the reverse: the secant point rounds onto an end of the bracket, the midpoint is taken
    (10.0, *extreme_jump(8.79075766171301, 9.08188890996488e-09, 17115091.239560075)),
    (10.0, *extreme_jump(9.560342718892494, 9047940.6, 1.042136529e-09)),
], ids=["jump at 3.3", "jump to the cap", "rho 1 a", "rho 1 b", "rho 1.5", "rho 40", "rho 1e-14",
        "secant onto low", "secant onto high"])
def test_multiplier_search_follows_illinois_when_g_jumps(rho, move, first, r):
    """Source: as test_exact_multiplier_search_is_the_illinois_method_on_the_box_qp, on a g(λ) that has no root
    (a jump from g > 0 to g < 0): the λ's tried, the number of box QPs and the λ kept are illinois_search()'s —
    its width test, 60-point cap and midpoint safeguard decide where it goes and stops."""
    result, multipliers, phi = scripted_step(move, rho, first_move=first, input_weight=r)
    tried, lam_kept, g_kept = illinois_search(phi, rho, phi(0.0), phi(rho))
    assert result.stability_status == "exact" and result.solves == len(multipliers) == 2 + len(tried)
    np.testing.assert_allclose(multipliers, [0.0, rho, *tried], rtol=1e-12, atol=1e-15 * max(1.0, rho))
    assert result.multiplier == lam_kept and result.stability_value == g_kept


def test_g_exactly_zero_at_rho_is_met_not_capped():
    """Source: docs/design.md §4.2 and the module docstring:
    "capped" is kept only when even λ = ρ leaves g > 0; g = 0 at
    λ = ρ meets g ≤ 0 (exact, λ = ρ, no further search). Here the λ = ρ answer repeats u_{k−1|k−1} as the last
    move, so g = uᵀRu − uᵀRu = 0 exactly."""
    result, multipliers, phi = scripted_step(jump(10.0, (0.15, 0.0), (0.1, 0.0)), 10.0)
    assert phi(10.0) == 0.0 and phi(0.0) > 0.0
    assert result.stability_status == "exact" and result.multiplier == 10.0 and result.solves == 2
    assert result.stability_value == 0.0


def test_a_candidate_with_g_exactly_zero_becomes_the_feasible_end():
    """Source: docs/design.md §4.2, the constraint is g ≤ 0:
    a λ in the search whose g is exactly 0 is feasible, so it is
    kept (exact, that λ, g = 0) and the search stops there (g(high) > −1e-10)."""
    result, multipliers, phi = scripted_step(lambda lam: np.array((0.15, 0.0) if lam == 0.0 else
                                                                  (0.0, 0.0) if lam > 9.0 else (0.1, 0.0)), 10.0)
    assert phi(5.0) == 0.0
    assert result.stability_status == "exact" and result.solves == 3
    assert result.multiplier == pytest.approx(multipliers[2], rel=1e-12) and 0.0 < result.multiplier < 10.0
    assert result.stability_value == 0.0


def test_search_goes_on_while_g_is_minus_1e_10_exactly():
    """Source: illinois_search()'s stopping rule, g(high) > −1e-10 strictly: with g(ρ) = −1e-10 exactly the search
    still runs (Q = 0, R = I, u_{k−1|k−1} = (1e-5, 0): const = −1.0000000000000002e-10, and a last move of
    (8.04e-14, 0) brings g to −1e-10)."""
    move = jump(1e-9, (0.1, 0.0), (8.04e-14, 0.0))
    result, multipliers, phi = scripted_step(move, 10.0, first_move=(1e-5, 0.0), input_weight=1.0)
    assert phi(10.0) == -1e-10
    tried, lam_kept, g_kept = illinois_search(phi, 10.0, phi(0.0), phi(10.0))
    assert len(tried) > 0 and result.solves == 2 + len(tried) and result.multiplier == lam_kept


def test_an_integer_error_state_is_taken_as_floats():
    """Source: solve()'s contract, x is the error state (numbers): an integer array gives the same step as its
    float copy — the compiled kernels take float64 only, so solve() must convert (under numba an int64 state
    is a typing error)."""
    as_int = ModelPredictiveGuidance(None, T).solve(np.array([2, -1, 0, 0, 0, 0]), 1.0, 0.0, 0.0)
    as_float = ModelPredictiveGuidance(None, T).solve(np.array([2.0, -1.0, 0.0, 0.0, 0.0, 0.0]), 1.0, 0.0, 0.0)
    assert np.array_equal(as_int.first_move, as_float.first_move) and as_int.solved
