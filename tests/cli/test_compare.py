"""``twinplan compare RUN BASELINE``: equal runs pass, a regressed metric exits 8 with a table
of what changed, runs of different systems or plans cannot be compared (exit 2)."""

import json

import pytest

from tests.cli.test_mjcf_cli import ACROBOT, EXAMPLES, SWING_UP
from tests.cli.test_plan_cli import twinplan


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("compare")
    for run_id, sets in (("base", []), ("again", []),
                         ("coarse", ["--set", "transcription.substeps=3"])):
        r = twinplan("run", "--mjcf", ACROBOT, "--task", SWING_UP, "--out", str(root),
                     "--run-id", run_id, *sets)
        assert r.returncode in (0, 8), r.stderr
    r = twinplan("run", "--mjcf", str(EXAMPLES / "floating_arm.xml"), "--task",
                 str(EXAMPLES / "floating_arm_fold.toml"), "--out", str(root), "--run-id", "arm")
    assert r.returncode == 0, r.stderr
    return root / "mjcf.acrobot", root / "mjcf.floating_arm"


def test_equal_runs_compare_equal(runs):
    acrobot, _ = runs
    r = twinplan("compare", str(acrobot / "again"), str(acrobot / "base"))
    assert r.returncode == 0, r.stderr
    assert "WORSE" not in r.stdout and "| rms_angle_error |" in r.stdout


def test_a_regressed_metric_exits_8_naming_it(runs):
    acrobot, _ = runs
    r = twinplan("compare", str(acrobot / "coarse"), str(acrobot / "base"))
    assert r.returncode == 8
    assert r.stderr.startswith(f"error: {acrobot / 'coarse'}: worse than {acrobot / 'base'}: ")
    assert "rms_angle_error (" in r.stderr and len(r.stderr.splitlines()) == 1
    rows = {line.split("|")[1].strip(): line for line in r.stdout.splitlines()[2:]}
    assert rows["rms_angle_error"].rstrip().endswith("| WORSE |")
    # a tolerance wide enough lets every metric through but the verdict, always judged
    r = twinplan("compare", str(acrobot / "coarse"), str(acrobot / "base"),
                 "--tolerance", "*=1e9")
    passed = json.loads((acrobot / "coarse" / "report.json").read_text())["validation"]["passed"]
    if passed:
        assert r.returncode == 0, r.stderr
    else:
        assert r.returncode == 8 and r.stderr.endswith(": verdict passed (1 → 0)\n")


def test_runs_of_different_systems_cannot_be_compared(runs):
    acrobot, arm = runs
    r = twinplan("compare", str(arm / "arm"), str(acrobot / "base"))
    assert r.returncode == 2 and "different systems" in r.stderr


def test_a_tolerance_for_no_metric_and_a_missing_run_are_usage_errors(runs, tmp_path):
    acrobot, _ = runs
    r = twinplan("compare", str(acrobot / "again"), str(acrobot / "base"),
                 "--tolerance", "elbow_error=0.1")
    assert r.returncode == 2 and "no such metric" in r.stderr
    r = twinplan("compare", str(tmp_path), str(acrobot / "base"))
    assert r.returncode == 2 and "no report.json" in r.stderr
