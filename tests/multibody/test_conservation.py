"""Energy conservation under a fine RK4, and invariant-preserving coordinate rates."""

import casadi as ca
import mujoco
import numpy as np
import pytest

from planner.multibody import load_mjcf
from tests.multibody.states import FIXTURES, random_state


def rk4_flow(dyn, h, steps):
    """x_{k+1} = RK4(x_k) over ``steps`` steps of the tree's ẋ = (N(q) v, a(q, v, 0))."""
    x = ca.SX.sym("x", dyn.nq + dyn.nv)
    q, v = x[:dyn.nq], x[dyn.nq:]
    f = ca.Function("f", [x], [ca.vertcat(dyn.qdot(q, v),
                                          dyn.forward_dynamics(q, v, ca.DM.zeros(dyn.nv)))])
    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    step = ca.Function("step", [x], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    return step.mapaccum("flow", steps)


@pytest.mark.parametrize(("fixture", "rotation"), [("hinge_chain_3d", "quat"),
                                                   ("ball_pendulum", "quat"),
                                                   ("ball_pendulum", "dcm"),
                                                   ("branching_tree", "quat")])
def test_energy_conserved_over_5s(fixture, rotation):
    path = FIXTURES / f"{fixture}.xml"
    m = mujoco.MjModel.from_xml_path(str(path))
    tree = load_mjcf(path, rotation=rotation)
    dyn = tree.dynamics
    q0, v0, _ = random_state(m, np.random.default_rng(1))
    x0 = np.r_[tree.to_internal(q0), v0]
    h, T = 1e-3, 5.0
    X = np.array(rk4_flow(dyn, h, round(T / h))(x0))
    def energy(x):
        q, v = x[:dyn.nq], x[dyn.nq:]
        return float(dyn.kinetic_energy(q, v)) + float(dyn.potential_energy(q))
    E = np.array([energy(X[:, k]) for k in range(0, X.shape[1], 50)])
    E0 = energy(x0)
    scale = max(abs(E0), float(dyn.kinetic_energy(x0[:dyn.nq], v0)))
    assert np.max(np.abs(E - E0)) / scale < 1e-8
    assert np.ptp(X[dyn.nq:, -1]) > 0  # it did move


@pytest.mark.parametrize("fixture", ["branching_tree", "ball_pendulum", "free_body"])
@pytest.mark.parametrize("rotation", ["quat", "dcm"])
def test_rates_preserve_invariants_to_first_order(fixture, rotation):
    """d/dt c(q) = ∂c/∂q · N(q) v vanishes on the manifold (seed eq. 2.9–2.11)."""
    path = FIXTURES / f"{fixture}.xml"
    m = mujoco.MjModel.from_xml_path(str(path))
    tree = load_mjcf(path, rotation=rotation)
    dyn = tree.dynamics
    c = dyn.invariants(dyn.q)
    rate = ca.Function("c_dot", [dyn.q, dyn.v], [ca.jacobian(c, dyn.q) @ dyn.qdot(dyn.q, dyn.v)])
    rng = np.random.default_rng(4)
    for _ in range(20):
        q, v, _ = random_state(m, rng)
        qi = tree.to_internal(q)
        assert np.max(np.abs(np.array(dyn.invariants(qi)))) < 1e-12
        assert np.max(np.abs(np.array(rate(qi, v)))) < 1e-12


def test_quaternion_rate_preserves_norm_off_the_manifold():
    """qᵀ Gb(q)ᵀ = 0 for every q, so d/dt (qᵀq) = 0 even where ‖q‖ ≠ 1 (unlike the DCM form)."""
    dyn = load_mjcf(FIXTURES / "ball_pendulum.xml").dynamics
    c_dot = ca.Function("c_dot", [dyn.q, dyn.v],
                        [ca.jacobian(dyn.invariants(dyn.q), dyn.q) @ dyn.qdot(dyn.q, dyn.v)])
    rng = np.random.default_rng(8)
    for _ in range(20):
        q = rng.normal(size=4) * rng.uniform(0.5, 2.0)
        assert abs(float(c_dot(q, rng.normal(size=3)))) < 1e-12 * (1 + q @ q)
