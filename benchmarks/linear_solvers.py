"""IPOPT's two linear solvers in CasADi, MUMPS and SPRAL, on the planner's KKT systems.

Where IPOPT's own work (its factorizations) is most of an iteration — the n-link chains of
``benchmarks/scaling.py`` under implicit Radau collocation, 81% of each iteration at n = 32 —
the linear solver is the lever. Each case is solved with MUMPS (the planner's ordering for the
transcription, ``solver.ordering = auto``) and with SPRAL (``solver.linear_solver = spral``,
its defaults: METIS ordering, OpenMP on the machine's cores) in the same run:

- ``chain``: the n-link planar chain of ``benchmarks/scaling.py`` (hinges, Radau IIA degree 3,
  the RNEA residual), ``--iterations`` IPOPT iterations from the same guess, interpreted, each
  in a process of its own: CPU and wall time per iteration;
- ``swing_up``: the cart-pendulum's swing-up preset, interpreted, to convergence;
- ``leg``: the example leg's hop (``docs/examples/leg.xml``, ``leg_hop.toml``) on the contact
  schedule its two-stage strategy finds (``task.schedule``), interpreted, to convergence.

Per case and solver: status, iterations, cost, CPU and wall time per iteration (medians of
``--repeats`` where more than one), and SPRAL's ratio to MUMPS (CPU and wall). Prints JSON.

    python benchmarks/linear_solvers.py [--links 8 16 32] [--repeats 3] \\
        > benchmarks/results/linear_solvers.json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
SOLVERS = ("mumps", "spral")


def _chain(n: int, solver: str, iterations: int) -> dict:
    """The n-link chain's configuration of ``benchmarks/scaling.py``, in a child process."""
    spec = {"n": n, "joint": "hinge", "transcription": "radau", "algorithm": "rnea",
            "compiled": False, "max_iter": iterations,
            "overrides": [f"solver.linear_solver={solver}"]}
    p = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "scaling.py"), "--child",
                        json.dumps(spec)], capture_output=True, text=True, cwd=ROOT)
    if p.returncode != 0:
        return {"status": "error", "error": (p.stderr.strip().splitlines() or ["?"])[-1]}
    r = json.loads(p.stdout.strip().splitlines()[-1])
    return {"status": r["status"], "iterations": r["iterations"], "cost": r["cost"],
            "cpu_per_iteration_s": r["cpu_per_iteration_s"],
            "wall_per_iteration_s": r["wall_per_iteration_s"]}


def _planned(args: list[str], repeats: int) -> dict:
    """``twinplan plan`` with ``args`` ``repeats`` times, each from an empty build cache; the
    solver's figures read back from the plan."""
    runs = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory(prefix="twinplan-linsol-") as tmp:
            work = Path(tmp)
            env = {**os.environ, "TWINPLAN_CACHE": str(work / "cache")}
            p = subprocess.run([str(Path(sys.executable).with_name("twinplan")), "plan",
                                *args, "--out", str(work), "--run-id", "r"],
                               capture_output=True, text=True, env=env)
            plans = list(work.glob("*/r/plan.json")) + list(work.glob("*/r/plan.failed.json"))
            if not plans:
                return {"status": "error",
                        "error": (p.stderr.strip().splitlines() or ["?"])[-1]}
            runs.append(json.loads(plans[0].read_text())["solver"])
    its = [max(s["iterations"], 1) for s in runs]
    return {"status": runs[-1]["status"], "iterations": runs[-1]["iterations"],
            "cost": runs[-1]["cost"],
            "cpu_per_iteration_s": float(np.median([s["cpu_s"] / i for s, i in
                                                    zip(runs, its, strict=True)])),
            "wall_per_iteration_s": float(np.median([s["wall_s"] / i for s, i in
                                                     zip(runs, its, strict=True)]))}


def cases(links: list[int]) -> list[tuple[str, object]]:
    examples = ROOT / "docs" / "examples"
    out = [(f"chain n = {n}", lambda s, r, n=n: _chain(n, s, ITERATIONS)) for n in links]
    out.append(("cart_pendulum swing_up", lambda s, r: _planned(
        ["cart_pendulum", "--task", "swing_up", "--set", f"solver.linear_solver={s}"], r)))
    out.append(("leg hop on a contact schedule", lambda s, r: _planned(
        ["--mjcf", str(examples / "leg.xml"), "--task", str(examples / "leg_hop.toml"),
         "--set", f"task.schedule={LEG_SCHEDULE}", "--set", "solver.compiled=false",
         "--set", f"solver.linear_solver={s}"], r)))
    return out


ITERATIONS = 5
# the schedule the leg's two-stage strategy reads off its first stage (stance, flight,
# stance; the durations guesses), planned exactly from the standing guess
LEG_SCHEDULE = '[[0.45, ["foot"]], [0.07, []], [0.08, ["foot"]]]'


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--links", type=int, nargs="+", default=[8, 16, 32])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rows = []
    for name, run in cases(args.links):
        row = {"case": name}
        for solver in SOLVERS:
            print(f"linear_solvers: {name}, {solver}", file=sys.stderr, flush=True)
            t0 = time.perf_counter()
            row[solver] = run(solver, args.repeats)
            row[solver]["case_wall_s"] = time.perf_counter() - t0
        a, b = row["mumps"], row["spral"]
        if "cpu_per_iteration_s" in a and "cpu_per_iteration_s" in b:
            row["spral_over_mumps"] = {
                k: b[f"{k}_per_iteration_s"] / a[f"{k}_per_iteration_s"] for k in ("cpu", "wall")}
        rows.append(row)
    from planner.planning import versions

    print(json.dumps({"benchmark": "linear_solvers", "iterations": ITERATIONS,
                      "repeats": args.repeats, "cpus": os.cpu_count(), "cases": rows,
                      "versions": versions()}, indent=2))


if __name__ == "__main__":
    main()
