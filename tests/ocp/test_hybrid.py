"""The hybrid periodic OCP on the compass gait: the passive limit cycles found by IPOPT through
guard, impact and periodicity agree with the Newton fixed points of the step map."""

import casadi as ca
import numpy as np
import pytest

from planner.ocp import SolverOptions, solve
from planner.ocp.hybrid import HybridProblem, Phase, monodromy, multiple_shooting
from planner.systems.compass_gait import STATE_NAMES, Model, floquet

N = 40


@pytest.fixture(scope="module")
def model():
    return Model()


def _passive(model, x0, xT, T0):
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 1)
    stance = Phase("stance", model.ode, N, (0.3, 1.2), T0,
                   ca.Function("effort", [x, u], [u[0] ** 2]), np.zeros(1), np.zeros(1),
                   guard=model.guard, jump=model.impact, contacts=("foot_st",))
    problem = HybridProblem("compass_gait/passive", STATE_NAMES, ("hip_torque",), (stance,),
                            np.full(4, -np.inf), np.full(4, np.inf))
    tr = multiple_shooting(problem, "rk4", 4)
    s = np.linspace(0.0, 1.0, N + 1)[:, None]
    tr.set_guess("stance", (1 - s) * np.asarray(x0) + s * np.asarray(xT), np.zeros((N, 1)), T0)
    r = solve(tr.nlp, SolverOptions())
    return tr, r


@pytest.mark.parametrize(("x0", "xT", "T0", "guess"), [
    ([0.2187, -0.3234, -1.0918, -0.3772], [-0.3234, 0.2187, -1.5, -1.8], 0.7,
     [0.2187, -0.3234, -1.0918, -0.3772, 0.735]),
    ([0.2, -0.3047, -1.2, -0.7], [-0.3, 0.2, -1.5, -1.0], 0.55,
     [0.15, -0.25, -1.1, 0.0, 0.5]),
], ids=["stable", "unstable"])
def test_periodic_ocp_finds_the_passive_orbits(model, x0, xT, T0, guess):
    tr, r = _passive(model, x0, xT, T0)
    assert r.status.value == "success" and r.constraint_violation < 1e-7
    seg = tr.unpack(r.x)[0]
    x_star, T_star = model.passive_gait(guess)
    # the OCP's RK4 (40 × 4 steps) against the step map's (200 steps)
    np.testing.assert_allclose(seg["states"][0], x_star, atol=1e-6)
    assert seg["duration"] == pytest.approx(T_star, abs=1e-6)
    # the guard holds at the end, the jump lands on the first state
    x_end = seg["states"][-1]
    assert abs(float(model.guard(x_end))) < 1e-7
    np.testing.assert_allclose(np.array(model.impact(x_end)).ravel(), seg["states"][0],
                               atol=1e-7)
    rho = max(abs(complex(*f["value"])) for f in floquet(monodromy(tr, r.x, "rk4", 4)))
    rho_map = max(abs(complex(*f["value"]))
                  for f in floquet(model.monodromy(x_star, T_star)))
    assert rho == pytest.approx(rho_map, rel=1e-4)


def test_constraint_blocks_are_named_by_phase(model):
    tr, _ = _passive(model, [0.2187, -0.3234, -1.0918, -0.3772], [-0.3234, 0.2187, -1.5, -1.8],
                     0.7)
    names = {b.name for b, *_ in tr.nlp.constraints}
    assert names == {"stance.dyn_gap", "stance.guard", "periodicity"}


def test_collocation_finds_the_same_passive_gait(model):
    from planner.ocp.hybrid import collocation

    x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 1)
    stance = Phase("stance", model.ode, N, (0.3, 1.2), 0.7,
                   ca.Function("effort", [x, u], [u[0] ** 2]), np.zeros(1), np.zeros(1),
                   guard=model.guard, jump=model.impact)
    problem = HybridProblem("compass_gait/passive", STATE_NAMES, ("hip_torque",), (stance,),
                            np.full(4, -np.inf), np.full(4, np.inf))
    tr = collocation(problem, 3, "legendre")
    s = np.linspace(0.0, 1.0, N + 1)[:, None]
    x0, xT = np.array([0.2187, -0.3234, -1.0918, -0.3772]), np.array([-0.3234, 0.2187, -1.5,
                                                                      -1.8])
    tr.set_guess("stance", (1 - s) * x0 + s * xT, np.zeros((N, 1)), 0.7)
    r = solve(tr.nlp, SolverOptions())
    assert r.status.value == "success"
    seg = tr.unpack(r.x)[0]
    x_star, T_star = model.passive_gait([*x0, 0.735])
    np.testing.assert_allclose(seg["states"][0], x_star, atol=1e-6)
    assert abs(seg["duration"] - T_star) < 1e-6
    names = {b.name for b, *_ in tr.nlp.constraints}
    assert names == {"stance.collocation", "stance.continuity", "stance.guard", "periodicity"}
