"""SE(3) as homogeneous matrices g = [[R, d], [0, 1]]; twists ξ = (v, ω) (seed eq. 2.14–2.15).

Body twists V^b = g⁻¹ ġ, spatial twists V^s = ġ g⁻¹; wrenches w = (F, M) pair with twists.
Jacobians follow exp(ξ + δ) ≈ exp(J_l(ξ) δ) exp(ξ) ≈ exp(ξ) exp(J_r(ξ) δ).
"""

from __future__ import annotations

import casadi as ca

from planner.lie import series, so3
from planner.lie.dual import dual


def _blocks(A, B, C, D):
    return ca.vertcat(ca.horzcat(A, B), ca.horzcat(C, D))


@dual("R", "d", outputs=("g",))
def from_rotation_translation(R, d):
    """g = [[R, d], [0, 1]]."""
    return _blocks(R, d, ca.DM.zeros(1, 3), ca.DM.ones(1, 1))


@dual("g", outputs=("R",))
def rotation(g):
    """R of g."""
    return g[0:3, 0:3]


@dual("g", outputs=("d",))
def translation(g):
    """d of g."""
    return g[0:3, 3]


@dual("xi", outputs=("xi_hat",))
def hat(xi):
    """ξ̂ = [[ω̂, v], [0, 0]]  (seed eq. 2.14)."""
    return _blocks(so3.hat(xi[3:6]), xi[0:3], ca.DM.zeros(1, 3), ca.DM.zeros(1, 1))


@dual("xi_hat", outputs=("xi",))
def vee(X):
    """Inverse of hat."""
    return ca.vertcat(X[0:3, 3], so3.vee(X[0:3, 0:3]))


@dual("g1", "g2", outputs=("g",))
def compose(g1, g2):
    """g1 g2."""
    return g1 @ g2


@dual("g", outputs=("g_inv",))
def inverse(g):
    """g⁻¹ = [[Rᵀ, −Rᵀ d], [0, 1]]."""
    Rt = g[0:3, 0:3].T
    return from_rotation_translation(Rt, -Rt @ g[0:3, 3])


@dual("g", "p", outputs=("gp",))
def act(g, p):
    """R p + d."""
    return g[0:3, 0:3] @ p + g[0:3, 3]


@dual("xi", outputs=("g",))
def exp(xi):
    """exp(ξ̂) = [[exp(ω̂), J_l(ω) v], [0, 1]]."""
    w = xi[3:6]
    return from_rotation_translation(so3.exp(w), so3.left_jacobian(w) @ xi[0:3])


@dual("g", outputs=("xi",))
def log(g):
    """ξ with exp(ξ̂) = g, ‖ω‖ ≤ π: ω = log(R), v = J_l(ω)⁻¹ d."""
    w = so3.log(g[0:3, 0:3])
    return ca.vertcat(so3.left_jacobian_inv(w) @ g[0:3, 3], w)


@dual("g", outputs=("Ad",))
def Ad(g):
    """Ad_g = [[R, d̂ R], [0, R]]: V^s = Ad_g V^b (seed eq. 2.40)."""
    R, d = g[0:3, 0:3], g[0:3, 3]
    return _blocks(R, so3.hat(d) @ R, ca.DM.zeros(3, 3), R)


@dual("g", outputs=("Ad_inv",))
def Ad_inv(g):
    """Ad_{g⁻¹} = [[Rᵀ, −Rᵀ d̂], [0, Rᵀ]]."""
    Rt, d = g[0:3, 0:3].T, g[0:3, 3]
    return _blocks(Rt, -Rt @ so3.hat(d), ca.DM.zeros(3, 3), Rt)


@dual("xi", outputs=("ad",))
def ad(xi):
    """ad_ξ = [[ω̂, v̂], [0, ω̂]], with ad_ξ η = [ξ, η] and Ad_{exp(ξ̂t)} = exp(ad_ξ t)
    (seed eq. 2.41)."""
    W = so3.hat(xi[3:6])
    return _blocks(W, so3.hat(xi[0:3]), ca.DM.zeros(3, 3), W)


@dual("xi", outputs=("coad",))
def coad(xi):
    """ad*_ξ = −ad_ξᵀ = [[ω̂, 0], [v̂, ω̂]]: the body-form EoM is M V̇ + ad*_V M V = w
    (seed eq. 2.72)."""
    W = so3.hat(xi[3:6])
    return _blocks(W, ca.DM.zeros(3, 3), so3.hat(xi[0:3]), W)


def _Q(v, w):
    """The coupling block of the SE(3) left Jacobian (Barfoot & Furgale 2014, eq. 102)."""
    t2 = ca.dot(w, w)
    V, W = so3.hat(v), so3.hat(w)
    WV, VW, WVW = W @ V, V @ W, W @ V @ W
    WW = W @ W
    return (V / 2 + series.theta_minus_sin_over_cube(t2) * (WV + VW + WVW)
            + series.se3_q2(t2) * (WW @ V + V @ WW - 3 * WVW)
            + series.se3_q3(t2) * (WVW @ W + W @ WVW))


@dual("xi", outputs=("J",))
def left_jacobian(xi):
    """J_l(ξ) = [[J_l(ω), Q(v, ω)], [0, J_l(ω)]] = Σ_k ad_ξ^k / (k + 1)!."""
    v, w = xi[0:3], xi[3:6]
    J = so3.left_jacobian(w)
    return _blocks(J, _Q(v, w), ca.DM.zeros(3, 3), J)


@dual("xi", outputs=("J",))
def right_jacobian(xi):
    """J_r(ξ) = J_l(−ξ)."""
    return left_jacobian(-xi)


@dual("xi", outputs=("J_inv",))
def left_jacobian_inv(xi):
    """J_l(ξ)⁻¹ = [[J_l(ω)⁻¹, −J_l(ω)⁻¹ Q J_l(ω)⁻¹], [0, J_l(ω)⁻¹]]."""
    v, w = xi[0:3], xi[3:6]
    Ji = so3.left_jacobian_inv(w)
    return _blocks(Ji, -Ji @ _Q(v, w) @ Ji, ca.DM.zeros(3, 3), Ji)


@dual("xi", outputs=("J_inv",))
def right_jacobian_inv(xi):
    """J_r(ξ)⁻¹ = J_l(−ξ)⁻¹."""
    return left_jacobian_inv(-xi)
