"""Contact events of a replay: when each pair of geoms starts and stops touching.

A stiff contact resting at the edge of penetration can drop out for a single timestep and come
back (the compass gait's stance foot late in stance: measured 230 such one-step drop-outs in
three steps at 0.2 ms), so a gap shorter than ``debounce_s`` does not end a contact. A touch
of any length starts one: a brief scuff is evidence, a drop-out of one step is not.
"""

from __future__ import annotations

import mujoco
import numpy as np

DEBOUNCE_S = 0.002  # chosen: ten steps of the finest twin timestep (0.2 ms), below any gait phase


def pair_timelines(trace) -> dict[tuple[int, int], np.ndarray]:
    """For every geom pair that ever touched, a boolean per step: touching in that step."""
    K = len(trace.contact_counts)
    step_of = np.repeat(np.arange(K), trace.contact_counts)
    pairs = np.sort(trace.contact_geoms, axis=1)
    out = {}
    for pair in {tuple(p) for p in pairs.tolist()}:
        on = np.zeros(K, dtype=bool)
        on[step_of[(pairs == pair).all(axis=1)]] = True
        out[pair] = on
    return out


def close_gaps(on: np.ndarray, max_gap: int) -> np.ndarray:
    """``on`` with every run of False shorter than ``max_gap`` between two Trues filled."""
    on = on.copy()
    idx = np.flatnonzero(on)
    if len(idx) < 2:
        return on
    gaps = np.flatnonzero((np.diff(idx) > 1) & (np.diff(idx) - 1 < max_gap))
    for g in gaps:
        on[idx[g] + 1:idx[g + 1]] = True
    return on


def contact_events(trace, m: mujoco.MjModel, debounce_s: float = DEBOUNCE_S) -> list:
    """(t, "INFO", text) whenever a pair of geoms starts or stops touching."""
    gap = max(round(debounce_s / trace.timestep), 1) if trace.timestep else 1
    out = []
    for (g1, g2), on in sorted(pair_timelines(trace).items()):
        on = close_gaps(on, gap)
        name = f"{_geom(m, g1)}–{_geom(m, g2)}"
        change = np.diff(np.concatenate([[0], on.astype(int), [0]]))
        out += [(float(trace.t[k]), "INFO", f"contact {name} starts")
                for k in np.flatnonzero(change == 1)]
        out += [(float(trace.t[k]), "INFO", f"contact {name} ends")
                for k in np.flatnonzero(change == -1) if k < len(on)]  # else: touching at the end
    return sorted(out)


def phase_events(plan, trace) -> list:
    """(t, "INFO", text) where each of a multi-phase plan's phases begins in each cycle the
    twin ran, on the replay's own clock (a gait's cycle restarts at the twin's touchdown,
    ``Trace.cycle``): the planned schedule beside the contact events."""
    if len(plan.phases) < 2 or trace.cycle is None or not len(trace.node_steps):
        return []
    cyc = np.asarray(trace.cycle)
    out = []
    for s in np.flatnonzero(np.diff(np.r_[-1, cyc]) != 0):
        for ph in plan.phases:
            k = s + int(trace.node_steps[ph.start])
            if k < len(cyc) and cyc[k] == cyc[s]:
                out.append((float(trace.t[k]), "INFO", f"plan: {ph.name} phase begins "
                            f"(cycle {int(cyc[s])})"))
    return out


def normal_force_on(trace, geom: int) -> np.ndarray:
    """(K,) the normal (world z) force the contacts of ``geom`` bear at each step, as the
    support it receives."""
    step_of = np.repeat(np.arange(len(trace.contact_counts)), trace.contact_counts)
    g = trace.contact_geoms
    sign = np.where(g[:, 1] == geom, 1.0, np.where(g[:, 0] == geom, -1.0, 0.0))
    return np.bincount(step_of, weights=sign * trace.contact_force[:, 2],
                       minlength=len(trace.contact_counts))


def _geom(m: mujoco.MjModel, g: int) -> str:
    return mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom {g}"
