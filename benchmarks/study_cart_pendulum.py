"""The chapter-4 study timed: ``twinplan study cart_pendulum`` with the settings its page
documents (``docs/systems/cart_pendulum.md``: 25 intervals, at most 250 iterations, consistent
guess rates, compiled NLP functions) on ``--jobs`` processes, from an empty cache of compiled
code, so the seven columns' builds are counted. Prints JSON: the wall time of the whole
command, the number of solves, their statuses and the solver time each status took (and how
much of the solvers' time went to the NLP's evaluations), and the
study's table (success rate, iterations, CPU time,
objective against the best, drift per column).

    python benchmarks/study_cart_pendulum.py [--tasks 200] [--jobs 2] \
        > benchmarks/results/study_cart_pendulum.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import casadi as ca

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = ("solver.compiled=true", "transcription.intervals=25", "solver.max_iter=250",
            "task.guess_rates=consistent")
GOAL_S = 600.0  # the planning-speed goal: N = 200 within 10 minutes on 2 cores


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=200)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    command = ["study", "cart_pendulum", "--tasks", str(args.tasks), "--seed", str(args.seed),
               "--jobs", str(args.jobs)]
    for s in SETTINGS:
        command += ["--set", s]
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "TWINPLAN_CACHE": str(Path(tmp) / "cache")}
        t0 = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "validate.cli", *command, "--out",
                               str(Path(tmp) / "logs"), "--run-id", "study"], cwd=ROOT, env=env,
                              capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if done.returncode != 0:
            sys.exit(f"twinplan {' '.join(command)} exited {done.returncode}: "
                     f"{done.stderr.strip().splitlines()[-1] if done.stderr.strip() else ''}")
        study = json.loads((Path(tmp) / "logs" / "cart_pendulum" / "study" / "study.json")
                           .read_text())
    solves = study["solves"]
    print(json.dumps({
        "benchmark": "study_cart_pendulum", "command": "twinplan " + " ".join(command),
        "tasks": args.tasks, "jobs": args.jobs, "solves": len(solves), "wall_s": wall,
        "goal_s": GOAL_S if args.tasks == 200 and args.jobs == 2 else None,
        "goal_met": wall <= GOAL_S if args.tasks == 200 and args.jobs == 2 else None,
        "solver_wall_s": sum(s["wall_s"] for s in solves),
        "solver_eval_wall_s": sum(s["eval_wall_s"] for s in solves), "table": study["table"],
        "statuses": dict(Counter(s["status"] for s in solves)),
        "solver_wall_s_by_status": {k: sum(s["wall_s"] for s in solves if s["status"] == k)
                                    for k in sorted({s["status"] for s in solves})},
        "tasks_solved_by_no_column": len({s["seed"] for s in solves}
                                         - {s["seed"] for s in solves if s["success"]}),
        "versions": {"casadi": ca.__version__,
                     "machine": f"{platform.machine()}, {os.cpu_count()} cores"},
    }, indent=2))


if __name__ == "__main__":
    main()
