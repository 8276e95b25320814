"""config/ is the one source of truth: its values mirror the dataclass defaults the nodes declare."""

from __future__ import annotations

import dataclasses
import importlib
import subprocess
import sys

import pytest
import yaml

from auv_bringup.graph import node_module
from auv_common.fields import field_specs
from auv_common.settings import ConfigurationError, flatten_parameters, parameter_values, settings_from_values
from auv_model.remus100 import Remus100

from conftest import PAPER_SCENARIO, PARAMS_FILE, VEHICLE_FILE, next_domain_id

# each node's parameter groups, from the node module itself: (dataclass, name prefix)
NODE_SECTIONS = {node: [(prefix, cls) for cls, prefix in importlib.import_module(node_module(node)).PARAMETER_GROUPS]
                 for node in ("simulator", "sonar", "guidance", "controller", "viewer")}
RCLPY_PARAMETERS = {"use_sim_time"}
VEHICLE_NODES = ("simulator", "controller")  # the nodes that load the vehicle file too
flatten = flatten_parameters


def node_file_values(node: str) -> dict:
    """The flat parameters a node reads from config/: its section of params.yaml, and the vehicle file for the
    simulator and the controller (the second params file; the later file wins, as in rcl)."""
    values = dict(flatten(yaml.safe_load(VEHICLE_FILE.read_text())["/**"]["ros__parameters"])) \
        if node in VEHICLE_NODES else {}
    values.update(flatten(yaml.safe_load(PARAMS_FILE.read_text())[node]["ros__parameters"]))
    return values


def defaults(prefix: str, cls: type) -> dict:
    out = {}
    for f, _ in field_specs(cls):
        value = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        out[prefix + f.name] = value
    return out


@pytest.mark.parametrize("node", sorted(NODE_SECTIONS))
def test_the_checked_values_written_back_are_read_back_the_same(node):
    """What auv-launch writes after checking (parameter_values) passes the same checks to the same settings."""
    groups = [(cls, prefix) for prefix, cls in NODE_SECTIONS[node]]
    values = node_file_values(node)
    if node == "guidance":  # the one value the scenario must give
        values["waypoints"] = [0.0, 0.0, 0.0, 10.0, 0.0, 0.0]
    settings = settings_from_values(node, values, *groups)
    written = parameter_values(*zip(settings, (prefix for _, prefix in groups), strict=True))
    assert yaml.safe_load(yaml.safe_dump(written)) == written  # plain YAML: no tuples, no objects
    assert settings_from_values(node, written, *groups) == settings


@pytest.mark.parametrize("given, meant", [("prediction_horizon", "'mpc.prediction_horizon'"),  # without its group
                                         ("mpc.safe_distance", "'avoidance.safe_distance'"),  # in another group
                                         ("mpc.prediction_horzion", "'mpc.prediction_horizon'"),  # misspelt
                                         ("nothing_like_it", None)])
def test_an_unknown_parameter_names_the_one_it_was_probably_meant_to_be(given, meant):
    groups = [(cls, prefix) for prefix, cls in NODE_SECTIONS["guidance"]]
    with pytest.raises(ConfigurationError) as info:
        settings_from_values("guidance", {"waypoints": [0.0, 0.0, 0.0, 10.0, 0.0, 0.0], given: 8}, *groups)
    assert str(info.value) == (f"unknown parameter '{given}'" + (f" (did you mean {meant}?)" if meant else "")
                               + " for node 'guidance'")


def test_the_parameter_checks_load_without_ros():
    code = "import sys, auv_common.settings; sys.exit('rclpy' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


@pytest.mark.parametrize("node", sorted(NODE_SECTIONS))
def test_params_file_mirrors_the_declared_defaults(node):
    in_file = {k: v for k, v in node_file_values(node).items() if k not in RCLPY_PARAMETERS}
    declared = {}
    for prefix, cls in NODE_SECTIONS[node]:
        declared.update(defaults(prefix, cls))
    assert set(in_file) == set(declared), (f"missing: {set(declared) - set(in_file)}, "
                                           f"extra: {set(in_file) - set(declared)}")
    for name, value in declared.items():
        # equal, not close: both are the same decimal literals, parsed to the same doubles (a value rounded
        # in the file, e.g. an angle to 6 digits, is a second source of truth and must fail here)
        assert in_file[name] == value, (name, in_file[name], value)
        assert type(in_file[name]) is type(value) or isinstance(value, list), f"{name}: write {value!r}"


def test_the_vehicle_coefficients_live_in_the_vehicle_file_alone():
    """One home: params.yaml holds no vehicle.* of its own, and the vehicle file nothing but vehicle.*, all of
    them, in the one /** section."""
    params = yaml.safe_load(PARAMS_FILE.read_text())
    for node, section in params.items():
        assert not any(name.startswith("vehicle.") for name in flatten(section["ros__parameters"])), node
    vehicle = yaml.safe_load(VEHICLE_FILE.read_text())
    assert list(vehicle) == ["/**"] and list(vehicle["/**"]) == ["ros__parameters"]
    assert set(flatten(vehicle["/**"]["ros__parameters"])) == set(defaults("vehicle.", Remus100))


def test_every_node_is_on_its_own_clock_as_the_design_says():
    """use_sim_time is false everywhere (docs/design.md §10): the nodes answer the stamps they receive."""
    params = yaml.safe_load(PARAMS_FILE.read_text())
    assert {node: section["ros__parameters"]["use_sim_time"] for node, section in params.items()
            if "use_sim_time" in section["ros__parameters"]} == {node: False for node in NODE_SECTIONS}


def test_every_parameter_has_a_description():
    # not "and a unit or symbol": the counts, switches, choices, seeds and probabilities
    # (e.g. wait_for_start, method, seed, dropout_probability) rightly have neither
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


def test_rclpy_still_offers_no_public_route_to_the_params_file_values(tmp_path):
    """auv_common.parameters.params_file_values reads rclpy's private Node._parameter_overrides because the public
    route -- automatically_declare_parameters_from_overrides -- fails on an empty list, which our params files
    hold. When this test fails, rclpy has fixed that: switch to the public route."""
    import rclpy
    from rclpy.node import Node

    params = tmp_path / "empty_list.yaml"
    params.write_text("probe:\n  ros__parameters:\n    uncertainty_start: []\n")
    context = rclpy.Context()
    rclpy.init(args=["--ros-args", "--params-file", str(params)], context=context, domain_id=next_domain_id())
    try:
        assert "uncertainty_start" in Node("probe", context=context)._parameter_overrides
        with pytest.raises(ValueError, match="PARAMETER_NOT_SET"):
            Node("probe", context=context, automatically_declare_parameters_from_overrides=True)
    finally:
        rclpy.try_shutdown(context=context)


def test_a_named_parameter_set_is_applied_as_its_set_entries_and_checked_as_they_are(tmp_path):
    """config/sets/*.yaml (auv-launch --set-file): each entry is a --set, checked by the node that declares it."""
    from pathlib import Path

    from auv_bringup.direct import node_settings
    from auv_bringup.launch_config import LaunchError, load_parameter_set
    from auv_bringup.scenario import load_scenario

    scenario = load_scenario(PAPER_SCENARIO)
    for path in sorted(Path(PARAMS_FILE).parent.glob("sets/*.yaml")):
        entries = load_parameter_set(path)
        settings = node_settings(scenario, "mpc_smc", PARAMS_FILE, [entry[:3] for entry in entries])
        checked = {f"{field.name}": value for group in settings["guidance"] for field, value in
                   zip(dataclasses.fields(group), dataclasses.astuple(group), strict=True)}
        for node, name, value, _ in entries:
            if node == "guidance" and name.startswith("mpc."):
                assert checked[name.removeprefix("mpc.")] == value, (path.name, name)
    bad = tmp_path / "bad.yaml"
    bad.write_text("guidance.mpc.prediction_horizont: 20\n")
    with pytest.raises(ConfigurationError, match="prediction_horizont"):
        node_settings(scenario, "mpc_smc", PARAMS_FILE, [entry[:3] for entry in load_parameter_set(bad)])
    bad.write_text("- guidance.mpc.prediction_horizon\n")
    with pytest.raises(LaunchError, match="bad.yaml: a parameter set is a mapping"):
        load_parameter_set(bad)
    bad.write_text("horizon: 20\n")
    with pytest.raises(LaunchError, match="expected NODE.PARAMETER"):
        load_parameter_set(bad)


def test_auv_launch_applies_a_parameter_set_before_the_sets_beside_it_and_names_a_bad_entry(tmp_path):
    from pathlib import Path

    from auv_bringup.launch import _arguments
    from auv_bringup.launch_config import LaunchError, plan_run

    damped = Path(PARAMS_FILE).parent / "sets" / "mpc_damped.yaml"
    common = ["--scenario", str(PAPER_SCENARIO), "--params", str(PARAMS_FILE), "--vehicle", str(VEHICLE_FILE),
              "--bag", str(tmp_path / "run.mcap"), "--set-file", str(damped)]
    mpc = plan_run(_arguments(common + ["--set", "guidance.mpc.prediction_horizon=12"])).params["guidance"]["mpc"]
    assert mpc["prediction_horizon"] == 12                                 # the --set wins
    assert mpc["state_weights"] == [2.0, 2.0, 6.0, 6.0, 1.0, 1.0] and mpc["input_weights"] == [10.0, 10.0]
    bad = tmp_path / "bad.yaml"
    bad.write_text("guidance.mpc.prediction_horizon: -3\n")
    with pytest.raises(LaunchError, match="bad.yaml: guidance.mpc.prediction_horizon"):
        plan_run(_arguments(common[:-1] + [str(bad)]))


def test_the_default_params_and_vehicle_are_the_checkouts_or_else_the_installed_copies(tmp_path, monkeypatch):
    """auv-launch's defaults of --params and --vehicle from any working directory: config/ there (a checkout's
    edits win), else the copy installed with auv_bringup (share/auv_bringup/config), else the checkout's path,
    which the one-line error names."""
    from auv_bringup.config_files import default_config

    monkeypatch.chdir(tmp_path)
    for relative, source in (("params.yaml", PARAMS_FILE), ("vehicle/remus100.yaml", VEHICLE_FILE),
                             ("scenarios/paper.yaml", PAPER_SCENARIO)):   # auv-report's paper scenario too
        installed = default_config(relative)
        assert installed.is_absolute() and installed.as_posix().endswith(f"share/auv_bringup/config/{relative}")
        assert installed.read_text() == source.read_text()   # the same file as the checkout's (make setup)
    (tmp_path / "config").mkdir()
    (tmp_path / "config" / "params.yaml").write_text("{}\n")
    assert default_config("params.yaml") == tmp_path.joinpath("config", "params.yaml").relative_to(tmp_path)
    assert str(default_config("vehicle/none.yaml")) == "config/vehicle/none.yaml"
