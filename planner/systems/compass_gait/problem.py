"""The compass gait's tasks: passive, actuated and robust periodic gaits, the robust gait's
noise model and chance constraints, and the stages a robust gait is planned in."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import casadi as ca
import numpy as np

from planner.config import require
from planner.errors import ConfigError
from planner.ocp.problem import Build, Constraint, Guess, Problem
from planner.ocp.settings import SolverConfig, TranscriptionConfig
from planner.stages import Stage
from planner.systems.compass_gait.model import NAME, STATE_NAMES, Model


@dataclass(frozen=True)
class Task:
    """``passive``: zero torque on a slope, the periodic OCP finds the limit cycle near the
    guess. ``actuated``: a gait at ``speed`` (m/s along the slope) minimising the integral of
    the hip torque squared, |u| ≤ ``torque_max``. The guess is a post-impact state and step
    time (the published stable gait by default). Every gait steps forward by at least
    ``min_step`` (m, the post-impact distance between the feet): this rules out the degenerate
    orbit of a walker standing with its legs together, which meets the guard at rest on level
    ground, and gaits walking backwards up the slope.

    ``robust``: the actuated gait made robust to generalized-force white noise of intensity
    ``noise_intensity`` ((N m)² s, on the stance and the swing hinge, as the twin's
    ``force_noise`` injects it): its periodic covariance is part of the NLP, which requires the
    orbit to be stable open loop, and each chance constraint holds with probability
    ``confidence`` — the stance foot's normal force non-negative and inside the friction cone
    (coefficient ``friction``) at every node, and the swing foot above the slope at every node
    where, on the nominal gait, it is more than ``clearance_ahead`` in front of the stance foot
    (behind that the twin's stepping stones leave a pit for it). ``covariance_weight``
    penalises trace(P⁻). The nominal optimum (the ``actuated`` task with the same numbers) is
    solved first, as the warm start and for comparison. Where that optimum is unstable open
    loop its periodic covariance does not exist to start from: ``continue_from`` names a
    robust task preset of this system whose gait (planned first, unless a warm start is
    given) starts the robust problem instead, orbit and covariance."""

    kind: Literal["passive", "actuated", "robust"] = "passive"
    slope_deg: float = 3.0
    speed: float = 0.0
    torque_max: float = 10.0
    step_time_bounds: tuple[float, float] = (0.3, 1.5)
    guess: tuple[float, float, float, float] = (0.2187, -0.3234, -1.0918, -0.3772)
    guess_step_time: float = 0.735
    min_step: float = 0.1  # m, chosen: a fifth of the published gait's 0.535 m
    noise_intensity: tuple[float, float] = (0.0, 0.0)
    confidence: float = 0.9772  # γ = 2
    friction: float = 1.0  # the twin's foot friction (mjcf/compass_gait/README.md)
    clearance_ahead: float = 0.2  # m: the stepping stones' pit ahead of a foothold (PIT_AHEAD)
    covariance_weight: float = 0.0
    continue_from: str = ""

    def check(self, where: str) -> None:
        w = f"{where}." if where else ""
        require(-10 < self.slope_deg < 20, f"{w}slope_deg", f"need -10 < slope < 20 degrees, "
                f"got {self.slope_deg}")
        lo, hi = self.step_time_bounds
        require(0 < lo < hi, f"{w}step_time_bounds", f"need 0 < min < max, got {[lo, hi]}")
        require(lo <= self.guess_step_time <= hi, f"{w}guess_step_time",
                "lies outside step_time_bounds")
        require(self.torque_max > 0, f"{w}torque_max", "must be positive")
        require(0 < self.min_step < 1, f"{w}min_step", f"need 0 < min_step < 1 m (the leg "
                f"length), got {self.min_step}")
        if self.kind in ("actuated", "robust"):
            require(self.speed > 0, f"{w}speed", f"an {self.kind} gait needs a speed > 0, got "
                    f"{self.speed}")
        if self.kind == "robust":
            require(len(self.noise_intensity) == 2 and min(self.noise_intensity) > 0,
                    f"{w}noise_intensity", "a robust gait needs two positive intensities, "
                    f"got {list(self.noise_intensity)}")
            # the twin injects it on leg a and leg b, which take turns as the stance leg
            require(self.noise_intensity[0] == self.noise_intensity[1], f"{w}noise_intensity",
                    "the stance and swing hinges' intensities must be equal (the legs swap "
                    "roles every step)")
            require(0.5 < self.confidence < 1, f"{w}confidence",
                    f"need 0.5 < confidence < 1, got {self.confidence}")
            require(self.friction > 0, f"{w}friction", "must be positive")
            require(self.covariance_weight >= 0, f"{w}covariance_weight",
                    "must be non-negative")
        require(not self.continue_from or self.kind == "robust", f"{w}continue_from",
                "only a robust gait continues from another")


@dataclass(frozen=True)
class Config:
    task: Task = field(default_factory=Task)
    # the stance phase by multiple shooting (``intervals`` × ``substeps`` RK4 steps) or by
    # collocation (``degree`` Legendre or Radau points per interval)
    transcription: TranscriptionConfig = field(default_factory=lambda: TranscriptionConfig(
        integrator="rk4", intervals=40, substeps=4))
    solver: SolverConfig = field(default_factory=SolverConfig)

    def check(self, where: str) -> None:
        w = f"{where}." if where else ""
        require(self.task.kind != "robust" or self.transcription.method == "multiple_shooting",
                f"{w}transcription.method", "the robust gait needs multiple_shooting (its "
                "covariance follows the shooting intervals' sensitivities)")


CONVENTION = ("absolute leg angles from the vertical just after heel strike, "
              "foot = hip + l (sin θ, −cos θ)")


def build_problem(config: Config) -> Build:
    """The periodic OCP of a configuration: one stance phase ending at the heel strike, whose
    impact lands on the first state; the guess runs from the task's post-impact state to
    the legs swapped and faster."""
    task, ts = config.task, config.transcription
    model = Model(np.deg2rad(task.slope_deg))
    x = ca.SX.sym("x", 4)
    bound = 0.0 if task.kind == "passive" else task.torque_max
    stance = replace(model.stance, intervals=ts.intervals, duration=task.guess_step_time,
                     duration_bounds=tuple(task.step_time_bounds), u_lb=np.full(1, -bound),
                     u_ub=np.full(1, bound))
    T = ca.SX.sym("T")
    chord = 2 * model.leg_length * ca.sin((x[0] - x[1]) / 2)  # post-impact feet apart
    initial = (Constraint("step_length", ca.Function("step", [x, T], [chord], ["x", "T"],
                                                     ["step"]),
                          np.full(1, task.min_step), np.full(1, 2 * model.leg_length)),)
    if task.kind != "passive":
        initial += (Constraint("speed", ca.Function("speed", [x, T], [chord / T], ["x", "T"],
                                                    ["speed"]),
                               np.full(1, task.speed), np.full(1, task.speed)),)
    problem = Problem(f"{NAME}/{task.kind}", STATE_NAMES, ("hip_torque",), (stance,),
                      np.full(4, -np.inf), np.full(4, np.inf), initial=initial, periodic=True,
                      convention=CONVENTION)
    x0 = np.asarray(task.guess, dtype=float)
    xT = np.array([x0[1], x0[0], 1.4 * x0[2], 4.8 * x0[3]])  # the legs swapped, faster
    s_ = np.linspace(0.0, 1.0, ts.intervals + 1)[:, None]
    guess = Guess((1 - s_) * x0 + s_ * xT, np.zeros((ts.intervals, 1)), task.guess_step_time)
    return Build(problem, {"stance": guess})


def stages(config: Config) -> tuple[Stage, ...]:
    """A robust gait is planned in stages: its nominal optimum (the ``actuated`` task with the
    same numbers, kept beside it for comparison), then the robust problem from that orbit and
    its covariance — after, where ``continue_from`` names one, a robust preset of this system
    planned first, whose gait starts both instead (at an unstable nominal optimum no periodic
    covariance exists to start from)."""
    task = config.task
    if task.kind != "robust":
        return (Stage("plan", config),)
    nominal = replace(config, task=replace(task, kind="actuated", continue_from=""))
    out: tuple[Stage, ...] = ()
    if task.continue_from:
        from planner import systems

        start = systems.get(NAME).load_config(task.continue_from)
        if start.task.kind != "robust" or start.task.continue_from:
            raise ConfigError(f"task.continue_from: {task.continue_from!r} must be a robust "
                              "task that does not continue from another")
        if start.transcription.intervals != config.transcription.intervals:
            raise ConfigError(f"task.continue_from: {task.continue_from!r} has "
                              f"{start.transcription.intervals} intervals, this task "
                              f"{config.transcription.intervals}")
        out = (Stage(task.continue_from, continue_from=task.continue_from),)
    return (*out, Stage("nominal", nominal, keep=True),
            Stage("robust", config, robust=robustness))


def robustness(config: Config, nominal_states: np.ndarray):
    """The noise model and chance constraints of a robust task; the clearance nodes are those
    where the nominal gait's swing foot is more than ``clearance_ahead`` in front."""
    from planner.ocp.robust import ChanceConstraint, Robust

    task = config.task
    model = Model(np.deg2rad(task.slope_deg))
    fns = chance_functions(task)
    N = len(nominal_states) - 1
    every = tuple(range(N + 1))
    along = [float(model.swing_foot(xk)[0]) for xk in nominal_states]
    ahead = tuple(k for k in range(N) if along[k] > task.clearance_ahead)
    nodes = {"normal_force": every, "friction_downhill": every, "friction_uphill": every,
             "swing_clearance": ahead}
    chance = tuple(ChanceConstraint(name, "stance", fns[name], nodes[name]) for name in fns)
    return Robust({"stance": model.ode_noise}, np.asarray(task.noise_intensity, dtype=float),
                  task.confidence, chance, task.covariance_weight)


def chance_functions(task: Task) -> dict:
    """The robust task's constraint functions h(x, u) ≥ 0."""
    model = Model(np.deg2rad(task.slope_deg))
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 1)
    nt = model.contact_force(x, u)
    mu = task.friction
    return {"normal_force": ca.Function("n", [x, u], [nt[0]]),
            "friction_downhill": ca.Function("fd", [x, u], [mu * nt[0] - nt[1]]),
            "friction_uphill": ca.Function("fu", [x, u], [mu * nt[0] + nt[1]]),
            "swing_clearance": ca.Function("c", [x, u], [model.swing_foot(x)[1]])}


def config_of(plan) -> Config:
    """A plan's own configuration, rebuilt into the frozen ``Config`` (its defaults once)."""
    from planner.config import build

    return build(Config, plan.config, f"the plan of {plan.task}")
