"""Compiled Functions equal interpreted ones and are cached by their source's hash."""

import casadi as ca
import numpy as np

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
