"""The task of a model given as an MJCF file: from a start to a goal, contact-free.

A task file is TOML with the tables ``[task]``, ``[transcription]`` and ``[solver]`` of every
preset (``docs/your_own_model.md``). ``[task]``:

- ``start`` and ``goal``: joint values by name (a number for a hinge or slide, a quaternion
  ``[w, x, y, z]`` for a ball joint, ``[x, y, z, w, x, y, z]`` for a free joint), or
  ``start_keyframe`` / ``goal_keyframe``: a keyframe of the model by name. Joints the start does
  not name sit at the model's reference (``qpos0``), at rest; joints the goal does not name are
  free at the end. ``goal_at_rest`` (default true) stops every joint at the end.
- ``horizon`` (s), fixed, or with ``free_time`` free within ``time_bounds``.
- the cost, a weighted sum: ``effort_weight`` × ∫ Σ (u_i / u_max,i)² dt (u_max the larger end of
  the actuator's ``ctrlrange``, 1 where it has none), ``time_weight`` × T, and
  ``site_weight`` × ∫ |p_site − site_goal|² dt, the tracking of a goal position of the site
  named ``site`` (or of the origin of the body named ``body``), and ``orientation_weight`` ×
  ∫ (3 − tr(R_goalᵀ R)) dt, of its goal orientation ``goal_quat``; ``site_final`` puts the site
  (or body) at its goal position, and orientation where given, at the end.
- ``contacts``: ``"none"`` (the default) plans contact-free; ``"implicit"`` plans through the
  model's own contacts with the ground (``planner.multibody.ground``: its spheres, capsules and
  boxes that MuJoCo would let touch a world-fixed plane), contact-implicit: each point's normal
  and friction force per interval are variables under relaxed complementarity
  (``planner.ocp.complementarity``, ``friction_law`` sticking or Coulomb, the pair's friction),
  stepped by semi-implicit Euler, and the solver finds when each point lands and leaves.
  ``strategy`` ``homotopy`` (the default) drives the relaxation σ from ``sigma_start`` down by
  ``sigma_factor`` to ``sigma``, each solve from the last; ``single`` solves at ``sigma`` once;
  ``two_stage`` drives it to ``stage_one_sigma`` only, reads off the contact schedule found
  (``planner.ocp.contact_modes``) and plans again on it, each point held or free by phase,
  exactly, the phases' durations free. ``schedule`` gives such a schedule directly.

The model table (``[model]``: ``mjcf``, the file; ``contacts``, what to do when the twin can
make contacts) is set by the command line, not by the task file.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace
from functools import cache
from pathlib import Path
from typing import Literal

import casadi as ca
import numpy as np

from planner.config import require, require_horizon
from planner.errors import ConfigError, ModelError
from planner.ocp import (
    Constraint,
    Phase,
    Problem,
    complementarity,
    contact_modes,
    orientation_equals,
    state_equals,
)
from planner.ocp.problem import Build, Guess, Parameter
from planner.ocp.settings import SolverConfig, TranscriptionConfig
from planner.systems.mjcf_model.model import Model

PHASE = "motion"
JointValues = dict[str, float | tuple[float, ...]]


@dataclass(frozen=True)
class ModelTable:
    """The MJCF file (an absolute path, set from ``--mjcf``), what to do when its twin can
    make contacts: plan contact-free and say so (``warn``), or stop (``refuse``), and when it
    has dry friction (``frictionloss``), which the planner does not model: stop (``refuse``),
    or plan without it and say so (``ignore``)."""

    mjcf: str = ""
    contacts: Literal["warn", "refuse"] = "warn"
    frictionloss: Literal["refuse", "ignore"] = "refuse"

    def check(self, where: str) -> None:
        require(bool(self.mjcf), f"{where}.mjcf", "no MJCF file given (--mjcf FILE)")


@dataclass(frozen=True)
class Task:
    kind: Literal["motion"] = "motion"
    start: JointValues = field(default_factory=dict)
    start_keyframe: str = ""
    goal: JointValues = field(default_factory=dict)
    goal_keyframe: str = ""
    goal_at_rest: bool = True
    horizon: float = 2.0
    free_time: bool = False
    time_bounds: tuple[float, float] = (0.1, 30.0)
    effort_weight: float = 1.0
    time_weight: float = 0.0
    site: str = ""
    site_goal: tuple[float, float, float] = (0.0, 0.0, 0.0)
    site_weight: float = 0.0
    site_final: bool = False
    # or a body's origin frame as the target, instead of a site; and the target's orientation
    body: str = ""
    goal_quat: tuple[float, ...] = ()  # [w, x, y, z] in the world frame
    orientation_weight: float = 0.0
    # the initial guess passes through these keyframes' poses, evenly spaced in time between
    # the start and the goal (default: the straight line from start to goal)
    guess_keyframes: tuple[str, ...] = ()
    # joint values by name kept within [low, high] throughout the plan (hinges and slides),
    # inside the model's own ranges: a posture the task asks for (a walker's trunk upright)
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)
    # contacts with the ground: none (contact-free) or implicit (found by the solver)
    contacts: Literal["none", "implicit"] = "none"
    friction_law: Literal["sticking", "coulomb"] = "sticking"
    strategy: Literal["single", "homotopy", "two_stage"] = "homotopy"
    # the relaxation's schedule, the hopper's (thesis ch. 5): from 1 down by tenths to 1e-9
    sigma: float = 1e-6
    sigma_start: float = 1.0
    sigma_factor: float = 0.1
    # two_stage: the homotopy down to this σ, its contact schedule read off, then the problem
    # on that schedule (the hopper's, thesis ch. 5); phases and flights at least min_phase long
    stage_one_sigma: float = 1e-3
    min_phase: float = 0.02
    # a contact schedule: phases of [duration (s, a guess: the durations are free, summing to
    # the horizon), [the contact points on the ground]]; planned with each point held or free
    schedule: tuple[tuple[float, tuple[str, ...]], ...] = ()

    def check(self, where: str) -> None:
        w = f"{where}." if where else ""
        require_horizon(w, self.horizon, self.free_time, self.time_bounds)
        require(self.sigma > 0, f"{w}sigma", f"must be positive, got {self.sigma}")
        require(self.sigma_start >= self.sigma, f"{w}sigma_start", "must be at least sigma")
        require(0 < self.sigma_factor < 1, f"{w}sigma_factor", "need 0 < factor < 1")
        require(0 < self.stage_one_sigma <= self.sigma_start, f"{w}stage_one_sigma",
                "need 0 < stage_one_sigma ≤ sigma_start")
        require(0 < self.min_phase < self.horizon, f"{w}min_phase",
                "need 0 < min_phase < horizon")
        require(not (self.schedule or self.strategy == "two_stage")
                or (self.contacts == "implicit" and self.friction_law == "sticking"),
                f"{w}schedule" if self.schedule else f"{w}strategy",
                "a contact schedule's stances stick: it needs contacts = \"implicit\" and "
                "friction_law = \"sticking\"")
        for i, phase in enumerate(self.schedule):
            require(phase[0] > 0, f"{w}schedule[{i}]", f"a duration > 0, got {phase[0]}")
        require(not (self.start and self.start_keyframe), f"{w}start",
                "give start or start_keyframe, not both")
        require(not (self.goal and self.goal_keyframe), f"{w}goal",
                "give goal or goal_keyframe, not both")
        for name in ("effort_weight", "time_weight", "site_weight", "orientation_weight"):
            require(getattr(self, name) >= 0, f"{w}{name}", "must be non-negative")
        require(not (self.site and self.body), f"{w}body", "give site or body, not both")
        target = bool(self.site or self.body)
        require(target or not (self.site_weight or self.site_final or self.goal_quat),
                f"{w}site", "site_weight, site_final and goal_quat need a site or a body")
        require(len(self.goal_quat) in (0, 4), f"{w}goal_quat",
                f"a quaternion [w, x, y, z], got {len(self.goal_quat)} values")
        require(not self.goal_quat or float(np.linalg.norm(self.goal_quat)) > 1e-9,
                f"{w}goal_quat", "the quaternion is zero")
        require(bool(self.goal_quat) or not self.orientation_weight, f"{w}orientation_weight",
                "needs goal_quat")
        require(self.effort_weight > 0 or self.time_weight > 0 or self.site_weight > 0
                or self.orientation_weight > 0,
                f"{w}effort_weight", "the cost is zero: give a positive weight")


@dataclass(frozen=True)
class Config:
    """A resolved plan configuration: ``[model]``, ``[task]``, ``[transcription]``, ``[solver]``."""

    model: ModelTable = field(default_factory=ModelTable)
    task: Task = field(default_factory=Task)
    transcription: TranscriptionConfig = field(default_factory=TranscriptionConfig)
    solver: SolverConfig = field(default_factory=SolverConfig)

    def check(self, where: str) -> None:
        w = f"{where}." if where else ""
        tr = self.transcription
        require(self.task.contacts != "implicit" or (tr.method == "multiple_shooting" and
                                                     tr.integrator == "semi_implicit_euler"),
                f"{w}transcription.integrator", "a contact-implicit plan (task.contacts = "
                "\"implicit\") steps by method = \"multiple_shooting\", integrator = "
                "\"semi_implicit_euler\" (its contact forces act as impulses)")


@cache
def _model(path: str, digest: str) -> Model:
    return Model(path)


def model_of(path: str | Path) -> Model:
    """The model of a file, read once per file and content."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: no such MJCF file")
    return _model(str(path.resolve()), hashlib.sha256(path.read_bytes()).hexdigest())


def _keyframe(model: Model, name: str, where: str) -> tuple[np.ndarray, np.ndarray]:
    if name not in model.keyframes:
        known = ", ".join(model.keyframes) or "none"
        raise ConfigError(f"{where}: no keyframe {name!r} in {model.source} (keyframes: {known})")
    return model.keyframes[name]


def endpoints(model: Model, task: Task) -> tuple[np.ndarray, np.ndarray, set[str]]:
    """The start state, the goal configuration (qpos) and the joints the goal pins."""
    if task.start_keyframe:
        qpos, qvel = _keyframe(model, task.start_keyframe, "task.start_keyframe")
    else:
        qpos = model.joint_values(task.start, model.qpos0, "task.start")
        qvel = np.zeros(model.nv)
    if task.start_keyframe:
        model.check_ranges(qpos, f"task.start_keyframe {task.start_keyframe!r}")
    else:
        model.check_ranges(qpos, "task.start", given=set(task.start))
    if task.goal_keyframe:
        goal = _keyframe(model, task.goal_keyframe, "task.goal_keyframe")[0]
        pinned = {j.name for j in model.joints}
    else:
        goal = model.joint_values(task.goal, qpos, "task.goal")
        pinned = set(task.goal)
    model.check_ranges(goal, f"task.goal_keyframe {task.goal_keyframe!r}"
                       if task.goal_keyframe else "task.goal", pinned)
    return model.state(qpos, qvel), goal, pinned


def _final(model: Model, task: Task, goal: np.ndarray, pinned: set[str]) -> tuple:
    nx, out = model.nx, []
    for j in model.joints:
        if j.name not in pinned:
            continue
        sq, _ = model.slices[j.name]
        if j.kind in ("hinge", "slide"):
            out.append(state_equals(f"goal_{j.name}", nx, range(sq.start, sq.stop), goal[sq]))
            continue
        if j.kind == "free":
            out.append(state_equals(f"goal_{j.name}_position", nx, range(sq.start, sq.start + 3),
                                    goal[sq][:3]))
        block = next(b for b in model.layout.blocks if b.coords.stop == sq.stop)
        out.extend(orientation_equals(f"goal_{j.name}", nx, block, "quat", goal[sq][-4:]))
    if task.goal_at_rest:
        out.append(state_equals("goal_at_rest", nx, range(model.nq, nx), np.zeros(model.nv)))
    if task.site_final:
        out.append(_site_goal(model, task))
    if not out:
        raise ConfigError("task.goal: the goal pins nothing (name joints, a keyframe, "
                          "goal_at_rest or site_final)")
    return tuple(out)


def _target(model: Model, task: Task, x):
    """The task's target frame at ``x``: (p_world, R_world) of its site or body."""
    return model.frame_pose(task.site, task.body)(x)


def _goal_rotation(task: Task) -> ca.DM:
    from planner.lie import quat

    q = np.asarray(task.goal_quat, dtype=float)
    return quat.to_dcm(ca.DM(q / np.linalg.norm(q)))


def _site_goal(model: Model, task: Task) -> Constraint:
    """The target (a site, or a body's frame) at its goal at the end: its position, and with
    ``goal_quat`` its orientation (R_goalᵀ R = I: the skew part's three rows zero and the trace
    above 1, which leaves out the half-turn that also zeroes the skew part), over the rows the
    joints can move (a planar arm's hand never leaves its plane: an equality on that coordinate
    would be a zero row, which IPOPT reports as infeasible); a fixed row off its goal is
    refused."""
    x, T = ca.SX.sym("x", model.nx), ca.SX.sym("T")
    p, R = _target(model, task, x)
    name = task.site or task.body
    what = f"{'site' if task.site else 'body'} {name!r}"
    values, lb, ub = [p[i] for i in range(3)], list(task.site_goal), list(task.site_goal)
    if task.goal_quat:
        E = _goal_rotation(task).T @ R
        values += [(E[2, 1] - E[1, 2]) / 2, (E[0, 2] - E[2, 0]) / 2, (E[1, 0] - E[0, 1]) / 2,
                   ca.trace(E)]
        lb += [0.0, 0.0, 0.0, 1.0]
        ub += [0.0, 0.0, 0.0, np.inf]
    rows = [i for i, v in enumerate(values) if ca.depends_on(v, x)]
    for i in sorted(set(range(len(values))) - set(rows)):
        fixed = float(ca.Function("v", [x], [values[i]])(np.zeros(model.nx)))
        if lb[i] - 1e-9 <= fixed <= ub[i] + 1e-9:
            continue
        if i < 3:
            raise ConfigError(f"task.site_goal: the model holds {what} at {'xyz'[i]} = "
                              f"{fixed:g}; it cannot reach {lb[i]:g}")
        raise ConfigError(f"task.goal_quat: the model cannot turn {what} to that orientation "
                          "(no joint turns it that way)")
    return Constraint(f"goal_{name}", ca.Function(
        f"goal_{name}", [x, T], [ca.vertcat(*(values[i] for i in rows))], ["x", "T"], ["p"]),
        np.array([lb[i] for i in rows]), np.array([ub[i] for i in rows]))


def _path(model: Model) -> tuple[Constraint, ...]:
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", len(model.actuators))
    out = []
    limited = [i for i, a in enumerate(model.actuators) if a.forcerange is not None]
    if limited:
        f = model.forces(x, u)
        out.append(Constraint("actuator_forcerange", ca.Function(
            "actuator_forcerange", [x, u], [ca.vertcat(*(f[i] for i in limited))],
            ["x", "u"], ["f"]),
            np.array([model.actuators[i].forcerange[0] for i in limited]),
            np.array([model.actuators[i].forcerange[1] for i in limited]), nodes="both"))
    for name, angle in model.ball_limits().items():
        sq, _ = model.slices[name]
        w = x[sq.start]
        out.append(Constraint(f"{name}_range", ca.Function(
            f"{name}_range", [x], [w ** 2 - np.cos(angle / 2) ** 2], ["x"], ["c"]),
            np.zeros(1), np.full(1, np.inf), nodes="both"))
    return tuple(out)


def _scales(model: Model) -> np.ndarray:
    return np.array([max(abs(a.ctrlrange[0]), abs(a.ctrlrange[1])) if a.ctrlrange else 1.0
                     for a in model.actuators])


def _running_cost(model: Model, task: Task) -> ca.Function:
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", len(model.actuators))
    l = task.effort_weight * ca.sumsqr(u / ca.DM(_scales(model)))
    if task.site_weight or task.orientation_weight:
        p, R = _target(model, task, x)
        l += task.site_weight * ca.sumsqr(p - ca.DM(task.site_goal))
        if task.orientation_weight:  # the chordal distance on SO(3): 2 (1 − cos θ)
            l += task.orientation_weight * (3 - ca.trace(_goal_rotation(task).T @ R))
    return ca.Function("cost", [x, u], [l], ["x", "u"], ["l"])


def _guess(model: Model, x0: np.ndarray, goal: np.ndarray, N: int, horizon: float,
           via: tuple[np.ndarray, ...] = ()):
    """Positions moved piecewise linearly from start through the poses ``via`` to the goal,
    evenly spaced in time (quaternions normalised along the way), hinges and slides at each
    piece's constant rate, rotations at rest; no control."""
    poses = np.vstack([x0[:model.nq], *via, goal])
    knots = np.linspace(0.0, 1.0, len(poses))
    s = np.linspace(0.0, 1.0, N + 1)
    q = np.column_stack([np.interp(s, knots, poses[:, i]) for i in range(model.nq)])
    v = np.zeros((N + 1, model.nv))
    piece = np.minimum(np.searchsorted(knots, s, side="right") - 1, len(poses) - 2)
    span = horizon / (len(poses) - 1)
    for j in model.joints:
        sq, sv = model.slices[j.name]
        if j.kind in ("hinge", "slide"):
            rate = np.diff(poses[:, sq.start]) / span
            v[:, sv.start - model.nq] = rate[piece]
        else:
            r = slice(sq.stop - 4, sq.stop)
            q[:, r] /= np.linalg.norm(q[:, r], axis=1, keepdims=True)
    return np.hstack([q, v]), np.zeros((N, len(model.actuators)))


def _task_bounds(model: Model, task: Task, x0: np.ndarray, goal: np.ndarray,
                 pinned: set[str]) -> tuple[np.ndarray, np.ndarray]:
    """The model's state bounds narrowed by ``task.bounds``; a joint that is not a hinge or a
    slide, a range upside down, or a start or pinned goal outside it is refused, named."""
    lb, ub = model.bounds()
    kinds = {j.name: j.kind for j in model.joints}
    for name, values in task.bounds.items():
        where = f"task.bounds.{name}"
        if name not in kinds:
            raise ConfigError(f"{where}: no joint {name!r} in {model.source} "
                              f"(joints: {', '.join(kinds)})")
        if kinds[name] not in ("hinge", "slide"):
            raise ConfigError(f"{where}: a {kinds[name]} joint; bounds take hinges and slides")
        if len(values) != 2 or not values[0] < values[1]:
            raise ConfigError(f"{where}: need [low, high] with low < high, got {list(values)}")
        i = model.slices[name][0].start
        lb[i], ub[i] = max(lb[i], values[0]), min(ub[i], values[1])
        for what, value in (("task.start", x0[i]), *((("task.goal", goal[i]),)
                                                      if name in pinned else ())):
            if not lb[i] - 1e-9 <= value <= ub[i] + 1e-9:
                raise ConfigError(f"{what}: joint {name!r} at {value:g} is outside "
                                  f"{where} [{lb[i]:g}, {ub[i]:g}]")
    return lb, ub


# chosen: a start this far into the ground (1 mm, MuJoCo's contact margin of many models) is
# a pose the twin pushes out at once; the plan's gap ≥ 0 holds from the first interval on
PENETRATION = 1e-3


def _check_above_ground(model: Model, contacts, x0: np.ndarray) -> None:
    """Refuse a start that puts a contact point into the ground, naming it."""
    for c in contacts:
        gap = float(c.gap(x0))
        if gap < -PENETRATION:
            raise ConfigError(f"task.start: geom {c.geom!r} ({c.name}) starts {-gap * 1e3:.3g} mm "
                              f"into the ground in {model.source}")


def build_problem(config: Config) -> tuple[Problem, np.ndarray, np.ndarray, np.ndarray | None,
                                           Model]:
    task, tr = config.task, config.transcription
    if tr.rotation != "quat":
        raise ConfigError("transcription.rotation: an MJCF model's rotations are quaternions, "
                          f"as MuJoCo's (got {tr.rotation!r})")
    model = model_of(config.model.mjcf)
    if task.site and task.site not in model.sites:
        raise ConfigError(f"task.site: no site {task.site!r} in {model.source} "
                          f"(sites: {', '.join(model.sites) or 'none'})")
    if task.body and task.body not in model.frame_bodies:
        raise ConfigError(f"task.body: no moving body {task.body!r} in {model.source} "
                          f"(bodies: {', '.join(model.frame_bodies)})")
    x0, goal, pinned = endpoints(model, task)
    N = tr.intervals
    lb, ub = _task_bounds(model, task, x0, goal, pinned)
    ctrl = [a.ctrlrange or (-np.inf, np.inf) for a in model.actuators]
    ode, path, algebraic, contacts, parameters = model.ode, _path(model), (), (), ()
    u_lb, u_ub = np.array([c[0] for c in ctrl]), np.array([c[1] for c in ctrl])
    cost, final = _running_cost(model, task), _final(model, task, goal, pinned)
    if task.contacts == "implicit":
        contacts = model.contact_points(task.friction_law)
        _check_above_ground(model, contacts, x0)
        algebraic = complementarity.algebraic(contacts)
        nz = sum(a.size for a in algebraic)
        ode = model.contact_ode(contacts)
    if task.schedule:
        phases, final = _scheduled_phases(model, task, contacts, ode, path, cost, u_lb,
                                          u_ub, N), (*final, _total_time(model, task))
    else:
        if contacts:
            path = (*path, *complementarity.constraints(contacts, model.nx, nz, 1, 0))
            parameters = (Parameter("sigma", np.array([task.sigma])),)
        phases = (Phase(PHASE, ode, N, task.horizon, cost, u_lb=u_lb, u_ub=u_ub,
                        duration_bounds=tuple(task.time_bounds) if task.free_time else None,
                        path=path, implicit=None if contacts else model.implicit,
                        algebraic=algebraic,
                        contacts=tuple(dict.fromkeys(c.geom for c in contacts))),)
    problem = Problem(
        name=f"{model.path.stem}/{task.kind}", state_names=model.state_names,
        control_names=model.control_names, phases=phases, x_lb=lb, x_ub=ub,
        layout=model.layout,
        initial=(state_equals("initial_state", model.nx, range(model.nx), x0),),
        final=final, time_weight=task.time_weight,
        parameters=parameters, contact_points=contacts)
    via = tuple(_keyframe(model, k, f"task.guess_keyframes[{i}]")[0]
                for i, k in enumerate(task.guess_keyframes))
    Z = None
    if contacts and not via:  # standing still where it starts, held there as far as it can be
        u0, z0 = model.standing_guess(x0, contacts)
        X, U, Z = np.tile(x0, (N + 1, 1)), np.tile(u0, (N, 1)), np.tile(z0, (N, 1))
    else:
        X, U = _guess(model, x0, goal, N, task.horizon, via)
    return problem, X, U, Z, model


# chosen: a scheduled phase's step stays within half its planned length either way (its
# intervals are counted from the schedule's durations): free to stretch further, the first-order
# time stepping's error is what the optimum exploits (Gymnasium's hopper stretched a four-
# interval flight to 0.71 s, 176 ms steps, and its cost fell 3.4× to a plan its twin could not
# follow)
STEP_CHANGE = 0.5
# chosen: a body held on the ground in a scheduled phase presses on it with at least 1% of the
# model's weight (without a least push the leg's planned stance held its foot on the floor
# with no force for 33 ms, where its twin lifted off and bounced)
MIN_PUSH = 0.01


def _modes(task: Task, contacts) -> tuple[contact_modes.Mode, ...]:
    """The task's schedule as modes, each contact point it names one of the model's."""
    names = [c.name for c in contacts]
    for i, (_, held) in enumerate(task.schedule):
        for name in held:
            if name not in names:
                raise ConfigError(f"task.schedule[{i}]: no contact point {name!r} (points: "
                                  f"{', '.join(names)})")
    return tuple(contact_modes.Mode(float(d), tuple(held)) for d, held in task.schedule)


def _scheduled_phases(model: Model, task: Task, contacts, ode, path, cost, u_lb, u_ub,
                      intervals: int) -> tuple[Phase, ...]:
    """One phase per mode of the task's schedule (``planner.ocp.contact_modes``): its points
    held or free, its duration free, its share of the intervals by its duration."""
    modes = _modes(task, contacts)
    nz = 2 * len(contacts)
    geoms = {c.name: c.geom for c in contacts}
    push = MIN_PUSH * model.moving_mass * float(np.linalg.norm(model.tree.spec.gravity))
    counts = contact_modes.phase_intervals(modes, intervals)
    h = sum(m.duration for m in modes) / sum(counts)
    out = []
    for name, mode, n in zip(contact_modes.phase_names(modes), modes, counts, strict=True):
        algebraic, held = contact_modes.phase_parts(contacts, mode.held, model.nx, nz, push)
        bounds = (n * h * (1 - STEP_CHANGE), n * h * (1 + STEP_CHANGE))
        out.append(Phase(name, ode, n, float(np.clip(mode.duration, *bounds)), cost,
                         u_lb=u_lb, u_ub=u_ub, duration_bounds=bounds, path=(*path, *held),
                         algebraic=algebraic,
                         contacts=tuple(dict.fromkeys(geoms[p] for p in mode.held))))
    return tuple(out)


def _total_time(model: Model, task: Task) -> Constraint:
    """The phases' durations sum to the horizon (within ``time_bounds``, with ``free_time``)."""
    x, T = ca.SX.sym("x", model.nx), ca.SX.sym("T")
    lo, hi = task.time_bounds if task.free_time else (task.horizon, task.horizon)
    return Constraint("horizon", ca.Function("horizon", [x, T], [T], ["x", "T"], ["total"]),
                      np.array([lo]), np.array([hi]))


def build(config: Config) -> Build:
    problem, X, U, Z, model = build_problem(config)
    extra = {"mjcf_sha256": model.digest}
    if model.contacts:  # the twin can touch where the plan does not
        extra["contact_free"] = {"pairs": len(model.contacts),
                                 "example": list(model.contacts[0])}
    if model.frictionloss:  # planned without it (model.frictionloss = ignore)
        extra["frictionloss_ignored"] = [{"element": e, "frictionloss": f}
                                         for e, f in model.frictionloss]
    if config.task.contacts == "implicit":
        extra["contacts"] = "implicit"
        extra.pop("contact_free", None)  # the ground is planned; other pairs are said below
        others = unplanned_pairs(config)
        if others:
            extra["contact_free"] = {"pairs": len(others), "example": list(others[0])}
    if config.task.schedule:  # each phase standing where the plan starts
        guess = {ph.name: Guess(X[:ph.intervals + 1], U[:1].repeat(ph.intervals, 0),
                                ph.duration, np.zeros((ph.intervals, ph.nz)))
                 for ph in problem.phases}
    else:
        guess = {PHASE: Guess(X, U, config.task.horizon, Z)}
    return Build(problem, guess, extra)


def stages(config: Config):
    """A contact-implicit task's σ homotopy (``strategy = homotopy``), or the homotopy to
    ``stage_one_sigma`` and then the problem on the contact schedule it found
    (``two_stage``); one solve otherwise (a task with a schedule is one solve)."""
    from planner.stages import Stage, homotopy

    task = config.task
    if task.contacts != "implicit" or task.strategy == "single" or task.schedule:
        return (Stage("plan", config),)
    end = task.sigma if task.strategy == "homotopy" else task.stage_one_sigma
    down = homotopy(lambda s: replace(config, task=replace(task, sigma=s)), task.sigma_start,
                    task.sigma_factor, end)
    if task.strategy == "homotopy":
        return down
    return (*down, Stage("scheduled", down[-1].config, derive=scheduled_config,
                         warm=lambda segments: scheduled_guess(
                             scheduled_config(down[-1].config, segments), segments)))


def scheduled_config(config: Config, segments) -> Config:
    """The two-stage strategy's second stage: the task on the contact schedule of the
    contact-implicit solution ``segments`` (``contact_modes.schedule``), on as many
    intervals."""
    model = model_of(config.model.mjcf)
    seg = segments[0]
    contacts = model.contact_points(config.task.friction_law)
    gaps = np.column_stack([np.asarray(c.gap.map(len(seg.t))(seg.states.T)).ravel()
                            for c in contacts])
    modes = contact_modes.schedule(seg.t, gaps, tuple(c.name for c in contacts),
                                   config.task.min_phase)
    schedule = tuple((m.duration, m.held) for m in modes)
    return replace(config, task=replace(config.task, schedule=schedule))


def scheduled_guess(config: Config, segments) -> dict[str, Guess]:
    """Each scheduled phase's guess from the contact-implicit solution: its states, controls
    and contact forces on the phase's own grid (``contact_modes.guess_from``)."""
    seg = segments[0]
    modes = _modes(config.task, model_of(config.model.mjcf).contact_points("sticking"))
    out, t0 = {}, float(seg.t[0])
    for name, mode, n in zip(contact_modes.phase_names(modes), modes,
                             contact_modes.phase_intervals(modes, config.transcription
                                                           .intervals), strict=True):
        out[name] = contact_modes.guess_from(seg, t0, mode.duration, n)
        t0 += mode.duration
    return out


def unplanned_pairs(config: Config) -> list[tuple[str, str]]:
    """The geom pairs the twin may make that the plan does not plan: every pair of a
    contact-free plan, those not with the ground of a contact-implicit one."""
    model = model_of(config.model.mjcf)
    if config.task.contacts != "implicit":
        return list(model.contacts)
    return [p for p in model.contacts if not _with_ground(model, p)]


def _with_ground(model: Model, pair: tuple[str, str]) -> bool:
    """Whether a pair the twin may make is one a contact-implicit plan plans."""
    planned = {(p.geom, p.plane) for p in model.ground_points()}
    return tuple(pair) in planned or tuple(reversed(pair)) in planned

