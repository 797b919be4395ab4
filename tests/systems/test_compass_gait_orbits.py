"""The compass gait's passive limit cycles through the periodic OCP (guard, impact and
periodicity): the stable and the unstable orbit agree with the Newton fixed points of the
step map and with the published figures (docs/systems/compass_gait.md)."""

import numpy as np
import pytest

from planner.ocp import Problem, SolverOptions, collocation, multiple_shooting, solve
from planner.ocp.periodic import floquet, monodromy
from planner.systems.compass_gait import STATE_NAMES, Model

N = 40
STABLE = ([0.2187, -0.3234, -1.0918, -0.3772], [-0.3234, 0.2187, -1.5, -1.8], 0.7,
          [0.2187, -0.3234, -1.0918, -0.3772, 0.735])
UNSTABLE = ([0.2, -0.3047, -1.2, -0.7], [-0.3, 0.2, -1.5, -1.0], 0.55,
            [0.15, -0.25, -1.1, 0.0, 0.5])
# the figures published in docs/systems/compass_gait.md
PUBLISHED = {"stable": ([0.21867, -0.32339, -1.09183, -0.37718], 0.73472, 0.580),
             "unstable": ([0.20468, -0.30940, -1.20995, -0.71213], 0.58221, 4.29)}


@pytest.fixture(scope="module")
def model():
    return Model()


def _passive(model, transcribe, x0, xT, T0, **kwargs):
    stance = model.stance
    from dataclasses import replace

    stance = replace(stance, intervals=N, duration=T0, duration_bounds=(0.3, 1.2),
                     u_lb=np.zeros(1), u_ub=np.zeros(1))
    problem = Problem("compass_gait/passive", STATE_NAMES, ("hip_torque",), (stance,),
                      np.full(4, -np.inf), np.full(4, np.inf), periodic=True)
    tr = transcribe(problem, **kwargs)
    s = np.linspace(0.0, 1.0, N + 1)[:, None]
    tr.set_guess("stance", (1 - s) * np.asarray(x0) + s * np.asarray(xT), np.zeros((N, 1)), T0)
    return tr, solve(tr.nlp, SolverOptions())


@pytest.mark.parametrize("orbit", ["stable", "unstable"])
def test_the_periodic_ocp_finds_the_passive_orbits(model, orbit):
    x0, xT, T0, guess = STABLE if orbit == "stable" else UNSTABLE
    tr, r = _passive(model, multiple_shooting, x0, xT, T0, method="rk4", n_sub=4)
    assert r.status.value == "success" and r.constraint_violation < 1e-7
    seg = tr.unpack(r.x)[0]
    x_star, T_star = model.passive_gait(guess)
    # the OCP's RK4 (40 × 4 steps) against the step map's (200 steps)
    np.testing.assert_allclose(seg.states[0], x_star, atol=1e-6)
    assert seg.duration == pytest.approx(T_star, abs=1e-6)
    assert abs(float(model.guard(seg.states[-1]))) < 1e-7
    np.testing.assert_allclose(np.array(model.impact(seg.states[-1])).ravel(), seg.states[0],
                               atol=1e-7)
    rho = max(abs(complex(*f["value"])) for f in floquet(
        monodromy(tr.problem, [seg], method="rk4", n_sub=4)))
    rho_map = max(abs(complex(*f["value"])) for f in floquet(model.monodromy(x_star, T_star)))
    assert rho == pytest.approx(rho_map, rel=1e-4)
    fixed, step, radius = PUBLISHED[orbit]
    np.testing.assert_allclose(seg.states[0], fixed, atol=5e-6)
    assert seg.duration == pytest.approx(step, abs=5e-6)
    assert rho == pytest.approx(radius, abs=5e-3)
    names = {b.name for b, *_ in tr.nlp.constraints}
    assert names == {"stance.dyn_gap", "stance.guard", "periodicity"}


def test_collocation_finds_the_same_passive_gait(model):
    x0, xT, T0, guess = STABLE
    tr, r = _passive(model, collocation, x0, xT, T0, degree=3, scheme="legendre")
    assert r.status.value == "success"
    seg = tr.unpack(r.x)[0]
    x_star, T_star = model.passive_gait(guess)
    np.testing.assert_allclose(seg.states[0], x_star, atol=1e-6)
    assert abs(seg.duration - T_star) < 1e-6
    names = {b.name for b, *_ in tr.nlp.constraints}
    assert names == {"stance.collocation", "stance.continuity", "stance.guard", "periodicity"}
