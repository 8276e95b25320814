"""The scenario file (docs/design.md §12): loading, validation, and its translation into node parameters.

Every problem is reported as one line naming the file and the key, before any node starts.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from auv_model.world import Box, Obstacle, ObstacleWorld, Sphere, VerticalCylinder

REQUIRED = ("name", "surge_speed", "acceptance_radius", "safe_distance", "max_time", "start", "waypoints")
OPTIONAL = ("obstacles", "uncertainty", "current")
START_KEYS = ("position", "pitch", "yaw")
# each obstacle's shape and its keys (required, optional); ``shape`` may be left out for a sphere, the paper's
OBSTACLE_SHAPES = {"sphere": (("center", "radius"), ("shape", "velocity")),
                   "cylinder": (("shape", "center", "radius", "top", "bottom"), ("velocity",)),
                   "box": (("shape", "center", "size"), ("velocity",))}
MAX_OBSTACLE_SPEED = 5.0  # m/s per axis: faster than the vehicle can ever avoid, and surely a typing error
WINDOW_KEYS = ("start", "end", "scale")
CURRENT_KEYS = ("velocity",)
CURRENT_OPTIONAL = ("gauss_markov",)
GAUSS_MARKOV_KEYS = ("time_constant", "sigma")
GAUSS_MARKOV_OPTIONAL = ("seed",)
MAX_CURRENT = 5.0  # m/s per axis, the simulator's bound on the mean and on σ (SimulationSettings)


class ConfigLoader(yaml.SafeLoader):
    """PyYAML's safe loader reading numbers as YAML 1.2 and rcl do: ``1e3`` is a float, not a string."""


ConfigLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"), list("-+0123456789."))


def load_yaml(text: str) -> Any:
    """YAML text as the launcher's configuration files are read (see :class:`ConfigLoader`)."""
    return yaml.load(text, Loader=ConfigLoader)


class ScenarioError(ValueError):
    """A scenario that cannot run; the message names the file and the key."""


# An obstacle of a scenario is one of the world's shapes (auv_model.world): a Sphere, a VerticalCylinder or an
# axis-aligned Box, each at its place at t = 0 and with its constant velocity (still: 0).


@dataclass(frozen=True)
class Window:
    start: float
    end: float
    scale: float


@dataclass(frozen=True)
class Current:
    """The ocean current of a run (docs/design.md §2, §12): its mean over ground, world_ned, and an optional
    first-order Gauss-Markov deviation per axis (time_constant 0: none)."""

    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    time_constant: float = 0.0
    sigma: float = 0.0
    seed: int = 0


@dataclass(frozen=True)
class Scenario:
    name: str
    surge_speed: float
    acceptance_radius: float
    safe_distance: float
    max_time: float
    start_position: tuple[float, float, float]
    start_pitch: float
    start_yaw: float
    waypoints: tuple[tuple[float, float, float], ...]
    obstacles: tuple[Obstacle, ...]   # in the file's order: obstacle k is the file's k-th, in every tool
    uncertainty: tuple[Window, ...]
    current: Current = Current()  # still water unless the scenario has a current

    def world(self) -> ObstacleWorld:
        """The obstacles as the sonar and the simulator hold them (one world for both: docs/design.md §12)."""
        return ObstacleWorld.of(self.obstacles)


def obstacle_document(o: Obstacle) -> dict[str, Any]:
    """An obstacle as a scenario file writes it (what :func:`parse_scenario` reads back to the same obstacle)."""
    moving = {"velocity": list(o.velocity)} if any(o.velocity) else {}
    if isinstance(o, Sphere):
        return {"center": list(o.center), "radius": o.radius} | moving
    if isinstance(o, VerticalCylinder):
        return {"shape": "cylinder", "center": list(o.center), "radius": o.radius, "top": o.top,
                "bottom": o.bottom} | moving
    return {"shape": "box", "center": [(lo + up) / 2 for lo, up in zip(o.lower, o.upper, strict=True)],
            "size": [up - lo for lo, up in zip(o.lower, o.upper, strict=True)]} | moving


class _Checker:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, problem: str) -> ScenarioError:
        """``key`` is "" for the document itself (a file that is not a mapping)."""
        return ScenarioError(f"{self.source}: {key}: {problem}" if key else f"{self.source}: {problem}")

    def number(self, key: str, value: Any, minimum: float = -math.inf, positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(key, f"must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise self.fail(key, f"must be finite, got {value}")
        if positive and value <= 0.0:
            raise self.fail(key, f"must be positive, got {value:g}")
        if value < minimum:
            raise self.fail(key, f"must be at least {minimum:g}, got {value:g}")
        return value

    def point(self, key: str, value: Any, names: str = "ξ, η, ζ") -> tuple[float, ...]:
        count = len(names.split(", "))
        if not isinstance(value, (list, tuple)) or len(value) != count:
            raise self.fail(key, f"must be a list of {count} numbers [{names}], got {value!r}")
        return tuple(self.number(f"{key}[{i}]", v) for i, v in enumerate(value))

    def mapping(self, key: str, value: Any, required: tuple[str, ...], optional: tuple[str, ...] = ()) -> dict:
        if not isinstance(value, dict):
            raise self.fail(key, f"must be a mapping, got {value!r}")
        unknown = [k for k in value if k not in required + optional]
        if unknown:
            raise self.fail(f"{key}.{unknown[0]}" if key else str(unknown[0]),
                            f"unknown key (expected {', '.join(required + optional)})")
        missing = [k for k in required if k not in value]
        if missing:
            raise self.fail(f"{key}.{missing[0]}" if key else missing[0], "missing")
        return value

    def sequence(self, key: str, value: Any) -> list:
        if not isinstance(value, list):
            raise self.fail(key, f"must be a list, got {value!r}")
        return value


def parse_scenario(data: Any, source: str = "scenario") -> Scenario:
    """Validate a loaded scenario document; ScenarioError names the first problem."""
    c = _Checker(source)
    top = c.mapping("", data, REQUIRED, OPTIONAL)
    name = top["name"]
    if not isinstance(name, str) or not name.strip() or any(ch in name for ch in "/\\\0"):
        raise c.fail("name", f"must be a non-empty string usable in a file name, got {name!r}")
    surge = c.number("surge_speed", top["surge_speed"], positive=True)
    radius = c.number("acceptance_radius", top["acceptance_radius"], positive=True)
    safe = c.number("safe_distance", top["safe_distance"], minimum=0.0)
    max_time = c.number("max_time", top["max_time"], positive=True)
    start = c.mapping("start", top["start"], START_KEYS)
    position = c.point("start.position", start["position"])
    pitch = c.number("start.pitch", start["pitch"])
    yaw = c.number("start.yaw", start["yaw"])
    if abs(pitch) >= 1.4:
        raise c.fail("start.pitch", f"must lie within ±1.4 rad, got {pitch:g}")

    raw_waypoints = c.sequence("waypoints", top["waypoints"])
    if len(raw_waypoints) < 2:
        raise c.fail("waypoints", f"needs at least two waypoints, got {len(raw_waypoints)}")
    waypoints = tuple(c.point(f"waypoints[{i}]", p) for i, p in enumerate(raw_waypoints))
    for i, (a, b) in enumerate(itertools.pairwise(waypoints)):
        length = math.dist(a, b)
        if length == 0.0:
            raise c.fail(f"waypoints[{i + 1}]", f"repeats waypoints[{i}]: a leg of zero length")
        if radius >= length:
            raise c.fail("acceptance_radius", f"{radius:g} m is not shorter than leg {i + 1} "
                                              f"(waypoints[{i}] → waypoints[{i + 1}], {length:.2f} m)")

    if position[2] < 0.0:
        raise c.fail("start.position[2]", f"a depth above the surface ({position[2]:g} m; ζ is positive down)")
    for i, p in enumerate(waypoints):
        if p[2] < 0.0:
            raise c.fail(f"waypoints[{i}][2]", f"a depth above the surface ({p[2]:g} m; ζ is positive down)")

    obstacles = [_obstacle(c, f"obstacles[{i}]", raw, position, pitch, yaw, safe)
                 for i, raw in enumerate(c.sequence("obstacles", top.get("obstacles", [])))]

    windows = []
    for i, raw in enumerate(c.sequence("uncertainty", top.get("uncertainty", []))):
        w = c.mapping(f"uncertainty[{i}]", raw, WINDOW_KEYS)
        window = Window(c.number(f"uncertainty[{i}].start", w["start"], minimum=0.0),
                        c.number(f"uncertainty[{i}].end", w["end"], minimum=0.0),
                        c.number(f"uncertainty[{i}].scale", w["scale"], positive=True))
        if window.end <= window.start:
            raise c.fail(f"uncertainty[{i}].end", f"must be after start ({window.start:g} s), got {window.end:g}")
        if windows and window.start < windows[-1].end:
            raise c.fail(f"uncertainty[{i}].start", "windows must be in time order and must not overlap")
        windows.append(window)

    return Scenario(name.strip(), surge, radius, safe, max_time, position, pitch, yaw, waypoints,
                    tuple(obstacles), tuple(windows), _current(c, top.get("current")))


def _obstacle(c: _Checker, key: str, raw: Any, position: tuple[float, ...], pitch: float, yaw: float,
              safe_distance: float) -> Obstacle:
    """One obstacle of the scenario (OBSTACLE_SHAPES), checked: its shape's keys and sizes, its velocity, and its
    place against the vehicle at the start (not containing it, not overlapping the hull, not within the safe
    distance of it: no avoidance could keep that, and a run that starts there is a scenario error)."""
    shape = raw.get("shape", "sphere") if isinstance(raw, dict) else None
    if isinstance(raw, dict) and shape not in OBSTACLE_SHAPES:
        raise c.fail(f"{key}.shape", f"must be one of {', '.join(OBSTACLE_SHAPES)}, got {shape!r}")
    required, optional = OBSTACLE_SHAPES[shape or "sphere"]
    o = c.mapping(key, raw, required, optional)
    velocity = _obstacle_velocity(c, f"{key}.velocity", o.get("velocity"))
    try:
        if shape == "cylinder":
            axis = c.point(f"{key}.center", o["center"], "ξ, η")
            top = c.number(f"{key}.top", o["top"])
            bottom = c.number(f"{key}.bottom", o["bottom"])
            if not top < bottom:
                raise c.fail(f"{key}.bottom", f"must be deeper than top ({top:g} m), got {bottom:g}")
            obstacle: Obstacle = VerticalCylinder(axis, c.number(f"{key}.radius", o["radius"], positive=True), top,
                                                  bottom, velocity)
        elif shape == "box":
            centre = c.point(f"{key}.center", o["center"])
            size = c.point(f"{key}.size", o["size"], "along ξ, along η, along ζ")
            for i, extent in enumerate(size):
                if extent <= 0.0:
                    raise c.fail(f"{key}.size[{i}]", f"must be positive, got {extent:g}")
            obstacle = Box(tuple(m - e / 2 for m, e in zip(centre, size, strict=True)),
                           tuple(m + e / 2 for m, e in zip(centre, size, strict=True)), velocity)
        else:
            obstacle = Sphere(c.point(f"{key}.center", o["center"]),
                              c.number(f"{key}.radius", o["radius"], positive=True), velocity)
    except ValueError as exc:  # the world's own checks (every one is made above: a safety net)
        if isinstance(exc, ScenarioError):
            raise
        raise c.fail(key, str(exc)) from None
    world = ObstacleWorld.of([obstacle])
    if world.distance_to_surface(position) <= 0.0:
        raise c.fail(key, "contains the start position")
    clearance = _hull_clearance_at_start(world, position, pitch, yaw)
    if clearance <= 0.0:
        raise c.fail(key, "overlaps the vehicle's hull at the start")
    if clearance < safe_distance:
        raise c.fail(key, f"is {clearance:.2f} m from the vehicle's hull at the start, inside the safe distance "
                          f"({safe_distance:g} m): no avoidance can keep it; start farther away")
    return obstacle


def _obstacle_velocity(c: _Checker, key: str, raw: Any) -> tuple[float, float, float]:
    """An obstacle's ``velocity``: 3 numbers (m/s, world_ned), each within ±MAX_OBSTACLE_SPEED; absent: still."""
    if raw is None:
        return (0.0, 0.0, 0.0)
    velocity = c.point(key, raw)
    for i, value in enumerate(velocity):
        if abs(value) > MAX_OBSTACLE_SPEED:
            raise c.fail(f"{key}[{i}]", f"must lie within ±{MAX_OBSTACLE_SPEED:g} m/s, got {value:g}")
    return velocity


def _hull_clearance_at_start(world: ObstacleWorld, position: tuple[float, ...], pitch: float, yaw: float) -> float:
    """The default hull's clearance (m) to the world at t = 0 (the REMUS 100 capsule of auv_model.hull)."""
    from auv_model.hull import hull_clearance

    return hull_clearance(world, position, pitch, yaw)


def _current(c: _Checker, raw: Any) -> Current:
    """The scenario's ``current``: velocity [3] m/s (each within ±MAX_CURRENT); gauss_markov: time_constant > 0 s,
    sigma ≥ 0 m/s (≤ MAX_CURRENT), seed an integer ≥ 0 (default 0)."""
    if raw is None:
        return Current()
    m = c.mapping("current", raw, CURRENT_KEYS, CURRENT_OPTIONAL)
    velocity = c.point("current.velocity", m["velocity"])
    for i, value in enumerate(velocity):
        if abs(value) > MAX_CURRENT:
            raise c.fail(f"current.velocity[{i}]", f"must lie within ±{MAX_CURRENT:g} m/s, got {value:g}")
    if "gauss_markov" not in m:
        return Current(velocity)
    g = c.mapping("current.gauss_markov", m["gauss_markov"], GAUSS_MARKOV_KEYS, GAUSS_MARKOV_OPTIONAL)
    time_constant = c.number("current.gauss_markov.time_constant", g["time_constant"], positive=True)
    sigma = c.number("current.gauss_markov.sigma", g["sigma"], minimum=0.0)
    if sigma > MAX_CURRENT:
        raise c.fail("current.gauss_markov.sigma", f"must be at most {MAX_CURRENT:g} m/s, got {sigma:g}")
    seed = g.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2 ** 31:
        raise c.fail("current.gauss_markov.seed", f"must be an integer in [0, 2³¹), got {seed!r}")
    return Current(velocity, time_constant, sigma, seed)


def read_yaml_file(path: str | Path, error: type[ValueError] = ScenarioError) -> Any:
    """A YAML file as the launcher's configuration files are read; ``error`` (one line: the file, the line) if it
    cannot be read or is not YAML."""
    source = Path(path).name
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror}") from None
    try:
        return load_yaml(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        raise error(f"{source}{where}: not valid YAML: {getattr(exc, 'problem', None) or exc}") from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; ScenarioError (one line) for anything wrong with it."""
    return parse_scenario(read_yaml_file(path), Path(path).name)
