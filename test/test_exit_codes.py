"""Exit codes a script can trust (issue 27, docs/design.md §12): a mission that reaches its scenario's max_time
before the last waypoint is not completed -- exit 4 in every runtime, with the same words -- while a run the user
shortened with --max-time is a partial run asked for (exit 0). (The other codes: 0 test_runtimes, 1 test_graph,
2 test_scenario, 3 test_contact and test_runtimes, 128 + N test_stopping.)"""

from __future__ import annotations

import pytest
import yaml

from test_runtimes import MISSION, RUNTIMES, launch_runtime


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    """test_runtimes' mission with a scenario max_time of 4 s: it cannot complete."""
    path = tmp_path_factory.mktemp("exits") / "unfinished.yaml"
    path.write_text(yaml.safe_dump({**MISSION, "name": "unfinished", "max_time": 4.0}))
    return path


@pytest.mark.parametrize("runtime", RUNTIMES)
def test_a_mission_not_completed_in_its_time_exits_4_with_the_same_line_in_every_runtime(short, tmp_path, runtime):
    result = launch_runtime(short, "los_pid", runtime, tmp_path / "u.mcap")
    assert result.returncode == 4, (result.returncode, result.stderr[-3000:])
    summary = result.stdout.strip().splitlines()[-1]
    assert summary.startswith("auv-launch: unfinished los_pid: max-time 4 s reached before the last waypoint: not "
                              "completed at t = 4.00 s; "), summary
    assert summary.endswith("(201 steps, none missing)"), summary


def test_a_run_shortened_with_max_time_is_a_partial_run_and_exits_0(tmp_path):
    path = tmp_path / "long.yaml"
    path.write_text(yaml.safe_dump(MISSION))
    result = launch_runtime(path, "los_pid", "direct", tmp_path / "p.mcap", "--max-time", "3")
    assert result.returncode == 0, result.stderr[-3000:]
    assert "max-time 3 s reached (--max-time, shorter than the scenario's 90 s: a partial run) at t = 3.00 s" \
        in result.stdout, result.stdout
