"""Solve an NLP with IPOPT and report what happened, never hiding a failure.

CasADi's ``nlpsol`` returns normally whatever IPOPT's outcome; ``solve`` reads the return status
into a ``Status``, re-evaluates the constraints at the returned point (the largest violation and
the named row where it occurs), and returns a frozen ``SolveResult``. With ``compiled`` the
NLP's functions run as native code from a library cached by source (``planner.codegen``):
NLPs that differ only in bounds and guess, such as the study's tasks, share one build. A
wall-clock time limit is enforced twice: IPOPT's ``max_wall_time`` and an iteration callback
that requests a stop once the limit has passed (IPOPT checks its own limit only at convergence
checks).
"""

from __future__ import annotations

import enum
import logging
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from planner import codegen, interrupt
from planner.errors import Interrupted
from planner.ocp.nlp import NLP

log = logging.getLogger(__name__)


class Status(enum.Enum):
    SUCCESS = "success"
    ACCEPTABLE = "acceptable"
    INFEASIBLE = "infeasible"
    ITERATION_LIMIT = "iteration_limit"
    TIME_LIMIT = "time_limit"
    RESTORATION_FAILED = "restoration_failed"
    INVALID_NUMBER = "invalid_number"
    DIVERGING = "diverging"
    FAILED = "failed"  # any other IPOPT outcome (search direction too small, step error, …)

    def exit_code(self, strict: bool = False) -> int:
        """DESIGN.md exit codes: 0 ok (acceptable too unless ``strict``), 4 plan failed,
        5 solver limit."""
        if self is Status.SUCCESS or (self is Status.ACCEPTABLE and not strict):
            return 0
        if self in (Status.ITERATION_LIMIT, Status.TIME_LIMIT):
            return 5
        return 4

    @property
    def converged(self) -> bool:
        return self in (Status.SUCCESS, Status.ACCEPTABLE)


_STATUS = {
    "Solve_Succeeded": Status.SUCCESS,
    "Solved_To_Acceptable_Level": Status.ACCEPTABLE,
    "Infeasible_Problem_Detected": Status.INFEASIBLE,
    "Maximum_Iterations_Exceeded": Status.ITERATION_LIMIT,
    "Maximum_CpuTime_Exceeded": Status.TIME_LIMIT,
    "Maximum_WallTime_Exceeded": Status.TIME_LIMIT,
    "Restoration_Failed": Status.RESTORATION_FAILED,
    "Invalid_Number_Detected": Status.INVALID_NUMBER,
    "Diverging_Iterates": Status.DIVERGING,
}


@dataclass(frozen=True)
class SolverOptions:
    tol: float = 1e-8
    acceptable_tol: float = 1e-6
    max_iter: int = 1000
    time_limit: float = 300.0  # seconds of wall time
    compiled: bool = False  # compile the NLP's functions to native code first
    linear_solver: str = "mumps"
    mu_strategy: str = "adaptive"  # IPOPT's barrier update; "adaptive" halves iterations here
    mu_init: float | None = None  # IPOPT's first barrier parameter (its default 0.1 if None)


@dataclass(frozen=True)
class SolveResult:
    """What one IPOPT run returned."""

    status: Status
    return_status: str
    iterations: int
    cost: float
    constraint_violation: float
    worst_constraint: str
    wall_s: float
    cpu_s: float
    eval_wall_s: float  # wall time inside CasADi function evaluations
    log_path: str | None
    x: np.ndarray = field(repr=False)
    lam_g: np.ndarray = field(repr=False)
    ipopt_version: str = ""
    # with ``compiled`` asked for: "native", or "interpreted: <why not>"; else ""
    compiled: str = ""

    @property
    def summary(self) -> dict:
        return {"status": self.status.value, "return_status": self.return_status,
                "iterations": self.iterations, "cost": self.cost,
                "constraint_violation": self.constraint_violation,
                "worst_constraint": self.worst_constraint, "wall_s": self.wall_s,
                "cpu_s": self.cpu_s, "eval_wall_s": self.eval_wall_s,
                "ipopt": self.ipopt_version,
                **({"compiled": self.compiled} if self.compiled else {})}


class _Watchdog(ca.Callback):
    """Stops IPOPT (User_Requested_Stop) once the wall-clock limit has passed; on a terminal
    reports progress."""

    def __init__(self, nx: int, ng: int, limit_s: float, progress: bool, np_: int = 0):
        ca.Callback.__init__(self)
        self.nx, self.ng, self.limit_s, self.progress = nx, ng, limit_s, progress
        self.np = np_
        self.start = time.perf_counter()
        self.iterations = 0
        self.fired = False
        self.construct("watchdog", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "stop"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        if name == "lam_p":
            return ca.Sparsity.dense(self.np)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        self.iterations += 1
        elapsed = time.perf_counter() - self.start
        if self.progress:
            sys.stderr.write(f"\r  iteration {self.iterations:4d}  cost {float(arg[1]):.6g}  "
                             f"{elapsed:6.1f} s")
            sys.stderr.flush()
        if interrupt.STOP.is_set():
            return [1]
        if elapsed > self.limit_s:
            self.fired = True
            return [1]
        return [0]


def _ipopt_version(log_path: Path | None) -> str:
    if log_path is None or not log_path.exists():
        return ""
    m = re.search(r"Ipopt version (\S+)", log_path.read_text(errors="replace")[:4000])
    return m.group(1).rstrip(",") if m else ""


def solve(nlp: NLP, options: SolverOptions = SolverOptions(), log_path: str | Path | None = None,
          x0: np.ndarray | None = None, progress: bool = False) -> SolveResult:
    """Solve ``nlp`` from its guess (or ``x0``); IPOPT's iteration log goes to ``log_path``."""
    x, g = nlp.x, nlp.g
    watchdog = _Watchdog(x.shape[0], g.shape[0], options.time_limit, progress,
                         nlp.p.shape[0])
    opts = {
        "expand": False,  # keep the mapped per-interval structure (fast setup, compact JIT)
        "print_time": False,
        "iteration_callback": watchdog,
        "ipopt.sb": "yes",
        "ipopt.print_level": 0,
        "ipopt.tol": options.tol,
        "ipopt.acceptable_tol": options.acceptable_tol,
        "ipopt.max_iter": options.max_iter,
        "ipopt.max_wall_time": options.time_limit,
        "ipopt.linear_solver": options.linear_solver,
        "ipopt.mu_strategy": options.mu_strategy,
        **({"ipopt.mu_init": options.mu_init} if options.mu_init is not None else {}),
    }
    if log_path is not None:
        log_path = Path(log_path)
        opts["ipopt.output_file"] = str(log_path)
        opts["ipopt.file_print_level"] = 5
    problem = {"x": x, "f": nlp.objective, "g": g}
    if nlp.parameters:
        problem["p"] = nlp.p
    solver = ca.nlpsol("solver", "ipopt", problem, opts)
    native = ""
    if options.compiled:
        t0 = time.perf_counter()
        try:
            solver, built = codegen.compiled_nlp(solver, "ipopt", opts)
            native = "native"
            if built:
                log.info("compiled the NLP's functions in %.1f s", time.perf_counter() - t0)
        except codegen.NotCompiled as e:
            native = f"interpreted: {e}"
            log.warning("the NLP stays interpreted: %s", e)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    watchdog.start = wall0
    args = {"p": nlp.p0} if nlp.parameters else {}
    sol = solver(x0=nlp.x0 if x0 is None else x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg,
                 ubg=nlp.ubg, **args)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    if progress:
        sys.stderr.write("\n")
    if interrupt.STOP.is_set():
        raise Interrupted(f"interrupted during the solve (IPOPT stopped after "
                          f"{watchdog.iterations} iterations)", interrupt.exit_code())
    stats = solver.stats()
    return_status = stats["return_status"]
    status = _STATUS.get(return_status, Status.FAILED)
    if return_status == "User_Requested_Stop" and watchdog.fired:
        status = Status.TIME_LIMIT
    w = np.array(sol["x"]).ravel()
    gv = np.array(sol["g"]).ravel()
    violation, worst = nlp.violation(gv)
    eval_wall = sum(v for k, v in stats.items() if k.startswith("t_wall_nlp_"))
    result = SolveResult(
        status=status, return_status=return_status, iterations=int(stats["iter_count"]),
        cost=float(sol["f"]), constraint_violation=violation, worst_constraint=worst,
        wall_s=wall, cpu_s=cpu, eval_wall_s=float(eval_wall),
        log_path=str(log_path) if log_path else None, x=w, lam_g=np.array(sol["lam_g"]).ravel(),
        ipopt_version=_ipopt_version(log_path), compiled=native)
    log.info("IPOPT %s after %d iterations, cost %.6g, violation %.2e (%s)", return_status,
             result.iterations, result.cost, violation, worst)
    return result
