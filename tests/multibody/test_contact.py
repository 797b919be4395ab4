"""Contact mechanics from the tree (planner.multibody.contact) on a hip on slides with one leg,
against MuJoCo's site Jacobian and against the inverted pendulum worked out by hand."""

import casadi as ca
import mujoco
import numpy as np
import pytest

from planner.multibody import load_mjcf
from planner.multibody.contact import (
    Chart,
    constrained_accelerations,
    contact_drift,
    contact_forces,
    contact_jacobian,
    plastic_impact,
    reduced_accelerations,
    rolling_contact_jacobian,
)
from tests.multibody.states import FIXTURES

PATH = FIXTURES / "hopping_leg.xml"
M_HIP, M_LEG, I_LEG, L, G = 3.0, 2.0, 0.2, 1.0, 9.81  # the fixture's numbers
XZ = [[1, 0, 0], [0, 0, 1]]


@pytest.fixture(scope="module")
def dyn():
    return load_mjcf(PATH).dynamics


def pinned(dyn) -> Chart:
    """The foot pinned at the world origin: hip = l (sin φ, cos φ) − its home (0, 1)."""
    r = ca.SX.sym("r", 1)
    q = ca.vertcat(L * ca.sin(r[0]), L * ca.cos(r[0]) - 1.0, r[0])
    return Chart(dyn, ca.Function("chart", [r], [q]))


def test_contact_jacobian_matches_mujoco_site_jacobian(dyn):
    m = mujoco.MjModel.from_xml_path(str(PATH))
    d = mujoco.MjData(m)
    J = contact_jacobian(dyn, "foot", XZ)
    rng = np.random.default_rng(3)
    for _ in range(10):
        d.qpos[:] = rng.normal(size=3)
        mujoco.mj_forward(m, d)
        jacp = np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jacp, None, m.site("foot").id)
        assert np.allclose(np.array(J(d.qpos)), jacp[[0, 2]], atol=1e-12)


def test_contact_jacobian_refuses_axes_that_are_not_3_vectors(dyn):
    with pytest.raises(ValueError, match="3-vectors"):
        contact_jacobian(dyn, "foot", [[1, 0]])


@pytest.mark.parametrize("phi", [0.0, 0.3, -1.1])
def test_pinned_leg_is_the_inverted_pendulum(dyn, phi):
    """About the foot: J φ̈ = (m_h l + m l/2) g sin φ, J = m_h l² + m (l/2)² + I."""
    chart = pinned(dyn)
    ddr, a = chart.accelerations(ca.DM([phi]), ca.DM([0.7]), ca.DM.zeros(3))
    inertia = M_HIP * L ** 2 + M_LEG * (L / 2) ** 2 + I_LEG
    expected = (M_HIP * L + M_LEG * L / 2) * G * np.sin(phi) / inertia
    assert float(ddr) == pytest.approx(expected, rel=1e-12)
    # the foot does not accelerate: J a + J̇ v = 0 along the pinned foot's path
    q, v = chart.state(ca.DM([phi]), ca.DM([0.7]))
    J = ca.Function("J", [dyn.q], [contact_jacobian(dyn, "foot", XZ)(dyn.q)])
    Jdot_v = ca.jacobian(J(dyn.q) @ dyn.v, dyn.q) @ dyn.v
    drift = ca.Function("d", [dyn.q, dyn.v], [Jdot_v])(q, v)
    assert np.allclose(np.array(J(q) @ a + drift), 0, atol=1e-12)


@pytest.mark.parametrize(("phi", "rate"), [(0.0, 0.0), (0.4, 1.3), (-0.8, -2.0)])
def test_contact_forces_are_newtons_law_for_the_centre_of_mass(dyn, phi, rate):
    """λ = m_total (a_c + g ẑ), the centre of mass at k (sin φ, cos φ) from the foot."""
    chart = pinned(dyn)
    r, dr = ca.DM([phi]), ca.DM([rate])
    ddr, a = chart.accelerations(r, dr, ca.DM.zeros(3))
    q, v = chart.state(r, dr)
    lam = np.array(contact_forces(dyn, contact_jacobian(dyn, "foot", XZ)(q), q, v, a,
                                  ca.DM.zeros(3))).ravel()
    mt = M_HIP + M_LEG
    k = (M_HIP * L + M_LEG * L / 2) / mt
    f = float(ddr)
    a_c = k * np.array([np.cos(phi) * f - np.sin(phi) * rate ** 2,
                        -np.sin(phi) * f - np.cos(phi) * rate ** 2])
    assert np.allclose(lam, mt * (a_c + np.array([0, G])), rtol=1e-12, atol=1e-12)
    if phi == 0.0 and rate == 0.0:
        assert lam[1] == pytest.approx(mt * G, rel=1e-14)


def test_plastic_impact_stops_the_foot_and_keeps_angular_momentum_about_it(dyn):
    q = ca.DM([0.1, -0.05, 0.35])
    v_minus = ca.DM([0.8, -1.2, -0.6])  # the foot moving down and forward
    M = dyn.mass_matrix(q)
    J = contact_jacobian(dyn, "foot", XZ)(q)
    v_plus, impulse = plastic_impact(M, J, v_minus)
    assert np.allclose(np.array(J @ v_plus), 0, atol=1e-14)
    assert float(impulse[1]) > 0  # the ground pushes up
    assert float(v_plus.T @ M @ v_plus) < float(v_minus.T @ M @ v_minus)  # energy is lost
    # M Δv = Jᵀ Λ: the impulse acts at the foot only, so angular momentum about it is kept
    assert np.allclose(np.array(M @ (v_plus - v_minus)), np.array(J.T @ impulse), atol=1e-13)
    foot = np.array(dyn.site("foot")(q, v_minus)[0]).ravel()

    def momentum_about_foot(v):
        m = mujoco.MjModel.from_xml_path(str(PATH))
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:] = np.array(q).ravel(), np.array(v).ravel()
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        com = d.subtree_com[0]
        return d.subtree_angmom[0] + np.cross(com - foot, m.body_subtreemass[0]
                                              * d.subtree_linvel[0])

    assert np.allclose(momentum_about_foot(v_plus), momentum_about_foot(v_minus), atol=1e-12)


def test_reduced_accelerations_ldl_and_solve_agree(dyn):
    q = ca.DM([0.0, 0.0, 0.4])
    M = dyn.mass_matrix(q)
    G = ca.DM([[1, 0], [0, 0], [0, 1]])
    rhs = ca.DM([1.0, -2.0])
    assert np.allclose(np.array(reduced_accelerations(M, G, rhs, "ldl")),
                       np.array(reduced_accelerations(M, G, rhs, "solve")), atol=1e-14)


def test_chart_refuses_a_tree_with_rotations():
    tree = load_mjcf(FIXTURES / "ball_pendulum.xml")
    r = ca.SX.sym("r", 1)
    with pytest.raises(Exception, match="hinges and slides"):
        Chart(tree.dynamics, ca.Function("c", [r], [ca.vertcat(r, r, r, r)]))


@pytest.mark.parametrize(("phi", "rate"), [(0.3, 0.7), (-0.9, 1.5)])
def test_constrained_accelerations_equal_the_chart_dynamics(dyn, phi, rate):
    """All coordinates kept and the foot held by J a + J̇ v = 0: the same accelerations and
    contact forces as the dynamics reduced on the pinned foot's chart."""
    chart = pinned(dyn)
    r, dr = ca.DM([phi]), ca.DM([rate])
    _, a_chart = chart.accelerations(r, dr, ca.DM.zeros(3))
    q, v = chart.state(r, dr)
    J = contact_jacobian(dyn, "foot", XZ)
    a, lam = constrained_accelerations(dyn, J(q), contact_drift(dyn, J)(q, v), q, v,
                                       ca.DM.zeros(3))
    np.testing.assert_allclose(np.array(a), np.array(a_chart), atol=1e-11)
    np.testing.assert_allclose(np.array(lam), np.array(contact_forces(dyn, J(q), q, v, a,
                                                                       ca.DM.zeros(3))),
                               atol=1e-10)


def test_rolling_contact_jacobian_is_mujocos_jacobian_of_the_bottom_point(dyn):
    """A foot of radius 0.05 at the site: the material point of the leg at the bottom of the
    ball, as mj_jac gives it for that world point on the leg's body."""
    m = mujoco.MjModel.from_xml_path(str(PATH))
    d = mujoco.MjData(m)
    radius = 0.05
    J = rolling_contact_jacobian(dyn, "foot", radius, XZ)
    rng = np.random.default_rng(5)
    for _ in range(5):
        d.qpos[:] = rng.normal(size=3)
        mujoco.mj_forward(m, d)
        bottom = d.site_xpos[m.site("foot").id] - [0, 0, radius]
        jacp = np.zeros((3, m.nv))
        mujoco.mj_jac(m, d, jacp, None, bottom, m.body("leg").id)
        np.testing.assert_allclose(np.array(J(d.qpos)), jacp[[0, 2]], atol=1e-12)
