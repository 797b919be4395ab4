"""The phase-based OCP layer on problems small enough to solve by hand: a bouncing ball (one
phase through an impact, or two joined at the apex), a double integrator steered to a target
given as an NLP parameter, and a phase with an algebraic variable."""

import casadi as ca
import numpy as np
import pytest

from planner.ocp import (
    Algebraic,
    Constraint,
    Parameter,
    Phase,
    Problem,
    SolverOptions,
    collocation,
    multiple_shooting,
    solve,
)
from planner.ocp.periodic import floquet, monodromy, saltation
from planner.ocp.transcription import Mapping

G, V0 = 9.81, 3.0  # m/s², the launch speed


def _ball():
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    ode = ca.Function("ode", [x, u], [ca.vertcat(x[1], -G + u[0])], ["x", "u"], ["xdot"])
    effort = ca.Function("l", [x, u], [u[0] ** 2], ["x", "u"], ["l"])
    ground = ca.Function("ground", [x], [x[0]], ["x"], ["g"])
    bounce = ca.Function("bounce", [x], [ca.vertcat(x[0], -x[1])], ["x"], ["x_plus"])
    apex = ca.Function("apex", [x], [x[1]], ["x"], ["g"])
    return ode, effort, ground, bounce, apex


def _launch():
    """The launch speed; the height follows from the periodicity of h (energy conservation
    already returns the speed, so periodicity in v would be redundant)."""
    x, T = ca.SX.sym("x", 2), ca.SX.sym("T")
    return Constraint("launch", ca.Function("launch", [x, T], [x[1]], ["x", "T"], ["launch"]),
                      np.array([V0]), np.array([V0]))


BOTH_TRANSCRIPTIONS = pytest.mark.parametrize(("transcribe", "kwargs"), [
    (multiple_shooting, {"method": "rk4", "n_sub": 2}),
    (collocation, {"degree": 3}),
], ids=["shooting", "collocation"])


def _bouncing(transcribe, **kwargs):
    ode, effort, ground, bounce, _ = _ball()
    flight = Phase("flight", ode, 20, 0.5, effort, np.zeros(1), np.zeros(1),
                   duration_bounds=(0.1, 2.0), guard=ground, jump=bounce)
    problem = Problem("ball", ("h", "v"), ("push",), (flight,), np.full(2, -np.inf),
                      np.full(2, np.inf), initial=(_launch(),), periodic=True,
                      periodic_skip=(1,))
    tr = transcribe(problem, **kwargs)
    s = np.linspace(0, 1, 21)[:, None]
    tr.set_guess("flight", np.hstack([0.5 * np.sin(np.pi * s), V0 * (1 - 2 * s)]),
                 np.zeros((20, 1)), 0.5)
    return tr, solve(tr.nlp, SolverOptions(tol=1e-12))


@BOTH_TRANSCRIPTIONS
def test_a_bouncing_ball_flies_for_2_v0_over_g(transcribe, kwargs):
    tr, r = _bouncing(transcribe, **kwargs)
    assert r.status.value == "success"
    seg = tr.unpack(r.x)[0]
    # RK4 and Gauss–Legendre of degree 3 integrate a constant acceleration exactly
    assert seg.duration == pytest.approx(2 * V0 / G, abs=1e-9)
    np.testing.assert_allclose(seg.states[-1], [0.0, -V0], atol=1e-9)
    assert seg.states[:, 0].max() == pytest.approx(V0 ** 2 / (2 * G), abs=1e-3)


def test_the_bouncing_balls_monodromy_is_the_one_worked_by_hand():
    """Φ(T) = [[1, T], [0, 1]], saltation [[0, 0], [−g/v₀, 1]] at the impact, DΔ = diag(1, −1):
    Ψ = [[0, 0], [g/v₀, 1]], multipliers 0 (trivial: the orbit returns to the ground) and 1
    (the neighbouring orbits of other energies)."""
    tr, r = _bouncing(multiple_shooting, method="rk4", n_sub=2)
    seg = tr.unpack(r.x)[0]
    Psi = monodromy(tr.problem, [seg], method="rk4", n_sub=2)
    np.testing.assert_allclose(Psi, [[0.0, 0.0], [G / V0, 1.0]], atol=1e-9)
    mult = floquet(Psi)
    assert [f["trivial"] for f in mult] == [False, True]
    assert mult[0]["value"] == pytest.approx([1.0, 0.0], abs=1e-9)
    S = saltation(tr.problem.phases[0], np.array([0.0, -V0]), np.zeros(1))
    np.testing.assert_allclose(S, [[0.0, 0.0], [G / V0, -1.0]], atol=1e-12)  # DΔ (I − …)


def test_two_phases_joined_at_the_apex_each_last_v0_over_g():
    ode, effort, ground, bounce, apex = _ball()
    up = Phase("up", ode, 10, 0.3, effort, np.zeros(1), np.zeros(1), duration_bounds=(0.05, 1),
               guard=apex)
    down = Phase("down", ode, 10, 0.3, effort, np.zeros(1), np.zeros(1),
                 duration_bounds=(0.05, 1), guard=ground, jump=bounce)
    problem = Problem("ball2", ("h", "v"), ("push",), (up, down), np.full(2, -np.inf),
                      np.full(2, np.inf), initial=(_launch(),), periodic=True,
                      periodic_skip=(1,))
    tr = multiple_shooting(problem, "rk4", 1)
    s = np.linspace(0, 1, 11)[:, None]
    tr.set_guess("up", np.hstack([0.4 * s, V0 * (1 - s)]), np.zeros((10, 1)), 0.3)
    tr.set_guess("down", np.hstack([0.4 * (1 - s), -V0 * s]), np.zeros((10, 1)), 0.3)
    r = solve(tr.nlp, SolverOptions(tol=1e-12))
    assert r.status.value == "success"
    up_seg, down_seg = tr.unpack(r.x)
    assert up_seg.duration == pytest.approx(V0 / G, abs=1e-9)
    assert down_seg.duration == pytest.approx(V0 / G, abs=1e-9)
    assert down_seg.t[0] == pytest.approx(up_seg.t[-1])  # times run on across the phases
    np.testing.assert_allclose(up_seg.states[-1], down_seg.states[0], atol=1e-9)
    Psi = monodromy(problem, [up_seg, down_seg], method="rk4")
    np.testing.assert_allclose(Psi, [[0.0, 0.0], [G / V0, 1.0]], atol=1e-8)


def _double_integrator(N=40, T=2.0):
    """ẍ = u from rest at 0 to rest at the target p (an NLP parameter), min ∫u²."""
    x, u, p = ca.SX.sym("x", 2), ca.SX.sym("u", 1), ca.SX.sym("p", 1)
    ode = ca.Function("ode", [x, u], [ca.vertcat(x[1], u[0])], ["x", "u"], ["xdot"])
    effort = ca.Function("l", [x, u], [u[0] ** 2], ["x", "u"], ["l"])
    Tt = ca.SX.sym("T")
    start = Constraint("start", ca.Function("s", [x, Tt], [x], ["x", "T"], ["s"]),
                       np.zeros(2), np.zeros(2))
    goal = Constraint("goal", ca.Function("g", [x, Tt, p], [x - ca.vertcat(p, 0)],
                                          ["x", "T", "p"], ["g"]), np.zeros(2), np.zeros(2))
    phase = Phase("move", ode, N, T, effort, np.full(1, -50.0), np.full(1, 50.0))
    return Problem("di", ("x", "v"), ("u",), (phase,), np.full(2, -np.inf), np.full(2, np.inf),
                   initial=(start,), final=(goal,), parameters=(Parameter("target",
                                                                          np.ones(1)),))


def test_a_parameter_changes_the_target_without_rebuilding_the_nlp():
    """With piecewise-constant controls on N intervals the least effort to move a distance d in
    T is 12 d² / (T³ (1 − 1/N²)) (the continuous optimum 12 d²/T³ as N grows)."""
    N, T = 40, 2.0
    tr = multiple_shooting(_double_integrator(N, T), "rk4", 1)
    costs = []
    for d in (1.0, 2.0):
        tr.nlp.set_parameter("target", [d])
        r = solve(tr.nlp, SolverOptions(tol=1e-12))
        assert r.status.value == "success"
        assert tr.unpack(r.x)[0].states[-1] == pytest.approx([d, 0.0], abs=1e-9)
        costs.append(r.cost)
    expected = [12 * d ** 2 / (T ** 3 * (1 - 1 / N ** 2)) for d in (1.0, 2.0)]
    np.testing.assert_allclose(costs, expected, rtol=1e-9)


def test_an_algebraic_variable_enters_the_dynamics_and_its_path_constraint():
    """ẍ = z with z an algebraic variable tied to the control by z = 2u: the optimum is the
    double integrator's with u halved (effort a quarter)."""
    N, T = 40, 2.0
    x, u, z = ca.SX.sym("x", 2), ca.SX.sym("u", 1), ca.SX.sym("z", 1)
    ode = ca.Function("ode", [x, z], [ca.vertcat(x[1], z[0])], ["x", "z"], ["xdot"])
    effort = ca.Function("l", [u], [u[0] ** 2], ["u"], ["l"])
    tie = Constraint("tie", ca.Function("tie", [u, z], [z - 2 * u], ["u", "z"], ["tie"]),
                     np.zeros(1), np.zeros(1))
    base = _double_integrator(N, T)
    phase = Phase("move", ode, N, T, effort, np.full(1, -50.0), np.full(1, 50.0), path=(tie,),
                  algebraic=(Algebraic("force", 1),))
    problem = Problem("di_z", base.state_names, base.control_names, (phase,), base.x_lb,
                      base.x_ub, initial=base.initial, final=base.final,
                      parameters=base.parameters)
    tr = collocation(problem, 3)
    r = solve(tr.nlp, SolverOptions(tol=1e-12))
    assert r.status.value == "success"
    seg = tr.unpack(r.x)[0]
    np.testing.assert_allclose(seg.algebraic[:, 0], 2 * seg.controls[:, 0], atol=1e-9)
    assert r.cost == pytest.approx(12 / (T ** 3 * (1 - 1 / N ** 2)) / 4, rel=1e-6)


@BOTH_TRANSCRIPTIONS
def test_threaded_maps_give_the_serial_solution_iteration_for_iteration(transcribe, kwargs):
    serial_tr, serial = _bouncing(transcribe, **kwargs)
    threaded_tr, threaded = _bouncing(transcribe, mapped=Mapping(threads=2), **kwargs)
    assert "thread" in str(threaded_tr.nlp.g) and "thread" not in str(serial_tr.nlp.g)
    assert threaded.status.value == "success"
    assert threaded.iterations == serial.iterations
    np.testing.assert_allclose(threaded.x, serial.x, rtol=0, atol=1e-12)


def test_a_step_calling_the_ode_gives_the_written_out_steps_solution_iteration_for_iteration():
    _, inline = _bouncing(multiple_shooting, method="rk4", n_sub=2)
    calls_tr, calls = _bouncing(multiple_shooting, method="rk4", n_sub=2, calls=True)
    assert calls_tr.calls
    assert calls.status.value == "success"
    assert calls.iterations == inline.iterations
    np.testing.assert_allclose(calls.x, inline.x, rtol=0, atol=1e-12)


@pytest.mark.parametrize(("step", "integrator", "compiled", "calls"), [
    ("auto", "rk4", True, True), ("auto", "rk4", False, False), ("auto", "rkmk4", True, True),
    ("inline", "rk4", True, False),
    ("calls", "rkmk4", False, True)])
def test_a_compiled_nlp_calls_the_ode_where_that_pays(step, integrator, compiled, calls):
    from planner.ocp.settings import TranscriptionConfig

    ode, effort, *_ = _ball()
    problem = Problem("ball", ("h", "v"), ("push",), (Phase(
        "flight", ode, 10, 0.5, effort, np.zeros(1), np.zeros(1)),), np.full(2, -np.inf),
        np.full(2, np.inf))
    tr = TranscriptionConfig(integrator=integrator, step=step).apply(problem, compiled)
    assert tr.calls is calls
