"""The biped's model against its twin: the tree read from the MJCF (series-elastic, and the rigid
robot by MjSpec edit) against MuJoCo's dynamics, the rolling stance held, touchdowns that stop
the landing foot and leave the rotors alone, the legs relabelled."""

from dataclasses import replace

import casadi as ca
import mujoco
import numpy as np
import pytest

from planner.systems.biped.model import JOINTS, MOTORS, Model, compiled, rigid_spec


@pytest.fixture(scope="module", params=["sea", "rigid"])
def model(request):
    return Model(request.param)


def test_the_rigid_robot_is_the_twin_edited(model):
    m = rigid_spec().compile()
    assert m.ntendon == 0 and m.nq == 6
    assert [m.joint(m.actuator_trnid[i, 0]).name for i in range(m.nu)] == list(JOINTS)
    sea = mujoco.MjModel.from_xml_path(str(model.path))
    for j in JOINTS:  # the motor's reflected inertia now on its joint
        assert m.dof_armature[m.joint(j).dofadr[0]] == pytest.approx(
            sea.dof_armature[sea.joint(f"motor_{j}").dofadr[0]])


def test_masses_and_limits_are_read_from_the_twin(model):
    assert model.mass == pytest.approx(10.5, abs=0.005)  # 10.5 kg + 4 g of rotor bodies
    assert model.foot_radius == 0.0282
    np.testing.assert_allclose(model.torque_max, [16.774, 18.759, 16.774, 18.759])
    np.testing.assert_allclose(model.speed_max, np.array([7.84, 7.01, 7.84, 7.01]) * 0.9293)


def test_the_analytic_dynamics_equal_mujocos(model):
    m = compiled(model.actuation)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    d = mujoco.MjData(m)
    rng = np.random.default_rng(4)
    flight = model.dynamics(())
    for _ in range(5):
        d.qpos[:] = rng.normal(size=m.nq) * 0.4
        d.qvel[:] = rng.normal(size=m.nv)
        d.ctrl[:] = rng.normal(size=m.nu) * 5
        mujoco.mj_forward(m, d)
        xdot = np.array(flight(np.r_[d.qpos, d.qvel, 0.0], d.ctrl, 0.0)).ravel()
        np.testing.assert_allclose(xdot[model.nq:2 * model.nq], d.qacc, rtol=1e-10,
                                   atol=1e-9)


def _state(model, rng):
    q = rng.normal(size=model.nq) * 0.3
    v = rng.normal(size=model.nq)
    return np.r_[q, v, 1.5]


def test_a_held_foot_does_not_accelerate(model):
    rng = np.random.default_rng(2)
    for stance in (("a",), ("a", "b")):
        f = model.dynamics(stance)
        x = _state(model, rng)
        u = rng.normal(size=4)
        a = np.array(f(x, u, 0.0)).ravel()[model.nq:2 * model.nq]
        for leg in stance:
            J, drift = model._feet[leg]
            q, v = x[:model.nq], x[model.nq:2 * model.nq]
            np.testing.assert_allclose(np.array(J(q) @ a + drift(q, v)).ravel(), 0,
                                       atol=1e-9)


def test_a_touchdown_stops_the_landing_foot_and_leaves_the_rotors_alone(model):
    rng = np.random.default_rng(3)
    x = _state(model, rng)
    x_plus = np.array(model.touchdown("b", ("a",))(x)).ravel()
    q, v_plus = x_plus[:model.nq], x_plus[model.nq:2 * model.nq]
    for leg in ("a", "b"):
        np.testing.assert_allclose(np.array(model._feet[leg][0](q) @ v_plus).ravel(), 0,
                                   atol=1e-12)
    np.testing.assert_array_equal(x_plus[:model.nq], x[:model.nq])
    assert x_plus[-1] == x[-1]  # the energy account is not touched
    if model.actuation == "sea":
        rotors = [model.nq + model.joint_names.index(n) for n in MOTORS]
        np.testing.assert_allclose(x_plus[rotors], x[rotors], atol=1e-12)


def test_relabelling_swaps_the_legs_and_undoes_itself(model):
    x = np.arange(model.nx, dtype=float)
    swapped = np.array(model.relabel()(x)).ravel()
    names = list(model.state_names)
    assert swapped[names.index("hip_a")] == x[names.index("hip_b")]
    assert swapped[names.index("dknee_b")] == x[names.index("dknee_a")]
    assert swapped[names.index("x")] == x[names.index("x")]
    np.testing.assert_array_equal(np.array(model.relabel()(swapped)).ravel(), x)


def test_the_copper_losses_are_the_published_model(model):
    u = ca.DM([1.0, 2.0, -1.0, 0.5])
    losses = np.array(model.copper_losses(u)).ravel()
    np.testing.assert_allclose(losses, np.array([1, 4, 1, 0.25]) *
                               np.array([7.84, 7.01, 7.84, 7.01]) ** 2 / 1860)


def test_a_failed_first_stage_gives_a_plan_of_its_own_model(tmp_path):
    """A series-elastic task whose rigid warm-up stage stops early returns the rigid stage's
    plan with the rigid configuration, which re-loads and fits its system (it was a rigid
    trajectory under the series-elastic configuration)."""
    from planner import systems
    from planner.ocp.plan import Plan
    from planner.planning import check_plan_fits, config_of_plan, plan_task

    system = systems.get("biped")
    outcome = plan_task(system, system.load_config("walk", ["solver.max_iter=2"]))
    assert not outcome.result.status.converged
    plan = Plan.load(outcome.plan.save(tmp_path / "plan.json"))
    assert plan.extra["failed_stage"] == "rigid_effort"
    assert plan.config["model"]["actuation"] == "rigid"
    check_plan_fits(plan, system, config_of_plan(plan, system, "plan"), "plan")


def test_a_gaits_phases_may_shrink_to_nothing_and_its_effort_starts_do_not():
    """The gait's own problem lets a double stance or a flight vanish (a bound there would
    shape the optimum); the effort problems that start it keep every phase 20 ms long."""
    from planner.systems.biped.problem import EFFORT_PHASE_MIN, Config, build_problem, stages

    for kind in ("walk", "run"):
        config = Config()
        config = replace(config, task=replace(config.task, kind=kind,
                                              phase_time_bounds=(0.0, 1.0)))
        *starts, last = stages(config)
        assert last.config.task.phase_time_bounds[0] == 0.0
        assert all(s.config.task.phase_time_bounds[0] == EFFORT_PHASE_MIN for s in starts)
        problem = build_problem(last.config).problem
        assert all(p.duration_bounds[0] == 0.0 for p in problem.phases)
