"""Every registered system's twin compiles, steps under random controls without a MuJoCo
warning, and documents its numbers."""

import mujoco
import numpy as np
import pytest

from planner import systems

REGISTRY = systems.load_all()


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_twin_steps_under_random_controls_without_warnings(name):
    m = mujoco.MjModel.from_xml_path(str(REGISTRY[name].mjcf))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    for _ in range(20):
        d.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(m, d, nstep=100)
    assert [w.number for w in d.warning] == [0] * len(d.warning)
    assert np.all(np.isfinite(d.qpos)) and d.time == pytest.approx(2000 * m.opt.timestep)


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_twin_folder_has_its_readme(name):
    readme = REGISTRY[name].mjcf.parent / "README.md"
    assert readme.is_file() and "| quantity |" in readme.read_text()


def _contact_between(m: mujoco.MjModel, moving: int, ground: int) -> mujoco.MjContact:
    """The contact MuJoCo makes between copies of a twin's sphere ``moving`` resting 0.1 mm
    deep on its world geom ``ground`` (a plane or a box), each with all of its own contact
    parameters."""
    spec = mujoco.MjSpec()
    top = 0.0 if m.geom_type[ground] == mujoco.mjtGeom.mjGEOM_PLANE else m.geom_size[ground][2]
    ball = spec.worldbody.add_body(pos=[0, 0, top + m.geom_size[moving][0] - 1e-4])
    ball.add_freejoint()
    for g, parent in ((ground, spec.worldbody), (moving, ball)):
        parent.add_geom(type=m.geom_type[g], size=m.geom_size[g], friction=m.geom_friction[g],
                        solref=m.geom_solref[g], solimp=m.geom_solimp[g],
                        priority=int(m.geom_priority[g]), condim=int(m.geom_condim[g]),
                        contype=int(m.geom_contype[g]), conaffinity=int(m.geom_conaffinity[g]),
                        mass=1.0 if g == moving else 0.0)
    mc = spec.compile()
    d = mujoco.MjData(mc)
    mujoco.mj_forward(mc, d)
    assert d.ncon == 1
    return d.contact[0]


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_a_twins_contacts_take_the_parameters_its_contact_geoms_declare(name):
    """MuJoCo averages solref and solimp of two touching geoms of equal priority and takes the
    larger friction: a foot's stiff, critically damped contact on terrain of default
    parameters was in effect a soft one (compass gait: 10.5 ms instead of 1 ms) and the
    hopper's μ = 0.45 was 1. Each sphere of a moving body that collides is given priority, so
    the contact it makes with any world geom (the stepping stones included) is its own."""
    from validate import terrain

    system = REGISTRY[name]
    spec = mujoco.MjSpec.from_file(str(system.mjcf))
    gait = system.twin("quat").gait if system.twin else None
    if gait is not None and gait.stones is not None:
        terrain.stepping_stones(spec, 0.05, 0.4, 1, gait.stones)
    m = spec.compile()
    colliding = [g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]]
    moving = [g for g in colliding if m.geom_bodyid[g] != 0]
    ground = [g for g in colliding if m.geom_bodyid[g] == 0]
    pairs = [(a, b) for a in moving for b in ground
             if m.geom_contype[a] & m.geom_conaffinity[b] or m.geom_contype[b]
             & m.geom_conaffinity[a]]
    assert pairs
    for a, b in pairs:
        assert m.geom_type[a] == mujoco.mjtGeom.mjGEOM_SPHERE
        c = _contact_between(m, a, b)
        np.testing.assert_allclose(c.solref, m.geom_solref[a], err_msg=m.geom(a).name)
        np.testing.assert_allclose(c.solimp, m.geom_solimp[a], err_msg=m.geom(a).name)
        np.testing.assert_allclose(c.friction[:2], m.geom_friction[a][[0, 0]])
        assert c.dim == m.geom_condim[a]
