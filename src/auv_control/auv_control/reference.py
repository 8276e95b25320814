"""The ``mpc_reference_lag`` filter (docs/design.md §6): (q_d, r_d) through the MPC's own inner-loop model (15).

The MPC plans as if the inner loops were the first-order lags q' = (q_d − q)/T1, r' = (r_d − r)/T2.
Handing the SMC that lagged response — v_d = the lag's output, v_d' = its derivative — instead of the
raw step makes the inner loop follow the plan, which in the prototype removed the rudder saturation at
leg switches. T1, T2 must be the MPC's values (the node takes them from the same parameters).

Per channel, with the input held over the period h (zero-order hold), the exact discretisation is

    y_{k+1} = x_k + (y_k − x_k) e^{−h/T},   y'_k = (x_k − y_k)/T,

so a step of size x at t = 0 gives y(t_k) = x (1 − e^{−t_k/T}) and y'(t_k) = (x/T) e^{−t_k/T} exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from auv_common.fields import spec, validate


@dataclass(frozen=True)
class ReferenceLagSettings:
    """Time constants of the lags; the defaults are the MPC's T1 = T2 = 1 s (docs/design.md §8)."""

    pitch_time_constant: float = spec(1.0, "T1", "s", "pitch-rate inner-loop time constant of the MPC model (15)",
                                      minimum=1e-3, maximum=100.0)
    yaw_time_constant: float = spec(1.0, "T2", "s", "yaw-rate inner-loop time constant of the MPC model (15)",
                                    minimum=1e-3, maximum=100.0)

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class LaggedReference:
    """The lagged (q_d, r_d) and their time derivatives at the current step."""

    pitch_rate: float          # q_d after the lag, rad/s
    yaw_rate: float            # r_d after the lag, rad/s
    pitch_acceleration: float  # q_d', rad/s²
    yaw_acceleration: float    # r_d', rad/s²


class ReferenceLag:
    """Two first-order lags stepped once per controller period."""

    def __init__(self, settings: ReferenceLagSettings | None = None, *, period: float) -> None:
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"period = {period} must be a positive number of seconds")
        self.settings = settings or ReferenceLagSettings()
        self.period = period
        self._time_constants = (self.settings.pitch_time_constant, self.settings.yaw_time_constant)
        self._decay = tuple(math.exp(-period / t) for t in self._time_constants)  # e^{−h/T}
        self.reset()

    def reset(self, pitch_rate: float = 0.0, yaw_rate: float = 0.0) -> None:
        """Start the lags at (pitch_rate, yaw_rate), holding that input (the vehicle starts at rest: 0, 0)."""
        self._output = [float(pitch_rate), float(yaw_rate)]
        self._input = list(self._output)

    def step(self, pitch_rate: float, yaw_rate: float) -> LaggedReference:
        """Output and derivative at t_k for the input (q_d, r_d) held from t_k, then advance to t_{k+1}.

        A non-finite input is replaced by the last finite one, so that a bad sample never enters the lag.
        """
        result = []
        for i, value in enumerate((pitch_rate, yaw_rate)):
            if math.isfinite(value):
                self._input[i] = float(value)
            x, y, t = self._input[i], self._output[i], self._time_constants[i]
            derivative = (x - y) / t
            if not (math.isfinite(derivative) and math.isfinite(x + (y - x) * self._decay[i])):
                derivative = 0.0  # an overflow from a huge input: hold the lag where it is
                self._input[i] = y
            else:
                self._output[i] = x + (y - x) * self._decay[i]
            result.append((y, derivative))
        (q, dq), (r, dr) = result
        return LaggedReference(q, r, dq, dr)
