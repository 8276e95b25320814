"""The manifests, the pins and the code agree: every import of a package is declared in its package.xml.

For each package under src/ (found by its package.xml) the test reads every import of its Python sources with
``ast`` -- ``src/<pkg>/<pkg>/*.py`` and the executables under ``src/<pkg>/lib/`` that are Python scripts; top-level
and function-level, ``import x`` and ``from x import y`` -- less relative imports, ``__future__``, the standard
library (``sys.stdlib_module_names``) and the package itself. It guards that

* every imported module is in the one table below (MODULES, or another package of this workspace): a new
  dependency cannot slip in without someone deciding its rosdep key and its pin;
* every module's rosdep key is a ``<depend>``/``<exec_depend>`` of the package that imports it;
* every ``<depend>``/``<exec_depend>`` is imported by the package (no stale declaration), but for a short
  allow-list, each entry with its reason;
* every key a package.xml names is one rosdep can resolve (a key of the table, a workspace package, a test key);
* every third-party module is pinned (``==``) in requirements.txt under its pip distribution's name.
"""

from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET
from collections import defaultdict
from pathlib import Path
from typing import NamedTuple

import pytest

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src"
REQUIREMENTS = REPO / "requirements.txt"


class Provider(NamedTuple):
    key: str | None  # the rosdep key (package.xml); None where rosdep has none (the reason in `note`)
    pip: str         # the distribution pinned in requirements.txt that provides the module
    note: str = ""


# The pip side of ROS: requirements.txt pins two meta wheels. ros-jazzy-rclpy brings rclpy and what rclpy itself
# needs (ros-ament-index-python, ros-builtin-interfaces, ros-rcl-interfaces, ros-rosgraph-msgs, and
# ros-rosidl-parser with its generators); ros-jazzy-common-interfaces brings the standard message packages
# (ros-<name> wheels).
RCLPY = "ros-jazzy-rclpy"
INTERFACES = "ros-jazzy-common-interfaces"
# Keys checked against ros/rosdistro at 8468e88ccd52 (2026-08-22): ROS packages in jazzy/distribution.yaml,
# system and pip keys in rosdep/python.yaml and rosdep/base.yaml.
NO_KEY = "no rosdep key in ros/rosdistro (rosdep/python.yaml, base.yaml, jazzy/distribution.yaml at 8468e88ccd52)"
MODULES: dict[str, Provider] = {
    "rclpy": Provider("rclpy", RCLPY),
    "ament_index_python": Provider("ament_index_python", RCLPY),
    "builtin_interfaces": Provider("builtin_interfaces", RCLPY),
    "rcl_interfaces": Provider("rcl_interfaces", RCLPY),
    "rosgraph_msgs": Provider("rosgraph_msgs", RCLPY),
    "rosidl_parser": Provider("rosidl_parser", RCLPY),  # the message classes' type descriptions (SLOT_TYPES)
    "diagnostic_msgs": Provider("diagnostic_msgs", INTERFACES),
    "geometry_msgs": Provider("geometry_msgs", INTERFACES),
    "nav_msgs": Provider("nav_msgs", INTERFACES),
    "sensor_msgs": Provider("sensor_msgs", INTERFACES),
    "std_msgs": Provider("std_msgs", INTERFACES),
    "visualization_msgs": Provider("visualization_msgs", INTERFACES),
    "numpy": Provider("python3-numpy", "numpy"),
    "yaml": Provider("python3-yaml", "PyYAML"),
    "numba": Provider("python3-numba", "numba"),  # python.yaml: debian and ubuntu only
    "matplotlib": Provider("python3-matplotlib", "matplotlib"),
    "scipy": Provider("python3-scipy", "scipy"),
    "qpsolvers": Provider("python3-qpsolvers-pip", "qpsolvers", "python.yaml has only the pip key"),
    "mcap": Provider(None, "mcap", f"{NO_KEY}; mcap-ros2-support is a key, but for another distribution "
                                   "(mcap_ros2), and jazzy's mcap_vendor is the C++ library"),
    "zstandard": Provider(None, "zstandard", f"{NO_KEY}; base.yaml's libzstd-dev is the C library"),
    "lz4": Provider(None, "lz4", f"{NO_KEY}; base.yaml's lz4 and liblz4 are the C library and the CLI"),
    "daqp": Provider(None, "daqp", NO_KEY),
    "distributed": Provider(None, "distributed", f"{NO_KEY}; Debian has python3-distributed, rosdep no key for it"),
    "foxglove": Provider(None, "foxglove-sdk", "no rosdep key for the Python SDK known to us (foxglove_bridge and "
                                               "foxglove_msgs are other, ROS packages); not checked at 8468e88ccd52"),
    "osqp": Provider(None, "osqp", f"{NO_KEY}; jazzy's osqp_vendor is the C library (qpsolvers loads osqp by name)"),
}
# Keys a package.xml may name for its tests only (never imported by the package itself).
TEST_KEYS = {"python3-pytest"}

# Declared run dependencies a package needs without importing them: {package: {key: reason}}.
NOT_IMPORTED = {
    "auv_sonar": {"rclpy": "its node is an rclpy Node through auv_common.node_main.PortNode, which it subclasses"},
}

RUN_DEPENDS = ("depend", "exec_depend")
ALL_DEPENDS = ("depend", "exec_depend", "build_depend", "build_export_depend", "buildtool_depend",
               "buildtool_export_depend", "test_depend", "doc_depend")


def packages() -> dict[str, Path]:
    return {path.parent.name: path.parent for path in sorted(SRC.glob("*/package.xml"))}


def is_python_script(path: Path) -> bool:
    first_line = path.read_bytes().split(b"\n", 1)[0]
    return path.suffix == ".py" or first_line.startswith(b"#!") and b"python" in first_line


def sources(root: Path) -> list[Path]:
    """The package's modules and its lib/ executables that are Python (a .py name or a python shebang)."""
    scripts = sorted(path for path in (root / "lib").glob("*") if path.is_file() and is_python_script(path))
    return sorted((root / root.name).glob("*.py")) + scripts


def imports(package: str) -> dict[str, set[str]]:
    """{top-level module: the files (relative to the package root) that import it}, third-party and workspace."""
    root = packages()[package]
    found: dict[str, set[str]] = defaultdict(set)
    for path in sources(root):
        try:
            tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        except SyntaxError as exc:  # pragma: no cover - the other tests fail on it too
            pytest.fail(f"{path.relative_to(REPO)} does not parse: {exc}")
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top != "__future__" and top not in sys.stdlib_module_names and top != package:
                    found[top].add(str(path.relative_to(root)))
    return found


def declared(package: str, tags: tuple[str, ...] = RUN_DEPENDS) -> set[str]:
    manifest = ET.parse(packages()[package] / "package.xml").getroot()
    return {(dep.text or "").strip() for tag in tags for dep in manifest.findall(tag)}


def provider(module: str) -> Provider | None:
    if module in packages():
        return Provider(module, "")  # a workspace package: its own name, built from this repository
    return MODULES.get(module)


def canonical(distribution: str) -> str:
    return re.sub(r"[-_.]+", "-", distribution).lower()


def pins() -> dict[str, str]:
    """{canonical distribution name: version} of the ``name[extras]==version`` lines of requirements.txt."""
    out = {}
    for line in REQUIREMENTS.read_text().splitlines():
        match = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*(\[[^\]]*\])?\s*==\s*([^\s;#]+)", line)
        if match:
            out[canonical(match.group(1))] = match.group(3)
    return out


def where(files: set[str]) -> str:
    return ", ".join(sorted(files))


PACKAGES = sorted(packages())


def test_the_workspace_has_packages_and_the_table_is_documented():
    assert {"auv_common", "auv_model", "auv_sim", "auv_control"} <= set(PACKAGES), PACKAGES
    assert not set(MODULES) & set(PACKAGES), "a workspace package is not a third-party module"
    undocumented = sorted(module for module, p in MODULES.items() if p.key is None and not p.note)
    assert not undocumented, f"modules without a rosdep key need a note saying why: {undocumented}"


@pytest.mark.parametrize("package", PACKAGES)
def test_every_import_is_in_the_table(package):
    unknown = {module: files for module, files in imports(package).items() if provider(module) is None}
    assert not unknown, (
        f"{package} imports modules test_manifests.MODULES does not know; add each with its rosdep key and its "
        f"pip distribution (pinned in requirements.txt): "
        + "; ".join(f"{module} (in {where(files)})" for module, files in sorted(unknown.items())))


@pytest.mark.parametrize("package", PACKAGES)
def test_every_import_is_declared(package):
    have = declared(package)
    missing = {}
    for module, files in imports(package).items():
        p = provider(module)
        if p is not None and p.key is not None and p.key not in have:
            missing.setdefault(p.key, set()).update(f"{f} ({module})" for f in files)
    assert not missing, f"src/{package}/package.xml lacks " + "; ".join(
        f"<exec_depend>{key}</exec_depend>, imported by {where(files)}" for key, files in sorted(missing.items()))


@pytest.mark.parametrize("package", PACKAGES)
def test_every_declared_dependency_is_imported(package):
    used = {p.key for p in map(provider, imports(package)) if p is not None and p.key is not None}
    allowed = NOT_IMPORTED.get(package, {})
    have = declared(package)
    stale = sorted(have - used - set(allowed))
    assert not stale, (f"src/{package}/package.xml declares run dependencies that {package} does not import: "
                       f"{stale}; remove them, or allow them in NOT_IMPORTED with the reason")
    needless = sorted(key for key in allowed if key in used or key not in have)
    assert not needless, f"NOT_IMPORTED[{package!r}] entries are imported or undeclared now; remove: {needless}"


@pytest.mark.parametrize("package", PACKAGES)
def test_every_declared_key_resolves(package):
    known = {p.key for p in MODULES.values() if p.key is not None} | set(PACKAGES)
    unknown = sorted(declared(package, RUN_DEPENDS) - known) + sorted(
        declared(package, ALL_DEPENDS) - declared(package, RUN_DEPENDS) - known - TEST_KEYS)
    assert not unknown, (f"src/{package}/package.xml names keys that are neither in test_manifests.MODULES, a "
                         f"workspace package nor a test key: {unknown}")


def test_every_third_party_import_is_pinned():
    pinned = pins()
    users: dict[str, set[str]] = defaultdict(set)
    for package in PACKAGES:
        for module, files in imports(package).items():
            p = provider(module)
            if p is not None and p.pip:
                users[p.pip].update(f"{package}/{f}" for f in files)
    unpinned = {}
    for distribution, files in users.items():
        if canonical(distribution) not in pinned:
            unpinned[distribution] = files
    assert not unpinned, "requirements.txt pins no version of " + "; ".join(
        f"{distribution} (imported by {where(files)})" for distribution, files in sorted(unpinned.items()))
