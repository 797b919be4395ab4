"""How far the default swing-up plan's own controls, re-integrated finely (100 RKMK4 sub-steps
per interval), land from its planned final state. Prints JSON.

    python benchmarks/resimulate_swing_up.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner import systems
from planner.planning import plan_task, resimulate
from planner.systems import cart_pendulum as cp


def main() -> None:
    system = systems.get("cart_pendulum")
    config = system.load_config("swing_up")
    plan = plan_task(system, config).plan
    model = cp.Model(config.transcription.rotation)
    err = np.abs(resimulate(plan, model.ode, model.layout)[-1] - plan.states[-1])
    n = model.n_rot
    print(json.dumps({
        "transcription": config.transcription.label, "intervals": config.transcription.intervals,
        "substeps": config.transcription.substeps,
        "final_error": dict(zip(plan.state_names, err.tolist(), strict=True)),
        "max_pose_error_m": float(err[0:2].max()),
        "max_orientation_coordinate_error": float(err[3:3 + n].max()),
        "max_rate_error": float(err[3 + n:].max()),
    }, indent=2))


if __name__ == "__main__":
    main()
