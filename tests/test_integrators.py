"""The integrators: the four for rotations on the cart-pendulum's pendulum with the cart locked
(a heavy spherical pendulum): order of convergence, invariant drift, energy and vertical angular
momentum; semi-implicit Euler on an oscillator."""

import casadi as ca
import numpy as np
import pytest

from planner.integrators import (
    ROTATION_METHODS,
    RotationBlock,
    StateLayout,
    integrator,
    invariant_defect,
)
from planner.lie import quat, so3
from planner.multibody import load_mjcf
from planner.systems import cart_pendulum

LOCKED = ("chassis", "mount_left", "mount_right", "wheel_left", "wheel_right")
ROTATIONS = ("quat", "dcm")


def pendulum(rotation):
    """ODE, layout, start state and (energy, L_z) functions of the locked-cart pendulum."""
    tree = load_mjcf(cart_pendulum.MJCF, weld=LOCKED, rotation=rotation)
    dyn = tree.dynamics
    n = 4 if rotation == "quat" else 9
    x, u = ca.SX.sym("x", n + 3), ca.SX.sym("u", 0)
    q, w = x[:n], x[n:]
    ode = ca.Function("ode", [x, u], [ca.vertcat(dyn.qdot(q, w),
                                                 dyn.forward_dynamics(q, w, ca.DM.zeros(3)))])
    body = tree.spec.bodies[tree.spec.body_index("pendulum")]
    C = so3.hat(body.com)
    J = body.inertia + body.mass * C @ C.T  # about the pivot, the body origin
    R = quat.to_dcm(q) if rotation == "quat" else so3.from_vec(q)
    Lz = (R @ ca.DM(J) @ w)[2]
    E = dyn.kinetic_energy(q, w) + dyn.potential_energy(q)
    invariants = ca.Function("inv", [x], [E, Lz])
    q0 = quat.exp(np.array([1.2, -0.7, 0.4]))  # tilted far from hanging
    r0 = q0 if rotation == "quat" else so3.to_vec(quat.to_dcm(q0))
    x0 = np.r_[r0, 0.5, 2.0, 1.5]
    layout = StateLayout(n + 3, rotation, (RotationBlock(slice(0, n), slice(n, n + 3)),))
    return ode, layout, x0, invariants


def flow(method, ode, layout, h, steps, kappa=5.0):
    step = integrator(method, ode, layout, 1, kappa)
    x, u = ca.SX.sym("x", layout.nx), ca.SX.sym("u", 0)
    f = ca.Function("f", [x, u], [step(x, u, h)[0]])
    return f.mapaccum("flow", steps)


def rotation_of(x, rotation):
    n = 4 if rotation == "quat" else 9
    r = np.asarray(x[:n]).ravel()
    R = quat.to_dcm(r / np.linalg.norm(r)) if rotation == "quat" else so3.from_vec(r)
    return R, np.asarray(x[n:]).ravel()


def error(xa, xb, rotation):
    Ra, wa = rotation_of(xa, rotation)
    Rb, wb = rotation_of(xb, rotation)
    return np.linalg.norm(so3.log(Ra.T @ Rb)) + np.linalg.norm(wa - wb)


@pytest.mark.parametrize("rotation", ROTATIONS)
@pytest.mark.parametrize("method", ROTATION_METHODS)
def test_order_of_convergence_is_four(method, rotation):
    ode, layout, x0, _ = pendulum(rotation)
    T = 1.0
    reference = np.array(flow("rkmk4", ode, layout, T / 2000, 2000)(x0, ca.DM.zeros(0, 2000)))
    x_ref = reference[:, -1]
    errors = []
    for steps in (10, 20, 40):
        X = np.array(flow(method, ode, layout, T / steps, steps)(x0, ca.DM.zeros(0, steps)))
        errors.append(error(X[:, -1], x_ref, rotation))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 3.5) & (orders < 4.6)), (errors, orders)


def defect_history(method, rotation, steps=10_000, h=0.01):
    ode, layout, x0, _ = pendulum(rotation)
    X = np.array(flow(method, ode, layout, h, steps)(x0, ca.DM.zeros(0, steps)))
    f = ca.Function("d", [x := ca.SX.sym("x", layout.nx)], [invariant_defect(x, layout)])
    return np.array([float(f(X[:, k])) for k in range(0, steps, steps // 20)] +
                    [float(f(X[:, -1]))])


@pytest.mark.parametrize("rotation", ROTATIONS)
def test_invariant_drift_over_ten_thousand_steps(rotation):
    d = {m: defect_history(m, rotation) for m in ROTATION_METHODS}
    # Lie-group and projected steps stay on the manifold to round-off
    assert d["rkmk4"].max() < 1e-12
    assert d["rk4_projection"].max() < 1e-12
    # plain RK4 drifts, and keeps drifting
    assert d["rk4"][-1] > 1e-9 and d["rk4"][-1] > 5 * d["rk4"][2]
    # Baumgarte pulls the drift back: it stops growing and ends far below RK4's
    b, third = d["baumgarte"], len(d["baumgarte"]) // 3
    assert b[-1] < d["rk4"][-1] / 10
    assert b[-third:].max() <= b[:third].max()


@pytest.mark.parametrize("rotation", ROTATIONS)
@pytest.mark.parametrize("method", ROTATION_METHODS)
def test_energy_and_vertical_momentum_conserved_to_fourth_order(method, rotation):
    ode, layout, x0, invariants = pendulum(rotation)
    E0, L0 = (float(v) for v in invariants(x0))
    T, drift = 2.0, []
    for steps in (160, 320):
        X = np.array(flow(method, ode, layout, T / steps, steps)(x0, ca.DM.zeros(0, steps)))
        vals = np.array([[float(v) for v in invariants(X[:, k])] for k in range(steps)])
        drift.append([np.abs(vals[:, 0] - E0).max(), np.abs(vals[:, 1] - L0).max()])
    drift = np.array(drift)
    ratio = drift[0] / drift[1]
    assert drift[1, 0] < 1e-3 * abs(E0) + 1e-6
    assert np.all(np.log2(ratio) > 3.3), (drift, ratio)  # measured order of the drift ≈ 4


def _oscillator():
    """A unit mass on a spring of ω = 2 rad/s, x = (q, v, E): Ė = v² (a quadrature-like rest)."""
    x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 0)
    ode = ca.Function("ode", [x, u], [ca.vertcat(x[1], -4.0 * x[0], x[1] ** 2)])
    return ode, StateLayout(3, "quat", (), positions=1)


def test_semi_implicit_euler_is_first_order_and_keeps_the_oscillators_energy_bounded():
    ode, layout = _oscillator()
    x0, T = np.array([1.0, 0.0, 0.0]), 1.3
    exact = np.array([np.cos(2 * T), -2 * np.sin(2 * T)])
    errors = []
    for n in (200, 400, 800):
        xf = flow("semi_implicit_euler", ode, layout, T / n, n)(x0, [])
        errors.append(np.linalg.norm(np.asarray(xf[:2, -1]).ravel() - exact))
    orders = np.log2(np.asarray(errors[:-1]) / np.asarray(errors[1:]))
    assert np.all(np.abs(orders - 1.0) < 0.15), orders
    # symplectic: over 100 periods the energy oscillates within O(h) and does not drift
    h, n = 0.01, int(100 * np.pi / 0.01)
    X = np.asarray(flow("semi_implicit_euler", ode, layout, h, n)(x0, []))
    energy = 0.5 * X[1] ** 2 + 2.0 * X[0] ** 2
    assert np.max(np.abs(energy - 2.0)) < 2.0 * h * 2.0
    # its envelope over the last ten periods is the first ten's
    assert abs(np.ptp(energy[-3142:]) - np.ptp(energy[:3142])) < 1e-4


def test_semi_implicit_euler_refuses_a_state_without_positions():
    ode, _ = _oscillator()
    with pytest.raises(ValueError, match="positions"):
        integrator("semi_implicit_euler", ode, StateLayout(3, "quat", ()))


@pytest.mark.parametrize("rotation", ROTATIONS)
@pytest.mark.parametrize("method", ROTATION_METHODS)
def test_a_step_that_calls_the_ode_is_the_written_out_step(method, rotation):
    ode, layout, x0, _ = pendulum(rotation)
    x, u = ca.SX.sym("x", layout.nx), ca.SX.sym("u", 0)
    cost = ca.Function("l", [x, u], [ca.sumsqr(x)])
    inline = integrator(method, ode, layout, 3, 5.0, cost)
    calls = integrator(method, ode, layout, 3, 5.0, cost, calls=True)
    assert calls.is_a("MXFunction") and inline.is_a("SXFunction")
    xr = x0 + 0.05 * np.random.default_rng(1).normal(size=layout.nx)  # off the manifold too
    for a, b in zip(inline(xr, [], 0.02), calls(xr, [], 0.02), strict=True):
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-13, atol=1e-14)
    # and so are their second derivatives, what the NLP's Hessian is made of
    hessians = []
    for step in (inline, calls):
        xs = ca.MX.sym("x", layout.nx)
        lag = ca.dot(ca.MX(np.asarray(xr)), step(xs, ca.MX(0, 1), 0.02)[0])
        hessians.append(ca.Function("H", [xs], [ca.hessian(lag, xs)[0]])(xr))
    np.testing.assert_allclose(np.asarray(hessians[1]), np.asarray(hessians[0]), rtol=1e-11,
                               atol=1e-11)


def test_a_semi_implicit_euler_step_that_calls_the_ode_is_the_written_out_step():
    ode, layout = _oscillator()
    inline = integrator("semi_implicit_euler", ode, layout, 2)
    calls = integrator("semi_implicit_euler", ode, layout, 2, calls=True)
    x = np.array([0.3, -1.1, 0.2])
    np.testing.assert_allclose(np.asarray(calls(x, [], 0.01)[0]),
                               np.asarray(inline(x, [], 0.01)[0]), rtol=1e-14)
