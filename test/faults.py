"""Fault injection for the tests, through the interfaces the cores already have (nothing in the shipped
parameters): a QP solver that fails on purpose, handed to the MPC as any auv_guidance.mpc.BoxQpSolver."""

from __future__ import annotations

import numpy as np


class FailingSolver:
    """Fails a seeded fraction ``rate`` of the solves (returns None, as a solver that gives up does) and hands
    the others to ``inner``. A solve fails when its draw from numpy's Generator.random, uniform on [0, 1), is
    below ``rate``: rate 1 fails every solve, 0 none."""

    def __init__(self, inner, rate: float, seed: int) -> None:
        self.inner, self.rate = inner, rate
        self.rng = np.random.default_rng(seed)
        self.failed = 0

    def solve(self, hessian, linear, lower, upper):
        if self.rng.random() < self.rate:
            self.failed += 1
            return None
        return self.inner.solve(hessian, linear, lower, upper)


def daqp_failing(rate: float, seed: int) -> FailingSolver:
    """DAQP, the guidance's own solver, failing ``rate`` of its solves."""
    from auv_guidance.mpc import DaqpSolver

    return FailingSolver(DaqpSolver(), rate, seed)
