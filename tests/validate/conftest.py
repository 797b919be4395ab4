import subprocess
import sys

import pytest

from planner import systems
from planner.planning import plan_task

SYSTEM = systems.get("cart_pendulum")


@pytest.fixture(scope="session")
def swing_up_plan(tmp_path_factory):
    """The default swing-up, solved once, saved as plan.json."""
    outcome = plan_task(SYSTEM, SYSTEM.load_config("swing_up"))
    assert outcome.result.status.value == "success"
    return outcome.plan.save(tmp_path_factory.mktemp("plan") / "plan.json")


def compass_gait_plan(task: str):
    """A compass gait task's plan, solved (the converged outcome's plan)."""
    system = systems.get("compass_gait")
    outcome = plan_task(system, system.load_config(task))
    assert outcome.result.status.converged
    return outcome.plan


def start_campaign(plan, out, run_id: str, *args: str, **popen) -> subprocess.Popen:
    """``twinplan validate PLAN ARGS --out OUT --run-id RUN_ID`` started in the background."""
    return subprocess.Popen([sys.executable, "-m", "validate.cli", "validate", str(plan), *args,
                             "--out", str(out), "--run-id", run_id], **popen)


def run_compass_gait(tmp_path, task: str, cycles: int, run_id: str):
    """``twinplan run compass_gait --task TASK`` for ``cycles`` steps into ``tmp_path``: its run
    directory (the run asserted to exit 0)."""
    from tests.cli.test_plan_cli import twinplan

    scenario = tmp_path / f"{cycles}_steps.toml"
    scenario.write_text(f"[scenario]\ncycles = {cycles}\n")
    r = twinplan("run", "compass_gait", "--task", task, "--scenario", str(scenario),
                 "--out", str(tmp_path), "--run-id", run_id)
    assert r.returncode == 0, r.stderr
    return tmp_path / "compass_gait" / run_id
