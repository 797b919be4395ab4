"""How far the twin strayed from the plan, and the verdict against the criteria.

On the plan's grid (the simulated state at every plan node): per state coordinate the RMS and
max deviation and the final error; per error signal of the system (position, heading, …) the
max, RMS and final values, and the time at which it first exceeds its tolerance (the time to
divergence; None if it never does). Also the plan's own invariant drift, the planned and
simulated mechanical energy at the end, and the contact events: steps where a planned contact
was missing in the twin. A criterion names a metric and the limit it must not exceed.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from validate import gait
from validate.contacts import SCHEDULE_METRICS, schedule_metrics


@dataclass(frozen=True)
class Verdict:
    metrics: dict
    criteria: dict  # name -> {limit, value, passed, unit}
    passed: bool


def on_plan_grid(trace, n_nodes: int) -> np.ndarray:
    """The replay's state indices at the plan nodes it reached, each in the node's own phase:
    where the twin's strike ending the step comes before a node (a few steps early, say), the
    node is compared with the twin's state at its strike, just before the impact, as the plan's
    last node is its pre-impact state, never with the state after the impact."""
    idx = trace.node_steps[:n_nodes]
    idx = idx[idx < len(trace.t)]
    if trace.touchdowns:
        idx = np.minimum(idx, trace.touchdowns[0][0])
    return idx


def after_twin_strike(trace, n_nodes: int) -> int:
    """How many of the plan's nodes came after the twin's strike (``on_plan_grid``)."""
    idx = trace.node_steps[:n_nodes]
    idx = idx[idx < len(trace.t)]
    return int(np.sum(idx > trace.touchdowns[0][0])) if trace.touchdowns else 0


def compute(plan, trace, X_nodes: np.ndarray, twin, m: mujoco.MjModel,
            plan_qpos=None, plan_qvel=None) -> dict:
    """The metrics of one replay (plain JSON-ready values); ``X_nodes``: the simulated states
    (plan coordinates) at the plan nodes the replay reached (``on_plan_grid``)."""
    idx, Xs = on_plan_grid(trace, len(plan.t)), X_nodes
    Xp = plan.states[:len(idx)]
    dev = Xs - Xp
    out: dict = {
        "status": trace.status, "steps": int(trace.steps), "timestep_s": trace.timestep,
        "nodes_reached": len(idx), "nodes_planned": len(plan.t),
        "nodes_after_twin_strike": after_twin_strike(trace, len(plan.t)),
        "per_state": {name: {"rms": float(np.sqrt(np.mean(dev[:, i] ** 2))),
                             "max": float(np.max(np.abs(dev[:, i]))),
                             "final": float(dev[-1, i])}
                      for i, name in enumerate(plan.state_names)},
        "errors": {},
    }
    for name, (fn, tol, unit) in twin.errors.items():
        e = np.asarray(fn(Xp, Xs), dtype=float)
        over = np.flatnonzero(e > tol)
        out["errors"][name] = {"unit": unit, "tolerance": tol, "max": float(e.max()),
                               "rms": float(np.sqrt(np.mean(e ** 2))), "final": float(e[-1]),
                               "divergence_time_s": float(plan.t[over[0]]) if len(over)
                               else None}
        out[f"max_{name}_error"] = float(e.max())
        out[f"rms_{name}_error"] = float(np.sqrt(np.mean(e ** 2)))
        out[f"final_{name}_error"] = float(e[-1]) if len(idx) == len(plan.t) else float("inf")
    expected = trace.contact_counts[:trace.plan_steps]
    planned = max(len(plan.phases[0].contacts), 0) if plan.phases else 0
    out["contacts"] = {"planned_per_step": planned,
                       "steps_missing_a_planned_contact": int(np.sum(expected < planned)),
                       "steps_with_extra_contacts": int(np.sum(expected > planned)),
                       "mean_per_step": float(np.mean(trace.contact_counts))
                       if len(trace.contact_counts) else 0.0}
    out["energy"] = _energy(m, trace, plan_qpos, plan_qvel)
    out["plan_invariant_drift"] = plan_invariant_drift(plan)
    if twin.gait is not None:
        out.update(gait.metrics(plan, trace, m, twin))
    else:
        out.update(schedule_metrics(plan, trace, m))
    if trace.divergence:
        out["divergence"] = trace.divergence
    return out


def plan_invariant_drift(plan) -> float | None:
    """Largest |‖q‖² − 1| (quaternion) or ‖RᵀR − I‖_F (DCM) along the plan, found by the state
    names; None for a plan without rotation coordinates."""
    names = list(plan.state_names)
    if "q_w" in names:
        i = names.index("q_w")
        q = plan.states[:, i:i + 4]
        return float(np.max(np.abs(np.sum(q * q, axis=1) - 1)))
    if "R_00" in names:
        i = names.index("R_00")
        R = plan.states[:, i:i + 9].reshape(-1, 3, 3)
        E = np.einsum("kji,kjl->kil", R, R) - np.eye(3)
        return float(np.max(np.linalg.norm(E, axis=(1, 2))))
    return None


def _energy(m: mujoco.MjModel, trace, plan_qpos=None, plan_qvel=None) -> dict:
    """Mechanical energy (kinetic + potential) of the twin at the start and end of the replay
    and, given the plan's qpos/qvel at its nodes, of the plan at its first and last node."""
    d = mujoco.MjData(m)
    flags = m.opt.enableflags
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY

    def energy(qpos, qvel) -> float:
        d.qpos[:], d.qvel[:] = qpos, qvel
        mujoco.mj_forward(m, d)
        return float(d.energy[0] + d.energy[1])

    out = {"sim_start_J": energy(trace.qpos[0], trace.qvel[0]),
           "sim_end_J": energy(trace.qpos[-1], trace.qvel[-1])}
    if plan_qpos is not None:
        out["plan_start_J"] = energy(plan_qpos[0], plan_qvel[0])
        out["plan_end_J"] = energy(plan_qpos[-1], plan_qvel[-1])
    m.opt.enableflags = flags
    return out


def criterion_names(twin) -> list[str]:
    """Every metric a criterion can name for this twin: its default criteria, the max, RMS and
    final value of each of its error signals, its own scalar metrics, the plan's invariant
    drift."""
    # a walker's gait metrics; a contact schedule's where the twin's criteria judge one
    scheduled = any(c.metric in SCHEDULE_METRICS for c in twin.criteria) or \
        twin.plan_criteria is not None
    gait_names = gait.METRIC_NAMES if twin.gait else (SCHEDULE_METRICS if scheduled else ())
    names = {c.metric for c in twin.criteria} | set(gait_names) | {
        "plan_invariant_drift"}
    names |= {f"{p}_{e}_error" for e in twin.errors for p in ("max", "rms", "final")}
    return sorted(names)


def judge(metrics: dict, defaults, overrides: dict) -> Verdict:
    """Each criterion (system default, limit overridden by the scenario) against its metric;
    a replay that diverged fails every criterion it could not reach."""
    limits = {c.metric: (c.limit, c.unit) for c in defaults}
    for name, limit in overrides.items():
        unit = limits.get(name, (0.0, ""))[1]
        limits[name] = (limit, unit)
    criteria = {}
    for name, (limit, unit) in limits.items():
        value = metrics.get(name)
        passed = value is not None and np.isfinite(value) and value <= limit
        if metrics.get("status") == "diverged":
            passed = False
        criteria[name] = {"limit": limit, "value": value, "unit": unit, "passed": bool(passed)}
    return Verdict(metrics, criteria, all(c["passed"] for c in criteria.values()))


def wilson(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score 95% interval of a rate."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # the interval of no successes starts at 0 and of all at 1, exactly (not a rounding away)
    return (0.0 if successes == 0 else float(max(centre - half, 0.0)),
            1.0 if successes == n else float(min(centre + half, 1.0)))
