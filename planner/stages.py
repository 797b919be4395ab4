"""Staged solves as data: a task planned as a sequence of solves, each started from the last.

A system whose tasks need more than one solve declares them (``System.stages``: config → a
tuple of ``Stage``): a *continuation* from another task preset of the system, planned whole
first, whose plan starts the next stage; a *plain* stage, the task's problem with another
configuration (a robust gait's nominal optimum); and a *robust* stage, the problem with its
periodic covariance and backed-off chance constraints added (``planner.ocp.robust``), started
from the previous stage's orbit and covariance, or from a robust warm start's. A stage may
*derive* its configuration from the previous stage's solution (a hybrid problem on the
contact schedule a contact-implicit solve found).
Each stage logs IPOPT to ``<log>-<stage>.log`` (the last to the task's log); a stage marked
``keep`` is saved beside the plan as ``plan.<stage>.json``; the plan lists every stage's
status, iterations, times and cost (``extra.stages``). A stage that fails ends the pipeline
with its outcome.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planner.errors import ConfigError


@dataclass(frozen=True)
class Stage:
    """One solve of a staged task. ``continue_from`` names a task preset planned whole (all
    its stages) as this stage; ``robust`` (config, previous stage's node states) → the
    ``Robust`` model this stage adds to the problem; ``warm`` (previous stage's segments) →
    this stage's guess per phase, where the previous stage's solution is not one of this
    stage's problem node for node (another model of the system: the rigid robot's gait
    starting the series-elastic one)."""

    name: str
    config: object = None
    continue_from: str = ""
    robust: Callable | None = None
    keep: bool = False
    warm: Callable | None = None
    # (this stage's config, the previous stage's segments) → the config this stage solves:
    # a problem whose structure the previous solution decides (the contact schedule a
    # contact-implicit solve discovered, say)
    derive: Callable | None = None


def sigmas(start: float, factor: float, end: float) -> list[float]:
    """σ from ``start`` down by ``factor`` to ``end`` (the last value ``end`` itself)."""
    out = [start]
    while out[-1] * factor > end * (1 + 1e-9):
        out.append(out[-1] * factor)
    if out[-1] > end:
        out.append(end)
    return out


def homotopy(at_sigma: Callable, start: float, factor: float, end: float) -> tuple[Stage, ...]:
    """A contact-implicit task's relaxation driven down: one stage per σ of ``sigmas``, each
    the configuration ``at_sigma(σ)`` started from the last stage's solution (σ is an NLP
    parameter, so every stage solves the same NLP)."""
    return tuple(Stage(f"sigma_{s:.0e}".replace("+", ""), at_sigma(s))
                 for s in sigmas(start, factor, end))


def _log(log_path, name: str) -> Path | None:
    """``<log>-<name>.log`` beside the task's IPOPT log."""
    if log_path is None:
        return None
    log_path = Path(log_path)
    return log_path.with_name(f"{log_path.stem}-{name}.log")


def run(system, stages: tuple[Stage, ...], log_path=None, warm_start=None,
        progress: bool = False):
    """Plan ``stages`` in order; the last is the task's. Returns the last stage's
    ``Outcome`` (or the first failed one's: a plan of that stage's configuration, its name in
    ``extra.failed_stage``), with the kept stages as companions."""
    from planner.planning import Outcome, plan_of, solve_transcription, transcribe

    previous = None  # (stage, transcription, result, config) of the last solve
    continued = None
    kept = {}
    solves = []  # each stage's solve, for the plan's ``extra.stages``
    for i, stage in enumerate(stages):
        log = log_path if i == len(stages) - 1 else _log(log_path, stage.name)
        if stage.continue_from:
            if warm_start is not None:
                continue  # a warm start given: it starts the next stage instead
            outcome = _continuation(system, stage, log, progress)
            if not outcome.result.status.converged:
                return outcome
            warm_start, continued = outcome.plan, _summary_of_continuation(stage, outcome)
            continue
        config = stage.config
        extra: dict = {}
        if stage.derive is not None and previous is not None:
            config = stage.derive(config, previous[1].unpack(previous[2].x))
            extra["derived_from"] = _derived_from(previous)
        if stage.robust is None:
            build = system.build(config)
            extra = {**build.extra, **extra}  # what the plan records of the problem's origin
            tr = transcribe(config, build, warm_start if previous is None else None)
            if previous is not None and stage.warm is not None:
                for name, g in stage.warm(previous[1].unpack(previous[2].x)).items():
                    tr.set_guess(name, g.states, g.controls, g.duration, g.algebraic)
            elif previous is not None:  # from the previous stage's solution, node for node
                for seg in previous[1].unpack(previous[2].x):
                    tr.set_guess(seg.phase, seg.states, seg.controls, seg.duration,
                                 seg.algebraic)
            result = solve_transcription(tr, config, log, progress)
        else:
            tr, result, extra = _robust_solve(system, stage, previous, warm_start, log,
                                              progress)
            if continued is not None:
                extra["robust"]["continued_from"] = continued
            kept = {name: _with_robust_view(plan, extra, name) for name, plan in kept.items()}
        solves.append({"stage": stage.name, "status": result.status.value,
                       "iterations": result.iterations, "cpu_s": result.cpu_s,
                       "wall_s": result.wall_s, "eval_wall_s": result.eval_wall_s,
                       "cost": result.cost})
        extra["stages"] = list(solves)
        if not result.status.converged:  # the failed stage's own plan, of its own model
            if len(stages) > 1:
                extra["failed_stage"] = stage.name
            return Outcome(plan_of(system, config, tr, result, extra), result, kept)
        if stage.keep:
            kept[stage.name] = plan_of(system, config, tr, result, extra)
        previous = (stage, tr, result, config)
    stage, tr, result, config = previous
    return Outcome(plan_of(system, config, tr, result, extra), result,
                   {k: v for k, v in kept.items() if k != stage.name})


def _derived_from(previous) -> dict:
    """What a derived stage started from: the previous stage's name, cost and, for a
    contact-implicit solve, its complementarity residual and the stances it found."""
    stage, tr, result, _ = previous
    out = {"stage": stage.name, "cost": result.cost}
    points = tr.problem.contact_points
    if points:
        from planner.ocp.complementarity import report, stances_by_geom
        from planner.ocp.transcription import joined

        found = report(points, joined(tr.unpack(result.x)))
        out["residual"] = found["residual"]
        out["stances"] = {g: [list(s) for s in runs]
                          for g, runs in stances_by_geom(found["contacts"]).items()}
    return out


def _continuation(system, stage: Stage, log, progress):
    from planner.planning import plan_task

    config = system.load_config(stage.continue_from)
    return plan_task(system, config, log, None, progress)


def _summary_of_continuation(stage: Stage, outcome) -> dict:
    rob = outcome.plan.extra.get("robust", {}).get("robust") or {}
    return {"task": stage.continue_from, "cost": outcome.result.cost,
            "iterations": outcome.result.iterations,
            "spectral_radius": rob.get("spectral_radius",
                                       outcome.plan.extra.get("periodic", {})
                                       .get("spectral_radius"))}


def _robust_solve(system, stage: Stage, previous, warm_start, log, progress):
    """The problem with its periodic covariance, started from the previous stage (its orbit,
    and its periodic covariance where the orbit is stable) or from a robust warm start."""
    from planner.ocp.problem import Guess
    from planner.ocp.robust import add_covariance, covariance_of
    from planner.planning import solve_transcription

    if previous is None:
        raise ConfigError(f"stage {stage.name!r}: a robust stage needs a stage before it")
    config = stage.config
    n_sub = config.transcription.substeps
    p_stage, tr_n, res_n, _ = previous
    seg_n = tr_n.unpack(res_n.x)[0]
    robust = stage.robust(config, seg_n.states)
    nominal_cov = covariance_of(tr_n, res_n.x, robust, n_sub)
    tr = config.transcription.apply(system.build(config).problem, config.solver.compiled,
                                    config.solver.name)
    cov = add_covariance(tr, robust, n_sub)
    phase = tr.problem.phases[0].name
    start = Guess(seg_n.states, seg_n.controls, seg_n.duration)
    L_warm = _warm_cholesky(warm_start, robust, stage.name)
    if L_warm is not None:  # a robust plan of nearby numbers: its orbit and covariance
        start = Guess(warm_start.states, warm_start.controls, warm_start.horizon)
        tr.nlp.set_guess("cov.L", L_warm)
    elif nominal_cov["P_minus"] is not None:  # the previous orbit's own covariance
        P = nominal_cov["P_minus"]
        L = np.linalg.cholesky(P / robust.scale + 1e-12 * np.eye(len(P)))
        tr.nlp.set_guess("cov.L", L[np.tril_indices(len(P))])
    tr.set_guess(phase, start.states, start.controls, start.duration)
    cov.fill_guess(tr.nlp)
    res = solve_transcription(tr, config, log, progress)
    nodes = {c.name: list(c.nodes) for c in robust.chance}
    extra = {"chance_constraints": nodes,
             "robust": {"noise_intensity": [float(w) for w in robust.intensity],
                        "confidence": robust.confidence, "gamma": robust.gamma,
                        "chance_constraints": nodes,
                        p_stage.name: summary(tr_n, res_n, nominal_cov, p_stage.config),
                        f"{p_stage.name}_states": seg_n.states.tolist(),
                        f"{p_stage.name}_controls": seg_n.controls.tolist()}}
    if res.status.converged:
        rob = summary(tr, res, covariance_of(tr, res.x, robust, n_sub), config)
        rob["cholesky"] = tr.nlp.value("cov.L", res.x).ravel().tolist()
        extra["robust"][stage.name] = rob
        extra["covariance"] = {**rob, "noise_intensity": extra["robust"]["noise_intensity"]}
    return tr, res, extra


def _with_robust_view(plan, extra: dict, name: str):
    """A kept stage's plan carrying the robust stage's chance constraints and its own
    covariance under the same noise, so that it can be validated against the same claims."""
    from dataclasses import replace

    view = {"chance_constraints": extra["chance_constraints"],
            "covariance": {**extra["robust"][name],
                           "noise_intensity": extra["robust"]["noise_intensity"]}}
    return replace(plan, extra={**plan.extra, **view})


def _warm_cholesky(warm_start, robust, stage: str) -> np.ndarray | None:
    """The Cholesky factor of a robust warm start's pre-jump covariance in this problem's
    unit (None for a warm start that is not a plan of a ``stage`` of its own)."""
    if warm_start is None:
        return None
    cov = warm_start.extra.get("robust", {}).get(stage) or {}
    if not cov.get("P_pre_impact"):
        return None
    P = np.asarray(cov["P_pre_impact"], dtype=float)
    L = np.linalg.cholesky(P / robust.scale + 1e-12 * np.eye(len(P)))
    return L[np.tril_indices(len(P))]


def summary(tr, result, cov: dict, config) -> dict:
    """A stage's orbit beside its covariance: cost, spectral radius, period, the covariance
    before, at and after the jump, and each chance constraint's smallest value, largest
    back-off and smallest slack."""
    from planner.planning import periodic_report

    periodic = periodic_report(tr, result, config)
    out = {"cost": result.cost, "iterations": result.iterations, "status": result.status.value,
           "spectral_radius": periodic["spectral_radius"], "period_s": periodic["period_s"],
           "fixed_point": periodic["fixed_point"],
           "stable": bool(periodic["spectral_radius"] < 1),
           "P_pre_impact": None if cov["P_minus"] is None else cov["P_minus"].tolist(),
           "P_post_impact": None if cov["P_plus"] is None else cov["P_plus"].tolist(),
           "P_heel_strike": None if cov["P_event"] is None else cov["P_event"].tolist(),
           "chance": {}}
    for name, c in cov["chance"].items():
        slack = np.subtract(c["value"], c["margin"])
        out["chance"][name] = {"max_margin": max(c["margin"], default=0.0),
                               "min_value": min(c["value"], default=None),
                               "min_slack": float(slack.min()) if len(slack) else None}
    return out
