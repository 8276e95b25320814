"""The windows the report measures tracking on (docs/design.md §11): the exclusion of the start-up, of the
:data:`SETTLING_TIME` after each leg switch and after each release of an avoidance, and of avoidance itself. Pure
functions of a :class:`~auv_bringup.report_data.MissionData`'s arrays, shared by :mod:`auv_bringup.report_metrics`
and :mod:`auv_bringup.report_fidelity`.
"""

from __future__ import annotations

import numpy as np

from auv_bringup.report_data import MissionData, in_mission

SETTLING_TIME = 20.0          # s, excluded at the start, after each leg switch and after each release
                              # (docs/design.md §11)


def _after(t: np.ndarray, events: np.ndarray, span: float) -> np.ndarray:
    """Samples within ``span`` seconds after any of the event times (event ≤ t < event + span)."""
    mask = np.zeros(t.size, dtype=bool)
    for event in events:
        mask |= (t >= event) & (t < event + span)
    return mask


def leg_switch_times(data: MissionData) -> np.ndarray:
    """Times at which the active leg changed (s)."""
    valid = data.leg >= 0
    change = np.zeros(data.t.size, dtype=bool)
    change[1:] = valid[1:] & valid[:-1] & (data.leg[1:] != data.leg[:-1])
    return data.t[change]


def release_times(data: MissionData) -> np.ndarray:
    """Times at which an avoidance ended (y_ed became zero again) (s)."""
    avoiding = np.nan_to_num(data.cross_offset) != 0.0
    release = np.zeros(data.t.size, dtype=bool)
    release[1:] = avoiding[:-1] & ~avoiding[1:]
    return data.t[release]


def tracking_windows(data: MissionData, settling_time: float = SETTLING_TIME) -> np.ndarray:
    """The samples the exclusion windows of docs/design.md §11 leave: in the mission, after the first ``settling_time``,
    not within ``settling_time`` after a leg switch or a release, not avoiding."""
    t = data.t
    mask = in_mission(data) & (t >= settling_time)
    mask &= ~_after(t, leg_switch_times(data), settling_time)
    mask &= ~_after(t, release_times(data), settling_time)
    mask &= np.nan_to_num(data.cross_offset) == 0.0
    return mask


def tracking_mask(data: MissionData, settling_time: float = SETTLING_TIME) -> np.ndarray:
    """The samples on which tracking is measured (docs/design.md §11): those of :func:`tracking_windows`
    with finite errors."""
    return tracking_windows(data, settling_time) & np.all(np.isfinite(data.path_error[:, 1:3]), axis=1)


def ended_leg_windows(data: MissionData, window: float) -> list[tuple[int, np.ndarray]]:
    """(leg, mask of its last ``window`` s) for every leg that ended (a switch followed it or the mission
    completed), leaving out avoidance and non-finite errors; a leg with nothing left is left out."""
    inside = in_mission(data)
    usable = inside & (np.nan_to_num(data.cross_offset) == 0.0) & np.all(np.isfinite(data.path_error[:, 1:3]),
                                                                            axis=1)
    visited = [leg for leg in dict.fromkeys(data.leg[inside].tolist()) if leg >= 0]
    result = []
    for position, leg in enumerate(visited):
        ended = position < len(visited) - 1 or data.completed
        on_leg = usable & (data.leg == leg)
        if ended and on_leg.any():
            result.append((int(leg), on_leg & (data.t >= data.t[on_leg].max() - window)))
    return result
