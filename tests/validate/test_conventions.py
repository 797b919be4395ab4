"""MuJoCo's conventions, translated in one module."""

import mujoco
import numpy as np
import pytest

from planner.errors import ModelError
from planner.systems import cart_pendulum as cp
from validate import conventions


def test_quaternion_order_for_rerun_and_foxglove():
    np.testing.assert_array_equal(conventions.xyzw([1.0, 2.0, 3.0, 4.0]), [2.0, 3.0, 4.0, 1.0])
    np.testing.assert_array_equal(conventions.xyzw(np.eye(4))[0], [0, 0, 0, 1])


def test_mujoco_motion_vectors_are_reordered_to_linear_first():
    np.testing.assert_array_equal(conventions.motion_from_mujoco([1, 2, 3, 4, 5, 6]),
                                  [4, 5, 6, 1, 2, 3])
    np.testing.assert_array_equal(conventions.wrench_to_xfrc([1, 2, 3], [4, 5, 6]),
                                  [1, 2, 3, 4, 5, 6])


def test_perturbation_is_on_the_manifold_in_the_body_frame():
    q = np.array([np.cos(0.3), np.sin(0.3), 0.0, 0.0])
    p = conventions.perturb_quaternion(q, [0.0, 0.0, 0.2])
    assert np.linalg.norm(p) == pytest.approx(1.0)
    expected = np.zeros(4)
    mujoco.mju_mulQuat(expected, q, np.array([np.cos(0.1), 0.0, 0.0, np.sin(0.1)]))
    np.testing.assert_allclose(p, expected, atol=1e-12)


def test_twin_map_round_trips_a_plan_state():
    m = mujoco.MjModel.from_xml_path(str(cp.MJCF))
    twin = cp.twin("quat")
    rng = np.random.default_rng(0)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    x = cp.Model("quat").state([0.2, -0.1, 0.4], q, 0.7, -0.3, rng.normal(size=3))
    tmap = conventions.TwinMap(m, twin.joints_of_state(x), ["drive_left", "drive_right"],
                               twin.bodies)
    d = mujoco.MjData(m)
    tmap.set_state(d, twin.joints_of_state(x))
    np.testing.assert_allclose(twin.state_of_joints(tmap.state_values(d.qpos, d.qvel)), x,
                               atol=1e-14)
    # rolling: each wheel's contact point has no velocity along the heading
    r, b = 0.1, 0.2
    assert d.qvel[m.joint("spin_left").dofadr[0]] * r == pytest.approx(0.7 + 0.3 * b)
    assert tmap.ctrl({"drive_right": 1.5})[m.actuator("drive_right").id] == 1.5
    a = int(m.joint("pivot").dofadr[0])
    assert tmap.dof_indices(["pivot", "x"]) == [a, a + 1, a + 2, 0]


def test_unknown_names_are_model_errors():
    m = mujoco.MjModel.from_xml_path(str(cp.MJCF))
    with pytest.raises(ModelError, match="no joint named 'knee'"):
        conventions.TwinMap(m, ["knee"], [])
