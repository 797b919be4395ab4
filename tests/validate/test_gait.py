"""The generic gait metrics (validate.gait) on traces made by hand: what counts as a step."""

import mujoco
import numpy as np

from planner import systems
from planner.ocp.plan import PhaseSpan, Plan
from validate import gait
from validate.replay import Trace

SYSTEM = systems.get("compass_gait")


def _plan() -> Plan:
    N = 4
    x_minus = np.array([-0.2, 0.15, -1.0, -0.5])
    states = np.vstack([np.zeros((N, 4)), x_minus])
    return Plan("compass_gait", "passive", {}, np.linspace(0, 0.4, N + 1), states,
                np.zeros((N, 1)), ("theta_st", "theta_sw", "dtheta_st", "dtheta_sw"),
                ("hip_torque",), (PhaseSpan("stance", 0, N),), {}, {})


def _trace(hip_height: np.ndarray, touchdowns) -> Trace:
    K = len(hip_height) - 1
    xpos = np.zeros((K + 1, 3, 3))
    xpos[:, 0, 2] = hip_height  # the hip (the first drawn body), x = 0: its height above the slope
    return Trace(t=np.arange(K + 1) * 0.01, qpos=np.zeros((K + 1, 4)), qvel=np.zeros((K + 1, 4)),
                 ctrl_cmd=np.zeros((K, 2)), ctrl=np.zeros((K, 2)), u_plan=np.zeros((K, 1)),
                 xpos=xpos, xquat=np.zeros((K + 1, 3, 4)), contact_counts=np.zeros(K),
                 contact_pos=np.zeros((0, 3)), contact_force=np.zeros((0, 3)),
                 contact_geoms=np.zeros((0, 2)), xfrc={}, qfrc=np.zeros((K, 4)),
                 actuator_power=np.zeros(K),
                 timestep=0.01, steps_per_interval=10, plan_steps=40 * 5,
                 node_steps=np.arange(5) * 10, touchdowns=touchdowns)


def test_touchdowns_after_a_fall_are_not_steps_walked():
    """A walker down at step 60 that touches the ground again at 80 walked two steps, not
    three (its metrics counted the touchdown after the fall as a strike)."""
    m = mujoco.MjModel.from_xml_path(str(SYSTEM.mjcf))
    twin = SYSTEM.twin("quat")
    height = np.full(101, 0.95)
    height[60:] = 0.2  # the hip on the ground from step 60
    out = gait.metrics(_plan(), _trace(height, [(20, 1), (45, 0), (80, 1)]), m, twin)
    assert out["fell_at_s"] == 0.6
    assert out["steps_walked"] == 2 and out["heel_strike_times_s"] == [0.2, 0.45]
    assert out["missing_steps"] == 5 - 2


def test_a_walker_that_stands_keeps_every_strike():
    m = mujoco.MjModel.from_xml_path(str(SYSTEM.mjcf))
    out = gait.metrics(_plan(), _trace(np.full(101, 0.95), [(20, 1), (45, 0), (80, 1)]), m,
                       SYSTEM.twin("quat"))
    assert out["fell_at_s"] is None and out["steps_walked"] == 3


def test_a_twin_striking_before_the_plans_last_node_is_no_divergence_on_the_plan_grid(tmp_path):
    """The actuated gait's twin strikes 0.1 ms before the plan's last node; the report's error
    signals compared that node across the impact and showed a divergence of 0.43 rad though
    every criterion passed. Each node is compared in its own phase now, and the report says so."""
    import json

    from tests.validate.conftest import run_compass_gait

    run = run_compass_gait(tmp_path, "actuated", 3, "a")
    rep = json.loads((run / "report.json").read_text())
    plan = json.loads((run / "plan.json").read_text())
    m = rep["validation"]["metrics"]
    assert m["heel_strike_times_s"][0] < plan["t"][-1]  # the case: the twin's strike came first
    assert m["nodes_after_twin_strike"] >= 1
    leg = m["errors"]["leg_angles"]
    assert leg["divergence_time_s"] is None and leg["final"] < 0.01, leg
    md = (run / "report.md").read_text()
    assert "compared with its state at its strike, just before the impact" in md
