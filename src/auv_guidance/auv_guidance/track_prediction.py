"""The vehicle's track predicted for a lateral penalty and a speed, and its clearance to the remembered obstacles
(docs/avoidance.md, "The predictive rule").

A kinematic model of the guided vehicle in the horizontal plane, world_ned, integrated by Euler steps of ``dt``:

    ȳ_e = y_e − y_ed,                  ψ_ed = −atan(ȳ_e / Δ)                      the LOS law (11) on the moved path
    r_d = ψ_ed' + k (ψ_ed − ψ_e),      ψ_ed' = −Δ ẏ_e / (Δ² + ȳ_e²)              its backstepping (14), θ = θ_F
    r' = (sat(r_d, ±r_max) − r) / T_r,  ψ' = r                                    the yaw loop, a first-order lag
    u' = (u_d − u) / T_u,               (ξ', η') = u h + (v_c · n) n                surge, and the water's drift

with h = (cos ψ, sin ψ) and n = (−sin ψ, cos ψ): u is the surge over ground (the odometry's, the one the
controllers hold at u_d), so of the water's velocity v_c only the part across the heading carries the vehicle;
the part along it is already in u (adding it too put the predicted vehicle up to 0.36 m/s ahead of or behind the
real one in a 0.36 m/s current: 0.96 m median error 5 s ahead, 0.23 m without it, hard campaign sample 173)

or, for a law given as a linear feedback (the MPC's closed loop, fitted), r_d = k_y ȳ_e + k_ψ ψ_e + k_r r,
on the legs of the path from the active one on, each switched as the guidance switches them (its end within the
acceptance radius, or its length passed), with a candidate's penalty y_ed on the active leg and its penalty for the
legs after it (the same, or another: the side that clears what stands after the turn). For every candidate
(y_ed, y_ed after the switch, u_d) it returns the least distance between the predicted position and the
remembered obstacle points, each where it will be at that time (a moving contact's points carried on at its
velocity). The guidance's own
laws differ in detail (the MPC's is a QP): the model's parameters stand for each method's closed loop, and the
rule that uses it asks for a margin beyond the safe distance.

Compiled with numba: a planning call is candidates × steps × points.
"""

from __future__ import annotations

import math

import numpy as np

from auv_common.jit import njit

# the columns of the legs array: start (ξ, η), end (ξ, η), ψ_F, horizontal length, cos θ_F (on an inclined leg
# the vehicle's speed along its axis is partly vertical: its horizontal part is u cos θ_F)
LEG_START_N, LEG_START_E, LEG_END_N, LEG_END_E, LEG_YAW, LEG_LENGTH, LEG_COS_PITCH = range(7)


def distance_to_go(legs: np.ndarray, leg: int, north: float, east: float) -> float:
    """The horizontal distance still to fly, m: straight from (ξ, η) to the active leg's end, then along the legs
    after it. It falls as the vehicle gets on from wherever it is -- on the leg, beside it, or on a run-in to the
    first waypoint from any side (an along-track measure stands still on a run-in across the leg) -- and never
    rises at a leg switch (the triangle inequality)."""
    return float(math.hypot(legs[leg, LEG_END_N] - north, legs[leg, LEG_END_E] - east)
                 + np.sum(legs[leg + 1:, LEG_LENGTH]))


@njit(cache=True)
def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def _carried(drift: np.ndarray, yaw: float) -> float:
    """The water's velocity over ground across the heading, v_c · n with n = (−sin ψ, cos ψ), m/s."""
    return drift[0] * -math.sin(yaw) + drift[1] * math.cos(yaw)


@njit(cache=True)
def predict_clearances(state: np.ndarray, drift: np.ndarray, legs: np.ndarray, leg: int, acceptance: float,
                       offsets: np.ndarray, later: np.ndarray, speeds: np.ndarray, model: np.ndarray,
                       points: np.ndarray, velocities: np.ndarray, dt: float, steps: int,
                       floor: float) -> np.ndarray:
    """For each candidate c (``offsets[c]`` = y_ed on the active leg, ``later[c]`` on the legs after it, m;
    ``speeds[c]`` = u_d, m/s): (least distance to any point, m; the time it is reached, s; the along-track progress
    made, m). A candidate whose track comes within ``floor`` (m) of a point is not predicted further: its least
    distance is then where it first did so, below ``floor`` (an upper bound of the least), and its progress so far;
    ``floor`` 0 predicts every track to the end. (No default: every caller compiles the one signature, which
    ``warm_up`` loads.)

    ``state`` = (ξ, η, ψ, u, r); ``drift`` = the water's velocity over ground (ξ, η), m/s; ``legs`` (K × 7, the
    LEG_* columns), ``leg`` the active one's row; ``model`` = (Δ, k, r_max at 1 m/s, T_r, T_u, law, k_y, k_ψ, k_r)
    with law 0 the LOS law, 1 the linear feedback (predictive_avoidance.ResponseModel.array); ``points`` (N × 2)
    at t = 0, moving on at ``velocities`` (N × 2)."""
    lookahead, gain, rate_per_speed, rate_lag, speed_lag = model[0], model[1], model[2], model[3], model[4]
    linear = model[5] > 0.5
    k_y, k_psi, k_r = model[6], model[7], model[8]
    count = offsets.shape[0]
    out = np.empty((count, 3))
    legs_count = legs.shape[0]
    floor_squared = floor * floor
    for c in range(count):
        north, east, yaw, surge, rate = state[0], state[1], state[2], state[3], state[4]
        active = leg
        least = np.inf
        least_at = 0.0
        progress = 0.0
        for k in range(steps):
            t = k * dt
            # the leg switch, as the guidance makes it
            while active < legs_count - 1:
                to_end_n = legs[active, LEG_END_N] - north
                to_end_e = legs[active, LEG_END_E] - east
                path_yaw = legs[active, LEG_YAW]
                along_left = to_end_n * math.cos(path_yaw) + to_end_e * math.sin(path_yaw)
                if to_end_n * to_end_n + to_end_e * to_end_e <= acceptance * acceptance or along_left <= 0.0:
                    active += 1
                else:
                    break
            path_yaw = legs[active, LEG_YAW]
            cos_f, sin_f = math.cos(path_yaw), math.sin(path_yaw)
            cross = -(north - legs[active, LEG_START_N]) * sin_f + (east - legs[active, LEG_START_E]) * cos_f
            error = cross - (offsets[c] if active == leg else later[c])
            yaw_error = _wrap(yaw - path_yaw)
            if linear:
                commanded = k_y * error + k_psi * yaw_error + k_r * rate
            else:
                cross_rate = (surge * legs[active, LEG_COS_PITCH] * math.sin(yaw_error)
                              + _carried(drift, yaw) * math.cos(yaw_error))
                reference = -math.atan(error / lookahead)
                reference_rate = -lookahead * cross_rate / (lookahead * lookahead + error * error)
                commanded = reference_rate + gain * _wrap(reference - yaw_error)
            limit = rate_per_speed * max(surge, 0.05)
            commanded = min(max(commanded, -limit), limit)
            rate += (commanded - rate) * dt / rate_lag
            surge += (speeds[c] - surge) * dt / speed_lag
            yaw += rate * dt
            # the controllers hold u over ground (the odometry's): the water adds only its part across the heading
            horizontal = surge * legs[active, LEG_COS_PITCH]
            carried = _carried(drift, yaw)
            step_n = horizontal * math.cos(yaw) - carried * math.sin(yaw)
            step_e = horizontal * math.sin(yaw) + carried * math.cos(yaw)
            north += step_n * dt
            east += step_e * dt
            progress += (step_n * cos_f + step_e * sin_f) * dt
            for i in range(points.shape[0]):
                dn = north - (points[i, 0] + velocities[i, 0] * t)
                de = east - (points[i, 1] + velocities[i, 1] * t)
                squared = dn * dn + de * de
                if squared < least:
                    least = squared
                    least_at = t
            if least < floor_squared:
                break
        out[c, 0] = math.sqrt(least)
        out[c, 1] = least_at
        out[c, 2] = progress
    return out


def warm_up() -> None:
    """Load (or compile, once per install: ~1.8 s) the prediction kernel now, with the argument types the rule
    passes, rather than at the first scan that sees an obstacle: loading it takes ~0.5 s of CPU, five guidance
    periods in a real-time run."""
    # pragma: no mutate block -- its result is discarded: it changes when the kernel loads, not what it computes
    legs = np.zeros((1, 7))
    legs[0, LEG_COS_PITCH] = 1.0
    one = np.zeros(1)
    predict_clearances(np.zeros(5), np.zeros(2), legs, 0, 1.0, one, one, np.ones(1), np.ones(9), np.zeros((1, 2)),
                       np.zeros((1, 2)), 0.1, 1, 0.0)
