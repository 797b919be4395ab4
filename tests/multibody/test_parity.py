"""The analytic tree against MuJoCo on random states: mass matrix, bias forces, accelerations,
energies, sites and coordinate rates."""

import mujoco
import numpy as np
import pytest

from planner.multibody import load_mjcf
from tests.multibody.states import FIXTURES, mujoco_reference, random_state, unconstrained

N_STATES = 100
CASES = [
    ("hinge_chain_3d", "quat"),
    ("planar_base_legs", "quat"),
    ("ball_pendulum", "quat"),
    ("ball_pendulum", "dcm"),
    ("free_body", "quat"),
    ("free_body", "dcm"),
    ("branching_tree", "quat"),
    ("branching_tree", "dcm"),
    ("welded_subtree", "quat"),
    ("passive_joints", "quat"),
    ("passive_joints", "dcm"),
]


def assert_rel(actual, expected, rtol=1e-9):
    scale = max(1.0, float(np.max(np.abs(expected))))
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rtol * scale)


def assert_parity(tree, m, seed):
    """Mass matrix, bias forces and accelerations agree with MuJoCo on N_STATES random states."""
    assert (tree.nq, tree.nv) == (m.nq, m.nv)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(seed)
    for _ in range(N_STATES):
        q, v, tau = random_state(m, rng)
        M, bias, qacc = mujoco_reference(m, d, q, v, tau)
        assert_rel(tree.mass_matrix(q), M)
        assert_rel(tree.bias_forces(q, v), bias)
        assert_rel(tree.forward_dynamics(q, v, tau), qacc)


@pytest.mark.parametrize(("fixture", "rotation"), CASES)
def test_dynamics_match_mujoco(fixture, rotation):
    path = FIXTURES / f"{fixture}.xml"
    m = unconstrained(mujoco.MjModel.from_xml_path(str(path)))
    assert_parity(load_mjcf(path, rotation=rotation), m, 2026)


def test_weld_by_name_matches_model_without_the_joint():
    path = FIXTURES / "welded_subtree.xml"
    spec = mujoco.MjSpec.from_file(str(path))
    spec.delete(spec.body("upper").joints[0])
    m = unconstrained(spec.compile())
    assert (m.nq, m.nv) == (5, 4)
    assert_parity(load_mjcf(path, weld=("upper",)), m, 7)


@pytest.mark.parametrize("fixture", ["hinge_chain_3d", "branching_tree", "passive_joints",
                                     "every_field"])
@pytest.mark.parametrize("rotation", ["quat", "dcm"])
@pytest.mark.parametrize("gravity", [True, False])
def test_energies_match_mujoco(fixture, rotation, gravity):
    """Kinetic and potential energy, and the dampers' power (−qvel · qfrc_damper); without
    gravity MuJoCo's potential energy is the springs' alone (``elastic_energy``)."""
    path = FIXTURES / f"{fixture}.xml"
    m = unconstrained(mujoco.MjModel.from_xml_path(str(path)))
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    if not gravity:
        m.opt.gravity[:] = 0.0
    d = mujoco.MjData(m)
    tree = load_mjcf(path, rotation=rotation)
    dyn = tree.dynamics
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, v, _ = random_state(m, rng)
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        qi = tree.to_internal(q)
        # the tree keeps the file's gravity: without it MuJoCo's potential is the springs'
        U = dyn.potential_energy(qi) if gravity else dyn.elastic_energy(qi)
        assert_rel(float(U), d.energy[0])
        assert_rel(float(dyn.kinetic_energy(qi, v)), d.energy[1])
        assert_rel(float(dyn.damping_power(qi, v)), -d.qvel @ d.qfrc_damper)
        if fixture in ("passive_joints", "every_field"):  # they have springs and dampers
            assert -d.qvel @ d.qfrc_damper > 0 and float(dyn.elastic_energy(qi)) > 0


@pytest.mark.parametrize(("fixture", "site"), [("ball_pendulum", "tip"), ("free_body", "corner"),
                                               ("branching_tree", "fingertip"),
                                               ("branching_tree", "imu")])
@pytest.mark.parametrize("rotation", ["quat", "dcm"])
def test_sites_match_mujoco(fixture, site, rotation):
    path = FIXTURES / f"{fixture}.xml"
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    tree = load_mjcf(path, rotation=rotation)
    f = tree.dynamics.site(site)
    sid = m.site(site).id
    rng = np.random.default_rng(11)
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    for _ in range(20):
        q, v, _ = random_state(m, rng)
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        mujoco.mj_jacSite(m, d, jacp, jacr, sid)
        p, R, lin, ang, J = (np.array(x) for x in f(tree.to_internal(q), v))
        assert_rel(p.ravel(), d.site_xpos[sid])
        assert_rel(R, d.site_xmat[sid].reshape(3, 3))
        assert_rel(J, np.vstack([jacp, jacr]))
        assert_rel(np.r_[lin.ravel(), ang.ravel()], np.vstack([jacp, jacr]) @ v)


@pytest.mark.parametrize("fixture", ["branching_tree", "passive_joints"])
def test_coordinate_rates_match_mujoco_integration(fixture):
    """q̇ = N(q) v against MuJoCo's own position integration over a tiny step."""
    path = FIXTURES / f"{fixture}.xml"
    m = mujoco.MjModel.from_xml_path(str(path))
    tree = load_mjcf(path)
    rng = np.random.default_rng(5)
    h = 1e-7
    for _ in range(10):
        q, v, _ = random_state(m, rng)
        qp, qm = q.copy(), q.copy()
        mujoco.mj_integratePos(m, qp, v, h)
        mujoco.mj_integratePos(m, qm, v, -h)
        qdot = np.array(tree.dynamics.qdot(q, v)).ravel()
        np.testing.assert_allclose(qdot, (qp - qm) / (2 * h), atol=1e-6)
        N = np.array(tree.dynamics.velocity_map(q))
        np.testing.assert_allclose(N @ v, qdot, atol=1e-12)
