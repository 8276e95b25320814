"""Scenario validation (SPEC §12, issue 8 item 1): every bad file is named with its key, exit 2."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from auv_bringup.scenario import ScenarioError, load_scenario, parse_scenario
from conftest import PAPER_SCENARIO


def paper() -> dict:
    return yaml.safe_load(PAPER_SCENARIO.read_text())


def test_the_paper_scenario_is_valid():
    s = load_scenario(PAPER_SCENARIO)
    assert s.name == "paper" and len(s.waypoints) == 10 and len(s.obstacles) == 2 and len(s.uncertainty) == 2
    assert s.waypoints[1] == (10.0, 30.0, 4.0) and s.obstacles[0].radius == 5.0


def mutate(path: str, value):
    """A copy of the paper scenario with the key at ``path`` set (or deleted when value is ...)."""
    data = paper()
    keys = path.split(".")
    node = data
    for key in keys[:-1]:
        node = node[int(key)] if isinstance(node, list) else node[key]
    last = keys[-1]
    if value is ...:
        del node[last]
    elif isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return data


BAD = [
    ("missing key", mutate("waypoints", ...), "waypoints: missing"),
    ("unknown key (typo)", {**paper(), "surge_sped": 1.0}, "surge_sped: unknown key"),
    ("unknown nested key", mutate("start.heading", 0.0), "start.heading: unknown key"),
    ("wrong type", mutate("surge_speed", "fast"), "surge_speed: must be a number"),
    ("boolean for a number", mutate("max_time", True), "max_time: must be a number"),
    ("non-finite number", mutate("acceptance_radius", float("nan")), "acceptance_radius: must be finite"),
    ("infinite coordinate", mutate("waypoints.2", [1.0, float("inf"), 3.0]), "waypoints[2][1]: must be finite"),
    ("fewer than two waypoints", mutate("waypoints", [[0, 0, 0]]), "waypoints: needs at least two"),
    ("waypoint of two numbers", mutate("waypoints.3", [1, 2]), "waypoints[3]: must be a list of 3"),
    ("repeated waypoint", mutate("waypoints.4", [-50, -30, 20]), "waypoints[4]: repeats waypoints[3]"),
    ("negative radius", mutate("obstacles.1.radius", -5), "obstacles[1].radius: must be positive"),
    ("negative speed", mutate("surge_speed", -1.0), "surge_speed: must be positive"),
    ("zero acceptance radius", mutate("acceptance_radius", 0), "acceptance_radius: must be positive"),
    ("negative safe distance", mutate("safe_distance", -2), "safe_distance: must be at least 0"),
    ("acceptance radius longer than a leg", mutate("acceptance_radius", 31.0), "acceptance_radius: 31 m is not shorter"),
    ("obstacle containing the start", mutate("obstacles.0", {"center": [1, 1, 0], "radius": 5}),
     "obstacles[0]: contains the start position"),
    ("uncertainty window backwards", mutate("uncertainty.0", {"start": 100, "end": 50, "scale": 1.2}),
     "uncertainty[0].end: must be after start"),
    ("overlapping uncertainty windows", mutate("uncertainty.1", {"start": 100, "end": 300, "scale": 0.8}),
     "uncertainty[1].start: windows must be in time order"),
    ("non-positive scale", mutate("uncertainty.0.scale", 0), "uncertainty[0].scale: must be positive"),
    ("obstacles not a list", mutate("obstacles", {"center": [1, 2, 3]}), "obstacles: must be a list"),
    ("empty name", mutate("name", ""), "name: must be a non-empty string"),
    ("not a mapping", [1, 2, 3], "must be a mapping"),
]


@pytest.mark.parametrize("case, data, message", BAD, ids=[case for case, _, _ in BAD])
def test_bad_scenarios_are_rejected_naming_the_key(case, data, message):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, "bad.yaml")
    text = str(info.value)
    assert text.startswith("bad.yaml: ") and message in text and "\n" not in text


@pytest.mark.parametrize("case, data, message", BAD[:6] + BAD[14:16], ids=[c for c, _, _ in BAD[:6] + BAD[14:16]])
def test_the_launcher_exits_2_with_one_line_before_any_node_starts(tmp_path, case, data, message):
    scenario = tmp_path / "bad.yaml"
    scenario.write_text(yaml.safe_dump(data))
    result = subprocess.run([sys.executable, "-m", "auv_bringup.launch", "--scenario", str(scenario),
                             "--bag", str(tmp_path / "out.mcap")], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in result.stderr
    assert not (tmp_path / "out.d").exists()  # nothing was started


def test_broken_yaml_and_missing_files_are_one_line_errors(tmp_path):
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: paper\nwaypoints: [[1, 2, 3]\n")
    for path, message in ((broken, "not valid YAML"), (tmp_path / "absent.yaml", "cannot read")):
        result = subprocess.run([sys.executable, "-m", "auv_bringup.launch", "--scenario", str(path)],
                                capture_output=True, text=True, timeout=60)
        assert result.returncode == 2 and message in result.stderr and len(result.stderr.strip().splitlines()) == 1
