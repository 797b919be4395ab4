"""Forward dynamics by the articulated-body algorithm (Featherstone, *Rigid Body Dynamics
Algorithms*, 2008, ch. 7), on the links of a tree in body coordinates (``dynamics.py``).

With X_i = Ad_{g_{i,λ}} the twist transform from the parent link λ into link i, S_i the motion
subspace, M_i the body-frame inertia (seed eq. 2.51) and τ_i the generalized force of link i's
joint, the three passes are

    outward:  V_i = X_i V_λ + S_i v_i,  c_i = ad_{V_i} S_i v_i + Ṡ_i v_i,
              I^A_i = M_i,  p^A_i = ad*_{V_i} M_i V_i
    inward:   U_i = I^A_i S_i,  D_i = S_iᵀ U_i + armature,  u_i = τ_i − S_iᵀ p^A_i,
              I^A_λ += X_iᵀ (I^A_i − U_i D_i⁻¹ U_iᵀ) X_i,
              p^A_λ += X_iᵀ (p^A_i + (I^A_i − U_i D_i⁻¹ U_iᵀ) c_i + U_i D_i⁻¹ u_i)
    outward:  A'_i = X_i A_λ + c_i,  a_i = D_i⁻¹ (u_i − U_iᵀ A'_i),  A_i = A'_i + S_i a_i

with the world's acceleration A_world = (−g, 0), so that gravity enters as an acceleration of the
base. Every step works on 6 × 6 and 6 × k blocks of one link, so the expression grows linearly
with the number of links — where the composite-rigid-body mass matrix and its factorization grow
as n³ for a chain. D_i is k × k (1 for hinges and slides, 3 for a ball, 6 for a free joint):
scalar divisions, or a symbolic LDLᵀ of constant size.
"""

from __future__ import annotations

import casadi as ca

from planner.lie import so3
from planner.multibody import spatial

SX = ca.SX


def inertia_matrix(inertia) -> SX:
    """The 6 × 6 matrix [[m I, −ĥ], [ĥ, J]] of a spatial inertia (m, h, J) (seed eq. 2.51)."""
    m, h, J = inertia
    H = so3.hat(SX(h))
    return ca.blockcat([[m * SX.eye(3), -H], [H, SX(J)]])


def transform(R, d) -> SX:
    """X = Ad_{g⁻¹} = [[Rᵀ, −Rᵀ d̂], [0, Rᵀ]] for the link pose g = (R, d) in its parent: a
    parent-frame twist in the child frame (``spatial.twist_to_child`` as a matrix)."""
    Rt = SX(R).T
    return ca.blockcat([[Rt, -Rt @ so3.hat(SX(d))], [SX(3, 3), Rt]])


def _solver(D):
    """x ↦ D⁻¹ x for the small symmetric positive definite D of one joint."""
    k = D.shape[0]
    if k == 1:
        return lambda x: x / D
    Dd, LT, p = ca.ldl(D)
    return lambda x: ca.ldl_solve(x, Dd, LT, p)


def forward_dynamics(links, inertias, armature, tau, gravity) -> SX:
    """The joint accelerations of ``links`` (``dynamics._Link``, parents before children)
    under generalized forces ``tau`` (in the links' dof order), with ``inertias[i]`` the
    (m, h, J) that link i carries or None, ``armature`` per dof and ``gravity`` in the world."""
    n = len(links)
    X = [transform(L.R, L.d) for L in links]
    V, c = [None] * n, [None] * n
    IA = [inertia_matrix(inertias[i]) if inertias[i] is not None else SX(6, 6) for i in range(n)]
    pA = [SX(6, 1) for _ in range(n)]
    dof, k0 = [], 0
    for L in links:
        dof.append(slice(k0, k0 + L.S.shape[1]))
        k0 += L.S.shape[1]
    for i, L in enumerate(links):
        Vp = X[i] @ V[L.parent] if L.parent >= 0 and V[L.parent] is not None else None
        has_v = L.S.shape[1] > 0
        Sv = L.S @ L.v if has_v else None
        V[i] = Sv if Vp is None else (Vp if Sv is None else Vp + Sv)
        ci = SX(6, 1)
        if Sv is not None and Vp is not None:
            ci = ci + spatial.ad(V[i], Sv)
        if L.Sdot_v is not None:
            ci = ci + L.Sdot_v
        c[i] = ci
        if V[i] is not None and inertias[i] is not None:
            pA[i] = spatial.coad(V[i], IA[i] @ V[i])
    U, Dsolve, u = [None] * n, [None] * n, [None] * n
    for i in reversed(range(n)):
        L = links[i]
        Ia, pa = IA[i], pA[i]
        if L.S.shape[1]:
            U[i] = IA[i] @ L.S
            D = L.S.T @ U[i] + ca.diag(armature[dof[i]])
            Dsolve[i] = _solver(D)
            u[i] = tau[dof[i]] - L.S.T @ pA[i]
            Ia = IA[i] - U[i] @ Dsolve[i](U[i].T)
            pa = pA[i] + Ia @ c[i] + U[i] @ Dsolve[i](u[i])
        elif L.parent >= 0:
            pa = pA[i] + Ia @ c[i]
        if L.parent >= 0:
            IA[L.parent] = IA[L.parent] + X[i].T @ Ia @ X[i]
            pA[L.parent] = pA[L.parent] + X[i].T @ pa
    A_world = ca.vertcat(-SX(gravity), SX.zeros(3, 1))
    A, acc = [None] * n, []
    for i, L in enumerate(links):
        Ai = X[i] @ (A[L.parent] if L.parent >= 0 else A_world) + c[i]
        if L.S.shape[1]:
            ai = Dsolve[i](u[i] - U[i].T @ Ai)
            acc.append(ai)
            Ai = Ai + L.S @ ai
        A[i] = Ai
    return ca.vertcat(*acc) if acc else SX(0, 1)

