"""Hybrid OCPs: phases with their own dynamics, joined by jump maps at guards, with free phase
durations and optional periodicity — the shape of every walker (thesis chapters 5–7).

A phase has dynamics ẋ = f(x, u), N intervals of equal length T_p / N with piecewise-constant
controls, a duration T_p (a decision variable within bounds), a guard g(x) that must vanish at
its end, and a jump x⁺ = Δ(x⁻) (impact and relabelling) into the next phase. A periodic problem
closes the cycle: the state after the last jump equals the first state, except for the
coordinates listed in ``periodic_skip`` (a horizontal translation, say). Transcription is direct
multiple shooting with any integrator of ``planner.integrators``, or direct collocation, per
phase; constraint blocks are named ``<phase>.dyn_gap[k]`` (or ``<phase>.collocation[k]`` and
``<phase>.continuity[k]``), ``<phase>.guard``, ``<phase>.jump``, ``periodicity``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from planner.integrators import Method, StateLayout, integrator
from planner.ocp.nlp import NLP
from planner.ocp.problem import Constraint


@dataclass(frozen=True)
class Phase:
    name: str
    ode: ca.Function  # (x, u) -> ẋ
    intervals: int
    duration_bounds: tuple[float, float]
    duration_guess: float
    running_cost: ca.Function  # (x, u) -> l
    u_lb: np.ndarray
    u_ub: np.ndarray
    guard: ca.Function | None = None  # x -> g, zero at the phase's end
    jump: ca.Function | None = None  # x⁻ -> x⁺ at the phase's end (identity if None)
    path: tuple[Constraint, ...] = ()  # (x, u) -> h within bounds at every node
    contacts: tuple[str, ...] = ()


@dataclass(frozen=True)
class HybridProblem:
    name: str
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    phases: tuple[Phase, ...]
    x_lb: np.ndarray
    x_ub: np.ndarray
    periodic: bool = True
    periodic_skip: tuple[int, ...] = ()
    initial: tuple[Constraint, ...] = ()  # on the first state, (x, T) -> value
    layout: StateLayout | None = None

    @property
    def nx(self) -> int:
        return len(self.state_names)

    @property
    def nu(self) -> int:
        return len(self.control_names)


@dataclass
class HybridTranscription:
    problem: HybridProblem
    nlp: NLP
    method: str
    degree: int = 0  # collocation only
    scheme: str = ""

    def unpack(self, w) -> list[dict]:
        """Per phase: node times (from the phase's start), states (N+1 × nx), controls
        (N × nu) and duration."""
        out = []
        t0 = 0.0
        for p in self.problem.phases:
            T = float(self.nlp.value(f"{p.name}.T", w)[0, 0])
            X = self.nlp.value(f"{p.name}.x", w).T
            U = self.nlp.value(f"{p.name}.u", w).T
            out.append({"phase": p.name, "t": t0 + np.linspace(0.0, T, p.intervals + 1),
                        "states": X, "controls": U, "duration": T})
            t0 += T
        return out

    def set_guess(self, phase: str, X, U=None, T: float | None = None) -> None:
        X = np.asarray(X, dtype=float)
        self.nlp.set_guess(f"{phase}.x", X.T)
        if self.degree:  # collocation states on the straight lines between the nodes
            tau = np.asarray(ca.collocation_points(self.degree, self.scheme))
            Xc = np.concatenate([X[k] + np.outer(tau, X[k + 1] - X[k])
                                 for k in range(len(X) - 1)])
            self.nlp.set_guess(f"{phase}.xc", Xc.T)
        if U is not None:
            self.nlp.set_guess(f"{phase}.u", np.asarray(U, dtype=float).T)
        if T is not None:
            self.nlp.set_guess(f"{phase}.T", T)


def multiple_shooting(problem: HybridProblem, method: Method = "rk4", n_sub: int = 1,
                      kappa: float = 10.0) -> HybridTranscription:
    """Direct multiple shooting of every phase, joined by guards and jumps."""
    nlp = NLP()
    layout = problem.layout or StateLayout(problem.nx, "quat", ())
    nx = problem.nx
    ends = []
    first = None
    for p in problem.phases:
        N = p.intervals
        X = nlp.variable(f"{p.name}.x", nx, N + 1, np.asarray(problem.x_lb)[:, None],
                         np.asarray(problem.x_ub)[:, None])
        U = nlp.variable(f"{p.name}.u", problem.nu, N, np.asarray(p.u_lb)[:, None],
                         np.asarray(p.u_ub)[:, None])
        T = nlp.variable(f"{p.name}.T", 1, 1, p.duration_bounds[0], p.duration_bounds[1],
                         p.duration_guess)
        if first is None:
            first = (X[:, 0], T)
        step = integrator(method, p.ode, layout, n_sub, kappa, p.running_cost)
        Xf, Q = step.map(N)(X[:, :N], U, T / N)
        nlp.constrain(f"{p.name}.dyn_gap", Xf - X[:, 1:])
        nlp.minimize(ca.sum2(Q))
        for c in p.path:
            nlp.constrain(f"{p.name}.{c.name}", c.fn.map(N)(X[:, :N], U),
                          np.asarray(c.lb)[:, None], np.asarray(c.ub)[:, None])
        x_end = X[:, N]
        if p.guard is not None:
            nlp.constrain(f"{p.name}.guard", p.guard(x_end))
        x_next = p.jump(x_end) if p.jump is not None else x_end
        if ends:
            prev_name, prev_next = ends[-1]
            nlp.constrain(f"{prev_name}.jump", prev_next - X[:, 0])
        ends.append((p.name, x_next))
    for c in problem.initial:
        nlp.constrain(c.name, c.fn(first[0], first[1]), c.lb, c.ub)
    if problem.periodic:
        keep = [k for k in range(nx) if k not in set(problem.periodic_skip)]
        nlp.constrain("periodicity", ends[-1][1][keep] - first[0][keep])
    return HybridTranscription(problem, nlp, f"multiple_shooting/{method}")


def collocation(problem: HybridProblem, degree: int = 3,
                scheme: str = "legendre") -> HybridTranscription:
    """Direct collocation of every phase (``degree`` points per interval, Legendre or Radau),
    joined by guards and jumps as in ``multiple_shooting``."""
    if scheme not in ("legendre", "radau"):
        raise ValueError(f"unknown collocation scheme {scheme!r}")
    nlp = NLP()
    nx, d = problem.nx, degree
    tau = ca.collocation_points(d, scheme)
    C, D, B = (np.asarray(m) for m in ca.collocation_coeff(tau))
    ends, first = [], None
    for p in problem.phases:
        N = p.intervals
        lb, ub = np.asarray(problem.x_lb)[:, None], np.asarray(problem.x_ub)[:, None]
        X = nlp.variable(f"{p.name}.x", nx, N + 1, lb, ub)
        Xc = nlp.variable(f"{p.name}.xc", nx, N * d, lb, ub)
        U = nlp.variable(f"{p.name}.u", problem.nu, N, np.asarray(p.u_lb)[:, None],
                         np.asarray(p.u_ub)[:, None])
        T = nlp.variable(f"{p.name}.T", 1, 1, p.duration_bounds[0], p.duration_bounds[1],
                         p.duration_guess)
        if first is None:
            first = (X[:, 0], T)
        h = T / N
        Uc = ca.repmat(U, d, 1).reshape((problem.nu, N * d))
        F = p.ode.map(N * d)(Xc, Uc)
        L = p.running_cost.map(N * d)(Xc, Uc)
        defects, finals = [], []
        for k in range(N):
            Z = ca.horzcat(X[:, k], Xc[:, k * d:(k + 1) * d])
            defects.append(ca.vec(Z @ C - h * F[:, k * d:(k + 1) * d]))
            finals.append(Z @ D)
        nlp.constrain(f"{p.name}.collocation", ca.horzcat(*defects))
        nlp.constrain(f"{p.name}.continuity", ca.horzcat(*finals) - X[:, 1:])
        nlp.minimize(h * (L @ ca.repmat(ca.DM(B), N, 1)))
        for c in p.path:
            nlp.constrain(f"{p.name}.{c.name}", c.fn.map(N)(X[:, :N], U),
                          np.asarray(c.lb)[:, None], np.asarray(c.ub)[:, None])
        x_end = X[:, N]
        if p.guard is not None:
            nlp.constrain(f"{p.name}.guard", p.guard(x_end))
        x_next = p.jump(x_end) if p.jump is not None else x_end
        if ends:
            nlp.constrain(f"{ends[-1][0]}.jump", ends[-1][1] - X[:, 0])
        ends.append((p.name, x_next))
    for c in problem.initial:
        nlp.constrain(c.name, c.fn(first[0], first[1]), c.lb, c.ub)
    if problem.periodic:
        keep = [k for k in range(nx) if k not in set(problem.periodic_skip)]
        nlp.constrain("periodicity", ends[-1][1][keep] - first[0][keep])
    tr = HybridTranscription(problem, nlp, f"collocation/{scheme}{d}")
    tr.degree, tr.scheme = d, scheme
    return tr


def monodromy(tr: HybridTranscription, w, method: Method = "rk4", n_sub: int = 1) -> np.ndarray:
    """∂x₀'/∂x₀ of one period of a solved periodic problem: each phase's flow sensitivity at
    the solution's controls and durations, the jump's Jacobian and the saltation matrix of its
    guard, I − f⁻ ∇gᵀ / (∇gᵀ f⁻), which makes the time of the event state dependent."""
    problem = tr.problem
    layout = problem.layout or StateLayout(problem.nx, "quat", ())
    nx = problem.nx
    total = np.eye(nx)
    x = ca.SX.sym("x", nx)
    for p, seg in zip(problem.phases, tr.unpack(w), strict=True):
        step = integrator(method, p.ode, layout, n_sub, 10.0, None)
        u = ca.SX.sym("u", problem.nu)
        dstep = ca.Function("dstep", [x, u], [ca.jacobian(step(x, u, seg["duration"] /
                                                                  p.intervals)[0], x)])
        Phi = np.eye(nx)
        for k in range(p.intervals):
            Phi = np.array(dstep(seg["states"][k], seg["controls"][k])) @ Phi
        x_minus = seg["states"][-1]
        S = np.eye(nx)
        if p.guard is not None:
            f_minus = np.array(p.ode(x_minus, seg["controls"][-1])).ravel()
            dg = np.array(ca.Function("dg", [x], [ca.jacobian(p.guard(x), x)])(
                x_minus)).ravel()
            S = S - np.outer(f_minus, dg) / (dg @ f_minus)
        D = np.eye(nx)
        if p.jump is not None:
            D = np.array(ca.Function("dJ", [x], [ca.jacobian(p.jump(x), x)])(x_minus))
        total = D @ S @ Phi @ total
    return total


@dataclass(frozen=True)
class Periodic:
    """What a periodic plan reports (DESIGN.md ``periodic``)."""

    period_s: float
    fixed_point: list[float]
    floquet_multipliers: list[dict] = field(default_factory=list)
    spectral_radius: float = 0.0
