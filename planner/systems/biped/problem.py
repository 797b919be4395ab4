"""The biped's tasks: energy-optimal periodic walking and running at a prescribed mean speed,
series-elastic or rigid (thesis chapter 6).

One periodic half-cycle from a touchdown to the next (as the twin's replay restarts the plan at
each touchdown), the legs relabelled there so that the foot that landed is foot a:

- **walk**: double stance, foot a just landed, until the trailing foot b's normal force vanishes
  (lift-off); single stance on foot a until foot b touches down (a plastic impact, foot a
  held). Without ``double_stance``, single stance only: foot a leaves at the touchdown itself.
- **run**: stance on foot a until its normal force vanishes (lift-off), flight until foot b
  touches down (a plastic impact).

Constraints at every node: each stance foot's normal force ≥ 0 and inside the friction cone
(the twin's μ), a swinging foot above the ground, the joint ranges (the knee at most −0.05 rad:
no hyperextension), the motors' torque (controls), speed (states) and peak power. The trunk
starts the half-cycle at x = 0 and covers speed × T.

The cost (``objective = "cot"``) is the cost of transport CoT = E / (m g d), d the distance, E
the energy the motors spend: ``positive_work`` counts each motor's positive mechanical work
(negative work is not recovered), ``electrical`` the positive electrical work, mechanical power
plus copper losses summed over the motors. Either is written exactly with slack variables
z ≥ 0 per interval (z ≥ each motor's power, or z ≥ the electrical power, at the interval's first
node), integrated into the state E. ``objective = "effort"`` minimises the integral of the
squared torques instead (10⁻² Σ T², plus 10⁻² Σ z to keep the slacks tight): a smooth
problem, solved first as the gait's warm start (``stages``). ``regularization`` weighs Σ T² in
the cost-of-transport problem too (per second; 0 for the exact problem).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import casadi as ca
import numpy as np

from planner.config import require
from planner.ocp.problem import (
    Algebraic,
    Build,
    Constraint,
    EnergyAccount,
    Guess,
    Impact,
    Parameter,
    Phase,
    Problem,
)
from planner.ocp.settings import SolverConfig, TranscriptionConfig
from planner.systems.biped.model import JOINTS, LEGS, NAME, P_MAX, Model

KNEE_MAX = -0.05  # rad: the published model's knee bound (no hyperextension)


@dataclass(frozen=True)
class ModelConfig:
    """``actuation``: ``sea`` (series-elastic, the robot as built) or ``rigid`` (the motors
    geared straight to the joints)."""

    actuation: Literal["sea", "rigid"] = "sea"

    def check(self, where: str) -> None:
        require(self.actuation in ("sea", "rigid"), f"{where}.actuation" if where else
                "actuation", f"expected 'sea' or 'rigid', got {self.actuation!r}")


@dataclass(frozen=True)
class Task:
    """A periodic gait (``walk`` or ``run``) at mean ``speed`` (m/s) minimising ``cost``; each
    phase's duration lies in ``phase_time_bounds`` (s; its minimum may be 0: the study reads
    the gait an optimum is from its phases' durations, not from the preset that started it).
    The guess: a step of ``guess_step_length`` (m) in ``guess_step_time`` (s)."""

    kind: Literal["walk", "run"] = "walk"
    speed: float = 0.5
    cost: Literal["positive_work", "electrical"] = "positive_work"
    objective: Literal["cot", "effort"] = "cot"
    regularization: float = 0.0
    double_stance: bool = True
    # chosen: 20 ms keeps a phase's intervals meaningful; from a minimum of 0 the series-
    # elastic walk's last stage crept for thousands of iterations (its double stance's
    # controls losing their effect as it shrinks). A minimum of 0 may be set: a gait whose
    # phase sits on 20 ms is reported by the validity check, not published
    phase_time_bounds: tuple[float, float] = (0.02, 1.0)
    guess_step_length: float = 0.3
    guess_step_time: float = 0.5

    def check(self, where: str) -> None:
        w = f"{where}." if where else ""
        require(self.kind in ("walk", "run"), f"{w}kind", f"expected 'walk' or 'run', got "
                f"{self.kind!r}")
        require(0 < self.speed <= 5, f"{w}speed", f"need 0 < speed ≤ 5 m/s, got {self.speed}")
        require(self.cost in ("positive_work", "electrical"), f"{w}cost",
                f"expected 'positive_work' or 'electrical', got {self.cost!r}")
        require(self.objective in ("cot", "effort"), f"{w}objective",
                f"expected 'cot' or 'effort', got {self.objective!r}")
        require(self.regularization >= 0, f"{w}regularization", "must be non-negative")
        lo, hi = self.phase_time_bounds
        require(0 <= lo < hi, f"{w}phase_time_bounds", f"need 0 ≤ min < max, got {[lo, hi]}")
        require(0 < self.guess_step_length < 1, f"{w}guess_step_length",
                "need 0 < length < 1 m")
        require(lo < self.guess_step_time, f"{w}guess_step_time", "below phase_time_bounds")


@dataclass(frozen=True)
class Config:
    model: ModelConfig = field(default_factory=ModelConfig)
    task: Task = field(default_factory=Task)
    # each phase on ``intervals`` intervals of Radau IIA collocation (the double stance on
    # half as many): L-stable, where RK4 needs twelve steps per interval for the
    # series-elastic single stance (tasks/walk.toml)
    transcription: TranscriptionConfig = field(default_factory=lambda: TranscriptionConfig(
        method="collocation", scheme="radau", degree=3, intervals=15))
    solver: SolverConfig = field(default_factory=SolverConfig)



CONVENTION = ("the trunk's position (x from the half-cycle's start, z from its home height), "
              "hips and knees (and motors) of leg a (just landed) and leg b, their rates, and "
              "the energy spent; just after a touchdown")


def _slack(model: Model, cost: str):
    """The slack variables and their path constraints: z ≥ the counted power."""
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", 4)
    _, v, _ = model.split(x)
    P = model.power(v, u)
    if cost == "positive_work":
        z = ca.SX.sym("z", 4)
        bound = z - P
    else:
        z = ca.SX.sym("z", 1)
        bound = z - ca.sum1(P + model.copper_losses(u))
    fn = ca.Function("power_bound", [x, u, z], [bound], ["x", "u", "z"], ["slack"])
    n = z.shape[0]
    return (Algebraic("power", n, 0.0, np.inf, 1.0),
            Constraint("power_bound", fn, np.zeros(n), np.full(n, np.inf), nodes="both"))


def _phase_constraints(model: Model, stance: tuple[str, ...], swinging: tuple[str, ...],
                       lifted: tuple[str, ...] = ()):
    """Contact forces (normal ≥ 0, in the friction cone) of the stance feet, clearance of
    the swinging ones (of those just ``lifted`` off, held in the phase before, from the
    phase's second node on), the motors' peak power."""
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", 4)
    q, v, _ = model.split(x)
    out = []
    if stance:
        lam = model.contact_forces(stance)(x, u)
        mu = model.friction
        rows = []
        for i in range(len(stance)):
            t, n = lam[2 * i], lam[2 * i + 1]
            rows += [n, mu * n - t, mu * n + t]
        out.append(Constraint("contact_forces", ca.Function("cf", [x, u], [ca.vertcat(*rows)],
                                                            ["x", "u"], ["c"]),
                              np.zeros(len(rows)), np.full(len(rows), np.inf)))
    for first, feet in ((0, [f for f in swinging if f not in lifted]),
                        (1, [f for f in swinging if f in lifted])):
        if feet:
            h = ca.vertcat(*[model.foot_height(q, leg) for leg in feet])
            out.append(Constraint("clearance" + ("_lifted" if first else ""),
                                  ca.Function("h", [x], [h], ["x"], ["h"]), np.zeros(len(feet)),
                                  np.full(len(feet), np.inf), first_node=first))
    P = model.power(v, u)
    out.append(Constraint("peak_power", ca.Function("p", [x, u], [P], ["x", "u"], ["P"]),
                          np.full(4, -P_MAX), np.full(4, P_MAX)))
    return tuple(out)


def _bounds(model: Model):
    """Joint ranges (knees at most KNEE_MAX), motor speeds."""
    lb, ub = np.full(model.nx, -np.inf), np.full(model.nx, np.inf)
    names = list(model.state_names)
    for j in JOINTS:
        lo, hi = model.joint_range[j]
        i = names.index(j)
        lb[i], ub[i] = lo, (min(hi, KNEE_MAX) if j.startswith("knee") else hi)
    rates = [f"dmotor_{j}" for j in JOINTS] if model.actuation == "sea" else \
        [f"d{j}" for j in JOINTS]
    for r, w in zip(rates, model.speed_max, strict=True):
        i = names.index(r)
        lb[i], ub[i] = -w, w
    return lb, ub


def build_problem(config: Config) -> Build:
    """The periodic half-cycle of a configuration and its guess."""
    task, ts = config.task, config.transcription
    model = Model(config.model.actuation)
    slack, power_bound = _slack(model, task.cost)
    x, z, T = ca.SX.sym("x", model.nx), ca.SX.sym("z", slack.size), ca.SX.sym("T")
    speed = ca.SX.sym("p", 1)
    u = ca.SX.sym("u", 4)
    # the effort problem also keeps its slacks tight (a small weight on them), so that its
    # energy state starts the cost-of-transport problem where that problem puts it
    if task.objective == "cot":
        running = ca.Function("l", [x, u], [task.regularization * ca.sumsqr(u)], ["x", "u"],
                              ["l"])
    else:
        running = ca.Function("l", [x, u, z], [1e-2 * ca.sumsqr(u) + 1e-2 * ca.sum1(z)],
                              ["x", "u", "z"], ["l"])
    u_max = model.torque_max
    N = ts.intervals
    bounds = tuple(task.phase_time_bounds)

    def phase(name, stance, swinging, intervals, guard, jump, lifted=(), held=None, end=()):
        impact = None if held is None else Impact(
            model.touchdown_impulse(b, held), tuple(f"foot_{leg}" for leg in (*held, b)),
            model.friction)
        return Phase(name, model.dynamics(stance, slack.size), intervals,
                     task.guess_step_time * intervals / N, running, -u_max, u_max,
                     duration_bounds=bounds, guard=guard, jump=jump, end=end,
                     path=(power_bound, *_phase_constraints(model, stance, swinging, lifted)),
                     algebraic=(slack,), contacts=tuple(f"foot_{leg}" for leg in stance),
                     contact_force=model.contact_forces(stance) if stance else None,
                     impact=impact, friction=model.friction if stance else None)

    height_b = ca.Function("touchdown", [x], [model.foot_height(model.split(x)[0], "b")],
                           ["x"], ["g"])

    def lift_off(stance, leg):  # the normal force of ``leg``, one of ``stance``, vanishes
        i = 2 * stance.index(leg) + 1
        return ca.Function("lift_off", [x, u], [model.contact_forces(stance)(x, u)[i]],
                           ["x", "u"], ["g"])

    def no_friction(stance, leg):  # and its tangential force with it: its cone is a point
        i = 2 * stance.index(leg)
        return (Constraint("lift_off_tangential", ca.Function(
            "t", [x, u], [model.contact_forces(stance)(x, u)[i]], ["x", "u"], ["t"]),
            np.zeros(1), np.zeros(1)),)

    a, b = LEGS
    if task.kind == "walk" and task.double_stance:
        # the trailing foot's tangential force is not held to vanish with its normal one at
        # its lift-off: so held, the series-elastic walk's last stage crept for over 1290
        # iterations (`twinplan plan biped --task walk`); the validity check reports it
        phases = (phase("double", (a, b), (), max(N // 2, 2), lift_off((a, b), b), None),
                  phase("single", (a,), (b,), N, height_b,
                        model.touchdown(b, (a,), swap=True), lifted=(b,), held=(a,)))
    elif task.kind == "walk":  # foot b was a, in stance until the touchdown
        phases = (phase("single", (a,), (b,), N, height_b, model.touchdown(b, (), swap=True),
                        lifted=(b,), held=()),)
    else:
        phases = (phase("stance", (a,), (b,), N, lift_off((a,), a), None,
                        end=no_friction((a,), a)),
                  phase("flight", (), (a, b), N, height_b, model.touchdown(b, (), swap=True),
                        lifted=(a,), held=()))
    names = list(model.state_names)
    ix, iE = names.index("x"), names.index("energy")
    down = (a, b) if task.kind == "walk" and task.double_stance else (a,)  # at the start
    q0, v0, _ = model.split(x)
    held = [model.foot_height(q0, leg) for leg in down] + \
        [model._feet[leg][0](q0) @ v0 for leg in down]
    start = Constraint("start", ca.Function("start", [x, T], [ca.vertcat(x[ix], x[iE], *held)],
                                            ["x", "T"], ["c"]),
                       np.zeros(2 + 3 * len(down)), np.zeros(2 + 3 * len(down)))
    # the feet down at the start are held there by the constraints above, so periodicity of
    # the coordinates they determine would repeat them (and, the contacts held only to the
    # integrator's accuracy along the cycle, make the constraints nearly dependent: IPOPT's
    # multipliers grow without bound): the trunk's height and rates, and with both feet down
    # the trailing knee and leg b's rates
    dependent = ["z", "dx", "dz"] + (["knee_b", "dhip_b", "dknee_b"] if len(down) == 2 else [])
    skip = (ix, iE, *(names.index(n) for n in dependent))
    covered = Constraint("mean_speed", ca.Function("d", [x, T, speed], [x[ix] - speed * T],
                                                   ["x", "T", "p"], ["c"]),
                         np.zeros(1), np.zeros(1))
    cot = ca.Function("cot", [x, T, speed], [x[iE] / (model.mass * model.gravity * speed * T)],
                      ["x", "T", "p"], ["cot"]) if task.objective == "cot" else None
    lb, ub = _bounds(model)
    problem = Problem(f"{NAME}/{task.kind}", model.state_names, model.control_names, phases,
                      lb, ub, initial=(start,), final=(covered,), terminal_cost=cot,
                      periodic=True, periodic_skip=skip, neutral=(ix, iE),
                      parameters=(Parameter("speed", np.array([task.speed])),),
                      convention=CONVENTION, energy=_account(model, phases))
    return Build(problem, _guess(model, task, phases, slack.size))


def _account(model: Model, phases) -> EnergyAccount:
    """The energy ledger's terms: the tree's energy and its springs' part, the motors' power and
    copper losses, the spring dampers' dissipation, the trunk's x, the held feet's power."""
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", 4)
    q, v, _ = model.split(x)
    dyn = model.tree.dynamics
    kinetic, potential = model.energy()(x)

    def fn(name, expr, controls=False):
        return ca.Function(name, [x, u] if controls else [x], [expr],
                           ["x", "u"] if controls else ["x"], [name])

    return EnergyAccount(
        mechanical=fn("H", kinetic + potential),
        elastic=fn("U_springs", dyn.elastic_energy(q)),
        power=fn("P", model.power(v, u), controls=True),
        dissipation=fn("D", dyn.damping_power(q, v)),
        distance=fn("d", x[list(model.state_names).index("x")]),
        weight=model.mass * model.gravity,
        losses=fn("copper", model.copper_losses(u), controls=True),
        contact_power={p.name: fn("contact_power", _held_power(model, p.contacts, x, u),
                                  controls=True) for p in phases if p.contacts})


def _held_power(model: Model, contacts, x, u):
    """λᵀ J v of the feet a phase holds."""
    stance = tuple(c.removeprefix("foot_") for c in contacts)
    q, v, _ = model.split(x)
    J, _ = model._held(q, v, stance)
    return ca.dot(model.contact_forces(stance)(x, u), J @ v)


def _standing(model: Model, hip_a: float, hip_b: float, knee_a: float, knee_b: float):
    """q with foot a on the ground under these joint angles (motors at their joints: no
    spring deflection)."""
    q = np.zeros(model.nq)
    names = list(model.joint_names)
    for n, val in (("hip_a", hip_a), ("hip_b", hip_b), ("knee_a", knee_a), ("knee_b", knee_b)):
        q[names.index(n)] = val
        if model.actuation == "sea":
            q[names.index(f"motor_{n}")] = val
    foot = np.array(model.foot_position(ca.DM(q), "a")).ravel()
    q[names.index("x")] -= foot[0]
    q[names.index("z")] -= foot[1] - model.foot_radius
    return q


def _guess(model: Model, task: Task, phases, nz: int) -> dict:
    """From standing on foot a with the legs apart (a in front) to the legs swapped, walked at
    the task's speed: naive, no gait known. A run's guess (``_run_guess``) flies."""
    if task.kind == "run":
        return _run_guess(model, task, phases, nz)
    step = task.guess_step_length
    spread = float(np.arcsin(min(step / 2 / 0.44, 0.9)))  # hip angle of half a step
    q0 = _standing(model, spread, -spread, -0.3, -0.3)
    q1 = _standing(model, -spread, spread, -0.3, -0.3)
    q1[list(model.joint_names).index("x")] = q0[0] + step
    total = sum(p.duration for p in phases)
    out, t0 = {}, 0.0
    for p in phases:
        s = (t0 + np.linspace(0.0, p.duration, p.intervals + 1)[:, None]) / total
        Q = (1 - s) * q0 + s * q1
        V = np.tile((q1 - q0) / total, (p.intervals + 1, 1))
        E = np.zeros((p.intervals + 1, 1))
        X = np.hstack([Q, V, E])
        out[p.name] = Guess(X, np.zeros((p.intervals, 4)), p.duration,
                            np.full((p.intervals, nz), 1.0))
        t0 += p.duration
    return out


# chosen: the share of a running half-cycle on the ground in the naive guess (duty factor
# 0.6 of the step, a jog), and how far the knees flex in it (rad): the stance knee yields by
# 0.25 mid-stance, the swing knee folds by 0.8 so that its foot clears the floor
RUN_STANCE_SHARE, STANCE_YIELD, SWING_FOLD = 0.6, 0.25, 0.8


def _run_guess(model: Model, task: Task, phases, nz: int) -> dict:
    """A jog: the hips scissor at constant rate over the half-cycle (leg a from ahead to
    behind), the stance knee yields and the swing knee folds; the trunk advances at the
    guess's speed, foot a on the floor in stance, a ballistic arc in flight down to foot b's
    touchdown. Rates by differences of the positions."""
    T, step = task.guess_step_time, task.guess_step_length
    t_lo = RUN_STANCE_SHARE * T
    spread = float(np.arcsin(min(step / 2 / 0.44, 0.9)))
    names = list(model.joint_names)
    ix, iz = names.index("x"), names.index("z")

    def pose(t):
        s = t / T
        knee_a = -0.3 - (STANCE_YIELD * np.sin(np.pi * t / t_lo) if t <= t_lo else
                         SWING_FOLD * np.sin(np.pi * (t - t_lo) / (T - t_lo)) / 2)
        knee_b = -0.3 - SWING_FOLD * np.sin(np.pi * s)
        return _standing(model, spread * (1 - 2 * s), -spread * (1 - 2 * s), knee_a, knee_b)

    def landing_height():  # the trunk's z with foot b on the floor at the end
        q = pose(T)
        q[iz] = 0.0
        return -float(model.foot_height(ca.DM(q), "b"))

    z_lo, z_td = float(pose(t_lo)[iz]), landing_height()
    out = {}
    for p, (t0, t1) in zip(phases, ((0.0, t_lo), (t_lo, T)), strict=True):
        t = np.linspace(t0, t1, p.intervals + 1)
        Q = np.array([pose(ti) for ti in t])
        Q[:, ix] = step * t / T
        if p.name == "flight":
            s = (t - t_lo) / (T - t_lo)
            apex = model.gravity * (T - t_lo) ** 2 / 8
            Q[:, iz] = (1 - s) * z_lo + s * z_td + 4 * apex * s * (1 - s)
        V = np.gradient(Q, t, axis=0, edge_order=2)
        X = np.hstack([Q, V, np.zeros((len(t), 1))])
        out[p.name] = Guess(X, np.zeros((p.intervals, 4)), t1 - t0,
                            np.full((p.intervals, nz), 1.0))
    return out


def config_of(plan) -> Config:
    """A plan's own configuration, rebuilt into the frozen ``Config``."""
    from planner.config import build

    return build(Config, plan.config, f"the plan of {plan.task}")


def variant(config: Config, **task) -> Config:
    return replace(config, task=replace(config.task, **task))


# chosen: the effort problems that start a gait hold every phase to at least 20 ms; from a
# minimum of 0 the series-elastic walk's pipeline ended at a cost of transport of 1130 (a
# 0.91 s single stance) and the run's diverged (`twinplan plan biped --task walk`, `run`)
EFFORT_PHASE_MIN = 0.02  # s


def stages(config: Config):
    """A gait minimising its cost of transport is planned from the smooth effort problem's
    gait (the same constraints, its phases at least ``EFFORT_PHASE_MIN`` long), node for
    node; a series-elastic one's effort problem from the rigid robot's effort gait
    (``from_rigid``). The gait's own problem then lets a phase shrink to its task's
    minimum."""
    from planner.stages import Stage

    lo, hi = config.task.phase_time_bounds
    effort = variant(config, objective="effort",
                     phase_time_bounds=(max(lo, EFFORT_PHASE_MIN), hi))
    if config.model.actuation == "sea":
        rigid = replace(effort, model=ModelConfig("rigid"))
        first = (Stage("rigid_effort", rigid),
                 Stage("effort", _started_near(effort), warm=from_rigid))
    else:
        first = (Stage("effort", effort),)
    if config.task.objective == "effort":  # the effort gait is the task's own
        return (*first[:-1], replace(first[-1], name="plan"))
    return (*first, Stage("plan", _started_near(config)))


def _started_near(config: Config) -> Config:
    """A solve warm-started from a nearby gait starts IPOPT's barrier at 10⁻⁴ (unless the
    configuration sets it): at its default 0.1 the barrier pushes the iterates away from
    the feasible start it was given, and the solve can end in IPOPT's restoration phase
    where the same start converges at 10⁻⁴."""
    if config.solver.mu_init:
        return config
    return replace(config, solver=replace(config.solver, mu_init=1e-4))


def from_rigid(segments) -> dict:
    """The series-elastic robot's guess from the rigid robot's gait: each motor where its
    spring would carry the rigid motor's torque (θ_motor = θ_joint + T / k), turning with its
    joint."""
    sea, rigid = Model("sea"), Model("rigid")
    k = np.array([70.0, 80.0, 70.0, 80.0])
    out = {}
    for seg in segments:
        q, v, E = (seg.states[:, :rigid.nq], seg.states[:, rigid.nq:2 * rigid.nq],
                   seg.states[:, -1:])
        joints = q[:, 2:6]
        U = np.vstack([seg.controls, seg.controls[-1:]])
        X = np.hstack([q, joints + U / k, v, v[:, 2:6], E])
        assert X.shape[1] == sea.nx
        out[seg.phase] = Guess(X, seg.controls, seg.duration, seg.algebraic)
    return out
