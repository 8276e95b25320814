"""What auv-report says of a run whatever its scenario: is it the paper's, did it collide, did it keep its
safe distance, did it finish, does it saturate the rudder.

Pure functions of numbers and of a run's metrics (the ``{metric: value}`` of metrics.json); no bag, no ROS.

The paper's claims (Yao et al. 2020, section 4) hold for the paper's scenario only: its waypoints, its two
obstacles and its safe distance y_es (config/scenarios/paper.yaml, docs/design.md §12). A run of any other scenario is
judged by :func:`general_verdicts` instead.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

SCENARIO_TOLERANCE = 1e-3  # m, a waypoint, obstacle centre or radius, or the safe distance "equal" to the paper's


def _metres(value: float) -> str:
    """3 significant digits, always with a decimal point: 2.0, 1.97, -0.02."""
    text = f"{value:.3g}"
    return text if "." in text or "e" in text or not math.isfinite(value) else text + ".0"


def scenario_mismatch(waypoints: np.ndarray, obstacles: Sequence[tuple[str, np.ndarray, np.ndarray]],
                      safe_distance: float | None, paper, current_speed: float = 0.0) -> str | None:
    """None if a run's waypoints (K × 3), obstacles ((shape, centre, size) as recorded: a sphere's size is its
    diameter) and safe distance are the paper scenario's (``paper``, an :class:`auv_bringup.scenario.Scenario`)
    within :data:`SCENARIO_TOLERANCE`, in still water (``current_speed``: the largest current the run recorded,
    m/s); else why not, in a few words."""
    reasons = []
    expected = np.asarray(paper.waypoints, dtype=float).reshape(-1, 3)
    waypoints = np.asarray(waypoints, dtype=float).reshape(-1, 3)
    if waypoints.shape != expected.shape:
        reasons.append(f"{len(waypoints)} waypoint{'' if len(waypoints) == 1 else 's'}, the paper's {len(expected)}")
    elif not np.all(np.abs(waypoints - expected) <= SCENARIO_TOLERANCE):
        worst = int(np.argmax(np.max(np.abs(waypoints - expected), axis=1)))
        off = float(np.linalg.norm(waypoints[worst] - expected[worst]))
        reasons.append(f"waypoint {worst + 1} is {_metres(off)} m from the paper's")
    outlines = paper.world().outlines()
    if len(obstacles) != len(outlines):
        reasons.append(f"{len(obstacles)} obstacle{'' if len(obstacles) == 1 else 's'}, the paper's {len(outlines)}")
    else:
        for number, ((shape, centre, size), theirs) in enumerate(zip(obstacles, outlines, strict=True), start=1):
            same = shape == theirs[0] and np.all(np.abs(np.asarray(centre) - theirs[1]) <= SCENARIO_TOLERANCE) \
                and np.all(np.abs(np.asarray(size) - theirs[2]) <= 2 * SCENARIO_TOLERANCE)
            if not same:
                reasons.append(f"obstacle {number} is not the paper's")
                break
    if safe_distance is None:
        reasons.append("its safe distance is not recorded")
    elif abs(safe_distance - paper.safe_distance) > SCENARIO_TOLERANCE:
        reasons.append(f"safe distance {_metres(safe_distance)} m, the paper's {_metres(paper.safe_distance)} m")
    if current_speed > 0.0:
        reasons.append(f"a current of up to {current_speed:.3g} m/s (the paper's water is still)")
    return "; ".join(reasons) or None


# --------------------------------------------------------------------------------------------------------------
# the verdicts, from a run's metrics (metrics.json)

def collision_evidence(r: dict) -> list[str]:
    """Why a run collided, one phrase per kind of evidence (empty: no collision seen)."""
    evidence = []
    if r.get("contacts"):
        count = r["contacts"]
        text = f"{count} contact{'s' if count > 1 else ''}, the first with obstacle {r['first_contact_obstacle']} " \
               f"at t = {r['first_contact_time_s']:.2f} s"
        if r.get("first_contact_penetration_m") is not None:
            text += f", penetration {_metres(r['first_contact_penetration_m'])} m"
        evidence.append(text)
    clearance = r.get("min_obstacle_clearance_m")
    if clearance is not None and clearance < 0.0:
        where = f" obstacle {r['min_clearance_obstacle']}" if r.get("min_clearance_obstacle") else " an obstacle"
        when = f" at t = {r['min_clearance_time_s']:.2f} s" if r.get("min_clearance_time_s") is not None else ""
        evidence.append(f"the centre of buoyancy {_metres(-clearance)} m inside{where}{when}")
    hull = r.get("min_hull_clearance_m")
    if hull is not None and hull < 0.0 and not r.get("contacts") and not (clearance is not None and clearance < 0.0):
        where = f" obstacle {r['min_hull_clearance_obstacle']}" if r.get("min_hull_clearance_obstacle") else \
            " an obstacle"
        evidence.append(f"the hull {_metres(-hull)} m inside{where}")
    return evidence


def collision_banner(name: str, r: dict) -> str | None:
    """The line at the top of report.md for a run that collided; None for one that did not."""
    if not r.get("collision"):
        return None
    evidence = collision_evidence(r)
    if not r.get("contacts"):
        evidence.append("no contact recorded" if r.get("contacts") == 0 else "no /auv/contact in the bag")
    return f"**COLLISION** in `{name}`: " + "; ".join(evidence) + "."


def collision_verdict(r: dict) -> str:
    if r.get("collision"):
        return "**collision**: " + "; ".join(collision_evidence(r))
    if r.get("contacts") == 0:
        return "no collision (no contact recorded)"
    return "no collision seen (no /auv/contact in the bag; the centre of buoyancy stayed outside)"


def clearance_verdict(r: dict) -> str:
    """The centre of buoyancy's least clearance against the safe distance (the paper's y_es is measured from
    it); when the hull went inside an obstacle, which the centre's clearance does not show, that too."""
    clearance, safe = r.get("min_obstacle_clearance_m"), r.get("safe_distance_m")
    if clearance is None:
        return "no obstacles"
    hull = r.get("min_hull_clearance_m")
    touched = (f" (of the centre of buoyancy: the hull went {_metres(-hull)} m inside)"
               if hull is not None and hull < 0.0 else "")
    if safe is None:
        return f"clearance {_metres(clearance)} m (safe distance not recorded){touched}"
    ours, theirs = _metres(clearance), _metres(safe)
    if ours == theirs:  # 1.9996 against 2.0: enough digits to tell them apart
        ours, theirs = f"{clearance:.6g}", f"{safe:.6g}"
    if clearance < safe:
        return f"**clearance {ours} m < safe distance {theirs} m**{touched}"
    return f"clearance {ours} m ≥ safe distance {theirs} m{touched}"


def safety_line(name: str, r: dict) -> str:
    """One line per run: collision, then clearance against its safe distance."""
    return f"- `{name}`: {collision_verdict(r)}; {clearance_verdict(r)}"


def completed_verdict(r: dict) -> str:
    if r.get("completed"):
        return f"**yes**, at t = {r['mission_time_s']:.1f} s"
    end = r.get("mission_time_s")
    if r.get("infeasible"):
        return f"**no**: {r['infeasible']}"
    text = "**no**: the last waypoint was never accepted" + (f" (the bag ends at t = {end:.1f} s" if end else "")
    if end and r.get("truncated"):
        text += ", truncated"
    return text + (")" if end else "")


def saturation_verdict(r: dict) -> str:
    rate = r.get("rudder_saturation_rate")
    if rate is None:
        return "no commands recorded"
    if rate == 0.0:
        return "**never**"
    return f"**saturates**: {100 * rate:.3g} % of the steps"


GENERAL_COLUMNS = ("run", "avoidance rule", "completed", "collision", "clearance",
                   "rudder saturation (commanded beyond ±δ_max)")


def general_verdicts(name: str, r: dict) -> tuple[str, ...]:
    """The cells of a run's row in the general-verdicts table (:data:`GENERAL_COLUMNS`)."""
    rule = r.get("avoidance_rule") or "paper"
    return (f"`{name}`", "the paper's Steps 3–5" if rule == "paper" else rule, completed_verdict(r),
            collision_verdict(r), clearance_verdict(r), saturation_verdict(r))


def tracking_note(settling_time: float) -> str:
    return (f"no tracking window (every sample within {settling_time:g} s of the start, a leg switch or a "
            "release, or avoiding)")
