"""The public facade: numpy in → numpy out, CasADi in → expressions out; errors are one line."""

import casadi as ca
import mujoco
import numpy as np
import pytest

from planner.errors import ModelError
from planner.multibody import load_mjcf
from tests.multibody.states import FIXTURES, mujoco_reference, random_state, unconstrained


@pytest.mark.parametrize("rotation", ["quat", "dcm"])
@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_symbolic_arguments_give_expressions(rotation, sym):
    path = FIXTURES / "branching_tree.xml"
    tree = load_mjcf(path, rotation=rotation)
    q, v, tau = sym.sym("q", tree.nq), sym.sym("v", tree.nv), sym.sym("tau", tree.nv)
    a = tree.forward_dynamics(q, v, tau)
    assert isinstance(a, sym)
    f = ca.Function("fd", [q, v, tau], [a, tree.mass_matrix(q), tree.bias_forces(q, v)])
    m = unconstrained(mujoco.MjModel.from_xml_path(str(path)))
    d = mujoco.MjData(m)
    x = random_state(m, np.random.default_rng(9))
    M, bias, qacc = mujoco_reference(m, d, *x)
    a_num, M_num, b_num = (np.array(r) for r in f(*x))
    np.testing.assert_allclose(a_num.ravel(), qacc, atol=1e-9)
    np.testing.assert_allclose(M_num, M, atol=1e-12)
    np.testing.assert_allclose(b_num.ravel(), bias, atol=1e-11)
    np.testing.assert_allclose(tree.inverse_dynamics(x[0], x[1], qacc), x[2], atol=1e-9)


def test_numpy_arguments_give_numpy():
    tree = load_mjcf(FIXTURES / "free_body.xml")
    q = np.r_[0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0]
    a = tree.forward_dynamics(q, np.zeros(6), np.zeros(6))
    assert isinstance(a, np.ndarray) and a.shape == (6,)
    np.testing.assert_allclose(a, [0, 0, -9.81, 0, 0, 0], atol=1e-12)
    assert tree.mass_matrix(q).shape == (6, 6)


def test_functions_have_named_inputs_and_outputs():
    dyn = load_mjcf(FIXTURES / "branching_tree.xml").dynamics
    assert dyn.forward_dynamics.name_in() == ["q", "v", "tau"]
    assert dyn.forward_dynamics.name_out() == ["a"]
    assert dyn.mass_matrix.name_out() == ["M"]
    assert dyn.site("fingertip").name_out()[-1] == "J_world_site"
    assert "T_world_hand" in dyn.body_poses.name_out()


BAD_MODELS = {
    "tendon": ("""<mujoco><worldbody><body name="a"><joint name="j" type="hinge"/>
        <geom size="0.1"/><site name="s1"/></body><site name="s0"/></worldbody>
        <tendon><spatial name="cable"><site site="s0"/><site site="s1"/></spatial></tendon>
        </mujoco>""", "tendon"),
    "equality": ("""<mujoco><worldbody><body name="a"><joint name="j1" type="hinge"/>
        <geom size="0.1"/></body><body name="b"><joint name="j2" type="hinge"/>
        <geom size="0.1"/></body></worldbody>
        <equality><joint name="couple" joint1="j1" joint2="j2"/></equality></mujoco>""",
                 "equality"),
    "springyield": ("""<mujoco><worldbody><body name="a">
        <joint name="bendy" type="hinge" stiffness="1" springyield="5"/><geom size="0.1"/>
        </body></worldbody></mujoco>""", "bendy"),
    "malformed": ("<mujoco><worldbody><body name='a'><joint bogus='1'/></body></worldbody>",
                  "Line number"),
}


@pytest.mark.parametrize("case", list(BAD_MODELS))
def test_unsupported_or_malformed_models_name_the_element(tmp_path, case):
    text, needle = BAD_MODELS[case]
    path = tmp_path / f"{case}.xml"
    path.write_text(text)
    with pytest.raises(ModelError) as err:
        load_mjcf(path)
    message = str(err.value)
    assert needle in message and "\n" not in message and str(path) in message


def test_missing_file_is_one_line(tmp_path):
    with pytest.raises(ModelError, match="no such MJCF file"):
        load_mjcf(tmp_path / "absent.xml")


def test_unknown_weld_body(tmp_path):
    with pytest.raises(ModelError, match="'nope'"):
        load_mjcf(FIXTURES / "welded_subtree.xml", weld=("nope",))
