"""The default swing-up from the naive guess with every transcription: status, iterations, cost,
wall time; one JSON document.

    python benchmarks/swing_up_matrix.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner import systems
from planner.planning import plan_task, versions

METHODS = ("rk4", "baumgarte", "rkmk4", "rk4_projection", "collocation")


def main() -> None:
    system = systems.get("cart_pendulum")
    rows = []
    for rotation in ("quat", "dcm"):
        for method in METHODS:
            sets = [f"transcription.rotation={rotation}",
                    "transcription.method=collocation" if method == "collocation" else
                    f"transcription.integrator={method}"]
            r = plan_task(system, system.load_config("swing_up", sets)).result
            rows.append({"rotation": rotation, "method": method, "status": r.status.value,
                         "iterations": r.iterations, "cost": r.cost, "wall_s": r.wall_s,
                         "constraint_violation": r.constraint_violation})
    print(json.dumps({"benchmark": "swing_up_matrix", "rows": rows, "versions": versions()},
                     indent=2))


if __name__ == "__main__":
    main()
