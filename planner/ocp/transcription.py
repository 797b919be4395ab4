"""Transcriptions of a ``Problem`` into an ``NLP``: direct multiple shooting and collocation.

Multiple shooting: the states at the N+1 nodes and the N controls are variables; the gaps
``dyn_gap[k] = step(x_k, u_k, h) − x_{k+1}`` vanish, with ``step`` any integrator of
``planner.integrators`` (which also integrates the running cost). Collocation: per interval a
polynomial of degree d through x_k and d collocation states (Legendre or Radau points) meets the
ODE at the collocation points (``collocation[k]``) and joins x_{k+1} (``continuity[k]``); the
running cost uses the scheme's quadrature. Gauss–Legendre collocation preserves quadratic
invariants such as qᵀq and RᵀR exactly (it is a symplectic Runge–Kutta method); Radau does not.
With ``free_time`` the horizon T is a variable and every interval has length T/N.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

from planner.integrators import Method, integrator
from planner.ocp.nlp import NLP
from planner.ocp.problem import Problem

Scheme = Literal["legendre", "radau"]


@dataclass
class Transcription:
    """An NLP built from a problem, and the maps between its variables and trajectories."""

    problem: Problem
    method: str
    nlp: NLP
    T: ca.MX | float
    degree: int = 0  # collocation only
    scheme: str = ""

    def unpack(self, w) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """(t, X (N+1 × nx), U (N × nu), T) from a stacked solution ``w``."""
        w = np.asarray(w, dtype=float).ravel()
        X = self.nlp.value("x", w).T
        U = self.nlp.value("u", w).T
        T = float(self.nlp.value("T", w)[0, 0]) if self.problem.free_time else \
            float(self.problem.horizon)
        return np.linspace(0.0, T, self.problem.intervals + 1), X, U, T

    def set_guess(self, X: np.ndarray, U: np.ndarray, T: float | None = None) -> None:
        """Initial guess from node states X (N+1 × nx) and controls U (N × nu)."""
        X = np.asarray(X, dtype=float)
        U = np.asarray(U, dtype=float)
        self.nlp.set_guess("x", X.T)
        self.nlp.set_guess("u", U.T)
        if self.degree:
            tau = np.asarray(ca.collocation_points(self.degree, self.scheme))
            Xc = np.concatenate([X[k] + np.outer(tau, X[k + 1] - X[k])
                                 for k in range(self.problem.intervals)])
            self.nlp.set_guess("xc", Xc.T)
        if self.problem.free_time and T is not None:
            self.nlp.set_guess("T", T)


def _common(problem: Problem, nlp: NLP):
    N = problem.intervals
    X = nlp.variable("x", problem.nx, N + 1, np.asarray(problem.x_lb)[:, None],
                     np.asarray(problem.x_ub)[:, None])
    U = nlp.variable("u", problem.nu, N, np.asarray(problem.u_lb)[:, None],
                     np.asarray(problem.u_ub)[:, None])
    if problem.free_time:
        T = nlp.variable("T", 1, 1, problem.time_bounds[0], problem.time_bounds[1],
                         problem.horizon)
        nlp.minimize(problem.time_weight * T)
    else:
        T = problem.horizon
    for c in problem.initial:
        nlp.constrain(c.name, c.fn(X[:, 0], T), c.lb, c.ub)
    for c in problem.final:
        nlp.constrain(c.name, c.fn(X[:, N], T), c.lb, c.ub)
    for c in problem.path:
        values = c.fn.map(N)(X[:, :N], U)
        nlp.constrain(c.name, values, np.asarray(c.lb)[:, None], np.asarray(c.ub)[:, None])
    if problem.terminal_cost is not None:
        nlp.minimize(problem.terminal_cost(X[:, N], T))
    return X, U, T


def multiple_shooting(problem: Problem, method: Method = "rkmk4", n_sub: int = 1,
                      kappa: float = 10.0) -> Transcription:
    """Direct multiple shooting with the integrator ``method`` and ``n_sub`` sub-steps."""
    nlp = NLP()
    X, U, T = _common(problem, nlp)
    N = problem.intervals
    step = integrator(method, problem.ode, problem.layout, n_sub, kappa, problem.running_cost)
    Xf, Q = step.map(N)(X[:, :N], U, T / N)
    nlp.constrain("dyn_gap", Xf - X[:, 1:])
    nlp.minimize(ca.sum2(Q))
    return Transcription(problem, f"multiple_shooting/{method}", nlp, T)


def collocation(problem: Problem, degree: int = 3, scheme: Scheme = "legendre") -> Transcription:
    """Direct collocation of ``degree`` at Legendre or Radau points."""
    if scheme not in ("legendre", "radau"):
        raise ValueError(f"unknown collocation scheme {scheme!r}")
    nlp = NLP()
    X, U, T = _common(problem, nlp)
    N, d = problem.intervals, degree
    Xc = nlp.variable("xc", problem.nx, N * d, np.asarray(problem.x_lb)[:, None],
                      np.asarray(problem.x_ub)[:, None])
    tau = ca.collocation_points(d, scheme)
    C, D, B = (np.asarray(m) for m in ca.collocation_coeff(tau))
    h = T / N
    Uc = ca.repmat(U, d, 1).reshape((problem.nu, N * d))  # u_k at each of its d points
    F = problem.ode.map(N * d)(Xc, Uc)
    L = problem.running_cost.map(N * d)(Xc, Uc)
    defects, ends = [], []
    for k in range(N):
        Z = ca.horzcat(X[:, k], Xc[:, k * d:(k + 1) * d])
        defects.append(Z @ C - h * F[:, k * d:(k + 1) * d])
        ends.append(Z @ D)
    nlp.constrain("collocation", ca.horzcat(*[ca.vec(e) for e in defects]))
    nlp.constrain("continuity", ca.horzcat(*ends) - X[:, 1:])
    nlp.minimize(h * (L @ ca.repmat(ca.DM(B), N, 1)))
    return Transcription(problem, f"collocation/{scheme}{d}", nlp, T, d, scheme)
