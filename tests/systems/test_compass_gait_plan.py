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


def test_bad_gait_config_and_unavailable_replay_exit_2(tmp_path):
    r = twinplan("plan", "compass_gait", "--task", "passive", "--set", "task.slope_deg=45",
                 "--out", str(tmp_path))
    assert r.returncode == 2 and "slope_deg" in r.stderr
    r = twinplan("run", "compass_gait", "--task", "passive", "--out", str(tmp_path))
    assert r.returncode == 2 and "not available yet" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    manifest = tmp_path / "compass_gait"
    assert not manifest.exists() or not list(manifest.rglob("*.json"))


def test_passive_plan_by_collocation_agrees_with_shooting(tmp_path):
    r = twinplan("plan", "compass_gait", "--task", "passive", "--set",
                 "transcription.method=collocation", "--out", str(tmp_path), "--run-id", "c")
    assert r.returncode == 0, r.stderr
    plan = Plan.load(tmp_path / "compass_gait" / "c" / "plan.json")
    periodic = plan.extra["periodic"]
    np.testing.assert_allclose(periodic["fixed_point"], [0.21867, -0.32339, -1.09183, -0.37718],
                               atol=2e-5)
    assert plan.transcription == "hybrid/collocation/legendre3"
    assert 0.5 < periodic["spectral_radius"] < 0.7
