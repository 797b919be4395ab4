"""The SEA biped (thesis chapter 6): RAMone's legs under a trunk held level, with series-elastic
or rigid actuation, read from the twin's MJCF (``mjcf/biped``).

Coordinates are the tree's: q = (x, z, hip_a, knee_a, hip_b, knee_b[, motor_hip_a, motor_knee_a,
motor_hip_b, motor_knee_b]), v the same rates — the trunk's horizontal and vertical position (of
the hip; pitch held by a boom), the hips and knees (a positive hip angle swings the leg
forward, a negative knee angle flexes it) and, series-elastic, each motor's angle behind its
gearbox. The state is x = (q, v, E): E accumulates the energy the cost counts.

A foot in contact rolls on the ground (RAMone's round feet): its material point at the bottom
is held, J_foot = rolling contact Jacobian of the foot site (``planner.multibody.contact``), and
the stance dynamics are the tree's with those contacts held, M v̇ + b − passive = B u + Jᵀ λ,
J v̇ + J̇ v = 0, λ = (tangential, normal) per foot. A touchdown is a plastic impact of the
landing foot, with the feet already down held too; the legs then swap roles (relabelling), so
one periodic half-cycle is a gait.

The motors' power is T ω_motor (series-elastic: the rotor's rate; rigid: the joint's), their copper
losses T² ω_max² / P_max (the published model, mjcf/biped/README.md).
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
from planner.multibody import tree_from_model
from planner.multibody.contact import (
    constrained_accelerations,
    contact_drift,
    plastic_impact,
    rolling_contact_jacobian,
)
from planner.multibody.facade import Tree

NAME = "biped"
MJCF = mjcf.path(NAME)
LEGS = ("a", "b")
JOINTS = ("hip_a", "knee_a", "hip_b", "knee_b")
MOTORS = tuple(f"motor_{j}" for j in JOINTS)
Actuation = Literal["sea", "rigid"]
# the published model's motor limits (mjcf/biped/README.md): peak power, top speed, c_lim
P_MAX = 1860.0  # W
SPEED_MAX = {"hip": 7.84, "knee": 7.01}  # rad/s
C_LIM = 0.0707


def make_rigid(spec: mujoco.MjSpec) -> list[dict]:
    """Edit the twin's spec into the rigid robot: the rotors and spring tendons removed, each
    motor driving its joint directly with its reflected inertia added to the joint's armature.
    Returns what was changed, for the report."""
    for joint in JOINTS:
        motor = spec.joint(f"motor_{joint}")
        spec.joint(joint).armature += motor.armature
        spec.actuator(joint).target = joint  # before the rotor goes, which takes its actuators
        spec.delete(spec.tendon(f"spring_{joint}"))
        spec.delete(spec.body(f"rotor_{joint}"))
    return [{"actuation": "rigid", "motors_on": list(JOINTS)}]


def rigid_spec(path: Path = MJCF) -> mujoco.MjSpec:
    """The twin's rigid robot (``make_rigid`` of its MJCF)."""
    spec = mujoco.MjSpec.from_file(str(path))
    make_rigid(spec)
    return spec


def compiled(actuation: Actuation, path: Path = MJCF) -> mujoco.MjModel:
    """The twin's compiled model for an actuation."""
    if actuation == "sea":
        return mujoco.MjModel.from_xml_path(str(path))
    if actuation == "rigid":
        return rigid_spec(path).compile()
    raise ConfigError(f"model.actuation: expected 'sea' or 'rigid', got {actuation!r}")


class Model:
    """The biped of one actuation, from its MJCF."""

    def __init__(self, actuation: Actuation = "sea", path: Path = MJCF):
        self.actuation = actuation
        self.path = Path(path)
        m = compiled(actuation, self.path)
        self.tree = Tree(tree_from_model(m, source=str(self.path)))
        names = [j.name for j in self.tree.spec.joints]
        expected = ["x", "z", *JOINTS, *(MOTORS if actuation == "sea" else ())]
        if names != expected:
            raise ConfigError(f"{self.path}: unexpected joints {names} (expected {expected})")
        self.joint_names = tuple(names)
        self.nq = len(names)
        self.nx = 2 * self.nq + 1
        self.state_names = (*names, *(f"d{n}" for n in names), "energy")
        self.control_names = tuple(f"torque_{j}" for j in JOINTS)
        self.mass = float(sum(m.body_mass[1:]))
        self.gravity = float(-m.opt.gravity[2])
        self.foot_radius = float(m.geom_size[m.geom("foot_a").id][0])
        if float(m.geom_size[m.geom("foot_b").id][0]) != self.foot_radius:
            raise ConfigError(f"{self.path}: the two feet must be equally round")
        self.friction = float(m.geom_friction[m.geom("foot_a").id][0])
        self.torque_max = np.array([float(m.actuator_ctrlrange[m.actuator(j).id][1])
                                    for j in JOINTS])
        self.speed_max = np.array([SPEED_MAX[j.split("_")[0]] * (1 - C_LIM) for j in JOINTS])
        self.joint_range = {j: tuple(m.jnt_range[m.joint(j).id]) for j in JOINTS}

    # -- coordinates -------------------------------------------------------------------------
    def split(self, x):
        """(q, v, E) of a state."""
        return x[0:self.nq], x[self.nq:2 * self.nq], x[2 * self.nq]

    @cached_property
    def swap(self) -> np.ndarray:
        """The relabelling: the permutation of the state that swaps legs a and b."""
        names = list(self.state_names)

        def other(n):
            return n.replace("_a", "_@").replace("_b", "_a").replace("_@", "_b")

        return np.array([names.index(other(n)) for n in names])

    @cached_property
    def _actuation(self) -> np.ndarray:
        """B (nv × 4): the generalized force of the four motor torques."""
        B = np.zeros((self.nq, 4))
        driven = MOTORS if self.actuation == "sea" else JOINTS
        for i, j in enumerate(driven):
            B[self.joint_names.index(j), i] = 1.0
        return B

    def motor_rates(self, v):
        """The four motors' rates behind their gearboxes."""
        driven = MOTORS if self.actuation == "sea" else JOINTS
        return ca.vertcat(*[v[self.joint_names.index(j)] for j in driven])

    # -- contacts ----------------------------------------------------------------------------
    @cached_property
    def _feet(self) -> dict:
        """Per foot: its rolling contact Jacobian (tangential x, normal z) and its drift."""
        dyn = self.tree.dynamics
        out = {}
        for leg in LEGS:
            J = rolling_contact_jacobian(dyn, f"foot_{leg}", self.foot_radius,
                                         [[1, 0, 0], [0, 0, 1]])
            out[leg] = (J, contact_drift(dyn, J))
        return out

    def foot_height(self, q, leg: str):
        """Height of a foot's bottom above the ground (z = 0)."""
        p = self.tree.dynamics.site(f"foot_{leg}")(q, ca.DM.zeros(self.nq))[0]
        return p[2] - self.foot_radius

    def foot_position(self, q, leg: str):
        """(x, z) of a foot's centre."""
        p = self.tree.dynamics.site(f"foot_{leg}")(q, ca.DM.zeros(self.nq))[0]
        return ca.vertcat(p[0], p[2])

    def _held(self, q, v, stance: tuple[str, ...]):
        J = ca.vertcat(*[self._feet[leg][0](q) for leg in stance])
        drift = ca.vertcat(*[self._feet[leg][1](q, v) for leg in stance])
        return J, drift

    # -- dynamics ----------------------------------------------------------------------------
    def _accelerations(self, q, v, u, stance: tuple[str, ...]):
        tau = ca.DM(self._actuation) @ u
        dyn = self.tree.dynamics
        if not stance:
            a = dyn.forward_dynamics(q, v, tau)
            return a, ca.SX(0, 1)
        J, drift = self._held(q, v, stance)
        return constrained_accelerations(dyn, J, drift, q, v, tau)

    def power(self, v, u):
        """Each motor's mechanical power T ω (4)."""
        return u * self.motor_rates(v)

    def copper_losses(self, u):
        """Each motor's copper losses T² ω_max² / P_max (4, the published model)."""
        w_max = np.array([SPEED_MAX[j.split("_")[0]] for j in JOINTS])
        return u ** 2 * ca.DM(w_max ** 2 / P_MAX)

    def dynamics(self, stance: tuple[str, ...], nz: int = 1) -> ca.Function:
        """(x, u, z) → ẋ with the feet in ``stance`` held; Ė = Σ z, the cost's power bounds
        (slacks that are ≥ the counted powers)."""
        x, u = ca.SX.sym("x", self.nx), ca.SX.sym("u", 4)
        z = ca.SX.sym("z", nz)
        q, v, _ = self.split(x)
        a, _ = self._accelerations(q, v, u, stance)
        xdot = ca.vertcat(v, a, ca.sum1(z))
        name = "_".join(stance) or "flight"
        return ca.Function(f"biped_{name}", [x, u, z], [ca.cse(xdot)], ["x", "u", "z"], ["xdot"])

    def contact_forces(self, stance: tuple[str, ...]) -> ca.Function:
        """(x, u) → λ: (tangential, normal) per held foot, in the order of ``stance``."""
        x, u = ca.SX.sym("x", self.nx), ca.SX.sym("u", 4)
        q, v, _ = self.split(x)
        _, lam = self._accelerations(q, v, u, stance)
        return ca.Function(f"forces_{'_'.join(stance)}", [x, u], [ca.cse(lam)], ["x", "u"],
                           ["lambda"])

    def touchdown(self, landing: str, held: tuple[str, ...] = (), swap: bool = False):
        """x⁻ → x⁺: the plastic impact of the ``landing`` foot with the feet in ``held`` kept
        down, then (``swap``) the legs relabelled."""
        x = ca.SX.sym("x", self.nx)
        q, v, E = self.split(x)
        J, _ = self._held(q, v, (*held, landing))
        v_plus, _ = plastic_impact(self.tree.dynamics.mass_matrix(q), J, v)
        out = ca.vertcat(q, v_plus, E)
        if swap:
            out = out[list(self.swap)]
        return ca.Function(f"touchdown_{landing}", [x], [ca.cse(out)], ["x_minus"], ["x_plus"])

    def touchdown_impulse(self, landing: str, held: tuple[str, ...] = ()) -> ca.Function:
        """x⁻ → Λ: the (tangential, normal) impulse of the plastic impact of ``touchdown`` on
        each of the feet in ``held``, then on the ``landing`` foot (before any relabelling)."""
        x = ca.SX.sym("x", self.nx)
        q, v, _ = self.split(x)
        J, _ = self._held(q, v, (*held, landing))
        _, impulse = plastic_impact(self.tree.dynamics.mass_matrix(q), J, v)
        return ca.Function(f"impulse_{landing}", [x], [ca.cse(impulse)], ["x_minus"],
                           ["impulse"])

    def relabel(self) -> ca.Function:
        """x → the same state with legs a and b swapped."""
        x = ca.SX.sym("x", self.nx)
        return ca.Function("relabel", [x], [x[list(self.swap)]], ["x_minus"], ["x_plus"])

    def energy(self) -> ca.Function:
        """(x) → (kinetic, potential) energy of the tree, springs included."""
        x = ca.SX.sym("x", self.nx)
        q, v, _ = self.split(x)
        dyn = self.tree.dynamics
        return ca.Function("energy", [x], [dyn.kinetic_energy(q, v), dyn.potential_energy(q)],
                           ["x"], ["T", "U"])
