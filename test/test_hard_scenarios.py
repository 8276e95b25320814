"""The hard classes of issue 28, one small scenario each under config/scenarios/hard/ (docs/avoidance.md says what each
shows and why the paper's rule fails it): a sphere 8-15 m after a turn, on the inside of it; a sphere on a dive and
on a climb leg; a current across the legs after two turns; a box after a turn, a cylinder before a waypoint and a
box after it; a sphere in the corridor back from another; two in a row on opposite sides; the next sphere across the
front of the way back; two contacts coming head-on, drifting across; a contact crossing the leg after a turn and a
box coming head-on (whose motion only the registration of its faces measures). With the default avoidance (the
predictive rule and a fan fixed to the hull) every method completes each without contact, and the hull passes at 0.9
y_es at least -- where the paper's rule hit or grazed an obstacle in at least one method of every class but the last
three (test_the_papers_rule_fails_the_classes_it_was_shown_to_fail)."""

from __future__ import annotations

import functools

import pytest

from auv_bringup.direct import run_direct
from auv_bringup.scenario import load_scenario

from conftest import CONFIG, PARAMS_FILE, paper_rule

HARD = sorted((CONFIG / "scenarios" / "hard").glob("*.yaml"))
METHODS = ("los_pid", "los_smc", "mpc_smc")


@functools.cache
def result(name: str, method: str, rule: str = "predictive"):
    return run_direct(load_scenario(CONFIG / "scenarios" / "hard" / f"{name}.yaml"), method, PARAMS_FILE,
                      paper_rule() if rule == "paper" else [], stop_on_contact=False, log=lambda line: None)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("name", [path.stem for path in HARD])
def test_every_hard_scenario_is_passed_by_every_method_at_the_safe_distance(name, method):
    r = result(name, method)
    safe = load_scenario(CONFIG / "scenarios" / "hard" / f"{name}.yaml").safe_distance
    assert r.completed and not r.contacts and r.infeasible is None, (name, method, r)
    assert r.min_hull_clearance >= 0.9 * safe, (name, method, r.min_hull_clearance)


@pytest.mark.parametrize("name, method", [("after_turn", "los_pid"), ("after_turn", "los_smc"),
                                          ("box_turn", "los_pid"), ("current_turn", "los_smc"),
                                          ("dive", "mpc_smc"), ("two_in_a_row", "los_smc")])
def test_the_papers_rule_fails_the_classes_it_was_shown_to_fail(name, method):
    """The reproduction of each class (docs/avoidance.md): with the paper's rule and a level fan the hull touches an
    obstacle -- so that a scenario that stopped showing its class would be seen."""
    assert result(name, method, "paper").contacts, (name, method)
