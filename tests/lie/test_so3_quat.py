"""SO(3) and unit quaternions: axioms, round trips, seed identities, Jacobians three ways."""

import casadi as ca
import numpy as np
import pytest
from hypothesis import given

from planner.lie import quat, so3
from tests.lie.strategies import ANGLES, assert_finite, quats, rotvecs, vectors

AXES = [np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.6, 0.8]),
        np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])]
SINGULAR_POINTS = [a * t for a in AXES for t in ANGLES]


@given(rotvecs)
def test_exp_log_round_trip(phi):
    np.testing.assert_allclose(so3.log(so3.exp(phi)), phi, atol=1e-9)
    np.testing.assert_allclose(quat.log(quat.exp(phi)), phi, atol=1e-9)


@given(quats)
def test_log_exp_round_trip(q):
    R = quat.to_dcm(q)
    np.testing.assert_allclose(so3.exp(so3.log(R)), R, atol=1e-9)
    q2 = quat.exp(quat.log(q))
    np.testing.assert_allclose(q2 * np.sign(q2 @ q), q, atol=1e-9)


@given(quats, quats, quats)
def test_group_axioms(q1, q2, q3):
    R1, R2, R3 = (quat.to_dcm(q) for q in (q1, q2, q3))
    np.testing.assert_allclose(so3.compose(so3.compose(R1, R2), R3),
                               so3.compose(R1, so3.compose(R2, R3)), atol=1e-12)
    np.testing.assert_allclose(so3.compose(R1, so3.inverse(R1)), np.eye(3), atol=1e-12)
    np.testing.assert_allclose(so3.compose(R1, np.eye(3)), R1, atol=1e-15)
    p12 = quat.product(quat.product(q1, q2), q3)
    np.testing.assert_allclose(p12, quat.product(q1, quat.product(q2, q3)), atol=1e-12)
    np.testing.assert_allclose(quat.product(q1, quat.conjugate(q1)), [1, 0, 0, 0], atol=1e-12)
    # the product is the composition of rotations (seed eq. 2.5)
    np.testing.assert_allclose(quat.to_dcm(quat.product(q1, q2)), R1 @ R2, atol=1e-12)


@given(quats, vectors)
def test_action_agrees_across_representations(q, p):
    R = quat.to_dcm(q)
    np.testing.assert_allclose(quat.act(q, p), R @ p, atol=1e-12)
    np.testing.assert_allclose(so3.act(R, p), R @ p, atol=1e-15)
    np.testing.assert_allclose(so3.hat(p) @ R[:, 0], np.cross(p, R[:, 0]), atol=1e-12)
    np.testing.assert_allclose(so3.vee(so3.hat(p)), p, atol=0)


@given(rotvecs)
def test_quaternion_and_dcm_exponentials_agree(phi):
    np.testing.assert_allclose(quat.to_dcm(quat.exp(phi)), so3.exp(phi), atol=1e-12)
    R = so3.exp(phi)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert so3.orthogonality_defect(R) < 1e-12


@given(quats)
def test_dcm_quaternion_conversions(q):
    q2 = quat.from_dcm(quat.to_dcm(q))
    np.testing.assert_allclose(q2 * np.sign(q2 @ q), q, atol=1e-10)
    axis, angle = quat.to_axis_angle(q)
    np.testing.assert_allclose(quat.to_dcm(quat.from_axis_angle(axis, angle)),
                               quat.to_dcm(q), atol=1e-10)
    axis_R, angle_R = so3.to_axis_angle(quat.to_dcm(q))
    np.testing.assert_allclose(so3.from_axis_angle(axis_R, angle_R), quat.to_dcm(q), atol=1e-10)
    np.testing.assert_allclose(so3.from_vec(so3.to_vec(quat.to_dcm(q))), quat.to_dcm(q), atol=0)
    np.testing.assert_allclose(so3.to_vec(quat.to_dcm(q)), quat.to_dcm(q).reshape(9), atol=0)


@given(quats, vectors)
def test_seed_G_matrices(q, w):
    """Seed eq. 2.8–2.9: R = ¼ Gs Gbᵀ, q̇ = ¼ Gbᵀ ω_b = ½ q ⊗ (0, ω_b), ω_b = Gb q̇, ω_s = Gs q̇,
    and qᵀ Gbᵀ = 0 so the rate preserves ‖q‖."""
    R = quat.to_dcm(q)
    np.testing.assert_allclose(quat.Gs(q) @ quat.Gb(q).T / 4, R, atol=1e-12)
    qdot = quat.rate(q, w)
    np.testing.assert_allclose(qdot, 0.5 * quat.product(q, np.r_[0.0, w]), atol=1e-12)
    np.testing.assert_allclose(quat.Gb(q) @ qdot, w, atol=1e-12)
    np.testing.assert_allclose(quat.Gs(q) @ qdot, R @ w, atol=1e-12)
    np.testing.assert_allclose(quat.Gb(q) @ q, np.zeros(3), atol=1e-12)
    np.testing.assert_allclose(quat.Gs(q) @ q, np.zeros(3), atol=1e-12)


def _jl_by_casadi(phi):
    """J_l from its definition, differentiated by CasADi: ∂/∂δ log(exp(φ + δ) exp(φ)ᵀ) at δ = 0."""
    d = ca.SX.sym("d", 3)
    expr = so3.log(so3.exp(ca.DM(phi) + d) @ ca.DM(so3.exp(phi)).T)
    return np.array(ca.Function("J", [d], [ca.jacobian(expr, d)])(np.zeros(3)))


def _jl_by_fd(phi, h=1e-6):
    J = np.zeros((3, 3))
    R0t = so3.exp(phi).T
    for i in range(3):
        e = np.eye(3)[i] * h
        J[:, i] = (so3.log(so3.exp(phi + e) @ R0t) - so3.log(so3.exp(phi - e) @ R0t)) / (2 * h)
    return J


@pytest.mark.parametrize("phi", SINGULAR_POINTS, ids=lambda p: f"{np.linalg.norm(p):.3g}")
def test_jacobians_three_ways(phi):
    Jl = so3.left_jacobian(phi)
    np.testing.assert_allclose(_jl_by_casadi(phi), Jl, atol=1e-9)
    np.testing.assert_allclose(_jl_by_fd(phi), Jl, atol=1e-6)
    np.testing.assert_allclose(so3.right_jacobian(phi), so3.exp(phi).T @ Jl, atol=1e-12)
    np.testing.assert_allclose(so3.left_jacobian_inv(phi) @ Jl, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(so3.right_jacobian_inv(phi) @ so3.right_jacobian(phi), np.eye(3),
                               atol=1e-9)


def test_dexp_inverse_is_rkmk_map():
    """REFERENCE.md: dexp⁻¹_{−Ω}(ω) = ω + ½ Ω×ω + (1/θ² − cot(θ/2)/(2θ)) Ω×(Ω×ω) = J_r(Ω)⁻¹ ω."""
    Om, w = np.array([0.7, -1.1, 0.4]), np.array([0.3, 0.2, -0.9])
    t = np.linalg.norm(Om)
    ref = (w + 0.5 * np.cross(Om, w)
           + (1 / t**2 - 1 / (2 * t * np.tan(t / 2))) * np.cross(Om, np.cross(Om, w)))
    np.testing.assert_allclose(so3.right_jacobian_inv(Om) @ w, ref, atol=1e-14)


MAPS = {
    "so3.exp": so3.exp, "so3.log∘exp": lambda p: so3.log(so3.exp(p)),
    "quat.exp": quat.exp, "quat.log∘exp": lambda p: quat.log(quat.exp(p)),
    "Jl": so3.left_jacobian, "Jr": so3.right_jacobian,
    "Jl_inv": so3.left_jacobian_inv, "Jr_inv": so3.right_jacobian_inv,
}


@pytest.mark.parametrize("name", list(MAPS))
@pytest.mark.parametrize("phi", SINGULAR_POINTS, ids=lambda p: f"{np.linalg.norm(p):.3g}")
def test_no_nan_values_or_gradients(name, phi):
    x = ca.SX.sym("x", 3)
    y = ca.vec(MAPS[name](x))
    f = ca.Function("f", [x], [y, ca.jacobian(y, x)])
    value, grad = (np.array(v) for v in f(phi))
    assert_finite(value, grad)
    if "log" in name:
        np.testing.assert_allclose(value.ravel(), phi, atol=1e-9)
        np.testing.assert_allclose(grad, np.eye(3), atol=1e-6)


@pytest.mark.parametrize("phi", SINGULAR_POINTS, ids=lambda p: f"{np.linalg.norm(p):.3g}")
def test_log_gradient_matches_fd_near_singular_points(phi):
    """∂ log(R(q))/∂q through Shepperd's branches, against central differences."""
    q0 = quat.exp(phi)
    x = ca.SX.sym("q", 4)
    f = ca.Function("f", [x], [ca.jacobian(so3.log(quat.to_dcm(x)), x)])
    J = np.array(f(q0))
    h = 1e-7
    fd = np.column_stack([(so3.log(quat.to_dcm(q0 + h * e)) - so3.log(quat.to_dcm(q0 - h * e)))
                          / (2 * h) for e in np.eye(4)])
    assert_finite(J)
    np.testing.assert_allclose(J, fd, atol=2e-5)


def test_symbolic_and_numeric_paths_agree():
    phi = np.array([0.2, -0.4, 1.1])
    sym = ca.SX.sym("p", 3)
    f = ca.Function("f", [sym], [so3.exp(sym)])
    np.testing.assert_array_equal(np.array(f(phi)), so3.exp(phi))
    assert isinstance(so3.exp(ca.MX.sym("m", 3)), ca.MX)
    assert isinstance(so3.exp(sym), ca.SX)
