"""The chapter-4 study: SO(3) representations × integrators on random large-rotation tasks.

Each task draws a start orientation uniformly on SO(3) (seeds spawned from one root seed, so a
task can be re-solved alone) and is solved by every column: {quaternion, DCM} × {RK4,
Baumgarte-RK4, RKMK4} by multiple shooting, and Legendre collocation with quaternions. Solves
run in separate processes (IPOPT's MUMPS is not thread-safe). Per column the table gives the
success rate, median and mean iterations and mean CPU time of the successful solves, the mean
objective relative to the best any column found for the same task, and the largest invariant
drift (‖q‖² − 1 or ‖RᵀR − I‖) along the successful solutions.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import casadi as ca
import numpy as np

from planner.integrators import invariant_defect
from planner.pool import solve_all

COLUMNS = (
    ("quat", "rk4"), ("quat", "baumgarte"), ("quat", "rkmk4"),
    ("dcm", "rk4"), ("dcm", "baumgarte"), ("dcm", "rkmk4"),
    ("quat", "collocation"),
)


def column_label(rotation: str, method: str) -> str:
    return f"{rotation}/{method}"


def task_seeds(root_seed: int, n: int) -> list[int]:
    """Independent 32-bit seeds for n tasks from one root seed."""
    return [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(root_seed).spawn(n)]


def overrides(rotation: str, method: str, seed: int) -> list[str]:
    sets = [f"task.seed={seed}", f"transcription.rotation={rotation}"]
    sets.append("transcription.method=collocation" if method == "collocation" else
                f"transcription.integrator={method}")
    return sets


def solve_one(args: tuple) -> dict:
    """One (task, column) solve; runs in a worker process."""
    system_name, task, seed, rotation, method, extra = args
    from planner import systems
    from planner.planning import plan_task

    system = systems.get(system_name)
    config = system.load_config(task, overrides(rotation, method, seed) + list(extra))
    problem = system.build(config).problem
    outcome = plan_task(system, config)
    r = outcome.result
    x = ca.SX.sym("x", problem.nx)
    defect = ca.Function("defect", [x], [invariant_defect(x, problem.layout)])
    drift = float(max(float(defect(s)) for s in outcome.plan.states))
    return {"seed": seed, "column": column_label(rotation, method), "status": r.status.value,
            "success": r.status.value == "success", "iterations": r.iterations,
            "cpu_s": r.cpu_s, "wall_s": r.wall_s, "cost": r.cost, "drift": drift}


@dataclass(frozen=True)
class StudyResult:
    rows: list[dict]
    table: list[dict]


def summarize(rows: list[dict]) -> list[dict]:
    best: dict[int, float] = {}
    for r in rows:
        if r["success"]:
            best[r["seed"]] = min(best.get(r["seed"], np.inf), r["cost"])
    table = []
    for rotation, method in COLUMNS:
        label = column_label(rotation, method)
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
            "max_invariant_drift": float(max(r["drift"] for r in ok)) if ok else None,
        })
    return table


def run_study(system_name: str, n_tasks: int, seed: int, jobs: int, task: str,
              extra: tuple[str, ...] = (), progress=None) -> StudyResult:
    """Solve every (task, column) pair on ``jobs`` processes."""
    work = [(system_name, task, s, rot, m, extra) for s in task_seeds(seed, n_tasks)
            for rot, m in COLUMNS]
    rows = solve_all(solve_one, work, jobs, progress)
    return StudyResult(rows, summarize(rows))


def markdown(table: list[dict], n_tasks: int, seed: int) -> str:
    def f(v, fmt):
        return "–" if v is None else format(v, fmt)

    lines = [f"Chapter-4 study: {n_tasks} random large-rotation tasks (root seed {seed}).", "",
             "| column | success | median its | mean its | mean CPU s | objective vs best | "
             "max drift |", "|---|---|---|---|---|---|---|"]
    for t in table:
        lines.append(f"| {t['column']} | {t['success_rate']:.1%} | "
                     f"{f(t['median_iterations'], '.0f')} | {f(t['mean_iterations'], '.1f')} | "
                     f"{f(t['mean_cpu_s'], '.2f')} | "
                     f"{f(t['mean_relative_objective'], '+.2%')} | "
                     f"{f(t['max_invariant_drift'], '.1e')} |")
    return "\n".join(lines) + "\n"


def figure(table: list[dict], path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [t["column"] for t in table]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    series = [("success_rate", "success rate"), ("mean_iterations", "mean iterations"),
              ("mean_cpu_s", "mean CPU time to convergence [s]")]
    for ax, (key, title) in zip(axes, series, strict=True):
        values = [t[key] or 0.0 for t in table]
        ax.bar(range(len(labels)), values, color=["#4c78a8"] * 3 + ["#f58518"] * 3 + ["#54a24b"])
        ax.set_xticks(range(len(labels)), labels, rotation=45, ha="right", fontsize=8)
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def to_json(result: StudyResult, n_tasks: int, seed: int) -> str:
    return json.dumps({"tasks": n_tasks, "seed": seed, "columns": [c for c, _ in COLUMNS],
                       "table": result.table, "solves": result.rows}, indent=2)
