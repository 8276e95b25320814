"""The lockstep steps a bag holds, counted by its writer and kept in the bag (docs/design.md §10, "What the bag
must hold").

The recorder (and the direct runtime, which writes the same bag) counts every /clock tick and every odometry it
writes; when it finishes the file it adds an MCAP metadata record, :data:`RECORDING_METADATA`, with the step,
the first and the last tick, and how many steps between them lack their /clock or their odometry. So a gap is
said by the bag itself -- to auv-launch's summary line, to auv-report, to anyone who opens the file -- and not
only found by a tool that knows how long the run was. A recorder that was killed writes no such record: its bag
is truncated, which every reader says anyway.
"""

from __future__ import annotations

from collections.abc import Mapping

RECORDING_METADATA = "auv_pathfollow.recording"


class StepLedger:
    """The /clock and odometry stamps written, and what they say of the steps of the run."""

    def __init__(self, odometry_recorded: bool = True) -> None:
        self.odometry_recorded = odometry_recorded
        self.clock: set[int] = set()
        self.odometry: set[int] = set()

    def on_clock(self, t_ns: int) -> None:
        self.clock.add(t_ns)

    def on_odometry(self, t_ns: int) -> None:
        self.odometry.add(t_ns)

    def summary(self) -> dict[str, str]:
        """The metadata record's values (strings, as MCAP holds them): ``step_ns`` (the smallest interval between
        two ticks; 0 with fewer than two), ``first_ns``, ``last_ns``, ``steps`` (the steps from the first tick to
        the last), ``missing_clock``, ``missing_odometry`` (-1: odometry not recorded) and ``missing_steps``
        (the steps that lack either)."""
        ticks = sorted(self.clock)
        if not ticks:
            return {"step_ns": "0", "first_ns": "-1", "last_ns": "-1", "steps": "0", "missing_clock": "0",
                    "missing_odometry": "0" if self.odometry_recorded else "-1", "missing_steps": "0"}
        step = min((b - a for a, b in zip(ticks, ticks[1:], strict=False)), default=0)
        grid = set(range(ticks[0], ticks[-1] + 1, step)) if step else {ticks[0]}
        missing_clock = len(grid - self.clock)
        missing_odometry = len(grid - self.odometry) if self.odometry_recorded else -1
        missing = len(grid - (self.clock & self.odometry if self.odometry_recorded else self.clock))
        return {"step_ns": str(step), "first_ns": str(ticks[0]), "last_ns": str(ticks[-1]), "steps": str(len(grid)),
                "missing_clock": str(missing_clock), "missing_odometry": str(missing_odometry),
                "missing_steps": str(missing)}


def recording_summary(metadata: Mapping[str, Mapping[str, str]]) -> dict[str, int] | None:
    """The bag's own count of its steps (:class:`StepLedger` summary, as integers) from its metadata records
    (BagReader.metadata); None for a bag without one (killed writer, or written before it was kept)."""
    values = metadata.get(RECORDING_METADATA)
    if values is None:
        return None
    try:
        return {key: int(value) for key, value in values.items()}
    except ValueError:
        return None


def describe(summary: dict[str, int] | None) -> str:
    """The recording's steps in a few words: "21911 steps, none missing"; "" without a summary."""
    if summary is None or not summary.get("steps"):
        return ""
    missing = summary["missing_steps"]
    return (f"{summary['steps']} steps, " + ("none missing" if not missing else
                                             f"{missing} missing (no /clock: {summary['missing_clock']}, "
                                             f"no odometry: {summary['missing_odometry']})"))
