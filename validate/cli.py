"""The ``twinplan`` command. Only ``main`` parses arguments and exits."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
from pathlib import Path

from planner import __version__, interrupt, systems
from planner.errors import (
    ConfigError,
    CriteriaNotMet,
    Interrupted,
    OutputError,
    SimulationDiverged,
    TwinplanError,
)
from validate import messages, progress, rundir
from validate.progress import ProgressLine

log = logging.getLogger(__name__)


def _versions() -> str:
    import casadi
    import mujoco

    return f"twinplan {__version__} (casadi {casadi.__version__}, mujoco {mujoco.__version__})"


def cmd_list(args: argparse.Namespace) -> int:
    registry = systems.load_all()
    if not registry:
        print("no systems registered")
    for name, system in sorted(registry.items()):
        print(f"{name:16s} {system.summary}  (tasks: {', '.join(system.tasks())})")
    return 0


def _system_and_config(args: argparse.Namespace):
    """The system named on the command line, or the one of ``--mjcf FILE``, and its task's
    resolved configuration."""
    if args.mjcf:
        if args.system:
            raise ConfigError(f"give a system or --mjcf FILE, not both (got {args.system!r} "
                              f"and --mjcf {args.mjcf})")
        from planner.systems import mjcf_model

        system = mjcf_model.system_for(args.mjcf)
        config = mjcf_model.load_config(args.mjcf, args.task, args.set, args.contacts,
                                        args.frictionloss)
        for warning in (mjcf_model.contact_warning(config),
                        mjcf_model.frictionloss_warning(config),
                        mjcf_model.stiffness_warning(config)):
            if warning:
                print(f"warning: {warning}", file=sys.stderr)
        return system, config
    if not args.system:
        raise ConfigError("give a system (twinplan list) or --mjcf FILE")
    for flag in ("contacts", "frictionloss"):
        if getattr(args, flag):
            raise ConfigError(f"--{flag}: applies to a model given with --mjcf")
    system = systems.get(args.system)
    return system, system.load_config(args.task, args.set)


def cmd_plan(args: argparse.Namespace) -> int:
    from validate.plan_run import run_plan

    system, config = _system_and_config(args)
    warm = _warm_start(args, system, config)
    if args.strict:
        from dataclasses import replace

        config = replace(config, solver=replace(config.solver, strict=True))
    pr = run_plan(system, config, args.out, args.run_id, warm)
    r = pr.outcome.result
    print(f"{pr.run.path}: {r.status.value} ({r.return_status}) after {r.iterations} iterations, "
          f"cost {r.cost:.6g}, {r.wall_s:.1f} s")
    if pr.exit_code:
        _plan_failed(pr, config)
    elif r.status.value == "acceptable":
        print(f"warning: {pr.plan_path}: solved only to the acceptable tolerances",
              file=sys.stderr)
    _warn_integrator(pr, config)
    return pr.exit_code


def _warm_start(args: argparse.Namespace, system, config):
    """The plan of ``--warm-start PLAN``, checked to fit the task's states and controls."""
    from planner.ocp.plan import Plan
    from planner.planning import check_plan_fits

    if not args.warm_start:
        return None
    warm = Plan.load(args.warm_start)
    check_plan_fits(warm, system, config, f"--warm-start {args.warm_start}")
    return warm


def _plan_failed(pr, config, tail: str = "") -> None:
    """The one line of a failed plan, the same for ``plan`` and ``run``: the solver's status,
    the worst-violated constraint, what the status shows and what to try."""
    from planner.ocp.failure import explain

    r = pr.outcome.result
    print(f"error: {pr.plan_path}: plan failed: {r.solver.upper()} {r.return_status} "
          f"(worst constraint {r.worst_constraint or '-'}, violation "
          f"{r.constraint_violation:.2e}): "
          f"{explain(r, config.solver.max_iter, config.solver.time_limit)}{tail}",
          file=sys.stderr)


def _warn_integrator(pr, config=None) -> None:
    """The warnings a solved plan earns: its integrator's energy ledger; for a user's model, a
    joint riding its range limit."""
    from validate.report import integrator_warning

    if not pr.exit_code:
        w = integrator_warning(pr.outcome.plan.extra.get("energy_ledger"))
        if w:
            print(f"warning: {pr.plan_path}: {w}", file=sys.stderr)
        if config is not None and hasattr(getattr(config, "model", None), "mjcf"):
            from planner.systems import mjcf_model

            w = mjcf_model.limit_warning(config, pr.outcome.plan)
            if w:
                print(f"warning: {w}", file=sys.stderr)


def cmd_validate(args: argparse.Namespace) -> int:
    from planner.ocp.plan import Plan
    from validate import scenario as scenario_mod
    from validate.rundir import RunDir
    from validate.validate_run import check_campaign, check_plan_for, find_plan, validate_into

    plan_path = find_plan(args.plan)
    plan = Plan.load(plan_path)
    system = systems.of_plan(plan)
    scenario = scenario_mod.load(system, args.scenario, args.disturbance, args.criterion)
    check_campaign(system, scenario, args.seed, args.draws)
    check_plan_for(system, plan, plan_path, scenario)
    run = RunDir(args.out, system.name, args.run_id)
    code = validate_into(run, system, plan_path, scenario, args.seed, args.draws, args.jobs,
                         record=args.record, scheduler=args.scheduler)
    _spawn(args, run)
    _junit(args, run)
    _say_verdict(run, code)
    return code


def _junit(args, run) -> None:
    if args.junit:
        from validate import junit

        junit.write(run.path, args.junit)


def cmd_resume(args: argparse.Namespace) -> int:
    from validate.rundir import RunDir
    from validate.validate_run import resume_into

    code = resume_into(args.run, args.jobs, scheduler=args.scheduler)
    _say_verdict(RunDir.reopen(args.run), code)
    return code


def cmd_recovery(args: argparse.Namespace) -> int:
    from planner.ocp.plan import Plan
    from validate import scenario as scenario_mod
    from validate.recovery import swept
    from validate.rundir import RunDir
    from validate.validate_run import check_campaign, check_plan_for, find_plan, recovery_into

    plan_path = find_plan(args.plan)
    plan = Plan.load(plan_path)
    system = systems.of_plan(plan)
    scenario = scenario_mod.load(system, args.scenario or "pushes", args.disturbance,
                                 args.criterion)
    impulses = _numbers(args.impulses, "--impulses")
    swept(scenario, impulses)
    check_campaign(system, scenario, args.seed, args.draws)
    check_plan_for(system, plan, plan_path, scenario)
    run = RunDir(args.out, system.name, args.run_id)
    data = recovery_into(run, system, plan_path, scenario, impulses, args.seed, args.draws,
                         args.jobs)
    rates = ", ".join(f"{r['impulse_Ns']:g} N s: {r['fell']}/{r['draws']}"
                      for r in data["levels"])
    print(f"{run.path}: fell {rates}; report {run.path / 'recovery.md'}")
    return 0


def _numbers(text: str, flag: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise ConfigError(f"{flag} {text!r}: expected comma-separated numbers") from None


def cmd_run(args: argparse.Namespace) -> int:
    from validate import scenario as scenario_mod
    from validate.plan_run import run_plan
    from validate.rundir import RunDir
    from validate.validate_run import check_campaign, validate_into

    system, config = _system_and_config(args)
    # checked before a long solve, and before the run directory exists
    warm = _warm_start(args, system, config)
    scenario = scenario_mod.load(system, args.scenario, args.disturbance, args.criterion)
    check_campaign(system, scenario, args.seed, args.draws, config)
    run = RunDir(args.out, system.name, args.run_id)
    try:
        pr = run_plan(system, config, args.out, warm_start=warm, run=run)
    except ConfigError:  # found once the problem was built: the run leaves nothing behind
        run.discard()
        raise
    r = pr.outcome.result
    print(f"{run.path}: plan {r.status.value} after {r.iterations} iterations, cost "
          f"{r.cost:.6g}, {r.wall_s:.1f} s")
    if pr.exit_code:
        _plan_failed(pr, config, "; not validated")
        _junit(args, run)
        return pr.exit_code
    _warn_integrator(pr, config)
    code = validate_into(run, system, pr.plan_path, scenario, args.seed, args.draws, args.jobs,
                         record=args.record, scheduler=args.scheduler)
    _spawn(args, run)
    _junit(args, run)
    _say_verdict(run, code)
    return code


def _say_verdict(run, code: int) -> None:
    import json

    rep = json.loads(run.file("report.json").read_text())
    v = rep["validation"]
    failed = [k for k, c in v["criteria"].items() if not c["passed"]]
    print(f"{run.path}: validation {'passed' if v['passed'] else 'failed'} "
          f"({v['scenario']}, {v['draws']} draw(s)); report {run.file('report.md')}")
    if code == SimulationDiverged.exit_code:
        dv = v["metrics"].get("divergence", {})
        print(f"error: {run.file('replay.mcap')}: the twin diverged at t = "
              f"{dv.get('time_s', float('nan')):.4f} s ({dv.get('cause', '?')})", file=sys.stderr)
    elif code == CriteriaNotMet.exit_code:
        from validate.claims import failed as failed_claims

        claims = failed_claims(v.get("claims") or [])
        if failed and v.get("required_pass_rate", 1.0) > 0:  # criteria judged, not reported
            print(f"error: {run.file('report.json')}: criteria not met: {', '.join(failed)}",
                  file=sys.stderr)
        for text in claims:
            print(f"error: {run.file('report.json')}: claim not met: {text}", file=sys.stderr)


def _spawn(args, run) -> None:
    if not getattr(args, "spawn", False):
        return
    import rerun as rr

    rr.init("twinplan", spawn=True)
    rr.log_file_from_path(run.file("view.rrd"))


def cmd_screenshot(args: argparse.Namespace) -> int:
    from validate import screenshot

    run = Path(args.run)
    rrd = run / "view.rrd" if run.is_dir() else run
    out = Path(args.out) if args.out else rrd.with_name("view.png")
    line = ProgressLine("screenshot", progress.wanted())
    stages = ("serving", "loading", "drawn", "captured")
    notes = {"serving": "starting the viewer", "loading": "waiting for the view to draw",
             "drawn": "capturing", "captured": "written"}
    r = screenshot.take(rrd, out, args.chromium, args.timeout, args.capture_timeout,
                        stage=lambda name: line(stages.index(name) + 1, len(stages),
                                                notes[name]))
    print(f"{r['file']}: the viewer drew {rrd} in {r['seconds']:g} s (pixels {r['pixels']})")
    if r["panics"]:
        print(f"error: {rrd}: the viewer panicked: {r['panics'][0]}", file=sys.stderr)
        return OutputError.exit_code
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from validate import compare

    rows = compare.compare(args.run, args.baseline, compare.tolerances(args.tolerance))
    print(compare.table(rows), end="")
    worse = [r for r in rows if r.worse]
    if worse:
        what = ", ".join(f"{r.metric} ({compare.fmt(r.baseline)} → {compare.fmt(r.value)})"
                         for r in worse)
        print(f"error: {args.run}: worse than {args.baseline}: {what}", file=sys.stderr)
        return CriteriaNotMet.exit_code
    return 0


def cmd_inspect(args: argparse.Namespace) -> int:
    from validate.record_mcap import summarize

    s = summarize(args.file)
    state = "complete" if s["complete"] else "INCOMPLETE (truncated; try twinplan recover)"
    span = (f"{s['start_s']:.3f} – {s['end_s']:.3f} s" if s["start_s"] is not None else "empty")
    print(f"{s['file']}: {state}, {s['messages']} messages, {span}")
    for topic, t in sorted(s["topics"].items()):
        print(f"  {topic:20s} {t['schema']:28s} {t['messages']:8d}")
    for name, meta in sorted(s["metadata"].items()):
        print(f"  metadata {name}: {', '.join(sorted(meta))}")
    return 0


def cmd_recover(args: argparse.Namespace) -> int:
    from validate.record_mcap import recover

    r = recover(args.input, args.output)
    print(f"{r['output']}: {r['messages']} messages recovered"
          f"{'' if r['complete'] else ' (the input was truncated or damaged)'}")
    return 0


def cmd_study(args: argparse.Namespace) -> int:
    import os

    from planner import study
    from validate.rundir import RunDir

    system = systems.get(args.system)
    if system.sweep is not None:
        return _sweep_study(system, args)
    if args.recheck:
        raise ConfigError(f"--recheck: {system.name} has no sweep study to check again")
    if args.tasks < 1:
        raise ConfigError(f"--tasks {args.tasks}: need at least 1")
    if not system.study_task:
        raise ConfigError(f"{system.name}: no study of random tasks (the systems with one: "
                          f"{', '.join(n for n, s in systems.load_all().items() if s.study_task)})")
    system.load_config(system.study_task, args.set)  # bad overrides fail before any work
    run = RunDir(args.out, system.name, args.run_id)
    result = study.run_study(system.name, args.tasks, args.seed, args.jobs or os.cpu_count(),
                             task=system.study_task, extra=tuple(args.set),
                             progress=ProgressLine("solves", progress.wanted()))
    run.write_text("study.json", study.to_json(result, args.tasks, args.seed))
    md = study.markdown(result.table, args.tasks, args.seed, system.name, system.study_task)
    run.write_text("study.md", md)
    study.figure(result.table, run.partial("study.png"))
    run.publish("study.png")
    run.write_manifest(command="study", tasks=args.tasks, seed=args.seed,
                       overrides=list(args.set), exit_code=0)
    print(md, end="")
    print(f"{run.path}: study.json, study.md, study.png")
    return 0


def _sweep_study(system, args: argparse.Namespace) -> int:
    """A system's sweep (the biped's cost of transport against speed): a table, findings, a
    figure and every converged point's plan."""
    import os
    import time
    from dataclasses import replace

    from planner.sweep import plan_name, run_sweep
    from validate.rundir import RunDir

    if args.recheck:
        return _recheck_study(system, args)
    sweep = system.sweep
    if args.grid:
        try:
            values = tuple(float(v) for v in args.grid.split(","))
        except ValueError:
            raise ConfigError(f"--grid {args.grid!r}: expected comma-separated numbers") \
                from None
        sweep = replace(sweep, values=values)
    if args.curve:
        known = {c.name: c for c in sweep.curves}
        unknown = [c for c in args.curve if c not in known]
        if unknown:
            raise ConfigError(f"--curve {unknown[0]!r}: unknown (known: {', '.join(known)})")
        sweep = replace(sweep, curves=tuple(known[c] for c in args.curve))
    for c in sweep.curves:  # bad overrides fail before any work
        system.load_config(c.task, [*c.overrides, *sweep.settings, *args.set,
                                    f"{sweep.key}={sweep.values[0]}"])
    run = RunDir(args.out, system.name, args.run_id)
    t0 = time.perf_counter()
    points = run_sweep(system.name, sweep, args.jobs or os.cpu_count(), tuple(args.set),
                       progress=ProgressLine("curves", progress.wanted()), out_dir=run.path)
    wall = time.perf_counter() - t0
    rows = [row for row, _ in points]
    for row, plan in points:
        if plan is not None:
            run.record(plan_name(row))
    jobs = args.jobs or os.cpu_count()
    doc = {"system": system.name, "key": sweep.key, "unit": sweep.unit,
           "values": list(sweep.values), "curves": [c.name for c in sweep.curves],
           "jobs": jobs, "wall_s": wall, "points": rows}
    return _write_sweep(run, doc, sweep, args)


def _write_sweep(run, doc: dict, sweep, args: argparse.Namespace) -> int:
    """A sweep study's outputs in ``run``: its findings from its rows, study.json, study.md,
    study.png."""
    import json

    from planner import sweep_report

    rows = doc["points"]
    doc = {**doc, "findings": sweep_report.findings(rows, sweep.curves, sweep.unit)}
    md = sweep_report.markdown(doc, sweep.curves)
    run.write_text("study.json", json.dumps(doc, indent=2))
    run.write_text("study.md", md)
    sweep_report.figure(rows, sweep.curves, sweep.key, sweep.unit, run.partial("study.png"))
    run.publish("study.png")
    run.write_manifest(command="study", grid=list(sweep.values),
                       curves=[c.name for c in sweep.curves], overrides=list(args.set),
                       exit_code=0, **({"recheck": args.recheck} if args.recheck else {}))
    print(md, end="")
    print(f"{run.path}: study.json, study.md, study.png")
    return 0


def _recheck_study(system, args: argparse.Namespace) -> int:
    """A sweep study's converged plans checked again (``planner.sweep.recheck``): its plans
    beside its study.json (a run directory) or in the directory named after it."""
    import json
    from dataclasses import replace

    from planner.sweep import plan_name, recheck
    from validate.rundir import RunDir

    source = Path(args.recheck)
    try:
        doc = json.loads(source.read_text())
    except (OSError, ValueError) as e:
        raise ConfigError(f"--recheck {source}: cannot read a study ({e})") from None
    if doc.get("system") != system.name or "points" not in doc:
        raise ConfigError(f"--recheck {source}: not a {system.name} sweep study")
    first = next((r for r in doc["points"] if r["converged"]), None)
    plans = next((d for d in (source.parent, source.with_suffix(""))
                  if first is None or (d / plan_name(first)).is_file()), None)
    if plans is None:
        raise ConfigError(f"--recheck {source}: its plans are neither beside it nor in "
                          f"{source.with_suffix('')}/")
    known = {c.name: c for c in system.sweep.curves}
    missing = [c for c in doc["curves"] if c not in known]
    if missing:
        raise ConfigError(f"--recheck {source}: curve {missing[0]!r} unknown to {system.name}")
    sweep = replace(system.sweep, values=tuple(doc["values"]),
                    curves=tuple(known[c] for c in doc["curves"]))
    run = RunDir(args.out, system.name, args.run_id)
    return _write_sweep(run, recheck(doc, plans, sweep.legs), sweep, args)


class _Parser(argparse.ArgumentParser):
    """Usage errors as one line and exit code 2."""

    def error(self, message: str):
        self.exit(2, f"error: {self.prog}: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    from validate.screenshot import CAPTURE_S, LOAD_BASE_S, LOAD_PER_MB_S

    parser = _Parser(prog="twinplan", description=__doc__)
    parser.add_argument("--version", action="version", version=_versions())
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("list", help="list the registered systems").set_defaults(func=cmd_list)

    def model_arguments(p) -> None:
        p.add_argument("system", nargs="?", help="a registered system (twinplan list)")
        p.add_argument("--mjcf", metavar="FILE",
                       help="your own model instead of a system: states from its joints, "
                            "controls from its actuators (docs/your_own_model.md)")
        p.add_argument("--task", required=True,
                       help="a task preset of the system, or with --mjcf a task file")
        p.add_argument("--contacts", choices=("warn", "refuse"),
                       help="with --mjcf: a twin that can make contacts is planned "
                            "contact-free with a warning (default), or refused")
        p.add_argument("--frictionloss", choices=("refuse", "ignore"),
                       help="with --mjcf: a model with dry friction (frictionloss) is refused "
                            "(default), or planned without it with a warning")

    p = sub.add_parser("plan", help="solve a task into a run directory")
    model_arguments(p)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key, e.g. --set transcription.intervals=80")
    p.add_argument("--out", default="logs", help="output root (default: logs)")
    p.add_argument("--run-id", help="name of the run directory (default: time + random)")
    p.add_argument("--warm-start", metavar="PLAN", help="start from a saved plan.json")
    p.add_argument("--strict", action="store_true",
                   help="treat a solve to the acceptable tolerances only as a failure")
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("study", help="a system's study: random tasks x representations and "
                       "integrators (cart_pendulum, chapter 4), or cost of transport against "
                       "speed (biped, chapter 6)")
    p.add_argument("system")
    p.add_argument("--tasks", type=int, default=20, help="number of random tasks")
    p.add_argument("--seed", type=int, default=0, help="root seed of the tasks")
    p.add_argument("--jobs", type=int, default=0, help="worker processes (default: all cores)")
    p.add_argument("--grid", help="a sweep's values, comma-separated (default: the system's)")
    p.add_argument("--recheck", metavar="STUDY_JSON",
                   help="a sweep study's plans checked again for validity between their "
                        "nodes: its table and findings rewritten into a new run directory")
    p.add_argument("--curve", action="append", default=[],
                   help="a sweep's curve to run, e.g. walk/rigid (default: all)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--out", default="logs")
    p.add_argument("--run-id")
    p.set_defaults(func=cmd_study)

    def validation_options(p, spawn: bool = True):
        p.add_argument("--scenario", help="a shipped scenario's name or a scenario file "
                       "(default: nominal)")
        p.add_argument("--disturbance", action="append", default=[], metavar='"kind=K k=v ..."',
                       help="add a disturbance to the scenario, e.g. "
                       '"kind=push body=pendulum start=1.0 duration=0.1 magnitude=2"')
        p.add_argument("--criterion", action="append", default=[], metavar="NAME=LIMIT",
                       help="set a criterion's limit, e.g. final_rod_angle_error=0.5")
        p.add_argument("--seed", type=int, help="draw seed (default: the scenario's)")
        p.add_argument("--draws", type=int, default=1, help="number of draws (a campaign)")
        p.add_argument("--jobs", type=int, default=0,
                       help="worker processes for a campaign (default: all cores)")
        p.add_argument("--out", default="logs", help="output root (default: logs)")
        p.add_argument("--run-id", help="name of the run directory (default: time + random)")
        if spawn:
            p.add_argument("--record", choices=("all", "first", "none"), default="all",
                           help="which draws of a campaign get an MCAP (default: all)")
            p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                           help="run the draws on this Dask cluster (default: local processes)")
            p.add_argument("--spawn", action="store_true",
                           help="open the Rerun viewer afterwards")
            p.add_argument("--junit", metavar="FILE",
                           help="also write the verdict as a JUnit XML report (a test case "
                                "per criterion and per draw) for a CI service to display")

    p = sub.add_parser("validate", help="replay a plan in its MuJoCo twin and judge it")
    p.add_argument("plan", metavar="PLAN_OR_RUN_DIR")
    validation_options(p)
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("resume", help="finish an interrupted campaign in its run directory, "
                       "without redoing its finished draws")
    p.add_argument("run", metavar="RUN_DIR")
    p.add_argument("--jobs", type=int, default=0, help="worker processes (default: all cores)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="a Dask cluster instead")
    p.set_defaults(func=cmd_resume)

    p = sub.add_parser("recovery", help="fall rate against push impulse: a sweep of a "
                       "scenario's first push (default scenario: pushes)")
    p.add_argument("plan", metavar="PLAN_OR_RUN_DIR")
    p.add_argument("--impulses", required=True, metavar="J1,J2,...",
                   help="push impulses in N s, e.g. 0,0.5,1,2")
    validation_options(p, spawn=False)
    p.set_defaults(draws=20, func=cmd_recovery)

    p = sub.add_parser("run", help="plan a task, then validate the plan in the twin")
    model_arguments(p)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--warm-start", metavar="PLAN", help="start from a saved plan.json")
    validation_options(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("compare", help="a run's report against a baseline run's: exit 8 when "
                       "a metric is worse beyond its tolerance")
    p.add_argument("run", metavar="RUN")
    p.add_argument("baseline", metavar="BASELINE_RUN")
    p.add_argument("--tolerance", action="append", default=[], metavar="NAME=REL",
                   help="relative tolerance of a metric (default 0.01; '*' for every metric; "
                        "plan.wall_s is judged only when given one)")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("screenshot", help="a run's view.rrd in Rerun's web viewer, in "
                       "headless Chromium, to a PNG")
    p.add_argument("run", metavar="RUN_OR_RRD")
    p.add_argument("--out", help="the PNG (default: view.png beside the recording)")
    p.add_argument("--chromium", help="the browser (default: chromium on the PATH)")
    p.add_argument("--timeout", type=float, default=None,
                   help="seconds to wait for the viewer to draw the recording (default: "
                   f"{LOAD_BASE_S:g} s plus {LOAD_PER_MB_S:g} s per MB of view.rrd)")
    p.add_argument("--capture-timeout", type=float, default=CAPTURE_S,
                   help=f"seconds for the screenshot once the view is drawn (default "
                   f"{CAPTURE_S:g})")
    p.set_defaults(func=cmd_screenshot)

    p = sub.add_parser("inspect", help="summarise an MCAP file")
    p.add_argument("file")
    p.set_defaults(func=cmd_inspect)

    p = sub.add_parser("recover", help="rescue the complete chunks of a truncated MCAP file")
    p.add_argument("input")
    p.add_argument("output")
    p.set_defaults(func=cmd_recover)
    return parser


def _interrupted(signum, frame):
    """SIGINT → 130, SIGTERM → 143. A running solve is only asked to stop (an exception raised
    inside IPOPT's callbacks would be printed by CasADi with all their inputs, then swallowed);
    elsewhere the exception unwinds at once, and open outputs stay under their .partial
    names."""
    code = 143 if signum == signal.SIGTERM else 130
    interrupt.request_stop(code)
    if interrupt.POLLED.is_set():  # a solve: it stops at its next iteration and says so
        return
    raise Interrupted(f"interrupted by signal {signum}", code)


def main(argv: list[str] | None = None) -> int:
    signal.signal(signal.SIGTERM, _interrupted)
    signal.signal(signal.SIGINT, _interrupted)
    parser = build_parser()
    args = parser.parse_args(argv)
    if not args.debug:  # the Rerun SDK's own log lines: its failures are reported as ours
        os.environ.setdefault("RUST_LOG", "off")
    logging.basicConfig(level=logging.DEBUG if args.debug else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    if not args.debug:  # with --debug the libraries speak on stderr as they do
        messages.install()
    try:
        return _run_command(args)
    finally:
        line = messages.report(next((p for p in reversed(rundir.MADE) if p.is_dir()), None))
        if line:
            print(line, file=sys.stderr)


def _run_command(args) -> int:
    try:
        return args.func(args)
    except TwinplanError as e:
        if args.debug:
            raise
        print(f"error: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        return 130
    except OSError as e:  # outputs that could not be written: a full disk, permissions
        if args.debug:
            raise
        where = f"{e.filename}: " if e.filename else ""
        print(f"error: {where}cannot write ({e.strerror or e})", file=sys.stderr)
        return OutputError.exit_code
    except Exception as e:  # an internal error: one line unless --debug
        if args.debug:
            raise
        print(f"error: internal: {type(e).__name__}: {' '.join(str(e).split())}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
