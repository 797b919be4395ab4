"""Solve time of the cart_pendulum swing-up: function evaluations vs IPOPT itself, interpreted vs
compiled NLP functions, side by side in one run.

Each configuration is solved ``--repeats`` times from the naive guess; the figures are medians.
"eval" is the wall time CasADi spent evaluating the NLP's functions (IPOPT's callbacks), "ipopt"
the rest of the solve (the linear algebra and the algorithm). Compiled functions are built once
(JIT, gcc -O1) before the timed solves; the build time is reported separately.

    python benchmarks/plan_cart_pendulum.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner import systems
from planner.ocp import solve
from planner.planning import versions


def measure(config, repeats: int) -> dict:
    system = systems.get("cart_pendulum")
    problem, X, U = system.build(config)
    tr = config.transcription.apply(problem)
    tr.set_guess(X, U)
    t0 = time.perf_counter()
    results = [solve(tr.nlp, config.solver.options)]
    first = time.perf_counter() - t0
    results += [solve(tr.nlp, config.solver.options) for _ in range(repeats - 1)]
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
    out = {"benchmark": "plan_cart_pendulum", "task": "swing_up",
           "transcription": base.transcription.label, "repeats": args.repeats,
           "configurations": {}}
    for label, compiled in (("interpreted", False), ("compiled", True)):
        config = replace(base, solver=replace(base.solver, compiled=compiled))
        out["configurations"][label] = measure(config, args.repeats)
    c, i = out["configurations"]["compiled"], out["configurations"]["interpreted"]
    c["build_s"] = c["first_call_s"] - c["median_solve_s"]
    out["speedup_compiled"] = i["median_solve_s"] / c["median_solve_s"]
    out["fastest_eval_fraction"] = min(c["eval_fraction"], i["eval_fraction"])
    out["goal_eval_fraction_le_0.3"] = out["fastest_eval_fraction"] <= 0.3
    out["versions"] = versions()
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
