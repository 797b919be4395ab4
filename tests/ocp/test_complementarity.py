"""Contact-implicit transcription on a problem with a closed-form answer: a block sliding on the
ground under Coulomb friction decelerates at μ g and sticks where it stops, found by the solver
from complementarity alone (no schedule given)."""

import casadi as ca
import numpy as np
import pytest

from planner.integrators import StateLayout
from planner.ocp import complementarity, solve
from planner.ocp.problem import Parameter, Phase, Problem, state_equals
from planner.ocp.solve import SolverOptions
from planner.ocp.transcription import multiple_shooting

MU, G, V0 = 0.5, 9.81, 1.0


def _block(law: str, sigma: float, N: int = 40, T: float = 0.5):
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 1)
    contact = complementarity.ContactPoint(
        "block", ca.Function("gap", [x], [x[1]]), ca.Function("vt", [x], [x[2]]), MU,
        force_guess=G, law=law)
    z = ca.SX.sym("z", contact.size)
    (lam_t, lam_n), = complementarity.forces(z, (contact,))
    ode = ca.Function("ode", [x, u, z], [ca.vertcat(x[2], x[3], lam_t, -G + lam_n)],
                      ["x", "u", "z"], ["xdot"])
    cost = ca.Function("l", [x, u, z], [0 * x[0]], ["x", "u", "z"], ["l"])
    algebraic = complementarity.algebraic((contact,))
    path = complementarity.constraints((contact,), 4, contact.size, 1, 0)
    phase = Phase("slide", ode, N, T, cost, np.zeros(1), np.zeros(1), path=path,
                  algebraic=algebraic)
    problem = Problem("block", ("px", "pz", "vx", "vz"), ("none",), (phase,),
                      np.full(4, -np.inf), np.full(4, np.inf),
                      layout=StateLayout(4, "quat", (), positions=2),
                      initial=(state_equals("start", 4, range(4), [0.0, 0.0, V0, 0.0]),),
                      parameters=(Parameter("sigma", np.array([sigma])),),
                      contact_points=(contact,))
    tr = multiple_shooting(problem, "semi_implicit_euler")
    X0 = np.tile([0.0, 0.0, V0, 0.0], (N + 1, 1))
    tr.set_guess("slide", X0, np.zeros((N, 1)), Z=np.tile(algebraic[0].guess, (N, 1)))
    return tr, contact


def test_a_sliding_block_decelerates_at_mu_g_and_sticks_where_it_stops():
    tr, contact = _block("coulomb", 1e-9)
    result = solve(tr.nlp, SolverOptions(tol=1e-10, max_iter=500))
    assert result.status.converged, result.status
    seg = tr.unpack(result.x)[0]
    h = seg.t[1] - seg.t[0]
    stop = V0 / (MU * G)
    sliding = seg.t[1:] < stop - h
    # the end velocity of each sliding step, v0 − μ g t, to the solver's tolerance
    np.testing.assert_allclose(seg.states[1:, 2][sliding], V0 - MU * G * seg.t[1:][sliding],
                               atol=1e-6)
    np.testing.assert_allclose(seg.states[seg.t > stop + h, 2], 0.0, atol=1e-6)
    # semi-implicit Euler travels v0²/(2 μ g) less half a step's travel at v0
    assert seg.states[-1, 0] == pytest.approx(V0 ** 2 / (2 * MU * G) - V0 * h / 2,
                                              abs=h * V0 / 4)
    np.testing.assert_allclose(seg.states[:, 1], 0.0, atol=1e-8)  # on the ground throughout
    report = complementarity.report((contact,), seg)
    assert report["residual"] <= 1e-8  # σ, and IPOPT's tolerance on the constraint
    assert report["contacts"]["block"]["stances"] == [[0.0, 0.5]]


def test_under_the_sticking_law_the_block_cannot_slide():
    tr, _ = _block("sticking", 1e-9)
    result = solve(tr.nlp, SolverOptions(tol=1e-10, max_iter=500))
    assert not result.status.converged  # it starts sliding at 1 m/s: infeasible
