"""The samples of a campaign (docs/design.md §15): each a plain scenario, drawn reproducibly from the seed.

Sample k is drawn by its own generator, ``numpy.random.default_rng([seed, k])``, so it is the same whatever the
number of samples, the order the workers take them in or a resumed run. What a scenario cannot hold -- the
sonar's noise and dropouts -- are node parameters, carried as ``--set`` overrides beside the file (and in its
first comment line, the auv-launch command that replays it through the graph).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from auv_bringup.campaign_config import Campaign, Range
from auv_bringup.scenario import Scenario, obstacle_document, parse_scenario

PLACEMENT_TRIES = 200     # draws of one obstacle's place before the sample gets one obstacle fewer
CLEAR_OF_WAYPOINTS = 3.0  # m: an obstacle's surface at least this far from every waypoint (it must stay reachable)
CLEAR_OF_START = 10.0     # m: and from the start position
ARRIVAL_MARGIN = 5.0      # s: the vehicle's time to a point, estimated as path length / u_d plus this (the start-up)
ARRIVAL_WINDOW = 20.0     # s: a moving obstacle keeps off a waypoint this long either side of the vehicle's arrival


@dataclass(frozen=True)
class Sample:
    """One drawn mission: its scenario document, the node overrides, and what was drawn (flat, for the table)."""

    index: int
    scenario: dict
    overrides: tuple[tuple[str, str, Any], ...] = ()
    drawn: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return f"sample-{self.index:04d}"

    def parsed(self) -> Scenario:
        return parse_scenario(self.scenario, f"{self.name}.yaml")

    def set_arguments(self) -> list[str]:
        """The ``--set`` arguments of auv-launch for the overrides."""
        return [argument for node, key, value in self.overrides for argument in ("--set", f"{node}.{key}={value}")]


def _scenario_document(base: Scenario) -> dict:
    doc: dict[str, Any] = {
        "name": base.name, "surge_speed": base.surge_speed, "acceptance_radius": base.acceptance_radius,
        "safe_distance": base.safe_distance, "max_time": base.max_time,
        "start": {"position": list(base.start_position), "pitch": base.start_pitch, "yaw": base.start_yaw},
        "waypoints": [list(p) for p in base.waypoints],
        "obstacles": [obstacle_document(o) for o in base.obstacles],
    }
    if base.uncertainty:
        doc["uncertainty"] = [{"start": w.start, "end": w.end, "scale": w.scale} for w in base.uncertainty]
    if any(base.current.velocity) or base.current.sigma:
        doc["current"] = {"velocity": list(base.current.velocity)}
    return doc


def draw_sample(campaign: Campaign, index: int) -> Sample:
    """Sample ``index`` of ``campaign`` (a ScenarioError, as from a scenario file, if the draw cannot run)."""
    rng = np.random.default_rng([campaign.seed, index])
    d = campaign.draws
    base = campaign.base
    doc = _scenario_document(base)
    doc["name"] = f"{campaign.name}-{index:04d}"
    drawn: dict[str, Any] = {}
    if d.path is not None:
        _draw_path(campaign, doc, rng, drawn)
    if d.surge_speed is not None:
        doc["surge_speed"] = drawn["surge_speed"] = round(d.surge_speed.draw(rng), 4)
    if d.start_offset is not None:
        radius, angle = d.start_offset.draw(rng), float(rng.uniform(-math.pi, math.pi))
        north, east, down = base.start_position
        doc["start"]["position"] = [round(north + radius * math.cos(angle), 3),
                                    round(east + radius * math.sin(angle), 3), down]
        drawn["start_offset_m"] = round(radius, 3)
    if d.start_heading is not None:
        offset = d.start_heading.draw(rng)
        doc["start"]["yaw"] = round(doc["start"]["yaw"] + offset, 4)  # the base's, or the drawn path's
        drawn["start_heading_rad"] = round(offset, 4)
    if d.uncertainty_scale is not None:
        # each of the base's windows gets its own scale; a base without windows gets one over the whole mission
        windows = doc.get("uncertainty") or [{"start": 0.0, "end": base.max_time, "scale": 1.0}]
        scales = [round(d.uncertainty_scale.draw(rng), 4) for _ in windows]
        for window, scale in zip(windows, scales, strict=True):
            window["scale"] = scale
        doc["uncertainty"] = windows
        drawn["uncertainty_scales"] = " ".join(f"{s:g}" for s in scales)
    if d.current_speed is not None:
        speeds = d.current_speed
        if d.current_of_surge is not None:  # a current the vehicle stems with a margin: at most that share of u_d
            speeds = Range(speeds.low, max(speeds.low, min(speeds.high, d.current_of_surge * doc["surge_speed"])))
        speed, direction = speeds.draw(rng), float(rng.uniform(0.0, 2.0 * math.pi))
        doc["current"] = {"velocity": [round(speed * math.cos(direction), 4), round(speed * math.sin(direction), 4),
                                       0.0]}
        drawn["current_speed_mps"], drawn["current_towards_deg"] = round(speed, 4), round(math.degrees(direction), 1)
    if d.obstacles is not None:
        if d.path is not None or d.obstacles.per_leg != (1, 1) or d.obstacles.shapes != (("sphere", 1.0),):
            doc["obstacles"] = _clustered_obstacles(campaign, doc, rng, drawn)
        else:  # the draws of the campaigns before issue 28, unchanged (their samples are the same)
            doc["obstacles"] = _obstacles(campaign, doc, rng, drawn)
    overrides: list[tuple[str, str, Any]] = []
    if d.range_noise is not None:
        noise = round(d.range_noise.draw(rng), 4)
        overrides.append(("sonar", "range_noise", noise))
        drawn["range_noise_m"] = noise
    if d.dropout_probability is not None:
        dropout = round(d.dropout_probability.draw(rng), 4)
        overrides.append(("sonar", "dropout_probability", dropout))
        drawn["dropout_probability"] = dropout
    if overrides:
        overrides.append(("sonar", "seed", int(rng.integers(0, 2 ** 31 - 1))))
    sample = Sample(index, doc, tuple(overrides), drawn)
    sample.parsed()  # a draw the scenario rules refuse is the campaign's error, not a failed mission
    return sample


def _path_geometry(doc: dict) -> tuple[np.ndarray, np.ndarray, list, np.ndarray, np.ndarray]:
    """The scenario's waypoints, start position, legs (pairs of waypoints), their lengths and the path length
    before each leg (from the start)."""
    waypoints = np.array(doc["waypoints"], dtype=float)
    start = np.array(doc["start"]["position"], dtype=float)
    legs = list(zip(waypoints[:-1], waypoints[1:], strict=True))
    lengths = np.array([float(np.linalg.norm(b - a)) for a, b in legs])
    before = np.concatenate(([float(np.linalg.norm(waypoints[0] - start))], lengths)).cumsum()[:-1]
    return waypoints, start, legs, lengths, before


def _obstacles(campaign: Campaign, doc: dict, rng, drawn: dict) -> list[dict]:
    """The drawn obstacles: each on a random leg at a fraction of its length, beside it by an offset; clear of
    the waypoints, the start and each other; a moving one crosses its leg, timed to stand where it was placed
    when the vehicle gets there."""
    o, moving = campaign.draws.obstacles, campaign.draws.moving
    waypoints, start, legs, lengths, before = _path_geometry(doc)
    count = int(rng.integers(o.count[0], o.count[1] + 1))
    placed: list[dict] = []
    for _ in range(count):
        for _ in range(PLACEMENT_TRIES):
            leg = int(rng.integers(0, len(legs)))
            a, b = legs[leg]
            radius = o.radius.draw(rng)
            along = o.along.draw(rng)
            beside = o.beside.draw(rng)
            horizontal = np.array([b[0] - a[0], b[1] - a[1]])
            if not np.any(horizontal):
                continue
            tangent = horizontal / np.linalg.norm(horizontal)
            normal = np.array([-tangent[1], tangent[0]])           # right of the leg (ψ clockwise from north)
            point = a + along * (b - a)
            centre = np.array([point[0] + beside * normal[0], point[1] + beside * normal[1], point[2]])
            if np.min(np.linalg.norm(waypoints - centre, axis=1)) <= radius + CLEAR_OF_WAYPOINTS:
                continue
            if np.linalg.norm(start - centre) <= radius + CLEAR_OF_START:
                continue
            apart = 2 * campaign.base.safe_distance
            if any(np.linalg.norm(np.array(p["center"]) - centre) <= radius + p["radius"] + apart for p in placed):
                continue
            obstacle = {"center": [round(float(v), 3) for v in centre], "radius": round(radius, 3)}
            if moving is not None and rng.uniform() < moving.probability:
                speed, sign = moving.speed.draw(rng), (1.0 if rng.uniform() < 0.5 else -1.0)
                arrival = (before[leg] + along * lengths[leg]) / doc["surge_speed"] + ARRIVAL_MARGIN
                velocity = sign * speed * normal
                obstacle["center"] = [round(float(centre[0] - velocity[0] * arrival), 3),
                                      round(float(centre[1] - velocity[1] * arrival), 3), round(float(centre[2]), 3)]
                obstacle["velocity"] = [round(float(velocity[0]), 4), round(float(velocity[1]), 4), 0.0]
                if np.linalg.norm(start - np.array(obstacle["center"])) <= radius + CLEAR_OF_START:
                    continue
            placed.append(obstacle)
            break
    drawn["obstacles"] = len(placed)
    drawn["moving_obstacles"] = sum("velocity" in p for p in placed)
    drawn["min_obstacle_radius_m"] = min((p["radius"] for p in placed), default=None)
    return placed


def _draw_path(campaign: Campaign, doc: dict, rng, drawn: dict) -> None:
    """A path drawn anew (draw.path): the first waypoint 10 m ahead of the start along a drawn heading; each leg of a
    drawn horizontal length, turning by a drawn angle either way from the one before, climbing or diving at a drawn
    slope while it stays in the depth band. The start and max_time follow it."""
    p = campaign.draws.path
    start = np.array(doc["start"]["position"], dtype=float)
    heading = initial = float(rng.uniform(-math.pi, math.pi))
    depth = float(np.clip(start[2], p.depth.low, p.depth.high))
    start[2] = depth
    points = [np.array([start[0] + 10.0 * math.cos(heading), start[1] + 10.0 * math.sin(heading), depth])]
    turns, slopes = [], []
    for leg in range(int(rng.integers(p.legs[0], p.legs[1] + 1))):
        if leg:
            turn = math.radians(p.turn.draw(rng)) * (1.0 if rng.uniform() < 0.5 else -1.0)
            heading += turn
            turns.append(round(math.degrees(turn), 1))
        length = p.length.draw(rng)
        slope = math.radians(p.slope.draw(rng)) * (1.0 if rng.uniform() < 0.5 else -1.0)
        rise = length * math.tan(slope)
        if not p.depth.low <= depth + rise <= p.depth.high:
            rise = -rise if p.depth.low <= depth - rise <= p.depth.high else 0.0
        depth += rise
        slopes.append(round(math.degrees(math.atan2(rise, length)), 1))
        previous = points[-1]
        points.append(np.array([previous[0] + length * math.cos(heading), previous[1] + length * math.sin(heading),
                                depth]))
    doc["waypoints"] = [[round(float(v), 3) for v in point] for point in points]
    doc["start"] = {"position": [round(float(v), 3) for v in start], "pitch": 0.0, "yaw": round(initial, 6)}
    length = sum(float(np.linalg.norm(b - a)) for a, b in zip(points[:-1], points[1:], strict=True)) + 10.0
    doc["max_time"] = round(2.5 * length / min(doc["surge_speed"], 1.0) + 120.0, 1)
    drawn["legs"], drawn["path_length_m"] = len(points) - 1, round(length, 1)
    drawn["turns_deg"] = " ".join(f"{t:g}" for t in turns)
    drawn["max_slope_deg"] = max((abs(v) for v in slopes), default=0.0)


def _shape(draw, rng) -> str:
    shares = np.array([share for _, share in draw.shapes])
    return draw.shapes[int(rng.choice(len(shares), p=shares / shares.sum()))][0]


def _bounding_radius(obstacle: dict) -> float:
    """The horizontal radius of a drawn obstacle's footprint (a box's half-diagonal)."""
    if "size" in obstacle:
        return 0.5 * math.hypot(obstacle["size"][0], obstacle["size"][1])
    return float(obstacle["radius"])


def _clustered_obstacles(campaign: Campaign, doc: dict, rng, drawn: dict) -> list[dict]:
    """The drawn obstacles of draw.obstacles with ``per_leg`` and ``shapes`` (issue 28's hard campaign): legs drawn
    in turn get 2-4 each, in a row (anywhere along the leg, from just after its turn, ``along``), beside it by
    ``beside`` -- on it, or in the corridor back from the one before -- spheres, vertical cylinders and boxes of a
    drawn size; clear of the waypoints, of the start and of each other by a passable gap (2 y_es + 2 m); a moving one
    crosses its leg, or comes down it head-on drifting across, timed to stand where it was placed when the vehicle
    gets there."""
    o, moving = campaign.draws.obstacles, campaign.draws.moving
    safe = float(doc["safe_distance"])
    waypoints, start, legs, lengths, before = _path_geometry(doc)
    total = int(rng.integers(o.count[0], o.count[1] + 1))
    placed: list[dict] = []
    kinds: dict[str, int] = {}
    order = [int(k) for k in rng.permutation(len(legs))]
    while len(placed) < total and order:
        leg = order.pop(0)
        a, b = legs[leg]
        horizontal = np.array([b[0] - a[0], b[1] - a[1]])
        if not np.any(horizontal):
            continue
        tangent = horizontal / np.linalg.norm(horizontal)
        normal = np.array([-tangent[1], tangent[0]])           # right of the leg (ψ clockwise from north)
        for _ in range(min(int(rng.integers(o.per_leg[0], o.per_leg[1] + 1)), total - len(placed))):
            for _ in range(PLACEMENT_TRIES):
                shape, size = _shape(o, rng), o.radius.draw(rng)
                along, beside = o.along.draw(rng), o.beside.draw(rng)
                point = a + along * (b - a)
                centre = np.array([point[0] + beside * normal[0], point[1] + beside * normal[1], point[2]])
                obstacle = _obstacle_of(shape, centre, size, rng)
                reach = _bounding_radius(obstacle)
                if np.min(np.linalg.norm(waypoints[:, :2] - centre[:2], axis=1)) <= reach + safe + CLEAR_OF_WAYPOINTS:
                    continue
                if np.linalg.norm(start[:2] - centre[:2]) <= reach + CLEAR_OF_START:
                    continue
                if any(np.linalg.norm(np.array(_centre(p)[:2]) - centre[:2]) <= reach + _bounding_radius(p)
                       + 2 * safe + 2.0 for p in placed):
                    continue
                if moving is not None and rng.uniform() < moving.probability:
                    speed = moving.speed.draw(rng)
                    arrival = (before[leg] + along * lengths[leg]) / doc["surge_speed"] + ARRIVAL_MARGIN
                    if rng.uniform() < moving.head_on:   # down the leg towards the vehicle, drifting across it
                        velocity = -speed * tangent + float(rng.uniform(-0.3, 0.3)) * speed * normal
                    else:                                # across the leg, from either side
                        velocity = (1.0 if rng.uniform() < 0.5 else -1.0) * speed * normal
                    moved = centre[:2] - velocity * arrival
                    if np.linalg.norm(start[:2] - moved) <= reach + CLEAR_OF_START:
                        continue
                    _move(obstacle, moved - centre[:2])
                    obstacle["velocity"] = [round(float(velocity[0]), 4), round(float(velocity[1]), 4), 0.0]
                # a moving one is not on a waypoint while the vehicle is there (it must be reachable)
                if "velocity" in obstacle and _on_a_waypoint(obstacle, waypoints, reach + safe + CLEAR_OF_WAYPOINTS,
                                                             before, lengths, doc["surge_speed"]):
                    continue
                # obstacles do not pass through each other: the gap holds over the whole mission, not at the placing
                if any(_closest_approach(obstacle, p, doc["max_time"]) <= reach + _bounding_radius(p) + 2 * safe + 2.0
                       for p in placed):
                    continue
                placed.append(obstacle)
                kinds[shape] = kinds.get(shape, 0) + 1
                break
    drawn["obstacles"] = len(placed)
    drawn["moving_obstacles"] = sum("velocity" in p for p in placed)
    drawn["obstacle_shapes"] = " ".join(f"{kind}:{n}" for kind, n in sorted(kinds.items()))
    drawn["min_obstacle_radius_m"] = min((_bounding_radius(p) for p in placed), default=None)
    return placed


def _on_a_waypoint(obstacle: dict, waypoints: np.ndarray, clear: float, before: np.ndarray, lengths: np.ndarray,
                   surge_speed: float) -> bool:
    """Whether a moving obstacle's centre comes within ``clear`` (m) of a waypoint while the vehicle is near it: from
    ARRIVAL_WINDOW s before its estimated arrival there (path length / u_d + ARRIVAL_MARGIN) to as long after."""
    centre = np.array(_centre(obstacle)[:2], dtype=float)
    velocity = np.array(obstacle["velocity"][:2], dtype=float)
    arrivals = np.concatenate((before, [before[-1] + lengths[-1]])) / surge_speed + ARRIVAL_MARGIN
    for waypoint, arrival in zip(waypoints[:, :2], arrivals, strict=True):
        for t in np.linspace(max(0.0, arrival - ARRIVAL_WINDOW), arrival + ARRIVAL_WINDOW, 9):
            if np.linalg.norm(centre + velocity * t - waypoint) <= clear:
                return True
    return False


def _closest_approach(first: dict, second: dict, horizon: float) -> float:
    """The least horizontal distance between two drawn obstacles' centres over [0, ``horizon``] s, each moving on
    at its velocity (or still)."""
    offset = np.array(_centre(first)[:2], dtype=float) - np.array(_centre(second)[:2], dtype=float)
    closing = np.array(first.get("velocity", [0.0, 0.0])[:2], dtype=float) - np.array(
        second.get("velocity", [0.0, 0.0])[:2], dtype=float)
    speed = float(closing @ closing)
    at = 0.0 if speed == 0.0 else float(np.clip(-(offset @ closing) / speed, 0.0, horizon))
    return float(np.linalg.norm(offset + closing * at))


def _obstacle_of(shape: str, centre: np.ndarray, size: float, rng) -> dict:
    """A scenario obstacle of ``shape`` standing at ``centre``: a sphere or a vertical cylinder of radius ``size``
    (the cylinder from 5-20 m above the centre's depth, never above the surface, to 5-20 m below), a box of half-
    widths 0.5-1 × ``size`` and a height of 2-6 × ``size``."""
    c = [round(float(v), 3) for v in centre]
    if shape == "cylinder":
        top = max(0.0, c[2] - float(rng.uniform(5.0, 20.0)))
        return {"shape": "cylinder", "center": c[:2], "radius": round(size, 3), "top": round(top, 3),
                "bottom": round(c[2] + float(rng.uniform(5.0, 20.0)), 3)}
    if shape == "box":
        half = rng.uniform(0.5, 1.0, 2) * size
        height = float(rng.uniform(2.0, 6.0)) * size
        return {"shape": "box", "center": c, "size": [round(2 * float(half[0]), 3), round(2 * float(half[1]), 3),
                                                       round(height, 3)]}
    return {"center": c, "radius": round(size, 3)}


def _centre(obstacle: dict) -> list[float]:
    return list(obstacle["center"])


def _move(obstacle: dict, shift: np.ndarray) -> None:
    """Its place at t = 0, ``shift`` (ξ, η) from where it is to stand."""
    centre = obstacle["center"]
    obstacle["center"] = [round(float(centre[0] + shift[0]), 3), round(float(centre[1] + shift[1]), 3), *centre[2:]]


def write_sample(sample: Sample, directory: Path, params: Path) -> Path:
    """DIR/samples/<name>.yaml: the scenario, its first line the auv-launch command that replays it."""
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{sample.name}.yaml"
    command = " ".join(replay_command(path, params, "<method>", sample.set_arguments(), sample.name))
    text = f"# {command}\n" + yaml.safe_dump(sample.scenario, sort_keys=False, default_flow_style=None)
    path.write_text(text, encoding="utf-8")
    return path


def replay_command(path: Path, params: Path, method: str, sets: list[str], name: str) -> list[str]:
    """auv-launch through the node graph: the sample file ``path`` (its name ``name``) with one method and the
    sample's ``--set`` arguments."""
    return ["auv-launch", "--scenario", str(path), "--params", str(params), "--method", method, *sets,
            "--bag", f"{name}-{method}.mcap"]

