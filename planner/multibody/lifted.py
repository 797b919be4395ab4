"""The Newton–Euler recursion lifted: every moving link's twist, acceleration and wrench a
variable of its own, the recursion's steps equations between neighbours.

The recursive Newton–Euler algorithm (``dynamics.py``) computes τ = M(q) a + b(q, v) in an
expression that grows linearly with the links, but whose derivatives do not stay local: a
joint's torque depends on every joint's position below the root, so in a chain its Jacobian
and its Hessian are dense (n² non-zeros per evaluation), and so are the KKT blocks the NLP
solver factorizes. Lifted, with w = (V_i, A_i, F_i) of every moving link,

    V_i − Ad_{g_{i,λ}} V_λ − S_i v_i = 0
    A_i − Ad_{g_{i,λ}} A_λ − ad_{V_i} S_i v_i − S_i a_i − Ṡ_i v_i = 0
    F_i − M_i A_i − ad*_{V_i} M_i V_i − Σ_children Ad_{g_{c,i}}ᵀ F_c = 0
    τ_i = S_iᵀ F_i

each equation involves one joint's coordinates and the variables of a link and its neighbours:
the Jacobian and the Hessian have O(n) non-zeros, and the generated code per link is the same
size whatever the tree. The same recursion with expressions in place of the variables gives
the values w takes at (q, v, a) — a consistent initial guess.
"""

from __future__ import annotations

import casadi as ca

from planner.multibody import spatial

LINK_SIZE = 18  # V, A, F: a twist, an acceleration and a wrench per moving link


def moving(links) -> list[bool]:
    """Per link, whether it moves: it has a joint, or its parent moves."""
    out: list[bool] = []
    for L in links:
        out.append(bool(L.S.shape[1]) or (L.parent >= 0 and out[L.parent]))
    return out


def recursion(links, inertias, gravity, w=None):
    """With ``w`` (a column of ``LINK_SIZE`` entries per moving link, in link order): the
    lifted equations' residuals and the joint forces S_iᵀ F_i, as (rows, tau). Without: the
    values w takes at the links' (q, v, a), and the same tau."""
    lifted = moving(links)
    index = {i: k for k, i in enumerate(i for i, m in enumerate(lifted) if m)}
    world = ca.vertcat(-ca.DM(gravity), ca.DM.zeros(3, 1))

    def block(i, part):
        k = LINK_SIZE * index[i] + 6 * part
        return w[k:k + 6]

    children: dict[int, list[int]] = {}
    for c, C in enumerate(links):
        if lifted[c] and C.parent >= 0:
            children.setdefault(C.parent, []).append(c)
    V, A, F, rows = [None] * len(links), [None] * len(links), [None] * len(links), []
    for i, L in enumerate(links):
        Ap = world if L.parent < 0 else A[L.parent]
        if not lifted[i]:  # welded to the world: a constant pose
            A[i] = spatial.twist_to_child(L.R, L.d, Ap)
            continue
        Vp = None if L.parent < 0 else V[L.parent]
        Sv = L.S @ L.v if L.S.shape[1] else None
        v_i = sum((t for t in (spatial.twist_to_child(L.R, L.d, Vp) if Vp is not None else None,
                               Sv) if t is not None), ca.SX.zeros(6, 1))
        v_i = v_i if w is None else block(i, 0)
        a_i = spatial.twist_to_child(L.R, L.d, Ap)
        if Sv is not None:
            a_i = a_i + spatial.ad(v_i, Sv) + L.S @ L.a
        if L.Sdot_v is not None:
            a_i = a_i + L.Sdot_v
        if w is not None:
            vp = spatial.twist_to_child(L.R, L.d, Vp) if Vp is not None else 0
            rows += [v_i - vp - (Sv if Sv is not None else 0), block(i, 1) - a_i]
            a_i = block(i, 1)
        V[i], A[i] = v_i, a_i
    for i in reversed(range(len(links))):
        if not lifted[i]:
            continue
        L, inertia = links[i], inertias[i]
        f = ca.SX.zeros(6, 1)
        if inertia is not None:
            f = spatial.inertia_times(inertia, A[i]) + \
                spatial.coad(V[i], spatial.inertia_times(inertia, V[i]))
        for c in children.get(i, ()):
            f = f + spatial.wrench_to_parent(links[c].R, links[c].d, F[c])
        if w is not None:
            rows.append(block(i, 2) - f)
            f = block(i, 2)
        F[i] = f
    tau = ca.vertcat(*[L.S.T @ F[i] for i, L in enumerate(links) if L.S.shape[1]]) \
        if any(L.S.shape[1] for L in links) else ca.SX.zeros(0, 1)
    if w is None:
        values = []
        for i in index:
            values += [V[i], A[i], F[i]]
        return ca.vertcat(*values) if values else ca.SX.zeros(0, 1), tau
    return ca.vertcat(*rows) if rows else ca.SX.zeros(0, 1), tau


def size(links) -> int:
    """The number of lifted variables."""
    return LINK_SIZE * sum(moving(links))
