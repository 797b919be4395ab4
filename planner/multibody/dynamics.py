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
from planner.multibody import articulated, lifted, spatial
from planner.multibody.spatial import twist_to_child
from planner.multibody.tree import ROT_SIZE, Joint, Rotation, TreeSpec

SX = ca.SX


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
    R: SX  # rotation of the link in its parent link
    d: SX  # position of the link origin in its parent link
    S: SX  # 6×k motion subspace in the link frame
    Sdot_v: SX | None  # Ṡ(q) v for joints whose subspace moves (free), else None
    v: SX  # k×1 joint velocity
    a: SX  # k×1 joint acceleration
    body: int  # the body whose inertia the link carries, or −1


def _body_inertia(body):
    """(m, h, J) about the body origin: h = m c, J = J_G + m ĉ ĉᵀ (seed eq. 2.51)."""
    c = np.asarray(body.com, dtype=float)
    C = so3.hat(c)
    return body.mass, ca.DM(body.mass * c), ca.DM(body.inertia + body.mass * C @ C.T)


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
        """(R, d, S, Ṡ v) of one joint: its pose G = (R, d) and motion subspace."""
        p = ca.DM(j.pos)
        if j.kind == "hinge":
            a = ca.DM(j.axis)
            R = so3.from_axis_angle(a, qj[0] - j.ref)
            return R, p - R @ p, ca.vertcat(ca.cross(p, a), a), None
        if j.kind == "slide":
            a = ca.DM(j.axis)
            return ca.DM.eye(3), a * (qj[0] - j.ref), ca.vertcat(a, ca.DM.zeros(3, 1)), None
        if j.kind == "ball":
            R = rotation_of(qj, self.rotation)
            return R, p - R @ p, ca.vertcat(so3.hat(p), ca.DM.eye(3)), None
        # free: q = (position, orientation), v = (linear in world, angular in body)
        R = rotation_of(qj[3:], self.rotation)
        S = ca.vertcat(ca.horzcat(R.T, SX.zeros(3, 3)), ca.horzcat(SX.zeros(3, 3), SX.eye(3)))
        v_body = R.T @ vj[0:3]
        return R, qj[0:3], S, ca.vertcat(-ca.cross(vj[3:6], v_body), SX.zeros(3, 1))

    def _links(self, q, v, a) -> list[_Link]:
        links: list[_Link] = []
        last_link_of_body: list[int] = []
        for b_index, body in enumerate(self.spec.bodies):
            parent = -1 if body.parent < 0 else last_link_of_body[body.parent]
            R0, d0 = quat.to_dcm(np.asarray(body.quat, dtype=float)), ca.DM(body.pos)
            R0 = ca.DM(R0)
            if not body.joints:
                links.append(_Link(parent, R0, d0, SX.zeros(6, 0), None,
                                   SX.zeros(0, 1), SX.zeros(0, 1), b_index))
            for k, j in enumerate(body.joints):
                sq, sv = self.slices[j.name]
                R, d, S, Sdot_v = self._joint_motion(j, q[sq], v[sv])
                if k == 0 and j.kind != "free":  # g₀ · G
                    R, d = R0 @ R, R0 @ d + d0
                carries = b_index if k == len(body.joints) - 1 else -1
                links.append(_Link(parent, R, d, S, Sdot_v, v[sv], a[sv], carries))
                parent = len(links) - 1
            last_link_of_body.append(len(links) - 1)
        return links

    # -- recursions ----------------------------------------------------------------------------

    def _forward_pass(self, q, v, a, gravity: bool, poses: bool = False):
        """Body twists and accelerations of every link (and world poses if asked)."""
        links = self._links(q, v, a)
        pose, V, A = [], [], []
        A_world = ca.vertcat(-ca.DM(self.spec.gravity), ca.DM.zeros(3, 1)) if gravity else None
        for L in links:
            if L.parent < 0:
                Vp, Ap = None, A_world
                pose.append((L.R, L.d) if poses else None)
            else:
                Vp, Ap = V[L.parent], A[L.parent]
                if poses:
                    Rp, dp = pose[L.parent]
                    pose.append((Rp @ L.R, Rp @ L.d + dp))
            Sv = L.S @ L.v if L.v.shape[0] else None
            Vi = twist_to_child(L.R, L.d, Vp) if Vp is not None else None
            Vi = Sv if Vi is None else (Vi if Sv is None else Vi + Sv)
            Ai = twist_to_child(L.R, L.d, Ap) if Ap is not None else None
            terms = [Ai]
            if Sv is not None:
                terms += [spatial.ad(Vi, Sv), L.S @ L.a]
            if L.Sdot_v is not None:
                terms.append(L.Sdot_v)
            terms = [t for t in terms if t is not None]
            V.append(Vi)
            A.append(sum(terms[1:], terms[0]) if terms else None)
        return links, pose, V, A

    def _rnea(self, q, v, a, gravity: bool = True):
        links, _, V, A = self._forward_pass(q, v, a, gravity)
        F = [None] * len(links)
        for i, L in enumerate(links):
            if L.body >= 0 and A[i] is not None:
                inertia = _body_inertia(self.spec.bodies[L.body])
                F[i] = spatial.inertia_times(inertia, A[i])
                if V[i] is not None:
                    F[i] = F[i] + spatial.coad(V[i], spatial.inertia_times(inertia, V[i]))
        tau = [None] * len(links)
        for i in reversed(range(len(links))):
            L = links[i]
            Fi = F[i] if F[i] is not None else SX.zeros(6, 1)
            tau[i] = L.S.T @ Fi
            if L.parent >= 0 and F[i] is not None:
                Fp = spatial.wrench_to_parent(L.R, L.d, F[i])
                F[L.parent] = Fp if F[L.parent] is None else F[L.parent] + Fp
        return ca.vertcat(*[t for t in tau if t.shape[0] > 0])

    def _body_poses(self, q):
        """Body index → (R_world_body, p_world_body)."""
        links, pose, _, _ = self._forward_pass(q, SX.zeros(self.nv), SX.zeros(self.nv), False,
                                               poses=True)
        return {L.body: pose[i] for i, L in enumerate(links) if L.body >= 0}

    def _body_twists(self, q, v):
        """Body index → body twist V^b (zero for bodies that cannot move)."""
        links, _, V, _ = self._forward_pass(q, v, SX.zeros(self.nv), False)
        return {L.body: (V[i] if V[i] is not None else SX.zeros(6, 1))
                for i, L in enumerate(links) if L.body >= 0}

    def _joint_vector(self, attr: str) -> np.ndarray:
        return np.concatenate([np.full(j.nv, getattr(j, attr)) for j in self.spec.joints]) \
            if self.spec.joints else np.zeros(0)

    # -- functions -----------------------------------------------------------------------------

    def _fn(self, name, inputs, outputs):
        return ca.Function(name, [getattr(self, n) for n in inputs], list(outputs.values()),
                           list(inputs), list(outputs))

    @cached_property
    def inverse_dynamics(self) -> ca.Function:
        """τ = M(q) a + b(q, v): generalized forces that produce acceleration ``a``, the joints'
        and tendons' armature included."""
        return self._fn("inverse_dynamics", ("q", "v", "a"),
                        {"tau": self._rnea(self.q, self.v, self.a) + self._armature @ self.a})

    @cached_property
    def _armature(self) -> ca.DM:
        """The armature's constant part of M: the joints' on the diagonal, the tendons' within
        the tree's sparsity (as ``_M`` adds them)."""
        A = np.diag(self._joint_vector("armature")) if self.nv else np.zeros((0, 0))
        for t in self.spec.tendons:
            if t.armature:
                c = np.array(self._tendon_coefs(t)).ravel()
                A = A + t.armature * np.outer(c, c) * self._tree_pattern
        return ca.DM(A)

    @cached_property
    def _lifted_links(self):
        links = self._links(self.q, self.v, self.a)
        inertias = [_body_inertia(self.spec.bodies[L.body]) if L.body >= 0 else None
                    for L in links]
        return links, inertias

    @cached_property
    def lifted_size(self) -> int:
        """The number of variables of the lifted recursion (``lifted.py``)."""
        return lifted.size(self._lifted_links[0])

    @cached_property
    def lifted_inverse_dynamics(self) -> ca.Function:
        """(q, v, a, w) → (r, τ): the lifted Newton–Euler equations r = 0 on the links'
        twists, accelerations and wrenches w (``lifted.py``), and τ = M(q) a + b(q, v), armature
        included, read from w; at w = ``lift``(q, v, a), r = 0 and τ is ``inverse_dynamics``'."""
        w = SX.sym("w", self.lifted_size)
        rows, tau = lifted.recursion(*self._lifted_links, self.spec.gravity, w)
        return ca.Function("lifted_inverse_dynamics", [self.q, self.v, self.a, w],
                           [rows, tau + self._armature @ self.a], ["q", "v", "a", "w"],
                           ["r", "tau"])

    @cached_property
    def lift(self) -> ca.Function:
        """(q, v, a) → w: the lifted variables' values, the recursion evaluated."""
        w, _ = lifted.recursion(*self._lifted_links, self.spec.gravity)
        return self._fn("lift", ("q", "v", "a"), {"w": w})

    @cached_property
    def _M(self) -> SX:
        """Composite-rigid-body algorithm: with composite inertias I^c_i = M_i +
        Σ_children Ad_{g_{c,i}}ᵀ I^c_c Ad_{g_{c,i}}, M_ji = S_jᵀ X_{j←i}ᵀ I^c_i S_i along the path
        from link i to the root (X the wrench transforms), plus joint armature."""
        links = self._links(self.q, SX.zeros(self.nv), SX.zeros(self.nv))
        Ic = [_body_inertia(self.spec.bodies[L.body]) if L.body >= 0 else None for L in links]
        for i in reversed(range(len(links))):
            p = links[i].parent
            if p >= 0 and Ic[i] is not None:
                moved = spatial.inertia_to_parent(links[i].R, links[i].d, Ic[i])
                Ic[p] = moved if Ic[p] is None else spatial.inertia_sum(Ic[p], moved)
        dof, n = [], 0
        for L in links:
            dof.append(list(range(n, n + L.S.shape[1])))
            n += L.S.shape[1]
        M = SX(self.nv, self.nv)  # structurally sparse: dofs on different branches stay zero
        for i, L in enumerate(links):
            if not dof[i] or Ic[i] is None:
                continue
            F = [spatial.inertia_times(Ic[i], L.S[:, k]) for k in range(L.S.shape[1])]
            M[dof[i], dof[i]] = L.S.T @ ca.horzcat(*F)
            j = i
            while links[j].parent >= 0:
                F = [spatial.wrench_to_parent(links[j].R, links[j].d, f) for f in F]
                j = links[j].parent
                if dof[j]:
                    block = links[j].S.T @ ca.horzcat(*F)
                    M[dof[j], dof[i]] = block
                    M[dof[i], dof[j]] = block.T
        M = M + ca.diag(self._joint_vector("armature"))
        for t in self.spec.tendons:
            if t.armature:  # as MuJoCo adds it: within M's tree sparsity only (measured)
                c = np.array(self._tendon_coefs(t)).ravel()
                M = M + ca.DM(t.armature * np.outer(c, c) * self._tree_pattern)
        return M

    @cached_property
    def _tree_pattern(self) -> np.ndarray:
        """1 where two dofs are on one path from the root (one's body an ancestor of, or, the
        other's), else 0: where a tree's mass matrix can be non-zero."""
        owner = [i for i, b in enumerate(self.spec.bodies) for j in b.joints for _ in
                 range(j.nv)]

        def path(i):
            out = set()
            while i >= 0:
                out.add(i)
                i = self.spec.bodies[i].parent
            return out

        paths = [path(b) for b in owner]
        return np.array([[float(a in paths[j] or b in paths[i]) for j, b in enumerate(owner)]
                         for i, a in enumerate(owner)]).reshape(self.nv, self.nv)

    def _tendon_coefs(self, t) -> ca.DM:
        """c with L = offset + cᵀ q and L̇ = cᵀ v of a fixed tendon (hinges and slides only:
        their q and v have the same indices)."""
        c = np.zeros(self.nv)
        for name, coef in zip(t.joints, t.coefs, strict=True):
            c[self.slices[name][1]] += coef
        return ca.DM(c)

    def _tendon_length(self, t):
        c = self._tendon_coefs(t)
        q = ca.vertcat(*[self.q[self.slices[j.name][0]] if j.kind in ("hinge", "slide")
                         else SX.zeros(j.nv) for j in self.spec.joints]) \
            if self.spec.joints else SX.zeros(0)
        return t.offset + ca.dot(c, q), c

    def _tendon_stretch(self, t):
        """How far the tendon is outside its spring's dead band (lo, hi): L − hi above it,
        L − lo below it, zero inside."""
        L, _ = self._tendon_length(t)
        lo, hi = t.spring
        return ca.fmax(L - hi, 0) + ca.fmin(L - lo, 0)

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
        out = SX.zeros(self.nv)
        for j in self.spec.joints:
            sq, sv = self.slices[j.name]
            v = self.v[sv]
            f = -j.damping * v
            for k, p in enumerate(j.damping_poly):
                if p:
                    f = f - p * v * ca.fabs(v) ** (k + 1)
            if j.stiffness or any(j.stiffness_poly):
                dq = self.q[sq] - j.spring_ref
                f = f - j.stiffness * dq
                for k, s in enumerate(j.stiffness_poly):
                    if s:
                        f = f - s * dq ** (k + 2)
            out[sv] = f
        for t in self.spec.tendons:
            _, c = self._tendon_length(t)
            f = -t.stiffness * self._tendon_stretch(t) - t.damping * ca.dot(c, self.v)
            out = out + c * f
        return out

    @cached_property
    def passive_forces(self) -> ca.Function:
        """Joint damping and hinge/slide springs, linear and polynomial (``Joint``), and fixed
        tendons' springs and dampers (``Tendon``); MuJoCo's qfrc_passive without gravity
        compensation and fluid forces."""
        return self._fn("passive_forces", ("q", "v"), {"passive": self._passive})

    @cached_property
    def forward_dynamics(self) -> ca.Function:
        """a = M(q)⁻¹ (τ + passive(q, v) − b(q, v)) by the articulated-body algorithm
        (``articulated.py``), whose expression grows linearly with the links; a tree whose
        tendons carry armature couples dofs outside the recursion and takes the mass matrix's
        factorization instead (``forward_dynamics_crba``)."""
        if any(t.armature for t in self.spec.tendons):
            return self.forward_dynamics_crba
        tau = SX.sym("tau", self.nv)
        links = self._links(self.q, self.v, SX.zeros(self.nv))
        inertias = [_body_inertia(self.spec.bodies[L.body]) if L.body >= 0 else None
                    for L in links]
        acc = articulated.forward_dynamics(links, inertias, ca.DM(self._joint_vector("armature")),
                                           tau + self._passive, self.spec.gravity)
        return ca.Function("forward_dynamics", [self.q, self.v, tau], [ca.cse(acc)],
                           ["q", "v", "tau"], ["a"])

    @cached_property
    def forward_dynamics_crba(self) -> ca.Function:
        """The same accelerations by a sparse symbolic LDLᵀ of the composite-rigid-body mass
        matrix that keeps the zeros of branches that do not share joints (an expression that
        grows as n³ for a chain); common subexpressions merged."""
        tau = SX.sym("tau", self.nv)
        D, LT, p = ca.ldl(self._M)  # M is symmetric positive definite: no pivoting needed
        acc = ca.cse(ca.ldl_solve(tau + self._passive - self._bias, D, LT, p))
        return ca.Function("forward_dynamics", [self.q, self.v, tau], [acc],
                           ["q", "v", "tau"], ["a"])

    @cached_property
    def kinetic_energy(self) -> ca.Function:
        """T = Σ ½ V_bᵀ M_b V_b (seed eq. 2.49), plus ½ armature v² of the joints and the
        tendons' armature as it enters the mass matrix."""
        twists = self._body_twists(self.q, self.v)
        T = 0
        for i, V in twists.items():
            T = T + 0.5 * ca.dot(V, spatial.inertia_times(_body_inertia(self.spec.bodies[i]), V))
        T = T + 0.5 * ca.dot(self._joint_vector("armature") * self.v, self.v)
        for t in self.spec.tendons:  # ½ vᵀ (armature c cᵀ, as it enters M) v
            c = np.array(self._tendon_coefs(t)).ravel()
            A = ca.DM(t.armature * np.outer(c, c) * self._tree_pattern)
            T = T + 0.5 * ca.dot(self.v, A @ self.v)
        return self._fn("kinetic_energy", ("q", "v"), {"T": T})

    @cached_property
    def _elastic(self) -> SX:
        """The springs' energy: joints ½ k Δ² + Σ_k s_k Δ^(k+3)/(k+3), tendons ½ k (stretch
        outside the dead band)²."""
        U = SX(0)
        for j in self.spec.joints:
            if j.stiffness or any(j.stiffness_poly):
                sq, _ = self.slices[j.name]
                dq = self.q[sq] - j.spring_ref
                U = U + 0.5 * j.stiffness * ca.sumsqr(dq)
                for k, s in enumerate(j.stiffness_poly):
                    U = U + s * ca.sum1(dq ** (k + 3)) / (k + 3)
        for t in self.spec.tendons:
            U = U + 0.5 * t.stiffness * self._tendon_stretch(t) ** 2
        return U

    @cached_property
    def potential_energy(self) -> ca.Function:
        """U = −Σ m gᵀ p_com plus the springs' energy (``elastic_energy``)."""
        U = self._elastic
        for i, (R, p) in self._body_poses(self.q).items():
            b = self.spec.bodies[i]
            U = U - b.mass * ca.dot(ca.DM(self.spec.gravity), R @ ca.DM(b.com) + p)
        return self._fn("potential_energy", ("q",), {"U": U})

    @cached_property
    def elastic_energy(self) -> ca.Function:
        """The energy stored in the joints' and fixed tendons' springs."""
        return self._fn("elastic_energy", ("q",), {"U": self._elastic})

    @cached_property
    def damping_power(self) -> ca.Function:
        """The power the dampers dissipate, −vᵀ (passive(q, v) − passive(q, 0)): the passive
        force less its springs' part (≥ 0 for non-negative damping)."""
        springs = ca.substitute(self._passive, self.v, SX.zeros(self.nv))
        return self._fn("damping_power", ("q", "v"),
                        {"D": -ca.dot(self.v, self._passive - springs)})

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
        return ca.Function("body_poses", [self.q],
                           [se3.from_rotation_translation(*poses[i]) for i in sorted(poses)],
                           ["q"], names)

    def body_point(self, body: str) -> ca.Function:
        """(q, v, ℓ) → (p_world, v_world, J_world): the world position and velocity of the
        material point of ``body`` at body-frame coordinates ℓ, and J_world (3 × nv) with
        v_world = J_world v, whose transpose maps a force there to generalized forces."""
        index = {b.name: i for i, b in enumerate(self.spec.bodies)}
        if body not in index:
            raise KeyError(f"no body {body!r} in the tree")
        ell = SX.sym("l", 3)
        R, d = self._body_poses(self.q)[index[body]]
        V = self._body_twists(self.q, self.v)[index[body]]
        vel = R @ (V[0:3] + ca.cross(V[3:6], ell))
        return ca.Function(f"point_{body}", [self.q, self.v, ell],
                           [R @ ell + d, vel, ca.jacobian(vel, self.v)],
                           ["q", "v", "l"], ["p_world", "v_world", "J_world"])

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
            R, d = poses[s.body]
            V = twists[s.body]
            p = R @ ca.DM(s.pos) + d
            vel = ca.vertcat(R @ (V[0:3] + ca.cross(V[3:6], ca.DM(s.pos))), R @ V[3:6])
            out[s.name] = ca.Function(
                f"site_{s.name}", [self.q, self.v],
                [p, R @ quat.to_dcm(ca.DM(s.quat)), vel[0:3], vel[3:6], ca.jacobian(vel, self.v)],
                ["q", "v"], ["p_world_site", "R_world_site", "v_world_site", "w_world_site",
                             "J_world_site"])
        return out
