"""Whether a solved plan is physically valid between its nodes, not only at them.

A transcription holds its path constraints at the nodes. The plan's motion is the flow in
between: each interval is re-integrated from its planned start state under its planned
control by RK4 on ``SUBSTEPS`` steps, and along that fine path every path constraint of the
phase is evaluated again (a swinging foot's clearance: its worst violation is the depth it
dips into the floor between nodes; a stance foot's force rows), and each held contact's
force (``Phase.contact_force``) is held to push (normal ≥ 0) and to stay in its friction
cone |t| ≤ μ n. At each phase's end the impulse of its impact (``Phase.impact``) is held to
the same: a foot kept down at a touchdown must be pushed, not pulled, and inside its cone.
A free phase whose duration sits on one of its bounds is reported: the bound, not the
physics, shaped that optimum.

Path constraints that read the per-interval algebraic variables (slacks, say) are left out
where the plan does not store them.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from planner.ocp.problem import Phase, Problem, call

SUBSTEPS = 48  # chosen: a multiple of the presets' 4 and 12 RK4 steps per interval
# chosen: violations below this are the solver's tolerance on a constraint, not physics
TOLERANCE = 1e-6  # in the constraint's own unit (m, N, N s)
# chosen: how close to a bound (relative) a free phase's duration counts as on it
ON_BOUND = 1e-4


def _fine_path(phase: Phase, problem: Problem, substeps: int) -> ca.Function:
    """(x, u, z, p, h) → the states at the ``substeps`` + 1 points of the interval."""
    nx = problem.nx
    x, u = ca.SX.sym("x", nx), ca.SX.sym("u", problem.nu)
    z, p, h = ca.SX.sym("z", phase.nz), ca.SX.sym("p", problem.n_params), ca.SX.sym("h")
    dt = h / substeps

    def f(y):
        return call(phase.ode, x=y, u=u, z=z, p=p)

    k1 = f(x)
    k2 = f(x + dt / 2 * k1)
    k3 = f(x + dt / 2 * k2)
    k4 = f(x + dt * k3)
    step = ca.Function("step", [x, u, z, p, h], [x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    X = step.mapaccum(substeps)(x, u, z, p, h)
    return ca.Function("fine_path", [x, u, z, p, h], [ca.horzcat(x, X)])


def _along(mapped: ca.Function, X: np.ndarray, u, z, p) -> np.ndarray:
    """A function of named inputs from x, u, z, p, ``mapped`` over the columns of ``X``, at
    each of them under the interval's inputs: one column per point."""
    m = X.shape[1]
    args = {"x": X, **{k: np.tile(np.asarray(v, dtype=float)[:, None], m)
                       for k, v in (("u", u), ("z", z), ("p", p))}}
    return np.asarray(mapped.call({a: args[a] for a in mapped.name_in()})[mapped.name_out(0)])


def _cone(forces: np.ndarray, friction: float) -> tuple[float, float]:
    """(the most negative normal component, the largest |t| / (μ n)) of (t, n) pairs stacked
    in rows; a tangential force at no normal force is an infinite ratio."""
    t, n = forces[0::2].ravel(), forces[1::2].ravel()
    tensile = float(np.min(n)) if n.size else 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(n > 0, np.abs(t) / (friction * np.where(n > 0, n, 1.0)),
                         np.where(np.abs(t) > TOLERANCE, np.inf, 0.0))
    return tensile, float(np.max(ratio)) if ratio.size else 0.0


def checked(problem: Problem) -> bool:
    """Whether ``problem`` declares what the check reads: a phase's friction or impact."""
    return any(ph.friction is not None or ph.impact is not None for ph in problem.phases)


def on_duration_bounds(problem: Problem, segments) -> list[str]:
    """The free phases of a solution whose duration sits on one of its bounds: a bound, not
    the physics, shaped them."""
    out = []
    for seg in segments:
        phase = problem.phase(seg.phase)
        if phase.free:
            lo, hi = phase.duration_bounds
            for side, bound in (("min", lo), ("max", hi)):
                if abs(seg.duration - bound) <= ON_BOUND * max(abs(bound), 1e-12):
                    out.append(f"{phase.name} duration at its {side} {bound:g} s")
    return out


def check(problem: Problem, segments, p, substeps: int = SUBSTEPS) -> dict:
    """The validity of a solved ``problem``'s ``segments`` (phase after phase) under NLP
    parameters ``p`` (each phase's contact forces held to its ``friction`` cone, where it
    has one). Returns the worst violation of each path constraint along the fine path, the worst
    tensile force and cone ratio of the contact forces and of the impulses (None for a
    tangential part at no normal one), the phases on a duration bound, the list of what
    failed and ``passed``."""
    p = np.atleast_1d(np.asarray(p, dtype=float)) if problem.n_params else np.zeros(0)
    worst: dict[str, float] = {}
    force = {"tensile": 0.0, "cone_ratio": 0.0}
    impulse = {"tensile": 0.0, "cone_ratio": 0.0}
    for seg in segments:
        phase = problem.phase(seg.phase)
        n = len(seg.controls)
        h = seg.duration / n
        stored = seg.algebraic is not None and seg.algebraic.size
        Z = seg.algebraic if stored else np.zeros((n, phase.nz))
        path = [(c, c.fn.map(substeps + 1)) for c in phase.path
                if stored or "z" not in c.fn.name_in()]
        cone = phase.contact_force.map(substeps + 1) \
            if phase.contact_force is not None and phase.friction is not None else None
        fine = _fine_path(phase, problem, substeps)
        for k in range(n):
            X = np.asarray(fine(seg.states[k], seg.controls[k], Z[k], p, h))
            for c, mapped in path:
                if k < c.first_node - 1:
                    continue
                g = _along(mapped, X, seg.controls[k], Z[k], p)
                lb, ub = np.asarray(c.lb, float)[:, None], np.asarray(c.ub, float)[:, None]
                over = np.maximum(np.maximum(lb - g, g - ub), 0.0)
                if k < c.first_node:  # held from the next node on: inside this interval too
                    over = over[:, 1:]
                v = float(np.max(over))
                key = f"{phase.name}.{c.name}"
                worst[key] = max(worst.get(key, 0.0), v)
            if cone is not None:
                lam = _along(cone, X, seg.controls[k], Z[k], p)
                tensile, ratio = _cone(lam, phase.friction)
                force["tensile"] = min(force["tensile"], tensile)
                force["cone_ratio"] = max(force["cone_ratio"], ratio)
        impact = phase.impact
        if impact is not None:
            lam = np.asarray(impact.fn(seg.states[-1])).ravel()
            tensile, ratio = _cone(lam, impact.friction)
            impulse["tensile"] = min(impulse["tensile"], tensile)
            impulse["cone_ratio"] = max(impulse["cone_ratio"], ratio)
    failed = [f"{name} violated by {v:.3g} between nodes" for name, v in worst.items()
              if v > TOLERANCE]
    for what, d, unit in (("a contact force", force, "N"), ("an impulse", impulse, "N s")):
        if d["tensile"] < -TOLERANCE:
            failed.append(f"{what} pulls ({d['tensile']:.3g} {unit} normal)")
        if d["cone_ratio"] > 1 + TOLERANCE:
            failed.append(f"{what} leaves its friction cone (" + (
                f"|t| / μn = {d['cone_ratio']:.3g})" if np.isfinite(d["cone_ratio"]) else
                "tangential at zero normal)"))
        if not np.isfinite(d["cone_ratio"]):
            d["cone_ratio"] = None  # JSON has no infinity: a tangential part at no normal one
    on_bound = on_duration_bounds(problem, segments)
    failed += on_bound
    return {"path": worst, "force": force, "impulse": impulse, "on_bound": on_bound,
            "substeps": substeps, "failed": failed, "passed": not failed}
