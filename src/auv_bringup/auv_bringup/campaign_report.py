"""DIR/campaign.md and its figures (docs/design.md §15): rates with Wilson intervals, distributions, paired
comparisons by the sign test, the worst samples with the command that replays each through the graph."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from auv_bringup.campaign_config import Campaign

Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile
DISTRIBUTIONS = (("min_hull_clearance_m", "least hull clearance (m)"), ("rudder_mse_deg2", "rudder MSE (deg²)"),
                 ("rudder_saturation_rate", "rudder saturation rate"), ("mission_time_s", "mission time (s)"))
# paired comparisons: (metric, which is better)
PAIRED = (("min_hull_clearance_m", "higher"), ("rudder_mse_deg2", "lower"), ("mission_time_s", "lower"))
WORST = 5


def wilson_interval(successes: int, trials: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % by default); (0, 1) for no trials."""
    if trials == 0:
        return 0.0, 1.0
    p = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


def sign_test(differences: Sequence[float]) -> tuple[int, int, float]:
    """(positive, negative, two-sided exact p) of the sign test on paired differences; ties left out."""
    positive = sum(d > 0 for d in differences)
    negative = sum(d < 0 for d in differences)
    n = positive + negative
    if n == 0:
        return 0, 0, 1.0
    k = min(positive, negative)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n
    return positive, negative, min(1.0, 2 * tail)


def _share(summary: dict, key: str) -> str:
    """"k/n = p [low, high]" of a method summary's count ``key`` and its Wilson interval."""
    if not summary["ran"]:
        return "—"
    low, high = summary[f"{key}_ci"]
    return f"{summary[key]}/{summary['ran']} = {summary[key] / summary['ran']:.1%} [{low:.1%}, {high:.1%}]"


def _number(row: dict, key: str) -> float | None:
    value = row.get(key)
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) \
        and math.isfinite(value) else None


def method_summary(rows: Sequence[dict], method: str) -> dict:
    """Counts and Wilson intervals of one method: ran (no error), completed, collided."""
    mine = [r for r in rows if r["method"] == method]
    ran = [r for r in mine if r["status"] == "ok"]
    completed = sum(bool(r.get("completed")) for r in ran)
    collided = sum(bool(r.get("collision")) for r in ran)
    return {"missions": len(mine), "errors": len(mine) - len(ran), "ran": len(ran),
            "completed": completed, "completed_ci": wilson_interval(completed, len(ran)),
            "collided": collided, "collided_ci": wilson_interval(collided, len(ran))}


def paired(rows: Sequence[dict], metric: str, first: str, second: str) -> tuple[int, int, float, int]:
    """The sign test of ``metric`` on the samples both methods ran: (first higher, second higher, p, pairs)."""
    by = {(r["sample"], r["method"]): r for r in rows if r["status"] == "ok"}
    differences = []
    for (sample, method), row in by.items():
        if method != first or (sample, second) not in by:
            continue
        a, b = _number(row, metric), _number(by[(sample, second)], metric)
        if a is not None and b is not None:
            differences.append(a - b)
    higher, lower, p = sign_test(differences)
    return higher, lower, p, len(differences)


def _figures(campaign: Campaign, rows: Sequence[dict], out: Path) -> list[str]:
    import matplotlib.pyplot as plt

    methods = campaign.methods
    names = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, (key, label) in zip(axes, (("completed", "completed"), ("collided", "collided")), strict=True):
        values = [method_summary(rows, m) for m in methods]
        rates = [v[key] / v["ran"] if v["ran"] else 0.0 for v in values]
        low = [max(0.0, r - v[f"{key}_ci"][0]) for r, v in zip(rates, values, strict=True)]
        high = [max(0.0, v[f"{key}_ci"][1] - r) for r, v in zip(rates, values, strict=True)]
        ax.bar(methods, rates, yerr=[low, high], capsize=6, color=[f"C{i}" for i in range(len(methods))])
        for i, v in enumerate(values):
            ax.text(i, 0.02, f"{v[key]}/{v['ran']}", ha="center", va="bottom", fontsize=9)
        ax.set(ylim=(0, 1.05), ylabel=f"share {label}", title=f"{label} (95 % Wilson interval)")
        ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle(f"{campaign.name}: {campaign.samples} samples per method")
    fig.tight_layout()
    fig.savefig(out / "rates.png", dpi=110)
    plt.close(fig)
    names.append("rates")
    fig, axes = plt.subplots(1, len(DISTRIBUTIONS), figsize=(4 * len(DISTRIBUTIONS), 4))
    for ax, (key, label) in zip(axes, DISTRIBUTIONS, strict=True):
        data = [[v for r in rows if r["method"] == m and r["status"] == "ok" and (v := _number(r, key)) is not None]
                for m in methods]
        if any(data):
            ax.boxplot([d if d else [math.nan] for d in data], tick_labels=list(methods), showmeans=True)
        if key == "min_hull_clearance_m":
            ax.axhline(0.0, color="k", lw=0.8)
            safe = campaign.base.safe_distance
            ax.axhline(safe, color="tab:red", ls="--", lw=0.8, label=f"safe distance {safe:g} m")
            ax.legend(fontsize=7, loc="lower right")
        ax.set(title=label)
        ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "distributions.png", dpi=110)
    plt.close(fig)
    names.append("distributions")
    return names


def campaign_markdown(campaign: Campaign, rows: Sequence[dict], params: Path, figures: Sequence[str] = ()) -> str:
    """campaign.md; a row of the worst samples names its bag (``bag``, kept by auv_bringup.campaign) or why it
    has none (``bag_error``)."""
    methods = campaign.methods
    lines = [f"# Campaign `{campaign.name}`", "",
             f"{campaign.samples} samples drawn from `{campaign.base_file.name}` (seed {campaign.seed}) × "
             f"{len(methods)} methods ({', '.join(methods)}), each in the `direct` runtime (the graph's ports and "
             "messages without DDS). Every sample is a scenario file in `samples/`; its first line is the "
             "`auv-launch` command that replays it through the node graph.", "",
             "## Rates", "", "| method | missions | errors | completed (95 % CI) | collided (95 % CI) |",
             "|---|---:|---:|---|---|"]
    for m in methods:
        s = method_summary(rows, m)
        lines.append(f"| {m} | {s['missions']} | {s['errors']} | {_share(s, 'completed')} | {_share(s, 'collided')} |")
    lines += ["", "## Distributions", "", "| method | metric | min | 10 % | median | 90 % | max |",
              "|---|---|---:|---:|---:|---:|---:|"]
    for m in methods:
        for key, label in DISTRIBUTIONS:
            values = np.array([v for r in rows if r["method"] == m and r["status"] == "ok"
                               and (v := _number(r, key)) is not None])
            if values.size:
                q = np.percentile(values, [0, 10, 50, 90, 100])
                lines.append(f"| {m} | {label} | " + " | ".join(f"{v:.3g}" for v in q) + " |")
    if len(methods) > 1:
        lines += ["", "## Paired comparisons (the same sample under two methods; sign test, two-sided)", "",
                  "| metric | A | B | A higher | B higher | p |", "|---|---|---|---:|---:|---:|"]
        for key, _better in PAIRED:
            for i, a in enumerate(methods):
                for b in methods[i + 1:]:
                    higher, lower, p, n = paired(rows, key, a, b)
                    if n:
                        lines.append(f"| {key} | {a} | {b} | {higher} | {lower} | {p:.3g} |")
    lines += ["", "## Worst samples (least hull clearance) and failures", ""]
    for m in methods:
        ok = sorted((r for r in rows if r["method"] == m and r["status"] == "ok"
                     and _number(r, "min_hull_clearance_m") is not None),
                    key=lambda r: r["min_hull_clearance_m"])[:WORST]
        failed = [r for r in rows if r["method"] == m and r["status"] != "ok"]
        for r in ok + failed:
            what = (f"hull clearance {r['min_hull_clearance_m']:.2f} m" if r["status"] == "ok"
                    else f"{r['status']}: {r.get('error', '')}")
            command = " ".join(_replay(r, params, m))
            kept = (f" (its bag: `{r['bag']}`)" if r.get("bag") else
                    f" (**no bag**: {r['bag_error']})" if r.get("bag_error") else "")
            lines.append(f"- {m}, sample {r['sample']}: {what}{kept}  \n  `{command}`")
    if figures:
        lines += ["", "## Figures", ""] + [f"![{name}]({name}.png)" for name in figures]
    return "\n".join(lines) + "\n"


def _replay(row: dict, params: Path, method: str) -> list[str]:
    """The auv-launch command that runs the row's sample through the node graph (its --set overrides kept)."""
    import os

    from auv_bringup.campaign_sampling import replay_command

    params = Path(os.path.relpath(params)) if Path(params).resolve().is_relative_to(Path.cwd()) else params
    return replay_command(Path(row["scenario_file"]), params, method, str(row.get("launch_sets") or "").split(),
                          f"sample-{int(row['sample']):04d}")


def write_campaign_report(campaign: Campaign, rows: Sequence[dict], out: Path, params: Path,
                          figures: bool = True) -> Path:
    names = _figures(campaign, rows, out) if figures else []
    path = out / "campaign.md"
    path.write_text(campaign_markdown(campaign, rows, params, names), encoding="utf-8")
    return path
