"""Model uncertainty b (docs/design.md §2, §8): plant hydrodynamic coefficients scaled in time windows."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

from auv_common.interface import NANOSECONDS


@dataclass(frozen=True)
class UncertaintyWindow:
    """Hydrodynamic coefficients × ``scale`` for start ≤ t < end (s)."""

    start: float
    end: float
    scale: float

    def __post_init__(self) -> None:
        for name in ("start", "end", "scale"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"uncertainty.{name} = {getattr(self, name)} is not a finite number")
        if self.start < 0.0 or self.end <= self.start:
            raise ValueError(f"uncertainty window [{self.start}, {self.end}) must have 0 ≤ start < end")
        if self.scale <= 0.0:
            raise ValueError(f"uncertainty.scale = {self.scale} must be positive")

    @property
    def start_ns(self) -> int:
        return round(self.start * NANOSECONDS)

    @property
    def end_ns(self) -> int:
        return round(self.end * NANOSECONDS)


@dataclass(frozen=True)
class UncertaintySchedule:
    """Non-overlapping windows; nominal coefficients (scale 1) outside them."""

    windows: tuple[UncertaintyWindow, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        ordered = sorted(self.windows, key=lambda w: w.start)
        for before, after in itertools.pairwise(ordered):
            if after.start < before.end:
                raise ValueError(
                    f"uncertainty windows [{before.start}, {before.end}) and [{after.start}, {after.end}) overlap")
        object.__setattr__(self, "windows", tuple(ordered))

    @classmethod
    def from_lists(cls, starts: list[float], ends: list[float], scales: list[float]) -> UncertaintySchedule:
        if not len(starts) == len(ends) == len(scales):
            raise ValueError("uncertainty start, end and scale lists must have the same length")
        return cls(tuple(UncertaintyWindow(s, e, k) for s, e, k in zip(starts, ends, scales, strict=True)))

    def scale_at_ns(self, t_ns: int) -> float:
        for window in self.windows:
            if window.start_ns <= t_ns < window.end_ns:
                return window.scale
        return 1.0

    def scale_at(self, t: float) -> float:
        """The scale 1 + ε in force at time ``t`` (s)."""
        return self.scale_at_ns(round(t * NANOSECONDS))

    def steps_until_change(self, t_ns: int, step_ns: int) -> int:
        """How many steps of ``step_ns`` from ``t_ns`` start before the next window edge (at least 1)."""
        edges = [edge for w in self.windows for edge in (w.start_ns, w.end_ns) if edge > t_ns]
        if not edges:
            return 1 << 62
        return max(1, -(-(min(edges) - t_ns) // step_ns))
