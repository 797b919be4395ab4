"""Solve an NLP with IPOPT or FATROP and report what happened, never hiding a failure.

CasADi's ``nlpsol`` returns normally whatever IPOPT's outcome; ``solve`` reads the return status
into a ``Status``, re-evaluates the constraints at the returned point (the largest violation and
the named row where it occurs), and returns a frozen ``SolveResult``. With ``compiled`` the
NLP's functions run as native code from a library cached by source (``planner.codegen``):
NLPs that differ only in bounds and guess, such as the study's tasks, share one build. A
wall-clock time limit is enforced twice: IPOPT's ``max_wall_time`` and an iteration callback
that requests a stop once the limit has passed (IPOPT checks its own limit only at convergence
checks). FATROP (shipped in CasADi) is a structure-exploiting interior point for stage-wise
NLPs: it is given the NLP in the stage-wise order of ``planner.ocp.stagewise`` and its solution
is returned in the NLP's own order; an NLP without that form is refused (``NotStagewise``).
FATROP calls no iteration callback, so its time limit is judged once it returns (a solve that
took longer is reported as over the limit) and it cannot be interrupted mid-solve.
"""

from __future__ import annotations

import contextlib
import enum
import logging
import os
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from planner import codegen, interrupt
from planner.errors import Interrupted, PlanFailed, SolverLimit
from planner.ocp import stagewise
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
        """The exit codes: 0 ok (acceptable too unless ``strict``), 4 plan failed,
        5 solver limit."""
        if self is Status.SUCCESS or (self is Status.ACCEPTABLE and not strict):
            return 0
        if self in (Status.ITERATION_LIMIT, Status.TIME_LIMIT):
            return SolverLimit.exit_code
        return PlanFailed.exit_code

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
    # FATROP, through CasADi's unified return status
    "SOLVER_RET_SUCCESS": Status.SUCCESS,
    "SOLVER_RET_LIMITED": Status.ITERATION_LIMIT,
    "SOLVER_RET_NAN": Status.INVALID_NUMBER,
    "SOLVER_RET_INFEASIBLE": Status.INFEASIBLE,
}


@dataclass(frozen=True)
class SolverOptions:
    name: str = "ipopt"  # or "fatrop"
    tol: float = 1e-8
    acceptable_tol: float = 1e-6
    max_iter: int = 1000
    time_limit: float = 300.0  # seconds of wall time
    compiled: bool = False  # compile the NLP's functions to native code first
    linear_solver: str = "mumps"
    mu_strategy: str = "adaptive"  # IPOPT's barrier update; "adaptive" halves iterations here
    mu_init: float | None = None  # IPOPT's first barrier parameter (its default 0.1 if None)
    hessian: str = "exact"  # or "limited-memory": IPOPT's quasi-Newton approximation
    ordering: str = "mumps"  # MUMPS's fill-reducing ordering (ORDERINGS); "mumps": its own pick
    pivot_tolerance: float | None = None  # MUMPS's relative pivot tolerance (IPOPT's 1e-6 if None)


@dataclass(frozen=True)
class SolveResult:
    """What one solver run returned."""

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
    solver: str = "ipopt"

    @property
    def summary(self) -> dict:
        return {"status": self.status.value, "return_status": self.return_status,
                "iterations": self.iterations, "cost": self.cost,
                "constraint_violation": self.constraint_violation,
                "worst_constraint": self.worst_constraint, "wall_s": self.wall_s,
                "cpu_s": self.cpu_s, "eval_wall_s": self.eval_wall_s,
                "ipopt": self.ipopt_version,
                **({"solver": self.solver} if self.solver != "ipopt" else {}),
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


@contextlib.contextmanager
def _stdout_to(path: Path | None):
    """The process's standard output (where FATROP prints its iterations) into ``path``."""
    if path is None:
        yield
        return
    sys.stdout.flush()
    saved = os.dup(1)
    with open(path, "w") as f:
        os.dup2(f.fileno(), 1)
        try:
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)


# MUMPS's fill-reducing orderings by name (its ICNTL(7), IPOPT's ``mumps_pivot_order``): its
# own pick among them (IPOPT's default), approximate minimum degree, quasi-dense AMD (rows
# with many entries ordered last), approximate minimum fill, PORD, METIS's nested dissection
# (CasADi's IPOPT ships MUMPS built with METIS)
ORDERINGS = {"mumps": 7, "amd": 0, "qamd": 6, "amf": 2, "pord": 4, "metis": 5}


def _ipopt_options(options: SolverOptions, log_path: Path | None) -> dict:
    opts = {
        "expand": False,  # keep the mapped per-interval structure (fast setup, compact JIT)
        "ipopt.sb": "yes",
        "ipopt.print_level": 0,
        "ipopt.tol": options.tol,
        "ipopt.acceptable_tol": options.acceptable_tol,
        "ipopt.max_iter": options.max_iter,
        "ipopt.max_wall_time": options.time_limit,
        "ipopt.linear_solver": options.linear_solver,
        **({"ipopt.mumps_pivot_order": ORDERINGS[options.ordering]}
           if options.linear_solver == "mumps" else {}),
        **({"ipopt.mumps_pivtol": options.pivot_tolerance}
           if options.linear_solver == "mumps" and options.pivot_tolerance is not None else {}),
        **({"ipopt.spral_use_gpu": "no"} if options.linear_solver == "spral" else {}),
        "ipopt.mu_strategy": options.mu_strategy,
        **({"ipopt.mu_init": options.mu_init} if options.mu_init is not None else {}),
        **({"ipopt.hessian_approximation": "limited-memory"}
           if options.hessian == "limited-memory" else {}),
    }
    if log_path is not None:
        opts["ipopt.output_file"] = str(log_path)
        opts["ipopt.file_print_level"] = 5
        opts["ipopt.print_user_options"] = "yes"  # the log names every option it ran with
    return opts


def _fatrop_options(options: SolverOptions, order: stagewise.StageOrder, equality: np.ndarray,
                    log_path: Path | None) -> dict:
    return {
        "expand": True,  # FATROP evaluates the stage functions faster expanded
        **order.structure(),
        "equality": [bool(e) for e in equality],
        "fatrop.tol": options.tol,
        "fatrop.max_iter": options.max_iter,
        "fatrop.print_level": 10 if log_path is not None else 0,
        **({"fatrop.mu_init": options.mu_init} if options.mu_init is not None else {}),
    }


# CasADi takes an NLP's derivatives as directional derivatives of each function it calls, up to
# 64 directions in one generated function, whose C grows with that count: an NLP whose source
# is over the limit is generated again with FEWER_DIRECTIONS per function (measured: walker2d's
# contact-implicit NLP, 75 intervals, 172 MB at CasADi's default and 21 MB at 2, built in 52 s,
# 0.12 s per iteration against 0.57 interpreted). Not the default: the swing-up's 4.5 MB went
# to 4.1 MB and solved 11% slower.
FEWER_DIRECTIONS = 2


def _native(solver: ca.Function, problem: dict, plugin: str, opts: dict,
            functions: ca.Function) -> tuple[ca.Function, str]:
    """``solver`` with its NLP's functions compiled where they can be (over the source limit,
    once more with ``FEWER_DIRECTIONS``), and what ran: "native", or why it is interpreted."""
    t0 = time.perf_counter()
    try:
        compiled, built = codegen.compiled_nlp(solver, plugin, opts,
                                               codegen.nlp_key(functions, plugin, opts))
    except codegen.NotCompiled as e:
        if codegen.compiler() is None:
            log.warning("the NLP stays interpreted: %s", e)
            return solver, f"interpreted: {e}"
        log.info("%s; generating it again with %d directions per derivative", e,
                 FEWER_DIRECTIONS)
        fewer = {**opts, "oracle_options": {"max_num_dir": FEWER_DIRECTIONS}}
        try:
            compiled, built = codegen.compiled_nlp(ca.nlpsol("solver", plugin, problem, fewer),
                                                   plugin, fewer,
                                                   codegen.nlp_key(functions, plugin, fewer))
        except codegen.NotCompiled as e:
            log.warning("the NLP stays interpreted: %s", e)
            return solver, f"interpreted: {e}"
    if built:
        log.info("compiled the NLP's functions in %.1f s", time.perf_counter() - t0)
    return compiled, "native"


def solve(nlp: NLP, options: SolverOptions = SolverOptions(), log_path: str | Path | None = None,
          x0: np.ndarray | None = None, progress: bool = False) -> SolveResult:
    """Solve ``nlp`` from its guess (or ``x0``); the solver's iteration log goes to
    ``log_path``. FATROP raises ``stagewise.NotStagewise`` for an NLP it cannot take."""
    if options.name not in ("ipopt", "fatrop"):
        raise ValueError(f"unknown solver {options.name!r} (known: ipopt, fatrop)")
    if options.ordering not in ORDERINGS:
        raise ValueError(f"unknown ordering {options.ordering!r} (known: {', '.join(ORDERINGS)})")
    x, g = nlp.x, nlp.g
    log_path = Path(log_path) if log_path is not None else None
    watchdog = _Watchdog(x.shape[0], g.shape[0], options.time_limit, progress,
                         nlp.p.shape[0])
    lbx, ubx, lbg, ubg = nlp.lbx, nlp.ubx, nlp.lbg, nlp.ubg
    start = nlp.x0 if x0 is None else np.asarray(x0, dtype=float)
    order = None
    if options.name == "fatrop":
        order = stagewise.stage_order(nlp)
        w = ca.MX.sym("w", x.shape[0])
        f_w, g_w = ca.Function("nlp", [x, nlp.p], [nlp.objective, g])(
            w[np.argsort(order.x).tolist()], nlp.p)
        x, g = w, g_w[order.g.tolist()] * ca.DM(order.sign)
        lbx, ubx, start = lbx[order.x], ubx[order.x], start[order.x]
        lbg, ubg = order.bounds(lbg, ubg)
        opts = _fatrop_options(options, order, lbg == ubg, log_path)
        objective = f_w
    else:
        opts = _ipopt_options(options, log_path)
        objective = nlp.objective
    opts.update({"print_time": False, "iteration_callback": watchdog})
    problem = {"x": x, "f": objective, "g": g}
    if nlp.parameters:
        problem["p"] = nlp.p
    solver = ca.nlpsol("solver", options.name, problem, opts)
    native = ""
    if options.compiled:
        solver, native = _native(solver, problem, options.name, opts,
                                 ca.Function("nlp", [x, nlp.p], [objective, g]))
    wall0, cpu0 = time.perf_counter(), time.process_time()
    watchdog.start = wall0
    args = {"p": nlp.p0} if nlp.parameters else {}
    with _stdout_to(log_path if order is not None else None), interrupt.polled():
        sol = solver(x0=start, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **args)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    if progress:
        sys.stderr.write("\n")
    if interrupt.STOP.is_set():
        raise Interrupted(f"interrupted during the solve ({options.name.upper()} stopped after "
                          f"{watchdog.iterations} iterations)", interrupt.exit_code())
    stats = solver.stats()
    return_status = str(stats.get("unified_return_status") if order is not None
                        else stats["return_status"])
    status = _STATUS.get(return_status, Status.FAILED)
    if watchdog.fired and not status.converged:  # stopped by the watchdog
        status = Status.TIME_LIMIT
    if order is not None and wall > options.time_limit:  # FATROP calls no iteration callback
        status = Status.TIME_LIMIT
    elif order is not None and status is Status.FAILED and \
            int(stats["iter_count"]) > options.max_iter:  # FATROP: "unknown" at its limit
        status = Status.ITERATION_LIMIT
    w = np.array(sol["x"]).ravel()
    gv = np.array(sol["g"]).ravel()
    lam_g = np.array(sol["lam_g"]).ravel()
    if order is not None:  # back into the NLP's own order
        w = w[np.argsort(order.x)]
        gv_nlp, lam_nlp = np.empty_like(gv), np.empty_like(lam_g)
        gv_nlp[order.g], lam_nlp[order.g] = order.sign * gv, order.sign * lam_g
        gv, lam_g = gv_nlp, lam_nlp
    violation, worst = nlp.violation(gv)
    eval_wall = sum(v for k, v in stats.items() if k.startswith("t_wall_nlp_"))
    result = SolveResult(
        status=status, return_status=return_status, iterations=int(stats["iter_count"]),
        cost=float(sol["f"]), constraint_violation=violation, worst_constraint=worst,
        wall_s=wall, cpu_s=cpu, eval_wall_s=float(eval_wall),
        log_path=str(log_path) if log_path else None, x=w, lam_g=lam_g,
        ipopt_version=_ipopt_version(log_path) if order is None else "", compiled=native,
        solver=options.name)
    log.info("%s %s after %d iterations, cost %.6g, violation %.2e (%s)",
             options.name.upper(), return_status, result.iterations, result.cost, violation,
             worst)
    return result
