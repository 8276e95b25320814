"""Scenario validation (docs/design.md §12, issue 8 item 1): every bad file is named with its key, exit 2."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
import yaml

from auv_bringup.scenario import ScenarioError, load_scenario, parse_scenario

from conftest import PAPER_SCENARIO, PARAMS_FILE, launch_in_process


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
    ("acceptance radius longer than a leg", mutate("acceptance_radius", 31.0),
     "acceptance_radius: 31 m is not shorter"),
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
    assert text.startswith("bad.yaml: ") and message in text and "\n" not in text and ": :" not in text


@pytest.mark.parametrize("case, data, message", BAD, ids=[case for case, _, _ in BAD])
def test_the_launcher_exits_2_with_one_line_before_any_node_starts(tmp_path, case, data, message):
    scenario = tmp_path / "bad.yaml"
    scenario.write_text(yaml.safe_dump(data))
    result = subprocess.run([sys.executable, "-m", "auv_bringup.launch", "--scenario", str(scenario),
                             "--bag", str(tmp_path / "out.mcap")], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "bad.yaml" in lines[0] and "Traceback" not in result.stderr
    assert not (tmp_path / "out.d").exists()  # nothing was started


def test_broken_yaml_and_missing_files_are_one_line_errors(tmp_path):
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: paper\nwaypoints: [[1, 2, 3]\n")
    for path, message in ((broken, "not valid YAML"), (tmp_path / "absent.yaml", "cannot read")):
        result = subprocess.run([sys.executable, "-m", "auv_bringup.launch", "--scenario", str(path)],
                                capture_output=True, text=True, timeout=60)
        assert result.returncode == 2 and message in result.stderr and len(result.stderr.strip().splitlines()) == 1


# -- the params file and --set, through the launcher ----------------------------------------------------------
# The MPC's box is symmetric, −u_max ≤ u ≤ u_max (mpc.py, MpcSettings.input_bound): "u_min > u_max" is a
# non-positive max_pitch_rate or max_yaw_rate.

def params_with(node: str, dotted: str, value) -> dict:
    """config/params.yaml with one parameter of ``node`` set."""
    data = yaml.safe_load(PARAMS_FILE.read_text())
    *parents, leaf = dotted.split(".")
    tree = data[node]["ros__parameters"]
    for key in parents:
        tree = tree[key]
    tree[leaf] = value
    return data


# (case, "file" or "--set", node, parameter, value, what the line must name)
BAD_PARAMS = [
    ("zero prediction horizon", "file", "guidance", "mpc.prediction_horizon", 0, "mpc.prediction_horizon"),
    ("negative prediction horizon", "--set", "guidance", "mpc.prediction_horizon", -3, "mpc.prediction_horizon"),
    ("zero control horizon", "--set", "guidance", "mpc.control_horizon", 0, "mpc.control_horizon"),
    ("Nc > Np", "file", "guidance", "mpc.control_horizon", 12, "control_horizon"),
    ("Nc > Np via --set", "--set", "guidance", "mpc.control_horizon", 12, "control_horizon"),
    ("u_min > u_max (negative pitch-rate bound)", "file", "guidance", "mpc.max_pitch_rate", -0.15,
     "mpc.max_pitch_rate"),
    ("empty box (zero yaw-rate bound)", "--set", "guidance", "mpc.max_yaw_rate", 0.0, "mpc.max_yaw_rate"),
    ("unknown key (typo)", "file", "guidance", "mpc.prediction_horzion", 8, "mpc.prediction_horzion"),
    ("wrong type", "--set", "guidance", "mpc.prediction_horizon", 8.0, "mpc.prediction_horizon"),
    ("non-finite number", "file", "guidance", "mpc.pitch_lag", float("nan"), "mpc.pitch_lag"),
    ("simulator: negative step", "file", "simulator", "step_period", -0.02, "step_period"),
    ("simulator: integration step not dividing the step", "--set", "simulator", "integration_step", 0.015,
     "integration_step"),
    ("controller: unknown gain (typo)", "--set", "controller", "smc.lambda1_decy", 1.0, "smc.lambda1_decy"),
    ("controller: wrong length", "file", "controller", "smc.lambda1_decay", [1.0, 1.0], "lambda1_decay"),
    ("sonar: wrong type", "file", "sonar", "beams", "sixty-one", "beams"),
    ("sonar: negative field of view", "--set", "sonar", "field_of_view", -1.0, "field_of_view"),
    ("recorder: unknown topic", "--set", "recorder", "topics", ["/auv/nope"], "topics"),
    ("controller: guidance period not a multiple of its period (a node-level check)", "--set", "controller",
     "period", 0.03, "guidance_period"),
]


def launch(tmp_path, domain_id: int, *options: str) -> subprocess.CompletedProcess:
    """auv-launch on the paper scenario, in this process (every case here is refused before the start);
    --max-time 0.1: a check that is missing ends the run, not the test."""
    return launch_in_process("--scenario", str(PAPER_SCENARIO), "--bag", str(tmp_path / "out.mcap"),
                             "--max-time", "0.1", *options, env={"ROS_DOMAIN_ID": str(domain_id)})


def bad_params_options(tmp_path, how: str, node: str, name: str, value) -> list[str]:
    if how == "file":
        params = tmp_path / "bad-params.yaml"
        data = params_with(node, name, value) if node in yaml.safe_load(PARAMS_FILE.read_text()) else \
            {**yaml.safe_load(PARAMS_FILE.read_text()), node: {"ros__parameters": {name: value}}}
        params.write_text(yaml.safe_dump(data, sort_keys=False))
        return ["--params", str(params)]
    text = yaml.safe_dump(value, default_flow_style=True).splitlines()[0]
    return ["--params", str(PARAMS_FILE), "--set", f"{node}.{name}={text}"]


@pytest.mark.parametrize("case, how, node, name, value, key", BAD_PARAMS, ids=[case for case, *_ in BAD_PARAMS])
def test_the_launcher_rejects_bad_params_before_any_node_starts_in_one_line_naming_the_file_and_key(
        tmp_path, domain_id, case, how, node, name, value, key):
    result = launch(tmp_path, domain_id, *bad_params_options(tmp_path, how, node, name, value))
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("auv-launch: ") and f"'{key}'" in lines[0], lines
    assert ("bad-params.yaml" if how == "file" else f"--set {node}.{name}") in lines[0], lines[0]
    assert "Traceback" not in result.stderr + result.stdout
    assert not (tmp_path / "out.d").exists() and not (tmp_path / "out.mcap").exists()  # nothing was started


def test_the_launcher_names_the_flag_a_bad_value_came_from(tmp_path, domain_id):
    result = launch(tmp_path, domain_id, "--realtime", "2000")
    assert result.returncode == 2 and result.stderr.startswith("auv-launch: --realtime: node 'simulator'"), \
        result.stderr
    result = launch(tmp_path, domain_id, "--stall-timeout", "1")
    assert result.returncode == 2 and "--stall-timeout" in result.stderr and len(result.stderr.splitlines()) == 1


MALFORMED_PARAMS = [
    ("node section not a mapping", "guidance: 5\n", "guidance"),
    ("ros__parameters misspelt", "guidance:\n  ros__paramters:\n    period: 0.1\n", "ros__paramters"),
    ("ros__parameters not a mapping", "guidance:\n  ros__parameters: [1, 2]\n", "ros__parameters"),
]


@pytest.mark.parametrize("case, content, key", MALFORMED_PARAMS, ids=[case for case, _, _ in MALFORMED_PARAMS])
def test_a_params_file_that_is_not_in_the_ros2_format_is_rejected(tmp_path, domain_id, case, content, key):
    params = tmp_path / "bad-params.yaml"
    params.write_text(content)
    result = launch(tmp_path, domain_id, "--params", str(params))
    lines = result.stderr.strip().splitlines()
    assert "Traceback" not in result.stderr
    assert result.returncode == 2 and len(lines) == 1 and "bad-params.yaml" in lines[0] and key in lines[0], lines
    assert not (tmp_path / "out.d").exists()


def test_set_below_a_scalar_parameter_is_a_one_line_error(tmp_path, domain_id):
    result = launch(tmp_path, domain_id, "--set", "guidance.period.x=1")
    lines = result.stderr.strip().splitlines()
    assert "Traceback" not in result.stderr
    assert result.returncode == 2 and len(lines) == 1 and "guidance.period.x" in lines[0], lines


WITH_CURRENT = {"velocity": [0.2, -0.15, 0.0], "gauss_markov": {"time_constant": 120.0, "sigma": 0.03, "seed": 7}}
# the scenario's current (issue 17); in-process only: the launcher reports every ScenarioError the same way (above)
CURRENT_BAD = [
    ("current not a mapping", [0.2, 0.0, 0.0], "current: must be a mapping"),
    ("current without velocity", {"gauss_markov": WITH_CURRENT["gauss_markov"]}, "current.velocity: missing"),
    ("current velocity of two numbers", {"velocity": [0.2, 0.1]}, "current.velocity: must be a list of 3"),
    ("non-finite current", {"velocity": [0.2, float("nan"), 0.0]}, "current.velocity[1]: must be finite"),
    ("current beyond 5 m/s", {"velocity": [0.2, 0.0, -7.0]}, "current.velocity[2]: must lie within ±5 m/s"),
    ("unknown current key", {"velocity": [0.2, 0.0, 0.0], "direction": 30}, "current.direction: unknown key"),
    ("negative time constant", {"velocity": [0.2, 0.0, 0.0], "gauss_markov": {"time_constant": -1.0, "sigma": 0.03}},
     "current.gauss_markov.time_constant: must be positive"),
    ("negative sigma", {"velocity": [0.2, 0.0, 0.0], "gauss_markov": {"time_constant": 60.0, "sigma": -0.1}},
     "current.gauss_markov.sigma: must be at least 0"),
    ("fractional seed", {"velocity": [0.2, 0.0, 0.0], "gauss_markov": {"time_constant": 60.0, "sigma": 0.1,
                                                                        "seed": 1.5}},
     "current.gauss_markov.seed: must be an integer"),
    ("seed beyond an int32", {"velocity": [0.2, 0.0, 0.0], "gauss_markov": {"time_constant": 60.0, "sigma": 0.1,
                                                                             "seed": 2 ** 40}},
     "current.gauss_markov.seed: must be an integer in [0, 2³¹)"),
]


@pytest.mark.parametrize("case, current, message", CURRENT_BAD, ids=[case for case, _, _ in CURRENT_BAD])
def test_a_bad_current_is_rejected_naming_the_key(case, current, message):
    with pytest.raises(ScenarioError, match=re.escape(message)):
        parse_scenario({**paper(), "current": current}, "paper.yaml")


def test_a_scenario_s_current_reaches_the_simulator_and_no_current_is_still_water():
    from auv_bringup.direct import node_settings

    def simulation(data):
        settings = node_settings(parse_scenario(data, "paper.yaml"), "mpc_smc", PARAMS_FILE)["simulator"]
        return next(group for group in settings if type(group).__name__ == "SimulationSettings")

    flowing = simulation({**paper(), "current": WITH_CURRENT})
    assert (flowing.current_velocity, flowing.current_time_constant, flowing.current_sigma, flowing.current_seed) \
        == ([0.2, -0.15, 0.0], 120.0, 0.03, 7)
    still = simulation(paper())
    assert still.current_velocity == [0.0, 0.0, 0.0] and still.current_sigma == 0.0


MOVING = {"center": [72.0, -40.0, 28.0], "radius": 5.0, "velocity": [0.0, 0.5, 0.0]}
# a moving obstacle (issue 17): its centre at t = 0 and a constant velocity, checked like every other key
MOVING_BAD = [
    ("velocity of two numbers", {**MOVING, "velocity": [0.5, 0.0]}, "obstacles[0].velocity: must be a list of 3"),
    ("velocity not a list", {**MOVING, "velocity": 0.5}, "obstacles[0].velocity: must be a list of 3"),
    ("non-finite velocity", {**MOVING, "velocity": [0.0, float("inf"), 0.0]},
     "obstacles[0].velocity[1]: must be finite"),
    ("velocity beyond 5 m/s", {**MOVING, "velocity": [0.0, -6.0, 0.0]}, "obstacles[0].velocity[1]: must lie within"),
    ("velocity as text", {**MOVING, "velocity": ["fast", 0.0, 0.0]}, "obstacles[0].velocity[0]: must be a number"),
    ("unknown obstacle key", {**MOVING, "heading": 90}, "obstacles[0].heading: unknown key"),
    # the vehicle starts at the origin heading north; its nose is 0.61 m ahead of the origin, and the
    # obstacle's surface is 0.5 m ahead: it does not contain the start position, but it overlaps the hull
    ("moving obstacle starting inside the vehicle", {**MOVING, "center": [1.5, 0.0, 0.0], "radius": 1.0},
     "obstacles[0]: overlaps the vehicle's hull at the start"),
]


@pytest.mark.parametrize("case, obstacle, message", MOVING_BAD, ids=[case for case, _, _ in MOVING_BAD])
def test_a_bad_moving_obstacle_is_rejected_naming_the_key(case, obstacle, message):
    with pytest.raises(ScenarioError, match=re.escape(message)):
        parse_scenario({**paper(), "obstacles": [obstacle]}, "paper.yaml")


def test_a_moving_obstacle_reaches_the_sonar_and_the_simulator_and_still_ones_list_no_velocities():
    from auv_bringup.direct import node_settings
    from auv_model.world import WorldParameters

    def worlds(data):
        settings = node_settings(parse_scenario(data, "paper.yaml"), "los_smc", PARAMS_FILE)
        return [next(group for group in settings[node] if isinstance(group, WorldParameters))
                for node in ("sonar", "simulator")]

    for world in worlds({**paper(), "obstacles": [MOVING, {"center": [136, 0, 28], "radius": 5}]}):
        assert world.sphere_velocities == [0.0, 0.5, 0.0, 0.0, 0.0, 0.0]
        assert world.world().moving and world.world().at(10.0).spheres[0].center == (72.0, -35.0, 28.0)
    for world in worlds(paper()):  # the paper's scenario: the parameters it always gave the nodes
        assert world.sphere_velocities == [] and not world.world().moving


# -- every shape of obstacle, one world (issue 27) --------------------------------------------------------------
BOX = {"shape": "box", "center": [72.0, 20.0, 28.0], "size": [4.0, 6.0, 8.0]}
CYLINDER = {"shape": "cylinder", "center": [40.0, -10.0], "radius": 2.0, "top": 0.0, "bottom": 60.0}
SHAPES_BAD = [
    ("unknown shape", {**BOX, "shape": "cone"}, "obstacles[0].shape: must be one of sphere, cylinder, box"),
    ("cylinder without a top", {k: v for k, v in CYLINDER.items() if k != "top"}, "obstacles[0].top: missing"),
    ("cylinder axis of three numbers", {**CYLINDER, "center": [40.0, -10.0, 5.0]},
     "obstacles[0].center: must be a list of 2 numbers [ξ, η]"),
    ("cylinder bottom above its top", {**CYLINDER, "top": 30.0, "bottom": 20.0},
     "obstacles[0].bottom: must be deeper than top (30 m), got 20"),
    ("cylinder of zero radius", {**CYLINDER, "radius": 0.0}, "obstacles[0].radius: must be positive"),
    ("box without a size", {k: v for k, v in BOX.items() if k != "size"}, "obstacles[0].size: missing"),
    ("box flat along ζ", {**BOX, "size": [4.0, 6.0, 0.0]}, "obstacles[0].size[2]: must be positive"),
    ("box with a radius", {**BOX, "radius": 3.0}, "obstacles[0].radius: unknown key"),
    ("sphere with a top", {"center": [72.0, 0.0, 28.0], "radius": 5.0, "top": 0.0}, "obstacles[0].top: unknown key"),
    ("box containing the start", {**BOX, "center": [0.0, 0.0, 0.0]}, "obstacles[0]: contains the start position"),
    ("cylinder across the hull", {**CYLINDER, "center": [0.3, 0.5], "radius": 0.45},
     "obstacles[0]: overlaps the vehicle's hull at the start"),
    # the nose is 0.611 m ahead of the origin, the capsule's end centre 0.5155 m (radius 0.0955 m): this sphere's
    # surface is 0.80 m ahead of the nose, where a vehicle starting from rest cannot turn away
    ("sphere 0.8 m ahead of the nose", {"center": [2.411, 0.0, 0.0], "radius": 1.0},
     "obstacles[0]: is 0.80 m from the vehicle's hull at the start, inside the safe distance (2 m)"),
    ("moving box within the safe distance", {**BOX, "center": [3.0, 0.0, 0.0], "size": [2.0, 2.0, 2.0],
                                             "velocity": [0.5, 0.0, 0.0]}, "inside the safe distance"),
]


@pytest.mark.parametrize("case, obstacle, message", SHAPES_BAD, ids=[case for case, _, _ in SHAPES_BAD])
def test_a_bad_cylinder_or_box_is_rejected_naming_the_key(case, obstacle, message):
    with pytest.raises(ScenarioError, match=re.escape(message)):
        parse_scenario({**paper(), "obstacles": [obstacle]}, "paper.yaml")


@pytest.mark.parametrize("case, key, value, message", [
    ("start above the surface", "start", {"position": [0.0, 0.0, -1.0], "pitch": 0.0, "yaw": 0.0},
     "start.position[2]: a depth above the surface (-1 m"),
    ("waypoint above the surface", "waypoints.3", [-50, -30, -0.5], "waypoints[3][2]: a depth above the surface"),
])
def test_a_place_above_the_water_is_rejected(case, key, value, message):
    with pytest.raises(ScenarioError, match=re.escape(message)):
        parse_scenario(mutate(key, value), "paper.yaml")


def test_obstacles_are_numbered_in_the_file_s_order_by_every_tool_and_reach_both_nodes_as_one_world():
    """The file lists a box, a sphere, a cylinder, a sphere: obstacle 1 is the box in every tool -- the world's
    answers per obstacle, the nodes' parameters, the simulator's contact line, /auv/obstacles and the report's
    world read back from it -- and the sonar and the simulator get the same world (the same digest), written
    back to a scenario file as it was read. Numbered kind by kind before, the box was "obstacle 4" where the user
    had written it first."""
    import numpy as np

    from auv_bringup.direct import node_settings
    from auv_bringup.report_data import _obstacles_from_markers
    from auv_bringup.report_metrics import obstacle_world
    from auv_bringup.scenario import obstacle_document
    from auv_common.messages import obstacle_markers
    from auv_model.world import Box, Sphere, VerticalCylinder, WorldParameters
    from auv_sim.contact import ContactMonitor

    second = {"center": [136.0, 0.0, 28.0], "radius": 5.0}
    data = {**paper(), "obstacles": [BOX, paper()["obstacles"][0], CYLINDER, second]}
    scenario = parse_scenario(data, "mixed.yaml")
    assert [type(o) for o in scenario.obstacles] == [Box, Sphere, VerticalCylinder, Sphere]
    assert scenario.obstacles[3].center == (136.0, 0.0, 28.0)
    box = scenario.obstacles[0]
    assert box.lower == (70.0, 17.0, 24.0) and box.upper == (74.0, 23.0, 32.0)
    assert parse_scenario({**data, "obstacles": [obstacle_document(o) for o in scenario.obstacles]},
                          "again.yaml") == scenario
    settings = node_settings(scenario, "los_smc", PARAMS_FILE)
    parameters = [next(group for group in settings[node] if isinstance(group, WorldParameters))
                  for node in ("sonar", "simulator")]
    assert parameters[0].obstacle_numbers == [2, 4, 3, 1]  # the spheres', the cylinder's, the box's
    worlds = [group.world() for group in parameters]
    assert worlds[0] == worlds[1] == scenario.world() and worlds[0].digest() == worlds[1].digest()
    world = worlds[0]
    assert world.obstacles() == scenario.obstacles
    assert [kind for kind, _, _ in world.outlines()] == ["cube", "sphere", "cylinder", "sphere"]
    inside_box, inside_second = (72.0, 20.0, 28.0), (136.0, 0.0, 28.0)
    distances = world.surface_distances([inside_box, inside_second])
    assert distances[0, 0] < 0.0 < distances[0, 1:].min() and distances[1, 3] < 0.0 < distances[1, :3].min()
    monitor = ContactMonitor(world)
    state = np.zeros(12)
    state[:3] = inside_box
    assert [contact.obstacle for contact in monitor.check(state, 0)] == [1]
    assert "collision with obstacle 1 " in monitor.contacts[0].describe()
    recorded = obstacle_world(_obstacles_from_markers(obstacle_markers(world)))
    assert recorded.outlines() == world.outlines() and recorded.numbers == world.numbers
    np.testing.assert_allclose(recorded.surface_distances([inside_box]), distances[:1], atol=1e-9)
    assert world.digest() != parse_scenario(paper(), "paper.yaml").world().digest()
    # a world listed kind by kind is numbered so and digests as a world always did
    kind_by_kind = parse_scenario({**data, "obstacles": [second, CYLINDER, BOX]}, "kinds.yaml").world()
    assert kind_by_kind.numbers == () and WorldParameters.from_world(kind_by_kind).obstacle_numbers == []


@pytest.mark.parametrize("numbers, named", [([1, 1, 2], "each once"), ([1, 2], "1 to 3"), ([0, 1, 2], "1 to 3")])
def test_obstacle_numbers_that_are_not_one_of_each_are_refused_naming_the_parameter(numbers, named):
    from auv_model.world import WorldParameters

    world = parse_scenario({**paper(), "obstacles": [BOX, paper()["obstacles"][0], CYLINDER]}, "m.yaml").world()
    given = WorldParameters.from_world(world)
    with pytest.raises(ValueError, match=f"'obstacle_numbers': .*{named}"):
        WorldParameters(**{**given.__dict__, "obstacle_numbers": numbers}).world()


@pytest.mark.parametrize("sets, named", [
    (["sonar.box_lower_corners=[70.0, 17.0, 24.0]", "sonar.box_upper_corners=[74.0, 23.0, 32.0]"],
     "sonar.box_lower_corners"),
    (["simulator.sphere_radii=[5.0, 4.0]"], "simulator.sphere_radii"),
])
def test_a_world_given_to_one_node_only_is_refused_before_the_start(tmp_path, sets, named):
    """A box given to the sonar only (or a sphere the simulator holds smaller) would have the vehicle meet an
    obstacle it never saw, or avoid one it cannot hit; before, auv-launch said "mission complete" while
    auv-report said COLLISION. Refused in one line naming where the values came from; the same --set on both
    nodes runs."""
    args = ["--scenario", str(PAPER_SCENARIO), "--params", str(PARAMS_FILE), "--bag", str(tmp_path / "w.mcap"),
            "--runtime", "direct", "--max-time", "0.1"]
    result = launch_in_process(*args, *[item for text in sets for item in ("--set", text)])
    assert result.returncode == 2, result.stderr
    line = result.stderr.strip()
    assert "\n" not in line and f"--set {named}" in line and "are not the simulator's" in line, line
    assert "digest" in line and "Give every obstacle in the scenario" in line, line
    both = [item for text in sets for node in ("sonar", "simulator")
            for item in ("--set", f"{node}.{text.split('.', 1)[1]}")]
    assert launch_in_process(*args, *both).returncode == 0
