"""Contact events of a replay: when each pair of geoms starts and stops touching.

A stiff contact resting at the edge of penetration can drop out for a single timestep and come
back (a stance foot late in stance, its load falling: measured 230 such one-step drop-outs in
three steps at 0.2 ms), so a gap shorter than ``debounce_s`` does not end a contact. A touch
of any length starts one: a brief scuff is evidence, a drop-out of one step is not.
"""

from __future__ import annotations

import mujoco
import numpy as np

from planner.ocp.complementarity import stances_by_geom

# what ``schedule_metrics`` measures, as criteria may name it
SCHEDULE_METRICS = ("max_touchdown_time_error", "max_lift_off_time_error", "stance_count_error")
DEBOUNCE_S = 0.002  # chosen: 20 steps of the finest twin timestep (0.1 ms), below any gait phase
# chosen: a flight shorter than 10 ms is a bounce within a stance, not a hop (a planned phase
# lasts at least 20 ms; a stiff foot contact bounces 2.6 ms at a 1.2 m/s touchdown)
BOUNCE_S = 0.01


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
    if trace.cycle is None:
        return _stance_events(plan)
    if len(plan.phases) < 2 or not len(trace.node_steps):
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


def _stance_events(plan) -> list:
    """(t, "INFO", text) at each planned touchdown and lift-off of a plan that is not a
    gait's (a plan's first stance from its start and last to its end are not events)."""
    if len(plan.phases) < 2 and not plan.extra.get("complementarity"):
        return []
    out = []
    for name, stances in planned_stances(plan).items():
        for down, up in stances:
            if down > plan.t[0]:
                out.append((float(down), "INFO", f"plan: {name} touches down"))
            if up < plan.t[-1]:
                out.append((float(up), "INFO", f"plan: {name} lifts off"))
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


def planned_stances(plan) -> dict[str, list[tuple[float, float]]]:
    """Per contact the plan's stances [(touchdown, lift-off), …]: a one-phase contact-implicit
    plan's as its solver found them (``extra.complementarity``), a multi-phase plan's (one on
    a contact schedule among them) as the runs of phases that hold the contact."""
    found = (plan.extra.get("complementarity") or {}).get("contacts")
    if found and len(plan.phases) > 1:
        runs = _phase_runs(plan)
        return {c.get("geom", name): runs.get(c.get("geom", name), [])
                for name, c in found.items()}
    if found:
        return stances_by_geom(found)
    return _phase_runs(plan)


def _phase_runs(plan) -> dict[str, list[tuple[float, float]]]:
    """Per contact the runs of the plan's phases that hold it."""
    out: dict[str, list] = {}
    for ph in plan.phases:
        t0, t1 = float(plan.t[ph.start]), float(plan.t[ph.stop])
        for name in ph.contacts:
            runs = out.setdefault(name, [])
            if runs and abs(runs[-1][1] - t0) < 1e-12:
                runs[-1] = (runs[-1][0], t1)
            else:
                runs.append((t0, t1))
    return out


def planned_feet(plan) -> tuple[str, ...]:
    """The geoms a contact-implicit plan plans contacts of, in order."""
    found = (plan.extra.get("complementarity") or {}).get("contacts") or {}
    return tuple(dict.fromkeys(c.get("geom", name) for name, c in found.items()))


def planned_normal_force(plan, geom: str) -> np.ndarray | None:
    """The plan's normal force on ``geom`` per interval (its points' forces summed), or None
    where the plan plans none on it."""
    forces = plan.extra.get("contact_forces") or {}
    found = (plan.extra.get("complementarity") or {}).get("contacts") or {}
    parts = [f["normal"] for name, f in forces.items()
             if (found.get(name) or {}).get("geom", name) == geom]
    return np.sum(parts, axis=0) if parts else None


def twin_stances(trace, m: mujoco.MjModel, geom: str,
                 debounce_s: float = DEBOUNCE_S) -> list[tuple[float, float]]:
    """The stances of a geom in the replay: runs of steps in which it touches anything."""
    g = m.geom(geom).id
    on = np.zeros(len(trace.contact_counts), dtype=bool)
    for pair, touching in pair_timelines(trace).items():
        if g in pair:
            on |= touching
    on = close_gaps(on, max(round(debounce_s / trace.timestep), 1) if trace.timestep else 1)
    change = np.diff(np.concatenate([[0], on.astype(int), [0]]))
    starts, ends = np.flatnonzero(change == 1), np.flatnonzero(change == -1)
    t = np.asarray(trace.t)
    return [(float(t[a]), float(t[min(b, len(t) - 1)])) for a, b in zip(starts, ends,
                                                                         strict=True)]


def schedule_metrics(plan, trace, m: mujoco.MjModel) -> dict:
    """The twin's contact schedule against the plan's, for plans that are not a walker's:
    per contact the planned and simulated stances, each touchdown's and lift-off's time error
    (simulated − planned, stances matched in order; the first touchdown and the last lift-off
    are left out where the plan starts or ends standing), and how many stances the twin made
    more or fewer."""
    if len(plan.phases) < 2 and not plan.extra.get("complementarity"):
        return {}  # one phase, one contact state: no schedule to keep
    out, touch, lift, count = {}, [], [], 0
    horizon = float(plan.t[-1])
    for name, planned in planned_stances(plan).items():
        if name not in {m.geom(i).name for i in range(m.ngeom)}:
            continue
        sim = [s for s in twin_stances(trace, m, name, BOUNCE_S) if s[0] <= horizon + 1e-9]
        down, up = [], []
        for p, s in zip(planned, sim, strict=False):
            if p[0] > plan.t[0]:
                down.append(s[0] - p[0])
            if p[1] < horizon:
                up.append(min(s[1], horizon) - p[1])
        out[name] = {"planned": [list(p) for p in planned], "twin": [list(s) for s in sim],
                     "touchdown_errors_s": down, "lift_off_errors_s": up}
        touch += down
        lift += up
        count = max(count, abs(len(sim) - len(planned)))
    if not out:
        return {}
    return {"contact_schedule": out,
            "max_touchdown_time_error": float(np.max(np.abs(touch))) if touch else 0.0,
            "max_lift_off_time_error": float(np.max(np.abs(lift))) if lift else 0.0,
            "stance_count_error": float(count)}
