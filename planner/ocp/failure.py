"""What a failed solve's status means, in words a user can act on.

IPOPT's statuses differ in what they prove. ``Infeasible_Problem_Detected`` is a certificate of
*local* infeasibility: the restoration phase converged to a point where the constraints'
violation has a local minimum above zero, reached from this initial guess; the task may still
be feasible from another guess, with a longer horizon or a finer grid. ``Restoration_Failed``
is a stall: the restoration phase found no less infeasible point and gave up, proving nothing.
The iteration and time limits stop a solve that was still going.
"""

from __future__ import annotations

from planner.ocp.solve import SolveResult, Status

TRY = ("a longer horizon (task.horizon), a warm start (--warm-start PLAN), more intervals "
       "(transcription.intervals)")


def explain(result: SolveResult, max_iter: int | None = None,
            time_limit: float | None = None) -> str:
    """One clause for a failed ``result``: what its status shows, and what to try."""
    s = result.status
    if s is Status.INFEASIBLE:
        return (f"{result.solver.upper()} found a point of local infeasibility (the constraints' "
                f"violation at a local minimum of {result.constraint_violation:.2g} from this "
                f"guess), no proof the task is impossible; try {TRY}")
    if s is Status.RESTORATION_FAILED:
        return ("IPOPT's restoration phase stalled (it found no less infeasible point), which "
                f"proves nothing about the task; try {TRY}")
    if s is Status.ITERATION_LIMIT:
        limit = f" (solver.max_iter = {max_iter})" if max_iter else ""
        return (f"stopped at the iteration limit{limit} while still going; raise "
                "solver.max_iter or start warm (--warm-start PLAN)")
    if s is Status.TIME_LIMIT:
        limit = f" (solver.time_limit = {time_limit:g} s)" if time_limit else ""
        return (f"stopped at the time limit{limit} while still going; raise solver.time_limit, "
                "compile the functions (solver.compiled = true) or start warm (--warm-start "
                "PLAN)")
    if s is Status.INVALID_NUMBER:
        return ("the model's functions gave NaN or Inf at an iterate; try more substeps "
                "(transcription.substeps), tighter bounds or a warm start (--warm-start PLAN)")
    if s is Status.DIVERGING:
        return "the iterates grew without bound; bound the free variables or start warm"
    return f"the solver could not go on from this point; try {TRY}"
