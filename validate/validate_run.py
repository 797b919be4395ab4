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
import sys
import tomllib
from pathlib import Path

import tomli_w

from planner.errors import ConfigError
from planner.ocp.plan import Plan
from planner.planning import versions
from validate import report as report_mod
from validate.rundir import RunDir
from validate.validation import (
    aggregate,
    campaign,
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


DRAWS_LOG = "draws.jsonl"  # each finished draw, one JSON line, as it comes in
CAMPAIGN = "campaign.json"  # what a resumed campaign needs: seed, draws, recording


def _checked_plan(system, plan_path: Path, draws: int) -> Plan:
    """The plan at ``plan_path``, refused unless it is this system's and has a twin to replay
    it ``draws`` (≥ 1) times in."""
    plan = Plan.load(plan_path)
    require_twin(system)
    if plan.system != system.name:
        raise ConfigError(f"{plan_path}: a plan of {plan.system!r}, not {system.name!r}")
    if draws < 1:
        raise ConfigError(f"--draws: need at least 1, got {draws}")
    return plan


def validate_into(run: RunDir, system, plan_path: Path, scenario, seed: int | None, draws: int,
                  jobs: int = 0, progress: bool | None = None, record: str = "all",
                  scheduler: str | None = None) -> int:
    """Validate the plan at ``plan_path`` into ``run``; returns the exit code."""
    plan = _checked_plan(system, plan_path, draws)
    plan_path = _adopt(run, plan_path, scenario)
    seed = scenario.settings.seed if seed is None else seed
    run.write_text(CAMPAIGN, json.dumps({"plan": plan_path.name, "root_seed": seed,
                                         "draws": draws, "record": record}, indent=2) + "\n")
    return _campaign_into(run, system, plan_path, plan, scenario, seed, draws, jobs, progress,
                          record, scheduler, {})


def resume_into(path: Path, jobs: int = 0, progress: bool | None = None,
                scheduler: str | None = None) -> int:
    """Finish an interrupted campaign in its own run directory: the draws already in
    ``draws.jsonl.partial`` stand, the others run with their recorded seeds."""
    from planner import systems
    from validate import scenario as scenario_mod

    path = Path(path)
    if not (path / CAMPAIGN).is_file():
        raise ConfigError(f"{path}: not a campaign's run directory (no {CAMPAIGN})")
    if (path / "report.json").exists():
        raise ConfigError(f"{path}: this campaign is complete (report.json exists)")
    info = json.loads((path / CAMPAIGN).read_text())
    plan_path = path / info["plan"]
    plan = Plan.load(plan_path)
    system = systems.get(plan.system)
    data = tomllib.loads((path / "scenario.toml").read_text())
    name = data.pop("name", "scenario")
    scenario = scenario_mod.from_dict(data, name, str(path / "scenario.toml"))
    done = {}
    log = path / (DRAWS_LOG + ".partial")
    if log.exists():
        for line in log.read_text().splitlines():
            try:
                r = result_from_json(json.loads(line))
            except (ValueError, TypeError):
                continue  # a line torn by the interruption
            if all((path / f).is_file() for f in r.files):
                done[r.index] = r
        log.write_text("".join(json.dumps(result_to_json(r)) + "\n"
                               for r in done.values()))
    run = RunDir.reopen(path)
    return _campaign_into(run, system, plan_path, plan, scenario, info["root_seed"],
                          info["draws"], jobs, progress, info["record"], scheduler, done)


def _campaign_into(run: RunDir, system, plan_path: Path, plan, scenario, seed: int, draws: int,
                   jobs: int, progress, record: str, scheduler, done: dict) -> int:
    seeds = draw_seeds(seed, draws)
    log_path = run.path / (DRAWS_LOG + ".partial")
    log = log_path.open("a")

    def stream(r) -> None:
        log.write(json.dumps(result_to_json(r)) + "\n")
        log.flush()
        os.fsync(log.fileno())

    meta = {"run": {"system": system.name, "task": plan.task, "plan_hash": plan.hash,
                    "scenario": scenario.name, "root_seed": seed, "draws": draws,
                    "versions": versions(plan.versions.get("ipopt", "")),
                    "config": plan.config, "scenario_config": scenario.to_dict()}}
    progress = sys.stderr.isatty() if progress is None else progress
    try:
        results = campaign(system, plan_path, scenario, seeds, run.path, meta,
                           jobs or os.cpu_count() or 1, progress and draws > 1, record,
                           scheduler, stream, done)
    finally:
        log.close()
    os.replace(log_path, run.file(DRAWS_LOG))
    run.record(DRAWS_LOG)
    for r in results:
        for name in r.files:
            run.manifest["files"][name] = _entry(run.file(name))
    summary = aggregate(results)
    passed = summary["pass_rate"] >= scenario.settings.pass_rate
    summary["campaign_passed"] = passed
    summary["required_pass_rate"] = scenario.settings.pass_rate
    diverged = draws == 1 and results[0].status == "diverged"
    code = 6 if diverged else 0 if passed else 8
    figure = "report.png" if "report.png" in results[0].files else None
    spread = _spread(run, plan, results, scenario)
    files = sorted(set(run.manifest["files"]) | {"report.json", "report.md"})
    rep = report_mod.report_json(system.name, plan, code, scenario, results, summary, files)
    if spread:
        rep["spread"] = spread
    run.write_text("report.json", report_mod.dumps(rep))
    run.write_text("report.md", report_mod.report_md(rep, results, summary, figure))
    run.write_manifest(
        command="validate", plan=plan_path.name, plan_hash=plan.hash, scenario=scenario.name,
        root_seed=seed, exit_code=code, passed=passed,
        draws=[{"index": r.index, "seed": r.seed, "status": r.status, "passed": r.passed,
                "sim_state_sha256": r.sim_state_sha256, "files": sorted(r.files)}
               for r in results],
        versions=versions(plan.versions.get("ipopt", "")))
    return code


def _spread(run: RunDir, plan, results, scenario) -> dict | None:
    """For a noise campaign of a plan with a predicted covariance: predicted against
    simulated spread and the chance constraints' violation rates (``spread.png``)."""
    from validate import spread

    if len(results) < 2 or not spread.applies(plan, results):
        return None
    model = _model_monte_carlo(plan, results, scenario)
    data = spread.compare(plan, results, model=model)
    png = run.partial("spread.png")
    spread.figure(png, data, plan)
    run.publish("spread.png")
    return data


def _model_monte_carlo(plan, results, scenario):
    """The analytic model's heel-strike states under the scenario's noise (same intensity on
    every DOF only), as many draws and steps as the campaign, if the system provides it."""
    from planner import systems
    from validate.scenario import for_plan

    twin = systems.get(plan.system).twin("quat")
    noise = [s for k, s in for_plan(scenario, plan).disturbances if k == "force_noise"]
    if twin.model_monte_carlo is None or len(noise) != 1 or len(set(noise[0].intensity)) != 1:
        return None
    return twin.model_monte_carlo(plan, noise[0].intensity[0], len(results),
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

    plan = _checked_plan(system, plan_path, draws)
    scenarios = recovery.swept(scenario, impulses)
    plan_path = _adopt(run, plan_path, scenario)
    seed = scenario.settings.seed if seed is None else seed
    seeds = draw_seeds(seed, draws)
    progress = sys.stderr.isatty() if progress is None else progress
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
