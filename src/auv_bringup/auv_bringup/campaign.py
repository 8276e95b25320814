"""auv-campaign: hundreds of randomized missions per method on Dask, and their statistical report
(docs/design.md §15).

    auv-campaign CONFIG --out DIR [--params FILE] [--set-file FILE ...] [--against DIR] [--scheduler ADDRESS]
                 [--workers N] [--samples N] [--seed S] [--methods M,...] [--resume] [--keep-bags]

Every sample is written to DIR/samples/ as a plain scenario file; each task runs one sample × method in the
``direct`` runtime (the graph's ports and messages without DDS, equal to the graph by test_runtimes) on a Dask
worker and returns one row: the sample's drawn parameters and every scalar metric of auv-report. A task that
raises or passes its time limit is a failed row (its error kept), not a failed campaign. Rows go to
DIR/results.jsonl as they come (so --resume skips what is done), then to DIR/results.csv, the table, and
DIR/campaign.md with its figures (auv_bringup.campaign_report).

``--set-file FILE`` runs every mission with a named parameter set as auv-launch does (config/sets/paper_rule.yaml:
the paper's avoidance); ``--against DIR`` compares, sample by sample, with another campaign of the same file run
into DIR (the same samples under another rule or tuning: the sign test of every outcome and cost). ``--samples N``
runs the first N samples only, the very missions of the whole campaign's first N: a pilot of a change, paired with
``--against`` on the samples both have, that the whole campaign into the same DIR with ``--resume`` completes.
``--seed S`` draws the samples from S instead of the file's seed: a held-out set, for a change judged on missions
that no earlier change was tuned on (docs/avoidance.md, "What it guarantees"). ``--methods`` runs some of the file's
methods only (a change to one method's guidance needs only its missions).

Exit codes: 0 done (failed samples are results, and counted in the report), 2 a bad campaign file or flag,
1 the cluster could not be reached or started.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
import sys
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from auv_bringup.campaign_config import MAX_SEED, Campaign, CampaignError, load_campaign
from auv_bringup.campaign_sampling import Sample, draw_sample, write_sample
from auv_bringup.scenario import ScenarioError

EXIT_OK, EXIT_FAILURE, EXIT_USAGE = 0, 1, 2
RESULTS_LOG = "results.jsonl"
RESULTS_TABLE = "results.csv"
KEPT_WORST = 3   # bags kept per method: the samples of least hull clearance (and every failure's)


def run_task(sample: Sample, path: str, method: str, params: str, time_limit: float,
             bag_dir: str | None, vehicle: str | None = None, parameter_sets: Sequence[str] = ()) -> dict[str, Any]:
    """One sample × method in the direct runtime: the row of the table. Never raises: an error is the row's.
    Every path is absolute (a cluster's worker runs wherever it was started). ``parameter_sets``: the --set-file
    files of every mission, applied before the sample's own overrides."""
    import traceback

    row: dict[str, Any] = {"sample": sample.index, "method": method, "scenario_file": path,
                           "launch_sets": " ".join([*set_file_arguments(parameter_sets), *sample.set_arguments()]),
                           **sample.drawn}
    started = time.monotonic()
    try:
        from auv_common.ament import ensure_own_prefix

        ensure_own_prefix()  # a worker started by hand need not have the ament index: the bags' schemas are in it
        from auv_bringup.direct import run_direct
        from auv_bringup.report_metrics import metrics, run_facts

        bag = Path(bag_dir) / f"{sample.name}-{method}.mcap" if bag_dir else None
        lines: list[str] = []  # the nodes' log lines: counted in the row, not printed by every worker
        overrides = [*set_overrides(parameter_sets), *sample.overrides]
        result = run_direct(sample.parsed(), method, Path(params), overrides, bag=bag,
                            wall_limit=time_limit, vehicle=Path(vehicle) if vehicle else None, log=lines.append)
        row["node_warnings"] = sum(" warn" in line or " error" in line for line in lines)
        data = result.mission_data(f"{sample.name}-{method}")
        scalars = {key: value for key, value in {**metrics(data), **run_facts(data, None, "a campaign sample")}.items()
                   if isinstance(value, (int, float, str, bool)) or value is None}
        row.update(scalars)
        row.update(status="ok", error="", contacts=len(result.contacts), latches=result.latches)
    except Exception as exc:  # noqa: BLE001 -- any failure of one mission is that sample's result
        kind = "timeout" if isinstance(exc, TimeoutError) else "failed"
        row.update(status=kind, error=f"{type(exc).__name__}: {exc}".splitlines()[0][:300])
        if kind == "failed":
            row["traceback"] = traceback_tail(traceback.format_exc(limit=3))
    row["wall_s"] = round(time.monotonic() - started, 3)
    return row


def set_overrides(parameter_sets: Sequence[str | Path]) -> list[tuple[str, str, Any]]:
    """The (node, parameter, value) entries of the --set-file files, in order (a LaunchError for a bad file)."""
    from auv_bringup.launch_config import load_parameter_set

    return [(node, name, value) for path in parameter_sets for node, name, value, _ in load_parameter_set(Path(path))]


def set_file_arguments(parameter_sets: Sequence[str | Path]) -> list[str]:
    """The ``--set-file`` arguments of auv-launch for the parameter sets."""
    return [argument for path in parameter_sets for argument in ("--set-file", str(path))]


def traceback_tail(text: str, limit: int = 1000) -> str:
    """The last whole lines of a traceback that fit in ``limit`` characters, marked when cut: the innermost
    frames and the error, never a line cut in two (a long install path once cut 'Traceback' to 'aceback')."""
    if len(text) <= limit:
        return text
    kept: list[str] = []
    for line in reversed(text.splitlines(keepends=True)):
        if sum(map(len, kept)) + len(line) > limit - 2:
            break
        kept.append(line)
    return "…\n" + "".join(reversed(kept)) if kept else text[-limit:]


# the packages a mission runs: a change to any of their sources is a change to what a row measured
MISSION_PACKAGES = ("auv_common", "auv_model", "auv_sim", "auv_sonar", "auv_guidance", "auv_control", "auv_bringup")


def code_fingerprint(roots: Sequence[Path] | None = None) -> str:
    """16 hex digits of every Python source under ``roots`` (default: the installed MISSION_PACKAGES), each with
    its path relative to its root: two campaigns run with the same code have the same, and a changed rule, law or
    model another."""
    import hashlib

    if roots is None:
        roots = _package_roots()
    digest = hashlib.sha256()
    for root in roots:
        for path in sorted(Path(root).rglob("*.py")):
            digest.update(f"{Path(root).name}/{path.relative_to(root).as_posix()}\0".encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


@functools.cache
def _package_roots() -> tuple[Path, ...]:
    import importlib.util

    return tuple(Path(next(iter(importlib.util.find_spec(name).submodule_search_locations)))
                 for name in MISSION_PACKAGES)


def mission_digest(sample: Sample, method: str, params: Path, vehicle: Path, parameter_sets: Sequence[Path] = (),
                   code: str | None = None) -> str:
    """What a row ran, in 16 hex digits: the sample's scenario and overrides, the method, the params and vehicle
    files' and the parameter sets' contents, and the code (``code``: its fingerprint, by default the installed
    packages'). ``--resume`` reuses a row only when it is the same (a changed seed, draw, tuning, set or code
    reruns: resumed after a change to the rule, a campaign would otherwise report two rules' rows as one)."""
    import hashlib

    text = json.dumps([sample.scenario, [list(o) for o in sample.overrides], method], sort_keys=True)
    digest = hashlib.sha256(text.encode())
    for path in (params, vehicle, *parameter_sets):
        digest.update(Path(path).read_bytes())
    digest.update((code_fingerprint() if code is None else code).encode())
    return digest.hexdigest()[:16]


def load_rows(log: Path) -> list[dict]:
    """The rows of a campaign's results log, the last of each (sample, method), in that order."""
    return [row for _, row in sorted(_done(log).items())]


def against_rows(campaign: Campaign, directory: Path) -> list[dict]:
    """``--against DIR``: the rows of the campaign run into ``directory``, which must have drawn the very samples
    of ``campaign`` (its samples/ files hold the same scenarios); CampaignError otherwise. Of a run with more samples
    (``campaign`` a pilot: ``--samples N``), the rows of the samples both have."""
    log = directory / RESULTS_LOG
    if not log.is_file():
        raise CampaignError(f"--against {directory}: no {RESULTS_LOG} (not a campaign's directory)")
    rows = load_rows(log)
    if not rows:
        raise CampaignError(f"--against {directory}: {RESULTS_LOG} holds no row")
    import yaml

    rows = [r for r in rows if r["sample"] < campaign.samples]
    if not rows:
        raise CampaignError(f"--against {directory}: it holds none of this campaign's {campaign.samples} samples")
    for index in sorted({r["sample"] for r in rows}):
        path = directory / "samples" / f"sample-{index:04d}.yaml"
        try:
            theirs = yaml.safe_load(path.read_text(encoding="utf-8"))
        except (OSError, yaml.YAMLError):
            raise CampaignError(f"--against {directory}: cannot read {path.name}") from None
        if theirs != draw_sample(campaign, index).scenario:
            raise CampaignError(f"--against {directory}: its {path.name} is not this campaign's (another campaign "
                                "file, seed or draw)")
    return rows


def _done(log: Path) -> dict[tuple[int, str], dict]:
    """The rows already in the log (resume): the last one of each (sample, method)."""
    rows: dict[tuple[int, str], dict] = {}
    if not log.exists():
        return rows
    for line in log.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
            rows[(int(row["sample"]), str(row["method"]))] = row
        except (ValueError, KeyError, TypeError):
            continue  # a line cut by an interruption: that task runs again
    return rows


class Progress:
    """Samples done, failures and the rate, on one line (rewritten on a terminal, every 10 % otherwise)."""

    def __init__(self, total: int, stream=sys.stderr) -> None:
        self.total, self.stream, self.done, self.failed = total, stream, 0, 0
        self.started = time.monotonic()
        self.tty = stream.isatty()
        self._next_tenth = 1

    def update(self, row: dict) -> None:
        self.done += 1
        self.failed += row["status"] != "ok"
        rate = self.done / max(time.monotonic() - self.started, 1e-9)
        line = (f"auv-campaign: {self.done}/{self.total} missions, {self.failed} failed, "
                f"{rate:.2f} missions/s")
        if self.tty:
            self.stream.write("\r" + line + " ")
        elif self.done * 10 >= self._next_tenth * self.total or self.done == self.total:
            self.stream.write(line + "\n")
            self._next_tenth = self.done * 10 // self.total + 1
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")


def _client(scheduler: str | None, workers: int):
    """A Dask client: of the scheduler at ADDRESS, or of a LocalCluster of ``workers`` processes."""
    import logging

    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler, timeout="10s"), None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    return Client(cluster), cluster


def run_campaign(campaign: Campaign, out: Path, params: Path, scheduler: str | None = None, workers: int = 2,
                 resume: bool = False, keep_bags: bool = False, client=None, keep_worst: int = KEPT_WORST,
                 parameter_sets: Sequence[Path] = ()) -> list[dict]:
    """Draw, run and collect every sample × method; the rows, in (sample, method) order. ``client``: a Dask
    client to use as it is (a test's in-process cluster); otherwise one is made from ``scheduler``/``workers``.
    ``keep_worst``: the bags kept per method, of the samples of least hull clearance, with every failure's (0: none).
    ``parameter_sets``: --set-file files (absolute paths) every mission runs with."""
    from distributed import as_completed

    out.mkdir(parents=True, exist_ok=True)
    sample_dir, bag_dir = out / "samples", out / "bags"
    log = out / RESULTS_LOG
    if not resume and log.exists():
        log.unlink()
    from auv_bringup.launch_config import DEFAULT_VEHICLE

    vehicle = str(Path(DEFAULT_VEHICLE).resolve())  # auv-launch's default, found here, not in a worker's directory
    samples = [draw_sample(campaign, index) for index in range(campaign.samples)]
    paths = {s.index: write_sample(s, sample_dir, params) for s in samples}
    sets = [str(Path(p).resolve()) for p in parameter_sets]
    code = code_fingerprint()
    digests = {(s.index, m): mission_digest(s, m, params, Path(vehicle), parameter_sets, code)
               for s in samples for m in campaign.methods}
    # a row is reused only for the very mission it ran: the same scenario, overrides, method, params, vehicle and code
    done = {key: row for key, row in (_done(log) if resume else {}).items() if row.get("digest") == digests.get(key)}
    todo = [(s, m) for s in samples for m in campaign.methods if (s.index, m) not in done]
    if keep_bags or todo:
        bag_dir.mkdir(exist_ok=True)
    own = client is None
    if own:
        client, cluster = _client(scheduler, workers)
    try:
        progress = Progress(len(todo))
        futures = [client.submit(run_task, s, str(paths[s.index]), m, str(params), campaign.time_limit,
                                 str(bag_dir) if keep_bags else None, vehicle, sets, key=f"{s.name}-{m}", pure=False)
                   for s, m in todo]
        with log.open("a", encoding="utf-8") as stream:
            for future in as_completed(futures):
                row = future.result()
                row["digest"] = digests[(row["sample"], row["method"])]
                stream.write(json.dumps(row) + "\n")
                stream.flush()
                done[(row["sample"], row["method"])] = row
                progress.update(row)
        progress.close()
        rows = [done[(s.index, m)] for s in samples for m in campaign.methods]
        if not keep_bags:  # (a resumed campaign too: a bag missing or unfinished is made again)
            _keep_worst_bags(client, rows, samples, paths, params, campaign, bag_dir, keep_worst, vehicle, sets)
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()
    return rows


def bag_problem(path: Path) -> str | None:
    """Why the bag at ``path`` is not one to link (missing, unreadable, unfinished, without a step), or None."""
    from auv_bringup.bag_errors import BagError
    from auv_bringup.bag_reader import BagReader

    if not path.exists():
        return "not written"
    try:
        with BagReader(path) as reader:
            if reader.truncated:
                return reader.problem
            if not reader.topic_counts():
                return "it holds no message"
    except BagError as exc:
        return str(exc)
    return None


def _keep_worst_bags(client, rows: list[dict], samples: Sequence[Sample], paths: dict, params: Path,
                     campaign: Campaign, bag_dir: Path, keep: int, vehicle: str, parameter_sets: Sequence[str] = ()
                     ) -> None:
    """Rerun, with a bag, the worst samples of each method (least hull clearance) and every failure that was
    not a timeout: the bags a reader opens first. A bag already there and whole (a resumed campaign) is kept.
    Each chosen row gets ``bag`` (its path in the campaign's directory) or ``bag_error`` (why there is none: a
    rerun that failed, a bag that could not be written): campaign.md says which, never a link to nothing."""
    by_index = {s.index: s for s in samples}
    chosen = set()
    if keep <= 0:
        return
    for method in campaign.methods:
        ok = [r for r in rows if r["method"] == method and r["status"] == "ok"
              and isinstance(r.get("min_hull_clearance_m"), (int, float))]
        chosen |= {(r["sample"], method) for r in sorted(ok, key=lambda r: r["min_hull_clearance_m"])[:keep]}
        chosen |= {(r["sample"], method) for r in rows if r["method"] == method and r["status"] == "failed"}
    by_key = {(r["sample"], r["method"]): r for r in rows}
    path_of = {(i, m): bag_dir / f"{by_index[i].name}-{m}.mcap" for i, m in chosen}
    rerun = sorted(key for key in chosen if bag_problem(path_of[key]) is not None)
    if rerun:
        bag_dir.mkdir(parents=True, exist_ok=True)
    futures = {key: client.submit(run_task, by_index[key[0]], str(paths[key[0]]), key[1], str(params),
                                  campaign.time_limit, str(bag_dir), vehicle, parameter_sets,
                                  key=f"bag-{key[0]}-{key[1]}", pure=False) for key in rerun}
    for key in sorted(chosen):
        row, problem = by_key[key], None
        if key in futures:
            again = futures[key].result()
            problem = bag_problem(path_of[key])
            if again["status"] != "ok" and again.get("error") and row["status"] == "ok":
                problem = f"the rerun with a bag {again['status']}: {again['error']}"
        if problem is None:
            row["bag"] = str(path_of[key].relative_to(bag_dir.parent))
        else:
            row["bag_error"] = problem


def write_table(rows: Iterable[dict], path: Path) -> list[str]:
    """results.csv: one row per sample × method, the columns in first-seen order (the drawn parameters, then
    the metrics); empty cells for what a row lacks. Returns the columns."""
    import csv

    rows = list(rows)
    columns = list(dict.fromkeys(key for row in rows for key in row if key != "traceback"))
    with path.open("w", newline="", encoding="utf-8") as stream:
        writer = csv.DictWriter(stream, columns, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if v is None or (isinstance(v, float) and math.isnan(v)) else v)
                             for k, v in row.items()})
    return columns


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="auv-campaign", description=__doc__.split("\n\n")[0])
    parser.add_argument("config", type=Path, help="the campaign file (YAML)")
    parser.add_argument("--out", type=Path, required=True, help="directory for the samples, results and report")
    parser.add_argument("--params", type=Path, default=None, help="node parameters (default: config/params.yaml)")
    parser.add_argument("--set-file", action="append", default=[], type=Path, metavar="FILE",
                        help="a named parameter set for every mission, as auv-launch's (repeatable)")
    parser.add_argument("--against", type=Path, default=None, metavar="DIR",
                        help="compare sample by sample with the campaign of the same file run into DIR")
    parser.add_argument("--scheduler", default=None, help="a running Dask scheduler, tcp://host:8786 (default: a "
                                                          "LocalCluster on this machine)")
    parser.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes (default 2)")
    parser.add_argument("--samples", type=int, default=None, metavar="N",
                        help="run the campaign's first N samples only: a pilot, the same missions as the whole "
                             "campaign's first N (each sample is drawn from its own index); the whole campaign "
                             "into the same DIR with --resume runs only the rest")
    parser.add_argument("--seed", type=int, default=None, metavar="S",
                        help="draw the samples from seed S instead of the file's: a held-out set of missions")
    parser.add_argument("--methods", default=None, metavar="M,...",
                        help="run these of the file's methods only (comma-separated)")
    parser.add_argument("--resume", action="store_true", help="skip the missions already in DIR/results.jsonl")
    parser.add_argument("--keep-bags", action="store_true", help="keep every mission's bag (default: the worst "
                                                                  "per method and the failures')")
    return parser.parse_args(argv)


def chosen_campaign(campaign: Campaign, args: argparse.Namespace) -> Campaign:
    """The campaign of the file as the flags narrow or redraw it (--samples, --seed, --methods); CampaignError, one
    line naming the flag, for a value outside what the file allows."""
    name = args.config.name
    if args.samples is not None:
        if not 1 <= args.samples <= campaign.samples:
            raise CampaignError(f"--samples {args.samples}: must be 1 to {campaign.samples} (the samples of {name})")
        campaign = dataclasses.replace(campaign, samples=args.samples)
    if args.seed is not None:
        if not 0 <= args.seed <= MAX_SEED:
            raise CampaignError(f"--seed {args.seed}: must be 0 to {MAX_SEED}")
        campaign = dataclasses.replace(campaign, seed=args.seed)
    if args.methods is not None:
        methods = tuple(m.strip() for m in args.methods.split(","))
        unknown = [m for m in methods if m not in campaign.methods]
        if unknown or len(set(methods)) != len(methods):
            raise CampaignError(f"--methods {args.methods}: must be some of {name}'s methods, each once "
                                f"({', '.join(campaign.methods)})")
        campaign = dataclasses.replace(campaign, methods=methods)
    return campaign


def main(argv: Sequence[str] | None = None) -> int:
    from auv_bringup.launch_config import DEFAULT_PARAMS
    from auv_common.ament import ensure_own_prefix

    ensure_own_prefix()  # the bags' schemas come from the ament index of this tool's own prefix, as for the others
    try:
        args = parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    try:
        if args.workers < 1:
            raise CampaignError(f"--workers {args.workers}: must be at least 1")
        campaign = chosen_campaign(load_campaign(args.config), args)
        params = (args.params or DEFAULT_PARAMS).resolve()
        if not params.is_file():
            raise CampaignError(f"--params {params}: no such file")
        from auv_bringup.launch_errors import LaunchError

        try:
            set_overrides(args.set_file)
        except LaunchError as exc:
            raise CampaignError(str(exc)) from None
        against = (args.against, against_rows(campaign, args.against)) if args.against else None
        try:
            draw_sample(campaign, 0)  # a draw the scenario rules refuse fails before any mission
        except ScenarioError as exc:
            raise CampaignError(f"{args.config.name}: draw: gives a scenario that cannot run: {exc}") from None
    except CampaignError as exc:
        print(f"auv-campaign: {exc}", file=sys.stderr)
        return EXIT_USAGE
    try:
        rows = run_campaign(campaign, args.out, params, args.scheduler, args.workers, args.resume, args.keep_bags,
                            parameter_sets=args.set_file)
    except OSError as exc:
        print(f"auv-campaign: the Dask cluster could not be reached or started: {exc}", file=sys.stderr)
        return EXIT_FAILURE
    from auv_bringup.campaign_report import write_campaign_report

    write_table(rows, args.out / RESULTS_TABLE)
    write_campaign_report(campaign, rows, args.out, params, parameter_sets=args.set_file,
                          against=(f"`{against[0]}`", against[1]) if against else None)
    failed = sum(r["status"] != "ok" for r in rows)
    unwritten = [r for r in rows if r.get("bag_error")]
    print(f"auv-campaign: {campaign.name}: {len(rows)} missions ({campaign.samples} samples × "
          f"{len(campaign.methods)} methods), {failed} failed -> {args.out / RESULTS_TABLE}, "
          f"{args.out / 'campaign.md'}")
    if unwritten:
        print(f"auv-campaign: {len(unwritten)} bag{'s' if len(unwritten) > 1 else ''} of the worst missions could "
              f"not be written, the first: {unwritten[0]['bag_error']} (campaign.md lists them)", file=sys.stderr)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
