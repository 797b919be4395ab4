"""The periodic covariance of a stable map, and its absence for an unstable one."""

import numpy as np

from planner.ocp.robust import periodic_covariance


def test_periodic_covariance_solves_the_discrete_lyapunov_equation():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(4, 4))
    Psi = 0.8 * A / np.max(np.abs(np.linalg.eigvals(A)))
    B = rng.normal(size=(4, 2))
    V = B @ B.T
    P = periodic_covariance(Psi, V)
    np.testing.assert_allclose(P, Psi @ P @ Psi.T + V, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(P) >= -1e-12)
    # the same P as summing the series V + Ψ V Ψᵀ + Ψ² V Ψ²ᵀ + …
    S, term = np.zeros((4, 4)), V.copy()
    for _ in range(400):
        S += term
        term = Psi @ term @ Psi.T
    np.testing.assert_allclose(P, S, atol=1e-10)


def test_an_unstable_map_has_no_periodic_covariance():
    Psi = np.diag([1.2, 0.5, 0.1, 0.0])
    assert periodic_covariance(Psi, np.eye(4)) is None
