"""The passive compass-gait limit cycle solved by Drake's DirectCollocation + IPOPT and by
twinplan's collocation of the periodic problem, side by side in one run: solve time,
iterations, and the gait each finds.

Same problem on both sides: Goswami's compass gait (on Drake's side its textbook equations as a
``SymbolicVectorSystem``, checked against twinplan's model at random states), 40 intervals,
zero torque, free step time in [0.3, 1.2] s, heel strike θ_st + θ_sw + 2γ = 0 at the end, and
periodicity through the impact map (Goswami's closed form on Drake's side, the multibody impulse
balance on twinplan's), IPOPT with tol 1e-8 from the same straight-line guess. Drake's
collocation is Hermite–Simpson (cubic states, first-order-hold inputs, fourth order);
twinplan's is Gauss–Legendre of degree 2 (also fourth order: the same resolution) and of
degree 3 (sixth order), with interpreted and with compiled NLP functions (built once into a
fresh cache, the build reported apart). Each solve is repeated ``--repeats`` times; medians;
the goal compares twinplan's degree-2 compiled configuration, the one of Drake's order, with
Drake. Every compass-gait preset is also planned as ``twinplan plan`` plans it (its own
transcription, each of its stages: a robust gait's nominal optimum, then the robust one), with
IPOPT and with FATROP where FATROP can take it, the solve times beside Drake's passive solve
(Drake has no robust counterpart) and beside twinplan's own passive solve. Needs the ``bench``
extra (``pip install '.[bench]'``).

    python benchmarks/compass_gait_vs_drake.py [--repeats 5] \
        > benchmarks/results/compass_gait_vs_drake.json
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.ocp import Phase, Problem, SolverOptions, collocation, solve
from planner.ocp.settings import ordering_for
from planner.systems.compass_gait import STATE_NAMES, Model

N = 40
X0 = np.array([0.2187, -0.3234, -1.0918, -0.3772])
XT = np.array([-0.3234, 0.2187, -1.5, -1.8])
T0 = 0.7
TOL = 1e-8
GOAL_RATIO = 0.25  # twinplan's solve at most this share of Drake's (the planning-speed goal)


M_LEG, M_HIP, A, B, L, G = 5.0, 10.0, 0.5, 0.5, 1.0, 9.8  # REFERENCE.md, Goswami et al.


def drake_plant():
    """The compass gait's stance dynamics as a Drake ``SymbolicVectorSystem`` (Drake's own
    ``CompassGait`` carries discrete and abstract state, which ``DirectCollocation`` refuses):
    the textbook M(q) q̈ + C(q, q̇) q̇ + τ_g(q) = B u in the same coordinates as twinplan's
    (checked against ``planner.systems.compass_gait`` to 1e-8 in ``drake`` below)."""
    from pydrake.symbolic import Variable, cos, sin
    from pydrake.systems.primitives import SymbolicVectorSystem

    x = [Variable(n) for n in STATE_NAMES]
    u = [Variable("hip_torque")]
    st, sw, dst, dsw = x
    c, s = cos(st - sw), sin(st - sw)
    m11, m12, m22 = (M_HIP + M_LEG) * L ** 2 + M_LEG * A ** 2, -M_LEG * L * B * c, M_LEG * B ** 2
    rhs1 = M_LEG * L * B * s * dsw * dsw + G * (M_HIP * L + M_LEG * A + M_LEG * L) * sin(st) \
        - u[0]
    rhs2 = -M_LEG * L * B * s * dst * dst - G * M_LEG * B * sin(sw) + u[0]
    det = m11 * m22 - m12 * m12
    ddst = (m22 * rhs1 - m12 * rhs2) / det
    ddsw = (-m12 * rhs1 + m11 * rhs2) / det
    return SymbolicVectorSystem(state=x, input=u, dynamics=[dst, dsw, ddst, ddsw])


def drake(slope: float, repeats: int) -> dict:
    from pydrake.planning import DirectCollocation
    from pydrake.solvers import IpoptSolver
    from pydrake.solvers import SolverOptions as DrakeOptions

    plant = drake_plant()
    context = plant.CreateDefaultContext()
    # same dynamics as twinplan's model at a few states
    model = Model(slope)
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = rng.normal(size=4) * 0.5
        context.SetContinuousState(x)
        plant.get_input_port(0).FixValue(context, [0.0])
        ours = np.array(model.ode(x, 0)).ravel()
        theirs = plant.EvalTimeDerivatives(context).CopyToVector()
        assert np.allclose(theirs, ours, rtol=1e-7, atol=1e-7), (theirs, ours)
    context = plant.CreateDefaultContext()
    m, mh, a, b, l = M_LEG, M_HIP, A, B, L

    def periodic(z):
        """x0 = Δ(xf): legs swapped, rates by Goswami's impact matrices."""
        x0, xf = z[:4], z[4:]
        st, sw, dst, dsw = xf
        c = np.cos(sw - st)
        q11, q12, q22 = -m * a * b, -m * a * b + (mh * l * l + 2 * m * a * l) * c, -m * a * b
        p11, p12 = m * b * (b - l * c), m * l * (l - b * c) + m * a * a + mh * l * l
        p21, p22 = m * b * b, -m * b * l * c
        r1, r2 = q11 * dsw + q12 * dst, q22 * dst
        det = p11 * p22 - p12 * p21
        w_sw = (p22 * r1 - p12 * r2) / det
        w_st = (-p21 * r1 + p11 * r2) / det
        return np.array([x0[0] - sw, x0[1] - st, x0[2] - w_st, x0[3] - w_sw])

    walls, result = [], None
    for _ in range(repeats):
        dc = DirectCollocation(plant, context, num_time_samples=N + 1,
                               minimum_time_step=0.3 / N, maximum_time_step=1.2 / N)
        prog = dc.prog()
        dc.AddEqualTimeIntervalsConstraints()
        x0, xf = dc.initial_state(), dc.final_state()
        for k in range(N + 1):
            prog.AddBoundingBoxConstraint(0.0, 0.0, dc.input(k))
        prog.AddLinearEqualityConstraint(xf[0] + xf[1] == -2 * slope)
        prog.AddConstraint(periodic, np.zeros(4), np.zeros(4), np.concatenate([x0, xf]))
        s = np.linspace(0.0, 1.0, N + 1)
        dc.SetInitialTrajectory(
            _piecewise_zero(T0), _piecewise_linear(T0 * s, np.outer(1 - s, X0) + np.outer(s, XT)))
        for k in range(N):
            prog.SetInitialGuess(dc.time_step(k), [T0 / N])
        opts = DrakeOptions()
        opts.SetOption(IpoptSolver().solver_id(), "tol", TOL)
        opts.SetOption(IpoptSolver().solver_id(), "print_level", 0)
        t0 = time.perf_counter()
        result = IpoptSolver().Solve(prog, None, opts)
        walls.append(time.perf_counter() - t0)
    # Drake's result does not carry IPOPT's iteration count: one more, untimed solve writes
    # IPOPT's log, which does
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "ipopt.log"
        opts.SetOption(IpoptSolver().solver_id(), "output_file", str(log))
        opts.SetOption(IpoptSolver().solver_id(), "file_print_level", 3)
        IpoptSolver().Solve(prog, None, opts)
        iterations = int(re.search(r"Number of Iterations\.*:\s*(\d+)", log.read_text())[1])
    xs = result.GetSolution(x0)
    T = float(result.GetSolution(dc.time_step(0))[0] * N)
    return {"success": bool(result.is_success()),
            "status": str(result.get_solution_result()), "iterations": iterations,
            "median_solve_s": float(np.median(walls)), "fixed_point": xs.tolist(), "step_s": T}


def _piecewise_zero(T):
    from pydrake.trajectories import PiecewisePolynomial

    return PiecewisePolynomial.ZeroOrderHold([0.0, T], np.zeros((1, 2)))


def _piecewise_linear(t, X):
    from pydrake.trajectories import PiecewisePolynomial

    return PiecewisePolynomial.FirstOrderHold(t, X.T)


def twinplan(slope: float, repeats: int, compiled: bool, degree: int,
             max_iter: int | None = None) -> dict:
    """Drake's problem by twinplan's collocation of ``degree``; IPOPT stopped after
    ``max_iter`` iterations when given."""
    model = Model(slope)
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 1)
    stance = Phase("stance", model.ode, N, T0,
                   ca.Function("effort", [x, u], [u[0] ** 2], ["x", "u"], ["l"]), np.zeros(1),
                   np.zeros(1), duration_bounds=(0.3, 1.2), guard=model.guard,
                   jump=model.impact)
    problem = Problem("compass_gait/passive", STATE_NAMES, ("hip_torque",), (stance,),
                      np.full(4, -np.inf), np.full(4, np.inf), periodic=True)
    tr = collocation(problem, degree, "legendre")
    s = np.linspace(0.0, 1.0, N + 1)[:, None]
    tr.set_guess("stance", (1 - s) * X0 + s * XT, np.zeros((N, 1)), T0)
    options = SolverOptions(tol=TOL, compiled=compiled, ordering=ordering_for(tr),
                            **({} if max_iter is None else {"max_iter": max_iter}))
    t0 = time.perf_counter()
    first = solve(tr.nlp, options)  # builds the library when compiled
    build = time.perf_counter() - t0 - first.wall_s
    results = [solve(tr.nlp, options) for _ in range(repeats)]
    r = results[-1]
    seg = tr.unpack(r.x)[0]
    return {"success": r.status.value == "success", "status": r.return_status,
            "iterations": r.iterations,
            "median_solve_s": float(np.median([q.wall_s for q in results])),
            "median_eval_s": float(np.median([q.eval_wall_s for q in results])),
            "build_s": build if compiled else None,
            "fixed_point": seg.states[0].tolist(), "step_s": seg.duration}


def presets(repeats: int) -> dict:
    """Each compass-gait preset planned as ``twinplan plan`` plans it: per solver, its stages'
    iterations and median solve times, and the cost reached."""
    from planner import systems
    from planner.errors import ConfigError
    from planner.planning import plan_task

    system = systems.get("compass_gait")
    out = {}
    for task in system.tasks():
        out[task] = {}
        for name in ("ipopt", "fatrop"):
            config = system.load_config(task, [f"solver.name={name}"])
            try:
                runs = [plan_task(system, config) for _ in range(repeats)]
            except ConfigError as e:
                out[task][name] = {"refused": str(e)}
                continue
            stages = [o.plan.extra.get("stages") or [{"stage": task, "iterations":
                                                      o.result.iterations,
                                                      "wall_s": o.result.wall_s,
                                                      "status": o.result.status.value}]
                      for o in runs]
            out[task][name] = {
                "status": runs[-1].result.status.value, "cost": runs[-1].result.cost,
                "stages": [s["stage"] for s in stages[-1]],
                "iterations": [s["iterations"] for s in stages[-1]],
                "median_solve_s": float(np.median([sum(s["wall_s"] for s in st)
                                                   for st in stages]))}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    slope = float(np.deg2rad(3.0))
    d = drake(slope, args.repeats)
    with tempfile.TemporaryDirectory() as cache:
        os.environ["TWINPLAN_CACHE"] = cache  # a cold cache: the build is measured
        t = {f"legendre{k}_{how}": twinplan(slope, args.repeats, how == "compiled", k)
             for k in (2, 3) for how in ("interpreted", "compiled")}
    ours = t["legendre2_compiled"]
    planned = presets(args.repeats)
    passive = planned["passive"]["ipopt"]["median_solve_s"]
    for task in planned.values():
        for r in task.values():
            if "median_solve_s" in r:
                r["ratio_to_drake"] = r["median_solve_s"] / d["median_solve_s"]
                r["ratio_to_passive"] = r["median_solve_s"] / passive
    out = {"benchmark": "compass_gait_vs_drake", "intervals": N, "tol": TOL,
           "drake": d, "twinplan": t, "presets": planned,
           "time_ratio_twinplan_to_drake": ours["median_solve_s"] / d["median_solve_s"],
           "goal_ratio": GOAL_RATIO,
           "goal_met": ours["median_solve_s"] <= GOAL_RATIO * d["median_solve_s"],
           "fixed_point_difference": float(np.max(np.abs(np.subtract(d["fixed_point"],
                                                                     ours["fixed_point"])))),
           "step_time_difference_s": abs(d["step_s"] - ours["step_s"]),
           "fixed_point_difference_by_configuration": {
               k: float(np.max(np.abs(np.subtract(d["fixed_point"], r["fixed_point"]))))
               for k, r in t.items()}}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
