"""Read a kinematic tree's parameters from a compiled MJCF.

MuJoCo compiles the file (so defaults, ``fullinertia``, ``fromto`` and inertia from geoms are
resolved exactly as the twin sees them); only the compiled *parameters* are read. MuJoCo's
dynamics are never called here.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import mujoco
import numpy as np

from planner.errors import ModelError
from planner.lie import quat
from planner.multibody.tree import Body, Joint, Site, TreeSpec

KINDS = {
    int(mujoco.mjtJoint.mjJNT_HINGE): "hinge",
    int(mujoco.mjtJoint.mjJNT_SLIDE): "slide",
    int(mujoco.mjtJoint.mjJNT_BALL): "ball",
    int(mujoco.mjtJoint.mjJNT_FREE): "free",
}


def _name(m: mujoco.MjModel, obj: mujoco.mjtObj, i: int, fallback: str) -> str:
    return mujoco.mj_id2name(m, obj, i) or f"{fallback}{i}"


def compile_mjcf(path: str | Path) -> mujoco.MjModel:
    """Compile an MJCF file; a missing or malformed file is a one-line ``ModelError``."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: no such MJCF file")
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as e:
        raise ModelError(f"{path}: {e}") from None


def _reject_unsupported(m: mujoco.MjModel, source: str) -> None:
    """Content the planner's tree does not model, named by element."""
    unsupported = [
        (m.ntendon, mujoco.mjtObj.mjOBJ_TENDON, "tendon"),
        (m.neq, mujoco.mjtObj.mjOBJ_EQUALITY, "equality"),
        (m.nflex, mujoco.mjtObj.mjOBJ_FLEX, "flex"),
    ]
    for count, obj, tag in unsupported:
        if count:
            raise ModelError(f"{source}: unsupported element <{tag}> "
                             f"{_name(m, obj, 0, tag)!r} (the planner's tree has no {tag}s)")
    for b in range(1, m.nbody):
        if m.body_mocapid[b] >= 0:
            raise ModelError(f"{source}: unsupported mocap body "
                             f"{_name(m, mujoco.mjtObj.mjOBJ_BODY, b, 'body')!r}")
        if m.body_gravcomp[b]:
            raise ModelError(f"{source}: unsupported gravcomp on body "
                             f"{_name(m, mujoco.mjtObj.mjOBJ_BODY, b, 'body')!r}")
    for j in range(m.njnt):
        name = _name(m, mujoco.mjtObj.mjOBJ_JOINT, j, "joint")
        if int(m.jnt_type[j]) not in KINDS:
            raise ModelError(f"{source}: joint {name!r} has an unsupported type {m.jnt_type[j]}")
        ndof = {"free": 6, "ball": 3, "slide": 1, "hinge": 1}[KINDS[int(m.jnt_type[j])]]
        if any(m.dof_frictionloss[m.jnt_dofadr[j]:m.jnt_dofadr[j] + ndof]):
            raise ModelError(f"{source}: joint {name!r}: unsupported frictionloss")
        if m.jnt_stiffness[j] and KINDS[int(m.jnt_type[j])] in ("ball", "free"):
            kind = KINDS[int(m.jnt_type[j])]
            raise ModelError(f"{source}: joint {name!r}: stiffness on a {kind} joint is not "
                             "supported")
    if m.opt.density or m.opt.viscosity:
        raise ModelError(f"{source}: unsupported <option density/viscosity> (fluid forces)")


def tree_from_model(m: mujoco.MjModel, weld: Iterable[str] = (), source: str = "model") -> TreeSpec:
    """The ``TreeSpec`` of a compiled model; bodies named in ``weld`` lose their joints and stay
    fixed to their parents at the joints' reference values (``qpos0``: a welded free body stays
    where the model places it)."""
    _reject_unsupported(m, source)
    body_names = [_name(m, mujoco.mjtObj.mjOBJ_BODY, b, "body") for b in range(m.nbody)]
    weld = set(weld)
    missing = weld - set(body_names[1:])
    if missing:
        raise ModelError(f"{source}: cannot weld unknown body {sorted(missing)[0]!r}")
    bodies = []
    for b in range(1, m.nbody):
        joints = []
        if body_names[b] not in weld:
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                kind = KINDS[int(m.jnt_type[j])]
                d = m.jnt_dofadr[j]
                joints.append(Joint(
                    name=_name(m, mujoco.mjtObj.mjOBJ_JOINT, j, "joint"), kind=kind,
                    pos=m.jnt_pos[j].copy(), axis=m.jnt_axis[j].copy(),
                    ref=float(m.qpos0[m.jnt_qposadr[j]]) if kind in ("hinge", "slide") else 0.0,
                    damping=float(m.dof_damping[d]), armature=float(m.dof_armature[d]),
                    stiffness=float(m.jnt_stiffness[j]),
                    spring_ref=float(m.qpos_spring[m.jnt_qposadr[j]]),
                    range=tuple(m.jnt_range[j]) if m.jnt_limited[j] else None))
        R_i = quat.to_dcm(m.body_iquat[b])
        bodies.append(Body(
            name=body_names[b], parent=int(m.body_parentid[b]) - 1,
            pos=m.body_pos[b].copy(), quat=m.body_quat[b].copy(),
            mass=float(m.body_mass[b]), com=m.body_ipos[b].copy(),
            inertia=R_i @ np.diag(m.body_inertia[b]) @ R_i.T, joints=tuple(joints)))
    sites = tuple(Site(_name(m, mujoco.mjtObj.mjOBJ_SITE, s, "site"), int(m.site_bodyid[s]) - 1,
                       m.site_pos[s].copy(), m.site_quat[s].copy())
                  for s in range(m.nsite) if m.site_bodyid[s] > 0)
    return TreeSpec(bodies=tuple(bodies), sites=sites, gravity=m.opt.gravity.copy(),
                    name=Path(source).stem)
