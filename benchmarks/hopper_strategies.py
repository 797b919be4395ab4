"""Planning the hopper's 0.7 m hop in 1.5 s three ways, side by side in one run, beside NOSNOC's
own hopper OCP on the same machine. Prints JSON.

twinplan's strategies (``planner/systems/hopper/problem.py``), all from standing still with no
contact force known: ``single`` (the contact-implicit problem at σ = 1e-9 directly),
``homotopy`` (σ from 1 down by ×0.1 to 1e-9) and ``two_stage`` (the homotopy to 1e-3, then the
hybrid problem on the schedule it found). Per strategy, the median over ``--repeats`` runs of
the IPOPT CPU time summed over its solves, the wall time of the whole task (building the NLPs
included), the iterations, the cost, the final complementarity residual, the schedule found and
how far the second stage moved it.

NOSNOC (``pip install nosnoc``, in the ``bench`` extra): the hopper OCP of its example
(``examples/hopper_robot/hopper_ocp.py``: the same masses, inertias, friction and input bounds
on its constant diagonal mass matrix; FESD with time freezing, Stewart's mode, 20 stages of 3
finite elements, 2 Radau stages, Scholtes' relaxation from σ₀ = 100 by ×0.1 for at most 6 solves
towards 1e-9; a tracking cost towards a cubic reference through an apex at 1 m), its goal at
x = 0.7 m and its horizon 1.5 s: the CPU time NOSNOC's IPOPT solves take, their iterations and
the complementarity residual NOSNOC reports at the end.

    python benchmarks/hopper_strategies.py --repeats 3 > benchmarks/results/hopper_strategies.json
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

import casadi as ca

from planner import systems
from planner.planning import plan_task
from planner.systems.hopper.problem import resolved
from validate.contacts import planned_stances

STRATEGIES = ("single", "homotopy", "two_stage")


def _moved(found: dict, plan) -> float | None:
    """The largest change of a touchdown or lift-off time from the stage-one schedule to the
    plan's (stances matched in order; None where their counts differ)."""
    final = planned_stances(plan).get("foot", [])
    first = found.get("foot", [])
    if len(final) != len(first):
        return None
    return float(max(abs(a - b) for p, q in zip(final, first, strict=True)
                     for a, b in zip(p, q, strict=True)))


def ours(strategy: str) -> dict:
    system = systems.get("hopper")
    config = system.load_config("hop", [f"task.strategy={strategy}"])
    t0 = time.perf_counter()
    outcome = plan_task(system, config)
    wall = time.perf_counter() - t0
    plan = outcome.plan
    solves = plan.extra.get("stages") or [{"stage": "plan", **{
        k: plan.solver[k] for k in ("status", "iterations", "cpu_s", "wall_s", "cost")}}]
    found = plan.extra.get("derived_from")
    comp = plan.extra.get("complementarity")
    return {
        "status": outcome.result.status.value, "wall_s": wall,
        "cpu_s": float(sum(s["cpu_s"] for s in solves)),
        "iterations": int(sum(s["iterations"] for s in solves)), "solves": solves,
        "cost": outcome.result.cost,
        "residual": comp["residual"] if comp else 0.0,
        "exact_contact": comp is None,
        "stage_one_residual": found["residual"] if found else None,
        "stances": planned_stances(plan).get("foot"),
        "stage_one_stances": found["stances"]["foot"] if found else None,
        "schedule_moved_s": _moved(found["stances"], plan) if found else None,
        "final_x": float(plan.states[-1][0]),
    }


def nosnoc_hop(goal: float, horizon: float) -> dict:
    """NOSNOC's hopper OCP (its example's model and settings) for a hop to ``goal`` in
    ``horizon`` seconds."""
    import nosnoc as ns
    from scipy.interpolate import CubicSpline

    q, v, t = ca.SX.sym("q", 4), ca.SX.sym("v", 4), ca.SX.sym("t")
    x = ca.vertcat(q, v)
    u, speed = ca.SX.sym("u", 3), ca.SX.sym("sot")
    theta = ca.SX.sym("theta", 8)
    mb, ml, Ib, Il, mu, g = 1.0, 0.1, 0.25, 0.025, 0.45, 9.81
    M = np.diag([mb + ml, mb + ml, Ib + Il, ml])
    gravity = np.array([0.0, (mb + ml) * g, 0.0, 0.0])
    B = ca.vertcat(ca.horzcat(0, -ca.sin(q[2])), ca.horzcat(0, ca.cos(q[2])),
                   ca.horzcat(1, 0), ca.horzcat(0, 1))
    normal = ca.vertcat(0, 1, q[3] * ca.sin(q[2]), -ca.cos(q[2]))
    tangent = ca.vertcat(1, 0, q[3] * ca.cos(q[2]), ca.sin(q[2]))
    gap = q[1] - q[3] * ca.cos(q[2])
    v_n, v_t = normal.T @ v, tangent.T @ v
    Minv = np.linalg.inv(M)
    flow = speed * ca.vertcat(v, Minv @ (B @ u[:2] - gravity), 1)
    a_n = 100.0  # the auxiliary dynamics' gain of time freezing, as the example sets it
    push_pos = ca.vertcat(ca.SX.zeros(4), Minv @ (normal - mu * tangent) * a_n, 0)
    push_neg = ca.vertcat(ca.SX.zeros(4), Minv @ (normal + mu * tangent) * a_n, 0)
    signs = np.array([[a, b, c] for a in (1, -1) for b in (1, -1) for c in (1, -1)])
    F = [ca.horzcat(*([flow] * 6), push_pos, push_neg)]

    opts = ns.NosnocOpts()
    opts.pss_mode = ns.PssMode.STEWART
    opts.use_fesd = True
    opts.comp_tol = 1e-9
    opts.homotopy_update_slope = 0.1
    opts.sigma_0 = 100.0
    opts.homotopy_update_rule = ns.HomotopyUpdateRule.LINEAR
    opts.n_s = 2
    opts.step_equilibration = ns.StepEquilibrationMode.HEURISTIC_MEAN
    opts.mpcc_mode = ns.MpccMode.SCHOLTES_INEQ
    opts.print_level = 0
    opts.opts_casadi_nlp["ipopt"]["max_iter"] = 4000
    opts.opts_casadi_nlp["ipopt"]["acceptable_tol"] = 1e-6
    opts.time_freezing = True
    opts.equidistant_control_grid = True
    opts.N_stages, opts.N_finite_elements, opts.max_iter_homotopy = 20, 3, 6
    opts.terminal_time = horizon

    start = np.array([0.1, 0.5, 0, 0.5, 0, 0, 0, 0])
    apex = np.array([(goal - 0.1) / 2 + 0.1, 1.0, 0, 0.1, 0, 0, 0, 0])
    end = np.array([goal, 0.5, 0, 0.5, 0, 0, 0, 0])
    reference = CubicSpline([0, 0.5, 1], [start, apex, end])(np.linspace(0, 1, 21))
    Q = np.diag([100, 100, 20, 50, 0.1, 0.1, 0.1, 0.1])
    Q_end = np.diag([300, 300, 300, 300, 0.1, 0.1, 0.1, 0.1])
    R = np.diag([0.01, 0.01, 1e-5])
    x_ref = ca.SX.sym("x_ref", 8)
    model = ns.NosnocModel(
        x=ca.vertcat(x, t), F=F, S=[signs], c=[ca.vertcat(gap, v_n, v_t)],
        x0=np.r_[start, 0.0], u=ca.vertcat(u, speed), p_time_var=x_ref,
        p_time_var_val=reference[1:], t_var=t, theta=[theta])
    ocp = ns.NosnocOcp(
        lbu=np.array([-50, -50, 0, 0.1]), ubu=np.array([50, 50, 100, 20]),
        u_guess=np.array([0, 0, 0, 1]),
        f_q=speed * ((x - x_ref).T @ Q @ (x - x_ref) + u.T @ R @ u),
        f_terminal=(x - end).T @ Q_end @ (x - end),
        g_path_comp=ca.horzcat(ca.vertcat(v_t, -v_t),
                               ca.vertcat(theta[-1] + theta[-2], theta[-1] + theta[-2])),
        lbx=np.array([0, 0, -np.pi, 0.1, -10, -10, -5, -5, -np.inf]),
        ubx=np.array([goal + 0.1, 1.5, np.pi, 0.5, 10, 10, 5, 5, np.inf]))
    t0 = time.perf_counter()
    solver = ns.NosnocSolver(opts, model, ocp)
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    results = solver.solve()
    wall = time.perf_counter() - t0
    cpu = [c for c in results["cpu_time_nlp"] if c is not None]
    its = [i for i in results["nlp_iter"] if i is not None]
    x_end = np.asarray(results["x_traj"])[-1]
    return {"status": results["status"].name.lower(), "cpu_s": float(sum(cpu)),
            "wall_s": wall, "setup_s": setup, "iterations": int(sum(its)),
            "homotopy_solves": len(its),
            "residual": float(solver.problem.comp_res(results["w_sol"], solver.p_val)),
            "final_x": float(x_end[0]), "final_time": float(x_end[-1])}


def _median(runs: list[dict], key: str):
    values = [r[key] for r in runs if r.get(key) is not None]
    return float(np.median(values)) if values else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-nosnoc", action="store_true", help="leave NOSNOC out")
    args = parser.parse_args()
    task = resolved(systems.get("hopper").load_config("hop").task)
    out = {"benchmark": "hopper_strategies", "repeats": args.repeats,
           "task": {"distance_m": task.distance, "horizon_s": task.horizon}, "strategies": {}}
    for strategy in STRATEGIES:
        runs = [ours(strategy) for _ in range(args.repeats)]
        out["strategies"][strategy] = {
            "runs": runs, "converged": sum(r["status"] in ("success", "acceptable")
                                           for r in runs),
            **{f"median_{k}": _median(runs, k) for k in ("cpu_s", "wall_s", "iterations",
                                                           "cost", "residual")}}
    if not args.no_nosnoc:
        runs = [nosnoc_hop(task.distance, task.horizon) for _ in range(args.repeats)]
        out["nosnoc"] = {"runs": runs, **{f"median_{k}": _median(runs, k)
                                          for k in ("cpu_s", "wall_s", "iterations",
                                                    "residual")}}
        best = min(STRATEGIES, key=lambda s: out["strategies"][s]["median_cpu_s"])
        mine = out["strategies"][best]
        out["comparison"] = {
            "best_strategy": best,
            "cpu_ratio_to_nosnoc": mine["median_cpu_s"] / out["nosnoc"]["median_cpu_s"],
            "wall_ratio_to_nosnoc": mine["median_wall_s"] / (
                out["nosnoc"]["median_wall_s"] + _median(runs, "setup_s")),
            "residual": mine["median_residual"],
            "nosnoc_residual": out["nosnoc"]["median_residual"]}
    import mujoco

    out["versions"] = {"casadi": ca.__version__, "mujoco": mujoco.__version__,
                       "machine": f"{platform.machine()}, {os.cpu_count()} cores"}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
