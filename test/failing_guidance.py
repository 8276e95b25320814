"""The project's guidance node, its MPC handed a QP solver that fails a seeded fraction of the solves (the
fault injection of test_graph, joined to a run with auv-launch --external guidance).

    python failing_guidance.py RATE SEED --ros-args --params-file <bag>.d/guidance.yaml
"""

from __future__ import annotations

import functools
import sys

from auv_common.node_main import main_for
from auv_guidance.guidance_node import GuidanceNode

from faults import daqp_failing

if __name__ == "__main__":
    rate, seed = float(sys.argv[1]), int(sys.argv[2])
    del sys.argv[1:3]
    main_for("guidance", functools.partial(GuidanceNode, solver=daqp_failing(rate, seed)))
