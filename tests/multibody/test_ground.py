"""The points of a model that may touch the ground, against MuJoCo's own collision detection."""

from __future__ import annotations

import casadi as ca
import mujoco
import numpy as np
import pytest

from planner.errors import ModelError
from planner.multibody import ground
from planner.multibody.dynamics import Dynamics
from planner.multibody.mjcf import tree_from_model

# free bodies of every kind the filter treats differently: a sphere, a tilted capsule and a box
# that collide with the floor; a capsule whose contype matches nothing; a box on a body
# excluded from the floor's; a sphere of higher priority (its friction wins); a sphere of
# condim 1 (frictionless); and an explicit pair that brings back a geom the filter leaves out
BODIES = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1" friction="0.8"/>
    <body name="ball" pos="0 0 0.5"><freejoint/>
      <geom name="ball" type="sphere" size="0.1" friction="1.2"/></body>
    <body name="rod" pos="1 0 0.5" euler="0.3 0.4 0"><freejoint/>
      <geom name="rod" type="capsule" size="0.05 0.2"/></body>
    <body name="crate" pos="2 0 0.5" euler="0.2 -0.1 0.3"><freejoint/>
      <geom name="crate" type="box" size="0.1 0.15 0.05"/></body>
    <body name="ghost" pos="3 0 0.5"><freejoint/>
      <geom name="ghost" type="capsule" size="0.05 0.2" contype="2" conaffinity="2"/></body>
    <body name="hidden" pos="4 0 0.5"><freejoint/>
      <geom name="hidden" type="box" size="0.1 0.1 0.1"/></body>
    <body name="grippy" pos="5 0 0.5"><freejoint/>
      <geom name="grippy" type="sphere" size="0.1" friction="0.3" priority="1"/></body>
    <body name="slick" pos="6 0 0.5"><freejoint/>
      <geom name="slick" type="sphere" size="0.1" condim="1"/></body>
    <body name="paired" pos="7 0 0.5"><freejoint/>
      <geom name="paired" type="sphere" size="0.1" contype="0" conaffinity="0"/></body>
  </worldbody>
  <contact>
    <exclude body1="world" body2="hidden"/>
    <pair geom1="paired" geom2="floor" friction="0.4 0.4 0.005 0.0001 0.0001"/>
  </contact>
</mujoco>
"""


def _sunk(m: mujoco.MjModel, depth: float) -> mujoco.MjData:
    """Every free body lowered until its lowest point is ``depth`` below the floor."""
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    for b in range(1, m.nbody):
        g = int(m.body_geomadr[b])
        lowest = ground._geom_points(m, g, "test")
        R = d.xmat[b].reshape(3, 3)
        bottom = min((d.xpos[b] + R @ p)[2] for p in lowest[0]) - lowest[1]
        d.qpos[m.jnt_qposadr[m.body_jntadr[b]] + 2] -= bottom + depth
    mujoco.mj_forward(m, d)
    return d


def _mujoco_contacts(m, d) -> dict[str, list]:
    out: dict[str, list] = {}
    floor = m.geom("floor").id
    for i in range(d.ncon):
        c = d.contact[i]
        other = c.geom2 if c.geom1 == floor else c.geom1
        out.setdefault(m.geom(other).name, []).append(c)
    return out


def at_mujocos_state(dyn, expr, d):
    """``expr`` of (q, v) at MuJoCo's state (the tree's coordinates are MuJoCo's here)."""
    return ca.Function("f", [dyn.q, dyn.v], [expr])(d.qpos, d.qvel)


def test_the_geoms_that_may_touch_the_ground_are_those_mujoco_collides_with_it():
    m = mujoco.MjModel.from_xml_string(BODIES)
    d = _sunk(m, 0.01)
    touching = _mujoco_contacts(m, d)
    planned = {m.geom(g).name: f for g, _, f in ground.candidate_pairs(m)}
    assert set(planned) == set(touching) == {"ball", "rod", "crate", "grippy", "slick", "paired"}
    for name, contacts in touching.items():
        mu = contacts[0].friction[0] if contacts[0].dim > 1 else 0.0
        assert planned[name] == pytest.approx(mu, abs=1e-12), name


def test_each_geoms_deepest_point_is_as_deep_as_mujocos_deepest_contact():
    m = mujoco.MjModel.from_xml_string(BODIES)
    for depth in (0.004, 0.02):
        d = _sunk(m, depth)
        dyn = Dynamics(tree_from_model(m))
        gaps: dict[str, list] = {}
        for p in ground.ground_points(m):
            gap, _, _ = ground.point_kinematics(dyn, p)
            value = float(at_mujocos_state(dyn, gap, d))
            gaps.setdefault(p.geom, []).append(value)
        for name, contacts in _mujoco_contacts(m, d).items():
            assert min(gaps[name]) == pytest.approx(min(c.dist for c in contacts), abs=1e-9)
            assert min(gaps[name]) == pytest.approx(-depth, abs=1e-9)


def test_the_contacts_velocity_is_that_of_its_material_point_by_mujocos_jacobian():
    m = mujoco.MjModel.from_xml_string(BODIES)
    d = _sunk(m, 0.0)
    rng = np.random.default_rng(3)
    d.qvel[:] = rng.normal(size=m.nv)
    mujoco.mj_forward(m, d)
    dyn = Dynamics(tree_from_model(m))
    for p in ground.ground_points(m):
        _, vel, J = ground.point_kinematics(dyn, p)
        b = m.body(p.body).id
        R = d.xmat[b].reshape(3, 3)
        bottom = d.xpos[b] + R @ p.local - p.radius * p.normal
        jacp = np.zeros((3, m.nv))
        mujoco.mj_jac(m, d, jacp, None, bottom, b)
        np.testing.assert_allclose(np.asarray(at_mujocos_state(dyn, vel, d)).ravel(),
                                   jacp @ d.qvel, atol=1e-12)
        np.testing.assert_allclose(np.asarray(at_mujocos_state(dyn, J, d)), jacp, atol=1e-12)


def test_a_shape_the_planner_cannot_touch_down_with_is_refused_by_name():
    m = mujoco.MjModel.from_xml_string(BODIES.replace(
        '<geom name="ball" type="sphere" size="0.1"', '<geom name="ball" type="cylinder" '
        'size="0.1 0.1"'))
    with pytest.raises(ModelError, match=r"geom 'ball' .*CYLINDER"):
        ground.ground_points(m)


def test_contacts_disabled_leave_nothing_to_touch():
    m = mujoco.MjModel.from_xml_string(BODIES.replace(
        "<mujoco>", '<mujoco><option><flag contact="disable"/></option>'))
    assert ground.candidate_pairs(m) == []
