"""The hopper's tasks: hop a distance in a given time, from standing at rest to standing at rest,
through contacts the solver finds (thesis chapter 5).

Two problems of one task:

- **contact-implicit** (``task.schedule`` empty): one phase over the whole horizon, the foot's
  force and sliding speed per interval as variables under relaxed complementarity
  (``planner.ocp.complementarity``, σ the NLP parameter ``sigma``), semi-implicit Euler time
  stepping. No schedule: the solver decides when the foot lands and leaves.
- **hybrid** (``task.schedule`` the phase durations, stance first, then flight and stance
  alternating): the foot held in each stance (normal force ≥ 0, inside the friction cone), in
  the air in each flight (above the ground); a stance ends when the normal force vanishes
  (lift-off), a flight when the gap closes (touchdown: a plastic impact); free durations
  summing to the horizon; RK4. Exact contact by construction.

Both minimise the same effort ∫ Σ (u_i / u_max,i)² dt (dimensionless inputs, so the torque and
the thrust weigh alike). ``strategy`` says how a task is solved (``stages``): ``single`` (the
contact-implicit problem at σ = ``sigma`` straight from the naive guess), ``homotopy`` (σ from
``sigma_start`` down by ``sigma_factor`` to ``sigma``, each solve from the last) or
``two_stage`` (the homotopy down to ``stage_one_sigma`` only, its contact schedule read off,
then the hybrid problem on that schedule from it). The naive guess stands still: every node at
the start state, no force known.

The body stays at least ``min_height`` above the ground (0.3 m, chosen: the twin's body does
not collide, and without a floor under it the least-effort motion lies down at z ≈ 0 and
crawls on its sliding foot, measured at σ = 10⁻³).

A random task (``seed`` ≥ 0, the study's ``large`` family) draws its horizon uniformly from
``horizon_range`` and its mean speed from ``speed_range``: distance = speed × horizon.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import casadi as ca
import numpy as np

from planner.config import require
from planner.integrators import StateLayout
from planner.ocp import complementarity
from planner.ocp.contact_modes import at_least, guess_from
from planner.ocp.problem import Build, Constraint, Guess, Parameter, Phase, Problem
from planner.ocp.settings import SolverConfig, TranscriptionConfig
from planner.systems.hopper.model import NAME, Model

# the published example's bounds on the rates (NOSNOC's hopper OCP): body ±10 m/s, leg angle
# and length ±5 rad/s and m/s; the leg angle within ±π as there
RATE_MAX = np.array([10.0, 10.0, 5.0, 5.0])
HEIGHT_MAX = 1.5  # m, the same example's bound on the body's height


@dataclass(frozen=True)
class Task:
    """Hop ``distance`` (m) in ``horizon`` (s), standing at rest at both ends."""

    kind: Literal["hop"] = "hop"
    distance: float = 0.7
    horizon: float = 1.5
    strategy: Literal["single", "homotopy", "two_stage"] = "two_stage"
    sigma: float = 1e-9
    sigma_start: float = 1.0
    sigma_factor: float = 0.1
    stage_one_sigma: float = 1e-3
    schedule: tuple[float, ...] = ()
    hybrid_intervals: int = 15
    hybrid_substeps: int = 2
    min_phase: float = 0.02
    min_height: float = 0.3
    friction_law: Literal["sticking", "coulomb"] = "sticking"
    seed: int = -1
    horizon_range: tuple[float, float] = (1.0, 3.0)
    speed_range: tuple[float, float] = (0.2, 0.7)

    def check(self, where: str) -> None:
        w = f"{where}." if where else ""
        require(self.kind == "hop", f"{w}kind", f"expected 'hop', got {self.kind!r}")
        require(0 <= self.distance <= 10, f"{w}distance", f"need 0 ≤ distance ≤ 10 m, got "
                f"{self.distance}")
        require(0 < self.horizon <= 20, f"{w}horizon", f"need 0 < horizon ≤ 20 s, got "
                f"{self.horizon}")
        require(self.strategy in ("single", "homotopy", "two_stage"), f"{w}strategy",
                f"expected 'single', 'homotopy' or 'two_stage', got {self.strategy!r}")
        require(self.sigma > 0, f"{w}sigma", f"must be positive, got {self.sigma}")
        require(self.sigma_start >= self.sigma, f"{w}sigma_start", "must be at least sigma")
        require(0 < self.sigma_factor < 1, f"{w}sigma_factor", "need 0 < factor < 1")
        require(0 < self.stage_one_sigma <= self.sigma_start, f"{w}stage_one_sigma",
                "need 0 < stage_one_sigma ≤ sigma_start")
        require(not self.schedule or (all(d > 0 for d in self.schedule)
                                      and len(self.schedule) % 2 == 1),
                f"{w}schedule", "phase durations > 0, stance first and last (an odd count)")
        require(self.hybrid_intervals >= 2, f"{w}hybrid_intervals", "need at least 2")
        require(self.hybrid_substeps >= 1, f"{w}hybrid_substeps", "need at least 1")
        require(0 < self.min_phase < self.horizon, f"{w}min_phase",
                "need 0 < min_phase < horizon")
        require(self.friction_law in ("sticking", "coulomb"), f"{w}friction_law",
                f"expected 'sticking' or 'coulomb', got {self.friction_law!r}")
        require(self.schedule == () or self.friction_law == "sticking", f"{w}friction_law",
                "the hybrid problem's stances stick")
        require(0 <= self.min_height < 0.5, f"{w}min_height", "need 0 ≤ min_height < 0.5 m "
                "(the standing height)")
        lo, hi = self.horizon_range
        require(0 < lo <= hi, f"{w}horizon_range", f"need 0 < min ≤ max, got {[lo, hi]}")
        lo, hi = self.speed_range
        require(0 <= lo <= hi, f"{w}speed_range", f"need 0 ≤ min ≤ max, got {[lo, hi]}")


@dataclass(frozen=True)
class Config:
    task: Task = field(default_factory=Task)
    transcription: TranscriptionConfig = field(default_factory=lambda: TranscriptionConfig(
        integrator="semi_implicit_euler", intervals=75))
    solver: SolverConfig = field(default_factory=SolverConfig)

    def check(self, where: str) -> None:
        w = f"{where}." if where else ""
        require(self.transcription.method == "multiple_shooting", f"{w}transcription.method",
                "the hopper is planned by multiple shooting")
        implicit = not self.task.schedule
        require(not implicit or self.transcription.integrator == "semi_implicit_euler",
                f"{w}transcription.integrator", "the contact-implicit problem steps by "
                "semi_implicit_euler (its forces act as impulses)")


def resolved(task: Task) -> Task:
    """The task with a random draw's horizon and distance (``seed`` ≥ 0)."""
    if task.seed < 0:
        return task
    rng = np.random.default_rng(task.seed)
    horizon = float(rng.uniform(*task.horizon_range))
    speed = float(rng.uniform(*task.speed_range))
    return replace(task, horizon=round(horizon, 4), distance=round(speed * horizon, 4))


def _effort(model: Model, nz: int) -> ca.Function:
    x, u, z = ca.SX.sym("x", model.nx), ca.SX.sym("u", 2), ca.SX.sym("z", nz)
    l = ca.sumsqr(u / ca.DM(model.control_max))
    return ca.Function("effort", [x, u, z], [l], ["x", "u", "z"], ["l"])


def _bounds(model: Model, task: Task):
    lo, hi = model.leg_range
    x_lb = np.r_[-1.0, task.min_height, -np.pi, lo, -RATE_MAX]
    x_ub = np.r_[task.distance + 1.0, HEIGHT_MAX, np.pi, hi, RATE_MAX]
    return x_lb, x_ub


def _ends(model: Model, task: Task, hybrid: bool):
    """Standing at rest at the start and at the goal. Ending in a stance (hybrid), the foot
    held makes the gap and the foot's velocity hold by themselves: only x, z, θ and the rates
    of θ and r are imposed there, the rest follows."""
    from planner.ocp.problem import state_equals

    start, goal = model.standing(0.0), model.standing(task.distance)
    final = [0, 1, 2, 6, 7] if hybrid else list(range(model.nx))
    return (state_equals("start", model.nx, range(model.nx), start),), \
        (state_equals("goal", model.nx, final, goal[final]),)


def _layout(model: Model) -> StateLayout:
    return StateLayout(model.nx, "quat", (), positions=model.nq)


def implicit_problem(model: Model, task: Task, intervals: int) -> Build:
    foot = model.contact_point(task.friction_law)
    contacts = (foot,)
    algebraic = complementarity.algebraic(contacts)
    nz = sum(a.size for a in algebraic)
    path = complementarity.constraints(contacts, model.nx, nz, 1, 0)
    ode = model.free_dynamics(foot)
    phase = Phase("implicit", ode, intervals, task.horizon, _effort(model, nz),
                  -model.control_max, model.control_max, path=path, algebraic=algebraic,
                  contacts=("foot",))
    initial, final = _ends(model, task, hybrid=False)
    x_lb, x_ub = _bounds(model, task)
    problem = Problem(NAME, model.state_names, model.control_names, (phase,), x_lb, x_ub,
                      layout=_layout(model), initial=initial, final=final,
                      parameters=(Parameter("sigma", np.array([task.sigma])),),
                      contact_points=contacts)
    start = model.standing(0.0)
    guess = Guess(np.tile(start, (intervals + 1, 1)), np.zeros((intervals, 2)),
                  algebraic=np.zeros((intervals, nz)))
    return Build(problem, {"implicit": guess})


def phase_names(schedule) -> list[str]:
    """stance_0, flight_0, stance_1, …: the hybrid phases of a schedule."""
    return [f"{'stance' if i % 2 == 0 else 'flight'}_{i // 2}" for i in range(len(schedule))]


def _stance_path(model: Model) -> tuple[Constraint, ...]:
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", 2)
    lam = model.stance_force()(x, u)
    cone = ca.vertcat(lam[1], model.friction * lam[1] - lam[0], model.friction * lam[1] + lam[0])
    fn = ca.Function("foot_force", [x, u], [cone], ["x", "u"], ["cone"])
    return (Constraint("foot_force", fn, np.zeros(3), np.full(3, np.inf), nodes="both"),)


def hybrid_problem(model: Model, task: Task) -> Build:
    stance, flight = model.stance_dynamics(), model.flight_dynamics()
    effort = _effort(model, 0)
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", 2)
    lift_off = ca.Function("lift_off", [x, u], [model.stance_force()(x, u)[1]], ["x", "u"],
                           ["normal"])
    gap = ca.Function("gap", [x], [model.gap(x[:4])], ["x"], ["gap"])
    clearance = Constraint("clearance", gap, np.zeros(1), np.full(1, np.inf), first_node=1)
    N = task.hybrid_intervals
    bounds = (task.min_phase, task.horizon)
    phases = []
    names = phase_names(task.schedule)
    for i, (name, duration) in enumerate(zip(names, task.schedule, strict=True)):
        last = i == len(names) - 1
        if name.startswith("stance"):
            phases.append(Phase(name, stance, N, duration, effort, -model.control_max,
                                model.control_max, duration_bounds=bounds,
                                guard=None if last else lift_off, path=_stance_path(model),
                                contacts=("foot",), contact_force=model.stance_force()))
        else:
            phases.append(Phase(name, flight, N, duration, effort, -model.control_max,
                                model.control_max, duration_bounds=bounds, guard=gap,
                                jump=model.touchdown(), path=(clearance,)))
    T = ca.SX.sym("T")
    xs = ca.SX.sym("x", model.nx)
    horizon = Constraint("horizon", ca.Function("horizon", [xs, T], [T], ["x", "T"], ["total"]),
                         np.array([task.horizon]), np.array([task.horizon]))
    initial, final = _ends(model, task, hybrid=True)
    x_lb, x_ub = _bounds(model, task)
    problem = Problem(NAME, model.state_names, model.control_names, tuple(phases), x_lb, x_ub,
                      layout=_layout(model), initial=initial, final=(*final, horizon))
    start = model.standing(0.0)
    guess = {p.name: Guess(np.tile(start, (N + 1, 1)), np.zeros((N, 2)), p.duration)
             for p in phases}
    return Build(problem, guess)


def build_problem(config: Config) -> Build:
    task = resolved(config.task)
    model = Model()
    if task.schedule:
        return hybrid_problem(model, task)
    return implicit_problem(model, task, config.transcription.intervals)


# -- reading a contact-implicit solution's schedule, and starting the hybrid problem from it ---

def durations(stances: list[tuple[float, float]], horizon: float) -> tuple[float, ...]:
    """The hybrid phase durations of a schedule of stances that starts at 0 and ends at the
    horizon (standing at both ends)."""
    edges = [0.0]
    for i, (down, up) in enumerate(stances):
        if i > 0:
            edges.append(down)
        if i < len(stances) - 1:
            edges.append(up)
    edges.append(horizon)
    d = np.diff(edges)
    return tuple(float(v) for v in d)


def gaps_of(model: Model, states: np.ndarray) -> np.ndarray:
    x = ca.SX.sym("x", model.nx)
    fn = ca.Function("gap", [x], [model.gap(x[:4])])
    return np.asarray(fn.map(len(states))(states.T)).ravel()


def stances_of_segment(model: Model, segment, min_phase: float) -> list[tuple[float, float]]:
    """The contact-implicit solution's stances, the first from 0 and the last to its end."""
    stances = complementarity.stances(segment.t, gaps_of(model, segment.states),
                                      min_phase)
    if not stances or stances[0][0] > segment.t[0] or stances[-1][1] < segment.t[-1]:
        from planner.errors import PlanFailed

        raise PlanFailed("the contact-implicit solution does not stand at both ends: no "
                        "hybrid schedule can be read from it")
    return stances


def hybrid_config(config: Config, segments) -> Config:
    """The two-stage strategy's second stage: the hybrid problem on the contact schedule of
    the contact-implicit solution ``segments``."""
    model = Model()
    seg = segments[0]
    stances = stances_of_segment(model, seg, config.task.min_phase)
    schedule = at_least(durations(stances, float(seg.t[-1] - seg.t[0])),
                        config.task.min_phase)
    task = replace(config.task, schedule=schedule)
    transcription = replace(config.transcription, integrator="rk4",
                            intervals=config.task.hybrid_intervals,
                            substeps=config.task.hybrid_substeps)
    return replace(config, task=task, transcription=transcription)


def hybrid_guess(config: Config, segments) -> dict[str, Guess]:
    """Each hybrid phase's guess from the contact-implicit solution (``contact_modes.
    guess_from``), without its contact variables (the hybrid phases have none)."""
    seg = segments[0]
    out, t0 = {}, float(seg.t[0])
    for name, duration in zip(phase_names(config.task.schedule), config.task.schedule,
                              strict=True):
        g = guess_from(seg, t0, duration, config.task.hybrid_intervals)
        out[name] = Guess(g.states, g.controls, duration)
        t0 += duration
    return out


def _at_sigma(config: Config, sigma: float) -> Config:
    return replace(config, task=replace(config.task, sigma=sigma))


def stages(config: Config):
    """The task's strategy as stages: ``single`` one solve, ``homotopy`` one per σ, each from
    the last; ``two_stage`` the homotopy to ``stage_one_sigma``, then the hybrid problem on
    the schedule it found (a task with a schedule is one hybrid solve)."""
    from planner.stages import Stage, homotopy

    task = config.task
    if task.schedule or task.strategy == "single":
        return (Stage("plan", config),)
    end = task.sigma if task.strategy == "homotopy" else task.stage_one_sigma
    down = homotopy(lambda s: _at_sigma(config, s), task.sigma_start, task.sigma_factor, end)
    if task.strategy == "homotopy":
        return down
    stage_one = config

    def warm(segments):
        return hybrid_guess(hybrid_config(stage_one, segments), segments)

    return (*down, Stage("hybrid", _at_sigma(config, end),
                         derive=lambda c, segments: hybrid_config(c, segments), warm=warm))
