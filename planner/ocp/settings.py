"""The ``[transcription]`` and ``[solver]`` sections every system's configuration shares."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from planner.config import require
from planner.ocp.problem import Problem
from planner.ocp.solve import SolverOptions
from planner.ocp.transcription import Mapping, Transcription, collocation, multiple_shooting

# where a compiled step that calls the ODE builds far faster and runs about as fast as the
# written-out one (per integrator: ``benchmarks/step_form.py``, its table in
# docs/benchmarks.md); semi-implicit Euler calls its ODE once per step, so there is nothing
# to share
CALLS_PAY = ("rk4", "baumgarte", "rkmk4", "rk4_projection")

# MUMPS's ordering where its own pick was measured slow: a collocation NLP's KKT systems
# factorize fastest per iteration with METIS's nested dissection (its intervals a chain of
# blocks that nested dissection splits in the middle, level by level); a multiple-shooting NLP's
# were no faster with another, and there another ordering moved the iterates of solves that
# had converged, so it keeps MUMPS's own pick (the figures, and how to measure them:
# docs/planning.md)
AUTO_ORDERING = {"collocation": "metis", "multiple_shooting": "mumps"}
# MUMPS's relative pivot tolerance by transcription (None: IPOPT's default, 1e-6). Collocation
# takes 1e-4: with 1e-6 the KKT factorizations of collocation NLPs can misreport their inertia,
# so that IPOPT regularizes the Hessian in every iteration and stalls (docs/planning.md gives
# the measurements)
AUTO_PIVOT_TOLERANCE = {"collocation": 1e-4, "multiple_shooting": None}


@dataclass(frozen=True)
class TranscriptionConfig:
    """How the problem becomes an NLP. ``kappa`` (1/s) is Baumgarte's gain: keep κ h ≲ 1.
    ``threads`` evaluate the per-interval functions and their derivatives in parallel in an
    interpreted NLP (1: serially; a compiled NLP runs serially). ``step``: a multiple-shooting
    step written out as one expression (``inline``) or calling the ODE at each stage
    (``calls``: the same values and derivatives); ``auto`` calls when the NLP is compiled and
    its integrator is one where that pays (``CALLS_PAY``), and inlines otherwise.
    ``dynamics``: ``implicit`` collocates the inverse-dynamics form of a phase that has one
    (``Phase.implicit``: accelerations as variables, M(q) a + b(q, v) − τ = 0 at every
    collocation point), ``lifted`` the same with the recursion's link twists, accelerations
    and wrenches variables too (``Lifted``: derivatives local to each link), ``explicit`` its
    ODE. ``path``: where collocation holds a phase's path constraints (contact forces in
    their cones, clearances, power bounds): at the nodes only (``nodes``), or at the
    collocation points inside each interval as well (``points``, the default), so that a
    trajectory cannot dip through the floor or pull on it between nodes."""

    method: Literal["multiple_shooting", "collocation"] = "multiple_shooting"
    integrator: Literal["rk4", "baumgarte", "rkmk4", "rk4_projection",
                        "semi_implicit_euler"] = "rkmk4"
    rotation: Literal["quat", "dcm"] = "quat"
    intervals: int = 50
    substeps: int = 1
    kappa: float = 5.0
    degree: int = 3
    scheme: Literal["legendre", "radau"] = "legendre"
    threads: int = 1
    step: Literal["auto", "inline", "calls"] = "auto"
    dynamics: Literal["explicit", "implicit", "lifted"] = "explicit"
    path: Literal["nodes", "points"] = "points"

    def check(self, where: str) -> None:
        w = f"{where}." if where else ""
        require(self.intervals >= 2, f"{w}intervals", f"need at least 2, got {self.intervals}")
        require(self.substeps >= 1, f"{w}substeps", f"need at least 1, got {self.substeps}")
        require(1 <= self.degree <= 9, f"{w}degree", f"need 1..9, got {self.degree}")
        require(self.kappa >= 0, f"{w}kappa", f"must be non-negative, got {self.kappa}")
        require(self.threads >= 1, f"{w}threads", f"need at least 1, got {self.threads}")
        require(self.dynamics == "explicit" or self.method == "collocation", f"{w}dynamics",
                "implicit dynamics (accelerations as variables) need method = collocation")

    def apply(self, problem: Problem, compiled: bool = False,
              solver: str = "ipopt") -> Transcription:
        """The transcription; ``compiled`` when its NLP will run as native code (whose maps
        run serially, so threads are not asked for); for FATROP (``solver``) in carried form,
        FATROP's stage-wise form."""
        mapped = Mapping(1 if compiled else self.threads)
        if self.method == "collocation":
            return collocation(problem, self.degree, self.scheme, mapped,
                               implicit=self.dynamics != "explicit",
                               lifted=self.dynamics == "lifted",
                               path_inside=self.path == "points", carried=solver == "fatrop")
        calls = self.step == "calls" or (self.step == "auto" and compiled
                                          and self.integrator in CALLS_PAY)
        return multiple_shooting(problem, self.integrator, self.substeps, self.kappa, mapped,
                                 calls, carried=solver == "fatrop")

    @property
    def label(self) -> str:
        if self.method == "collocation":
            implicit = "" if self.dynamics == "explicit" else f"/{self.dynamics}"
            return f"collocation/{self.scheme}{self.degree}{implicit}/{self.rotation}"
        return f"multiple_shooting/{self.integrator}/{self.rotation}"


@dataclass(frozen=True)
class SolverConfig:
    """Solver settings. ``name``: IPOPT, or FATROP for a stage-wise NLP (multiple shooting,
    in carried form when a duration is free or the problem periodic;
    ``planner.ocp.stagewise``). ``strict`` rejects a solve
    that met only the acceptable tolerances; ``time_limit`` is wall-clock seconds;
    ``compiled`` JIT-compiles the NLP's functions; ``hessian``: IPOPT's exact Lagrangian
    Hessian or its limited-memory quasi-Newton approximation (no Hessian evaluations, more
    iterations: ``benchmarks/vs_rockit.py``); ``mu_init`` is the first barrier parameter
    (0 for the solver's default, 0.1): small for a solve started at a point that is already
    nearly optimal. ``ordering``: MUMPS's fill-reducing ordering of IPOPT's linear systems
    (``planner.ocp.solve.ORDERINGS``); ``auto`` picks one by transcription (``AUTO_ORDERING``),
    ``mumps`` leaves it to MUMPS. ``pivot_tolerance``: MUMPS's relative pivot tolerance, 0 to
    pick it by transcription (``AUTO_PIVOT_TOLERANCE``); a larger one pivots more for
    stability, so that the factorization reports the KKT matrix's inertia truly where small
    pivots would mislead IPOPT into regularizing the Hessian in every iteration.
    ``linear_solver``: IPOPT's sparse symmetric indefinite solver, MUMPS or SPRAL (both ship
    in CasADi's IPOPT; ``ordering`` and ``pivot_tolerance`` are MUMPS's)."""

    name: Literal["ipopt", "fatrop"] = "ipopt"
    tol: float = 1e-8
    acceptable_tol: float = 1e-6
    max_iter: int = 1000
    time_limit: float = 300.0
    compiled: bool = False
    mu_strategy: Literal["monotone", "adaptive"] = "adaptive"
    hessian: Literal["exact", "limited-memory"] = "exact"
    strict: bool = False
    mu_init: float = 0.0
    ordering: Literal["auto", "mumps", "amd", "qamd", "amf", "pord", "metis"] = "auto"
    pivot_tolerance: float = 0.0
    linear_solver: Literal["mumps", "spral"] = "mumps"

    def check(self, where: str) -> None:
        w = f"{where}." if where else ""
        require(self.tol > 0, f"{w}tol", f"must be positive, got {self.tol}")
        require(self.acceptable_tol >= self.tol, f"{w}acceptable_tol", "must be at least tol")
        require(self.max_iter >= 1, f"{w}max_iter", f"need at least 1, got {self.max_iter}")
        require(self.time_limit > 0, f"{w}time_limit", f"must be positive, got {self.time_limit}")
        require(self.mu_init >= 0, f"{w}mu_init", f"must be non-negative, got {self.mu_init}")
        require(0 <= self.pivot_tolerance < 1, f"{w}pivot_tolerance",
                f"need 0 ≤ tolerance < 1, got {self.pivot_tolerance}")
        require(self.linear_solver in ("mumps", "spral"), f"{w}linear_solver",
                f"expected 'mumps' or 'spral', got {self.linear_solver!r}")
        require(self.name == "ipopt" or self.linear_solver == "mumps", f"{w}linear_solver",
                "a linear solver of IPOPT's; FATROP factorizes its own")
        require(self.name == "ipopt" or self.hessian == "exact", f"{w}hessian",
                "limited-memory is IPOPT's; FATROP uses the exact Hessian")

    def options_for(self, tr: Transcription) -> SolverOptions:
        """The solver's options for the NLP of ``tr``."""
        return SolverOptions(name=self.name, tol=self.tol, acceptable_tol=self.acceptable_tol,
                             max_iter=self.max_iter, time_limit=self.time_limit,
                             compiled=self.compiled, mu_strategy=self.mu_strategy,
                             hessian=self.hessian, mu_init=self.mu_init or None,
                             linear_solver=self.linear_solver,
                             ordering=ordering_for(tr, self.ordering),
                             pivot_tolerance=self.pivot_tolerance or AUTO_PIVOT_TOLERANCE[
                                 "collocation" if tr.degree else "multiple_shooting"])


def ordering_for(tr: Transcription, ordering: str = "auto") -> str:
    """MUMPS's ordering for the NLP of ``tr``: ``ordering``, or for ``auto`` the one measured
    to pay for its transcription."""
    if ordering != "auto":
        return ordering
    return AUTO_ORDERING["collocation" if tr.degree else "multiple_shooting"]
