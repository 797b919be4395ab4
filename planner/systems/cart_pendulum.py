"""A differential-drive cart carrying a spherical pendulum (thesis chapter 4).

The analytic model is the twin's own kinematic tree (``mjcf/cart_pendulum``), read by the MJCF
reader with the wheel suspensions welded at rest: chassis (slide x, slide y, hinge yaw), two
wheels spinning about the chassis's lateral axis, and the pendulum on a ball joint. The wheels
roll without slipping, so the tree's velocities are v = G(ψ) ν with independent velocities
ν = (forward speed s, yaw rate ψ̇, pendulum ω_b):

    ẋ = s cos ψ,  ẏ = s sin ψ  (no lateral slip),   φ̇_left = (s − b ψ̇)/r,  φ̇_right = (s + b ψ̇)/r

with r the wheel radius and b half the track. Projecting the tree's dynamics onto these (the
rolling constraint forces do no work along G) gives

    Gᵀ M G ν̇ = Gᵀ (τ − b(q, G ν) − M Ġ ν),      Gᵀ τ = (F, τ_ψ, 0, 0, 0),

where the plan's inputs, a driving force F and a yaw torque τ_ψ, are produced in the twin by the
wheel motors  τ_left = r (F/2 − τ_ψ/(2b)),  τ_right = r (F/2 + τ_ψ/(2b))  (``wheel_torques``).
The state is (x, y, ψ, pendulum orientation, s, ψ̇, ω_b) with the orientation a quaternion or a
DCM; the wheel angles are cyclic and left out.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache, cached_property
from pathlib import Path
from typing import Literal

import casadi as ca
import mujoco
import numpy as np

import mjcf
from planner.config import require
from planner.errors import ConfigError
from planner.integrators import RotationBlock, StateLayout
from planner.lie import quat, so3
from planner.multibody import load_mjcf
from planner.multibody.dynamics import rotation_rate
from planner.ocp import Phase, Problem, axis_equals, state_equals
from planner.ocp.problem import Build, Guess
from planner.ocp.settings import SolverConfig, TranscriptionConfig
from planner.systems import Criterion, System, Twin, register

NAME = "cart_pendulum"
PHASE = "rolling"  # the one phase: both wheels on the ground
MJCF = mjcf.path(NAME)
WELD = ("mount_left", "mount_right")  # suspensions at rest: they move only vertically
PENDULUM_AXIS = (0.0, 0.0, -1.0)  # the rod, from the pivot to the bob, in the pendulum frame


@dataclass(frozen=True)
class Task:
    """What to plan. ``start_rotvec`` is the pendulum's start orientation as a rotation vector
    (zero: hanging); ``large_rotation`` draws it uniformly on SO(3) from ``seed``."""

    kind: Literal["swing_up", "large_rotation"] = "swing_up"
    horizon: float = 4.0
    free_time: bool = False
    time_bounds: tuple[float, float] = (1.0, 10.0)
    time_weight: float = 0.0
    start_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    goal_pose: tuple[float, float, float] = (1.0, 0.0, 0.0)
    start_rotvec: tuple[float, float, float] = (0.0, 0.0, 0.0)
    seed: int = 0
    force_max: float = 20.0
    torque_max: float = 5.0
    force_weight: float = 1.0
    torque_weight: float = 1.0
    # the naive guess's pendulum rates: those of its constant-rate turn, or zero; "auto" takes
    # the first for multiple shooting and the second for collocation (README, "Known limits")
    guess_rates: Literal["auto", "consistent", "zero"] = "auto"

    def check(self, where: str) -> None:
        w = f"{where}." if where else ""
        require(self.horizon > 0, f"{w}horizon", f"must be positive, got {self.horizon}")
        lo, hi = self.time_bounds
        require(0 < lo < hi, f"{w}time_bounds", f"need 0 < min < max, got {list(self.time_bounds)}")
        if self.free_time:
            require(lo <= self.horizon <= hi, f"{w}horizon",
                    f"the initial horizon {self.horizon} lies outside time_bounds")
        require(self.force_max > 0, f"{w}force_max", f"must be positive, got {self.force_max}")
        require(self.torque_max > 0, f"{w}torque_max", f"must be positive, got {self.torque_max}")
        require(self.force_weight >= 0 and self.torque_weight >= 0, f"{w}force_weight",
                "weights must be non-negative")
        require(self.time_weight >= 0, f"{w}time_weight", "must be non-negative")


@dataclass(frozen=True)
class Config:
    """A resolved plan configuration: ``[task]``, ``[transcription]``, ``[solver]``."""

    task: Task = field(default_factory=Task)
    transcription: TranscriptionConfig = field(default_factory=TranscriptionConfig)
    solver: SolverConfig = field(default_factory=SolverConfig)


def random_rotation(seed: int) -> np.ndarray:
    """A quaternion uniform on SO(3) (normalised Gaussian 4-vector), from ``seed``."""
    q = np.random.default_rng(seed).normal(size=4)
    return q / np.linalg.norm(q)


class Model:
    """The reduced cart–pendulum dynamics in ``rotation`` form, built from the twin's MJCF."""

    def __init__(self, rotation: Literal["quat", "dcm"] = "quat", path: Path = MJCF):
        self.rotation = rotation
        self.path = Path(path)
        self.tree = load_mjcf(self.path, weld=WELD, rotation=rotation)
        m = mujoco.MjModel.from_xml_path(str(self.path))
        self.wheel_radius = float(m.geom_size[m.geom("tyre_left").id][0])
        self.half_track = float(m.body_pos[m.body("mount_left").id][1])
        right_r = float(m.geom_size[m.geom("tyre_right").id][0])
        right_b = -float(m.body_pos[m.body("mount_right").id][1])
        if (right_r, right_b) != (self.wheel_radius, self.half_track):
            raise ConfigError(f"{self.path}: the two wheels must be symmetric")
        names = [j.name for j in self.tree.spec.joints]
        if names != ["x", "y", "yaw", "spin_left", "spin_right", "pivot"]:
            raise ConfigError(f"{self.path}: unexpected joints {names}")
        self.n_rot = 4 if rotation == "quat" else 9
        rot_names = (["q_w", "q_x", "q_y", "q_z"] if rotation == "quat" else
                     [f"R_{i}{j}" for i in range(3) for j in range(3)])
        self.state_names = ("x", "y", "yaw", *rot_names, "speed", "yaw_rate", "w_x", "w_y",
                            "w_z")
        self.control_names = ("force", "yaw_torque")
        self.nx = len(self.state_names)
        self.layout = StateLayout(self.nx, rotation, (RotationBlock(
            slice(3, 3 + self.n_rot), slice(5 + self.n_rot, 8 + self.n_rot)),))

    def wheel_torques(self, force, yaw_torque):
        """(τ_left, τ_right) on the wheel joints that produce (F, τ_ψ) on the rolling cart."""
        r, b = self.wheel_radius, self.half_track
        return r * (force / 2 - yaw_torque / (2 * b)), r * (force / 2 + yaw_torque / (2 * b))

    def velocity_basis(self, yaw):
        """G(ψ): tree velocities (ẋ, ẏ, ψ̇, φ̇_l, φ̇_r, ω) = G ν for ν = (s, ψ̇, ω)."""
        r, b = self.wheel_radius, self.half_track
        c, s = ca.cos(yaw), ca.sin(yaw)
        G = ca.SX.zeros(8, 5)
        G[0, 0], G[1, 0], G[2, 1] = c, s, 1
        G[3, 0], G[3, 1], G[4, 0], G[4, 1] = 1 / r, -b / r, 1 / r, b / r
        G[5:8, 2:5] = ca.SX.eye(3)
        return G

    def tree_state(self, x):
        """Tree coordinates and velocities (q, v) of a state (wheel angles zero: they are
        cyclic, the wheels being axisymmetric)."""
        n = self.n_rot
        q = ca.vertcat(x[0:3], 0, 0, x[3:3 + n])
        nu = x[3 + n:]
        return q, self.velocity_basis(x[2]) @ nu

    @cached_property
    def ode(self) -> ca.Function:
        x, u = ca.SX.sym("x", self.nx), ca.SX.sym("u", 2)
        n = self.n_rot
        yaw, rot = x[2], x[3:3 + n]
        nu = x[3 + n:]
        speed, yaw_rate, w = nu[0], nu[1], nu[2:5]
        dyn = self.tree.dynamics
        q, v = self.tree_state(x)
        G = self.velocity_basis(yaw)
        Gdot_nu = ca.vertcat(-ca.sin(yaw) * yaw_rate * speed, ca.cos(yaw) * yaw_rate * speed,
                             ca.SX.zeros(6))
        M = dyn.mass_matrix(q)
        rhs = ca.vertcat(u[0], u[1], ca.SX.zeros(3)) - G.T @ (dyn.bias_forces(q, v) + M @ Gdot_nu)
        D, LT, perm = ca.ldl(G.T @ M @ G)  # the reduced mass matrix is positive definite
        nu_dot = ca.ldl_solve(rhs, D, LT, perm)
        xdot = ca.vertcat(speed * ca.cos(yaw), speed * ca.sin(yaw), yaw_rate,
                          rotation_rate(rot, w, self.rotation), nu_dot)
        return ca.Function("cart_pendulum_ode", [x, u], [ca.cse(xdot)], ["x", "u"], ["xdot"])

    @cached_property
    def energy(self) -> ca.Function:
        """Kinetic and potential energy of a state (the tree's, at v = G ν)."""
        x = ca.SX.sym("x", self.nx)
        q, v = self.tree_state(x)
        dyn = self.tree.dynamics
        return ca.Function("energy", [x], [dyn.kinetic_energy(q, v), dyn.potential_energy(q)],
                           ["x"], ["T", "U"])

    def rotation_coords(self, q_wxyz) -> np.ndarray:
        """Orientation coordinates of a unit quaternion in this model's form."""
        q = np.asarray(q_wxyz, dtype=float)
        return q if self.rotation == "quat" else so3.to_vec(quat.to_dcm(q))

    def state(self, pose, q_wxyz, speed=0.0, yaw_rate=0.0, w=(0.0, 0.0, 0.0)) -> np.ndarray:
        return np.concatenate([np.asarray(pose, dtype=float), self.rotation_coords(q_wxyz),
                               [speed, yaw_rate], np.asarray(w, dtype=float)])


def start_orientation(task: Task) -> np.ndarray:
    if task.kind == "large_rotation":
        return random_rotation(task.seed)
    return quat.exp(np.asarray(task.start_rotvec, dtype=float))


def upright_rotation(q0: np.ndarray, yaw0: float) -> np.ndarray:
    """The rotation vector (world frame) of the smallest rotation bringing the rod of an
    orientation ``q0`` upright. A rod hanging straight down is swung along the cart's heading
    ``yaw0`` (about the cart's lateral axis), the way a cart that cannot slide sideways can
    pump it."""
    a = quat.act(q0, np.array(PENDULUM_AXIS))
    up = np.array([0.0, 0.0, 1.0])
    axis = np.cross(a, up)
    s = np.linalg.norm(axis)
    angle = np.arctan2(s, a @ up)
    if s < 1e-9:
        return np.array([-np.sin(yaw0), np.cos(yaw0), 0.0]) * angle
    return axis / s * angle


def build_problem(config: Config) -> tuple[Problem, np.ndarray, np.ndarray, Model]:
    """The OCP of a configuration, with its naive initial guess (X, U), and the model."""
    task, tr = config.task, config.transcription
    model = Model(tr.rotation)
    nx, N = model.nx, tr.intervals
    q0 = start_orientation(task)
    x0 = model.state(task.start_pose, q0)
    n = model.n_rot
    block = model.layout.blocks[0]
    upright, upright_sign = axis_equals("final_upright", nx, block, tr.rotation, PENDULUM_AXIS,
                                        (0.0, 0.0, 1.0))
    final = (
        state_equals("final_pose", nx, range(3), task.goal_pose),
        state_equals("final_rest", nx, range(3 + n, nx), np.zeros(5)),
        upright, upright_sign,
    )
    # A unit quaternion's components lie in [-1, 1]; the looser box keeps collocation's iterates
    # near the unit sphere (without it the default swing-up by collocation hit 1000 iterations;
    # with it, 74) and is never active at a solution. On DCM entries the same box made
    # collocation fail, so DCMs stay unbounded.
    x_lb = np.full(nx, -np.inf)
    if tr.rotation == "quat":
        x_lb[3:3 + n] = -1.2
    x_, u_ = ca.SX.sym("x", nx), ca.SX.sym("u", 2)
    effort = (task.force_weight * (u_[0] / task.force_max) ** 2
              + task.torque_weight * (u_[1] / task.torque_max) ** 2)
    phase = Phase(
        PHASE, model.ode, N, task.horizon,
        ca.Function("effort", [x_, u_], [effort], ["x", "u"], ["l"]),
        u_lb=np.array([-task.force_max, -task.torque_max]),
        u_ub=np.array([task.force_max, task.torque_max]),
        duration_bounds=tuple(task.time_bounds) if task.free_time else None,
        contacts=("tyre_left", "tyre_right"))
    problem = Problem(
        name=f"{NAME}/{task.kind}", state_names=model.state_names,
        control_names=model.control_names, phases=(phase,), x_lb=x_lb, x_ub=-x_lb,
        layout=model.layout, initial=(state_equals("initial_state", nx, range(nx), x0),),
        final=final, time_weight=task.time_weight)
    # naive guess: poses interpolated linearly, the pendulum turned along the shortest way to
    # upright at a constant rate, the cart's speeds zero, the pendulum's rates per guess_rates
    s = np.linspace(0.0, 1.0, N + 1)
    phi = upright_rotation(q0, task.start_pose[2])
    X = np.zeros((N + 1, nx))
    X[:, 0:3] = np.outer(1 - s, task.start_pose) + np.outer(s, task.goal_pose)
    for k in range(N + 1):
        X[k, 3:3 + n] = model.rotation_coords(quat.product(quat.exp(s[k] * phi), q0))
    rates = task.guess_rates
    if rates == "auto":
        rates = "zero" if tr.method == "collocation" else "consistent"
    if rates == "consistent":  # the body angular velocity of that constant-rate turn
        X[:, nx - 3:] = quat.to_dcm(q0).T @ phi / task.horizon
    U = np.zeros((N, 2))
    return problem, X, U, model


@cache  # immutable, and every draw of a campaign asks for it
def twin(rotation: Literal["quat", "dcm"] = "quat") -> Twin:
    """How plans in ``rotation`` form drive the MJCF twin (DESIGN.md, "System")."""
    model = Model(rotation)
    r, b, n = model.wheel_radius, model.half_track, model.n_rot

    def joints_of_state(x):
        x = np.asarray(x, dtype=float)
        yaw, speed, yaw_rate = x[2], x[3 + n], x[4 + n]
        rot = x[3:3 + n]
        q = rot / np.linalg.norm(rot) if rotation == "quat" else \
            quat.from_dcm(so3.from_vec(rot))
        return {
            "x": ([x[0]], [speed * np.cos(yaw)]), "y": ([x[1]], [speed * np.sin(yaw)]),
            "yaw": ([yaw], [yaw_rate]),
            # the suspensions start at their rest position (they are welded in the model), the
            # wheels at angle zero (cyclic) spinning as rolling demands
            "suspension_left": ([0.0], [0.0]), "suspension_right": ([0.0], [0.0]),
            "spin_left": ([0.0], [(speed - b * yaw_rate) / r]),
            "spin_right": ([0.0], [(speed + b * yaw_rate) / r]),
            "pivot": (np.asarray(q, dtype=float), x[5 + n:8 + n]),
        }

    def state_of_joints(j, cycle=0):
        yaw = float(j["yaw"][0][0])
        vx, vy = float(j["x"][1][0]), float(j["y"][1][0])
        q = np.asarray(j["pivot"][0], dtype=float)
        q = q / np.linalg.norm(q)
        return np.concatenate([[j["x"][0][0], j["y"][0][0], yaw], model.rotation_coords(q),
                               [vx * np.cos(yaw) + vy * np.sin(yaw), j["yaw"][1][0]],
                               j["pivot"][1]])

    def actuators_of_control(u, cycle=0):
        left, right = model.wheel_torques(float(u[0]), float(u[1]))
        return {"drive_left": left, "drive_right": right}

    def rod(X):
        """World direction of the rod at each state (T × 3)."""
        X = np.atleast_2d(X)
        out = np.empty((len(X), 3))
        for k, x in enumerate(X):
            rot = x[3:3 + n]
            R = quat.to_dcm(rot / np.linalg.norm(rot)) if rotation == "quat" else \
                so3.from_vec(rot)
            c, s_ = np.cos(x[2]), np.sin(x[2])
            Rz = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
            out[k] = Rz @ np.asarray(R) @ np.array(PENDULUM_AXIS)
        return out

    def rod_angle(Xp, Xs):
        cos = np.clip(np.sum(rod(Xp) * rod(Xs), axis=1), -1.0, 1.0)
        return np.arccos(cos)

    errors = {
        # tolerances chosen: 5 cm and 0.1 rad are where the cart would miss a 1 m goal visibly
        # and the rod (0.6 m) would be off by 6 cm at the bob
        "position": (lambda Xp, Xs: np.hypot(*(Xs[:, :2] - Xp[:, :2]).T), 0.05, "m"),
        "heading": (lambda Xp, Xs: np.abs(np.angle(np.exp(1j * (Xs[:, 2] - Xp[:, 2])))), 0.1,
                    "rad"),
        "rod_angle": (rod_angle, 0.1, "rad"),
    }
    # Default criteria (chosen; README "Validation"): the cart stays within 5 cm and 0.1 rad of
    # its path all along; the rod, open-loop unstable near upright (e-folding time ≈ 0.23 s,
    # the 1.44 s small-swing period over 2π), keeps an RMS error under 0.15 rad and ends within
    # 0.8 rad (46°) of the planned direction, still above the horizontal.
    criteria = (
        Criterion("max_position_error", 0.05, "m"),
        Criterion("max_heading_error", 0.1, "rad"),
        Criterion("rms_rod_angle_error", 0.15, "rad"),
        Criterion("final_rod_angle_error", 0.8, "rad"),
    )
    return Twin(joints_of_state, state_of_joints, actuators_of_control,
                bodies=("chassis", "wheel_left", "wheel_right", "pendulum"), errors=errors,
                criteria=criteria)


def _build(config: Config) -> Build:
    problem, X, U, _ = build_problem(config)
    return Build(problem, {PHASE: Guess(X, U, config.task.horizon)})


SYSTEM = register(System(
    name=NAME, summary="differential-drive cart with a spherical pendulum (thesis ch. 4)",
    config_class=Config, build=_build, mjcf=MJCF, twin=twin))
