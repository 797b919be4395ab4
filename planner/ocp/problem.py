"""An optimal control problem: a sequence of phases, each with its dynamics, costs, bounds and
constraints, optionally periodic.

The problem states *what* is optimised; a transcription (``transcription.py``) turns it into an
NLP; ``solve.py`` solves that. A phase has states x (the problem's), controls u (piecewise
constant over its intervals), optional per-interval algebraic variables z (contact forces, say)
and the problem's NLP parameters p (task data or a relaxation weight: changing them changes
neither the NLP's structure nor its compiled code); its dynamics ẋ = f(x, u, z, p), a running
cost l(x, u, z, p), path constraints h(x, u, z, p), a fixed or free duration, and at its end
an optional guard g(x, u, z, p) = 0 and jump x⁺ = Δ(x⁻) into the next phase. The phase
functions are CasADi ``Function``s whose inputs are named from ``x``, ``u``, ``z``, ``p``: each
takes the ones it names. A smooth problem is the one-phase case.

Boundary conditions are named constraint functions of (``x``, ``T``[, ``p``]): the first state
and the total time, or the last state and the total time. On rotations they must be
independent: ``orientation_equals`` imposes three conditions (never the four or nine redundant
coordinates), ``axis_equals`` two. A periodic problem returns, after its last phase's jump, to
its first state, except for the coordinates in ``periodic_skip`` (a horizontal translation).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import casadi as ca
import numpy as np

from planner.integrators import RotationBlock, StateLayout
from planner.lie import quat, so3

ARGUMENTS = ("x", "u", "z", "p")


@dataclass(frozen=True)
class Constraint:
    """lb ≤ fn(...) ≤ ub, named for infeasibility reports. Boundary constraints take (x, T)
    (and p, where they name it); path constraints take named x, u, z, p."""

    name: str
    fn: ca.Function
    lb: np.ndarray
    ub: np.ndarray
    # where in each interval a path constraint is held, under the interval's inputs: at its
    # first node ("start"), at its last ("end": a contact-implicit step's gap, which its
    # force closes), or at both
    nodes: Literal["start", "end", "both"] = "start"
    # held from this node of the phase on: 1 leaves out the phase's first node, where the
    # constraint would repeat what the previous phase imposed (a foot just lifted off is at
    # the ground there to the integrator's accuracy: bounding its height again makes the
    # constraints nearly dependent)
    first_node: int = 0


@dataclass(frozen=True)
class Algebraic:
    """A per-interval algebraic variable of a phase (one value per interval)."""

    name: str
    size: int
    lb: np.ndarray | float = -np.inf
    ub: np.ndarray | float = np.inf
    guess: np.ndarray | float = 0.0


@dataclass(frozen=True)
class ImplicitDynamics:
    """A phase's dynamics in inverse-dynamics form, for a state x = (q, v) whose last ``na``
    coordinates are velocities: with the accelerations a as variables, ẋ = (kinematics(x), a)
    and residual(x, a, u, z, p) = 0 — for a tree M(q) a + b(q, v) − τ(x, u) − passive(q, v),
    computed by the recursive Newton–Euler algorithm, so that nothing is inverted (Ferrolho
    et al., "Inverse dynamics vs. forward dynamics in direct transcription formulations for
    trajectory optimization", ICRA 2021). It describes the same motions as the phase's ``ode``."""

    kinematics: ca.Function  # x -> the coordinates' rates (nx − na)
    residual: ca.Function  # named inputs from x, a, u, z, p -> r (na)
    na: int
    lifted: Lifted | None = None  # the same residual with the recursion's steps lifted


@dataclass(frozen=True)
class Lifted:
    """An inverse-dynamics residual in lifted form (``planner.multibody.lifted``): ``nw`` more
    variables w per collocation point, ``residual`` (named inputs from x, a, w, u, z, p) the
    recursion's equations on them and then the na rows of the residual proper, ``lift``
    (x, a → w) the values w takes, for a consistent guess."""

    residual: ca.Function
    lift: ca.Function
    nw: int


@dataclass(frozen=True)
class Impact:
    """A phase's impact at its end, for the validity check (``planner.ocp.validity``): ``fn``
    (x⁻ → impulse) gives the (tangential, normal) impulse on each of ``contacts`` in turn —
    the feet held down through it and the one landing — under friction coefficient
    ``friction``."""

    fn: ca.Function
    contacts: tuple[str, ...]
    friction: float


@dataclass(frozen=True)
class Phase:
    """One phase on N equal intervals. ``duration`` is the fixed duration, or with
    ``duration_bounds`` the guess of a free one."""

    name: str
    ode: ca.Function  # named inputs from x, u, z, p -> ẋ
    intervals: int
    duration: float
    running_cost: ca.Function  # named inputs from x, u, z, p -> l
    u_lb: np.ndarray
    u_ub: np.ndarray
    duration_bounds: tuple[float, float] | None = None
    # named inputs from x, u, z, p -> g, zero at the phase's end (its last state, under its last
    # interval's inputs: a contact force that vanishes depends on the controls)
    guard: ca.Function | None = None
    jump: ca.Function | None = None  # x⁻ -> x⁺ at the phase's end (identity if None)
    path: tuple[Constraint, ...] = ()
    # held at the phase's end as the guard is (a foot lifting off: its tangential force
    # vanishes with its normal one, the guard)
    end: tuple[Constraint, ...] = ()
    algebraic: tuple[Algebraic, ...] = ()
    contacts: tuple[str, ...] = ()
    # named inputs from x, u, z, p -> (tangential, normal) force on each of ``contacts`` in
    # turn, stacked: what the plan records as its planned contact forces
    contact_force: ca.Function | None = None
    # the same dynamics in inverse-dynamics form, for an implicit collocation (or None)
    implicit: ImplicitDynamics | None = None
    # the impulses of the jump at its end (None: no impact, or none to check)
    impact: Impact | None = None
    # the friction coefficient of ``contacts``: with it the validity check holds each
    # ``contact_force`` to its friction cone (``planner.ocp.validity``)
    friction: float | None = None

    @property
    def free(self) -> bool:
        return self.duration_bounds is not None

    @property
    def nz(self) -> int:
        return sum(a.size for a in self.algebraic)


@dataclass(frozen=True)
class Parameter:
    """An NLP parameter: a value fixed for one solve, changeable without rebuilding."""

    name: str
    value: np.ndarray


@dataclass(frozen=True)
class EnergyAccount:
    """What a problem's energy ledger (``planner.ocp.ledger``) counts: the mechanical energy
    H(x) (kinetic plus potential, springs included) and the springs' part of it; each
    actuator's mechanical power (x, u) and, optionally, its electrical losses (x, u); the
    power the dampers dissipate (x); the forward position (x) and the weight m g that the
    cost of transport divides by."""

    mechanical: ca.Function
    elastic: ca.Function
    power: ca.Function
    dissipation: ca.Function
    distance: ca.Function
    weight: float
    losses: ca.Function | None = None
    contact_power: dict[str, ca.Function] = field(default_factory=dict)


@dataclass(frozen=True)
class Problem:
    """A sequence of phases sharing states, controls and parameters."""

    name: str
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    phases: tuple[Phase, ...]
    x_lb: np.ndarray
    x_ub: np.ndarray
    layout: StateLayout | None = None
    initial: tuple[Constraint, ...] = ()
    final: tuple[Constraint, ...] = ()
    terminal_cost: ca.Function | None = None  # (x, T) -> Φ
    time_weight: float = 0.0  # on the total time
    periodic: bool = False
    periodic_skip: tuple[int, ...] = ()
    # coordinates a periodic orbit is neutral in by construction (a distance walked, an energy
    # spent: they feed back into nothing), left out of its Floquet multipliers
    neutral: tuple[int, ...] = ()
    parameters: tuple[Parameter, ...] = ()
    convention: str = ""  # what the states mean, for reports (a periodic orbit's fixed point)
    energy: EnergyAccount | None = None  # for the plan's energy ledger
    # a contact-implicit problem's contacts (planner.ocp.complementarity.ContactPoint), whose
    # variables are the first of each phase's algebraic ones: the plan reports their
    # complementarity residual and the schedule the solver found
    contact_points: tuple = ()

    @property
    def nx(self) -> int:
        return len(self.state_names)

    @property
    def nu(self) -> int:
        return len(self.control_names)

    @property
    def n_params(self) -> int:
        return sum(len(np.atleast_1d(p.value)) for p in self.parameters)

    @property
    def state_layout(self) -> StateLayout:
        return self.layout or StateLayout(self.nx, "quat", ())

    def phase(self, name: str) -> Phase:
        for p in self.phases:
            if p.name == name:
                return p
        raise KeyError(name)


@dataclass(frozen=True)
class Guess:
    """A phase's initial guess: node states (N+1 × nx), controls (N × nu), its duration (of a
    free phase) and algebraic variables (N × nz)."""

    states: np.ndarray
    controls: np.ndarray
    duration: float | None = None
    algebraic: np.ndarray | None = None


@dataclass(frozen=True)
class Build:
    """What a system makes of a configuration: the problem and each phase's guess."""

    problem: Problem
    guess: dict[str, Guess]
    extra: dict = field(default_factory=dict)  # what the plan records of the problem's origin


def call(fn: ca.Function, **args):
    """``fn`` evaluated on the arguments it names (of x, a, u, z, p, T), its first output."""
    return fn.call({n: args[n] for n in fn.name_in()})[fn.name_out(0)]


def with_inputs(fn: ca.Function, phase: Phase, problem: Problem, what: str,
                accelerations: int = 0, lifted: int = 0) -> ca.Function:
    """``fn`` as a function of (x, v), v = [u; z; p] stacked: the form the integrators and the
    transcriptions map over the intervals; with ``accelerations`` > 0 of (x, a, v), ``fn``
    naming ``a`` among its inputs (an inverse-dynamics residual, ``ImplicitDynamics``), and
    with ``lifted`` > 0 of (x, a, w, v) (a lifted one, ``Lifted``)."""
    known = ARGUMENTS + (("a",) if accelerations else ()) + (("w",) if lifted else ())
    unknown = [n for n in fn.name_in() if n not in known]
    if unknown:
        raise ValueError(f"{phase.name}.{what}: inputs must be named from {known}, "
                         f"got {unknown}")
    x, a, w = ca.SX.sym("x", problem.nx), ca.SX.sym("a", accelerations), ca.SX.sym("w", lifted)
    u, z, p = ca.SX.sym("u", problem.nu), ca.SX.sym("z", phase.nz), ca.SX.sym("p", problem.n_params)
    out = call(fn, x=x, a=a, w=w, u=u, z=z, p=p)
    v = ca.vertcat(u, z, p)
    if lifted:
        return ca.Function(f"{fn.name()}_v", [x, a, w, v], [out], ["x", "a", "w", "u"], [what])
    if accelerations:
        return ca.Function(f"{fn.name()}_v", [x, a, v], [out], ["x", "a", "u"], [what])
    return ca.Function(f"{fn.name()}_v", [x, v], [out], ["x", "u"], [what])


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
