"""The ocean current the simulated vehicle moves in (docs/design.md §2 "Ocean current"): earth-fixed, a mean
velocity in world_ned plus, optionally, a first-order Gauss-Markov deviation per axis (Fossen 2011, §8.3):

    b' = −b / T_c + w,   w white, so that b is stationary with standard deviation σ;

discretised exactly over one command period h: b_{k+1} = e^{−h/T_c} b_k + σ √(1 − e^{−2h/T_c}) n_k, n_k ~ N(0, I),
from a seeded generator (a run is reproducible), b_0 = 0 (the current starts at its mean). The plant holds the
current of t_k over the step t_k → t_{k+1}, as it holds the actuator command.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


class OceanCurrent:
    """The current at the simulator's steps; :meth:`advance` moves it one command period on."""

    def __init__(self, mean: Sequence[float] = (0.0, 0.0, 0.0), time_constant: float = 0.0, sigma: float = 0.0,
                 seed: int = 0, period: float = 0.02) -> None:
        self.mean = np.array(mean, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(self.mean)):
            raise ValueError(f"the current's mean {self.mean.tolist()} must be finite")
        if not (math.isfinite(time_constant) and time_constant >= 0.0):
            raise ValueError(f"the current's time constant {time_constant} must be 0 (constant) or positive")
        if not (math.isfinite(sigma) and sigma >= 0.0):
            raise ValueError(f"the current's sigma {sigma} must be 0 or positive")
        if sigma > 0.0 and time_constant == 0.0:
            raise ValueError("a Gauss-Markov current (sigma > 0) needs a positive time constant")
        self.varying = sigma > 0.0
        self.deviation = np.zeros(3)  # b
        self._decay = math.exp(-period / time_constant) if self.varying else 1.0
        self._spread = sigma * math.sqrt(-math.expm1(-2.0 * period / time_constant)) if self.varying else 0.0
        self._rng = np.random.default_rng(seed)

    @property
    def still(self) -> bool:
        """No current at all: the plant then runs exactly as without one."""
        return not self.varying and not np.any(self.mean)

    def velocity(self) -> np.ndarray:
        """v_c, m/s in world_ned, now."""
        return self.mean + self.deviation

    def advance(self) -> None:
        """One command period on."""
        if self.varying:
            self.deviation = self._decay * self.deviation + self._spread * self._rng.standard_normal(3)
