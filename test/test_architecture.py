"""The house is easy to see (issue 14), checked on the import graph of the sources (ast, nothing imported):

- no import cycle between the project's modules, function-level imports included;
- the shared models (auv_model) and every core import no rclpy and no message package, transitively;
- the controllers and the report do not depend on the simulator, nor on numba, transitively;
- the laws never import a node module.
"""

from __future__ import annotations

import ast
import sys

from conftest import REPO

PROJECT = ("auv_common", "auv_model", "auv_sim", "auv_sonar", "auv_guidance", "auv_control", "auv_bringup")
ROS = ("rclpy", "rcl_interfaces", "builtin_interfaces", "diagnostic_msgs", "geometry_msgs", "nav_msgs",
       "rosgraph_msgs", "sensor_msgs", "std_msgs", "visualization_msgs", "ament_index_python")


def module_imports() -> dict[str, set[str]]:
    """module -> every module it imports (project modules by full name, others by top-level name)."""
    graph: dict[str, set[str]] = {}
    for package in PROJECT:
        for path in sorted((REPO / "src" / package / package).glob("*.py")):
            name = f"{package}.{path.stem}" if path.stem != "__init__" else package
            found: set[str] = set()
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.Import):
                    found.update(alias.name for alias in node.names)
                elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                    found.add(node.module)
                    found.update(f"{node.module}.{alias.name}" for alias in node.names)  # from pkg import module
            graph[name] = {m if m.split(".")[0] in PROJECT else m.split(".")[0] for m in found}
    return {name: {m for m in imports if m in graph or m.split(".")[0] not in PROJECT} for name, imports in
            graph.items()}


GRAPH = module_imports()


def reachable(start: str) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        for target in GRAPH.get(todo.pop(), ()):
            if target not in seen:
                seen.add(target)
                todo.append(target)
    return seen


def test_no_module_imports_itself_through_others():
    cycles = sorted(name for name in GRAPH if name in reachable(name))
    assert not cycles, f"modules on an import cycle: {cycles}"


def is_node_module(name: str) -> bool:
    return name.endswith("_node") or name.endswith(".node_main")


def test_the_models_and_the_cores_import_no_ros():
    cores = [name for name in GRAPH if name.startswith(("auv_model", "auv_sim.", "auv_sonar.", "auv_guidance.",
                                                        "auv_control.")) and not is_node_module(name)]
    assert len(cores) >= 15, cores
    leaks = {name: sorted(reachable(name) & set(ROS)) for name in cores if reachable(name) & set(ROS)}
    assert not leaks, leaks


def test_the_controllers_and_the_report_depend_neither_on_the_simulator_nor_on_numba():
    users = [name for name in GRAPH if name.startswith(("auv_control.", "auv_bringup.report"))]
    assert "auv_control.smc" in users and "auv_bringup.report_metrics" in users
    leaks = {name: sorted(m for m in reachable(name) if m.startswith("auv_sim") or m in ("numba", "auv_common.jit"))
             for name in users}
    assert not any(leaks.values()), {k: v for k, v in leaks.items() if v}


def test_no_law_imports_a_node():
    laws = [name for name in GRAPH if name.split(".")[0] != "auv_bringup" and not is_node_module(name)]
    leaks = {name: sorted(m for m in reachable(name) if is_node_module(m)) for name in laws}
    assert not any(leaks.values()), {k: v for k, v in leaks.items() if v}


def test_the_standard_library_is_not_mistaken_for_the_project():
    assert not set(PROJECT) & set(sys.stdlib_module_names)
