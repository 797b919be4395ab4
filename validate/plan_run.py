"""``twinplan plan``: solve a task into a run directory.

The run directory receives ``config.toml`` (resolved), ``ipopt.log``, the plan and
``manifest.json``. A converged plan is ``plan.json``; a failed solve leaves its last iterate as
``plan.failed.json`` (for inspection; never replayed by default); ``report.json`` and
``report.md`` then give IPOPT's status and the worst constraint, and the manifest says why.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

from planner.config import to_toml
from planner.errors import ConfigError
from planner.ocp import Status
from planner.ocp.plan import Plan
from planner.planning import Outcome, plan_task
from validate.progress import wanted as progress_wanted
from validate.rundir import RunDir

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PlanRun:
    run: RunDir
    outcome: Outcome
    exit_code: int
    plan_path: Path


def run_plan(system, config, out_root: str | Path, run_id: str | None = None,
             warm_start: Plan | None = None, progress: bool | None = None,
             run: RunDir | None = None) -> PlanRun:
    """Plan ``config`` into a new run directory (or into ``run``)."""
    created = run is None
    run = run or RunDir(out_root, system.name, run_id)
    run.write_text("config.toml", to_toml(config))
    progress = progress_wanted() if progress is None else progress
    try:
        outcome = plan_task(system, config, log_path=run.file("ipopt.log"),
                            warm_start=warm_start, progress=progress)
    except ConfigError:  # found only once the problem was built: no run directory is left
        if created:
            run.discard()
        raise
    run.record("ipopt.log")
    result = outcome.result
    code = result.status.exit_code(config.solver.strict)
    name = "plan.json" if code == 0 else "plan.failed.json"
    path = outcome.plan.save(run.file(name))  # written as name.partial, then renamed
    run.record(name)
    for companion, p in outcome.companions.items():
        p.save(run.file(f"plan.{companion}.json"))
        run.record(f"plan.{companion}.json")
    for stage_log in sorted(run.path.glob("ipopt-*.log")):  # a staged task's other solves
        run.record(stage_log.name)
    if code:
        from validate import report

        files = sorted(set(run.manifest["files"]) | {"report.json", "report.md"})
        rep = report.failed_plan_json(system.name, outcome.plan, code, files)
        run.write_text("report.json", report.dumps(rep))
        run.write_text("report.md", report.failed_plan_md(rep))
    run.write_manifest(
        command="plan", task=config.task.kind, plan=name, plan_hash=outcome.plan.hash,
        status=result.status.value, acceptable=result.status is Status.ACCEPTABLE,
        exit_code=code, solver=result.summary, versions=outcome.plan.versions,
        warm_start=warm_start.hash if warm_start else None)
    return PlanRun(run, outcome, code, path)
