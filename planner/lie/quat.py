"""Unit quaternions q = (q0, qv) = (w, x, y, z), Hamilton product, scalar first (seed eq. 2.3–2.9).

q and −q are the same rotation. Exponential coordinates are rotation vectors φ:
exp(φ) = (cos(θ/2), sin(θ/2) φ/θ).
"""

from __future__ import annotations

import casadi as ca

from planner.lie import series
from planner.lie.dual import dual


@dual("q", "p", outputs=("qp",))
def product(q, p):
    """q ⊗ p = (q0 p0 − qv·pv, q0 pv + p0 qv + qv × pv)  (seed eq. 2.5)."""
    q0, qv, p0, pv = q[0], q[1:4], p[0], p[1:4]
    return ca.vertcat(q0 * p0 - ca.dot(qv, pv), q0 * pv + p0 * qv + ca.cross(qv, pv))


@dual("q", outputs=("q_conj",))
def conjugate(q):
    """q* = (q0, −qv), the inverse of a unit quaternion."""
    return ca.vertcat(q[0], -q[1:4])



@dual("q", outputs=("Gs",))
def Gs(q):
    """Gs(q), with ω_s = Gs(q) q̇ and R_sb = ¼ Gs Gbᵀ (seed eq. 2.8)."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    return 2 * ca.vertcat(
        ca.horzcat(-q1, q0, -q3, q2),
        ca.horzcat(-q2, q3, q0, -q1),
        ca.horzcat(-q3, -q2, q1, q0),
    )


@dual("q", outputs=("Gb",))
def Gb(q):
    """Gb(q), with ω_b = Gb(q) q̇ and q̇ = ¼ Gb(q)ᵀ ω_b (seed eq. 2.8–2.9)."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    return 2 * ca.vertcat(
        ca.horzcat(-q1, q0, q3, -q2),
        ca.horzcat(-q2, -q3, q0, q1),
        ca.horzcat(-q3, q2, -q1, q0),
    )


@dual("q", outputs=("R",))
def to_dcm(q):
    """R_sb(q) = ¼ Gs(q) Gb(q)ᵀ (seed eq. 2.8); equals ‖q‖² R for a non-unit q."""
    return Gs(q) @ Gb(q).T / 4


@dual("q", "w_b", outputs=("q_dot",))
def rate(q, w_b):
    """q̇ = ¼ Gb(q)ᵀ ω_b = ½ q ⊗ (0, ω_b) (seed eq. 2.9); preserves ‖q‖ since q ᵀGbᵀ = 0."""
    return Gb(q).T @ w_b / 4


@dual("R", outputs=("q",))
def from_dcm(R):
    """Shepperd's method: the quaternion of R from the largest of (tr R, R₀₀, R₁₁, R₂₂), so the
    divided quantity is never small. The sign is not normalised (q ≡ −q)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    w = ca.sqrt(1 + tr) / 2
    q_w = ca.vertcat(w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
                     (R[1, 0] - R[0, 1]) / (4 * w))
    x = ca.sqrt(1 + R[0, 0] - R[1, 1] - R[2, 2]) / 2
    q_x = ca.vertcat((R[2, 1] - R[1, 2]) / (4 * x), x, (R[0, 1] + R[1, 0]) / (4 * x),
                     (R[0, 2] + R[2, 0]) / (4 * x))
    y = ca.sqrt(1 - R[0, 0] + R[1, 1] - R[2, 2]) / 2
    q_y = ca.vertcat((R[0, 2] - R[2, 0]) / (4 * y), (R[0, 1] + R[1, 0]) / (4 * y), y,
                     (R[1, 2] + R[2, 1]) / (4 * y))
    z = ca.sqrt(1 - R[0, 0] - R[1, 1] + R[2, 2]) / 2
    q_z = ca.vertcat((R[1, 0] - R[0, 1]) / (4 * z), (R[0, 2] + R[2, 0]) / (4 * z),
                     (R[1, 2] + R[2, 1]) / (4 * z), z)
    d0, d1, d2 = R[0, 0], R[1, 1], R[2, 2]
    q_diag = ca.if_else(ca.logic_and(d0 >= d1, d0 >= d2), q_x, ca.if_else(d1 >= d2, q_y, q_z))
    return ca.if_else(tr >= ca.fmax(d0, ca.fmax(d1, d2)), q_w, q_diag)


@dual("phi", outputs=("q",))
def exp(phi):
    """exp(φ) = (cos(θ/2), (sin(θ/2)/θ) φ), θ = ‖φ‖."""
    t2 = ca.dot(phi, phi)
    return ca.vertcat(series.half_angle_cos(t2), series.half_angle_sinc(t2) * phi)


@dual("q", outputs=("phi",))
def log(q):
    """The rotation vector φ, ‖φ‖ ≤ π, of a unit q: with q taken with q0 ≥ 0,
    φ = 2 atan2(‖qv‖, q0) qv/‖qv‖."""
    sign = ca.if_else(q[0] < 0, -1, 1)
    w, v = sign * q[0], sign * q[1:4]
    return series.quat_log_coeff(ca.dot(v, v), w) * v


@dual("q", "p", outputs=("Rp",))
def act(q, p):
    """q ⊗ (0, p) ⊗ q* for unit q, i.e. R(q) p."""
    return product(product(q, ca.vertcat(0, p)), conjugate(q))[1:4]


@dual("axis", "angle", outputs=("q",))
def from_axis_angle(axis, angle):
    """(cos(θ/2), sin(θ/2) n) for a unit axis n."""
    return ca.vertcat(ca.cos(angle / 2), ca.sin(angle / 2) * axis)


@dual("q", outputs=("axis", "angle"))
def to_axis_angle(q):
    """(n, θ), θ ∈ [0, π]; n = e_x when θ = 0."""
    phi = log(q)
    t2 = ca.dot(phi, phi)
    theta = ca.sqrt(t2)
    return ca.if_else(t2 > 0, phi / theta, ca.DM([1.0, 0.0, 0.0])), ca.if_else(t2 > 0, theta, 0)

