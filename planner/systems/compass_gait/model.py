"""The compass-gait biped (thesis chapter 7; Goswami, Thuilot, Espiau 1996): its stance-phase
dynamics, heel-strike impact, step-to-step map, periodic gaits and their Floquet multipliers.

The analytic model is the twin's own tree (``mjcf/compass_gait``: a non-rotating hip carrying a
point mass, two legs on hinges with a point mass each) with the stance foot pinned to the ground,
the constraint eliminated on a chart of the stance configurations (``planner.multibody.contact``):
with the stance foot at the origin,

    hip = l (sin φ_st, cos φ_st),   v = G(φ_st) ν,   ν = (φ̇_st, φ̇_sw),
    Gᵀ M G ν̇ = Gᵀ (τ − b(q, v) − M Ġ ν),

where φ are the twin's hinge angles, G and Ġ ν derived from the chart by AD. States are in the
published convention (Goswami, Thuilot, Espiau, INRIA RR-2996, 1996): absolute leg angles
from the vertical x = (θ_st, θ_sw, θ̇_st, θ̇_sw), θ = −φ, a foot at hip + l (sin θ, −cos θ),
walking downhill towards +x on a slope γ.

Heel strike (the guard): the swing foot reaches the slope in front, θ_st + θ_sw + 2γ = 0 with
θ_sw > θ_st. The impact is plastic: the new stance foot stops, M (v⁺ − v⁻) = J_newᵀ Λ,
J_new v⁺ = 0, so v⁺ = (I − M⁻¹ Jᵀ (J M⁻¹ Jᵀ)⁻¹ J) v⁻, computed in the twin's floating
coordinates with the swing foot site's Jacobian from the tree; then the legs swap roles
(relabelling). Angular momentum about the new stance foot is conserved by this impulse (tested).
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

import casadi as ca
import mujoco
import numpy as np

import mjcf
from planner.errors import ConfigError
from planner.integrators import StateLayout, integrator
from planner.multibody import load_mjcf
from planner.multibody.contact import (
    Chart,
    contact_forces,
    contact_jacobian,
    plastic_impact,
)
from planner.ocp.periodic import saltation
from planner.ocp.problem import Phase

NAME = "compass_gait"
MJCF = mjcf.path(NAME)
STATE_NAMES = ("theta_st", "theta_sw", "dtheta_st", "dtheta_sw")


class Model:
    """The compass gait on a slope ``slope`` (rad), from the twin's MJCF."""

    def __init__(self, slope: float = np.deg2rad(3.0), path: Path = MJCF):
        self.slope = float(slope)
        self.path = Path(path)
        self.tree = load_mjcf(self.path)
        names = [j.name for j in self.tree.spec.joints]
        if names != ["x", "z", "leg_a", "leg_b"]:
            raise ConfigError(f"{self.path}: unexpected joints {names}")
        m = mujoco.MjModel.from_xml_path(str(self.path))
        self.leg_length = float(-m.site_pos[m.site("foot_a").id][2])
        if float(-m.site_pos[m.site("foot_b").id][2]) != self.leg_length:
            raise ConfigError(f"{self.path}: the two legs must be equally long")
        self.gravity = float(-m.opt.gravity[2])
        # chosen: a walker whose hip is lower than 0.7 leg lengths above the slope has fallen
        # (a walking gait's hip stays above cos 0.4 rad = 0.92 of it)
        self.fall_height = 0.7 * self.leg_length
        self.hip_home = np.array(m.body_pos[m.body("hip").id])  # where qpos (x, z) = 0 puts it

    # -- coordinates -------------------------------------------------------------------------
    @cached_property
    def chart(self) -> Chart:
        """The stance configurations: leg a's foot at the world origin, the hip at
        l (sin φ_st, cos φ_st) (qpos's slides are offsets from the hip body's home position), as
        a chart of the hinge angles r = (φ_st, φ_sw)."""
        l, r = self.leg_length, ca.SX.sym("r", 2)
        q = ca.vertcat(l * ca.sin(r[0]) - self.hip_home[0], l * ca.cos(r[0]) - self.hip_home[2],
                       r[0], r[1])
        return Chart(self.tree.dynamics, ca.Function("stance_chart", [r], [q], ["r"], ["q"]))

    def floating(self, x):
        """Twin coordinates (q, v) of a stance state (stance leg = leg_a)."""
        return self.chart.state(-x[0:2], -x[2:4])

    @cached_property
    def _feet(self) -> dict[str, ca.Function]:
        """The feet's contact Jacobians: the stance foot (``foot_a``) along the slope's normal
        and downhill tangent, the swing foot (``foot_b``) along the world's x and z."""
        g, dyn = self.slope, self.tree.dynamics
        return {"stance": contact_jacobian(dyn, "foot_a", [[np.sin(g), 0, np.cos(g)],
                                                           [np.cos(g), 0, -np.sin(g)]]),
                "swing": contact_jacobian(dyn, "foot_b", [[1, 0, 0], [0, 0, 1]])}

    # -- dynamics ----------------------------------------------------------------------------
    def _stance(self, x, u, w):
        """ẋ, and the slope's (normal, downhill tangential) force on the stance foot, with hip
        torque u and generalized forces w on the two hinges (stance, swing)."""
        # hip torque: +u on the stance hinge, −u on the swing one
        tau = ca.vertcat(0, 0, u[0] + w[0], -u[0] + w[1])
        ddr, a = self.chart.accelerations(-x[0:2], -x[2:4], tau)
        xdot = ca.vertcat(x[2], x[3], -ddr)
        q, v = self.floating(x)
        force = contact_forces(self.tree.dynamics, self._feet["stance"](q), q, v, a, tau)
        return xdot, force

    @cached_property
    def ode(self) -> ca.Function:
        """ẋ = f(x, u) in stance, u the hip torque (on the swing leg, reacting on the stance
        leg; positive swings the leg forward, towards +θ)."""
        x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 1)
        xdot, _ = self._stance(x, u, ca.SX.zeros(2))
        return ca.Function("compass_gait_ode", [x, u], [ca.cse(xdot)], ["x", "u"], ["xdot"])

    @cached_property
    def ode_noise(self) -> ca.Function:
        """ẋ = f(x, u, w) with w generalized forces on the (stance, swing) hinges: how the
        twin's generalized-force noise on the leg joints enters."""
        x, u, w = ca.SX.sym("x", 4), ca.SX.sym("u", 1), ca.SX.sym("w", 2)
        xdot, _ = self._stance(x, u, w)
        return ca.Function("compass_gait_ode_noise", [x, u, w], [ca.cse(xdot)],
                           ["x", "u", "w"], ["xdot"])

    @cached_property
    def contact_force(self) -> ca.Function:
        """(x, u) → (normal, tangential) force of the slope on the stance foot, the tangent
        pointing downhill (+x along the slope)."""
        x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 1)
        _, f = self._stance(x, u, ca.SX.zeros(2))
        return ca.Function("stance_force", [x, u], [ca.cse(f)], ["x", "u"], ["normal_tangent"])

    @cached_property
    def swing_foot(self) -> ca.Function:
        """x → (along, height) of the swing foot relative to the stance foot, along the slope
        (downhill) and above it."""
        x = ca.SX.sym("x", 4)
        l, g = self.leg_length, self.slope
        d = l * ca.vertcat(ca.sin(x[1]) - ca.sin(x[0]), ca.cos(x[0]) - ca.cos(x[1]))
        along = d[0] * ca.cos(g) - d[1] * ca.sin(g)
        height = d[0] * ca.sin(g) + d[1] * ca.cos(g)
        return ca.Function("swing_foot", [x], [ca.vertcat(along, height)], ["x"],
                           ["along_height"])

    @cached_property
    def guard(self) -> ca.Function:
        """g(x) = θ_st + θ_sw + 2γ: zero at heel strike (with the swing leg in front)."""
        x = ca.SX.sym("x", 4)
        return ca.Function("heel_strike", [x], [x[0] + x[1] + 2 * self.slope], ["x"], ["g"])

    @cached_property
    def impact(self) -> ca.Function:
        """x⁺ = Δ(x⁻): plastic impact of the swing foot, then the legs swap roles."""
        x = ca.SX.sym("x", 4)
        q, v = self.floating(x)
        M = self.tree.dynamics.mass_matrix(q)
        v_plus, _ = plastic_impact(M, self._feet["swing"](q), v)
        x_plus = ca.vertcat(-q[3], -q[2], -v_plus[3], -v_plus[2])
        return ca.Function("heel_strike_impact", [x], [ca.cse(x_plus)], ["x_minus"], ["x_plus"])

    # -- the step-to-step map ----------------------------------------------------------------
    def flow(self, steps: int = 200) -> ca.Function:
        """φ(T, x0, u): the stance phase integrated over T with ``steps`` RK4 steps."""
        x0, T, u = ca.SX.sym("x0", 4), ca.SX.sym("T"), ca.SX.sym("u", 1)
        rk4 = integrator("rk4", self.ode, StateLayout(4, "quat", ()))
        one = ca.Function("rk4", [x0, T, u], [rk4(x0, u, T / steps)[0]])
        return ca.Function("stance_flow", [T, x0, u], [one.fold(steps)(x0, T, u)],
                           ["T", "x0", "u"], ["xT"])

    @cached_property
    def stance(self) -> Phase:
        """The stance phase as the OCP layer sees it (unit bounds on the hip torque; the
        problems set their own): its dynamics, the heel-strike guard and the impact."""
        x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 1)
        effort = ca.Function("effort", [x, u], [u[0] ** 2], ["x", "u"], ["l"])
        nt = self.contact_force(x, u)
        force = ca.Function("foot_force", [x, u], [ca.vertcat(nt[1], nt[0])], ["x", "u"],
                            ["tangential_normal"])
        return Phase("stance", self.ode, 1, 0.735, effort, -np.ones(1), np.ones(1),
                     guard=self.guard, jump=self.impact, contacts=("foot_st",),
                     contact_force=force)

    def passive_gait(self, guess, steps: int = 200) -> tuple[np.ndarray, float]:
        """A period-one passive gait: the post-impact state x* and step time T* with
        Δ(φ(T*, x*)) = x* and g(φ(T*, x*)) = 0, by Newton from ``guess`` (x, T)."""
        z = ca.SX.sym("z", 4)  # θ_st⁺, θ̇_st⁺, θ̇_sw⁺, T; θ_sw⁺ = −2γ − θ_st⁺ on the guard
        x0 = ca.vertcat(z[0], -2 * self.slope - z[0], z[1], z[2])
        xT = self.flow(steps)(z[3], x0, 0)
        xp = self.impact(xT)
        res = ca.vertcat(self.guard(xT), xp[0] - x0[0], xp[2] - x0[2], xp[3] - x0[3])
        solver = ca.rootfinder("gait", "newton", ca.Function("r", [z], [res]),
                               {"abstol": 1e-13, "max_iter": 50, "error_on_fail": False})
        g = np.asarray(guess, dtype=float)
        z0 = np.array([g[0], g[2], g[3], g[4]])
        sol = np.array(solver(z0)).ravel()
        r = np.array(ca.Function("r", [z], [res])(sol)).ravel()
        if not np.all(np.isfinite(r)) or np.abs(r).max() > 1e-9:
            raise ConfigError(f"no passive gait found from {list(g)} (residual "
                              f"{np.abs(r).max():.2e})")
        x = np.array([sol[0], -2 * self.slope - sol[0], sol[1], sol[2]])
        return x, float(sol[3])

    def monodromy(self, x_star, T_star, steps: int = 200) -> np.ndarray:
        """∂P/∂x of the step-to-step map P(x) = Δ(φ(T(x), x)) at a fixed point, T(x) the time
        of the next heel strike: the saltation of the strike times Φ(T), the flow
        sensitivity."""
        x, T = ca.SX.sym("x", 4), ca.SX.sym("T")
        flow = self.flow(steps)
        Phi = ca.Function("Phi", [T, x], [ca.jacobian(flow(T, x, 0), x)])(T_star, x_star)
        x_minus = np.array(flow(T_star, x_star, 0)).ravel()
        return saltation(self.stance, x_minus, np.zeros(1)) @ np.array(Phi)

    def return_map(self, x0, steps: int = 200, T_guess: float = 0.7) -> np.ndarray:
        """P(x0) by simulation: integrate until the guard, Newton on the strike time."""
        x, T = ca.SX.sym("x", 4), ca.SX.sym("T")
        xT = self.flow(steps)(T, x, 0)
        strike = ca.rootfinder("strike", "newton",
                               ca.Function("g", [T, x], [self.guard(xT)]),
                               {"abstol": 1e-14, "max_iter": 50})
        T_hit = float(strike(T_guess, np.asarray(x0, dtype=float)))
        return np.array(self.impact(self.flow(steps)(T_hit, x0, 0))).ravel()
