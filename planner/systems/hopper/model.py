"""The planar one-legged hopper (thesis chapter 5), read from the twin's MJCF (``mjcf/hopper``).

Coordinates are the tree's: q = (x, z, θ, r) — the body's horizontal and vertical position, the
leg's angle from the vertical (positive swings the foot backwards: the foot is at
(x − r sin θ, z − r cos θ)) and the leg's length — and v their rates; the state is (q, v). The
body and the leg housing turn together on θ; the foot, which carries the leg's mass, slides along
the leg on r. Two inputs: a torque on θ and the leg's axial force on r. The body is never
driven: it moves only by pushing on the ground.

The foot is a small ball rolling on the ground z = 0: its gap is the centre's height less the
radius, and a contact holds the ball's material point at the bottom (``planner.multibody.
contact``); λ = (tangential, normal) is the force on it. Free, the tree's own dynamics with that
force added, M v̇ + b = B u + Jᵀ λ; in stance, the dynamics with the contact held; a touchdown is
a plastic impact of the foot.
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

import casadi as ca
import mujoco
import numpy as np

import mjcf
from planner.errors import ConfigError
from planner.multibody import tree_from_model
from planner.multibody.contact import (
    constrained_accelerations,
    contact_drift,
    plastic_impact,
    rolling_contact_jacobian,
)
from planner.multibody.facade import Tree
from planner.ocp.complementarity import ContactPoint, forces

NAME = "hopper"
MJCF = mjcf.path(NAME)
JOINTS = ("x", "z", "theta", "r")
ACTUATORS = ("torque", "thrust")


class Model:
    """The hopper, from its MJCF."""

    def __init__(self, path: Path = MJCF):
        self.path = Path(path)
        m = mujoco.MjModel.from_xml_path(str(self.path))
        self.tree = Tree(tree_from_model(m, source=str(self.path)))
        names = tuple(j.name for j in self.tree.spec.joints)
        if names != JOINTS:
            raise ConfigError(f"{self.path}: unexpected joints {list(names)} "
                              f"(expected {list(JOINTS)})")
        self.nq, self.nx = 4, 8
        self.state_names = (*JOINTS, *(f"d{n}" for n in JOINTS))
        self.control_names = ACTUATORS
        self.mass = float(sum(m.body_mass[1:]))
        self.gravity = float(-m.opt.gravity[2])
        foot = m.geom("foot")
        self.foot_radius = float(m.geom_size[foot.id][0])
        self.friction = float(m.geom_friction[foot.id][0])
        self.control_max = np.array([float(m.actuator_ctrlrange[m.actuator(a).id][1])
                                     for a in ACTUATORS])
        self.leg_range = tuple(float(v) for v in m.jnt_range[m.joint("r").id])
        key = m.key("stand")
        self.stand = np.asarray(m.key_qpos[key.id], dtype=float).copy()

    @cached_property
    def _actuation(self) -> np.ndarray:
        """B (4 × 2): the torque drives θ, the thrust r."""
        B = np.zeros((4, 2))
        B[2, 0] = B[3, 1] = 1.0
        return B

    # -- the foot ----------------------------------------------------------------------------
    @cached_property
    def _foot(self):
        dyn = self.tree.dynamics
        J = rolling_contact_jacobian(dyn, "foot", self.foot_radius, [[1, 0, 0], [0, 0, 1]])
        return J, contact_drift(dyn, J)

    def foot_position(self, q):
        """(x, z) of the foot ball's centre."""
        p = self.tree.dynamics.site("foot")(q, ca.DM.zeros(self.nq))[0]
        return ca.vertcat(p[0], p[2])

    def gap(self, q):
        """The foot's height above the ground (its ball's bottom)."""
        return self.foot_position(q)[1] - self.foot_radius

    def contact_velocity(self, q, v):
        """(tangential, normal) velocity of the foot's contact point."""
        return self._foot[0](q) @ v

    def contact_point(self, law: str = "sticking") -> ContactPoint:
        """The foot as a contact of the contact-implicit transcription."""
        x = ca.SX.sym("x", self.nx)
        q, v = x[:4], x[4:]
        return ContactPoint(
            "foot", ca.Function("gap", [x], [self.gap(q)]),
            ca.Function("v_t", [x], [self.contact_velocity(q, v)[0]]), self.friction,
            force_guess=self.mass * self.gravity, law=law)

    # -- dynamics ----------------------------------------------------------------------------
    def free_dynamics(self, contact: ContactPoint) -> ca.Function:
        """(x, u, z) → ẋ with the foot force λ of the contact's variables z applied (the
        contact-implicit model)."""
        x, u, z = ca.SX.sym("x", self.nx), ca.SX.sym("u", 2), ca.SX.sym("z", contact.size)
        q, v = x[:4], x[4:]
        dyn = self.tree.dynamics
        (lam_t, lam_n), = forces(z, (contact,))
        tau = ca.DM(self._actuation) @ u + self._foot[0](q).T @ ca.vertcat(lam_t, lam_n)
        a = dyn.forward_dynamics(q, v, tau)
        return ca.Function("hopper_free", [x, u, z], [ca.cse(ca.vertcat(v, a))],
                           ["x", "u", "z"], ["xdot"])

    def _stance(self, q, v, u):
        dyn = self.tree.dynamics
        J, drift = self._foot
        return constrained_accelerations(dyn, J(q), drift(q, v), q, v,
                                         ca.DM(self._actuation) @ u)

    def stance_dynamics(self) -> ca.Function:
        """(x, u) → ẋ with the foot held."""
        x, u = ca.SX.sym("x", self.nx), ca.SX.sym("u", 2)
        a, _ = self._stance(x[:4], x[4:], u)
        return ca.Function("hopper_stance", [x, u], [ca.cse(ca.vertcat(x[4:], a))],
                           ["x", "u"], ["xdot"])

    def flight_dynamics(self) -> ca.Function:
        """(x, u) → ẋ with the foot in the air."""
        x, u = ca.SX.sym("x", self.nx), ca.SX.sym("u", 2)
        a = self.tree.dynamics.forward_dynamics(x[:4], x[4:], ca.DM(self._actuation) @ u)
        return ca.Function("hopper_flight", [x, u], [ca.cse(ca.vertcat(x[4:], a))],
                           ["x", "u"], ["xdot"])

    def stance_force(self) -> ca.Function:
        """(x, u) → λ = (tangential, normal): the force that holds the foot."""
        x, u = ca.SX.sym("x", self.nx), ca.SX.sym("u", 2)
        _, lam = self._stance(x[:4], x[4:], u)
        return ca.Function("foot_force", [x, u], [ca.cse(lam)], ["x", "u"], ["lambda"])

    def touchdown(self) -> ca.Function:
        """x⁻ → x⁺: the foot's plastic impact."""
        x = ca.SX.sym("x", self.nx)
        q, v = x[:4], x[4:]
        v_plus, _ = plastic_impact(self.tree.dynamics.mass_matrix(q), self._foot[0](q), v)
        return ca.Function("touchdown", [x], [ca.cse(ca.vertcat(q, v_plus))], ["x_minus"],
                           ["x_plus"])

    def standing(self, x_position: float = 0.0) -> np.ndarray:
        """The state standing at rest (the MJCF's ``stand`` keyframe) at ``x_position``."""
        q = self.stand.copy()
        q[0] = x_position
        return np.r_[q, np.zeros(4)]
