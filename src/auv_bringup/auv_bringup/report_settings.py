"""What a recorded run used that auv-report judges it by: the fin limit δ_max (the saturation rates, Fig. 5's
limit lines), the hull capsule (the hull clearance), the MPC's bounds on q_d and r_d (Fig. 6), the guidance's
safe distance y_es (the clearance verdict) and the digests of the vehicle the controller and the simulator held.

Each is read from the bag first: the last value the node put in its /diagnostics status (the controller's
``auv_control/controller``, the simulator's ``auv_sim/simulator``, the guidance's ``auv_guidance/guidance``).
For a bag made before the node reported it, from the checked params file auv-launch wrote beside the bag
(``<bag>.d/<node>.yaml``). Else the default, and the run's warnings say so in one line, never silently; the safe
distance has no default (without it the clearance is judged against none). Controller and simulator digests
that differ are a warning too: the controllers' nominal model was not the plant (it may be on purpose).

No ROS, no simulator, no guidance: the defaults are the shared models' (auv_model), but for the MPC's bounds,
repeated here (:data:`DEFAULT_RATE_BOUNDS`; test_report checks them against auv_guidance.mpc.MpcSettings).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from auv_bringup.scenario import load_yaml
from auv_common import interface
from auv_common.settings import flatten_parameters
from auv_model.hull import HullSettings
from auv_model.remus100 import Remus100

DEFAULT_RATE_BOUNDS = (0.15, 0.2)  # rad/s: MpcSettings' max_pitch_rate, max_yaw_rate (not imported: no numba)
HULL_KEYS = ("length", "diameter", "nose_ahead_of_origin")
# the statuses the settings come from, and their values that are text, not numbers
STATUSES = (interface.CONTROLLER_STATUS, interface.SIMULATOR_STATUS, interface.GUIDANCE_STATUS)
TEXT_VALUES = ("vehicle_digest", "method", "avoidance_rule")


def number(text: str) -> float:
    """A /diagnostics value as a number ("True" 1, "False" 0); NaN if it is none."""
    if text in ("True", "False"):
        return float(text == "True")
    try:
        return float(text)
    except ValueError:
        return math.nan


def fin_limit_text(limit: float) -> str:
    """±δ_max in degrees, as many digits as it needs: ±25°, ±13.6°."""
    return f"±{math.degrees(limit):.3g}°"


class StatusValues:
    """The latest value of each key of the :data:`STATUSES`, as the bag is read (a non-finite number is none)."""

    def __init__(self) -> None:
        self.values: dict[str, dict[str, str]] = {name: {} for name in STATUSES}

    def add(self, name: str, values: Mapping[str, str]) -> None:
        target = self.values.get(name)
        if target is not None:
            target.update((key, text) for key, text in values.items()
                          if key in TEXT_VALUES or math.isfinite(number(text)))


def launch_parameters(bag: Path, node: str) -> dict[str, Any]:
    """The parameters (flattened: ``vehicle.fin_limit``) of the params file auv-launch wrote for ``node`` beside
    the bag (``<bag>.d/<node>.yaml``); empty if there is none or it cannot be read."""
    try:
        tree = load_yaml((bag.with_suffix(".d") / f"{node}.yaml").read_text(encoding="utf-8"))
        return flatten_parameters(tree[node]["ros__parameters"])
    except Exception:  # no file, broken YAML, another layout: as if there were none
        return {}


def real_value(values: Mapping[str, Any], key: str) -> float | None:
    """The finite number under ``key`` (a recorded string or a params file's number); None if there is none."""
    value = values.get(key)
    if isinstance(value, str):
        value = number(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return None
    return float(value)


def _reals(values: Mapping[str, Any], *keys: str) -> tuple[float, ...] | None:
    found = tuple(real_value(values, key) for key in keys)
    return None if None in found else found


def hull_from_values(values: Mapping[str, Any], prefix: str) -> HullSettings | None:
    """The hull of ``values`` (a status's ``hull_length``..., a params file's ``hull.length``...: ``prefix``);
    None if one is missing or it is not a hull the simulator can have used."""
    found = _reals(values, *(prefix + key for key in HULL_KEYS))
    try:
        return None if found is None else HullSettings(*found)
    except ValueError:  # out of range: not a hull the simulator can have used
        return None


def _rate_bounds(status: Mapping[str, str], params: Mapping[str, Any]) -> tuple[bool, tuple[float, ...] | None]:
    """(whether the run records them, the MPC's (q_d, r_d) bounds: None for a run without any, the LOS law's)."""
    if (status.get("method") or params.get("method")) == "los":
        return True, None
    recorded = _reals(status, "max_pitch_rate", "max_yaw_rate")
    if recorded is not None:  # the guidance reports 0 for the LOS law, which has none
        return True, recorded if min(recorded) > 0.0 else None
    beside = _reals(params, "mpc.max_pitch_rate", "mpc.max_yaw_rate")
    return beside is not None, beside


def run_settings(bag: Path, recorded: StatusValues) -> dict[str, Any]:
    """The settings of the run recorded in ``bag`` (the keyword arguments of
    :class:`~auv_bringup.report_data.MissionData` of the same names): ``fin_limit``, ``hull``,
    ``rate_bounds``, ``safe_distance``, ``vehicle_digests``, ``avoidance_rule`` and the ``warnings`` about them."""
    controller, simulator, guidance = (recorded.values[name] for name in STATUSES)
    params = {node: launch_parameters(bag, node) for node in ("controller", "simulator", "guidance")}
    assumed = []  # (what, the default assumed)
    fin_limit = real_value(controller, "fin_limit")
    if fin_limit is None:
        fin_limit = real_value(params["controller"], "vehicle.fin_limit")
    if fin_limit is None:
        fin_limit = Remus100().fin_limit
        assumed.append(("fin limit", fin_limit_text(fin_limit)))
    hull = hull_from_values(simulator, "hull_") or hull_from_values(params["simulator"], "hull.")
    if hull is None:
        hull = HullSettings()
        assumed.append(("hull", f"{hull.length:g} m × {hull.diameter:g} m (the nose {hull.nose_ahead_of_origin:g} m "
                                "ahead of the centre of buoyancy)"))
    recorded_bounds, rate_bounds = _rate_bounds(guidance, params["guidance"])
    if not recorded_bounds:
        rate_bounds = DEFAULT_RATE_BOUNDS
        assumed.append(("MPC rate bounds", f"±{rate_bounds[0]:g} rad/s on q_d and ±{rate_bounds[1]:g} rad/s on "
                                           "r_d"))
    safe_distance = real_value(guidance, "safe_distance")
    if safe_distance is None:
        safe_distance = real_value(params["guidance"], "avoidance.safe_distance")
    # which avoidance rule chose the penalty: the guidance says so since issue 28; a bag from before used the paper's
    rule = guidance.get("avoidance_rule") or params["guidance"].get("avoidance.rule") or "paper"
    digests = {node: values["vehicle_digest"] for node, values in (("controller", controller),
                                                                    ("simulator", simulator))
               if values.get("vehicle_digest")}
    warnings = []
    if assumed:
        names = [what for what, _ in assumed]
        listed = " or ".join(filter(None, (", ".join(names[:-1]), names[-1])))
        warnings.append(f"{bag}: records no {listed} (neither on /diagnostics nor in {bag.with_suffix('.d')}/): "
                        "assuming the default " + ", ".join(f"{what} {value}" for what, value in assumed))
    if len(set(digests.values())) > 1:
        warnings.append(f"{bag}: the controller's vehicle (digest {digests['controller']}) is not the simulator's "
                        f"({digests['simulator']}): the controllers' nominal model was not the plant")
    return {"fin_limit": fin_limit, "hull": hull, "rate_bounds": rate_bounds, "safe_distance": safe_distance,
            "vehicle_digests": digests, "avoidance_rule": str(rule), "warnings": tuple(warnings)}
