"""Solve time of the cart_pendulum swing-up: function evaluations vs IPOPT itself, interpreted vs
compiled NLP functions, side by side in one run.

The task's multiple shooting (RKMK4) and Legendre collocation, each with interpreted and compiled
NLP functions, are solved ``--repeats`` times from the naive guess; the figures are medians.
"eval" is the wall time CasADi spent evaluating the NLP's functions (IPOPT's callbacks), "ipopt"
the rest of the solve (the linear algebra and the algorithm). Compiled functions are built once
into a fresh cache (gcc -O1) before the timed solves; the build time is reported separately.

    python benchmarks/plan_cart_pendulum.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner import systems
from planner.ocp import solve
from planner.planning import transcribe, versions


def measure(config, repeats: int) -> dict:
    system = systems.get("cart_pendulum")
    tr = transcribe(config, system.build(config))
    t0 = time.perf_counter()
    results = [solve(tr.nlp, config.solver.options_for(tr))]
    first = time.perf_counter() - t0
    results += [solve(tr.nlp, config.solver.options_for(tr)) for _ in range(repeats - 1)]
    walls = [r.wall_s for r in results]
    evals = [r.eval_wall_s for r in results]
    r = results[0]
    return {
        "status": r.status.value, "iterations": r.iterations, "cost": r.cost,
        "median_solve_s": float(np.median(walls)),
        "median_eval_s": float(np.median(evals)),
        "median_ipopt_s": float(np.median(np.subtract(walls, evals))),
        "eval_fraction": float(np.median(np.divide(evals, walls))),
        "first_call_s": first,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    system = systems.get("cart_pendulum")
    base = system.load_config("swing_up")
    out = {"benchmark": "plan_cart_pendulum", "task": "swing_up", "repeats": args.repeats,
           "configurations": {}}
    with tempfile.TemporaryDirectory() as cache:
        os.environ["TWINPLAN_CACHE"] = cache  # a cold cache: the first compiled call builds
        for method in ("multiple_shooting", "collocation"):
            for compiled in (False, True):
                config = replace(base, solver=replace(base.solver, compiled=compiled),
                                 transcription=replace(base.transcription, method=method))
                label = f"{config.transcription.label}/{'compiled' if compiled else 'interpreted'}"
                row = measure(config, args.repeats)
                if compiled:
                    row["build_s"] = row["first_call_s"] - row["median_solve_s"]
                out["configurations"][label] = row
    rows = out["configurations"]
    fastest = min(rows, key=lambda k: rows[k]["median_solve_s"])
    interpreted = rows[f"{base.transcription.label}/interpreted"]
    out["speedup_compiled"] = (interpreted["median_solve_s"]
                               / rows[f"{base.transcription.label}/compiled"]["median_solve_s"])
    out["fastest"] = fastest
    out["fastest_eval_fraction"] = rows[fastest]["eval_fraction"]
    out["goal_eval_fraction_le_0.3"] = out["fastest_eval_fraction"] <= 0.3
    out["versions"] = versions()
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
