"""A repeated plan on the twin's clock: cycle c of the plan laid out from the first state of
the twin's cycle c, as the replay restarts the controls (at each heel strike the twin makes
for a walker, at each multiple of the horizon otherwise), so that plan and twin are compared
cycle by cycle over the whole replay — the views and plots, not only the first cycle.

The twin's states are read back in each cycle's labels (``replay.plan_states_of``: a walker's
stance and swing legs swap every step), so the repeated plan and the twin share the plan's
labels throughout; a walker's ghost is drawn in the twin's own labels of that cycle and stands
on the foot the twin struck with.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass(frozen=True)
class PlanOnTwinClock:
    """Every started cycle's copy of the plan, concatenated (C cycles, N + 1 nodes each)."""

    cycles: np.ndarray  # (C,) the cycle indices shown
    start_steps: np.ndarray  # (C,) the twin's first state of each cycle
    t: np.ndarray  # (C (N + 1),) the nodes' times on the twin's clock
    states: np.ndarray  # (C (N + 1), nx)
    t_controls: np.ndarray  # (C N,)
    controls: np.ndarray  # (C N, nu)
    rows: np.ndarray  # (C (N + 1),) the twin's state at each node (clipped to the replay)
    within: np.ndarray  # (C (N + 1),) whether that state is still in the node's cycle


def start_steps(trace, cycles: int) -> np.ndarray:
    """The first state of each plan cycle the twin began, at most ``cycles`` of them."""
    if trace.cycle is None or cycles <= 1:
        return np.zeros(1, dtype=np.int64)
    began = np.flatnonzero(np.diff(trace.cycle) > 0) + 1
    return np.concatenate([[0], began])[:cycles].astype(np.int64)


def on_twin_clock(plan, trace, cycles: int) -> PlanOnTwinClock:
    """The plan repeated from the start of every cycle the twin began."""
    starts = start_steps(trace, cycles)
    nodes = np.round((plan.t - plan.t[0]) / trace.timestep).astype(np.int64)
    t0 = trace.t[starts]
    rel, rel_u = plan.t - plan.t[0], plan.t[:-1] - plan.t[0]
    C = len(starts)
    ends = np.append(starts[1:], len(trace.t))  # a cycle's states end where the next begins
    rows = starts[:, None] + nodes[None, :]
    return PlanOnTwinClock(
        cycles=np.arange(C), start_steps=starts,
        t=(t0[:, None] + rel[None, :]).ravel(),
        states=np.tile(plan.states, (C, 1)),
        t_controls=(t0[:, None] + rel_u[None, :]).ravel(),
        controls=np.tile(plan.controls, (C, 1)),
        rows=np.minimum(rows, len(trace.t) - 1).ravel(),
        within=(rows < ends[:, None]).ravel())


def joints_in_labels(spec, x, labels: int) -> dict:
    """The twin's joint values of plan state ``x`` in the labels of cycle ``labels``: a gait
    of n feet relabels by a cyclic permutation R (``Twin.state_of_joints``), whose inverse is
    R applied n − 1 times."""
    n = len(spec.gait.reset_geoms) if spec.gait else 1
    y = np.asarray(x, dtype=float)
    if labels % n:
        for _ in range(n - 1):
            y = np.asarray(spec.state_of_joints(spec.joints_of_state(y), labels), dtype=float)
    return spec.joints_of_state(y)


def ghost(system, plan, trace, tw, clock: PlanOnTwinClock) -> dict:
    """``qpos``, ``xpos`` and ``xquat`` of the twin map's bodies at every node of ``clock``:
    the plan as the twin would stand in it, in the labels of the twin's cycle, moved so that at
    each cycle's start the foot the twin struck with (a walker's) stands where the twin's
    does."""
    spec = system.twin(plan.rotation)
    m, tmap = tw.m, tw.map
    d = mujoco.MjData(m)
    bodies = list(tmap.bodies.values())
    feet = [m.geom(g).id for g in spec.gait.reset_geoms] if spec.gait else []
    struck = dict(enumerate(trace.touchdowns, start=1))  # strike c starts cycle c
    out = {"qpos": [], "xpos": [], "xquat": []}
    for c, s in zip(clock.cycles, clock.start_steps, strict=True):
        labels = int(trace.cycle[s]) if trace.cycle is not None else 0
        poses = []
        for x in plan.states:
            tmap.set_state(d, joints_in_labels(spec, x, labels))
            mujoco.mj_kinematics(m, d)
            poses.append((d.qpos.copy(), d.xpos[bodies].copy(), d.xquat[bodies].copy(),
                          d.geom_xpos[feet].copy()))
        shift = np.zeros(3)
        if feet and c in struck:  # the twin's striking foot, at its cycle's first state
            foot = struck[c][1]
            d.qpos[:] = trace.qpos[s]
            mujoco.mj_kinematics(m, d)
            shift = d.geom_xpos[feet[foot]] - poses[0][3][foot]
        out["qpos"] += [q for q, _, _, _ in poses]
        out["xpos"] += [p + shift for _, p, _, _ in poses]
        out["xquat"] += [r for _, _, r, _ in poses]
    return {k: np.array(v) for k, v in out.items()}
