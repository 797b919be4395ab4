"""A sweep of one task parameter over a grid, by continuation (the thesis's chapter-6 study:
cost of transport against speed, walking and running, rigid and series-elastic).

A system declares its sweep (``System.sweep``): the key swept, its grid and the curves, each a
task preset with overrides (a gait and an actuation). A curve is solved first at its start
value from the naive guess (the task's whole staged pipeline), then outwards on both sides,
each point from its converged neighbour's gait, node for node (the task's last stage alone).
A point whose warm-started solve fails is retried from the naive guess; two failed points in a
row end that side of the curve (the points beyond are reported as not attempted). Curves run
on a process pool (IPOPT's MUMPS is not thread-safe), a curve's points in order in one worker;
each solve prints a line on stderr as it ends.

Each converged point is read from its plan's energy ledger (``planner.ocp.ledger``): the cost
of transport by positive motor work and by positive electrical work, step length and time,
peak motor power, the springs' share of the energy put into the motion, and the ledger's
residual; and from its solve: IPOPT's iterations and time, and the Floquet spectral radius.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planner.pool import solve_all

LEDGER_FIELDS = ("cot_positive_work", "cot_electrical", "distance", "period", "peak_power",
                 "spring_share", "positive_work", "negative_work", "electrical_work",
                 "damping_losses", "impact_losses", "contact_work", "discretisation",
                 "residual")
FAILURES_TO_STOP = 2
# chosen: a phase shorter than this is an instant (two of the twin's 0.5 ms steps)
INSTANT = 1e-3  # s


@dataclass(frozen=True)
class Curve:
    """One curve of a sweep, a ``gait`` of an ``actuation``: ``task`` preset with
    ``overrides``, first solved at the grid value nearest ``start``."""

    gait: str
    actuation: str
    task: str
    overrides: tuple[str, ...]
    start: float

    @property
    def name(self) -> str:
        return f"{self.gait}/{self.actuation}"


@dataclass(frozen=True)
class Sweep:
    key: str  # a configuration key, e.g. task.speed
    values: tuple[float, ...]
    curves: tuple[Curve, ...]
    unit: str = ""
    settings: tuple[str, ...] = ()  # overrides of every solve (time limits)
    legs: int = 0  # a legged gait's legs: each row then reads its contact timing


def order(values, start: float) -> tuple[int, list[int], list[int]]:
    """The start index and the indices above and below it, outwards."""
    i0 = int(np.argmin(np.abs(np.asarray(values) - start)))
    return i0, list(range(i0 + 1, len(values))), list(range(i0 - 1, -1, -1))


def _row(curve: Curve, value: float, outcome, started: str, wall: float,
         sweep_legs: int = 0) -> dict:
    r = outcome.result
    row = {"curve": curve.name, "value": value, "status": r.status.value,
           "converged": bool(r.status.converged), "started_from": started,
           "iterations": r.iterations, "solve_wall_s": r.wall_s, "wall_s": wall,
           "cost": r.cost}
    extra = outcome.plan.extra
    books = extra.get("energy_ledger") or {}
    for k in LEDGER_FIELDS:
        row[k] = books.get(k)
    row["residual_relative"] = (abs(books["residual"]) / books["positive_work"]
                                if books.get("positive_work") else None)
    row["spectral_radius"] = (extra.get("periodic") or {}).get("spectral_radius")
    row["validity"] = _validity(extra.get("validity"))
    if sweep_legs:
        row.update(contact_timing(outcome.plan, sweep_legs))
    return row


def contact_timing(plan, legs: int) -> dict:
    """How a gait uses its feet, read from its plan's phases (their durations and active
    contacts), whatever preset started it: the time with two or more contacts (double
    support) and with none (flight), the duty factor (the mean fraction of the cycle each of
    the ``legs`` is on the ground: Σ T_p |contacts_p| / (legs T), for a half-cycle whose legs
    swap by symmetry as for a whole one), and the gait that makes: a walk (double support, no
    flight), a run (flight, no double support), an instant transfer (neither: one foot leaves
    as the other lands) or both (a phase of each)."""
    t = np.asarray(plan.t, dtype=float)
    durations = [(float(t[p.stop] - t[p.start]), len(p.contacts)) for p in plan.phases]
    total = sum(d for d, _ in durations)
    double = sum(d for d, n in durations if n >= 2)
    flight = sum(d for d, n in durations if n == 0)
    gait = {(True, False): "walk", (False, True): "run", (False, False): "instant transfer",
            (True, True): "walk and run"}[(double > INSTANT, flight > INSTANT)]
    return {"double_support_s": double, "flight_s": flight,
            "duty_factor": sum(d * n for d, n in durations) / (legs * total) if total else None,
            "gait_measured": gait}


def _validity(v: dict | None) -> dict | None:
    """What a study row keeps of a plan's validity check (``planner.ocp.validity``)."""
    if v is None:
        return None
    return {"passed": v["passed"], "failed": v["failed"], "force": v["force"],
            "impulse": v["impulse"], "worst_between_nodes": v["path"]}


def recheck(doc: dict, plans: Path, legs: int = 0) -> dict:
    """A study's ``doc`` (its ``study.json``) with every converged point's validity checked
    again from its plan in ``plans`` (``plan_name``), as the study run would have, and with
    ``legs`` its contact timing read again."""
    from planner import systems
    from planner.ocp import validity
    from planner.ocp.plan import Plan
    from planner.planning import config_of_plan, segments_of

    system = systems.get(doc["system"])
    points = []
    for row in doc["points"]:
        row = dict(row)
        if row["converged"]:
            path = plans / plan_name(row)
            plan = Plan.load(path)
            config = config_of_plan(plan, system, str(path))
            problem = system.build(config).problem
            p = np.concatenate([np.atleast_1d(q.value) for q in problem.parameters]) \
                if problem.parameters else np.zeros(0)
            row["validity"] = _validity(validity.check(problem, segments_of(plan), p))
            if legs:
                row.update(contact_timing(plan, legs))
        points.append(row)
    return {**doc, "points": points}


def solve_from(system, config, segments):
    """The task's last stage alone, started from a neighbouring gait's segments."""
    from planner.planning import Outcome, plan_of, solve_transcription, transcribe

    stage_config = system.stages(config)[-1].config if system.stages else config
    tr = transcribe(stage_config, system.build(stage_config))
    for seg in segments:
        tr.set_guess(seg.phase, seg.states, seg.controls, seg.duration)
    result = solve_transcription(tr, stage_config)
    return Outcome(plan_of(system, stage_config, tr, result), result)


def run_curve(args: tuple) -> list[dict]:
    """Every point of one curve, in continuation order; runs in a worker process. Returns the
    rows, each with its plan where it converged."""
    from planner import systems
    from planner.planning import plan_task, segments_of

    system_name, sweep, curve, extra, out_dir = args
    system = systems.get(system_name)
    values = sweep.values

    def config_at(v):
        return system.load_config(curve.task, [*curve.overrides, *sweep.settings, *extra,
                                                f"{sweep.key}={v}"])

    def attempt(v, neighbour):
        tries = ([("neighbour", lambda: solve_from(system, config_at(v), neighbour))]
                 if neighbour is not None else []) + \
            [("naive", lambda: plan_task(system, config_at(v)))]
        for started, solve in tries:
            t0 = time.perf_counter()
            outcome = solve()
            row = _row(curve, v, outcome, started, time.perf_counter() - t0, sweep.legs)
            print(f"  {curve.name} {sweep.key}={v} from the {started} guess: {row['status']}, "
                  f"{row['iterations']} iterations, {row['wall_s']:.0f} s", file=sys.stderr,
                  flush=True)
            if outcome.result.status.converged:
                if out_dir is not None:  # kept as it is found: a study stopped keeps its gaits
                    outcome.plan.save(Path(out_dir) / plan_name(row))
                return row, outcome.plan
        return row, None

    rows = []
    i0, above, below = order(values, curve.start)
    first, plan0 = attempt(values[i0], None)
    rows.append((first, plan0))
    for side in (above, below):
        neighbour = segments_of(plan0) if plan0 is not None else None
        failed = 0
        for i in side:
            if failed >= FAILURES_TO_STOP:
                rows.append(({"curve": curve.name, "value": values[i],
                              "status": "not_attempted", "converged": False}, None))
                continue
            row, plan = attempt(values[i], neighbour)
            rows.append((row, plan))
            if plan is not None:
                neighbour, failed = segments_of(plan), 0
            else:
                failed += 1
    return rows


def plan_name(row: dict) -> str:
    """The file a converged point's plan is saved as."""
    return f"plan.{row['curve'].replace('/', '-')}-{row['value']:.2f}.json"


def run_sweep(system_name: str, sweep: Sweep, jobs: int, extra: tuple[str, ...] = (),
              progress=None, out_dir=None) -> list[tuple[dict, object]]:
    """Every curve of ``sweep`` on ``jobs`` processes; rows sorted by curve and value. With
    ``out_dir``, each converged point's plan is saved there as it converges (``plan_name``)."""
    work = [(system_name, sweep, c, extra, out_dir) for c in sweep.curves]
    out = [row for rows in solve_all(run_curve, work, jobs, progress) for row in rows]
    names = [c.name for c in sweep.curves]
    return sorted(out, key=lambda r: (names.index(r[0]["curve"]), r[0]["value"]))
