"""MuJoCo's conventions, translated here and nowhere else (docs/validation.md).

- Systems describe their twin by joint and actuator *names*; ``TwinMap`` resolves the names to
  ``qpos``/``qvel``/``ctrl`` addresses of one compiled model and moves values both ways.
- Quaternions are (w, x, y, z) in MuJoCo and in twinplan; Rerun and Foxglove want (x, y, z, w):
  ``xyzw``.
- ``xfrc_applied`` rows are (force, torque) in the world frame, applied at the body's centre of
  mass; ``cfrc_*``/``cvel`` are (rotation, translation): ``wrench_to_xfrc`` and
  ``motion_from_mujoco``.
- ``mj_contactForce`` returns the force in the contact frame, whose *rows* are the axes (normal
  first), acting on geom2 from geom1: ``contact_force_world``.
- Ball and free joints perturb on the manifold: ``perturb_quaternion``.
"""

from __future__ import annotations

from collections.abc import Mapping

import mujoco
import numpy as np

from planner.errors import ModelError

_QPOS_SIZE = {mujoco.mjtJoint.mjJNT_FREE: 7, mujoco.mjtJoint.mjJNT_BALL: 4,
              mujoco.mjtJoint.mjJNT_SLIDE: 1, mujoco.mjtJoint.mjJNT_HINGE: 1}
_QVEL_SIZE = {mujoco.mjtJoint.mjJNT_FREE: 6, mujoco.mjtJoint.mjJNT_BALL: 3,
              mujoco.mjtJoint.mjJNT_SLIDE: 1, mujoco.mjtJoint.mjJNT_HINGE: 1}


def xyzw(q_wxyz) -> np.ndarray:
    """(w, x, y, z) → (x, y, z, w), along the last axis."""
    q = np.asarray(q_wxyz, dtype=float)
    return q[..., [1, 2, 3, 0]]


def wrench_to_xfrc(force, torque) -> np.ndarray:
    """A world-frame wrench (F, M) at the centre of mass as an ``xfrc_applied`` row."""
    return np.concatenate([np.asarray(force, dtype=float), np.asarray(torque, dtype=float)])


def motion_from_mujoco(rot_lin) -> np.ndarray:
    """MuJoCo's (rotation, translation) 6-vectors as twinplan's (translation, rotation)."""
    v = np.asarray(rot_lin, dtype=float)
    return np.concatenate([v[..., 3:6], v[..., 0:3]], axis=-1)


def contact_force_world(m: mujoco.MjModel, d: mujoco.MjData, i: int) -> np.ndarray:
    """The force of contact ``i`` on its geom2, from geom1, in the world frame."""
    f = np.zeros(6)
    mujoco.mj_contactForce(m, d, i, f)
    return d.contact[i].frame.reshape(3, 3).T @ f[:3]


def perturb_quaternion(q_wxyz, rotvec) -> np.ndarray:
    """q ⊗ exp(δ) for a body-frame rotation vector δ: an error on the manifold."""
    q = np.array(q_wxyz, dtype=float)
    mujoco.mju_quatIntegrate(q, np.asarray(rotvec, dtype=float), 1.0)
    return q


class TwinMap:
    """Name → address maps of a compiled model for a system's joints and actuators."""

    def __init__(self, m: mujoco.MjModel, joints, actuators, bodies=()):
        self.m = m
        self.joints = {}
        for name in joints:
            j = self._id(mujoco.mjtObj.mjOBJ_JOINT, name, "joint")
            kind = mujoco.mjtJoint(m.jnt_type[j])
            self.joints[name] = (int(m.jnt_qposadr[j]), _QPOS_SIZE[kind],
                                 int(m.jnt_dofadr[j]), _QVEL_SIZE[kind], kind)
        self.actuators = {name: self._id(mujoco.mjtObj.mjOBJ_ACTUATOR, name, "actuator")
                          for name in actuators}
        self.bodies = {name: self._id(mujoco.mjtObj.mjOBJ_BODY, name, "body") for name in bodies}

    def _id(self, kind, name: str, what: str) -> int:
        i = mujoco.mj_name2id(self.m, kind, name)
        if i < 0:
            raise ModelError(f"the twin has no {what} named {name!r}")
        return i

    def set_state(self, d: mujoco.MjData, values: Mapping) -> None:
        """Write per-joint (qpos values, qvel values) into ``d``."""
        for name, (qpos, qvel) in values.items():
            qa, nq, va, nv, _ = self.joints[name]
            d.qpos[qa:qa + nq] = qpos
            d.qvel[va:va + nv] = qvel

    def state_values(self, qpos, qvel) -> dict:
        """Per-joint (qpos values, qvel values) read from arrays."""
        return {name: (qpos[qa:qa + nq], qvel[va:va + nv])
                for name, (qa, nq, va, nv, _) in self.joints.items()}

    def ctrl(self, values: Mapping) -> np.ndarray:
        """A full ``ctrl`` vector from per-actuator values (others zero)."""
        u = np.zeros(self.m.nu)
        for name, v in values.items():
            u[self.actuators[name]] = v
        return u

    def dof_indices(self, joints) -> list[int]:
        """The ``qvel`` indices of the named joints, in order."""
        out = []
        for name in joints:
            if name not in self.joints:
                j = self._id(mujoco.mjtObj.mjOBJ_JOINT, name, "joint")
                kind = mujoco.mjtJoint(self.m.jnt_type[j])
                va, nv = int(self.m.jnt_dofadr[j]), _QVEL_SIZE[kind]
            else:
                _, _, va, nv, _ = self.joints[name]
            out.extend(range(va, va + nv))
        return out
