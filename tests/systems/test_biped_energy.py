"""The biped's energy ledger (``planner.ocp.ledger``): its books close on a converged gait, and
on any trajectory of the series-elastic robot, whose springs, dampers and rotors it counts."""

import numpy as np
import pytest

from planner import systems
from planner.ocp.ledger import ledger
from planner.ocp.problem import call
from planner.ocp.transcription import Segment
from planner.planning import plan_task
from planner.systems.biped.model import Model
from planner.systems.biped.problem import Config, ModelConfig, Task, _standing, build_problem


def _rk4(f, x, u, z, p, h, steps):
    dt = h / steps
    for _ in range(steps):
        k1 = f(x, u, z, p)
        k2 = f(x + dt / 2 * k1, u, z, p)
        k3 = f(x + dt / 2 * k2, u, z, p)
        k4 = f(x + dt * k3, u, z, p)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def test_the_ledger_counts_the_springs_dampers_and_rotors_of_any_trajectory():
    """Single stance on foot a from a crouch, the motors driven by random torques for 40 ms,
    nodes by the transcription's RK4: the ledger's residual is round-off, its springs take in
    energy and its dampers dissipate it."""
    build = build_problem(Config(model=ModelConfig("sea"), task=Task(kind="walk")))
    problem = build.problem
    phase = problem.phase("single")
    model = Model("sea")
    q = _standing(model, 0.2, -0.2, -0.4, -0.6)
    names = list(model.joint_names)
    for j, offset in (("hip_a", 0.05), ("knee_a", -0.1), ("hip_b", -0.05), ("knee_b", 0.08)):
        q[names.index(f"motor_{j}")] += offset  # the springs start deflected
    x = np.r_[q, np.zeros(model.nq), 0.0]
    rng = np.random.default_rng(7)
    N, h = 8, 0.005
    U = rng.uniform(-0.5, 0.5, size=(N, 4)) * model.torque_max
    Z = np.full((N, phase.nz), 0.0)

    def f(x, u, z, p):
        return np.array(call(phase.ode, x=x, u=u, z=z, p=p)).ravel()

    X = [x]
    for k in range(N):
        X.append(_rk4(f, X[-1], U[k], Z[k], [0.5], h, 4))
    seg = Segment("single", np.arange(N + 1) * h, np.array(X), U, Z, N * h)
    books = ledger(problem, [seg], [0.5])
    assert books["damping_losses"] > 1e-3 and books["springs_intake"] > 1e-2
    assert books["positive_work"] > 0.01 and books["negative_work"] > 0
    assert abs(books["residual"]) <= 1e-9 * books["positive_work"]
    # the work the motors did went into the tree, the dampers and (drift) the held foot
    assert abs(books["contact_work"]) < 1e-3 * books["positive_work"]


def test_the_ledger_closes_on_a_converged_rigid_walk():
    system = systems.get("biped")
    config = system.load_config("walk", ["model.actuation=rigid", "task.regularization=0",
                                         "transcription.intervals=8"])
    outcome = plan_task(system, config)
    assert outcome.result.status.converged
    books = outcome.plan.extra["energy_ledger"]
    assert abs(books["residual"]) <= 1e-6 * books["positive_work"]
    assert books["impact_losses"] > 0 and books["damping_losses"] == 0.0
    assert books["distance"] == pytest.approx(0.5 * books["period"], rel=1e-9)
    # the cost bounds each motor's positive power over an interval by its larger value at the
    # interval's two ends: above the power integrated along the interval (an interval where
    # the power peaks inside it could break that; none does here)
    assert books["cot_positive_work"] <= outcome.result.cost


def test_a_plan_fed_by_its_integrator_is_warned_of():
    """The series-elastic walk of the study at 0.4 m/s took 108 J from its RK4 steps against
    0.18 J of motor work (single stance |λ| h = 3.5, past RK4's stability limit 2.83)."""
    from validate.report import integrator_warning

    assert "a gait of the discretised model" in integrator_warning(
        {"discretisation": 108.3, "positive_work": 0.1844})
    assert integrator_warning({"discretisation": -0.0008, "positive_work": 8.18}) is None
    assert integrator_warning(None) is None
