"""Periodic orbits of hybrid problems: the saltation matrix at a guard, the monodromy of a
solved orbit, its Floquet multipliers, the periodic report of a plan, and the periodic
covariance of an orbit under white noise.

Through a jump at a guard the first-order map of a perturbation is DΔ (I − f⁻ ∇gᵀ / (∇gᵀ f⁻)):
the saltation matrix makes the time of the event state dependent. Over one period the product
of the phases' flow sensitivities and these maps is the monodromy Ψ; its eigenvalues are the
Floquet multipliers (a map onto a guard surface has a trivial zero one), and the orbit is stable
open loop when the others lie inside the unit circle. Under white noise the covariance obeys
P = Ψ P Ψᵀ + V at a fixed point of the cycle, V the noise one period adds.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from planner.integrators import Method, integrator
from planner.ocp.problem import Phase, Problem, call, with_inputs


def saltation(phase: Phase, x, u, z=None, p=None):
    """DΔ (I − f⁻ ∇gᵀ / (∇gᵀ f⁻)) at the end state ``x`` of ``phase`` under its last inputs,
    symbolic (SX) or numeric: the first-order map of a perturbation across the phase's guard
    and jump (DΔ alone without a guard, I without either)."""
    nx = x.shape[0]
    xs = ca.SX.sym("x", nx)
    S = ca.DM.eye(nx) if isinstance(x, np.ndarray | ca.DM) else ca.SX.eye(nx)
    args = {"x": x, "u": u, "z": ca.DM(0, 1) if z is None else z,
            "p": ca.DM(0, 1) if p is None else p}
    if phase.guard is not None:
        fm = call(phase.ode, **args)
        g = call(phase.guard, **{**args, "x": xs})
        dg = ca.Function("dg", [xs], [ca.jacobian(g, xs)])(x)
        S = S - fm @ dg / (dg @ fm)
    if phase.jump is not None:
        S = ca.Function("dJ", [xs], [ca.jacobian(phase.jump(xs), xs)])(x) @ S
    return np.array(S) if isinstance(x, np.ndarray) else S


def interval_sensitivity(problem: Problem, phase: Phase, method: Method = "rk4",
                         n_sub: int = 1) -> ca.Function:
    """(x, v, h) → ∂step/∂x of one shooting interval of ``phase``, v = [u; z; p]."""
    step = integrator(method, with_inputs(phase.ode, phase, problem, "xdot"),
                      problem.state_layout, n_sub, 10.0, None)
    x, h = ca.SX.sym("x", problem.nx), ca.SX.sym("h")
    v = ca.SX.sym("v", problem.nu + phase.nz + problem.n_params)
    return ca.Function("A", [x, v, h], [ca.jacobian(step(x, v, h)[0], x)])


def monodromy(problem: Problem, segments, params=None, method: Method = "rk4",
              n_sub: int = 1) -> np.ndarray:
    """∂x₀'/∂x₀ of one period of a solved periodic problem from its first state: each
    phase's flow sensitivity at the solution's inputs and durations (``method`` with
    ``n_sub`` sub-steps per interval), then its saltation."""
    p_val = np.zeros(0) if params is None else np.asarray(params, dtype=float)
    total = np.eye(problem.nx)
    for phase, seg in zip(problem.phases, segments, strict=True):
        A = interval_sensitivity(problem, phase, method, n_sub)
        h = seg.duration / phase.intervals
        for k in range(phase.intervals):
            v = np.concatenate([seg.controls[k], seg.algebraic[k], p_val])
            total = np.array(A(seg.states[k], v, h)) @ total
        total = saltation(phase, seg.states[-1], seg.controls[-1], seg.algebraic[-1],
                          p_val) @ total
    return total


def floquet(monodromy: np.ndarray, tol: float = 1e-8) -> list[dict]:
    """The monodromy's eigenvalues, largest first; a zero one (the states after a jump onto a
    guard surface lie on it, so the map loses a rank) is marked trivial."""
    ev = np.linalg.eigvals(monodromy)
    ev = ev[np.argsort(-np.abs(ev))]
    return [{"value": [float(e.real), float(e.imag)], "trivial": bool(abs(e) < tol)}
            for e in ev]


def spectral_radius(multipliers: list[dict]) -> float:
    """The largest modulus of the non-trivial multipliers."""
    return max(float(np.hypot(*f["value"])) for f in multipliers if not f["trivial"])


def report(problem: Problem, segments, convention: str, params=None, method: Method = "rk4",
           n_sub: int = 1) -> dict:
    """A periodic plan's report (``periodic`` in report.json): period, fixed point (the first
    state), Floquet multipliers and spectral radius, of the coordinates but the problem's
    ``neutral`` ones (each would only add a multiplier 1)."""
    M = monodromy(problem, segments, params, method, n_sub)
    keep = [i for i in range(problem.nx) if i not in set(problem.neutral)]
    multipliers = floquet(M[np.ix_(keep, keep)])
    return {"period_s": float(sum(s.duration for s in segments)),
            "fixed_point": segments[0].states[0].tolist(),
            "floquet_multipliers": multipliers,
            "spectral_radius": spectral_radius(multipliers), "convention": convention}


def periodic_covariance(monodromy: np.ndarray, noise: np.ndarray) -> np.ndarray | None:
    """The P with P = Ψ P Ψᵀ + V of a stable orbit (None when ρ(Ψ) ≥ 1: no periodic
    covariance exists), by the Kronecker form of the discrete Lyapunov equation."""
    if np.max(np.abs(np.linalg.eigvals(monodromy))) >= 1:
        return None
    n = len(monodromy)
    P = np.linalg.solve(np.eye(n * n) - np.kron(monodromy, monodromy), noise.ravel())
    P = P.reshape(n, n)
    return (P + P.T) / 2
