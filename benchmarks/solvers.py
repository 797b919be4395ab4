"""IPOPT against FATROP on every task preset of every system, as ``twinplan plan`` solves it.
Prints JSON.

Per preset, its NLP as FATROP is given it (from the preset's own guess, multiple shooting in
carried form, collocation's interval variables its stage's controls) is first put in
stage-wise order (``planner.ocp.stagewise``); where it has none — covariance constraints, a
complementarity row across two nodes — the reason is recorded
and nothing is solved (FATROP cannot take the problem, so there is no
comparison to make). Otherwise the preset is planned ``--repeats`` times with each solver through
the whole pipeline (``planning.plan_task``): iterations, median wall time, the share spent in
function evaluations, the cost, and whether FATROP reached IPOPT's optimum (relative difference
at most ``SAME``).

    python benchmarks/solvers.py [--repeats 3] > benchmarks/results/solvers.json
    python benchmarks/solvers.py --presets biped/walk biped/run --repeats 1 \
        --update benchmarks/results/solvers.json

``--presets`` plans only the presets named; ``--update`` then writes the file given with those
presets' results replaced and every other kept, each stamped with the date it was measured.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import casadi as ca

from planner import systems
from planner.errors import ConfigError
from planner.ocp.stagewise import NotStagewise, stage_order
from planner.planning import plan_task, transcribe

SAME = 1e-6  # relative cost difference still the same optimum (the tolerance is 1e-8)
CONVERGED = ("success", "acceptable")


def measure(system, task: str, solver: str, repeats: int) -> dict:
    config = system.load_config(task, [f"solver.name={solver}"])
    runs = [plan_task(system, config).result for _ in range(repeats)]
    walls = [r.wall_s for r in runs]
    return {"status": runs[-1].status.value, "iterations": runs[-1].iterations,
            "cost": runs[-1].cost, "solve_s": walls, "median_solve_s": float(np.median(walls)),
            "eval_share": float(np.median([r.eval_wall_s / r.wall_s for r in runs]))}


def preset(system, task: str, repeats: int) -> dict:
    config = system.load_config(task, ["solver.name=fatrop"])
    try:
        order = stage_order(transcribe(config, system.build(config)).nlp)
    except NotStagewise as e:
        return {"stagewise": False, "reason": str(e)}
    try:  # a staged task's later stage may have no stage-wise form (covariance constraints)
        fatrop = measure(system, task, "fatrop", repeats)
    except ConfigError as e:
        return {"stagewise": False, "reason": str(e).removeprefix(
            "solver.name = fatrop needs a stage-wise NLP: ")}
    out = {"stagewise": True, "stages": order.stages,
           "ipopt": measure(system, task, "ipopt", repeats), "fatrop": fatrop}
    a, b = out["ipopt"]["cost"], out["fatrop"]["cost"]
    out["same_optimum"] = bool(abs(a - b) <= SAME * abs(a))
    out["fatrop_over_ipopt"] = out["fatrop"]["median_solve_s"] / out["ipopt"]["median_solve_s"]
    return out


def _converged(r: dict) -> bool:
    return all(r[k]["status"] in CONVERGED for k in ("ipopt", "fatrop"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--presets", nargs="+", metavar="SYSTEM/TASK")
    parser.add_argument("--update", type=Path, metavar="JSON")
    args = parser.parse_args()
    results = {}
    today = datetime.date.today().isoformat()
    for name in sorted(systems.load_all()):
        system = systems.get(name)
        for task in system.tasks():
            if args.presets and f"{name}/{task}" not in args.presets:
                continue
            print(f"{name}/{task}", file=sys.stderr, flush=True)
            results[f"{name}/{task}"] = {**preset(system, task, args.repeats),
                                         "repeats": args.repeats, "measured": today}
    if args.update is not None and args.update.is_file():
        old = json.loads(args.update.read_text())["presets"]
        results = {k: results.get(k, old.get(k)) for k in sorted({*old, *results})}
    compared = [r for r in results.values() if r["stagewise"]]
    text = json.dumps({
        "benchmark": "solvers", "repeats": args.repeats, "presets": results,
        "fatrop_wins_everywhere": bool(compared) and all(
            r["fatrop_over_ipopt"] < 1 and r["same_optimum"] for r in compared
            if _converged(r)),
        "versions": {"casadi": ca.__version__,
                     "machine": f"{platform.machine()}, {os.cpu_count()} cores"},
    }, indent=2)
    if args.update is not None:
        args.update.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
