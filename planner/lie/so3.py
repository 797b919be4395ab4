"""SO(3) as direction cosine matrices R (R_sb: body coordinates to space coordinates).

Rotation vectors φ = θ n (axis-angle) are the exponential coordinates. Jacobians follow the
convention  exp(φ + δ) ≈ exp(J_l(φ) δ) exp(φ) ≈ exp(φ) exp(J_r(φ) δ),  so J_r(φ) = J_l(−φ) and
J_l(φ) is the differential of the exponential (dexp). The thesis, §2.1: Ṙ = R ω̂_b
(eq. 2.11), RᵀR = I (eq. 2.10).
"""

from __future__ import annotations

import casadi as ca

from planner.lie import quat, series
from planner.lie.dual import dual


@dual("w", outputs=("W",))
def hat(w):
    """ŵ with ŵ p = w × p."""
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]),
        ca.horzcat(w[2], 0, -w[0]),
        ca.horzcat(-w[1], w[0], 0),
    )


@dual("W", outputs=("w",))
def vee(W):
    """Inverse of hat, taking the skew part: w = ((W₃₂ − W₂₃), (W₁₃ − W₃₁), (W₂₁ − W₁₂)) / 2."""
    return ca.vertcat(W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]) / 2


@dual("phi", outputs=("R",))
def exp(phi):
    """Rodrigues: exp(φ̂) = I + (sin θ/θ) φ̂ + ((1 − cos θ)/θ²) φ̂², θ = ‖φ‖."""
    t2 = ca.dot(phi, phi)
    P = hat(phi)
    return ca.DM.eye(3) + series.sinc(t2) * P + series.one_minus_cos_over_sq(t2) * (P @ P)


@dual("R", outputs=("phi",))
def log(R):
    """Rotation vector φ with exp(φ̂) = R and ‖φ‖ ≤ π; through the quaternion, so it stays
    accurate at θ → π where (R − Rᵀ)/2 vanishes."""
    return quat.log(quat.from_dcm(R))


@dual("R1", "R2", outputs=("R",))
def compose(R1, R2):
    """R1 R2."""
    return R1 @ R2


@dual("R", outputs=("R_inv",))
def inverse(R):
    """R⁻¹ = Rᵀ."""
    return R.T


@dual("R", "p", outputs=("Rp",))
def act(R, p):
    """R p."""
    return R @ p


@dual("phi", outputs=("J",))
def left_jacobian(phi):
    """J_l(φ) = I + ((1 − cos θ)/θ²) φ̂ + ((θ − sin θ)/θ³) φ̂²."""
    t2 = ca.dot(phi, phi)
    P = hat(phi)
    return (ca.DM.eye(3) + series.one_minus_cos_over_sq(t2) * P
            + series.theta_minus_sin_over_cube(t2) * (P @ P))


@dual("phi", outputs=("J",))
def right_jacobian(phi):
    """J_r(φ) = J_l(−φ)."""
    return left_jacobian(-phi)


@dual("phi", outputs=("J_inv",))
def left_jacobian_inv(phi):
    """J_l(φ)⁻¹ = I − ½ φ̂ + (1/θ² − cot(θ/2)/(2θ)) φ̂²."""
    t2 = ca.dot(phi, phi)
    P = hat(phi)
    return ca.DM.eye(3) - P / 2 + series.dexp_inv_coeff(t2) * (P @ P)


@dual("phi", outputs=("J_inv",))
def right_jacobian_inv(phi):
    """J_r(φ)⁻¹ = J_l(−φ)⁻¹; the RKMK4 map Ω̇ = J_r(Ω)⁻¹ ω_b for R = R₀ exp(Ω̂)."""
    return left_jacobian_inv(-phi)


@dual("axis", "angle", outputs=("R",))
def from_axis_angle(axis, angle):
    """exp(θ n̂) = I + sin θ n̂ + (1 − cos θ) n̂² for a unit axis n: no division, smooth in θ."""
    N = hat(axis)
    return ca.DM.eye(3) + ca.sin(angle) * N + (1 - ca.cos(angle)) * (N @ N)


@dual("R", outputs=("axis", "angle"))
def to_axis_angle(R):
    """(n, θ) with θ ∈ [0, π]; n = e_x when θ = 0, where the axis is undefined."""
    return quat.to_axis_angle(quat.from_dcm(R))


@dual("R", outputs=("R_vec",))
def to_vec(R):
    """The 9 entries of R, row by row (the layout of DCM coordinates in a state vector)."""
    return ca.reshape(R.T, 9, 1)


@dual("R_vec", outputs=("R",))
def from_vec(r):
    """Inverse of to_vec."""
    return ca.reshape(r, 3, 3).T


@dual("R", outputs=("defect",))
def orthogonality_defect(R):
    """‖RᵀR − I‖_F, the DCM invariant of seed eq. 2.10."""
    E = R.T @ R - ca.DM.eye(3)
    return ca.sqrt(ca.sumsqr(E))


@dual("R", "w_b", outputs=("R_dot",))
def rate(R, w_b):
    """Ṙ = R ω̂_b (seed eq. 2.11)."""
    return R @ hat(w_b)
