"""The compass-gait biped (thesis chapter 7; Goswami, Thuilot, Espiau 1996): its stance-phase
dynamics, heel-strike impact, step-to-step map, periodic gaits and their Floquet multipliers.

The analytic model is the twin's own tree (``mjcf/compass_gait``: a non-rotating hip carrying a
point mass, two legs on hinges with a point mass each) with the stance foot pinned to the ground,
the constraint eliminated as for the cart-pendulum: with the stance foot at the origin,

    hip = l (sin φ_st, cos φ_st),   v = G(φ_st) ν,   ν = (φ̇_st, φ̇_sw),
    Gᵀ M G ν̇ = Gᵀ (τ − b(q, v) − M Ġ ν),

where φ are the twin's hinge angles. States are in the published convention (REFERENCE.md):
absolute leg angles from the vertical x = (θ_st, θ_sw, θ̇_st, θ̇_sw), θ = −φ, a foot at
hip + l (sin θ, −cos θ), walking downhill towards +x on a slope γ.

Heel strike (the guard): the swing foot reaches the slope in front, θ_st + θ_sw + 2γ = 0 with
θ_sw > θ_st. The impact is plastic: the new stance foot stops, M (v⁺ − v⁻) = J_newᵀ Λ,
J_new v⁺ = 0, so v⁺ = (I − M⁻¹ Jᵀ (J M⁻¹ Jᵀ)⁻¹ J) v⁻, computed in the twin's floating
coordinates from the multibody layer; then the legs swap roles (relabelling). Angular momentum
about the new stance foot is conserved by this impulse (tested).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cache, cached_property
from pathlib import Path
from typing import Literal

import casadi as ca
import mujoco
import numpy as np

import mjcf
from planner.config import require
from planner.errors import ConfigError
from planner.integrators import StateLayout, integrator
from planner.multibody import load_mjcf
from planner.ocp.periodic import saltation
from planner.ocp.problem import Build, Constraint, Guess, Phase, Problem
from planner.ocp.settings import SolverConfig, TranscriptionConfig
from planner.stages import Stage
from planner.systems import Criterion, System, Twin, register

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
        self.hip_home = np.array(m.body_pos[m.body("hip").id])  # where qpos (x, z) = 0 puts it

    # -- coordinates -------------------------------------------------------------------------
    def floating(self, x):
        """Twin coordinates (q, v) of a stance state: stance leg = leg_a, its foot at the world
        origin (qpos's slides are offsets from the hip body's home position)."""
        l = self.leg_length
        phi_st, phi_sw, dphi_st, dphi_sw = -x[0], -x[1], -x[2], -x[3]
        q = ca.vertcat(l * ca.sin(phi_st) - self.hip_home[0], l * ca.cos(phi_st) - self.hip_home[2],
                       phi_st, phi_sw)
        v = self._G(phi_st) @ ca.vertcat(dphi_st, dphi_sw)
        return q, v

    def _G(self, phi_st):
        l = self.leg_length
        G = ca.MX.zeros(4, 2) if isinstance(phi_st, ca.MX) else ca.SX.zeros(4, 2)
        G[0, 0], G[1, 0], G[2, 0], G[3, 1] = l * ca.cos(phi_st), -l * ca.sin(phi_st), 1, 1
        return G

    def swing_foot_jacobian(self, phi_sw):
        """∂(swing foot position)/∂(x, z, φ_st, φ_sw): the foot is at
        hip + l (−sin φ_sw, −cos φ_sw)."""
        l = self.leg_length
        return ca.horzcat(ca.SX.eye(2), ca.SX.zeros(2, 1),
                          ca.vertcat(-l * ca.cos(phi_sw), l * ca.sin(phi_sw)))

    # -- dynamics ----------------------------------------------------------------------------
    def _stance(self, x, u, w):
        """ẋ and the stance foot's contact force (world x, z) with hip torque u and generalized
        forces w on the two hinges (stance, swing)."""
        dyn = self.tree.dynamics
        phi_st = -x[0]
        q, v = self.floating(x)
        nu = -x[2:4]
        G = self._G(phi_st)
        l = self.leg_length
        Gdot_nu = ca.vertcat(-l * ca.sin(phi_st) * nu[0] ** 2, -l * ca.cos(phi_st) * nu[0] ** 2,
                             0, 0)
        # hip torque: +u on the stance hinge, −u on the swing one
        tau = ca.vertcat(0, 0, u[0] + w[0], -u[0] + w[1])
        M, b = dyn.mass_matrix(q), dyn.bias_forces(q, v)
        nu_dot = ca.solve(G.T @ M @ G, G.T @ (tau - b - M @ Gdot_nu))
        xdot = ca.vertcat(x[2], x[3], -nu_dot)
        # M v̇ + b = τ + J_stᵀ λ; the stance foot moves with the hip slides one to one, so the
        # slide rows of J_stᵀ λ are λ itself (τ has no slide part)
        force = (M @ (G @ nu_dot + Gdot_nu) + b)[0:2]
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
        g = self.slope
        n = ca.vertcat(ca.sin(g), ca.cos(g))
        t = ca.vertcat(ca.cos(g), -ca.sin(g))
        return ca.Function("stance_force", [x, u], [ca.cse(ca.vertcat(f.T @ n, f.T @ t))],
                           ["x", "u"], ["normal_tangent"])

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
        J = self.swing_foot_jacobian(q[3])
        Minv_Jt = ca.solve(M, J.T)
        v_plus = v - Minv_Jt @ ca.solve(J @ Minv_Jt, J @ v)
        x_plus = ca.vertcat(-q[3], -q[2], -v_plus[3], -v_plus[2])
        return ca.Function("heel_strike_impact", [x], [ca.cse(x_plus)], ["x_minus"], ["x_plus"])

    def angular_momentum_about(self, x, point) -> float:
        """Angular momentum (about +y) of the biped about a world point, from the twin's masses
        (used to check the impact)."""
        m = mujoco.MjModel.from_xml_path(str(self.path))
        d = mujoco.MjData(m)
        q, v = (np.array(ca.DM(a)).ravel() for a in self.floating(ca.DM(x)))
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        c, vc = d.subtree_com[0], d.subtree_linvel[0]
        L = d.subtree_angmom[0] + m.body_subtreemass[0] * np.cross(c - point, vc)
        return float(L[1])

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
        return Phase("stance", self.ode, 1, 0.735, effort, -np.ones(1), np.ones(1),
                     guard=self.guard, jump=self.impact, contacts=("foot_st",))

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


# -- tasks and planning ------------------------------------------------------------------------

@dataclass(frozen=True)
class Task:
    """``passive``: zero torque on a slope, the periodic OCP finds the limit cycle near the
    guess. ``actuated``: a gait at ``speed`` (m/s along the slope) minimising the integral of
    the hip torque squared, |u| ≤ ``torque_max``. The guess is a post-impact state and step
    time (the published stable gait by default). Every gait steps forward by at least
    ``min_step`` (m, the post-impact distance between the feet): this rules out the degenerate
    orbit of a walker standing with its legs together, which meets the guard at rest on level
    ground, and gaits walking backwards up the slope.

    ``robust``: the actuated gait made robust to generalized-force white noise of intensity
    ``noise_intensity`` ((N m)² s, on the stance and the swing hinge, as the twin's
    ``force_noise`` injects it): its periodic covariance is part of the NLP, which requires the
    orbit to be stable open loop, and each chance constraint holds with probability
    ``confidence`` — the stance foot's normal force non-negative and inside the friction cone
    (coefficient ``friction``) at every node, and the swing foot above the slope at every node
    where, on the nominal gait, it is more than ``clearance_ahead`` in front of the stance foot
    (behind that the twin's stepping stones leave a pit for it). ``covariance_weight``
    penalises trace(P⁻). The nominal optimum (the ``actuated`` task with the same numbers) is
    solved first, as the warm start and for comparison. Where that optimum is unstable open
    loop its periodic covariance does not exist to start from: ``continue_from`` names a
    robust task preset of this system whose gait (planned first, unless a warm start is
    given) starts the robust problem instead, orbit and covariance."""

    kind: Literal["passive", "actuated", "robust"] = "passive"
    slope_deg: float = 3.0
    speed: float = 0.0
    torque_max: float = 10.0
    step_time_bounds: tuple[float, float] = (0.3, 1.5)
    guess: tuple[float, float, float, float] = (0.2187, -0.3234, -1.0918, -0.3772)
    guess_step_time: float = 0.735
    min_step: float = 0.1  # m, chosen: a fifth of the published gait's 0.535 m
    noise_intensity: tuple[float, float] = (0.0, 0.0)
    confidence: float = 0.9772  # γ = 2
    friction: float = 1.0  # the twin's foot friction (mjcf/compass_gait/README.md)
    clearance_ahead: float = 0.2  # m: the stepping stones' pit ahead of a foothold (PIT_AHEAD)
    covariance_weight: float = 0.0
    continue_from: str = ""

    def check(self, where: str) -> None:
        w = f"{where}." if where else ""
        require(-10 < self.slope_deg < 20, f"{w}slope_deg", f"need -10 < slope < 20 degrees, "
                f"got {self.slope_deg}")
        lo, hi = self.step_time_bounds
        require(0 < lo < hi, f"{w}step_time_bounds", f"need 0 < min < max, got {[lo, hi]}")
        require(lo <= self.guess_step_time <= hi, f"{w}guess_step_time",
                "lies outside step_time_bounds")
        require(self.torque_max > 0, f"{w}torque_max", "must be positive")
        require(0 < self.min_step < 1, f"{w}min_step", f"need 0 < min_step < 1 m (the leg "
                f"length), got {self.min_step}")
        if self.kind in ("actuated", "robust"):
            require(self.speed > 0, f"{w}speed", f"an {self.kind} gait needs a speed > 0, got "
                    f"{self.speed}")
        if self.kind == "robust":
            require(len(self.noise_intensity) == 2 and min(self.noise_intensity) > 0,
                    f"{w}noise_intensity", "a robust gait needs two positive intensities, "
                    f"got {list(self.noise_intensity)}")
            # the twin injects it on leg a and leg b, which take turns as the stance leg
            require(self.noise_intensity[0] == self.noise_intensity[1], f"{w}noise_intensity",
                    "the stance and swing hinges' intensities must be equal (the legs swap "
                    "roles every step)")
            require(0.5 < self.confidence < 1, f"{w}confidence",
                    f"need 0.5 < confidence < 1, got {self.confidence}")
            require(self.friction > 0, f"{w}friction", "must be positive")
            require(self.covariance_weight >= 0, f"{w}covariance_weight",
                    "must be non-negative")
        require(not self.continue_from or self.kind == "robust", f"{w}continue_from",
                "only a robust gait continues from another")


@dataclass(frozen=True)
class Config:
    task: Task = field(default_factory=Task)
    # the stance phase by multiple shooting (``intervals`` × ``substeps`` RK4 steps) or by
    # collocation (``degree`` Legendre or Radau points per interval)
    transcription: TranscriptionConfig = field(default_factory=lambda: TranscriptionConfig(
        integrator="rk4", intervals=40, substeps=4))
    solver: SolverConfig = field(default_factory=SolverConfig)

    def check(self, where: str) -> None:
        w = f"{where}." if where else ""
        require(self.task.kind != "robust" or self.transcription.method == "multiple_shooting",
                f"{w}transcription.method", "the robust gait needs multiple_shooting (its "
                "covariance follows the shooting intervals' sensitivities)")


CONVENTION = ("absolute leg angles from the vertical just after heel strike, "
              "foot = hip + l (sin θ, −cos θ)")


def build_problem(config: Config) -> Build:
    """The periodic OCP of a configuration: one stance phase ending at the heel strike, whose
    impact lands on the first state; the guess runs from the task's post-impact state to
    the legs swapped and faster."""
    task, ts = config.task, config.transcription
    model = Model(np.deg2rad(task.slope_deg))
    x = ca.SX.sym("x", 4)
    bound = 0.0 if task.kind == "passive" else task.torque_max
    stance = replace(model.stance, intervals=ts.intervals, duration=task.guess_step_time,
                     duration_bounds=tuple(task.step_time_bounds), u_lb=np.full(1, -bound),
                     u_ub=np.full(1, bound))
    T = ca.SX.sym("T")
    chord = 2 * model.leg_length * ca.sin((x[0] - x[1]) / 2)  # post-impact feet apart
    initial = (Constraint("step_length", ca.Function("step", [x, T], [chord], ["x", "T"],
                                                     ["step"]),
                          np.full(1, task.min_step), np.full(1, 2 * model.leg_length)),)
    if task.kind != "passive":
        initial += (Constraint("speed", ca.Function("speed", [x, T], [chord / T], ["x", "T"],
                                                    ["speed"]),
                               np.full(1, task.speed), np.full(1, task.speed)),)
    problem = Problem(f"{NAME}/{task.kind}", STATE_NAMES, ("hip_torque",), (stance,),
                      np.full(4, -np.inf), np.full(4, np.inf), initial=initial, periodic=True,
                      convention=CONVENTION)
    x0 = np.asarray(task.guess, dtype=float)
    xT = np.array([x0[1], x0[0], 1.4 * x0[2], 4.8 * x0[3]])  # the legs swapped, faster
    s_ = np.linspace(0.0, 1.0, ts.intervals + 1)[:, None]
    guess = Guess((1 - s_) * x0 + s_ * xT, np.zeros((ts.intervals, 1)), task.guess_step_time)
    return Build(problem, {"stance": guess})


def stages(config: Config) -> tuple[Stage, ...]:
    """A robust gait is planned in stages: its nominal optimum (the ``actuated`` task with the
    same numbers, kept beside it for comparison), then the robust problem from that orbit and
    its covariance — after, where ``continue_from`` names one, a robust preset of this system
    planned first, whose gait starts both instead (at an unstable nominal optimum no periodic
    covariance exists to start from)."""
    task = config.task
    if task.kind != "robust":
        return (Stage("plan", config),)
    nominal = replace(config, task=replace(task, kind="actuated", continue_from=""))
    out: tuple[Stage, ...] = ()
    if task.continue_from:
        start = SYSTEM.load_config(task.continue_from)
        if start.task.kind != "robust" or start.task.continue_from:
            raise ConfigError(f"task.continue_from: {task.continue_from!r} must be a robust "
                              "task that does not continue from another")
        if start.transcription.intervals != config.transcription.intervals:
            raise ConfigError(f"task.continue_from: {task.continue_from!r} has "
                              f"{start.transcription.intervals} intervals, this task "
                              f"{config.transcription.intervals}")
        out = (Stage(task.continue_from, continue_from=task.continue_from),)
    return (*out, Stage("nominal", nominal, keep=True),
            Stage("robust", config, robust=robustness))


def robustness(config: Config, nominal_states: np.ndarray):
    """The noise model and chance constraints of a robust task; the clearance nodes are those
    where the nominal gait's swing foot is more than ``clearance_ahead`` in front."""
    from planner.config import to_dict
    from planner.ocp.robust import ChanceConstraint, Robust

    task = config.task
    model = Model(np.deg2rad(task.slope_deg))
    fns = chance_functions(to_dict(task))
    N = len(nominal_states) - 1
    every = tuple(range(N + 1))
    along = [float(model.swing_foot(xk)[0]) for xk in nominal_states]
    ahead = tuple(k for k in range(N) if along[k] > task.clearance_ahead)
    nodes = {"normal_force": every, "friction_downhill": every, "friction_uphill": every,
             "swing_clearance": ahead}
    chance = tuple(ChanceConstraint(name, "stance", fns[name], nodes[name]) for name in fns)
    return Robust({"stance": model.ode_noise}, np.asarray(task.noise_intensity, dtype=float),
                  task.confidence, chance, task.covariance_weight)


# -- the twin ----------------------------------------------------------------------------------

PIT_BEHIND, PIT_AHEAD = 0.3, 0.2  # m along the slope, around the other leg's footholds
STONE_DEPTH = 0.1  # m
LANES = (0.1, -0.1)  # m: leg a, leg b


def stepping_stones(spec: mujoco.MjSpec, slope: float, step: float, n: int) -> None:
    """Two-lane stepping stones against scuffing: in the rigid model the straight swing leg's
    foot passes up to 3.5 mm below the slope between 0.26 m behind and 0.02 m ahead of the
    stance foot, so each lane (y = ±0.1 m, one per leg) is a row of stones with a pit from
    0.3 m behind to 0.2 m ahead of every foothold of the *other* leg; stance feet only ever
    touch stones. Footholds are k·step along the slope (k = −1 … n+1), leg a on even k."""
    along = np.array([np.cos(slope), 0.0, -np.sin(slope)])
    normal = np.array([np.sin(slope), 0.0, np.cos(slope)])
    for k in range(-1, n + 2):
        lane = LANES[k % 2]
        start, stop = (k - 1) * step + PIT_AHEAD, (k + 1) * step - PIT_BEHIND
        centre = (start + stop) / 2 * along + np.array([0.0, lane, 0.0]) \
            - STONE_DEPTH / 2 * normal
        g = spec.worldbody.add_geom(name=f"stone_{k + 1}", type=mujoco.mjtGeom.mjGEOM_BOX,
                                    size=[(stop - start) / 2, 0.05, STONE_DEPTH / 2],
                                    pos=centre, euler=[0.0, slope, 0.0])
        g.contype, g.conaffinity = 0, 1
        g.rgba = [0.55, 0.5, 0.45, 1.0]


def step_chord(x_minus, leg_length: float = 1.0) -> float:
    """Distance between the feet at a heel strike."""
    return float(2 * leg_length * np.sin((x_minus[1] - x_minus[0]) / 2))


def heel_strikes(trace) -> list[tuple[int, int]]:
    """(step, foot 0 = leg a / 1 = leg b) of every heel strike of a replay: the touchdowns of
    the twin's phase-reset geoms (``foot_a``, ``foot_b``), each after more than the twin's
    ``airborne_s`` in the air, as the replay found them."""
    return list(trace.touchdowns)


def gait_metrics(plan, trace, m: mujoco.MjModel) -> dict:
    """Steps walked, fall, per-step heel-strike state error against the plan's pre-impact
    state, and the step-period error."""
    cycles = max(round(trace.plan_steps / (trace.steps_per_interval * len(plan.controls))), 1)
    strikes = heel_strikes(trace)
    a = m.jnt_qposadr[m.joint("leg_a").id], m.jnt_qposadr[m.joint("leg_b").id]
    va = m.jnt_dofadr[m.joint("leg_a").id], m.jnt_dofadr[m.joint("leg_b").id]
    x_minus = plan.states[-1]
    errors, times, states = [], [], []
    for k, foot in strikes:
        stance = 1 - foot
        th = -trace.qpos[k, list(a)]
        w = -trace.qvel[k, list(va)]
        state = np.array([th[stance], th[foot], w[stance], w[foot]])
        errors.append(np.abs(state - x_minus))
        states.append(state)
        times.append(trace.t[k])
    slope = np.deg2rad(plan.config["task"]["slope_deg"])
    hip = trace.xpos[:, 0, :]  # the twin's first drawn body is the hip
    height = hip[:, 0] * np.sin(slope) + hip[:, 2] * np.cos(slope)
    fallen = np.flatnonzero(height < 0.7 * 1.0)
    errors = np.array(errors).reshape(-1, 4)
    return {
        **_chance_in_twin(plan, trace, m, strikes),
        "steps_planned": cycles, "steps_walked": len(strikes),
        "missing_steps": max(cycles - len(strikes), 0),
        "fell_at_s": float(trace.t[fallen[0]]) if len(fallen) else None,
        "max_heel_strike_angle_error": float(errors[:, :2].max()) if len(errors) else
        float("inf"),
        "max_heel_strike_rate_error": float(errors[:, 2:].max()) if len(errors) else
        float("inf"),
        "step_period_error": float(abs(np.mean(np.diff(times)) - plan.horizon))
        if len(times) > 1 else float("inf"),
        "heel_strike_times_s": [float(t) for t in times],
        # per strike |state − planned pre-impact state|, in the plan's state order
        "heel_strike_errors": errors.tolist(),
        "heel_strike_states": [x.tolist() for x in states],  # the pre-impact states themselves
    }


def chance_functions(task: dict) -> dict:
    """The robust task's constraint functions h(x, u) ≥ 0 for a task table (a plan's config)."""
    model = Model(np.deg2rad(task["slope_deg"]))
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 1)
    nt = model.contact_force(x, u)
    mu = task.get("friction", 1.0)
    return {"normal_force": ca.Function("n", [x, u], [nt[0]]),
            "friction_downhill": ca.Function("fd", [x, u], [mu * nt[0] - nt[1]]),
            "friction_uphill": ca.Function("fu", [x, u], [mu * nt[0] + nt[1]]),
            "swing_clearance": ca.Function("c", [x, u], [model.swing_foot(x)[1]])}


def _chance_in_twin(plan, trace, m: mujoco.MjModel, strikes) -> dict:
    """The plan's chance constraints evaluated on the twin's states: in every step the twin
    walked, at the constraint's nodes timed from that step's own heel strike, in that step's
    labels, with the hip torque the twin applied. Counts per node (samples, violations). A
    step that ends (the next heel strike) before a clearance node violates the clearance there:
    the swing foot met the ground that early, which in the twin ends the step instead of
    showing a foot below the slope."""
    nodes = plan.extra.get("chance_constraints")
    if not nodes:
        return {}
    fns = chance_functions(plan.config["task"])
    a = [m.jnt_qposadr[m.joint(j).id] for j in ("leg_a", "leg_b")]
    va = [m.jnt_dofadr[m.joint(j).id] for j in ("leg_a", "leg_b")]
    motors = [m.actuator(n).id for n in ("hip_a", "hip_b")]
    h = plan.horizon / len(plan.controls)
    starts = [(0, 0)] + [(k, foot) for k, foot in strikes]  # (step, stance leg) of each step
    ends = [k for k, _ in strikes] + [len(trace.t) - 1]
    out = {name: {"nodes": list(ns), "samples": [0] * len(ns), "violations": [0] * len(ns)}
           for name, ns in nodes.items()}
    dt = trace.timestep
    for (k0, stance), k1 in zip(starts, ends, strict=True):
        swing = 1 - stance
        for name, ns in nodes.items():
            for i, n in enumerate(ns):
                k = k0 + round(n * h / dt)
                if k >= len(trace.ctrl) or (k >= k1 and k1 == len(trace.t) - 1):
                    continue  # past the end of the replay
                if k >= k1:  # the step ended first: the swing foot reached the ground early
                    if name == "swing_clearance":
                        out[name]["samples"][i] += 1
                        out[name]["violations"][i] += 1
                    continue
                th, w = -trace.qpos[k, a], -trace.qvel[k, va]
                x = [th[stance], th[swing], w[stance], w[swing]]
                u = trace.ctrl[k, motors[stance]]
                out[name]["samples"][i] += 1
                out[name]["violations"][i] += int(float(fns[name](x, u)) < 0)
    return {"chance_in_twin": out}


@cache  # immutable, and every draw of a campaign asks for it
def twin(rotation: str = "quat") -> Twin:
    """How a gait plan drives the twin: leg a is the stance leg of the plan's first step; the
    hip torque alternates between the hinges as the legs swap."""
    model = Model()

    def joints_of_state(x):
        q, v = (np.array(ca.DM(e)).ravel() for e in model.floating(ca.DM(np.asarray(x,
                                                                                      float))))
        return {"x": ([q[0]], [v[0]]), "z": ([q[1]], [v[1]]), "leg_a": ([q[2]], [v[2]]),
                "leg_b": ([q[3]], [v[3]])}

    def state_of_joints(j, cycle=0):
        st, sw = ("leg_a", "leg_b") if cycle % 2 == 0 else ("leg_b", "leg_a")
        return np.array([-j[st][0][0], -j[sw][0][0], -j[st][1][0], -j[sw][1][0]])

    def actuators_of_control(u, cycle=0):
        tau = float(u[0]) if cycle % 2 == 0 else -float(u[0])
        return {"hip_a": tau, "hip_b": -tau}

    def terrain(spec, plan, cycles):
        slope = np.deg2rad(plan.config["task"]["slope_deg"])
        step = step_chord(plan.states[-1], model.leg_length)
        stepping_stones(spec, slope, step, cycles + 1)
        return [{"stepping_stones": cycles + 4, "step_m": step}]

    errors = {
        # the first step on the plan's grid; later steps are judged at their heel strikes
        "leg_angles": (lambda Xp, Xs: np.abs(Xs[:, :2] - Xp[:, :2]).max(axis=1), 0.01, "rad"),
    }
    # chosen: every planned step walked; heel strikes within 10 mrad and 0.2 rad/s of the plan
    # (measured on the passive gait: 4.0 mrad, 0.097 rad/s over 60 steps); the period within
    # 2 ms (measured 0.5 ms)
    criteria = (Criterion("missing_steps", 0.0, "steps"),
                Criterion("max_heel_strike_angle_error", 0.01, "rad"),
                Criterion("max_heel_strike_rate_error", 0.2, "rad/s"),
                Criterion("step_period_error", 0.002, "s"))
    return Twin(joints_of_state, state_of_joints, actuators_of_control,
                bodies=("hip", "leg_a", "leg_b"), errors=errors, criteria=criteria,
                terrain=terrain, metrics=gait_metrics,
                metric_names=("missing_steps", "max_heel_strike_angle_error",
                              "max_heel_strike_rate_error", "step_period_error"),
                phase_reset=("foot_a", "foot_b"),
                model_monte_carlo=monte_carlo)


SYSTEM = register(System(
    name=NAME, summary="planar compass-gait biped, passive and actuated gaits (thesis ch. 7)",
    config_class=Config, build=build_problem, mjcf=MJCF, stages=stages, twin=twin))


def monte_carlo(plan, intensity: float, draws: int, steps: int, seed: int = 0,
                dt: float = 2e-4, airborne_s: float = 0.2) -> dict:
    """The analytic model's own Monte Carlo of a gait plan under white-noise torques of
    ``intensity`` W on both hinges: every draw starts at the plan's first state, replays its
    controls from each heel strike (as the twin's replay does), and integrates RK4 steps of
    ``dt`` with an Euler–Maruyama impulse B ξ √(W dt) after each; a strike is the guard
    crossed with the feet at least the task's ``min_step`` apart, more than ``airborne_s`` into
    the step; a walker whose hip drops below 0.7 of the leg length has fallen. Returns the
    pre-impact states of every strike (``states``: draws × steps × 4, NaN where a draw fell
    short), each step's duration (``durations``: draws × steps) and, for a plan with chance
    constraints, the swing clearance's violations counted as the twin counts them
    (``chance``, as ``chance_in_twin``): a step that ends before a clearance node violates it
    there — the rigid model's swing foot reaches the slope only at the strike, so that is the
    only way it can."""
    model = Model(np.deg2rad(plan.config["task"]["slope_deg"]))
    x, u, w = ca.SX.sym("x", 4), ca.SX.sym("u", 1), ca.SX.sym("w", 2)
    rk4 = integrator("rk4", model.ode, StateLayout(4, "quat", ()))
    B = ca.jacobian(model.ode_noise(x, u, w), w)
    step = ca.Function("step", [x, u, w], [rk4(x, u, dt)[0]
                                            + ca.substitute(B, w, ca.DM.zeros(2)) @ w])
    step = step.map(draws)
    impact = model.impact.map(draws)
    guard = np.deg2rad(plan.config["task"]["slope_deg"]) * 2
    min_step = plan.config["task"].get("min_step", 0.1)
    h = plan.horizon / len(plan.controls)
    rng = np.random.default_rng(seed)
    X = np.tile(np.asarray(plan.states[0], dtype=float)[:, None], (1, draws))
    since = np.zeros(draws)
    count = np.zeros(draws, dtype=int)
    out = np.full((draws, steps, 4), np.nan)
    durations = np.full((draws, steps), np.nan)
    limit = int(np.ceil(steps * plan.horizon * 1.5 / dt))
    for _ in range(limit):
        if (count >= steps).all():
            break
        idx = np.minimum((since / h).astype(int), len(plan.controls) - 1)
        U = np.asarray(plan.controls)[idx, 0][None, :]
        xi = rng.normal(size=(2, draws)) * np.sqrt(intensity * dt)
        X_new = np.array(step(X, U, xi))
        since += dt
        g = X_new[0] + X_new[1] + guard
        # a strike: the guard met with the feet at least min_step apart (with the legs nearly
        # together it is the rigid swing foot passing through the slope, not a strike)
        chord = 2 * model.leg_length * np.sin((X_new[1] - X_new[0]) / 2)
        struck = (g <= 0) & (chord >= min_step) & (since > airborne_s) & (count < steps)
        down = np.cos(X_new[0] + guard / 2) < 0.7  # the hip below 0.7 l: fallen
        count[down & (count < steps)] = steps  # no more strikes for a fallen walker
        if struck.any():
            live = np.flatnonzero(struck)
            out[live, count[live]] = X_new[:, live].T
            durations[live, count[live]] = since[live]
            X_new[:, live] = np.array(impact(X_new))[:, live]
            count[live] += 1
            since[live] = 0.0
        X = X_new
    chance = {}
    nodes = (plan.extra.get("chance_constraints") or {}).get("swing_clearance")
    if nodes:
        done = durations[np.isfinite(durations)]
        times = np.asarray(nodes) * h
        chance["swing_clearance"] = {
            "nodes": list(nodes), "samples": [int(done.size)] * len(nodes),
            "violations": [int(np.sum(done < t - dt / 2)) for t in times]}
    return {"states": out, "durations": durations, "chance": chance}
