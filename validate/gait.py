"""A walker's metrics in its twin, for any system whose twin declares a ``Gait``: steps walked,
falls, the state at every heel strike against the plan's pre-impact state, the step period,
and the plan's chance constraints evaluated on the twin's states.

The replay restarts the plan at each heel strike (``Trace.touchdowns``: (step, foot) of every
touchdown after more than ``airborne_s`` in the air). Cycle c of a gait stands on foot c mod n
and swings foot c + 1 mod n of the twin's n ``reset_geoms``, so a strike by foot f ends a
cycle in the labels of cycle f − 1 and starts one in the labels of cycle f: the states and
controls are read back into the plan's coordinates through the twin map's inverses in those
labels (``Twin.state_of_joints``, ``Twin.control_of_actuators``).

The configuration and rate errors (``max_heel_strike_angle_error``,
``max_heel_strike_rate_error``) are over the gait's ``positions`` and ``rates`` of the state
(default: its first and second half)."""

from __future__ import annotations

import mujoco
import numpy as np

from validate.conventions import TwinMap

METRIC_NAMES = ("missing_steps", "max_heel_strike_angle_error", "max_heel_strike_rate_error",
                "step_period_error")


class _Reader:
    """The twin's states and applied controls, step by step, in a plan's labels."""

    def __init__(self, plan, trace, m: mujoco.MjModel, twin):
        joints = twin.joints_of_state(plan.states[0]).keys()
        actuators = twin.actuators_of_control(plan.controls[0], 0).keys()
        self.map = TwinMap(m, joints, actuators)
        self.twin, self.trace = twin, trace

    def state(self, k: int, labels: int) -> np.ndarray:
        values = self.map.state_values(self.trace.qpos[k], self.trace.qvel[k])
        return np.asarray(self.twin.state_of_joints(values, labels), dtype=float)

    def control(self, k: int, labels: int) -> np.ndarray:
        applied = {name: self.trace.ctrl[k, i] for name, i in self.map.actuators.items()}
        return np.atleast_1d(np.asarray(self.twin.control_of_actuators(applied, labels),
                                        dtype=float))


def height_above_ground(points: np.ndarray, slope: float) -> np.ndarray:
    """Heights of world points (…, 3) above a ground through the origin falling towards +x at
    ``slope`` (rad)."""
    return points[..., 0] * np.sin(slope) + points[..., 2] * np.cos(slope)


def metrics(plan, trace, m: mujoco.MjModel, twin) -> dict:
    """Steps walked, fall, per-step heel-strike state error against the plan's pre-impact
    state, the step-period error, and the chance constraints in the twin."""
    gait = twin.gait
    n_feet = len(gait.reset_geoms)
    cycles = max(round(trace.plan_steps / int(trace.node_steps[-1])), 1)
    height = height_above_ground(trace.xpos[:, twin.bodies.index(gait.trunk), :],
                                 gait.slope(plan))
    fallen = np.flatnonzero(height < gait.fall_height)
    # a walker on the ground makes no more steps: touchdowns after its fall are not strikes
    strikes = [(k, f) for k, f in trace.touchdowns if not len(fallen) or k < fallen[0]]
    reader = _Reader(plan, trace, m, twin)
    x_minus = plan.states[-1]
    states = [reader.state(k, (foot - 1) % n_feet) for k, foot in strikes]
    times = [trace.t[k] for k, _ in strikes]
    errors = np.abs(np.array(states).reshape(-1, len(x_minus)) - x_minus)
    half = len(x_minus) // 2
    positions = list(gait.positions(plan)) if gait.positions else list(range(half))
    rates = list(gait.rates(plan)) if gait.rates else list(range(half, len(x_minus)))
    return {
        **_chance_in_twin(plan, trace, reader, strikes, gait),
        **_growth(plan, errors, positions + rates),
        **_cost_of_transport(plan, trace, m, twin, strikes),
        **_schedule(plan, trace, m, gait, strikes),
        "steps_planned": cycles, "steps_walked": len(strikes),
        "missing_steps": max(cycles - len(strikes), 0),
        "fell_at_s": float(trace.t[fallen[0]]) if len(fallen) else None,
        "max_heel_strike_angle_error": float(errors[:, positions].max()) if len(errors) else
        float("inf"),
        "max_heel_strike_rate_error": float(errors[:, rates].max()) if len(errors) else
        float("inf"),
        "step_period_error": float(abs(np.mean(np.diff(times)) - plan.horizon))
        if len(times) > 1 else float("inf"),
        "heel_strike_times_s": [float(t) for t in times],
        # per strike |state − planned pre-impact state|, in the plan's state order
        "heel_strike_errors": errors.tolist(),
        "heel_strike_states": [x.tolist() for x in states],  # the pre-impact states themselves
    }


def _growth(plan, errors: np.ndarray, idx: list[int]) -> dict:
    """How fast the heel-strike error grew in the twin, against the Floquet multipliers: the
    mean factor per step from the first strike's error norm to the last's, and the steps the
    spectral radius ρ would take for that growth (1 + ln(e_last / e_first) / ln ρ)."""
    rho = (plan.extra.get("periodic") or {}).get("spectral_radius")
    norms = np.linalg.norm(errors[:, idx], axis=1) if len(errors) else np.zeros(0)
    out = {"spectral_radius": rho, "heel_strike_error_growth": None,
           "floquet_steps_for_growth": None}
    if len(norms) >= 2 and norms[0] > 0:
        out["heel_strike_error_growth"] = float((norms[-1] / norms[0]) ** (1 / (len(norms) - 1)))
        if rho is not None and rho > 1 and norms[-1] > norms[0]:
            out["floquet_steps_for_growth"] = float(1 + np.log(norms[-1] / norms[0]) /
                                                    np.log(rho))
    return out


def _touching(trace, m: mujoco.MjModel, geoms) -> np.ndarray:
    """(K, n) whether each of ``geoms`` touches anything at each step."""
    ids = [m.geom(g).id for g in geoms]
    step_of = np.repeat(np.arange(len(trace.contact_counts)), trace.contact_counts)
    out = np.zeros((len(trace.contact_counts), len(ids)), dtype=bool)
    for i, g in enumerate(ids):
        hit = (trace.contact_geoms[:, 0] == g) | (trace.contact_geoms[:, 1] == g)
        out[step_of[hit], i] = True
    return out


def _schedule(plan, trace, m: mujoco.MjModel, gait, strikes) -> dict:
    """The plan's phase schedule against the twin's contacts: for each phase of a
    multi-phase plan, when it begins after the cycle's heel strike as planned, and in the
    twin, the first step of each cycle where exactly the phase's feet touch (the plan's
    feet in the cycle's labels: foot i of the plan is reset geom i + c of cycle c); the
    median over the cycles where that happens, and in how many it did."""
    if len(plan.phases) < 2 or not strikes:
        return {}
    feet = list(gait.reset_geoms)
    n = len(feet)
    touching = _touching(trace, m, feet)
    bounds = [(0, 0), *strikes]
    ends = [k for k, _ in strikes] + [len(touching)]
    out = {}
    for ph in plan.phases:
        planned = float(plan.t[ph.start] - plan.t[0])
        offsets = []
        for (k0, labels), k1 in zip(bounds, ends, strict=True):
            want = np.zeros(n, dtype=bool)
            for c in ph.contacts:
                if c in feet:
                    want[(feet.index(c) + labels) % n] = True
            match = np.flatnonzero((touching[k0:k1] == want).all(axis=1))
            if len(match):
                offsets.append(float(trace.t[k0 + match[0]] - trace.t[k0]))
        out[ph.name] = {"planned_start_s": planned, "cycles": len(bounds),
                        "cycles_seen": len(offsets),
                        "median_start_s": float(np.median(offsets)) if offsets else None}
    return {"phase_schedule": out}


def _cost_of_transport(plan, trace, m: mujoco.MjModel, twin, strikes) -> dict:
    """The cost of transport the twin spends over the whole steps it walked (from the start to
    its last heel strike): the actuators' positive work, Σ max(force × velocity, 0) dt from
    MuJoCo's actuator sensors (``Trace.actuator_power``), over the weight times the trunk's
    forward travel; beside the plan's own (its energy ledger's), where it has one."""
    planned = (plan.extra.get("energy_ledger") or {}).get("cot_positive_work")
    out = {"planned_cot": planned, "twin_cot": None}
    if not strikes or m.nu == 0:
        return out
    last = strikes[-1][0]
    work = float(trace.actuator_power[:last] @ np.diff(trace.t[:last + 1]))
    trunk = trace.xpos[:, twin.bodies.index(twin.gait.trunk), 0]
    travel = float(trunk[last] - trunk[0])
    weight = float(m.body_mass.sum() * np.linalg.norm(m.opt.gravity))
    out["twin_cot"] = work / (weight * travel) if travel > 0 else None
    return out


def _chance_in_twin(plan, trace, reader: _Reader, strikes, gait) -> dict:
    """The plan's chance constraints evaluated on the twin's states: in every step the twin
    walked, at the constraint's nodes timed from that step's own heel strike, in that step's
    labels, with the controls the twin applied. Counts per node (samples, violations). A step
    that ends (the next heel strike) before a node of a constraint in ``gait.ends_step``
    violates it there: the swing foot met the ground that early, which in the twin ends the
    step instead of showing a foot below the ground."""
    nodes = plan.extra.get("chance_constraints")
    if not nodes or gait.chance is None:
        return {}
    fns = gait.chance(plan)
    starts = [(0, 0)] + [(k, foot) for k, foot in strikes]  # (step, labels) of each step
    ends = [k for k, _ in strikes] + [len(trace.t) - 1]
    out = {name: {"nodes": list(ns), "samples": [0] * len(ns), "violations": [0] * len(ns)}
           for name, ns in nodes.items()}
    for (k0, labels), k1 in zip(starts, ends, strict=True):
        for name, ns in nodes.items():
            for i, n in enumerate(ns):
                k = k0 + int(trace.node_steps[n])
                if k >= len(trace.ctrl) or (k >= k1 and k1 == len(trace.t) - 1):
                    continue  # past the end of the replay
                if k >= k1:  # the step ended first: the swing foot reached the ground early
                    if name in gait.ends_step:
                        out[name]["samples"][i] += 1
                        out[name]["violations"][i] += 1
                    continue
                x, u = reader.state(k, labels), reader.control(k, labels)
                out[name]["samples"][i] += 1
                out[name]["violations"][i] += int(float(fns[name](x, u)) < 0)
    return {"chance_in_twin": out}
