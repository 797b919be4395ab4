"""The cart-pendulum's tasks: swing-up and large rotations, as one-phase OCPs with their naive
guess.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import casadi as ca
import numpy as np

from planner.config import require, require_horizon
from planner.lie import quat
from planner.ocp import Phase, Problem, axis_equals, state_equals
from planner.ocp.problem import Build, Guess
from planner.ocp.settings import SolverConfig, TranscriptionConfig
from planner.systems.cart_pendulum.model import (
    NAME,
    PENDULUM_AXIS,
    PHASE,
    Model,
    random_rotation,
)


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
        require_horizon(w, self.horizon, self.free_time, self.time_bounds)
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


def _build(config: Config) -> Build:
    problem, X, U, _ = build_problem(config)
    return Build(problem, {PHASE: Guess(X, U, config.task.horizon)})
