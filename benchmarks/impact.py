"""The compass gait's heel strike in the twin against the planner's plastic impact map, per
MuJoCo contact setting, for every gait. Prints JSON.

Each gait (the tasks ``passive``, ``actuated``, ``robust`` and ``robust_steep``, and the robust
tasks' nominal optima) is replayed without noise for ``--steps`` steps in the twin as shipped
and with one contact setting changed (an ``MjSpec`` edit). At every heel strike the twin
makes, its state at the step whose contact MuJoCo first finds (x⁻, in the plan's
coordinates) is mapped by the planner's impact Δ and flowed τ with the plan's first control
(the replay restarts the controls at the strike); the twin's own state τ after the strike,
relabelled for the swapped legs, is compared with it. That is the impact's error alone, apart
from how the twin came to x⁻; τ = 10 ms is the figure judged (five time constants of the
foot's 2 ms contact; 5 and 15 ms are printed beside it). Also the twin's heel strikes against
the plan's: the pre-impact states of strikes 4 on (the orbit the twin settles on) against
the plan's last node, mean offset and largest error, and the twin's mean step period less the
plan's.

    python benchmarks/impact.py [--steps 10] > benchmarks/results/impact.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import sys
import tempfile
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner import systems
from planner.planning import plan_task
from planner.systems.compass_gait import Model
from planner.systems.compass_gait.problem import config_of
from validate.disturbances import Disturbances
from validate.replay import replay

TASKS = ("passive", "actuated", "robust", "robust_steep")
TAUS = (0.005, 0.01, 0.015)  # s after the strike
JUDGED = 0.01
GOAL = {"angle_rad": 1e-3, "rate_rad_s": 0.02}  # the impact's error the twin should stay within
SETTLED_FROM = 3  # strikes before this index are the twin settling onto its orbit


def _feet(spec: mujoco.MjSpec, **values) -> None:
    for g in spec.geoms:
        if g.name.startswith("foot") or (g.classname and g.classname.name == "foot"):
            for k, v in values.items():
                setattr(g, k, v)


def _foot_radius(r: float):
    def edit(spec: mujoco.MjSpec) -> None:
        for g in spec.geoms:
            if g.classname and g.classname.name == "foot":
                g.size = [r, 0, 0]
                g.pos = [0, 0, -1 + r]  # the sole stays 1 m below the hip
    return edit


def _option(**values):
    def edit(spec: mujoco.MjSpec) -> None:
        for k, v in values.items():
            setattr(spec.option, k, v)
    return edit


def _both(*edits):
    def edit(spec: mujoco.MjSpec) -> None:
        for e in edits:
            e(spec)
    return edit


SETTINGS = {  # name -> an edit of the twin's MjSpec
    "as shipped": lambda spec: None,
    "equal priority: the foot's parameters mixed with the stones' defaults":
        lambda spec: _feet(spec, priority=0),
    "timestep 0.2 ms, solref 1 ms (5 steps per time constant)": _both(
        _option(timestep=2e-4), lambda spec: _feet(spec, solref=[0.001, 1.0])),
    "timestep 0.2 ms (10 steps per time constant)": _option(timestep=2e-4),
    "solref 1 ms (10 steps per time constant)": lambda spec: _feet(spec, solref=[0.001, 1.0]),
    "solref 3 ms (30 steps per time constant)": lambda spec: _feet(spec, solref=[0.003, 1.0]),
    "timestep 0.05 ms (40 steps per time constant)": _option(timestep=5e-5),
    "elliptic cone, impratio 10": _option(cone=mujoco.mjtCone.mjCONE_ELLIPTIC, impratio=10.0),
    "noslip_iterations 10": _option(noslip_iterations=10),
    "solver tolerance 1e-12, 500 iterations": _option(tolerance=1e-12, iterations=500),
    "solref damping ratio 2": lambda spec: _feet(spec, solref=[0.002, 2.0]),
    "solimp 0.999-0.9999": lambda spec: _feet(spec, solimp=[0.999, 0.9999, 0.001, 0.5, 2]),
    "friction 3": lambda spec: _feet(spec, friction=[3.0, 0.005, 0.0001]),
    "foot radius 5 mm": _foot_radius(0.005),
}


def variant(base, edit, tmp: Path, i: int):
    """The system with its twin's MJCF edited."""
    spec = mujoco.MjSpec.from_file(str(base.mjcf))
    edit(spec)
    path = tmp / f"variant{i}.xml"
    path.write_text(spec.to_xml())
    return dataclasses.replace(base, mjcf=path)


def strikes(system, plan, steps: int) -> dict:
    """The impact's error at each heel strike, and the strikes against the plan's."""
    model = Model(slope=np.deg2rad(config_of(plan).task.slope_deg))
    flow = model.flow(50)
    trace, tw = replay(system, plan, Disturbances((), 0), 0.0, steps, contacts=False)
    spec, dt = system.twin(plan.rotation), trace.timestep

    def state(k: int, cycle: int) -> np.ndarray:
        return spec.state_of_joints(tw.map.state_values(trace.qpos[k], trace.qvel[k]), cycle)

    errors = {tau: [] for tau in TAUS}
    pre = []
    for i, (k, _) in enumerate(trace.touchdowns):
        x_minus = state(k, i)
        pre.append(x_minus - plan.states[-1])
        x_plus = np.array(model.impact(x_minus)).ravel()
        for tau in TAUS:
            j = k + round(tau / dt)
            if j < len(trace.t):
                e = state(j, i + 1) - np.array(flow(tau, x_plus, plan.controls[0])).ravel()
                errors[tau].append((float(np.abs(e[:2]).max()), float(np.abs(e[2:]).max())))
    out = {"strikes": len(trace.touchdowns), "status": trace.status, "impact_error": {}}
    for tau, rows in errors.items():
        a = np.array(rows).reshape(-1, 2)
        out["impact_error"][f"{tau * 1e3:g} ms"] = {
            "max_angle_rad": float(a[:, 0].max()) if len(a) else None,
            "max_rate_rad_s": float(a[:, 1].max()) if len(a) else None,
            "median_angle_rad": float(np.median(a[:, 0])) if len(a) else None,
            "median_rate_rad_s": float(np.median(a[:, 1])) if len(a) else None}
    settled = np.array(pre[SETTLED_FROM:]).reshape(-1, len(plan.states[-1]))
    if len(settled):
        out["settled_strikes"] = {
            "count": len(settled), "mean_offset": settled.mean(axis=0).tolist(),
            "max_angle_error_rad": float(np.abs(settled[:, :2]).max()),
            "max_rate_error_rad_s": float(np.abs(settled[:, 2:]).max())}
    times = trace.t[[k for k, _ in trace.touchdowns]]
    out["step_period_error_s"] = float(np.mean(np.diff(times)) - plan.horizon) \
        if len(times) > 1 else None
    judged = out["impact_error"][f"{JUDGED * 1e3:g} ms"]
    out["goal_met"] = (judged["max_angle_rad"] is not None
                       and judged["max_angle_rad"] <= GOAL["angle_rad"]
                       and judged["max_rate_rad_s"] <= GOAL["rate_rad_s"])
    return out


def gaits() -> dict:
    """Every compass gait the tasks plan, the robust tasks' nominal optima included."""
    system = systems.get("compass_gait")
    out, seen = {}, {}
    for task in TASKS:
        outcome = plan_task(system, system.load_config(task))
        if not outcome.result.status.converged:
            raise SystemExit(f"{task}: the plan failed ({outcome.result.status.value})")
        for name, plan in ((task, outcome.plan), *((f"{task}, its {c} optimum", p)
                                                   for c, p in outcome.companions.items())):
            same = next((g for g, q in out.items() if np.array_equal(q.states, plan.states)
                         and np.array_equal(q.controls, plan.controls)), None)
            if same is None:  # a companion that is another task's gait is measured once
                out[name] = plan
            else:
                seen.setdefault(same, []).append(name)
    return {(f"{g} (= {', '.join(seen[g])})" if g in seen else g): p for g, p in out.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10)
    args = parser.parse_args()
    base = systems.get("compass_gait")
    plans = gaits()
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for i, (name, edit) in enumerate(SETTINGS.items()):
            system = variant(base, edit, Path(tmp), i)
            results[name] = {gait: strikes(system, plan, args.steps)
                             for gait, plan in plans.items()}
            print(name, json.dumps({g: r["impact_error"][f"{JUDGED * 1e3:g} ms"]
                                    for g, r in results[name].items()}),
                  file=sys.stderr, flush=True)
    print(json.dumps({
        "benchmark": "impact", "steps": args.steps, "judged_after_s": JUDGED, "goal": GOAL,
        "impulse_ratio": {g: impulse_ratio(p) for g, p in plans.items()},
        "settings": results,
        "versions": {"mujoco": mujoco.__version__,
                     "machine": f"{platform.machine()}, {os.cpu_count()} cores"},
    }, indent=2))


def impulse_ratio(plan) -> float:
    """|Λ_t|/Λ_n of the model's impact at the plan's pre-impact state: the change of the
    walker's linear momentum (the impulse at the new stance foot), in the slope's frame."""
    import casadi as ca

    slope = np.deg2rad(config_of(plan).task.slope_deg)
    model = Model(slope)
    x_minus = np.asarray(plan.states[-1], dtype=float)
    x_plus = np.array(model.impact(ca.DM(x_minus))).ravel()
    p = []
    for x in (x_minus, x_plus):
        q, v = (np.array(ca.DM(e)).ravel() for e in model.floating(ca.DM(x)))
        p.append((np.array(model.tree.mass_matrix(q)) @ v)[:2])  # the hip's x, z rows
    dp = p[1] - p[0]
    along = np.array([np.cos(slope), -np.sin(slope)])
    normal = np.array([np.sin(slope), np.cos(slope)])
    return float(abs(dp @ along) / (dp @ normal))


if __name__ == "__main__":
    main()
