"""Fixed-step integrators for states that carry rotations (docs/planning.md).

All share one signature: ``integrator(method, ode, layout, n_sub=1, kappa=...)`` returns a
``casadi.Function`` ``step(x0, u, h) -> (xf, qf)`` that advances ``n_sub`` equal sub-steps over an
interval of length ``h`` under a constant control ``u``; ``qf`` is the integral of the optional
quadrature (a running cost) over the interval. The state layout names where each rotation's
coordinates (quaternion or DCM) and its body angular velocity ω_b sit in ``x``.

Methods (κ in 1/s; keep κ h ≲ 1):

- ``rk4``: classical RK4 on the embedded coordinates; the invariant drifts as O(h⁴) per unit time.
- ``baumgarte``: RK4 on the ODE plus a stabilising term that makes the invariant decay,
  quaternion q̇ = ¼ Gbᵀ ω − (κ/2)(qᵀq − 1) q/(qᵀq), DCM Ṙ = R ω̂ − (κ/2) R (RᵀR − I).
- ``rkmk4``: Runge–Kutta–Munthe-Kaas: R(t) = R_n exp(Ω̂(t)), Ω̇ = J_r(Ω)⁻¹ ω_b (dexp⁻¹) by the
  RK4 tableau, vector parts with the same stages; invariants hold to round-off.
- ``rk4_projection``: RK4, then each rotation projected back onto the manifold (quaternion
  normalised; DCM by two Newton steps R ← (R + R⁻ᵀ)/2 towards its polar factor, which converge
  from any non-singular R, where Björck's R (3I − RᵀR)/2 diverges once a singular value
  exceeds √3, as iterates of an NLP can).
- ``semi_implicit_euler``: symplectic Euler for a second-order state x = (q, v, rest) with
  q̇ = v (hinges and slides: ``StateLayout.positions`` = len(q)): v⁺ = v + h v̇(x), then
  q⁺ = q + h v⁺ and rest⁺ = rest + h ṙest(x). First order, but the time-stepping scheme of
  contact-implicit planning (Stewart and Trinkle): a contact force held over the step acts as an
  impulse on v⁺, so a gap closing at q⁺ under it closes with zero normal velocity — a plastic
  impact, as the planner's hybrid model has it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import casadi as ca

from planner.lie import quat, so3

Method = Literal["rk4", "baumgarte", "rkmk4", "rk4_projection", "semi_implicit_euler"]
# the methods for states that carry rotations, and all of them
ROTATION_METHODS: tuple[Method, ...] = ("rk4", "baumgarte", "rkmk4", "rk4_projection")
METHODS: tuple[Method, ...] = (*ROTATION_METHODS, "semi_implicit_euler")
RK4_A = ((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0))
RK4_B = (1 / 6, 1 / 3, 1 / 3, 1 / 6)


@dataclass(frozen=True)
class RotationBlock:
    """Where one rotation lives in the state: its coordinates (4 for a quaternion, 9 for a DCM
    row by row) and its body angular velocity (3)."""

    coords: slice
    omega: slice


@dataclass(frozen=True)
class StateLayout:
    """The state's size, the rotation representation and the rotation blocks."""

    nx: int
    rotation: Literal["quat", "dcm"]
    blocks: tuple[RotationBlock, ...] = ()
    # a second-order state's position count: x = (q, v, rest), q̇ = v, len(q) = len(v) =
    # positions (what ``semi_implicit_euler`` needs; 0 where the state is not of that form)
    positions: int = 0

    @property
    def vector_indices(self) -> list[int]:
        """Indices of the state that are not rotation coordinates."""
        rot = {i for b in self.blocks for i in range(self.nx)[b.coords]}
        return [i for i in range(self.nx) if i not in rot]


def invariant_defect(x, layout: StateLayout):
    """Max over blocks of |qᵀq − 1| or ‖RᵀR − I‖_F: how far the rotations left their manifold."""
    out = []
    for b in layout.blocks:
        r = x[b.coords]
        if layout.rotation == "quat":
            out.append(ca.fabs(ca.dot(r, r) - 1))
        else:
            out.append(so3.orthogonality_defect(so3.from_vec(r)))
    return ca.mmax(ca.vertcat(*out)) if out else ca.DM(0)


def _inverse_transpose(R):
    """R⁻ᵀ of a 3 × 3 matrix from the cross products of its columns (its cofactors)."""
    c = [R[:, i] for i in range(3)]
    cof = ca.horzcat(ca.cross(c[1], c[2]), ca.cross(c[2], c[0]), ca.cross(c[0], c[1]))
    return cof / ca.dot(c[0], cof[:, 0])


def project(x, layout: StateLayout):
    """Each rotation of ``x`` moved back onto its manifold."""
    x = ca.SX(x) if isinstance(x, ca.DM) else x
    for b in layout.blocks:
        r = x[b.coords]
        if layout.rotation == "quat":
            x[b.coords] = r / ca.norm_2(r)
        else:
            R = so3.from_vec(r)
            for _ in range(2):
                R = (R + _inverse_transpose(R)) / 2
            x[b.coords] = so3.to_vec(R)
    return x


def _baumgarte(ode_x, x, layout: StateLayout, kappa: float):
    xdot = ode_x
    for b in layout.blocks:
        r = x[b.coords]
        if layout.rotation == "quat":
            n2 = ca.dot(r, r)
            xdot[b.coords] = xdot[b.coords] - kappa / 2 * (n2 - 1) * r / n2
        else:
            R = so3.from_vec(r)
            xdot[b.coords] = xdot[b.coords] - kappa / 2 * so3.to_vec(R @ (R.T @ R - ca.DM.eye(3)))
    return xdot


def _rk4_step(f, x, u, h):
    k = []
    for i in range(4):
        xi = x
        for j, a in enumerate(RK4_A[i]):
            if a:
                xi = xi + h * a * k[j][0]
        k.append(f(xi, u))
    dx = sum((b * ki[0] for b, ki in zip(RK4_B, k, strict=True)), type(x).zeros(x.shape))
    dq = sum(b * ki[1] for b, ki in zip(RK4_B, k, strict=True))
    return x + h * dx, h * dq


def _semi_implicit_euler_step(f, x, u, h, n: int):
    xdot, l = f(x, u)
    v_plus = x[n:2 * n] + h * xdot[n:2 * n]
    out = ca.vertcat(x[0:n] + h * v_plus, v_plus, x[2 * n:] + h * xdot[2 * n:])
    return out, h * l


def _rkmk4_parts(f: ca.Function, layout: StateLayout) -> tuple[ca.Function, ca.Function]:
    """RKMK4's two pieces as SX Functions of the step's start x₀ and an increment (Δz of the
    vector part, ΔΩ of each rotation): ``stage(x0, dz, dO, u) -> (kz, kO, kq)``, the stage's
    derivatives at x₀ ⊕ (Δz, ΔΩ) (ż, J_r(ΔΩ)⁻¹ ω_b per block, the quadrature), and
    ``land(x0, dz, dO) -> x``, the point itself. A step is linear combinations between calls."""
    vec, nb = layout.vector_indices, len(layout.blocks)
    x, dz, dO = ca.SX.sym("x0", layout.nx), ca.SX.sym("dz", len(vec)), ca.SX.sym("dO", 3 * nb)
    u = ca.SX.sym("u", f.size1_in(1))
    xi = ca.SX(x)
    xi[vec] = x[vec] + dz
    Om = [dO[3 * i:3 * i + 3] for i in range(nb)]
    for om, b in zip(Om, layout.blocks, strict=True):
        xi[b.coords] = _retract(x[b.coords], om, layout.rotation)
    xdot, qdot = f(xi, u)
    kO = [so3.right_jacobian_inv(om) @ xi[b.omega] for om, b in zip(Om, layout.blocks,
                                                                    strict=True)]
    stage = ca.Function("rkmk4_stage", [x, dz, dO, u], [xdot[vec], ca.vertcat(*kO), qdot],
                        ["x0", "dz", "dO", "u"], ["kz", "kO", "kq"])
    land = ca.Function("rkmk4_land", [x, dz, dO], [xi], ["x0", "dz", "dO"], ["x"])
    return stage, land


def _rkmk4_step(parts, x, u, h):
    stage, land = parts
    nz, nO = stage.size1_in(1), stage.size1_in(2)
    zeros = type(x).zeros
    k = []
    for i in range(4):
        dz = sum((h * a * k[j][0] for j, a in enumerate(RK4_A[i]) if a), zeros(nz))
        dO = sum((h * a * k[j][1] for j, a in enumerate(RK4_A[i]) if a), zeros(nO))
        k.append(stage(x, dz, dO, u))
    dz, dO, dq = (h * sum(b * ki[n] for b, ki in zip(RK4_B, k, strict=True)) for n in range(3))
    return land(x, dz, dO), dq


def _retract(r, Omega, rotation: str):
    """r ⊕ Ω: q ⊗ exp(Ω) or R exp(Ω̂), a body-frame increment."""
    if rotation == "quat":
        return quat.product(r, quat.exp(Omega))
    return so3.to_vec(so3.from_vec(r) @ so3.exp(Omega))


def integrator(method: Method, ode: ca.Function, layout: StateLayout, n_sub: int = 1,
               kappa: float = 10.0, quadrature: ca.Function | None = None,
               calls: bool = False) -> ca.Function:
    """``step(x0, u, h) -> (xf, qf)``: ``n_sub`` sub-steps of ``method`` over ``h``.

    ``ode(x, u) -> ẋ`` and ``quadrature(x, u) -> l`` are CasADi Functions; the step is built
    symbolically once and can be mapped over the intervals of a transcription. By default
    (``calls`` false) it is one SX expression with the ODE written out at every stage; with
    ``calls`` it is an MX graph that calls the ODE (one SX Function) at each stage, so its
    derivatives call the ODE's derivatives: the same values, generated as far less C
    (benchmarks/step_form.py).
    """
    if method not in METHODS:
        raise ValueError(f"unknown integrator {method!r} (known: {', '.join(METHODS)})")
    if n_sub < 1:
        raise ValueError("n_sub must be at least 1")
    if method == "semi_implicit_euler" and (layout.positions < 1 or layout.blocks):
        raise ValueError("semi_implicit_euler needs a state (q, v, rest) with q̇ = v: a layout "
                         "with positions and no rotation blocks")
    nx, nu = ode.size1_in(0), ode.size1_in(1)
    xs, us = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
    xdot = ode(xs, us)
    if method == "baumgarte":
        xdot = _baumgarte(ca.SX(xdot), xs, layout, kappa)
    l = quadrature(xs, us) if quadrature is not None else ca.SX(0)
    f = ca.Function("f", [xs, us], [xdot, l], ["x", "u"], ["xdot", "l"])
    sym = ca.MX if calls else ca.SX
    x, u, h = sym.sym("x0", nx), sym.sym("u", nu), sym.sym("h")

    def call(x_, u_):
        return f(x_, u_)

    parts = _rkmk4_parts(f, layout) if method == "rkmk4" else None
    xk, qk, dt = x, sym(0), h / n_sub
    for _ in range(n_sub):
        if method == "rkmk4":
            xk, dq = _rkmk4_step(parts, xk, u, dt)
        elif method == "semi_implicit_euler":
            xk, dq = _semi_implicit_euler_step(call, xk, u, dt, layout.positions)
        else:
            xk, dq = _rk4_step(call, xk, u, dt)
            if method == "rk4_projection":
                xk = project(xk, layout)
        qk = qk + dq
    return ca.Function(f"step_{method}", [x, u, h], [xk, qk], ["x0", "u", "h"], ["xf", "qf"])
