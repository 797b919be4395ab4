"""``twinplan validate``: replay a plan in its twin under a scenario, record, measure, judge.

One draw: build the twin with the draw's parameter errors, replay, convert the simulated states
to the plan's coordinates, compute the metrics, judge them against the criteria, and record
``<name>.mcap`` (and, for the first draw, ``view.rrd``). A campaign of K draws runs on a local
process pool; draw i has its own seed (``draw_seeds``) and replays alone with ``--seed``.
"""

from __future__ import annotations

import concurrent.futures as cf
import sys
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from planner import interrupt
from planner.errors import ConfigError
from planner.ocp.plan import Plan
from validate import metrics as metrics_mod
from validate import record_mcap, record_rerun
from validate import report as report_mod
from validate.contacts import contact_events
from validate.disturbances import Disturbances
from validate.replay import plan_states_of, replay


def draw_seeds(seed: int, draws: int) -> list[int]:
    """The seed of every draw: the seed itself for one draw, else independent seeds spawned
    from it (so any draw replays alone with ``--seed`` and its seed)."""
    if draws == 1:
        return [seed]
    return [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(draws)]


_VIEWS: dict = {}  # (system, plan hash) -> plan_view, the last few plans of this process


def plan_view(system, plan: Plan, tw) -> dict:
    """The plan as the twin would show it: qpos/qvel and body poses at the nodes, and the
    actuator commands of each interval (the same for every draw: parameter errors change
    masses, friction, damping and gravity, never the kinematics)."""
    key = (system.name, plan.hash)
    if key not in _VIEWS:
        while len(_VIEWS) >= 4:
            _VIEWS.pop(next(iter(_VIEWS)))
        _VIEWS[key] = _plan_view(system, plan, tw)
    return _VIEWS[key]


def _plan_view(system, plan: Plan, tw) -> dict:
    spec = system.twin(plan.config.get("transcription", {}).get("rotation", "quat"))
    m, tmap = tw.m, tw.map
    d = mujoco.MjData(m)
    bodies = list(tmap.bodies.values())
    out = {"qpos": [], "qvel": [], "xpos": [], "xquat": [], "ctrl": []}
    for x in plan.states:
        tmap.set_state(d, spec.joints_of_state(x))
        mujoco.mj_kinematics(m, d)
        out["qpos"].append(d.qpos.copy())
        out["qvel"].append(d.qvel.copy())
        out["xpos"].append(d.xpos[bodies].copy())
        out["xquat"].append(d.xquat[bodies].copy())
    out["ctrl"] = [tmap.ctrl(spec.actuators_of_control(u, 0)) for u in plan.controls]
    return {k: np.array(v) for k, v in out.items()}


@dataclass(frozen=True)
class DrawResult:
    index: int
    seed: int
    status: str
    passed: bool
    criteria: dict
    metrics: dict
    files: dict  # name -> path
    sim_state_sha256: str | None  # of the recorded /sim/state stream; None when not recorded
    disturbances: dict


def run_draw(system, plan: Plan, scenario, seed: int, index: int, out_dir: Path,
             mcap_name: str | None, rrd_name: str | None, metadata: dict) -> DrawResult:
    """Replay, measure, judge and record one draw into ``out_dir`` (without ``mcap_name``:
    measure and judge only, as a sweep of many draws does)."""
    from validate.scenario import for_plan

    scenario = for_plan(scenario, plan)
    dist = Disturbances(scenario.disturbances, seed)
    recording = mcap_name is not None
    trace, tw = replay(system, plan, dist, scenario.settings.run_on, scenario.settings.cycles,
                       contacts=recording)
    twin = system.twin(plan.config.get("transcription", {}).get("rotation", "quat"))
    nodes = metrics_mod.on_plan_grid(trace, len(plan.t))
    pv = plan_view(system, plan, tw)
    metrics = metrics_mod.compute(plan, trace, plan_states_of(trace, system, plan, tw.map, nodes),
                                  twin, tw.m, pv["qpos"], pv["qvel"])
    verdict = metrics_mod.judge(metrics, twin.criteria, scenario.criteria)
    if not recording:
        return DrawResult(index, seed, trace.status, verdict.passed, verdict.criteria, metrics,
                          {}, None, trace.disturbance_report)
    X_sim = plan_states_of(trace, system, plan, tw.map)
    body_names = list(tw.map.bodies)
    events = sorted(trace.events + contact_events(trace, tw.m))
    trace.events = events
    meta = dict(metadata)
    meta["draw"] = {"index": index, "seed": seed, "timestep_s": trace.timestep,
                    "disturbances": trace.disturbance_report}
    meta["names"] = {"state": list(plan.state_names), "control": list(plan.control_names),
                     "bodies": body_names}
    files = {}
    mcap_path = out_dir / mcap_name
    recorder = record_mcap.write(mcap_path, meta, plan, pv, trace, X_sim, body_names,
                                 {"passed": verdict.passed, **{k: v["value"] for k, v in
                                                               verdict.criteria.items()}})
    files[mcap_name] = mcap_path
    if rrd_name:  # the first draw also gets the viewer recording and the report's figure
        files[rrd_name] = record_rerun.write(out_dir / rrd_name, tw.m, tw.map.bodies, plan, pv,
                                             trace, X_sim, events, f"{mcap_name}")
        png = out_dir / "report.png"
        report_mod.figure(png.with_name("report.png.partial"), plan, trace.t, X_sim, twin,
                          metrics, scenario.settings.cycles)
        files["report.png"] = png.with_name("report.png.partial").replace(png)
    return DrawResult(index, seed, trace.status, verdict.passed, verdict.criteria, metrics,
                      {k: str(v) for k, v in files.items()},
                      recorder.hashes["/sim/state"].hexdigest(), trace.disturbance_report)


def result_to_json(r: DrawResult) -> dict:
    """A draw's result as plain JSON values (numpy scalars and arrays converted)."""
    import json
    from dataclasses import asdict

    return json.loads(report_mod.dumps(asdict(r)))


def result_from_json(d: dict) -> DrawResult:
    return DrawResult(**d)


def _draw_job(args) -> DrawResult:
    system_name, plan_path, scenario, seed, index, out_dir, mcap_name, rrd_name, meta = args
    from planner import systems

    return run_draw(systems.get(system_name), Plan.load(plan_path), scenario, seed, index,
                    Path(out_dir), mcap_name, rrd_name, meta)


def campaign(system, plan_path: Path, scenario, seeds: list[int], out_dir: Path, metadata: dict,
             jobs: int, progress: bool, record: str = "all", scheduler: str | None = None,
             on_result=None, done: dict | None = None) -> list[DrawResult]:
    """Every draw, on ``jobs`` local processes or on the Dask cluster at ``scheduler``; draw 0
    also writes ``view.rrd``. ``record``: "all" draws get their MCAP, only the "first", or
    "none" (measured and judged only). ``on_result`` is called with each draw as it finishes;
    draws in ``done`` (index → result, from an interrupted run) are not run again."""
    width = len(str(len(seeds) - 1))
    done = done or {}

    def mcap(i: int) -> str | None:
        if record == "none" or (record == "first" and i > 0):
            return None
        return "replay.mcap" if len(seeds) == 1 else f"draw-{i:0{width}d}.mcap"

    work = [(system.name, str(plan_path), scenario, s, i, str(out_dir), mcap(i),
             "view.rrd" if i == 0 and record != "none" else None, metadata)
            for i, s in enumerate(seeds) if i not in done]
    fresh = _run(work, jobs, progress, scheduler, on_result, len(done))
    return sorted([*done.values(), *fresh], key=lambda r: r.index)


def sweep(system, plan_path: Path, scenarios: list, seeds: list[int], jobs: int,
          progress: bool) -> list[list[DrawResult]]:
    """Every scenario on the same seeds, measured and judged without recording, on one pool."""
    work = [(system.name, str(plan_path), sc, s, i, "", None, None, {})
            for sc in scenarios for i, s in enumerate(seeds)]
    results = _run(work, jobs, progress)
    n = len(seeds)
    return [results[j * n:(j + 1) * n] for j in range(len(scenarios))]


def _run(work: list, jobs: int, progress: bool, scheduler: str | None = None,
         on_result=None, already: int = 0) -> list[DrawResult]:
    """The draws of ``work`` in its order, computed serially, on a local process pool, or on
    a Dask cluster; each result is handed to ``on_result`` as soon as it is in."""
    out: list = [None] * len(work)
    got: list[DrawResult] = []

    def take(pos: int, r: DrawResult) -> None:
        out[pos] = r
        got.append(r)
        if on_result is not None:
            on_result(r)
        _progress(progress, already + len(got), already + len(work), got)

    if scheduler:
        _run_dask(work, scheduler, take)
    elif len(work) <= 1 or jobs <= 1:
        for pos, w in enumerate(work):
            take(pos, _draw_job(w))
    else:
        with cf.ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = {pool.submit(_draw_job, w): pos for pos, w in enumerate(work)}
            try:
                for f in cf.as_completed(futures):
                    take(futures[f], f.result())
            except BaseException:
                pool.shutdown(wait=False, cancel_futures=True)  # a stop: no new draws
                raise
    return out


def _run_dask(work: list, scheduler: str, take) -> None:
    """On an existing Dask cluster (``distributed``), its workers running ``_draw_job``."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ConfigError("--scheduler needs Dask's distributed package: pip install "
                          "'twinplan[cluster]'") from None
    try:
        client = Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as e:
        raise ConfigError(f"--scheduler {scheduler}: cannot reach the Dask scheduler "
                          f"({' '.join(str(e).split())})") from None
    try:
        futures = client.map(_draw_job, work, pure=False)
        pos = {f.key: i for i, f in enumerate(futures)}
        for f in as_completed(futures):
            take(pos[f.key], f.result())
    finally:
        client.close()


def _progress(on: bool, i: int, n: int, results) -> None:
    interrupt.check()
    if not on:
        return
    passed = sum(r.passed for r in results)
    bar = "#" * (30 * i // n)
    sys.stderr.write(f"\r  draws [{bar:<30s}] {i}/{n}  passed {passed}")
    if i == n:
        sys.stderr.write("\n")
    sys.stderr.flush()


def aggregate(results: list[DrawResult]) -> dict:
    """Rates with Wilson 95% intervals, and the spread of each criterion's value."""
    n = len(results)
    passed = sum(r.passed for r in results)
    diverged = sum(r.status == "diverged" for r in results)
    out = {"draws": n, "passed": passed, "pass_rate": passed / n,
           "pass_rate_ci95": metrics_mod.wilson(passed, n), "diverged": diverged,
           "diverged_rate_ci95": metrics_mod.wilson(diverged, n), "criteria": {}}
    for name in results[0].criteria:
        values = np.array([r.criteria[name]["value"] if r.criteria[name]["value"] is not None
                           else np.nan for r in results], dtype=float)
        ok = sum(r.criteria[name]["passed"] for r in results)
        finite = values[np.isfinite(values)]
        out["criteria"][name] = {
            "passed": ok, "pass_rate_ci95": metrics_mod.wilson(ok, n),
            "median": float(np.median(finite)) if len(finite) else None,
            "p95": float(np.percentile(finite, 95)) if len(finite) else None,
            "max": float(finite.max()) if len(finite) else None}
    return out

