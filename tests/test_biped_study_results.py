"""The chapter-6 study as published (``docs/results/study_biped.json`` and the plans in
``docs/results/study_biped/``, written by ``twinplan study biped``): every converged gait's
energy ledger closes, and the README's table and findings are the rendering of that run."""

import json
from pathlib import Path

import pytest

from planner.sweep_report import compact, fed, markdown
from planner.systems.biped import SWEEP

ROOT = Path(__file__).resolve().parents[1]
STUDY = json.loads((ROOT / "docs" / "results" / "study_biped.json").read_text())
# each converged point's plan, as the run saved it
PLANS = ROOT / "docs" / "results" / "study_biped"


def test_every_converged_gait_of_the_study_is_kept_and_its_physical_ones_closed_in_the_run():
    converged = [p for p in STUDY["points"] if p["converged"]]
    assert {p["curve"] for p in converged} == {c.name for c in SWEEP.curves}
    for p in converged:
        name = f"{p['curve'].replace('/', '-')}-{p['value']:.2f}.json"
        assert (PLANS / f"plan.{name}").is_file()
        if fed(p):
            assert abs(p["residual"]) <= 1e-6 * p["positive_work"], (p["curve"], p["value"])


@pytest.mark.slow
def test_the_energy_ledger_closes_on_every_converged_gait_of_the_study():
    """Each stored plan re-audited by the ledger (the integrator-fed gaits ring so fast that
    their intervals need 4096 re-integration steps: about a minute each)."""
    from planner import systems
    from planner.ocp.ledger import ledger
    from planner.ocp.plan import Plan
    from planner.planning import config_of_plan, segments_of

    system = systems.get("biped")
    for path in sorted(PLANS.glob("plan.*.json")):
        plan = Plan.load(path)
        config = config_of_plan(plan, system, str(path))
        books = ledger(system.build(config).problem, segments_of(plan), [config.task.speed])
        assert abs(books["residual"]) <= 1e-6 * books["positive_work"], path.name


def test_the_study_ran_the_whole_grid():
    assert STUDY["values"] == list(SWEEP.values) and len(SWEEP.values) >= 12
    assert STUDY["curves"] == [c.name for c in SWEEP.curves]
    assert len(STUDY["points"]) == len(SWEEP.values) * len(SWEEP.curves)


def test_the_readme_shows_the_studys_own_table_and_findings():
    readme = (ROOT / "README.md").read_text()
    assert compact(STUDY["points"], SWEEP.curves, SWEEP.key, SWEEP.unit) in readme
    for line in STUDY["findings"]:
        assert line in readme


def test_the_docs_table_is_the_rendering_of_the_study():
    assert (ROOT / "docs" / "study_biped.md").read_text() == markdown(STUDY, SWEEP.curves)


def test_the_walks_are_the_robots_at_their_12_rk4_steps():
    """Planned at their presets' 12 RK4 steps per interval (|λ| h ≲ 1.2), no walking gait of
    the study takes energy from its integrator."""
    walks = [p for p in STUDY["points"] if p["converged"] and p["curve"].startswith("walk")]
    assert len(walks) >= 10
    assert all(fed(p) for p in walks)


def test_the_published_validity_is_what_the_recheck_of_the_stored_plans_finds(tmp_path):
    """``twinplan study biped --recheck docs/results/study_biped.json`` writes the study whose
    table the docs show: every converged point's validity, found again from its stored plan."""
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "validate.cli", "study", "biped", "--recheck",
                        str(ROOT / "docs" / "results" / "study_biped.json"), "--out", str(tmp_path),
                        "--run-id", "again"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    again = json.loads((tmp_path / "biped" / "again" / "study.json").read_text())
    assert [p.get("validity") for p in again["points"]] == \
        [p.get("validity") for p in STUDY["points"]]
    assert again["findings"] == STUDY["findings"]


def test_recheck_refuses_what_is_not_a_sweep_study_in_one_line(tmp_path):
    import subprocess
    import sys

    def run(*args):
        return subprocess.run([sys.executable, "-m", "validate.cli", "study", *args, "--out",
                               str(tmp_path)], capture_output=True, text=True)

    results = ROOT / "docs" / "results"
    for args in (("cart_pendulum", "--recheck", str(results / "study_biped.json")),
                 ("biped", "--recheck", str(tmp_path / "missing.json")),
                 ("biped", "--recheck", str(results / "study_hopper.json"))):
        r = run(*args)
        assert r.returncode == 2, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not list(tmp_path.glob("*/*"))  # no run directory for a refused recheck
