"""``auv-report BAG [BAG ...] --out DIR``: the metrics of docs/design.md §11,
the figures of the paper's Figs. 3-6, a report.

The command only; each layer of the report is a module of its own:

- :mod:`auv_bringup.report_data` reads one bag into a ``MissionData`` of numpy arrays on the dynamics
  controller's 0.02 s grid, with the settings the run used (:mod:`auv_bringup.report_settings`: its fin limit,
  hull, MPC bounds and safe distance; a default assumed is a warning);
- :mod:`auv_bringup.report_metrics` (the metrics and the facts of a run), :mod:`auv_bringup.report_verdicts`
  (is a run the paper's scenario; the verdicts every run gets) and :mod:`auv_bringup.report_claims` (the
  paper's claims) are pure functions of those arrays and numbers, testable without bags;
- :mod:`auv_bringup.report_markdown` writes the text, :mod:`auv_bringup.report_figures` the plots;
- :func:`main` writes ``DIR/metrics.json``, ``DIR/fig3.png`` ... ``DIR/fig6.png`` and ``DIR/report.md``.

The paper's claims are judged only on bags of the paper's scenario (its waypoints, obstacles and safe distance,
config/scenarios/paper.yaml); a bag of another scenario gets the general verdicts instead.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from auv_bringup.bag_errors import BagError
from auv_bringup.config_files import default_config
from auv_bringup.report_claims import evaluate_claims
from auv_bringup.report_data import MissionData, load_mission
from auv_bringup.report_fidelity import fidelity_tables
from auv_bringup.report_markdown import figure_captions, publish, readme_problem, report_markdown
from auv_bringup.report_metrics import metrics, run_facts
from auv_bringup.report_verdicts import collision_banner
from auv_common.ament import ensure_own_prefix

PAPER_SCENARIO = default_config("scenarios/paper.yaml")  # as auv-launch's --params: where it runs, else installed


def _json_ready(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, list):
        return [_json_ready(item) for item in value]
    if isinstance(value, dict):
        return {key: _json_ready(item) for key, item in value.items()}
    return value


def write_report(missions: Sequence[MissionData], out: Path, notices: Sequence[str] = (), paper=None,
                 paper_note: str | None = None, figures: bool = True) -> dict[str, dict]:
    """Writes metrics.json, the figures (unless ``figures`` is false) and report.md under ``out``; returns the
    metrics and facts of each run.

    ``paper``: the paper's :class:`~auv_bringup.scenario.Scenario`; only the bags of that scenario are judged
    against the paper's claims (None: none is, ``paper_note`` says why)."""
    out.mkdir(parents=True, exist_ok=True)
    results = {m.name: {k: _json_ready(v) for k, v in {**metrics(m), **run_facts(m, paper, paper_note),
                                                        **fidelity_tables(m)}.items()}
               for m in missions}
    (out / "metrics.json").write_text(json.dumps(results, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    if figures:
        from auv_bringup.report_figures import write_figures

        write_figures(missions, out)
    claims = evaluate_claims({name: r for name, r in results.items() if r["scenario"] == "paper"})
    markdown = report_markdown(results, claims, figure_captions(missions) if figures else {}, notices)
    (out / "report.md").write_text(markdown + "\n", encoding="utf-8")
    return results


def _unique_names(paths: Sequence[Path]) -> list[str]:
    names, seen = [], {}
    for path in paths:
        stem = path.stem
        seen[stem] = seen.get(stem, 0) + 1
        names.append(stem if seen[stem] == 1 else f"{stem}-{seen[stem]}")
    return names


def main(argv: Sequence[str] | None = None) -> int:
    import matplotlib

    matplotlib.use("Agg")  # files only, never a window: chosen before the figures import pyplot
    ensure_own_prefix()
    parser = argparse.ArgumentParser(prog="auv-report",
                                     description="Metrics (docs/design.md §11), figures (the paper's "
                                     "Figs. 3-6) and a report comparing recorded missions.")
    parser.add_argument("bags", nargs="+", type=Path, metavar="BAG", help="MCAP bags recorded by auv-launch")
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="where to write the report")
    parser.add_argument("--publish", type=Path, metavar="DIR",
                        help="also copy the report and its figures here (docs/report: committed with the README)")
    parser.add_argument("--readme", type=Path, metavar="FILE",
                        help="replace the block between the report markers of this markdown file with the "
                             "claims and the figures of the published copy")
    parser.add_argument("--no-figures", action="store_true",
                        help="metrics.json and report.md only (a campaign of many runs; about 3 s less per report)")
    parser.add_argument("--paper-scenario", type=Path, metavar="FILE",
                        help="the paper's scenario: only bags of it (its waypoints, obstacles and safe distance) "
                             f"are judged against the paper's claims (default: {PAPER_SCENARIO}, if it is there)")
    args = parser.parse_args(argv)
    if args.no_figures and args.publish:
        print("auv-report: --publish needs the figures: leave out --no-figures", file=sys.stderr)
        return 2
    if args.readme is not None and args.publish is None:
        print("auv-report: --readme refreshes the block of a published report: add --publish DIR", file=sys.stderr)
        return 2
    problem = readme_problem(args.readme) if args.readme is not None else None
    if problem:  # before any bag is read: a wrong README costs no report
        print(f"auv-report: cannot publish: {problem}", file=sys.stderr)
        return 2
    from auv_bringup.scenario import ScenarioError, load_scenario

    paper, paper_note = None, None
    try:
        paper = load_scenario(args.paper_scenario or PAPER_SCENARIO)
    except ScenarioError as exc:
        if args.paper_scenario is not None:
            print(f"auv-report: {exc}", file=sys.stderr)
            return 2
        paper_note = (f"the paper's scenario is not here to compare with ({PAPER_SCENARIO} is looked for where "
                      f"auv-report runs, {Path.cwd()}, then as installed with auv_bringup; --paper-scenario FILE "
                      f"names it)")
    missions, notices, errors = [], [], []
    for path, name in zip(args.bags, _unique_names(args.bags), strict=True):
        try:
            mission, notice = load_mission(path, name)
        except BagError as exc:
            errors.append(str(exc))
            continue
        except Exception as exc:  # never a traceback for a bad file: one line naming it
            first = str(exc).splitlines()[0] if str(exc) else ""
            errors.append(f"{path}: unreadable ({type(exc).__name__}: {first})")
            continue
        if notice:
            print(f"auv-report: {notice}; using what is readable", file=sys.stderr)
            notices.append(notice)
        for warning in mission.warnings:  # a default assumed, or controllers and plant not of one vehicle
            print(f"auv-report: warning: {warning}", file=sys.stderr)
            notices.append(f"warning: {warning}")
        missions.append(mission)
    if errors:
        for error in errors:
            print(f"auv-report: {error}", file=sys.stderr)
        return 2
    try:
        results = write_report(missions, args.out, notices, paper, paper_note, figures=not args.no_figures)
    except OSError as exc:
        print(f"auv-report: {args.out}: cannot write ({exc.strerror or exc})", file=sys.stderr)
        return 2
    for name, r in results.items():  # the report is written all the same: exit 0 (the launcher owns the run's)
        banner = collision_banner(name, r)
        if banner:
            print("auv-report: " + banner.replace("**", "").replace("`", ""), file=sys.stderr)
    written = "metrics.json, report.md" + ("" if args.no_figures else ", fig3-fig6.png")
    print(f"auv-report: {len(missions)} bag(s) -> {args.out}/{written}")
    if args.publish:
        try:
            publish(args.out, args.publish, args.readme)
        except (OSError, ValueError) as exc:
            print(f"auv-report: cannot publish: {exc}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
