"""The cart-pendulum swing-up planned by twinplan and by rockit, side by side in one run. Prints
JSON.

The problem is twinplan's own (``planner/systems/cart_pendulum``, the ``swing_up`` preset with
RK4 multiple shooting, the integrator rockit offers): rockit is given the same CasADi functions
(the ODE, the running cost, the start and goal constraints), the same bounds, the same grid (50
intervals of 2 RK4 steps, the running cost integrated along them) and the same naive guess, and
solves it to the same tolerance. Configurations: twinplan with IPOPT, interpreted (serial and
in two threads, ``transcription.threads``) and compiled (the build timed apart and cached; and
with IPOPT's limited-memory Hessian, ``solver.hessian``, which evaluates no Hessian), and
with FATROP (``solver.name = fatrop``); rockit 0.6 (``pip install rockit-meco``, in the ``bench``
extra) with IPOPT, its problem expanded to SX, and JIT-compiled, and with FATROP JIT-compiled;
and with IPOPT and FATROP JIT-compiled from the MX graph kept (``expand = False``, CasADi's
``jit`` with gcc -O1), rockit's best configuration that builds on this machine.
Each is solved ``--repeats`` times after a first, untimed solve that builds it; the figure is
the median of the solver's own wall time (``t_wall_total``); "same optimum" compares the cost
with twinplan's interpreted solve.

    python benchmarks/vs_rockit.py --repeats 5 > benchmarks/results/vs_rockit.json
"""

from __future__ import annotations

import argparse
import importlib.metadata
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
from planner.ocp import solve
from planner.ocp.problem import call
from planner.planning import transcribe

SETS = ["transcription.integrator=rk4"]
JIT = {"jit": True, "compiler": "shell", "jit_cleanup": True,
       "jit_options": {"flags": ["-O1"], "verbose": False}}
SAME = 1e-6  # relative cost difference still the same optimum (the tolerance is 1e-8)
# measured on a 2-core, 23 GB machine: why rockit's JIT configurations can be left out
JIT_REASON = ("rockit's JIT builds compile the expanded NLP's 452 MB of C: gcc -O1 had not "
              "finished after 42 min at 19 GB; gcc -O0 ran out of memory after 17 min under an "
              "18 GB limit")


def _config():
    return systems.get("cart_pendulum").load_config("swing_up", SETS)


def ours(compiled: bool, repeats: int, threads: int = 1, solver: str = "ipopt",
         hessian: str = "exact", step: str = "auto") -> dict:
    system = systems.get("cart_pendulum")
    config = systems.get("cart_pendulum").load_config("swing_up", [
        *SETS, f"transcription.threads={threads}", f"solver.name={solver}",
        f"solver.compiled={str(compiled).lower()}", f"solver.hessian={hessian}",
        f"transcription.step={step}"])
    tr = transcribe(config, system.build(config))
    options = config.solver.options_for(tr)
    t0 = time.perf_counter()
    first = solve(tr.nlp, options)
    build_s = time.perf_counter() - t0 - first.wall_s
    runs = [solve(tr.nlp, options) for _ in range(repeats)]
    return {"status": runs[-1].status.value, "iterations": [r.iterations for r in runs],
            "cost": runs[-1].cost, "solve_s": [r.wall_s for r in runs],
            "median_solve_s": float(np.median([r.wall_s for r in runs])),
            "eval_share": float(np.median([r.eval_wall_s / r.wall_s for r in runs])),
            **({"build_s": build_s} if compiled else {})}


def _first_line(error: Exception) -> str:
    """What a CasADi error says failed: the sentence after its failed assertion."""
    lines = [ln.strip() for ln in str(error).splitlines() if ln.strip()]
    at = next((i for i, ln in enumerate(lines) if "Assertion" in ln), None)
    line = lines[at + 1] if at is not None and at + 1 < len(lines) else lines[-1]
    return line.split(" Structure is:")[0][:300]


def _bounded(ocp, expr, lb, ub) -> None:
    """``lb ≤ expr ≤ ub`` row by row, equalities as such, infinite sides left out."""
    lb, ub = np.atleast_1d(lb), np.atleast_1d(ub)
    for i in range(expr.shape[0]):
        if lb[i] == ub[i]:
            ocp.subject_to(expr[i] == lb[i])
        elif np.isfinite(lb[i]) and np.isfinite(ub[i]):
            ocp.subject_to(lb[i] <= (expr[i] <= ub[i]))
        elif np.isfinite(lb[i]):
            ocp.subject_to(expr[i] >= lb[i])
        elif np.isfinite(ub[i]):
            ocp.subject_to(expr[i] <= ub[i])


def rockit_ocp(solver: str, options: dict):
    """The swing-up as a rockit Ocp from twinplan's problem and guess."""
    from rockit import MultipleShooting, Ocp

    config = _config()
    build = systems.get("cart_pendulum").build(config)
    problem, guess = build.problem, next(iter(build.guess.values()))
    phase = problem.phases[0]
    ts = config.transcription
    ocp = Ocp(T=phase.duration)
    x, u = ocp.state(problem.nx), ocp.control(problem.nu)
    ocp.set_der(x, call(phase.ode, x=x, u=u))
    ocp.add_objective(ocp.integral(call(phase.running_cost, x=x, u=u)))
    for c in problem.initial:
        _bounded(ocp, call(c.fn, x=ocp.at_t0(x), T=phase.duration), c.lb, c.ub)
    for c in problem.final:
        _bounded(ocp, call(c.fn, x=ocp.at_tf(x), T=phase.duration), c.lb, c.ub)
    _bounded(ocp, x, problem.x_lb, problem.x_ub)
    _bounded(ocp, u, phase.u_lb, phase.u_ub)
    ocp.method(MultipleShooting(N=phase.intervals, M=ts.substeps, intg="rk"))
    ocp.set_initial(x, guess.states.T)
    ocp.set_initial(u, guess.controls.T)
    ocp.solver(solver, options)
    return ocp


def theirs(solver: str, jit: bool, repeats: int, expand: bool = True) -> dict:
    """rockit's solve; ``expand`` turns its NLP's MX graph into SX first (rockit's default),
    or keeps it: the graph its JIT then compiles is the mapped MX one, much smaller."""
    tol = _config().solver.tol
    if solver == "ipopt":
        options = {"expand": expand, "print_time": False, "record_time": True,
                   "ipopt.print_level": 0,
                   "ipopt.sb": "yes", "ipopt.tol": tol, "ipopt.mu_strategy": "adaptive"}
    else:
        options = {"expand": expand, "print_time": False, "record_time": True,
                   "structure_detection": "auto",
                   "fatrop.print_level": 0, "fatrop.tol": tol}
    if jit:
        options.update(JIT)
    ocp = rockit_ocp(solver, options)
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)  # the JIT writes its sources to the working directory
        try:
            t0 = time.perf_counter()
            ocp.solve_limited()
            first_s = time.perf_counter() - t0
            runs = []
            for _ in range(repeats):
                sol = ocp.solve_limited()
                runs.append(sol.stats)
        finally:
            os.chdir(cwd)
    cost = float(sol.value(ocp.objective))
    walls = [s["t_wall_total"] for s in runs]
    return {"status": runs[-1]["return_status"], "iterations": [s["iter_count"] for s in runs],
            "cost": cost, "solve_s": walls, "median_solve_s": float(np.median(walls)),
            "eval_share": float(np.median([sum(v for k, v in s.items()
                                               if k.startswith("t_wall_nlp_"))
                                           / s["t_wall_total"] for s in runs])),
            "first_solve_with_build_s": first_s,
            **({"build_s": first_s - float(np.median(walls))} if jit else {})}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-fatrop-jit", action="store_true",
                        help="leave out rockit's FATROP JIT configuration")
    parser.add_argument("--no-jit", action="store_true",
                        help="leave out both of rockit's JIT configurations: " + JIT_REASON)
    args = parser.parse_args()
    rockit_version = importlib.metadata.version("rockit-meco")  # fails early without it

    runs = {"twinplan, IPOPT, interpreted": lambda: ours(False, args.repeats),
            "twinplan, IPOPT, interpreted, 2 threads": lambda: ours(False, args.repeats, 2),
            "twinplan, IPOPT, compiled": lambda: ours(True, args.repeats),
            "twinplan, IPOPT, compiled, step written out":
                lambda: ours(True, args.repeats, step="inline"),
            "twinplan, IPOPT, compiled, limited-memory Hessian":
                lambda: ours(True, args.repeats, hessian="limited-memory"),
            "twinplan, FATROP, interpreted": lambda: ours(False, args.repeats, solver="fatrop"),
            "rockit, IPOPT, expanded": lambda: theirs("ipopt", False, args.repeats)}
    runs["rockit, IPOPT, JIT, MX kept"] = lambda: theirs("ipopt", True, args.repeats, False)
    runs["rockit, FATROP, JIT, MX kept"] = lambda: theirs("fatrop", True, args.repeats, False)
    if not args.no_jit:
        runs["rockit, IPOPT, JIT"] = lambda: theirs("ipopt", True, args.repeats)
    if not (args.no_jit or args.no_fatrop_jit):
        runs["rockit, FATROP, JIT"] = lambda: theirs("fatrop", True, args.repeats)
    configs = {}
    with tempfile.TemporaryDirectory() as cache:
        os.environ["TWINPLAN_CACHE"] = cache  # the build measured, not found in a cache
        for name, run in runs.items():
            try:
                configs[name] = run()
            except RuntimeError as e:  # a configuration CasADi cannot build is reported
                configs[name] = {"failed": _first_line(e)}
            print(f"{name}: {json.dumps(configs[name])}", file=sys.stderr, flush=True)
    reference = configs["twinplan, IPOPT, interpreted"]["cost"]
    for c in configs.values():
        c["same_optimum"] = "cost" in c and abs(c["cost"] - reference) <= SAME * abs(reference)
    ours_best = min((k for k in configs if k.startswith("twinplan") and "cost" in configs[k]),
                    key=lambda k: configs[k]["median_solve_s"])
    peers = [k for k in configs if k.startswith("rockit") and configs[k]["same_optimum"]]
    peer_best = min(peers, key=lambda k: configs[k]["median_solve_s"]) if peers else None
    ratio = configs[ours_best]["median_solve_s"] / configs[peer_best]["median_solve_s"] \
        if peer_best else None
    print(json.dumps({
        "benchmark": "vs_rockit", "task": "swing_up", "overrides": SETS,
        "repeats": args.repeats, "configurations": configs,
        "left_out": [k for k in ("rockit, IPOPT, JIT", "rockit, FATROP, JIT") if k not in runs],
        "left_out_reason": JIT_REASON if "rockit, IPOPT, JIT" not in runs else "",
        "twinplan_best": ours_best,
        "peer_best": peer_best, "ratio_to_best_peer": ratio, "goal_ratio": 0.33,
        "goal_met": ratio is not None and ratio <= 0.33,
        "versions": {"casadi": ca.__version__, "rockit": rockit_version,
                     "machine": f"{platform.machine()}, {os.cpu_count()} cores"},
    }, indent=2))


if __name__ == "__main__":
    main()
