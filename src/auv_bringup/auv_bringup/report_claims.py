"""The paper's claims (Yao et al. 2020, section 4; docs/design.md §11) beside what our runs show, with a verdict each.

Pure functions of the runs' metrics (the ``{metric: value}`` of metrics.json), judged on the bags of the paper's
scenario only (:mod:`auv_bringup.report_verdicts` says which those are); the method of a bag comes from its
name (:func:`method_bags`).

Reference: X. Yao et al., *Path Following Based on Waypoints and Real-Time Obstacle Avoidance Control of an
Autonomous Underwater Vehicle*, Sensors 20(3), 795, 2020, section 4 (Figs. 3-6, the rudder-MSE table).
"""

from __future__ import annotations

import math

from auv_bringup.report_claim import METHODS, Claim, fmt, method_bags
from auv_bringup.report_claims_further import further_claims
from auv_bringup.report_metrics import CONVERGED_ERROR, CONVERGENCE_WINDOW

RUDDER_MSE_CUT = 0.40          # the paper: MPC+SMC cuts the rudder MSE by about 40 % against both LOS methods
RUDDER_MSE_CUT_TOLERANCE = 0.15  # "about": 25 %-55 % reproduces it; a cut outside that only partly
OBSTACLE_PENALTIES = (5.0, -1.0)  # m, the paper's y_ed at obstacles 1 and 2
OBSTACLE_PENALTY_TOLERANCE = (1.5, 1.0)  # m; the sign must match too
GUIDANCE_BUDGET_MS = 10.0


def evaluate_claims(results: dict[str, dict]) -> list[Claim]:
    """Each claim of the paper beside what our bags show; methods come from the bag names (:func:`method_bags`)."""
    bags = method_bags(list(results))
    claims = []

    def missing(*methods: str) -> str:
        absent = [m for m in methods if m not in bags]
        return "no " + " / ".join(absent) + " bag" if absent else ""

    # 1. rudder MSE
    text = "MPC+SMC cuts the rudder MSE against both LOS methods"
    paper = "about −40 % against LOS+PID and LOS+SMC"
    if missing("mpc_smc", "los_pid", "los_smc") or any(results[bags[m]]["rudder_mse_deg2"] in (None, 0.0)
                                                       for m in METHODS if m in bags):
        details = "; ".join(f"{m}: {fmt(results[bags[m]]['rudder_mse_deg2'])} deg²" for m in METHODS if m in bags)
        claims.append(Claim(text, paper, (missing("mpc_smc", "los_pid", "los_smc") or "an MSE is missing")
                            + (f" ({details})" if details else ""), "not evaluated"))
    else:
        mpc = results[bags["mpc_smc"]]["rudder_mse_deg2"]
        cuts = {m: 1.0 - mpc / results[bags[m]]["rudder_mse_deg2"] for m in ("los_pid", "los_smc")}
        ours = ", ".join(f"{-100 * cut:+.0f} % vs {m}" for m, cut in cuts.items())
        if all(abs(cut - RUDDER_MSE_CUT) <= RUDDER_MSE_CUT_TOLERANCE for cut in cuts.values()):
            verdict = "reproduced"
        elif all(cut > 0 for cut in cuts.values()):
            verdict = "partly"
            larger = all(cut > RUDDER_MSE_CUT + RUDDER_MSE_CUT_TOLERANCE for cut in cuts.values())
            ours += " (the direction holds; the cut is " + ("larger" if larger else "different") + " than the paper's)"
        else:
            verdict = "not reproduced"
        claims.append(Claim(text, paper, ours, verdict))

    # 2. rudder saturation
    text = "MPC+SMC never saturates the rudder; LOS+PID and LOS+SMC do (at leg switches)"
    paper = "0 for MPC+SMC, > 0 for both LOS methods"
    rates = {m: results[bags[m]]["rudder_saturation_rate"] for m in METHODS if m in bags}
    ours = ", ".join(f"{m}: {fmt(rate)}" for m, rate in rates.items())
    if missing(*METHODS) or any(rate is None for rate in rates.values()):
        claims.append(Claim(text, paper, (missing(*METHODS) or "a rate is missing") + (f" ({ours})" if ours else ""),
                            "not evaluated"))
    else:
        mpc_ok = rates["mpc_smc"] == 0.0
        los_ok = [rates[m] > 0.0 for m in ("los_pid", "los_smc")]
        verdict = "reproduced" if mpc_ok and all(los_ok) else "partly" if mpc_ok or any(los_ok) else "not reproduced"
        claims.append(Claim(text, paper, ours, verdict))

    # 3. obstacle penalties (the avoidance is the same for every method: all bags that met both obstacles)
    text = "obstacle penalty y_ed: ≈ +5 m at obstacle 1, ≈ −1 m at obstacle 2"
    paper = "+5 m, −1 m"
    seen = {name: (r.get("obstacle_1_penalty_m"), r.get("obstacle_2_penalty_m")) for name, r in results.items()
            if r.get("obstacle_1_penalty_m") is not None and r.get("obstacle_2_penalty_m") is not None}
    if not seen:
        claims.append(Claim(text, paper, "no bag met both obstacles", "not evaluated"))
    else:
        ours = "; ".join(f"{name}: {p1:+.2f} m, {p2:+.2f} m" for name, (p1, p2) in seen.items())

        def close(value: float, claim: float, tolerance: float) -> bool:
            return math.copysign(1.0, value) == math.copysign(1.0, claim) and abs(value - claim) <= tolerance

        verdicts = [(close(p1, OBSTACLE_PENALTIES[0], OBSTACLE_PENALTY_TOLERANCE[0]),
                     close(p2, OBSTACLE_PENALTIES[1], OBSTACLE_PENALTY_TOLERANCE[1])) for p1, p2 in seen.values()]
        signs = all(p1 > 0 > p2 for p1, p2 in seen.values())
        verdict = "reproduced" if all(a and b for a, b in verdicts) else "partly" if signs or any(
            a or b for a, b in verdicts) else "not reproduced"
        claims.append(Claim(text, paper, ours, verdict))

    # 4. convergence on every leg
    text = f"all errors converge on every leg (|y_e|, |z_e| ≤ {CONVERGED_ERROR:g} m over a leg's last " \
           f"{CONVERGENCE_WINDOW:g} s)"
    paper = "every leg"
    done = {name: r for name, r in results.items() if r.get("completed")}
    if not done:
        claims.append(Claim(text, paper, "no bag completed the mission", "not evaluated"))
    else:
        ours = "; ".join(f"{name}: {r['legs_converged']}/{r['legs_ended']} legs (worst "
                         f"{fmt(r['max_final_leg_error_m'])} m)" for name, r in done.items())
        complete = [r["legs_ended"] > 0 and r["legs_converged"] == r["legs_ended"] for r in done.values()]
        verdict = "reproduced" if all(complete) else "partly" if any(complete) else "not reproduced"
        claims.append(Claim(text, paper, ours, verdict))

    # 5. guidance time
    text = f"MPC guidance takes < {GUIDANCE_BUDGET_MS:g} ms per step"
    paper = f"< {GUIDANCE_BUDGET_MS:g} ms"
    if "mpc_smc" not in bags or results[bags["mpc_smc"]]["guidance_step_ms_median"] is None:
        claims.append(Claim(text, paper, missing("mpc_smc") or "no guidance step times", "not evaluated"))
    else:
        r = results[bags["mpc_smc"]]
        median, p99 = r["guidance_step_ms_median"], r["guidance_step_ms_p99"]
        verdict = "reproduced" if p99 < GUIDANCE_BUDGET_MS else "partly" if median < GUIDANCE_BUDGET_MS \
            else "not reproduced"
        claims.append(Claim(text, paper, f"median {median:.2f} ms, p99 {p99:.2f} ms", verdict))
    # 6-11: the claims beside Figs. 4 and 6, on the metrics of auv_bringup.report_fidelity
    return claims + further_claims(results)
