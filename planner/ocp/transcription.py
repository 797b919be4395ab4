"""Transcriptions of a ``Problem`` into an ``NLP``: direct multiple shooting and collocation,
phase by phase.

Per phase the states at its N+1 nodes, its N controls (and algebraic variables) and, when free,
its duration are variables; every interval has length T_p / N. Multiple shooting: the gaps
``<phase>.dyn_gap[k] = step(x_k, u_k, h) − x_{k+1}`` vanish, ``step`` any integrator of
``planner.integrators`` (which also integrates the running cost). Collocation: per interval a
polynomial of degree d through x_k and d collocation states (Legendre or Radau points) meets the
ODE at the collocation points (``<phase>.collocation[k]``) and joins x_{k+1}
(``<phase>.continuity[k]``); the running cost uses the scheme's quadrature, and the path
constraints hold at the collocation points inside each interval as well as at its nodes
(``<phase>.<name>.inside``). Implicit
collocation takes a phase's dynamics in inverse-dynamics form instead: the accelerations at the
collocation points are variables and M(q) a + b(q, v) − τ = 0 holds there
(``<phase>.inverse_dynamics[k]``), so nothing is inverted. Gauss–Legendre
collocation preserves quadratic invariants such as qᵀq and RᵀR exactly (it is a symplectic
Runge–Kutta method); Radau does not. A phase's end meets its guard (``<phase>.guard``) and its
jump lands on the next phase's first state (``<phase>.jump``); a periodic problem's last jump
lands on the first state (``periodicity``). The NLP parameters are the problem's.

A multiple-shooting NLP can be written in *carried* form, the stage-wise form a
structure-exploiting solver (FATROP, ``planner.ocp.stagewise``) reads: each free duration is a
state of every stage (``<phase>.T``, one column per stage, kept equal by the gaps
``<phase>.T.carried``) and a periodic problem carries a copy of its first state along the stages
(``periodic.start``, equal to the first state at stage 0, ``periodic.carried`` between stages),
which the last jump lands on. The optimum is the same; no row then couples the first stage with
the last.

The per-interval functions (integrator step, path constraints, collocation ODE and cost) are
mapped over the intervals once, and so are their derivatives; with ``Mapping(threads)`` > 1 the
interpreted maps are evaluated in that many threads.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

from planner.errors import ConfigError
from planner.integrators import Method, integrator
from planner.ocp.nlp import NLP
from planner.ocp.problem import Phase, Problem, call, with_inputs

Scheme = Literal["legendre", "radau"]


@dataclass(frozen=True)
class Mapping:
    """How per-interval functions are mapped: serially for ``threads`` = 1, else evaluated in
    that many threads. (Code generated from threaded maps runs serially; CasADi's OpenMP maps
    are no alternative: their generated code crashed here, sharing one work vector.)"""

    threads: int = 1

    def __call__(self, fn: ca.Function, n: int) -> ca.Function:
        if self.threads <= 1 or n < 2:
            return fn.map(n)
        return fn.map(n, "thread", min(self.threads, n))


@dataclass(frozen=True)
class Segment:
    """One phase of a solution: node times (from the problem's start), states (N+1 × nx),
    controls (N × nu), algebraic variables (N × nz) and duration."""

    phase: str
    t: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    algebraic: np.ndarray
    duration: float


def joined(segments: list[Segment]) -> Segment:
    """Phases one after another as one segment (each phase's nodes but its last, then the last
    phase's last node), for phases whose algebraic variables have one layout: a contact
    schedule's phases, each with every contact point's forces."""
    if len(segments) == 1:
        return segments[0]
    last = segments[-1]
    return Segment("+".join(s.phase for s in segments),
                   np.concatenate([s.t[:-1] for s in segments] + [last.t[-1:]]),
                   np.concatenate([s.states[:-1] for s in segments] + [last.states[-1:]]),
                   np.concatenate([s.controls for s in segments]),
                   np.concatenate([s.algebraic for s in segments]),
                   float(sum(s.duration for s in segments)))


@dataclass
class Transcription:
    """An NLP built from a problem, and the maps between its variables and trajectories."""

    problem: Problem
    method: str
    nlp: NLP
    degree: int = 0  # collocation only
    scheme: str = ""
    implicit: bool = False  # collocation with accelerations as variables
    lifted: bool = False  # and the inverse dynamics' link quantities too
    integrator: str = ""  # multiple shooting only
    substeps: int = 1
    calls: bool = False  # multiple shooting: its step calls the ODE at each stage
    carried: bool = False  # multiple shooting in carried (stage-wise) form

    def duration(self, phase: Phase, w) -> float:
        if phase.free:
            return float(self.nlp.value(f"{phase.name}.T", w)[0, 0])
        return float(phase.duration)

    def unpack(self, w) -> list[Segment]:
        """The solution ``w`` phase by phase."""
        w = np.asarray(w, dtype=float).ravel()
        out, t0 = [], 0.0
        for p in self.problem.phases:
            T = self.duration(p, w)
            Z = self.nlp.value(f"{p.name}.z", w).T if p.nz else np.zeros((p.intervals, 0))
            out.append(Segment(p.name, t0 + np.linspace(0.0, T, p.intervals + 1),
                               self.nlp.value(f"{p.name}.x", w).T,
                               self.nlp.value(f"{p.name}.u", w).T, Z, T))
            t0 += T
        return out

    def set_guess(self, phase: str, X, U=None, T: float | None = None, Z=None) -> None:
        """A phase's guess: node states X (N+1 × nx), controls U (N × nu), duration T (of a
        free phase), algebraic variables Z (N × nz); collocation states on the straight lines
        between the nodes."""
        X = np.asarray(X, dtype=float)
        self.nlp.set_guess(f"{phase}.x", X.T)
        if self.degree:
            tau = np.asarray(ca.collocation_points(self.degree, self.scheme))
            Xc = np.concatenate([X[k] + np.outer(tau, X[k + 1] - X[k])
                                 for k in range(len(X) - 1)])
            self.nlp.set_guess(f"{phase}.xc", Xc.T)
            if self.implicit:
                Ac = self._accelerations(phase, Xc, U, Z)
                self.nlp.set_guess(f"{phase}.ac", Ac)
                if self.lifted:
                    lift = self.problem.phase(phase).implicit.lifted.lift
                    self.nlp.set_guess(f"{phase}.wc",
                                       np.asarray(lift.map(Ac.shape[1])(Xc.T, Ac)))
        if self.carried and self.problem.periodic and phase == self.problem.phases[0].name:
            self.nlp.set_guess("periodic.start", X[0, _kept(self.problem)])
        if U is not None:
            self.nlp.set_guess(f"{phase}.u", np.asarray(U, dtype=float).T)
        if T is not None and self.problem.phase(phase).free:
            self.nlp.set_guess(f"{phase}.T", T)
        if Z is not None:
            self.nlp.set_guess(f"{phase}.z", np.asarray(Z, dtype=float).T)

    def _accelerations(self, phase: str, Xc, U, Z) -> np.ndarray:
        """The explicit ODE's accelerations at the guessed collocation states (na × N d)."""
        p = self.problem.phase(phase)
        N, d = p.intervals, self.degree
        U = np.zeros((N, self.problem.nu)) if U is None else np.asarray(U, dtype=float)
        Z = np.zeros((N, p.nz)) if Z is None else np.asarray(Z, dtype=float)
        P = np.concatenate([np.atleast_1d(q.value) for q in self.problem.parameters]) \
            if self.problem.parameters else np.zeros(0)
        V = np.hstack([U, Z, np.tile(P, (N, 1))]).repeat(d, axis=0)
        ode = with_inputs(p.ode, p, self.problem, "xdot").map(N * d)
        return np.asarray(ode(Xc.T, V.T))[-p.implicit.na:]


def _kept(problem: Problem) -> list[int]:
    """The state coordinates periodicity holds."""
    return [k for k in range(problem.nx) if k not in set(problem.periodic_skip)]


def _carried(problem: Problem, nlp: NLP) -> tuple[dict, ca.MX | None]:
    """The carried form's variables, ahead of the phases' so that they lead each stage: per
    free phase its duration at every stage, and the copy of the first state."""
    stages = sum(p.intervals + 1 for p in problem.phases)
    durations = {}
    for p in problem.phases:
        if p.free:
            T = nlp.variable(f"{p.name}.T", 1, stages, p.duration_bounds[0],
                             p.duration_bounds[1], p.duration, stage=0)
            nlp.constrain(f"{p.name}.T.carried", T[:, 1:] - T[:, :-1])
            durations[p.name] = T
    start = None
    if problem.periodic:
        keep = _kept(problem)
        start = nlp.variable("periodic.start", len(keep), stages,
                             np.asarray(problem.x_lb)[keep, None],
                             np.asarray(problem.x_ub)[keep, None], stage=0)
        nlp.constrain("periodic.carried", start[:, 1:] - start[:, :-1])
    return durations, start


def _variables(problem: Problem, nlp: NLP, collocated: int, carried: bool = False):
    """Per phase (X, U, Z, T, Xc) and the NLP parameters; the boundary constraints, time
    weight and terminal cost. In carried form a free phase's T is its row of durations (one
    column per stage), and the copy of the first state is returned too."""
    lb, ub = np.asarray(problem.x_lb)[:, None], np.asarray(problem.x_ub)[:, None]
    P = ca.vertcat(*[nlp.parameter(q.name, q.value) for q in problem.parameters]) \
        if problem.parameters else ca.MX(0, 1)
    durations, start = _carried(problem, nlp) if carried else ({}, None)
    out, stage = [], 0
    for p in problem.phases:
        N = p.intervals
        X = nlp.variable(f"{p.name}.x", problem.nx, N + 1, lb, ub, stage=stage)
        U = nlp.variable(f"{p.name}.u", problem.nu, N, np.asarray(p.u_lb)[:, None],
                         np.asarray(p.u_ub)[:, None], stage=stage)
        if p.name in durations:
            T = durations[p.name]
        elif p.free:
            T = nlp.variable(f"{p.name}.T", 1, 1, p.duration_bounds[0], p.duration_bounds[1],
                             p.duration)
        else:
            T = p.duration
        # an interval's collocation states are its stage's controls (planner.ocp.stagewise)
        Xc = nlp.variable(f"{p.name}.xc", problem.nx, N * collocated, lb, ub, stage=stage,
                          per_stage=collocated) if collocated else None
        Z = ca.MX(0, N)
        if p.nz:
            bounds = [np.concatenate([np.broadcast_to(getattr(a, k), a.size) for a in
                                      p.algebraic])[:, None] for k in ("lb", "ub", "guess")]
            Z = nlp.variable(f"{p.name}.z", p.nz, N, *bounds, stage=stage)
        out.append((p, X, U, Z, T, Xc))
        stage += N + 1

    def total(column: int):  # the total duration, read at the first or the last stage
        return sum((T[:, column] if isinstance(T, ca.MX) and T.shape[1] > 1 else T
                    for *_, T, _ in out), 0)

    if problem.time_weight:
        nlp.minimize(problem.time_weight * total(0))
    x_first, x_last = out[0][1][:, 0], out[-1][1][:, -1]
    for c in problem.initial:
        nlp.constrain(c.name, call(c.fn, x=x_first, T=total(0), p=P), c.lb, c.ub)
    for c in problem.final:
        nlp.constrain(c.name, call(c.fn, x=x_last, T=total(-1), p=P), c.lb, c.ub)
    if problem.terminal_cost is not None:
        nlp.minimize(call(problem.terminal_cost, x=x_last, T=total(-1), p=P))
    if start is not None:
        nlp.constrain("periodic.start", start[:, 0] - x_first[_kept(problem)])
    return out, P, start


def _inputs(U, Z, P, N: int):
    """v = [u; z; p] per interval (nu + nz + np × N)."""
    return ca.vertcat(U, Z, ca.repmat(P, 1, N))


def _ends(problem: Problem, nlp: NLP, phases: list, P, start=None, ends=None) -> None:
    """Guards and end constraints (at the phase's last state, under its last interval's
    inputs; given ``ends``, at that interval's own end state, as ``_path``), jumps between
    phases, periodicity (onto the carried copy of the first state, when there is one)."""
    previous = None
    for p, X, U, Z, *_ in phases:
        if previous is not None:
            nlp.constrain(f"{previous[0]}.jump", previous[1] - X[:, 0])
        x_end = X[:, -1]
        at = x_end if ends is None else ends[p.name]
        if p.guard is not None:
            nlp.constrain(f"{p.name}.guard", call(p.guard, x=at, u=U[:, -1], z=Z[:, -1],
                                                  p=P))
        for c in p.end:
            nlp.constrain(f"{p.name}.{c.name}", call(c.fn, x=at, u=U[:, -1], z=Z[:, -1], p=P),
                          c.lb, c.ub)
        previous = (p.name, p.jump(x_end) if p.jump is not None else x_end)
    if problem.periodic:
        keep = _kept(problem)
        first = phases[0][1][keep, 0] if start is None else start[:, -1]
        nlp.constrain("periodicity", previous[1][keep] - first)


def _path(problem: Problem, nlp: NLP, p: Phase, X, V, mapped: Mapping, ends=None) -> None:
    """Each path constraint at the nodes its ``nodes`` names. A constraint at an interval's
    end takes the state there under that interval's inputs: the next node, or, given
    ``ends``, the interval's own end state (its integrator's, its polynomial's), the same at a
    solution and a row of that interval's stage alone (the carried form)."""
    N = p.intervals
    for c in p.path:
        fn = with_inputs(c.fn, p, problem, c.name)
        lb, ub = np.asarray(c.lb)[:, None], np.asarray(c.ub)[:, None]
        k = c.first_node
        if c.nodes in ("start", "both"):
            nlp.constrain(f"{p.name}.{c.name}", mapped(fn, N - k)(X[:, k:N], V[:, k:]), lb, ub)
        if c.nodes in ("end", "both"):
            name = f"{p.name}.{c.name}" + ("_end" if c.nodes == "both" else "")
            nlp.constrain(name, mapped(fn, N)(X[:, 1:] if ends is None else ends, V), lb, ub)


def _path_inside(problem: Problem, nlp: NLP, p: Phase, Xc, Vc, tau, mapped: Mapping) -> None:
    """Each path constraint held at a node's start of an interval (``nodes`` "start" or
    "both") again at the collocation points strictly inside the interval, under its inputs:
    ``<phase>.<name>.inside``. A point that is a node (Radau's last, τ = 1, the next node
    through continuity) is left out, where the constraint would repeat a node's. A constraint
    held from the phase's second node on (``first_node`` 1: a foot just lifted) holds inside
    the first interval too: the foot leaves the ground at the node and is above it after.
    A constraint of the inputs alone (constant over the interval) is held once already."""
    d, N = len(tau), p.intervals
    inside = [j for j in range(d) if tau[j] < 1.0 - 1e-12]
    for c in p.path:
        if c.nodes == "end":  # an interval's end under its inputs: a step's gap, not a path
            continue
        if "x" not in c.fn.name_in() or not any(c.fn.which_depends("x", c.fn.name_out(), 1,
                                                                    True)):
            continue
        cols = [k * d + j for k in range(max(c.first_node - 1, 0), N) for j in inside]
        fn = with_inputs(c.fn, p, problem, c.name)
        lb, ub = np.asarray(c.lb)[:, None], np.asarray(c.ub)[:, None]
        if cols:
            nlp.constrain(f"{p.name}.{c.name}.inside",
                          mapped(fn, len(cols))(Xc[:, cols], Vc[:, cols]), lb, ub)


def multiple_shooting(problem: Problem, method: Method = "rkmk4", n_sub: int = 1,
                      kappa: float = 10.0, mapped: Mapping = Mapping(),
                      calls: bool = False, carried: bool = False) -> Transcription:
    """Direct multiple shooting with the integrator ``method`` and ``n_sub`` sub-steps (its
    step calling the ODE at each stage with ``calls``, ``planner.integrators.integrator``);
    in carried form with ``carried``."""
    nlp = NLP()
    phases, P, start = _variables(problem, nlp, 0, carried)
    stage, ends = 0, {}
    for p, X, U, Z, T, _ in phases:
        N = p.intervals
        V = _inputs(U, Z, P, N)
        step = integrator(method, with_inputs(p.ode, p, problem, "xdot"), problem.state_layout,
                          n_sub, kappa, with_inputs(p.running_cost, p, problem, "l"), calls)
        # carried: interval k's length from its own stage's copy of the duration
        h = T[:, stage:stage + N] / N if isinstance(T, ca.MX) and T.shape[1] > 1 else T / N
        stage += N + 1
        Xf, Q = mapped(step, N)(X[:, :N], V, h)
        _path(problem, nlp, p, X, V, mapped, Xf if carried else None)
        ends[p.name] = Xf[:, -1]
        nlp.constrain(f"{p.name}.dyn_gap", Xf - X[:, 1:])
        nlp.minimize(ca.sum2(Q))
    _ends(problem, nlp, phases, P, start, ends if carried else None)
    return Transcription(problem, f"multiple_shooting/{method}", nlp, integrator=method,
                         substeps=n_sub, calls=calls, carried=carried)


def collocation(problem: Problem, degree: int = 3, scheme: Scheme = "legendre",
                mapped: Mapping = Mapping(), implicit: bool = False,
                lifted: bool = False, path_inside: bool = True,
                carried: bool = False) -> Transcription:
    """Direct collocation of ``degree`` at Legendre or Radau points. With ``implicit`` the
    accelerations at the collocation points are variables (``<phase>.ac``), the states' rates
    there (kinematics(x), a), and each phase's inverse-dynamics residual vanishes at every
    collocation point (``<phase>.inverse_dynamics``; ``Phase.implicit``); with ``lifted`` too,
    in its lifted form, the recursion's link quantities variables as well (``<phase>.wc``;
    ``Lifted``). With ``path_inside`` the path constraints hold at the collocation points
    inside each interval as well as at its nodes (``_path_inside``); in carried form with
    ``carried`` (an interval's collocation variables its stage's controls)."""
    if scheme not in ("legendre", "radau"):
        raise ValueError(f"unknown collocation scheme {scheme!r}")
    if implicit:
        lacking = [p.name for p in problem.phases if p.implicit is None]
        if lacking:
            raise ConfigError(f"transcription.dynamics: phase {lacking[0]!r} of "
                              f"{problem.name} has no inverse-dynamics form; use explicit")
    if lifted:
        lacking = [p.name for p in problem.phases if p.implicit.lifted is None]
        if lacking:
            raise ConfigError(f"transcription.dynamics: phase {lacking[0]!r} of "
                              f"{problem.name} has no lifted inverse-dynamics form; use "
                              "implicit")
    nlp = NLP()
    d = degree
    phases, P, start = _variables(problem, nlp, d, carried)
    tau = ca.collocation_points(d, scheme)
    C, D, B = (np.asarray(m) for m in ca.collocation_coeff(tau))
    stage, ends = 0, {}
    for p, X, U, Z, T, Xc in phases:
        N = p.intervals
        # carried: interval k's length from its own stage's copy of the duration
        h = T[:, stage:stage + N] / N if isinstance(T, ca.MX) and T.shape[1] > 1 else \
            ca.repmat(T / N, 1, N)
        stage += N + 1
        V = _inputs(U, Z, P, N)
        Zs = [ca.horzcat(X[:, k], Xc[:, k * d:(k + 1) * d]) for k in range(N)]
        finals = ca.horzcat(*[Zk @ D for Zk in Zs])  # each interval's polynomial at its end
        _path(problem, nlp, p, X, V, mapped, finals if carried else None)
        ends[p.name] = finals[:, -1]
        Vc = ca.repmat(V, d, 1).reshape((V.shape[0], N * d))  # v_k at each of its d points
        if path_inside:
            _path_inside(problem, nlp, p, Xc, Vc, np.asarray(tau), mapped)
        if implicit:
            na = p.implicit.na
            first = nlp.stages[f"{p.name}.x"][0]
            Ac = nlp.variable(f"{p.name}.ac", na, N * d, -np.inf, np.inf, stage=first,
                              per_stage=d)
            F = ca.vertcat(mapped(p.implicit.kinematics, N * d)(Xc), Ac)
            if lifted:
                lf = p.implicit.lifted
                Wc = nlp.variable(f"{p.name}.wc", lf.nw, N * d, -np.inf, np.inf,
                                  stage=first, per_stage=d)
                residual = mapped(with_inputs(lf.residual, p, problem, "r", na, lf.nw),
                                  N * d)(Xc, Ac, Wc, Vc)
            else:
                residual = mapped(with_inputs(p.implicit.residual, p, problem, "r", na),
                                  N * d)(Xc, Ac, Vc)
            nlp.constrain(f"{p.name}.inverse_dynamics", residual)
        else:
            F = mapped(with_inputs(p.ode, p, problem, "xdot"), N * d)(Xc, Vc)
        L = mapped(with_inputs(p.running_cost, p, problem, "l"), N * d)(Xc, Vc)
        defects = [ca.vec(Zk @ C - h[:, k] * F[:, k * d:(k + 1) * d]) for k, Zk in enumerate(Zs)]
        nlp.constrain(f"{p.name}.collocation", ca.horzcat(*defects))
        nlp.constrain(f"{p.name}.continuity", finals - X[:, 1:])
        if carried:  # each interval's quadrature times its own copy of the duration
            nlp.minimize(ca.sum2(h * (ca.DM(B).T @ ca.reshape(L, d, N))))
        else:  # one sum, as before the carried form: IPOPT's path is sensitive to its order
            nlp.minimize(h[:, 0] * (L @ ca.repmat(ca.DM(B), N, 1)))
    _ends(problem, nlp, phases, P, start, ends if carried else None)
    label = f"collocation/{scheme}{d}" + ("/lifted" if lifted else
                                          "/implicit" if implicit else "")
    return Transcription(problem, label, nlp, d, scheme, implicit=implicit, lifted=lifted,
                         carried=carried)
