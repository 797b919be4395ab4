"""FATROP on the stage-wise order of an NLP: the optimum IPOPT finds (and the closed form), on
one phase and on two joined by a jump, a free duration and periodicity in carried form; the
NLPs it cannot take are refused naming what is in the way."""

import casadi as ca
import numpy as np
import pytest

from planner.ocp import Phase, Problem, SolverOptions, collocation, multiple_shooting, solve
from planner.ocp.stagewise import NotStagewise, stage_order
from tests.ocp.test_phases import _bouncing, _double_integrator

N, T = 40, 2.0
# piecewise-constant controls on N intervals: the least effort to move d = 1 in T
LEAST_EFFORT = 12 / (T ** 3 * (1 - 1 / N ** 2))


def test_fatrop_finds_ipopts_optimum_of_the_double_integrator():
    tr = multiple_shooting(_double_integrator(N, T), "rk4", 2)
    ipopt = solve(tr.nlp, SolverOptions(tol=1e-10))
    fatrop = solve(tr.nlp, SolverOptions(name="fatrop", tol=1e-10))
    assert fatrop.status.value == "success" and fatrop.solver == "fatrop"
    assert fatrop.summary["solver"] == "fatrop"
    assert fatrop.constraint_violation < 1e-9
    np.testing.assert_allclose(fatrop.x, ipopt.x, atol=1e-6)  # back in the NLP's own order
    np.testing.assert_allclose(fatrop.lam_g, ipopt.lam_g, atol=1e-5)
    assert fatrop.cost == pytest.approx(LEAST_EFFORT, rel=1e-8)
    assert fatrop.cost == pytest.approx(ipopt.cost, rel=1e-8)


def test_fatrop_solves_two_phases_joined_by_a_jump():
    """The double integrator's move split in two fixed-duration phases, the second starting
    where a jump (a velocity reversal) puts the first's end: the gaps across the jump are
    stage-wise too."""
    base = _double_integrator(N, T)
    x = ca.SX.sym("x", 2)
    flip = ca.Function("flip", [x], [ca.vertcat(x[0], -x[1])], ["x"], ["x_plus"])
    (move,) = base.phases
    first = Phase("first", move.ode, N // 2, T / 2, move.running_cost, move.u_lb, move.u_ub,
                  jump=flip)
    second = Phase("second", move.ode, N // 2, T / 2, move.running_cost, move.u_lb, move.u_ub)
    problem = Problem("di2", base.state_names, base.control_names, (first, second), base.x_lb,
                      base.x_ub, initial=base.initial, final=base.final,
                      parameters=base.parameters)
    tr = multiple_shooting(problem, "rk4", 1)
    order = stage_order(tr.nlp)
    assert order.stages == 2 * (N // 2 + 1)
    assert sorted(order.x) == list(range(tr.nlp.x.shape[0]))
    ipopt = solve(tr.nlp, SolverOptions(tol=1e-10))
    fatrop = solve(tr.nlp, SolverOptions(name="fatrop", tol=1e-10))
    assert fatrop.status.value == "success"
    assert fatrop.cost == pytest.approx(ipopt.cost, rel=1e-8)
    a, b = tr.unpack(fatrop.x)
    np.testing.assert_allclose(b.states[0], [a.states[-1][0], -a.states[-1][1]], atol=1e-9)


def test_a_free_duration_outside_the_carried_form_is_refused_naming_its_variable():
    tr, _ = _bouncing(multiple_shooting, method="rk4", n_sub=1)
    with pytest.raises(NotStagewise, match=r"'flight\.T' is no stage's state or control"):
        solve(tr.nlp, SolverOptions(name="fatrop"))


def test_the_carried_form_of_a_free_duration_and_periodicity_is_stagewise_and_same_optimum():
    """The bouncing ball (free flight time, periodic through its bounce) in carried form: its
    duration a state of every stage, its first state carried to the last; stage-wise, and the
    same flight as the plain NLP's."""
    plain, r_plain = _bouncing(multiple_shooting, method="rk4", n_sub=1)
    carried, r_carried = _bouncing(multiple_shooting, method="rk4", n_sub=1, carried=True)
    order = stage_order(carried.nlp)
    assert order.stages == 21
    assert r_plain.status.value == r_carried.status.value == "success"
    a, b = plain.unpack(r_plain.x)[0], carried.unpack(r_carried.x)[0]
    assert b.duration == pytest.approx(a.duration, abs=1e-10)
    np.testing.assert_allclose(b.states, a.states, atol=1e-9)
    copies = carried.nlp.value("flight.T", r_carried.x)
    np.testing.assert_allclose(copies, b.duration, atol=1e-12)


def test_fatrop_plans_the_compass_gaits_limit_cycle_in_carried_form():
    """The passive compass gait (free step time, periodic through the heel strike) planned by
    FATROP reaches the fixed point and step time IPOPT finds."""
    from planner import systems
    from planner.planning import plan_task

    system = systems.get("compass_gait")
    plans = {name: plan_task(system, system.load_config("passive", [f"solver.name={name}"]))
             for name in ("ipopt", "fatrop")}
    assert plans["fatrop"].result.status.value == "success"
    assert plans["fatrop"].result.solver == "fatrop"
    np.testing.assert_allclose(plans["fatrop"].plan.states, plans["ipopt"].plan.states,
                               atol=1e-7)
    assert plans["fatrop"].plan.horizon == pytest.approx(plans["ipopt"].plan.horizon,
                                                         abs=1e-9)


@pytest.mark.parametrize("scheme", ["radau", "legendre"])
def test_fatrop_finds_ipopts_optimum_of_the_collocated_double_integrator(scheme):
    """Collocation's states inside an interval are its stage's controls: FATROP, given that
    structure, reaches IPOPT's optimum of the same NLP."""
    tr = collocation(_double_integrator(N, T), 3, scheme)
    order = stage_order(tr.nlp)
    assert order.stages == N + 1
    assert list(order.nx) == [2] * (N + 1)
    assert list(order.nu) == [1 + 2 * 3] * N + [0]
    ipopt = solve(tr.nlp, SolverOptions(tol=1e-10))
    fatrop = solve(tr.nlp, SolverOptions(name="fatrop", tol=1e-10))
    assert fatrop.status.value == "success"
    assert fatrop.cost == pytest.approx(ipopt.cost, rel=1e-8)
    np.testing.assert_allclose(fatrop.x, ipopt.x, atol=1e-6)


def test_fatrop_plans_the_collocated_bouncing_ball_in_carried_form():
    """A free flight time and periodicity through the bounce, collocated: in carried form the
    NLP is stage-wise, and FATROP lands on IPOPT's flight (2 v0 / g, exact for Legendre)."""
    plain, r_plain = _bouncing(collocation, degree=3)
    carried, _ = _bouncing(collocation, degree=3, carried=True)
    assert stage_order(carried.nlp).stages == 21
    fatrop = solve(carried.nlp, SolverOptions(name="fatrop", tol=1e-10))
    assert r_plain.status.value == fatrop.status.value == "success"
    a, b = plain.unpack(r_plain.x)[0], carried.unpack(fatrop.x)[0]
    assert b.duration == pytest.approx(a.duration, abs=1e-9)
    np.testing.assert_allclose(b.states, a.states, atol=1e-8)


@pytest.mark.parametrize("transcribe", [lambda p, **k: multiple_shooting(p, "rk4", 1, **k),
                                        lambda p, **k: collocation(p, 3, "radau", **k)],
                         ids=["shooting", "radau"])
def test_a_constraint_at_an_intervals_end_is_stagewise_in_carried_form(transcribe):
    """A speed limit held at each interval's end under its push (``nodes = "end"``) joins two
    nodes in the plain NLP; in carried form it takes the interval's own end state, a row of
    one stage, and FATROP reaches IPOPT's optimum with the limit active."""
    from planner.ocp.problem import Constraint

    base = _double_integrator(N, T)
    (move,) = base.phases
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    # the speed an instant after the interval, under its push
    limit = Constraint("speed", ca.Function("v", [x, u], [x[1] + 0.05 * u[0]], ["x", "u"],
                                            ["v"]), np.full(1, -0.6), np.full(1, 0.6),
                       nodes="end")
    phase = Phase("move", move.ode, N, T, move.running_cost, move.u_lb, move.u_ub,
                  path=(limit,))
    problem = Problem("di", base.state_names, base.control_names, (phase,), base.x_lb,
                      base.x_ub, initial=base.initial, final=base.final,
                      parameters=base.parameters)
    with pytest.raises(NotStagewise, match=r"move\.speed\[0\] row 0 couples stages 0 and 1"):
        stage_order(transcribe(problem).nlp)
    carried = transcribe(problem, carried=True)
    ipopt = solve(transcribe(problem).nlp, SolverOptions(tol=1e-10))
    fatrop = solve(carried.nlp, SolverOptions(name="fatrop", tol=1e-10))
    assert fatrop.status.value == ipopt.status.value == "success"
    assert fatrop.cost == pytest.approx(ipopt.cost, rel=1e-7)
    assert ipopt.cost > LEAST_EFFORT * 1.05  # the limit shapes the optimum
    seg = carried.unpack(fatrop.x)[0]
    after = seg.states[1:, 1] + 0.05 * seg.controls[:, 0]
    assert after.max() == pytest.approx(0.6, abs=1e-6)


def test_periodicity_outside_the_carried_form_is_refused_naming_its_row():
    ode = _double_integrator().phases[0].ode
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    effort = ca.Function("l", [x, u], [ca.sumsqr(x) + u[0] ** 2], ["x", "u"], ["l"])
    phase = Phase("loop", ode, 10, 1.0, effort, np.full(1, -1.0), np.full(1, 1.0))
    problem = Problem("loop", ("x", "v"), ("u",), (phase,), np.full(2, -5.0), np.full(2, 5.0),
                      periodic=True)
    tr = multiple_shooting(problem, "rk4", 1)
    with pytest.raises(NotStagewise, match=r"periodicity row 0 couples stages 0 and 10"):
        stage_order(tr.nlp)


def test_a_fatrop_solve_over_its_time_limit_is_reported_as_such():
    """The limit is the behaviour under test: 1 µs, past before the first iteration ends on
    any machine, so the outcome does not depend on how busy it is."""
    tr = multiple_shooting(_double_integrator(N, T), "rk4", 2)
    r = solve(tr.nlp, SolverOptions(name="fatrop", time_limit=1e-6))
    assert r.status.value == "time_limit" and r.status.exit_code() == 5


def test_a_fatrop_solve_stopped_by_its_iteration_limit_is_reported_as_such():
    """FATROP returns an unknown status when it runs out of iterations: that is the iteration
    limit (exit 5), not a failure (exit 4)."""
    tr = multiple_shooting(_double_integrator(N, T), "rk4", 2)
    r = solve(tr.nlp, SolverOptions(name="fatrop", max_iter=2))
    assert r.status.value == "iteration_limit" and r.status.exit_code() == 5


@pytest.mark.parametrize("transcribe", [lambda p, **k: multiple_shooting(p, "rk4", 1, **k),
                                        lambda p, **k: collocation(p, 3, "radau", **k)],
                         ids=["shooting", "radau"])
def test_a_phases_end_constraint_holds_where_its_guard_would(transcribe):
    """The double integrator's goal held as the phase's end constraint (``Phase.end``) rather
    than the problem's final one: the same optimum, by IPOPT on the plain NLP and by FATROP
    on the carried one."""
    from planner.ocp.problem import Constraint

    base = _double_integrator(N, T)
    (move,) = base.phases
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    at_rest = Constraint("at_rest", ca.Function("r", [x, u], [x - ca.DM([1.0, 0.0])],
                                                ["x", "u"], ["r"]), np.zeros(2), np.zeros(2))
    phase = Phase("move", move.ode, N, T, move.running_cost, move.u_lb, move.u_ub,
                  end=(at_rest,))
    problem = Problem("di", base.state_names, base.control_names, (phase,), base.x_lb,
                      base.x_ub, initial=base.initial, parameters=base.parameters)
    reference = solve(transcribe(base).nlp, SolverOptions(tol=1e-10))
    ipopt = solve(transcribe(problem).nlp, SolverOptions(tol=1e-10))
    fatrop = solve(transcribe(problem, carried=True).nlp, SolverOptions(name="fatrop",
                                                                        tol=1e-10))
    assert reference.status.value == ipopt.status.value == fatrop.status.value == "success"
    assert ipopt.cost == pytest.approx(reference.cost, rel=1e-8)
    assert fatrop.cost == pytest.approx(reference.cost, rel=1e-7)
