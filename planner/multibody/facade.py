"""The stable public facade: a tree loaded from MJCF, evaluated in MuJoCo's own layouts.

``q``, ``v`` and ``tau`` are laid out as MuJoCo's ``qpos``, ``qvel`` and generalized forces of the
same model (quaternions wxyz; free-joint linear velocity in the world frame, angular velocity in
the body frame). Each method takes numpy arrays and returns numpy, or takes CasADi symbols and
returns expressions. Quaternions are taken as unit quaternions. This module is the one place
that converts MuJoCo's coordinates to a tree's internal ones (they differ only for ``dcm``).
"""

from __future__ import annotations

from collections.abc import Iterable
from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np

from planner.lie import quat, so3
from planner.lie.dual import is_symbolic, to_numpy
from planner.multibody.dynamics import Dynamics
from planner.multibody.mjcf import compile_mjcf, tree_from_model
from planner.multibody.tree import Rotation, TreeSpec


class Tree:
    """A kinematic tree with its dynamics; see the module docstring for the layouts."""

    def __init__(self, spec: TreeSpec, rotation: Rotation = "quat"):
        self.spec = spec
        self.rotation = rotation
        self.nq = spec.nq("quat")
        self.nv = spec.nv

    @cached_property
    def dynamics(self) -> Dynamics:
        """The symbolic dynamics in internal coordinates (orientations as ``self.rotation``)."""
        return Dynamics(self.spec, self.rotation)

    def to_internal(self, q):
        """MuJoCo ``qpos`` → internal coordinates (quaternion → DCM where ``rotation='dcm'``)."""
        if self.rotation == "quat":
            return q
        symbolic = is_symbolic(q)

        def cat(parts):
            if symbolic:
                return ca.vertcat(*parts)
            return np.concatenate([np.atleast_1d(p) for p in parts]) if parts else np.zeros(0)

        parts, i = [], 0
        for j in self.spec.joints:
            n = j.nq("quat")
            qj = q[i:i + n]
            if j.kind == "ball":
                qj = so3.to_vec(quat.to_dcm(qj))
            elif j.kind == "free":
                qj = cat([qj[0:3], so3.to_vec(quat.to_dcm(qj[3:7]))])
            parts.append(qj)
            i += n
        return cat(parts)

    def _call(self, f: ca.Function, *args):
        q = self.to_internal(args[0])
        args = (q, *args[1:])
        if is_symbolic(*args):
            return f(*args)
        return to_numpy(f(*[np.asarray(a, dtype=float) for a in args]))

    def mass_matrix(self, q):
        """M(q) (``mj_fullM``)."""
        return self._call(self.dynamics.mass_matrix, q)

    def bias_forces(self, q, v):
        """C(q, v) v + g(q) (``qfrc_bias``)."""
        return self._call(self.dynamics.bias_forces, q, v)

    def forward_dynamics(self, q, v, tau):
        """Accelerations under generalized forces ``tau`` and the passive forces (joint and
        actuator damping, joint springs, linear and polynomial): MuJoCo's ``qacc`` without
        contacts, joint limits, equality constraints and ``frictionloss``, which MuJoCo
        applies through its constraint solver (a model with them loads; the tree does not
        see them)."""
        return self._call(self.dynamics.forward_dynamics, q, v, tau)

    def inverse_dynamics(self, q, v, a):
        """Generalized forces that produce ``a`` (without passive forces)."""
        return self._call(self.dynamics.inverse_dynamics, q, v, a)


def load_mjcf(path: str | Path, weld: Iterable[str] = (), rotation: Rotation = "quat") -> Tree:
    """The tree of an MJCF file, with the bodies named in ``weld`` fixed to their parents."""
    m = compile_mjcf(path)
    return Tree(tree_from_model(m, weld, source=str(path)), rotation)
