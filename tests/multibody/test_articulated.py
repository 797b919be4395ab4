"""The articulated-body algorithm: the mass matrix's accelerations, on MuJoCo's chains of any
length, in an expression that grows linearly with the links."""

import mujoco
import numpy as np
import pytest

from planner.multibody import load_mjcf
from planner.multibody.facade import Tree
from planner.multibody.mjcf import tree_from_model
from tests.multibody.chains import chain_xml
from tests.multibody.states import FIXTURES, mujoco_reference, random_state, unconstrained

FIXTURE_NAMES = sorted(p.stem for p in FIXTURES.glob("*.xml"))


def chain_tree(xml: str) -> Tree:
    return Tree(tree_from_model(mujoco.MjModel.from_xml_string(xml), (), source="chain"))


@pytest.mark.parametrize("fixture", FIXTURE_NAMES)
@pytest.mark.parametrize("rotation", ["quat", "dcm"])
def test_the_recursion_gives_the_mass_matrix_factorizations_accelerations(fixture, rotation):
    tree = load_mjcf(FIXTURES / f"{fixture}.xml", rotation=rotation)
    dyn = tree.dynamics
    m = mujoco.MjModel.from_xml_path(str(FIXTURES / f"{fixture}.xml"))
    rng = np.random.default_rng(17)
    for _ in range(20):
        q, v, tau = random_state(m, rng)
        qi = tree.to_internal(q)
        a = np.asarray(dyn.forward_dynamics(qi, v, tau)).ravel()
        b = np.asarray(dyn.forward_dynamics_crba(qi, v, tau)).ravel()
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * max(1.0, np.abs(b).max()))


@pytest.mark.parametrize("joint", ["hinge", "ball"])
def test_a_long_chains_accelerations_are_mujocos(joint):
    m = unconstrained(mujoco.MjModel.from_xml_string(chain_xml(24, joint)))
    tree = chain_tree(chain_xml(24, joint))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(5)
    for _ in range(10):
        q, v, tau = random_state(m, rng)
        _, _, qacc = mujoco_reference(m, d, q, v, tau)
        a = np.asarray(tree.forward_dynamics(q, v, tau)).ravel()
        np.testing.assert_allclose(a, qacc, rtol=0, atol=1e-8 * max(1.0, np.abs(qacc).max()))


@pytest.mark.parametrize("joint", ["hinge", "ball"])
def test_the_forward_dynamics_expression_grows_linearly_with_the_links(joint):
    """Each link adds the same number of instructions from 8 to 32 links (sixteen links more
    cost twice what eight more did), where the composite-rigid-body factorization's cost per
    link grows with n."""
    def size(n, crba=False):
        dyn = chain_tree(chain_xml(n, joint)).dynamics
        f = dyn.forward_dynamics_crba if crba else dyn.forward_dynamics
        return f.n_instructions()

    s8, s16, s32 = size(8), size(16), size(32)
    assert (s32 - s16) / (s16 - s8) == pytest.approx(2.0, rel=0.05)
    assert size(16, crba=True) / 16 > 1.5 * size(8, crba=True) / 8


def test_a_tendon_with_armature_takes_the_mass_matrix_factorization():
    """Its armature couples dofs outside the tree's recursion (as MuJoCo adds it to M)."""
    dyn = load_mjcf(FIXTURES / "every_field.xml").dynamics
    assert any(t.armature for t in dyn.spec.tendons)
    assert dyn.forward_dynamics is dyn.forward_dynamics_crba
    plain = load_mjcf(FIXTURES / "branching_tree.xml").dynamics
    assert plain.forward_dynamics is not plain.forward_dynamics_crba
