"""Compiled Functions equal interpreted ones and are cached by their source's hash."""

import os
import shutil

import casadi as ca
import numpy as np
import pytest

from planner import codegen
from planner.multibody import load_mjcf
from tests.multibody.states import FIXTURES


def test_compiled_equals_interpreted(tmp_path, monkeypatch):
    monkeypatch.setenv("TWINPLAN_CACHE", str(tmp_path))
    f = load_mjcf(FIXTURES / "branching_tree.xml").dynamics.forward_dynamics
    g = codegen.compiled(f)
    assert g.name_in() == f.name_in() and g.name_out() == f.name_out()
    rng = np.random.default_rng(0)
    q = np.r_[rng.normal(size=3), 1.0, 0.0, 0.0, 0.0, rng.normal(size=12)]
    args = (q, rng.normal(size=16), rng.normal(size=16))
    np.testing.assert_allclose(np.array(g(*args)), np.array(f(*args)), rtol=1e-12, atol=1e-12)
    libraries = list(tmp_path.glob("*.so"))
    assert len(libraries) == 1
    codegen.compiled(f)  # a second request reuses the library
    assert list(tmp_path.glob("*.so")) == libraries
    assert not list(tmp_path.glob("*.partial"))


def test_without_compiler_the_function_stays_interpreted(monkeypatch):
    monkeypatch.setattr(codegen, "compiler", lambda: None)
    x = ca.SX.sym("x")
    f = ca.Function("sq", [x], [x**2])
    assert codegen.compiled(f) is f


def _bounded_nlp(upper: float):
    from planner.ocp import NLP

    nlp = NLP()
    x = nlp.variable("x", 3, lb=-10.0, ub=upper, guess=0.0)
    nlp.minimize(ca.sumsqr(x - ca.DM([1.0, 2.0, 3.0])) + ca.sum1(x) ** 4 / 100)
    nlp.constrain("ring", ca.sumsqr(x), 0.5, 6.0)
    return nlp


def test_compiled_nlps_differing_only_in_bounds_share_one_library(tmp_path, monkeypatch):
    """The study's tasks differ only in bounds and guess: the second compiled solve reuses the
    first one's library, and compiled solves return what interpreted ones do."""
    from planner.ocp import SolverOptions, solve

    monkeypatch.setenv("TWINPLAN_CACHE", str(tmp_path))
    for upper in (10.0, 1.5):
        nlp = _bounded_nlp(upper)
        native = solve(nlp, SolverOptions(compiled=True))
        plain = solve(nlp, SolverOptions())
        assert native.status.value == plain.status.value == "success"
        assert native.iterations == plain.iterations
        np.testing.assert_allclose(native.x, plain.x, rtol=1e-10, atol=1e-12)
    assert native.x.max() == pytest.approx(1.5)  # the second bound is active
    assert len(list(tmp_path.glob("nlp_*.so"))) == 1
    assert not list(tmp_path.glob("*.partial"))
    assert native.summary["compiled"] == "native" and "compiled" not in plain.summary


def test_a_process_compiles_an_nlp_of_the_same_graph_once(tmp_path, monkeypatch):
    """A study's tasks build the same NLP graph with other bounds and guesses: after the
    first, a compiled solve loads the library without generating the NLP's C source again
    (the generation took 0.34 s of a 0.84 s task, profiled), and still solves its own
    problem."""
    from planner.ocp import SolverOptions, solve

    monkeypatch.setenv("TWINPLAN_CACHE", str(tmp_path))
    generated = []
    original = codegen.nlp_sources

    def counting(solver, directory):
        generated.append(solver.name())
        return original(solver, directory)

    monkeypatch.setattr(codegen, "nlp_sources", counting)
    first = solve(_bounded_nlp(10.0), SolverOptions(compiled=True, tol=1e-9))
    second = solve(_bounded_nlp(1.5), SolverOptions(compiled=True))
    assert len(generated) == 1
    assert first.summary["compiled"] == second.summary["compiled"] == "native"
    assert second.x.max() == pytest.approx(1.5)
    plain = solve(_bounded_nlp(1.5), SolverOptions())
    np.testing.assert_allclose(second.x, plain.x, rtol=1e-10, atol=1e-12)
    other = _bounded_nlp(1.5)
    other.minimize(ca.sum1(other.x) ** 2)  # another graph: generated anew
    solve(other, SolverOptions(compiled=True))
    assert len(generated) == 2


def test_a_limited_memory_solve_does_not_lend_its_hessian_free_library_to_an_exact_one(
        tmp_path, monkeypatch):
    """IPOPT's limited-memory approximation generates no Hessian: the same NLP solved with the
    exact Hessian afterwards builds its own library, and both reach the optimum."""
    from planner.ocp import SolverOptions, solve

    monkeypatch.setenv("TWINPLAN_CACHE", str(tmp_path))
    quasi = solve(_bounded_nlp(1.5), SolverOptions(compiled=True, hessian="limited-memory"))
    exact = solve(_bounded_nlp(1.5), SolverOptions(compiled=True))
    assert quasi.status.value == exact.status.value == "success"
    assert exact.summary["compiled"] == "native"
    np.testing.assert_allclose(quasi.x, exact.x, atol=1e-6)
    assert len(list(tmp_path.glob("nlp_*.so"))) == 2


def test_an_nlp_whose_generated_source_is_over_the_limit_is_solved_interpreted(tmp_path,
                                                                             monkeypatch):
    """A source gcc would take too long (or too much memory) to build is not compiled: the
    solve runs interpreted, says why in its summary, and builds nothing."""
    from planner.ocp import SolverOptions, solve

    monkeypatch.setenv("TWINPLAN_CACHE", str(tmp_path))
    monkeypatch.setenv("TWINPLAN_MAX_NLP_SOURCE_MB", "0.001")  # 1 kB: every NLP is over
    r = solve(_bounded_nlp(10.0), SolverOptions(compiled=True))
    assert r.status.value == "success"
    assert r.summary["compiled"].startswith("interpreted: its generated C is ")
    assert "over the 0.001 MB limit" in r.summary["compiled"]
    assert not list(tmp_path.glob("*.so"))



def _mapped_nlp():
    """20 intervals of a function dense in its 12 inputs: CasADi's derivatives of it carry
    many directions per generated function."""
    from planner.ocp import NLP

    nlp = NLP()
    X = nlp.variable("x", 12, 20, lb=-2.0, ub=2.0, guess=0.1)
    z = ca.SX.sym("z", 12)
    F = ca.Function("F", [z], [ca.vertcat(*[ca.sin(ca.dot(z, ca.DM(np.arange(12.0) + k)))
                                            for k in range(6)])])
    nlp.minimize(ca.sumsqr(F.map(20)(X)) + ca.sumsqr(X) / 10)
    return nlp


def test_an_nlp_over_the_limit_is_generated_again_with_fewer_directions(tmp_path, monkeypatch):
    """Its C at CasADi's default directions per derivative is 0.35 MB, at two 0.17 MB: with
    the limit between them the NLP compiles the second time, and solves as interpreted."""
    from planner.ocp import SolverOptions, solve

    monkeypatch.setenv("TWINPLAN_CACHE", str(tmp_path))
    interpreted = solve(_mapped_nlp(), SolverOptions())
    monkeypatch.setenv("TWINPLAN_MAX_NLP_SOURCE_MB", "0.25")
    r = solve(_mapped_nlp(), SolverOptions(compiled=True))
    assert r.summary["compiled"] == "native"
    assert len(list(tmp_path.glob("nlp_*.so"))) == 1
    assert r.status.value == interpreted.status.value == "success"
    np.testing.assert_allclose(r.x, interpreted.x, atol=1e-8)


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="one core: nothing runs side by side")
def test_an_nlps_functions_compile_side_by_side_into_one_library(tmp_path, monkeypatch):
    """Each function the NLP evaluates is its own translation unit, compiled at the same time
    as the others (the compiler's runs overlap), linked into one library that solves as the
    interpreted NLP does."""
    from planner.ocp import SolverOptions, solve

    runs = tmp_path / "runs"
    wrapper = tmp_path / "cc"
    wrapper.write_text(f"#!/bin/sh\necho start $(date +%s.%N) >> {runs}\nsleep 0.5\n"
                       f"{shutil.which('gcc') or shutil.which('cc')} \"$@\"\nstatus=$?\n"
                       f"echo end $(date +%s.%N) >> {runs}\nexit $status\n")
    wrapper.chmod(0o755)
    monkeypatch.setenv("CC", str(wrapper))
    monkeypatch.setenv("TWINPLAN_CACHE", str(tmp_path / "cache"))
    native = solve(_bounded_nlp(1.5), SolverOptions(compiled=True))
    plain = solve(_bounded_nlp(1.5), SolverOptions())
    assert native.summary["compiled"] == "native"
    np.testing.assert_allclose(native.x, plain.x, rtol=1e-10, atol=1e-12)
    events = [line.split() for line in runs.read_text().splitlines()]
    assert sum(kind == "start" for kind, _ in events) >= 3  # the units and the link
    running, most = 0, 0
    for kind, _ in sorted(events, key=lambda e: float(e[1])):
        running += 1 if kind == "start" else -1
        most = max(most, running)
    assert most >= 2
    assert len(list((tmp_path / "cache").glob("nlp_*.so"))) == 1
