"""``twinplan validate``: replay a plan in its twin under a scenario, record, measure, judge.

One draw: build the twin with the draw's parameter errors, replay, convert the simulated states
to the plan's coordinates, compute the metrics, judge them against the criteria, and record
``<name>.mcap`` (and, for the first draw, ``view.rrd``). A campaign of K draws runs on a local
process pool; draw i has its own seed (``draw_seeds``) and replays alone with ``--seed``.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from planner import interrupt
from planner.errors import ConfigError
from planner.ocp.plan import Plan
from validate import cycles, record_mcap, record_rerun
from validate import metrics as metrics_mod
from validate import report as report_mod
from validate.contacts import contact_events, phase_events, planned_feet
from validate.disturbances import Disturbances
from validate.progress import ProgressLine
from validate.replay import plan_states_of, replay


def draw_seed(seed: int, index: int, draws: int) -> int:
    """The seed of draw ``index`` of ``draws``: the seed itself for one draw, else the one
    spawned for it from the seed (``SeedSequence(seed).spawn(draws)[index]``, computed alone),
    so any draw replays alone with ``--seed`` and its seed."""
    if draws == 1:
        return seed
    return int(np.random.SeedSequence(seed, spawn_key=(index,)).generate_state(1)[0])


def draw_seeds(seed: int, draws: int) -> list[int]:
    """The seeds of all ``draws`` (for sweeps, whose draws are few)."""
    return [draw_seed(seed, i, draws) for i in range(draws)]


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
    spec = system.twin(plan.rotation)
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
             mcap_name: str | None, rrd_name: str | None, metadata: dict,
             publish: bool = True) -> DrawResult:
    """Replay, measure, judge and record one draw into ``out_dir`` (without ``mcap_name``:
    measure and judge only, as a sweep of many draws does). With ``publish`` false the MCAP
    stays complete under its ``.partial`` name: a campaign publishes it only once the draw is
    in its log, so that a draw whose file has its final name is never run again."""
    from validate.scenario import for_plan

    scenario = for_plan(scenario, plan)
    dist = Disturbances(scenario.disturbances, seed)
    recording = mcap_name is not None
    trace, tw = replay(system, plan, dist, scenario.settings.run_on, scenario.settings.cycles,
                       contacts=recording)
    twin = system.twin(plan.rotation)
    nodes = metrics_mod.on_plan_grid(trace, len(plan.t))
    pv = plan_view(system, plan, tw)
    metrics = metrics_mod.compute(plan, trace, plan_states_of(trace, system, plan, tw.map, nodes),
                                  twin, tw.m, pv["qpos"], pv["qvel"])
    verdict = metrics_mod.judge(metrics, twin.criteria_for(plan), scenario.criteria)
    if not recording:
        return DrawResult(index, seed, trace.status, verdict.passed, verdict.criteria, metrics,
                          {}, None, trace.disturbance_report)
    X_sim = plan_states_of(trace, system, plan, tw.map)
    body_names = list(tw.map.bodies)
    events = sorted(trace.events + contact_events(trace, tw.m) + phase_events(plan, trace))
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
                                                               verdict.criteria.items()}},
                                 publish)
    files[mcap_name] = mcap_path
    if rrd_name:  # the first draw also gets the viewer recording and the report's figure
        clock = cycles.on_twin_clock(plan, trace, scenario.settings.cycles)
        track = {"t": clock.t, "states": clock.states, "t_controls": clock.t_controls,
                 "controls": clock.controls, **cycles.ghost(system, plan, trace, tw, clock)}
        signals = {name: (clock.t[clock.within],
                          fn(clock.states[clock.within], X_sim[clock.rows[clock.within]]))
                   for name, (fn, _, _) in twin.errors.items()}
        strikes = ((metrics["heel_strike_times_s"], metrics["heel_strike_errors"],
                    plan.state_names) if twin.gait else None)
        files[rrd_name] = record_rerun.write(
            out_dir / rrd_name, tw.m, tw.map.bodies, plan, track, trace, X_sim, events,
            f"{mcap_name}", twin.reset_geoms or planned_feet(plan), signals, strikes,
            twin.gait.trunk if twin.gait else None)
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
    _, plan_path, scenario, seed, index, out_dir, mcap_name, rrd_name, meta, publish = args
    from planner import systems

    plan = Plan.load(plan_path)
    return run_draw(systems.of_plan(plan), plan, scenario, seed, index, Path(out_dir),
                    mcap_name, rrd_name, meta, publish)


def campaign(system, plan_path: Path, scenario, seed: int, draws: int, out_dir: Path,
             metadata: dict, jobs: int, progress: bool, record: str = "all",
             scheduler: str | None = None, on_result=None, done=()) -> None:
    """Every draw of a campaign of ``draws`` from the root ``seed``, on ``jobs`` local processes
    or on the Dask cluster at ``scheduler``, each result handed to ``on_result`` as it comes
    in (results are not kept: memory does not grow with the draws); draw 0 also writes
    ``view.rrd``. ``record``: "all" draws get their MCAP, only the "first", or "none"
    (measured and judged only). Draws in ``done`` (from an interrupted run) are not run. With
    ``on_result`` a draw's MCAP is left under its ``.partial`` name for ``on_result`` to
    publish once it has recorded the draw (``record_mcap.publish_file``)."""
    width = len(str(draws - 1))

    def mcap(i: int) -> str | None:
        if record == "none" or (record == "first" and i > 0):
            return None
        return "replay.mcap" if draws == 1 else f"draw-{i:0{width}d}.mcap"

    work = ((system.name, str(plan_path), scenario, draw_seed(seed, i, draws), i, str(out_dir),
             mcap(i), "view.rrd" if i == 0 and record != "none" else None, metadata,
             on_result is None)
            for i in range(draws) if i not in done)
    _run(work, draws - len(done), jobs, progress, scheduler,
         None if on_result is None else lambda _, r: on_result(r), len(done))


def sweep(system, plan_path: Path, scenarios: list, seeds: list[int], jobs: int,
          progress: bool) -> list[list[DrawResult]]:
    """Every scenario on the same seeds, measured and judged without recording, on one pool."""
    work = [(system.name, str(plan_path), sc, s, i, "", None, None, {}, True)
            for sc in scenarios for i, s in enumerate(seeds)]
    results: list = [None] * len(work)

    def keep(pos: int, r: DrawResult) -> None:
        results[pos] = r

    _run(iter(work), len(work), jobs, progress, on_result=keep)
    n = len(seeds)
    return [results[j * n:(j + 1) * n] for j in range(len(scenarios))]


IN_FLIGHT = 2  # draws queued per worker: chosen, to keep every worker busy and little queued


def _run(work, total: int, jobs: int, progress: bool, scheduler: str | None = None,
         on_result=None, already: int = 0) -> None:
    """The draws of the iterator ``work`` (``total`` of them), computed serially, on a local
    process pool, or on a Dask cluster, with at most ``IN_FLIGHT`` per worker submitted at a
    time; each result is handed to ``on_result`` as soon as it is in."""
    count = {"in": 0, "passed": 0}
    line = ProgressLine("draws", progress, already)

    def take(pos: int, r: DrawResult) -> None:
        count["in"] += 1
        count["passed"] += bool(r.passed)
        if on_result is not None:
            on_result(pos, r)
        interrupt.check()
        line(already + count["in"], already + total, f"passed {count['passed']}")

    if scheduler:
        _run_dask(work, scheduler, take)
    elif total <= 1 or jobs <= 1:
        for pos, w in enumerate(work):
            take(pos, _draw_job(w))
    else:
        with cf.ProcessPoolExecutor(max_workers=jobs, initializer=_die_with_parent,
                                    initargs=(os.getpid(),)) as pool:
            pending: dict = {}
            try:
                for pos, w in enumerate(work):
                    pending[pool.submit(_draw_job, w)] = pos
                    if len(pending) >= IN_FLIGHT * jobs:
                        finished, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
                        for f in finished:
                            take(pending.pop(f), f.result())
                for f in cf.as_completed(list(pending)):
                    take(pending.pop(f), f.result())
            except BaseException:
                # a stop: no new draws, and the draws in flight end now, their workers killed
                # (a CI runner or an orchestrator kills a few seconds after its SIGTERM); what
                # they were writing stays under its .partial name, for resume to redo
                pool.shutdown(wait=False, cancel_futures=True)
                _kill_workers()
                raise


def _kill_workers() -> None:
    """SIGKILL this process's worker processes still running (the pool's: the executor's own
    shutdown would wait for the draws in flight to finish)."""
    children = multiprocessing.active_children()
    for proc in children:
        proc.kill()
    for proc in children:
        proc.join()


def _die_with_parent(parent: int) -> None:
    """A pool worker ends when the campaign's process dies, even by SIGKILL: Linux sends it
    SIGKILL then (``PR_SET_PDEATHSIG``); elsewhere, and should the parent be gone already, a
    thread watching the parent ends it within a second."""
    import ctypes
    import signal
    import threading
    import time

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    if os.getppid() != parent:
        os._exit(1)
    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _run_dask(work, scheduler: str, take) -> None:
    """On an existing Dask cluster (``distributed``), its workers running ``_draw_job``, with
    at most ``IN_FLIGHT`` draws per worker thread submitted at a time."""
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
        width = max(sum(client.nthreads().values()), 1) * IN_FLIGHT
        queue, pos = as_completed(), {}
        for i, w in enumerate(work):
            f = client.submit(_draw_job, w, pure=False)
            pos[f.key] = i
            queue.add(f)
            if queue.count() >= width:
                done = next(queue)
                take(pos.pop(done.key), done.result())
        for f in queue:
            take(pos.pop(f.key), f.result())
    finally:
        client.close()


