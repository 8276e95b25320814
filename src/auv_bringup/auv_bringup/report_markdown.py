"""report.md and the README's report block: the collision banners, the collision and clearance lines, the metrics
side by side, the paper's claims beside ours, the general verdicts, the figures and their captions.

Text only, from the runs' metrics (metrics.json), the claims and the figures' captions; no bag, no plotting.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

from auv_bringup import report_verdicts as verdicts
from auv_bringup.report_claims import Claim, fmt
from auv_bringup.report_data import MissionData, distinct_fin_limits, distinct_obstacles
from auv_bringup.report_metrics import FACTS
from auv_bringup.report_settings import fin_limit_text
from auv_bringup.report_windows import SETTLING_TIME

FIGURES = {
    "fig3": "Fig. 3: the path in 3-D, its horizontal projection, {closeups}, its vertical projection",
    "fig4": "Fig. 4: lateral error y_e and penalty y_ed, vertical error z_e, pitch and yaw errors",
    "fig5": "Fig. 5: propeller speed, stern-plane and rudder angles ({limits} limits dashed)",
    "fig6": "Fig. 6: surge, sway, heave; pitch and yaw rates against their setpoints and the MPC bounds; "
            "the stability-constraint value",
}
# the metrics measured on the tracking windows (tracking_mask), and the share of the mission those cover
TRACKING_METRICS = ("cross_track_rms_m", "vertical_rms_m", "max_cross_track_m", "max_vertical_m")
TRACKED_FRACTION = "tracked_fraction"
README_START, README_END = "<!-- report:start -->", "<!-- report:end -->"
# the per-switch and per-leg lists of metrics.json (auv_bringup.report_fidelity): tables of their own in report.md,
# not in the README's block
TABLES = ("leg_switches", "leg_steady_states")
TABLE_SECTIONS = ("Leg switches", "Steady state per leg")
PUBLISHED = ("report.md", "metrics.json", "fig3.png", "fig4.png", "fig5.png", "fig6.png")


def figure_caption(name: str, obstacles: int = 2, fin_limits: Sequence[float] = ()) -> str:
    """The caption of a figure; Fig. 3 names its close-ups, one per obstacle, Fig. 5 the runs' fin limits (rad)."""
    closeups = {0: "no obstacle to close up on", 1: "the obstacle close up", 2: "both obstacles close up"}
    closeup = closeups.get(obstacles, f"all {obstacles} obstacles close up")
    limits = ", ".join(fin_limit_text(limit) for limit in fin_limits) or "the fin"
    return FIGURES.get(name, name).replace("{closeups}", closeup).replace("{limits}", limits)


def figure_captions(missions: Sequence[MissionData]) -> dict[str, str]:
    """{name: caption} of the report's figures of ``missions``."""
    obstacles, limits = len(distinct_obstacles(missions)), distinct_fin_limits(missions)
    return {name: figure_caption(name, obstacles, limits) for name in FIGURES}


def _metric_cell(r: dict, key: str) -> str:
    if r.get("no_tracking_window"):
        if key in TRACKING_METRICS:
            return "no tracking window"
        if key == TRACKED_FRACTION:
            return f"{fmt(r.get(key), 4)}: {verdicts.tracking_note(SETTLING_TIME)}"
    return fmt(r.get(key), 4)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def report_markdown(results: dict[str, dict], claims: Sequence[Claim], figures: Mapping[str, str] | Iterable[str],
                    notices: Sequence[str] = ()) -> str:
    """report.md: any collision first, the collision and clearance of each paper-scenario run, the metrics side by
    side, the paper's claims beside ours (judged on the paper-scenario runs only), the general verdicts of the
    runs of other scenarios, the figures (``figures``: name -> caption, or names)."""
    names = list(results)
    paper = [n for n in names if results[n].get("scenario") == "paper"]
    other = [n for n in names if n not in paper]
    keys = [key for key in dict.fromkeys(key for r in results.values() for key in r)
            if key not in FACTS and key not in TABLES]
    lines = ["# auv-pathfollow report", ""]
    banners = [b for b in (verdicts.collision_banner(n, results[n]) for n in names) if b]
    for banner in banners:  # each its own quote: one after another, they would run into one paragraph
        lines += [f"> {banner}", ""]
    lines += ["Metrics of docs/design.md §11 over each recorded mission "
              "at the controller's 0.02 s rate; tracking errors "
              f"exclude the first {SETTLING_TIME:g} s, the {SETTLING_TIME:g} s after each leg switch, avoidance "
              f"(y_ed ≠ 0) and the {SETTLING_TIME:g} s after each release.", ""]
    if notices:
        lines += [f"> {notice}" for notice in notices] + [""]
    if paper:
        lines += ["## Collision and clearance", ""] + [verdicts.safety_line(n, results[n]) for n in paper] + [""]
    lines += ["## Metrics", "", "| metric | " + " | ".join(names) + " |",
              "|---|" + "---:|" * len(names)]
    for key in keys:
        lines.append(f"| `{key}` | " + " | ".join(_cell(_metric_cell(results[n], key)) for n in names) + " |")
    if paper:
        lines += ["", "## The paper's claims", "", "| claim | paper | ours | verdict |", "|---|---|---|---|"]
        for c in claims:
            cells = (_cell(cell) for cell in (c.claim, c.paper, c.ours))
            lines.append("| " + " | ".join(cells) + f" | **{c.verdict}** |")
        if other:
            lines += ["", "Judged on " + ", ".join(f"`{n}`" for n in paper) + " only: the other runs are not of "
                      "the paper's scenario (see the general verdicts)."]
        if not other:
            lines += _fidelity_tables(results, paper)
    if other:
        lines += ["", "## General verdicts", "",
                  "Not of the paper's scenario (its waypoints, obstacles and safe distance), so the paper's claims "
                  "are not judged on these runs:", ""]
        lines += [f"- `{n}`: {results[n].get('scenario_note') or 'not recognised'}" for n in other]
        columns = verdicts.GENERAL_COLUMNS
        lines += ["", "| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
        for n in other:
            lines.append("| " + " | ".join(_cell(cell) for cell in verdicts.general_verdicts(n, results[n])) + " |")
        lines += _fidelity_tables(results, names)  # every run's, the paper's and the others'
    captions = figures if isinstance(figures, Mapping) else {name: figure_caption(name) for name in figures}
    if captions:
        lines += ["", "## Figures", ""]
    for name, caption in captions.items():
        lines += [f"### {caption}", "", f"![{name}]({name}.png)", ""]
    return "\n".join(lines)


def _number(value, digits: int = 3) -> str:
    return "—" if value is None else f"{value:.{digits}g}"


def _fidelity_tables(results: dict[str, dict], names: Sequence[str]) -> list[str]:
    """The leg switches and the legs' steady states of the runs ``names`` (docs/design.md §11)."""
    from auv_bringup.report_fidelity import CAPTURED_ERROR, STEADY_WINDOW, SWITCH_WINDOW

    switches = [(n, row) for n in names for row in results[n].get("leg_switches") or ()]
    legs = [(n, row) for n in names for row in results[n].get("leg_steady_states") or ()]
    lines = []
    if switches:
        lines += ["", f"## {TABLE_SECTIONS[0]}", "",
                  f"Each switch to a new leg: the errors to close, how far each went past the new leg (— : it "
                  f"started within {CAPTURED_ERROR:g} m), the time until |y_e| and |z_e| stayed below "
                  f"{CAPTURED_ERROR:g} m (— : never, or avoiding), the RMS of y_e over the {SWITCH_WINDOW:g} s after "
                  f"the switch; a switch during avoidance is not measured.", "",
                  "| run | t (s) | leg | y_e at switch (m) | z_e at switch (m) | overshoot y_e (m) | overshoot z_e (m) "
                  "| capture (s) | y_e RMS (m) |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for n, row in switches:
            if row["avoiding"] and row["cross_track_rms"] is None:
                lines.append(f"| {n} | {row['time']:.1f} | {row['leg']} | avoiding | | | | | |")
                continue
            lines.append(f"| {n} | {row['time']:.1f} | {row['leg']} | {_number(row['initial_cross_track'])} | "
                         f"{_number(row['initial_vertical'])} | {_number(row['cross_overshoot'])} | "
                         f"{_number(row['vertical_overshoot'])} | {_number(row['capture_time'])} | "
                         f"{_number(row['cross_track_rms'])}" + (" (avoiding)" if row["avoiding"] else "") + " |")
    if legs:
        lines += ["", f"## {TABLE_SECTIONS[1]}", "",
                  f"Each leg's last {STEADY_WINDOW:g} s (avoidance left out): the mean errors and velocities; "
                  f"settled: those seconds lie in the tracking windows and the errors stay below "
                  f"{CAPTURED_ERROR:g} m (docs/design.md §11 explains the depth bias on the inclined legs).", "",
                  "| run | leg | slope (°) | mean y_e (m) | mean z_e (m) | mean v (m/s) | mean w (m/s) | settled |",
                  "|---|---:|---:|---:|---:|---:|---:|---|"]
        for n, row in legs:
            slope = row["path_slope"]
            lines.append(f"| {n} | {row['leg']} | {'—' if slope is None else f'{math.degrees(slope):.1f}'} | "
                         f"{row['mean_cross_track']:+.3f} | {row['mean_vertical']:+.3f} | {row['mean_sway']:+.4f} | "
                         f"{row['mean_heave']:+.4f} | {'yes' if row['settled'] else 'no'} |")
    return lines


def readme_problem(readme: Path) -> str | None:
    """Why the report block cannot go into ``readme`` (unreadable, or without both markers), or None: auv-report
    asks before it reads a bag, and publish before it copies a file."""
    try:
        text = readme.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        return f"cannot read {readme} ({getattr(exc, 'strerror', None) or exc})"
    if README_START not in text or README_END not in text:
        return f"{readme} has no {README_START} … {README_END} block"
    return None


def publish(out: Path, target: Path, readme: Path | None) -> None:
    """Copy report.md, metrics.json and the figures to ``target``; refresh the README's report block. ValueError,
    with nothing copied, if the README cannot take the block."""
    import shutil

    problem = readme_problem(readme) if readme is not None else None
    if problem:
        raise ValueError(problem)
    target.mkdir(parents=True, exist_ok=True)
    for name in PUBLISHED:
        shutil.copyfile(out / name, target / name)
    if readme is None:
        return
    text = readme.read_text(encoding="utf-8")
    report = (out / "report.md").read_text(encoding="utf-8")
    head, *parts = re.split(r"^## ", report, flags=re.M)
    sections = {part.split("\n", 1)[0]: "#### " + part.strip() for part in parts}
    sections = {title: text.replace("#### The paper's claims", "#### The paper's claims, our runs", 1)
                .replace("#### Metrics", "#### Metrics (docs/design.md §11)", 1) for title, text in sections.items()}
    banners = "\n\n".join(line for line in head.splitlines() if line.startswith("> **COLLISION**"))
    relative = os.path.relpath(target, readme.parent)
    figures = "\n\n".join(f"![{name}]({relative}/{name}.png)" for name in FIGURES)
    # the verdicts first, then the metrics, then the figures
    chosen = [text for title, text in sections.items() if title not in ("Metrics", "Figures", *TABLE_SECTIONS)]
    chosen += [sections[title] for title in ("Metrics",) if title in sections]
    body = "\n\n".join(([banners] if banners else []) + chosen + [figures])
    block = (f"{README_START}\n_Written by `make run` (auv-report); the full report is "
             f"[{relative}/report.md]({relative}/report.md)._\n\n{body}\n{README_END}")
    head, rest = text.split(README_START, 1)
    readme.write_text(head + block + rest.split(README_END, 1)[1], encoding="utf-8")
