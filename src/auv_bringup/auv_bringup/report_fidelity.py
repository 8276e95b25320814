"""The metrics behind the paper's further claims (Yao et al. 2020, section 4; docs/design.md §11 "The paper's
claims, measured"): the capture of each new leg after a switch, the smoothness of the depth error, the steadiness
of the forward speed, the sway and heave, the angular velocities against the MPC's bounds, and the steady-state
error of each leg. Pure functions of a :class:`~auv_bringup.report_data.MissionData`'s arrays, as
:mod:`auv_bringup.report_metrics`.

Every window is in simulation time on the controller's 0.02 s grid; the start-up (the first
:data:`~auv_bringup.report_windows.SETTLING_TIME`) is left out of the whole-mission figures, avoidance (y_ed ≠ 0)
out of those that measure the errors against the leg.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from auv_bringup.report_data import MissionData, in_mission
from auv_bringup.report_windows import SETTLING_TIME, ended_leg_windows, leg_switch_times, tracking_windows

CAPTURED_ERROR = 0.5     # m, a new leg is captured once |y_e| and |z_e| stay below this until the next switch
SWITCH_WINDOW = 20.0     # s, after a switch: the window of the switch's cross-track RMS (the tracking metrics'
                         # exclusion window, so that the two together cover the whole leg)
STEADY_WINDOW = 10.0     # s, a leg's last seconds: its steady-state error, sway and heave
LEVEL_SLOPE = 1e-3       # rad, a leg this close to horizontal is level (the depth bias of §11 is on inclined legs)


@dataclass(frozen=True)
class SwitchCapture:
    """How one new leg was captured after the switch to it (docs/design.md §11)."""

    time: float                      # s, the switch
    leg: int                         # the new leg's index k
    initial_cross_track: float       # m, y_e at the switch (the distance the capture has to close)
    initial_vertical: float          # m, z_e at the switch
    cross_overshoot: float | None    # m, how far y_e went past 0 to the other side; None: |y_e| < CAPTURED_ERROR
    vertical_overshoot: float | None  # m, the same of z_e
    capture_time: float | None       # s after the switch until |y_e|, |z_e| < CAPTURED_ERROR for good; None: never
    cross_track_rms: float | None    # m, RMS of y_e over the SWITCH_WINDOW after the switch
    avoiding: bool                   # avoidance (y_ed ≠ 0) began within the window: the capture is cut there


def _overshoot(errors: np.ndarray) -> float | None:
    """How far the error went past zero from the side it started on, or None when it started within
    CAPTURED_ERROR (nothing to capture on that axis)."""
    if errors.size == 0 or not math.isfinite(errors[0]) or abs(errors[0]) < CAPTURED_ERROR:
        return None
    beyond = -math.copysign(1.0, errors[0]) * errors
    return float(max(0.0, np.nanmax(beyond)))


def switch_captures(data: MissionData) -> list[SwitchCapture]:
    """Each leg switch of the mission and how the new leg was captured: each is followed until the next switch,
    the end of the mission, or the start of an avoidance (the errors are then to the moved path)."""
    t = data.t
    inside = in_mission(data)
    avoiding = np.nan_to_num(data.cross_offset) != 0.0
    switches = leg_switch_times(data)
    ends = list(switches[1:]) + [t[inside].max() + 1e-9 if inside.any() else math.inf] if switches.size else []
    captures = []
    for start, end in zip(switches, ends, strict=True):
        span = inside & (t >= start) & (t < end)
        cut = span & avoiding
        cut_time = float(t[cut].min()) if cut.any() else math.inf
        window = span & (t < cut_time) & np.all(np.isfinite(data.path_error[:, 1:3]), axis=1)
        if not window.any():  # avoiding from the switch on: nothing to measure the capture of the leg by
            leg = data.leg[span][0] if span.any() else -1
            captures.append(SwitchCapture(float(start), int(leg), math.nan, math.nan, None, None, None, None, True))
            continue
        cross, vertical = data.path_error[window, 1], data.path_error[window, 2]
        times = t[window]
        outside = np.maximum(np.abs(cross), np.abs(vertical)) >= CAPTURED_ERROR
        if not outside.any():
            capture = 0.0
        elif outside[-1]:
            capture = None
        else:
            capture = float(times[np.flatnonzero(outside)[-1] + 1] - start)
        early = times < start + SWITCH_WINDOW
        captures.append(SwitchCapture(
            time=float(start), leg=int(data.leg[window][0]), initial_cross_track=float(cross[0]),
            initial_vertical=float(vertical[0]), cross_overshoot=_overshoot(cross),
            vertical_overshoot=_overshoot(vertical), capture_time=capture,
            cross_track_rms=float(np.sqrt(np.mean(cross[early] ** 2))),
            avoiding=bool(cut_time < start + SWITCH_WINDOW)))
    return captures


@dataclass(frozen=True)
class LegSteadyState:
    """A leg's last STEADY_WINDOW seconds (docs/design.md §11): the steady-state error, sway and heave."""

    leg: int                 # the leg's index k
    mean_cross_track: float  # m, mean of y_e (signed: a bias keeps its sign)
    mean_vertical: float     # m, mean of z_e
    mean_abs_cross_track: float  # m, mean |y_e|
    mean_abs_vertical: float     # m, mean |z_e|
    mean_sway: float         # m/s, mean v
    mean_heave: float        # m/s, mean w
    sway_heave_spread: float  # m/s, the larger of (max − min) of v and of w: how far from settled they are
    path_slope: float        # rad, the leg's angle below the horizontal, atan2(Δζ, horizontal length)
    settled: bool            # the window lies in the tracking windows and |y_e|, |z_e| < CAPTURED_ERROR all
                             # through it: the leg was captured before its last seconds began


def leg_steady_states(data: MissionData, window: float = STEADY_WINDOW) -> list[LegSteadyState]:
    """Every leg that ended (a switch followed it or the mission completed), over its last ``window`` s, leaving
    out avoidance; a leg with nothing left is left out."""
    tracked = tracking_windows(data)
    result = []
    for leg, final in ended_leg_windows(data, window):
        cross, vertical = data.path_error[final, 1], data.path_error[final, 2]
        sway, heave = data.velocity[final, 1], data.velocity[final, 2]
        slope = math.nan
        if 0 < leg < len(data.waypoints):
            step = data.waypoints[leg] - data.waypoints[leg - 1]
            slope = math.atan2(float(step[2]), float(np.hypot(step[0], step[1])))
        result.append(LegSteadyState(
            leg=int(leg), mean_cross_track=float(cross.mean()), mean_vertical=float(vertical.mean()),
            mean_abs_cross_track=float(np.abs(cross).mean()), mean_abs_vertical=float(np.abs(vertical).mean()),
            mean_sway=float(sway.mean()), mean_heave=float(heave.mean()),
            sway_heave_spread=float(max(np.ptp(sway), np.ptp(heave))), path_slope=slope,
            settled=bool(tracked[final].all() and np.max(np.abs(data.path_error[final, 1:3])) < CAPTURED_ERROR)))
    return result


def _rms(values: np.ndarray) -> float | None:
    values = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(values ** 2))) if values.size else None


def _updates(values: np.ndarray) -> np.ndarray:
    """Indices at which a held (zero-order) series took a new value: the guidance's own steps."""
    change = np.ones(values.size, dtype=bool)
    change[1:] = values[1:] != values[:-1]
    return np.flatnonzero(change & np.isfinite(values))


def fidelity_metrics(data: MissionData) -> dict:
    """The scalar metrics of the further claims (docs/design.md §11), None where the run holds nothing to
    compute one from; the per-switch and per-leg lists are :func:`switch_captures` and :func:`leg_steady_states`."""
    inside = in_mission(data)
    cruising = inside & (data.t >= SETTLING_TIME)
    captures = switch_captures(data)
    followed = [c for c in captures if not c.avoiding]
    legs = leg_steady_states(data)

    def largest(values):
        values = [v for v in values if v is not None]
        return max(values) if values else None

    # z_e at the guidance's own steps (it is held on the grid in between): its rate between successive steps on
    # one leg, weighted by their spacing (a switch moves the reference: z_e jumps with no motion of the vehicle's)
    vertical = np.where(cruising, data.path_error[:, 2], np.nan)
    steps = _updates(vertical)
    same_leg = data.leg[steps][1:] == data.leg[steps][:-1]
    spacing = np.diff(data.t[steps])[same_leg]
    rate = np.diff(vertical[steps])[same_leg] / spacing if steps.size > 1 else np.zeros(0)
    switch_windows = np.zeros(data.t.size, dtype=bool)
    for c in followed:
        switch_windows |= (data.t >= c.time) & (data.t < c.time + SWITCH_WINDOW)
    switch_windows &= inside & (np.nan_to_num(data.cross_offset) == 0.0)
    result = {
        "switch_cross_overshoot_max_m": largest(c.cross_overshoot for c in followed),
        "switch_vertical_overshoot_max_m": largest(c.vertical_overshoot for c in followed),
        "switch_capture_time_max_s": (None if any(c.capture_time is None for c in followed)
                                      else largest(c.capture_time for c in followed)),
        "switch_cross_track_rms_m": _rms(data.path_error[switch_windows, 1]),
        "depth_error_rms_m": _rms(data.path_error[cruising, 2]),
        "depth_error_rate_rms_mps": float(np.sqrt(np.sum(rate ** 2 * spacing) / np.sum(spacing)))
        if rate.size else None,
        "surge_error_rms_mps": _rms(data.velocity[cruising, 0] - data.setpoint[cruising, 0]),
        "max_sway_mps": None if not cruising.any() else float(np.nanmax(np.abs(data.velocity[cruising, 1]))),
        "max_heave_mps": None if not cruising.any() else float(np.nanmax(np.abs(data.velocity[cruising, 2]))),
        "sway_heave_spread_max_mps": largest(leg.sway_heave_spread for leg in legs if leg.settled),
        "pitch_rate_tracking_rms": _rms(data.velocity[cruising, 3] - data.setpoint[cruising, 1]),
        "yaw_rate_tracking_rms": _rms(data.velocity[cruising, 4] - data.setpoint[cruising, 2]),
        "rate_bound_excess_fraction": None,
        "settled_legs": sum(leg.settled for leg in legs),
        "steady_cross_track_max_m": largest(leg.mean_abs_cross_track for leg in legs if leg.settled),
        "steady_vertical_max_m": largest(leg.mean_abs_vertical for leg in legs if leg.settled),
        "steady_vertical_level_max_m": largest(leg.mean_abs_vertical for leg in legs
                                               if leg.settled and abs(leg.path_slope) < LEVEL_SLOPE),
    }
    if data.rate_bounds is not None and cruising.any():
        bounds = np.asarray(data.rate_bounds, dtype=float)
        rates = np.abs(data.velocity[cruising, 3:5])
        result["rate_bound_excess_fraction"] = float(np.mean(np.any(rates > bounds, axis=1)))
    return result


def fidelity_tables(data: MissionData) -> dict[str, list[dict]]:
    """The per-switch and per-leg lists, as metrics.json keeps them."""
    return {"leg_switches": [asdict(c) for c in switch_captures(data)],
            "leg_steady_states": [asdict(leg) for leg in leg_steady_states(data)]}
