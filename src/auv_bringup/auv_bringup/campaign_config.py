"""The campaign file of ``auv-campaign`` (docs/design.md §15): loading and validation.

A campaign names a base scenario, the methods, how many samples to draw from which distributions, and a
seed. Every problem is one line naming the file and the key (CampaignError, exit 2), before anything runs.

    name: default
    base: scenarios/paper.yaml        # relative to this file
    methods: [los_pid, los_smc, mpc_smc]
    samples: 50
    seed: 1
    time_limit: 600                   # wall seconds per mission; beyond it the mission is a failed sample
    draw:                             # each range [low, high] is drawn uniformly; a number is fixed
      path: {legs: [3, 5], length: [40, 90], turn: [45, 135], slope: [0, 15], depth: [10, 40]}   # optional
      obstacles: {count: [1, 3], radius: [2, 5], along: [0.3, 0.8], beside: [-2, 2],
                  per_leg: [2, 4], shapes: {sphere: 0.5, cylinder: 0.25, box: 0.25}}   # per_leg, shapes optional
      moving: {probability: 0.3, speed: [0.1, 0.5], head_on: 0.3}                     # head_on optional
      start: {offset: [0, 2], heading: [-0.3, 0.3]}
      surge_speed: [0.8, 1.2]
      uncertainty_scale: [0.8, 1.2]
      sonar: {range_noise: [0, 0.05], dropout_probability: [0, 0.2]}
      current: {speed: [0, 0.3], of_surge: 0.4}   # of_surge optional: at most this share of the sample's u_d
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from auv_bringup.scenario import Scenario, ScenarioError, _Checker, load_scenario, read_yaml_file

METHODS = ("los_pid", "los_smc", "mpc_smc")
MAX_SEED = 2 ** 31 - 1  # a campaign's seed lies within [0, MAX_SEED]
REQUIRED = ("name", "base", "methods", "samples", "seed")
OPTIONAL = ("time_limit", "draw")
DRAW_KEYS = ("path", "obstacles", "moving", "start", "surge_speed", "uncertainty_scale", "sonar", "current")
PATH_KEYS = ("legs", "length", "turn", "slope", "depth")
OBSTACLE_KEYS = ("count", "radius", "along", "beside")
OBSTACLE_OPTIONAL = ("per_leg", "shapes")
SHAPES = ("sphere", "cylinder", "box")
MOVING_KEYS = ("probability", "speed")
MOVING_OPTIONAL = ("head_on",)
START_KEYS = ("offset", "heading")
SONAR_KEYS = ("range_noise", "dropout_probability")
CURRENT_KEYS = ("speed",)
CURRENT_OPTIONAL = ("of_surge",)
MAX_SAMPLES = 100_000


class CampaignError(ValueError):
    """A campaign that cannot run; the message names the file and the key."""


@dataclass(frozen=True)
class Range:
    """A uniform draw over [low, high] (low == high: fixed)."""

    low: float
    high: float

    def draw(self, rng) -> float:
        return self.low if self.low == self.high else float(rng.uniform(self.low, self.high))


@dataclass(frozen=True)
class PathDraw:
    """A path drawn anew in every sample: legs of a drawn length, each turning by a drawn angle either way from the
    one before, climbing or diving at a drawn slope within a band of depths (the base's waypoints are replaced)."""

    legs: tuple[int, int]       # inclusive
    length: Range               # m, horizontal, of each leg
    turn: Range                 # degrees, between two legs (either way)
    slope: Range                # degrees, of each leg (up or down)
    depth: Range                # m, the band the path stays in


@dataclass(frozen=True)
class ObstacleDraw:
    count: tuple[int, int]      # inclusive, in the whole mission
    radius: Range               # m: a sphere's or a cylinder's radius, a box's half-width
    along: Range                # fraction of the leg's length where the obstacle stands
    beside: Range               # m, its centre's offset across the leg (positive: right of it)
    per_leg: tuple[int, int] = (1, 1)  # inclusive: how many a leg that has any gets (in a row)
    shapes: tuple[tuple[str, float], ...] = (("sphere", 1.0),)  # (shape, probability), the probabilities summing to 1


@dataclass(frozen=True)
class MovingDraw:
    probability: float          # that an obstacle moves
    speed: Range                # m/s, across its leg, timed to stand where it was placed when the vehicle gets there
    head_on: float = 0.0        # of the moving ones, the share that come down the leg head-on (drifting across it)


@dataclass(frozen=True)
class Draws:
    """The distributions; None: the base scenario's own value."""

    path: PathDraw | None = None
    obstacles: ObstacleDraw | None = None
    moving: MovingDraw | None = None
    start_offset: Range | None = None      # m, horizontal, in a uniformly drawn direction
    start_heading: Range | None = None     # rad, added to the base's start yaw
    surge_speed: Range | None = None       # m/s, u_d
    uncertainty_scale: Range | None = None  # 1 + ε of every uncertainty window of the base
    range_noise: Range | None = None       # m, σ of the sonar's range noise
    dropout_probability: Range | None = None
    current_speed: Range | None = None     # m/s, horizontal, in a uniformly drawn direction
    current_of_surge: float | None = None  # the current's speed at most this share of the sample's u_d


@dataclass(frozen=True)
class Campaign:
    name: str
    base_file: Path
    base: Scenario
    methods: tuple[str, ...]
    samples: int
    seed: int
    time_limit: float
    draws: Draws


class _CampaignChecker(_Checker):
    def fail(self, key: str, problem: str) -> CampaignError:
        return CampaignError(f"{self.source}: {key}: {problem}" if key else f"{self.source}: {problem}")

    def range(self, key: str, value: Any, minimum: float = -math.inf, maximum: float = math.inf) -> Range:
        """[low, high] or one number; both within [minimum, maximum], low ≤ high."""
        if isinstance(value, (list, tuple)):
            if len(value) != 2:
                raise self.fail(key, f"must be a number or a range [low, high], got {value!r}")
            low, high = (self.number(f"{key}[{i}]", v) for i, v in enumerate(value))
        else:
            low = high = self.number(key, value)
        if low > high:
            raise self.fail(key, f"low {low:g} is above high {high:g}")
        if low < minimum or high > maximum:
            raise self.fail(key, f"must lie within [{minimum:g}, {maximum:g}], got [{low:g}, {high:g}]")
        return Range(low, high)

    def integer(self, key: str, value: Any, minimum: int, maximum: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"must be an integer, got {value!r}")
        if not minimum <= value <= maximum:
            raise self.fail(key, f"must lie within [{minimum}, {maximum}], got {value}")
        return value


def parse_campaign(data: Any, source: str = "campaign", directory: Path = Path(".")) -> Campaign:
    """Validate a loaded campaign document (``directory``: where ``base`` is relative to); CampaignError names the
    first problem."""
    c = _CampaignChecker(source)
    top = c.mapping("", data, REQUIRED, OPTIONAL)
    name = top["name"]
    if not isinstance(name, str) or not name.strip() or any(ch in name for ch in "/\\\0"):
        raise c.fail("name", f"must be a non-empty string usable in a file name, got {name!r}")
    if not isinstance(top["base"], str) or not top["base"]:
        raise c.fail("base", f"must be the path of a scenario file, got {top['base']!r}")
    base_file = (directory / top["base"]).resolve()
    try:
        base = load_scenario(base_file)
    except ScenarioError as exc:
        raise c.fail("base", str(exc)) from None
    methods = c.sequence("methods", top["methods"])
    if not methods:
        raise c.fail("methods", "needs at least one method")
    for i, method in enumerate(methods):
        if method not in METHODS:
            raise c.fail(f"methods[{i}]", f"unknown method {method!r} (methods: {', '.join(METHODS)})")
    if len(set(methods)) != len(methods):
        raise c.fail("methods", "lists a method twice")
    samples = c.integer("samples", top["samples"], 1, MAX_SAMPLES)
    seed = c.integer("seed", top["seed"], 0, MAX_SEED)
    time_limit = c.number("time_limit", top.get("time_limit", 600.0), positive=True)
    return Campaign(name.strip(), base_file, base, tuple(methods), samples, seed, time_limit,
                    _draws(c, top.get("draw", {})))


def _draws(c: _CampaignChecker, raw: Any) -> Draws:
    d = c.mapping("draw", raw, (), DRAW_KEYS)
    draws: dict[str, Any] = {}
    if "path" in d:
        p = c.mapping("draw.path", d["path"], PATH_KEYS)
        draws["path"] = PathDraw(_whole(c, "draw.path.legs", p["legs"], 1, 50),
                                 c.range("draw.path.length", p["length"], 1.0, 10_000.0),
                                 c.range("draw.path.turn", p["turn"], 0.0, 180.0),
                                 c.range("draw.path.slope", p["slope"], 0.0, 45.0),
                                 c.range("draw.path.depth", p["depth"], 0.0, 10_000.0))
    if "obstacles" in d:
        o = c.mapping("draw.obstacles", d["obstacles"], OBSTACLE_KEYS, OBSTACLE_OPTIONAL)
        shapes = (("sphere", 1.0),)
        if "shapes" in o:
            given = c.mapping("draw.obstacles.shapes", o["shapes"], (), SHAPES)
            shapes = tuple((shape, c.number(f"draw.obstacles.shapes.{shape}", share, minimum=0.0))
                           for shape, share in given.items())
            if not shapes or abs(sum(share for _, share in shapes) - 1.0) > 1e-9:
                raise c.fail("draw.obstacles.shapes", f"the shares must sum to 1, got {sum(s for _, s in shapes):g}")
        draws["obstacles"] = ObstacleDraw(_whole(c, "draw.obstacles.count", o["count"], 0, 20),
                                          c.range("draw.obstacles.radius", o["radius"], 0.1, 50.0),
                                          c.range("draw.obstacles.along", o["along"], 0.0, 1.0),
                                          c.range("draw.obstacles.beside", o["beside"], -50.0, 50.0),
                                          _whole(c, "draw.obstacles.per_leg", o.get("per_leg", 1), 1, 20), shapes)
    if "moving" in d:
        if "obstacles" not in d:
            raise c.fail("draw.moving", "needs draw.obstacles (the obstacles it sets moving)")
        m = c.mapping("draw.moving", d["moving"], MOVING_KEYS, MOVING_OPTIONAL)
        probability = c.number("draw.moving.probability", m["probability"], minimum=0.0)
        if probability > 1.0:
            raise c.fail("draw.moving.probability", f"must be at most 1, got {probability:g}")
        head_on = c.number("draw.moving.head_on", m.get("head_on", 0.0), minimum=0.0)
        if head_on > 1.0:
            raise c.fail("draw.moving.head_on", f"must be at most 1, got {head_on:g}")
        draws["moving"] = MovingDraw(probability, c.range("draw.moving.speed", m["speed"], 0.0, 5.0), head_on)
    if "start" in d:
        s = c.mapping("draw.start", d["start"], (), START_KEYS)
        if "offset" in s:
            draws["start_offset"] = c.range("draw.start.offset", s["offset"], 0.0, 1000.0)
        if "heading" in s:
            draws["start_heading"] = c.range("draw.start.heading", s["heading"], -math.pi, math.pi)
    if "surge_speed" in d:
        draws["surge_speed"] = c.range("draw.surge_speed", d["surge_speed"], 0.1, 3.0)
    if "uncertainty_scale" in d:
        draws["uncertainty_scale"] = c.range("draw.uncertainty_scale", d["uncertainty_scale"], 0.1, 10.0)
    if "sonar" in d:
        s = c.mapping("draw.sonar", d["sonar"], (), SONAR_KEYS)
        if "range_noise" in s:
            draws["range_noise"] = c.range("draw.sonar.range_noise", s["range_noise"], 0.0, 10.0)
        if "dropout_probability" in s:
            draws["dropout_probability"] = c.range("draw.sonar.dropout_probability", s["dropout_probability"],
                                                   0.0, 1.0)
    if "current" in d:
        s = c.mapping("draw.current", d["current"], CURRENT_KEYS, CURRENT_OPTIONAL)
        draws["current_speed"] = c.range("draw.current.speed", s["speed"], 0.0, 5.0)
        if "of_surge" in s:
            share = c.number("draw.current.of_surge", s["of_surge"], minimum=0.0)
            if share > 1.0:
                raise c.fail("draw.current.of_surge", f"must be at most 1 (a current the vehicle can stem), "
                                                      f"got {share:g}")
            draws["current_of_surge"] = share
    return Draws(**draws)


def _whole(c: _CampaignChecker, key: str, value: Any, minimum: int, maximum: int) -> tuple[int, int]:
    """An inclusive range of whole numbers (or one)."""
    found = c.range(key, value, minimum, maximum)
    if found.low != int(found.low) or found.high != int(found.high):
        raise c.fail(key, f"must be whole numbers, got [{found.low:g}, {found.high:g}]")
    return int(found.low), int(found.high)


def load_campaign(path: str | Path) -> Campaign:
    """Read and validate a campaign file; CampaignError (one line) for anything wrong with it."""
    path = Path(path)
    return parse_campaign(read_yaml_file(path, CampaignError), path.name, path.parent)
