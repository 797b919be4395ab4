"""``twinplan validate`` and ``twinplan run`` into a run directory.

The run directory gets the plan (copied in when validating a saved one, so the run stands
alone), ``scenario.toml`` (resolved), one ``.mcap`` per replay, ``view.rrd`` for the first draw,
``report.json``, ``report.md`` with ``report.png``, and ``manifest.json`` (files and hashes,
seeds, the SHA-256 of each draw's ``/sim/state`` stream, versions, statuses). Exit codes: 0 all
criteria hold, 8 a criterion failed, 6 a single replay diverged.
"""

from __future__ import annotations

import json
import os
import shutil
import tomllib
from pathlib import Path

import numpy as np
import tomli_w

from planner import interrupt
from planner.errors import ConfigError, CriteriaNotMet, OutputError, SimulationDiverged
from planner.ocp.plan import Plan
from planner.planning import check_plan_fits, config_of_plan, problem_of, versions
from validate import report as report_mod
from validate.progress import show_steps
from validate.progress import wanted as progress_wanted
from validate.record_mcap import publish_file
from validate.rundir import RunDir
from validate.tally import Done, Tally
from validate.validation import (
    campaign,
    draw_seed,
    draw_seeds,
    result_from_json,
    result_to_json,
)


def find_plan(path: str | Path) -> Path:
    """A plan file, or the ``plan.json`` in a run directory."""
    path = Path(path)
    if path.is_dir():
        if (path / "plan.json").is_file():
            return path / "plan.json"
        if (path / "plan.failed.json").is_file():
            raise ConfigError(f"{path}: its plan failed (plan.failed.json); a failed plan is "
                              "not validated — pass the file itself to replay it anyway")
        raise ConfigError(f"{path}: no plan.json in this directory")
    if not path.is_file():
        raise ConfigError(f"{path}: no such plan file or run directory")
    return path


def require_twin(system) -> None:
    """Systems without a twin map cannot be replayed: say so in one line (exit 2)."""
    if system.twin is None:
        raise ConfigError(f"{system.name}: replay in its twin is not available yet; "
                          "use twinplan plan")


def check_campaign(system, scenario, seed: int | None, draws: int, config=None) -> int:
    """Everything about a campaign that can be checked before a run directory exists: the
    twin, the number of draws, the seed (returned, the scenario's when not given), the
    criteria's names, and the names the scenario's disturbances give, against the twin's
    MJCF (and, given the task's ``config``, the joints its plans drive)."""
    from validate import metrics as metrics_mod
    from validate.disturbances import check_names

    require_twin(system)
    if draws < 1:
        raise ConfigError(f"--draws: need at least 1, got {draws}")
    seed = scenario.settings.seed if seed is None else seed
    if seed < 0:
        raise ConfigError(f"--seed {seed}: expected a non-negative integer")
    twin = system.twin("quat")
    known = metrics_mod.criterion_names(twin)
    for name in scenario.criteria:
        if name not in known:
            raise ConfigError(f"{scenario.source}: criteria.{name}: unknown criterion (known: "
                              f"{', '.join(known)})")
    if config is not None:
        from planner.multibody.mjcf import compile_mjcf

        nx = len(problem_of(system, config).state_names)
        rotation = getattr(getattr(config, "transcription", None), "rotation", "quat")
        driven = set(system.twin(rotation).joints_of_state(np.ones(nx)))  # names only
        specs = scenario.disturbances
        if scenario.settings.claims and not _plans_noise(system, config):
            raise ConfigError(f"{scenario.source}: claims: the task ({config.task.kind}) "
                              "plans no noise model (it has no robust stage), so its plans make no "
                              "claims under noise")
        for i, (kind, spec) in enumerate(specs):
            if kind == "force_noise" and spec.intensity == "plan" and not _plans_noise(system,
                                                                                         config):
                raise ConfigError(f"{scenario.source}: disturbance[{i}].intensity: \"plan\", "
                                  f"but the task ({config.task.kind}) plans no noise model (it "
                                  "has no robust stage)")
        check_names(specs, compile_mjcf(system.mjcf), driven, scenario.source)
    if scenario.settings.claims and draws < 2:
        raise ConfigError(f"--draws: {scenario.source} judges the plan's claims from the "
                          f"campaign's rates: need at least 2 draws, got {draws}")
    return seed


def _plans_noise(system, config) -> bool:
    """Whether planning ``config`` gives a plan a noise model: a robust stage."""
    return system.stages is not None and any(s.robust is not None
                                             for s in system.stages(config))


def check_plan_for(system, plan: Plan, plan_path: Path, scenario) -> None:
    """A saved plan checked before it is replayed: the system's, with the state and control
    names its model has for the plan's own config, and every name the scenario gives found
    in the twin the plan is replayed in."""
    from validate.disturbances import Disturbances, check_names
    from validate.replay import build_twin
    from validate.scenario import for_plan

    config = config_of_plan(plan, system, str(plan_path))
    check_plan_fits(plan, system, config, str(plan_path))
    if scenario.settings.claims and "covariance" not in plan.extra:
        raise ConfigError(f"{scenario.source}: claims: {plan_path} has no noise model (it is "
                          "not a robust plan or its companion), so it makes no claims to judge")
    specs = for_plan(scenario, plan).disturbances
    tw = build_twin(system, plan, Disturbances((), 0), scenario.settings.cycles)
    check_names(specs, tw.m, set(tw.map.joints), scenario.source)


DRAWS_LOG = "draws.jsonl"  # each finished draw, one JSON line, as it comes in
CAMPAIGN = "campaign.json"  # what a resumed campaign needs: seed, draws, recording


def _checked_plan(system, plan_path: Path, scenario, seed: int | None, draws: int) -> tuple:
    """The plan at ``plan_path`` and the campaign's seed, after every check."""
    plan = Plan.load(plan_path)
    seed = check_campaign(system, scenario, seed, draws)
    check_plan_for(system, plan, plan_path, scenario)
    return plan, seed


def validate_into(run: RunDir, system, plan_path: Path, scenario, seed: int | None, draws: int,
                  jobs: int = 0, progress: bool | None = None, record: str = "all",
                  scheduler: str | None = None) -> int:
    """Validate the plan at ``plan_path`` into ``run``; returns the exit code."""
    plan, seed = _checked_plan(system, plan_path, scenario, seed, draws)
    plan_path = _adopt(run, plan_path, scenario)
    run.write_text(CAMPAIGN, json.dumps({"plan": plan_path.name, "root_seed": seed,
                                         "draws": draws, "record": record}, indent=2) + "\n")
    return _campaign_into(run, system, plan_path, plan, scenario, seed, draws, jobs, progress,
                          record, scheduler, {})


def resume_into(path: Path, jobs: int = 0, progress: bool | None = None,
                scheduler: str | None = None) -> int:
    """Finish an interrupted campaign in its own run directory, however it was stopped: the
    draws in its log whose files are all there stand; every other draw runs again with its
    recorded seed (the ``.partial`` files of unfinished work are removed first, being
    redone); the report is written from the whole log."""
    from planner import systems
    from validate import scenario as scenario_mod

    path = Path(path)
    if not (path / CAMPAIGN).is_file():
        raise ConfigError(f"{path}: not a campaign's run directory (no {CAMPAIGN})")
    if _validated(path):
        raise ConfigError(f"{path}: this campaign is complete (its manifest is written)")
    info = json.loads((path / CAMPAIGN).read_text())
    plan_path = path / info["plan"]
    plan = Plan.load(plan_path)
    system = systems.of_plan(plan)
    data = tomllib.loads((path / "scenario.toml").read_text())
    name = data.pop("name", "scenario")
    scenario = scenario_mod.from_dict(data, name, str(path / "scenario.toml"))
    log = path / (DRAWS_LOG + ".partial")
    if not log.exists() and (path / DRAWS_LOG).exists():  # stopped after the log was closed
        os.replace(path / DRAWS_LOG, log)
    done = Done()
    if log.exists():
        kept = path / (DRAWS_LOG + ".resume.partial")
        with log.open() as src, kept.open("w") as dst:
            for line in src:
                try:
                    r = result_from_json(json.loads(line))
                except (ValueError, TypeError):
                    continue  # a line torn by the interruption
                if r.index not in done and all((path / f).is_file() for f in r.files):
                    done.add(r.index)
                    dst.write(json.dumps(result_to_json(r)) + "\n")
            dst.flush()
            os.fsync(dst.fileno())
        os.replace(kept, log)
    for leftover in path.glob("*.partial"):
        if leftover != log:
            leftover.unlink()
    run = RunDir.reopen(path)
    return _campaign_into(run, system, plan_path, plan, scenario, info["root_seed"],
                          info["draws"], jobs, progress, info["record"], scheduler, done)


def _validated(path: Path) -> bool:
    """Whether the run directory's campaign finished (its manifest is the last file written)."""
    try:
        return json.loads((path / "manifest.json").read_text()).get("command") == "validate"
    except (OSError, ValueError):
        return False


SEEDS_LISTED = 100  # report.json lists the seeds of the first draws; the rest follow the rule


def _campaign_into(run: RunDir, system, plan_path: Path, plan, scenario, seed: int, draws: int,
                   jobs: int, progress, record: str, scheduler, done=()) -> int:
    log_path = run.path / (DRAWS_LOG + ".partial")
    try:
        log = log_path.open("a")
    except OSError as e:
        raise OutputError(f"{log_path}: cannot create ({e.strerror})") from None

    def stream(r) -> None:
        """The draw into the log, then its MCAP under its final name, a stop held back
        between the two: a published file is always a logged draw, which a resume keeps."""
        with interrupt.deferred():
            try:
                log.write(json.dumps(result_to_json(r)) + "\n")
                log.flush()
                os.fsync(log.fileno())
                for name in r.files:
                    if name.endswith(".mcap"):
                        publish_file(run.path / name)
            except OSError as e:
                raise OutputError(f"{log_path}: cannot write ({e.strerror})") from None

    meta = {"run": {"system": system.name, "task": plan.task, "plan_hash": plan.hash,
                    "scenario": scenario.name, "root_seed": seed, "draws": draws,
                    "versions": versions(plan.versions.get("ipopt", "")),
                    "config": plan.config, "scenario_config": scenario.to_dict()}}
    progress = progress_wanted() if progress is None else progress
    show_steps(progress and draws <= 1)  # one draw runs here: its replay and recording shown
    try:
        campaign(system, plan_path, scenario, seed, draws, run.path, meta,
                 jobs or os.cpu_count() or 1, progress and draws > 1, record, scheduler, stream,
                 done)
    finally:
        log.close()
    tally, spread, recorded = _read_log(log_path, plan, draws)
    os.replace(log_path, run.file(DRAWS_LOG))
    run.record(DRAWS_LOG)
    for r in recorded:
        for name in r["files"]:
            run.manifest["files"][name] = _entry(run.file(name))
    summary = tally.summary(run.file(DRAWS_LOG))
    spread = _spread(run, plan, spread, scenario, draws)
    passed = summary["pass_rate"] >= scenario.settings.pass_rate
    if scenario.settings.claims:
        summary["claims"] = _claims(spread, scenario.settings)
        passed = passed and all(c["passed"] for c in summary["claims"])
    summary["campaign_passed"] = passed
    summary["required_pass_rate"] = scenario.settings.pass_rate
    first = tally.first
    code = (SimulationDiverged.exit_code if draws == 1 and first.status == "diverged"
            else 0 if passed else CriteriaNotMet.exit_code)
    figure = "report.png" if "report.png" in first.files else None
    files = sorted(set(run.manifest["files"]) | {"report.json", "report.md"})
    seeds = [draw_seed(seed, i, draws) for i in range(min(draws, SEEDS_LISTED))]
    rep = report_mod.report_json(system.name, plan, code, scenario, first, draws, seed, seeds,
                                 summary, files)
    if spread:
        rep["spread"] = spread
    run.write_text("report.json", report_mod.dumps(rep))
    run.write_text("report.md", report_mod.report_md(rep, first, summary, figure))
    run.write_manifest(
        command="validate", plan=plan_path.name, plan_hash=plan.hash, scenario=scenario.name,
        root_seed=seed, exit_code=code, passed=passed, draws=recorded,
        versions=versions(plan.versions.get("ipopt", "")))
    return code


def _read_log(log: Path, plan, draws: int) -> tuple:
    """One pass over a finished campaign's log: its ``Tally``, its ``SpreadStats`` (None
    unless the plan predicts a spread and the draws measure one), and the manifest entries of
    the draws that recorded files, in index order."""
    from validate.spread import SpreadStats, applies

    tally, spread, recorded = Tally(), None, []
    with log.open() as f:
        for line in f:
            r = result_from_json(json.loads(line))
            tally.add(r)
            if draws > 1 and spread is None and applies(plan, r):
                spread = SpreadStats(plan)
            if spread is not None:
                spread.add(r)
            if r.files:
                recorded.append({"index": r.index, "seed": r.seed, "status": r.status,
                                 "passed": r.passed, "sim_state_sha256": r.sim_state_sha256,
                                 "files": sorted(r.files)})
    if tally.draws != draws or tally.first is None:
        raise OutputError(f"{log}: holds {tally.draws} of the campaign's {draws} draws")
    recorded.sort(key=lambda e: e["index"])
    return tally, spread, recorded


def _claims(spread: dict | None, settings) -> list[dict]:
    """The plan's claims judged (``validate.claims``); a campaign whose draws measured no
    heel-strike spread cannot confirm them, which fails it."""
    from validate import claims

    if spread is None:
        return [{"claim": "measured", "measured": None, "ci95": None, "limit": None,
                 "passed": False, "text": "the draws measured no heel-strike spread to judge "
                                          "the plan's claims by"}]
    return claims.judge(spread, settings.fall_rate, settings.spread_tolerance)


MODEL_DRAWS_MAX = 10_000  # chosen: the analytic model's Monte Carlo holds all its strikes


def _spread(run: RunDir, plan, stats, scenario, draws: int) -> dict | None:
    """For a noise campaign of a plan with a predicted covariance: predicted against
    simulated spread and the chance constraints' violation rates (``spread.png``)."""
    from validate import spread

    if stats is None:
        return None
    model = _model_monte_carlo(plan, min(draws, MODEL_DRAWS_MAX), scenario)
    data = stats.result(model)
    png = run.partial("spread.png")
    spread.figure(png, data, plan)
    run.publish("spread.png")
    return data


def _model_monte_carlo(plan, draws: int, scenario):
    """The analytic model's heel-strike states under the scenario's noise (same intensity on
    every DOF only), ``draws`` draws of as many steps as the campaign's, if the system
    provides it."""
    from planner import systems
    from validate.scenario import for_plan

    twin = systems.of_plan(plan).twin("quat")
    noise = [s for k, s in for_plan(scenario, plan).disturbances if k == "force_noise"]
    mc = twin.gait.model_monte_carlo if twin.gait else None
    if mc is None or len(noise) != 1 or len(set(noise[0].intensity)) != 1:
        return None
    return mc(plan, noise[0].intensity[0], draws,
                                  scenario.settings.cycles, scenario.settings.seed)


def _adopt(run: RunDir, plan_path: Path, scenario) -> Path:
    """Copy the plan into the run (so the run stands alone) and write the resolved scenario."""
    from validate.scenario import for_plan

    scenario = for_plan(scenario, Plan.load(plan_path))
    if plan_path.parent != run.path:
        shutil.copyfile(plan_path, run.partial("plan.json"))
        run.publish("plan.json")
        plan_path = run.file("plan.json")
    run.write_text("scenario.toml", tomli_w.dumps(scenario.to_dict()))
    return plan_path


def recovery_into(run: RunDir, system, plan_path: Path, scenario, impulses: list[float],
                  seed: int | None, draws: int, jobs: int = 0,
                  progress: bool | None = None) -> dict:
    """The push-recovery sweep of the plan at ``plan_path`` into ``run``: ``recovery.json``,
    ``recovery.md``, ``recovery.png`` and the manifest. Returns the sweep's data."""
    from validate import recovery
    from validate.validation import sweep

    plan, seed = _checked_plan(system, plan_path, scenario, seed, draws)
    scenarios = recovery.swept(scenario, impulses)
    plan_path = _adopt(run, plan_path, scenario)
    seeds = draw_seeds(seed, draws)
    progress = progress_wanted() if progress is None else progress
    results = sweep(system, plan_path, scenarios, seeds, jobs or os.cpu_count() or 1, progress)
    push = scenarios[0].disturbances[[k for k, _ in scenario.disturbances].index("push")][1]
    data = {"schema": report_mod.SCHEMA, "system": system.name, "task": plan.task,
            "plan_hash": plan.hash, "scenario": scenario.name, "root_seed": seed,
            "seeds": seeds, "body": push.body, "duration_s": push.duration,
            "direction": push.direction if isinstance(push.direction, str) else
            list(push.direction), "start": push.start if isinstance(push.start, float) else
            list(push.start),
            "levels": [recovery.level(float(J), rs) for J, rs in zip(impulses, results,
                                                                      strict=True)]}
    png = run.partial("recovery.png")
    recovery.figure(png, data)
    run.publish("recovery.png")
    run.write_text("recovery.json", report_mod.dumps(data))
    run.write_text("recovery.md", recovery.markdown(data))
    run.write_manifest(command="recovery", plan=plan_path.name, plan_hash=plan.hash,
                       scenario=scenario.name, root_seed=seed, seeds=seeds, exit_code=0,
                       versions=versions(plan.versions.get("ipopt", "")))
    return data


def _entry(path: Path) -> dict:
    from validate.rundir import sha256

    return {"sha256": sha256(path), "bytes": path.stat().st_size}
