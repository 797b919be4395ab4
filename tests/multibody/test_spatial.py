"""The block-form spatial operators equal the seed's 6×6 operators of ``planner.lie.se3``."""

import numpy as np
from hypothesis import given

from planner.lie import se3, so3
from planner.multibody import spatial
from tests.lie.strategies import twists


def _num(x):
    return np.array(x, dtype=float).ravel()


@given(twists, twists, twists)
def test_block_forms_equal_6x6_operators(pose, V, F):
    g = se3.exp(pose)
    R, d = g[:3, :3], g[:3, 3]
    np.testing.assert_allclose(_num(spatial.twist_to_child(R, d, V)), se3.Ad_inv(g) @ V,
                               atol=1e-12)
    np.testing.assert_allclose(_num(spatial.wrench_to_parent(R, d, F)), se3.Ad_inv(g).T @ F,
                               atol=1e-12)
    np.testing.assert_allclose(_num(spatial.ad(V, F)), se3.ad(V) @ F, atol=1e-12)
    np.testing.assert_allclose(_num(spatial.coad(V, F)), se3.coad(V) @ F, atol=1e-12)


@given(twists, twists)
def test_inertia_transport(pose, V):
    m, c = 1.7, np.array([0.1, -0.2, 0.05])
    J_G = np.array([[0.3, 0.01, -0.02], [0.01, 0.25, 0.03], [-0.02, 0.03, 0.2]])
    C = so3.hat(c)
    M = np.block([[m * np.eye(3), -m * C], [m * C, J_G + m * C @ C.T]])  # seed eq. 2.51
    inertia = (m, m * c, J_G + m * C @ C.T)
    np.testing.assert_allclose(_num(spatial.inertia_times(inertia, V)), M @ V, atol=1e-12)
    g = se3.exp(pose)
    X = se3.Ad_inv(g)
    mp, hp, Jp = spatial.inertia_to_parent(g[:3, :3], g[:3, 3], inertia)
    Hp = so3.hat(_num(hp))
    Mp = np.block([[mp * np.eye(3), -Hp], [Hp, np.array(Jp, dtype=float)]])
    np.testing.assert_allclose(Mp, X.T @ M @ X, atol=1e-12)
