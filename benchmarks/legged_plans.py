"""Legged models planned through their own contacts, beside the built-in hopper.

Each case runs ``twinplan run`` as a user does — a built-in system's task preset, or a model
file with a task file (``contacts = "implicit"``) — in a process of its own from an empty build
cache, and reports the plan (status, cost, the stages of its σ homotopy, iterations, CPU and
wall time, complementarity residual, how far the model moved and its flights per contact geom,
and for a model file how high each contact geom rises)
and the twin's verdict (its exit code, the contact schedule beside the plan's, the largest
touchdown and lift-off time errors).

    python benchmarks/legged_plans.py [--case NAME MODEL TASK ...]
        [--two-stage NAME MODEL TASK ...] [--no-defaults]

The default cases are the built-in hopper's hop (``twinplan run hopper --task hop``, its
two-stage strategy) and the example leg (``docs/examples/leg.xml`` with ``leg_hop.toml``),
by its σ homotopy and by the two-stage strategy (``--set task.strategy="two_stage"``);
``--case`` adds any other, e.g. Gymnasium's ``hopper.xml`` with
``docs/examples/gymnasium_hopper_hop.toml``.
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
EXAMPLES = ROOT / "docs" / "examples"
TWINPLAN = Path(sys.executable).with_name("twinplan")


def _shown(path: str | None) -> str | None:
    """A path as the results record it: relative to the checkout where it lies in it."""
    if path is None or not Path(path).is_absolute():
        return path
    try:
        return str(Path(path).resolve().relative_to(ROOT))
    except ValueError:
        return path


def _clearance(model: str, states: np.ndarray) -> dict[str, float]:
    """Per contact geom of a model file the highest its lowest point rises over the plan."""
    from planner.systems.mjcf_model.model import Model

    lowest: dict[str, np.ndarray] = {}
    for c in Model(model).contact_points("sticking"):
        gaps = np.asarray(c.gap.map(len(states))(states.T)).ravel()
        lowest[c.geom] = np.minimum(lowest.get(c.geom, np.inf), gaps)
    return {g: float(v.max()) for g, v in lowest.items()}


def run_case(name: str, model: str | None, task: str | None, settings: tuple = ()) -> dict:
    """One case through the command line — a built-in system ``name``'s task preset ``task``
    where ``model`` is None, with ``--set`` ``settings`` — its plan and report read back."""
    with tempfile.TemporaryDirectory(prefix="twinplan-legged-") as tmp:
        return _run_in(Path(tmp), name, model, task, settings)


def _run_in(work: Path, name: str, model: str | None, task: str | None,
            settings: tuple) -> dict:
    """``run_case`` in the directory ``work``, removed after it."""
    env = {**os.environ, "TWINPLAN_CACHE": str(work / "cache")}
    args = ([str(TWINPLAN), "run", "--mjcf", model, "--task", task] if model
            else [str(TWINPLAN), "run", name, "--task", task])
    args += [a for s in settings for a in ("--set", s)]
    t0 = time.perf_counter()
    r = subprocess.run([*args, "--out", str(work / "logs"), "--run-id", "r"],
                       capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    runs = list((work / "logs").glob("*/r"))
    out = {"case": name, "model": _shown(model), "task": _shown(task),
           "settings": list(settings), "exit_code": r.returncode,
           "wall_s": wall, "stderr": r.stderr.strip().splitlines()[-1:] if r.stderr else []}
    if not runs:
        return out
    run = runs[0]
    plan_file = run / "plan.json" if (run / "plan.json").exists() else run / "plan.failed.json"
    plan = json.loads(plan_file.read_text())
    stages = plan["extra"].get("stages", [])
    states = np.asarray(plan["states"])
    comp = plan["extra"].get("complementarity") or {}
    out.update({
        "status": plan["solver"]["status"],
        "stages": [{k: s[k] for k in ("stage", "status", "iterations", "cpu_s", "wall_s",
                                      "cost")} for s in stages],
        "cost": plan["solver"]["cost"],
        "iterations": sum(s["iterations"] for s in stages) or plan["solver"]["iterations"],
        "cpu_s": sum(s["cpu_s"] for s in stages) or plan["solver"].get("cpu_s"),
        "solve_wall_s": sum(s["wall_s"] for s in stages) or plan["solver"].get("wall_s"),
        "residual": comp.get("residual"),
        "moved_m": float(states[-1, 0] - states[0, 0]),
        "clearance_m": _clearance(model, states) if model else None,
        "horizon_s": float(plan["t"][-1]),
    })
    report = run / "report.json"
    if report.exists():
        rep = json.loads(report.read_text())
        metrics = rep.get("validation", {}).get("metrics", {})
        schedule = metrics.get("contact_schedule", {})
        out.update({
            "passed": rep.get("validation", {}).get("passed"),
            "schedule": {g: {"planned": s["planned"], "twin": s["twin"]}
                         for g, s in schedule.items()},
            "flights": {g: max(len(s["planned"]) - 1, 0) for g, s in schedule.items()},
            "max_touchdown_time_error_s": metrics.get("max_touchdown_time_error"),
            "max_lift_off_time_error_s": metrics.get("max_lift_off_time_error"),
            "failed_criteria": sorted(k for k, c in rep["validation"]["criteria"].items()
                                      if not c["passed"]),
        })
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--case", nargs=3, action="append", default=[],
                        metavar=("NAME", "MODEL", "TASK"))
    parser.add_argument("--two-stage", nargs=3, action="append", default=[],
                        metavar=("NAME", "MODEL", "TASK"),
                        help="a case planned by the two-stage strategy")
    parser.add_argument("--no-defaults", action="store_true")
    args = parser.parse_args()
    cases = [] if args.no_defaults else [
        ("hopper", None, "hop"),
        ("leg", str(EXAMPLES / "leg.xml"), str(EXAMPLES / "leg_hop.toml")),
        ("leg", str(EXAMPLES / "leg.xml"), str(EXAMPLES / "leg_hop.toml"),
         ('task.strategy="two_stage"',))]
    cases += [tuple(c) for c in args.case]
    cases += [(*c, ('task.strategy="two_stage"',)) for c in args.two_stage]
    import casadi
    import mujoco

    rows = [run_case(*c) for c in cases]
    print(json.dumps({"benchmark": "legged_plans", "casadi": casadi.__version__,
                      "mujoco": mujoco.__version__, "cpus": os.cpu_count(), "cases": rows},
                     indent=2))


if __name__ == "__main__":
    main()
