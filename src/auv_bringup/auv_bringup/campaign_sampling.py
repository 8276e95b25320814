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

from auv_bringup.campaign_config import Campaign
from auv_bringup.scenario import Scenario, obstacle_document, parse_scenario

PLACEMENT_TRIES = 200     # draws of one obstacle's place before the sample gets one obstacle fewer
CLEAR_OF_WAYPOINTS = 3.0  # m: an obstacle's surface at least this far from every waypoint (it must stay reachable)
CLEAR_OF_START = 10.0     # m: and from the start position
ARRIVAL_MARGIN = 5.0      # s: the vehicle's time to a point, estimated as path length / u_d plus this (the start-up)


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
        doc["start"]["yaw"] = round(base.start_yaw + offset, 4)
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
        speed, direction = d.current_speed.draw(rng), float(rng.uniform(0.0, 2.0 * math.pi))
        doc["current"] = {"velocity": [round(speed * math.cos(direction), 4), round(speed * math.sin(direction), 4),
                                       0.0]}
        drawn["current_speed_mps"], drawn["current_towards_deg"] = round(speed, 4), round(math.degrees(direction), 1)
    if d.obstacles is not None:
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


def _obstacles(campaign: Campaign, doc: dict, rng, drawn: dict) -> list[dict]:
    """The drawn obstacles: each on a random leg at a fraction of its length, beside it by an offset; clear of
    the waypoints, the start and each other; a moving one crosses its leg, timed to stand where it was placed
    when the vehicle gets there."""
    o, moving = campaign.draws.obstacles, campaign.draws.moving
    waypoints = np.array(doc["waypoints"], dtype=float)
    start = np.array(doc["start"]["position"], dtype=float)
    legs = list(zip(waypoints[:-1], waypoints[1:], strict=True))
    lengths = np.array([float(np.linalg.norm(b - a)) for a, b in legs])
    before = np.concatenate(([float(np.linalg.norm(waypoints[0] - start))], lengths)).cumsum()[:-1]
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

