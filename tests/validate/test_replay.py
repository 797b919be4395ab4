"""The open-loop replay of the default swing-up in its twin, without disturbances."""

import mujoco
import numpy as np
import pytest

from planner.ocp.plan import Plan
from tests.validate.conftest import SYSTEM
from validate import metrics
from validate.disturbances import Disturbances
from validate.replay import plan_states_of, replay, timestep_for


@pytest.fixture(scope="module")
def nominal(swing_up_plan):
    plan = Plan.load(swing_up_plan)
    trace, tw = replay(SYSTEM, plan, Disturbances((), 0))
    X_sim = plan_states_of(trace, SYSTEM, plan, tw.map)
    twin = SYSTEM.twin("quat")
    nodes = X_sim[metrics.on_plan_grid(trace, len(plan.t))]
    return plan, trace, tw, X_sim, metrics.compute(plan, trace, nodes, twin, tw.m)


def test_timestep_divides_the_plan_interval():
    assert timestep_for(0.08, 0.001) == pytest.approx((0.001, 80))
    dt, n = timestep_for(0.0125, 0.001)
    assert n == 13 and dt * n == pytest.approx(0.0125) and dt <= 0.001


def test_replay_starts_at_the_plans_first_state(nominal):
    plan, trace, _, X_sim, _ = nominal
    np.testing.assert_allclose(X_sim[0], plan.states[0], atol=1e-12)
    assert trace.t[0] == 0.0 and trace.t[-1] == pytest.approx(plan.horizon)
    assert trace.steps == 4000 and trace.steps_per_interval == 80


def test_controls_are_piecewise_constant_over_each_interval(nominal):
    plan, trace, _, _, _ = nominal
    k = np.arange(trace.steps)
    np.testing.assert_array_equal(trace.u_plan, plan.controls[k // trace.steps_per_interval])
    left, right = SYSTEM.twin("quat").actuators_of_control(plan.controls[7]).values()
    np.testing.assert_allclose(trace.ctrl[7 * 80 + 5], [left, right])


def test_the_twin_follows_the_swing_up_until_the_unstable_top(nominal):
    """The cart tracks within 2 mm (measured 1.0); the rod within 5 mrad for the first 3.5 s
    (measured 4.1), after which the upright equilibrium's instability amplifies the small
    model differences (measured: 0.049 rad at 4 s, inside the 0.1 rad tolerance)."""
    plan, trace, _, X_sim, m = nominal
    assert trace.status == "completed"
    assert m["max_position_error"] < 0.002 and m["max_heading_error"] < 1e-6
    e = m["errors"]["rod_angle"]
    assert e["divergence_time_s"] is None and 0.02 < e["final"] < 0.1
    idx = np.arange(len(plan.t)) * trace.steps_per_interval
    rod = SYSTEM.twin("quat").errors["rod_angle"][0](plan.states, X_sim[idx])
    assert rod[plan.t <= 3.5].max() < 0.005
    assert rod[-1] > 5 * rod[plan.t <= 3.5].max()  # and the growth is real, not hidden
    # both wheels carry load at every step after touchdown, as the plan assumes
    assert m["contacts"]["steps_missing_a_planned_contact"] <= 1


def test_default_criteria_hold_for_the_nominal_replay(nominal):
    *_, m = nominal
    verdict = metrics.judge(m, SYSTEM.twin("quat").criteria, {})
    assert verdict.passed, verdict.criteria
    failed = metrics.judge(m, SYSTEM.twin("quat").criteria, {"final_rod_angle_error": 0.02})
    assert not failed.passed and not failed.criteria["final_rod_angle_error"]["passed"]


def test_poses_recorded_after_a_step_belong_to_the_state_before_it(nominal):
    """MuJoCo computes xpos inside step k from qpos_k: the poses a step leaves belong to the
    state before it."""
    _, trace, tw, _, _ = nominal
    d = mujoco.MjData(tw.m)
    for k in (0, 1234, 3999):
        d.qpos[:] = trace.qpos[k]
        mujoco.mj_kinematics(tw.m, d)
        np.testing.assert_allclose(d.xpos[list(tw.map.bodies.values())], trace.xpos[k],
                                   atol=1e-12)


def test_actuator_power_is_mujocos_force_times_velocity_at_the_state_before_the_step(nominal):
    """The actuator sensors of step k: MuJoCo's actuator force and velocity at qpos_k, qvel_k
    and ctrl_k (the cost of transport sums them; a Python loop over the steps did before)."""
    _, trace, tw, _, _ = nominal
    m, d = tw.m, mujoco.MjData(tw.m)
    assert trace.actuator_power.shape == (trace.steps,) and trace.actuator_power.max() > 0
    for k in (0, 1234, 3999):
        d.qpos[:], d.qvel[:], d.ctrl[:] = trace.qpos[k], trace.qvel[k], trace.ctrl[k]
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        mujoco.mj_fwdActuation(m, d)
        power = np.maximum(d.actuator_force * d.actuator_velocity, 0).sum()
        assert trace.actuator_power[k] == pytest.approx(power, rel=1e-12, abs=1e-15)


def test_a_dcm_plan_maps_to_the_same_twin_state(swing_up_plan):
    from planner.systems import cart_pendulum as cp

    twin_q, twin_r = SYSTEM.twin("quat"), SYSTEM.twin("dcm")
    x = Plan.load(swing_up_plan).states[20]
    q = x[3:7] / np.linalg.norm(x[3:7])
    x_dcm = cp.Model("dcm").state(x[0:3], q, x[7], x[8], x[9:12])
    a, b = twin_q.joints_of_state(x), twin_r.joints_of_state(x_dcm)
    for name in a:
        np.testing.assert_allclose(np.concatenate(a[name]), np.concatenate(b[name]), atol=1e-12)


def test_divergence_stops_the_replay_and_is_reported(swing_up_plan):
    """A 1e12 N shove: MuJoCo's auto-reset is off, so the replay stops at the first bad step
    instead of silently restarting from qpos0."""
    from validate.disturbances import parse

    plan = Plan.load(swing_up_plan)
    specs = parse([{"kind": "push", "body": "pendulum", "start": 1.0, "duration": 0.01,
                    "force": [1e12, 0.0, 0.0]}], "test")
    trace, _ = replay(SYSTEM, plan, Disturbances(specs, 0))
    assert trace.status == "diverged"
    dv = trace.divergence
    assert 1.0 <= dv["time_s"] <= 1.02 and dv["step"] >= 1000
    assert len(trace.ctrl) == dv["step"] + 1 and np.isfinite(trace.qpos).all()
    assert trace.t[-1] < 1.1  # nothing after the divergence, and time never rewound
    assert np.all(np.diff(trace.t) > 0)


def test_run_on_past_the_horizon_with_the_actuators_off(swing_up_plan):
    plan = Plan.load(swing_up_plan)
    trace, _ = replay(SYSTEM, plan, Disturbances((), 0), run_on=0.5)
    assert trace.steps == 4500 and trace.t[-1] == pytest.approx(4.5)
    assert not trace.ctrl[4000:].any() and np.isnan(trace.u_plan[4000:]).all()
    assert trace.ctrl[3999].any()


def test_cycles_repeat_the_controls(swing_up_plan):
    plan = Plan.load(swing_up_plan)
    trace, _ = replay(SYSTEM, plan, Disturbances((), 0), cycles=2)
    assert trace.plan_steps == 8000
    np.testing.assert_array_equal(trace.u_plan[4000:4080], plan.controls[[0] * 80])


def test_energy_of_plan_and_twin_agree_at_the_start_and_differ_at_the_end(nominal,
                                                                          swing_up_plan):
    """The swing-up lifts the bob (0.5 kg, centre of mass 0.42 m below the pivot) by twice
    0.42 m: ΔE ≈ 0.5 · 9.81 · 0.84 ≈ 4.1 J plus the rod's share, in the plan and the twin."""
    from validate.validation import plan_view

    plan, trace, tw, X_sim, _ = nominal
    pv = plan_view(SYSTEM, plan, tw)
    nodes = X_sim[metrics.on_plan_grid(trace, len(plan.t))]
    e = metrics.compute(plan, trace, nodes, SYSTEM.twin("quat"), tw.m, pv["qpos"],
                        pv["qvel"])["energy"]
    assert e["plan_start_J"] == pytest.approx(e["sim_start_J"], abs=1e-9)
    lift = e["plan_end_J"] - e["plan_start_J"]
    assert 3.5 < lift < 5.0
    assert abs(e["sim_end_J"] - e["plan_end_J"]) < 0.5 * lift
