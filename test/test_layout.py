"""The workspace is a real colcon/ament_python workspace and `ros2 run` finds the node executables."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory

from auv_bringup.graph import ALL_NODES
from auv_common.ament import executable_path

from conftest import REPO

PACKAGES = ["auv_common", "auv_sim", "auv_sonar", "auv_guidance", "auv_control", "auv_bringup"]


@pytest.mark.parametrize("package", PACKAGES)
def test_package_is_an_ament_python_package(package):
    root = REPO / "src" / package
    manifest = ET.parse(root / "package.xml").getroot()
    assert manifest.get("format") == "3"
    assert manifest.findtext("name") == package
    assert manifest.find("export").findtext("build_type") == "ament_python"
    assert "rclpy" in {dep.text for dep in manifest.findall("exec_depend")} or package == "auv_common"
    assert (root / "resource" / package).is_file()
    assert (root / "setup.py").is_file() and (root / package / "__init__.py").is_file()
    setup_cfg = (root / "setup.cfg").read_text()
    assert f"install_scripts=$base/lib/{package}" in setup_cfg and f"script_dir=$base/lib/{package}" in setup_cfg
    # installed by make setup: the ament index marker and the manifest
    assert get_package_prefix(package) == os.environ["AMENT_PREFIX_PATH"].split(os.pathsep)[0]
    assert (Path(get_package_share_directory(package)) / "package.xml").is_file()


@pytest.mark.parametrize("node, package, executable", ALL_NODES)  # what auv-launch starts (the viewer on --view)
def test_ros2_run_lookup_finds_an_executable_that_starts_the_node(node, package, executable, tmp_path):
    path = executable_path(package, executable)  # get_package_prefix + lib/<package>/<executable>
    assert Path(path) == Path(sys.prefix) / "lib" / package / executable
    assert shutil.which(executable) == str(Path(sys.prefix) / "bin" / executable)  # also on PATH in the venv
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"{node}:\n  ros__parameters:\n    no_such_parameter: 1.0\n")
    for command in ([path], [executable]):
        result = subprocess.run(command + ["--ros-args", "--params-file", str(bad)], capture_output=True,
                                text=True, timeout=60, env=dict(os.environ, ROS_DOMAIN_ID="99"))
        assert result.returncode == 2
        assert "no_such_parameter" in result.stderr  # the node itself read the file and named the key


def test_colcon_builds_the_workspace_into_lib_package(tmp_path):
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    result = subprocess.run(
        [sys.executable, "-m", "colcon", "build", "--base-paths", str(REPO / "src"),
         "--build-base", str(tmp_path / "build"), "--install-base", str(tmp_path / "install")],
        cwd=tmp_path, capture_output=True, text=True, timeout=300, env=env)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    for package in PACKAGES:
        prefix = tmp_path / "install" / package
        assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / package).is_file()
        assert (prefix / "share" / package / "package.xml").is_file()
    for _, package, executable in ALL_NODES:
        path = tmp_path / "install" / package / "lib" / package / executable
        assert path.is_file() and os.access(path, os.X_OK), path
    assert not list((REPO / "src").glob("*/build")), "colcon must not build inside the source tree"


@pytest.mark.parametrize("module", ["numpy", "rclpy", "matplotlib.pyplot", "numba", "yaml", "auv_sim.plant",
                                    "auv_bringup.cdr"])
def test_make_setup_compiled_the_bytecode_every_node_process_imports(module):
    # with PYTHONDONTWRITEBYTECODE (set on these machines) a module compiled on import is not kept: without
    # the bytecode of the install, every node process compiles numpy, rclpy and the rest again
    import importlib
    import importlib.util

    source = importlib.import_module(module).__file__
    assert source.startswith(sys.prefix), f"{module} is not the venv's: {source}"
    assert Path(importlib.util.cache_from_source(source)).is_file(), f"no bytecode for {source}"


def test_numba_is_imported_without_coverage_unless_a_coverage_measurement_runs():
    """auv_common.jit keeps numba's import of coverage out of a process that runs no coverage (0.1-0.2 s of CPU in
    every node process); where coverage is imported already, numba finds it; either way it imports afterwards."""
    probe = ("import sys{first}; import auv_common.jit; from numba.misc import coverage_support; "
             "print(coverage_support.coverage_available, 'coverage' in sys.modules); import coverage; "
             "print(coverage.Coverage.__name__)")
    for first, expected in (("", "False False"), ("; import coverage", "True True")):
        result = subprocess.run([sys.executable, "-c", probe.format(first=first)], capture_output=True, text=True,
                                timeout=120)
        assert result.returncode == 0, result.stderr
        assert result.stdout.split("\n")[:2] == [expected, "Coverage"], (first, result.stdout)
