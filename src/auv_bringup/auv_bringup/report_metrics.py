"""The metrics of docs/design.md §11 and the facts every run is judged by: pure functions of a :class:`MissionData`'s
arrays (testable without bags).

Tracking is measured outside the exclusion windows (the first :data:`SETTLING_TIME`, the same after each leg
switch and each release, and avoidance); saturation against the fin limit the run used, clearance of the
centre of buoyancy and of the hull capsule the run's simulator checked. A run collided when the simulator
announced a contact, or when the hull or the centre of buoyancy went inside an obstacle.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from auv_bringup.report_data import MissionData, Obstacle, in_mission
from auv_bringup.report_fidelity import fidelity_metrics
from auv_bringup.report_verdicts import scenario_mismatch
from auv_bringup.report_windows import SETTLING_TIME, ended_leg_windows, tracking_mask, tracking_windows
from auv_model.hull import HullSettings

CONVERGED_ERROR = 1.0         # m, |y_e| and |z_e| over the last CONVERGENCE_WINDOW of a leg for "converged"
CONVERGENCE_WINDOW = 2.0      # s


def obstacle_world(obstacles: Iterable[Obstacle], velocities: np.ndarray | None = None):
    """The sonar's ObstacleWorld of the recorded markers (spheres, vertical cylinders, boxes), numbered in their
    order (the world's numbers: ObstacleWorld.outlines), at t = 0, moving with ``velocities`` (one row per obstacle,
    m/s; None or empty: all still)."""
    from auv_model.world import STILL, Box, ObstacleWorld, Sphere, VerticalCylinder

    obstacles = list(obstacles)
    moving = velocities is not None and len(velocities)
    shapes = []
    for index, (shape, centre, size) in enumerate(obstacles):
        velocity = tuple(map(float, velocities[index])) if moving else STILL
        if shape == "sphere":
            shapes.append(Sphere(tuple(map(float, centre)), 0.5 * float(size[0]), velocity))
        elif shape == "cylinder":
            shapes.append(VerticalCylinder((float(centre[0]), float(centre[1])), 0.5 * float(size[0]),
                                           float(centre[2] - size[2] / 2), float(centre[2] + size[2] / 2), velocity))
        else:
            shapes.append(Box(tuple(map(float, centre - size / 2)), tuple(map(float, centre + size / 2)), velocity))
    return ObstacleWorld.of(shapes)


def clearance(position: np.ndarray, obstacles: Sequence[Obstacle], velocities: np.ndarray | None = None,
              times: np.ndarray | None = None) -> np.ndarray:
    """Distance (m) from each position (N × 3) to the nearest obstacle surface; negative inside; +inf if none.
    Moving obstacles (``velocities``) are where they stand at each position's time (``times``, N, s)."""
    out = np.full(len(position), math.inf)
    if not obstacles:
        return out
    finite = np.all(np.isfinite(position), axis=1)
    at = None if times is None else np.asarray(times, dtype=float)[finite]
    out[finite] = obstacle_world(obstacles, velocities).surface_distances(position[finite], at).min(axis=1)
    return out


def hull_clearance(position: np.ndarray, attitude: np.ndarray, obstacles: Sequence[Obstacle],
                   hull: HullSettings | None = None, velocities: np.ndarray | None = None,
                   times: np.ndarray | None = None) -> np.ndarray:
    """Clearance (m) of the hull capsule (auv_model.hull; ``hull``: the run's, None the REMUS 100 default) at
    each pose (N × 3 positions, N × 2 θ, ψ) to the nearest obstacle, moving ones where they stand at each pose's
    time; negative inside; +inf if none. The simulator's contact check uses the same capsule."""
    from auv_model.hull import HullCapsule

    out = np.full(len(position), math.inf)
    if not obstacles:
        return out
    capsule = HullCapsule(obstacle_world(obstacles, velocities), hull)
    finite = np.all(np.isfinite(position), axis=1) & np.all(np.isfinite(attitude), axis=1)
    at = None if times is None else np.asarray(times, dtype=float)[finite]
    out[finite] = capsule.clearances_along(position[finite], attitude[finite, 0], attitude[finite, 1],
                                           times=at).min(axis=1)
    return out


def mission_clearances(data: MissionData, inside: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centre-of-buoyancy clearance, hull clearance) at the samples ``inside``, moving obstacles where they
    stood at each sample's time."""
    velocities, times = data.obstacle_velocities, data.t[inside]
    return (clearance(data.position[inside], data.obstacles, velocities, times),
            hull_clearance(data.position[inside], data.attitude[inside], data.obstacles, data.hull, velocities,
                           times))


def avoidance_episodes(data: MissionData) -> list[tuple[float, float, float, int]]:
    """(start, end, signed peak y_ed, index of the nearest obstacle or -1) of each run of y_ed ≠ 0."""
    offset = np.nan_to_num(data.cross_offset)
    avoiding = (offset != 0.0) & in_mission(data)
    episodes = []
    index = 0
    while index < avoiding.size:
        if not avoiding[index]:
            index += 1
            continue
        stop = index
        while stop < avoiding.size and avoiding[stop]:
            stop += 1
        window = slice(index, stop)
        peak = float(offset[window][np.argmax(np.abs(offset[window]))])
        nearest = -1
        if data.obstacles:
            centres = np.array([centre for _, centre, _ in data.obstacles])[None, :, :2]
            if len(data.obstacle_velocities):   # moving obstacles: where each stood at each sample
                centres = centres + data.t[window, None, None] * data.obstacle_velocities[None, :, :2]
            positions = data.position[window]
            distances = np.linalg.norm(positions[:, None, :2] - centres, axis=2)
            distances = np.where(np.isfinite(distances), distances, math.inf)
            nearest = int(np.unravel_index(np.argmin(distances), distances.shape)[1])
        episodes.append((float(data.t[index]), float(data.t[stop - 1]), peak, nearest))
        index = stop
    return episodes


def leg_convergence(data: MissionData, window: float = CONVERGENCE_WINDOW) -> dict[int, float]:
    """{leg: largest |y_e| or |z_e| over the last ``window`` s of that leg} for every leg that ended (a switch
    followed it or the mission completed), leaving out avoidance."""
    return {leg: float(np.max(np.abs(data.path_error[final, 1:3]))) for leg, final in ended_leg_windows(data, window)}


def _rms(values: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(values ** 2))) if values.size else None


def _max_abs(values: np.ndarray) -> float | None:
    return float(np.max(np.abs(values))) if values.size else None


def _mean_square_deg(values: np.ndarray) -> float | None:
    values = values[np.isfinite(values)]
    return float(np.mean(np.degrees(values) ** 2)) if values.size else None


def _saturation_rate(values: np.ndarray, limit: float) -> float | None:
    values = values[np.isfinite(values)]
    return float(np.mean(np.abs(values) > limit)) if values.size else None


def metrics(data: MissionData, fin_limit: float | None = None, settling_time: float = SETTLING_TIME) -> dict:
    """docs/design.md §11's metrics of one mission (and a few more),
    None where the bag holds nothing to compute one from.

    Saturation is counted against ``fin_limit`` (rad; None: the run's own, ``data.fin_limit``)."""
    limit = data.fin_limit if fin_limit is None else fin_limit
    inside = in_mission(data)
    tracked = tracking_mask(data, settling_time)
    cross, vertical = data.path_error[tracked, 1], data.path_error[tracked, 2]
    distances, hull = mission_clearances(data, inside)
    episodes = avoidance_episodes(data)
    offsets = np.nan_to_num(data.cross_offset[inside])
    finals = leg_convergence(data)
    counters = data.guidance_counters

    def counter(key: str, kind: type = int):
        value = counters.get(key)
        return kind(value) if value is not None and math.isfinite(value) else None

    result = {
        "rudder_mse_deg2": _mean_square_deg(data.actuators[inside, 2]),
        "sternplane_mse_deg2": _mean_square_deg(data.actuators[inside, 1]),
        "rudder_saturation_rate": _saturation_rate(data.commanded[inside, 2], limit),
        "sternplane_saturation_rate": _saturation_rate(data.commanded[inside, 1], limit),
        "cross_track_rms_m": _rms(cross),
        "vertical_rms_m": _rms(vertical),
        "max_cross_track_m": _max_abs(cross),
        "min_obstacle_clearance_m": float(distances.min()) if distances.size and np.isfinite(distances).any()
        else None,
        "min_hull_clearance_m": float(hull.min()) if hull.size and np.isfinite(hull).any() else None,
        "mission_time_s": data.end_time,
        "completed": data.completed,
        "guidance_step_ms_median": float(np.median(data.step_ms)) if data.step_ms.size else None,
        "guidance_step_ms_p99": float(np.percentile(data.step_ms, 99)) if data.step_ms.size else None,
        "stability_inactive_steps": counter("stability_inactive_steps"),
        "stability_exact_steps": counter("stability_exact_steps"),
        "stability_capped_steps": counter("stability_capped_steps"),
        "stability_constraint_max": counter("stability_constraint_max", float),
        "qp_failures": counter("qp_failures"),
        # beyond docs/design.md §11
        "max_vertical_m": _max_abs(vertical),
        "tracked_fraction": float(tracked.sum() / inside.sum()) if inside.any() else None,
        "max_cross_offset_m": float(offsets.max()) if offsets.size else None,
        "min_cross_offset_m": float(offsets.min()) if offsets.size else None,
        "avoidance_episodes": len(episodes),
        "legs_ended": len(finals),
        "legs_converged": sum(1 for value in finals.values() if value <= CONVERGED_ERROR),
        "max_final_leg_error_m": max(finals.values()) if finals else None,
        "truncated": data.truncated,
    }
    moving = data.obstacle_velocities
    for index, obstacle in enumerate(data.obstacles):
        peaks = [peak for _, _, peak, nearest in episodes if nearest == index]
        result[f"obstacle_{index + 1}_penalty_m"] = max(peaks, key=abs) if peaks else None
        # the hull's least clearance to this obstacle alone, a moving one where it stood at each sample
        own = hull_clearance(data.position[inside], data.attitude[inside], [obstacle], data.hull,
                             moving[index:index + 1] if len(moving) else None, data.t[inside])
        result[f"obstacle_{index + 1}_clearance_m"] = float(own.min()) if np.isfinite(own).any() else None
        if len(moving):
            result[f"obstacle_{index + 1}_speed_m_s"] = float(np.linalg.norm(moving[index]))
    result.update(fidelity_metrics(data))  # the metrics of the paper's further claims (docs/design.md §11)
    return result


# the facts every run is judged by beside its metrics (in metrics.json, not in the metrics table)
FACTS = ("scenario", "scenario_note", "avoidance_rule", "infeasible", "safe_distance_m", "collision", "contacts",
         "first_contact_obstacle", "first_contact_time_s", "first_contact_penetration_m", "min_clearance_time_s",
         "min_clearance_obstacle", "min_hull_clearance_obstacle", "clearance_below_safe_distance",
         "no_tracking_window")


def run_facts(data: MissionData, paper=None, paper_note: str | None = None,
              settling_time: float = SETTLING_TIME) -> dict:
    """:data:`FACTS` of one mission: whether it is of the paper's scenario (``paper``, a
    :class:`~auv_bringup.scenario.Scenario`, or None with ``paper_note`` saying why there is none), its safe
    distance, collision (a contact announced by the simulator, or the hull capsule or the centre of buoyancy
    inside an obstacle -- a bag from a simulator that did not detect contacts must not pass as safe), where and
    when the clearance was least, and whether the exclusion windows leave any sample to measure tracking on."""
    if paper is None:
        mismatch = paper_note or "no paper scenario to compare with"
    else:
        speeds = np.linalg.norm(data.current, axis=1) if data.current.size else np.zeros(0)
        mismatch = scenario_mismatch(data.waypoints, data.obstacles, data.safe_distance, paper,
                                     float(np.nanmax(speeds)) if speeds.size else 0.0)
        if data.avoidance_rule != "paper":  # the paper's claims are its rule's: another rule's run is reported beside
            rule = (f"the {data.avoidance_rule} avoidance rule, not the paper's Steps 3-5 "
                    "(config/sets/paper_rule.yaml)")
            mismatch = f"{mismatch}; {rule}" if mismatch else rule
    inside = in_mission(data)
    distances, hull = mission_clearances(data, inside)
    velocities = data.obstacle_velocities

    def one_moving(number: int) -> np.ndarray | None:
        return velocities[number:number + 1] if len(velocities) else None

    least = least_time = least_obstacle = None
    if distances.size and np.isfinite(distances).any():
        index = int(np.argmin(np.where(np.isfinite(distances), distances, math.inf)))
        least, least_time = float(distances[index]), float(data.t[inside][index])
        point, when = data.position[inside][index], data.t[inside][index:index + 1]
        least_obstacle = 1 + int(np.argmin([clearance(point[None, :], [one], one_moving(j), when)[0]
                                            for j, one in enumerate(data.obstacles)]))
    hull_least, hull_obstacle = (float(hull.min()), None) if hull.size else (math.inf, None)
    if hull.size and hull_least < 0.0:
        index = int(np.argmin(hull))
        point, (pitch, yaw) = data.position[inside][index], data.attitude[inside][index]
        when = data.t[inside][index:index + 1]
        hull_obstacle = 1 + int(np.argmin([hull_clearance(point[None, :], np.array([[pitch, yaw]]), [one],
                                                          data.hull, one_moving(j), when)[0]
                                           for j, one in enumerate(data.obstacles)]))
    contacts = data.contacts
    first = contacts[0] if contacts else None
    safe = data.safe_distance
    return {
        "scenario": "paper" if mismatch is None else "other",
        "scenario_note": mismatch,
        "avoidance_rule": data.avoidance_rule,
        "infeasible": data.infeasible,
        "safe_distance_m": safe,
        "collision": bool(contacts) or (least is not None and least < 0.0) or hull_least < 0.0,
        "min_hull_clearance_obstacle": hull_obstacle,
        "contacts": None if contacts is None else len(contacts),
        "first_contact_obstacle": first.obstacle if first else None,
        "first_contact_time_s": first.time if first else None,
        "first_contact_penetration_m": first.penetration if first else None,
        "min_clearance_time_s": least_time,
        "min_clearance_obstacle": least_obstacle,
        "clearance_below_safe_distance": None if least is None or safe is None else least < safe,
        "no_tracking_window": bool(inside.any() and not tracking_windows(data, settling_time).any()),
    }
