"""Where a model can touch the ground: the points of its geoms that may meet a plane fixed to
the world, read from the compiled model with MuJoCo's own rules.

A geom and a plane make a candidate pair as MuJoCo's collision filter makes one: the geom moves
(its body is not welded to the world) and the plane does not; their ``contype`` and
``conaffinity`` match (either way round); no ``<exclude>`` names their bodies; contacts are not
disabled. An explicit ``<pair>`` of a geom and a plane is a candidate whatever the filter says,
with its own friction. The friction of a filtered pair is MuJoCo's mix: the geom of higher
``priority`` gives it, at equal priority the larger of the two; a pair whose contact dimension
is 1 (``condim``, the larger of the two at equal priority) is frictionless.

Each candidate geom is a few points with a radius, the plane a unit normal n and an offset
(n · p = offset on it):

- a sphere: its centre, its radius;
- a capsule: the centres of its two end caps, its radius (a capsule's point nearest a plane
  lies on one of its caps, on both when it lies flat);
- a box: its eight corners, radius 0.

Other shapes (cylinders, ellipsoids, meshes, height fields) are refused with the geom named.
A point's gap is n · c(q) − offset − r; its contact is the material point at the bottom,
c − r n, whose velocity the friction law reads.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import mujoco
import numpy as np

from planner.errors import ModelError
from planner.multibody.dynamics import Dynamics
from planner.multibody.mjcf import element_name

PLANE = int(mujoco.mjtGeom.mjGEOM_PLANE)
SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
BOX = int(mujoco.mjtGeom.mjGEOM_BOX)
CONTACT_OFF = int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)


@dataclass(frozen=True)
class GroundPoint:
    """One point of a geom that may touch a plane: ``local`` (the sphere's centre) in the frame
    of ``body``, its ``radius``, the plane's world normal and offset, the pair's friction."""

    name: str
    geom: str
    plane: str
    body: str
    local: np.ndarray
    radius: float
    normal: np.ndarray
    offset: float
    friction: float


def _geom_name(m: mujoco.MjModel, g: int) -> str:
    return element_name(m, mujoco.mjtObj.mjOBJ_GEOM, g, "geom")


def _friction(m: mujoco.MjModel, a: int, b: int) -> float:
    """The friction coefficient MuJoCo gives a filtered contact of geoms a and b."""
    pa, pb = int(m.geom_priority[a]), int(m.geom_priority[b])
    if pa != pb:
        winner = a if pa > pb else b
        return 0.0 if m.geom_condim[winner] == 1 else float(m.geom_friction[winner][0])
    if max(m.geom_condim[a], m.geom_condim[b]) == 1:
        return 0.0
    return float(max(m.geom_friction[a][0], m.geom_friction[b][0]))


def _excluded(m: mujoco.MjModel) -> set[tuple[int, int]]:
    out = set()
    for s in np.asarray(m.exclude_signature).ravel():
        b1, b2 = int(s) >> 16, int(s) & 0xFFFF
        out |= {(b1, b2), (b2, b1)}
    return out


def candidate_pairs(m: mujoco.MjModel) -> list[tuple[int, int, float]]:
    """(geom, plane, friction) of every pair of a moving geom and a world-fixed plane that
    MuJoCo checks for contact."""
    if m.opt.disableflags & CONTACT_OFF:
        return []
    weld = m.body_weldid[m.geom_bodyid]
    planes = [p for p in range(m.ngeom) if m.geom_type[p] == PLANE and weld[p] == 0]
    out: dict[tuple[int, int], float] = {}
    excluded = _excluded(m)
    for p in planes:
        for g in range(m.ngeom):
            if g == p or weld[g] == 0 or m.geom_type[g] == PLANE:
                continue
            if (m.geom_bodyid[g], m.geom_bodyid[p]) in excluded:
                continue
            if (m.geom_contype[g] & m.geom_conaffinity[p]) or \
                    (m.geom_contype[p] & m.geom_conaffinity[g]):
                out[(g, p)] = _friction(m, g, p)
    for k in range(m.npair):
        a, b = int(m.pair_geom1[k]), int(m.pair_geom2[k])
        g, p = (a, b) if m.geom_type[b] == PLANE else (b, a)
        if m.geom_type[p] == PLANE and weld[p] == 0 and weld[g] != 0:
            out[(g, p)] = 0.0 if m.pair_dim[k] == 1 else float(m.pair_friction[k][0])
    return [(g, p, f) for (g, p), f in out.items()]


def _geom_points(m: mujoco.MjModel, g: int, source: str) -> tuple[list[np.ndarray], float]:
    """A geom's points in its body's frame, and their radius."""
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, m.geom_quat[g])
    R, c, size = R.reshape(3, 3), m.geom_pos[g], m.geom_size[g]
    kind = int(m.geom_type[g])
    if kind == SPHERE:
        return [c.copy()], float(size[0])
    if kind == CAPSULE:
        half = R[:, 2] * size[1]
        return [c + half, c - half], float(size[0])
    if kind == BOX:
        return [c + R @ (np.array(s) * size[:3]) for s in np.ndindex(2, 2, 2)
                for s in [2 * np.array(s) - 1]], 0.0
    raise ModelError(f"{source}: geom {_geom_name(m, g)!r} ({mujoco.mjtGeom(kind).name}) can "
                     "touch the ground; contact-implicit planning takes spheres, capsules and "
                     "boxes")


def ground_points(m: mujoco.MjModel, source: str = "model") -> tuple[GroundPoint, ...]:
    """Every point of the model that may touch a world-fixed plane (``candidate_pairs``)."""
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    out = []
    for g, p, friction in candidate_pairs(m):
        points, radius = _geom_points(m, g, source)
        normal = d.geom_xmat[p].reshape(3, 3)[:, 2].copy()
        name = _geom_name(m, g)
        for i, c in enumerate(points):
            out.append(GroundPoint(
                name=name if len(points) == 1 else f"{name}[{i}]", geom=name,
                plane=_geom_name(m, p),
                body=element_name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g]), "body"),
                local=c, radius=radius, normal=normal, offset=float(normal @ d.geom_xpos[p]),
                friction=friction))
    return tuple(out)


def point_kinematics(dyn: Dynamics, point: GroundPoint):
    """(q, v) → (gap, velocity of the contact's material point (world), J (3 × nv) with that
    velocity = J v)."""
    fn = dyn.body_point(point.body)
    q, v = dyn.q, dyn.v
    n = ca.DM(point.normal)
    centre = fn(q, v, ca.DM(point.local))[0]
    # the material point at the bottom, in body coordinates at this configuration
    origin = fn(q, v, ca.DM.zeros(3))[0]
    axes = ca.horzcat(*[fn(q, v, ca.DM(e))[0] - origin for e in np.eye(3)])  # R_world_body
    bottom = ca.DM(point.local) - point.radius * axes.T @ n
    _, vel, J = fn(q, v, bottom)
    gap = ca.dot(n, centre) - point.offset - point.radius
    return gap, vel, J


def tangents(dyn: Dynamics, points: tuple[GroundPoint, ...], q0: np.ndarray,
             rng: np.random.Generator, samples: int = 4) -> np.ndarray:
    """Orthonormal directions (rows) in the ground plane along which the points can move: one
    for a model that moves in a vertical plane, two for one that moves in 3-D, none for one
    whose points only move along the normal. Read from the points' velocity Jacobians,
    projected on the plane, at ``samples`` random configurations about ``q0``."""
    if not points:
        return np.zeros((0, 3))
    n = points[0].normal
    P = np.eye(3) - np.outer(n, n)
    rows = []
    for point in points:
        _, _, J = point_kinematics(dyn, point)
        fn = ca.Function("J", [dyn.q], [J])
        for _ in range(samples):
            q = q0 + rng.normal(scale=0.3, size=dyn.nq)
            rows.append(P @ np.asarray(fn(q)))
    _, s, vt = np.linalg.svd(np.hstack(rows).T, full_matrices=False)
    rank = int(np.sum(s > 1e-9 * max(s.max(initial=0.0), 1e-300)))
    return vt[:rank]
