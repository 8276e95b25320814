"""DIR/campaign.md and its figures (docs/design.md §15): rates with Wilson intervals, the clearance kept,
distributions, paired comparisons by the sign test (between the methods, and against another campaign of the same
samples: another avoidance rule or tuning), the infeasible missions with their reasons, the worst samples with the
command that replays each through the graph."""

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
# against another campaign of the same samples: the outcomes on every pair, the costs on the pairs both completed
OUTCOMES = ("collision", "completed", "infeasible")
COSTS = ("mission_time_s", "rudder_mse_deg2", "rudder_saturation_rate")
WORST = 5
HELD_SHARE = 0.5  # of the safe distance: the hull clearance a mission counts as "held" (issue 28's bar)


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


def _outcome(row: dict, key: str) -> int:
    """0/1 of an outcome of a row: completed, collision, infeasible (the guidance's line, or none)."""
    return int(bool(row.get(key)))


def hull_ratio(row: dict) -> float | None:
    """The row's least hull clearance over its safe distance y_es (None without either)."""
    hull, safe = _number(row, "min_hull_clearance_m"), _number(row, "safe_distance_m")
    return hull / safe if hull is not None and safe else None


def method_summary(rows: Sequence[dict], method: str) -> dict:
    """Counts and Wilson intervals of one method: ran (no error), completed, collided, infeasible (the guidance
    ended the mission, docs/avoidance.md), held (a hull clearance of at least half the safe distance); the
    median of the hull clearance over the safe distance."""
    mine = [r for r in rows if r["method"] == method]
    ran = [r for r in mine if r["status"] == "ok"]
    counts = {key: sum(_outcome(r, key) for r in ran) for key in ("completed", "collision", "infeasible")}
    ratios = [ratio for r in ran if (ratio := hull_ratio(r)) is not None]
    held = sum(ratio >= HELD_SHARE for ratio in ratios)
    summary = {"missions": len(mine), "errors": len(mine) - len(ran), "ran": len(ran),
               "completed": counts["completed"], "collided": counts["collision"], "infeasible": counts["infeasible"],
               "held": held, "held_of": len(ratios), "held_ci": wilson_interval(held, len(ratios)),
               "median_ratio": float(np.median(ratios)) if ratios else math.nan,
               "least_ratio": min(ratios) if ratios else math.nan}
    for key in ("completed", "collided", "infeasible"):
        summary[f"{key}_ci"] = wilson_interval(summary[key], len(ran))
    return summary


def paired_values(first: Sequence[dict], second: Sequence[dict], value, keep=None) -> list[tuple[float, float]]:
    """The pairs ``(value(a), value(b))`` of the samples ran in both ``first`` and ``second`` (rows of one method
    each, matched by sample), where ``keep(a, b)`` (default: always) and both values are numbers."""
    by = {r["sample"]: r for r in second if r["status"] == "ok"}
    pairs = []
    for a in first:
        b = by.get(a["sample"])
        if a["status"] != "ok" or b is None or (keep is not None and not keep(a, b)):
            continue
        x, y = value(a), value(b)
        if x is not None and y is not None:
            pairs.append((x, y))
    return pairs


def paired(rows: Sequence[dict], metric: str, first: str, second: str) -> tuple[int, int, float, int]:
    """The sign test of ``metric`` on the samples both methods ran: (first higher, second higher, p, pairs)."""
    pairs = paired_values([r for r in rows if r["method"] == first], [r for r in rows if r["method"] == second],
                          lambda r: _number(r, metric))
    differences = [x - y for x, y in pairs]
    higher, lower, p = sign_test(differences)
    return higher, lower, p, len(differences)


def _both_completed(a: dict, b: dict) -> bool:
    return all(_outcome(r, "completed") and not _outcome(r, "collision") for r in (a, b))


def comparison_lines(methods: Sequence[str], rows: Sequence[dict], against: Sequence[dict], label: str) -> list[str]:
    """campaign.md's section against another campaign of the same samples (``against``, named ``label``): per
    method, each outcome's count here and there with the sign test of the discordant pairs (the exact McNemar
    test), the hull clearance on every pair, and each cost on the pairs both completed without a contact."""
    lines = ["", f"## Against {label} (the same samples; sign test, two-sided)", "",
             "Outcomes and the hull clearance on every sample both ran; the costs on the samples both completed "
             "without a contact. *Here higher* counts the pairs in which this campaign's value is the higher.", "",
             "| method | metric | here | there | pairs | here higher | there higher | p |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    for m in methods:
        mine, theirs = [r for r in rows if r["method"] == m], [r for r in against if r["method"] == m]
        if not theirs:
            continue
        for key in OUTCOMES:
            pairs = paired_values(mine, theirs, lambda r, key=key: float(_outcome(r, key)))
            higher, lower, p = sign_test([x - y for x, y in pairs])
            lines.append(f"| {m} | {key} | {sum(x for x, _ in pairs):g} | {sum(y for _, y in pairs):g} | "
                         f"{len(pairs)} | {higher} | {lower} | {p:.3g} |")
        for key, keep in (("min_hull_clearance_m", None), *((c, _both_completed) for c in COSTS)):
            pairs = paired_values(mine, theirs, lambda r, key=key: _number(r, key), keep)
            higher, lower, p = sign_test([x - y for x, y in pairs])
            lines.append(f"| {m} | {key} (median) | {_median([x for x, _ in pairs])} | "
                         f"{_median([y for _, y in pairs])} | {len(pairs)} | {higher} | {lower} | {p:.3g} |")
    return lines


def _median(values: Sequence[float]) -> str:
    return f"{float(np.median(values)):.3g}" if len(values) else "—"


def _figures(campaign: Campaign, rows: Sequence[dict], out: Path) -> list[str]:
    import matplotlib.pyplot as plt

    methods = campaign.methods
    names = []
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for ax, key in zip(axes, ("completed", "collided", "infeasible"), strict=True):
        values = [method_summary(rows, m) for m in methods]
        rates = [v[key] / v["ran"] if v["ran"] else 0.0 for v in values]
        low = [max(0.0, r - v[f"{key}_ci"][0]) for r, v in zip(rates, values, strict=True)]
        high = [max(0.0, v[f"{key}_ci"][1] - r) for r, v in zip(rates, values, strict=True)]
        ax.bar(methods, rates, yerr=[low, high], capsize=6, color=[f"C{i}" for i in range(len(methods))])
        for i, v in enumerate(values):
            ax.text(i, 0.02, f"{v[key]}/{v['ran']}", ha="center", va="bottom", fontsize=9)
        ax.set(ylim=(0, 1.05), ylabel=f"share {key}", title=f"{key} (95 % Wilson interval)")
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


def campaign_markdown(campaign: Campaign, rows: Sequence[dict], params: Path, figures: Sequence[str] = (),
                      parameter_sets: Sequence[Path] = (), against: tuple[str, Sequence[dict]] | None = None) -> str:
    """campaign.md; a row of the worst samples names its bag (``bag``, kept by auv_bringup.campaign) or why it
    has none (``bag_error``). ``parameter_sets``: the --set-file files every mission ran with; ``against``: (its
    name, its rows) of another campaign of the same samples, compared pair by pair."""
    methods = campaign.methods
    rules = sorted({str(r["avoidance_rule"]) for r in rows if r.get("avoidance_rule")})
    sets = (" with the parameter set" + ("s " if len(parameter_sets) > 1 else " ")
            + ", ".join(f"`{_shown(p)}`" for p in parameter_sets)) if parameter_sets else ""
    lines = [f"# Campaign `{campaign.name}`", "",
             f"{campaign.samples} samples drawn from `{campaign.base_file.name}` (seed {campaign.seed}) × "
             f"{len(methods)} methods ({', '.join(methods)}), each in the `direct` runtime (the graph's ports and "
             f"messages without DDS), on `{_shown(params)}`{sets}; the avoidance rule: "
             f"{', '.join(rules) if rules else 'not recorded'}. Every sample is a scenario file in `samples/`; its "
             "first line is the `auv-launch` command that replays it through the node graph.", "",
             "## Rates", "",
             "| method | missions | errors | completed (95 % CI) | collided (95 % CI) | infeasible (95 % CI) |",
             "|---|---:|---:|---|---|---|"]
    for m in methods:
        s = method_summary(rows, m)
        lines.append(f"| {m} | {s['missions']} | {s['errors']} | {_share(s, 'completed')} | {_share(s, 'collided')} "
                     f"| {_share(s, 'infeasible')} |")
    lines += ["", "## Clearance (the hull's least distance to an obstacle, over the safe distance y_es)", "",
              f"| method | hull ≥ {HELD_SHARE:g} y_es (95 % CI) | median / y_es | least / y_es |",
              "|---|---|---:|---:|"]
    for m in methods:
        s = method_summary(rows, m)
        if s["held_of"]:
            low, high = s["held_ci"]
            lines.append(f"| {m} | {s['held']}/{s['held_of']} = {s['held'] / s['held_of']:.1%} [{low:.1%}, "
                         f"{high:.1%}] | {s['median_ratio']:.3f} | {s['least_ratio']:.3f} |")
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
    if against is not None:
        lines += comparison_lines(methods, rows, against[1], against[0])
    infeasible = [r for m in methods for r in rows if r["method"] == m and r["status"] == "ok" and r.get("infeasible")]
    if infeasible:
        lines += ["", "## Infeasible missions (the guidance ended them: no track off an obstacle)", ""]
        lines += [f"- {r['method']}, sample {r['sample']}: {r['infeasible']}  \n  "
                  f"`{' '.join(_replay(r, params, r['method']))}`" for r in infeasible]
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


def _shown(path: Path) -> Path:
    """``path`` relative to the working directory when it is under it (as a reader types it), else as it is."""
    import os

    return Path(os.path.relpath(path)) if Path(path).resolve().is_relative_to(Path.cwd()) else Path(path)


def _replay(row: dict, params: Path, method: str) -> list[str]:
    """The auv-launch command that runs the row's sample through the node graph (its --set-file and --set
    arguments kept)."""
    from auv_bringup.campaign_sampling import replay_command

    return replay_command(Path(row["scenario_file"]), _shown(params), method,
                          str(row.get("launch_sets") or "").split(), f"sample-{int(row['sample']):04d}")


def write_campaign_report(campaign: Campaign, rows: Sequence[dict], out: Path, params: Path,
                          figures: bool = True, parameter_sets: Sequence[Path] = (),
                          against: tuple[str, Sequence[dict]] | None = None) -> Path:
    names = _figures(campaign, rows, out) if figures else []
    path = out / "campaign.md"
    path.write_text(campaign_markdown(campaign, rows, params, names, parameter_sets, against), encoding="utf-8")
    return path
