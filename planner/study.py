"""A study of random tasks: every task of a system's study preset (its seed drawn from one root
seed, so a task can be re-solved alone) solved by every column the system declares
(``System.study_columns``: a representation, an integrator, a strategy — each a set of
overrides) in separate processes (IPOPT's MUMPS is not thread-safe). Per column the table gives
the success rate, median and mean iterations and mean CPU time of the successful solves (summed
over a staged task's solves), the mean objective relative to the best any column found for the
same task, and where they apply the largest invariant drift along the solutions (‖q‖² − 1 or
‖RᵀR − I‖) and the largest complementarity residual (a contact-implicit plan's; 0 for a hybrid
plan, exact by construction).
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import casadi as ca
import numpy as np

from planner.integrators import invariant_defect
from planner.pool import solve_all


@dataclass(frozen=True)
class Column:
    """One way of solving every task: its label and its configuration overrides."""

    label: str
    overrides: tuple[str, ...]


def task_seeds(root_seed: int, n: int) -> list[int]:
    """Independent 32-bit seeds for n tasks from one root seed."""
    return [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(root_seed).spawn(n)]


def _drift(problem, plan) -> float | None:
    if not problem.state_layout.blocks:
        return None
    x = ca.SX.sym("x", problem.nx)
    defect = ca.Function("defect", [x], [invariant_defect(x, problem.layout)])
    return float(max(float(defect(s)) for s in plan.states))


def solve_one(args: tuple) -> dict:
    """One (task, column) solve; runs in a worker process."""
    system_name, task, seed, label, column_sets, extra = args
    from planner import systems
    from planner.planning import plan_task

    system = systems.get(system_name)
    config = system.load_config(task, [f"task.seed={seed}", *column_sets, *extra])
    outcome = plan_task(system, config)
    r, plan = outcome.result, outcome.plan
    solves = plan.extra.get("stages") or [{"iterations": r.iterations, "cpu_s": r.cpu_s,
                                          "wall_s": r.wall_s, "eval_wall_s": r.eval_wall_s}]
    comp = plan.extra.get("complementarity")
    residual = comp["residual"] if comp else (0.0 if "derived_from" in plan.extra else None)
    return {"seed": seed, "column": label, "status": r.status.value,
            "success": r.status.value == "success",
            "iterations": int(sum(s["iterations"] for s in solves)),
            "cpu_s": float(sum(s["cpu_s"] for s in solves)),
            "wall_s": float(sum(s["wall_s"] for s in solves)),
            "eval_wall_s": float(sum(s["eval_wall_s"] for s in solves)), "cost": r.cost,
            # the problem is built again only for a converged solve, whose drift is measured
            "drift": _drift(system.build(config).problem, plan) if r.status.converged
            else None,
            "residual": residual if r.status.converged else None}


@dataclass(frozen=True)
class StudyResult:
    rows: list[dict]
    table: list[dict]


def _largest(rows: list[dict], key: str) -> float | None:
    values = [r[key] for r in rows if r.get(key) is not None]
    return float(max(values)) if values else None


def summarize(rows: list[dict], columns: tuple[Column, ...]) -> list[dict]:
    best: dict[int, float] = {}
    for r in rows:
        if r["success"]:
            best[r["seed"]] = min(best.get(r["seed"], np.inf), r["cost"])
    table = []
    for column in columns:
        label = column.label
        mine = [r for r in rows if r["column"] == label]
        ok = [r for r in mine if r["success"]]
        its = [r["iterations"] for r in ok]
        rel = [r["cost"] / best[r["seed"]] - 1 for r in ok if best.get(r["seed"], 0) > 0]
        table.append({
            "column": label, "tasks": len(mine), "success_rate": len(ok) / max(len(mine), 1),
            "median_iterations": float(np.median(its)) if its else None,
            "mean_iterations": float(np.mean(its)) if its else None,
            "mean_cpu_s": float(np.mean([r["cpu_s"] for r in ok])) if ok else None,
            "mean_relative_objective": float(np.mean(rel)) if rel else None,
            "max_invariant_drift": _largest(ok, "drift"),
            "max_complementarity_residual": _largest(ok, "residual"),
        })
    return table


def run_study(system_name: str, n_tasks: int, seed: int, jobs: int, task: str,
              extra: tuple[str, ...] = (), progress=None) -> StudyResult:
    """Solve every (task, column) pair on ``jobs`` processes."""
    from planner import systems

    columns = systems.get(system_name).study_columns
    work = [(system_name, task, s, c.label, c.overrides, extra)
            for s in task_seeds(seed, n_tasks) for c in columns]
    rows = solve_all(solve_one, work, jobs, progress)
    return StudyResult(rows, summarize(rows, columns))


def markdown(table: list[dict], n_tasks: int, seed: int, system: str, task: str) -> str:
    def f(v, fmt):
        return "–" if v is None else format(v, fmt)

    drift = any(t["max_invariant_drift"] is not None for t in table)
    residual = any(t["max_complementarity_residual"] is not None for t in table)
    extra = (" max drift |" if drift else "") + (" max residual |" if residual else "")
    lines = [f"Study of {system}: {n_tasks} random `{task}` tasks (root seed {seed}).", "",
             "| column | success | median its | mean its | mean CPU s | objective vs best |"
             + extra, "|---|---|---|---|---|---|" + "---|" * (drift + residual)]
    for t in table:
        lines.append(f"| {t['column']} | {t['success_rate']:.1%} | "
                     f"{f(t['median_iterations'], '.0f')} | {f(t['mean_iterations'], '.1f')} | "
                     f"{f(t['mean_cpu_s'], '.2f')} | "
                     f"{f(t['mean_relative_objective'], '+.2%')} |"
                     + (f" {f(t['max_invariant_drift'], '.1e')} |" if drift else "")
                     + (f" {f(t['max_complementarity_residual'], '.1e')} |" if residual
                        else ""))
    return "\n".join(lines) + "\n"


def figure(table: list[dict], path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [t["column"] for t in table]
    fig, axes = plt.subplots(1, 4, figsize=(17, 3.8))
    series = [("success_rate", "success rate"), ("mean_iterations", "mean iterations"),
              ("mean_cpu_s", "mean CPU time to convergence [s]"),
              ("mean_relative_objective", "objective above the task's best [%]")]
    for ax, (key, title) in zip(axes, series, strict=True):
        values = [(t[key] or 0.0) * (100 if key == "mean_relative_objective" else 1)
                  for t in table]
        palette = ["#4c78a8", "#f58518", "#54a24b", "#e45756", "#72b7b2", "#b279a2", "#9d755d"]
        ax.bar(range(len(labels)), values, color=[palette[i % len(palette)]
                                                  for i in range(len(labels))])
        ax.set_xticks(range(len(labels)), labels, rotation=45, ha="right", fontsize=8)
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def to_json(result: StudyResult, n_tasks: int, seed: int) -> str:
    return json.dumps({"tasks": n_tasks, "seed": seed,
                       "columns": [t["column"] for t in result.table],
                       "table": result.table, "solves": result.rows}, indent=2)
