"""Inverse dynamics, recursive and lifted: τ = M(q) a + b(q, v), armature included, on every
fixture; the lifted recursion's equations hold at the values its guess gives, and their
derivatives stay local to the links."""

import casadi as ca
import mujoco
import numpy as np
import pytest

from planner.multibody import load_mjcf
from planner.multibody.facade import Tree
from planner.multibody.mjcf import tree_from_model
from tests.multibody.chains import chain_xml
from tests.multibody.states import FIXTURES, random_state

FIXTURE_NAMES = sorted(p.stem for p in FIXTURES.glob("*.xml"))


def _check(tree, m, rng, draws=10):
    dyn = tree.dynamics
    for _ in range(draws):
        q, v, tau = random_state(m, rng)
        qi = tree.to_internal(q)
        a = np.asarray(dyn.forward_dynamics(qi, v, tau)).ravel()
        want = tau + np.asarray(dyn.passive_forces(qi, v)).ravel()
        scale = max(1.0, np.abs(want).max())
        got = np.asarray(dyn.inverse_dynamics(qi, v, a)).ravel()
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * scale)
        w = np.asarray(dyn.lift(qi, v, a)).ravel()
        rows, tau_lifted = (np.asarray(r).ravel() for r in dyn.lifted_inverse_dynamics(qi, v, a, w))
        assert np.abs(rows).max(initial=0.0) < 1e-12 * max(1.0, np.abs(w).max(initial=0.0))
        np.testing.assert_allclose(tau_lifted, want, rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize("fixture", FIXTURE_NAMES)
def test_inverse_dynamics_undo_the_forward_dynamics_armature_included(fixture):
    """The recursion gave M(q) a + b without the joints' and tendons' armature, so an implicit
    plan of a model with armature solved other dynamics than its explicit plan."""
    path = FIXTURES / f"{fixture}.xml"
    _check(load_mjcf(path), mujoco.MjModel.from_xml_path(str(path)), np.random.default_rng(3))


def test_a_model_with_armature_is_among_the_fixtures():
    dyn = load_mjcf(FIXTURES / "every_field.xml").dynamics
    assert any(j.armature for j in dyn.spec.joints) and any(t.armature for t in dyn.spec.tendons)


@pytest.mark.parametrize("joint", ["hinge", "ball"])
def test_the_lifted_recursion_holds_on_a_long_chain(joint):
    xml = chain_xml(16, joint)
    tree = Tree(tree_from_model(mujoco.MjModel.from_xml_string(xml), (), source="chain"))
    _check(tree, mujoco.MjModel.from_xml_string(xml), np.random.default_rng(8), draws=3)


def _hessian_nonzeros(f):
    ins = [ca.SX.sym(n, f.size1_in(i)) for i, n in enumerate(f.name_in())]
    outs = f.call(ins)
    lam = ca.SX.sym("lam", sum(o.numel() for o in outs))
    lagrangian = ca.dot(lam, ca.vertcat(*outs))
    return ca.hessian(lagrangian, ca.vertcat(*ins))[0].nnz()


def test_the_lifted_recursions_derivatives_grow_linearly_with_the_links():
    """The recursive residual's Hessian fills n² entries in a chain (every torque depends on
    every joint below it); the lifted one's grows by the same amount per link."""
    def nnz(n, lifted):
        xml = chain_xml(n, "hinge")
        dyn = Tree(tree_from_model(mujoco.MjModel.from_xml_string(xml), (),
                                   source="chain")).dynamics
        f = dyn.lifted_inverse_dynamics if lifted else dyn.inverse_dynamics
        return _hessian_nonzeros(f)

    l8, l16, l32 = (nnz(n, True) for n in (8, 16, 32))
    assert (l32 - l16) / (l16 - l8) == pytest.approx(2.0, rel=0.05)
    r8, r16 = nnz(8, False), nnz(16, False)
    assert r16 / r8 > 3.5  # quadratic
