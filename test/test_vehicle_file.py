"""One file holds the vehicle (issue 14): an edit of config/vehicle/remus100.yaml reaches both nodes that model
the REMUS 100 -- the simulator's plant and the controllers' nominal model -- whether they are started one by
one (the file as their second --params-file) or by auv-launch (--vehicle); nothing is copied from one node to
the other behind the user's back, so a node's own vehicle.* still changes that node alone.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import yaml

from auv_model.remus100 import Remus100

from conftest import PARAMS_FILE, REPO, VEHICLE_FILE, next_domain_id, node_command
from test_launcher import AHEAD, last_status

EDITS = {"mass": 31.25, "fin_limit": 0.3}  # two coefficients, neither one a default
EDITED = dataclasses.replace(Remus100(), **EDITS)


def edited_vehicle_file(tmp_path: Path) -> Path:
    """A copy of the vehicle file with EDITS made, as a user edits it."""
    data = yaml.safe_load(VEHICLE_FILE.read_text())
    data["/**"]["ros__parameters"]["vehicle"].update(EDITS)
    path = tmp_path / "remus100.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def remote_parameters(ros_node, node: str, names: list[str]) -> list[float]:
    """The values a running node holds, through its parameter service (as `ros2 param get` asks)."""
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(ros_node.node, node)
    assert ros_node.spin_until(lambda: client.services_are_ready(), 20.0), f"no parameter service of {node}"
    future = client.get_parameters(names)
    assert ros_node.spin_until(future.done, 10.0), f"{node} did not answer get_parameters"
    return [value.double_value for value in future.result().values]


def test_an_edit_of_the_vehicle_file_reaches_both_nodes_started_one_by_one(processes, ros_node, tmp_path):
    vehicle = edited_vehicle_file(tmp_path)
    for node in ("simulator", "controller"):
        processes.start(node_command(node) + ["--params-file", str(vehicle)])
    names = [f"vehicle.{name}" for name in EDITS] + ["vehicle.weight"]
    for node in ("simulator", "controller"):
        assert remote_parameters(ros_node, node, names) == [*EDITS.values(), Remus100().weight], node


def test_auv_launch_gives_both_nodes_the_vehicle_file_and_copies_nothing_between_them(tmp_path):
    """--vehicle reaches the plant and the nominal model (their diagnostics name the vehicle by its digest); a
    vehicle.mass in the controller's own section of the params file changes the controller's model alone (the
    launcher used to overwrite it with the simulator's)."""
    scenario = tmp_path / "ahead.yaml"
    scenario.write_text(yaml.safe_dump(AHEAD))
    params = yaml.safe_load(PARAMS_FILE.read_text())
    params["controller"]["ros__parameters"]["vehicle"] = {"mass": 32.5}
    params_file = tmp_path / "params.yaml"
    params_file.write_text(yaml.safe_dump(params))
    bag = tmp_path / "vehicle.mcap"
    env = dict(os.environ, ROS_DOMAIN_ID=str(next_domain_id()))
    result = subprocess.run([sys.executable, "-m", "auv_bringup.launch", "--scenario", str(scenario), "--bag",
                             str(bag), "--max-time", "1.0", "--params", str(params_file),
                             "--vehicle", str(edited_vehicle_file(tmp_path))],
                            cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    plant, model = last_status(bag, "auv_sim/simulator"), last_status(bag, "auv_control/controller")
    assert plant["vehicle_digest"] == EDITED.digest() != Remus100().digest()
    assert model["vehicle_digest"] == dataclasses.replace(EDITED, mass=32.5).digest()
    assert float(plant["fin_limit"]) == float(model["fin_limit"]) == EDITS["fin_limit"]
