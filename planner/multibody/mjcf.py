"""Read a kinematic tree's parameters from a compiled MJCF.

MuJoCo compiles the file (so defaults, ``fullinertia``, ``fromto`` and inertia from geoms are
resolved exactly as the twin sees them); only the compiled *parameters* are read. MuJoCo's
dynamics are never called here.

The tree's dynamics are MuJoCo's *constraint-free* dynamics: M(q) (with joint and actuator
armature), the bias forces and the passive forces of joints (linear and polynomial damping and
stiffness, actuator damping), under the model's gravity and its gravity, spring and damper
flags. What MuJoCo applies through its constraint solver — contacts, joint limits, equality
constraints and ``frictionloss`` — is not part of them, so a model with frictionloss or a
mocap body loads (the twin still applies them). Everything else that would change M, the bias
or the passive forces is refused with the element named. ``FIELDS`` says, for every field of
``MjModel``, which of these it is; a test checks the table against MuJoCo itself.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import mujoco
import numpy as np

from planner.errors import ModelError
from planner.lie import quat
from planner.multibody.tree import Body, Joint, Site, Tendon, TreeSpec

KINDS = {
    int(mujoco.mjtJoint.mjJNT_HINGE): "hinge",
    int(mujoco.mjtJoint.mjJNT_SLIDE): "slide",
    int(mujoco.mjtJoint.mjJNT_BALL): "ball",
    int(mujoco.mjtJoint.mjJNT_FREE): "free",
}

# Every field of MjModel, by exact name or by prefix (the longest match wins), under its role.
# Actuators' forces are actuation, but their armature, damping and transmission are read;
# fixed tendons are read (springs, dampers, armature); spatial tendons, equality constraints,
# flexes and plugins are refused when present or moving.
FIELDS_BY_ROLE: dict[str, tuple[str, ...]] = {
    # the tree reads it (or its effect: flags, sizes, addresses)
    "read": (
        "actuator_armature", "actuator_damping", "actuator_dampingpoly", "actuator_gear",
        "actuator_trnid", "actuator_trntype", "body_dofadr", "body_dofnum", "body_inertia",
        "body_ipos", "body_iquat", "body_jntadr", "body_jntnum", "body_mass", "body_mocapid",
        "body_parentid", "body_pos", "body_quat", "dof_armature", "dof_damping", "dof_dampingpoly",
        "jnt_axis", "jnt_bodyid", "jnt_dofadr", "jnt_limited", "jnt_pos", "jnt_qposadr",
        "jnt_range", "jnt_stiffness", "jnt_stiffnesspoly", "jnt_type", "nbody", "njnt", "nmocap",
        "nq", "nsite", "ntendon", "nu", "nv", "nwrap", "opt", "qpos0", "qpos_spring",
        "site_bodyid", "site_pos", "site_quat", "tendon_adr", "tendon_armature",
        "tendon_damping", "tendon_lengthspring", "tendon_num", "tendon_stiffness", "wrap_"
    ),
    # a non-default value is refused, naming the element
    "refused": (
        "body_gravcomp", "body_plugin", "eq_", "flex", "flg_gravcomp", "jnt_actgravcomp",
        "jnt_springyield", "neq", "nflex", "ngravcomp", "nplastic", "nplugin", "npluginattr",
        "npluginstate", "plugin", "tendon_dampingpoly", "tendon_springyield",
        "tendon_stiffnesspoly"
    ),
    # enters only the constraint solver, contacts or collision
    "constraint": (
        "body_conaffinity", "body_contype", "body_margin", "bvh_", "dof_frictionloss",
        "dof_solimp", "dof_solref", "efm0_", "efmC_", "exclude_", "flg_adhesion", "flg_surfacevel",
        "geom_", "hfield_", "jnt_margin", "jnt_solimp", "jnt_solref", "mesh_", "nbvh",
        "nbvhdynamic", "nbvhstatic", "nconmax", "nefm0L", "nefm0dof", "nefmCvert", "nemax",
        "nexclude", "ngeom", "nhfield", "nhfielddata", "njmax", "nmesh", "nmeshdegmax",
        "nmeshface", "nmeshgraph", "nmeshnormal", "nmeshpoly", "nmeshpolymap", "nmeshpolyvert",
        "nmeshtexcoord", "nmeshvert", "noct", "npair", "npolygonmax", "oct_", "pair_",
        "tendon_frictionloss", "tendon_limited", "tendon_margin", "tendon_range", "tendon_solimp",
        "tendon_solref",
        # capstan friction of tendons' frictional bends (MuJoCo 4.2)
        "cap_", "ncap", "tendon_capadr", "tendon_capnum", "tendon_slipadr", "tendon_tensionref"
    ),
    # actuator forces (the tree's generalized forces are inputs) and their dynamics
    "actuation": (
        "actuator_", "jnt_actfrclimited", "jnt_actfrcrange", "na", "nactuator", "nhistory", "nout",
        "tendon_actfrc", "tendon_actuatorid"
    ),
    # computed by the compiler from fields that are read
    "derived": (
        "B_", "D_", "M_", "body_invweight0", "body_rootid", "body_sameframe", "body_simple",
        "body_subtreemass", "body_treeid", "body_weldid", "dof_M0", "dof_Madr", "dof_bodyid",
        "dof_invweight0", "dof_jntid", "dof_length", "dof_parentid", "dof_simplenum", "dof_treeid",
        "jnt_actuatorid", "jnt_plasticadr", "mapD2M", "mapM2D", "mapM2M", "nB", "nC", "nD", "nJfe",
        "nJmom", "nJten", "nM", "ntree", "ten_J_", "tendon_invweight0", "tendon_length0",
        "tendon_plasticadr", "tendon_treeid", "tendon_treenum", "tendon_type", "tree_"
    ),
    # drawing, names, sensors, keyframes, sizes of things the tree does not have
    "other": (
        "bind", "body_bvhadr", "body_bvhnum", "body_geomadr", "body_geomnum", "body_user", "cam_",
        "jnt_group", "jnt_user", "key_", "light_", "mat_", "name_", "names", "names_map", "narena",
        "nbuffer", "ncam", "nkey", "nlight", "nmat", "nnames", "nnames_map", "nnumeric",
        "nnumericdata", "npaths", "nsensor", "nsensordata", "nskin", "nskinbone", "nskinbonevert",
        "nskinface", "nskintexvert", "nskinvert", "ntex", "ntexdata", "ntext", "ntextdata",
        "ntuple", "ntupledata", "numeric_", "nuser", "nuserdata", "paths", "sensor_", "signature",
        "site_", "skin_", "stat", "tendon_group", "tendon_matid", "tendon_rgba", "tendon_user",
        "tendon_width", "tex_", "text_", "tuple_", "vis"
    ),
}
FIELDS: dict[str, str] = {f: role for role, names in FIELDS_BY_ROLE.items() for f in names}

ROLES = ("read", "refused", "constraint", "actuation", "derived", "other")


def role(field: str) -> str | None:
    """The role of an ``MjModel`` field in ``FIELDS`` (exact name, else longest prefix)."""
    if field in FIELDS:
        return FIELDS[field]
    prefixes = [p for p in FIELDS if field.startswith(p)]
    return FIELDS[max(prefixes, key=len)] if prefixes else None


def _name(m: mujoco.MjModel, obj: mujoco.mjtObj, i: int, fallback: str) -> str:
    return mujoco.mj_id2name(m, obj, i) or f"{fallback}{i}"


element_name = _name  # an element's name (``named`` gave every element of a kind one)

# the elements a plan, its twin and its messages name, by the kind's word in generated names
NAMED = {"bodies": "body", "joints": "joint", "actuators": "actuator", "sites": "site",
         "geoms": "geom", "tendons": "tendon", "keys": "key", "equalities": "equality"}


def named(spec: mujoco.MjSpec) -> mujoco.MjSpec:
    """``spec`` with a name for every element of the kinds in ``NAMED`` that has none: the
    kind and its index among that kind (``actuator0``, ``body4``), an underscore added while a
    named element holds it. The planner and the twin both name a file's elements so, before
    any edit, so that a plan's names are found in its twin (Gymnasium's models leave most
    actuators and many bodies unnamed)."""
    for kinds, word in NAMED.items():
        elements = list(getattr(spec, kinds))
        taken = {e.name for e in elements if e.name}
        for i, e in enumerate(elements):
            if not e.name:
                name = f"{word}{i}"
                while name in taken:
                    name += "_"
                e.name = name
                taken.add(name)
    return spec


def compile_mjcf(path: str | Path) -> mujoco.MjModel:
    """Compile an MJCF file, its unnamed elements ``named``; a missing or malformed file is a
    one-line ``ModelError``."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: no such MJCF file")
    try:
        return named(mujoco.MjSpec.from_file(str(path))).compile()
    except (ValueError, mujoco.FatalError) as e:
        raise ModelError(f"{path}: {' '.join(str(e).split())}") from None


def _listed(names: list[str], shown: int = 5) -> str:
    """``'a', 'b'`` or ``'a', 'b', 'c', 'd', 'e' and 39 more``."""
    head = ", ".join(repr(n) for n in names[:shown])
    return head + (f" and {len(names) - shown} more" if len(names) > shown else "")


def _moving_bodies(m: mujoco.MjModel, welded: set[int]) -> np.ndarray:
    """Whether each body moves: it or an ancestor has a joint that is not welded away."""
    moves = np.zeros(m.nbody, dtype=bool)
    for b in range(1, m.nbody):
        own = m.body_jntnum[b] > 0 and b not in welded
        moves[b] = own or moves[m.body_parentid[b]]
    return moves


def _tendon_moves(m: mujoco.MjModel, t: int, welded_joints: set[int], moves) -> bool:
    """Whether a tendon's length can change: a joint it couples is not welded, or a site or
    geom it passes through is on a moving body."""
    for w in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t]):
        kind, obj = int(m.wrap_type[w]), int(m.wrap_objid[w])
        if kind == mujoco.mjtWrap.mjWRAP_JOINT and obj not in welded_joints:
            return True
        if kind == mujoco.mjtWrap.mjWRAP_SITE and moves[m.site_bodyid[obj]]:
            return True
        if kind in (mujoco.mjtWrap.mjWRAP_SPHERE, mujoco.mjtWrap.mjWRAP_CYLINDER) and \
                moves[m.geom_bodyid[obj]]:
            return True
    return False


def _fixed(m: mujoco.MjModel, t: int) -> bool:
    """Whether a tendon is fixed: every wrap a hinge or slide joint."""
    return all(int(m.wrap_type[w]) == mujoco.mjtWrap.mjWRAP_JOINT and
               KINDS.get(int(m.jnt_type[m.wrap_objid[w]])) in ("hinge", "slide")
               for w in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t]))


def _tendons(m: mujoco.MjModel, welded_joints: set[int], springs: bool,
             dampers: bool) -> tuple[Tendon, ...]:
    """The moving fixed tendons, their welded joints folded into the length's offset."""
    out = []
    for t in range(m.ntendon):
        if not _fixed(m, t):
            continue  # a spatial tendon that does not move (refused otherwise)
        joints, coefs, offset = [], [], 0.0
        for w in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t]):
            j, c = int(m.wrap_objid[w]), float(m.wrap_prm[w])
            if j in welded_joints:
                offset += c * float(m.qpos0[m.jnt_qposadr[j]])
            else:
                joints.append(_name(m, mujoco.mjtObj.mjOBJ_JOINT, j, "joint"))
                coefs.append(c)
        if joints:
            out.append(Tendon(
                _name(m, mujoco.mjtObj.mjOBJ_TENDON, t, "tendon"), tuple(joints), tuple(coefs),
                offset, float(m.tendon_stiffness[t]) if springs else 0.0,
                float(m.tendon_damping[t]) if dampers else 0.0,
                (float(m.tendon_lengthspring[t, 0]), float(m.tendon_lengthspring[t, 1])),
                float(m.tendon_armature[t])))
    return tuple(out)


def _refusals(m: mujoco.MjModel, welded: set[int]) -> list[str]:
    """Every reason the tree cannot represent the model, each naming its elements."""
    obj = mujoco.mjtObj
    out = []
    welded_joints = {j for b in welded for j in range(m.body_jntadr[b],
                                                      m.body_jntadr[b] + m.body_jntnum[b])}
    moves = _moving_bodies(m, welded)
    moving = [t for t in range(m.ntendon) if _tendon_moves(m, t, welded_joints, moves)]
    spatial = [_name(m, obj.mjOBJ_TENDON, t, "tendon") for t in moving
               if not _fixed(m, t)]
    if spatial:
        out.append(f"spatial tendons {_listed(spatial)} (the tree reads fixed tendons only)")
    nonlinear = [_name(m, obj.mjOBJ_TENDON, t, "tendon") for t in moving
                 if np.any(m.tendon_stiffnesspoly[t]) or np.any(m.tendon_dampingpoly[t])
                 or m.tendon_springyield[t]]
    if nonlinear:
        out.append(f"polynomial or yielding springs and dampers on tendons "
                   f"{_listed(nonlinear)}")
    if m.neq:
        names = [_name(m, obj.mjOBJ_EQUALITY, i, "equality") for i in range(m.neq)]
        out.append(f"equality constraints {_listed(names)} (the tree has no equality "
                   "constraints)")
    if m.nflex:
        flexes = [_name(m, obj.mjOBJ_FLEX, i, "flex") for i in range(m.nflex)]
        out.append(f"flexes {_listed(flexes)}")
    if m.nplugin:
        out.append(f"{m.nplugin} plugin instance(s) (a plugin may add forces)")
    gravcomp = [_name(m, obj.mjOBJ_BODY, b, "body") for b in range(1, m.nbody)
                if m.body_gravcomp[b]]
    if gravcomp:
        out.append(f"gravcomp on bodies {_listed(gravcomp)}")
    joints = [j for j in range(m.njnt) if j not in welded_joints]
    jname = {j: _name(m, obj.mjOBJ_JOINT, j, "joint") for j in range(m.njnt)}
    bad_type = [jname[j] for j in joints if int(m.jnt_type[j]) not in KINDS]
    if bad_type:
        out.append(f"joints {_listed(bad_type)} of an unsupported type")
    rotational = [j for j in joints if KINDS.get(int(m.jnt_type[j])) in ("ball", "free")]
    springy = [jname[j] for j in rotational
               if m.jnt_stiffness[j] or np.any(m.jnt_stiffnesspoly[j])]
    if springy:
        out.append(f"stiffness on the ball or free joints {_listed(springy)}")
    plastic = [jname[j] for j in joints if m.jnt_springyield[j]]
    if plastic:
        out.append(f"springyield (a plastic spring) on joints {_listed(plastic)}")
    passive_act = [a for a in range(m.nu) if m.actuator_armature[a] or m.actuator_damping[a]
                   or np.any(m.actuator_dampingpoly[a])]
    off_joint = [_name(m, obj.mjOBJ_ACTUATOR, a, "actuator") for a in passive_act
                 if m.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT
                 or KINDS.get(int(m.jnt_type[m.actuator_trnid[a, 0]])) not in ("hinge", "slide")]
    if off_joint:
        out.append(f"armature or damping on actuators {_listed(off_joint)} that do not drive "
                   "a hinge or slide joint directly")
    if m.opt.density or m.opt.viscosity:
        out.append("<option density/viscosity> (fluid forces)")
    if m.opt.integrator == mujoco.mjtIntegrator.mjINT_DISCRETE:
        out.append("<option integrator='discrete'> (its qacc is a step's velocity change, "
                   "not the acceleration of the continuous dynamics)")
    return out


def _flag(m: mujoco.MjModel, bit) -> bool:
    """Whether a disable flag is set."""
    return bool(m.opt.disableflags & bit)


def tree_from_model(m: mujoco.MjModel, weld: Iterable[str] = (), source: str = "model") -> TreeSpec:
    """The ``TreeSpec`` of a compiled model; bodies named in ``weld`` lose their joints and stay
    fixed to their parents at the joints' reference values (``qpos0``: a welded free body stays
    where the model places it). A model with content the tree cannot represent is refused with
    every reason, each naming its elements."""
    body_names = [_name(m, mujoco.mjtObj.mjOBJ_BODY, b, "body") for b in range(m.nbody)]
    weld = set(weld)
    missing = weld - set(body_names[1:])
    if missing:
        raise ModelError(f"{source}: cannot weld unknown body {sorted(missing)[0]!r}")
    welded = {b for b in range(1, m.nbody) if body_names[b] in weld}
    refusals = _refusals(m, welded)
    if refusals:
        raise ModelError(f"{source}: unsupported: " + "; ".join(refusals))
    dsbl = mujoco.mjtDisableBit
    springs = not _flag(m, dsbl.mjDSBL_SPRING)
    dampers = not _flag(m, dsbl.mjDSBL_DAMPER)
    extra_armature, extra_damping = np.zeros(m.nv), np.zeros(m.nv)
    extra_poly = np.zeros_like(m.dof_dampingpoly)
    for a in range(m.nu):  # an actuator's reflected inertia and damping, through its gear
        if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
            d = m.jnt_dofadr[m.actuator_trnid[a, 0]]
            g2 = float(m.actuator_gear[a, 0]) ** 2
            extra_armature[d] += g2 * m.actuator_armature[a]
            extra_damping[d] += g2 * m.actuator_damping[a]
            extra_poly[d] += g2 * m.actuator_dampingpoly[a]
    bodies = []
    for b in range(1, m.nbody):
        joints = []
        if b not in welded:
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                kind = KINDS[int(m.jnt_type[j])]
                d = m.jnt_dofadr[j]
                joints.append(Joint(
                    name=_name(m, mujoco.mjtObj.mjOBJ_JOINT, j, "joint"), kind=kind,
                    pos=m.jnt_pos[j].copy(), axis=m.jnt_axis[j].copy(),
                    ref=float(m.qpos0[m.jnt_qposadr[j]]) if kind in ("hinge", "slide") else 0.0,
                    damping=float(m.dof_damping[d] + extra_damping[d]) if dampers else 0.0,
                    damping_poly=tuple(float(c) for c in m.dof_dampingpoly[d] + extra_poly[d])
                    if dampers else (),
                    armature=float(m.dof_armature[d] + extra_armature[d]),
                    stiffness=float(m.jnt_stiffness[j]) if springs else 0.0,
                    stiffness_poly=tuple(float(c) for c in m.jnt_stiffnesspoly[j])
                    if springs else (),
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
    gravity = np.zeros(3) if _flag(m, mujoco.mjtDisableBit.mjDSBL_GRAVITY) else \
        m.opt.gravity.copy()
    welded_joints = {j for b in welded for j in range(m.body_jntadr[b],
                                                      m.body_jntadr[b] + m.body_jntnum[b])}
    return TreeSpec(bodies=tuple(bodies), sites=sites,
                    tendons=_tendons(m, welded_joints, springs, dampers), gravity=gravity,
                    name=Path(source).stem)
