"""Where a compiled solve's time goes, beside the floors of the two levers left to it. Prints
JSON.

1. **The swing-up's dynamics derivatives** (the default swing-up: RKMK4, 50 intervals of 2
   steps, the step that calls its ODE, as a compiled NLP has it). The Jacobian of the mapped
   step and the Hessian of its Lagrangian as CasADi's AD takes them through the map (the form
   the compiled NLP's ``nlp_jac_g`` and ``nlp_hess_l`` evaluate), against the same
   derivatives taken symbolically of the step expanded into scalar expressions and mapped
   over the intervals (the seeds' zeros and ones fold away). Both are generated and compiled
   as the NLP is (``planner.codegen``, its NLP flags, from an empty cache); per form the
   build, the C source's size, the median of ``--repeats`` evaluations at the guess (random
   multipliers), and the largest difference between the two forms' values.
2. **IPOPT's own time on the compass gait** (Drake's problem of
   ``benchmarks/compass_gait_vs_drake.py``: degree-2 Legendre collocation, compiled): solves
   stopped after 0 and 1 iterations and run to the end, medians of ``--repeats``; the time
   outside the NLP's evaluations, in all and per iteration; beside Drake's median solve in the
   same run and the goal's budget (0.25× Drake's). Needs the ``bench`` extra (Drake):
   ``pip install '.[bench]'``.

    python benchmarks/derivatives.py [--repeats 50] > benchmarks/results/derivatives.json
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

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from compass_gait_vs_drake import GOAL_RATIO, drake, twinplan

from planner import codegen, systems
from planner.integrators import integrator
from planner.ocp.problem import with_inputs


def _built(f: ca.Function, directory: Path) -> tuple[ca.Function, float, int]:
    """``f`` generated and compiled as an NLP's functions are: the loaded function, the build
    time and the C source's size."""
    t0 = time.perf_counter()
    gen = ca.CodeGenerator(f"{f.name()}.c", {"with_header": False})
    gen.add(f)
    gen.generate(str(directory) + os.sep)
    source = directory / f"{f.name()}.c"
    target, _ = codegen.shared_library([source], f.name(), codegen.compiler(),
                                       codegen.NLP_FLAGS)
    return ca.external(f.name(), str(target)), time.perf_counter() - t0, source.stat().st_size


def _median_ms(f: ca.Function, args, repeats: int) -> float:
    f(*args)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f(*args)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)) * 1e3


def dynamics_derivatives(repeats: int) -> dict:
    system = systems.get("cart_pendulum")
    config = system.load_config("swing_up", ["solver.compiled=true"])
    build = system.build(config)
    problem, tc = build.problem, config.transcription
    phase = problem.phases[0]
    N, h = phase.intervals, phase.duration / phase.intervals
    step = integrator(tc.integrator, with_inputs(phase.ode, phase, problem, "xdot"),
                      problem.state_layout, tc.substeps, tc.kappa,
                      with_inputs(phase.running_cost, phase, problem, "l"), True)
    nx, nv = step.size1_in(0), step.size1_in(1)

    # as the NLP differentiates it: AD through the mapped step
    X, V = ca.MX.sym("X", nx, N), ca.MX.sym("V", nv, N)
    lam, lam_q = ca.MX.sym("lam", nx, N), ca.MX.sym("lam_q")
    w = ca.vertcat(ca.vec(X), ca.vec(V))
    Xf, Q = step.map(N)(X, V, h)
    lagrangian = ca.dot(ca.vec(lam), ca.vec(Xf)) + lam_q * ca.sum2(Q)
    ad = {"jacobian": ca.Function("ad_jac", [X, V], [ca.jacobian(ca.vec(Xf), w)]),
          "hessian": ca.Function("ad_hess", [X, V, lam, lam_q],
                                 [ca.triu(ca.hessian(lagrangian, w)[0])])}

    # per interval, symbolically, of the expanded step; then mapped
    flat = step.expand()
    x, v, l, q = ca.SX.sym("x", nx), ca.SX.sym("v", nv), ca.SX.sym("l", nx), ca.SX.sym("q")
    xf, qf = flat(x, v, h)
    z = ca.vertcat(x, v)
    jac_k = ca.Function("jac_k", [x, v], [ca.jacobian(xf, z)])
    hess_k = ca.Function("hess_k", [x, v, l, q], [ca.triu(ca.hessian(ca.dot(l, xf) + q * qf,
                                                                      z)[0])])
    symbolic = {"jacobian": ca.Function("sym_jac", [X, V], [jac_k.map(N)(X, V)]),
                "hessian": ca.Function("sym_hess", [X, V, lam, lam_q],
                                       [hess_k.map(N)(X, V, lam, ca.repmat(lam_q, 1, N))])}

    guess = build.guess[phase.name]
    rng = np.random.default_rng(0)
    Xg, Vg = np.asarray(guess.states).T[:, :N], np.zeros((nv, N))
    Vg[:np.asarray(guess.controls).shape[1]] = np.asarray(guess.controls).T
    args = {"jacobian": (Xg, Vg), "hessian": (Xg, Vg, rng.normal(size=(nx, N)), 1.0)}
    out = {"system": "cart_pendulum/swing_up", "integrator": tc.integrator,
           "intervals": N, "substeps": tc.substeps, "step_instructions": flat.n_instructions(),
           "per_interval_instructions": {"jacobian": jac_k.n_instructions(),
                                         "hessian": hess_k.n_instructions()}}
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["TWINPLAN_CACHE"] = str(Path(tmp) / "cache")  # the builds measured
        for what in ("jacobian", "hessian"):
            row = {}
            for form, fns in (("ad", ad), ("symbolic", symbolic)):
                native, build_s, size = _built(fns[what], Path(tmp))
                row[form] = {"build_s": build_s, "source_bytes": size,
                             "median_eval_ms": _median_ms(native, args[what], repeats)}
                print(f"{what} {form}: {json.dumps(row[form])}", file=sys.stderr, flush=True)
            # the AD form is the matrix over all intervals; the symbolic one its blocks
            a = ad[what](*args[what]).full()
            blocks = symbolic[what](*args[what]).full()
            # interval k's variables [x_k; v_k] in the NLP's order
            idx = [np.r_[k * nx:(k + 1) * nx, N * nx + k * nv:N * nx + (k + 1) * nv]
                   for k in range(N)]
            if what == "jacobian":  # its rows: interval k's landing state
                mine = np.hstack([a[k * nx:(k + 1) * nx, i] for k, i in enumerate(idx)])
            else:  # each block's upper triangle, in the interval's own order
                mine = np.hstack([a[np.ix_(i, i)] for i in idx])
            row["largest_difference"] = float(np.max(np.abs(mine - blocks)))
            row["symbolic_over_ad"] = {
                "eval": row["symbolic"]["median_eval_ms"] / row["ad"]["median_eval_ms"],
                "build": row["symbolic"]["build_s"] / row["ad"]["build_s"]}
            out[what] = row
    return out


def ipopt_time(repeats: int) -> dict:
    slope = float(np.deg2rad(3.0))
    d = drake(slope, repeats)
    with tempfile.TemporaryDirectory() as cache:
        os.environ["TWINPLAN_CACHE"] = cache
        runs = {label: twinplan(slope, repeats, True, 2, max_iter)
                for label, max_iter in (("0 iterations", 0), ("1 iteration", 1),
                                        ("to the end", None))}
    for r in runs.values():
        r["outside_evaluations_s"] = r["median_solve_s"] - r["median_eval_s"]
        for key in ("fixed_point", "step_s", "build_s"):
            r.pop(key)
    end, first, none = runs["to the end"], runs["1 iteration"], runs["0 iterations"]
    per = (end["outside_evaluations_s"] - first["outside_evaluations_s"]) \
        / max(end["iterations"] - 1, 1)
    return {"problem": "compass_gait/passive, legendre2, compiled",
            "drake_median_solve_s": d["median_solve_s"], "drake_iterations": d["iterations"],
            "budget_s": GOAL_RATIO * d["median_solve_s"], "runs": runs,
            "ipopt_setup_s": none["outside_evaluations_s"],
            "ipopt_first_iteration_s": first["outside_evaluations_s"]
            - none["outside_evaluations_s"],
            "ipopt_per_later_iteration_s": per}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()
    out = {"benchmark": "derivatives", "repeats": args.repeats,
           "dynamics": dynamics_derivatives(args.repeats),
           "ipopt": ipopt_time(args.repeats),
           "versions": {"casadi": ca.__version__, "machine": platform.machine(),
                        "cores": len(os.sched_getaffinity(0))}}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
