"""Campaigns (``--draws K``) and ``twinplan run``."""

import json

from tests.validate.test_validate_cli import twinplan
from tests.waiting import wait_for
from validate.metrics import wilson
from validate.validation import draw_seeds


def test_wilson_interval():
    lo, hi = wilson(8, 10)
    assert 0.49 < lo < 0.5 and 0.94 < hi < 0.95  # the textbook 95% interval of 8/10
    assert wilson(0, 20)[0] == 0.0 and wilson(20, 20)[1] == 1.0


def test_draw_seeds_are_independent_and_reproducible():
    assert draw_seeds(5, 1) == [5]
    a = draw_seeds(5, 8)
    assert a == draw_seeds(5, 8) and len(set(a)) == 8 and a != draw_seeds(6, 8)


def test_a_campaign_aggregates_and_each_draw_replays_alone(swing_up_plan, tmp_path):
    r = twinplan("validate", str(swing_up_plan), "--scenario", "pushes", "--draws", "4",
                 "--jobs", "2", "--out", str(tmp_path), "--run-id", "k")
    assert r.returncode in (0, 8), r.stderr
    run = tmp_path / "cart_pendulum" / "k"
    report = json.loads((run / "report.json").read_text())
    v = report["validation"]
    assert v["draws"] == 4 and len(set(v["seeds"])) == 4
    m = v["metrics"]
    assert m["draws"] == 4 and 0 <= m["passed"] <= 4
    assert m["pass_rate_ci95"][0] <= m["pass_rate"] <= m["pass_rate_ci95"][1]
    assert {f"draw-{i}.mcap" for i in range(4)} <= {p.name for p in run.iterdir()}
    assert v["passed"] == (m["pass_rate"] >= 0.5) == (r.returncode == 0)
    manifest = json.loads((run / "manifest.json").read_text())
    draw = manifest["draws"][2]
    alone = twinplan("validate", str(swing_up_plan), "--scenario", "pushes", "--seed",
                     str(draw["seed"]), "--out", str(tmp_path), "--run-id", "k2")
    assert alone.returncode in (0, 8)
    single = json.loads((tmp_path / "cart_pendulum" / "k2" / "manifest.json").read_text())
    assert single["draws"][0]["sim_state_sha256"] == draw["sim_state_sha256"]
    assert single["draws"][0]["passed"] == draw["passed"]


def test_run_plans_then_validates_into_one_directory(tmp_path):
    r = twinplan("run", "cart_pendulum", "--task", "swing_up", "--out", str(tmp_path),
                 "--run-id", "r")
    assert r.returncode == 0, r.stderr
    run = tmp_path / "cart_pendulum" / "r"
    names = {p.name for p in run.iterdir()}
    assert {"config.toml", "ipopt.log", "plan.json", "replay.mcap", "view.rrd", "report.json",
            "report.md", "manifest.json"} <= names
    report = json.loads((run / "report.json").read_text())
    assert report["plan"]["status"] == "success" and report["validation"]["passed"]
    assert "validation passed" in r.stdout


def test_run_with_a_bad_scenario_fails_before_planning(tmp_path):
    r = twinplan("run", "cart_pendulum", "--task", "swing_up", "--scenario", "nope", "--out",
                 str(tmp_path))
    assert r.returncode == 2 and "unknown scenario 'nope'" in r.stderr
    assert not (tmp_path / "cart_pendulum").exists()


def test_sigterm_during_a_campaign_exits_143_and_leaves_no_torn_file(swing_up_plan, tmp_path):
    import signal
    import subprocess
    import sys

    from mcap.reader import make_reader

    p = subprocess.Popen([sys.executable, "-m", "validate.cli", "validate", str(swing_up_plan),
                          "--draws", "8", "--jobs", "1", "--out", str(tmp_path), "--run-id",
                          "t"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    run = tmp_path / "cart_pendulum" / "t"
    wait_for((run / "draw-0.mcap").exists, p)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate()
    assert p.returncode == 143, err
    assert len(err.strip().splitlines()) == 1 and "interrupted" in err
    assert not (run / "report.json").exists() and not (run / "manifest.json").exists()
    for f in run.glob("*.mcap"):  # every file under a final name is complete and indexed
        with f.open("rb") as fh:
            assert make_reader(fh).get_summary().statistics.message_count > 16000


def test_disturbances_and_criteria_from_the_command_line(swing_up_plan, tmp_path):
    from tests.validate.conftest import SYSTEM
    from validate import scenario as scenario_mod

    s = scenario_mod.load(SYSTEM, "nominal", ['kind=push body=chassis start=0.5 '
                                              'duration=0.2 force=[3.0,0.0,0.0]'],
                          ["final_rod_angle_error=0.3"])
    assert [k for k, _ in s.disturbances] == ["push"]
    assert s.disturbances[0][1].force == (3.0, 0.0, 0.0) and s.criteria == {
        "final_rod_angle_error": 0.3}
    r = twinplan("validate", str(swing_up_plan), "--disturbance", "kind=push body=nowhere",
                 "--out", str(tmp_path))
    assert r.returncode == 2 and "no body 'nowhere'" in r.stderr
    r = twinplan("validate", str(swing_up_plan), "--disturbance", "kind=push duration",
                 "--out", str(tmp_path))
    assert r.returncode == 2 and "--disturbance" in r.stderr
