"""The MPC's cost and stability value and the SMC's λ terms against independent references (issue 13, item 1).

The references here do not reuse the code under test:

- MPC: the frozen LTV error model (18) is written out again from docs/design.md §4.2 and *simulated step by step*
  over the horizon, and the cost (24) J = Σ_{i=1..Np} x_iᵀ Q x_i + Σ_{i<Nc} u_iᵀ R u_i and the stability
  value (28) are evaluated directly on that trajectory. Nothing is taken from Θ, Ψ, E, F, M, m.
- MPC turn direction: by geometry (docs/design.md §1, §3): y_e > 0 to the right of the path, ψ positive clockwise,
  so a vehicle right of a northbound leg must turn left (r_d < 0) toward it.
- SMC: the control law (36) with the auxiliary system's terms, from docs/design.md §6 written out by hand, on
  controller states with λ1, λ2 ≠ 0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv_control.controller import ControllerSettings
from auv_control.smc import SlidingModeController, SmcGains
from auv_guidance.mpc import ModelPredictiveGuidance, MpcSettings
from auv_guidance.path import Leg, path_errors
from auv_model.remus100 import Remus100
from auv_model.state import VehicleState

PERIOD = ControllerSettings().period  # s, the dynamics controller's period (config/params.yaml)

T = 0.1
STATE_SCALE = np.array([3.0, 1.0, 0.1, 0.3, 0.05, 0.1])


# --- the independent reference: docs/design.md §4.2 written out again ----------------------------------------------

def spec_model(s: MpcSettings, x: np.ndarray, surge: float, pitch: float, path_pitch: float,
               t: float = T):
    """A_k, B_k of (18) from docs/design.md §4.2 for the sample time t and the lags of ``s``, the singularity rule
    with the limit inside ±π/12."""
    theta_e, psi_e = x[2], x[3]
    k_y = math.cos(theta_e) if abs(psi_e) <= math.pi / 12 else math.cos(theta_e) * math.sin(psi_e) / psi_e
    k_z = 1.0 if abs(theta_e) <= math.pi / 12 else math.sin(theta_e) / theta_e
    t1, t2 = s.pitch_lag, s.yaw_lag
    a = np.array([[1, 0, 0, t * surge * k_y, 0, 0],
                  [0, 1, -t * surge * k_z, 0, 0, 0],
                  [0, 0, 1, 0, t, 0],
                  [0, 0, 0, 1, 0, t * math.cos(path_pitch) / math.cos(pitch)],
                  [0, 0, 0, 0, 1 - t / t1, 0],
                  [0, 0, 0, 0, 0, 1 - t / t2]], dtype=float)
    b = np.zeros((6, 2))
    b[4, 0], b[5, 1] = t / t1, t / t2
    return a, b


def simulate(a, b, x0, moves, steps):
    """x_1 … x_steps of x_{i+1} = A x_i + B u_i; u_i = moves[i] while there are moves, then zero."""
    out, x = [], np.asarray(x0, dtype=float)
    for i in range(steps):
        u = moves[i] if i < len(moves) else np.zeros(2)
        x = a @ x + b @ u
        out.append(x)
    return out


def direct_cost(s: MpcSettings, a, b, x0, flat_u) -> float:
    """(24): Σ_{i=1..Np} x_iᵀ Q x_i + Σ_{i<Nc} u_iᵀ R u_i on the simulated trajectory."""
    q, r = np.array(s.state_weights), np.array(s.input_weights)
    moves = np.asarray(flat_u, dtype=float).reshape(-1, 2)
    states = simulate(a, b, x0, moves, s.prediction_horizon)
    return float(sum(xi @ (q * xi) for xi in states) + sum(ui @ (r * ui) for ui in moves))


def direct_stability_value(s: MpcSettings, a, b, x0, previous, flat_u) -> float:
    """(28) on the trajectory of Ū_k = [u_{k|k−1} … u_{k+Nc−2|k−1}, u_{k+Nc−1|k}] (the paper's feasible
    sequence: the previous plan shifted by one, this plan's last move appended), zero moves after Nc:
    ȳ_{k+Np}ᵀ Q ȳ_{k+Np} − x_kᵀ Q x_k + u_{k+Nc−1|k}ᵀ R u_{k+Nc−1|k} − u_{k−1|k−1}ᵀ R u_{k−1|k−1}."""
    q, r = np.array(s.state_weights), np.array(s.input_weights)
    prev = np.asarray(previous, dtype=float).reshape(-1, 2)
    last = np.asarray(flat_u, dtype=float).reshape(-1, 2)[-1]
    moves = np.vstack([prev[1:], last])
    terminal = simulate(a, b, x0, moves, s.prediction_horizon)[-1]
    return float(terminal @ (q * terminal) - x0 @ (q * x0) + last @ (r * last) - prev[0] @ (r * prev[0]))


class RecordingSolver:
    """Wraps the project's default solver and keeps every (H, f) it is handed."""

    def __init__(self, inner) -> None:
        self.inner, self.calls = inner, []

    def solve(self, hessian, linear, lower, upper):
        self.calls.append((np.array(hessian, dtype=float), np.array(linear, dtype=float)))
        return self.inner.solve(hessian, linear, lower, upper)


def random_cases(seed: int, count: int, scale: float = 1.0):
    """(x, surge, path_pitch) with the vehicle's pitch θ = θ_e + θ_F, as the guidance feeds the MPC."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        x = rng.normal(0.0, STATE_SCALE * scale, 6)
        yield x, float(rng.uniform(0.5, 1.5)), float(rng.uniform(-0.3, 0.3))


# --- (a) the QP objective is the directly evaluated cost ---------------------------------------------------

def test_qp_handed_to_the_solver_is_the_cost_24_simulated_step_by_step():
    """Source: docs/design.md §4.2 (24)/(29), J = Uᵀ E U + 2 Uᵀ F + const; the solver minimises ½ Uᵀ H U + fᵀ U, so
    2(½ Uᵀ H U + fᵀ U) must equal J(U) − J(0) for every U, J from the simulated error model (18)."""
    s = MpcSettings(stability_constraint=False)
    rng = np.random.default_rng(5)
    for x, surge, path_pitch in random_cases(1, 10):
        pitch = x[2] + path_pitch
        recorder = RecordingSolver(ModelPredictiveGuidance(s, T).solver)
        mpc = ModelPredictiveGuidance(s, T, recorder)
        mpc.solve(x, surge, pitch, path_pitch)
        (h, f), = recorder.calls
        a, b = spec_model(s, x, surge, pitch, path_pitch)
        j0 = direct_cost(s, a, b, x, np.zeros(6))
        for u in rng.uniform(-0.3, 0.3, (5, 6)):
            qp = 2.0 * (0.5 * u @ h @ u + f @ u)
            assert qp == pytest.approx(direct_cost(s, a, b, x, u) - j0, rel=1e-9, abs=1e-12)


def test_public_cost_e_f_match_the_simulated_cost_24():
    """Source: docs/design.md §4.2, E = Θᵀ Q̄ Θ + R̄, F = Θᵀ Q̄ Ψ x_k: Uᵀ E U + 2 Uᵀ F = J(U) − J(0) (cost() is the
    documented way to build them; the model comes from spec_model, not error_model)."""
    s = MpcSettings()
    mpc = ModelPredictiveGuidance(s, T)
    rng = np.random.default_rng(6)
    for x, surge, path_pitch in random_cases(2, 10):
        a, b = spec_model(s, x, surge, x[2] + path_pitch, path_pitch)
        e, f = mpc.cost(mpc.condense(a, b, x))
        j0 = direct_cost(s, a, b, x, np.zeros(6))
        for u in rng.uniform(-0.3, 0.3, (5, 6)):
            assert u @ e @ u + 2 * u @ f == pytest.approx(direct_cost(s, a, b, x, u) - j0, rel=1e-9, abs=1e-12)


# --- (b) the solver's optimum is optimal under the direct cost --------------------------------------------

def test_box_optimum_is_no_worse_than_any_perturbation_inside_the_box():
    """Source: docs/design.md §4.2 (29) with (22)–(23): the returned plan minimises the simulated cost (24) over the
    box, so no perturbation clipped to the box does better. States up to twice the usual scale saturate
    some moves, so the bounds matter."""
    s = MpcSettings(stability_constraint=False)
    bound = np.tile(s.input_bound, s.control_horizon)
    rng = np.random.default_rng(7)
    saturated = 0
    for x, surge, path_pitch in random_cases(3, 12, scale=2.0):
        pitch = x[2] + path_pitch
        mpc = ModelPredictiveGuidance(s, T)
        result = mpc.solve(x, surge, pitch, path_pitch)
        assert result.solved
        best = mpc.previous.copy()                         # the whole plan U_k, kept for the next step
        assert np.allclose(best[:2], result.first_move) and np.allclose(best[2:4], result.next_move)
        assert np.all(np.abs(best) <= bound + 1e-9)
        saturated += int(np.any(np.abs(best) >= bound - 1e-6))
        a, b = spec_model(s, x, surge, pitch, path_pitch)
        j_best = direct_cost(s, a, b, x, best)
        for size in (1e-3, 1e-2, 0.1):
            for delta in rng.normal(0.0, size, (20, 6)):
                other = np.clip(best + delta, -bound, bound)
                assert j_best <= direct_cost(s, a, b, x, other) + 1e-9 * max(1.0, abs(j_best))
    assert saturated >= 3, "the cases must exercise the box"


# --- (c) the turn direction, by geometry -----------------------------------------------------------------

@pytest.mark.parametrize("stability_constraint", [False, True])
def test_geometry_vehicle_right_of_a_northbound_path_turns_left(stability_constraint):
    """Source: geometry, docs/design.md §1 and §3: 3 m east of a northbound leg heading north is y_e = +3 (right of
    the path); ψ is positive clockwise, so turning toward the path is turning left: r_d < 0. Mirrored on the
    left: r_d > 0. Pitch: 3 m below a level leg (z_e = +3), θ positive nose up, z_e' = −u sin θ_e: the
    vehicle must pitch up, q_d > 0."""
    leg = Leg.between(1, (0, 0, 5), (100, 0, 5))
    s = MpcSettings(stability_constraint=stability_constraint)

    def demand(position):
        e = path_errors(leg, position, 0.0, 0.0)
        x = np.array([e.cross_track, e.vertical, e.pitch, e.yaw, 0.0, 0.0])
        return ModelPredictiveGuidance(s, T).solve(x, 1.0, 0.0, leg.path_pitch).first_move

    right = demand((30.0, 3.0, 5.0))
    assert right[1] < -0.05 and abs(right[0]) < 1e-9       # left turn, no pitch
    left = demand((30.0, -3.0, 5.0))
    assert left[1] > 0.05 and left[1] == pytest.approx(-right[1], abs=1e-9)
    below = demand((30.0, 0.0, 8.0))
    assert below[0] > 0.05 and abs(below[1]) < 1e-9       # nose up toward the path


# --- (d) the reported stability value is (28) evaluated directly -------------------------------------------

# (x, U_{k−1}, surge, θ_F) whose step ends "exact" (rare at random: found by a search of 11 000 draws)
EXACT_CASES = [
    ([-4.6968, 0.9122, -0.0199, 0.0666, -0.0264, -0.2087], [-0.0548, -0.0174, -0.1473, -0.1939, 0.0021, 0.1268],
     1.492, -0.094),
    ([0.5065, -1.3675, 0.0989, -0.7464, 0.0533, 0.0251], [-0.1382, -0.0578, 0.0166, -0.0361, 0.0179, 0.1396],
     1.12, 0.091),
    ([-0.046, -0.1679, 0.0513, -0.0745, 0.0443, -0.2081], [-0.1363, 0.1312, 0.0478, 0.0115, -0.0632, -0.0462],
     0.52, 0.084),
    ([0.3898, -0.9314, 0.0277, -0.4261, 0.0314, -0.2067], [0.0038, 0.1315, 0.0795, -0.0565, 0.1395, -0.1259],
     0.929, -0.142),
]


def stability_steps():
    """Random (x, U_{k−1}, surge, θ_F) — inactive and capped steps — followed by the exact cases."""
    rng = np.random.default_rng(11)
    for _ in range(40):
        previous = rng.uniform(-0.15, 0.15, 6) * np.tile([1.0, 4 / 3], 3)
        x = rng.normal(0.0, STATE_SCALE, 6)
        yield x, previous, float(rng.uniform(0.5, 1.5)), float(rng.uniform(-0.3, 0.3))
    for x, previous, surge, path_pitch in EXACT_CASES:
        yield np.array(x), np.array(previous), surge, path_pitch


def test_reported_stability_value_is_28_evaluated_on_the_returned_plan():
    """Source: docs/design.md §4.2 (28) and the paper's section 3.1.2 (Ū_k, Ȳ_{k+1,k}): g reported by solve() equals
    (28) on the simulated trajectory of the shifted previous plan plus the returned last move, for every
    status (inactive, exact, capped)."""
    s = MpcSettings()
    statuses = []
    for x, previous, surge, path_pitch in stability_steps():
        mpc = ModelPredictiveGuidance(s, T)
        mpc.previous = previous.copy()
        pitch = x[2] + path_pitch
        result = mpc.solve(x, surge, pitch, path_pitch)
        assert result.solved
        statuses.append(result.stability_status)
        a, b = spec_model(s, x, surge, pitch, path_pitch)
        g = direct_stability_value(s, a, b, x, previous, mpc.previous)
        assert result.stability_value == pytest.approx(g, rel=1e-9, abs=1e-12)
        if result.stability_status == "exact":
            assert abs(g) < 1e-8                              # the multiplier search met (28) with equality
        elif result.stability_status == "inactive":
            assert g <= 0.0
        else:
            assert g > 0.0
    assert statuses[-len(EXACT_CASES):] == ["exact"] * len(EXACT_CASES)
    assert {"inactive", "capped"} <= set(statuses)


# --- SMC: the λ terms of (36) -----------------------------------------------------------------------------

def law_36_by_hand(gains: SmcGains, vehicle: Remus100, state: VehicleState, v_d, v_d_rate, integral, lam1, lam2):
    """τ_a of (36), docs/design.md §6, written term by term: (32) with the combined M_uw, N_uv, D_a with u², z1 of (35),
    λ1' of (34)."""
    p = vehicle
    theta, u, v, w, q, r = state.pitch, state.surge, state.sway, state.heave, state.pitch_rate, state.yaw_rate
    c1, c2, c3, c4, c5 = (np.array(getattr(gains, n), dtype=float) for n in
                          ("lambda1_decay", "lambda2_decay", "z2_gain", "z3_gain", "reaching_gain"))
    gamma = gains.attenuation
    c_v = np.array([(p.surge_drag * abs(u) * u - p.m33 * w * q + p.m22 * v * r) / p.m11,
                    (p.pitch_from_surge_heave * w * u + (p.pitch_damping * u + p.pitch_crossflow * abs(q)) * q) / p.m55,
                    (p.yaw_from_surge_sway * v * u + (p.yaw_damping * u + p.yaw_crossflow * abs(r)) * r) / p.m66])
    g = np.array([0.0, -p.cg_below_cb * p.weight * math.sin(theta) / p.m55, 0.0])
    d = np.array([p.propeller_thrust / p.m11, p.sternplane_pitch * u * u / p.m55, p.rudder_yaw * u * u / p.m66])
    lam1_rate = -c1 * lam1 + lam2                                        # (34)
    z1 = integral + lam1                                                 # (35)
    z1_rate = np.asarray(v_d) - np.array([u, q, r]) + lam1_rate
    z2 = c3 * z1 + z1_rate
    z3 = c4 * z1 + z2
    return (c4 * z1_rate + c3 * z1_rate + np.asarray(v_d_rate) - c_v - g - c1 * (-c1 * lam1 + lam2) - c2 * lam2
            + (1 / (2 * gamma ** 2)) * z3 + 0.5 * z3 + c5 * z3) / d


def commanded_tau(out) -> np.ndarray:
    c = out.commanded
    return np.array([c.propeller_speed * abs(c.propeller_speed), c.stern_plane, c.rudder])


DISTINCT_GAINS = SmcGains(lambda1_decay=[0.7, 1.3, 2.1], lambda2_decay=[1.9, 0.4, 0.8], z2_gain=[0.2, 0.15, 0.3],
                          z3_gain=[0.6, 0.45, 0.9], reaching_gain=[1.5, 0.8, 1.2], attenuation=0.3)


@pytest.mark.parametrize("gains", [SmcGains(), DISTINCT_GAINS], ids=["paper gains", "distinct gains"])
def test_law_36_with_lambda_set_by_hand(gains):
    """Source: docs/design.md §6 (34)–(36) by hand: with ∫, λ1, λ2 ≠ 0 and of mixed signs, the commanded τ_a is (36)
    term by term, including −c1(−c1 λ1 + λ2) − c2 λ2 and λ1 inside z1 and z1'. Distinct per-channel gains
    so that a c1/c2 swap shows."""
    p = Remus100()
    state = VehicleState(pitch=0.05, surge=1.1, sway=0.02, heave=-0.01, pitch_rate=0.01, yaw_rate=-0.03)
    v_d, v_d_rate = np.array([1.0, 0.02, 0.04]), np.array([0.0, 0.005, -0.01])
    integral = np.array([0.02, -0.01, 0.015])
    lam1, lam2 = np.array([-0.05, 0.03, 0.04]), np.array([0.08, -0.06, 0.05])
    smc = SlidingModeController(gains, p, period=PERIOD)
    smc.gate.open = True
    smc.integral, smc.lambda1, smc.lambda2 = integral.copy(), lam1.copy(), lam2.copy()
    out = smc.step(state, v_d, v_d_rate)
    assert not out.rejected and not out.starting_up
    expected = law_36_by_hand(gains, p, state, v_d, v_d_rate, integral, lam1, lam2)
    np.testing.assert_allclose(commanded_tau(out), expected, rtol=1e-12, atol=1e-15)
    without = law_36_by_hand(gains, p, state, v_d, v_d_rate, integral, 0 * lam1, 0 * lam2)
    assert np.all(np.abs(expected - without) > 100 * 1e-12 * np.abs(expected))  # λ visibly moves every channel


def test_law_36_after_the_rudder_has_saturated_for_a_while():
    """Source: docs/design.md §6 (33)–(36): a yaw-rate demand the rudder cannot meet at 1 m/s saturates it, the deficit
    Δτ_a drives λ1, λ2 away from zero by (34); the next step's command is then (36) by hand with the
    controller's own ∫, λ1, λ2. The vehicle state is held (no plant), so only the controller moves."""
    p = Remus100()
    smc = SlidingModeController(None, p, period=PERIOD)
    state = VehicleState(surge=1.0, yaw_rate=0.0)
    v_d, v_d_rate = np.array([1.0, 0.0, 0.5]), np.zeros(3)
    saturated = 0
    for _ in range(50):                                 # 1 s of the controller at 0.02 s
        saturated += smc.step(state, v_d, v_d_rate).saturated()[2]
    assert saturated == 50
    assert abs(smc.lambda1[2]) > 1e-3 and abs(smc.lambda2[2]) > 1e-3
    integral, lam1, lam2 = smc.integral.copy(), smc.lambda1.copy(), smc.lambda2.copy()
    out = smc.step(state, v_d, v_d_rate)
    expected = law_36_by_hand(SmcGains(), p, state, v_d, v_d_rate, integral, lam1, lam2)
    np.testing.assert_allclose(commanded_tau(out), expected, rtol=1e-12, atol=1e-15)


def test_auxiliary_system_34_integrates_the_saturation_deficit():
    """Source: docs/design.md §6 (34) λ2' = −c2 λ2 + D_a Δτ_a, λ1' = −c1 λ1 + λ2, Δτ_a = τ̄_a − τ_a (33): with the
    rudder saturated and the state held, λ over one period is the exact solution of (34) with the deficit
    held, computed here with the matrix exponential of the 3×3 augmented system (c1 ≠ c2)."""
    from scipy.linalg import expm

    p = Remus100()
    gains = SmcGains(lambda1_decay=[1.0, 1.0, 0.6], lambda2_decay=[1.0, 1.0, 1.7])
    smc = SlidingModeController(gains, p, period=PERIOD)
    state = VehicleState(surge=1.0)
    v_d = np.array([1.0, 0.0, 0.5])
    for _ in range(10):
        smc.step(state, v_d, np.zeros(3))
    lam1, lam2 = smc.lambda1[2], smc.lambda2[2]
    out = smc.step(state, v_d, np.zeros(3))
    d_r = p.rudder_yaw * 1.0 / p.m66
    deficit = out.applied.rudder - out.commanded.rudder
    assert deficit != 0.0
    c1, c2, h = 0.6, 1.7, smc.period
    aug = np.array([[-c1, 1.0, 0.0], [0.0, -c2, d_r * deficit], [0.0, 0.0, 0.0]])
    expected = expm(aug * h) @ np.array([lam1, lam2, 1.0])
    assert smc.lambda1[2] == pytest.approx(expected[0], rel=1e-10)
    assert smc.lambda2[2] == pytest.approx(expected[1], rel=1e-10)
