"""From a resolved configuration to a plan: build the problem, transcribe, solve, package."""

from __future__ import annotations

import platform
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from planner import __version__
from planner.config import to_dict
from planner.errors import ConfigError
from planner.ocp import SolveResult
from planner.ocp.plan import PhaseSpan, Plan
from planner.ocp.problem import call


def versions(ipopt: str = "") -> dict:
    import mujoco

    return {"twinplan": __version__, "casadi": ca.__version__, "ipopt": ipopt,
            "mujoco": mujoco.__version__, "numpy": np.__version__,
            "python": platform.python_version()}


def resample(t: np.ndarray, states: np.ndarray, controls: np.ndarray,
             intervals: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes ``t``, ``states`` and controls on a grid of ``intervals`` equal intervals over the
    same span (linear in the states, piecewise constant in the controls), for warm starts at
    another resolution."""
    s_old = (t - t[0]) / (t[-1] - t[0])
    s = np.linspace(0.0, 1.0, intervals + 1)
    X = np.column_stack([np.interp(s, s_old, states[:, i]) for i in range(states.shape[1])])
    idx = np.minimum(np.searchsorted(s_old, (s[:-1] + s[1:]) / 2) - 1, len(controls) - 1)
    return X, controls[np.maximum(idx, 0)]


def warm_parts(plan: Plan, problem) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
    """Per phase of ``problem``, its guess from a saved plan: (states, controls, duration).
    A one-phase problem takes the whole plan; a problem of several phases takes each from the
    plan's phase of the same name, which must all be there (``ConfigError``)."""
    from planner.errors import ConfigError

    if len(problem.phases) == 1:
        X, U = resample(plan.t, plan.states, plan.controls, problem.phases[0].intervals)
        return {problem.phases[0].name: (X, U, plan.horizon)}
    segments = {s.phase: s for s in segments_of(plan)}
    want = [p.name for p in problem.phases]
    if sorted(segments) != sorted(want):
        raise ConfigError(f"warm start: the plan's phases {sorted(segments)} are not the "
                          f"problem's {want}")
    out = {}
    for p in problem.phases:
        s = segments[p.name]
        out[p.name] = (*resample(s.t, s.states, s.controls, p.intervals), s.duration)
    return out


def segments_of(plan: Plan):
    """A plan's phases as solution segments again (``plan_of`` undone): each phase's nodes,
    ending with its state before the jump (``extra.phase_ends``), its controls and duration;
    no algebraic variables (they are not saved)."""
    from planner.ocp.transcription import Segment

    ends = plan.extra.get("phase_ends", {})
    out = []
    for i, ph in enumerate(plan.phases):
        X = plan.states[ph.start:ph.stop + 1].copy()
        if i < len(plan.phases) - 1:
            X[-1] = ends[ph.name]
        out.append(Segment(ph.name, plan.t[ph.start:ph.stop + 1], X,
                           plan.controls[ph.start:ph.stop], np.zeros((ph.stop - ph.start, 0)),
                           float(plan.t[ph.stop] - plan.t[ph.start])))
    return out


def resimulate(plan: Plan, ode: ca.Function, layout, substeps: int = 100) -> np.ndarray:
    """The plan's nodes re-integrated from its first state under its own piecewise-constant
    controls, with ``substeps`` RKMK4 steps per interval (N + 1 × nx)."""
    from planner.integrators import integrator

    fine = integrator("rkmk4", ode, layout, substeps)
    X = [plan.states[0]]
    for k, u in enumerate(plan.controls):
        X.append(np.array(fine(X[-1], u, plan.t[k + 1] - plan.t[k])[0]).ravel())
    return np.array(X)


def problem_of(system, config):
    """The problem ``system.build`` makes of ``config``."""
    return system.build(config).problem


def check_plan_fits(plan: Plan, system, config, where: str) -> None:
    """Refuse (``ConfigError``, naming ``where``) a plan that is not of ``system``, or whose
    state or control names differ from those the system's model has for ``config``."""
    from planner.errors import ConfigError

    if plan.system != system.name:
        raise ConfigError(f"{where}: a plan of {plan.system!r}, not of {system.name!r}")
    problem = problem_of(system, config)
    for what, have, want in (("state", plan.state_names, problem.state_names),
                             ("control", plan.control_names, problem.control_names)):
        if tuple(have) != tuple(want):
            raise ConfigError(f"{where}: its {what}s {list(have)} are not the {len(want)} "
                              f"{what}s of {system.name}/{config.task.kind}: {list(want)}")


def config_of_plan(plan: Plan, system, where: str):
    """The plan's own resolved configuration, checked against the system's schema."""
    return system.config_from_dict(plan.config, f"{where}: config")


@dataclass(frozen=True)
class Outcome:
    plan: Plan
    result: SolveResult
    # plans solved on the way that stand on their own (a robust gait's nominal optimum),
    # saved beside the plan as plan.<name>.json
    companions: dict = field(default_factory=dict)


def plan_task(system, config, log_path: Path | None = None, warm_start: Plan | None = None,
              progress: bool = False) -> Outcome:
    """Solve ``config`` for ``system``; the plan is returned whatever IPOPT's status (the caller
    decides what a failed solve means)."""
    if system.stages is not None:
        from planner import stages

        plan = system.stages(config)
        if len(plan) > 1:
            return stages.run(system, plan, log_path, warm_start, progress)
    build = system.build(config)
    tr = transcribe(config, build, warm_start)
    result = solve_transcription(tr, config, log_path, progress)
    return Outcome(plan_of(system, config, tr, result, build.extra), result)


def transcribe(config, build, warm_start: Plan | None = None):
    """The problem of ``build`` transcribed as ``config`` says, started from its guess or
    from a saved plan (resampled onto the problem's grid)."""
    tr = config.transcription.apply(build.problem, config.solver.compiled, config.solver.name)
    parts = warm_parts(warm_start, build.problem) if warm_start is not None else {}
    for phase in build.problem.phases:
        g = build.guess[phase.name]
        X, U, T = parts.get(phase.name, (g.states, g.controls, g.duration))
        tr.set_guess(phase.name, X, U, T, g.algebraic)
    return tr


def solve_transcription(tr, config, log_path: Path | None = None, progress: bool = False):
    from planner.ocp import solve
    from planner.ocp.stagewise import NotStagewise

    try:
        return solve(tr.nlp, config.solver.options_for(tr), log_path=log_path, progress=progress)
    except NotStagewise as e:
        raise ConfigError(f"solver.name = fatrop needs a stage-wise NLP: {e}") from None


def periodic_report(tr, result, config) -> dict:
    """The periodic section of a plan (docs/planning.md), the multipliers from the sensitivities of
    the transcription's own integrator (RK4 for collocation)."""
    from planner.ocp import periodic

    ts = config.transcription
    method = ts.integrator if tr.method.startswith("multiple_shooting") else "rk4"
    return periodic.report(tr.problem, tr.unpack(result.x), tr.problem.convention,
                           tr.nlp.p0, method, ts.substeps)


def contact_forces(problem, segments, p, complementarity: dict | None = None) -> dict:
    """Per contact the planned force on every interval of the plan, ``{"tangential": […],
    "normal": […]}`` (zero where a phase does not hold it): a contact-implicit solution's force
    variables, or each phase's ``contact_force`` at its intervals' start nodes and controls.
    Empty when the problem plans no contact force."""
    if complementarity:
        return {name: {"tangential": c["tangential_force"], "normal": c["normal_force"]}
                for name, c in complementarity["contacts"].items()}
    names = list(dict.fromkeys(c for ph in problem.phases if ph.contact_force is not None
                               for c in ph.contacts))
    if not names:
        return {}
    n = sum(len(s.controls) for s in segments)
    out = {c: np.zeros((2, n)) for c in names}
    p = np.atleast_1d(np.asarray(p, dtype=float)) if problem.n_params else np.zeros(0)
    start = 0
    for seg in segments:
        phase, k = problem.phase(seg.phase), len(seg.controls)
        if phase.contact_force is not None:
            fn = phase.contact_force.map(k)
            z = seg.algebraic.T if seg.algebraic is not None and seg.algebraic.size else \
                np.zeros((phase.nz, k))
            lam = np.asarray(call(fn, x=seg.states[:-1].T, u=seg.controls.T, z=z,
                                  p=np.tile(p[:, None], (1, k))))
            for i, c in enumerate(phase.contacts):
                out[c][:, start:start + k] = lam[2 * i:2 * i + 2]
        start += k
    return {c: {"tangential": f[0].tolist(), "normal": f[1].tolist()} for c, f in out.items()}


def plan_of(system, config, tr, result, extra: dict | None = None) -> Plan:
    """The plan artifact of a solve: the phases' intervals one after another, each phase's
    nodes but its last, then the last phase's last node (so a node where one phase ends holds
    the next phase's first state, after the jump; the states before each jump are in
    ``extra.phase_ends``); a converged periodic problem carries its ``periodic`` report, a
    converged problem with an energy account its ``energy_ledger``, one whose phases declare
    friction or impacts its ``validity`` between the nodes, a contact-implicit one its
    ``complementarity`` report (residual, the contacts it found, their forces), one that plans
    contact forces those forces per interval (``contact_forces``)."""
    problem = tr.problem
    extra = dict(extra or {})
    if problem.periodic and result.status.converged and "periodic" not in extra:
        extra["periodic"] = periodic_report(tr, result, config)
    segments = tr.unpack(result.x)
    if problem.energy is not None and result.status.converged:
        from planner.ocp.ledger import ledger

        extra["energy_ledger"] = ledger(problem, segments, tr.nlp.p0)
    if result.status.converged:
        from planner.ocp import validity

        if validity.checked(problem):
            extra["validity"] = validity.check(problem, segments, tr.nlp.p0)
    if problem.contact_points and result.status.converged:
        from planner.ocp.complementarity import report
        from planner.ocp.transcription import joined

        extra["complementarity"] = report(problem.contact_points, joined(segments))
        if len(segments) > 1:  # a contact schedule's phases: which a bound shaped
            from planner.ocp.validity import on_duration_bounds

            extra["complementarity"]["on_duration_bound"] = on_duration_bounds(problem,
                                                                               segments)
    forces = contact_forces(problem, segments, tr.nlp.p0, extra.get("complementarity"))
    if forces:
        extra["contact_forces"] = forces
    last = segments[-1]
    t = np.concatenate([s.t[:-1] for s in segments] + [last.t[-1:]])
    states = np.concatenate([s.states[:-1] for s in segments] + [last.states[-1:]])
    controls = np.concatenate([s.controls for s in segments])
    phases, start = [], 0
    for phase in problem.phases:
        phases.append(PhaseSpan(phase.name, start, start + phase.intervals, phase.contacts))
        start += phase.intervals
    if len(segments) > 1:
        extra["phase_ends"] = {s.phase: s.states[-1].tolist() for s in segments[:-1]}
    return Plan(
        system=system.name, task=config.task.kind, config=to_dict(config), t=t,
        states=states, controls=controls, state_names=problem.state_names,
        control_names=problem.control_names, phases=tuple(phases),
        solver=result.summary, versions=versions(result.ipopt_version),
        transcription=config.transcription.label, extra=extra)
