"""Scalar coefficient functions of the exponential maps, exact away from 0 and Taylor near it.

Each coefficient is a function of theta² (never of theta), so it is smooth at 0; near 0 a
Taylor polynomial in theta² replaces the exact form through ``casadi.if_else``, which masks the
unused branch in values *and* derivatives (no NaN leaks from 0/0 into gradients). The switch is
at theta < 0.1, where the dropped Taylor term is below 1e-16 and the exact forms lose at most
~1e-13 to cancellation. Coefficients derived with sympy's series of the exact expressions.
"""

from __future__ import annotations

import casadi as ca

SWITCH_SQ = 1e-2  # theta² below which the Taylor branch is taken (theta < 0.1)


def _poly(x, coeffs):
    out = coeffs[-1]
    for c in reversed(coeffs[:-1]):
        out = c + x * out
    return out


def _smooth(theta_sq, exact, coeffs):
    theta = ca.sqrt(theta_sq)
    return ca.if_else(theta_sq < SWITCH_SQ, _poly(theta_sq, coeffs), exact(theta))


def sinc(theta_sq):
    """sin(θ)/θ."""
    return _smooth(theta_sq, lambda t: ca.sin(t) / t,
                   [1.0, -1 / 6, 1 / 120, -1 / 5040, 1 / 362880, -1 / 39916800])


def one_minus_cos_over_sq(theta_sq):
    """(1 − cos θ)/θ², written as 2 sin²(θ/2)/θ² to avoid cancellation."""
    return _smooth(theta_sq, lambda t: 2 * ca.sin(t / 2) ** 2 / t**2,
                   [1 / 2, -1 / 24, 1 / 720, -1 / 40320, 1 / 3628800, -1 / 479001600])


def theta_minus_sin_over_cube(theta_sq):
    """(θ − sin θ)/θ³."""
    return _smooth(theta_sq, lambda t: (t - ca.sin(t)) / t**3,
                   [1 / 6, -1 / 120, 1 / 5040, -1 / 362880, 1 / 39916800, -1 / 6227020800])


def dexp_inv_coeff(theta_sq):
    """1/θ² − cot(θ/2)/(2θ): the φ̂² coefficient of the inverse SO(3) Jacobians (0 at θ = π)."""
    return _smooth(theta_sq, lambda t: 1 / t**2 - ca.cos(t / 2) / (2 * t * ca.sin(t / 2)),
                   [1 / 12, 1 / 720, 1 / 30240, 1 / 1209600, 1 / 47900160])


def half_angle_sinc(theta_sq):
    """sin(θ/2)/θ: the vector-part factor of the quaternion exponential."""
    return _smooth(theta_sq, lambda t: ca.sin(t / 2) / t,
                   [1 / 2, -1 / 48, 1 / 3840, -1 / 645120, 1 / 185794560, -1 / 81749606400])


def half_angle_cos(theta_sq):
    """cos(θ/2) as a function of θ²: the scalar part of the quaternion exponential."""
    return _smooth(theta_sq, lambda t: ca.cos(t / 2),
                   [1.0, -1 / 8, 1 / 384, -1 / 46080, 1 / 10321920, -1 / 3715891200])


def se3_q2(theta_sq):
    """(θ² + 2 cos θ − 2)/(2θ⁴), second coefficient of the SE(3) Jacobian's Q block."""
    return _smooth(theta_sq, lambda t: (t**2 - 4 * ca.sin(t / 2) ** 2) / (2 * t**4),
                   [1 / 24, -1 / 720, 1 / 40320, -1 / 3628800, 1 / 479001600])


def se3_q3(theta_sq):
    """(2θ − 3 sin θ + θ cos θ)/(2θ⁵), third coefficient of the SE(3) Jacobian's Q block."""
    return _smooth(theta_sq, lambda t: (2 * t - 3 * ca.sin(t) + t * ca.cos(t)) / (2 * t**5),
                   [1 / 120, -1 / 2520, 1 / 120960, -1 / 9979200, 1 / 1245404160])


def quat_log_coeff(s_sq, w):
    """2·atan2(s, w)/s for w ≥ 0, s = ‖q_v‖: the factor from a quaternion's vector part to its
    rotation vector. Near s = 0 uses atan(z)/z = 1 − z²/3 + … with z = s/w (so w > 0 there)."""
    s = ca.sqrt(s_sq)
    atan_z_over_z = [1.0, -1 / 3, 1 / 5, -1 / 7, 1 / 9, -1 / 11, 1 / 13, -1 / 15]
    series = 2 / w * _poly(s_sq / w**2, atan_z_over_z)
    return ca.if_else(s_sq < SWITCH_SQ * w**2, series, 2 * ca.atan2(s, w) / s)
