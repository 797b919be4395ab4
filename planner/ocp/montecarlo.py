"""The analytic model's own Monte Carlo of a periodic hybrid plan under white noise: what the
twin's spread is compared with.

Every draw starts at the plan's first state and replays its controls, restarted at each event
(as the twin's replay restarts them at each heel strike), integrating RK4 steps of ``dt`` with
an Euler–Maruyama impulse B ξ √(W dt) after each, B = ∂f/∂w of the phase's noise input. An
event is the phase's guard crossed (g ≤ 0) where ``admissible`` holds, more than ``settle_s``
into the cycle; the jump then maps the state. A draw for which ``fallen`` holds makes no more
events.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

from planner.integrators import StateLayout, integrator
from planner.ocp.problem import Phase


def hybrid_monte_carlo(phase: Phase, noise_ode: ca.Function, plan, intensity: float,
                       draws: int, events: int, seed: int = 0, dt: float = 2e-4,
                       settle_s: float = 0.2, admissible: Callable | None = None,
                       fallen: Callable | None = None, ends_cycle: tuple[str, ...] = ()) -> dict:
    """``noise_ode``: ẋ = f(x, u, w) with w the noise input, of intensity ``intensity`` on each
    component; ``admissible`` and ``fallen`` take the states (nx × draws) and return a bool per
    draw. Returns the pre-event states of every event (``states``: draws × events × nx, NaN
    where a draw fell short), each cycle's duration (``durations``: draws × events) and, for
    a plan with chance constraints named in ``ends_cycle`` (violated at a node that a cycle
    ends before, the only way a rigid model can violate a swing foot's clearance), their
    violations per node (``chance``)."""
    nx = plan.states.shape[1]
    nw = noise_ode.size1_in(2)
    x, u, w = ca.SX.sym("x", nx), ca.SX.sym("u", plan.controls.shape[1]), ca.SX.sym("w", nw)
    rk4 = integrator("rk4", phase.ode, StateLayout(nx, "quat", ()))
    B = ca.jacobian(noise_ode(x, u, w), w)
    step = ca.Function("step", [x, u, w], [rk4(x, u, dt)[0]
                                            + ca.substitute(B, w, ca.DM.zeros(nw)) @ w])
    step = step.map(draws)
    guard, jump = phase.guard.map(draws), phase.jump.map(draws)
    h = plan.horizon / len(plan.controls)
    rng = np.random.default_rng(seed)
    X = np.tile(np.asarray(plan.states[0], dtype=float)[:, None], (1, draws))
    since = np.zeros(draws)
    count = np.zeros(draws, dtype=int)
    out = np.full((draws, events, nx), np.nan)
    durations = np.full((draws, events), np.nan)
    limit = int(np.ceil(events * plan.horizon * 1.5 / dt))
    controls = np.asarray(plan.controls)
    for _ in range(limit):
        if (count >= events).all():
            break
        idx = np.minimum((since / h).astype(int), len(controls) - 1)
        U = controls[idx].T
        xi = rng.normal(size=(nw, draws)) * np.sqrt(intensity * dt)
        X_new = np.array(step(X, U, xi))
        since += dt
        hit = (np.array(guard(X_new)).ravel() <= 0) & (since > settle_s) & (count < events)
        if admissible is not None:
            hit &= admissible(X_new)
        if fallen is not None:
            down = fallen(X_new) & (count < events)
            count[down] = events  # no more events for a fallen draw
            hit &= ~down
        if hit.any():
            live = np.flatnonzero(hit)
            out[live, count[live]] = X_new[:, live].T
            durations[live, count[live]] = since[live]
            X_new[:, live] = np.array(jump(X_new))[:, live]
            count[live] += 1
            since[live] = 0.0
        X = X_new
    chance = {}
    for name in ends_cycle:
        nodes = (plan.extra.get("chance_constraints") or {}).get(name)
        if nodes:
            done = durations[np.isfinite(durations)]
            times = np.asarray(nodes) * h
            chance[name] = {"nodes": list(nodes), "samples": [int(done.size)] * len(nodes),
                            "violations": [int(np.sum(done < t - dt / 2)) for t in times]}
    return {"states": out, "durations": durations, "chance": chance}
