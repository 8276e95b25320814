"""Campaigns (issue 18; docs/design.md §15): the campaign file's checks, reproducible samples that are plain
scenarios, the statistics, a run on a Dask cluster with its failures, resume and report, and the campaign's
direct rows equal to the node graph's on the same sample files."""

from __future__ import annotations

import json
import math
import os
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from auv_bringup.campaign import (
    RESULTS_LOG,
    RESULTS_TABLE,
    against_rows,
    main,
    mission_digest,
    run_campaign,
    run_task,
    traceback_tail,
    write_table,
)
from auv_bringup.campaign_config import CampaignError, load_campaign, parse_campaign
from auv_bringup.campaign_report import (
    campaign_markdown,
    comparison_lines,
    method_summary,
    sign_test,
    wilson_interval,
    write_campaign_report,
)
from auv_bringup.campaign_sampling import _bounding_radius, draw_sample, write_sample
from auv_bringup.scenario import load_scenario

from conftest import CONFIG, PAPER_RULE_SET, PARAMS_FILE, REPO, VEHICLE_FILE, next_domain_id

# a short base (~45 s of simulation): two legs at 5 m depth, its obstacles drawn anew in every sample
BASE = {"name": "short", "surge_speed": 1.0, "acceptance_radius": 5.0, "safe_distance": 2.0, "max_time": 120.0,
        "start": {"position": [0.0, 0.0, 5.0], "pitch": 0.0, "yaw": 0.0},
        "waypoints": [[5, 0, 5], [30, 0, 5], [30, 15, 5]]}
DRAW = {"obstacles": {"count": [1, 2], "radius": [1.5, 2.5], "along": [0.5, 0.8], "beside": [-1, 1]},
        "moving": {"probability": 0.5, "speed": [0.1, 0.3]}, "start": {"offset": [0, 1], "heading": [-0.2, 0.2]},
        "surge_speed": [0.9, 1.1], "uncertainty_scale": [0.8, 1.2],
        "sonar": {"range_noise": [0, 0.02], "dropout_probability": [0, 0.1]}, "current": {"speed": [0, 0.1]}}


def campaign_file(tmp_path: Path, **changes) -> Path:
    base = tmp_path / "base.yaml"
    base.write_text(yaml.safe_dump(BASE))
    doc = {"name": "test", "base": "base.yaml", "methods": ["los_smc", "mpc_smc"], "samples": 2, "seed": 7,
           "time_limit": 120, "draw": DRAW} | changes
    path = tmp_path / "campaign.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


BAD = [
    ("unknown key", {"sampels": 3}, "sampels: unknown key"),
    ("unknown method", {"methods": ["los_smc", "pid"]}, "methods[1]: unknown method 'pid'"),
    ("no methods", {"methods": []}, "methods: needs at least one method"),
    ("a method twice", {"methods": ["los_smc", "los_smc"]}, "methods: lists a method twice"),
    ("zero samples", {"samples": 0}, "samples: must lie within [1, 100000]"),
    ("fractional seed", {"seed": 1.5}, "seed: must be an integer"),
    ("base missing", {"base": "nowhere.yaml"}, "base: "),
    ("range backwards", {"draw": {"surge_speed": [1.2, 0.8]}}, "draw.surge_speed: low 1.2 is above high 0.8"),
    ("range of three", {"draw": {"surge_speed": [0.8, 1.0, 1.2]}}, "draw.surge_speed: must be a number or a range"),
    ("dropout beyond 1", {"draw": {"sonar": {"dropout_probability": [0, 1.5]}}},
     "draw.sonar.dropout_probability: must lie within [0, 1]"),
    ("fractional count", {"draw": {"obstacles": {**DRAW["obstacles"], "count": [1, 2.5]}}},
     "draw.obstacles.count: must be whole numbers"),
    ("moving without obstacles", {"draw": {"moving": DRAW["moving"]}}, "draw.moving: needs draw.obstacles"),
    ("unknown draw", {"draw": {"wind": [0, 1]}}, "draw.wind: unknown key"),
    ("negative time limit", {"time_limit": -1}, "time_limit: must be positive"),
]


@pytest.mark.parametrize("case, changes, message", BAD, ids=[case for case, _, _ in BAD])
def test_a_bad_campaign_is_one_line_naming_the_key_and_exit_2(tmp_path, capsys, case, changes, message):
    path = campaign_file(tmp_path, **changes)
    with pytest.raises(CampaignError, match=f"^campaign.yaml: {__import__('re').escape(message)}"):
        load_campaign(path)
    assert main([str(path), "--out", str(tmp_path / "out")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and not (tmp_path / "out").exists()


def test_broken_yaml_and_a_missing_file_are_one_line_errors(tmp_path, capsys):
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: [unclosed\n")
    for path, message in ((broken, "broken.yaml line 2: not valid YAML"), (tmp_path / "none.yaml", "cannot read")):
        assert main([str(path), "--out", str(tmp_path / "out")]) == 2
        assert message in capsys.readouterr().err


def test_samples_are_reproducible_plain_scenarios_whatever_the_sample_count(tmp_path):
    campaign = load_campaign(campaign_file(tmp_path))
    more = parse_campaign(yaml.safe_load(campaign_file(tmp_path, samples=50).read_text()), "more.yaml", tmp_path)
    drawn = [draw_sample(campaign, k) for k in range(3)]
    assert [draw_sample(more, k) for k in range(3)] == drawn           # sample k is its own draw
    assert drawn[0] != drawn[1] and len({json.dumps(s.scenario) for s in drawn}) == 3
    path = write_sample(drawn[1], tmp_path / "samples", PARAMS_FILE)
    first = path.read_text().splitlines()[0]
    assert first.startswith("# auv-launch --scenario ") and "--set sonar.range_noise=" in first
    assert load_scenario(path) == drawn[1].parsed()                   # the file is a scenario auv-launch reads
    assert {"surge_speed", "obstacles", "range_noise_m", "current_speed_mps"} <= set(drawn[1].drawn)


def test_the_hard_campaigns_draws_are_passable_obstacles_never_meet_and_the_current_is_stemmed():
    """What the sampler learnt from the pilots of the hard campaign (issue 28): two drawn obstacles -- moving or
    still -- keep a passable gap (2 y_es + 2 m between their bounding circles) over the whole mission, not only
    where they are placed; a moving one is not on a waypoint when the vehicle gets there; the current is at most
    0.4 u_d (draw.current.of_surge), so that the vehicle stems it with a margin."""
    campaign = load_campaign(CONFIG / "campaigns" / "hard.yaml")
    moving = 0
    for k in range(30):
        sample = draw_sample(campaign, k)
        scenario = sample.parsed()
        doc = sample.scenario
        assert math.hypot(*doc["current"]["velocity"][:2]) <= 0.4 * doc["surge_speed"] + 1e-3, k
        times = np.linspace(0.0, doc["max_time"], 400)
        tracks = []
        for obstacle in doc["obstacles"]:
            centre = np.array((obstacle.get("center") or obstacle["center"])[:2], dtype=float)
            velocity = np.array(obstacle.get("velocity", (0.0, 0.0, 0.0))[:2], dtype=float)
            moving += bool(velocity.any())
            tracks.append((centre + times[:, None] * velocity, _bounding_radius(obstacle)))
        for i, (first, reach) in enumerate(tracks):
            for second, other in tracks[i + 1:]:
                gap = np.min(np.linalg.norm(first - second, axis=1)) - reach - other
                assert gap >= 2 * scenario.safe_distance + 2.0 - 0.05, (k, gap)
    assert moving >= 5   # the check saw moving obstacles


def test_the_wilson_interval_and_the_sign_test_give_the_textbook_values():
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.27753), abs=1e-5)
    assert wilson_interval(5, 10) == pytest.approx((0.23659, 0.76341), abs=1e-5)
    assert wilson_interval(10, 10) == pytest.approx((0.72247, 1.0), abs=1e-5)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    # 9 of 10 pairs one way: P(X ≤ 1 | n = 10, p = ½) = 11/1024, two-sided 22/1024; ties left out
    assert sign_test([1.0] * 9 + [-1.0, 0.0]) == (9, 1, pytest.approx(22 / 1024))
    assert sign_test([0.0, 0.0]) == (0, 0, 1.0)


@pytest.fixture(scope="module")
def campaign_run(tmp_path_factory):
    """The test campaign (2 samples × 2 methods) on an in-process Dask cluster of 2 workers (processes=False),
    then resumed."""
    from distributed import Client, LocalCluster

    tmp_path = tmp_path_factory.mktemp("campaign")
    campaign = load_campaign(campaign_file(tmp_path))
    out = tmp_path / "out"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        rows = run_campaign(campaign, out, PARAMS_FILE, client=client, keep_worst=1)
        logged = (out / RESULTS_LOG).read_text()
        resumed = run_campaign(campaign, out, PARAMS_FILE, resume=True, client=client, keep_worst=1)
        # another seed draws other missions: resumed over the first campaign's rows, it must rerun them all
        (tmp_path / "other").mkdir()
        (tmp_path / "other" / RESULTS_LOG).write_text(logged)
        reseeded = replace(campaign, seed=campaign.seed + 1, samples=1)
        changed = run_campaign(reseeded, tmp_path / "other", PARAMS_FILE, resume=True, client=client, keep_worst=0)
    # the same samples with the paper's rule (--set-file config/sets/paper_rule.yaml), on one worker thread: on two
    # threads of one process a paper-set row once read avoidance_rule 'predictive' (1 run in 3, 2026-12-24) --
    # state shared between threads in a mission, a follow-up; the campaigns' workers are processes of one thread
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        paper = run_campaign(campaign, tmp_path / "paper", PARAMS_FILE, client=client, keep_worst=0,
                             parameter_sets=[PAPER_RULE_SET])
    return campaign, out, rows, logged, resumed, reseeded, changed, paper


def test_a_campaign_runs_every_sample_and_method_on_dask_and_resume_runs_nothing_again(campaign_run):
    campaign, out, rows, logged, resumed, reseeded, changed, _ = campaign_run
    assert [(r["sample"], r["method"]) for r in rows] == [(k, m) for k in range(2) for m in campaign.methods]
    # every mission ran (a collision is a result: sample 0's contact crosses the second leg just after the turn)
    assert all(r["status"] == "ok" and isinstance(r["collision"], bool) for r in rows), rows
    assert all(isinstance(r["min_hull_clearance_m"], float) and "surge_speed" in r for r in rows)
    assert sum(r["completed"] for r in rows) >= 2
    assert (out / RESULTS_LOG).read_text() == logged and resumed == rows   # nothing ran twice
    # resumed with another seed over the first campaign's rows: its missions differ, so they ran; none of the old
    # rows (sample 0 too) was taken for them
    vehicle = Path(__file__).resolve().parents[1] / "config" / "vehicle" / "remus100.yaml"
    assert [r["digest"] for r in changed] == [mission_digest(draw_sample(reseeded, 0), m, PARAMS_FILE, vehicle)
                                              for m in campaign.methods]
    assert [r["digest"] for r in changed] != [r["digest"] for r in rows[:2]]
    assert [r["min_hull_clearance_m"] for r in changed] != [r["min_hull_clearance_m"] for r in rows[:2]]
    assert sorted(p.name for p in (out / "samples").iterdir()) == [f"sample-{k:04d}.yaml" for k in range(2)]
    # the worst sample's bag is kept, one per method (keep_worst=1)
    worst = {m: min((r for r in rows if r["method"] == m), key=lambda r: r["min_hull_clearance_m"])["sample"]
             for m in campaign.methods}
    assert sorted(p.name for p in (out / "bags").iterdir()) == sorted(
        f"sample-{k:04d}-{m}.mcap" for m, k in worst.items())
    kept = {(r["sample"], r["method"]): r.get("bag") for r in rows if "bag" in r}
    assert kept == {(k, m): f"bags/sample-{k:04d}-{m}.mcap" for m, k in worst.items()}


def test_a_worst_bag_that_cannot_be_written_is_said_in_the_report_never_linked(campaign_run, tmp_path, monkeypatch):
    """auv-campaign without the ament index once left 78-byte bags and linked each as "its bag". A rerun whose
    bag cannot be written (here its writer refuses) is named in the row and in campaign.md; a bag already whole
    (a resumed campaign) is kept, not made again."""
    from distributed import Client, LocalCluster

    from auv_bringup import bag_writer
    from auv_bringup.bag_errors import BagError
    from auv_bringup.campaign import _keep_worst_bags, bag_problem

    campaign, out, rows, *_ = campaign_run
    samples = [draw_sample(campaign, k) for k in range(campaign.samples)]
    paths = {s.index: write_sample(s, tmp_path / "samples", PARAMS_FILE) for s in samples}
    fresh = [{key: value for key, value in r.items() if key not in ("bag", "bag_error")} for r in rows]
    vehicle = str(Path(__file__).resolve().parents[1] / "config" / "vehicle" / "remus100.yaml")

    def refuses(self, path, *args, **kwargs):
        raise BagError(f"{path}: cannot write (a test's refusal)")

    monkeypatch.setattr(bag_writer.BagWriter, "__init__", refuses)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        _keep_worst_bags(client, fresh, samples, paths, PARAMS_FILE, campaign, tmp_path / "bags", 1, vehicle)
        failed = [r for r in fresh if "bag_error" in r]
        assert failed and all("a test's refusal" in r["bag_error"] for r in failed), fresh
        assert not any("bag" in r for r in fresh)
        report = campaign_markdown(campaign, fresh, PARAMS_FILE)
        assert "(**no bag**: the rerun with a bag failed: BagError: " in report and "its bag:" not in report
        # the first campaign's whole bags are kept as they are, without a rerun (the writer would refuse)
        again = [{key: value for key, value in r.items() if key not in ("bag", "bag_error")} for r in rows]
        _keep_worst_bags(client, again, samples, paths, PARAMS_FILE, campaign, out / "bags", 1, vehicle)
        assert [r.get("bag") for r in again] == [r.get("bag") for r in rows]
        assert not any("bag_error" in r for r in again)
    assert bag_problem(tmp_path / "absent.mcap") == "not written"


def test_the_table_and_the_report_hold_every_row_rates_comparisons_and_replay_commands(campaign_run, tmp_path):
    campaign, out, rows, *_ = campaign_run
    columns = write_table(rows, tmp_path / RESULTS_TABLE)
    import csv

    table = list(csv.DictReader((tmp_path / RESULTS_TABLE).open()))
    assert len(table) == len(rows) and {"sample", "method", "status", "min_hull_clearance_m", "surge_speed",
                                        "rudder_mse_deg2", "launch_sets"} <= set(columns)
    report = write_campaign_report(campaign, rows, tmp_path, PARAMS_FILE).read_text()
    ran = [r for r in rows if r["method"] == "los_smc"]
    done, hit = sum(r["completed"] for r in ran), sum(r["collision"] for r in ran)
    (c0, c1), (h0, h1) = wilson_interval(done, len(ran)), wilson_interval(hit, len(ran))
    assert (f"| los_smc | {len(ran)} | 0 | {done}/{len(ran)} = {done / len(ran):.1%} [{c0:.1%}, {c1:.1%}] | "
            f"{hit}/{len(ran)} = {hit / len(ran):.1%} [{h0:.1%}, {h1:.1%}] |") in report
    assert "| min_hull_clearance_m | los_smc | mpc_smc |" in report
    assert "`auv-launch --scenario " in report and "--method mpc_smc --set sonar.range_noise=" in report
    assert (tmp_path / "rates.png").stat().st_size > 10_000 and (tmp_path / "distributions.png").exists()


def test_a_parameter_set_runs_every_mission_and_the_same_samples_are_compared_pair_by_pair(campaign_run):
    """--set-file config/sets/paper_rule.yaml: every row ran the paper's rule, says so in its replay command and
    in its digest; --against compares the two campaigns sample by sample, and refuses one of other samples."""
    campaign, out, rows, *_, paper = campaign_run
    assert {r["avoidance_rule"] for r in rows} == {"predictive"} and {r["avoidance_rule"] for r in paper} == {"paper"}
    assert all(r["launch_sets"].startswith(f"--set-file {PAPER_RULE_SET.resolve()} --set sonar.") for r in paper)
    assert not {r["digest"] for r in rows} & {r["digest"] for r in paper}
    theirs = against_rows(campaign, out.parent / "paper")
    assert [(r["sample"], r["method"], r["digest"]) for r in theirs] == [
        (r["sample"], r["method"], r["digest"]) for r in paper]
    report = campaign_markdown(campaign, rows, PARAMS_FILE, against=("the paper's rule", theirs))
    assert "## Against the paper's rule (the same samples; sign test, two-sided)" in report
    for m in campaign.methods:
        here = [r for r in rows if r["method"] == m]
        there = [r for r in paper if r["method"] == m]
        hits = sum(r["collision"] for r in here), sum(r["collision"] for r in there)
        assert f"| {m} | collision | {hits[0]} | {hits[1]} | {len(here)} |" in report
    with pytest.raises(CampaignError, match="sample-0000.yaml is not this campaign's"):
        against_rows(campaign, out.parent / "other")
    with pytest.raises(CampaignError, match="no results.jsonl"):
        against_rows(campaign, out.parent / "samples-of-none")
    # a pilot (--samples 1) against the whole run: the rows of the sample both have, checked as the others are
    pilot = replace(campaign, samples=1)
    assert [(r["sample"], r["method"], r["digest"]) for r in against_rows(pilot, out.parent / "paper")] == [
        (r["sample"], r["method"], r["digest"]) for r in paper if r["sample"] == 0]
    with pytest.raises(CampaignError, match="sample-0000.yaml is not this campaign's"):
        against_rows(pilot, out.parent / "other")


def test_a_pilot_of_the_first_samples_is_the_whole_campaigns_first_and_a_bad_count_is_one_line(tmp_path, capsys):
    """--samples N: the first N samples, drawn as the whole campaign draws them; outside 1..samples, exit 2 and one
    line naming the flag before anything is written."""
    path = campaign_file(tmp_path)
    campaign = load_campaign(path)
    pilot = replace(campaign, samples=1)
    assert draw_sample(pilot, 0).scenario == draw_sample(campaign, 0).scenario
    for count in ("0", str(campaign.samples + 1), "-3"):
        assert main([str(path), "--out", str(tmp_path / "out"), "--samples", count]) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and f"--samples {count}: must be 1 to {campaign.samples}" in lines[0], lines
        assert not (tmp_path / "out").exists()


def test_a_held_out_draw_and_some_methods_are_chosen_by_flags_and_a_bad_one_is_one_line(tmp_path, capsys):
    """--seed S: the samples the file would draw with seed S (a held-out set), recorded as the campaign's seed;
    --methods: some of the file's methods only; a seed out of range, a method not the file's or named twice: exit 2
    and one line naming the flag before anything is written."""
    from auv_bringup.campaign import chosen_campaign, parse_args

    path = campaign_file(tmp_path)
    campaign = load_campaign(path)
    held_out = chosen_campaign(campaign, parse_args([str(path), "--out", "x", "--seed", "8", "--samples", "1"]))
    assert (held_out.seed, held_out.samples, held_out.methods) == (8, 1, campaign.methods)
    assert draw_sample(held_out, 0).scenario == draw_sample(load_campaign(campaign_file(tmp_path, seed=8)),
                                                            0).scenario
    assert draw_sample(held_out, 0).scenario != draw_sample(campaign, 0).scenario
    one = chosen_campaign(campaign, parse_args([str(path), "--out", "x", "--methods", "mpc_smc"]))
    assert one.methods == ("mpc_smc",) and one.seed == campaign.seed
    for flag, value, message in (("--seed", "-1", "--seed -1: must be 0 to 2147483647"),
                                 ("--seed", str(2 ** 31), f"--seed {2 ** 31}: must be 0 to 2147483647"),
                                 ("--methods", "los_pid", "--methods los_pid: must be some of campaign.yaml's"),
                                 ("--methods", "mpc_smc,mpc_smc", "--methods mpc_smc,mpc_smc: must be some of"),
                                 ("--methods", "", "--methods : must be some of")):
        assert main([str(path), "--out", str(tmp_path / "out"), flag, value]) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and message in lines[0], lines
        assert not (tmp_path / "out").exists()


def test_a_rows_digest_carries_the_code_so_a_campaign_resumed_after_a_change_reruns(tmp_path):
    """--resume reuses a row only for the very mission it ran, the code included: a campaign resumed after a
    change to the rule would otherwise report two rules' rows as one."""
    from auv_bringup.campaign import _package_roots, code_fingerprint

    package = tmp_path / "auv_guidance"
    (package / "sub").mkdir(parents=True)
    (package / "law.py").write_text("GAIN = 0.2\n")
    (package / "sub" / "rule.py").write_text("MARGIN = 0.4\n")
    before = code_fingerprint([package])
    assert code_fingerprint([package]) == before and len(before) == 16
    (package / "sub" / "rule.py").write_text("MARGIN = 1.0\n")
    changed = code_fingerprint([package])
    assert changed != before
    (package / "sub" / "rule.py").rename(package / "rule.py")  # the same bytes elsewhere: other code
    assert code_fingerprint([package]) not in (before, changed)
    sample = draw_sample(load_campaign(campaign_file(tmp_path)), 0)
    assert (mission_digest(sample, "los_smc", PARAMS_FILE, VEHICLE_FILE, code=before)
            != mission_digest(sample, "los_smc", PARAMS_FILE, VEHICLE_FILE, code=changed))
    # by default, the installed packages the missions run: every package of src/ (a package split off later too),
    # each with its sources
    assert sorted(root.name for root in _package_roots()) == sorted(
        p.name for p in (REPO / "src").iterdir() if (p / "package.xml").is_file())
    assert all((root / "__init__.py").is_file() for root in _package_roots())
    assert mission_digest(sample, "los_smc", PARAMS_FILE, VEHICLE_FILE) == mission_digest(
        sample, "los_smc", PARAMS_FILE, VEHICLE_FILE, code=code_fingerprint())


def result_row(sample: int, method: str = "los_smc", **values) -> dict:
    return {"sample": sample, "method": method, "status": "ok", "safe_distance_m": 2.0, **values}


def test_the_clearance_kept_and_the_infeasible_are_counted_against_the_safe_distance():
    rows = [result_row(0, min_hull_clearance_m=0.99, completed=True),
            result_row(1, min_hull_clearance_m=1.0, completed=True),
            result_row(2, min_hull_clearance_m=2.4, completed=False, infeasible="no track off obstacle 2"),
            result_row(3, min_hull_clearance_m=-0.1, collision=True), result_row(4, status="failed")]
    s = method_summary(rows, "los_smc")
    assert (s["missions"], s["errors"], s["ran"], s["completed"], s["collided"], s["infeasible"]) == (5, 1, 4, 2, 1, 1)
    assert (s["held"], s["held_of"]) == (2, 4) and s["held_ci"] == wilson_interval(2, 4)
    assert s["median_ratio"] == pytest.approx((0.495 + 0.5) / 2) and s["least_ratio"] == pytest.approx(-0.05)


def test_the_comparison_counts_discordant_pairs_and_costs_only_where_both_completed():
    here = [result_row(k, completed=True, collision=False, min_hull_clearance_m=2.0, mission_time_s=100.0 + k)
            for k in range(9)] + [result_row(9, completed=False, collision=True, min_hull_clearance_m=-0.2,
                                      mission_time_s=10.0)]
    there = [result_row(k, completed=k % 2 == 0, collision=k % 2 == 1, min_hull_clearance_m=1.0,
                        mission_time_s=90.0) for k in range(10)]
    lines = comparison_lines(["los_smc"], here, there, "before")
    # collisions: here 1 (sample 9), there 5 (1, 3, 5, 7, 9); discordant pairs 1, 3, 5, 7 all "there higher"
    assert "| los_smc | collision | 1 | 5 | 10 | 0 | 4 | 0.125 |" in lines
    # the mission time on the samples both completed: 0, 2, 4, 6, 8 (sample 9 left out: a contact here)
    assert "| los_smc | mission_time_s (median) | 104 | 90 | 5 | 5 | 0 | 0.0625 |" in lines  # 100, 102, ..., 108
    assert "| los_smc | min_hull_clearance_m (median) | 2 | 1 | 10 | 9 | 1 | 0.0215 |" in lines


def test_a_mission_that_raises_or_runs_out_of_time_is_a_failed_row_not_a_failed_campaign(tmp_path):
    campaign = load_campaign(campaign_file(tmp_path))
    sample = draw_sample(campaign, 0)
    path = str(write_sample(sample, tmp_path / "samples", PARAMS_FILE))
    late = run_task(sample, path, "mpc_smc", str(PARAMS_FILE), 1e-6, None)
    assert late["status"] == "timeout" and "wall-clock limit" in late["error"]
    broken = run_task(sample, path, "mpc_smc", str(tmp_path / "no-params.yaml"), 60.0, None)
    assert broken["status"] == "failed" and broken["error"].startswith("LaunchError: ")
    tail = broken["traceback"]
    assert tail.splitlines()[0] in ("Traceback (most recent call last):", "…") and "  File " in tail
    assert tail.rstrip().endswith("no-params.yaml: cannot read: No such file or directory")


def test_a_long_traceback_keeps_its_last_whole_lines():
    frames = "".join(f'  File "/a/very/long/install/path/{k:04d}/module.py", line {k}, in f\n' for k in range(40))
    text = "Traceback (most recent call last):\n" + frames + "ValueError: the error\n"
    tail = traceback_tail(text, 300)
    assert len(tail) <= 300 and tail.startswith("…\n  File ") and tail.endswith("ValueError: the error\n")
    assert set(tail.splitlines()[1:]) <= set(text.splitlines())
    assert traceback_tail("short", 300) == "short"


def test_a_sample_through_the_node_graph_gives_the_campaigns_direct_metrics(campaign_run, tmp_path):
    """The trust test: a campaign sample file with its --set overrides through auv-launch --runtime processes
    (DDS, one process per node) gives the row the campaign's direct task gave, every metric but wall times."""
    from auv_bringup.report_data import load_mission
    from auv_bringup.report_metrics import metrics, run_facts

    campaign, out, rows, *_ = campaign_run
    row = next(r for r in rows if r["sample"] == 1 and r["method"] == "los_smc")
    bag = tmp_path / "graph.mcap"
    command = ["auv-launch", "--scenario", row["scenario_file"], "--params", str(PARAMS_FILE), "--method", "los_smc",
               *row["launch_sets"].split(), "--bag", str(bag), "--runtime", "processes"]
    env = dict(os.environ, ROS_DOMAIN_ID=str(next_domain_id()), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    data = load_mission(bag)[0]
    graph = {**metrics(data), **run_facts(data, None, "a campaign sample")}
    compared = 0
    for key, value in row.items():
        if key in graph and not key.startswith("guidance_step_ms"):
            theirs = graph[key]
            same = theirs == value or (isinstance(value, float) and math.isnan(value) and math.isnan(theirs))
            assert same, (key, value, theirs)
            compared += 1
    assert compared > 30
