"""Why MPC+SMC overshoots a new leg where LOS+SMC does not (docs/design.md §11, "Leg capture"): the paper mission
in the direct runtime once per hypothesis that a parameter can test, and the report's own per-switch metrics
(auv_bringup.report_fidelity) over the switches made outside avoidance.

    .venv/bin/python tools/leg_capture.py            # every row, ~15 s each
    .venv/bin/python tools/leg_capture.py "Table 2"  # the rows whose label contains the text

Run from the repository root with the venv's environment (make's RUN_ENV: AMENT_PREFIX_PATH=.venv). The hypotheses
that need another prediction model (an exact discretisation, a Jacobian linearisation, moves held to Np) are not
parameters; docs/design.md §11 gives their figures from a side study that patched the model.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from auv_bringup.direct import run_direct
from auv_bringup.launch_config import load_parameter_set
from auv_bringup.report_fidelity import switch_captures
from auv_bringup.report_metrics import metrics
from auv_bringup.scenario import load_scenario

G, C = "guidance", "controller"
ROWS = [
    ("MPC+SMC, Table 2", "mpc_smc", []),
    ("LOS+SMC", "los_smc", []),
    ("stability constraint (28) off", "mpc_smc", [(G, "mpc.stability_constraint", False)]),
    ("u_max,2 = 0.4 rad/s", "mpc_smc", [(G, "mpc.max_yaw_rate", 0.4)]),
    ("u_max,2 = 0.1 rad/s", "mpc_smc", [(G, "mpc.max_yaw_rate", 0.1)]),
    ("reference lag off", "mpc_smc", [(C, "reference_lag", False)]),
    ("T2 = 0.5 s (guidance and lag)", "mpc_smc", [(G, "mpc.yaw_lag", 0.5), (C, "lag.yaw_time_constant", 0.5)]),
    ("T2 = 2 s (guidance and lag)", "mpc_smc", [(G, "mpc.yaw_lag", 2.0), (C, "lag.yaw_time_constant", 2.0)]),
    ("Np = 20", "mpc_smc", [(G, "mpc.prediction_horizon", 20)]),
    ("Np = 40", "mpc_smc", [(G, "mpc.prediction_horizon", 40)]),
    ("R = [2, 10]", "mpc_smc", [(G, "mpc.input_weights", [2.0, 10.0])]),
    ("Q_ψ = 5", "mpc_smc", [(G, "mpc.state_weights", [2.0, 2.0, 2.0, 5.0, 1.0, 1.0])]),
    ("config/sets/mpc_damped.yaml", "mpc_smc",
     [entry[:3] for entry in load_parameter_set(Path("config/sets/mpc_damped.yaml"))]),
]


def row(label: str, method: str, overrides: list) -> str:
    result = run_direct(load_scenario("config/scenarios/paper.yaml"), method, Path("config/params.yaml"),
                        overrides=overrides, stop_on_contact=False)
    data = result.mission_data(label)
    # the switches that have a leg to capture (|y_e| ≥ 0.5 m at the switch) outside avoidance
    captures = [c for c in switch_captures(data) if not c.avoiding and c.cross_overshoot is not None]

    def mean(values) -> float:
        values = [v for v in values if v is not None]
        return float(np.mean(values)) if values else float("nan")

    m = metrics(data)
    return (f"| {label} | {mean(c.cross_overshoot for c in captures):.2f} | "
            f"{max(c.cross_overshoot for c in captures):.2f} | {mean(c.capture_time for c in captures):.1f} | "
            f"{mean(c.cross_track_rms for c in captures):.2f} | {mean(c.vertical_overshoot for c in captures):.2f} | "
            f"{m['rudder_mse_deg2']:.1f} | {m['cross_track_rms_m']:.3f} | {m['min_hull_clearance_m']:.2f} |")


def main(argv: list[str]) -> int:
    chosen = [r for r in ROWS if not argv or any(text in r[0] for text in argv)]
    print(f"{len(chosen)} run(s); means over the switches with a leg to capture, outside avoidance")
    print("| run | overshoot y_e, mean (m) | worst (m) | capture (s) | y_e RMS, 20 s (m) | overshoot z_e (m) "
          "| rudder MSE (deg²) | cross-track RMS (m) | hull clearance (m) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for label, method, overrides in chosen:
        print(row(label, method, overrides), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
