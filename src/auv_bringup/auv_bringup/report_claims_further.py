"""The paper's further claims (Yao et al. 2020, section 4, the text beside Figs. 4 and 6; docs/design.md §11 "The
paper's claims, measured") beside what our runs show, each on a metric of :mod:`auv_bringup.report_fidelity` and a
verdict band whose rationale is written here and in docs/design.md §11.

The paper gives no number for any of these: "improves", "more smoothly", "more stable" are read as "better than
both LOS methods (than LOS+PID) on the metric"; "small", "convergent", "to zero" get the bands below.
"""

from __future__ import annotations

from collections.abc import Callable

from auv_bringup.report_claim import Claim, fmt, method_bags
from auv_bringup.report_fidelity import CAPTURED_ERROR, STEADY_WINDOW, SWITCH_WINDOW

SMALL_VELOCITY = 0.1    # m/s, "small" sway and heave: a tenth of the paper's u_d = 1 m/s (a drift angle of ~6°)
SETTLED_SPREAD = 0.01   # m/s, "convergent": v and w vary by at most 1 % of u_d over a settled leg's last seconds
ZERO_ERROR = 0.05       # m, "converge to zero": a mean |error| below a quarter of the hull's 0.19 m diameter, within
                        # a line's width on the metre scale of the paper's Fig. 4
RATE_EXCESS_PARTLY = 0.01  # fraction of steps: beyond the MPC's bounds on at most 1 % of them is "partly"


def _better(value: float | None, others: list[float | None]) -> bool:
    """``value`` at most each of ``others`` (None, a quantity never reached, is the worst)."""
    if value is None:
        return False
    return all(other is None or value <= other for other in others)


def _values(results: dict[str, dict], bags: dict[str, str], key: str) -> str:
    return ", ".join(f"{method}: {fmt(results[bag].get(key))}" for method, bag in bags.items())


def further_claims(results: dict[str, dict]) -> list[Claim]:
    """The further claims, judged on the bags of the paper's scenario (``results``: {bag: its metrics})."""
    bags = method_bags(list(results))
    claims = []

    def need(text: str, paper: str, *methods: str) -> bool:
        absent = [m for m in methods if m not in bags]
        if absent:
            claims.append(Claim(text, paper, "no " + " / ".join(absent) + " bag", "not evaluated"))
        return not absent

    def metric(method: str, key: str):
        return results[bags[method]].get(key)

    def compare(text: str, paper: str, keys: list[str], winners: list[str], losers: list[str],
                describe: Callable[[str], str]) -> None:
        if not need(text, paper, *winners, *losers):
            return
        unknown = sorted({key for m in winners + losers for key in keys if key not in results[bags[m]]})
        if unknown:  # a metrics.json of an older report: not a verdict on a number it does not hold
            claims.append(Claim(text, paper, "not in the metrics: " + ", ".join(unknown), "not evaluated"))
            return
        wins = [_better(metric(w, key), [metric(loser, key) for loser in losers]) for w in winners for key in keys]
        verdict = "reproduced" if all(wins) else "partly" if any(wins) else "not reproduced"
        ours = "; ".join(f"{describe(key)}: {_values(results, {m: bags[m] for m in winners + losers}, key)}"
                         for key in keys)
        claims.append(Claim(text, paper, ours, verdict))

    # 6. leg switches
    compare("MPC+SMC improves the tracking quality when switching paths near the waypoints",
            "better than both LOS methods (Fig. 4; no number)",
            ["switch_cross_track_rms_m", "switch_cross_overshoot_max_m", "switch_capture_time_max_s"],
            ["mpc_smc"], ["los_pid", "los_smc"],
            {"switch_cross_track_rms_m": f"y_e RMS over the {SWITCH_WINDOW:g} s after each switch (m)",
             "switch_cross_overshoot_max_m": "worst overshoot beyond the new leg (m)",
             "switch_capture_time_max_s": f"slowest capture to |y_e|, |z_e| < {CAPTURED_ERROR:g} m (s)"}.get)
    # 7. depth error
    compare("MPC+SMC controls the depth error more smoothly than the other two methods",
            "smoother z_e than both LOS methods (Fig. 4d; no number)",
            ["depth_error_rms_m", "depth_error_rate_rms_mps"], ["mpc_smc"], ["los_pid", "los_smc"],
            {"depth_error_rms_m": "z_e RMS after start-up (m)",
             "depth_error_rate_rms_mps": "RMS of z_e's rate on each leg (m/s)"}.get)
    # 8. forward speed
    compare("LOS+SMC and MPC+SMC hold the forward speed more stably than LOS+PID",
            "u steadier than with LOS+PID (Fig. 6a; no number)",
            ["surge_error_rms_mps"], ["los_smc", "mpc_smc"], ["los_pid"],
            lambda key: "RMS of u − u_d after start-up (m/s)")

    # 9. sway and heave
    text = "the sway and heave velocities v, w are small and convergent"
    paper = "small and convergent (Fig. 6b, c; no number)"
    if need(text, paper, "los_pid", "los_smc", "mpc_smc"):
        small, settled, parts = [], [], []
        for method, bag in bags.items():
            r = results[bag]
            peaks = [v for v in (r.get("max_sway_mps"), r.get("max_heave_mps")) if v is not None]
            if not peaks:
                parts.append(f"{method}: no sway or heave after start-up")
                continue
            peak, spread = max(peaks), r.get("sway_heave_spread_max_mps")
            small.append(peak <= SMALL_VELOCITY)
            settled.append(spread is not None and spread <= SETTLED_SPREAD)
            parts.append(f"{method}: peak {fmt(peak)} m/s, spread {fmt(spread)} m/s")
        ours = (f"peak |v|, |w| after start-up (small: ≤ {SMALL_VELOCITY:g} m/s); largest spread of v, w over a "
                f"settled leg's last {STEADY_WINDOW:g} s (convergent: ≤ {SETTLED_SPREAD:g} m/s): " + "; ".join(parts))
        if not small:
            verdict = "not evaluated"
        elif len(small) == len(bags) and all(small) and all(settled):
            verdict = "reproduced"
        else:
            verdict = "partly" if any(small) or any(settled) else "not reproduced"
        claims.append(Claim(text, paper, ours, verdict))

    # 10. angular velocities within the MPC's bounds
    text = "with MPC+SMC the angular velocities q, r stay within the constraint range and follow q_d, r_d"
    paper = "|q|, |r| within u_max (Fig. 6d, e)"
    if need(text, paper, "mpc_smc"):
        excess = metric("mpc_smc", "rate_bound_excess_fraction")
        if excess is None:
            claims.append(Claim(text, paper, "the MPC bounds are not recorded", "not evaluated"))
        else:
            verdict = "reproduced" if excess == 0.0 else "partly" if excess <= RATE_EXCESS_PARTLY else "not reproduced"
            claims.append(Claim(text, paper, f"steps beyond the bounds: {fmt(excess)}; RMS of q − q_d "
                                f"{fmt(metric('mpc_smc', 'pitch_rate_tracking_rms'))} rad/s, of r − r_d "
                                f"{fmt(metric('mpc_smc', 'yaw_rate_tracking_rms'))} rad/s", verdict))

    # 11. steady state
    text = "all tracking errors converge to zero on each straight path"
    paper = "y_e, z_e → 0 on every leg (Fig. 4)"
    # the paper's three methods (a variant's tuning is not the paper's law)
    settled = {bag: results[bag] for bag in bags.values() if results[bag].get("settled_legs")}
    if not settled:
        claims.append(Claim(text, paper, "no leg was captured before its last seconds", "not evaluated"))
    else:
        cross_ok = [r["steady_cross_track_max_m"] <= ZERO_ERROR for r in settled.values()]
        vertical_ok = [r["steady_vertical_max_m"] <= ZERO_ERROR for r in settled.values()]
        ours = (f"worst mean |y_e|, |z_e| over a settled leg's last {STEADY_WINDOW:g} s (zero: ≤ {ZERO_ERROR:g} m): "
                + "; ".join(f"{name}: {fmt(r['steady_cross_track_max_m'])} m, {fmt(r['steady_vertical_max_m'])} m "
                            f"({r['settled_legs']} legs)" for name, r in settled.items()))
        if not all(vertical_ok):
            ours += (" — z_e settles off zero on the inclined legs: the paper's law leaves a bias of Δθ·w/u (LOS), "
                     "5.3 m·w/u (MPC) (docs/design.md §11)")
        if not all(cross_ok):
            ours += (" — y_e is still decaying from the turn at the start of the paper's 60 m legs; it has no "
                     "steady bias (docs/design.md §11)")
        verdict = "reproduced" if all(cross_ok) and all(vertical_ok) else "partly" if any(cross_ok + vertical_ok) \
            else "not reproduced"
        claims.append(Claim(text, paper, ours, verdict))
    return claims
