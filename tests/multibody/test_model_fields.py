"""Every field of MjModel is read or refused by the tree, or shown to leave MuJoCo's
constraint-free dynamics alone — so a new field of a MuJoCo release cannot be silently ignored.

The walk: each numeric field of a model that holds nearly everything (``every_field.xml``), and
each option and flag, is perturbed in the compiled model; then either ``tree_from_model``
refuses the model, or the tree's M, bias, passive forces and accelerations equal MuJoCo's on
random states. Fields whose role (``planner.multibody.mjcf.FIELDS``) says they do not enter those
dynamics must, perturbed, leave MuJoCo's own numbers unchanged.
"""

import copy

import mujoco
import numpy as np
import pytest

from planner.errors import ModelError
from planner.multibody import Tree, load_mjcf, tree_from_model
from planner.multibody.mjcf import FIELDS, ROLES, role
from tests.multibody.states import FIXTURES, random_state

EVERY = FIXTURES / "every_field.xml"
STATES = 5


def _base() -> mujoco.MjModel:
    """The model with MuJoCo's shortcuts for bodies whose inertia frame is their own frame
    off (a perturbed ``body_ipos`` breaks what they assume; the general path is the same
    dynamics)."""
    m = mujoco.MjModel.from_xml_path(str(EVERY))
    m.body_simple[:] = 0
    m.dof_simplenum[:] = 0
    m.body_sameframe[:] = 0
    return m


def _fields(m: mujoco.MjModel) -> list[str]:
    return [n for n in dir(m) if not n.startswith("_") and not callable(getattr(m, n))]


def _reference(m: mujoco.MjModel, states) -> list[tuple]:
    """MuJoCo's (M, bias, passive, qacc) without constraints and actuator forces."""
    m = copy.copy(m)
    m.opt.disableflags |= (mujoco.mjtDisableBit.mjDSBL_CONSTRAINT |
                           mujoco.mjtDisableBit.mjDSBL_ACTUATION)
    d = mujoco.MjData(m)
    out = []
    for q, v, tau in states:
        d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q, v, tau
        d.mocap_pos[:], d.mocap_quat[:] = m.body_pos[m.body_mocapid >= 0], \
            m.body_quat[m.body_mocapid >= 0]
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        out.append((M, d.qfrc_bias.copy(), d.qfrc_passive.copy(), d.qacc.copy()))
    return out


def _tree_numbers(tree: Tree, states) -> list[tuple]:
    passive = tree.dynamics.passive_forces
    return [(tree.mass_matrix(q), tree.bias_forces(q, v),
             np.array(passive(q, v)).ravel(), tree.forward_dynamics(q, v, tau))
            for q, v, tau in states]


def _close(a: list[tuple], b: list[tuple], tol: float = 1e-9) -> bool:
    return all(np.allclose(x, y, rtol=tol, atol=tol) for ra, rb in zip(a, b, strict=True)
               for x, y in zip(ra, rb, strict=True))


def _states(m, seed=3):
    rng = np.random.default_rng(seed)
    return [random_state(m, rng) for _ in range(STATES)]


def _perturbed(value: np.ndarray, name: str) -> np.ndarray:
    """A changed but valid value: scaled and shifted; unit quaternions and axes stay unit."""
    new = value * 1.3 + 0.1
    if name.endswith(("quat", "axis")) and new.ndim == 2:
        new /= np.linalg.norm(new, axis=1, keepdims=True)
    return new


def _check(m: mujoco.MjModel, base_ref, states, what: str, field_role: str) -> str:
    """Refused, or the tree equals MuJoCo; a field that should not matter leaves MuJoCo alone."""
    ref = _reference(m, states)
    if field_role in ("constraint", "actuation", "derived", "other"):
        assert _close(ref, base_ref, 1e-12), f"{what} ({field_role}) changes the dynamics"
    try:
        tree = Tree(tree_from_model(m, source=str(EVERY)))
    except ModelError:
        assert field_role != "read" or not _close(ref, base_ref, 1e-12), \
            f"{what} is read, yet the model is refused"
        return "refused"
    assert _close(_tree_numbers(tree, states), ref), f"{what}: the tree differs from MuJoCo"
    return "matches"


def test_every_field_of_mjmodel_has_a_role():
    m = _base()
    missing = [n for n in _fields(m) if role(n) is None]
    assert not missing, f"fields of MuJoCo {mujoco.__version__} without a role: {missing}"
    assert set(FIELDS.values()) <= set(ROLES)


def test_the_unperturbed_model_matches_mujoco():
    m = _base()
    states = _states(m)
    assert _close(_tree_numbers(load_mjcf(EVERY), states), _reference(m, states))


NUMERIC = [n for n in _fields(_base()) if isinstance(getattr(_base(), n), np.ndarray)
           and getattr(_base(), n).dtype == np.float64 and getattr(_base(), n).size]


@pytest.mark.parametrize("name", NUMERIC)
def test_a_perturbed_field_is_read_refused_or_irrelevant(name):
    """A field the compiler derives from others is restored by ``mj_setConst`` (the tree
    reads what it is derived from); any other field is perturbed, the derived ones recomputed
    from it as the compiler would, and the model checked."""
    m = _base()
    states = _states(m)
    base_ref = _reference(m, states)
    original = getattr(m, name).copy()
    getattr(m, name)[...] = _perturbed(original, name)
    mujoco.mj_setConst(m, mujoco.MjData(m))
    m.body_simple[:], m.dof_simplenum[:], m.body_sameframe[:] = 0, 0, 0  # as in _base
    if role(name) == "derived":
        np.testing.assert_allclose(getattr(m, name), original, rtol=1e-12, atol=1e-12,
                                   err_msg=f"{name} is not derived by the compiler")
    _check(m, base_ref, states, name, role(name))


ENUMS = {"integrator": mujoco.mjtIntegrator, "cone": mujoco.mjtCone,
         "jacobian": mujoco.mjtJacobian, "solver": mujoco.mjtSolver}
OPTIONS = []
for _n in dir(mujoco.MjOption):
    _v = getattr(_base().opt, _n)
    if _n.startswith("_") or _n in ("disableflags", "enableflags"):
        continue  # the flags are walked bit by bit below
    if _n in ENUMS:
        OPTIONS += [(_n, int(getattr(ENUMS[_n], e))) for e in dir(ENUMS[_n])
                    if e.startswith("mj") and int(getattr(ENUMS[_n], e)) != _v]
    elif isinstance(_v, float | int | np.ndarray):
        OPTIONS.append((_n, None))
OPTION_ROLES = {"gravity": "read", "integrator": "read", "density": "refused",
                "viscosity": "refused"}


@pytest.mark.parametrize(("name", "value"), OPTIONS, ids=[f"{n}={v}" for n, v in OPTIONS])
def test_a_perturbed_option_is_read_refused_or_irrelevant(name, value):
    m = _base()
    states = _states(m)
    base_ref = _reference(m, states)
    old = getattr(m.opt, name)
    if value is not None:
        setattr(m.opt, name, value)
    elif isinstance(old, np.ndarray):
        old[...] = old * 1.3 + 0.1
    else:
        setattr(m.opt, name, type(old)(old * 2 + 1))
    _check(m, base_ref, states, f"opt.{name}", OPTION_ROLES.get(name, "other"))


FLAGS = [("disableflags", n) for n in dir(mujoco.mjtDisableBit) if n.startswith("mjDSBL_")] + \
    [("enableflags", n) for n in dir(mujoco.mjtEnableBit) if n.startswith("mjENBL_")]
# read, or refused: IPC needs the discrete integrator, which is refused
READ_FLAGS = {"mjDSBL_GRAVITY", "mjDSBL_SPRING", "mjDSBL_DAMPER", "mjENBL_IPC"}


@pytest.mark.parametrize(("field", "flag"), FLAGS, ids=[n for _, n in FLAGS])
def test_every_physics_flag_is_read_refused_or_irrelevant(field, flag):
    m = _base()
    states = _states(m)
    base_ref = _reference(m, states)
    bits = mujoco.mjtDisableBit if field == "disableflags" else mujoco.mjtEnableBit
    setattr(m.opt, field, getattr(m.opt, field) ^ int(getattr(bits, flag)))
    if flag == "mjENBL_IPC":  # MuJoCo allows it with its discrete integrator only (refused)
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE
    _check(m, base_ref, states, flag, "read" if flag in READ_FLAGS else "other")


# -- the defects, each by name ---------------------------------------------------------------

def _model(xml: str, tmp_path, name="m.xml"):
    path = tmp_path / name
    path.write_text(xml)
    return path


PENDULUM = """<mujoco><option>{option}</option><worldbody><body pos="0 0 1">
  <joint name="h" type="hinge" axis="0 1 0" damping="{damping}" stiffness="{stiffness}"/>
  <geom type="capsule" fromto="0 0 0 0.3 0 -0.2" size="0.02" mass="0.5"/>
  <body pos="0.3 0 -0.2"><joint name="s" type="slide" axis="1 0 0" damping="{damping}"
  stiffness="{stiffness}"/><geom size="0.05" mass="0.2"/></body></body></worldbody></mujoco>"""


@pytest.mark.parametrize("flag", ["gravity", "spring", "damper"])
def test_disabled_physics_flags_are_obeyed(tmp_path, flag):
    path = _model(PENDULUM.format(option=f'<flag {flag}="disable"/>', damping="0.7",
                                  stiffness="3"), tmp_path)
    m = mujoco.MjModel.from_xml_path(str(path))
    states = _states(m)
    assert _close(_tree_numbers(load_mjcf(path), states), _reference(m, states))


@pytest.mark.parametrize(("damping", "stiffness"), [("1 0.5", "0"), ("0", "3 2"),
                                                    ("0.4 0.3 0.2", "1 0.5 0.25")])
def test_polynomial_damping_and_stiffness_match_mujoco(tmp_path, damping, stiffness):
    path = _model(PENDULUM.format(option="", damping=damping, stiffness=stiffness), tmp_path)
    m = mujoco.MjModel.from_xml_path(str(path))
    states = _states(m)
    assert _close(_tree_numbers(load_mjcf(path), states), _reference(m, states))


def test_frictionloss_and_a_mocap_body_load_and_match(tmp_path):
    xml = """<mujoco><worldbody><body name="ik_target" mocap="true" pos="1 0 1"/>
      <body pos="0 0 1"><joint name="sticky" type="hinge" frictionloss="0.3"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="0.5"/></body>
      </worldbody></mujoco>"""
    path = _model(xml, tmp_path)
    m = mujoco.MjModel.from_xml_path(str(path))
    states = _states(m)
    assert _close(_tree_numbers(load_mjcf(path), states), _reference(m, states))


def test_a_refusal_names_every_offending_joint(tmp_path):
    bodies = "".join(f'<body pos="0 0 {i}"><joint name="j{i}" type="ball" stiffness="1"/>'
                     f'<geom size="0.1"/></body>' for i in range(44))
    path = _model(f"<mujoco><worldbody>{bodies}</worldbody></mujoco>", tmp_path)
    with pytest.raises(ModelError) as err:
        load_mjcf(path)
    message = str(err.value)
    assert "'j0', 'j1', 'j2', 'j3', 'j4' and 39 more" in message and "\n" not in message


def test_every_reason_is_given_and_equality_is_spelt_right(tmp_path):
    xml = """<mujoco><worldbody><body name="a"><joint name="j1" type="hinge"/>
        <geom size="0.1"/></body><body name="b" gravcomp="1"><joint name="j2" type="ball"
        stiffness="2"/><geom size="0.1"/></body><body name="c"><joint name="j3"
        type="hinge"/><geom size="0.1"/></body></worldbody>
        <equality><joint name="couple" joint1="j1" joint2="j3"/></equality></mujoco>"""
    with pytest.raises(ModelError) as err:
        load_mjcf(_model(xml, tmp_path))
    message = str(err.value)
    assert "equality constraints 'couple'" in message and "equalitys" not in message
    assert "gravcomp on bodies 'b'" in message and "ball or free joints 'j2'" in message


GRIPPER = """<mujoco><worldbody><body name="arm" pos="0 0 1"><joint name="shoulder"
  type="hinge"/><geom size="0.05" mass="1"/>
  <body name="finger_l" pos="0.1 0 0"><joint name="fl" type="slide"/><geom size="0.02"/>
  <site name="l"/></body>
  <body name="finger_r" pos="-0.1 0 0"><joint name="fr" type="slide"/><geom size="0.02"/>
  <site name="r"/></body>
  </body></worldbody>
  <tendon>{tendon}</tendon></mujoco>"""
CUBIC = ('<fixed name="couple" stiffness="10 1"><joint joint="fl" coef="1"/>'
         '<joint joint="fr" coef="-1"/></fixed>')
SPATIAL = '<spatial name="couple" stiffness="10"><site site="l"/><site site="r"/></spatial>'
FIXED = ('<fixed name="couple" stiffness="10" damping="0.5" springlength="0.02" '
         'armature="0.3"><joint joint="fl" coef="1"/><joint joint="fr" coef="-1"/></fixed>')


def test_weld_applies_before_the_tendon_check(tmp_path):
    path = _model(GRIPPER.format(tendon=CUBIC), tmp_path)
    refused = "polynomial or yielding springs and dampers on tendons 'couple'"
    with pytest.raises(ModelError, match=refused):
        load_mjcf(path)
    tree = load_mjcf(path, weld=("finger_l", "finger_r"))  # the tendon no longer moves
    assert [j.name for j in tree.spec.joints] == ["shoulder"] and not tree.spec.tendons
    with pytest.raises(ModelError, match=refused):
        load_mjcf(path, weld=("finger_l",))  # it still moves with the other finger


def test_a_spatial_tendon_is_refused_by_name(tmp_path):
    with pytest.raises(ModelError, match=r"spatial tendons 'couple' \(the tree reads fixed"):
        load_mjcf(_model(GRIPPER.format(tendon=SPATIAL), tmp_path))


@pytest.mark.parametrize("weld", [(), ("finger_l",)])
def test_a_fixed_tendons_spring_damper_and_armature_match_mujoco(tmp_path, weld):
    """Its stiffness, damping and armature on the joints it couples, with a welded joint's
    share folded into the length (at its reference value)."""
    path = _model(GRIPPER.format(tendon=FIXED), tmp_path)
    m = mujoco.MjModel.from_xml_path(str(path))
    if weld:  # the welded finger sits at its reference: compare with MuJoCo holding it there
        m.jnt_range[m.joint("fl").id] = 0.0
    tree = load_mjcf(path, weld=weld)
    assert len(tree.spec.tendons) == 1 and tree.spec.tendons[0].armature == 0.3
    rng = np.random.default_rng(7)
    d = mujoco.MjData(m)
    names = [j.name for j in tree.spec.joints]
    for _ in range(5):
        d.qpos[:] = rng.normal(size=m.nq) * 0.3
        d.qvel[:] = rng.normal(size=m.nv)
        if weld:
            d.qpos[m.joint("fl").id], d.qvel[m.joint("fl").id] = 0.0, 0.0
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        keep = [m.joint(n).id for n in names]  # hinge and slide: dof index = joint index
        q, v = d.qpos[keep], d.qvel[keep]
        np.testing.assert_allclose(tree.mass_matrix(q), M[np.ix_(keep, keep)], atol=1e-12)
        np.testing.assert_allclose(np.array(tree.dynamics.passive_forces(q, v)).ravel(),
                                   d.qfrc_passive[keep], atol=1e-12)
    assert not np.allclose(d.qfrc_passive, 0)  # the tendon pulls


def test_actuator_armature_and_damping_enter_the_tree(tmp_path):
    xml = """<mujoco><worldbody><body pos="0 0 1"><joint name="h" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="0.5"/></body></worldbody>
      <actuator><motor joint="h" gear="3" armature="0.2" damping="0.4 0.1"/></actuator>
      </mujoco>"""
    path = _model(xml, tmp_path)
    m = mujoco.MjModel.from_xml_path(str(path))
    states = _states(m)
    assert _close(_tree_numbers(load_mjcf(path), states), _reference(m, states))


def test_a_plastic_spring_is_refused(tmp_path):
    xml = """<mujoco><worldbody><body><joint name="bendy" type="hinge" stiffness="2"
      springyield="10"/><geom size="0.1"/></body></worldbody></mujoco>"""
    with pytest.raises(ModelError, match=r"springyield .* 'bendy'"):
        load_mjcf(_model(xml, tmp_path))
