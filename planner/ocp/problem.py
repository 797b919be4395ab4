"""An optimal control problem: dynamics, costs, bounds, path and boundary constraints.

The problem states *what* is optimised; a transcription (``transcription.py``) turns it into an
NLP; ``solve.py`` solves that. Boundary conditions are named constraint functions of the state
at t₀ or at T. On rotations they must be independent: ``orientation_equals`` imposes three
conditions (never the four or nine redundant coordinates), ``axis_equals`` two.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from planner.integrators import RotationBlock, StateLayout
from planner.lie import quat, so3


@dataclass(frozen=True)
class Constraint:
    """lb ≤ fn(...) ≤ ub, named for infeasibility reports. Boundary constraints take (x, T);
    path constraints take (x, u)."""

    name: str
    fn: ca.Function
    lb: np.ndarray
    ub: np.ndarray


@dataclass(frozen=True)
class Problem:
    """A single-phase OCP on [0, T] with N intervals and piecewise-constant controls.

    ``horizon`` fixes T; with ``free_time`` T is a decision variable in ``time_bounds`` started
    from ``horizon``.
    """

    name: str
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    ode: ca.Function  # (x, u) -> ẋ
    layout: StateLayout
    running_cost: ca.Function  # (x, u) -> l, integrated over time
    intervals: int
    horizon: float
    x_lb: np.ndarray
    x_ub: np.ndarray
    u_lb: np.ndarray
    u_ub: np.ndarray
    initial: tuple[Constraint, ...] = ()
    final: tuple[Constraint, ...] = ()
    path: tuple[Constraint, ...] = ()
    terminal_cost: ca.Function | None = None  # (x, T) -> Φ
    free_time: bool = False
    time_bounds: tuple[float, float] = (0.0, np.inf)
    time_weight: float = 0.0
    x_scale: np.ndarray | None = field(default=None)

    @property
    def nx(self) -> int:
        return len(self.state_names)

    @property
    def nu(self) -> int:
        return len(self.control_names)


def _fn(name, x, T, expr):
    return ca.Function(name, [x, T], [expr], ["x", "T"], [name])


def state_equals(name: str, nx: int, indices, values) -> Constraint:
    """x[indices] = values."""
    x, T = ca.SX.sym("x", nx), ca.SX.sym("T")
    values = np.asarray(values, dtype=float)
    return Constraint(name, _fn(name, x, T, x[list(indices)]), values, values)


def orientation_equals(name: str, nx: int, block: RotationBlock, rotation: str,
                       target) -> tuple[Constraint, Constraint]:
    """Three independent conditions that the rotation equals ``target`` (a quaternion wxyz or a
    DCM): the vector part of q_target* ⊗ q (quaternion) or vee(R_targetᵀ R − Rᵀ R_target)/2
    (DCM) is zero; plus the sign condition (scalar part, or trace, non-negative) that picks the
    right one of the two solutions. The invariant itself is not imposed."""
    x, T = ca.SX.sym("x", nx), ca.SX.sym("T")
    r = x[block.coords]
    if rotation == "quat":
        err = quat.product(quat.conjugate(ca.DM(target)), r)
        eq, sign = err[1:4], err[0]
    else:
        E = ca.DM(np.asarray(target, dtype=float).reshape(3, 3)).T @ so3.from_vec(r)
        eq, sign = so3.vee(E - E.T), E[0, 0] + E[1, 1] + E[2, 2] + 1
    return (Constraint(name, _fn(name, x, T, eq), np.zeros(3), np.zeros(3)),
            Constraint(f"{name}_sign", _fn(f"{name}_sign", x, T, sign), np.zeros(1),
                       np.full(1, np.inf)))


def body_axis_in_world(r, rotation: str, body_axis):
    """R(r) a for orientation coordinates r."""
    R = quat.to_dcm(r) if rotation == "quat" else so3.from_vec(r)
    return R @ ca.DM(body_axis)


def axis_equals(name: str, nx: int, block: RotationBlock, rotation: str, body_axis,
                world_axis) -> tuple[Constraint, Constraint]:
    """Two independent conditions that the body axis ``body_axis`` points along the unit
    ``world_axis``: its components along two directions normal to ``world_axis`` vanish, and its
    component along ``world_axis`` is non-negative."""
    x, T = ca.SX.sym("x", nx), ca.SX.sym("T")
    w = np.asarray(world_axis, dtype=float)
    w = w / np.linalg.norm(w)
    n1 = np.cross(w, [1.0, 0, 0] if abs(w[0]) < 0.9 else [0, 1.0, 0])
    n1 /= np.linalg.norm(n1)
    n2 = np.cross(w, n1)
    a = body_axis_in_world(x[block.coords], rotation, body_axis)
    eq = ca.vertcat(ca.dot(a, ca.DM(n1)), ca.dot(a, ca.DM(n2)))
    return (Constraint(name, _fn(name, x, T, eq), np.zeros(2), np.zeros(2)),
            Constraint(f"{name}_sign", _fn(f"{name}_sign", x, T, ca.dot(a, ca.DM(w))),
                       np.zeros(1), np.full(1, np.inf)))
