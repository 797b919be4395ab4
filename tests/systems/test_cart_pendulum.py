"""cart_pendulum: parameters from the twin, the actuator map in MuJoCo, swing-up solves and their
re-simulation."""

import casadi as ca
import mujoco
import numpy as np
import pytest

from planner import systems
from planner.integrators import integrator
from planner.lie import quat
from planner.planning import plan_task, resimulate
from planner.systems import cart_pendulum as cp

SYSTEM = systems.get("cart_pendulum")


def test_parameters_are_read_from_the_twin():
    m = mujoco.MjModel.from_xml_path(str(cp.MJCF))
    model = cp.Model("quat")
    assert model.wheel_radius == m.geom_size[m.geom("tyre_left").id][0] == 0.1
    assert model.half_track == m.body_pos[m.body("mount_left").id][1] == 0.2
    for body in model.tree.spec.bodies:
        assert body.mass == m.body_mass[m.body(body.name).id], body.name


def test_wheel_torque_map_inverts():
    model = cp.Model("quat")
    tl, tr = model.wheel_torques(10.0, 2.0)
    r, b = model.wheel_radius, model.half_track
    assert np.isclose((tl + tr) / r, 10.0) and np.isclose(b * (tr - tl) / r, 2.0)


def _settled_twin():
    m = mujoco.MjModel.from_xml_path(str(cp.MJCF))
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, nstep=1000)  # suspensions settle on their springs
    d.qvel[:] = 0
    d.time = 0
    return m, d


@pytest.mark.parametrize(("force", "yaw_torque"), [(10.0, 0.0), (0.0, 2.0), (8.0, -1.5)])
def test_twin_follows_the_analytic_model_under_the_actuator_map(force, yaw_torque):
    """Plan inputs (F, τ_ψ) mapped to wheel torques drive the MuJoCo twin as the reduced model
    predicts: the cart's pose, speed, yaw rate and the pendulum after 0.3 s agree closely."""
    model = cp.Model("quat")
    m, d = _settled_twin()
    d.ctrl[:] = model.wheel_torques(force, yaw_torque)
    T = 0.3
    mujoco.mj_step(m, d, nstep=round(T / m.opt.timestep))
    x0 = model.state((0, 0, 0), [1, 0, 0, 0])
    step = integrator("rkmk4", model.ode, model.layout, 300)
    x = np.array(step(x0, [force, yaw_torque], T)[0]).ravel()
    yaw = d.qpos[2]
    speed = d.qvel[0] * np.cos(yaw) + d.qvel[1] * np.sin(yaw)
    pivot = m.jnt_qposadr[m.joint("pivot").id]
    q_twin = d.qpos[pivot:pivot + 4]
    # the twin's rolling radius is 0.006% short of the geometric one (contact penetration)
    np.testing.assert_allclose([d.qpos[0], speed], [x[0], x[7]], rtol=0.01, atol=2e-4)
    np.testing.assert_allclose([yaw, d.qvel[2]], [x[2], x[8]], rtol=0.02, atol=2e-4)
    assert np.linalg.norm(quat.log(quat.product(quat.conjugate(x[3:7]), q_twin))) < 0.01
    lateral = -d.qvel[0] * np.sin(yaw) + d.qvel[1] * np.cos(yaw)
    # the wheels barely slip sideways (soft friction: measured 0.35% of the speed when turning)
    assert abs(lateral) < 0.03 * abs(speed) + 2e-3


@pytest.fixture(scope="module")
def swing_up():
    config = SYSTEM.load_config("swing_up")
    return config, plan_task(SYSTEM, config)


def test_default_swing_up_solves(swing_up):
    config, outcome = swing_up
    assert outcome.result.status.value == "success"
    assert outcome.result.constraint_violation < 1e-8
    x_final = outcome.plan.states[-1]
    np.testing.assert_allclose(x_final[0:3], config.task.goal_pose, atol=1e-8)
    rod = quat.act(x_final[3:7] / np.linalg.norm(x_final[3:7]), np.array(cp.PENDULUM_AXIS))
    np.testing.assert_allclose(rod, [0, 0, 1], atol=1e-8)


def test_plan_resimulated_finely_reaches_its_final_state(swing_up):
    """Re-integrating the plan's piecewise-constant controls with 100 RKMK4 sub-steps per interval
    lands on the planned final state to within the transcription's accuracy."""
    config, outcome = swing_up
    plan = outcome.plan
    model = cp.Model(config.transcription.rotation)
    err = np.abs(resimulate(plan, model.ode, model.layout)[-1] - plan.states[-1])
    n = model.n_rot
    # RKMK4 at h = 0.04 s: pose and orientation coordinates within 5e-3, rates within 3e-2
    assert err[:3 + n].max() < 5e-3 and err[3 + n:].max() < 3e-2, err


SOLVES = [(rot, m) for rot in ("quat", "dcm")
          for m in ("rk4", "baumgarte", "rkmk4", "rk4_projection", "collocation")]


def _sets(rotation, method):
    return [f"transcription.rotation={rotation}",
            "transcription.method=collocation" if method == "collocation" else
            f"transcription.integrator={method}",
            # a hang guard, not the preset's 300 s: the slowest of these solves takes 107 s on an
            # idle machine (DCM, Baumgarte: docs/benchmarks.md), which a busy one can stretch
            "solver.time_limit=3600"]


@pytest.mark.slow
@pytest.mark.parametrize(("rotation", "method"), SOLVES)
def test_swing_up_from_naive_guess(rotation, method):
    outcome = plan_task(SYSTEM, SYSTEM.load_config("swing_up", _sets(rotation, method)))
    assert outcome.result.status.value == "success"


@pytest.mark.slow
def test_transcriptions_agree_on_the_optimal_cost(swing_up):
    """Warm-started from one solution, every transcription converges to its own version of the
    same optimum; their costs agree within 1%."""
    _, reference = swing_up
    costs = {}
    for rotation, method in SOLVES:
        if (rotation, method) == ("dcm", "collocation"):
            continue  # over the preset's 300 s limit warm-started (README, 'Known limits')
        config = SYSTEM.load_config("swing_up", _sets(rotation, method))
        warm = _as_dcm(reference.plan) if rotation == "dcm" else reference.plan
        outcome = plan_task(SYSTEM, config, warm_start=warm)
        assert outcome.result.status.value == "success", (rotation, method)
        costs[(rotation, method)] = outcome.result.cost
    ref = reference.result.cost
    spread = {k: abs(c - ref) / ref for k, c in costs.items()}
    assert max(spread.values()) < 0.01, spread


def _as_dcm(plan):
    from dataclasses import replace

    from planner.lie import so3

    X = plan.states
    R = np.array([so3.to_vec(quat.to_dcm(q / np.linalg.norm(q))) for q in X[:, 3:7]])
    return replace(plan, states=np.column_stack([X[:, :3], R, X[:, 7:]]))


def test_energy_of_a_state_is_the_trees():
    model = cp.Model("quat")
    x = model.state((0.3, -0.2, 0.5), quat.exp(np.array([0.4, 0.1, 0])), 1.0, 0.5, (0.2, 0, 1))
    T, U = (float(v) for v in model.energy(x))
    assert T > 0 and np.isfinite(U)
    assert float(model.energy(model.state((0, 0, 0), [1, 0, 0, 0]))[0]) == 0.0
    assert isinstance(model.ode(ca.SX.sym("x", model.nx), ca.SX.sym("u", 2)), ca.SX)


@pytest.mark.parametrize(("sets", "rates"), [
    ([], "consistent"), (["transcription.method=collocation"], "zero"),
    (["transcription.method=collocation", "task.guess_rates=consistent"], "consistent"),
    (["task.guess_rates=zero"], "zero"),
])
def test_naive_guess_rates(sets, rates):
    """Shooting starts from the rates of the guess's constant-rate turn (from zero rates DCM
    nodes under RK4 or RKMK4 end infeasible), collocation from zero rates (from the consistent
    ones it hits 1000 iterations)."""
    config = SYSTEM.load_config("swing_up", sets)
    X = cp.build_problem(config)[1]
    w = X[:, -3:]
    if rates == "zero":
        assert not w.any()
    else:
        # π rad about the lateral axis in 4 s, the same body rate at every node
        np.testing.assert_allclose(np.linalg.norm(w, axis=1), np.pi / 4.0, rtol=1e-12)
