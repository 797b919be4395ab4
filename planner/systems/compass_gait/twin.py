"""How a gait plan drives the compass gait's MuJoCo twin: the stepping stones, the heel
strikes and gait metrics, the chance constraints evaluated in the twin, and the analytic
model's own Monte Carlo to compare the twin's spread with."""

from __future__ import annotations

from functools import cache

import casadi as ca
import mujoco
import numpy as np

from planner.integrators import StateLayout, integrator
from planner.systems import Criterion, Gait, Twin
from planner.systems.compass_gait.model import Model
from planner.systems.compass_gait.problem import chance_functions, config_of

FALL_HEIGHT = Model().fall_height  # m above the slope, of the hip (the model's, from its MJCF)

PIT_BEHIND, PIT_AHEAD = 0.3, 0.2  # m along the slope, around the other leg's footholds
STONE_DEPTH = 0.1  # m
LANES = (0.1, -0.1)  # m: leg a, leg b


def stepping_stones(spec: mujoco.MjSpec, slope: float, step: float, n: int) -> None:
    """Two-lane stepping stones against scuffing: in the rigid model the straight swing leg's
    foot passes up to 3.5 mm below the slope between 0.26 m behind and 0.02 m ahead of the
    stance foot, so each lane (y = ±0.1 m, one per leg) is a row of stones with a pit from
    0.3 m behind to 0.2 m ahead of every foothold of the *other* leg; stance feet only ever
    touch stones. Footholds are k·step along the slope (k = −1 … n+1), leg a on even k."""
    along = np.array([np.cos(slope), 0.0, -np.sin(slope)])
    normal = np.array([np.sin(slope), 0.0, np.cos(slope)])
    for k in range(-1, n + 2):
        lane = LANES[k % 2]
        start, stop = (k - 1) * step + PIT_AHEAD, (k + 1) * step - PIT_BEHIND
        centre = (start + stop) / 2 * along + np.array([0.0, lane, 0.0]) \
            - STONE_DEPTH / 2 * normal
        g = spec.worldbody.add_geom(name=f"stone_{k + 1}", type=mujoco.mjtGeom.mjGEOM_BOX,
                                    size=[(stop - start) / 2, 0.05, STONE_DEPTH / 2],
                                    pos=centre, euler=[0.0, slope, 0.0])
        g.contype, g.conaffinity = 0, 1
        g.rgba = [0.55, 0.5, 0.45, 1.0]


def step_chord(x_minus, leg_length: float = 1.0) -> float:
    """Distance between the feet at a heel strike."""
    return float(2 * leg_length * np.sin((x_minus[1] - x_minus[0]) / 2))


def heel_strikes(trace) -> list[tuple[int, int]]:
    """(step, foot 0 = leg a / 1 = leg b) of every heel strike of a replay: the touchdowns of
    the twin's phase-reset geoms (``foot_a``, ``foot_b``), each after more than the twin's
    ``airborne_s`` in the air, as the replay found them."""
    return list(trace.touchdowns)


def gait_metrics(plan, trace, m: mujoco.MjModel) -> dict:
    """Steps walked, fall, per-step heel-strike state error against the plan's pre-impact
    state, and the step-period error."""
    cycles = max(round(trace.plan_steps / (trace.steps_per_interval * len(plan.controls))), 1)
    strikes = heel_strikes(trace)
    a = m.jnt_qposadr[m.joint("leg_a").id], m.jnt_qposadr[m.joint("leg_b").id]
    va = m.jnt_dofadr[m.joint("leg_a").id], m.jnt_dofadr[m.joint("leg_b").id]
    x_minus = plan.states[-1]
    errors, times, states = [], [], []
    for k, foot in strikes:
        stance = 1 - foot
        th = -trace.qpos[k, list(a)]
        w = -trace.qvel[k, list(va)]
        state = np.array([th[stance], th[foot], w[stance], w[foot]])
        errors.append(np.abs(state - x_minus))
        states.append(state)
        times.append(trace.t[k])
    slope = np.deg2rad(config_of(plan).task.slope_deg)
    hip = trace.xpos[:, 0, :]  # the twin's first drawn body is the hip
    height = hip[:, 0] * np.sin(slope) + hip[:, 2] * np.cos(slope)
    fallen = np.flatnonzero(height < FALL_HEIGHT)
    errors = np.array(errors).reshape(-1, 4)
    return {
        **_chance_in_twin(plan, trace, m, strikes),
        "steps_planned": cycles, "steps_walked": len(strikes),
        "missing_steps": max(cycles - len(strikes), 0),
        "fell_at_s": float(trace.t[fallen[0]]) if len(fallen) else None,
        "max_heel_strike_angle_error": float(errors[:, :2].max()) if len(errors) else
        float("inf"),
        "max_heel_strike_rate_error": float(errors[:, 2:].max()) if len(errors) else
        float("inf"),
        "step_period_error": float(abs(np.mean(np.diff(times)) - plan.horizon))
        if len(times) > 1 else float("inf"),
        "heel_strike_times_s": [float(t) for t in times],
        # per strike |state − planned pre-impact state|, in the plan's state order
        "heel_strike_errors": errors.tolist(),
        "heel_strike_states": [x.tolist() for x in states],  # the pre-impact states themselves
    }


def _chance_in_twin(plan, trace, m: mujoco.MjModel, strikes) -> dict:
    """The plan's chance constraints evaluated on the twin's states: in every step the twin
    walked, at the constraint's nodes timed from that step's own heel strike, in that step's
    labels, with the hip torque the twin applied. Counts per node (samples, violations). A
    step that ends (the next heel strike) before a clearance node violates the clearance there:
    the swing foot met the ground that early, which in the twin ends the step instead of
    showing a foot below the slope."""
    nodes = plan.extra.get("chance_constraints")
    if not nodes:
        return {}
    fns = chance_functions(config_of(plan).task)
    a = [m.jnt_qposadr[m.joint(j).id] for j in ("leg_a", "leg_b")]
    va = [m.jnt_dofadr[m.joint(j).id] for j in ("leg_a", "leg_b")]
    motors = [m.actuator(n).id for n in ("hip_a", "hip_b")]
    h = plan.horizon / len(plan.controls)
    starts = [(0, 0)] + [(k, foot) for k, foot in strikes]  # (step, stance leg) of each step
    ends = [k for k, _ in strikes] + [len(trace.t) - 1]
    out = {name: {"nodes": list(ns), "samples": [0] * len(ns), "violations": [0] * len(ns)}
           for name, ns in nodes.items()}
    dt = trace.timestep
    for (k0, stance), k1 in zip(starts, ends, strict=True):
        swing = 1 - stance
        for name, ns in nodes.items():
            for i, n in enumerate(ns):
                k = k0 + round(n * h / dt)
                if k >= len(trace.ctrl) or (k >= k1 and k1 == len(trace.t) - 1):
                    continue  # past the end of the replay
                if k >= k1:  # the step ended first: the swing foot reached the ground early
                    if name == "swing_clearance":
                        out[name]["samples"][i] += 1
                        out[name]["violations"][i] += 1
                    continue
                th, w = -trace.qpos[k, a], -trace.qvel[k, va]
                x = [th[stance], th[swing], w[stance], w[swing]]
                u = trace.ctrl[k, motors[stance]]
                out[name]["samples"][i] += 1
                out[name]["violations"][i] += int(float(fns[name](x, u)) < 0)
    return {"chance_in_twin": out}


@cache  # immutable, and every draw of a campaign asks for it
def twin(rotation: str = "quat") -> Twin:
    """How a gait plan drives the twin: leg a is the stance leg of the plan's first step; the
    hip torque alternates between the hinges as the legs swap."""
    model = Model()

    def joints_of_state(x):
        q, v = (np.array(ca.DM(e)).ravel() for e in model.floating(ca.DM(np.asarray(x,
                                                                                      float))))
        return {"x": ([q[0]], [v[0]]), "z": ([q[1]], [v[1]]), "leg_a": ([q[2]], [v[2]]),
                "leg_b": ([q[3]], [v[3]])}

    def state_of_joints(j, cycle=0):
        st, sw = ("leg_a", "leg_b") if cycle % 2 == 0 else ("leg_b", "leg_a")
        return np.array([-j[st][0][0], -j[sw][0][0], -j[st][1][0], -j[sw][1][0]])

    def actuators_of_control(u, cycle=0):
        tau = float(u[0]) if cycle % 2 == 0 else -float(u[0])
        return {"hip_a": tau, "hip_b": -tau}

    def terrain(spec, plan, cycles):
        slope = np.deg2rad(config_of(plan).task.slope_deg)
        step = step_chord(plan.states[-1], model.leg_length)
        stepping_stones(spec, slope, step, cycles + 1)
        return [{"stepping_stones": cycles + 4, "step_m": step}]

    errors = {
        # the first step on the plan's grid; later steps are judged at their heel strikes
        "leg_angles": (lambda Xp, Xs: np.abs(Xs[:, :2] - Xp[:, :2]).max(axis=1), 0.01, "rad"),
    }
    # chosen: every planned step walked; heel strikes within 10 mrad and 0.2 rad/s of the plan
    # (measured on the passive gait: 4.0 mrad, 0.097 rad/s over 60 steps); the period within
    # 2 ms (measured 0.5 ms)
    criteria = (Criterion("missing_steps", 0.0, "steps"),
                Criterion("max_heel_strike_angle_error", 0.01, "rad"),
                Criterion("max_heel_strike_rate_error", 0.2, "rad/s"),
                Criterion("step_period_error", 0.002, "s"))
    gait = Gait(reset_geoms=("foot_a", "foot_b"), metrics=gait_metrics,
                metric_names=("missing_steps", "max_heel_strike_angle_error",
                              "max_heel_strike_rate_error", "step_period_error"),
                fall_height=FALL_HEIGHT, terrain=terrain, model_monte_carlo=monte_carlo)
    return Twin(joints_of_state, state_of_joints, actuators_of_control,
                bodies=("hip", "leg_a", "leg_b"), errors=errors, criteria=criteria, gait=gait)


def monte_carlo(plan, intensity: float, draws: int, steps: int, seed: int = 0,
                dt: float = 2e-4, airborne_s: float = 0.2) -> dict:
    """The analytic model's own Monte Carlo of a gait plan under white-noise torques of
    ``intensity`` W on both hinges: every draw starts at the plan's first state, replays its
    controls from each heel strike (as the twin's replay does), and integrates RK4 steps of
    ``dt`` with an Euler–Maruyama impulse B ξ √(W dt) after each; a strike is the guard
    crossed with the feet at least the task's ``min_step`` apart, more than ``airborne_s`` into
    the step; a walker whose hip drops below the model's ``fall_height`` has fallen. Returns the
    pre-impact states of every strike (``states``: draws × steps × 4, NaN where a draw fell
    short), each step's duration (``durations``: draws × steps) and, for a plan with chance
    constraints, the swing clearance's violations counted as the twin counts them
    (``chance``, as ``chance_in_twin``): a step that ends before a clearance node violates it
    there — the rigid model's swing foot reaches the slope only at the strike, so that is the
    only way it can."""
    task = config_of(plan).task
    model = Model(np.deg2rad(task.slope_deg))
    x, u, w = ca.SX.sym("x", 4), ca.SX.sym("u", 1), ca.SX.sym("w", 2)
    rk4 = integrator("rk4", model.ode, StateLayout(4, "quat", ()))
    B = ca.jacobian(model.ode_noise(x, u, w), w)
    step = ca.Function("step", [x, u, w], [rk4(x, u, dt)[0]
                                            + ca.substitute(B, w, ca.DM.zeros(2)) @ w])
    step = step.map(draws)
    impact = model.impact.map(draws)
    guard = np.deg2rad(task.slope_deg) * 2
    min_step = task.min_step
    h = plan.horizon / len(plan.controls)
    rng = np.random.default_rng(seed)
    X = np.tile(np.asarray(plan.states[0], dtype=float)[:, None], (1, draws))
    since = np.zeros(draws)
    count = np.zeros(draws, dtype=int)
    out = np.full((draws, steps, 4), np.nan)
    durations = np.full((draws, steps), np.nan)
    limit = int(np.ceil(steps * plan.horizon * 1.5 / dt))
    for _ in range(limit):
        if (count >= steps).all():
            break
        idx = np.minimum((since / h).astype(int), len(plan.controls) - 1)
        U = np.asarray(plan.controls)[idx, 0][None, :]
        xi = rng.normal(size=(2, draws)) * np.sqrt(intensity * dt)
        X_new = np.array(step(X, U, xi))
        since += dt
        g = X_new[0] + X_new[1] + guard
        # a strike: the guard met with the feet at least min_step apart (with the legs nearly
        # together it is the rigid swing foot passing through the slope, not a strike)
        chord = 2 * model.leg_length * np.sin((X_new[1] - X_new[0]) / 2)
        struck = (g <= 0) & (chord >= min_step) & (since > airborne_s) & (count < steps)
        down = model.leg_length * np.cos(X_new[0] + guard / 2) < model.fall_height
        count[down & (count < steps)] = steps  # no more strikes for a fallen walker
        if struck.any():
            live = np.flatnonzero(struck)
            out[live, count[live]] = X_new[:, live].T
            durations[live, count[live]] = since[live]
            X_new[:, live] = np.array(impact(X_new))[:, live]
            count[live] += 1
            since[live] = 0.0
        X = X_new
    chance = {}
    nodes = (plan.extra.get("chance_constraints") or {}).get("swing_clearance")
    if nodes:
        done = durations[np.isfinite(durations)]
        times = np.asarray(nodes) * h
        chance["swing_clearance"] = {
            "nodes": list(nodes), "samples": [int(done.size)] * len(nodes),
            "violations": [int(np.sum(done < t - dt / 2)) for t in times]}
    return {"states": out, "durations": durations, "chance": chance}
