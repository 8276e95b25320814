"""Mutation testing of the cores with mutmut: `make mutation` (outside `make test`; it takes tens of minutes).

mutmut plants one small defect at a time (a flipped sign, an operator swapped, a constant changed, an
argument dropped) in a copy of the code and runs the tests that execute the mutated function; a mutant
that no test notices *survives*. This script

1. stages the cores where mutmut can mutate them, in ``build/mutation/``: mutmut imports mutated code from
   ``<mutants>/src/<package>``, while this workspace keeps each package under ``src/<package>/<package>``
   (the colcon layout), so the packages are copied flat into ``build/mutation/src/``. The ``@njit``
   decorators are dropped from the staged copy: mutmut leaves decorated functions alone, and the plant's
   right-hand side and the MPC's condensing are numba kernels; interpreted, the same source is mutated
   and tested (numba compiles exactly this Python, so a defect in it is a defect in the kernel);
2. runs ``mutmut run`` over the core modules (``CORE_MODULES``) with the in-process test files
   (``TEST_FILES``; the process-level tests run the installed nodes, not the mutated copy);
3. writes every survivor's diff to ``build/mutation/survivors.txt`` and ends with one line per module,
   ``mutation auv_guidance/mpc.py killed 212/230 (92.2 %)``. A mutant that times out counts as killed (the
   defect hangs the law: a test noticed); "no tests" and "suspicious" count as not killed.
   Survivors that are equivalent (no input can tell them from the original) are listed with the reason in
   ``test/mutation_equivalents.txt`` and reported separately: they are neither killed nor hidden.

Exit status: 0 when every module reaches ``--goal`` percent (default 90) counting equivalents as explained,
1 otherwise, 2 on a usage error.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
STAGE = REPO / "build" / "mutation"
PACKAGES = ("auv_common", "auv_model", "auv_sim", "auv_sonar", "auv_guidance", "auv_control", "auv_bringup")

# The laws and models (issue 13): guidance, MPC, avoidance, plant, SMC, PID, sonar, and the shared model terms
# and state layout they use (issue 14 moved those out of the plant and the SMC into auv_model).
CORE_MODULES = (
    "auv_model/state.py",
    "auv_model/terms.py",
    "auv_guidance/path.py",
    "auv_guidance/los.py",
    "auv_guidance/mpc.py",
    "auv_guidance/avoidance.py",
    "auv_sim/plant.py",
    "auv_control/smc.py",
    "auv_control/pid.py",
    "auv_control/output.py",
    "auv_sonar/sonar.py",
)

# Tests that call the cores in this process (mutmut follows which of them reach each mutated function): the
# unit and reference tests and the short missions, a few seconds per mutant. The paper missions and the
# clearance property (test_paper_missions, test_clearance: ~2 minutes together, interpreted) stay out: a
# mutant that survives runs every test that reaches it, and 2 minutes per survivor would make a run hours.
TEST_FILES = (
    "test/test_path_los.py",
    "test/test_mpc.py",
    "test/test_references_mpc_smc.py",
    "test/test_avoidance.py",
    "test/test_plant_physics.py",
    "test/test_plant_numerics.py",
    "test/test_references_plant_sonar.py",
    "test/test_control_core.py",
    "test/test_sonar_core.py",
    "test/test_short_missions.py",
)

EQUIVALENTS = REPO / "test" / "mutation_equivalents.txt"
NJIT_LINE = re.compile(r"^\s*@njit\b.*\n", re.MULTILINE)

KILLED = {"killed", "timeout", "segfault"}


def stage() -> None:
    """A flat copy of the packages, the tests and the configuration, without the @njit decorators."""
    if STAGE.exists():
        shutil.rmtree(STAGE)
    for package in PACKAGES:
        source = REPO / "src" / package / package
        target = STAGE / "src" / package
        shutil.copytree(source, target, ignore=shutil.ignore_patterns("__pycache__"))
        for path in target.glob("*.py"):
            text = path.read_text()
            stripped = NJIT_LINE.sub("", text)
            if stripped != text:
                path.write_text(stripped)
    shutil.copytree(REPO / "test", STAGE / "test", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(REPO / "config", STAGE / "config")
    only = "\n".join(f"    src/{module}" for module in CORE_MODULES)
    tests = "\n".join(f"    {path}" for path in TEST_FILES)
    (STAGE / "setup.cfg").write_text(
        "[mutmut]\n"
        "source_paths = src\n"
        f"only_mutate =\n{only}\n"
        "also_copy = config\n"
        # The text of an error message is not a law: the statement that raises is left alone (the
        # condition that decides to raise is mutated like any other code).
        "do_not_mutate_patterns =\n    ^\\s*raise\\b\n"
        f"pytest_add_cli_args_test_selection =\n{tests}\n"
        "pytest_add_cli_args =\n    -p\n    no:cacheprovider\n    -q\n"
    )
    (STAGE / "pytest.ini").write_text(
        "[pytest]\nmarkers =\n    slow: full-mission runs\n"
        "filterwarnings =\n    ignore:module .sre_(parse|constants). is deprecated:DeprecationWarning\n"
    )


def load_equivalents() -> dict[str, str]:
    """mutant name -> why no input can tell it from the original (one ``name: reason`` per line)."""
    if not EQUIVALENTS.exists():
        return {}
    equivalents = {}
    for number, line in enumerate(EQUIVALENTS.read_text().splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        name, sep, reason = line.partition(":")
        if not sep or not reason.strip():
            sys.exit(f"mutation: {EQUIVALENTS.name}:{number}: expected 'mutant_name: reason', got {line!r}")
        equivalents[name.strip()] = reason.strip()
    return equivalents


def results() -> dict[str, dict[str, str]]:
    """module -> mutant name -> status, from the .meta files mutmut writes beside each mutated file."""
    from mutmut.stats import status_by_exit_code

    statuses: dict[str, dict[str, str]] = {}
    for module in CORE_MODULES:
        meta = STAGE / "mutants" / "src" / (module + ".meta")
        if not meta.exists():
            statuses[module] = {}
            continue
        data = json.loads(meta.read_text())
        statuses[module] = {name: status_by_exit_code[code] for name, code in data["exit_code_by_key"].items()}
    return statuses


def show(name: str) -> str:
    """The mutant's diff against the original (mutmut reads its configuration from the working directory,
    so this runs in the stage, where ``report`` has moved)."""
    from mutmut.mutation.diff_apply import find_mutant, get_diff_for_mutant

    return get_diff_for_mutant(name, path=find_mutant(name).path).strip()


def report(goal: float) -> int:
    equivalents = load_equivalents()
    os.chdir(STAGE)
    statuses = results()
    lines, survivors, failing = [], [], []
    seen_equivalents = set()
    for module, by_name in statuses.items():
        total = len(by_name)
        killed = sum(status in KILLED for status in by_name.values())
        explained = 0
        for name, status in sorted(by_name.items()):
            if status in KILLED:
                continue
            if name in equivalents:
                explained += 1
                seen_equivalents.add(name)
                survivors.append(f"## {name} ({status}; equivalent: {equivalents[name]})\n{show(name)}\n")
            else:
                survivors.append(f"## {name} ({status})\n{show(name)}\n")
        share = 100.0 * killed / total if total else 0.0
        counted = 100.0 * (killed + explained) / total if total else 0.0
        line = f"mutation {module} killed {killed}/{total} ({share:.1f} %)"
        if explained:
            line += f", {explained} equivalent ({counted:.1f} % with them)"
        lines.append(line)
        if not total or counted < goal:
            failing.append(module)
    stale = sorted(set(equivalents) - seen_equivalents)
    (STAGE / "survivors.txt").write_text("\n".join(survivors) or "no survivors\n")
    print(f"survivors, with their diffs: {STAGE / 'survivors.txt'}")
    for name in stale:
        print(f"mutation: {EQUIVALENTS.name} lists {name}, which is no longer a survivor (remove it)")
    tally = Counter(status for by_name in statuses.values() for status in by_name.values())
    print("all modules: " + ", ".join(f"{status} {count}" for status, count in sorted(tally.items())))
    for line in lines:
        print(line)
    if failing:
        print(f"mutation: below {goal:g} % killed (equivalents counted): {', '.join(failing)}")
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="make mutation", description=__doc__.splitlines()[0])
    parser.add_argument("--goal", type=float, default=90.0, help="percent killed per module (default 90)")
    parser.add_argument("--report-only", action="store_true",
                        help="report the last run's results in build/mutation without running mutmut again")
    parser.add_argument("--max-children", type=int, default=os.cpu_count() or 2,
                        help="mutants tested at once (default: the CPU count)")
    parser.add_argument("mutants", nargs="*", help="rerun only these mutants (names as in survivors.txt)")
    args = parser.parse_args(argv)
    if not args.report_only:
        if not args.mutants:
            stage()
        elif not (STAGE / "mutants").exists():
            parser.error("no earlier run in build/mutation to rerun mutants of")
        else:  # the tests as they are now (mutmut copies them on into its mutants/)
            shutil.copytree(REPO / "test", STAGE / "test", dirs_exist_ok=True,
                            ignore=shutil.ignore_patterns("__pycache__"))
        env = dict(os.environ, NUMBA_DISABLE_JIT="1", PYTHONHASHSEED="0")
        started = time.monotonic()
        done = subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children", str(args.max_children),
                               *args.mutants], cwd=STAGE, env=env)
        print(f"mutmut run took {time.monotonic() - started:.0f} s (exit {done.returncode})")
        if done.returncode not in (0, 1):
            print(f"mutation: mutmut run failed with exit code {done.returncode}")
            return done.returncode
    return report(args.goal)


if __name__ == "__main__":
    sys.exit(main())
