"""Approximate robust periodic OCPs (thesis chapter 7): the periodic covariance of a hybrid
orbit under white noise, inside the NLP, and chance constraints backed off by it.

Disturbed dynamics ẋ = f(x, u, w), w white noise of intensity W (the generalized forces the
twin's ``force_noise`` injects: per step N(0, W/Δt)). To first order the state's covariance
obeys Ṗ = A P + P Aᵀ + B W Bᵀ, A = ∂f/∂x, B = ∂f/∂w; over a shooting interval

    P_{k+1} = A_k P_k A_kᵀ + V_k,   V_k = h/2 (A_k Q_k A_kᵀ + Q_{k+1}),   Q = B W Bᵀ,

with A_k the interval map's sensitivity and V_k the trapezoidal rule for ∫ Φ Q Φᵀ. Through a
jump at a guard, P⁺ = S P⁻ Sᵀ with S = DΔ (I − f⁻ ∇gᵀ / (∇gᵀ f⁻)), the map onto the event
surface (``periodic.saltation``); its trivial multiplier is 0, so the time direction
needs no projecting out. Coordinates in ``periodic_skip`` (cyclic, e.g. a horizontal position,
multiplier 1) are left out of the covariance.

The covariance just before the last jump is a decision variable P⁻ = s L Lᵀ, L lower
triangular with its diagonal ≥ ``min_cholesky`` > 0 and s = max(W) its unit, and the cycle
must return to it. The covariance at every other node is lifted into the NLP too (its lower
triangle in the unit s, a variable ``cov.<phase>`` per phase), and so is each interval's
sensitivity A_k (``cov.<phase>.A``), each an equality constraint: every constraint then
couples one interval's states, controls, sensitivity and covariances only, so the Lagrangian
Hessian stays banded as multiple shooting's is, instead of the dense one of a covariance
written as a function of the whole trajectory; and the costly second derivatives of A_k are
taken in its own few inputs (x_k, u_k, h), not in the covariances' too, which enter the
recursion bilinearly. The same solutions, found in a fraction of the time (the robust
presets' solves: docs/benchmarks.md).
A positive definite periodic solution with V ≻ 0 exists only if the
monodromy's spectral radius is below 1 (Lyapunov), so requiring one makes the orbit stable
open loop.

A chance constraint P(h(x, u) ≥ 0) ≥ p at a node becomes h(x̄, ū) − γ √(∇hᵀ P ∇h + ε) ≥ 0,
γ = Φ⁻¹(p). The controls are open loop, so bounds on them need no back-off.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from statistics import NormalDist

import casadi as ca
import numpy as np

from planner.errors import ConfigError
from planner.ocp.periodic import interval_sensitivity, periodic_covariance, saltation

EPS = 1e-12  # under the square root of a variance: keeps its gradient finite at zero
# A lifted node covariance is positive semidefinite only where its recursion holds: an iterate
# away from it can give a negative variance, whose square root would be NaN (IPOPT would cut
# the step); it is read as zero instead.


@dataclass(frozen=True)
class ChanceConstraint:
    """h(x, u) ≥ 0 with probability ``confidence`` at the given nodes of a phase."""

    name: str
    phase: str
    fn: ca.Function  # (x, u) -> h, scalar
    nodes: tuple[int, ...]


@dataclass(frozen=True)
class Robust:
    noisy_ode: dict  # phase name -> (x, u, w) -> ẋ
    intensity: np.ndarray  # W, one per noise input (its power spectral density)
    confidence: float  # p of every chance constraint
    chance: tuple[ChanceConstraint, ...] = ()
    covariance_weight: float = 0.0  # penalty on trace(P⁻) in the objective
    min_cholesky: float = 1e-7

    @property
    def scale(self) -> float:
        """The covariance's unit in the NLP (P⁻ = scale · L Lᵀ)."""
        return float(np.max(self.intensity))

    @property
    def gamma(self) -> float:
        return NormalDist().inv_cdf(self.confidence)


@dataclass
class Covariance:
    """The covariance blocks added to a transcription and how to read them back."""

    pre_jump: ca.Function  # w -> P⁻ (the decision variable)
    lifted: Callable  # w -> {variable name: its value} of the node covariances that w implies
    keep: list[int]
    names: list[str]  # chance constraint of each margin row

    def fill_guess(self, nlp) -> None:
        """Set the lifted node covariances' guesses to what the guesses of the trajectory
        and of ``cov.L`` imply (the recursion run forward), so that the lifting starts
        feasible."""
        for name, value in self.lifted(nlp.x0).items():
            nlp.set_guess(name, value)


def _tril(L, n: int):
    return ca.vertcat(*[L[i, j] for i in range(n) for j in range(i + 1)])


def _untril(v, n: int):
    """The symmetric matrix whose lower triangle (row by row) is ``v``."""
    rows = [[None] * n for _ in range(n)]
    r = 0
    for i in range(n):
        for j in range(i + 1):
            rows[i][j] = rows[j][i] = v[r]
            r += 1
    return ca.vertcat(*[ca.horzcat(*row) for row in rows])


def _propagation(problem, Q, n: int, scale: float) -> ca.Function:
    """(vec A_k, x_k, u_k, x_{k+1}, h, p_k) → p_{k+1}: one interval's covariance recursion on
    the lower triangles p = tril(P)/s, given the interval's sensitivity."""
    x0, x1 = ca.SX.sym("x0", problem.nx), ca.SX.sym("x1", problem.nx)
    u, h = ca.SX.sym("u", problem.nu), ca.SX.sym("h")
    a, p = ca.SX.sym("a", n * n), ca.SX.sym("p", n * (n + 1) // 2)
    Ak = ca.reshape(a, n, n)
    V = h / 2 * (Ak @ Q(x0, u) @ Ak.T + Q(x1, u))
    P1 = Ak @ (scale * _untril(p, n)) @ Ak.T + V
    return ca.Function("cov_step", [a, x0, u, x1, h, p], [_tril(P1, n) / scale])


def _phases(tr, robust: Robust, n_sub: int, values=None) -> tuple[list, list[int]]:
    """Per phase (phase, X, U, T, A, Q, S): the trajectory (the NLP's symbols, or the numbers
    of a solution ``values``) and the Functions giving each interval's sensitivity A, noise Q
    and the phase end's saltation S, all on the kept coordinates."""
    problem, nlp = tr.problem, tr.nlp
    nx = problem.nx
    keep = [k for k in range(nx) if k not in set(problem.periodic_skip)]
    W = np.diag(np.asarray(robust.intensity, dtype=float))
    x, u, h = ca.SX.sym("x", nx), ca.SX.sym("u", problem.nu), ca.SX.sym("h")
    out = []
    for p in problem.phases:
        if p.name not in robust.noisy_ode:
            raise ConfigError(f"robust: no noise model for phase {p.name!r}")
        if p.nz or problem.n_params:
            raise ConfigError(f"robust: phase {p.name!r} has algebraic variables or the "
                              "problem parameters; the covariance follows states and controls")
        fw = robust.noisy_ode[p.name]
        ws = ca.SX.sym("w", fw.size1_in(2))
        if ws.shape[0] != len(W):
            raise ConfigError(f"robust: the noise of phase {p.name!r} has {ws.shape[0]} inputs, "
                              f"the intensity {len(W)} values")
        B = ca.substitute(ca.jacobian(fw(x, u, ws), ws), ws, ca.SX.zeros(ws.shape[0]))
        Q = ca.Function("Q", [x, u], [(B @ W @ B.T)[keep, keep]])
        A_full = interval_sensitivity(problem, p, "rk4", n_sub)
        A = ca.Function("A", [x, u, h], [A_full(x, u, h)[keep, keep]])
        S = ca.Function("S", [x, u], [saltation(p, x, u)[keep, keep]])
        if values is None:
            X, U = (_symbol(nlp, f"{p.name}.{v}") for v in ("x", "u"))
            # a carried duration's first copy (the carried form keeps them equal)
            T = _symbol(nlp, f"{p.name}.T")[:, 0] if p.free else p.duration
        else:
            X, U = (ca.DM(nlp.value(f"{p.name}.{v}", values)) for v in ("x", "u"))
            T = tr.duration(p, values)
        out.append((p, X, U, T, A, Q, S))
    return out, keep


def _cycle(phases: list, P_minus):
    """The covariance at every node of one cycle started from P⁻ before the last jump, and
    the covariance it returns to."""
    _, X_last, U_last, *_, S_last = phases[-1]
    S0 = S_last(X_last[:, -1], U_last[:, -1])
    P = S0 @ P_minus @ S0.T
    nodes = {}
    for i, (p, X, U, T, A, Q, S) in enumerate(phases):
        hk = T / p.intervals
        Ps = [P]
        for k in range(p.intervals):
            Ak = A(X[:, k], U[:, k], hk)
            Vk = hk / 2 * (Ak @ Q(X[:, k], U[:, k]) @ Ak.T + Q(X[:, k + 1], U[:, k]))
            P = Ak @ P @ Ak.T + Vk
            P = (P + P.T) / 2
            Ps.append(P)
        nodes[p.name] = Ps
        if i < len(phases) - 1:
            Sk = S(X[:, -1], U[:, -1])
            P = Sk @ P @ Sk.T
    return nodes, P


def _check(tr, robust: Robust) -> None:
    if not tr.method.startswith("multiple_shooting"):
        raise ConfigError("the robust OCP needs multiple shooting (the covariance follows the "
                          "shooting intervals' sensitivities)")
    if not tr.problem.periodic:
        raise ConfigError("the robust OCP needs a periodic problem")
    if not 0.5 < robust.confidence < 1.0:
        raise ConfigError(f"confidence: need 0.5 < p < 1, got {robust.confidence}")


def add_covariance(tr, robust: Robust, n_sub: int) -> Covariance:
    """Add the periodic covariance and the backed-off chance constraints to a multiple-shooting
    transcription of a periodic hybrid problem."""
    _check(tr, robust)
    nlp = tr.nlp
    phases, keep = _phases(tr, robust, n_sub)
    n = len(keep)
    # P⁻ = s L Lᵀ before the last phase's jump, s = max(W) so that L is of order one
    n_tril = n * (n + 1) // 2
    diag = {i * (i + 1) // 2 + i for i in range(n)}
    lb = np.array([robust.min_cholesky if r in diag else -np.inf for r in range(n_tril)])
    guess = np.array([1.0 if r in diag else 0.0 for r in range(n_tril)])
    ltri = nlp.variable("cov.L", n_tril, 1, lb, np.inf, guess)
    L = ca.MX.zeros(n, n)
    r = 0
    for i in range(n):
        for j in range(i + 1):
            L[i, j] = ltri[r]
            r += 1
    P_minus = robust.scale * (L @ L.T)
    node_P, names_lifted = {}, []
    _, X_last, U_last, *_, S_last = phases[-1]
    S0 = S_last(X_last[:, -1], U_last[:, -1])
    P = S0 @ P_minus @ S0.T
    for i, (p, X, U, T, A, Q, S) in enumerate(phases):
        N, name = p.intervals, f"cov.{p.name}"
        lifted, sens = nlp.variable(name, n_tril, N), nlp.variable(f"{name}.A", n * n, N)
        names_lifted.append(name)
        x, u, h = (ca.SX.sym(v, A.size1_in(i)) for i, v in enumerate("xuh"))
        A_vec = ca.Function("A_vec", [x, u, h], [ca.vec(A(x, u, h))]).map(N)
        hs = ca.repmat(T / N, 1, N)
        nlp.constrain(f"{name}.A.sensitivity", sens - A_vec(X[:, :-1], U, hs))
        step = _propagation(tr.problem, Q, n, robust.scale).map(N)
        before = ca.horzcat(_tril(P, n) / robust.scale, lifted[:, :-1])
        nlp.constrain(f"{name}.propagation",
                      lifted - step(sens, X[:, :-1], U, X[:, 1:], hs, before))
        node_P[p.name] = [P] + [robust.scale * _untril(lifted[:, k], n) for k in range(N)]
        P = node_P[p.name][-1]
        if i < len(phases) - 1:
            Sk = S(X[:, -1], U[:, -1])
            P = Sk @ P @ Sk.T
    nlp.constrain("cov.periodicity", _tril(P - P_minus, n) / robust.scale)
    if robust.covariance_weight:
        nlp.minimize(robust.covariance_weight * ca.trace(P_minus))
    names = []
    for c, value, sigma in _chance_terms(tr, robust, phases, keep, node_P):
        nlp.constrain(f"{c.phase}.{c.name}.backoff",
                      ca.horzcat(*[v - robust.gamma * s for v, s in zip(value, sigma,
                                                                           strict=True)]),
                      0.0, np.inf)
        names += [f"{c.name}[{k}]" for k in c.nodes]
    pre_jump = ca.Function("P_minus", [nlp.x], [P_minus])

    def lifted_values(w) -> dict:
        values, _ = _phases(tr, robust, n_sub, values=np.asarray(w, dtype=float))
        nodes, _ = _cycle(values, ca.DM(pre_jump(w)))
        out = {}
        for name, (p, X, U, T, A, *_) in zip(names_lifted, values, strict=True):
            out[name] = np.hstack([np.array(_tril(P, n)) for P in nodes[p.name][1:]]) \
                / robust.scale
            out[f"{name}.A"] = np.hstack([np.array(ca.vec(A(X[:, k], U[:, k], T / p.intervals)))
                                          for k in range(p.intervals)])
        return out

    return Covariance(pre_jump=pre_jump, lifted=lifted_values, keep=keep, names=names)


def _chance_terms(tr, robust: Robust, phases: list, keep: list[int], node_P: dict):
    """Per chance constraint: its values and standard deviations at its nodes."""
    x, u = ca.SX.sym("x", tr.problem.nx), ca.SX.sym("u", tr.problem.nu)
    for c in robust.chance:
        _, X, U, *_ = next(q for q in phases if q[0].name == c.phase)
        dh = ca.Function("dh", [x, u], [ca.jacobian(c.fn(x, u), x)[:, keep]])
        values, sigmas = [], []
        for k in c.nodes:
            uk = U[:, min(k, U.shape[1] - 1)]
            g = dh(X[:, k], uk)
            sigmas.append(ca.sqrt(ca.fmax(g @ node_P[c.phase][k] @ g.T, 0) + EPS))
            values.append(c.fn(X[:, k], uk))
        yield c, values, sigmas


def covariance_of(tr, w, robust: Robust, n_sub: int) -> dict:
    """At a solution ``w`` (of any periodic multiple-shooting transcription, robust or not):
    the cycle's monodromy Ψ from just before the last jump, the noise V one cycle adds, the
    periodic covariance P⁻ = Ψ P⁻ Ψᵀ + V at the jump's nominal time (None if the orbit is
    unstable), the covariance of the state at the event itself (on the guard) and just after
    the jump, and each chance constraint's value, standard deviation and back-off
    margin γσ at its nodes."""
    _check(tr, robust)
    phases, keep = _phases(tr, robust, n_sub, values=np.asarray(w, dtype=float))
    n = len(keep)
    _, P_end = _cycle(phases, ca.DM.zeros(n, n))
    V = np.array(P_end)
    Psi = _monodromy(phases)
    P = periodic_covariance(Psi, V)
    out = {"monodromy": Psi, "noise_per_cycle": V, "P_minus": P, "P_plus": None,
           "P_event": None, "keep": keep, "chance": {}}
    if P is None:
        return out
    p_last, X_last, U_last, *_, S_last = phases[-1]
    x_end, u_end = X_last[:, -1], U_last[:, -1]
    S0 = np.array(S_last(x_end, u_end))
    out["P_plus"] = S0 @ P @ S0.T
    # at the event itself: P⁻ carried along the flow onto the guard, Π = I − f⁻ ∇gᵀ / (∇gᵀ f⁻)
    Pi = saltation(replace(p_last, jump=None), np.asarray(x_end).ravel(),
                   np.asarray(u_end).ravel())[np.ix_(keep, keep)]
    out["P_event"] = Pi @ P @ Pi.T
    node_P, _ = _cycle(phases, ca.DM(P))
    for c, value, sigma in _chance_terms(tr, robust, phases, keep, node_P):
        out["chance"][c.name] = {
            "nodes": list(c.nodes), "value": [float(v) for v in value],
            "sigma": [float(s) for s in sigma],
            "margin": [float(robust.gamma * s) for s in sigma]}
    return out


def _monodromy(phases: list) -> np.ndarray:
    """∂x⁻'/∂x⁻ over one cycle from just before the last jump, at numeric trajectories."""
    _, X_last, U_last, *_, S_last = phases[-1]
    Psi = np.array(S_last(X_last[:, -1], U_last[:, -1]))
    for i, (p, X, U, T, A, _Q, S) in enumerate(phases):
        hk = T / p.intervals
        for k in range(p.intervals):
            Psi = np.array(A(X[:, k], U[:, k], hk)) @ Psi
        if i < len(phases) - 1:
            Psi = np.array(S(X[:, -1], U[:, -1])) @ Psi
    return Psi


def _symbol(nlp, name: str) -> ca.MX:
    for n, v, *_ in nlp.variables:
        if n == name:
            return v
    raise KeyError(name)
