"""A differential-drive cart carrying a spherical pendulum (thesis chapter 4): the model.

The analytic model is the twin's own kinematic tree (``mjcf/cart_pendulum``), read by the MJCF
reader with the wheel suspensions welded at rest: chassis (slide x, slide y, hinge yaw), two
wheels spinning about the chassis's lateral axis, and the pendulum on a ball joint. The wheels
roll without slipping, so the tree's velocities are v = G(ψ) ν with independent velocities
ν = (forward speed s, yaw rate ψ̇, pendulum ω_b):

    ẋ = s cos ψ,  ẏ = s sin ψ  (no lateral slip),   φ̇_left = (s − b ψ̇)/r,  φ̇_right = (s + b ψ̇)/r

with r the wheel radius and b half the track. Projecting the tree's dynamics onto these (the
rolling constraint forces do no work along G; ``planner.multibody.contact``) gives

    Gᵀ M G ν̇ = Gᵀ (τ − b(q, G ν) − M Ġ ν),      Gᵀ τ = (F, τ_ψ, 0, 0, 0),

where the plan's inputs, a driving force F and a yaw torque τ_ψ, are produced in the twin by the
wheel motors  τ_left = r (F/2 − τ_ψ/(2b)),  τ_right = r (F/2 + τ_ψ/(2b))  (``wheel_torques``).
The state is (x, y, ψ, pendulum orientation, s, ψ̇, ω_b) with the orientation a quaternion or a
DCM; the wheel angles are cyclic and left out.
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path
from typing import Literal

import casadi as ca
import mujoco
import numpy as np

import mjcf
from planner.errors import ConfigError
from planner.integrators import RotationBlock, StateLayout
from planner.lie import quat, so3
from planner.multibody import load_mjcf
from planner.multibody.contact import reduced_accelerations
from planner.multibody.dynamics import rotation_rate

NAME = "cart_pendulum"
PHASE = "rolling"  # the one phase: both wheels on the ground
MJCF = mjcf.path(NAME)
WELD = ("mount_left", "mount_right")  # suspensions at rest: they move only vertically
PENDULUM_AXIS = (0.0, 0.0, -1.0)  # the rod, from the pivot to the bob, in the pendulum frame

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
        nu_dot = reduced_accelerations(M, G, rhs, "ldl")  # Gᵀ M G is positive definite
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
