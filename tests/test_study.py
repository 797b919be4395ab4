"""The chapter-4 study on one small task: every column reported, files written, and any solve
replays alone from its recorded seed."""

import json
import subprocess
import sys

from planner import study, systems

SMALL = ["--set", "transcription.intervals=12", "--set", "solver.max_iter=300",
         "--set", "task.horizon=3.0"]


def test_seeds_are_reproducible_and_distinct():
    assert study.task_seeds(3, 4) == study.task_seeds(3, 4)
    assert len(set(study.task_seeds(3, 50))) == 50
    assert study.task_seeds(3, 2) != study.task_seeds(4, 2)


def test_study_of_one_task(tmp_path):
    r = subprocess.run([sys.executable, "-m", "validate.cli", "study", "cart_pendulum",
                        "--tasks", "1", "--seed", "5", "--jobs", "2", "--out", str(tmp_path),
                        "--run-id", "s", *SMALL], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    run = tmp_path / "cart_pendulum" / "s"
    doc = json.loads((run / "study.json").read_text())
    columns = systems.get("cart_pendulum").study_columns
    assert [t["column"] for t in doc["table"]] == [c.label for c in columns]
    assert len(doc["solves"]) == len(columns)
    assert (run / "study.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| quat/rkmk4 |" in (run / "study.md").read_text()
    ok = [s for s in doc["solves"] if s["success"]]
    assert ok, "no column solved the task"
    best = min(s["cost"] for s in ok)
    rel = [t["mean_relative_objective"] for t in doc["table"] if t["mean_relative_objective"]
           is not None]
    assert min(rel) >= 0 and min(abs(s["cost"] - best) for s in ok) == 0
    # each solve says how much of its time went to the NLP's evaluations
    assert all(0 < s["eval_wall_s"] < s["wall_s"] for s in doc["solves"])
    # any solve replays alone from its recorded seed
    row = ok[0]
    column = next(c for c in columns if c.label == row["column"])
    again = study.solve_one(("cart_pendulum", "large_rotation", row["seed"], column.label,
                             column.overrides, tuple(SMALL[1::2])))
    assert again["cost"] == row["cost"] and again["iterations"] == row["iterations"]


def test_the_hopper_study_compares_its_strategies_on_a_random_task(tmp_path):
    """One random hop, every strategy from the same naive guess: the table has a column per
    strategy with its complementarity residual (the hybrid plan's exact), and the task each
    solved is the seed's."""
    sets = ["--set", "transcription.intervals=60", "--set", "task.horizon_range=[1.0, 1.2]"]
    r = subprocess.run([sys.executable, "-m", "validate.cli", "study", "hopper", "--tasks", "1",
                        "--seed", "2", "--jobs", "2", "--out", str(tmp_path), "--run-id", "h",
                        *sets], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "hopper" / "h" / "study.json").read_text())
    assert [t["column"] for t in doc["table"]] == ["single", "homotopy", "two_stage"]
    rows = {s["column"]: s for s in doc["solves"]}
    assert len({s["seed"] for s in doc["solves"]}) == 1
    for name in ("homotopy", "two_stage"):
        assert rows[name]["success"], name
    # a staged strategy's evaluation time is its stages' sum, within its solves' time
    assert all(0 < r["eval_wall_s"] < r["wall_s"] for r in rows.values())
    assert rows["homotopy"]["residual"] <= 1e-8
    assert rows["two_stage"]["residual"] == 0.0  # the hybrid plan: contacts exact
    assert "max residual" in (tmp_path / "hopper" / "h" / "study.md").read_text()
