"""``twinplan plan compass_gait``: the periodic gaits as plans, with their periodic report."""

import numpy as np

from planner.ocp.plan import Plan
from tests.cli.test_plan_cli import twinplan


def test_passive_plan_reproduces_the_published_gait(tmp_path):
    r = twinplan("plan", "compass_gait", "--task", "passive", "--out", str(tmp_path),
                 "--run-id", "p")
    assert r.returncode == 0, r.stderr
    plan = Plan.load(tmp_path / "compass_gait" / "p" / "plan.json")
    periodic = plan.extra["periodic"]
    np.testing.assert_allclose(periodic["fixed_point"], [0.2187, -0.3234, -1.0918, -0.3772],
                               atol=1e-3)
    assert abs(periodic["period_s"] - 0.735) < 1e-3 and plan.horizon == periodic["period_s"]
    assert 0.5 < periodic["spectral_radius"] < 0.7
    assert sum(f["trivial"] for f in periodic["floquet_multipliers"]) == 1
    assert not np.abs(plan.controls).any()  # passive: no torque
    assert plan.phases[0].contacts == ("foot_st",)
    force = plan.extra["contact_forces"]["foot_st"]  # the stance foot stays pressed, unslipping
    normal, tangential = np.asarray(force["normal"]), np.asarray(force["tangential"])
    assert len(normal) == len(plan.controls) and normal.min() > 0
    assert np.abs(tangential / normal).max() < 1.0


def test_actuated_plan_walks_at_the_prescribed_speed(tmp_path):
    r = twinplan("plan", "compass_gait", "--task", "actuated", "--out", str(tmp_path),
                 "--run-id", "a")
    assert r.returncode == 0, r.stderr
    plan = Plan.load(tmp_path / "compass_gait" / "a" / "plan.json")
    x = plan.states[0]
    speed = 2 * np.sin((x[0] - x[1]) / 2) / plan.horizon
    assert abs(speed - 0.6) < 1e-6
    assert 0 < np.abs(plan.controls).max() <= 10.0
    assert plan.config["task"]["slope_deg"] == 1.5


def test_bad_gait_config_exits_2(tmp_path):
    r = twinplan("plan", "compass_gait", "--task", "passive", "--set", "task.slope_deg=45",
                 "--out", str(tmp_path))
    assert r.returncode == 2 and "slope_deg" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "compass_gait").exists()


def test_the_passive_plan_walks_in_the_twin(tmp_path):
    """twinplan run: the periodic plan repeated open-loop on stepping stones; every step
    walked, heel strikes within the criteria."""
    scenario = tmp_path / "short.toml"
    scenario.write_text("[scenario]\ncycles = 6\n")
    r = twinplan("run", "compass_gait", "--task", "passive", "--scenario", str(scenario),
                 "--out", str(tmp_path), "--run-id", "w")
    assert r.returncode == 0, r.stderr
    import json

    report = json.loads((tmp_path / "compass_gait" / "w" / "report.json").read_text())
    m = report["validation"]["metrics"]
    assert m["steps_planned"] == 6 and m["steps_walked"] == 6 and m["fell_at_s"] is None
    assert m["max_heel_strike_angle_error"] < 0.01 and m["step_period_error"] < 0.002
    assert report["validation"]["passed"]
    assert len(m["heel_strike_errors"]) == 6 and max(map(max, m["heel_strike_errors"])) < 0.2
    # the twin's states in the plan's labels: leg b is the stance leg of odd steps
    assert m["errors"]["leg_angles"]["final"] < 0.01
    assert "Gait: 6 heel strikes for 6 planned steps, did not fall" in (
        tmp_path / "compass_gait" / "w" / "report.md").read_text()
    periodic = report["periodic"]  # the orbit's report beside the verdict
    np.testing.assert_allclose(periodic["fixed_point"], [0.2187, -0.3234, -1.0918, -0.3772],
                               atol=1e-3)
    assert 0.5 < periodic["spectral_radius"] < 0.7


def test_passive_plan_by_collocation_agrees_with_shooting(tmp_path):
    r = twinplan("plan", "compass_gait", "--task", "passive", "--set",
                 "transcription.method=collocation", "--out", str(tmp_path), "--run-id", "c")
    assert r.returncode == 0, r.stderr
    plan = Plan.load(tmp_path / "compass_gait" / "c" / "plan.json")
    periodic = plan.extra["periodic"]
    np.testing.assert_allclose(periodic["fixed_point"], [0.21867, -0.32339, -1.09183, -0.37718],
                               atol=2e-5)
    assert plan.transcription.startswith("collocation/legendre3")
    assert 0.5 < periodic["spectral_radius"] < 0.7


def test_no_passive_gait_on_level_ground_exits_4(tmp_path):
    """Without a slope no energy enters to replace what heel strikes remove: the periodic OCP
    must end infeasible (exit 4, IPOPT's status named), not settle on the degenerate orbit with
    the legs together and the guard met at rest, nor on a gait walking backwards."""
    import json

    for command, slope in (("plan", "0"), ("run", "-2")):
        r = twinplan(command, "compass_gait", "--task", "passive", "--set",
                     f"task.slope_deg={slope}", "--out", str(tmp_path), "--run-id", f"s{slope}")
        assert r.returncode == 4, (slope, r.stdout, r.stderr)
        assert "IPOPT Infeasible_Problem_Detected" in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
        run = tmp_path / "compass_gait" / f"s{slope}"
        assert (run / "plan.failed.json").exists() and not (run / "plan.json").exists()
        report = json.loads((run / "report.json").read_text())
        assert report["exit_code"] == 4 and report["validation"] is None
        assert report["plan"]["status"] == "infeasible"
        assert report["plan"]["return_status"] == "Infeasible_Problem_Detected"
        assert "periodic" not in report and "infeasible" in (run / "report.md").read_text()
        assert not list(run.glob("*.partial")) and not list(run.glob("*.mcap"))
