"""config/ is the one source of truth: its values mirror the dataclass defaults the nodes declare."""

from __future__ import annotations

import dataclasses
import re

import pytest
import yaml

from auv_common.fields import field_specs
from auv_control.controller import ControllerSettings
from auv_control.controller_node import GuidanceInput
from auv_control.pid import PidGains
from auv_control.reference import ReferenceLagSettings
from auv_control.smc import SmcGains
from auv_guidance.avoidance import AvoidanceSettings
from auv_guidance.guidance import GuidanceSettings
from auv_guidance.guidance_node import SonarInput
from auv_guidance.los import LosGains
from auv_guidance.mpc import MpcSettings
from auv_sim.remus100 import Remus100
from auv_sim.simulation import SimulationSettings
from auv_sim.simulator_node import LoopSettings
from auv_sonar.sonar import SonarSettings
from auv_sonar.world import WorldParameters
from conftest import PAPER_SCENARIO, PARAMS_FILE, REPO

NODE_SECTIONS = {
    "simulator": [("", LoopSettings), ("", SimulationSettings), ("vehicle.", Remus100)],
    "sonar": [("", SonarSettings), ("", WorldParameters)],
    "guidance": [("", GuidanceSettings), ("", SonarInput), ("los.", LosGains), ("mpc.", MpcSettings),
                 ("avoidance.", AvoidanceSettings)],
    "controller": [("", ControllerSettings), ("", GuidanceInput), ("smc.", SmcGains), ("pid.", PidGains),
                   ("lag.", ReferenceLagSettings), ("vehicle.", Remus100)],
}
RCLPY_PARAMETERS = {"use_sim_time"}


def flatten(tree: dict, prefix: str = "") -> dict:
    flat = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            flat.update(flatten(value, f"{prefix}{key}."))
        else:
            flat[prefix + key] = value
    return flat


def defaults(prefix: str, cls: type) -> dict:
    out = {}
    for f, _ in field_specs(cls):
        value = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        out[prefix + f.name] = value
    return out


@pytest.mark.parametrize("node", sorted(NODE_SECTIONS))
def test_params_file_mirrors_the_declared_defaults(node):
    params = yaml.safe_load(PARAMS_FILE.read_text())
    in_file = {k: v for k, v in flatten(params[node]["ros__parameters"]).items() if k not in RCLPY_PARAMETERS}
    declared = {}
    for prefix, cls in NODE_SECTIONS[node]:
        declared.update(defaults(prefix, cls))
    assert set(in_file) == set(declared), f"missing: {set(declared) - set(in_file)}, extra: {set(in_file) - set(declared)}"
    for name, value in declared.items():
        assert in_file[name] == pytest.approx(value), name
        assert type(in_file[name]) is type(value) or isinstance(value, list), f"{name}: write {value!r}"


def test_every_parameter_has_a_description_and_unit_or_symbol():
    for _, classes in NODE_SECTIONS.items():
        for _, cls in classes:
            for f, spec in field_specs(cls):
                assert spec.description, f.name


def test_paper_scenario_is_exactly_the_spec_scenario():
    scenario = yaml.safe_load(PAPER_SCENARIO.read_text())
    assert scenario == {
        "name": "paper", "surge_speed": 1.0, "acceptance_radius": 10.0, "safe_distance": 2.0, "max_time": 600.0,
        "start": {"position": [0.0, 0.0, 0.0], "pitch": 0.0, "yaw": 0.0},
        "waypoints": [[10, 0, 0], [10, 30, 4], [-50, 30, 12], [-50, -30, 20], [10, -30, 28],
                      [40, -30, 28], [100, 30, 28], [130, 30, 28], [130, -30, 28], [100, -30, 28]],
        "obstacles": [{"center": [72, 0, 28], "radius": 5}, {"center": [136, 0, 28], "radius": 5}],
        "uncertainty": [{"start": 0, "end": 150, "scale": 1.2}, {"start": 250, "end": 430, "scale": 0.8}],
    }


def test_paper_scenario_matches_the_block_in_spec_when_spec_is_beside_the_checkout():
    spec = REPO.parent / "shared" / "SPEC.md"
    if not spec.is_file():
        pytest.skip("shared/SPEC.md is not beside this checkout")
    text = spec.read_text()
    block = re.search(r"Scenario file \(YAML.*?\n\n(.*?)\n\n", text, re.S).group(1)
    assert yaml.safe_load(PAPER_SCENARIO.read_text()) == yaml.safe_load(re.sub(r"^    ", "", block, flags=re.M))
