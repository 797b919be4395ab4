"""A multiple-shooting step written out (``transcription.step = inline``) against one that calls
the ODE at each stage (``calls``), on the cart-pendulum swing-up with every integrator for
rotations. Prints JSON.

Per integrator and form: the compiled NLP's build (the time to generate and compile it, from an
empty cache, and the library's size) and its solve, and the interpreted solve; each
solve ``--repeats`` times after the first, the figure the median of IPOPT's wall time; the
ratios calls / inline in the same run. Both forms must reach the same cost.

    python benchmarks/step_form.py [--repeats 3] > benchmarks/results/step_form.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import casadi as ca

from planner import systems
from planner.integrators import ROTATION_METHODS
from planner.ocp import solve
from planner.planning import transcribe

SAME = 1e-6  # relative cost difference still the same optimum (the tolerance is 1e-8)


def measure(integrator: str, step: str, compiled: bool, repeats: int) -> dict:
    system = systems.get("cart_pendulum")
    config = system.load_config("swing_up", [
        f"transcription.integrator={integrator}", f"transcription.step={step}",
        f"solver.compiled={str(compiled).lower()}"])
    with tempfile.TemporaryDirectory() as cache:
        os.environ["TWINPLAN_CACHE"] = cache  # the build measured, not found in a cache
        tr = transcribe(config, system.build(config))
        options = config.solver.options_for(tr)
        t0 = time.perf_counter()
        first = solve(tr.nlp, options)
        build_s = time.perf_counter() - t0 - first.wall_s
        library = sum(p.stat().st_size for p in Path(cache).glob("*.so"))
        runs = [solve(tr.nlp, options) for _ in range(repeats)]
    out = {"status": runs[-1].status.value, "iterations": runs[-1].iterations,
           "cost": runs[-1].cost, "solve_s": [r.wall_s for r in runs],
           "median_solve_s": float(np.median([r.wall_s for r in runs])),
           "eval_share": float(np.median([r.eval_wall_s / r.wall_s for r in runs]))}
    if compiled:
        out.update(build_s=build_s, library_bytes=library, native=first.compiled == "native")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--integrators", default=",".join(ROTATION_METHODS))
    args = parser.parse_args()
    results = {}
    for integrator in args.integrators.split(","):
        r = {}
        for step in ("inline", "calls"):
            for compiled in (False, True):
                key = f"{step}, {'compiled' if compiled else 'interpreted'}"
                r[key] = measure(integrator, step, compiled, args.repeats)
                print(f"{integrator} {key}: {json.dumps(r[key])}", file=sys.stderr, flush=True)
        ref = r["inline, interpreted"]["cost"]
        r["same_optimum"] = all(abs(v["cost"] - ref) <= SAME * abs(ref) for v in r.values())
        r["calls_over_inline"] = {
            "build_s": r["calls, compiled"]["build_s"] / r["inline, compiled"]["build_s"],
            "compiled_solve": r["calls, compiled"]["median_solve_s"]
            / r["inline, compiled"]["median_solve_s"],
            "interpreted_solve": r["calls, interpreted"]["median_solve_s"]
            / r["inline, interpreted"]["median_solve_s"]}
        results[integrator] = r
    print(json.dumps({
        "benchmark": "step_form", "task": "cart_pendulum/swing_up", "repeats": args.repeats,
        "integrators": results,
        "versions": {"casadi": ca.__version__,
                     "machine": f"{platform.machine()}, {os.cpu_count()} cores"},
    }, indent=2))


if __name__ == "__main__":
    main()
