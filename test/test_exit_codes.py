"""Exit codes a script can trust (issue 27, docs/design.md §12): a mission that reaches its scenario's max_time
before the last waypoint is not completed -- exit 4 in every runtime, with the same words -- while a run the user
shortened with --max-time is a partial run asked for (exit 0); an avoidance that finds no track off an obstacle ends
the mission before a contact, exit 5 with its physical reason (issue 28). (The other codes: 0 test_runtimes, 1
test_graph, 2 test_scenario, 3 test_contact and test_runtimes, 128 + N test_stopping.)"""

from __future__ import annotations

import pytest
import yaml

from auv_bringup.bag_reader import BagReader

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


# an 8 m sphere whose surface is 3.4 m ahead of the hull at the start, dead ahead: no turn of a REMUS 100 (radius
# ~5 m) keeps it off at 1 m/s, and the sonar sees it from the first scan
SEEN_TOO_LATE = {"name": "seen_too_late", "surge_speed": 1.0, "acceptance_radius": 5.0, "safe_distance": 2.0,
                 "max_time": 120.0, "start": {"position": [0.0, 0.0, 20.0], "pitch": 0.0, "yaw": 0.0},
                 "waypoints": [[5, 0, 20], [80, 0, 20]], "obstacles": [{"center": [12.0, 0.0, 20.0], "radius": 8.0}],
                 "uncertainty": []}


@pytest.mark.parametrize("runtime", ["processes", "direct"])
def test_an_avoidance_that_cannot_keep_off_an_obstacle_exits_5_before_a_contact_with_its_reason(tmp_path, runtime):
    path = tmp_path / "late.yaml"
    path.write_text(yaml.safe_dump(SEEN_TOO_LATE))
    bag = tmp_path / "late.mcap"
    result = launch_runtime(path, "los_pid", runtime, bag)
    assert result.returncode == 5, (result.returncode, result.stdout[-2000:], result.stderr[-3000:])
    lines = [line for line in (result.stdout + result.stderr).splitlines() if line.startswith("auv-launch: ")]
    assert len(lines) == 1, lines                                          # one line, on stderr (a failed mission)
    summary = lines[0]
    assert summary.startswith("auv-launch: seen_too_late los_pid: avoidance infeasible at t = "), summary
    assert "seen too late, first 4.0 m away" in summary, summary
    assert "collision" not in result.stdout + result.stderr
    with BagReader(bag) as reader:
        assert reader.message_count > 0         # the bag is kept, readable
