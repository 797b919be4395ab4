"""``twinplan plan``: run directories, exit codes, one-line errors, nothing under final names."""

import json
import subprocess
import sys

import pytest

from planner.ocp.plan import Plan
from tests.waiting import wait_for

FAST = ["--set", "transcription.intervals=20", "--set", "transcription.substeps=1"]
# a hang guard, not a time budget: far beyond anything a busy machine takes
HANG_S = 3600.0


def twinplan(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "validate.cli", *args], capture_output=True,
                          text=True, cwd=cwd)


def final_files(root):
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file())


def test_plan_writes_a_complete_run_directory(tmp_path):
    r = twinplan("plan", "cart_pendulum", "--task", "swing_up", "--out", str(tmp_path),
                 "--run-id", "r1", *FAST)
    assert r.returncode == 0, r.stderr
    run = tmp_path / "cart_pendulum" / "r1"
    assert {p.name for p in run.iterdir()} == {"config.toml", "ipopt.log", "plan.json",
                                               "manifest.json"}
    manifest = json.loads((run / "manifest.json").read_text())
    plan = Plan.load(run / "plan.json")
    assert manifest["status"] == "success" and manifest["exit_code"] == 0
    assert manifest["plan_hash"] == plan.hash
    assert set(manifest["files"]) == {"config.toml", "ipopt.log", "plan.json"}
    assert plan.states.shape == (21, 12) and plan.versions["ipopt"].startswith("3.")
    assert "Ipopt" in (run / "ipopt.log").read_text()
    # a second run with the same id is refused up front, the first run untouched
    before = (run / "plan.json").read_bytes()
    r2 = twinplan("plan", "cart_pendulum", "--task", "swing_up", "--out", str(tmp_path),
                  "--run-id", "r1", *FAST)
    assert r2.returncode == 2 and "exists" in r2.stderr
    assert (run / "plan.json").read_bytes() == before


def test_fatrop_plans_the_swing_up_to_ipopts_optimum(tmp_path):
    """At the preset's resolution (on the coarse FAST grid FATROP ends in another local
    optimum of this non-convex problem)."""
    costs = {}
    for solver in ("ipopt", "fatrop"):
        r = twinplan("plan", "cart_pendulum", "--task", "swing_up", "--out", str(tmp_path),
                     "--run-id", solver, "--set", f"solver.name={solver}")
        assert r.returncode == 0, r.stderr
        manifest = json.loads((tmp_path / "cart_pendulum" / solver / "manifest.json")
                              .read_text())
        costs[solver] = manifest["solver"]["cost"]
    assert manifest["solver"]["solver"] == "fatrop"
    assert manifest["solver"]["return_status"] == "SOLVER_RET_SUCCESS"
    assert "iter" in (tmp_path / "cart_pendulum" / "fatrop" / "ipopt.log").read_text()
    assert costs["fatrop"] == pytest.approx(costs["ipopt"], rel=1e-6)


@pytest.mark.parametrize(("sets", "order", "pivtol"), [
    (["--set", "transcription.method=collocation"], 5, "0.0001"),  # auto: METIS
    ([], 7, None),  # auto for multiple shooting: MUMPS's own pick, IPOPT's pivot tolerance
    (["--set", "transcription.method=collocation", "--set", "solver.ordering=mumps"], 7,
     "0.0001"),
    (["--set", "solver.ordering=amd", "--set", "solver.pivot_tolerance=0.01"], 0, "0.01"),
])
def test_the_solver_log_names_the_ordering_mumps_factorized_with(tmp_path, sets, order,
                                                                pivtol):
    r = twinplan("plan", "cart_pendulum", "--task", "swing_up", "--out", str(tmp_path),
                 "--run-id", "r", *FAST, "--set", "solver.max_iter=3", *sets)
    assert r.returncode == 5, r.stderr  # stopped at the iteration limit: only the log matters
    log = " ".join((tmp_path / "cart_pendulum" / "r" / "ipopt.log").read_text().split())
    assert "List of user-set options" in log
    assert f"mumps_pivot_order = {order} yes" in log  # the option, and that it was used
    if pivtol is None:
        assert "mumps_pivtol" not in log
    else:
        assert f"mumps_pivtol = {pivtol} yes" in log


def test_spral_factorizes_the_swing_up_to_mumpss_optimum(tmp_path):
    """``solver.linear_solver = "spral"``: IPOPT's other linear solver, the same optimum."""
    costs = {}
    for ls in ("mumps", "spral"):
        r = twinplan("plan", "cart_pendulum", "--task", "swing_up", "--out", str(tmp_path),
                     "--run-id", ls, *FAST, "--set", f"solver.linear_solver={ls}")
        assert r.returncode == 0, r.stderr
        log = " ".join((tmp_path / "cart_pendulum" / ls / "ipopt.log").read_text().split())
        assert f"linear_solver = {ls} yes" in log  # the option, and that it was used
        costs[ls] = json.loads((tmp_path / "cart_pendulum" / ls / "manifest.json")
                               .read_text())["solver"]["cost"]
    assert costs["spral"] == pytest.approx(costs["mumps"], rel=1e-6)
    r = twinplan("plan", "cart_pendulum", "--task", "swing_up", "--out", str(tmp_path),
                 "--run-id", "x", *FAST, "--set", "solver.linear_solver=ma57")
    assert r.returncode == 2 and "solver.linear_solver" in r.stderr
    assert not (tmp_path / "cart_pendulum" / "x").exists()


@pytest.mark.parametrize("command", ["plan", "run"])
def test_warm_start_from_a_saved_plan(tmp_path, command):
    """``plan --warm-start``, and ``run --warm-start`` too (it had none)."""
    r = twinplan("plan", "cart_pendulum", "--task", "swing_up", "--out", str(tmp_path),
                 "--run-id", "cold", *FAST)
    assert r.returncode == 0, r.stderr
    cold = json.loads((tmp_path / "cart_pendulum" / "cold" / "manifest.json").read_text())
    r = twinplan(command, "cart_pendulum", "--task", "swing_up", "--out", str(tmp_path),
                 "--run-id", "warm", "--warm-start",
                 str(tmp_path / "cart_pendulum" / "cold" / "plan.json"), *FAST)
    assert r.returncode in ((0,) if command == "plan" else (0, 8)), r.stderr
    warm = json.loads((tmp_path / "cart_pendulum" / "warm" / "manifest.json").read_text())
    assert warm["warm_start"] == cold["plan_hash"]
    assert warm["solver"]["iterations"] < cold["solver"]["iterations"]
    assert abs(warm["solver"]["cost"] - cold["solver"]["cost"]) < 1e-6 * cold["solver"]["cost"]


def test_infeasible_task_exits_4_with_the_status(tmp_path):
    r = twinplan("plan", "cart_pendulum", "--task", "swing_up", "--out", str(tmp_path),
                 "--run-id", "inf", "--set", "task.goal_pose=[50, 0, 0]",
                 "--set", "task.horizon=1.0", "--set", "transcription.intervals=10",
                 "--set", "transcription.substeps=1")
    assert r.returncode == 4
    assert r.stderr.count("\n") == 1 and "Infeasible_Problem_Detected" in r.stderr
    assert "local infeasibility" in r.stderr and "no proof the task is impossible" in r.stderr
    assert "Traceback" not in r.stderr
    run = tmp_path / "cart_pendulum" / "inf"
    assert not (run / "plan.json").exists() and (run / "plan.failed.json").exists()
    assert json.loads((run / "manifest.json").read_text())["status"] == "infeasible"


def test_iteration_limit_exits_5(tmp_path):
    r = twinplan("plan", "cart_pendulum", "--task", "swing_up", "--out", str(tmp_path),
                 "--set", "solver.max_iter=3", *FAST)
    assert r.returncode == 5 and "Maximum_Iterations_Exceeded" in r.stderr
    assert "stopped at the iteration limit (solver.max_iter = 3)" in r.stderr


def test_run_leaves_out_the_worst_violated_constraint_when_planning_fails(tmp_path):
    """``plan`` named the worst-violated constraint of a failed solve, ``run`` did not: both
    print the same line now (``run``'s ending "; not validated")."""
    lines = {}
    for command in ("plan", "run"):
        r = twinplan(command, "cart_pendulum", "--task", "swing_up", "--out", str(tmp_path),
                     "--run-id", command, "--set", "solver.max_iter=3", *FAST)
        assert r.returncode == 5, r.stderr
        [line] = r.stderr.strip().splitlines()
        lines[command] = line.replace(f"/{command}/", "/RUN/")
    assert "(worst constraint " in lines["plan"] and ", violation " in lines["plan"]
    assert lines["run"] == lines["plan"] + "; not validated"


def test_a_stuck_solve_is_not_reported_as_a_proof_of_infeasibility():
    """IPOPT's local-infeasibility certificate, a stalled restoration and the limits each read
    for what they show, with what a user can try."""
    import numpy as np

    from planner.ocp import SolveResult, Status
    from planner.ocp.failure import explain

    def result(status):
        return SolveResult(status, "x", 10, 1.0, 0.3, "motion.dyn_gap[3] row 0", 1.0, 1.0,
                           0.5, None, np.zeros(1), np.zeros(1))

    said = {s: explain(result(s), 100, 60.0) for s in Status if not s.converged}
    assert len(set(said.values())) == len(said)  # each status its own words
    assert "local infeasibility" in said[Status.INFEASIBLE]
    assert "no proof the task is impossible" in said[Status.INFEASIBLE]
    assert "stalled" in said[Status.RESTORATION_FAILED]
    assert "solver.max_iter = 100" in said[Status.ITERATION_LIMIT]
    assert "solver.time_limit = 60 s" in said[Status.TIME_LIMIT]
    for status in (Status.INFEASIBLE, Status.RESTORATION_FAILED):
        for remedy in ("longer horizon", "--warm-start", "transcription.intervals"):
            assert remedy in said[status], (status, remedy)


@pytest.mark.parametrize(("args", "needle"), [
    (["plan", "unicorn", "--task", "x"], "unknown system 'unicorn'"),
    (["plan", "cart_pendulum", "--task", "fly"], "unknown task 'fly'"),
    (["plan", "cart_pendulum", "--task", "swing_up", "--set", "task.bogus=1"], "task.bogus"),
    (["plan", "cart_pendulum", "--task", "swing_up", "--set", "task.horizon=nan"],
     "must be finite"),
    (["plan", "cart_pendulum", "--task", "swing_up", "--set", "task.horizon=-2"],
     "must be positive"),
    (["plan", "cart_pendulum", "--task", "swing_up", "--set", "task.time_bounds=[3, 1]"],
     "time_bounds"),
    (["plan", "cart_pendulum", "--task", "swing_up", "--run-id", "../escape"], "run id"),
    (["plan", "cart_pendulum", "--task", "swing_up", "--warm-start", "missing.json"],
     "no such plan file"),
    (["plan", "cart_pendulum"], "--task"),
    (["plan", "compass_gait", "--task", "robust", "--set", "solver.name=fatrop"],
     "solver.name = fatrop needs a stage-wise NLP: variable 'cov.L' is no stage's state"),
    (["plan", "cart_pendulum", "--task", "swing_up", "--set", "solver.name=fatrop", "--set",
      "solver.hessian=limited-memory"], "solver.hessian: limited-memory is IPOPT's"),
    (["plan", "compass_gait", "--task", "passive", "--set", "solver.name=snopt"],
     "solver.name"),
    (["plan", "compass_gait", "--task", "passive", "--set", "solver.ordering=scotch"],
     "solver.ordering"),
    (["plan", "compass_gait", "--task", "passive", "--set", "solver.pivot_tolerance=1"],
     "solver.pivot_tolerance"),
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, args, needle):
    r = twinplan(*args, "--out", str(tmp_path / "logs"), cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert [f for f in final_files(tmp_path) if not f.endswith(".partial")] == []


def test_unreadable_plan_for_warm_start(tmp_path):
    bad = tmp_path / "plan.json"
    bad.write_text("{not json")
    r = twinplan("plan", "cart_pendulum", "--task", "swing_up", "--warm-start", str(bad),
                 "--out", str(tmp_path / "logs"))
    assert r.returncode == 2 and "not a readable plan" in r.stderr
    assert not (tmp_path / "logs").exists()


def test_sigterm_exits_143_and_leaves_no_final_plan(tmp_path):
    import signal
    import time

    p = subprocess.Popen([sys.executable, "-m", "validate.cli", "plan", "cart_pendulum", "--task",
                          "swing_up", "--out", str(tmp_path), "--run-id", "term"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    run = tmp_path / "cart_pendulum" / "term"
    wait_for((run / "config.toml").exists, p)
    time.sleep(0.5)  # inside the solve
    p.send_signal(signal.SIGTERM)
    assert p.wait() == 143
    assert not (run / "plan.json").exists() and not (run / "manifest.json").exists()


def test_sigterm_during_a_plan_prints_one_line_not_a_traceback_nor_the_solvers_state(tmp_path):
    """SIGTERM three iterations into IPOPT printed a Python traceback and CasADi's dump of the
    iteration callback's inputs (every primal and dual value) before the one line."""
    import re
    import signal

    p = subprocess.Popen([sys.executable, "-m", "validate.cli", "plan", "cart_pendulum", "--task",
                          "swing_up", "--out", str(tmp_path), "--run-id", "term"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log = tmp_path / "cart_pendulum" / "term" / "ipopt.log"

    def third_iteration():
        return log.exists() and re.search(r"^ +3 ", log.read_text(), re.M) is not None

    wait_for(third_iteration, p)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate()
    assert p.returncode == 143, err
    assert re.fullmatch(r"error: interrupted during the solve \(IPOPT stopped after \d+ "
                        r"iterations\)\n", err), err[:2000]


def test_time_limit_exits_5_within_the_limit(tmp_path):
    """The 1 s limit is the behaviour under test: the solve runs to it, is stopped by it (its
    status, exit 5) and does not run on. How far past the limit the stop lands depends on how
    long the machine takes for the iteration under way, so the only bound on it is a hang
    guard a busy machine cannot reach (``HANG_S``): the swing-up converges in under 10 s idle
    (27 iterations), so a solve not stopped by its limit would end converged, not here."""
    r = twinplan("plan", "cart_pendulum", "--task", "swing_up", "--out", str(tmp_path),
                 "--run-id", "tl", "--set", "solver.time_limit=1.0")
    assert r.returncode == 5, r.stderr
    manifest = json.loads((tmp_path / "cart_pendulum" / "tl" / "manifest.json").read_text())
    assert manifest["status"] == "time_limit"
    wall = manifest["solver"]["wall_s"]
    assert wall >= 1.0  # ran to its limit
    assert wall - 1.0 < HANG_S  # and stopped there, not never
