"""Contact mechanics derived from a tree: contact Jacobians of sites, the dynamics of a tree whose
contacts hold, their forces, and the plastic impact of a contact that closes.

A contact at a site holds the site still along ``axes`` (world unit vectors, one per row: for a
planar point foot the ground's tangent and normal). Its Jacobian is those rows of the site's
linear-velocity Jacobian, J = A J_site(q), so the contact velocity is J v.

A rolling contact (a round foot of radius r on a ground of normal n) holds still the foot's
material point at the bottom, not its centre: v = v_centre + ω × (−r n), so its Jacobian is
A (J_centre + r [n]ₓ J_ω), J_ω the site body's angular-velocity Jacobian.

Three ways to a tree's dynamics with its contacts holding:

- **reduced**: the constrained configurations as a chart q = χ(r) of independent coordinates
  (a pinned foot makes the hip a function of the leg angles). With q̇ = v on the tree (hinges and
  slides), the velocity basis is G = ∂χ/∂r, v = G ṙ, and projecting M v̇ + b = τ + Jᵀλ onto G
  (the contact forces do no work along it) gives

      Gᵀ M G r̈ = Gᵀ (τ − b(q, v) − M Ġ ṙ),     Ġ ṙ = ∂(G ṙ)/∂r · ṙ,

  both derivatives by CasADi's AD of the chart. A velocity basis that is not a chart's
  (rolling wheels: G(q) with Ġ ṙ given) uses ``reduced_accelerations`` directly.
- **constrained** (all coordinates kept, the contacts as constraints on the accelerations):

      M a + b − passive = τ + Jᵀ λ,   J a + J̇ v = 0,
      λ = −(J M⁻¹ Jᵀ)⁻¹ (J M⁻¹ (τ + passive − b) + J̇ v),   a = M⁻¹ (τ + passive − b + Jᵀ λ),

  with J̇ v = ∂(J(q) v)/∂q · q̇ by AD; a multi-phase problem keeps one state for every phase.
- **the contact forces** that hold: with v̇ known, Jᵀ λ = M v̇ + b − τ, so
  λ = (J Jᵀ)⁻¹ J (M v̇ + b − τ) (exact where the contact holds, J of full row rank).

The plastic impact (seed ch. 2; Glocker's impact law with zero restitution): a contact that
closes with velocity J v⁻ stops, M (v⁺ − v⁻) = Jᵀ Λ, J v⁺ = 0, so

    Λ = −(J M⁻¹ Jᵀ)⁻¹ J v⁻,     v⁺ = v⁻ + M⁻¹ Jᵀ Λ.
"""

from __future__ import annotations

from typing import Literal

import casadi as ca
import numpy as np

from planner.errors import ModelError
from planner.multibody.dynamics import Dynamics

Factor = Literal["solve", "ldl"]


def contact_jacobian(dyn: Dynamics, site: str, axes) -> ca.Function:
    """q → J (len(axes) × nv): the site's world linear velocity along each of ``axes``."""
    A = ca.DM(np.atleast_2d(np.asarray(axes, dtype=float)))
    if A.shape[1] != 3:
        raise ValueError(f"contact axes must be 3-vectors, got shape {A.shape}")
    J = dyn.site(site)(dyn.q, dyn.v)[4][0:3, :]
    J = ca.densify(A @ J)
    if ca.depends_on(J, dyn.v):
        raise ModelError(f"the Jacobian of site {site!r} depends on the velocities")
    return ca.Function(f"J_{site}", [dyn.q], [ca.substitute(J, dyn.v, ca.DM.zeros(dyn.nv))],
                       ["q"], ["J"])


def rolling_contact_jacobian(dyn: Dynamics, site: str, radius: float, axes,
                             normal=(0.0, 0.0, 1.0)) -> ca.Function:
    """q → J (len(axes) × nv): the velocity, along ``axes``, of the material point at the
    bottom of a ball of ``radius`` centred on ``site`` resting on a ground of ``normal``."""
    A = ca.DM(np.atleast_2d(np.asarray(axes, dtype=float)))
    if A.shape[1] != 3:
        raise ValueError(f"contact axes must be 3-vectors, got shape {A.shape}")
    J6 = dyn.site(site)(dyn.q, dyn.v)[4]
    n = np.asarray(normal, dtype=float)
    n_hat = ca.DM([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
    J = ca.densify(A @ (J6[0:3, :] + radius * n_hat @ J6[3:6, :]))
    return ca.Function(f"J_roll_{site}", [dyn.q], [ca.substitute(J, dyn.v, ca.DM.zeros(dyn.nv))],
                       ["q"], ["J"])


def contact_drift(dyn: Dynamics, jacobian: ca.Function) -> ca.Function:
    """(q, v) → J̇ v = ∂(J(q) v)/∂q · q̇: the contact acceleration at a = 0."""
    Jv = jacobian(dyn.q) @ dyn.v
    return ca.Function(f"{jacobian.name()}_drift", [dyn.q, dyn.v],
                       [ca.jacobian(Jv, dyn.q) @ dyn.qdot(dyn.q, dyn.v)], ["q", "v"],
                       ["Jdot_v"])


def constrained_accelerations(dyn: Dynamics, J, Jdot_v, q, v, tau):
    """(a, λ): the tree's accelerations under generalized forces τ with the contacts of
    Jacobian J held (J a + J̇ v = 0), and the contact forces along their axes."""
    M = dyn.mass_matrix(q)
    h = tau + dyn.passive_forces(q, v) - dyn.bias_forces(q, v)
    Minv_h, Minv_Jt = ca.solve(M, h), ca.solve(M, J.T)
    lam = -ca.solve(J @ Minv_Jt, J @ Minv_h + Jdot_v)
    return Minv_h + Minv_Jt @ lam, lam


def _solve(A, B, factor: Factor):
    if factor == "ldl":  # A symmetric positive definite: a sparse symbolic LDLᵀ
        D, LT, p = ca.ldl(A)
        return ca.ldl_solve(B, D, LT, p)
    return ca.solve(A, B)


def reduced_accelerations(M, G, rhs, factor: Factor = "solve"):
    """r̈ from Gᵀ M G r̈ = rhs, the right-hand side already projected:
    rhs = Gᵀ (τ − b − M Ġ ṙ)."""
    return _solve(G.T @ M @ G, rhs, factor)


class Chart:
    """A tree's constrained configurations q = χ(r) (a CasADi function of one input, r), with
    its velocity basis and the reduced dynamics of the tree on it."""

    def __init__(self, dyn: Dynamics, chart: ca.Function):
        kinds = {j.kind for j in dyn.spec.joints}
        if kinds - {"hinge", "slide"}:
            raise ModelError("a chart needs a tree of hinges and slides (q̇ = v), not "
                             f"{sorted(kinds - {'hinge', 'slide'})} joints")
        if chart.n_in() != 1 or chart.size1_out(0) != dyn.nq:
            raise ValueError(f"a chart maps one input to the tree's {dyn.nq} coordinates")
        self.dyn = dyn
        self.nr = chart.size1_in(0)
        r, dr = ca.SX.sym("r", self.nr), ca.SX.sym("dr", self.nr)
        q = chart(r)
        G = ca.jacobian(q, r)
        self.configuration = chart
        self.basis = ca.Function("velocity_basis", [r], [G], ["r"], ["G"])
        self.drift = ca.Function("basis_drift", [r, dr], [ca.jacobian(G @ dr, r) @ dr],
                                 ["r", "dr"], ["Gdot_dr"])

    def state(self, r, dr):
        """(q, v) of the tree at reduced coordinates and velocities."""
        return self.configuration(r), self.basis(r) @ dr

    def accelerations(self, r, dr, tau, factor: Factor = "solve"):
        """(r̈, v̇): the reduced accelerations under generalized forces τ (nv) on the tree, and
        the tree's accelerations v̇ = G r̈ + Ġ ṙ."""
        q, v = self.state(r, dr)
        G, Gdot_dr = self.basis(r), self.drift(r, dr)
        M = self.dyn.mass_matrix(q)
        rhs = G.T @ (tau - self.dyn.bias_forces(q, v) - M @ Gdot_dr)
        ddr = reduced_accelerations(M, G, rhs, factor)
        return ddr, G @ ddr + Gdot_dr


def contact_forces(dyn: Dynamics, J, q, v, a, tau):
    """λ with Jᵀ λ = M a + b − τ: the forces (along the contact's axes) that hold the contacts
    while the tree accelerates by ``a`` under ``tau``."""
    residual = dyn.mass_matrix(q) @ a + dyn.bias_forces(q, v) - tau
    return ca.solve(J @ J.T, J @ residual)


def plastic_impact(M, J, v_minus):
    """(v⁺, Λ): the velocities after the contacts of Jacobian J close plastically, and the
    impulse along their axes."""
    Minv_Jt = ca.solve(M, J.T)
    impulse = -ca.solve(J @ Minv_Jt, J @ v_minus)
    return v_minus + Minv_Jt @ impulse, impulse
