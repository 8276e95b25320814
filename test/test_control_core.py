"""The ROS-free dynamics controllers on the pure plant: SMC (docs/design.md §6), PID (docs/design.md §7),
reference lag (docs/design.md §6).

The controllers always use the nominal REMUS 100; the plant is nominal or has every hydrodynamic
coefficient × 1.2 or × 0.8 (the paper's uncertainty b, docs/design.md §8).
"""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from auv_control.controller import ControllerSettings, DynamicsController, Setpoint, actuator_efforts
from auv_control.output import ControlOutput
from auv_control.pid import AttitudeReference, PidController, PidGains
from auv_control.reference import ReferenceLag, ReferenceLagSettings
from auv_control.smc import SlidingModeController, SmcGains
from auv_model.remus100 import Remus100
from auv_model.state import Actuators, VehicleState
from auv_sim.plant import Plant

STEP_NS = 20_000_000  # the dynamics controller's 0.02 s
PERIOD = ControllerSettings().period  # s, the dynamics controller's period (config/params.yaml)
DT = PERIOD
THETA, PSI, U, V, W, Q, R = 3, 4, 5, 6, 7, 8, 9
NOMINAL = Remus100()
FIN = NOMINAL.fin_limit
CRUISE = VehicleState(surge=1.0).as_array()
ZERO_RATE = (0.0, 0.0, 0.0)
AS_WRITTEN = SmcGains(conditional_integration=False)  # the paper's (35), without our anti-windup (docs/design.md §6)


class Loop:
    """A controller closing the loop on the pure plant, 0.02 s per step, with a log of every step."""

    def __init__(self, controller, plant_scale: float = 1.0, x: np.ndarray | None = None) -> None:
        self.controller = controller
        self.plant = Plant(NOMINAL.scaled(plant_scale))
        self.x = VehicleState().as_array() if x is None else x.copy()
        self.k = 0
        self.times: list[float] = []
        self.states: list[np.ndarray] = []
        self.outputs: list[ControlOutput] = []
        self.lambdas: list[np.ndarray] = []

    def run(self, seconds: float, *args) -> Loop:
        for _ in range(round(seconds / DT)):
            out = self.controller.step(self.x, *args)
            self.x = self.plant.advance(self.x, out.commanded, self.k * STEP_NS, STEP_NS)
            self.k += 1
            self.times.append(self.k * DT)
            self.states.append(self.x)
            self.outputs.append(out)
            if isinstance(self.controller, SlidingModeController):
                self.lambdas.append(np.concatenate([self.controller.lambda1, self.controller.lambda2]))
        return self

    def window(self, start: float, end: float) -> np.ndarray:
        """States logged for start < t ≤ end."""
        t = np.array(self.times)
        return np.array(self.states)[(t > start + 1e-9) & (t <= end + 1e-9)]

    def saturation_fraction(self, start: float, end: float) -> np.ndarray:
        t = np.array(self.times)
        chosen = [o.saturated() for o, ti in zip(self.outputs, t, strict=True) if start + 1e-9 < ti <= end + 1e-9]
        return np.mean(np.array(chosen, dtype=float), axis=0)


def within_limits(command: Actuators, vehicle: Remus100 = NOMINAL) -> bool:
    return (command.is_finite() and 0.0 <= command.propeller_speed <= vehicle.max_propeller_speed
            and abs(command.stern_plane) <= vehicle.fin_limit and abs(command.rudder) <= vehicle.fin_limit)


# --- gains ---------------------------------------------------------------------------------------------

def test_gain_defaults_are_the_paper_table():
    smc = SmcGains()
    assert (smc.lambda1_decay, smc.lambda2_decay, smc.reaching_gain) == ([1.0] * 3, [1.0] * 3, [1.0] * 3)
    assert (smc.z2_gain, smc.z3_gain, smc.attenuation) == ([0.1] * 3, [0.5] * 3, 0.2)
    np.testing.assert_allclose(smc.reaching_rate(), 14.0)  # 1/(2γ²) + ½ + c5, docs/design.md §6
    pid = PidGains()
    assert [getattr(pid, f.name) for f in dataclasses.fields(pid)] == [20.0, 3.0, 8.0, 2.0, 0.1, 2.0, 2.0, 0.1, 2.0]
    with pytest.raises(ValueError, match="z3_gain"):
        SmcGains(z3_gain=[0.5, 0.5])
    with pytest.raises(ValueError, match="attenuation"):
        SmcGains(attenuation=0.0)


# --- SMC: the law, by hand -----------------------------------------------------------------------------

def test_first_smc_step_is_law_36_worked_out_from_the_nominal_model():
    p = NOMINAL
    theta, u, v, w, q, r = 0.1, 1.2, 0.01, -0.02, 0.01, 0.02
    x = VehicleState(pitch=theta, surge=u, sway=v, heave=w, pitch_rate=q, yaw_rate=r)
    v_d, v_d_rate = np.array([1.0, 0.03, 0.05]), np.array([0.0, 0.01, -0.02])
    # (32) with the combined M_uw, N_uv; all controller states zero, so z1 = 0, λ' = 0, z1' = z3 = e
    c_v = np.array([(p.surge_drag * abs(u) * u - p.m33 * w * q + p.m22 * v * r) / p.m11,
                    (p.pitch_from_surge_heave * w * u + (p.pitch_damping * u + p.pitch_crossflow * abs(q)) * q) / p.m55,
                    (p.yaw_from_surge_sway * v * u + (p.yaw_damping * u + p.yaw_crossflow * abs(r)) * r) / p.m66])
    g = np.array([0.0, -p.cg_below_cb * p.weight * math.sin(theta) / p.m55, 0.0])
    d = np.array([p.propeller_thrust / p.m11, p.sternplane_pitch * u * u / p.m55, p.rudder_yaw * u * u / p.m66])
    e = v_d - np.array([u, q, r])
    tau = ((0.1 + 0.5) * e + v_d_rate - c_v - g + 14.0 * e) / d
    out = SlidingModeController(period=PERIOD).step(x, v_d, v_d_rate)
    assert not out.rejected and not out.starting_up
    assert out.commanded.propeller_speed == pytest.approx(math.copysign(math.sqrt(abs(tau[0])), tau[0]), rel=1e-12)
    assert out.commanded.stern_plane == pytest.approx(tau[1], rel=1e-12)
    assert out.commanded.rudder == pytest.approx(tau[2], rel=1e-12)
    assert out.applied == out.commanded.saturated(p)


def test_setpoint_rate_enters_as_feedforward_not_as_a_difference_of_setpoints():
    x = VehicleState(surge=1.0)
    plain = SlidingModeController(period=PERIOD).step(x, (1.0, 0.0, 0.05), ZERO_RATE)
    fed = SlidingModeController(period=PERIOD).step(x, (1.0, 0.0, 0.05), (0.0, 0.0, 0.1))
    d_r = NOMINAL.rudder_yaw / NOMINAL.m66
    assert fed.commanded.rudder - plain.commanded.rudder == pytest.approx(0.1 / d_r, rel=1e-9)
    # a setpoint that jumps between steps with v_d' = 0 adds no derivative kick: the second step of a
    # controller that saw r_d = 0 first commands the same as a fresh controller would, but for its ∫
    smc = SlidingModeController(period=PERIOD)
    smc.step(x, (1.0, 0.0, 0.0), ZERO_RATE)
    jumped = smc.step(x, (1.0, 0.0, 0.05), ZERO_RATE)
    assert jumped.commanded.rudder == pytest.approx(plain.commanded.rudder, rel=1e-9)


def test_startup_holds_pitch_and_yaw_demand_and_freezes_their_integrators():
    at_rest = VehicleState()
    held = SlidingModeController(AS_WRITTEN, period=PERIOD)  # as written, the saturated surge ∫ moves from the start
    out = held.step(at_rest, (1.0, 0.1, 0.2), (0.0, 1.0, 1.0))
    reference = SlidingModeController(AS_WRITTEN, period=PERIOD).step(at_rest, (1.0, 0.0, 0.0), ZERO_RATE)
    assert out.starting_up and out.commanded == reference.commanded
    for _ in range(50):
        held.step(VehicleState(surge=0.5, pitch_rate=0.01, yaw_rate=-0.02), (1.0, 0.1, 0.2), ZERO_RATE)
    assert held.integral[1:].tolist() == [0.0, 0.0]
    assert held.lambda1[1:].tolist() == [0.0, 0.0] and held.lambda2[1:].tolist() == [0.0, 0.0]
    assert held.integral[0] > 0.0  # the surge channel integrates from the start
    out = held.step(VehicleState(surge=0.8), (1.0, 0.1, 0.2), ZERO_RATE)  # u ≥ 0.8 u_d: start-up over
    assert not out.starting_up and held.integral[2] == pytest.approx(0.2 * DT)
    out = held.step(VehicleState(surge=0.5), (1.0, 0.1, 0.2), ZERO_RATE)
    assert not out.starting_up  # latched: a slow-down mid-mission does not re-arm it


def test_smc_rejects_non_finite_input_with_fins_centred_and_propeller_at_trim():
    smc = SlidingModeController(period=PERIOD)
    smc.step(CRUISE, (1.0, 0.0, 0.0), ZERO_RATE)
    states = (smc.integral.copy(), smc.lambda1.copy(), smc.lambda2.copy())
    out = smc.step(VehicleState(surge=float("nan")), (1.0, 0.0, 0.0), ZERO_RATE)
    assert out.rejected
    assert out.applied == out.commanded == Actuators(NOMINAL.trim_propeller_speed(1.0), 0.0, 0.0)
    for before, after in zip(states, (smc.integral, smc.lambda1, smc.lambda2), strict=True):
        assert np.array_equal(before, after)  # the bad sample did not enter ∫ or λ
    assert smc.step(CRUISE, (1.0, math.inf, 0.0), ZERO_RATE).rejected
    assert smc.step(CRUISE, (1.0, 0.0, 0.0), (0.0, 0.0, -math.inf)).rejected
    assert not smc.step(CRUISE, (1.0, 0.0, 0.0), ZERO_RATE).rejected


# --- SMC on the plant ----------------------------------------------------------------------------------

def test_safe_command_is_the_trim_of_a_finite_setpoint_and_a_stopped_propeller_otherwise():
    """safe_command: fins centred; n_0 for u_d (Remus100.trim_propeller_speed), clipped to [0, n_max], and a
    stopped propeller for a non-finite u_d."""
    from auv_control.output import safe_command
    assert safe_command(NOMINAL, 1.0) == Actuators(NOMINAL.trim_propeller_speed(1.0), 0.0, 0.0)
    for bad in (math.nan, math.inf, -math.inf):
        assert safe_command(NOMINAL, bad) == Actuators(0.0, 0.0, 0.0)
    assert safe_command(NOMINAL, 1e308).propeller_speed == NOMINAL.max_propeller_speed    # n_0 overflows
    assert safe_command(NOMINAL, -1e308).propeller_speed == 0.0


def test_smc_model_terms_32_by_hand_below_cruise_speed():
    """D_a of (32): K_p/m11, M_uuδs u²/m55, N_uuδr u²/m66 at the measured u — and at 0.3 m/s below it (the
    start-up floor that keeps the fin channels invertible)."""
    smc = SlidingModeController(period=PERIOD)
    p = NOMINAL
    for u, uu in ((0.5, 0.25), (0.1, 0.09), (-0.6, 0.36)):
        _, _, d = smc.model_terms(VehicleState(surge=u).as_array())
        assert d == pytest.approx([p.propeller_thrust / p.m11, p.sternplane_pitch * uu / p.m55,
                                   p.rudder_yaw * uu / p.m66], rel=1e-12)


def test_smc_takes_any_sequence_of_three_setpoints_and_refuses_another_size():
    flat = SlidingModeController(period=PERIOD).step(CRUISE, [1.0, 0.01, -0.02], [0.0, 0.001, 0.002])
    column = SlidingModeController(period=PERIOD).step(CRUISE, [[1.0], [0.01], [-0.02]], [[0.0], [0.001], [0.002]])
    assert column == flat and not flat.rejected
    with pytest.raises(ValueError):
        SlidingModeController(period=PERIOD).step(CRUISE, [1.0, 0.0, 0.0, 0.0], ZERO_RATE)
    with pytest.raises(ValueError):
        SlidingModeController(period=PERIOD).step(CRUISE, [1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0])


def test_smc_rejects_an_overflowing_state_quietly():
    """A finite state whose model terms overflow (u = 1e200: u² = inf) is rejected without a floating-point
    warning: the law runs under np.errstate(all='ignore') and judges the result instead."""
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = SlidingModeController(period=PERIOD).step(VehicleState(surge=1e200).as_array(), [1.0, 0.0, 0.0],
                                                        ZERO_RATE)
    assert out.rejected


def test_smc_refuses_a_bad_period():
    for period in (0.0, -0.02, math.inf, math.nan):
        with pytest.raises(ValueError, match="period"):
            SlidingModeController(period=period)


def test_smc_rejected_steps_keep_the_last_finite_surge_setpoint_and_say_whether_it_is_starting_up():
    smc = SlidingModeController(period=PERIOD)
    before = smc.step(CRUISE, [math.nan, 0.0, 0.0], ZERO_RATE)
    assert before.rejected and before.starting_up is True
    assert before.applied == Actuators(NOMINAL.trim_propeller_speed(0.0), 0.0, 0.0)   # no finite u_d yet
    smc.step(CRUISE, [1.0, 0.0, 0.0], ZERO_RATE)                                       # u ≥ 0.8 u_d: open
    after = smc.step(CRUISE, [math.nan, 0.0, 0.0], ZERO_RATE)
    assert after.rejected and after.starting_up is False
    assert after.applied == Actuators(NOMINAL.trim_propeller_speed(1.0), 0.0, 0.0)


@pytest.mark.parametrize("plant_scale", [1.0, 1.2, 0.8])
def test_smc_tracks_steps_in_surge_pitch_rate_and_yaw_rate(plant_scale):
    smc = SlidingModeController(period=PERIOD)
    loop = Loop(smc, plant_scale)
    loop.run(50.0, (1.0, 0.0, 0.0), ZERO_RATE)                # from rest to u_d = 1 m/s
    loop.run(15.0, (1.0, 0.0, 0.05), ZERO_RATE)               # a starboard turn
    loop.run(10.0, (1.0, 0.02, 0.05), ZERO_RATE)              # climbing while turning
    surge = loop.window(45.0, 50.0)[:, U]
    turn = loop.window(60.0, 65.0)
    climb = loop.window(70.0, 75.0)
    assert np.max(np.abs(surge - 1.0)) < 0.01
    assert np.max(np.abs(turn[:, R] - 0.05)) < 1e-3 and np.max(np.abs(turn[:, U] - 1.0)) < 0.01
    assert np.max(np.abs(climb[:, R] - 0.05)) < 1e-3 and np.max(np.abs(climb[:, Q] - 0.02)) < 1e-3
    # the raw step in r_d (measured: 5.5 % overshoot) is inside 5 % after 3 s, the q_d step after 0.2 s
    assert np.max(np.abs(loop.window(53.0, 65.0)[:, R] - 0.05)) < 0.0025
    assert np.max(np.abs(loop.window(65.2, 75.0)[:, Q] - 0.02)) < 0.001
    # once cruising the stern plane never saturates, the rudder only for the instant of the raw step
    saturated = loop.saturation_fraction(50.0, 75.0)
    assert saturated[1] == 0.0 and saturated[2] * 25.0 <= 0.1
    states = np.array(loop.states)
    assert np.max(np.abs(states[:, [V, W]])) < 0.1     # sway and heave stay small
                                                       # (the paper's section 3.3, docs/design.md §3)
    assert all(within_limits(o.applied) for o in loop.outputs)


def test_smc_keeps_lambda_bounded_and_z1_small_while_the_rudder_saturates():
    smc = SlidingModeController(AS_WRITTEN, period=PERIOD)  # the auxiliary system (34) of (35) as written
    loop = Loop(smc, x=CRUISE)
    loop.run(10.0, (1.0, 0.0, 0.0), ZERO_RATE)
    loop.run(10.0, (1.0, 0.0, 0.5), ZERO_RATE)    # about 2.4 × the full-rudder turn rate at 1 m/s
    saturated = loop.saturation_fraction(10.0, 20.0)
    assert saturated[2] > 0.99                     # the rudder is at its limit the whole time
    achieved = loop.window(12.0, 20.0)[:, R]
    assert np.all((0.18 < achieved) & (achieved < 0.23))   # the full-rudder turn, about 5 m radius
    lam = np.array(loop.lambdas)
    # λ1 takes up ∫(r_d − r) — the deficit of an infeasible demand grows linearly, 0.29 rad/s × 10 s —
    # so that z1 = ∫ + λ1, the only error the law sees, stays small: no wind-up into z1
    assert np.max(np.abs(lam[:, [2, 5]])) < 0.5 * 10.0
    assert abs(smc.integral[2] + smc.lambda1[2]) < 0.02
    loop.run(40.0, (1.0, 0.0, 0.05), ZERO_RATE)   # back to a feasible demand
    final = loop.window(50.0, 60.0)[:, R]
    assert np.max(np.abs(final - 0.05)) < 1e-3    # recovers and tracks again
    assert np.max(np.abs(np.array(loop.lambdas)[-1])) < 1e-3


AS_WRITTEN_WINDS_UP = pytest.mark.xfail(strict=True, reason=(
    "docs/design.md §6: (35) as written winds up. λ1 hides the growing ∫(v_d − v_a) while an actuator saturates and "
    "releases it afterwards: from rest u overshoots to ~1.45 m/s and the propeller is then cut to 0 for seconds; "
    "after 10 s of r_d = 0.5 the rudder stays saturated ~17 s longer"))
WIND_UP_CASES = [pytest.param(SmcGains(), id="default"), pytest.param(AS_WRITTEN, id="as-written",
                                                                      marks=AS_WRITTEN_WINDS_UP)]


@pytest.mark.parametrize("gains", WIND_UP_CASES)
def test_smc_leaves_rudder_saturation_as_soon_as_the_demand_is_feasible(gains):
    """After 10 s of an infeasible r_d = 0.5 the demand drops to 0.05: the rudder leaves its limit within 1 s and r
    is within 2 % of r_d 15 s later. Measured with the default: off the limit at once; r undershoots to ~0.042
    while λ1 gives back the deficit it took up (c1 = c2 = 1/s), within 2 % after ~10 s."""
    loop = Loop(SlidingModeController(gains, period=PERIOD), x=CRUISE)
    loop.run(10.0, (1.0, 0.0, 0.5), ZERO_RATE)
    assert loop.saturation_fraction(9.0, 10.0)[2] == 1.0
    loop.run(15.0, (1.0, 0.0, 0.05), ZERO_RATE)
    assert loop.saturation_fraction(11.0, 25.0)[2] == 0.0
    assert np.max(np.abs(loop.window(24.0, 25.0)[:, R] - 0.05)) < 0.001


@pytest.mark.parametrize("plant_scale", [1.0, 1.2, 0.8])
@pytest.mark.parametrize("gains", WIND_UP_CASES)
def test_smc_accelerates_from_rest_without_wind_up(gains, plant_scale):
    """Issue 16's start-up: u overshoots u_d by at most 5 %, and the propeller is never cut to 0 after t = 5 s
    (as written it is, for seconds, once the hidden integral comes out), on the nominal and the uncertain plants."""
    loop = Loop(SlidingModeController(gains, period=PERIOD), plant_scale).run(40.0, (1.0, 0.0, 0.0), ZERO_RATE)
    assert np.max(np.array(loop.states)[:, U]) <= 1.05
    propeller = np.array([o.applied.propeller_speed for o in loop.outputs])
    after_five_seconds = np.arange(len(propeller)) * DT >= 5.0
    assert np.all(propeller[after_five_seconds] > 0.0)


def test_conditional_integration_holds_a_channel_only_while_it_saturates_that_way():
    at_rest = VehicleState()
    paper, held = SlidingModeController(AS_WRITTEN, period=PERIOD), SlidingModeController(period=PERIOD)
    for _ in range(50):  # from rest the propeller is at n_max and u_d − u > 0 would wind the surge ∫ up
        out = held.step(at_rest, (1.0, 0.0, 0.0), ZERO_RATE)
        paper.step(at_rest, (1.0, 0.0, 0.0), ZERO_RATE)
        assert out.saturated()[0] and out.applied.propeller_speed == NOMINAL.max_propeller_speed
    assert held.integral[0] == 0.0 and paper.integral[0] == pytest.approx(50 * DT)
    fast = VehicleState(surge=1.3)  # above u_d: the law asks for reverse thrust, clipped to 0, and ∫ holds too
    out = held.step(fast, (1.0, 0.0, 0.0), ZERO_RATE)
    assert out.commanded.propeller_speed < 0.0 == out.applied.propeller_speed and held.integral[0] == 0.0
    held.integral[0] = 5.0  # wound up: saturated at n_max while u > u_d, so integrating unwinds it
    out = held.step(VehicleState(surge=1.05), (1.0, 0.0, 0.0), ZERO_RATE)
    assert out.saturated()[0] and held.integral[0] == pytest.approx(5.0 - 0.05 * DT)
    for _ in range(50):  # at cruise an infeasible r_d holds the rudder at its limit: the yaw ∫ holds
        out = held.step(CRUISE, (1.0, 0.0, 0.5), ZERO_RATE)
        assert out.saturated()[2]
    assert held.integral[2] == 0.0 and held.integral[1] == 0.0


def test_smc_conditional_integration_follows_its_rule_on_every_channel_and_case():
    """The rule in _law's comment, evaluated here from the step's own output: ∫_i holds iff the actuator is
    beyond a limit (commanded − applied ≠ 0) and sign(d_i)·e_i pushes it further that way; otherwise
    ∫_i += h e_i. Over a grid of wound-up integrals and demands that covers every case -- inside the limits
    with either sign of push, beyond either limit pushed out, and beyond either limit pushed back in
    (by less than 1 in sign(d)·e: a small error must unwind) -- and saturation margins below 1."""
    cases = set()
    for preload in (-3.0, -0.1, 0.0, 0.1, 3.0):
        for r_d in (-0.3, -0.05, -0.01, 0.01, 0.05, 0.3):
            for u_d in (0.8, 1.2):
                smc = SlidingModeController(SmcGains(conditional_integration=True), period=PERIOD)
                smc.step(CRUISE, (1.0, 0.0, 0.0), ZERO_RATE)                       # the gate opens
                smc.integral = np.array([preload, 0.0, preload])
                before = smc.integral.copy()
                out = smc.step(CRUISE, (u_d, 0.0, r_d), ZERO_RATE)
                error = np.array([u_d, 0.0, r_d]) - np.array([1.0, 0.0, 0.0])
                _, _, d = smc.model_terms(CRUISE)
                push = np.sign(d) * error
                beyond = np.subtract(dataclasses.astuple(out.commanded), dataclasses.astuple(out.applied))
                for i in (0, 2):
                    held = (beyond[i] > 0.0 and push[i] > 0.0) or (beyond[i] < 0.0 and push[i] < 0.0)
                    expected = before[i] if held else before[i] + DT * error[i]
                    assert smc.integral[i] == pytest.approx(expected, abs=1e-15), (preload, r_d, u_d, i)
                    cases.add((int(np.sign(beyond[i])), int(np.sign(push[i])), abs(beyond[i]) < 1.0))
    assert {(b, p_) for b, p_, _ in cases} >= {(0, 1), (0, -1), (1, 1), (-1, -1), (1, -1), (-1, 1)}
    assert (1, 1, True) in cases and (-1, 1, True) in cases     # saturated by less than 1 rad, held / unwound


def test_smc_start_up_gate_opens_at_eight_tenths_of_the_surge_setpoint():
    """The start-up rule (docs/design.md §6): closed from rest, open for good once u ≥ 0.8 u_d (here u_d = 2 m/s)."""
    smc = SlidingModeController(period=PERIOD)
    assert smc.gate.open is False
    assert smc.step(VehicleState(surge=1.5).as_array(), (2.0, 0.1, 0.1), ZERO_RATE).starting_up is True
    out = smc.step(VehicleState(surge=1.6).as_array(), (2.0, 0.1, 0.1), ZERO_RATE)
    assert out.starting_up is False and out.rejected is False
    assert smc.step(VehicleState(surge=0.5).as_array(), (2.0, 0.1, 0.1), ZERO_RATE).starting_up is False


@pytest.mark.parametrize("plant_scale", [1.0, 1.2, 0.8])
def test_conditional_integration_cuts_the_startup_surge_overshoot(plant_scale):
    # the paper's law (the xfail test above): u overshoots ~45 % and needs ~34 s to settle within 2 %
    paper = Loop(SlidingModeController(AS_WRITTEN, period=PERIOD), plant_scale).run(40.0, (1.0, 0.0, 0.0), ZERO_RATE)
    assert np.max(np.array(paper.states)[:, U]) > 1.4
    # measured with conditional integration: ~1 % overshoot, inside 2 % after 8–12 s
    loop = Loop(SlidingModeController(period=PERIOD), plant_scale)  # the default: conditional integration
    loop.run(40.0, (1.0, 0.0, 0.0), ZERO_RATE)
    assert np.max(np.array(loop.states)[:, U]) < 1.03
    assert np.max(np.abs(loop.window(15.0, 40.0)[:, U] - 1.0)) < 0.02
    assert all(within_limits(o.applied) for o in loop.outputs)


# --- the controller as the node runs it ----------------------------------------------------------------

def test_reference_lag_rests_while_the_smc_starts_up():
    controller = DynamicsController(ControllerSettings(method="smc", reference_lag=True))
    turn = Setpoint(1.0, 0.0, 0.05)
    for _ in range(100):
        out = controller.step(VehicleState(surge=0.5), turn)
        assert out.starting_up
    assert copy.deepcopy(controller.lag).step(0.0, 0.05) == ReferenceLag(period=PERIOD).step(0.0, 0.05)  # still at rest
    out = controller.step(VehicleState(surge=0.9), turn)  # u ≥ 0.8 u_d: the lag starts from zero now
    assert not out.starting_up
    after = copy.deepcopy(controller.lag).step(0.0, 0.05)
    assert after.yaw_rate == pytest.approx(0.05 * -math.expm1(-DT / 1.0), rel=1e-12)
    # the SMC saw r_d = 0 (the lag's output at its first step) with r_d' = 0.05 / T2
    reference = SlidingModeController(period=PERIOD)
    for _ in range(100):
        reference.step(VehicleState(surge=0.5), (1.0, 0.0, 0.0), ZERO_RATE)
    assert out.commanded == reference.step(VehicleState(surge=0.9), (1.0, 0.0, 0.0), (0.0, 0.0, 0.05)).commanded


def test_controller_safe_command_and_efforts():
    controller = DynamicsController(ControllerSettings(method="pid"))
    assert controller.needs_attitude_reference and controller.starting_up
    assert controller.safe(None).applied == Actuators(0.0, 0.0, 0.0)  # before any setpoint: stopped
    safe = controller.safe(1.0)
    assert safe.rejected and safe.applied == safe.commanded == Actuators(NOMINAL.trim_propeller_speed(1.0), 0.0, 0.0)
    thrust, pitch_moment, yaw_moment = actuator_efforts(NOMINAL, Actuators(100.0, 0.1, -0.2), 1.5)
    assert thrust == pytest.approx(1.5698e-4 * 100.0 ** 2)
    assert (pitch_moment, yaw_moment) == pytest.approx((-6.15 * 2.25 * 0.1, -6.15 * 2.25 * -0.2))
    with pytest.raises(ValueError, match="method"):
        ControllerSettings(method="mpc")


# --- PID -----------------------------------------------------------------------------------------------

def test_pid_propeller_is_trim_minus_gains_with_a_backward_difference():
    pid = PidController(period=PERIOD)
    n0 = NOMINAL.trim_propeller_speed(1.0)
    first = pid.step(VehicleState(surge=1.0), 1.0, AttitudeReference())
    assert first.commanded == Actuators(n0, 0.0, 0.0)          # on speed, level, no history: trim
    second = pid.step(VehicleState(surge=1.01), 1.0, AttitudeReference())
    # −k_pp (u − u_d) − k_ip ∫ − k_dp u',  ∫ = 0 (the first step's error was 0),  u' = 0.01 / 0.02
    assert second.commanded.propeller_speed == pytest.approx(n0 - 20.0 * 0.01 - 0.0 - 8.0 * 0.01 / DT, rel=1e-12)
    third = pid.step(VehicleState(surge=1.01), 1.0, AttitudeReference())
    assert third.commanded.propeller_speed == pytest.approx(n0 - 20.0 * 0.01 - 3.0 * 0.01 * DT, rel=1e-12)


def test_pid_fin_signs_follow_the_fin_coefficients():
    cruise = VehicleState(surge=1.0, pitch=0.1, yaw=0.4)      # nose up, heading right of ψ_F = 0.3
    ref = AttitudeReference(path_yaw=0.3)
    out = PidController(period=PERIOD).step(cruise, 1.0, ref)
    # Prestero: M_uuδs, N_uuδr < 0, so δ_s > 0 (nose down) and δ_r > 0 (nose to port), as (37) is written
    assert out.commanded.stern_plane == pytest.approx(2.0 * 0.1)
    assert out.commanded.rudder == pytest.approx(2.0 * 0.1)
    flipped = dataclasses.replace(NOMINAL, sternplane_pitch=6.15, rudder_yaw=6.15)
    mirrored = PidController(vehicle=flipped, period=PERIOD).step(cruise, 1.0, ref)
    assert mirrored.commanded.stern_plane == pytest.approx(-0.2) and mirrored.commanded.rudder == pytest.approx(-0.2)
    # the moment each fin makes has the stabilising sign either way
    for vehicle, result in ((NOMINAL, out), (flipped, mirrored)):
        assert vehicle.sternplane_pitch * result.commanded.stern_plane < 0.0
        assert vehicle.rudder_yaw * result.commanded.rudder < 0.0


def test_pid_path_frame_errors_use_the_leg_angles():
    # a climbing leg (θ_F = 0.2 > 0, ζ decreasing), heading across ±π: ψ − ψ_F wraps
    ref = AttitudeReference(path_pitch=0.2, path_yaw=math.pi - 0.05)
    x = VehicleState(surge=1.0, pitch=0.25, yaw=-math.pi + 0.05, yaw_rate=0.01)
    out = PidController(period=PERIOD).step(x, 1.0, ref)
    psi_e = math.cos(0.2) * 0.1
    psi_e_rate = 0.01 * math.cos(0.2) / math.cos(0.25)
    assert out.commanded.stern_plane == pytest.approx(2.0 * 0.05)
    assert out.commanded.rudder == pytest.approx(2.0 * psi_e + 2.0 * psi_e_rate)


def test_pid_integrators_hold_while_the_fins_saturate_and_during_startup():
    pid = PidController(period=PERIOD)
    for _ in range(100):  # start-up: u < 0.8 u_d, the fin integrators hold
        out = pid.step(VehicleState(surge=0.5, pitch=0.01, yaw=0.01), 1.0, AttitudeReference())
    assert out.starting_up and pid.pitch_integral == 0.0 and pid.yaw_integral == 0.0
    assert pid.speed_integral == pytest.approx(-0.5 * 100 * DT)  # the propeller loop is never held
    big_error = VehicleState(surge=1.0, yaw=1.0)  # 2 × 1 rad ≫ the 25° fin limit
    for _ in range(250):
        out = pid.step(big_error, 1.0, AttitudeReference())
        assert out.saturated()[2] and out.applied.rudder == FIN
    assert pid.yaw_integral == 0.0  # clamped: 5 s at the limit wound nothing up
    out = pid.step(VehicleState(surge=1.0, yaw=-0.01), 1.0, AttitudeReference())
    assert not out.saturated()[2] and pid.yaw_integral == pytest.approx(-0.01 * DT)


def test_pid_law_37_by_hand_with_every_reference_set_on_a_climbing_leg():
    """(37) worked by hand with θ_ed, ψ_ed, their rates, θ_F and ψ_F all non-zero, over two steps: the first
    has no integral and no u' (no history), the second adds h·error to each integrator (none saturates: a
    negative pitch error integrates down, the rule holds only beyond a limit) and u' = Δu / h."""
    ref = AttitudeReference(pitch_reference=0.05, yaw_reference=-0.04, pitch_reference_rate=0.01,
                            yaw_reference_rate=-0.02, path_pitch=0.1, path_yaw=0.3)
    pid = PidController(period=PERIOD)
    n0 = NOMINAL.trim_propeller_speed(1.0)
    x1 = VehicleState(surge=0.95, pitch=0.12, yaw=0.35, pitch_rate=0.02, yaw_rate=0.03)
    pitch_e, yaw_e = (0.12 - 0.1) - 0.05, math.cos(0.1) * (0.35 - 0.3) - (-0.04)          # −0.03, +0.0898
    pitch_e_rate, yaw_e_rate = 0.02 - 0.01, 0.03 * math.cos(0.1) / math.cos(0.12) - (-0.02)
    first = pid.step(x1, 1.0, ref)
    assert first.rejected is False and first.starting_up is False          # 0.95 ≥ 0.8 u_d: cruising
    assert first.commanded.propeller_speed == pytest.approx(n0 - 20.0 * (0.95 - 1.0), rel=1e-12)
    assert first.commanded.stern_plane == pytest.approx(2.0 * pitch_e + 2.0 * pitch_e_rate, abs=1e-12)
    assert first.commanded.rudder == pytest.approx(2.0 * yaw_e + 2.0 * yaw_e_rate, abs=1e-12)
    assert (pid.speed_integral, pid.pitch_integral, pid.yaw_integral) == pytest.approx(
        (DT * -0.05, DT * pitch_e, DT * yaw_e), abs=1e-15)
    second = pid.step(dataclasses.replace(x1, surge=0.96), 1.0, ref)
    assert second.commanded.propeller_speed == pytest.approx(
        n0 - 20.0 * -0.04 - 3.0 * DT * -0.05 - 8.0 * 0.01 / DT, rel=1e-12)
    assert second.commanded.stern_plane == pytest.approx(2.0 * pitch_e + 0.1 * DT * pitch_e + 2.0 * pitch_e_rate,
                                                         abs=1e-12)
    assert second.commanded.rudder == pytest.approx(2.0 * yaw_e + 0.1 * DT * yaw_e + 2.0 * yaw_e_rate, abs=1e-12)


def test_pid_propeller_integrator_holds_only_beyond_its_limits():
    """The propeller loop's conditional integration: far below u_d the command exceeds n_max and the
    integrator holds; a command inside [0, n_max] integrates, also when the vehicle is too fast."""
    slow = PidController(period=PERIOD)
    for _ in range(3):
        out = slow.step(VehicleState(surge=-6.0), 1.0, AttitudeReference())   # n0 + 140 ≫ n_max
    assert out.saturated()[0] and slow.speed_integral == 0.0
    low_setpoint = 0.1
    n0 = NOMINAL.trim_propeller_speed(low_setpoint)
    fast = PidController(period=PERIOD)
    surge = low_setpoint + (n0 - 0.5) / 20.0            # the command is 0.5 rad/s: inside, pushed down
    out = fast.step(VehicleState(surge=surge), low_setpoint, AttitudeReference())
    assert out.commanded.propeller_speed == pytest.approx(0.5, abs=1e-9) and not out.saturated()[0]
    assert fast.speed_integral == pytest.approx(DT * (surge - low_setpoint), rel=1e-12)


def test_conditional_integration_rule_at_and_beyond_the_limits():
    """The rule itself: hold only when the output is *beyond* a limit and the step pushes it further out;
    at the limit, or pushed back inside (however slightly), integrate."""
    pid = PidController(period=PERIOD)
    integrate = pid._integrate
    assert integrate(1.0, 0.5, 1.0, 2.0, -1.0, 1.0) == 1.0                 # beyond upper, pushed up: hold
    assert integrate(1.0, -0.5, 1.0, -2.0, -1.0, 1.0) == 1.0               # beyond lower, pushed down: hold
    assert integrate(1.0, 0.5, 1.0, 1.0, -1.0, 1.0) == 1.0 + DT * 0.5      # at the upper limit: integrate
    assert integrate(1.0, -0.5, 1.0, -1.0, -1.0, 1.0) == 1.0 - DT * 0.5    # at the lower limit: integrate
    assert integrate(1.0, 0.5, 1.0, -2.0, -1.0, 1.0) == 1.0 + DT * 0.5     # beyond lower, pushed back up
    assert integrate(1.0, 0.25, 1.0, -2.0, -1.0, 1.0) == 1.0 + DT * 0.25   # … by a small push too


def test_pid_with_a_zero_integral_gain_is_pd_control():
    """k_ir = k_is = 0 is a legal Table-2 variation (PD fins): the law runs, no integral term acts."""
    gains = dataclasses.replace(PidGains(), stern_plane_integral=0.0, rudder_integral=0.0)
    pid = PidController(gains, period=PERIOD)
    for _ in range(3):
        out = pid.step(VehicleState(surge=1.0, pitch=0.1, yaw=0.2), 1.0, AttitudeReference())
    assert out.rejected is False
    assert out.commanded.stern_plane == pytest.approx(2.0 * 0.1) and out.commanded.rudder == pytest.approx(2.0 * 0.2)


def test_pid_refuses_a_bad_period_or_fin_coefficient_by_name():
    for period in (0.0, -0.02, math.inf, math.nan):
        with pytest.raises(ValueError, match="period"):
            PidController(period=period)
    for name in ("sternplane_pitch", "rudder_yaw"):
        for value in (0.0, math.nan):
            with pytest.raises(ValueError, match=f"'{name}' = "):
                PidController(vehicle=dataclasses.replace(NOMINAL, **{name: value}), period=PERIOD)
    unit = dataclasses.replace(NOMINAL, sternplane_pitch=1.0, rudder_yaw=-1.0)   # any non-zero value will do
    assert (PidController(vehicle=unit, period=PERIOD).stern_plane_sign,
            PidController(vehicle=unit, period=PERIOD).rudder_sign) == (-1.0, 1.0)


def test_pid_rejects_non_finite_input_with_the_safe_command_and_says_whether_it_is_starting_up():
    """A rejected step: fins centred, the propeller at the trim of the last finite u_d (0 m/s before any),
    and ``starting_up`` true until the start-up gate has opened."""
    pid = PidController(period=PERIOD)
    before = pid.step(VehicleState(surge=1.0), math.nan, AttitudeReference())
    assert before.rejected and before.starting_up is True
    assert before.applied == Actuators(NOMINAL.trim_propeller_speed(0.0), 0.0, 0.0)
    pid.step(VehicleState(surge=1.0), 1.0, AttitudeReference())              # the gate opens
    after = pid.step(VehicleState(surge=math.nan), 1.0, AttitudeReference())
    assert after.rejected and after.starting_up is False
    assert after.applied == Actuators(NOMINAL.trim_propeller_speed(1.0), 0.0, 0.0)


@pytest.mark.parametrize("plant_scale", [1.0, 1.2, 0.8])
def test_pid_turns_onto_a_level_leg_and_holds_it(plant_scale):
    # ψ_F = 0.3 rad, θ_F = 0, LOS references held at zero: heading → ψ_F, pitch → 0, from rest
    loop = Loop(PidController(period=PERIOD), plant_scale)
    loop.run(60.0, 1.0, AttitudeReference(path_yaw=0.3))
    late = loop.window(40.0, 60.0)
    assert np.max(np.abs(late[:, PSI] - 0.3)) < 2e-3
    assert np.max(np.abs(late[:, THETA])) < 1e-3
    states = np.array(loop.states)
    assert np.max(states[:, PSI]) < 0.3 + 0.06  # overshoot below 20 % of the heading step
    # the paper's propeller gains on n_p in rad/s are soft (docs/design.md §8): u overshoots, then creeps back
    assert np.max(states[:, U]) < 1.2 and loop.x[U] < np.max(states[:, U]) - 0.02
    assert all(within_limits(o.applied) for o in loop.outputs)


def test_pid_holds_cruise_speed_through_the_turn():
    loop = Loop(PidController(period=PERIOD), x=CRUISE).run(40.0, 1.0, AttitudeReference(path_yaw=0.3))
    states = np.array(loop.states)
    assert np.max(np.abs(states[:, U] - 1.0)) < 0.03  # measured: a 2.2 % dip at full rudder
    # inside 2 % of the 0.3 rad heading step after 21 s; the k_ir = 0.1 integral leaves a slow tail
    late = loop.window(21.0, 40.0)
    assert np.max(np.abs(late[:, PSI] - 0.3)) < 0.006 and np.max(np.abs(late[:, THETA])) < 1e-3


def test_pid_rejects_non_finite_input_with_fins_centred_and_propeller_at_trim():
    pid = PidController(period=PERIOD)
    for name in (f.name for f in dataclasses.fields(AttitudeReference)):  # every field of the reference
        for bad in (math.nan, math.inf):
            out = pid.step(CRUISE, 1.0, AttitudeReference(**{name: bad}))
            assert out.rejected and out.applied == Actuators(NOMINAL.trim_propeller_speed(1.0), 0.0, 0.0), name
    out = pid.step(CRUISE, math.inf, AttitudeReference())
    assert out.rejected and out.applied == Actuators(NOMINAL.trim_propeller_speed(1.0), 0.0, 0.0)
    assert (pid.speed_integral, pid.pitch_integral, pid.yaw_integral) == (0.0, 0.0, 0.0)


# --- reference lag -------------------------------------------------------------------------------------

def test_reference_lag_matches_the_analytic_first_order_step_response():
    lag = ReferenceLag(ReferenceLagSettings(pitch_time_constant=1.0, yaw_time_constant=0.5), period=PERIOD)
    for k in range(300):
        t = k * DT
        out = lag.step(0.1, -0.2)
        assert out.pitch_rate == pytest.approx(0.1 * (1.0 - math.exp(-t / 1.0)), abs=1e-14)
        assert out.yaw_rate == pytest.approx(-0.2 * (1.0 - math.exp(-t / 0.5)), abs=1e-14)
        assert out.pitch_acceleration == pytest.approx(0.1 / 1.0 * math.exp(-t / 1.0), abs=1e-13)
        assert out.yaw_acceleration == pytest.approx(-0.2 / 0.5 * math.exp(-t / 0.5), abs=1e-13)


def test_reference_lag_holds_the_last_finite_input():
    lag = ReferenceLag(period=PERIOD)
    for _ in range(10):
        lag.step(0.1, 0.1)
    clean = ReferenceLag(period=PERIOD)
    for _ in range(10):
        clean.step(0.1, 0.1)
    assert lag.step(math.nan, math.inf) == clean.step(0.1, 0.1)


# --- property: nothing outside the limits, never a NaN -------------------------------------------------

anything = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                     st.floats(-2.0, 2.0),
                     st.sampled_from([0.0, 1.0, 1e-300, 1e6, -1e6, 1e300, -1e300]))
plausible = st.floats(-2.0, 2.0)
values = st.one_of(anything, plausible)
states = st.lists(values, min_size=10, max_size=10)
triples = st.lists(values, min_size=3, max_size=3)


@pytest.mark.parametrize("conditional_integration", [False, True])
@settings(max_examples=150)
@given(st.lists(st.tuples(states, triples, triples), min_size=1, max_size=6))
def test_smc_never_applies_a_command_outside_the_limits(conditional_integration, steps):
    smc = SlidingModeController(SmcGains(conditional_integration=conditional_integration), period=PERIOD)
    for state, setpoint, rate in steps:
        out = smc.step(state, setpoint, rate)
        assert within_limits(out.applied) and out.commanded.is_finite()
        if not all(math.isfinite(v) for v in [*state, *setpoint, *rate]):
            assert out.rejected and out.applied.stern_plane == 0.0 and out.applied.rudder == 0.0
        assert np.all(np.isfinite(smc.integral)) and np.all(np.isfinite(smc.lambda1))
        assert np.all(np.isfinite(smc.lambda2))


@settings(max_examples=150)
@given(st.lists(st.tuples(states, values, st.lists(values, min_size=6, max_size=6)), min_size=1, max_size=6))
def test_pid_never_applies_a_command_outside_the_limits(steps):
    pid = PidController(period=PERIOD)
    for state, surge_setpoint, reference in steps:
        out = pid.step(state, surge_setpoint, AttitudeReference(*reference))
        assert within_limits(out.applied) and out.commanded.is_finite()
        if not all(math.isfinite(v) for v in [*state, surge_setpoint, *reference]):
            assert out.rejected and out.applied.stern_plane == 0.0 and out.applied.rudder == 0.0
        assert all(math.isfinite(v) for v in (pid.speed_integral, pid.pitch_integral, pid.yaw_integral))


@settings(max_examples=100)
@given(st.lists(st.tuples(values, values), min_size=1, max_size=8))
def test_reference_lag_output_is_always_finite(inputs):
    lag = ReferenceLag(period=PERIOD)
    for q_d, r_d in inputs:
        out = lag.step(q_d, r_d)
        assert all(math.isfinite(v) for v in dataclasses.astuple(out))


def test_finite_inputs_whose_result_overflows_are_rejected_too():
    smc = SlidingModeController(period=PERIOD)
    out = smc.step(VehicleState(surge=1.0, sway=1e300, yaw_rate=1e300), (1.0, 0.0, 0.0), ZERO_RATE)
    assert out.rejected and out.applied == Actuators(NOMINAL.trim_propeller_speed(1.0), 0.0, 0.0)
    assert not np.any(smc.integral) and not np.any(smc.lambda1) and not np.any(smc.lambda2)
    pid = PidController(period=PERIOD)
    out = pid.step(VehicleState(surge=1.0, pitch=math.pi / 2, yaw_rate=1e300), 1.0, AttitudeReference())
    assert out.rejected and out.applied == Actuators(NOMINAL.trim_propeller_speed(1.0), 0.0, 0.0)
