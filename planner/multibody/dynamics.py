"""Dynamics of a kinematic tree by the body-form Newton–Euler recursion on SE(3).

Each joint contributes a *link* frame g_parent_link = g₀ · G(q); a body's inertia sits on its last
link (intermediate links of a multi-joint body are massless). With body twists V = (v, ω) and
motion subspaces S (relative twist G⁻¹Ġ = S(q) q̇ in the link frame), the recursion of Park,
Bobrow and Ploen (1995) built from the seed's operators is

    V_i  = Ad_{g_{i,λ}} V_λ + S_i v_i
    V̇_i = Ad_{g_{i,λ}} V̇_λ + ad_{V_i} S_i v_i + S_i a_i + Ṡ_i v_i
    F_i  = M_i V̇_i + ad*_{V_i} M_i V_i + Σ_children Ad_{g_{c,i}}ᵀ F_c   (seed eq. 2.72)
    τ_i  = S_iᵀ F_i

with M_i the body-frame generalized inertia of seed eq. 2.51 and gravity entering as the
acceleration V̇_world = (−g, 0). All functions are CasADi ``Function``s of SX, with named inputs
and outputs, in the tree's own coordinates (``tree.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from planner.lie import quat, se3, so3
from planner.multibody.tree import ROT_SIZE, Joint, Rotation, TreeSpec

SX = ca.SX


def spatial_inertia(mass: float, com: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """M^b = [[m I, −m d̂], [m d̂, J_G + m d̂ d̂ᵀ]] for a frame whose origin is not the centre of
    mass (seed eq. 2.51), twist order (v, ω)."""
    D = so3.hat(com)
    return np.block([[mass * np.eye(3), -mass * D], [mass * D, inertia + mass * D @ D.T]])


def rotation_of(r, rotation: Rotation):
    """The rotation matrix carried by orientation coordinates ``r`` (quaternion or DCM)."""
    return quat.to_dcm(r) if rotation == "quat" else so3.from_vec(r)


def rotation_rate(r, w_b, rotation: Rotation):
    """ṙ for orientation coordinates: ¼ Gb(q)ᵀ ω_b (seed eq. 2.9) or vec(R ω̂_b) (eq. 2.11)."""
    if rotation == "quat":
        return quat.rate(r, w_b)
    return so3.to_vec(so3.rate(so3.from_vec(r), w_b))


def rotation_invariant(r, rotation: Rotation):
    """qᵀq − 1, or the 6 independent entries of RᵀR − I (seed eq. 2.10)."""
    if rotation == "quat":
        return ca.dot(r, r) - 1
    R = so3.from_vec(r)
    E = R.T @ R - ca.DM.eye(3)
    return ca.vertcat(E[0, 0], E[1, 1], E[2, 2], E[0, 1], E[0, 2], E[1, 2])


@dataclass
class _Link:
    parent: int  # index into links, −1 = world
    g_rel: SX  # 4×4 pose of the link in its parent link
    S: SX  # 6×k motion subspace in the link frame
    Sdot_v: SX  # 6×1 term Ṡ(q) v of joints whose subspace moves
    v: SX  # k×1 joint velocity
    a: SX  # k×1 joint acceleration
    body: int  # the body whose inertia the link carries, or −1


class Dynamics:
    """Symbolic dynamics of a ``TreeSpec`` in coordinates with ``rotation`` orientations."""

    def __init__(self, spec: TreeSpec, rotation: Rotation = "quat"):
        if rotation not in ROT_SIZE:
            raise ValueError(f"rotation must be 'quat' or 'dcm', not {rotation!r}")
        self.spec = spec
        self.rotation = rotation
        self.nq = spec.nq(rotation)
        self.nv = spec.nv
        self.q = SX.sym("q", self.nq)
        self.v = SX.sym("v", self.nv)
        self.a = SX.sym("a", self.nv)

    # -- coordinates -------------------------------------------------------------------------

    @cached_property
    def slices(self) -> dict[str, tuple[slice, slice]]:
        """Joint name → (slice of q, slice of v)."""
        out, iq, iv = {}, 0, 0
        for j in self.spec.joints:
            out[j.name] = (slice(iq, iq + j.nq(self.rotation)), slice(iv, iv + j.nv))
            iq, iv = iq + j.nq(self.rotation), iv + j.nv
        return out

    def _joint_motion(self, j: Joint, qj, vj):
        """(G, S, Ṡ v) of one joint."""
        p = ca.DM(j.pos)
        if j.kind == "hinge":
            a = ca.DM(j.axis)
            R = so3.exp(a * (qj[0] - j.ref))
            return (se3.from_rotation_translation(R, p - R @ p),
                    ca.vertcat(ca.cross(p, a), a), SX.zeros(6, 1))
        if j.kind == "slide":
            a = ca.DM(j.axis)
            return (se3.from_rotation_translation(ca.DM.eye(3), a * (qj[0] - j.ref)),
                    ca.vertcat(a, ca.DM.zeros(3, 1)), SX.zeros(6, 1))
        if j.kind == "ball":
            R = rotation_of(qj, self.rotation)
            return (se3.from_rotation_translation(R, p - R @ p),
                    ca.vertcat(so3.hat(p), ca.DM.eye(3)), SX.zeros(6, 1))
        # free: q = (position, orientation), v = (linear in world, angular in body)
        R = rotation_of(qj[3:], self.rotation)
        S = ca.vertcat(ca.horzcat(R.T, SX.zeros(3, 3)), ca.horzcat(SX.zeros(3, 3), SX.eye(3)))
        v_body = R.T @ vj[0:3]
        return (se3.from_rotation_translation(R, qj[0:3]), S,
                ca.vertcat(-ca.cross(vj[3:6], v_body), SX.zeros(3, 1)))

    def _links(self, q, v, a) -> list[_Link]:
        links: list[_Link] = []
        last_link_of_body: list[int] = []
        for b_index, body in enumerate(self.spec.bodies):
            parent = -1 if body.parent < 0 else last_link_of_body[body.parent]
            g0 = se3.from_rotation_translation(quat.to_dcm(ca.DM(body.quat)), ca.DM(body.pos))
            if not body.joints:
                links.append(_Link(parent, SX(g0), SX.zeros(6, 0), SX.zeros(6, 1),
                                   SX.zeros(0, 1), SX.zeros(0, 1), b_index))
            for k, j in enumerate(body.joints):
                sq, sv = self.slices[j.name]
                G, S, Sdot_v = self._joint_motion(j, q[sq], v[sv])
                g_rel = G if j.kind == "free" else (g0 @ G if k == 0 else G)
                carries = b_index if k == len(body.joints) - 1 else -1
                links.append(_Link(parent, g_rel, S, Sdot_v, v[sv], a[sv], carries))
                parent = len(links) - 1
            last_link_of_body.append(len(links) - 1)
        return links

    # -- recursions ----------------------------------------------------------------------------

    def _forward_pass(self, q, v, a, gravity: bool):
        """World poses, body twists and body accelerations of every link."""
        links = self._links(q, v, a)
        g_world, V, A = [], [], []
        A_world = ca.vertcat(-ca.DM(self.spec.gravity), ca.DM.zeros(3, 1)) if gravity else \
            ca.DM.zeros(6, 1)
        for L in links:
            Ad_inv = se3.Ad_inv(L.g_rel)
            if L.parent < 0:
                gw, Vp, Ap = L.g_rel, SX.zeros(6, 1), A_world
            else:
                gw, Vp, Ap = g_world[L.parent] @ L.g_rel, V[L.parent], A[L.parent]
            Sv = L.S @ L.v
            Vi = Ad_inv @ Vp + Sv
            Ai = Ad_inv @ Ap + se3.ad(Vi) @ Sv + L.S @ L.a + L.Sdot_v
            g_world.append(gw)
            V.append(Vi)
            A.append(Ai)
        return links, g_world, V, A

    def _rnea(self, q, v, a, gravity: bool = True):
        links, _, V, A = self._forward_pass(q, v, a, gravity)
        F = [SX.zeros(6, 1) for _ in links]
        for i, L in enumerate(links):
            if L.body >= 0:
                b = self.spec.bodies[L.body]
                M = ca.DM(spatial_inertia(b.mass, b.com, b.inertia))
                F[i] = F[i] + M @ A[i] + se3.coad(V[i]) @ (M @ V[i])
        tau = [None] * len(links)
        for i in reversed(range(len(links))):
            L = links[i]
            tau[i] = L.S.T @ F[i]
            if L.parent >= 0:
                F[L.parent] = F[L.parent] + se3.Ad_inv(L.g_rel).T @ F[i]
        return ca.vertcat(*[t for t in tau if t.shape[0] > 0])

    def _body_poses(self, q):
        links, g_world, _, _ = self._forward_pass(q, SX.zeros(self.nv), SX.zeros(self.nv), False)
        return {L.body: g_world[i] for i, L in enumerate(links) if L.body >= 0}

    def _body_twists(self, q, v):
        links, _, V, _ = self._forward_pass(q, v, SX.zeros(self.nv), False)
        return {L.body: V[i] for i, L in enumerate(links) if L.body >= 0}

    def _joint_vector(self, attr: str) -> np.ndarray:
        return np.concatenate([np.full(j.nv, getattr(j, attr)) for j in self.spec.joints]) \
            if self.spec.joints else np.zeros(0)

    # -- functions -----------------------------------------------------------------------------

    def _fn(self, name, inputs, outputs):
        return ca.Function(name, [getattr(self, n) for n in inputs], list(outputs.values()),
                           list(inputs), list(outputs))

    @cached_property
    def inverse_dynamics(self) -> ca.Function:
        """τ = M(q) a + b(q, v): generalized forces that produce acceleration ``a``."""
        return self._fn("inverse_dynamics", ("q", "v", "a"),
                        {"tau": self._rnea(self.q, self.v, self.a)})

    @cached_property
    def _M(self) -> SX:
        tau = self._rnea(self.q, SX.zeros(self.nv), self.a, gravity=False)
        return ca.jacobian(tau, self.a) + ca.diag(self._joint_vector("armature"))

    @cached_property
    def mass_matrix(self) -> ca.Function:
        """M(q), including joint armature (as MuJoCo's ``mj_fullM``)."""
        return self._fn("mass_matrix", ("q",), {"M": self._M})

    @cached_property
    def _bias(self) -> SX:
        return self._rnea(self.q, self.v, SX.zeros(self.nv), gravity=True)

    @cached_property
    def bias_forces(self) -> ca.Function:
        """b(q, v) = C(q, v) v + g(q): Coriolis, centrifugal and gravity (MuJoCo's qfrc_bias)."""
        return self._fn("bias_forces", ("q", "v"), {"bias": self._bias})

    @cached_property
    def _passive(self) -> SX:
        out = -self._joint_vector("damping") * self.v
        for j in self.spec.joints:
            if j.stiffness:
                sq, sv = self.slices[j.name]
                out[sv] = out[sv] - j.stiffness * (self.q[sq] - j.spring_ref)
        return out

    @cached_property
    def passive_forces(self) -> ca.Function:
        """Joint damping −d v and hinge/slide springs −k (q − q_spring) (MuJoCo's qfrc_passive)."""
        return self._fn("passive_forces", ("q", "v"), {"passive": self._passive})

    @cached_property
    def forward_dynamics(self) -> ca.Function:
        """a = M(q)⁻¹ (τ + passive(q, v) − b(q, v))."""
        tau = SX.sym("tau", self.nv)
        acc = ca.solve(self._M, tau + self._passive - self._bias)
        return ca.Function("forward_dynamics", [self.q, self.v, tau], [acc],
                           ["q", "v", "tau"], ["a"])

    @cached_property
    def kinetic_energy(self) -> ca.Function:
        """T = Σ ½ V_bᵀ M_b V_b (seed eq. 2.49), plus ½ armature v²."""
        twists = self._body_twists(self.q, self.v)
        T = 0
        for i, V in twists.items():
            b = self.spec.bodies[i]
            T = T + 0.5 * V.T @ ca.DM(spatial_inertia(b.mass, b.com, b.inertia)) @ V
        T = T + 0.5 * ca.dot(self._joint_vector("armature") * self.v, self.v)
        return self._fn("kinetic_energy", ("q", "v"), {"T": T})

    @cached_property
    def potential_energy(self) -> ca.Function:
        """U = −Σ m gᵀ p_com, plus the joint springs ½ k (q − q_spring)²."""
        U = 0
        for i, g in self._body_poses(self.q).items():
            b = self.spec.bodies[i]
            U = U - b.mass * ca.dot(ca.DM(self.spec.gravity), se3.act(g, ca.DM(b.com)))
        for j in self.spec.joints:
            if j.stiffness:
                sq, _ = self.slices[j.name]
                U = U + 0.5 * j.stiffness * ca.sumsqr(self.q[sq] - j.spring_ref)
        return self._fn("potential_energy", ("q",), {"U": U})

    @cached_property
    def _qdot(self) -> SX:
        parts = []
        for j in self.spec.joints:
            sq, sv = self.slices[j.name]
            qj, vj = self.q[sq], self.v[sv]
            if j.kind in ("hinge", "slide"):
                parts.append(vj)
            elif j.kind == "ball":
                parts.append(rotation_rate(qj, vj, self.rotation))
            else:
                parts.append(ca.vertcat(vj[0:3], rotation_rate(qj[3:], vj[3:6], self.rotation)))
        return ca.vertcat(*parts) if parts else SX.zeros(0, 1)

    @cached_property
    def qdot(self) -> ca.Function:
        """q̇ = N(q) v (seed eq. 2.9 for quaternions, 2.11 for DCMs)."""
        return self._fn("qdot", ("q", "v"), {"qdot": self._qdot})

    @cached_property
    def velocity_map(self) -> ca.Function:
        """N(q) with q̇ = N(q) v."""
        return self._fn("velocity_map", ("q",), {"N": ca.jacobian(self._qdot, self.v)})

    @cached_property
    def invariants(self) -> ca.Function:
        """The manifold conditions of the orientation coordinates, zero on the manifold."""
        parts = []
        for j in self.spec.joints:
            if j.kind in ("ball", "free"):
                sq, _ = self.slices[j.name]
                r = self.q[sq] if j.kind == "ball" else self.q[sq][3:]
                parts.append(rotation_invariant(r, self.rotation))
        return self._fn("invariants", ("q",), {"c": ca.vertcat(*parts) if parts else SX(0, 1)})

    @cached_property
    def body_poses(self) -> ca.Function:
        """T_world_body of every body, as 4×4 matrices, outputs named after the bodies."""
        poses = self._body_poses(self.q)
        names = [f"T_world_{self.spec.bodies[i].name}" for i in sorted(poses)]
        return ca.Function("body_poses", [self.q], [poses[i] for i in sorted(poses)], ["q"], names)

    def site(self, name: str) -> ca.Function:
        """Position, orientation, velocities and Jacobian of a site, all in world coordinates:
        p_world_site, R_world_site, v_world_site (linear), w_world_site (angular) and
        J_world_site (6 × nv, linear rows first)."""
        return self._sites[name]

    @cached_property
    def _sites(self) -> dict[str, ca.Function]:
        poses = self._body_poses(self.q)
        twists = self._body_twists(self.q, self.v)
        out = {}
        for s in self.spec.sites:
            g = poses[s.body]
            R = g[0:3, 0:3]
            V = twists[s.body]
            p = se3.act(g, ca.DM(s.pos))
            vel = ca.vertcat(R @ (V[0:3] + ca.cross(V[3:6], ca.DM(s.pos))), R @ V[3:6])
            out[s.name] = ca.Function(
                f"site_{s.name}", [self.q, self.v],
                [p, R @ quat.to_dcm(ca.DM(s.quat)), vel[0:3], vel[3:6], ca.jacobian(vel, self.v)],
                ["q", "v"], ["p_world_site", "R_world_site", "v_world_site", "w_world_site",
                             "J_world_site"])
        return out
