"""SE(3): axioms, exp/log, adjoints (seed eq. 2.40–2.45), Jacobians."""

import casadi as ca
import numpy as np
import pytest
from hypothesis import given

from planner.lie import se3, so3
from tests.lie.strategies import ANGLES, assert_finite, expm, twists

AXIS = np.array([0.48, -0.6, 0.64])
SINGULAR_TWISTS = [np.r_[0.3, -0.5, 0.8, AXIS * t] for t in ANGLES]


@given(twists)
def test_exp_log_round_trip(xi):
    np.testing.assert_allclose(se3.log(se3.exp(xi)), xi, atol=1e-8)


@given(twists, twists, twists)
def test_group_axioms(a, b, c):
    g1, g2, g3 = se3.exp(a), se3.exp(b), se3.exp(c)
    np.testing.assert_allclose(se3.compose(se3.compose(g1, g2), g3),
                               se3.compose(g1, se3.compose(g2, g3)), atol=1e-12)
    np.testing.assert_allclose(se3.compose(g1, se3.inverse(g1)), np.eye(4), atol=1e-12)
    p = b[:3]
    np.testing.assert_allclose(se3.act(g1, p), (g1 @ np.r_[p, 1.0])[:3], atol=1e-12)


@given(twists)
def test_hat_vee(xi):
    np.testing.assert_allclose(se3.vee(se3.hat(xi)), xi, atol=0)
    np.testing.assert_allclose(se3.exp(xi), expm(se3.hat(xi)), atol=1e-10)


@given(twists, twists)
def test_adjoint_identities(a, b):
    g = se3.exp(a)
    # seed eq. 2.41: Ad_{exp(ξ̂)} = exp(ad_ξ)
    np.testing.assert_allclose(se3.Ad(g), expm(se3.ad(a)), atol=1e-9)
    # g exp(η̂) g⁻¹ = exp((Ad_g η)^)
    np.testing.assert_allclose(g @ se3.exp(b) @ se3.inverse(g), se3.exp(se3.Ad(g) @ b),
                               atol=1e-9)
    h = se3.exp(b)
    np.testing.assert_allclose(se3.Ad(g @ h), se3.Ad(g) @ se3.Ad(h), atol=1e-12)
    np.testing.assert_allclose(se3.Ad_inv(g), np.linalg.inv(se3.Ad(g)), atol=1e-10)
    # ad is the Lie bracket: (ad_a b)^ = â b̂ − b̂ â
    A, B = se3.hat(a), se3.hat(b)
    np.testing.assert_allclose(se3.hat(se3.ad(a) @ b), A @ B - B @ A, atol=1e-12)
    # Ad_g ad_ξ Ad_g⁻¹ = ad_{Ad_g ξ}
    np.testing.assert_allclose(se3.Ad(g) @ se3.ad(b) @ se3.Ad_inv(g), se3.ad(se3.Ad(g) @ b),
                               atol=1e-10)
    np.testing.assert_allclose(se3.coad(a), -se3.ad(a).T, atol=0)


@given(twists)
def test_jacobian_is_series_of_ad(xi):
    A = se3.ad(xi)
    series, term = np.zeros((6, 6)), np.eye(6)
    for k in range(60):
        series += term / np.prod(np.arange(1, k + 2), dtype=float)
        term = term @ A
    np.testing.assert_allclose(se3.left_jacobian(xi), series, atol=1e-8)


def _jl_by_casadi(xi):
    d = ca.SX.sym("d", 6)
    expr = se3.log(se3.exp(ca.DM(xi) + d) @ ca.DM(se3.inverse(se3.exp(xi))))
    return np.array(ca.Function("J", [d], [ca.jacobian(expr, d)])(np.zeros(6)))


def _jl_by_fd(xi, h=1e-6):
    g0i = se3.inverse(se3.exp(xi))
    def f(x):
        return se3.log(se3.exp(x) @ g0i)

    return np.column_stack([(f(xi + h * e) - f(xi - h * e)) / (2 * h) for e in np.eye(6)])


@pytest.mark.parametrize("xi", SINGULAR_TWISTS, ids=lambda x: f"{np.linalg.norm(x[3:]):.3g}")
def test_jacobians_three_ways(xi):
    Jl = se3.left_jacobian(xi)
    np.testing.assert_allclose(_jl_by_casadi(xi), Jl, atol=1e-8)
    np.testing.assert_allclose(_jl_by_fd(xi), Jl, atol=1e-5)
    np.testing.assert_allclose(se3.right_jacobian(xi), se3.Ad_inv(se3.exp(xi)) @ Jl, atol=1e-10)
    np.testing.assert_allclose(se3.left_jacobian_inv(xi) @ Jl, np.eye(6), atol=1e-8)
    np.testing.assert_allclose(se3.right_jacobian_inv(xi) @ se3.right_jacobian(xi), np.eye(6),
                               atol=1e-8)


MAPS = {"exp": se3.exp, "log∘exp": lambda x: se3.log(se3.exp(x)), "Jl": se3.left_jacobian,
        "Jr": se3.right_jacobian, "Jl_inv": se3.left_jacobian_inv,
        "Jr_inv": se3.right_jacobian_inv, "Ad∘exp": lambda x: se3.Ad(se3.exp(x))}


@pytest.mark.parametrize("name", list(MAPS))
@pytest.mark.parametrize("xi", SINGULAR_TWISTS, ids=lambda x: f"{np.linalg.norm(x[3:]):.3g}")
def test_no_nan_values_or_gradients(name, xi):
    x = ca.SX.sym("x", 6)
    y = ca.vec(MAPS[name](x))
    value, grad = (np.array(v) for v in ca.Function("f", [x], [y, ca.jacobian(y, x)])(xi))
    assert_finite(value, grad)
    if name == "log∘exp":
        np.testing.assert_allclose(value.ravel(), xi, atol=1e-8)
        np.testing.assert_allclose(grad, np.eye(6), atol=1e-5)


def test_translation_of_pure_rotation_twist():
    """A rotation by θ about the axis ω through p is exp(θ (−ω × p, ω))."""
    w, p = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    g = se3.exp(np.r_[-np.cross(w, p), w] * np.pi / 2)
    np.testing.assert_allclose(se3.act(g, p), p, atol=1e-12)  # points on the axis stay put
    np.testing.assert_allclose(se3.rotation(g), so3.exp(w * np.pi / 2), atol=1e-12)
    np.testing.assert_allclose(se3.translation(g), [1.0, -1.0, 0.0], atol=1e-12)
