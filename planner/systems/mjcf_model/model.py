"""Any MJCF model as an analytic model: states from its joints, controls from its actuators.

The tree is the file's own, read by the MJCF reader (``planner.multibody``: every element it
cannot represent is refused there, naming it). The state is (qpos, qvel) in MuJoCo's own layout —
a ball joint's quaternion and its body-frame angular velocity, a free joint's position, its
quaternion, its world-frame linear and body-frame angular velocity — so a plan's state maps onto
the twin one for one. Quaternions stay on the manifold through the integrator's rotation blocks.

The controls are the actuators' ``ctrl``, as the twin applies them. An actuator on a hinge or a
slide with a fixed gain and no activation dynamics — a motor, a position or velocity servo, any
``general`` actuator of that kind — produces MuJoCo's force

    f = gain · ctrl + b₀ + b₁ · (gear · q) + b₂ · (gear · q̇),   τ = gear · f

on its joint. On a ball joint the gear is MuJoCo's ``gear[0:3]``, an axis in the child frame:
τ = gear · f on the joint's three angular rates, and f = gain · ctrl + b₀ + b₂ · (gear · ω_b)
(a length-dependent bias, b₁ ≠ 0, is refused there: MuJoCo's length of a ball actuator is its
rotation vector's component along the gear). Anything else (activation dynamics, a
length-dependent gain, muscles, tendon, site or body transmissions, a free joint) is refused with
the actuator named. A ``ctrlrange`` bounds the control; a
``forcerange`` is a path constraint on f (the twin clips f to it; a plan that holds it is not
clipped). A limited hinge or slide bounds its coordinate; a limited ball joint keeps its rotation
angle within the range (|q_w| ≥ cos(r/2)).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import casadi as ca
import mujoco
import numpy as np

from planner.errors import ModelError
from planner.integrators import RotationBlock, StateLayout
from planner.multibody import ground
from planner.multibody.facade import Tree
from planner.multibody.mjcf import compile_mjcf, tree_from_model
from planner.multibody.mjcf import element_name as _name
from planner.ocp.complementarity import ContactPoint, forces
from planner.ocp.problem import ImplicitDynamics, Lifted

GAIN_FIXED = int(mujoco.mjtGain.mjGAIN_FIXED)
BIAS_KINDS = (int(mujoco.mjtBias.mjBIAS_NONE), int(mujoco.mjtBias.mjBIAS_AFFINE))
DYN_NONE = int(mujoco.mjtDyn.mjDYN_NONE)
TRN_JOINT = int(mujoco.mjtTrn.mjTRN_JOINT)
CONTACT_OFF = int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
FILTER_OFF = int(mujoco.mjtDisableBit.mjDSBL_FILTERPARENT)


@dataclass(frozen=True)
class Actuator:
    """One actuator as the planner sees it: f = gain u + b₀ + b₁ gear q + b₂ gear · q̇ on the
    joint whose coordinate starts at ``qpos`` and whose velocities start at ``dof``, τ = gear f
    there; ``gear`` has one entry per velocity of the joint (one for a hinge or slide, three for
    a ball)."""

    name: str
    joint: str
    qpos: int
    dof: int
    gear: tuple[float, ...]
    gain: float
    bias: tuple[float, float, float]
    ctrlrange: tuple[float, float] | None
    forcerange: tuple[float, float] | None




def _actuator(m: mujoco.MjModel, i: int, source: str) -> Actuator:
    name = _name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i, "actuator")

    def refuse(why: str):
        raise ModelError(f"{source}: actuator {name!r} {why}, which the planner cannot "
                         "represent")

    if m.actuator_dyntype[i] != DYN_NONE:
        refuse(f"has activation dynamics ({mujoco.mjtDyn(m.actuator_dyntype[i]).name})")
    if m.actuator_gaintype[i] != GAIN_FIXED:
        refuse(f"has a {mujoco.mjtGain(m.actuator_gaintype[i]).name} gain")
    if m.actuator_biastype[i] not in BIAS_KINDS:
        refuse(f"has a {mujoco.mjtBias(m.actuator_biastype[i]).name} bias")
    if m.actuator_trntype[i] != TRN_JOINT:
        refuse(f"drives through a {mujoco.mjtTrn(m.actuator_trntype[i]).name} transmission")
    j = int(m.actuator_trnid[i, 0])
    kind = int(m.jnt_type[j])
    affine = m.actuator_biastype[i] == BIAS_KINDS[1]
    bias = tuple(float(b) for b in m.actuator_biasprm[i, :3]) if affine else (0.0, 0.0, 0.0)
    if kind == int(mujoco.mjtJoint.mjJNT_FREE):
        refuse("drives a free joint")
    ball = kind == int(mujoco.mjtJoint.mjJNT_BALL)
    if ball and bias[1]:
        refuse("has a length-dependent bias on a ball joint")
    gear = m.actuator_gear[i, :3] if ball else m.actuator_gear[i, :1]
    return Actuator(
        name=name, joint=_name(m, mujoco.mjtObj.mjOBJ_JOINT, j, "joint"),
        qpos=int(m.jnt_qposadr[j]), dof=int(m.jnt_dofadr[j]),
        gear=tuple(float(g) for g in gear), gain=float(m.actuator_gainprm[i, 0]), bias=bias,
        ctrlrange=tuple(float(c) for c in m.actuator_ctrlrange[i])
        if m.actuator_ctrllimited[i] else None,
        forcerange=tuple(float(c) for c in m.actuator_forcerange[i])
        if m.actuator_forcelimited[i] else None)


def _may_touch(m: mujoco.MjModel) -> list[tuple[str, str]]:
    """Pairs of geoms (of different bodies, not parent and child unless the parent is the
    world, as MuJoCo filters them) whose contype and conaffinity let them collide, and the
    explicit contact pairs: where the twin can make contacts that a contact-free plan does not
    know about."""
    if m.opt.disableflags & CONTACT_OFF:
        return []
    names = [_name(m, mujoco.mjtObj.mjOBJ_GEOM, g, "geom") for g in range(m.ngeom)]
    pairs = [(names[m.pair_geom1[p]], names[m.pair_geom2[p]]) for p in range(m.npair)]
    body, parent = m.geom_bodyid, m.body_parentid
    filtered = not m.opt.disableflags & FILTER_OFF

    def related(i, j):  # parent and child, the world excepted
        return filtered and ((parent[i] == j and j != 0) or (parent[j] == i and i != 0))

    for a in range(m.ngeom):
        for b in range(a + 1, m.ngeom):
            ba, bb = body[a], body[b]
            if ba == bb or related(ba, bb):
                continue
            if m.body_weldid[ba] == m.body_weldid[bb]:
                continue  # welded together: MuJoCo never checks them
            if (m.geom_contype[a] & m.geom_conaffinity[b]) or \
                    (m.geom_contype[b] & m.geom_conaffinity[a]):
                pairs.append((names[a], names[b]))
    return pairs


class Model:
    """An MJCF file's tree, its state and control layout, and its dynamics."""

    def __init__(self, path: str | Path):
        self.path = Path(path).resolve()
        self.source = str(path)
        m = compile_mjcf(self.path)
        self.tree = Tree(tree_from_model(m, source=self.source))
        self.joints = self.tree.spec.joints
        if not self.joints:
            raise ModelError(f"{self.source}: the model has no joints: nothing moves")
        self.nq, self.nv = m.nq, m.nv
        self.nx = m.nq + m.nv
        self.qpos0 = np.array(m.qpos0, dtype=float)
        self.actuators = tuple(_actuator(m, i, self.source) for i in range(m.nu))
        if not self.actuators:
            raise ModelError(f"{self.source}: the model has no actuators: nothing to plan")
        self.keyframes = {_name(m, mujoco.mjtObj.mjOBJ_KEY, k, "key"):
                          (np.array(m.key_qpos[k]), np.array(m.key_qvel[k]))
                          for k in range(m.nkey)}
        self.sites = tuple(s.name for s in self.tree.spec.sites)
        self.bodies = tuple(_name(m, mujoco.mjtObj.mjOBJ_BODY, b, "body")
                            for b in range(1, m.nbody))
        self.contacts = _may_touch(m)
        self.moving_mass = float(sum(m.body_mass[b] for b in range(1, m.nbody)
                                     if m.body_weldid[b] != 0))
        try:  # the points that may touch the ground, for contact-implicit plans
            self._ground, self._ground_refusal = ground.ground_points(m, self.source), ""
        except ModelError as e:
            self._ground, self._ground_refusal = (), str(e)
        # dry friction, applied by the twin's constraint solver, not in the planner's dynamics
        joint, tendon = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_TENDON
        dry = {}
        for v in np.flatnonzero(m.dof_frictionloss > 0):
            j = int(m.dof_jntid[v])
            dry.setdefault(f"joint {_name(m, joint, j, 'joint')!r}", float(m.dof_frictionloss[v]))
        for t in np.flatnonzero(m.tendon_frictionloss > 0):
            dry[f"tendon {_name(m, tendon, int(t), 'tendon')!r}"] = float(m.tendon_frictionloss[t])
        self.frictionloss = list(dry.items())
        # the ranges the plan keeps to: MuJoCo's limit acts from ``margin`` inside the range
        # (a ball joint's range is its largest angle, its lower end unused)
        self._margins = {_name(m, mujoco.mjtObj.mjOBJ_JOINT, j, "joint"):
                         float(m.jnt_margin[j]) for j in range(m.njnt) if m.jnt_limited[j]}
        self._ranges = {name: (float(m.jnt_range[j][0]) + self._margins[name],
                               float(m.jnt_range[j][1]) - self._margins[name])
                        for j in range(m.njnt) if m.jnt_limited[j]
                        for name in [_name(m, mujoco.mjtObj.mjOBJ_JOINT, j, "joint")]}
        self.digest = hashlib.sha256(self.path.read_bytes()).hexdigest()

    # --- layout -----------------------------------------------------------------------------

    @cached_property
    def slices(self) -> dict[str, tuple[slice, slice]]:
        """Each joint's (position, velocity) slices of the state."""
        out, iq, iv = {}, 0, 0
        for j in self.joints:
            nq, nv = j.nq("quat"), j.nv
            out[j.name] = (slice(iq, iq + nq), slice(self.nq + iv, self.nq + iv + nv))
            iq, iv = iq + nq, iv + nv
        return out

    @cached_property
    def state_names(self) -> tuple[str, ...]:
        pos, vel = [], []
        for j in self.joints:
            n = j.name
            if j.kind in ("hinge", "slide"):
                pos.append(n)
                vel.append(f"{n}.vel")
            else:
                free = j.kind == "free"
                pos += [*(f"{n}.{c}" for c in "xyz" if free), f"{n}.q_w", f"{n}.q_x",
                        f"{n}.q_y", f"{n}.q_z"]
                vel += [*(f"{n}.v_{c}" for c in "xyz" if free), f"{n}.w_x", f"{n}.w_y",
                        f"{n}.w_z"]
        return (*pos, *vel)

    @property
    def control_names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.actuators)

    @cached_property
    def layout(self) -> StateLayout:
        blocks = []
        for j in self.joints:
            sq, sv = self.slices[j.name]
            if j.kind == "ball":
                blocks.append(RotationBlock(sq, sv))
            elif j.kind == "free":
                blocks.append(RotationBlock(slice(sq.start + 3, sq.stop),
                                            slice(sv.start + 3, sv.stop)))
        return StateLayout(self.nx, "quat", tuple(blocks),
                           positions=0 if blocks else self.nq)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """State bounds: limited hinges and slides within their range; a quaternion's
        components within ±1.2 (never active at a unit quaternion; it keeps iterates near the
        sphere, as for the cart-pendulum)."""
        lb, ub = np.full(self.nx, -np.inf), np.full(self.nx, np.inf)
        for j in self.joints:
            sq, _ = self.slices[j.name]
            if j.kind in ("hinge", "slide") and j.name in self._ranges:
                lb[sq], ub[sq] = self._ranges[j.name]
            elif j.kind in ("ball", "free"):
                rot = slice(sq.start + (3 if j.kind == "free" else 0), sq.stop)
                lb[rot], ub[rot] = -1.2, 1.2
        return lb, ub

    @property
    def ranges(self) -> dict[str, tuple[float, float]]:
        """The limited joints' ranges, in compiled units (radians, metres), each end moved in
        by the joint's ``margin``, where MuJoCo's limit starts to act."""
        return dict(self._ranges)

    def _range_text(self, name: str) -> str:
        lo, hi = self._ranges[name]
        margin = self._margins.get(name, 0.0)
        return f"[{lo:g}, {hi:g}]" + (f" (its range less its margin {margin:g})" if margin else "")

    def ball_limits(self) -> dict[str, float]:
        """Limited ball joints: the largest rotation angle (rad) from the reference."""
        return {j.name: self._ranges[j.name][1] for j in self.joints
                if j.kind == "ball" and j.name in self._ranges}

    def damping_rates(self) -> dict[str, float]:
        """Per joint, the fastest rate (1/s) of the passive modes it takes part in: the
        eigenvalues λ of the model linearized at its reference pose, q̈ = −M⁻¹ (K q + D q̇),
        with D the joints' damping plus velocity servos' gear² kv and K the hinges' and slides'
        stiffness plus position servos' gear² kp — coupled through M, so that a light link
        damped against a heavy one is as fast as it is (dm_control's finger: 1510 /s, where
        its joints taken alone read 272 /s). A mode belongs to the joint with the largest share
        of its velocities; |λ| is what an explicit integrator's step must resolve."""
        nv = self.nv
        d, k = np.zeros(nv), np.zeros(nv)
        for j in self.joints:
            _, sv = self.slices[j.name]
            d[sv.start - self.nq:sv.stop - self.nq] += j.damping
            if j.kind in ("hinge", "slide"):
                k[sv.start - self.nq] += j.stiffness
        for a in self.actuators:
            g = np.asarray(a.gear)
            d[a.dof:a.dof + g.size] += max(-a.bias[2], 0.0) * g ** 2
            k[a.dof:a.dof + g.size] += max(-a.bias[1], 0.0) * g ** 2
        M = np.atleast_2d(np.asarray(self.tree.mass_matrix(self.qpos0)))  # 1 × 1 comes back 0-d
        A = np.block([[np.zeros((nv, nv)), np.eye(nv)],
                      [-np.linalg.solve(M, np.diag(k)), -np.linalg.solve(M, np.diag(d))]])
        lam, vec = np.linalg.eig(A)
        owner = np.empty(nv, dtype=object)
        for j in self.joints:
            _, sv = self.slices[j.name]
            owner[sv.start - self.nq:sv.stop - self.nq] = j.name
        out: dict[str, float] = {}
        for i in np.flatnonzero(np.abs(lam) > 1e-9):
            joint = owner[int(np.argmax(np.abs(vec[nv:, i])))]
            out[joint] = max(out.get(joint, 0.0), float(np.abs(lam[i])))
        return out

    # --- dynamics ---------------------------------------------------------------------------

    def forces(self, x, u):
        """Each actuator's force f (before MuJoCo's forcerange clipping)."""
        out = []
        for i, a in enumerate(self.actuators):
            b0, b1, b2 = a.bias
            g = ca.DM(a.gear)
            qdot = x[self.nq + a.dof:self.nq + a.dof + g.numel()]
            length = b1 * a.gear[0] * x[a.qpos] if b1 else 0  # hinges and slides only
            out.append(a.gain * u[i] + b0 + length + b2 * ca.dot(g, qdot))
        return ca.vertcat(*out)

    @cached_property
    def force_fn(self) -> ca.Function:
        x, u = ca.SX.sym("x", self.nx), ca.SX.sym("u", len(self.actuators))
        return ca.Function("actuator_forces", [x, u], [self.forces(x, u)], ["x", "u"], ["f"])

    def _tau(self, x, u):
        """The actuators' generalized forces."""
        f = self.forces(x, u)
        tau = ca.SX.zeros(self.nv)
        for i, a in enumerate(self.actuators):
            tau[a.dof:a.dof + len(a.gear)] += ca.DM(a.gear) * f[i]
        return tau

    @cached_property
    def ode(self) -> ca.Function:
        x, u = ca.SX.sym("x", self.nx), ca.SX.sym("u", len(self.actuators))
        q, v = x[:self.nq], x[self.nq:]
        dyn = self.tree.dynamics
        xdot = ca.vertcat(dyn.qdot(q, v), dyn.forward_dynamics(q, v, self._tau(x, u)))
        return ca.Function("mjcf_ode", [x, u], [ca.cse(xdot)], ["x", "u"], ["xdot"])

    @cached_property
    def implicit(self) -> ImplicitDynamics:
        """The same dynamics in inverse-dynamics form: ẋ = (q̇(q, v), a) and
        M(q) a + b(q, v) − passive(q, v) − τ(x, u) = 0, the recursive Newton–Euler algorithm's
        residual."""
        x, a = ca.SX.sym("x", self.nx), ca.SX.sym("a", self.nv)
        u = ca.SX.sym("u", len(self.actuators))
        q, v = x[:self.nq], x[self.nq:]
        dyn = self.tree.dynamics
        applied = dyn.passive_forces(q, v) + self._tau(x, u)
        r = dyn.inverse_dynamics(q, v, a) - applied
        w = ca.SX.sym("w", dyn.lifted_size)
        rows, tau = dyn.lifted_inverse_dynamics(q, v, a, w)
        lifted = Lifted(
            residual=ca.Function("mjcf_lifted_inverse_dynamics", [x, a, w, u],
                                 [ca.cse(ca.vertcat(rows, tau - applied))],
                                 ["x", "a", "w", "u"], ["r"]),
            lift=ca.Function("mjcf_lift", [x, a], [dyn.lift(q, v, a)], ["x", "a"], ["w"]),
            nw=dyn.lifted_size)
        return ImplicitDynamics(
            kinematics=ca.Function("mjcf_kinematics", [x], [dyn.qdot(q, v)], ["x"], ["qdot"]),
            residual=ca.Function("mjcf_inverse_dynamics", [x, a, u], [ca.cse(r)],
                                 ["x", "a", "u"], ["r"]),
            na=self.nv, lifted=lifted)

    # --- contacts with the ground (contact-implicit plans) --------------------------------

    def ground_points(self) -> tuple[ground.GroundPoint, ...]:
        """The model's points that may touch a world-fixed plane (``planner.multibody.
        ground``); refused, naming what is in the way, where contact-implicit planning cannot
        take the model: a shape it does not represent, no such point, a rotation in the
        state (its time stepping needs q̇ = v), or motion out of one vertical plane."""
        if self._ground_refusal:
            raise ModelError(self._ground_refusal)
        if not self._ground:
            raise ModelError(f"{self.source}: no geom can touch a plane fixed to the world: "
                             "no contact to plan (task.contacts = \"none\")")
        rotations = [j for j in self.joints if j.kind in ("ball", "free")]
        if rotations:
            raise ModelError(f"{self.source}: joint {rotations[0].name!r} is a "
                             f"{rotations[0].kind} joint; contact-implicit planning steps "
                             "q⁺ = q + h v⁺ and takes hinges and slides only")
        return self._ground

    @cached_property
    def ground_tangent(self) -> np.ndarray:
        """The ground's direction (a unit vector in the plane) along which the contact points
        move: the model must move in one vertical plane; a model whose points move in 3-D is
        refused (one tangent direction per contact is planned)."""
        points = self.ground_points()
        t = ground.tangents(self.tree.dynamics, points, self.qpos0, np.random.default_rng(0))
        if len(t) > 1:
            raise ModelError(f"{self.source}: the points that may touch the ground move in "
                             "3-D; contact-implicit planning takes models that move in one "
                             "vertical plane")
        if len(t) == 0:  # they only move along the normal: any tangent will do
            n = points[0].normal
            t = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])[None]
        return t[0] / np.linalg.norm(t[0])

    def contact_points(self, law: str) -> tuple[ContactPoint, ...]:
        """Every ground point as a contact of the contact-implicit transcription: its gap and
        its contact's velocity along the ground's tangent, the pair's friction; the normal
        force guessed as the model's weight shared by the points that touch at its
        reference pose."""
        points = self.ground_points()
        dyn, t = self.tree.dynamics, ca.DM(self.ground_tangent)
        x = ca.SX.sym("x", self.nx)
        q, v = x[:self.nq], x[self.nq:]
        out, gaps = [], []
        for k, pt in enumerate(points):
            gap, vel, _ = ground.point_kinematics(dyn, pt)
            sub = ca.Function("k", [dyn.q, dyn.v], [gap, vel])
            g, w = sub(q, v)
            gaps.append(float(ca.Function("g", [x], [g])(np.r_[self.qpos0, np.zeros(self.nv)])))
            out.append((pt, ca.Function(f"gap_{k}", [x], [g], ["x"], ["gap"]),
                        ca.Function(f"v_t_{k}", [x], [ca.dot(t, w)], ["x"], ["v_t"])))
        touching = max(sum(g < 1e-3 for g in gaps), 1)
        weight = self.moving_mass * float(np.linalg.norm(self.tree.spec.gravity))
        return tuple(ContactPoint(pt.name, gap, vt, pt.friction,
                                  force_guess=weight / touching if g < 1e-3 else 0.0,
                                  law=law, geom=pt.geom, body=pt.body)
                     for (pt, gap, vt), g in zip(out, gaps, strict=True))

    def standing_guess(self, x0: np.ndarray, contacts: tuple[ContactPoint, ...]):
        """Controls and contact forces that hold the start pose at rest, as far as its
        touching points and motors can: the least-squares solution of
        B u + Σ Jᵢᵀ fᵢ = b(q, 0) − passive(q, 0) − τ(x, 0) over the points within 1 mm of the
        ground, u clipped to its ``ctrlrange`` and each normal force to ≥ 0 (a start in the
        air, or one the motors cannot hold, gets what comes closest). Returns u (nu,) and
        the contacts' variables z (nz,)."""
        dyn, nu = self.tree.dynamics, len(self.actuators)
        q, v = x0[:self.nq], np.zeros(self.nv)
        x, u = ca.SX.sym("x", self.nx), ca.SX.sym("u", nu)
        tau = ca.Function("tau", [x, u], [self._tau(x, u)])
        x_rest = np.r_[q, v]
        tau0 = np.asarray(tau(x_rest, np.zeros(nu))).ravel()
        B = np.column_stack([np.asarray(tau(x_rest, e)).ravel() - tau0 for e in np.eye(nu)])
        rhs = (np.asarray(dyn.bias_forces(q, v)).ravel()
               - np.asarray(dyn.passive_forces(q, v)).ravel() - tau0)
        points = {pt.name: pt for pt in self.ground_points()}
        cols, where = [B], []
        for i, c in enumerate(contacts):
            if float(c.gap(x_rest)) < 1e-3:
                _, _, J = ground.point_kinematics(dyn, points[c.name])
                J = np.asarray(ca.Function("J", [dyn.q, dyn.v], [J])(q, v))
                cols += [J.T @ points[c.name].normal, J.T @ self.ground_tangent]
                where.append(i)
        w = np.linalg.lstsq(np.column_stack(cols), rhs, rcond=None)[0]
        lo = np.array([a.ctrlrange[0] if a.ctrlrange else -np.inf for a in self.actuators])
        hi = np.array([a.ctrlrange[1] if a.ctrlrange else np.inf for a in self.actuators])
        u0 = np.clip(w[:nu], lo, hi)
        z = np.zeros(sum(c.size for c in contacts))
        offsets = np.cumsum([0, *(c.size for c in contacts)])
        for k, i in enumerate(where):
            n, t = max(w[nu + 2 * k], 0.0), w[nu + 2 * k + 1]
            t = float(np.clip(t, -contacts[i].friction * n, contacts[i].friction * n))
            base = offsets[i]
            z[base] = n
            if contacts[i].law == "sticking":
                z[base + 1] = t
            else:
                z[base + 1], z[base + 2] = max(t, 0.0), max(-t, 0.0)
        return u0, z

    def contact_ode(self, contacts: tuple[ContactPoint, ...]) -> ca.Function:
        """(x, u, z) → ẋ with each contact's force, (λ_t t + λ_n n) from its variables in z, on
        its material point: M v̇ + b = τ + passive + Σ Jᵢᵀ fᵢ."""
        nz = sum(c.size for c in contacts)
        x, u, z = ca.SX.sym("x", self.nx), ca.SX.sym("u", len(self.actuators)), ca.SX.sym("z", nz)
        q, v = x[:self.nq], x[self.nq:]
        dyn, t = self.tree.dynamics, ca.DM(self.ground_tangent)
        tau = self._tau(x, u)
        by_name = {pt.name: pt for pt in self.ground_points()}
        for c, (lam_t, lam_n) in zip(contacts, forces(z, contacts), strict=True):
            pt = by_name[c.name]
            _, _, J = ground.point_kinematics(dyn, pt)
            J = ca.Function("J", [dyn.q, dyn.v], [J])(q, v)
            tau += J.T @ (lam_t * t + lam_n * ca.DM(pt.normal))
        xdot = ca.vertcat(dyn.qdot(q, v), dyn.forward_dynamics(q, v, tau))
        return ca.Function("mjcf_contact_ode", [x, u, z], [ca.cse(xdot)], ["x", "u", "z"],
                           ["xdot"])

    @property
    def frame_bodies(self) -> tuple[str, ...]:
        """The bodies whose frames a task can aim at: those the joints move."""
        return tuple(b.name for b in self.tree.spec.bodies)

    def frame_pose(self, site: str = "", body: str = "") -> ca.Function:
        """(p_world, R_world)(x) of a site, or of a body's origin frame."""
        x = ca.SX.sym("x", self.nx)
        if site:
            p, R = self.tree.dynamics.site(site)(x[:self.nq], x[self.nq:])[:2]
        else:
            T = self.tree.dynamics.body_poses.call({"q": x[:self.nq]})[f"T_world_{body}"]
            p, R = T[:3, 3], T[:3, :3]
        return ca.Function(f"pose_{site or body}", [x], [p, R], ["x"], ["p", "R"])

    def site_position(self, name: str) -> ca.Function:
        """p_world_site(x)."""
        x = ca.SX.sym("x", self.nx)
        fn = self.tree.dynamics.site(name)
        p = fn(x[:self.nq], x[self.nq:])[0]
        return ca.Function(f"p_{name}", [x], [p], ["x"], ["p"])

    # --- states -----------------------------------------------------------------------------

    def state(self, qpos, qvel) -> np.ndarray:
        return np.concatenate([np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float)])

    def check_ranges(self, qpos: np.ndarray, where: str, joints=None, given=None) -> None:
        """Refuse (``ConfigError``, the joint named) a configuration that puts one of
        ``joints`` (default: all) outside its range: hinges and slides by value, a ball by its
        rotation's angle. The planner bounds the joints by their ranges, so such a start or
        goal would only come back as an infeasible solve naming a constraint row. ``given``:
        the joints the task set by value; another joint's value is the model's ``qpos0``, and
        the message says so (MuJoCo lets a reference pose lie outside a range)."""
        from planner.errors import ConfigError

        for j in self.joints:
            if (joints is not None and j.name not in joints) or j.name not in self._ranges:
                continue
            sq, _ = self.slices[j.name]
            lo, hi = self._ranges[j.name]
            if j.kind in ("hinge", "slide"):
                v = float(qpos[sq][0])
                if not lo - 1e-9 <= v <= hi + 1e-9:
                    unit = "rad" if j.kind == "hinge" else "m"
                    qpos0 = (f" (the model's qpos0: give {where}.{j.name})"
                             if given is not None and j.name not in given else "")
                    raise ConfigError(f"{where}: joint {j.name!r} at {v:g} {unit} is outside "
                                      f"its range {self._range_text(j.name)} in "
                                      f"{self.source}{qpos0}")
            elif j.kind == "ball":
                w = min(abs(float(qpos[sq][0])), 1.0)
                angle = 2 * np.arccos(w)
                if angle > hi + 1e-9:
                    raise ConfigError(f"{where}: ball joint {j.name!r} turned {angle:g} rad, "
                                      f"beyond its range {hi:g} rad in {self.source}")

    def joint_values(self, values: dict, qpos: np.ndarray, where: str) -> np.ndarray:
        """``qpos`` with the joints named in ``values`` set (a number for a hinge or slide, a
        quaternion wxyz for a ball, position and quaternion for a free joint); quaternions are
        normalised. An unknown joint or a value of the wrong size is refused, named."""
        from planner.errors import ConfigError

        qpos = np.array(qpos, dtype=float)
        known = {j.name: j for j in self.joints}
        for name, value in values.items():
            if name not in known:
                raise ConfigError(f"{where}.{name}: no joint {name!r} in {self.source} "
                                  f"(joints: {', '.join(known)})")
            j, (sq, _) = known[name], self.slices[name]
            v = np.atleast_1d(np.asarray(value, dtype=float))
            if v.size != sq.stop - sq.start:
                raise ConfigError(f"{where}.{name}: a {j.kind} joint takes "
                                  f"{sq.stop - sq.start} values, got {v.size}")
            if j.kind in ("ball", "free"):
                r = v[-4:]
                if np.linalg.norm(r) < 1e-9:
                    raise ConfigError(f"{where}.{name}: the quaternion is zero")
                v[-4:] = r / np.linalg.norm(r)
            qpos[sq] = v
        return qpos
