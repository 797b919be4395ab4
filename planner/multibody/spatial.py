"""The seed's spatial operators written out in 3-vector blocks, for lean symbolic recursions.

A pose is a pair (R, d) (the 4×4 g = [[R, d], [0, 1]] of ``planner.lie.se3`` without its
constant row); twists are (v, ω), wrenches (f, m). Each function equals a product with the 6×6
operator named in its docstring (tests check them against ``se3``), at a fraction of the
operations.

A spatial inertia about a frame's origin is carried as (m, h, J): mass, first moment h = m c
(c the centre of mass) and rotational inertia J about the origin, i.e.
M = [[m I, −ĥ], [ĥ, J]] (seed eq. 2.51 with J = J_G + m ĉ ĉᵀ).
"""

from __future__ import annotations

import casadi as ca

from planner.lie import so3


def twist_to_child(R, d, V):
    """Ad_{g⁻¹} V = (Rᵀ (v + ω × d), Rᵀ ω): a parent-frame twist in the child frame g = (R, d)."""
    v, w = V[0:3], V[3:6]
    return ca.vertcat(R.T @ (v + ca.cross(w, d)), R.T @ w)


def wrench_to_parent(R, d, F):
    """Ad_{g⁻¹}ᵀ F = (R f, d × (R f) + R m): a child-frame wrench in the parent frame."""
    f = R @ F[0:3]
    return ca.vertcat(f, ca.cross(d, f) + R @ F[3:6])


def ad(V, W):
    """ad_V W = (ω × w_v + v × w_ω, ω × w_ω), the Lie bracket [V, W] (seed eq. 2.41)."""
    v, w = V[0:3], V[3:6]
    return ca.vertcat(ca.cross(w, W[0:3]) + ca.cross(v, W[3:6]), ca.cross(w, W[3:6]))


def coad(V, F):
    """ad*_V F = −ad_Vᵀ F = (ω × f, v × f + ω × m) (seed eq. 2.72)."""
    v, w = V[0:3], V[3:6]
    return ca.vertcat(ca.cross(w, F[0:3]), ca.cross(v, F[0:3]) + ca.cross(w, F[3:6]))


def inertia_times(inertia, V):
    """M V = (m v − h × ω, h × v + J ω)."""
    m, h, J = inertia
    v, w = V[0:3], V[3:6]
    return ca.vertcat(m * v - ca.cross(h, w), ca.cross(h, v) + J @ w)


def inertia_to_parent(R, d, inertia):
    """Ad_{g⁻¹}ᵀ M Ad_{g⁻¹}: a child-frame inertia about the parent's origin,
    (m, R h + m d, R J Rᵀ − (Rh)^ d̂ − d̂ (Rh)^ − m d̂ d̂)."""
    m, h, J = inertia
    Rh = R @ h
    H, D = so3.hat(Rh), so3.hat(d)
    return m, Rh + m * d, R @ J @ R.T - H @ D - D @ H - m * (D @ D)


def inertia_sum(a, b):
    """The inertia of two bodies about the same origin."""
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]
