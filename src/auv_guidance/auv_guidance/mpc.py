"""MPC guidance (docs/design.md §4.2, paper eqs. (15)–(30)): LTV error model, condensed QP, stability constraint.

State x = [ȳ_e, z̄_e, θ_e, ψ_e, q, r], input u = [q_d, r_d]. The inner loops are modelled as first-order
lags (15); the model is linearised at the current state and frozen over the horizon, Euler-discretised
with the guidance period T (18). The condensed prediction (21) Y = Ψ x_k + Θ U over Np steps with Nc
moves (moves after Nc are zero, as the paper's Θ) gives the cost (24)/(29) J = Uᵀ E U + 2 Uᵀ F with box
bounds (22)–(23) on every move.

The stability constraint (28) is a convex quadratic g(U) ≤ 0 in the last move only (an ellipse in 2-D).
It is often unattainable, so it enters as an L1 exact penalty J + ρ·max(0, g): when the box solution
already has g ≤ 0 it is *inactive*; otherwise the ellipse multiplier λ is found in [0, ρ] by a bracketed
search on the box QP with E + λ·blkdiag(0, …, M), F + λ·[0, …, m] so that g = 0 (*exact*), or λ = ρ is kept
when even that leaves g > 0 (*capped*). A QP that fails falls back to the LOS law clipped to the box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from auv_common.fields import spec, validate
from auv_common.jit import njit
from auv_guidance.los import DRIFT_ANGLE_LIMIT, DRIFT_MIN_SURGE

STATES, INPUTS = 6, 2
SINGULAR_BAND = math.pi / 12  # the paper's rule: use the limit of k_y, k_z inside ±15°


@dataclass(frozen=True)
class MpcSettings:
    """docs/design.md §8: T1 = T2 = 1 s, Np = 8, Nc = 3, Q = diag(2,2,2,2,1,1), R = diag(2,2), u_max.

    The sample time T is the guidance period (GuidanceSettings.period), given to the controller.
    """

    pitch_lag: float = spec(1.0, "T1", "s", "time constant of the modelled pitch-rate loop (15)",
                            minimum=1e-3, maximum=100.0)
    yaw_lag: float = spec(1.0, "T2", "s", "time constant of the modelled yaw-rate loop (15)",
                          minimum=1e-3, maximum=100.0)
    prediction_horizon: int = spec(8, "Np", "steps", "prediction horizon", minimum=1, maximum=200)
    control_horizon: int = spec(3, "Nc", "steps", "control horizon (moves after it are zero)", minimum=1,
                                maximum=200)
    state_weights: list[float] = spec([2.0, 2.0, 2.0, 2.0, 1.0, 1.0], "Q", "", "diagonal of Q for "
                                      "[ȳ_e, z̄_e, θ_e, ψ_e, q, r]", minimum=0.0, maximum=1e6)
    input_weights: list[float] = spec([2.0, 2.0], "R", "", "diagonal of R for [q_d, r_d]", minimum=1e-9,
                                      maximum=1e6)
    max_pitch_rate: float = spec(0.15, "u_max,1", "rad/s", "bound on q_d", minimum=1e-6, maximum=10.0)
    max_yaw_rate: float = spec(0.2, "u_max,2", "rad/s", "bound on r_d", minimum=1e-6, maximum=10.0)
    stability_constraint: bool = spec(True, "", "", "impose the stability constraint (28)")
    stability_penalty: float = spec(10.0, "ρ", "", "L1 exact-penalty weight of the stability constraint",
                                    minimum=0.0, maximum=1e6)
    offset_free: bool = spec(False, "", "", "offset-free model: plan on the angle errors from the equilibrium that "
                             "cancels the measured drift of (10), b_y = v cos ψ_e + w sin ψ_e sin θ_e and "
                             "b_z = w cos θ_e (false: the paper's model, which has no drift)")

    def __post_init__(self) -> None:
        validate(self)
        if self.control_horizon > self.prediction_horizon:
            raise ValueError(f"'control_horizon' Nc = {self.control_horizon} exceeds "
                             f"'prediction_horizon' Np = {self.prediction_horizon}")
        if len(self.state_weights) != STATES or len(self.input_weights) != INPUTS:
            raise ValueError(f"'state_weights' needs {STATES} values and 'input_weights' {INPUTS}")

    @property
    def input_bound(self) -> np.ndarray:
        return np.array([self.max_pitch_rate, self.max_yaw_rate], dtype=float)


class BoxQpSolver(Protocol):
    """min ½ Uᵀ H U + fᵀ U subject to lower ≤ U ≤ upper; None when the solver fails."""

    def solve(self, hessian: np.ndarray, linear: np.ndarray, lower: np.ndarray,
              upper: np.ndarray) -> np.ndarray | None: ...


class DaqpSolver:
    """DAQP's dual active-set solver, its workspace set up once and updated every solve (docs/design.md §14)."""

    def __init__(self) -> None:
        import daqp  # imported here so that the core loads without the solver for analysis

        self._daqp = daqp
        self._model = None
        self._bounds: tuple[np.ndarray, np.ndarray] | None = None

    def solve(self, hessian, linear, lower, upper):
        if self._model is None or self._bounds is None or not (self._bounds[0] is lower and self._bounds[1] is upper):
            self._model = self._daqp.Model()
            flag, _ = self._model.setup(hessian, linear, np.zeros((0, len(linear))), upper, lower,
                                        np.zeros(len(linear), dtype=np.int32))
            if flag < 0:
                self._model = None
                return None
            self._bounds = (lower, upper)
        else:
            self._model.update(H=hessian, f=linear)
        x, _, exitflag, _ = self._model.solve()
        if exitflag < 1 or not np.all(np.isfinite(x)):
            return None
        return np.array(x, dtype=float)  # a writable copy: a read-only buffer would be a new numba signature


class QpSolversSolver:
    """Any solver that ``qpsolvers`` drives (OSQP by default): the cross-check of the tests."""

    def __init__(self, solver: str = "osqp", **options) -> None:
        self.solver, self.options = solver, options

    def solve(self, hessian, linear, lower, upper):
        from qpsolvers import solve_qp

        x = solve_qp(hessian, linear, lb=lower, ub=upper, solver=self.solver, **self.options)
        return None if x is None or not np.all(np.isfinite(x)) else np.asarray(x, dtype=float)


@dataclass
class StabilityCounts:
    """How the stability constraint (28) went, step by step."""

    inactive: int = 0
    exact: int = 0
    capped: int = 0
    maximum: float = -math.inf   # largest g seen


@dataclass(frozen=True)
class MpcResult:
    first_move: np.ndarray        # u_{k|k} = [q_d, r_d], applied (30)
    next_move: np.ndarray         # u_{k+1|k}
    stability_value: float        # g of (28) at the solution (nan when the constraint is off)
    stability_status: str         # "inactive" | "exact" | "capped" | "off" | "fallback"
    multiplier: float             # λ of the ellipse (0 when inactive)
    solved: bool                  # False: the QP failed and the caller must fall back
    solves: int                   # box QPs solved this step


@dataclass
class _Condensed:
    """Θ, the free response Ψ x_k, and A^n B of one step's LTV model."""

    theta: np.ndarray = field(repr=False)        # Θ, (Np·6, Nc·2)
    free_response: np.ndarray = field(repr=False)  # Ψ x_k = [A x_k; …; A^Np x_k], (Np, 6)
    a_powers_b: np.ndarray = field(repr=False)   # A^0 B … A^(Np−1) B, (Np, 6, 2)


@njit(cache=True)
def _condense(a, b, x, np_, nc):  # pragma: no cover - compiled
    """Θ (block (i, j) = A^(i−j) B for i ≥ j), Ψ x_k and A^n B, n < Np, for the condensed prediction (21)."""
    n, m = b.shape
    a_powers_b = np.empty((np_, n, m))
    free = np.empty((np_, n))
    a_powers_b[0] = b
    free[0] = a @ x
    for i in range(1, np_):
        a_powers_b[i] = a @ a_powers_b[i - 1]
        free[i] = a @ free[i - 1]
    theta = np.zeros((np_ * n, nc * m))
    for i in range(np_):
        for j in range(min(i + 1, nc)):
            theta[i * n:(i + 1) * n, j * m:(j + 1) * m] = a_powers_b[i - j]
    return theta, free, a_powers_b


@njit(cache=True)
def _cost(theta, free, q_bar, r_bar):  # pragma: no cover - compiled
    """E = Θᵀ Q̄ Θ + R̄ and F = Θᵀ Q̄ Ψ x_k with Q̄ = diag(q_bar)."""
    weighted = theta * q_bar.reshape(-1, 1)
    e = theta.T @ weighted + r_bar
    return 0.5 * (e + e.T), weighted.T @ free


@njit(cache=True)
def _stability_terms(free, a_powers_b, previous, x, q, r, np_, nc):  # pragma: no cover - compiled
    """M = Θ̄2ᵀ Q Θ̄2 + R, m = Θ̄2ᵀ Q h, const = hᵀ Q h − x_kᵀ Q x_k − u_{k−1|k−1}ᵀ R u_{k−1|k−1}."""
    h = free[np_ - 1].copy()
    for j in range(1, nc):
        h += a_powers_b[np_ - j] @ previous[j]
    g_block = a_powers_b[np_ - nc]
    weighted = g_block * q.reshape(-1, 1)
    m_matrix = g_block.T @ weighted + np.diag(r)
    m_vector = weighted.T @ h
    constant = h @ (q * h) - x @ (q * x) - previous[0] @ (r * previous[0])
    return m_matrix, m_vector, constant


@njit(cache=True)
def _error_model(x, surge, pitch, path_pitch, t, t1, t2):  # pragma: no cover - compiled
    theta_e, psi_e = x[2], x[3]
    if abs(psi_e) <= SINGULAR_BAND:
        k_y = math.cos(theta_e)
    else:
        k_y = math.cos(theta_e) * math.sin(psi_e) / psi_e
    k_z = 1.0 if abs(theta_e) <= SINGULAR_BAND else math.sin(theta_e) / theta_e
    a = np.eye(STATES)
    a[0, 3] = t * surge * k_y
    a[1, 2] = -t * surge * k_z
    a[2, 4] = t
    a[3, 5] = t * math.cos(path_pitch) / math.cos(pitch)
    a[4, 4] = 1.0 - t / t1
    a[5, 5] = 1.0 - t / t2
    b = np.zeros((STATES, INPUTS))
    b[4, 0] = t / t1
    b[5, 1] = t / t2
    return a, b


@njit(cache=True)
def _build_qp(x, x_model, surge, pitch, path_pitch, t, t1, t2, q, r, q_bar, r_bar, previous, np_,
              nc):  # pragma: no cover - compiled
    """E, F of the cost and M, m, const of the stability constraint for one step, in one compiled call: the model
    linearised at ``x_model``, the prediction from ``x`` (the same state but for the offset-free model)."""
    a, b = _error_model(x_model, surge, pitch, path_pitch, t, t1, t2)
    theta, free, a_powers_b = _condense(a, b, x, np_, nc)
    e, f = _cost(theta, free.ravel(), q_bar, r_bar)
    m_matrix, m_vector, constant = _stability_terms(free, a_powers_b, previous, x, q, r, np_, nc)
    return e, f, m_matrix, m_vector, constant


def error_model(settings: MpcSettings, sample_time: float, x: np.ndarray, surge: float, pitch: float,
                path_pitch: float) -> tuple[np.ndarray, np.ndarray]:
    """A_k, B_k of (18) at the current state, with the paper's singularity rule for k_y, k_z."""
    return _error_model(np.asarray(x, dtype=float), float(surge), float(pitch), float(path_pitch),
                        float(sample_time), float(settings.pitch_lag), float(settings.yaw_lag))


class ModelPredictiveGuidance:
    """The MPC kinematic controller; keeps the previous solution U_{k−1} for the stability constraint."""

    def __init__(self, settings: MpcSettings | None = None, sample_time: float = 0.1,
                 solver: BoxQpSolver | None = None) -> None:
        self.settings = s = settings or MpcSettings()
        self.sample_time = sample_time
        self.solver = solver or DaqpSolver()
        np_, nc = s.prediction_horizon, s.control_horizon
        self._q = np.asarray(s.state_weights, dtype=float)
        self._r = np.asarray(s.input_weights, dtype=float)
        self._q_bar = np.tile(self._q, np_)                      # diagonal of Q̄ = I_Np ⊗ Q
        self._r_bar = np.diag(np.tile(self._r, nc))               # R̄ = I_Nc ⊗ R
        self._r_matrix = np.diag(self._r)
        upper = np.tile(s.input_bound, nc)
        self._lower, self._upper = -upper, upper
        self.previous = np.zeros(nc * INPUTS)                     # U_{k−1}
        self.counts = StabilityCounts()
        self.failures = 0

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) the kernels now, so that the first real step is fast: the
        guidance node does so before it says it is ready; auv-launch's parameter check, which builds the MPC
        only to validate its settings, need not (~1 s)."""
        # pragma: no mutate block -- its results are discarded: it changes when the kernels compile, not what
        # they compute, so no test can tell a mutant of it from the original
        x = np.zeros(STATES)
        a, b = error_model(self.settings, self.sample_time, x, 1.0, 0.0, 0.0)
        self.stability_terms(self.condense(a, b, x), x)
        s = self.settings
        _build_qp(x, x, 1.0, 0.0, 0.0, float(self.sample_time), float(s.pitch_lag), float(s.yaw_lag), self._q,
                  self._r, self._q_bar, self._r_bar, self.previous.reshape(-1, INPUTS), s.prediction_horizon,
                  s.control_horizon)

    # -- prediction -------------------------------------------------------------------------------------
    def condense(self, a: np.ndarray, b: np.ndarray, x: np.ndarray) -> _Condensed:
        """Θ of (21) and the free response Ψ x_k, by iterating A on [x_k | B] (no matrix powers)."""
        s = self.settings
        theta, free, a_powers_b = _condense(a, b, x, s.prediction_horizon, s.control_horizon)
        return _Condensed(theta, free, a_powers_b)

    def cost(self, c: _Condensed) -> tuple[np.ndarray, np.ndarray]:
        """E = Θᵀ Q̄ Θ + R̄ and F = Θᵀ Q̄ Ψ x_k of (24)/(29); Q̄ diagonal, applied as a row scaling."""
        return _cost(c.theta, c.free_response.ravel(), self._q_bar, self._r_bar)

    def stability_terms(self, c: _Condensed, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """g(u_l) = u_lᵀ M u_l + 2 mᵀ u_l + const for the last move u_l (28).

        ȳ_{k+Np} = Ψ̄ x_k + Θ̄1 C1 U_{k−1} + Θ̄2 u_l with Ψ̄ = A^Np, Θ̄1 = [A^(Np−1)B … A^(Np−Nc+1)B] acting on
        the last Nc−1 moves of the previous solution, and Θ̄2 = A^(Np−Nc) B.
        """
        s = self.settings
        return _stability_terms(c.free_response, c.a_powers_b, self.previous.reshape(-1, INPUTS), x,
                                self._q, self._r, s.prediction_horizon, s.control_horizon)

    def offset_free_state(self, x: np.ndarray, surge: float, drift: tuple[float, float]) -> np.ndarray:
        """x with the angle errors measured from the equilibrium that cancels the drift (docs/design.md §4.2
        "Offset-free"): ȳ_e' = u k_y ψ_e + b_y = u k_y (ψ_e − ψ*) with ψ* = −b_y/(u k_y), and z̄_e' =
        −u k_z (θ_e − θ*) with θ* = b_z/(u k_z), so the paper's drift-free model (16) holds in the shifted angles
        and its cost drives ȳ_e, z̄_e to zero while the vehicle crabs."""
        if float(surge) < DRIFT_MIN_SURGE:  # from rest the water sweeps the vehicle aside: no crab angle to hold
            return x
        theta_e, psi_e = float(x[2]), float(x[3])
        k_y = math.cos(theta_e) if abs(psi_e) <= SINGULAR_BAND else math.cos(theta_e) * math.sin(psi_e) / psi_e
        k_z = 1.0 if abs(theta_e) <= SINGULAR_BAND else math.sin(theta_e) / theta_e
        limit = DRIFT_ANGLE_LIMIT  # k_y → 0 as |ψ_e| → π: the equilibrium is bounded, as the LOS law's is
        shifted = x.copy()
        shifted[2] = theta_e - max(-limit, min(limit, drift[1] / (float(surge) * k_z)))
        shifted[3] = psi_e - max(-limit, min(limit, -drift[0] / (float(surge) * max(k_y, 1e-6))))
        return shifted

    # -- the step ---------------------------------------------------------------------------------------
    def _solve_box(self, e: np.ndarray, f: np.ndarray) -> np.ndarray | None:
        if not (np.all(np.isfinite(e)) and np.all(np.isfinite(f))):
            return None  # an overflowed prediction: no solver can make sense of it
        # min Uᵀ E U + 2 Fᵀ U has the minimiser of ½ Uᵀ E U + Fᵀ U: hand E and F over unscaled
        try:
            u = self.solver.solve(e, f, self._lower, self._upper)
        except Exception:  # noqa: BLE001 -- whatever a solver raises (qpsolvers' SolverError, a numpy error,
            return None    # a TypeError), it has failed like one that reports failure: fall back, count it
        return None if u is None or not np.all(np.isfinite(u)) else u

    def solve(self, x: np.ndarray, surge: float, pitch: float, path_pitch: float,
              drift: tuple[float, float] = (0.0, 0.0)) -> MpcResult:
        """One MPC step from the error state ``x`` (measured surge u and pitch θ in A_k). ``drift``: the measured
        (b_y, b_z) of (10), m/s, which the offset-free model cancels (ignored unless ``offset_free``)."""
        s = self.settings
        x = np.asarray(x, dtype=float)
        start = self.offset_free_state(x, surge, drift) if s.offset_free else x
        e, f, m_matrix, m_vector, constant = _build_qp(
            start, x, float(surge), float(pitch), float(path_pitch), float(self.sample_time), float(s.pitch_lag),
            float(s.yaw_lag), self._q, self._r, self._q_bar, self._r_bar, self.previous.reshape(-1, INPUTS),
            s.prediction_horizon, s.control_horizon)
        u = self._solve_box(e, f)
        solves = 1
        if u is None:
            return self._failed(solves)
        if not s.stability_constraint:
            return self._accept(u, math.nan, "off", 0.0, solves)
        last = slice(len(u) - INPUTS, len(u))

        def g_of(candidate: np.ndarray) -> float:
            v = candidate[last]
            return float(v @ m_matrix @ v + 2.0 * m_vector @ v + constant)

        def with_multiplier(lam: float) -> np.ndarray | None:
            e_lam, f_lam = e.copy(), f.copy()
            e_lam[last, last] += lam * m_matrix
            f_lam[last] += lam * m_vector
            return self._solve_box(e_lam, f_lam)

        g_value = g_of(u)
        if g_value <= 0.0:
            self.counts.inactive += 1
            return self._accept(u, g_value, "inactive", 0.0, solves)
        rho = s.stability_penalty
        u_rho = with_multiplier(rho)
        solves += 1
        if u_rho is None:
            return self._failed(solves)
        g_rho = g_of(u_rho)
        if g_rho > 0.0:
            self.counts.capped += 1
            return self._accept(u_rho, g_rho, "capped", rho, solves)
        # g(U(λ)) decreases with λ: a bracketed secant (Illinois) search for its root in (0, ρ]
        low, g_low, high, g_high, best = 0.0, g_value, rho, g_rho, u_rho
        side = 0
        for _ in range(60):
            if g_high > -1e-10 or high - low < 1e-14 * max(1.0, rho):
                break
            lam = high - g_high * (high - low) / (g_high - g_low)
            if not low < lam < high:
                lam = 0.5 * (low + high)
            candidate = with_multiplier(lam)
            solves += 1
            if candidate is None:
                break  # keep the feasible end of the bracket
            g_lam = g_of(candidate)
            if g_lam <= 0.0:
                high, g_high, best = lam, g_lam, candidate
                if side == -1:
                    g_low *= 0.5
                side = -1
            else:
                low, g_low = lam, g_lam
                if side == 1:
                    g_high *= 0.5
                side = 1
        g_best = g_of(best)
        self.counts.exact += 1
        return self._accept(best, g_best, "exact", high, solves)

    def _accept(self, u: np.ndarray, g_value: float, status: str, lam: float, solves: int) -> MpcResult:
        if math.isfinite(g_value):
            self.counts.maximum = max(self.counts.maximum, g_value)
        self.previous = u
        return MpcResult(u[:INPUTS].copy(), u[INPUTS:2 * INPUTS].copy() if len(u) > INPUTS else u[:INPUTS].copy(),
                         g_value, status, lam, True, solves)

    def _failed(self, solves: int) -> MpcResult:
        self.failures += 1
        zero = np.zeros(INPUTS)
        return MpcResult(zero, zero, math.nan, "fallback", 0.0, False, solves)

    def clip(self, rates: np.ndarray) -> np.ndarray:
        """The LOS fallback clipped to the box (22)–(23)."""
        bound = self.settings.input_bound
        return np.clip(rates, -bound, bound)
