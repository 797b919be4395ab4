"""A kinematic tree: bodies with inertia, joints that move them, and sites (named points).

Frames follow MuJoCo's compiled model, so parameters can be read from it unchanged: a body's
frame is placed in its parent's frame by ``pos``/``quat`` at the joints' reference values, and the
joints of a body act one after another, each in the frame left by the previous one:
g_parent_body = (pos, quat) · G₁(q₁) · … · G_k(q_k). A body with no joints is welded to its parent.

Joint coordinates (``rotation`` selects the form of ball/free orientations):

========  ==============================  =====================================================
kind      q                               v (and generalized force)
========  ==============================  =====================================================
hinge     angle (rad)                     angular rate about ``axis``
slide     displacement (m)                rate along ``axis``
ball      quaternion wxyz (4) | DCM (9)   angular velocity in the body frame ω_b
free      position (3) + orientation      linear velocity of the body origin in the world
                                          frame (3), then ω_b in the body frame (3)
========  ==============================  =====================================================

DCM coordinates are the 9 entries of R_parent_body row by row.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

JointKind = Literal["hinge", "slide", "ball", "free"]
Rotation = Literal["quat", "dcm"]
ROTATIONS: tuple[Rotation, ...] = ("quat", "dcm")
ROT_SIZE = {"quat": 4, "dcm": 9}


@dataclass(frozen=True)
class Joint:
    """One joint of a body. ``pos``/``axis`` are in the body frame; ``ref`` is the hinge or slide
    value at which the body sits at its ``pos``/``quat``. ``damping``, ``damping_poly`` and
    ``armature`` apply to each of the joint's degrees of freedom, the damping force being
    −(d v + Σ_k p_k v |v|^(k+1)); ``stiffness`` and ``stiffness_poly`` pull a hinge or slide
    towards ``spring_ref`` with −(k Δ + Σ_k s_k Δ^(k+2)), Δ = q − spring_ref (MuJoCo's
    polynomial damping and stiffness, as ``dof_dampingpoly`` and ``jnt_stiffnesspoly``)."""

    name: str
    kind: JointKind
    pos: np.ndarray = field(default_factory=lambda: np.zeros(3))
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    ref: float = 0.0
    damping: float = 0.0
    armature: float = 0.0
    stiffness: float = 0.0
    spring_ref: float = 0.0
    damping_poly: tuple[float, ...] = ()
    stiffness_poly: tuple[float, ...] = ()
    range: tuple[float, float] | None = None

    @property
    def nv(self) -> int:
        return {"hinge": 1, "slide": 1, "ball": 3, "free": 6}[self.kind]

    def nq(self, rotation: Rotation) -> int:
        return {"hinge": 1, "slide": 1, "ball": ROT_SIZE[rotation],
                "free": 3 + ROT_SIZE[rotation]}[self.kind]


@dataclass(frozen=True)
class Body:
    """A rigid body: ``parent`` indexes ``Tree.bodies`` (−1 is the world); ``com`` and
    ``inertia`` (about the centre of mass) are in the body frame."""

    name: str
    parent: int
    pos: np.ndarray
    quat: np.ndarray
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    joints: tuple[Joint, ...] = ()


@dataclass(frozen=True)
class Site:
    """A named frame fixed to a body, placed by ``pos``/``quat`` in the body frame."""

    name: str
    body: int
    pos: np.ndarray
    quat: np.ndarray


@dataclass(frozen=True)
class Tendon:
    """A fixed tendon: its length is L = offset + Σ coefs[i] q[joints[i]] over hinge and slide
    joints (MuJoCo's ``<fixed>``; ``offset`` collects the joints welded away, at their reference
    values). A spring pulls it into ``spring`` = (lo, hi) with force −stiffness · (the distance
    outside that dead band), a damper adds −damping · L̇; the force acts on the joints as
    coefs · f. ``armature`` is the inertia of the tendon's length: it adds armature · c cᵀ to the
    mass matrix where the tree's mass matrix can be non-zero (as MuJoCo does: two joints on
    sibling branches get no coupling term)."""

    name: str
    joints: tuple[str, ...]
    coefs: tuple[float, ...]
    offset: float = 0.0
    stiffness: float = 0.0
    damping: float = 0.0
    spring: tuple[float, float] = (0.0, 0.0)
    armature: float = 0.0


@dataclass(frozen=True)
class TreeSpec:
    """Bodies in topological order (every parent before its children), sites, fixed tendons
    and gravity."""

    bodies: tuple[Body, ...]
    sites: tuple[Site, ...] = ()
    tendons: tuple[Tendon, ...] = ()
    gravity: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    name: str = "tree"

    def __post_init__(self):
        for i, b in enumerate(self.bodies):
            if not -1 <= b.parent < i:
                raise ValueError(f"body {b.name!r}: parent {b.parent} does not precede it")
            kinds = [j.kind for j in b.joints]
            if "free" in kinds and (len(kinds) > 1 or b.parent != -1):
                raise ValueError(f"body {b.name!r}: a free joint must be the only joint of a "
                                 "child of the world")

    @property
    def joints(self) -> tuple[Joint, ...]:
        return tuple(j for b in self.bodies for j in b.joints)

    @property
    def nv(self) -> int:
        return sum(j.nv for j in self.joints)

    def nq(self, rotation: Rotation) -> int:
        return sum(j.nq(rotation) for j in self.joints)

    def body_index(self, name: str) -> int:
        for i, b in enumerate(self.bodies):
            if b.name == name:
                return i
        raise KeyError(name)
