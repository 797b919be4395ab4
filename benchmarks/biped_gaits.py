"""Planning the biped's gaits: IPOPT's iterations and time per gait and actuation, from the
naive guess (the task's whole staged pipeline) and warm-started from the gait at a speed 0.1 m/s
away (the task's last stage alone, as ``twinplan study biped`` continues), interpreted and, with
``--compiled``, with the NLP's functions compiled (the build timed apart and cached; an NLP
whose generated C is over ``planner.codegen``'s size limit is reported as not compiled, with
its size). Each gait is solved under every MUMPS ordering of ``--orderings`` in the same run
(the first is the one the planner picks for collocation, ``solver.ordering = auto``; the
others are the ones it is judged against), with the cost each solve reached, so that a faster
ordering that found another optimum is seen, and what the warm-started plan's validity check
(its fine re-integration, ``planner.ocp.validity``) found. Prints JSON.

The anchor is a published figure, not a run here: TROPIC plans a warm-started periodic gait of
the 7-DoF RABBIT in 1.5 s (IPOPT with MA57 on a desktop CPU; FROST 6.9 s), the figure the
benchmark's ratio divides by.

    python benchmarks/biped_gaits.py --compiled [--orderings metis qamd] \
        > benchmarks/results/biped_gaits.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import casadi
import mujoco

from planner import systems
from planner.ocp.solve import ORDERINGS
from planner.planning import plan_task, segments_of
from planner.sweep import solve_from

TROPIC_WARM_S = 1.5  # s, RABBIT (7 DoF), warm-started, IPOPT + MA57, desktop CPU
GAITS = (("walk", "sea", 0.5), ("walk", "rigid", 0.5), ("run", "sea", 1.0),
         ("run", "rigid", 1.0))
STEP = 0.1  # m/s between the warm start's gait and the one solved


def _timed(solve):
    t0 = time.perf_counter()
    outcome = solve()
    return outcome, time.perf_counter() - t0


def gait(kind: str, actuation: str, speed: float, repeats: int, compiled: bool,
         ordering: str) -> dict:
    system = systems.get("biped")
    sets = [f"model.actuation={actuation}", f"solver.ordering={ordering}"]

    def config(v, extra=()):
        return system.load_config(kind, [*sets, f"task.speed={v}", *extra])

    naive, naive_s = _timed(lambda: plan_task(system, config(speed + STEP)))
    out = {"gait": kind, "actuation": actuation, "speed": speed, "ordering": ordering,
           "transcription": naive.plan.transcription,
           "path_constraints": config(speed).transcription.path,
           "naive": {"speed": speed + STEP, "status": naive.result.status.value,
                     "wall_s": naive_s, "last_stage_iterations": naive.result.iterations,
                     "cost": naive.result.cost}}
    if not naive.result.status.converged:
        return out
    start = segments_of(naive.plan)
    variants = [("interpreted", ())] + ([("compiled", ("solver.compiled=true",))]
                                        if compiled else [])
    for name, extra in variants:
        if extra:  # the build, timed apart (cached by source hash for the repeats)
            first, build_s = _timed(lambda e=extra: solve_from(system, config(speed, e), start))
            why = first.result.summary.get("compiled", "")
            if why != "native":  # not built (planner.codegen's limit): nothing to time
                out[name] = {"not_compiled": why, "first_solve_s": build_s}
                continue
        runs = [_timed(lambda e=extra: solve_from(system, config(speed, e), start))
                for _ in range(repeats)]
        results = [o.result for o, _ in runs]
        valid = runs[-1][0].plan.extra.get("validity") or {}
        out[name] = {
            # the last solve's plan on its fine re-integration (planner.ocp.validity)
            "validity": {"passed": valid.get("passed"), "failed": valid.get("failed", []),
                         "path": valid.get("path", {})},
            "status": [r.status.value for r in results],
            "iterations": [r.iterations for r in results],
            "solve_s": [r.wall_s for r in results],
            "median_solve_s": float(np.median([r.wall_s for r in results])),
            "median_iteration_ms": float(np.median([1e3 * r.wall_s / max(r.iterations, 1)
                                                    for r in results])),
            "cost": [r.cost for r in results],
            "eval_share": float(np.median([r.summary.get("eval_wall_s", np.nan) / r.wall_s
                                           for r in results])),
            "ratio_to_tropic": float(np.median([r.wall_s for r in results])) / TROPIC_WARM_S,
        }
        if extra:
            out[name]["first_solve_with_build_s"] = build_s
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--compiled", action="store_true")
    parser.add_argument("--orderings", nargs="+", default=["metis", "qamd"],
                        choices=sorted(ORDERINGS))
    args = parser.parse_args()
    rows = [gait(k, a, v, args.repeats, args.compiled, o)
            for o in args.orderings for k, a, v in GAITS]
    print(json.dumps({
        "benchmark": "biped_gaits", "repeats": args.repeats, "step_m_s": STEP,
        "orderings": args.orderings,
        "tropic_warm_s": TROPIC_WARM_S, "gaits": rows,
        "versions": {"casadi": casadi.__version__, "mujoco": mujoco.__version__,
                     "machine": f"{platform.machine()}, {os.cpu_count()} cores"},
    }, indent=2))


if __name__ == "__main__":
    main()
