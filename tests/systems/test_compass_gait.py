"""The compass gait: the model against its twin, the impact, the published passive gaits and
their Floquet multipliers (REFERENCE.md, Goswami et al. 1996)."""

import casadi as ca
import mujoco
import numpy as np
import pytest

from planner.ocp.periodic import floquet
from planner.systems.compass_gait import MJCF, Model

PUBLISHED = np.array([0.2187, -0.3234, -1.0918, -0.3772])  # just after impact, 3° slope
PUBLISHED_STEP_S = 0.735


@pytest.fixture(scope="module")
def model():
    return Model()


@pytest.fixture(scope="module")
def stable(model):
    return model.passive_gait([*PUBLISHED, PUBLISHED_STEP_S])


def test_the_model_reads_the_twin(model):
    assert model.leg_length == 1.0 and model.gravity == 9.8
    m = mujoco.MjModel.from_xml_path(str(MJCF))
    assert list(m.body_mass[1:]) == [10.0, 5.0, 5.0]
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = rng.normal(size=4) * [0.3, 0.3, 1.0, 1.0]
        q, v = (np.array(ca.DM(a)).ravel() for a in model.floating(ca.DM(x)))
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        M = np.zeros((4, 4))
        mujoco.mj_fullM(m, d, M)
        np.testing.assert_allclose(model.tree.mass_matrix(q), M, atol=1e-12)
        np.testing.assert_allclose(model.tree.bias_forces(q, v), d.qfrc_bias, atol=1e-10)
        np.testing.assert_allclose(d.site_xpos[m.site("foot_a").id][[0, 2]], 0.0, atol=1e-12)


def test_stance_dynamics_conserve_energy(model):
    """Passive stance with the foot pinned: kinetic + potential energy stays constant."""
    m = mujoco.MjModel.from_xml_path(str(MJCF))
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    d = mujoco.MjData(m)

    def energy(x):
        q, v = (np.array(ca.DM(a)).ravel() for a in model.floating(ca.DM(x)))
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        return d.energy.sum()

    x0 = PUBLISHED
    xT = np.array(model.flow(400)(0.5, x0, 0)).ravel()
    assert abs(energy(xT) - energy(x0)) < 1e-9 * abs(energy(x0))


def _angular_momentum_about(model, x, point) -> float:
    """Angular momentum (about +y) of the biped about a world point, by MuJoCo from the twin's
    masses."""
    m = mujoco.MjModel.from_xml_path(str(model.path))
    d = mujoco.MjData(m)
    q, v = (np.array(ca.DM(a)).ravel() for a in model.floating(ca.DM(x)))
    d.qpos[:], d.qvel[:] = q, v
    mujoco.mj_forward(m, d)
    mujoco.mj_subtreeVel(m, d)
    c, vc = d.subtree_com[0], d.subtree_linvel[0]
    L = d.subtree_angmom[0] + m.body_subtreemass[0] * np.cross(c - point, vc)
    return float(L[1])


def test_the_impact_conserves_angular_momentum_about_the_new_stance_foot(model, stable):
    x_star, T = stable
    x_minus = np.array(model.flow()(T, x_star, 0)).ravel()
    x_plus = np.array(model.impact(x_minus)).ravel()
    l = model.leg_length
    hip = np.array([-l * np.sin(x_minus[0]), 0.0, l * np.cos(x_minus[0])])
    new_foot = hip + l * np.array([np.sin(x_minus[1]), 0.0, -np.cos(x_minus[1])])
    L_minus = _angular_momentum_about(model, x_minus, new_foot)
    L_plus = _angular_momentum_about(model, x_plus, np.zeros(3))
    assert L_plus == pytest.approx(L_minus, rel=1e-12)
    assert abs(L_plus) > 1.0  # a real exchange of momentum, not a vacuous zero
    # the legs swapped, the positions did not change, and energy was lost
    np.testing.assert_allclose(x_plus[:2], x_minus[1::-1], atol=1e-15)
    assert abs(x_plus[2]) < abs(x_minus[2])


def test_the_passive_gait_is_the_published_stable_one(stable):
    x_star, T = stable
    np.testing.assert_allclose(x_star, PUBLISHED, atol=1e-3)
    assert abs(T - PUBLISHED_STEP_S) < 1e-3


def test_the_other_passive_orbit_is_shorter_and_unstable(model, stable):
    x_short, T_short = model.passive_gait([0.15, -0.25, -1.1, 0.0, 0.5])
    assert x_short[0] - x_short[1] < stable[0][0] - stable[0][1] - 0.02  # shorter step
    rho = max(abs(complex(*f["value"])) for f in floquet(model.monodromy(x_short, T_short)))
    assert rho > 1.5
    rho_stable = max(abs(complex(*f["value"])) for f in floquet(model.monodromy(*stable)))
    assert rho_stable < 0.7


def test_floquet_multipliers_from_sensitivities_match_the_finite_difference_map(model, stable):
    x_star, T = stable
    M = model.monodromy(x_star, T)
    np.testing.assert_allclose(model.return_map(x_star, T_guess=T), x_star, atol=1e-12)
    eps = 1e-6
    J = np.column_stack([(model.return_map(x_star + eps * e, T_guess=T)
                          - model.return_map(x_star - eps * e, T_guess=T)) / (2 * eps)
                         for e in np.eye(4)])
    np.testing.assert_allclose(J, M, atol=1e-6)
    ev_fd = np.sort_complex(np.linalg.eigvals(J))
    ev = np.sort_complex(np.array([complex(*f["value"]) for f in floquet(M)]))
    np.testing.assert_allclose(ev, ev_fd, atol=1e-4)
    marks = floquet(M)
    assert sum(f["trivial"] for f in marks) == 1  # the map's image is the 3-D guard surface


def test_the_twin_walks_the_passive_gait_open_loop_on_stepping_stones(model, stable):
    """50 steps on the two-lane stones without falling; heel strikes within 5 mrad and
    0.15 rad/s of the planned pre-impact state (measured: 1.8 mrad, 0.052 rad/s over 60),
    the step period within the twin's 2 ms criterion of the plan (measured: 1.06 ms longer
    over 50, the compliant contact's strike)."""
    from planner.systems.compass_gait import STONES
    from tests.systems.passive_walk import walk
    from validate.terrain import stepping_stones

    x_star, T = stable
    x_minus = np.array(model.flow()(T, x_star, 0)).ravel()
    step = 2 * model.leg_length * np.sin((x_minus[1] - x_minus[0]) / 2)
    spec = mujoco.MjSpec.from_file(str(MJCF))
    stepping_stones(spec, model.slope, step, 50, STONES)
    m = spec.compile()
    d = mujoco.MjData(m)
    q, v = (np.array(ca.DM(a)).ravel() for a in model.floating(ca.DM(x_star)))
    d.qpos[:], d.qvel[:] = q, v
    w = walk(m, d, model.slope, model.leg_length, 50, 52 * T)
    assert w.fell_at is None and len(w.strike_times) == 50
    errors = np.abs(w.pre_impact_states - x_minus)
    assert errors[:, :2].max() < 5e-3 and errors[:, 2:].max() < 0.15
    assert abs(np.mean(np.diff(w.strike_times)) - T) < 2e-3


def test_the_stance_force_is_newtons_law_on_the_centre_of_mass(model, stable):
    """λ = m (a_com − g), a_com by central differences of MuJoCo's subtree centre of mass
    along the stance flow; at rest upright on level ground λ_n = m g."""
    level = Model(0.0)
    np.testing.assert_allclose(np.array(level.contact_force(np.zeros(4), 0)).ravel(),
                               [20.0 * 9.8, 0.0], atol=1e-9)
    m = mujoco.MjModel.from_xml_path(str(MJCF))
    d = mujoco.MjData(m)
    x0, T = stable
    flow = model.flow(400)
    h = 1e-4

    def com(t):
        x = np.array(flow(t, x0, 0)).ravel()
        q, _ = (np.array(ca.DM(a)).ravel() for a in model.floating(ca.DM(x)))
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        return d.subtree_com[0][[0, 2]].copy(), x

    for t in (0.1 * T, 0.5 * T, 0.9 * T):
        (c_minus, _), (c0, x), (c_plus, _) = com(t - h), com(t), com(t + h)
        a = (c_plus - 2 * c0 + c_minus) / h ** 2
        lam = 20.0 * (a - [0.0, -9.8])
        g = model.slope
        expected = [lam @ [np.sin(g), np.cos(g)], lam @ [np.cos(g), -np.sin(g)]]
        np.testing.assert_allclose(np.array(model.contact_force(x, 0)).ravel(), expected,
                                   rtol=1e-4, atol=1e-3)


def test_the_swing_foot_reaches_the_slope_at_the_heel_strike(model, stable):
    x0, T = stable
    x_minus = np.array(model.flow(400)(T, x0, 0)).ravel()
    along, height = np.array(model.swing_foot(x_minus)).ravel()
    assert abs(height) < 1e-9 and along == pytest.approx(2 * np.sin((x0[0] - x0[1]) / 2))
    # the straight leg scuffs: its foot dips below the slope as it passes the stance foot
    # (mjcf/compass_gait/README.md: up to 3.5 mm, from 0.26 m behind to 0.02 m ahead)
    path = np.array([np.array(model.swing_foot(model.flow(100)(t, x0, 0))).ravel()
                     for t in np.linspace(0.0, T, 201)])
    low = path[path[:, 1] < -1e-9]  # the start is on the slope, to round-off either side
    assert -0.0036 < path[:, 1].min() < -0.0034
    assert low[:, 0].min() > -0.27 and low[:, 0].max() < 0.03
