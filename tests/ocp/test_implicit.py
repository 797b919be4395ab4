"""Implicit (inverse-dynamics) collocation: accelerations as variables, M(q) a + b − τ = 0 at
the collocation points. It is the explicit collocation's NLP with a = M⁻¹(τ − b) lifted out, so
the two share their optima."""

import numpy as np
import pytest

from planner import systems
from planner.errors import ConfigError
from planner.ocp import solve
from planner.ocp.problem import with_inputs
from planner.planning import transcribe
from planner.systems.mjcf_model import load_config, system_for
from tests.multibody.chains import chain_xml

TASK = """[task]
goal = { j0 = 0.4, j1 = 0.4, j2 = 0.4 }
horizon = 1.0
[transcription]
method = "collocation"
scheme = "radau"
intervals = 12
"""


def _transcribed(tmp_path, joint, dynamics):
    model, task = tmp_path / f"chain_{joint}.xml", tmp_path / "task.toml"
    model.write_text(chain_xml(3, joint))
    goal = ("j0 = 0.4, j1 = 0.4, j2 = 0.4" if joint == "hinge" else
            ", ".join(f"j{i} = [0.98006658, 0.19866933, 0.0, 0.0]" for i in range(3)))
    task.write_text(TASK.replace("j0 = 0.4, j1 = 0.4, j2 = 0.4", goal))
    config = load_config(model, task, [f"transcription.dynamics={dynamics}"])
    return config, transcribe(config, system_for(model).build(config))


@pytest.mark.parametrize("joint", ["hinge", "ball"])
def test_the_explicit_optimum_is_the_implicit_ones_and_its_accelerations_the_odes(tmp_path,
                                                                                  joint):
    config, explicit = _transcribed(tmp_path, joint, "explicit")
    r = solve(explicit.nlp, config.solver.options_for(explicit))
    assert r.status.converged
    config, implicit = _transcribed(tmp_path, joint, "implicit")
    phase = implicit.problem.phases[0]
    X, U = (explicit.nlp.value(f"motion.{k}", r.x) for k in ("x", "u"))
    Xc = explicit.nlp.value("motion.xc", r.x)
    implicit.set_guess("motion", X.T, U.T)
    implicit.nlp.set_guess("motion.xc", Xc)
    ode = with_inputs(phase.ode, phase, implicit.problem, "xdot").map(Xc.shape[1])
    nv = phase.implicit.na
    implicit.nlp.set_guess("motion.ac", np.asarray(ode(Xc, np.repeat(U, 3, axis=1)))[-nv:])
    r2 = solve(implicit.nlp, config.solver.options_for(implicit))
    assert r2.status.converged and r2.iterations <= 15  # from the optimum: the barrier's descent
    assert r2.cost == pytest.approx(r.cost, rel=1e-6)
    Xc2, Ac2 = (implicit.nlp.value(f"motion.{k}", r2.x) for k in ("xc", "ac"))
    U2 = implicit.nlp.value("motion.u", r2.x)
    a = np.asarray(ode(Xc2, np.repeat(U2, 3, axis=1)))[-nv:]
    np.testing.assert_allclose(Ac2, a, atol=1e-6 * np.abs(a).max())


def test_the_implicit_guess_takes_the_odes_accelerations_at_the_guessed_points(tmp_path):
    _, implicit = _transcribed(tmp_path, "hinge", "implicit")
    phase = implicit.problem.phases[0]
    Ac = implicit.nlp.value("motion.ac", implicit.nlp.x0)
    Xc = implicit.nlp.value("motion.xc", implicit.nlp.x0)
    U = implicit.nlp.value("motion.u", implicit.nlp.x0)
    ode = with_inputs(phase.ode, phase, implicit.problem, "xdot").map(Xc.shape[1])
    a = np.asarray(ode(Xc, np.repeat(U, 3, axis=1)))[-phase.implicit.na:]
    assert np.abs(a).max() > 1.0  # gravity pulls the guessed poses: not a zero guess
    np.testing.assert_allclose(Ac, a, rtol=1e-12, atol=1e-12)


def test_implicit_dynamics_need_collocation(tmp_path):
    model, task = tmp_path / "chain.xml", tmp_path / "task.toml"
    model.write_text(chain_xml(2))
    task.write_text('[task]\ngoal = { j0 = 0.1 }\n[transcription]\ndynamics = "implicit"\n')
    with pytest.raises(ConfigError, match=r"transcription\.dynamics.*collocation"):
        load_config(model, task)


def test_a_phase_without_an_inverse_dynamics_form_is_refused_by_name():
    system = systems.get("cart_pendulum")
    config = system.load_config("swing_up", ["transcription.method=collocation",
                                             "transcription.dynamics=implicit"])
    with pytest.raises(ConfigError, match=r"transcription\.dynamics: phase .* has no "
                                          r"inverse-dynamics form"):
        transcribe(config, system.build(config))


@pytest.mark.parametrize("joint", ["hinge", "ball"])
def test_the_lifted_optimum_is_an_implicit_optimum(tmp_path, joint):
    """The lifted NLP is the implicit one with the recursion's intermediate quantities as
    variables: its optimum, its w dropped, is the implicit NLP's (started there, the implicit
    solve stays). Each may find another local optimum from the same guess (the ball chain's
    two forms do, 4e-4 apart), so the optimum is carried over, not searched twice."""
    config, lifted = _transcribed(tmp_path, joint, "lifted")
    assert lifted.method == "collocation/radau3/lifted" and lifted.lifted
    r = solve(lifted.nlp, config.solver.options_for(lifted))
    assert r.status.converged
    config, implicit = _transcribed(tmp_path, joint, "implicit")
    for k in ("x", "u", "xc", "ac"):
        implicit.nlp.set_guess(f"motion.{k}", lifted.nlp.value(f"motion.{k}", r.x))
    r2 = solve(implicit.nlp, config.solver.options_for(implicit))
    assert r2.status.converged and r2.iterations <= 25
    assert r2.cost == pytest.approx(r.cost, rel=1e-5)
    if joint == "hinge":  # the ball chain's optimum is flat: 1e-6 in cost moves its rates
        for k in ("x", "u", "ac"):
            a = lifted.nlp.value(f"motion.{k}", r.x)
            b = implicit.nlp.value(f"motion.{k}", r2.x)
            np.testing.assert_allclose(b, a, atol=1e-5 * max(np.abs(a).max(), 1.0))


def test_the_lifted_guess_satisfies_the_lifted_recursion(tmp_path):
    _, lifted = _transcribed(tmp_path, "ball", "lifted")
    phase = lifted.problem.phases[0]
    lf = phase.implicit.lifted
    x0 = lifted.nlp.x0
    Xc, Ac, Wc = (lifted.nlp.value(f"motion.{k}", x0) for k in ("xc", "ac", "wc"))
    assert Wc.shape == (lf.nw, Xc.shape[1]) and np.abs(Wc).max() > 1.0
    U = lifted.nlp.value("motion.u", x0)
    r = np.asarray(with_inputs(lf.residual, phase, lifted.problem, "r", phase.implicit.na,
                               lf.nw).map(Xc.shape[1])(Xc, Ac, Wc, np.repeat(U, 3, axis=1)))
    rows = r[:-phase.implicit.na]
    np.testing.assert_allclose(rows, 0.0, atol=1e-10)


def test_the_8_link_chain_converges_with_collocations_pivot_tolerance(tmp_path):
    """With MUMPS's pivot tolerance at IPOPT's default (1e-6) this solve regularizes the Hessian
    in every iteration and is still short of the tolerance after 400; collocation's own (1e-4,
    ``AUTO_PIVOT_TOLERANCE``) solves it."""
    model, task = tmp_path / "chain8.xml", tmp_path / "task.toml"
    model.write_text(chain_xml(8))
    goal = ", ".join(f"j{i} = 0.125" for i in range(8))
    task.write_text(f'[task]\ngoal = {{ {goal} }}\nhorizon = 1.5\n[transcription]\n'
                    'intervals = 30\nmethod = "collocation"\nscheme = "radau"\n'
                    'dynamics = "implicit"\n')
    config = load_config(model, task, ["solver.max_iter=300"])
    tr = transcribe(config, system_for(model).build(config))
    options = config.solver.options_for(tr)
    assert options.pivot_tolerance == 1e-4
    r = solve(tr.nlp, options)
    assert r.status.converged and r.iterations <= 250
